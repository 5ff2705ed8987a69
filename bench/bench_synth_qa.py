"""Benchmark: synth scenes per second at 640×480, and stats / validate on a 10,000-sample
synthetic dataset. Prints its figures; run with ``python bench/bench_synth_qa.py [--quick]``.

The 10,000-sample set cycles the grasps of 100 distinct 160×120 scenes (ids differ) and links
every sample's image to its scene's PNG, so it is cheap to make while every reader, image
header and check still runs once per sample.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from graspdata import converters
from graspdata.converters.base import WriteOptions
from graspdata.dataset import Dataset
from graspdata.qa import read_for_validation, stats, validate
from graspdata.synth import make_scene, sample_id, scene_rng, synth_dataset


def bench_synth(n: int, tmp: Path) -> None:
    t = time.perf_counter()
    for i in range(n):
        make_scene(scene_rng(0, i), size=(640, 480), negatives=True)
    mem = n / (time.perf_counter() - t)
    t = time.perf_counter()
    for i in range(n):
        make_scene(scene_rng(0, i), size=(640, 480), negatives=True, depth=True)
    mem_d = n / (time.perf_counter() - t)
    t = time.perf_counter()
    synth_dataset(tmp / "png", n, 0, (640, 480), negatives=True)
    disk = n / (time.perf_counter() - t)
    t = time.perf_counter()
    ds = synth_dataset(tmp / "pngd", n, 0, (640, 480), negatives=True, depth=True)
    converters.write(ds, tmp / "cornell", "cornell", WriteOptions(images="copy"))
    full = n / (time.perf_counter() - t)
    print(f"synth 640x480, {n} scenes (with negatives):")
    print(f"  in memory                         {mem:7.1f} scenes/s")
    print(f"  in memory, with depth             {mem_d:7.1f} scenes/s")
    print(f"  PNG written                       {disk:7.1f} scenes/s")
    print(f"  PNG + depth TIFF + Cornell files  {full:7.1f} scenes/s")


def make_big(tmp: Path, n: int, fmt: str) -> Path:
    base = synth_dataset(tmp / f"scenes-{fmt}", 100, 1, (160, 120), negatives=True, noise=0)
    samples = [replace(base.samples[i % 100], id=sample_id(i)) for i in range(n)]
    out = tmp / f"big-{fmt}"
    out.mkdir()
    converters.write(Dataset(samples, format="synth"), out, fmt, WriteOptions(images="link"))
    return out


def bench_qa(n: int, tmp: Path) -> None:
    for fmt in ("cornell", "labelimg2"):
        t = time.perf_counter()
        root = make_big(tmp, n, fmt)
        made = time.perf_counter() - t
        t = time.perf_counter()
        ds = converters.read(root, fmt)
        st = stats(ds)
        t_stats = time.perf_counter() - t
        t = time.perf_counter()
        ds2, problems = read_for_validation(root, fmt)
        problems += validate(ds2)
        t_val = time.perf_counter() - t
        assert st["samples"] == n and not problems, problems[:3]
        print(f"{fmt}: {n} samples, {st['grasps']} grasps (made in {made:.1f} s)")
        print(f"  stats    (read + numbers)          {t_stats:6.2f} s")
        print(f"  validate (read + every check)      {t_val:6.2f} s   problems: {len(problems)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="20 scenes, 2,000 samples")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_synth_qa-"))
    try:
        bench_synth(20 if args.quick else 60, tmp)
        bench_qa(2000 if args.quick else 10_000, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
