"""Training benchmark of the reference G-RCenterNet on CPU.

1. Synthetic: ``graspdata synth`` scenes at 256×256, 800 for training (seed 0) and 200 held
   out (seed 1: other scenes), ResNet18 from scratch, batch 16, Adam 1e-3, at most
   --minutes of wall time (validation included). Prints elapsed time, loss and held-out
   rectangle-metric accuracy (and the strict IoU > 0.5 / 15° one) at every evaluation, then
   when the run first passed 90 / 95 / 99 %.
2. Real: the conformance corpus' Jacquard sample scenes (scenes 0–1 of each object
   train, scene 2 validates), letterboxed 1024 → --jacquard-size, with augmentation.

3. ``--real cornell``: a real Cornell release folder (--cornell, default
   ../shared/corpus/cornell-release/01: 50 images), image-wise 5-fold cross-validation with
   the same CPU-time budget for every fold (--fold-seconds, the process's CPU time, so a
   shared machine's load does not change the compute), augmentation on. Prints each fold's
   final held-out accuracy (the last evaluation, not the best one: choosing the best epoch on
   the held-out images would flatter it) and the mean for: RGB from scratch; RGB warm-started
   (--init) from a synthetic pretraining run (--pretrain-seconds on --pretrain-scenes
   ``graspdata synth`` scenes); RGB-D, and RGB on the same images, where only some samples
   have depth (the release folder 01 has pcdNNNNd.tiff for 10 of its 50 images).

    python bench/bench_train.py [--minutes 20] [--encodings sincos,theta] [--skip-jacquard]
    python bench/bench_train.py --quick      # a 2-minute check that everything runs
    python bench/bench_train.py --real cornell [--cornell DIR] [--fold-seconds 600]
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile
import time
from pathlib import Path

import torch

from graspdata import converters
from graspdata.synth import synth_dataset
from graspdata.train.loop import train
from graspdata.train.presets import preset

REPO = Path(__file__).resolve().parents[1]
JACQUARD = REPO.parent / "shared" / "corpus" / "jacquard"
CORNELL = REPO.parent / "shared" / "corpus" / "cornell-release" / "01"


def curve_printer(t_start: float):
    rows = []

    def show(r: dict) -> None:
        """One line per evaluation (rows without validation are only kept)."""
        rows.append(r)
        if r.get("val_acc") is None:
            return
        print(
            f"  {r['time_s'] / 60:6.2f} min  epoch {r['epoch']:>7}  step {r['step']:5d}  "
            f"loss {r['loss']:.3f} (hm {r['hm']:.3f})  acc {100 * r['val_acc']:5.1f} %  "
            f"strict {100 * r['val_acc_strict']:5.1f} %  (validation {r['val_s']:.0f} s, "
            f"load {os.getloadavg()[0]:.1f})",
            flush=True,
        )

    return rows, show


def val_share(rows: list[dict], total_s: float) -> str:
    v = sum(r.get("val_s", 0.0) for r in rows)
    return f"{v / 60:.1f} of the {total_s / 60:.1f} min were validation"


def passes(rows: list[dict], level: float) -> str:
    for r in rows:
        if r.get("val_acc") is not None and r["val_acc"] >= level:
            return f"{r['time_s'] / 60:.1f} min (step {r['step']})"
    return "not reached"


def synthetic(args, work: Path) -> None:
    t = time.perf_counter()
    size = (args.size, args.size)
    tr = synth_dataset(work / "synth_train", args.train, seed=0, size=size)
    va = synth_dataset(work / "synth_val", args.val, seed=1, size=size)
    print(
        f"synthetic: {len(tr)} train / {len(va)} held-out scenes at {args.size} px, "
        f"{tr.n_grasps} / {va.n_grasps} grasps, made in {time.perf_counter() - t:.0f} s"
    )
    for enc in args.encodings.split(","):
        cfg = preset(
            "synthetic",
            angle_encoding=enc,
            input_size=args.size,
            batch_size=16,
            lr=1e-3,
            epochs=1000,
            augment=args.augment,
            time_limit_min=args.minutes,
            val_every_steps=args.eval_steps,
            log_every=0,
            threads=args.threads,
            attention=args.attention,
            decoder=args.decoder,
        )
        m = cfg.model
        print(
            f"\n== {m.backbone} / {m.attention} / {m.decoder} / {enc}, from scratch, batch 16, "
            f"Adam 1e-3, augment {'on' if cfg.augment else 'off'}, "
            f"{args.minutes} min limit, evaluation every {args.eval_steps} steps",
            flush=True,
        )
        rows, show = curve_printer(time.perf_counter())
        s = train(
            tr.samples, va.samples, cfg, work / f"run_{enc}", on_eval=show, log=lambda msg: None
        )
        print(
            f"best {100 * s['best_acc']:.1f} % in {s['time_s'] / 60:.1f} min, {s['steps']} "
            f"steps; ≥ 90 %: {passes(rows, 0.9)}; ≥ 95 %: {passes(rows, 0.95)}; "
            f"≥ 99 %: {passes(rows, 0.99)}; {val_share(rows, s['time_s'])}",
            flush=True,
        )


def jacquard(args, work: Path) -> None:
    if not JACQUARD.is_dir():
        print(f"\njacquard: {JACQUARD} not found, skipped")
        return
    ds = converters.read(JACQUARD)
    scene = {s.id: int(re.match(r"(\d+)_", s.id).group(1)) for s in ds.samples}
    tr = [s for s in ds.samples if scene[s.id] in (0, 1)]
    va = [s for s in ds.samples if scene[s.id] == 2]
    print(
        f"\njacquard: {len(tr)} train scenes (0–1) / {len(va)} validation scenes (2) of "
        f"{len({s.id.split('_', 1)[1] for s in ds.samples})} objects, 1024 px letterboxed "
        f"to {args.jacquard_size}, {sum(len(s.grasps) for s in tr)} / "
        f"{sum(len(s.grasps) for s in va)} grasps"
    )
    cfg = preset(
        "synthetic",
        input_size=args.jacquard_size,
        batch_size=8,
        lr=1e-3,
        epochs=10000,
        augment=True,
        time_limit_min=args.jacquard_minutes,
        val_every=args.jacquard_eval_epochs,
        log_every=0,
        threads=args.threads,
    )
    m = cfg.model
    print(
        f"== {m.backbone} / {m.attention} / {m.decoder} / {m.angle_encoding}, from scratch, "
        f"batch 8, augmentation on, {args.jacquard_minutes} min limit",
        flush=True,
    )
    rows, show = curve_printer(time.perf_counter())
    s = train(tr, va, cfg, work / "run_jacquard", on_eval=show, log=lambda msg: None)
    accs = [r["val_acc"] for r in rows if r.get("val_acc") is not None]
    tail = accs[-5:]
    print(
        f"jacquard: {len(va)} validation scenes; accuracy at the last {len(tail)} evaluations "
        f"{', '.join(f'{100 * a:.0f}' for a in tail)} % (mean {100 * sum(tail) / len(tail):.0f} %"
        f"); best {100 * s['best_acc']:.0f} % (a maximum over {len(accs)} noisy evaluations); "
        f"{s['steps']} steps in {s['time_s'] / 60:.1f} min",
        flush=True,
    )


def real_cornell(args, work: Path) -> None:
    from graspdata.train.splits import kfold

    ds = converters.read(args.cornell)
    samples = ds.samples
    with_depth = [s for s in samples if s.depth is not None]
    print(
        f"\ncornell: {args.cornell}: {len(samples)} images ({len(with_depth)} with depth), "
        f"{ds.n_grasps} grasps; {args.folds}-fold image-wise, {args.fold_seconds:.0f} CPU-s "
        f"per fold, {args.real_size} px, ResNet18 / eca-cbam / gsconv / sincos, batch 8, "
        "augmentation on",
        flush=True,
    )

    def cfg(**kw):
        return preset(
            "synthetic",
            input_size=args.real_size,
            batch_size=8,
            epochs=100000,
            augment=True,
            time_limit_min=args.fold_seconds / 60,
            time_clock="cpu",
            log_every=0,
            threads=args.threads,
            **kw,
        )

    init = None
    if not args.skip_warm:
        t = time.perf_counter()
        syn = synth_dataset(work / "pretrain", args.pretrain_scenes, seed=0, size=(640, 480))
        pre = preset(
            "synthetic",
            input_size=args.real_size,
            batch_size=8,
            epochs=100000,
            time_limit_min=args.pretrain_seconds / 60,
            time_clock="cpu",
            log_every=0,
            threads=args.threads,
        )
        s = train(syn.samples, [], pre, work / "pretrain_run", log=lambda m: None)
        init = str(work / "pretrain_run" / "last.pt")
        print(
            f"synthetic pretraining: {len(syn)} scenes, {s['steps']} steps, "
            f"{time.perf_counter() - t:.0f} s wall",
            flush=True,
        )

    runs = [("RGB from scratch", samples, {})]
    if init is not None:
        runs.append(("RGB warm-started from synthetic", samples, {"init": init}))
    if len(with_depth) >= args.folds:
        runs.append((f"RGB on the {len(with_depth)} images with depth", with_depth, {}))
        runs.append(
            (f"RGB-D on the {len(with_depth)} images with depth", with_depth, {"channels": "rgbd"})
        )
    else:
        print(f"RGB-D: only {len(with_depth)} images have depth, fewer than {args.folds} folds")
    for name, ss, kw in runs:
        accs, steps = [], []
        for fold in range(args.folds):
            tr, va = kfold(ss, "image", args.folds, fold, 0)
            out = work / f"{name.replace(' ', '_')}_{fold}"
            rows = []
            s = train(
                [ss[i] for i in tr], [ss[i] for i in va], cfg(**kw), out,
                on_eval=rows.append, log=lambda m: None,
            )  # fmt: skip
            final = [r for r in rows if r.get("val_acc") is not None][-1]
            accs.append(final["val_acc"])
            steps.append(s["steps"])
        print(
            f"{name:40s} mean held-out accuracy {100 * sum(accs) / len(accs):5.1f} % "
            f"(folds: {', '.join(f'{100 * a:.0f}' for a in accs)} %; "
            f"{sum(steps) / len(steps):.0f} steps per fold)",
            flush=True,
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--minutes", type=float, default=20.0)
    ap.add_argument("--train", type=int, default=800)
    ap.add_argument("--val", type=int, default=200)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--encodings", default="sincos", help="comma-separated: sincos,theta")
    ap.add_argument("--attention", default="eca-cbam")
    ap.add_argument("--decoder", default="gsconv")
    ap.add_argument("--augment", action="store_true", help="augment the synthetic scenes too")
    # 50: validating 200 images every 25 steps was 9 % of the CPU time (bench_train_steps.py)
    ap.add_argument("--eval-steps", type=int, default=50)
    ap.add_argument("--jacquard-size", type=int, default=320)
    ap.add_argument("--jacquard-minutes", type=float, default=10.0)
    ap.add_argument("--jacquard-eval-epochs", type=int, default=10)
    ap.add_argument("--skip-synthetic", action="store_true")
    ap.add_argument("--skip-jacquard", action="store_true")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--quick", action="store_true", help="tiny sizes: checks that it runs")
    ap.add_argument("--real", choices=["cornell"], help="only the real-data cross-validation")
    ap.add_argument("--cornell", type=Path, default=CORNELL)
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--fold-seconds", type=float, default=600.0, help="CPU seconds per fold")
    ap.add_argument("--real-size", type=int, default=320)
    ap.add_argument("--pretrain-scenes", type=int, default=400)
    ap.add_argument("--pretrain-seconds", type=float, default=1200.0)
    ap.add_argument("--skip-warm", action="store_true", help="no synthetic pretraining row")
    a = ap.parse_args()
    if a.quick:
        a.minutes, a.train, a.val, a.eval_steps = 1.0, 64, 16, 4
        a.jacquard_minutes, a.jacquard_size, a.jacquard_eval_epochs = 0.5, 128, 2
    print(
        f"# {os.cpu_count()} CPUs, torch {torch.__version__}, "
        f"{a.threads or torch.get_num_threads()} threads, "
        f"load average {os.getloadavg()[0]:.2f} at start; CUDA "
        f"{'available' if torch.cuda.is_available() else 'not available'}"
    )
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_train_") as tmp:
        if a.real == "cornell":
            real_cornell(a, Path(tmp))
        else:
            if not a.skip_synthetic:
                synthetic(a, Path(tmp))
            if not a.skip_jacquard:
                jacquard(a, Path(tmp))
    print(
        f"\n# total {(time.perf_counter() - t0) / 60:.1f} min, load average "
        f"{os.getloadavg()[0]:.2f} at the end"
    )


if __name__ == "__main__":
    main()
