"""Real processes, real signals: SIGINT / SIGTERM mid-run remove the staging folder and exit
130 / 143, pool workers die with a SIGKILLed parent, and two runs never write one DST.

Each test starts `graspdata` in its own session, waits until the run is visibly mid-way (files
appearing in its staging folder), then acts; every wait is bounded."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from graspdata.outputs import output_lock

REPO = Path(__file__).resolve().parents[1]
SQUARE = "10 10\n30 10\n30 20\n10 20\n"
WAIT_S = 60  # upper bound of any wait; the tests take a few seconds each


def grey_cornell(root: Path, n: int, side: int = 480) -> Path:
    """``n`` Cornell samples whose image is a grey PNG: `convert --naming cornell` re-encodes
    each one (to 8-bit RGB), so the write takes a while and fills the staging folder gradually;
    `augment` decodes and encodes each."""
    root.mkdir(parents=True)
    rng = np.random.default_rng(0)
    ok, png = cv2.imencode(".png", rng.integers(0, 255, (side, side), dtype=np.uint8))
    assert ok
    data = png.tobytes()
    for i in range(n):
        (root / f"pcd{i:04d}cpos.txt").write_text(SQUARE)
        (root / f"pcd{i:04d}r.png").write_bytes(data)
    return root


def start(*args) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "graspdata", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        start_new_session=True,
    )


def staged_files(parent: Path, name: str) -> int:
    n = 0
    for stage in parent.glob(f".{name}.partial-*"):
        n += sum(len(files) for _, _, files in os.walk(stage))
    return n


def wait_mid_run(p: subprocess.Popen, dst: Path, files: int = 10) -> None:
    """Until ``files`` files are in DST's staging folder; fails if the run ends first."""
    deadline = time.monotonic() + WAIT_S
    while staged_files(dst.parent, dst.name) < files:
        assert p.poll() is None, f"run ended before it was mid-way: {p.communicate()}"
        assert time.monotonic() < deadline, "run never got mid-way"
        time.sleep(0.01)


def group_alive(pgid: int) -> list[int]:
    """Live (non-zombie) processes of process group ``pgid``."""
    alive = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(d.name))
    return alive


def wait_group_gone(pgid: int) -> list[int]:
    deadline = time.monotonic() + 10
    while (alive := group_alive(pgid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return alive


linux_only = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="reads /proc to find the workers"
)


def hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_convert_signal_mid_write_removes_the_stage(tmp_path, sig, code):
    src = grey_cornell(tmp_path / "src", 300)
    dst = tmp_path / "out"
    p = start("convert", src, dst, "--to", "cornell", "--naming", "cornell")
    wait_mid_run(p, dst)
    p.send_signal(sig)
    _, err = p.communicate(timeout=WAIT_S)
    assert p.returncode == code, err
    assert f"interrupted ({sig.name})" in err and "Traceback" not in err
    assert not dst.exists() and hidden(tmp_path) == []


@linux_only
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
@pytest.mark.slow
def test_augment_with_workers_signal_to_the_group(tmp_path, sig, code):
    """As Ctrl-C does: the signal goes to every process of the group, workers included."""
    src = grey_cornell(tmp_path / "src", 80, side=320)
    dst = tmp_path / "out"
    p = start("augment", src, dst, "-j", "2", "--copies", "2")
    wait_mid_run(p, dst, files=4)
    os.killpg(p.pid, sig)
    _, err = p.communicate(timeout=WAIT_S)
    assert p.returncode == code, err
    assert "Traceback" not in err
    assert not dst.exists() and hidden(tmp_path) == []
    assert wait_group_gone(p.pid) == []


@linux_only
@pytest.mark.slow
def test_workers_die_with_a_killed_parent(tmp_path):
    src = grey_cornell(tmp_path / "src", 80, side=320)
    dst = tmp_path / "out"
    p = start("augment", src, dst, "-j", "2", "--copies", "2")
    wait_mid_run(p, dst, files=4)
    assert len(group_alive(p.pid)) >= 3  # the parent, the fork server, workers
    p.kill()
    p.communicate(timeout=WAIT_S)
    assert wait_group_gone(p.pid) == []


def test_a_second_run_into_a_locked_dst_fails_and_leaves_it_alone(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "pcd0000cpos.txt").write_text(SQUARE)
    dst = tmp_path / "out"
    with output_lock(dst):  # another process holds DST
        p = start("convert", src, dst, "--to", "csv", "--images", "none", "--overwrite")
        _, err = p.communicate(timeout=WAIT_S)
    assert p.returncode == 1, err
    assert "error: another graspdata run is writing" in err and str(dst) in err
    assert not dst.exists() and hidden(tmp_path) == []


@pytest.mark.slow
def test_two_concurrent_converts_one_wins_whole(tmp_path):
    src = grey_cornell(tmp_path / "src", 200)
    dst = tmp_path / "out"
    a = start("convert", src, dst, "--to", "cornell", "--naming", "cornell")
    wait_mid_run(a, dst)
    b = start("convert", src, dst, "--to", "cornell", "--naming", "cornell", "--overwrite")
    _, err_b = b.communicate(timeout=WAIT_S)
    assert a.poll() is None, "the first run ended before the second tried: no overlap"
    _, err_a = a.communicate(timeout=WAIT_S)
    assert b.returncode == 1 and "another graspdata run is writing" in err_b, err_b
    assert a.returncode == 0, err_a
    out = dst / "01"
    assert len(list(out.glob("pcd*cpos.txt"))) == 200 and len(list(out.glob("pcd*r.png"))) == 200
    assert hidden(tmp_path) == []
