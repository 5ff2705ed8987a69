"""The jobs layer (graspdata.jobs) as a library: options in, progress out, a report whose
to_dict() is what the command prints with --json; library messages name options, and the CLI
turns them into its flags."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from graspdata import converters, predictions
from graspdata.cli import main
from graspdata.cli.common import flag_text
from graspdata.errors import DataError, UsageError
from graspdata.jobs.convert import ConvertOptions, StrictFailure, convert
from graspdata.jobs.depth import DepthOptions, depth
from graspdata.jobs.predict import inputs, need_depth
from graspdata.jobs.synth import SynthOptions, synth
from graspdata.outputs import staged_dir
from graspdata.pose import OUTSIDE, Intrinsics, grasp_poses
from graspdata.schema import GraspSet


def calls():
    """A progress callback that records its calls."""
    seen: list[tuple[int, int]] = []
    return seen, lambda done, total: seen.append((done, total))


@pytest.mark.parametrize(
    "library, cli",
    [
        (
            "dst is not empty (use `overwrite=True` to replace it)",
            "dst is not empty (use --overwrite to replace it)",
        ),
        ("(read it with `angle_unit='deg'`)", "(read it with --angle-unit deg)"),
        ("give `default_jaw=RATIO` for h", "give --default-jaw RATIO for h"),
        ("`fold` must be in 0..4 and `folds` ≥ 2", "--fold must be in 0..4 and --folds ≥ 2"),
        ("`extrinsics` needs `intrinsics`", "--extrinsics needs --intrinsics"),
        # not an option of the CLI's table, or not a keyword: left as written
        ("write it with `A.to_dict`", "write it with `A.to_dict`"),
        ("a `colour=True` image", "a `colour=True` image"),
        ("a path with one ` backtick", "a path with one ` backtick"),
    ],
)
def test_flag_text(library, cli):
    assert flag_text(library) == cli


def test_library_errors_name_options_the_cli_its_flags(tmp_path, sample_data):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(UsageError) as e, staged_dir(tmp_path / "full"):
        pass
    assert "--" not in str(e.value) and "`overwrite=True`" in str(e.value)
    r = CliRunner().invoke(
        main, ["convert", str(sample_data / "cornell"), str(tmp_path / "full"), "--to", "csv"]
    )
    full = tmp_path / "full"
    assert r.exit_code == 2
    assert r.stderr == f"error: output folder {full} is not empty (use --overwrite to replace it)\n"

    gt = converters.read(sample_data / "cornell")
    entry = predictions.Entry("nosuch", GraspSet.empty(), "entry 0")
    with pytest.raises(DataError) as e:
        predictions.match(predictions.Predictions([entry], tmp_path / "p.json"), gt)
    assert "--" not in str(e.value) and str(e.value).endswith(
        "use `ignore_unknown=True` to only warn"
    )


def test_convert_job_report_is_what_the_cli_prints(sample_data, tmp_path):
    seen, progress = calls()
    opts = ConvertOptions(sample_data / "labelimg2", tmp_path / "a", "cornell")
    rep = convert(opts, progress)
    n = len(list((sample_data / "labelimg2").rglob("*.xml")))  # one call per file read
    assert seen == [(i, n) for i in range(1, n + 1)]
    assert rep.written and rep.samples == 12
    assert converters.read(tmp_path / "a", "cornell").n_grasps == rep.grasps_written
    r = CliRunner().invoke(
        main,
        ["convert", str(sample_data / "labelimg2"), str(tmp_path / "b"), "--to", "cornell"]
        + ["--json"],
    )
    assert r.exit_code == 0
    assert json.loads(r.stdout) == {**rep.to_dict(), "dst": str(tmp_path / "b")}


def test_convert_strict_failure_carries_the_report(sample_data, tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(sample_data / "cornell" / "pcd0000r.png", src)
    lines = (sample_data / "cornell" / "pcd0000cpos.txt").read_text().splitlines()
    n = len(lines) // 4
    (src / "pcd0000cpos.txt").write_text("\n".join(lines + ["NaN NaN"] * 4) + "\n")
    opts = ConvertOptions(src, tmp_path / "out", "csv", strict=True)
    with pytest.raises(StrictFailure) as e:
        convert(opts)
    rep = e.value.report
    assert not rep.written and rep.skipped == 1 and rep.grasps_read == n
    assert rep.to_dict()["files_written"] == 0 and not (tmp_path / "out").exists()
    assert "--" not in str(e.value) and "--strict" in flag_text(str(e.value))


def test_synth_job_progress_and_report(tmp_path):
    seen, progress = calls()
    opts = SynthOptions(str(tmp_path / "s"), n=3, size=(64, 48), fmt="csv")  # str: a Path
    assert opts.out == tmp_path / "s"
    rep = synth(opts, progress)
    assert seen == [(1, 3), (2, 3), (3, 3)]
    ds = converters.read(tmp_path / "s", "csv")
    assert (rep.samples, rep.grasps_written) == (len(ds), ds.n_grasps) == (3, rep.grasps)
    assert rep.to_dict()["not_written"] == 0 and rep.to_dict()["size"] == [64, 48]


def test_depth_job(sample_data, tmp_path):
    seen, progress = calls()
    opts = DepthOptions(sample_data / "cornell_cloud", tmp_path / "d")
    rep = depth(opts, progress)
    assert rep.written == [str(tmp_path / "d" / "pcd0000d.tiff")] and seen == [(1, 1)]
    with pytest.raises(UsageError, match="use `overwrite=True` to replace it"):
        depth(opts)


def test_predict_inputs(sample_data):
    items = inputs(sample_data / "labelimg2", "images")
    assert [sid for sid, _, _ in items] == [f"pcd{i:04d}.png" for i in range(12)]
    items = inputs(sample_data / "cornell", None)  # detected as a dataset: sample ids
    assert [sid for sid, _, _ in items] == [f"pcd{i:04d}" for i in range(12)]
    with pytest.raises(DataError, match="sample 'pcd0000' has no depth file .12 of 12"):
        need_depth(items, sample_data / "cornell", "poses need")


def test_predictions_write_read_round_trip(tmp_path):
    a = GraspSet.from_params([10.5, 40], [20, 30], [8, 12], [4, 5], [0.25, 3.0], score=[0.9, 0.4])
    b = GraspSet.from_params([5], [6], [7], [3], [1.0], score=[0.5])
    predictions.write(tmp_path / "p.json", {"img a": a, "b": b})
    got = predictions.read_json(tmp_path / "p.json")
    assert [e.image for e in got.entries] == ["img a", "b"]
    for e, want in zip(got.entries, (a, b), strict=True):
        for f in ("x", "y", "w", "h", "theta", "score"):
            np.testing.assert_allclose(getattr(e.grasps, f), getattr(want, f), atol=1e-12)


def test_predictions_write_poses(tmp_path):
    # one grasp on a flat 0.5 m plane, one far outside the 40×30 depth image
    g = GraspSet.from_params([20, 500], [15, 500], [6, 6], [3, 3], [0.0, 0.0], score=[0.8, 0.7])
    K = Intrinsics(fx=100, fy=100, cx=20, cy=15)
    poses = {"s": grasp_poses(g, np.full((30, 40), 0.5, np.float32), K)}
    predictions.write(tmp_path / "p.json", {"s": g}, poses, "camera")
    doc = json.loads((tmp_path / "p.json").read_text())
    first, second = (row["pose"] for row in doc["predictions"][0]["grasps"])
    assert second is None and doc["meta"]["pose"] == {
        "frame": "camera",
        "without_pose": {OUTSIDE: 1},
    }
    # the centre is on the optical axis: position (0, 0, z); opening 6 px at 100 px/m · 0.5 m
    np.testing.assert_allclose(first["position"], [0, 0, 0.5], atol=1e-9)
    assert math.isclose(first["width"], 6 * 0.5 / 100)
    assert len(predictions.read_json(tmp_path / "p.json").entries) == 1  # poses are ignored


def test_augment_job_progress(sample_data, tmp_path):
    from graspdata.augment import DefaultPipeline
    from graspdata.jobs.augment import AugmentOptions, augment, augment_dataset

    seen, progress = calls()
    opts = AugmentOptions(sample_data / "jacquard", tmp_path / "a", DefaultPipeline(), seed=3)
    rep = augment(opts, progress)
    assert seen == [(0, 4), (1, 4), (2, 4), (3, 4), (4, 4)]
    assert rep.samples_out == 4 and rep.to_dict()["to_format"] == "jacquard"
    ds = converters.read(sample_data / "jacquard")
    with pytest.raises(UsageError, match="^copies must be at least 1, got 0$"):
        augment_dataset(ds, tmp_path / "b", DefaultPipeline(), copies=0)
