"""Pipelines: the paper's default (centre crop, rotate / translate / scale, blur or sharpen) and
pipelines loaded from albumentations' own JSON (``A.to_dict``), checked before use.

A pipeline is anything with ``build(width, height) -> list of transforms`` and a ``size_dependent``
flag (the default's crop depends on the image size; a loaded one does not).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import cv2

from ..errors import DataError, UsageError
from ..limits import check_image_size
from .checks import check_transforms


class Pipeline(Protocol):
    @property
    def size_dependent(self) -> bool: ...

    def build(self, width: int, height: int) -> list: ...

    def describe(self) -> dict: ...


def _range(name: str, lo: float, hi: float, low_bound: float | None = None) -> None:
    if not lo <= hi:
        raise UsageError(f"{name}: range ({lo}, {hi}) is empty (minimum above maximum)")
    if low_bound is not None and lo < low_bound:
        raise UsageError(f"{name}: {lo} is below {low_bound}")


@dataclass(frozen=True)
class DefaultPipeline:
    """The paper's augmentation (docs/conventions.md §5), every range an option.

    1. ``CenterCrop`` to ``crop`` = (width, height); None: the centred square of the shorter
       side (a choice: the paper does not give its crop size). Smaller images are padded.
    2. One ``Affine`` (a single resampling) drawing a rotation in ±``rotate`` degrees, a
       translation in ±``translate`` of each side and a uniform scale in ``scale``.
    3. With probability ``blur_p``: ``GaussianBlur`` (σ in ``blur_sigma``) or ``Sharpen``
       (α in ``sharpen_alpha``), one of the two with equal odds.
    Optional: horizontal flip with probability ``flip`` (0 by default; not in the paper), and
    ``quarter_turns``: a rotation by 0, 90, 180 or 270° (equal odds) before the affine step,
    exact on the pixel grid (with ``flip`` 0.5 and ``rotate`` 0: the 8 symmetries of the
    square with equal odds). A quarter turn swaps a non-square crop's sides.
    Borders are always constant (0 in the image and the depth); never reflected.
    """

    crop: tuple[int, int] | None = None
    rotate: float = 180.0
    translate: float = 0.1
    scale: tuple[float, float] = (0.9, 1.1)
    blur_p: float = 0.5
    blur_sigma: tuple[float, float] = (0.5, 1.5)
    sharpen_alpha: tuple[float, float] = (0.2, 0.5)
    flip: float = 0.0
    quarter_turns: bool = False
    size_dependent: bool = True

    def __post_init__(self) -> None:
        if self.crop is not None and (min(self.crop) < 1):
            raise UsageError(f"crop: size {self.crop} must be positive")
        if self.crop is not None:
            check_image_size("crop", self.crop)
        if not 0 <= self.rotate <= 180:
            raise UsageError(f"rotate: {self.rotate} must be in [0, 180] degrees")
        if not 0 <= self.translate < 1:
            raise UsageError(f"translate: {self.translate} must be in [0, 1) of the image side")
        _range("scale", *self.scale)
        if self.scale[0] <= 0:
            raise UsageError(f"scale: {self.scale[0]} must be above 0")
        _range("blur sigma", *self.blur_sigma, low_bound=0.0)
        _range("sharpen alpha", *self.sharpen_alpha, low_bound=0.0)
        if self.sharpen_alpha[1] > 1:
            raise UsageError(f"sharpen alpha: {self.sharpen_alpha[1]} must be at most 1")
        for name in ("blur_p", "flip"):
            if not 0 <= getattr(self, name) <= 1:
                raise UsageError(f"{name}: {getattr(self, name)} must be a probability in [0, 1]")

    def crop_size(self, width: int, height: int) -> tuple[int, int]:
        if self.crop is not None:
            return int(self.crop[0]), int(self.crop[1])
        side = min(width, height)
        return side, side

    def build(self, width: int, height: int) -> list:
        from ._albumentations import load

        A = load()

        cw, ch = self.crop_size(width, height)
        const = {"border_mode": cv2.BORDER_CONSTANT, "fill": 0, "fill_mask": 0}
        out: list = [A.CenterCrop(height=ch, width=cw, pad_if_needed=True, p=1.0, **const)]
        if self.flip > 0:
            out.append(A.HorizontalFlip(p=self.flip))
        if self.quarter_turns:
            out.append(A.RandomRotate90(p=1.0))
        if self.rotate or self.translate or self.scale != (1.0, 1.0):
            out.append(
                A.Affine(
                    rotate=(-self.rotate, self.rotate),
                    translate_percent=(-self.translate, self.translate),
                    scale=tuple(self.scale),
                    keep_ratio=True,
                    shear=0,
                    interpolation=cv2.INTER_LINEAR,
                    mask_interpolation=cv2.INTER_NEAREST,
                    p=1.0,
                    **const,
                )
            )
        if self.blur_p > 0:
            out.append(
                A.OneOf(
                    [
                        A.GaussianBlur(blur_limit=0, sigma_limit=tuple(self.blur_sigma), p=1.0),
                        A.Sharpen(alpha=tuple(self.sharpen_alpha), lightness=(1.0, 1.0), p=1.0),
                    ],
                    p=self.blur_p,
                )
            )
        return out

    def describe(self) -> dict:
        d = asdict(self)
        d.pop("size_dependent")
        return {"pipeline": "default", **d}

    def to_json(self, width: int, height: int) -> str:
        """albumentations' JSON of this pipeline for images of one size (to edit and reload)."""
        from ._albumentations import load

        A = load()

        return json.dumps(
            A.to_dict(A.Compose(self.build(width, height))), indent=2, allow_nan=False
        )


@dataclass(frozen=True, eq=False)
class FixedPipeline:
    """A checked list of albumentations transforms (e.g. loaded from JSON)."""

    transforms: Sequence[Any]
    source: str = "pipeline"
    size_dependent: bool = False

    def __post_init__(self) -> None:
        check_transforms(self.transforms, self.source)

    def build(self, width: int, height: int) -> list:
        return list(self.transforms)

    def describe(self) -> dict:
        from ._albumentations import load

        A = load()

        return {"pipeline": self.source, "transforms": A.to_dict(A.Compose(list(self.transforms)))}


def from_dict(data: object, source: str = "pipeline") -> FixedPipeline:
    """A pipeline from albumentations' serialised form: ``A.to_dict(compose)`` (a Compose's
    inner transforms are used; its keypoint and target settings are replaced by graspdata's),
    or a single transform's dict."""
    from ._albumentations import load

    A = load()
    from albumentations.core.composition import BaseCompose

    if not isinstance(data, dict):
        raise UsageError(f"{source}: not an albumentations pipeline (expected a JSON object)")
    if "transform" not in data and "__class_fullname__" in data:
        data = {"transform": data}
    if "transform" not in data:
        raise UsageError(
            f"{source}: not an albumentations pipeline (no 'transform' key; write it with "
            "A.to_dict or A.save)"
        )
    try:
        obj = A.from_dict(data)
    except Exception as e:  # albumentations raises ValueError/KeyError/TypeError/pydantic errors
        raise UsageError(f"{source}: albumentations cannot build this pipeline: {e}") from None
    if type(obj).__name__ in ("Compose", "ReplayCompose") and isinstance(obj, BaseCompose):
        transforms = list(obj.transforms)
    else:
        transforms = [obj]
    return FixedPipeline(transforms, source)


def load_pipeline(path: Path) -> FixedPipeline:
    """Read a JSON pipeline file (``A.to_dict`` / ``A.save(..., data_format="json")``)."""
    from ..converters.base import read_json

    path = Path(path)
    try:
        data = read_json(path)
    except OSError as e:
        raise UsageError(f"{path}: cannot read pipeline file ({e.strerror})") from None
    except DataError as e:  # the pipeline is an option: its errors are usage errors
        raise UsageError(str(e)) from None
    return from_dict(data, str(path))
