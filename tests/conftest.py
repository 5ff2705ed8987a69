"""Shared fixtures (the conformance corpus beside the checkout, the bundled sample data) and the
helpers several test files use (``from conftest import run``)."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner, Result

from graspdata.cli import main
from graspdata.schema import GraspSet

REPO = Path(__file__).resolve().parents[1]
CORPUS = REPO.parent / "shared" / "corpus"
SAMPLE_DATA = REPO / "sample_data"


@pytest.fixture
def corpus() -> Path:
    """The conformance corpus beside the checkout (in CI); skips, saying why, where absent."""
    if not CORPUS.is_dir():
        pytest.skip(f"conformance corpus not found at {CORPUS}")
    return CORPUS


@pytest.fixture
def sample_data() -> Path:
    return SAMPLE_DATA


def run(*args) -> Result:
    """``graspdata ARGS...`` in-process (arguments turned into strings)."""
    return CliRunner().invoke(main, [str(a) for a in args])


def run_cli(*args) -> tuple[int, str]:
    """``graspdata ARGS...``: (exit code, output); an exception other than SystemExit (a bug,
    not a reported error) is raised."""
    r = run(*args)
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise r.exception
    return r.exit_code, r.output


def gs(*rows, label=None, score=None) -> GraspSet:
    """A GraspSet from (x, y, w, h, theta) rows."""
    p = np.array(rows, dtype=float).reshape(-1, 5)
    return GraspSet.from_params(*p.T, label=label, score=score)


def tree(root: Path) -> dict[str, bytes]:
    """Every file under ``root``: relative POSIX path → bytes."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def write_png(path: Path, w: int = 32, h: int = 24, channels: int = 3) -> None:
    """A black w×h PNG (``channels`` 1: grey), its folder made if needed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    img = np.zeros((h, w, channels), np.uint8) if channels > 1 else np.zeros((h, w), np.uint8)
    assert cv2.imwrite(str(path), img)


def with_depth(sample_data: Path, dst: Path, z: float = 0.7) -> Path:
    """A copy of sample_data/cornell with a flat float32 depth plane (z metres) per sample,
    named as Cornell's depth files (pcdNNNNd.tiff)."""
    shutil.copytree(sample_data / "cornell", dst)
    for png in dst.glob("pcd*r.png"):
        h, w = cv2.imread(str(png)).shape[:2]
        cv2.imwrite(str(dst / png.name.replace("r.png", "d.tiff")), np.full((h, w), z, np.float32))
    return dst
