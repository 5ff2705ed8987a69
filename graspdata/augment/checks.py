"""Which albumentations transforms keep grasp rectangles rectangles, and which are refused.

A pipeline is accepted when every geometric step is a similarity (rotation, uniform scale,
translation, flips, crops, pads) that moves keypoints, and every other step only changes pixel
values in place. What is refused and why was measured on albumentations 2.0.8 (docs/augment.md). The
static rules cannot see every case (e.g. ``Resize`` to another aspect ratio depends on the
image), so the augmenter also checks each result at run time (:func:`similarity_error`).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import cv2
import numpy as np

from ..errors import UsageError

_REFLECT = {
    cv2.BORDER_REFLECT: "BORDER_REFLECT",
    cv2.BORDER_REFLECT_101: "BORDER_REFLECT_101",
    cv2.BORDER_WRAP: "BORDER_WRAP",
}

_NONUNIFORM = "scales x and y by different factors, so rotated rectangles become parallelograms"
_NONRIGID = "is a non-rigid warp: it bends rectangles into curved quadrilaterals"
_3D = "works on 3-D volumes, not images"

REFUSED: dict[str, str] = {
    "Perspective": "is a perspective warp: rectangles become general quadrilaterals",
    "SafeRotate": "rotates and then " + _NONUNIFORM + " to fit the frame",
    "RandomResizedCrop": "resizes a crop of random aspect ratio to a fixed size; it " + _NONUNIFORM,
    "RandomSizedCrop": "resizes a crop to a fixed size; it " + _NONUNIFORM,
    "RandomSizedBBoxSafeCrop": "resizes a crop to a fixed size; it " + _NONUNIFORM,
    "ElasticTransform": _NONRIGID,
    "GridDistortion": _NONRIGID,
    "GridElasticDeform": _NONRIGID,
    "OpticalDistortion": _NONRIGID,
    "PiecewiseAffine": _NONRIGID,
    "ThinPlateSpline": _NONRIGID,
    "RandomGridShuffle": "moves image tiles independently, tearing grasps that cross tile borders",
    "Mosaic": "combines several images; graspdata augments one image at a time",
    "OverlayElements": "pastes other images and is not keypoint-aware",
    "Lambda": "runs arbitrary code whose geometry cannot be checked",
    "CenterCrop3D": _3D,
    "RandomCrop3D": _3D,
    "Pad3D": _3D,
    "PadIfNeeded3D": _3D,
    "CoarseDropout3D": _3D,
    "CubicSymmetry": _3D,
}


class RefusedTransform(UsageError):
    """A pipeline step that would break grasp geometry (exit code 2)."""


def _targets(t: Any) -> tuple:
    tg = getattr(t, "_targets", ())
    return tg if isinstance(tg, tuple) else (tg,)


def _walk(transforms, path: str = "") -> Iterator[tuple[str, Any]]:
    from ._albumentations import load

    load()  # albumentations, imported quietly, before its submodules
    from albumentations.core.composition import BaseCompose

    for i, t in enumerate(transforms):
        here = f"{path}[{i}] {type(t).__name__}"
        yield here, t
        if isinstance(t, BaseCompose):
            yield from _walk(t.transforms, here + " > ")


def _pairs(value: Any) -> list[tuple[float, float]]:
    """Affine's scale / shear as stored: {'x': (a, b), 'y': (c, d)} or scalars."""
    if isinstance(value, dict):
        vals = list(value.values())
    else:
        vals = [value]
    out = []
    for v in vals:
        if isinstance(v, (tuple, list)):
            out.append((float(v[0]), float(v[-1])))
        else:
            out.append((float(v), float(v)))
    return out


def refusal(t: Any) -> str | None:
    """Why transform ``t`` (not a composition) is refused, or None when it is accepted."""
    from ._albumentations import load

    load()  # albumentations, imported quietly, before its submodules
    from albumentations import Affine
    from albumentations.core.composition import BaseCompose
    from albumentations.core.transforms_interface import DualTransform, ImageOnlyTransform
    from albumentations.core.type_definitions import Targets

    name = type(t).__name__
    if isinstance(t, BaseCompose):
        return None
    if name in REFUSED:
        return REFUSED[name]
    mode = getattr(t, "border_mode", None)
    if mode in _REFLECT:
        return (
            f"uses border_mode={_REFLECT[mode]}: reflected borders duplicate keypoints "
            "(4 corners in, up to 36 out); use cv2.BORDER_CONSTANT (0)"
        )
    if isinstance(t, ImageOnlyTransform):
        if name == "MotionBlur":
            direction = tuple(float(v) for v in np.ravel(t.direction_range))
            if t.allow_shifted or any(d != 0 for d in direction):
                return (
                    "with allow_shifted=True or a direction_range other than (0, 0) shifts image "
                    "content (up to 5 px measured) against the keypoints; set "
                    "allow_shifted=False and direction_range=(0, 0)"
                )
        return None
    if not isinstance(t, DualTransform) or Targets.KEYPOINTS not in _targets(t):
        kinds = ", ".join(x.value for x in _targets(t)) or "none"
        return f"is not keypoint-aware (its targets: {kinds}); grasps would not follow it"
    if isinstance(t, Affine):  # ShiftScaleRotate is an Affine too
        if any(a != 0 or b != 0 for a, b in _pairs(t.shear)):
            return "shears: rectangles become parallelograms; set shear=0"
        sx, sy = (_pairs(t.scale) + [(1.0, 1.0)])[:2]
        if not t.keep_ratio and not (sx[0] == sx[1] == sy[0] == sy[1]):
            return f"has keep_ratio=False with a scale range: it {_NONUNIFORM}; set keep_ratio=True"
    if name == "CropAndPad" and getattr(t, "keep_size", False):
        return "with keep_size=True resizes the result back to the input size; it " + _NONUNIFORM
    return None


def check_transforms(transforms, source: str = "pipeline") -> None:
    """Raise :class:`RefusedTransform` naming the first refused step (with its place in the
    pipeline) and why. ``source`` names the pipeline (e.g. its JSON file) in the message."""
    for where, t in _walk(transforms):
        why = refusal(t)
        if why is not None:
            name = type(t).__name__
            raise RefusedTransform(f"{source}: refused step {where.strip()}: {name} {why}")


_PAIRS = np.array([(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)])


def similarity_error(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """For (N, 4, 2) corners before and after a transform: each grasp's largest deviation, in
    pixels, of its six corner-to-corner distances from one common scale factor. A similarity
    (rotation, uniform scale, translation, reflection) gives 0 up to rounding; shear or
    non-uniform scale gives the size of the distortion."""
    if len(before) == 0:
        return np.zeros(0)
    d0 = np.linalg.norm(before[:, _PAIRS[:, 0]] - before[:, _PAIRS[:, 1]], axis=-1)
    d1 = np.linalg.norm(after[:, _PAIRS[:, 0]] - after[:, _PAIRS[:, 1]], axis=-1)
    total = d0.sum(axis=1)
    scale = np.divide(d1.sum(axis=1), total, out=np.ones_like(total), where=total > 0)
    return np.abs(d1 - scale[:, None] * d0).max(axis=1)
