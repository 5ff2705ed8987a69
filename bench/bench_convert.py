"""Benchmark: the whole `graspdata convert` command, and reading a Cornell-sized dataset.

Targets: 10,000 LabelImg2 files of ~10 grasps → Cornell with --images none at
≥ 2,000 files/s for the whole command; reading 885 Cornell samples (~8,000 rectangles)
in ≤ 0.5 s; and one 21 MB Cornell file (reported, no target). Run:
`python bench/bench_convert.py [--files N]`.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

OBJECT = """\t<object>
\t\t<type>robndbox</type>
\t\t<name>g</name>
\t\t<pose>Unspecified</pose>
\t\t<truncated>0</truncated>
\t\t<difficult>0</difficult>
\t\t<robndbox>
\t\t\t<cx>{:.4f}</cx>
\t\t\t<cy>{:.4f}</cy>
\t\t\t<w>{:.4f}</w>
\t\t\t<h>{:.4f}</h>
\t\t\t<angle>{:.6f}</angle>
\t\t</robndbox>
\t\t<extra/>
\t</object>
"""
HEAD = """<annotation>
\t<folder>bench</folder>
\t<filename>{name}.png</filename>
\t<path>{name}.png</path>
\t<source>
\t\t<database>Unknown</database>
\t</source>
\t<size>
\t\t<width>640</width>
\t\t<height>480</height>
\t\t<depth>3</depth>
\t</size>
\t<segmented>0</segmented>
"""


def make_labelimg2(root: Path, n: int, rng: np.random.Generator) -> int:
    """n LabelImg2 files with 8–12 rotated grasps each; returns the grasp count."""
    total = 0
    for i in range(n):
        k = int(rng.integers(8, 13))
        total += k
        v = rng.uniform([50, 50, 10, 5, 0], [590, 430, 80, 30, 2 * np.pi], size=(k, 5))
        objs = "".join(OBJECT.format(*row) for row in v)
        (root / f"{i:05d}.xml").write_text(HEAD.format(name=f"{i:05d}") + objs + "</annotation>\n")
    return total


def make_cornell(root: Path, n: int, rng: np.random.Generator) -> int:
    """n samples in folders 01..10, ~9 rectangles each, CRLF with Cornell's trailing spaces."""
    total = 0
    for i in range(n):
        folder = root / f"{i // 100 + 1:02d}"
        folder.mkdir(exist_ok=True)
        k = int(rng.integers(5, 14))
        total += k
        lines = []
        for q in rng.uniform(100, 500, size=(k, 4, 2)).round(3):
            lines += [f"{x:g} {y:g} " for x, y in q[:3]] + [f"{q[3, 0]:g} {q[3, 1]:g}"]
        (folder / f"pcd{100 + i:04d}cpos.txt").write_bytes(("\r\n".join(lines) + "\r\n").encode())
    return total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--files", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    tmp = Path(tempfile.mkdtemp(prefix="bench_convert_"))
    try:
        src = tmp / "labelimg2"
        src.mkdir()
        grasps = make_labelimg2(src, args.files, rng)
        exe = [
            sys.executable,
            "-m",
            "graspdata",
            "convert",
            str(src),
            "",
            "--from",
            "labelimg2",
            "--to",
            "cornell",
            "--images",
            "none",
            "--json",
        ]
        best = float("inf")
        for r in range(args.repeat):
            exe[5] = str(tmp / f"out{r}")
            t0 = time.perf_counter()
            subprocess.run(exe, check=True, stdout=subprocess.DEVNULL)
            best = min(best, time.perf_counter() - t0)
        print(f"convert labelimg2 -> cornell, --images none: {args.files} files, {grasps} grasps")
        print(
            f"  whole command (best of {args.repeat}): {best:.2f} s = "
            f"{args.files / best:,.0f} files/s (target >= 2,000)"
        )

        from graspdata import converters

        corn = tmp / "cornell"
        corn.mkdir()
        rects = make_cornell(corn, 885, rng)
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            ds = converters.read(corn, "cornell")
            times.append(time.perf_counter() - t0)
        assert ds.n_grasps == rects, (ds.n_grasps, rects)
        print(
            f"read cornell: 885 samples, {rects} rectangles: best {min(times):.3f} s "
            f"(target <= 0.5 s)"
        )

        big = tmp / "big"
        big.mkdir()
        q = rng.uniform(100, 500, size=(300_000, 4, 2)).round(3)
        row = "%g %g \r\n%g %g \r\n%g %g \r\n%g %g\r\n"
        (big / "pcd0001cpos.txt").write_text("".join(row % tuple(r) for r in q.reshape(-1, 8)))
        mb = (big / "pcd0001cpos.txt").stat().st_size / 1e6
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            ds = converters.read(big, "cornell")
            times.append(time.perf_counter() - t0)
        assert ds.n_grasps == len(q)
        print(f"read cornell: one {mb:.0f} MB file, {len(q)} rectangles: best {min(times):.2f} s")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
