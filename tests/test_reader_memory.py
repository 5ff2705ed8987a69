"""Every reader uses memory in proportion to its input: peak memory under 10× the file plus a
fixed overhead, on files of several MB generated here, and a Jacquard file with one
200,000-character line (a fixed-width string array would need GiBs).

The Cornell and Jacquard reads run in a fresh Python process whose address space is then
capped (``RLIMIT_AS``) at what it already uses plus that budget: a reader that needs more
fails with MemoryError. The XML and CSV reads (lxml, pandas: the cap breaks their threads and
arenas) run in a fresh process that reads a tiny file first, resets its peak RSS (Linux
``clear_refs``) and reports the peak's growth over the big read (``VmHWM``; ``ru_maxrss``
would carry the parent's peak across fork and exec). Linux only (``/proc``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from graspdata import converters
from graspdata.converters.base import WriteOptions
from graspdata.dataset import Dataset, Sample
from graspdata.schema import GraspSet

REPO = Path(__file__).resolve().parents[1]
FIXED = 24 * 2**20  # bytes of fixed overhead allowed on top of 10× the input

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/statm").exists(), reason="the memory measures need Linux /proc"
)

MEASURE = """
import json, resource, sys
from pathlib import Path
from graspdata.converters import cornell, jacquard
mod = {"cornell": cornell, "jacquard": jacquard}[sys.argv[1]]
path, fixed = Path(sys.argv[2]), int(sys.argv[3])
used = int(open("/proc/self/statm").read().split()[0]) * resource.getpagesize()
budget = used + 10 * path.stat().st_size + fixed
resource.setrlimit(resource.RLIMIT_AS, (budget, resource.getrlimit(resource.RLIMIT_AS)[1]))
(sample,), skips = mod.read_file(path, path.parent, None)
print(json.dumps({"grasps": len(sample.grasps),
                  "skips": [[s.line, s.reason, s.count] for s in skips]}))
"""


def measure(fmt: str, path: Path) -> dict:
    """Read ``path`` in a fresh interpreter capped at 10× its size + FIXED more memory."""
    return _child(MEASURE, fmt, str(path), str(FIXED))


def _child(script: str, *args: str) -> dict:
    """Run ``script`` in a fresh interpreter on the checkout; its one JSON line."""
    out = subprocess.run(
        [sys.executable, "-c", script, *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin", "OPENBLAS_NUM_THREADS": "1"},
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)


PEAK = """
import gc, json, sys
from pathlib import Path
from graspdata import converters
def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024
mod = converters.get(sys.argv[1])
tiny, big = Path(sys.argv[2]), Path(sys.argv[3])
mod.read_file(tiny, tiny.parent, None)
gc.collect()
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")
before = status("VmRSS")
samples, skips = mod.read_file(big, big.parent, None)
print(json.dumps({"growth": status("VmHWM") - before, "skips": len(skips),
                  "grasps": sum(len(s.grasps) for s in samples)}))
"""
PEAK_FIXED = 16 * 2**20  # bytes on top of 10× the file: the readers' chunks, lxml's and
# pandas' buffers (measured: 2.5× a 10 MB LabelImg2 file, 9.4× a 5 MB CSV of short values)


def peak_growth(fmt: str, tiny: Path, big: Path) -> dict:
    """Read ``tiny`` then ``big`` in a fresh interpreter; the peak RSS growth of the big read."""
    return _child(PEAK, fmt, str(tiny), str(big))


def _grasps(n: int) -> Dataset:
    rng = np.random.default_rng(3)
    v = rng.uniform([50, 50, 10, 5, 0], [590, 430, 80, 30, np.pi], size=(n, 5)).round(3)
    return Dataset(samples=[Sample(id="big", grasps=GraspSet.from_params(*v.T), size=(640, 480))])


@pytest.mark.parametrize("fmt", ["labelimg2", "rolabelimg"])
def test_xml_reader_memory_on_a_large_file(tmp_path, fmt):
    # One image with 32,000 rotated boxes in the dialect's own layout: ~9-10 MB.
    files = []
    for name, n in (("tiny", 2), ("big", 32_000)):
        converters.get(fmt).write(_grasps(n), tmp_path / name, WriteOptions(images="none"))
        files.append(tmp_path / name / "big.xml")
    size = files[1].stat().st_size
    assert size > 8_000_000
    got = peak_growth(fmt, *files)
    assert got["grasps"] == 32_000 and got["skips"] == 0
    assert got["growth"] < 10 * size + PEAK_FIXED, got["growth"] / size


def test_csv_reader_memory_on_a_large_file(tmp_path):
    # The shortest CSV a user writes (the required columns, 2-decimal values): 150,000 grasps
    # of 150 samples, ~5 MB; pandas holds each cell as a Python string.
    rng = np.random.default_rng(4)
    files = []
    for name, n in (("tiny.csv", 10), ("big.csv", 150_000)):
        v = rng.uniform([0, 0, 5, 5, 0], [640, 480, 80, 40, 3.14], size=(n, 5)).round(2)
        rows = "".join(
            f"s{i // 1000}," + ",".join(f"{a:g}" for a in r) + "\n"
            for i, r in enumerate(v.tolist())
        )
        (tmp_path / name).write_text("sample,x,y,w,h,theta\n" + rows)
        files.append(tmp_path / name)
    size = files[1].stat().st_size
    assert size > 4_500_000
    got = peak_growth("csv", *files)
    assert got["grasps"] == 150_000 and got["skips"] == 0
    assert got["growth"] < 10 * size + PEAK_FIXED, got["growth"] / size


def test_cornell_reader_memory_on_a_large_file(tmp_path):
    # 125,000 rectangles in Cornell's own layout (3 decimals, trailing spaces, CRLF): ~8 MB.
    rng = np.random.default_rng(1)
    q = rng.uniform(100, 500, size=(125_000, 4, 2)).round(3)
    fmt = "%g %g \r\n%g %g \r\n%g %g \r\n%g %g\r\n"
    text = "".join(fmt % tuple(r) for r in q.reshape(-1, 8).tolist())
    f = tmp_path / "pcd0001cpos.txt"
    f.write_bytes(text.encode())
    assert f.stat().st_size > 7_000_000
    got = measure("cornell", f)
    assert got["grasps"] == 125_000 and got["skips"] == []


@pytest.mark.slow
def test_jacquard_reader_memory_on_a_large_file(tmp_path):
    # 250,000 grasp lines as the dataset writes them (x;y;θ;w;h, CRLF): ~8 MB.
    rng = np.random.default_rng(2)
    v = rng.uniform([0, 0, -90, 5, 5], [1024, 1024, 90, 80, 40], size=(250_000, 5)).round(3)
    text = "".join(";".join(f"{a:g}" for a in r) + "\r\n" for r in v.tolist())
    f = tmp_path / "0_big_grasps.txt"
    f.write_bytes(text.encode())
    assert f.stat().st_size > 7_000_000
    got = measure("jacquard", f)
    assert got["grasps"] == 250_000 and got["skips"] == []


def test_jacquard_one_long_line_is_a_counted_skip_in_small_memory(tmp_path):
    # ~560 KB: 18,000 ordinary lines and, at line 9,001, one line of 200,000 characters
    # (a number far too long to be one: it reads as inf). Each other line stays valid.
    good = "512.5;300.25;-45;40;20\r\n"
    long_line = "1" * 199_992 + ";2;3;4;5\r\n"
    f = tmp_path / "0_long_grasps.txt"
    f.write_bytes((good * 9000 + long_line + good * 9000).encode())
    assert 500_000 < f.stat().st_size < 700_000
    got = measure("jacquard", f)
    assert got["grasps"] == 18_000
    assert got["skips"] == [[9001, "NaN or infinite value", 1]]


def test_jacquard_long_garbage_line_names_its_line(tmp_path):
    # The same with 200,000 characters that are not numbers, and 200,000 ';' fields: each is
    # one counted skip naming its line, without the line's text in the reason.
    f = tmp_path / "0_junk_grasps.txt"
    good = "1;2;3;4;5\r\n"
    f.write_bytes((good + "x" * 200_000 + ";1;2;3;4\r\n" + ";" * 200_000 + "\r\n" + good).encode())
    got = measure("jacquard", f)
    assert got["grasps"] == 2
    assert got["skips"] == [
        [2, "non-numeric value", 1],
        [3, "200001 fields, expected 5 (x;y;theta;w;h)", 1],
    ]
