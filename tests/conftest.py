"""Shared fixtures (the conformance corpus beside the checkout, the bundled sample data) and the
helpers several test files use (``from conftest import run``)."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner, Result
from hypothesis import strategies as st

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


#: Hypothesis rows (x, y, w, h, θ) of generated grasps, 1 to 6 of them.
GRASP_ROWS = st.lists(
    st.tuples(
        st.floats(1, 1000, allow_nan=False),
        st.floats(1, 1000, allow_nan=False),
        st.floats(1, 300, allow_nan=False),
        st.floats(1, 300, allow_nan=False),
        st.floats(0, 2 * np.pi),
    ),
    min_size=1,
    max_size=6,
)


def polygon_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Largest corner distance between the grasps' corners ``a`` and ``b`` (n, 4, 2),
    minimised over where b's polygon starts and its winding."""
    gaps = [
        np.abs(a - np.roll(bb, s, axis=1)).max(initial=0)
        for bb in (b, b[:, ::-1])
        for s in range(4)
    ]
    return float(min(gaps))


def assert_cross_format_round_trips(rows, size: tuple[int, int], fmt: str, tmp: Path) -> None:
    """The grasps of ``rows`` in one sample of ``size`` keep their polygons (1e-6 px) through
    fmt → cornell → fmt, cornell → fmt → cornell, and the same with labelimg2."""
    from graspdata import converters as C
    from graspdata.dataset import Dataset, Sample

    x, y, w, h, t = map(np.array, zip(*rows, strict=True))
    ds = Dataset([Sample("s0", GraspSet.from_params(x, y, w, h, t), size=size)])
    none = C.WriteOptions(images="none")
    for other in ("cornell", "labelimg2"):
        for chain in ((fmt, other, fmt), (other, fmt, other)):
            cur = ds
            for i, f in enumerate(chain):
                out = tmp / f"{'_'.join(chain)}_{i}"
                C.write(cur, out, f, none)
                cur = C.read(out, f)
            gap = polygon_gap(ds.samples[0].grasps.corners, cur.samples[0].grasps.corners)
            assert gap < 1e-6, chain


def assert_every_command_reads(src: Path, tmp: Path) -> None:
    """stats, validate, draw and augment each run on the dataset ``src`` (exit 0), draw
    writes pictures and augment writes grasps that read back."""
    from graspdata import converters as C

    for args in (
        ("stats", src),
        ("validate", src),
        ("draw", src, "--out", tmp / "draw"),
        ("augment", src, tmp / "aug", "--copies", "1", "--seed", "0"),
    ):
        code, out = run_cli(*args)
        assert code == 0, (args, out)
    assert list((tmp / "draw").rglob("*.png"))
    assert C.read(tmp / "aug").n_grasps >= 1
