"""`graspdata augment` as a user runs it: outputs in the target format, determinism whatever -j,
counting, and bad input refused with nothing half-written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import albumentations as A
import cv2
import numpy as np
import pytest
from click.testing import CliRunner
from conftest import CORPUS, tree

from graspdata import converters
from graspdata.cli import main
from graspdata.dataset import Dataset, Sample
from graspdata.schema import GraspSet


def run(*args):
    return CliRunner().invoke(main, ["augment", *[str(a) for a in args]])


def no_leftovers(dst: Path) -> bool:
    """DST absent and no staging folder beside it."""
    return not dst.exists() and not list(dst.parent.glob(f".{dst.name}.*"))


@pytest.fixture(scope="module")
def jacquard3(tmp_path_factory) -> Path:
    """Three real Jacquard scenes (RGB, perfect depth, mask, grasps) in a private folder."""
    src = CORPUS / "jacquard" / "Samples"
    if not src.is_dir():
        pytest.skip(f"conformance corpus not found at {CORPUS}")
    obj = sorted(p for p in src.iterdir() if p.is_dir())[0]
    root = tmp_path_factory.mktemp("jq") / "src"
    shutil.copytree(obj, root / obj.name)
    assert len(list((root / obj.name).glob("*_grasps.txt"))) == 3
    return root


def small_csv(root: Path, n: int = 2, size=(200, 120)) -> Path:
    """A CSV dataset of ``n`` small synthetic PNG images with three grasps each; the first grasp
    of every sample sits at x = 150 (near the right border)."""
    rng = np.random.default_rng(0)
    samples = []
    (root / "img").mkdir(parents=True)
    for i in range(n):
        p = root / "img" / f"s{i}.png"
        cv2.imwrite(str(p), rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8))
        g = GraspSet.from_params(
            [150, 40, 60], [50, 50, 90], [30, 30, 30], [10, 10, 10], [0.0, 1.0, 2.0]
        )
        samples.append(Sample(id=f"s{i}", grasps=g, image=p, size=size))
    converters.write(
        Dataset(samples=samples, format="csv"), root, "csv", converters.WriteOptions(images="none")
    )
    return root


# -- outputs ------------------------------------------------------------------------------------
def test_jacquard_to_jacquard_with_depth_and_mask(jacquard3, tmp_path):
    dst = tmp_path / "out"
    r = run(jacquard3, dst, "--copies", 2, "--seed", 5, "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert (rep["samples_in"], rep["samples_out"], rep["copies"]) == (3, 6, 2)
    assert rep["from_format"] == rep["to_format"] == "jacquard"
    # Rectangles stay rectangles (no "non-rectangular quads" note from the writer).
    assert not any("rectangular" in n for n in rep["notes"]), rep["notes"]
    back = converters.read(dst, "jacquard")
    src = {s.id: s for s in converters.read(jacquard3, "jacquard")}
    ids = sorted(s.id for s in back)
    assert ids == sorted(f"{i}_aug{k}" for i in src for k in range(2))
    assert sum(len(s.grasps) for s in back) == rep["grasps_out"]
    assert rep["grasps_out"] + rep["dropped"] == rep["grasps_in"]
    assert rep["grasps_in"] == 2 * sum(len(s.grasps) for s in src.values())
    for s in back:
        assert s.depth is not None and s.mask is not None
        d = cv2.imread(str(s.depth), cv2.IMREAD_UNCHANGED)
        img = cv2.imread(str(s.image))
        assert d.dtype == np.float32 and d.shape == img.shape[:2] == (1024, 1024)
        # the grasps were moved: the augmented copy is not the original
        orig = src[s.id.rsplit("_aug", 1)[0]]
        assert not np.allclose(np.sort(s.grasps.x), np.sort(orig.grasps.x[: len(s.grasps)]))
    assert not list(dst.rglob(".graspdata-augment"))


def test_to_csv_and_cornell(tmp_path):
    src = small_csv(tmp_path / "src")
    for fmt in ("csv", "cornell"):
        dst = tmp_path / fmt
        r = run(src, dst, "--to", fmt, "--copies", 3, "--crop", "120", "--json")
        assert r.exit_code == 0, r.output
        rep = json.loads(r.stdout)
        assert rep["samples_out"] == 6 and rep["images"] == 6
        back = converters.read(dst, fmt)
        assert sorted(s.id for s in back) == sorted(
            f"s{i}_aug{k}" for i in range(2) for k in range(3)
        )
        for s in back:
            assert cv2.imread(str(s.image)).shape == (120, 120, 3)  # --crop 120
        assert back.n_grasps == rep["grasps_out"]


def test_text_report_and_progress(tmp_path):
    src = small_csv(tmp_path / "src", n=3)
    r = run(src, tmp_path / "out", "--copies", 1, "--progress")
    assert r.exit_code == 0, r.output
    assert "3 samples × 1 copy → 3 samples (csv)" in r.stdout
    assert "augmenting" in r.stderr


def _pixels(dst: Path) -> dict[str, np.ndarray]:
    """Every output image of a CSV output, decoded, by sample id."""
    return {s.id: cv2.imread(str(s.image), cv2.IMREAD_UNCHANGED) for s in converters.read(dst)}


def test_image_formats_and_png_level(tmp_path):
    """Lossless encodings (PNG at any level, WebP without a quality) give the same pixels as
    the default run; JPEG gives .jpg files close to them; the report's bytes are the files'."""
    src = small_csv(tmp_path / "src", size=(96, 64))
    base = ("--copies", 2, "--seed", 3, "--json")
    runs = {
        "default": (),
        "level0": ("--png-level", 0),
        "level9": ("--png-level", 9),
        "webp": ("--image-format", "webp"),
        "jpg": ("--image-format", "jpg", "--quality", 90),
    }
    reps, pix = {}, {}
    for name, extra in runs.items():
        r = run(src, tmp_path / name, *base, *extra)
        assert r.exit_code == 0, r.output
        reps[name] = json.loads(r.stdout)
        pix[name] = _pixels(tmp_path / name)
        files = list((tmp_path / name / "images").rglob("*.*"))
        assert reps[name]["image_bytes"] == sum(f.stat().st_size for f in files)
        suffix = {"webp": ".webp", "jpg": ".jpg"}.get(name, ".png")
        assert {f.suffix for f in files} == {suffix}
    for name in ("level0", "level9", "webp"):
        assert pix[name].keys() == pix["default"].keys()
        for k, ref in pix["default"].items():
            np.testing.assert_array_equal(pix[name][k], ref)
    # 4 images cropped to 64×64×3: zlib level 0 stores the rows; level 1 packs (black borders)
    assert reps["level0"]["image_bytes"] > 4 * 64 * 64 * 3 > reps["default"]["image_bytes"]
    for k, ref in pix["default"].items():
        assert pix["jpg"][k].shape == ref.shape
        diff = np.abs(pix["jpg"][k].astype(int) - ref).mean()
        assert 0 < diff < np.abs(ref[::-1].astype(int) - ref).mean()  # lossy, yet this picture
    assert reps["jpg"]["encoding"] == {"suffix": ".jpg", "quality": 90}


def test_image_format_a_format_cannot_store(jacquard3, tmp_path):
    r = run(jacquard3, tmp_path / "out", "--image-format", "jpg")
    assert r.exit_code == 2
    assert "'jacquard' format stores .png images only" in r.output
    assert no_leftovers(tmp_path / "out")
    assert run(jacquard3, tmp_path / "o2", "--png-level", 10).exit_code == 2  # 0–9


def test_image_format_that_cannot_hold_the_image(tmp_path):
    src = small_csv(tmp_path / "src", n=1)
    img = src / "img" / "s0.png"
    cv2.imwrite(str(img), np.full((120, 200, 4), 1000, np.uint16))  # 16-bit RGBA
    r = run(src, tmp_path / "out", "--image-format", "jpg")
    assert r.exit_code == 1
    assert r.output.strip() == (
        f"error: {img}: a .jpg file cannot hold a uint16 image with 4 channel(s) "
        "(.jpg holds uint8 with 1, 3) (sample 's0')"
    )
    assert no_leftovers(tmp_path / "out")


# -- determinism --------------------------------------------------------------------------------
@pytest.mark.slow
def test_same_seed_identical_files_whatever_jobs(jacquard3, tmp_path):
    outs = {}
    for name, jobs in (("j1", 1), ("j2", 2)):
        r = run(jacquard3, tmp_path / name, "--copies", 2, "--seed", 9, "-j", jobs)
        assert r.exit_code == 0, r.output
        outs[name] = tree(tmp_path / name)
    assert len(outs["j1"]) == 6 * 4  # grasps, RGB, depth, mask for each of 6 samples
    assert outs["j1"] == outs["j2"]
    r = run(jacquard3, tmp_path / "other", "--copies", 2, "--seed", 10)
    other = tree(tmp_path / "other")
    assert other.keys() == outs["j1"].keys()
    assert all(other[k] != outs["j1"][k] for k in other if k.endswith("_grasps.txt"))


# -- counting -----------------------------------------------------------------------------------
def test_grasp_pushed_out_by_translation_is_dropped_and_reported(tmp_path):
    src = small_csv(tmp_path / "src", n=2)
    pipe = tmp_path / "shift.json"
    t = A.Affine(translate_px={"x": (80, 80), "y": (0, 0)}, p=1)
    pipe.write_text(json.dumps(A.to_dict(A.Compose([t]))))
    r = run(src, tmp_path / "out", "--pipeline", pipe, "--copies", 2, "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    # 2 samples × 2 copies, each loses its grasp at x = 150 (→ 230 ≥ width 200)
    assert (rep["grasps_in"], rep["grasps_out"], rep["dropped"]) == (12, 8, 4)
    back = converters.read(tmp_path / "out", "csv")
    np.testing.assert_allclose(sorted(set(np.round(back.grasps().x, 6))), [120, 140])
    r = run(src, tmp_path / "out2", "--pipeline", pipe)  # one copy: 2 samples, 2 dropped
    assert "2 samples × 1 copy → 2 samples (csv)" in r.stdout
    assert "4 grasps, 2 dropped (centre left the image)" in r.stdout


# -- bad input ----------------------------------------------------------------------------------
def test_copies_zero(tmp_path):
    src = small_csv(tmp_path / "src")
    r = run(src, tmp_path / "out", "--copies", 0)
    assert r.exit_code == 2
    assert "--copies" in r.stderr and "0" in r.stderr
    assert no_leftovers(tmp_path / "out")


def test_refused_transform(tmp_path):
    src = small_csv(tmp_path / "src")
    pipe = tmp_path / "reflect.json"
    t = A.Rotate(limit=20, border_mode=cv2.BORDER_REFLECT_101, p=1)
    pipe.write_text(json.dumps(A.to_dict(A.Compose([A.HorizontalFlip(), t]))))
    r = run(src, tmp_path / "out", "--pipeline", pipe)
    assert r.exit_code == 2
    assert f"error: {pipe}: refused step [1] Rotate" in r.stderr
    assert "duplicate keypoints" in r.stderr
    assert no_leftovers(tmp_path / "out")


def test_pipeline_and_default_options_conflict(tmp_path):
    src = small_csv(tmp_path / "src")
    pipe = tmp_path / "p.json"
    pipe.write_text(json.dumps(A.to_dict(A.Compose([A.HorizontalFlip()]))))
    r = run(src, tmp_path / "out", "--pipeline", pipe, "--rotate", 10)
    assert r.exit_code == 2 and "--rotate" in r.stderr


def test_unreadable_image_fails_whole(tmp_path):
    src = small_csv(tmp_path / "src", n=3)
    (src / "img" / "s2.png").write_bytes(b"\x89PNG\r\n\x1a\n but then garbage")
    dst = tmp_path / "out"
    r = run(src, dst, "--copies", 2, "-j", 2)
    assert r.exit_code == 1
    assert "s2.png" in r.stderr and "cannot be decoded" in r.stderr
    assert no_leftovers(dst)


def test_missing_image(tmp_path):
    src = small_csv(tmp_path / "src", n=2)
    (src / "img" / "s1.png").unlink()
    r = run(src, tmp_path / "out")
    assert r.exit_code == 1 and "s1.png: image file not found" in r.stderr
    assert no_leftovers(tmp_path / "out")


def test_xml_output_names_its_own_folder_and_image(tmp_path):
    src = small_csv(tmp_path / "src", n=1)
    r = run(src, tmp_path / "xmlout", "--to", "labelimg2", "--copies", 1)
    assert r.exit_code == 0, r.output
    xml = (tmp_path / "xmlout" / "s0_aug0.xml").read_text()
    assert "<folder>xmlout</folder>" in xml and "<filename>s0_aug0.png</filename>" in xml
    assert (tmp_path / "xmlout" / "s0_aug0.png").is_file()


def test_image_size_disagreeing_with_annotation(tmp_path):
    """A LabelImg2 file whose <size> says 300×200 for a 200×120 image."""
    src = tmp_path / "src"
    src.mkdir()
    img = src / "a.png"
    cv2.imwrite(str(img), np.zeros((120, 200, 3), np.uint8))
    g = GraspSet.from_params([100], [60], [30], [10], [0.5])
    ds = Dataset(samples=[Sample(id="a", grasps=g, image=img, size=(300, 200))])
    converters.write(ds, src, "labelimg2", converters.WriteOptions(images="none"))
    assert "<width>300</width>" in (src / "a.xml").read_text()
    dst = tmp_path / "out"
    r = run(src, dst)
    assert r.exit_code == 1
    assert "a.png" in r.stderr and "image is 200×120 but the annotation" in r.stderr
    assert "says 300×200" in r.stderr
    assert no_leftovers(dst)


def test_existing_output_needs_overwrite(tmp_path):
    src = small_csv(tmp_path / "src")
    dst = tmp_path / "out"
    dst.mkdir()
    (dst / "keep.txt").write_text("mine")
    r = run(src, dst)
    assert r.exit_code == 2 and "--overwrite" in r.stderr
    assert (dst / "keep.txt").read_text() == "mine"
    r = run(src, dst, "--overwrite")
    assert r.exit_code == 0 and not (dst / "keep.txt").exists()


def test_output_inside_input_refused(tmp_path):
    src = small_csv(tmp_path / "src")
    r = run(src, src / "out")
    assert r.exit_code == 2 and "inside the input" in r.stderr
