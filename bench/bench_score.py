"""Speed of the rectangle metric: exact and raster IoU, pairwise IoU, and scoring a Cornell-sized
test split. Prints its figures; run with `python bench/bench_score.py [--quick]`.

Targets: exact IoU ≥ 150,000 pairs/s element-wise; a Cornell-sized split (180 images,
~9 ground truths each, 100 predictions per image, top-k = all) scored in < 2 s.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from graspdata import metrics, predictions
from graspdata.dataset import Dataset, Sample
from graspdata.schema import GraspSet, corners_from_params


def best_of(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def cornell_like(rng, n: int, near: np.ndarray | None = None, spread: float = 8.0) -> np.ndarray:
    """(n, 5) grasps of Cornell size (w 20-60 px, h 10-30 px) in a 640×480 image, or around
    the centres ``near``."""
    if near is None:
        x, y = rng.uniform(0, 640, n), rng.uniform(0, 480, n)
    else:
        x, y = near[:, 0] + rng.normal(0, spread, n), near[:, 1] + rng.normal(0, spread, n)
    return np.column_stack(
        [x, y, rng.uniform(20, 60, n), rng.uniform(10, 30, n), rng.uniform(0, np.pi, n)]
    )


def main(quick: bool = False) -> None:
    rng = np.random.default_rng(0)
    n = 50_000 if quick else 200_000
    a = cornell_like(rng, n)
    b = cornell_like(rng, n, near=a[:, :2])
    ca, cb = corners_from_params(*a.T), corners_from_params(*b.T)
    overlap = float((metrics.iou(ca, cb) > 0).mean())

    t = best_of(lambda: metrics.iou(ca, cb))
    print(f"exact IoU, element-wise, {n} near pairs ({overlap:.0%} overlap): {n / t:,.0f} pairs/s")
    far = corners_from_params(*cornell_like(rng, n).T)
    t = best_of(lambda: metrics.iou(ca, far))
    frac = float((metrics.iou(ca, far) > 0).mean())
    print(f"exact IoU, element-wise, {n} random pairs ({frac:.1%} overlap): {n / t:,.0f} pairs/s")

    try:
        import shapely

        k = min(n, 50_000)
        pa, pb = shapely.polygons(ca[:k]), shapely.polygons(cb[:k])

        def shp():
            inter = shapely.area(shapely.intersection(pa, pb))
            return inter / (shapely.area(pa) + shapely.area(pb) - inter)

        t = best_of(shp)
        print(
            f"  (reference: shapely 2 vectorised intersection, same near pairs: "
            f"{k / t:,.0f} pairs/s)"
        )
    except ImportError:
        pass

    m = 1000 if quick else 2000
    pm = corners_from_params(*cornell_like(rng, m).T)
    qm = corners_from_params(*cornell_like(rng, m).T)
    t = best_of(lambda: metrics.iou_matrix(pm, qm))
    nz = int((metrics.iou_matrix(pm, qm) > 0).sum())
    print(
        f"exact IoU, pairwise {m}×{m} in one 640×480 image ({nz} overlapping): "
        f"{m * m / t:,.0f} pairs/s ({t * 1e3:.0f} ms)"
    )
    # one image's worth: 100 predictions × 9 ground truths, many times
    p1 = corners_from_params(*cornell_like(rng, 100).T)
    g1 = corners_from_params(*cornell_like(rng, 9, near=p1[:9].mean(axis=1)).T)
    reps = 200
    t = best_of(lambda: [metrics.iou_matrix(p1, g1) for _ in range(reps)])
    print(f"exact IoU, pairwise 100×9 (one image), per call: {t / reps * 1e6:.0f} µs")

    k = 20_000 if quick else 50_000
    t = best_of(lambda: metrics.iou(ca[:k], cb[:k], "raster"))
    print(f"raster IoU, element-wise, {k} near pairs: {k / t:,.0f} pairs/s")
    t = best_of(lambda: metrics.iou_matrix(pm[:500], qm[:500], "raster"))
    print(f"raster IoU, pairwise 500×500: {500 * 500 / t:,.0f} pairs/s ({t * 1e3:.0f} ms)")

    # a Cornell-sized test split
    n_img, n_pred = 180, 100
    gt, preds, doc = {}, {}, {"predictions": []}
    for i in range(n_img):
        sid = f"pcd{100 + i:04d}"
        n_gt = int(rng.integers(5, 14))  # ~9 on average
        obj = rng.uniform([100, 100], [540, 380])
        g = cornell_like(rng, n_gt, near=np.tile(obj, (n_gt, 1)), spread=15)
        p = cornell_like(rng, n_pred, near=np.tile(obj, (n_pred, 1)), spread=25)
        score = rng.uniform(0, 1, n_pred)
        gt[sid] = GraspSet.from_params(*g.T)
        preds[sid] = GraspSet.from_params(*p.T, score=score)
        doc["predictions"].append(
            {
                "image": sid,
                "grasps": [
                    dict(
                        zip(
                            ("x", "y", "w", "h", "theta", "score"), map(float, (*r, s)), strict=True
                        )
                    )
                    for r, s in zip(p, score, strict=True)
                ],
            }
        )
    n_gt_total = sum(len(g) for g in gt.values())
    label = f"{n_img} images, {n_gt_total} ground truths, {n_img * n_pred} predictions, top-k = all"
    for mode in metrics.IOU_MODES:
        t = best_of(lambda mode=mode: metrics.score(gt, preds, top_k=None, iou_mode=mode))
        r = metrics.score(gt, preds, top_k=None, iou_mode=mode)
        print(
            f"score a Cornell-sized split ({label}, {mode}): {t:.3f} s (accuracy {r.accuracy:.3f})"
        )
    t = best_of(lambda: metrics.score(gt, preds, top_k=1))
    print(f"score the same split, top-1: {t * 1e3:.0f} ms")

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "preds.json"
        path.write_text(json.dumps(doc))
        ds = Dataset([Sample(k, v) for k, v in gt.items()])

        def full():
            pr = predictions.read(path)
            by_id, _ = predictions.match(pr, ds)
            return metrics.score(gt, by_id, top_k=None)

        t = best_of(full)
        print(
            f"  read the predictions JSON ({path.stat().st_size / 1e6:.1f} MB) + match + score: "
            f"{t:.3f} s"
        )


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
