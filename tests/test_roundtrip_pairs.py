"""Issue 22, item 4: what graspdata writes, graspdata reads. For every pair of formats (A, B),
a dataset written as A, read back, written as B and read back keeps its samples and grasps:
every grasp the writer wrote is read back, every grasp it did not write is a counted Skip,
and what is kept follows the formats' capabilities (positives always; negatives only where
both formats hold them; names and scores compared only where both hold them). Geometry is
compared by tests/test_roundtrip.py."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import write_png

from graspdata import converters as C
from graspdata.dataset import Dataset, Sample
from graspdata.schema import GraspSet

FORMATS = list(C.FORMATS)
COPY = C.WriteOptions(images="copy")


def _holds(fmt: str, what: str) -> bool:
    return bool(getattr(C.get(fmt), f"HOLDS_{what}"))


def synthetic(tmp: Path) -> Dataset:
    """Three 64×48 samples: named, scored positives and negatives; positives only; no grasp."""
    samples = []
    rows = {
        "s0": ([(20, 20, 12, 6, 0.3), (40, 24, 10, 5, 1.2), (30, 30, 8, 4, 2.0)], [1, 1, 0]),
        "s1": ([(32, 24, 14, 7, 0.0)], [1]),
        "s2": ([], []),
    }
    for sid, (r, lab) in rows.items():
        write_png(tmp / "img" / f"{sid}.png", 64, 48)
        p = np.array(r, dtype=float).reshape(-1, 5)
        score = np.linspace(0.9, 0.5, len(p)) if sid == "s0" else None
        g = GraspSet.from_params(
            *p.T, label=np.array(lab, dtype=bool), name=["cup"] * len(p), score=score
        )
        samples.append(Sample(sid, g, image=tmp / "img" / f"{sid}.png", size=(64, 48)))
    return Dataset(samples)


def through(ds: Dataset, out: Path, fmt: str) -> Dataset:
    """``ds`` written as ``fmt`` into ``out`` and read back, with the conservation checks:
    written = read back, and written + counted skips = what there was."""
    rep = C.write(ds, out, fmt, COPY)
    back = C.read(out, fmt)
    lost = sum(s.count for s in rep.skips)
    assert back.n_grasps == rep.grasps, (fmt, rep.skips)
    assert rep.grasps + lost == ds.n_grasps, (fmt, rep.skips)
    assert not back.skips, (fmt, back.skips[:3])
    return back


def _counts(ds: Dataset) -> tuple[int, int]:
    pos = sum(int(s.grasps.label.sum()) for s in ds)
    return pos, ds.n_grasps - pos


def _expect(ds: Dataset, *chain: str) -> tuple[int, int, int]:
    """(samples, positives, negatives) after writing ``ds`` through ``chain``."""
    pos, neg = _counts(ds)
    empty = sum(1 for s in ds if len(s.grasps) == 0)
    keep_empty = all(_holds(f, "EMPTY") for f in chain)
    keep_neg = all(_holds(f, "NEGATIVES") for f in chain)
    return len(ds) - (0 if keep_empty else empty), pos, neg if keep_neg else 0


def _check_pair(ds: Dataset, tmp: Path, a: str, b: str) -> None:
    da = through(ds, tmp / "a", a)
    db = through(da, tmp / "b", b)
    n, pos, neg = _expect(ds, a, b)
    assert (len(db), *_counts(db)) == (n, pos, neg), (a, b)
    assert sum(s.image is not None for s in db) == len(db), "every image found again"
    if all(_holds(f, "SCORES") for f in (a, b)):  # the scores of the grasps kept
        neg = all(_holds(f, "NEGATIVES") for f in (a, b))
        kept = [s.grasps.score[s.grasps.label | neg] for s in ds]
        want = sorted(float(v) for sc in kept for v in sc if v == v)
        got = sorted(float(v) for s in db for v in s.grasps.score if v == v)
        np.testing.assert_allclose(got, want, atol=1e-9)
    named = all(str(x) for s in ds for x in s.grasps.name)  # else writers add a default
    if named and all(_holds(f, "NAMES") for f in (a, b)):
        names = {str(x) for s in db for x in s.grasps.name}
        assert names == {str(x) for s in ds for x in s.grasps.name if s.grasps.label.any()}


@pytest.mark.parametrize("b", FORMATS)
@pytest.mark.parametrize("a", FORMATS)
def test_every_format_pair_on_a_synthetic_set(tmp_path, a, b):
    _check_pair(synthetic(tmp_path / "src"), tmp_path, a, b)


@pytest.mark.parametrize("b", FORMATS)
@pytest.mark.parametrize("a", FORMATS)
def test_every_format_pair_on_the_cornell_release(corpus, tmp_path, a, b):
    ds = C.read(corpus / "cornell-release", "cornell")
    ds = Dataset(ds.samples[:3], format=ds.format)  # 3 real samples keep the pairs fast
    _check_pair(ds, tmp_path, a, b)


# the corpus sets that have images (R-CenterNet's and the roLabelImg demos' are not there)
@pytest.mark.parametrize("b", FORMATS)
@pytest.mark.parametrize("a", FORMATS)
@pytest.mark.parametrize(
    "folder, fmt",
    [
        ("jacquard", "jacquard"),
        ("rolabelimg/HIT-UAV-voc", "rolabelimg"),
    ],
)
def test_every_format_pair_on_the_other_corpus_sets(corpus, tmp_path, folder, fmt, a, b):
    ds = C.read(corpus / folder, fmt)
    with_image = [s for s in ds.samples if s.image is not None]
    assert with_image
    _check_pair(Dataset(with_image[:3], format=ds.format), tmp_path, a, b)


def _two_splits(root: Path) -> Path:
    """A YOLO-OBB set whose stem ``a`` is in both train and val (one grasp each)."""
    line = "0 0.1 0.1 0.5 0.1 0.5 0.5 0.1 0.5\n"
    for split in ("train", "val"):
        (root / "labels" / split).mkdir(parents=True)
        (root / "labels" / split / "a.txt").write_text(line)
        write_png(root / "images" / split / "a.png", 200, 100)
    (root / "data.yaml").write_text("train: images/train\nval: images/val\nnames: [cup]\n")
    return root


def test_yolo_obb_stem_in_two_splits_writes_what_it_reads(tmp_path):
    from conftest import run

    src = _two_splits(tmp_path / "src")
    r = run("convert", src, tmp_path / "out", "--to", "yolo-obb", "-q")
    assert r.exit_code == 0, r.output
    labels = sorted(
        p.relative_to(tmp_path / "out").as_posix() for p in tmp_path.glob("out/**/*.txt")
    )
    assert labels == ["labels/train/a.txt", "labels/val/a.txt"]  # not labels/train/labels/train/a
    before, after = C.read(src, "yolo-obb"), C.read(tmp_path / "out", "yolo-obb")
    assert sorted(s.id for s in after) == sorted(s.id for s in before)
    assert after.n_grasps == before.n_grasps == 2 and not after.skips
    r = run("stats", tmp_path / "out", "-q")
    assert r.exit_code == 0 and "samples 2  grasps 2" in r.output


def test_yolo_obb_stems_that_would_meet_in_one_split_are_refused(tmp_path):
    from conftest import run

    src = _two_splits(tmp_path / "src")
    r = run("convert", src, tmp_path / "out", "--to", "yolo-obb", "--split-fraction", "0")
    assert r.exit_code == 1
    assert r.stderr.strip().splitlines() == [
        "error: samples 'labels/train/a' and 'labels/val/a' would both be written as "
        "labels/train/a.txt (give them different splits: --splits)"
    ]
    assert not (tmp_path / "out").exists()


def test_images_link_output_is_read_by_graspdatas_own_commands(tmp_path, sample_data):
    """The README's example: convert --images link, then stats finds every image."""
    import os

    from conftest import run

    src = tmp_path / "sample_data" / "jacquard"
    shutil.copytree(sample_data / "jacquard", src)
    out = tmp_path / "csv_out"
    r = run("convert", src, out, "--to", "csv", "--images", "link")
    assert r.exit_code == 0, r.output
    assert f"read {out} with --images-dir {src}" in r.stderr
    links = sorted((out / "images").iterdir())
    assert links and all(p.is_symlink() and not os.path.isabs(os.readlink(p)) for p in links)
    n = len(C.read(src))
    r = run("stats", out, "--images-dir", src, "--json")
    assert r.exit_code == 0 and json.loads(r.output)["images"]["with_image"] == n
    shutil.move(str(tmp_path / "sample_data"), str(tmp_path / "m" / "sample_data"))
    shutil.move(str(out), str(tmp_path / "m" / "csv_out"))  # moved together: links still work
    r = run(
        "stats",
        tmp_path / "m" / "csv_out",
        "--images-dir",
        tmp_path / "m" / "sample_data" / "jacquard",
        "--json",
    )
    assert json.loads(r.output)["images"]["with_image"] == n
    r = run("stats", tmp_path / "m" / "csv_out")  # without: each left out, said, with the hint
    assert "0 grasp(s)" in r.output and "--images-dir DIR allows one more folder" in r.output
