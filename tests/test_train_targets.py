"""Targets, loss and decoding without a network: hand-computed values and the round trip
grasps → letterbox → targets → decode → inverse letterbox → the same grasps."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from graspdata.schema import GraspSet  # noqa: E402
from graspdata.train.data import Letterbox  # noqa: E402
from graspdata.train.decode import decode  # noqa: E402
from graspdata.train.loss import focal_loss, reg_l1  # noqa: E402
from graspdata.train.targets import TargetConfig, build_targets, gaussian_radius  # noqa: E402

torch.set_num_threads(1)


def test_single_grasp_targets_by_hand():
    g = GraspSet.from_params(10.0, 6.0, 20.0, 8.0, 0.3)
    t = build_targets(g, (8, 8), TargetConfig(stride=4, max_objects=4))
    # centre /4 = (2.5, 1.5): cell (2, 1), flat index 1·8 + 2 = 10, offset (0.5, 0.5)
    assert t["ind"][0] == 10 and t["mask"].tolist() == [1, 0, 0, 0]
    assert np.allclose(t["off"][0], [0.5, 0.5])
    assert np.allclose(t["size"][0], [5.0, 2.0])  # 20/4, 8/4
    assert np.isclose(t["angle"][0, 0], 0.3)
    assert t["hm"][0, 1, 2] == 1.0 and t["hm"].max() == 1.0
    # radius 1 (the minimum), σ = 3/6 = 0.5: a side neighbour gets exp(−1/(2·0.25)) = e^−2
    assert np.isclose(t["hm"][0, 1, 3], math.exp(-2))
    assert t["hm"][0, 1, 4] == 0.0  # outside the radius


def test_sincos_angle_target():
    g = GraspSet.from_params(10.0, 6.0, 20.0, 8.0, 3.0)
    t = build_targets(g, (8, 8), TargetConfig(angle_encoding="sincos", max_objects=2))
    assert np.allclose(t["angle"][0], [math.cos(6.0), math.sin(6.0)], atol=1e-6)


def test_negatives_outside_and_duplicates_are_not_targets():
    g = GraspSet.from_params(
        [10, 11, 50, 20, -3],
        [6, 6.5, 6, 20, 5],
        [20, 20, 20, 20, 20],
        [8, 4, 8, 8, 8],
        0.0,
        label=[True, True, True, False, True],
    )
    t = build_targets(g, (8, 8), TargetConfig(max_objects=8))
    # grasp 1 shares cell (2, 1) with grasp 0 (first kept), x = 50 is beyond 32 px, grasp 3
    # is negative, x = −3 is left of the map: only grasp 0 remains.
    assert t["mask"].sum() == 1 and np.allclose(t["size"][0], [5, 2])


def test_gaussian_radius_is_the_binding_iou_case():
    # w = h = 10, o = 0.7: shrink case 4r² − 40r + 30 = 0 → r = (40 − √1120)/8 = 0.8167;
    # diagonal shift (20 − √329.41)/2 = 0.925 and growth (−28 + √1120)/5.6 = 0.976 are larger.
    assert np.isclose(gaussian_radius(10.0, 10.0, 0.7), (40 - math.sqrt(1120)) / 8)
    rng = np.random.default_rng(1)
    w, h = rng.uniform(2, 60, 50), rng.uniform(2, 60, 50)
    r = gaussian_radius(w, h, 0.7)
    iou_shrink = (w - 2 * r) * (h - 2 * r) / (w * h)
    iou_grow = w * h / ((w + 2 * r) * (h + 2 * r))
    inter = (w - r) * (h - r)
    iou_shift = inter / (2 * w * h - inter)
    # every case keeps IoU ≥ 0.7 at r, and one of them is exactly at 0.7
    lows = np.stack([iou_shrink, iou_grow, iou_shift])
    assert (lows >= 0.7 - 1e-9).all() and np.allclose(lows.min(axis=0), 0.7)


def test_focal_loss_by_hand_and_no_saturation():
    gt = torch.tensor([[[[1.0, 0.0], [0.0, 0.0]]]])
    # p = 0.5 everywhere: positive (1−p)²·ln2 = 0.25 ln2, each negative 1⁴·p²·ln2 = 0.25 ln2;
    # four terms / one peak = ln 2
    assert torch.isclose(focal_loss(torch.zeros(1, 1, 2, 2), gt), torch.tensor(math.log(2)))
    # saturated negatives (logit 30): finite loss and a gradient, unlike clamp(sigmoid, 1e-4)
    x = torch.full((1, 1, 2, 2), 30.0, requires_grad=True)
    loss = focal_loss(x, gt)
    loss.backward()
    # d/dx [p²·softplus(x)] → 1 as x → ∞ (clamped: exactly 0)
    assert torch.isfinite(loss) and x.grad[0, 0, 1, 1] > 0.9


def test_reg_l1_uses_only_masked_entries():
    pred = torch.arange(8.0).view(1, 2, 2, 2)  # channel 0: 0..3, channel 1: 4..7
    ind = torch.tensor([[3, 0]])
    mask = torch.tensor([[1.0, 0.0]])
    target = torch.tensor([[[1.0, 1.0], [9.0, 9.0]]])
    # entry 0 at flat 3: pred (3, 7) vs (1, 1): |2| + |6| = 8 over 2 values = 4
    assert torch.isclose(reg_l1(pred, ind, mask, target), torch.tensor(4.0), atol=1e-3)


def test_decode_peaks_topk_threshold():
    hm = torch.full((1, 1, 6, 6), -10.0)
    hm[0, 0, 1, 1] = 3.0
    hm[0, 0, 1, 2] = 2.0  # neighbour of a higher peak: suppressed by the 3×3 max-pool
    hm[0, 0, 4, 4] = 1.0
    hm[0, 0, 4, 0] = -1.0  # a peak below the threshold
    out = {
        "hm": hm,
        "off": torch.zeros(1, 2, 6, 6),
        "size": torch.ones(1, 2, 6, 6),
        "angle": torch.full((1, 1, 6, 6), 4.0),
    }
    rows = decode(out, "theta", k=10, threshold=0.5, stride=4)[0]
    assert rows.shape == (2, 6)
    # cell (1, 1) → (4, 4) px; cell (4, 4) → (16, 16); size 1·4; θ = 4 − π
    assert rows[:, :2].tolist() == [[4.0, 4.0], [16.0, 16.0]]
    assert torch.allclose(rows[:, 4], torch.tensor(4.0 - math.pi))
    assert torch.allclose(rows[:, 5], torch.sigmoid(torch.tensor([3.0, 1.0])))


def _fake_outputs(t: dict, angle_channels: int) -> dict:
    """Network outputs that reproduce the targets exactly at the peaks."""
    hm = torch.from_numpy(t["hm"])[None].clamp(1e-6, 1 - 1e-6)
    H, W = hm.shape[2:]
    out = {"hm": torch.logit(hm)}
    n = int(t["mask"].sum())
    ind = torch.from_numpy(t["ind"][:n])
    for key, c in (("off", 2), ("size", 2), ("angle", angle_channels)):
        m = torch.zeros(1, c, H * W)
        m[0, :, ind] = torch.from_numpy(t[key][:n]).T
        out[key] = m.view(1, c, H, W)
    return out


@pytest.mark.parametrize("encoding", ["theta", "sincos"])
def test_encode_decode_round_trip_through_letterbox(encoding):
    rng = np.random.default_rng(7)
    src_w, src_h, size, stride = 640, 480, 128, 4
    lb = Letterbox.fit(src_w, src_h, size)  # s = 0.2, 128×96 placed at (0, 16)
    assert lb.new == (128, 96) and lb.pad == (0, 16)
    # 30 centres in distinct output cells: cells of a 32×32 map inside the 96-px-high band
    cells = rng.choice(32 * 24, 30, replace=False)
    cx, cy = cells % 32, cells // 32 + 4
    net_x = (cx + rng.uniform(0.05, 0.95, 30)) * stride
    net_y = (cy + rng.uniform(0.05, 0.95, 30)) * stride
    orig_xy = lb.points_inverse(np.stack([net_x, net_y], axis=1))
    gt = GraspSet.from_params(
        orig_xy[:, 0],
        orig_xy[:, 1],
        rng.uniform(30, 150, 30),
        rng.uniform(10, 60, 30),
        rng.uniform(0, math.pi, 30),
    )
    cfg = TargetConfig(stride=stride, max_objects=64, angle_encoding=encoding)
    t = build_targets(lb.forward(gt), (size // stride, size // stride), cfg)
    assert t["mask"].sum() == 30
    rows = decode(
        _fake_outputs(t, 1 if encoding == "theta" else 2),
        encoding,
        k=100,
        threshold=0.99,
        stride=stride,
    )[0]
    back = lb.inverse(rows.numpy())
    assert len(back) == 30
    # pair each decoded grasp with the nearest ground-truth centre
    d = np.hypot(back.x[:, None] - gt.x[None], back.y[:, None] - gt.y[None])
    j = d.argmin(axis=1)
    assert sorted(j.tolist()) == list(range(30))
    assert d[np.arange(30), j].max() < 0.5  # px, original image
    dth = np.abs(back.theta - gt.theta[j])
    assert np.degrees(np.minimum(dth, math.pi - dth)).max() < 1.0
    assert np.abs(back.w - gt.w[j]).max() < 1.0 and np.abs(back.h - gt.h[j]).max() < 1.0
    assert np.allclose(back.score, 1.0, atol=1e-5)


def test_letterbox_maps_pixel_centres_like_cv2_resize():
    img = np.zeros((40, 80, 3), np.uint8)
    img[9:11, 29:31] = 255  # a 2×2 blob (pixels 29–30, 9–10) centred at (29.5, 9.5)
    lb = Letterbox.fit(80, 40, 40)
    assert (lb.new, lb.pad) == ((40, 20), (0, 10))  # s = 0.5, 40×20 at (0, 10)
    # the blob's centre after cv2.resize itself, shifted by the top padding
    small = cv2.resize(img, (40, 20), interpolation=cv2.INTER_AREA)[..., 0].astype(float)
    ys, xs = np.nonzero(small)
    w = small[ys, xs]
    centre = np.array([(xs * w).sum() / w.sum(), (ys * w).sum() / w.sum() + 10])
    # (29.5 + ½)·0.5 − ½ = 14.5, (9.5 + ½)·0.5 − ½ + 10 = 14.5 (x·s would give 14.75)
    assert np.allclose(centre, [14.5, 14.5], atol=0.05)
    assert np.allclose(lb.points(np.array([29.5, 9.5])), centre, atol=0.05)
    # the letterboxed image: that resize on a canvas of round(255 · ImageNet mean)
    expect = np.empty((40, 40, 3), np.uint8)
    expect[:] = (124, 116, 104)
    expect[10:30] = cv2.resize(img, (40, 20), interpolation=cv2.INTER_AREA)
    assert np.array_equal(lb.image(img), expect)


def test_gaussian_regression_targets_by_hand():
    """One grasp of 8×4 px at (22, 22), stride 4: centre cell (5, 5); its radius floors to 1
    (CornerNet's radius of a 2×1 cell box is < 1), so σ = 0.5 and the 3×3 window holds
    exp(−d²/2σ²): 1 at the centre, e^−2 beside it, e^−4 at the corners; size and angle there,
    nothing elsewhere."""
    g = GraspSet.from_params(np.array([22.0]), np.array([22.0]), np.array([8.0]), np.array([4.0]),
                             np.array([0.4]))  # fmt: skip
    t = build_targets(
        g, (16, 16), TargetConfig(4, 8, angle_encoding="sincos", regression="gaussian")
    )
    w = t["reg_w"][0]
    win = np.exp(-np.array([[2, 1, 2], [1, 0, 1], [2, 1, 2]]) / (2 * 0.5**2))
    np.testing.assert_allclose(w[4:7, 4:7], win, rtol=1e-6)
    assert w.sum() == pytest.approx(win.sum(), rel=1e-6)
    np.testing.assert_allclose(
        t["size_map"][:, 4:7, 4:7], np.broadcast_to([[[2.0]], [[1.0]]], (2, 3, 3))
    )
    np.testing.assert_allclose(t["angle_map"][:, 5, 4], [math.cos(0.8), math.sin(0.8)], rtol=1e-6)
    assert not t["size_map"][:, w == 0].any() and not t["angle_map"][:, w == 0].any()


def test_gaussian_regression_cells_go_to_the_higher_gaussian():
    """Two grasps two cells apart: a cell between them belongs to the one whose Gaussian is
    higher there (the larger grasp, wider σ), and carries its size."""
    g = GraspSet.from_params(np.array([18.0, 26.0]), np.array([18.0, 18.0]), np.array([40.0, 8.0]),
                             np.array([40.0, 4.0]), np.array([0.0, 1.0]))  # fmt: skip
    t = build_targets(g, (16, 16), TargetConfig(4, 8, regression="gaussian"))
    # cell (5, 4): one cell from the small grasp's centre (6, 4), one from the large one's
    # (4, 4); the large grasp's σ is wider, so its value is higher and it owns the cell
    assert t["size_map"][:, 4, 5].tolist() == [10.0, 10.0]
    assert t["size_map"][:, 4, 6].tolist() == [2.0, 1.0]  # the small grasp's own centre


def test_dense_l1_with_centre_weights_is_reg_l1():
    """With weight 1 at the centre cells and 0 elsewhere the dense L1 is the centre-cell L1."""
    from graspdata.train.loss import dense_l1

    gen = torch.Generator().manual_seed(0)
    pred = torch.randn(2, 2, 8, 8, generator=gen)
    target = torch.randn(2, 2, 8, 8, generator=gen)
    ind = torch.tensor([[3, 17, 0], [40, 63, 0]])
    mask = torch.tensor([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    weight = torch.zeros(2, 1, 64)
    for b in range(2):
        weight[b, 0, ind[b, :2]] = 1
    gathered = target.reshape(2, 2, 64).gather(2, ind[:, None].expand(2, 2, 3)).transpose(1, 2)
    a = dense_l1(pred, target, weight.reshape(2, 1, 8, 8))
    b = reg_l1(pred, ind, mask, gathered)
    assert a.item() == pytest.approx(b.item(), rel=1e-3)  # both add 1e-4 to the count
