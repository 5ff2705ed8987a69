"""Samples (an image, its depth and its grasps) and datasets of them, with a pandas view."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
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


@dataclass(eq=False)
class Dataset:
    """Samples in reading order, and every record the reader skipped."""

    samples: list[Sample] = field(default_factory=list)
    skips: list[Skip] = field(default_factory=list)
    format: str = ""
    root: Path | None = None

    def __len__(self) -> int:
        return len(self.samples)

    def __iter__(self) -> Iterator[Sample]:
        return iter(self.samples)

    def __getitem__(self, i: int) -> Sample:
        return self.samples[i]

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
        """One row a grasp: GRASP_COLUMNS then the 8 kept-corner values (x0, y0, ... y3)."""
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
            "label": np.where(g.label, "positive", "negative"),
            "name": g.name,
            "score": g.score,
        }
        corners = g.corners.reshape(-1, 8)
        for j, c in enumerate(CORNER_COLUMNS):
            cols[c] = corners[:, j]
        return pd.DataFrame(cols)
