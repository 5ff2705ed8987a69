"""The plain-text readers (Cornell, Jacquard) use memory in proportion to their input: peak
memory under 10× the file plus a fixed overhead, on files of several MB generated here, and a
Jacquard file with one 200,000-character line (a fixed-width string array would need GiBs).

Each read runs in a fresh Python process whose address space is then capped
(``RLIMIT_AS``) at what it already uses plus that budget: a reader that needs more fails with
MemoryError. Linux only (the cap needs ``/proc/self/statm``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
FIXED = 24 * 2**20  # bytes of fixed overhead allowed on top of 10× the input

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/statm").exists(), reason="address-space cap needs Linux /proc"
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
    out = subprocess.run(
        [sys.executable, "-c", MEASURE, fmt, str(path), str(FIXED)],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin", "OPENBLAS_NUM_THREADS": "1"},
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)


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
