"""Dataset and score plots as PNG bytes (matplotlib, Agg backend; the ``plots`` extra).

matplotlib is imported when a plot is drawn, so importing this module costs nothing. Every
function takes arrays and returns the PNG file's bytes; :func:`dataset_plots` makes the set
``graspdata stats --plot`` writes and the report embeds.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .dataset import Dataset

SIZE = (4.8, 3.6)  # inches: 480 × 360 px at DPI
DPI = 100
BLUE = "#3465a4"


def _figure(polar: bool = False):
    import matplotlib

    matplotlib.use("Agg")  # no display; selecting it before pyplot is imported is enough
    from matplotlib.figure import Figure

    fig = Figure(figsize=SIZE, dpi=DPI)
    ax = fig.add_subplot(projection="polar" if polar else None)
    return fig, ax


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def theta_rose(theta: np.ndarray, bins: int = 24) -> bytes:
    """θ (radians in [0, π)) as a rose: bars over the half circle, drawn as the image shows
    angles (0 to the right, clockwise on screen), mirrored through the centre since θ and
    θ + π are one grasp."""
    t = np.mod(np.asarray(theta, np.float64), np.pi)
    t = t[np.isfinite(t)]
    counts, edges = np.histogram(t, bins=bins, range=(0.0, np.pi))
    fig, ax = _figure(polar=True)
    width = np.pi / bins
    for offset in (0.0, np.pi):
        ax.bar(edges[:-1] + offset, counts, width=width, align="edge", color=BLUE, alpha=0.8)
    ax.set_theta_direction(-1)  # clockwise, as θ turns on screen (y down)
    ax.set_theta_zero_location("E")
    ax.set_title(f"θ ({t.size} grasps)")
    return _png(fig)


def w_vs_h(w: np.ndarray, h: np.ndarray) -> bytes:
    """Opening w against jaw size h, one point per grasp (a 2-D histogram beyond 5,000)."""
    w, h = np.asarray(w, np.float64), np.asarray(h, np.float64)
    ok = np.isfinite(w) & np.isfinite(h)
    fig, ax = _figure()
    if ok.sum() > 5000:
        ax.hist2d(w[ok], h[ok], bins=60, cmap="Blues", cmin=1)
    else:
        ax.scatter(w[ok], h[ok], s=8, color=BLUE, alpha=0.5, linewidths=0)
    ax.set_xlabel("w: opening (px)")
    ax.set_ylabel("h: jaw (px)")
    ax.set_title(f"w against h ({int(ok.sum())} grasps)")
    return _png(fig)


def centre_heatmap(x: np.ndarray, y: np.ndarray, frame: tuple[int, int] | None = None) -> bytes:
    """Grasp centres counted over the image frame (width, height; None: the centres' extent),
    y down as in the image."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if frame is None:
        frame = (int(np.ceil(x.max())) + 1, int(np.ceil(y.max())) + 1) if x.size else (1, 1)
    w, h = frame
    nx = 48
    ny = max(1, round(nx * h / w))
    counts, _, _ = np.histogram2d(x, y, bins=(nx, ny), range=((0, w), (0, h)))
    fig, ax = _figure()
    im = ax.imshow(counts.T, extent=(0, w, h, 0), cmap="viridis", aspect="equal")
    fig.colorbar(im, ax=ax, label="grasps")
    ax.set_title(f"grasp centres over the {w}×{h} frame")
    return _png(fig)


def grasps_per_image(counts: np.ndarray) -> bytes:
    """How many images have 0, 1, 2, ... grasps."""
    c = np.asarray(counts, np.int64)
    fig, ax = _figure()
    if c.size:
        top = int(c.max())
        step = max(1, -(-(top + 1) // 40))  # at most ~40 bars
        hist, edges = np.histogram(c, bins=np.arange(0, top + step + 1, step))
        ax.bar(edges[:-1], hist, width=step * 0.9, align="edge", color=BLUE)
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("grasps in the image")
    ax.set_ylabel("images")
    ax.set_title(f"grasps per image ({c.size} images)")
    return _png(fig)


def accuracy_curve(thresholds: Sequence[float], accuracy: Sequence[float], xlabel: str) -> bytes:
    """Accuracy (0–1) against a threshold; ``xlabel`` names it."""
    fig, ax = _figure()
    ax.plot(list(thresholds), [100 * a for a in accuracy], "o-", color=BLUE)
    ax.set_ylim(0, 100)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("accuracy (%)")
    ax.grid(alpha=0.3)
    ax.set_title(f"accuracy against the {xlabel.split(' (')[0]}")
    return _png(fig)


def frame_of(ds: Dataset) -> tuple[int, int] | None:
    """The most common image size of ``ds`` (width, height), None where no sample has one."""
    from collections import Counter

    sizes = Counter(s.size for s in ds.samples if s.size)
    return sizes.most_common(1)[0][0] if sizes else None


#: file name → what the plot shows, in the order dataset_plots makes them
DATASET_PLOTS = {
    "theta_rose.png": "θ distribution (rose)",
    "w_vs_h.png": "w against h",
    "centres.png": "grasp centres over the image frame",
    "grasps_per_image.png": "grasps per image",
}


def dataset_plots(ds: Dataset) -> dict[str, bytes]:
    """The plots of DATASET_PLOTS for ``ds``: file name → PNG bytes."""
    g = ds.grasps()
    per = np.array([len(s.grasps) for s in ds.samples], np.int64)
    return {
        "theta_rose.png": theta_rose(g.theta),
        "w_vs_h.png": w_vs_h(g.w, g.h),
        "centres.png": centre_heatmap(g.x, g.y, frame_of(ds)),
        "grasps_per_image.png": grasps_per_image(per),
    }


def write_plots(plots: dict[str, bytes], folder: Path) -> list[Path]:
    """Write each PNG into ``folder`` (made if needed) atomically; the paths written."""
    from .outputs import atomic_write_bytes

    folder = Path(folder)
    out = []
    for name, data in plots.items():
        atomic_write_bytes(folder / name, data)
        out.append(folder / name)
    return out
