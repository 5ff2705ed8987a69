"""Augmented copies of a dataset, images and grasps together (``graspdata augment``): N
copies of every sample, written in a target format, atomically, identically whatever the
number of workers.

Each sample's images are decoded once and its copies made in one task
(:func:`graspdata.augment.sample.augment_sample`); copy k of sample ``id`` draws from
``sample_seed(seed, id, k)``, so neither worker count nor order matters.
Augmented images go to a hidden scratch folder inside the staging folder; the format's writer
then places them in its own layout (hard links where the file system allows, else copies) and
the scratch folder is removed, so
DST appears whole or not at all.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import converters, workers
from ..augment.augmenter import GraspAugmenter
from ..augment.pipeline import Pipeline
from ..augment.sample import Encoding, SampleResult, augment_sample
from ..converters.base import ReadOptions, WriteOptions
from ..dataset import Dataset, Sample
from ..errors import Skip, UsageError
from ..outputs import check_not_input, staged_dir
from . import Progress, as_paths
from .convert import skip_dict

SCRATCH = ".graspdata-augment"


@dataclass(frozen=True)
class AugmentOptions:
    """``copies`` of every sample of ``src`` through ``pipeline``, into ``dst`` as ``dst_fmt``
    (None: the source's format); copy k of sample ``id`` is drawn from (``seed``, id, k).
    ``encoding``: how the new images are encoded. ``jobs``: worker processes (reading too)."""

    src: Path
    dst: Path
    pipeline: Pipeline
    copies: int = 1
    seed: int = 0
    src_fmt: str | None = None
    dst_fmt: str | None = None
    read: ReadOptions = field(default_factory=ReadOptions)
    jobs: int = 1
    overwrite: bool = False
    encoding: Encoding = field(default_factory=Encoding)

    def __post_init__(self) -> None:
        as_paths(self, "src", "dst")


@dataclass
class AugmentReport:
    source: str
    from_format: str
    to_format: str
    copies: int
    seed: int
    samples_in: int = 0
    samples_out: int = 0
    grasps_in: int = 0
    grasps_out: int = 0
    dropped: int = 0
    read_skipped: int = 0
    files: int = 0
    images: int = 0
    image_bytes: int = 0  # the augmented images as encoded (depth and masks not counted)
    encoding: dict = field(default_factory=dict)
    write_skipped: int = 0
    skips: list[Skip] = field(default_factory=list)  # what the writer left out
    notes: list[str] = field(default_factory=list)
    pipeline: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {**self.__dict__, "skips": [skip_dict(s) for s in self.skips]}


_WORKER: dict = {}


def _init_worker(pipeline: Pipeline) -> None:
    import cv2

    cv2.setNumThreads(1)  # one process per core; OpenCV's own threads only oversubscribe
    _WORKER["aug"] = GraspAugmenter(pipeline)


def _worker_task(args) -> SampleResult:
    return augment_sample(_WORKER["aug"], *args)


#: What the workers' fork server imports once: this module and albumentations (quietly). This
#: process imports albumentations only when it augments itself (one job).
PRELOAD = [__name__, "graspdata.augment._albumentations"]


def start_workers_early(jobs: int) -> None:
    """Start the fork server now (it imports albumentations, ~0.5 s) so that its start-up
    overlaps with the caller's; a no-op for one job."""
    if jobs > 1:
        workers.start_forkserver(PRELOAD)


def _check_writer(fmt: str, encoding: Encoding) -> None:
    try:
        mod = converters.get(fmt)
    except ImportError as e:
        raise UsageError(f"the {fmt!r} format cannot be written here ({e})") from None
    if not hasattr(mod, "write"):
        raise UsageError(f"the {fmt!r} format has no writer")
    only = getattr(mod, "IMAGE_SUFFIX", None)
    if encoding.suffix is not None and only is not None and encoding.suffix != only:
        raise UsageError(
            f"the {fmt!r} format stores {only} images only ({encoding.suffix} images would be "
            "re-encoded)"
        )


def augment(opts: AugmentOptions, progress: Progress = None) -> AugmentReport:
    """Read ``opts.src`` and write its augmented copies (:func:`augment_dataset`)."""
    check_not_input(opts.dst, opts.src, opts.read.images_dir, folder=True)
    start_workers_early(opts.jobs)
    ds = converters.read(opts.src, opts.src_fmt, opts.read, jobs=opts.jobs)
    return augment_dataset(
        ds,
        opts.dst,
        opts.pipeline,
        opts.copies,
        opts.seed,
        opts.dst_fmt,
        opts.jobs,
        opts.overwrite,
        str(opts.src),
        progress,
        opts.encoding,
    )


def augment_dataset(
    ds: Dataset,
    dst: Path,
    pipeline: Pipeline,
    copies: int,
    seed: int = 0,
    to_format: str | None = None,
    jobs: int = 1,
    overwrite: bool = False,
    source: str = "",
    progress: Progress = None,
    encoding: Encoding | None = None,
) -> AugmentReport:
    """Write ``copies`` augmented copies of every sample of ``ds`` into ``dst`` in format
    ``to_format`` (default: the dataset's own), images encoded as ``encoding`` says.
    ``progress(done, total)`` in samples, from (0, total) on. Raises before writing anything
    for bad options; on any error DST is untouched. ``seconds["cpu"]``: the CPU time of the
    work on samples, summed over the workers."""
    encoding = encoding or Encoding()
    if copies < 1:
        raise UsageError(f"copies must be at least 1, got {copies}")
    if seed < 0:
        raise UsageError(f"seed must be a non-negative integer, got {seed}")
    fmt = to_format or ds.format
    if not fmt:
        raise UsageError("no target format given and the source format is unknown")
    _check_writer(fmt, encoding)
    rep = AugmentReport(source, ds.format, fmt, copies, seed, pipeline=pipeline.describe())
    rep.encoding = {k: v for k, v in vars(encoding).items() if v is not None}
    rep.samples_in = len(ds)
    rep.read_skipped = ds.n_skipped
    secs = {"decode": 0.0, "augment": 0.0, "encode": 0.0, "write": 0.0, "cpu": 0.0}
    start = time.perf_counter()
    out: list[Sample] = []
    with staged_dir(Path(dst), overwrite=overwrite) as stage:
        scratch = stage / SCRATCH
        name = Path(dst).resolve().name or "images"
        tasks = [(s, copies, seed, scratch, name, encoding) for s in ds.samples]
        if progress is not None:
            progress(0, len(tasks))
        if jobs > 1 and len(tasks) > 1:
            with workers.pool(
                min(jobs, len(tasks)),
                _init_worker,
                (pipeline,),
                mp_context=workers.forkserver_context(PRELOAD),
            ) as ex:
                # small chunks: a worker left with the last big one idles the others
                chunk = max(1, min(8, len(tasks) // (32 * jobs)))
                results = ex.map(_worker_task, tasks, chunksize=chunk)
                _collect(results, rep, secs, out, progress)
        else:
            aug = GraspAugmenter(pipeline)

            results = (augment_sample(aug, *t) for t in tasks)
            _collect(results, rep, secs, out, progress)
        t0 = time.perf_counter()
        wrep = converters.write(
            Dataset(samples=out, format=fmt), stage, fmt, WriteOptions(images="hardlink")
        )
        shutil.rmtree(scratch, ignore_errors=True)
        secs["write"] = time.perf_counter() - t0
    rep.samples_out = len(out)
    rep.files, rep.images = wrep.files, wrep.images
    rep.write_skipped = sum(s.count for s in wrep.skips)
    rep.skips, rep.notes = list(wrep.skips), list(wrep.notes)
    secs["total"] = time.perf_counter() - start  # wall time; the others are summed over workers
    rep.seconds = {k: round(v, 3) for k, v in secs.items()}
    return rep


def _collect(results, rep: AugmentReport, secs: dict, out: list, progress: Progress) -> None:
    for done, r in enumerate(results, 1):
        out.extend(r.samples)
        rep.grasps_in += r.grasps_in
        rep.grasps_out += r.grasps_out
        rep.dropped += r.dropped
        secs["decode"] += r.decode_s
        secs["augment"] += r.augment_s
        secs["encode"] += r.encode_s
        secs["cpu"] += r.cpu_s
        rep.image_bytes += r.image_bytes
        if progress is not None:
            progress(done, rep.samples_in)
