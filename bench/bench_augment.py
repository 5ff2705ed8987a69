"""Augmentation speed: the default pipeline on decoded 640×480 RGB images with 10 grasps each
(one process, and two worker processes); the image encoders (time and bytes); then `graspdata
augment` end to end on PNG files with -j 2, the old code (``--baseline``, a git revision of
this repository, unpacked to a temporary folder) beside the new one's settings, on the same
files in the same run: samples/s (wall), CPU ms per sample (the command, its fork server and
workers: this process adopts them as a sub-reaper) and KiB per output image.

Images are real Jacquard scenes (conformance corpus) cropped to 4:3 and resized to 640×480;
grasps are 10 of each scene's own, scaled alike.
Run: `python bench/bench_augment.py [--quick] [--only end-to-end] [--copies 4] [--baseline REV]`.
Prints figures; asserts nothing (speed is measured here, never in tests)."""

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
from machine import yardstick

REPO = Path(__file__).resolve().parents[1]
CORPUS = REPO.parent / "shared" / "corpus" / "jacquard"
CORNELL = REPO.parent / "shared" / "corpus" / "cornell-release" / "01"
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


def make_source(n_images: int, src: Path) -> None:
    """n_images 640×480 PNG scenes (later ones mirrored so that files differ) and a CSV."""
    from graspdata import converters
    from graspdata.dataset import Dataset, Sample
    from graspdata.imageio import encode_image

    (src / "img").mkdir(parents=True)
    base = scenes(n_images)
    samples = []
    for i in range(n_images):
        img, g = base[i % len(base)]
        p = src / "img" / f"s{i:04d}.png"
        p.write_bytes(
            encode_image(np.ascontiguousarray(img[:, ::-1] if i >= len(base) else img), ".png")
        )
        if i >= len(base):
            g = g.with_corners(np.stack([W - 1 - g.corners[..., 0], g.corners[..., 1]], -1))
        samples.append(Sample(id=f"s{i:04d}", grasps=g, image=p, size=(W, H)))
    converters.write(
        Dataset(samples=samples, format="csv"), src, "csv", converters.WriteOptions(images="none")
    )


def _subreaper() -> None:
    """Adopt orphaned descendants (the fork server outlives `graspdata augment` by a moment),
    so that their CPU time, and their workers', reaches this process' RUSAGE_CHILDREN."""
    import ctypes

    ctypes.CDLL(None).prctl(36, 1, 0, 0, 0)  # PR_SET_CHILD_SUBREAPER


def _reap() -> None:
    """Wait for every child except the long-lived ones this benchmark itself started (the
    resource tracker of the in-memory pools): a plain ``waitpid(-1)`` would wait for those
    forever."""
    from multiprocessing import resource_tracker

    keep = {getattr(resource_tracker._resource_tracker, "_pid", None)}
    while True:
        kids = []
        for task in Path(f"/proc/{os.getpid()}/task").iterdir():
            kids += [int(k) for k in (task / "children").read_text().split()]
        kids = [k for k in kids if k not in keep]
        if not kids:
            return
        for k in kids:
            try:
                os.waitpid(k, 0)
            except ChildProcessError:
                pass


def _children_cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def end_to_end(repo: Path, src: Path, dst: Path, copies: int, jobs: int, extra=()) -> dict:
    """One `graspdata augment` run of the code at ``repo``: wall and CPU time (the command,
    its fork server and workers), output samples, mean bytes of an output image file."""
    shutil.rmtree(dst, ignore_errors=True)
    cmd = [sys.executable, "-m", "graspdata", "augment", str(src), str(dst), "--copies"]
    cmd += [str(copies), "--seed", "1", "-j", str(jobs), "--json", "--no-progress", *extra]
    env = {**os.environ, "PYTHONPATH": str(repo)}
    _reap()
    cpu = _children_cpu()
    t = time.perf_counter()
    # cwd: `python -m` puts the working folder first on sys.path, before PYTHONPATH
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env, cwd=repo)
    wall = time.perf_counter() - t
    _reap()
    cpu = _children_cpu() - cpu
    n = json.loads(out.stdout)["samples_out"]
    files = [p for p in (dst / "images").rglob("*") if p.is_file()]
    size = sum(p.stat().st_size for p in files) / max(len(files), 1)
    shutil.rmtree(dst, ignore_errors=True)
    return {"n": n, "rate": n / wall, "cpu_ms": 1000 * cpu / n, "kib": size / 1024}


def baseline_checkout(rev: str, root: Path) -> Path:
    """The code of ``rev`` (git archive of this repository) under ``root``."""
    out = root / f"graspdata-{rev}"
    out.mkdir()
    tar = subprocess.run(["git", "-C", str(REPO), "archive", rev], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(out)], input=tar.stdout, check=True)
    return out


#: (label, extra `graspdata augment` options) of the new code's runs.
SETTINGS = [
    ("png (default: level 1, ISA-L)", ()),
    ("png --png-level 4 (zlib)", ("--png-level", "4")),
    ("png --png-level 0", ("--png-level", "0")),
    ("--image-format jpg (lossy)", ("--image-format", "jpg")),
    ("--image-format webp --quality 90", ("--image-format", "webp", "--quality", "90")),
]


def end_to_end_table(n_img: int, copies: int, jobs: int, rev: str, rounds: int) -> None:
    """Old (``rev``) against new on the same files, interleaved, best of ``rounds``."""
    _subreaper()
    with tempfile.TemporaryDirectory(prefix="bench_augment.") as tmp:
        root = Path(tmp)
        make_source(n_img, root / "src")
        runs = [(f"old ({rev}) png default", baseline_checkout(rev, root), ())]
        runs += [(f"new {label}", REPO, extra) for label, extra in SETTINGS]
        make_source(1, root / "one")
        fixed = end_to_end(REPO, root / "one", root / "out", 1, jobs)["cpu_ms"] / 1000
        best: dict[str, dict] = {}
        for _ in range(rounds):
            for label, repo, extra in runs:
                r = end_to_end(repo, root / "src", root / "out", copies, jobs, extra)
                if label not in best or r["cpu_ms"] < best[label]["cpu_ms"]:
                    best[label] = r
    print(
        f"`graspdata augment` end to end, {n_img} PNG files x {copies} copies, -j {jobs}, CSV"
        f" out (best of {rounds}; load {os.getloadavg()[0]:.1f}):"
    )
    print(
        f"  {'':36s} {'samples/s wall':>14s} {'CPU ms/sample':>14s} {'less start-up':>14s} "
        f"{'KiB/image':>10s}"
    )
    for label, r in best.items():
        net = r["cpu_ms"] - 1000 * fixed / r["n"]
        print(f"  {label:36s} {r['rate']:14.0f} {r['cpu_ms']:14.1f} {net:14.1f} {r['kib']:10.0f}")
    print(
        f"  start-up (the new code on 1 sample, -j {jobs}): {fixed:.1f} CPU-s, taken off the "
        f"'less start-up' column; {jobs} cores at that column's cost give "
        f"{jobs} × 1000 / (CPU ms/sample) samples/s"
    )


def encoders(n_scenes: int) -> None:
    """Encode time (CPU) and size of one augmented 480×480 image and of a 640×480 Cornell
    photo: ISA-L's deflate with the AVG filter (graspdata.png, the default), OpenCV's PNG
    defaults, the UP filter (1ff59b1's default), the AVG filter with zlib's RLE strategy (the
    default before ISA-L), level 0, JPEG, WebP."""
    import glob

    from graspdata import png
    from graspdata.augment import DefaultPipeline, GraspAugmenter
    from graspdata.imageio import read_image

    cv2.setNumThreads(1)
    aug = GraspAugmenter(DefaultPipeline())
    sets = {"augmented 480x480": [aug(i, g, seed=k).image for k, (i, g) in enumerate(scenes(10))]}
    cornell = sorted(glob.glob(str(CORNELL / "pcd*r.png")))[:n_scenes]
    if cornell:
        sets["Cornell 640x480"] = [read_image(p) for p in cornell]
    c, f, st = cv2.IMWRITE_PNG_COMPRESSION, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_STRATEGY
    params = {
        "png OpenCV default (level 1)": (".png", [c, 1]),
        "png level 1 UP (old default)": (".png", [c, 1, f, cv2.IMWRITE_PNG_FILTER_UP]),
        "png zlib level 1 AVG RLE (last default)": (
            ".png",
            [c, 1, f, cv2.IMWRITE_PNG_FILTER_AVG, st, cv2.IMWRITE_PNG_STRATEGY_RLE],
        ),
        "png level 0 AVG": (".png", [c, 0, f, cv2.IMWRITE_PNG_FILTER_AVG]),
        "jpg quality 95": (".jpg", [cv2.IMWRITE_JPEG_QUALITY, 95]),
        "webp lossless": (".webp", []),
        "webp quality 90": (".webp", [cv2.IMWRITE_WEBP_QUALITY, 90]),
    }
    print("encoding one image (1 thread, CPU time):")
    for name, imgs in sets.items():
        if png.available():
            t, n = time.process_time(), 0
            for im in imgs:
                n += len(png.encode(im))
            ms = 1000 * (time.process_time() - t) / len(imgs)
            label = "png level 1 ISA-L AVG (new default)"
            print(f"  {name:18s} {label:34s} {ms:6.1f} ms {n / len(imgs) / 1024:6.0f} KiB")
        bgr = [cv2.cvtColor(i, cv2.COLOR_RGB2BGR) for i in imgs]
        for label, (ext, p) in params.items():
            t, n = time.process_time(), 0
            for im in bgr:
                n += cv2.imencode(ext, im, p)[1].size
            ms = 1000 * (time.process_time() - t) / len(bgr)
            print(f"  {name:18s} {label:34s} {ms:6.1f} ms {n / len(bgr) / 1024:6.0f} KiB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="Fewer samples (a smoke run).")
    ap.add_argument("--baseline", default="1ff59b1", help="Old code to compare (a git rev).")
    ap.add_argument("--rounds", type=int, default=2, help="End-to-end runs of each setting.")
    ap.add_argument("--only", choices=["memory", "encoders", "end-to-end"], help="One part.")
    ap.add_argument(
        "--copies",
        type=int,
        default=4,
        help="End to end: copies of each of the 100 files (more: start-up weighs less).",
    )
    args = ap.parse_args()
    if not CORPUS.is_dir():
        sys.exit(f"needs the Jacquard scenes at {CORPUS}")
    n = 300 if args.quick else 1500
    n_scenes = 10
    print(
        f"# bench_augment — {os.cpu_count()}-core machine, shared with other jobs; "
        f"opencv {cv2.__version__}; load {os.getloadavg()[0]:.1f}"
    )
    print(yardstick())
    if args.only in (None, "memory"):
        print(f"default pipeline, decoded {W}x{H} RGB, {GRASPS} grasps/sample, {n} samples:")
        for threads in (None, 1):
            label = "OpenCV default threads" if threads is None else "OpenCV 1 thread"
            print(f"  1 process ({label}): {in_memory(n, n_scenes, threads):7.0f} samples/s")
        print(f"  2 worker processes:                 {two_workers(n, n_scenes):7.0f} samples/s")
        print(f"  fork-server worker start-up (-j 2, paid once per run): {pool_startup():.1f} s")
    if args.only in (None, "encoders"):
        encoders(n_scenes)
    if args.only in (None, "end-to-end"):
        n_img, copies = (20, 2) if args.quick else (100, args.copies)
        end_to_end_table(n_img, copies, 2, args.baseline, 1 if args.quick else args.rounds)


if __name__ == "__main__":
    main()
