"""Angle conventions of the tools grasp researchers mix up, and conversions between them.

Every convention is defined by how it maps a box (w, h, angle) to our pivot: the direction φ of
the opening edge ``w`` (p0→p1), in radians, clockwise on screen (y down), in [0, 2π). The
``image`` convention (ours) is φ mod π. Conventions whose range is 2π long (``labelimg2``,
``clock-deg``, ``torchvision``, ``opencv`` input) keep the facing; the others fold it away,
which changes nothing for a grasp (θ and θ + π are one grasp).

Conventions that tie the angle to the longer edge (``le90``, ``le135``) or to a quarter turn
(``oc``, ``oc-0x``) swap w and h where needed: use :func:`box_to` / :func:`box_from` for boxes. The
angle-only :func:`convert` assumes the angle given describes the same edge in both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TWO_PI = 2 * np.pi
HALF_PI = np.pi / 2


def _wrap(a: np.ndarray, start: float, period: float, open_start: bool = False) -> np.ndarray:
    """Fold ``a`` into [start, start + period), or (start, start + period] with
    ``open_start``."""
    out = np.mod(np.asarray(a, dtype=np.float64) - start, period)
    if open_start:
        return np.where(out <= 0.0, period, out) + start
    out = np.where(out >= period, 0.0, out)  # np.mod may round up to the period itself
    return out + start


@dataclass(frozen=True)
class Convention:
    """One named angle convention. ``unit`` is "rad" or "deg"; ``sign`` +1 clockwise on screen,
    −1 counter-clockwise; values are folded into [start, start + period) (in the convention's
    own unit); ``long_edge`` makes the angle describe the longer side (w ≥ h, swapping w and h);
    ``quarter`` folds into a quarter turn, swapping w and h (mmrotate ``oc``); ``open_start``
    makes the range (start, start + period] instead (mmrotate 0.x ``oc``)."""

    name: str
    description: str
    unit: str = "rad"
    sign: int = 1
    start: float = 0.0
    period: float = np.pi
    long_edge: bool = False
    quarter: bool = False
    open_start: bool = False

    def _scale(self) -> float:
        return 180.0 / np.pi if self.unit == "deg" else 1.0

    def to_pivot(self, angle: np.ndarray) -> np.ndarray:
        """Convention angle → φ, radians clockwise, [0, 2π)."""
        a = np.asarray(angle, dtype=np.float64) / self._scale()
        return _wrap(self.sign * a, 0.0, TWO_PI)

    def from_pivot(self, phi: np.ndarray) -> np.ndarray:
        """φ → convention angle, folded into its range."""
        a = self.sign * np.asarray(phi, dtype=np.float64) * self._scale()
        return _wrap(a, self.start, self.period, self.open_start)


_DEG = 180.0
CONVENTIONS: dict[str, Convention] = {
    c.name: c
    for c in [
        Convention("image", "graspdata: radians [0, π), clockwise on screen, edge w = opening"),
        Convention(
            "labelimg2",
            "LabelImg2 <angle>: radians [0, 2π), clockwise, 0 = heading at 12 o'clock (w on top)",
            period=TWO_PI,
        ),
        Convention(
            "clock-deg",
            "degrees [0, 360) from 12 o'clock, clockwise (the paper's wording of LabelImg2)",
            unit="deg",
            period=2 * _DEG,
        ),
        Convention("rolabelimg", "roLabelImg <angle>: radians [0, π), clockwise"),
        Convention(
            "jacquard",
            "Jacquard: degrees [-90, 90), clockwise on screen",
            unit="deg",
            start=-90.0,
            period=_DEG,
        ),
        Convention(
            "ggcnn",
            "GG-CNN / GR-ConvNet: radians [-π/2, π/2), counter-clockwise on screen",
            sign=-1,
            start=-HALF_PI,
        ),
        Convention(
            "le90",
            "mmrotate le90: radians [-π/2, π/2), clockwise, w ≥ h",
            start=-HALF_PI,
            long_edge=True,
        ),
        Convention(
            "le135",
            "mmrotate le135: radians [-π/4, 3π/4), clockwise, w ≥ h",
            start=-np.pi / 4,
            long_edge=True,
        ),
        Convention(
            "oc",
            "mmrotate 1.x oc: radians [-π/2, 0), clockwise, w/h swapped to fit",
            start=-HALF_PI,
            period=HALF_PI,
            quarter=True,
        ),
        Convention(
            "oc-0x",
            "mmrotate 0.x oc: radians (0, π/2], clockwise, w/h swapped to fit",
            period=HALF_PI,
            quarter=True,
            open_start=True,
        ),
        Convention(
            "torchvision",
            "torchvision CXCYWHR (and detectron2): degrees [-180, 180), counter-clockwise",
            unit="deg",
            sign=-1,
            start=-_DEG,
            period=2 * _DEG,
        ),
        Convention(
            "opencv",
            "OpenCV RotatedRect: degrees, clockwise on screen, width edge; "
            "written in [0, 180), read in any range",
            unit="deg",
            period=_DEG,
        ),
    ]
}


def get(name: str) -> Convention:
    """The convention called ``name``; ValueError listing the known ones otherwise."""
    try:
        return CONVENTIONS[name]
    except KeyError:
        known = ", ".join(CONVENTIONS)
        raise ValueError(f"unknown angle convention {name!r}; known: {known}") from None


def convert(values, src: str, dst: str) -> np.ndarray:
    """Angle-only conversion: the value describes the same edge on both sides.

    Without w and h nothing can be swapped, so ``le90``/``le135`` values assume that edge is
    the longer one, and ``oc`` values are folded into a half turn [-π/2, π/2) rather than its
    quarter: values in [0, π/2) there mean "swap w and h" (see :func:`needs_swap`; ``oc-0x``:
    (0, π], and values in (π/2, π]). That keeps
    every A → B → A round trip the same grasp angle. For boxes use :func:`box_to`.
    """
    phi = get(src).to_pivot(values)
    conv = get(dst)
    if conv.quarter:
        half = conv.sign * phi * conv._scale()
        return _wrap(half, conv.start, 2 * conv.period, conv.open_start)
    return conv.from_pivot(phi)


def needs_swap(values, conv: str) -> np.ndarray:
    """For angle-only ``oc`` values: True where the angle lies outside the quarter range, so the
    box must swap w and h (and turn a quarter) to be in canonical form."""
    c = get(conv)
    v = np.asarray(values, dtype=np.float64)
    if not c.quarter:
        return np.zeros(v.shape, dtype=bool)
    if c.open_start:
        return (v <= c.start) | (v > c.start + c.period)
    return (v < c.start) | (v >= c.start + c.period)


def box_from(src: str, w, h, angle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box in convention ``src`` → (w, h, θ) in ours (image). Boxes of le90/le135/oc need no
    swap on the way in: their angle already describes their own ``w``."""
    phi = get(src).to_pivot(angle)
    return (
        np.asarray(w, dtype=np.float64),
        np.asarray(h, dtype=np.float64),
        _wrap(phi, 0.0, np.pi),
    )


def box_to(dst: str, w, h, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w, h, θ) in ours → (w, h, angle) in ``dst``, swapping w and h (and turning the angle a
    quarter) where the convention demands it."""
    conv = get(dst)
    w = np.asarray(w, dtype=np.float64).copy()
    h = np.asarray(h, dtype=np.float64).copy()
    phi = np.asarray(theta, dtype=np.float64).copy()
    if conv.long_edge:
        swap = h > w
    elif conv.quarter:
        # Folding by a quarter turn moves the angle onto the other edge: swap where it did.
        shift = _wrap(conv.from_pivot(phi) - phi, -np.pi / 4, np.pi)
        swap = np.abs(shift) > np.pi / 4
    else:
        swap = np.zeros(np.broadcast(w, h, phi).shape, dtype=bool)
    w2 = np.where(swap, h, w)
    h2 = np.where(swap, w, h)
    phi2 = np.where(swap, phi + HALF_PI, phi)
    return w2, h2, conv.from_pivot(phi2)
