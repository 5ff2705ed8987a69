"""Benchmark: each reader's peak memory per input byte, this tree beside an older one.

Each reader runs in a fresh interpreter that reads a tiny file first (imports, caches), then a
generated file of several MB; the figure is the growth of the peak RSS (Linux ``VmHWM``) over
the RSS before the big read, divided by the big file's size. Target: under 10 bytes per input
byte for every reader.
Run: ``python bench/bench_reader_memory.py [--old DIR]`` where DIR holds an older ``graspdata``
package (for example ``git archive 1ff59b1 graspdata | tar -x -C DIR``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

# The peak is the process's own VmHWM, reset to the current RSS before the big read
# (ru_maxrss would carry the parent's peak across fork and exec).
CHILD = """
import gc, json, sys
from pathlib import Path
from graspdata import converters
def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024
fmt, tiny, big = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
mod = converters.get(fmt)
mod.read_file(tiny, tiny.parent, None)
gc.collect()
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")
before = status("VmRSS")
samples, skips = mod.read_file(big, big.parent, None)
grasps = sum(len(s.grasps) for s in samples)
print(json.dumps({"growth": status("VmHWM") - before, "grasps": grasps}))
"""


def _grasp_dataset(n: int, seed: int):
    from graspdata.dataset import Dataset, Sample
    from graspdata.schema import GraspSet

    rng = np.random.default_rng(seed)
    v = rng.uniform([50, 50, 10, 5, 0], [590, 430, 80, 30, np.pi], size=(n, 5)).round(3)
    g = GraspSet.from_params(*v.T)
    return Dataset(samples=[Sample(id="big", grasps=g, size=(640, 480))])


def make_files(root: Path) -> dict[str, tuple[Path, Path]]:
    """A tiny and a big (several MB) file for each reader, written by this tree's writers
    (Cornell and Jacquard in their datasets' own layouts)."""
    from graspdata import converters
    from graspdata.converters.base import WriteOptions

    out: dict[str, tuple[Path, Path]] = {}
    for fmt, n in (("labelimg2", 40_000), ("rolabelimg", 40_000)):
        pair = []
        for name, k in (("tiny", 3), ("big", n)):
            d = root / fmt / name
            converters.get(fmt).write(_grasp_dataset(k, 1), d, WriteOptions(images="none"))
            pair.append(next(p for p in d.rglob("*") if p.is_file()))
        out[fmt] = (pair[0], pair[1])
    rng = np.random.default_rng(2)
    for key, n in (
        ("csv", 250_000),
        ("csv/10", 250_000),
        ("cornell", 125_000),
        ("jacquard", 250_000),
    ):
        fmt, _, per = key.partition("/")  # csv/10: 10 grasps a sample (else 1,000)
        pair = []
        for name, k in (("tiny", 3), ("big", n)):
            d = root / key.replace("/", "-") / name
            d.mkdir(parents=True)
            if fmt == "csv":  # the shortest a user's CSV gets: the required columns, short values
                q = rng.uniform([0, 0, 5, 5, 0], [640, 480, 80, 40, 3.14], size=(k, 5)).round(2)
                line = "s%d,%g,%g,%g,%g,%g\n"
                f = d / "grasps.csv"
                q = np.column_stack([np.arange(k) // int(per or 1000), q])
                f.write_text("sample,x,y,w,h,theta\n")
            elif fmt == "cornell":
                q = rng.uniform(100, 500, size=(k, 8)).round(3)
                line = "%g %g \r\n%g %g \r\n%g %g \r\n%g %g\r\n"
                f = d / "pcd0001cpos.txt"
            else:
                q = rng.uniform([0, 0, -90, 5, 5], [1024, 1024, 90, 80, 40], size=(k, 5)).round(3)
                line = "%g;%g;%g;%g;%g\r\n"
                f = d / "0_big_grasps.txt"
            with open(f, "ab") as fh:
                fh.write("".join(line % tuple(r) for r in q.tolist()).encode())
            pair.append(f)
        out[key] = (pair[0], pair[1])
    return out


def measure(tree: Path, fmt: str, tiny: Path, big: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
    r = subprocess.run(
        [sys.executable, "-c", CHILD, fmt, str(tiny), str(big)],
        capture_output=True,
        text=True,
        env=env,
        cwd=big.parent,  # not this checkout: `-c` puts the working folder first on sys.path
        check=False,
    )
    if r.returncode != 0:
        return {"error": r.stderr.strip().splitlines()[-1]}
    return json.loads(r.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", type=Path, help="a folder holding an older graspdata package")
    args = ap.parse_args()
    trees = [("new", REPO)] + ([("old", args.old)] if args.old else [])
    with tempfile.TemporaryDirectory() as tmp:
        files = make_files(Path(tmp))
        print(f"{'reader':<11} {'file MB':>8}  " + "  ".join(f"{t:>14}" for t, _ in trees))
        for fmt, (tiny, big) in files.items():
            size = big.stat().st_size
            cells = []
            for _, tree in trees:
                m = measure(tree, fmt.partition("/")[0], tiny, big)
                cells.append(m["error"][:14] if "error" in m else f"{m['growth'] / size:>8.1f} B/B")
            print(f"{fmt:<11} {size / 1e6:>8.1f}  " + "  ".join(f"{c:>14}" for c in cells))


if __name__ == "__main__":
    main()
