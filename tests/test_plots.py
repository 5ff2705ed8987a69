"""The shared plots (graspdata.plots) and ``graspdata stats --plot DIR``: each PNG read back
(its size, not blank, one file per plot), the rose's geometry, the one-line error without
matplotlib."""

from __future__ import annotations

import sys

import cv2
import numpy as np
from conftest import run

from graspdata import plots

W, H = (round(v * plots.DPI) for v in plots.SIZE)


def decode(data: bytes) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None, "not a PNG"
    return img


def assert_plot(img: np.ndarray) -> None:
    """The figure's size, and something drawn on it: many colours, not one flat field."""
    assert img.shape == (H, W, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20
    assert img.std() > 10


def test_each_plot_is_a_png_of_the_figure_size():
    rng = np.random.default_rng(0)
    theta = rng.uniform(0, np.pi, 300)
    w, h = rng.uniform(10, 60, 300), rng.uniform(5, 25, 300)
    x, y = rng.uniform(0, 640, 300), rng.uniform(0, 480, 300)
    for data in (
        plots.theta_rose(theta),
        plots.w_vs_h(w, h),
        plots.centre_heatmap(x, y, (640, 480)),
        plots.grasps_per_image(rng.integers(0, 20, 50)),
        plots.accuracy_curve([0.25, 0.3, 0.5], [0.9, 0.8, 0.4], "IoU threshold"),
    ):
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert_plot(decode(data))


def test_rose_is_mirrored_and_clockwise():
    """All grasps at θ = 30°: on screen (y down, clockwise) the bar points down-right at 30°
    below the x axis, and its mirror up-left at 210°; nothing up-right or down-left."""
    img = decode(plots.theta_rose(np.full(50, np.radians(32.0)), bins=12)).astype(int)
    # the bar colour #3465a4 at alpha 0.8 over white, in BGR: (182, 132, 93)
    bar = (np.abs(img - np.array([182, 132, 93])) < 25).all(axis=-1)
    ys, xs = np.nonzero(bar)
    cy, cx = ys.mean(), xs.mean()  # the bars are symmetric about the rose's centre
    dx, dy = xs - cx, ys - cy
    far = np.hypot(dx, dy) > 40
    ang = np.degrees(np.arctan2(dy[far], dx[far])) % 360  # clockwise from +x on screen
    assert far.sum() > 100
    near = np.minimum(np.abs(ang - 45), np.abs(ang - 225))  # the 30°–45° bin and its mirror
    assert np.mean(near < 25) > 0.95


def test_centre_heatmap_without_a_frame_uses_the_extent():
    assert_plot(decode(plots.centre_heatmap(np.array([1.0, 50.0]), np.array([2.0, 30.0]))))


def test_empty_inputs_still_plot():
    empty = np.zeros(0)
    for data in (plots.theta_rose(empty), plots.w_vs_h(empty, empty)):
        assert decode(data).shape == (H, W, 3)
    assert decode(plots.grasps_per_image(empty)).shape == (H, W, 3)


def test_stats_plot_writes_one_png_per_plot(tmp_path, sample_data):
    out = tmp_path / "plots"
    r = run("stats", sample_data / "cornell", "--plot", out, "--json")
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == sorted(plots.DATASET_PLOTS)  # no temp files
    for name in plots.DATASET_PLOTS:
        assert_plot(decode((out / name).read_bytes()))


def test_stats_plot_without_matplotlib_is_one_line(tmp_path, sample_data, monkeypatch):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now fails
    r = run("stats", sample_data / "cornell", "--plot", tmp_path / "p")
    assert r.exit_code == 2
    last = r.output.strip().splitlines()[-1]
    assert last.startswith("error: this command needs matplotlib") and "graspdata[plots]" in last
    assert not (tmp_path / "p").exists()


def test_stats_plot_into_a_file_is_refused(tmp_path, sample_data):
    f = tmp_path / "file"
    f.write_text("x")
    r = run("stats", sample_data / "cornell", "--plot", f)
    assert r.exit_code == 2 and "is a file" in r.output
