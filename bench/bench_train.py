"""Training benchmark of the reference G-RCenterNet on CPU.

1. Synthetic: ``graspdata synth`` scenes at 256×256, 800 for training (seed 0) and 200 held
   out (seed 1: other scenes), ResNet18 from scratch, batch 16, Adam 1e-3, at most
   --minutes of wall time (validation included). Prints elapsed time, loss and held-out
   rectangle-metric accuracy (and the strict IoU > 0.5 / 15° one) at every evaluation, then
   when the run first passed 90 / 95 / 99 %.
2. Real: the conformance corpus' Jacquard sample scenes (scenes 0–1 of each object
   train, scene 2 validates), letterboxed 1024 → --jacquard-size, with the cornell preset on
   whole frames, --jacquard-minutes of CPU time.

3. ``--real cornell``: a real Cornell release folder (--cornell, default
   ../shared/corpus/cornell-release/01: 50 images), image-wise k-fold (--folds, --fold-list),
   each recipe (--recipes: cornell, old and the ablations in RECIPES) with the same budget of
   the process's CPU time per fold (--fold-seconds; a shared machine's load does not change the
   compute), validating every --eval-steps steps. Prints every evaluation and per fold the mean
   of the last four (not the best one: choosing the best on the held-out images would flatter
   it), top-1 IoU, angle error and the angle / offset losses against their constant-prediction
   values.

    python bench/bench_train.py [--minutes 20] [--encodings sincos,theta] [--skip-jacquard]
    python bench/bench_train.py --quick      # a 2-minute check that everything runs
    python bench/bench_train.py --real overfit  # BatchNorm statistics as trained / re-estimated
    python bench/bench_train.py --real cornell [--cornell DIR] [--fold-seconds 720] [--threads 1]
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
        cpu = f" ({r['cpu_s'] / 60:5.2f} CPU-min)" if "cpu_s" in r else ""
        print(
            f"  {r['time_s'] / 60:6.2f} min{cpu}  epoch {r['epoch']:>7}  step {r['step']:5d}  "
            f"loss {r['loss']:.3f} (hm {r['hm']:.3f}, angle {r['angle']:.3f}, off {r['off']:.3f})"
            f"  acc {100 * r['val_acc']:5.1f} %  strict {100 * r['val_acc_strict']:5.1f} %  "
            f"IoU {r['val_iou']:.2f}  angle error {r['val_angle_err']:4.1f}°  "
            f"(validation {r['val_s']:.0f} s, load {os.getloadavg()[0]:.1f})",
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
    # the cornell preset on whole frames (Jacquard's objects fill more of theirs), with the
    # budget in CPU time like the real-Cornell folds
    cfg = preset(
        "cornell",
        crop=None,
        input_size=args.jacquard_size,
        epochs=10000,
        time_limit_min=args.jacquard_minutes,
        time_clock="cpu",
        val_every=10**9,
        val_every_steps=args.eval_steps,
        log_every=0,
        threads=args.threads,
        pictures=0,
    )
    m = cfg.model
    print(
        f"== cornell preset, whole frames: {m.backbone} / {m.angle_encoding}, from scratch, "
        f"batch {cfg.batch_size}, {args.jacquard_minutes} CPU-min limit",
        flush=True,
    )
    rows, show = curve_printer(time.perf_counter())
    s = train(tr, va, cfg, work / "run_jacquard", on_eval=show, log=lambda msg: None)
    accs = [r["val_acc"] for r in rows if r.get("val_acc") is not None]
    tail = accs[-4:]
    print(
        f"jacquard: {len(va)} validation scenes; accuracy at the last {len(tail)} evaluations "
        f"{', '.join(f'{100 * a:.0f}' for a in tail)} % (mean {100 * sum(tail) / len(tail):.0f} %"
        f"); best {100 * s['best_acc']:.0f} % (a maximum over {len(accs)} noisy evaluations); "
        f"{s['steps']} steps in {s['time_s'] / 60:.1f} min",
        flush=True,
    )


RECIPES = {
    # the settings this benchmark trained real Cornell with before the cornell preset
    "old": dict(name="synthetic", input_size=320, batch_size=8, augment=True, schedule="constant"),
    "cornell": dict(name="cornell"),
    # the cornell preset with the paper's free rotation from the start (no curriculum), with
    # it after 60 % of the budget, on whole images (no crop)
    "cornell-free": dict(name="cornell", curriculum=0.0),
    "cornell-switch": dict(name="cornell", curriculum=0.6),
    "cornell-whole": dict(name="cornell", crop=None),
    # size and angle regressed at each grasp's centre cell alone (CenterNet), not over its
    # Gaussian (TTFNet)
    "cornell-centre": dict(name="cornell", regression="centre"),
}


def recipe(args, key: str, **kw):
    """The named recipe with the benchmark's budget: CPU time, validation every
    --eval-steps steps, no pictures."""
    r = dict(RECIPES[key])
    name = r.pop("name")
    r.update(kw)
    return preset(
        name,
        epochs=100000,
        time_limit_min=args.fold_seconds / 60,
        time_clock="cpu",
        val_every=10**9,  # only the step-based validations (and the last)
        val_every_steps=args.eval_steps,
        log_every=0,
        threads=args.threads,
        pictures=0,
        **r,
    )


def last_rows(rows: list[dict], n: int = 4) -> list[dict]:
    return [r for r in rows if r.get("val_acc") is not None][-n:]


def real_cornell(args, work: Path) -> None:
    """Image-wise folds of a real Cornell folder, each recipe with the same CPU budget; per
    fold the mean of the last four evaluations (one evaluation of 10 images swings by ±15
    points), the top-1 IoU and angle error, and the angle and offset losses of the last
    evaluations against their constant-prediction values (2/π and 0.25)."""
    from graspdata.train.splits import kfold

    ds = converters.read(args.cornell)
    samples = ds.samples
    folds = [int(f) for f in args.fold_list.split(",")] if args.fold_list else range(args.folds)
    print(
        f"\ncornell: {args.cornell}: {len(samples)} images, {ds.n_grasps} grasps; "
        f"{args.folds}-fold image-wise (folds {', '.join(map(str, folds))}), "
        f"{args.fold_seconds:.0f} CPU-s per fold, evaluation every {args.eval_steps} steps",
        flush=True,
    )
    for key in args.recipes.split(","):
        cfg = recipe(args, key)
        m = cfg.model
        print(
            f"\n== {key}: {m.backbone} / {m.angle_encoding} at {cfg.input_size} px, batch "
            f"{cfg.batch_size}, lr {cfg.lr} {cfg.schedule} (warm-up {cfg.warmup_steps}), "
            f"augment {'on' if cfg.augment else 'off'}, curriculum {cfg.curriculum}, "
            f"BatchNorm re-estimated on {cfg.bn_batches} batches",
            flush=True,
        )
        means = []
        for fold in folds:
            tr, va = kfold(samples, "image", args.folds, fold, 0)
            rows, show = curve_printer(time.perf_counter())
            s = train(
                [samples[i] for i in tr], [samples[i] for i in va], cfg,
                work / f"{key}_{fold}", on_eval=show, log=lambda m: None,
            )  # fmt: skip
            tail = last_rows(rows)

            def mean(k, tail=tail):
                return sum(r[k] for r in tail) / len(tail)

            means.append(mean("val_acc"))
            accs = ", ".join(f"{100 * r['val_acc']:.0f}" for r in tail)
            print(
                f"{key} fold {fold}: last {len(tail)} evaluations {accs} % "
                f"(mean {100 * means[-1]:.1f} %), top-1 IoU {mean('val_iou'):.2f}, angle error "
                f"{mean('val_angle_err'):.1f}°, angle L1 {mean('angle'):.3f} (constant: 0.637), "
                f"offset L1 {mean('off'):.3f} (constant: 0.25); {s['steps']} steps",
                flush=True,
            )
        print(
            f"{key}: mean of the folds' last-four means {100 * sum(means) / len(means):.1f} %",
            flush=True,
        )


def overfit(args, work: Path) -> None:
    """The 8 first images of --cornell, no augmentation, 256 px, batch 8, 100 steps, one
    thread: the same weights validated with the running-average BatchNorm statistics
    (--bn-batches 0) and with them re-estimated (the default). Training is identical in both
    runs; only the statistics used to validate differ."""
    samples = converters.read(args.cornell).samples[:8]
    print(f"\noverfit: {', '.join(s.id for s in samples)}, no augmentation, 256 px", flush=True)
    for bn in (0, 16):
        cfg = preset(
            "synthetic", input_size=256, batch_size=8, epochs=100, augment=False, val_every=25,
            log_every=0, threads=1, bn_batches=bn, pictures=0,
        )  # fmt: skip
        rows: list[dict] = []
        train(samples, samples, cfg, work / f"overfit_bn{bn}", on_eval=rows.append, log=print)
        print(
            f"bn_batches {bn:2d}: "
            + "; ".join(
                f"step {r['step']} acc {100 * r['val_acc']:.1f} % IoU {r['val_iou']:.2f} "
                f"angle error {r['val_angle_err']:.1f}°"
                for r in rows
                if "val_acc" in r
            ),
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
    ap.add_argument("--skip-synthetic", action="store_true")
    ap.add_argument("--skip-jacquard", action="store_true")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--quick", action="store_true", help="tiny sizes: checks that it runs")
    ap.add_argument(
        "--real",
        choices=["cornell", "overfit"],
        help="only the real-data cross-validation, or the BatchNorm overfit comparison",
    )
    ap.add_argument("--cornell", type=Path, default=CORNELL)
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--fold-seconds", type=float, default=720.0, help="CPU seconds per fold")
    ap.add_argument(
        "--recipes", default="cornell,old", help=f"comma-separated: {', '.join(RECIPES)}"
    )
    ap.add_argument("--fold-list", help="comma-separated folds to run (default: all)")
    a = ap.parse_args()
    if a.quick:
        a.minutes, a.train, a.val, a.eval_steps = 1.0, 64, 16, 4
        a.jacquard_minutes, a.jacquard_size = 0.5, 128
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
        elif a.real == "overfit":
            overfit(a, Path(tmp))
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
