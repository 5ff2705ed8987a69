"""Benchmark: the whole `graspdata convert` command for every pair of formats, and reading a
Cornell-sized dataset.

10,000 LabelImg2 files of ~10 grasps are converted to every format once; each of those is then
converted to every other format with ``--images none``, the whole command timed (best of
``--repeat``) and reported in samples (files) per second. Targets (on the machine that set
them): LabelImg2 → Cornell ≥ 5,000 files/s, Cornell → LabelImg2 and Cornell → roLabelImg
≥ 4,000 files/s; every other pair reported. With ``--old DIR`` (a folder holding an older
``graspdata`` package, e.g. ``git archive 1ff59b1 graspdata | tar -x -C DIR``) each pair is
also run with that tree in the same run, and the ratio printed. Also: reading 885 Cornell
samples (~8,000 rectangles, target ≤ 0.5 s) and one 21 MB Cornell file (reported). Run:
`python bench/bench_convert.py [--files N] [--repeat R] [--old DIR]`.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from machine import yardstick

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


FORMATS = ("labelimg2", "rolabelimg", "cornell", "jacquard", "csv")
TARGETS = {("labelimg2", "cornell"): 5000, ("cornell", "labelimg2"): 4000}
TARGETS[("cornell", "rolabelimg")] = 4000
REPO = Path(__file__).resolve().parents[1]


def convert(
    tree: Path, src: Path, dst: Path, a: str, b: str, jobs: int = 1
) -> tuple[float, float, float]:
    """(wall, user CPU, system CPU) seconds of one whole `graspdata convert` run with the
    package in ``tree``. System time is mostly the kernel creating files: it varies from run
    to run with the file system's state, which user time does not."""
    exe = [sys.executable, "-m", "graspdata", "convert", str(src), str(dst)]
    exe += ["--from", a, "--to", b, "--images", "none", "--json"]
    exe += ["-j", str(jobs)] if jobs > 1 else []
    env = {**os.environ, "PYTHONPATH": str(tree)}
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    # cwd: not this checkout, which `-m` would put first on sys.path
    subprocess.run(exe, check=True, stdout=subprocess.DEVNULL, env=env, cwd=dst.parent)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, r1.ru_utime - r0.ru_utime, r1.ru_stime - r0.ru_stime


def references(src: Path, tmp: Path, repeat: int) -> None:
    """Two yardsticks of this machine, measured beside the pairs: the issue's "plain
    ``lxml.etree`` writer" (an element tree per file, ``tostring``, one plain file write; 4.1 s
    for 10,000 LabelImg2 files where the targets were set) and the file system alone (the same
    bytes written with ``open``/``write``, no XML)."""
    from lxml import etree

    from graspdata import converters

    ds = converters.read(src, "labelimg2")
    rows = [
        (s.id, np.stack([s.grasps.x, s.grasps.y, s.grasps.w, s.grasps.h, s.grasps.theta], 1))
        for s in ds.samples
    ]
    blobs: list[bytes] = []

    def lxml_writer(out: Path) -> None:
        for sid, v in rows:
            root = etree.Element("annotation")
            etree.SubElement(root, "filename").text = f"{sid}.png"
            size = etree.SubElement(root, "size")
            for k, t in (("width", "640"), ("height", "480"), ("depth", "3")):
                etree.SubElement(size, k).text = t
            for r in v.tolist():
                o = etree.SubElement(root, "object")
                etree.SubElement(o, "type").text = "robndbox"
                etree.SubElement(o, "name").text = "g"
                box = etree.SubElement(o, "robndbox")
                for k, x in zip(("cx", "cy", "w", "h", "angle"), r, strict=True):
                    etree.SubElement(box, k).text = f"{x:.4f}"
            data = etree.tostring(root, pretty_print=True)
            if len(blobs) < len(rows):
                blobs.append(data)
            with open(out / f"{sid}.xml", "wb") as f:
                f.write(data)

    def plain_files(out: Path) -> None:
        for (sid, _), data in zip(rows, blobs, strict=True):
            with open(out / f"{sid}.xml", "wb") as f:
                f.write(data)

    for label, fn in (("plain lxml.etree writer", lxml_writer), ("file system alone", plain_files)):
        best = float("inf")
        for k in range(repeat):
            out = tmp / f"ref{k}"
            out.mkdir()
            t0 = time.perf_counter()
            fn(out)
            best = min(best, time.perf_counter() - t0)
            shutil.rmtree(out, ignore_errors=True)
        print(f"reference, {label}: {len(rows):,} LabelImg2 files in {best:.2f} s")


def pairs(
    tmp: Path, n: int, repeat: int, old: Path | None, only: set | None, jobs: int = 1
) -> None:
    src = {"labelimg2": tmp / "labelimg2"}
    for fmt in {a for a, _ in only} - {"labelimg2"} if only else FORMATS[1:]:
        src[fmt] = tmp / f"src-{fmt}"
        convert(REPO, src["labelimg2"], src[fmt], "labelimg2", fmt)
    trees = [("new", REPO)] + ([("old", old)] if old else [])
    head = "  ".join(f"{t + ' files/s':>13}" for t, _ in trees)
    print(
        f"{'pair (--images none)':<24}{head}{'  new/old' if old else ''}  {'target':>8}  "
        "µs/file user+system CPU (" + ", ".join(t for t, _ in trees) + ")"
    )
    k = 0
    for a in FORMATS:
        for b in FORMATS:
            if a == b or (only and (a, b) not in only):
                continue
            best = [(float("inf"), 0.0, 0.0)] * len(trees)
            for _ in range(repeat):  # the trees take turns, so that a load change hits both
                for i, (_, tree) in enumerate(trees):
                    k += 1
                    best[i] = min(best[i], convert(tree, src[a], tmp / f"out{k}", a, b, jobs))
                    shutil.rmtree(tmp / f"out{k}", ignore_errors=True)
            rates = [n / t for t, _, _ in best]
            cells = "  ".join(f"{r:>13,.0f}" for r in rates)
            ratio = f"  {rates[0] / rates[1]:>7.2f}" if old else ""
            target = TARGETS.get((a, b))
            cpu = "  ".join(f"{1e6 * u / n:.0f}+{1e6 * y / n:.0f}" for _, u, y in best)
            print(
                f"{a + ' -> ' + b:<24}{cells}{ratio}  {f'>= {target:,}' if target else '':>8}"
                f"  {cpu}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--files", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--old", type=Path, help="a folder holding an older graspdata package")
    ap.add_argument("--only", help="pairs to run, e.g. labelimg2:cornell,cornell:labelimg2")
    ap.add_argument("--jobs", type=int, default=1, help="`convert -j` (reader processes)")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    tmp = Path(tempfile.mkdtemp(prefix="bench_convert_"))
    try:
        src = tmp / "labelimg2"
        src.mkdir()
        grasps = make_labelimg2(src, args.files, rng)
        print(f"{args.files} samples, {grasps} grasps; load: {os.getloadavg()[0]:.2f} (1 min)")
        print(yardstick())
        only = {tuple(x.split(":")) for x in args.only.split(",")} if args.only else None
        references(src, tmp, args.repeat)
        if args.jobs > 1:
            print(f"convert -j {args.jobs}")
        pairs(tmp, args.files, args.repeat, args.old, only, args.jobs)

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
