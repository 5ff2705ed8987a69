"""The grasp schema: five parameters (x, y, w, h, theta) and the four corners they come from.

See docs/conventions.md §1: x right, y down, pixels of the source image. ``w`` is the length of the
first edge p0→p1 (the gripper opening), ``h`` the length of p1→p2 (the jaw size), ``theta`` the
direction of p0→p1 in [0, π), increasing from +x towards +y (clockwise on screen).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .geometry import corners_from_params, params_from_corners, wrap_pi

# (the three live in geometry; importing them from here works too)

POSITIVE = True
NEGATIVE = False


def _column(values, n: int, dtype, default) -> np.ndarray:
    if values is None:
        return np.full(n, default, dtype=dtype)
    arr = np.asarray(values, dtype=dtype).reshape(-1)
    if arr.shape[0] == 1 and n != 1:
        arr = np.repeat(arr, n)
    if arr.shape[0] != n:
        raise ValueError(f"column has {arr.shape[0]} values for {n} grasps")
    return arr


@dataclass(frozen=True, eq=False)
class GraspSet:
    """Columns of N grasps. Build with :meth:`from_corners` or :meth:`from_params`.

    ``corners`` are the four corners as read (file order, not necessarily a rectangle); the
    parameters are derived from them once, at construction. ``label`` is True for positive
    grasps, ``score`` NaN where there is none, ``sample`` the id of the sample each grasp
    belongs to ("" inside a single sample).

    ``data``: extra per-grasp columns a format reads and may write back (XML ``difficult``,
    ``truncated``, ``bndbox``; Cornell ``line_ends``), each an array whose first axis is the
    grasps: a wrong length is a ValueError at construction. Subsetting, :meth:`concat`,
    :meth:`with_corners` and :meth:`replace` carry them.
    """

    corners: np.ndarray
    x: np.ndarray
    y: np.ndarray
    w: np.ndarray
    h: np.ndarray
    theta: np.ndarray
    label: np.ndarray
    name: np.ndarray
    score: np.ndarray
    sample: np.ndarray = field(repr=False)
    data: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "data", _data_columns(self.data, self.corners.shape[0]))

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_corners(
        cls, corners, label=None, name=None, score=None, sample=None, data=None
    ) -> GraspSet:
        c = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2).copy()
        x, y, w, h, theta = params_from_corners(c)
        return cls._build(c, (x, y, w, h, theta), label, name, score, sample, data)

    @classmethod
    def from_params(
        cls, x, y, w, h, theta, label=None, name=None, score=None, sample=None, data=None
    ) -> GraspSet:
        """Corners are built from the parameters; θ is folded into [0, π) but the corners keep
        the direction given (θ = 3π/2 puts p0→p1 pointing up)."""
        x, y, w, h, theta = (
            np.asarray(a, dtype=np.float64).reshape(-1) for a in (x, y, w, h, theta)
        )
        n = max(a.shape[0] for a in (x, y, w, h, theta))
        x, y, w, h, theta = (np.broadcast_to(a, (n,)).copy() for a in (x, y, w, h, theta))
        c = corners_from_params(x, y, w, h, theta)
        return cls._build(
            c, (x, y, np.abs(w), np.abs(h), wrap_pi(theta)), label, name, score, sample, data
        )

    @classmethod
    def empty(cls) -> GraspSet:
        return cls.from_corners(np.zeros((0, 4, 2)))

    @classmethod
    def _build(cls, corners, params, label, name, score, sample, data) -> GraspSet:
        n = corners.shape[0]
        x, y, w, h, theta = params
        return cls(
            corners,
            x,
            y,
            w,
            h,
            theta,
            label=_column(label, n, bool, POSITIVE),
            name=_column(name, n, object, ""),
            score=_column(score, n, np.float64, np.nan),
            sample=_column(sample, n, object, ""),
            data=data or {},
        )

    @classmethod
    def concat(cls, sets: Iterable[GraspSet]) -> GraspSet:
        """One set of all grasps, in order. A ``data`` key that some sets lack is filled for
        their grasps with its dtype's missing value (False, 0, NaN, "" or None for bool,
        integer, float, str and object columns); a key's dtype and trailing shape must agree
        across the sets that have it (ValueError)."""
        sets = list(sets)
        if not sets:
            return cls.empty()
        cols = {f: np.concatenate([getattr(s, f) for s in sets]) for f in _FIELDS}
        return cls(**cols, data=_concat_data(sets))

    def __reduce__(self):
        """Pickled as one float64 array of the corners and the float columns (one array to
        pickle instead of seven: samples cross process boundaries in parallel reads), when
        they are float64 of the usual shapes; field by field otherwise."""
        n = len(self)
        floats = (self.corners, self.x, self.y, self.w, self.h, self.theta, self.score)
        if all(a.dtype == np.float64 for a in floats) and self.corners.shape == (n, 4, 2):
            if all(a.shape == (n,) for a in floats[1:]):
                packed = np.concatenate([a.ravel() for a in floats])
                return (_unpack, (packed, n, self.label, self.name, self.sample, self.data))
        return (_restore, (self._fields(),))

    def __copy__(self) -> GraspSet:
        """A new set holding the very same arrays (as a dataclass's shallow copy does)."""
        return _restore(self._fields())

    def _fields(self) -> dict:
        return {f: getattr(self, f) for f in (*_FIELDS, "data")}

    # -- access -------------------------------------------------------------------------------
    def __len__(self) -> int:
        return self.corners.shape[0]

    def __repr__(self) -> str:
        from .display import grasps_repr

        return grasps_repr(self)

    def _repr_html_(self) -> str:
        from .display import grasps_html

        return grasps_html(self)

    def __getitem__(self, index) -> GraspSet:
        """Index, slice, boolean mask or index array → a new GraspSet (always a set)."""
        if isinstance(index, (int, np.integer)):
            index = [index]
        return GraspSet(
            **{f: getattr(self, f)[index] for f in _FIELDS},
            data={k: v[index] for k, v in self.data.items()},
        )

    @property
    def params(self) -> np.ndarray:
        """(N, 5) array of x, y, w, h, θ."""
        return np.stack([self.x, self.y, self.w, self.h, self.theta], axis=-1)

    @property
    def rect_corners(self) -> np.ndarray:
        """Corners of the exact rectangles the five parameters describe (not the kept ones)."""
        return corners_from_params(self.x, self.y, self.w, self.h, self.theta)

    @property
    def direction(self) -> np.ndarray:
        """Direction of the kept p0→p1 in [0, 2π): the facing that θ mod π drops."""
        e0 = self.corners[:, 1] - self.corners[:, 0]
        return np.mod(np.arctan2(e0[:, 1], e0[:, 0]), 2 * np.pi)

    def replace(self, **columns) -> GraspSet:
        """Same geometry, other label / name / score / sample columns or another ``data``
        dict (the data is kept otherwise)."""
        allowed = {"label", "name", "score", "sample", "data"}
        if set(columns) - allowed:
            raise ValueError(f"only {sorted(allowed)} can be replaced; rebuild for geometry")
        n = len(self)
        kw = {f: getattr(self, f) for f in _FIELDS}
        kw["data"] = columns.pop("data", self.data)
        dtypes = {"label": bool, "name": object, "score": np.float64, "sample": object}
        for k, v in columns.items():
            kw[k] = _column(v, n, dtypes[k], None)
        return GraspSet(**kw)

    def with_corners(self, corners: np.ndarray) -> GraspSet:
        """New geometry (e.g. after augmentation), same other columns."""
        g = GraspSet.from_corners(corners)
        return GraspSet(
            **{f: getattr(g, f) for f in _GEOMETRY},
            **{f: getattr(self, f) for f in _ATTRS},
            data=self.data,
        )

    def to_supervision(self):
        """These grasps as ``supervision.Detections`` (the ``supervision`` extra; see
        :mod:`graspdata.interop.supervision`)."""
        from .interop.supervision import to_supervision

        return to_supervision(self)

    @classmethod
    def from_supervision(cls, detections) -> GraspSet:
        """Grasps from ``supervision.Detections`` (see :mod:`graspdata.interop.supervision`)."""
        from .interop.supervision import from_supervision

        return from_supervision(detections)

    def positives(self) -> GraspSet:
        return self[self.label]

    def negatives(self) -> GraspSet:
        return self[~self.label]


def _unpack(packed: np.ndarray, n: int, label, name, sample, data) -> GraspSet:
    """A GraspSet from :meth:`GraspSet.__reduce__`'s packed floats (views of one array)."""
    cols = [packed[8 * n + i * n : 8 * n + (i + 1) * n] for i in range(6)]
    fields = dict(zip(("x", "y", "w", "h", "theta", "score"), cols, strict=True))
    fields.update(corners=packed[: 8 * n].reshape(n, 4, 2), label=label, name=name)
    return _restore({**fields, "sample": sample, "data": data})


def _restore(fields: dict) -> GraspSet:
    """A GraspSet holding ``fields`` as they are, not checked again (as unpickling a
    dataclass restores its state): they were checked when the set was made."""
    g = object.__new__(GraspSet)
    for k, v in fields.items():
        object.__setattr__(g, k, v)
    return g


_GEOMETRY: Sequence[str] = ("corners", "x", "y", "w", "h", "theta")
_ATTRS: Sequence[str] = ("label", "name", "score", "sample")
_FIELDS: Sequence[str] = (*_GEOMETRY, *_ATTRS)


def _data_columns(data: dict, n: int) -> dict[str, np.ndarray]:
    """``data`` as a new dict of arrays, each of first dimension ``n`` (ValueError if not)."""
    out = {}
    for k, v in data.items():
        arr = np.asarray(v)
        if arr.ndim == 0 or arr.shape[0] != n:
            got = "a scalar" if arr.ndim == 0 else f"{arr.shape[0]} values"
            raise ValueError(f"data column {k!r} has {got} for {n} grasps")
        out[k] = arr
    return out


def _missing(dtype: np.dtype):
    """The value that fills a ``data`` column for grasps that lack it (see ``concat``)."""
    if dtype.kind == "b":
        return False
    if dtype.kind in "iu":
        return 0
    if dtype.kind in "fc":
        return np.nan
    if dtype.kind in "US":
        return ""
    return None


def _concat_data(sets: list[GraspSet]) -> dict[str, np.ndarray]:
    keys = list(dict.fromkeys(k for s in sets for k in s.data))
    out = {}
    for k in keys:
        have = [s.data[k] for s in sets if k in s.data]
        # strings of different widths (<U3, <U5) are one dtype here: concatenate widens them
        kinds = {(a.dtype.kind if a.dtype.kind in "US" else a.dtype, a.shape[1:]) for a in have}
        if len(kinds) > 1:
            shown = ", ".join(sorted(f"{a.dtype}{list(a.shape[1:])}" for a in have))
            raise ValueError(f"data column {k!r} has different dtypes or shapes: {shown}")
        dtype, tail = have[0].dtype, have[0].shape[1:]
        fill = _missing(dtype)
        out[k] = np.concatenate(
            [
                s.data[k] if k in s.data else np.full((len(s), *tail), fill, dtype=dtype)
                for s in sets
            ]
        )
    return out
