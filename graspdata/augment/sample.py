"""Augmented copies of one sample: its images decoded once, each copy drawn from its own seed,
the new images written to a scratch folder, and the new samples pointing at them."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from ..dataset import Sample
from ..errors import DataError, UsageError
from ..imageio import encode_image, read_image, read_plane
from ..outputs import safe_join
from .augmenter import GraspAugmenter
from .seeding import sample_seed

#: meta keys that name the source's files; stale for an augmented copy, so not carried.
STALE_META = ("path", "filename", "positives", "negatives")
#: The image formats augmented copies can be written in.
SUFFIXES = (".png", ".jpg", ".webp")


@dataclass
class SampleResult:
    samples: list[Sample]
    grasps_in: int
    grasps_out: int
    dropped: int
    decode_s: float = 0.0
    augment_s: float = 0.0
    encode_s: float = 0.0
    cpu_s: float = 0.0  # this process's CPU time for the sample (time.process_time)
    image_bytes: int = 0  # the encoded images (not depth or masks)


@dataclass(frozen=True)
class Encoding:
    """How augmented images are encoded: ``suffix`` ".png", ".jpg", ".webp" (None: the
    source image's own), PNG zlib ``level`` and JPEG / WebP ``quality`` (None:
    :func:`graspdata.imageio.encode_image`'s defaults; WebP without a quality is lossless).
    Depth and masks always keep their source's format."""

    suffix: str | None = None
    level: int | None = None
    quality: int | None = None

    def __post_init__(self) -> None:
        if self.suffix is not None and self.suffix not in SUFFIXES:
            raise UsageError(f"image format {self.suffix!r}: expected one of {SUFFIXES}")
        if self.level is not None and not 0 <= self.level <= 9:
            raise UsageError(f"PNG level {self.level} must be in 0–9")
        if self.quality is not None and not 1 <= self.quality <= 100:
            raise UsageError(f"quality {self.quality} must be in 1–100")


def _size_error(s: Sample, what: str, got: tuple[int, int], want: tuple[int, int], path) -> None:
    if tuple(got) != tuple(want):
        where = f" ({s.annotation})" if s.annotation is not None else ""
        raise DataError(
            f"{what} is {got[0]}×{got[1]} but the annotation{where} says {want[0]}×{want[1]}",
            path,
        )


def _carry_meta(meta: dict) -> dict:
    """The sample's meta minus what names its source files (per-grasp extras are
    ``GraspSet.data``, carried by the augmenter with the grasps)."""
    return {k: v for k, v in meta.items() if k not in STALE_META}


def augment_sample(
    aug: GraspAugmenter,
    s: Sample,
    copies: int,
    seed: int,
    scratch: Path,
    folder: str = "images",
    encoding: Encoding | None = None,
) -> SampleResult:
    """Decode ``s`` once, make ``copies`` augmented copies, write their images under
    ``scratch`` (encoded as ``encoding`` says) and return the new samples (ids
    ``<id>_aug<k>``) pointing at them. ``folder``: the name of the images' folder (the output
    folder's name)."""
    enc = encoding or Encoding()
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    if s.image is None:
        raise DataError(f"sample {s.id!r} has no image to augment", s.annotation)
    image = read_image(s.image)
    h, w = image.shape[:2]
    if s.size is not None:
        _size_error(s, "image", (w, h), s.size, s.image)
    depth = read_plane(s.depth, "depth") if s.depth is not None else None
    mask = read_plane(s.mask, "mask") if s.mask is not None else None
    for what, arr, path in (("depth", depth, s.depth), ("mask", mask, s.mask)):
        if arr is not None:
            _size_error(s, what, (arr.shape[1], arr.shape[0]), (w, h), path)
    t1 = time.perf_counter()
    res = SampleResult([], len(s.grasps) * copies, 0, 0, decode_s=t1 - t0)
    suffix = enc.suffix or Path(s.image).suffix.lower() or ".png"
    for k in range(copies):
        ta = time.perf_counter()
        r = aug(image, s.grasps, depth, seed=sample_seed(seed, s.id, k), mask=mask)
        tb = time.perf_counter()
        if r.image.dtype != image.dtype:
            raise UsageError(
                f"the pipeline turned {image.dtype} images into {r.image.dtype} (ToFloat, "
                "Normalize?): such steps belong in training, not in files written to disk"
            )
        new_id = f"{s.id}_aug{k}"
        # images/<DST name>/...: a writer that records the image's folder (XML <folder>)
        # then names DST, where the image ends up, not this scratch folder.
        img_path = safe_join(scratch, f"images/{folder}/{new_id}{suffix}")
        try:
            data = encode_image(r.image, suffix, level=enc.level, quality=enc.quality)
        except DataError as e:  # e.g. a 16-bit or RGBA image asked for as JPEG
            raise DataError(f"{e.message} (sample {s.id!r})", s.image) from None
        _write(img_path, data)
        res.image_bytes += len(data)
        depth_path = mask_path = None
        if r.depth is not None and s.depth is not None:
            depth_path = safe_join(scratch, f"depth/{new_id}{Path(s.depth).suffix.lower()}")
            _write(depth_path, encode_image(r.depth, depth_path.suffix, colour=False))
        if r.mask is not None and s.mask is not None:
            mask_path = safe_join(scratch, f"mask/{new_id}{Path(s.mask).suffix.lower()}")
            _write(mask_path, encode_image(r.mask, mask_path.suffix, colour=False))
        res.encode_s += time.perf_counter() - tb
        res.augment_s += tb - ta
        oh, ow = r.image.shape[:2]
        res.samples.append(
            Sample(
                id=new_id,
                grasps=r.grasps,
                image=img_path,
                depth=depth_path,
                mask=mask_path,
                annotation=None,
                size=(ow, oh),
                meta=_carry_meta(s.meta),
            )
        )
        res.grasps_out += len(r.grasps)
        res.dropped += r.dropped
    res.cpu_s = time.process_time() - cpu0
    return res


def _write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
