"""Where a training step's time goes, in the synthetic benchmark's setting (ResNet18 /
eca-cbam / gsconv / sincos from scratch, 256 px, batch 16, CPU, no augmentation, a
validation on 200 held-out scenes every 25 steps, checkpoints at each validation).

First, one training step with and without the channels-last memory format, alternated on
the same batch for ``--ab-rounds`` rounds (the load then hits both alike). Then the real loop
(:mod:`graspdata.train.loop`) runs one epoch on ``--train`` ``graspdata synth``
scenes (16 a step) and validates on ``--val`` with its parts timed from outside (wall and
process CPU time): the data loader's batches (decode cache, targets, collate), the model's
forward (hooks), the rest of the step (loss, backward, Adam), validation (per image), the
views (curves.png and pictures, per validation), checkpoints and logs (per save). From these
it prints, for the benchmark's cycle (25 steps, one validation on 200 images, one
checkpoint), steps per minute and the share spent outside forward and backward, for each
variant beside the first one measured in the same run:

- ``contiguous``: without the channels-last memory format (``channels_last=False``; the
  loop's CPU default before it was measured here);
- ``workers=1``: one DataLoader worker process preparing batches beside the step;
- ``threads=N``: torch intra-op threads (default: torch's, one per core).

``--compile-rounds N``: ``torch.compile`` against eager, one step alternated N times, and
what the first compiled step (the compilation) costs.

    python bench/bench_train_steps.py [--variants baseline,contiguous,workers=1]
        [--train 400] [--val 200] [--ab-rounds 4] [--compile-rounds 6] [--quick]

Prints figures; asserts nothing. On a shared machine wall time follows the load: the CPU
columns, and variants compared within one run, are what to read.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import torch

from graspdata.synth import synth_dataset
from graspdata.train import dist, loop
from graspdata.train.presets import preset

PARTS = ("data", "forward", "loss+backward+Adam", "validation", "views", "checkpoints+logs")


class Clock:
    """Wall and CPU seconds and calls per part."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = defaultdict(float)
        self.cpu: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)

    def add(self, part: str, w0: float, c0: float) -> None:
        self.wall[part] += time.perf_counter() - w0
        self.cpu[part] += time.process_time() - c0

    def wrap(self, fn, part: str):
        def timed(*a, **kw):
            self.calls[part] += 1
            w0, c0 = time.perf_counter(), time.process_time()
            try:
                return fn(*a, **kw)
            finally:
                self.add(part, w0, c0)

        return timed


class TimedLoader:
    """A DataLoader whose ``__next__`` is timed as ``data``."""

    def __init__(self, loader, clock: Clock):
        self.loader, self.clock = loader, clock

    def __len__(self) -> int:
        return len(self.loader)

    def __iter__(self):
        it = iter(self.loader)
        while True:
            w0, c0 = time.perf_counter(), time.process_time()
            try:
                batch = next(it)
            except StopIteration:
                return
            finally:
                self.clock.add("data", w0, c0)
            yield batch


def time_forward(model: torch.nn.Module, clock: Clock) -> None:
    """Time the model's forward calls as ``forward`` (outside validation)."""
    start: list[tuple[float, float]] = []

    def pre(_m, _x):
        if model.training:
            start.append((time.perf_counter(), time.process_time()))

    def post(_m, _x, _y):
        if model.training and start:
            clock.add("forward", *start.pop())

    model.register_forward_pre_hook(pre)
    model.register_forward_hook(post)


def profile(train_s, val_s, variant: str, epochs: int, work: Path) -> dict:
    """One run of the loop in ``variant``; its parts' wall and CPU seconds."""
    kw: dict = {}
    if variant.startswith("workers="):
        kw["workers"] = int(variant.split("=")[1])
    if variant.startswith("threads="):
        kw["threads"] = int(variant.split("=")[1])
    if variant == "contiguous":
        kw["channels_last"] = False
    cfg = preset(
        "synthetic",
        batch_size=16,
        epochs=epochs,
        val_every_steps=25,
        log_every=0,
        augment=False,
        **kw,
    )
    threads = torch.get_num_threads()
    info = dist.setup()
    run = loop._start(train_s, val_s, cfg, work / variant, False, info, lambda m: None)
    clock = Clock()
    run.loader = TimedLoader(run.loader, clock)  # type: ignore[assignment]
    time_forward(run.model, clock)
    inner = run.step
    run.step = clock.wrap(inner, "step")  # type: ignore[method-assign]
    run.row = clock.wrap(run.row, "validation")  # type: ignore[method-assign]
    run.save = clock.wrap(run.save, "checkpoints+logs")  # type: ignore[method-assign]
    if run.views is not None:  # curves.png and the validation pictures, once a validation
        run.views.row = clock.wrap(run.views.row, "views")  # type: ignore[method-assign]
    w0, c0 = time.perf_counter(), time.process_time()
    run.fit()
    total_w, total_c = time.perf_counter() - w0, time.process_time() - c0
    torch.set_num_threads(threads)
    for d in (clock.wall, clock.cpu):
        d["loss+backward+Adam"] = d.pop("step") - d["forward"]
    return {
        "steps": run.state.step,
        "wall": dict(clock.wall, total=total_w),
        "cpu": dict(clock.cpu, total=total_c),
        "validations": clock.calls["validation"],
        "saves": clock.calls["checkpoints+logs"],
        "view_calls": clock.calls["views"],
        "val_images": len(val_s),
    }


def interleaved(train_s, val_s, work: Path, rounds: int) -> None:
    """One training step with and without channels-last, alternated on the same batch (so
    the machine's load hits both alike): the least and the median CPU and wall seconds."""
    import statistics

    runs = {}
    for name, cl in (("channels-last", True), ("contiguous", False)):
        cfg = preset("synthetic", batch_size=16, epochs=1, log_every=0, channels_last=cl)
        runs[name] = loop._start(
            train_s, val_s, cfg, work / f"ab-{name}", False, dist.setup(), lambda m: None
        )
    batch = next(iter(runs["contiguous"].loader))
    times: dict[str, list[tuple[float, float]]] = {n: [] for n in runs}
    for i in range(rounds + 1):
        for name, run in runs.items():
            run.net.train()
            w0, c0 = time.perf_counter(), time.process_time()
            run.step({k: v.clone() for k, v in batch.items()}, "ab")
            if i:  # the first round warms up
                times[name].append((time.perf_counter() - w0, time.process_time() - c0))
    print(f"one step (batch 16, 256 px), {rounds} alternated rounds after a warm-up:")
    for name, ts in times.items():
        w, c = [t[0] for t in ts], [t[1] for t in ts]
        print(
            f"  {name:14s} CPU {min(c):5.2f} s least, {statistics.median(c):5.2f} s median; "
            f"wall {min(w):5.2f} s least, {statistics.median(w):5.2f} s median"
        )


def compiled(train_s, val_s, work: Path, rounds: int) -> None:
    """``torch.compile`` (inductor) against eager on one training step, alternated on the
    same batch after the compiled model's first step, which compiles forward and backward
    and is timed on its own: what compiling costs once against what it saves a step."""
    import statistics

    runs = {}
    for name in ("eager", "torch.compile"):
        cfg = preset("synthetic", batch_size=16, epochs=1, log_every=0)
        runs[name] = loop._start(
            train_s, val_s, cfg, work / f"compile-{name}", False, dist.setup(), lambda m: None
        )
    runs["torch.compile"].net = torch.compile(runs["torch.compile"].net)
    batch = next(iter(runs["eager"].loader))
    times: dict[str, list[tuple[float, float]]] = {n: [] for n in runs}
    first = {}
    for i in range(rounds + 2):
        for name, run in runs.items():
            run.net.train()
            w0, c0 = time.perf_counter(), time.process_time()
            run.step({k: v.clone() for k, v in batch.items()}, "compile")
            t = (time.perf_counter() - w0, time.process_time() - c0)
            if i == 0:
                first[name] = t
            elif i > 1:  # the second round still settles
                times[name].append(t)
    print(f"torch.compile, one step (batch 16, 256 px), {rounds} alternated rounds:")
    print(
        f"  first compiled step (compiles forward and backward): {first['torch.compile'][0]:.0f}"
        f" s wall, {first['torch.compile'][1]:.0f} CPU-s (eager's first: "
        f"{first['eager'][0]:.1f} s)"
    )
    for name, ts in times.items():
        w, c = [t[0] for t in ts], [t[1] for t in ts]
        print(
            f"  {name:14s} CPU {min(c):5.2f} s least, {statistics.median(c):5.2f} s median; "
            f"wall {min(w):5.2f} s least, {statistics.median(w):5.2f} s median"
        )


def cycle(r: dict, clock: str, steps: int, val_images: int) -> dict:
    """Seconds of the benchmark's cycle (``steps`` steps, one validation on ``val_images``
    images, one checkpoint) from a run's per-step, per-image and per-save costs."""
    t, n = r[clock], r["steps"]
    per_step = {p: t.get(p, 0.0) / n for p in ("data", "forward", "loss+backward+Adam")}
    other = (t["total"] - sum(t.get(p, 0.0) for p in PARTS)) / n
    per_image = t["validation"] / (r["validations"] * r["val_images"])
    out = {p: steps * v for p, v in per_step.items()}
    out["other"] = steps * other
    out["validation"] = val_images * per_image
    out["checkpoints+logs"] = t["checkpoints+logs"] / r["saves"]
    # every log row is drawn; the pictures and curves only at validations (~all rows here)
    out["views"] = t.get("views", 0.0) / max(r["view_calls"], 1)
    out["total"] = sum(out.values())
    return out


def report(name: str, r: dict, base: dict | None, steps: int, val_images: int) -> None:
    """Steps per minute and the outside share of the benchmark's cycle, wall and CPU."""
    print(f"  {name}:")
    for clock in ("wall", "cpu"):
        c = cycle(r, clock, steps, val_images)
        inside = c["forward"] + c["loss+backward+Adam"]
        line = (
            f"    {clock:4s}: {60 * steps / c['total']:5.1f} steps/min; outside forward and "
            f"backward {1 - inside / c['total']:5.1%} of a cycle"
        )
        if base is not None:
            b = cycle(base, clock, steps, val_images)
            line += f" (baseline {60 * steps / b['total']:.1f} steps/min)"
        print(line)
        print("          " + ", ".join(f"{p} {v:.1f} s" for p, v in c.items() if p != "total"))
        c2 = cycle(r, clock, 2 * steps, val_images)
        inside2 = c2["forward"] + c2["loss+backward+Adam"]
        print(
            f"          validating every {2 * steps} steps instead: "
            f"{60 * 2 * steps / c2['total']:.1f} steps/min, {1 - inside2 / c2['total']:.1%} outside"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default="baseline,contiguous")
    ap.add_argument("--train", type=int, default=400, help="training scenes (16 a step)")
    ap.add_argument("--val", type=int, default=200, help="held-out scenes")
    ap.add_argument("--ab-rounds", type=int, default=4, help="alternated steps (0: none)")
    ap.add_argument("--quick", action="store_true", help="tiny: checks that it runs")
    ap.add_argument(
        "--compile-rounds", type=int, default=0, help="torch.compile against eager (0: not run)"
    )
    args = ap.parse_args()
    n_train, n_val = (32, 16) if args.quick else (args.train, args.val)
    epochs = 1
    print(
        f"# bench_train_steps — {os.cpu_count()} cores (shared), torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads; load {os.getloadavg()[0]:.1f}"
    )
    with tempfile.TemporaryDirectory(prefix="bench_train_steps.") as tmp:
        work = Path(tmp)
        tr = synth_dataset(work / "train", n_train, seed=0, size=(256, 256))
        va = synth_dataset(work / "val", n_val, seed=1, size=(256, 256))
        print(
            f"{n_train} train / {n_val} held-out synth scenes, 256 px, batch 16, "
            f"{-(-n_train // 16)} steps, validation every 25 steps and at the end; figures for"
            " the benchmark's cycle: 25 steps, a validation on 200 images, a checkpoint"
        )
        import matplotlib.figure  # noqa: F401  (its one-time import is not a view's cost)

        if args.ab_rounds:
            interleaved(tr.samples, va.samples, work, 1 if args.quick else args.ab_rounds)
        if args.compile_rounds:
            compiled(tr.samples, va.samples, work, args.compile_rounds)
        base = None
        for v in args.variants.split(","):
            r = profile(tr.samples, va.samples, v, epochs, work)
            report(v, r, base, 25, 200)
            base = base or r
    print(f"# load at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
