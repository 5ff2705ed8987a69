"""A synthetic dataset with known grasps, written in any format (``graspdata synth``)."""

from __future__ import annotations

import shutil
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from .. import converters
from ..converters.base import WriteOptions
from ..outputs import safe_join, staged_dir
from . import Progress, as_paths

#: formats whose layout has depth and mask files
KEEPS_DEPTH = ("cornell", "jacquard")


@dataclass(frozen=True)
class SynthOptions:
    """``n`` scenes of ``size`` (w, h) into ``out`` as ``fmt``; scene i depends only on
    (``seed``, i). ``objects``: (min, max) objects tried per scene. ``png_level`` None:
    OpenCV's default. The rest: see :func:`graspdata.synth.make_scene`."""

    out: Path
    n: int = 10
    seed: int = 0
    size: tuple[int, int] = (640, 480)
    fmt: str = "cornell"
    negatives: bool = False
    depth: bool = False
    masks: bool = False
    clouds: bool = False
    objects: tuple[int, int] = (2, 4)
    shapes: tuple[str, ...] = ("bar", "box", "disc", "lshape")
    noise: float = 3.0
    png_level: int | None = None
    overwrite: bool = False

    def __post_init__(self) -> None:
        as_paths(self, "out")


@dataclass
class SynthReport:
    out: Path
    format: str
    samples: int
    grasps: int
    positives: int
    negatives: int
    files: int
    images: int
    seed: int
    size: tuple[int, int]
    grasps_written: int
    not_written_why: dict[str, int]
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "out": str(self.out),
            "format": self.format,
            "samples": self.samples,
            "grasps": self.grasps,
            "positives": self.positives,
            "negatives": self.negatives,
            "files": self.files,
            "images": self.images,
            "seed": self.seed,
            "size": list(self.size),
            "notes": list(self.notes),
            "grasps_written": self.grasps_written,
            "not_written": sum(self.not_written_why.values()),
            "not_written_why": dict(self.not_written_why),
        }


def synth(opts: SynthOptions, progress: Progress = None) -> SynthReport:
    """Write the scenes into ``opts.out``, atomically; ``progress(done, n)`` after each."""
    from ..synth import synth_dataset

    out = opts.out
    with staged_dir(out, opts.overwrite) as stage:
        tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.images-"))
        try:
            # Named like OUT, so formats that record the image folder (XML <folder>) record
            # OUT's name, not a temporary one: the bytes depend on the seed only.
            ds = synth_dataset(
                tmp / out.name,
                opts.n,
                opts.seed,
                opts.size,
                negatives=opts.negatives,
                depth=opts.depth,
                masks=opts.masks,
                png_level=opts.png_level,
                progress=None if progress is None else lambda i: progress(i + 1, opts.n),
                objects=opts.objects,
                shapes=opts.shapes,
                noise=opts.noise,
                clouds=opts.clouds,
            )
            rep = converters.write(ds, stage, opts.fmt, WriteOptions(images="copy"))
            if opts.fmt not in KEEPS_DEPTH and (opts.depth or opts.masks):
                rep.notes.append(_place_extras(ds, stage, opts.fmt))
            for s in ds.samples if opts.clouds else ():
                shutil.copyfile(tmp / out.name / f"{s.id}.txt", safe_join(stage, f"{s.id}.txt"))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    g = ds.grasps()
    return SynthReport(
        out=out,
        format=opts.fmt,
        samples=len(ds),
        grasps=len(g),
        positives=int(g.label.sum()),
        negatives=int((~g.label).sum()),
        files=rep.files,
        images=rep.images,
        seed=opts.seed,
        size=opts.size,
        grasps_written=rep.grasps,
        not_written_why=_why(rep.skips),
        notes=rep.notes,
    )


def _why(skips) -> dict[str, int]:
    """Grasps a writer left out, by reason."""
    out: Counter[str] = Counter()
    for sk in skips:
        out[sk.reason] += sk.count
    return dict(out)


def _place_extras(ds, stage: Path, fmt: str) -> str:
    """Depth and mask files for a format with no place for them: OUT/depth/, OUT/masks/."""
    for s in ds.samples:
        for src, sub in ((s.depth, "depth"), (s.mask, "masks")):
            if src is not None:
                dst = safe_join(stage, f"{sub}/{Path(src).name}")
                dst.parent.mkdir(exist_ok=True)
                shutil.copyfile(src, dst)
    return f"the {fmt} format has no depth or mask files: they are in depth/ and masks/"
