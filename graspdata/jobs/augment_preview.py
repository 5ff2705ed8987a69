"""A before/after contact sheet of augmented samples (``graspdata augment --preview N``): the
look every user takes to see that rotations, crops and flips kept the grasps on the objects.

The "after" of sample ``id`` is copy 0 of ``graspdata augment`` with the same seed and
pipeline (its grasps are the ones that command writes), drawn in memory: nothing but the one
PNG is written.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .. import converters
from ..augment.augmenter import GraspAugmenter
from ..augment.pipeline import Pipeline
from ..augment.seeding import sample_seed
from ..converters.base import ReadOptions
from ..dataset import Sample
from ..errors import UsageError
from . import Progress, as_paths


@dataclass(frozen=True)
class PreviewOptions:
    """The first ``n`` samples of ``src`` (those with an image) and their copy 0 through
    ``pipeline`` with ``seed``, side by side, into the PNG file ``out``."""

    src: Path
    out: Path
    pipeline: Pipeline
    n: int = 4
    seed: int = 0
    src_fmt: str | None = None
    read: ReadOptions = field(default_factory=ReadOptions)
    tile: int = 320
    overwrite: bool = False

    def __post_init__(self) -> None:
        as_paths(self, "src", "out")


@dataclass
class PreviewReport:
    out: Path
    samples: list[str] = field(default_factory=list)
    grasps_before: int = 0
    grasps_after: int = 0
    dropped: int = 0

    def to_dict(self) -> dict:
        return {**self.__dict__, "out": str(self.out)}


def preview(opts: PreviewOptions, progress: Progress = None) -> PreviewReport:
    """Write the before/after sheet of ``opts`` atomically; returns what it shows."""
    from ..imageio import read_rgb8, write_image
    from ..outputs import check_not_input
    from ..viz import contact_sheet, render, stack_band

    check_not_input(opts.out, opts.src, opts.read.images_dir)
    if opts.out.suffix.lower() != ".png":
        raise UsageError(f"{opts.out}: the preview is a PNG file (name it *.png)")
    if opts.out.is_dir():
        raise UsageError(f"{opts.out} is a folder; the preview is one PNG file")
    if opts.out.exists() and not opts.overwrite:
        raise UsageError(f"{opts.out} exists (`overwrite=True` replaces it)")
    ds = converters.read(opts.src, opts.src_fmt, opts.read)
    samples = [s for s in ds.samples if s.image is not None][: opts.n]
    if not samples:
        raise UsageError(f"{opts.src}: no sample with an image to preview")
    aug = GraspAugmenter(opts.pipeline)
    rep = PreviewReport(opts.out)
    tiles, captions = [], []
    legend: list = []
    for i, s in enumerate(samples):
        image = read_rgb8(s.image)
        r = aug(image, s.grasps, seed=sample_seed(opts.seed, s.id, 0))
        before = render(s, depth=False, width=opts.tile, image=image)
        after_sample = Sample(id=f"{s.id}_aug0", grasps=r.grasps)
        after = render(after_sample, depth=False, width=opts.tile, image=r.image)
        tiles += [before.image, after.image]
        gone = f", {r.dropped} dropped" if r.dropped else ""
        captions += [f"{s.id} before ({len(s.grasps)})", f"after ({len(r.grasps)}{gone})"]
        legend += [e for e in before.legend if e[0] not in {n for n, _ in legend}]
        rep.samples.append(s.id)
        rep.grasps_before += len(s.grasps)
        rep.grasps_after += len(r.grasps)
        rep.dropped += r.dropped
        if progress is not None:
            progress(i + 1, len(samples))
    sheet = stack_band(contact_sheet(tiles, captions, cols=2, tile=opts.tile), [], legend)
    write_image(opts.out, sheet)
    return rep
