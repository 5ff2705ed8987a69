"""Short text and HTML (notebook) views of grasp sets, samples and datasets: a line of counts
instead of every array, and a small escaped table of the first rows."""

from __future__ import annotations

import html
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .dataset import Dataset, Sample
    from .schema import GraspSet

ROWS = 8  # rows an HTML table shows before "… N more"


def _names(values, most: int = 3) -> str:
    distinct = [str(v) for v in dict.fromkeys(values) if str(v)]
    shown = ", ".join(repr(v) for v in distinct[:most])
    return shown + (f", … ({len(distinct)} names)" if len(distinct) > most else "")


def grasps_summary(g: GraspSet) -> str:
    """ "5 grasps (3 positive, 2 negative), scores 0.12–0.93, names 'cup', data: difficult"."""
    n = len(g)
    if not n:
        return "0 grasps"
    pos = int(g.label.sum())
    parts = [f"{n} grasp{'s' * (n != 1)} ({pos} positive, {n - pos} negative)"]
    sc = g.score[np.isfinite(g.score)]
    if sc.size:
        parts.append(f"scores {sc.min():.3g}–{sc.max():.3g}")
    names = _names(g.name)
    if names:
        parts.append(f"names {names}")
    if g.data:
        parts.append("data: " + ", ".join(g.data))
    return ", ".join(parts)


def grasps_repr(g: GraspSet) -> str:
    return f"GraspSet({grasps_summary(g)})"


def sample_repr(s: Sample) -> str:
    parts = [repr(s.id), grasps_summary(s.grasps)]
    for key in ("image", "depth", "mask"):
        p = getattr(s, key)
        if p is not None:
            parts.append(f"{key}={str(p)!r}")
    if s.size is not None:
        parts.append(f"size={s.size[0]}×{s.size[1]}")
    return f"Sample({', '.join(parts)})"


def dataset_repr(ds: Dataset) -> str:
    ids = [s.id for s in ds.samples]
    shown = ", ".join(repr(i) for i in ids[:3]) + (", …" if len(ids) > 3 else "")
    parts = [
        f"{len(ds)} samples" + (f" ({shown})" if ids else ""),
        f"{ds.n_grasps} grasps",
        f"{len(ds.skips)} skipped records",
    ]
    if ds.format:
        parts.insert(0, repr(ds.format))
    if ds.root is not None:
        parts.append(f"root={str(ds.root)!r}")
    return f"Dataset({', '.join(parts)})"


def _table(header: list[str], rows: list[list], total: int) -> str:
    e = html.escape
    head = "".join(f"<th>{e(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    more = f"<p>… {total - len(rows)} more</p>" if total > len(rows) else ""
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>{more}"


def grasps_html(g: GraspSet, title: str | None = None) -> str:
    k = min(len(g), ROWS)
    rows = [
        [
            f"{g.x[i]:.1f}",
            f"{g.y[i]:.1f}",
            f"{g.w[i]:.1f}",
            f"{g.h[i]:.1f}",
            f"{g.theta[i]:.3f}",
            "positive" if g.label[i] else "negative",
            g.name[i],
            "" if np.isnan(g.score[i]) else f"{g.score[i]:.3g}",
        ]
        for i in range(k)
    ]
    cap = html.escape(title or grasps_repr(g))
    header = ["x", "y", "w", "h", "θ", "label", "name", "score"]
    return f"<p>{cap}</p>" + _table(header, rows, len(g))


def sample_html(s: Sample) -> str:
    return grasps_html(s.grasps, sample_repr(s))


def dataset_html(ds: Dataset) -> str:
    rows = [
        [s.id, len(s.grasps), int(s.grasps.label.sum()), "" if s.image is None else s.image]
        for s in ds.samples[:ROWS]
    ]
    table = _table(["id", "grasps", "positive", "image"], rows, len(ds))
    return f"<p>{html.escape(dataset_repr(ds))}</p>" + table
