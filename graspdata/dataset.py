"""Samples (an image, its depth and its grasps) and datasets of them, with a pandas view."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .errors import Skip
from .schema import GraspSet

CORNER_COLUMNS = [f"{a}{i}" for i in range(4) for a in ("x", "y")]
GRASP_COLUMNS = ["sample", "image", "x", "y", "w", "h", "theta", "label", "name", "score"]


@dataclass(frozen=True, eq=False)
class Sample:
    """One annotated image. Paths are absolute or relative to the current directory; any may be
    None where the dataset has no such file. ``size`` is (width, height) where the annotation
    states it (XML ``<size>``) or the format fixes it, else None. ``meta`` keeps format details
    a writer of the same format may reuse (XML folder, path, ...)."""

    id: str
    grasps: GraspSet
    image: Path | None = None
    depth: Path | None = None
    mask: Path | None = None
    annotation: Path | None = None
    size: tuple[int, int] | None = None
    meta: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        from .display import sample_repr

        return sample_repr(self)

    def _repr_html_(self) -> str:
        from .display import sample_html

        return sample_html(self)


@dataclass(eq=False)
class Dataset:
    """Samples in reading order, and every record the reader skipped."""

    samples: list[Sample] = field(default_factory=list)
    skips: list[Skip] = field(default_factory=list)
    format: str = ""
    root: Path | None = None

    def __len__(self) -> int:
        return len(self.samples)

    def __repr__(self) -> str:
        from .display import dataset_repr

        return dataset_repr(self)

    def _repr_html_(self) -> str:
        from .display import dataset_html

        return dataset_html(self)

    def __iter__(self) -> Iterator[Sample]:
        return iter(self.samples)

    def __getitem__(self, key: int | str) -> Sample:
        """``ds[3]``: the fourth sample; ``ds["pcd0100"]``: the sample with that id
        (KeyError if none)."""
        if isinstance(key, str):
            for s in self.samples:
                if s.id == key:
                    return s
            raise KeyError(f"no sample {key!r} in this dataset ({len(self)} samples)")
        return self.samples[key]

    def filter(self, pred: Callable[[Sample], bool]) -> Dataset:
        """The samples for which ``pred(sample)`` is true, in order (skips, format and root
        kept)."""
        return replace(self, samples=[s for s in self.samples if pred(s)])

    def subset(self, ids: Iterable[str]) -> Dataset:
        """The samples with these ids, in the order given; KeyError for an unknown id."""
        by_id = {s.id: s for s in self.samples}
        missing = [i for i in ids if i not in by_id]
        if missing:
            raise KeyError(f"no sample {missing[0]!r} in this dataset ({len(self)} samples)")
        return replace(self, samples=[by_id[i] for i in ids])

    @property
    def n_grasps(self) -> int:
        return sum(len(s.grasps) for s in self.samples)

    @property
    def n_skipped(self) -> int:
        return sum(s.count for s in self.skips)

    def grasps(self) -> GraspSet:
        """All grasps in one set, ``sample`` column filled with each grasp's sample id."""
        return GraspSet.concat(
            s.grasps.replace(sample=np.full(len(s.grasps), s.id, dtype=object))
            for s in self.samples
        )

    def to_dataframe(self):
        """One row a grasp: GRASP_COLUMNS then the 8 kept-corner values (x0, y0, ... y3);
        ``label`` is a bool (True = positive). Samples without grasps have no row."""
        import pandas as pd

        g = self.grasps()
        images = (
            np.concatenate(
                [
                    np.full(len(s.grasps), "" if s.image is None else str(s.image), dtype=object)
                    for s in self.samples
                ]
            )
            if self.samples
            else np.zeros(0, dtype=object)
        )
        cols = {
            "sample": g.sample,
            "image": images,
            "x": g.x,
            "y": g.y,
            "w": g.w,
            "h": g.h,
            "theta": g.theta,
            "label": g.label,
            "name": g.name,
            "score": g.score,
        }
        corners = g.corners.reshape(-1, 8)
        for j, c in enumerate(CORNER_COLUMNS):
            cols[c] = corners[:, j]
        return pd.DataFrame(cols)

    @classmethod
    def from_dataframe(cls, df) -> Dataset:
        """The inverse of :meth:`to_dataframe`: one sample per distinct ``sample`` value, in
        order of first appearance. Grasps come from the corner columns (x0 … y3) where present,
        else from x, y, w, h, theta; ``label`` may be bool or "positive" / "negative"; the
        ``image``, ``name`` and ``score`` columns are optional."""
        missing = [c for c in ("sample", "x", "y", "w", "h", "theta") if c not in df.columns]
        if missing and not ({"sample", *CORNER_COLUMNS} <= set(df.columns)):
            raise ValueError(f"dataframe has no column {missing[0]!r}")
        label = df["label"] if "label" in df.columns else None
        if label is not None and label.dtype != bool:
            label = label.map({"positive": True, "negative": False, True: True, False: False})
            if label.isna().any():
                bad = df["label"][label.isna()].iloc[0]
                raise ValueError(f"label {bad!r}: expected a bool or positive / negative")
        samples = []
        ids = df["sample"].astype(str).to_numpy()
        for sid in dict.fromkeys(ids):
            rows = np.flatnonzero(ids == sid)
            part = df.iloc[rows]
            kw = {
                "label": None if label is None else label.iloc[rows].to_numpy(bool),
                "name": _text(part["name"]) if "name" in df else None,
                "score": part["score"].to_numpy(np.float64) if "score" in df else None,
            }
            if set(CORNER_COLUMNS) <= set(df.columns):
                g = GraspSet.from_corners(part[CORNER_COLUMNS].to_numpy(np.float64), **kw)
            else:
                x, y, w, h, t = (part[c].to_numpy(np.float64) for c in GRASP_COLUMNS[2:7])
                g = GraspSet.from_params(x, y, w, h, t, **kw)
            image = str(_text(part["image"])[0]) if "image" in df else ""
            samples.append(Sample(sid, g, image=Path(image) if image else None))
        return cls(samples)


def _text(col) -> np.ndarray:
    """A DataFrame column as text, "" where it is missing (NaN, None)."""
    return np.where(col.isna().to_numpy(), "", col.astype(str).to_numpy()).astype(object)
