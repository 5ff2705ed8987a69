"""Augmentation speed: the default pipeline on decoded 640×480 RGB images with 10 grasps each
(one process, and two worker processes), then `graspdata augment` end to end on PNG files,
with the share of time spent decoding and encoding.

Images are real Jacquard scenes (conformance corpus) cropped to 4:3 and resized to 640×480;
grasps are 10 of each scene's own, scaled alike. Run: `python bench/bench_augment.py [--quick]`.
Prints figures; asserts nothing (speed is measured here, never in tests).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
CORPUS = REPO.parent / "shared" / "corpus" / "jacquard"
W, H, GRASPS = 640, 480, 10


def scenes(n: int):
    """n (image, grasps) pairs: Jacquard RGB, rows 128..896 (1024×768) resized to 640×480."""
    from graspdata import converters
    from graspdata.imageio import read_image

    ds = converters.read(CORPUS, "jacquard")
    out = []
    s = 640 / 1024  # resize factor, both axes (1024×768 → 640×480)
    for smp in ds.samples[:n]:
        img = cv2.resize(read_image(smp.image)[128:896], (W, H), interpolation=cv2.INTER_AREA)
        g = smp.grasps
        keep = np.flatnonzero((g.y > 160) & (g.y < 860))[:GRASPS]
        corners = (g.corners[keep] - [0, 128]) * s
        out.append((img, g[keep].with_corners(corners)))
    return out


_STATE: dict = {}


def _init(n_scenes: int) -> None:
    from graspdata.augment import DefaultPipeline, GraspAugmenter

    cv2.setNumThreads(1)
    _STATE["data"] = scenes(n_scenes)
    _STATE["aug"] = GraspAugmenter(DefaultPipeline())
    _loop(20, 0)  # warm up: build the Compose, touch the code paths


def _loop(n: int, offset: int) -> float:
    data, aug = _STATE["data"], _STATE["aug"]
    t = time.perf_counter()
    for i in range(n):
        img, g = data[i % len(data)]
        aug(img, g, seed=offset + i)
    return time.perf_counter() - t


def _ready(_: int) -> int:
    return os.getpid()


def in_memory(n: int, n_scenes: int, threads: int | None) -> float:
    """Samples/s in this process (OpenCV threads as given; None = OpenCV's default)."""
    from graspdata.augment import DefaultPipeline, GraspAugmenter

    before = cv2.getNumThreads()
    if threads is not None:
        cv2.setNumThreads(threads)
    _STATE["data"] = scenes(n_scenes)
    _STATE["aug"] = GraspAugmenter(DefaultPipeline())
    _loop(20, 0)
    dt = _loop(n, 1000)
    cv2.setNumThreads(before)
    return n / dt


def two_workers(n: int, n_scenes: int) -> float:
    ctx = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(2, mp_context=ctx, initializer=_init, initargs=(n_scenes,)) as ex:
        list(ex.map(_ready, range(8)))  # both workers started and warmed up
        t = time.perf_counter()
        list(ex.map(_loop, [n // 2, n // 2], [0, n]))
        wall = time.perf_counter() - t
    return n / wall


def pool_startup() -> float:
    """Seconds until two `graspdata augment` workers (fork server, albumentations preloaded)
    have answered: the fixed cost -j 2 pays before its first sample."""
    from graspdata.augment import DefaultPipeline
    from graspdata.jobs.augment import _init_worker, _mp_context

    t = time.perf_counter()
    with ProcessPoolExecutor(
        2, mp_context=_mp_context(), initializer=_init_worker, initargs=(DefaultPipeline(),)
    ) as ex:
        list(ex.map(_ready, range(8)))
        return time.perf_counter() - t


def end_to_end(n_images: int, copies: int, jobs: int, root: Path) -> dict:
    from graspdata import converters
    from graspdata.dataset import Dataset, Sample
    from graspdata.imageio import encode_image

    src = root / "src"
    if not src.exists():
        (src / "img").mkdir(parents=True)
        base = scenes(n_images)
        samples = []
        for i in range(n_images):
            img, g = base[i % len(base)]
            p = src / "img" / f"s{i:04d}.png"
            p.write_bytes(
                encode_image(np.ascontiguousarray(img[:, ::-1] if i >= len(base) else img), ".png")
            )
            if i >= len(base):  # later copies are mirrored so files differ
                g = g.with_corners(np.stack([W - 1 - g.corners[..., 0], g.corners[..., 1]], -1))
            samples.append(Sample(id=f"s{i:04d}", grasps=g, image=p, size=(W, H)))
        converters.write(
            Dataset(samples=samples, format="csv"),
            src,
            "csv",
            converters.WriteOptions(images="none"),
        )
    dst = root / f"out_j{jobs}"
    shutil.rmtree(dst, ignore_errors=True)
    cmd = [
        sys.executable,
        "-m",
        "graspdata",
        "augment",
        str(src),
        str(dst),
        "--copies",
        str(copies),
        "--seed",
        "1",
        "-j",
        str(jobs),
        "--json",
        "--no-progress",
    ]
    t = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t
    rep = json.loads(out.stdout)
    secs = rep["seconds"]
    busy = sum(v for k, v in secs.items() if k != "total")
    return {
        "jobs": jobs,
        "outputs": rep["samples_out"],
        "wall_s": wall,
        "rate": rep["samples_out"] / wall,
        "job_s": secs["total"],
        "job_rate": rep["samples_out"] / secs["total"],
        "decode_share": secs["decode"] / busy,
        "encode_share": secs["encode"] / busy,
        "augment_share": secs["augment"] / busy,
        "write_share": secs["write"] / busy,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="Fewer samples (a smoke run).")
    args = ap.parse_args()
    if not CORPUS.is_dir():
        sys.exit(f"needs the Jacquard scenes at {CORPUS}")
    n = 300 if args.quick else 1500
    n_scenes = 10
    print(
        f"# bench_augment — {os.cpu_count()}-core machine, shared with other jobs; "
        f"opencv {cv2.__version__}"
    )
    print(f"default pipeline, decoded {W}x{H} RGB, {GRASPS} grasps/sample, {n} samples:")
    for threads in (None, 1):
        label = "OpenCV default threads" if threads is None else "OpenCV 1 thread"
        print(f"  1 process ({label}): {in_memory(n, n_scenes, threads):7.0f} samples/s")
    print(f"  2 worker processes:                 {two_workers(n, n_scenes):7.0f} samples/s")
    print(f"  fork-server worker start-up (-j 2, paid once per run): {pool_startup():.1f} s")
    n_img, copies = (20, 2) if args.quick else (100, 4)
    with tempfile.TemporaryDirectory(prefix="bench_augment.") as tmp:
        print(f"`graspdata augment` end to end, {n_img} PNG files x {copies} copies (CSV out):")
        for jobs in (1, 2):
            r = end_to_end(n_img, copies, jobs, Path(tmp))
            print(
                f"  -j {jobs}: {r['rate']:5.0f} samples/s wall ({r['outputs']} in "
                f"{r['wall_s']:.1f} s"
                f" incl. start-up and reading), {r['job_rate']:5.0f} samples/s in the augment job"
                f" ({r['job_s']:.1f} s);\n"
                f"        time in decode {r['decode_share']:.0%}, augment {r['augment_share']:.0%},"
                f" encode {r['encode_share']:.0%}, annotation writing + image copy "
                f"{r['write_share']:.0%}"
            )


if __name__ == "__main__":
    main()
