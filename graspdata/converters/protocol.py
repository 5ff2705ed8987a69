"""The ``Format`` protocol: what a format module (``cornell``, ``csv``, ...) defines.

A format is a module, not a class: its functions and constants are the protocol's members,
so ``isinstance(module, Format)`` checks that a module has them all and a type checker checks
their types wherever a module is used as a ``Format``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol, runtime_checkable

from ..dataset import Dataset, Sample
from ..errors import Skip
from .base import ReadOptions, WriteOptions, WriteReport


@runtime_checkable
class Format(Protocol):
    """One annotation format.

    Capabilities (what the format's files can hold; its writer leaves out, with a Skip or a
    note, what they cannot): ``HOLDS_NEGATIVES`` negative grasps, ``HOLDS_NAMES`` grasp names,
    ``HOLDS_SCORES`` grasp scores, ``HOLDS_QUADS`` kept corners that are not a rectangle (else
    written as their first-edge rectangle), ``HOLDS_DEPTH`` / ``HOLDS_MASKS`` a depth / mask
    image per sample, ``HOLDS_EMPTY`` a sample without grasps. ``ANGLE_UNIT``: "rad" or "deg"
    as the files store angles, None where they store corners only. ``DATA``: the
    :attr:`GraspSet.data <graspdata.schema.GraspSet.data>` columns its reader fills and its
    writer writes back.
    """

    NAME: str
    HOLDS_NEGATIVES: bool
    HOLDS_NAMES: bool
    HOLDS_SCORES: bool
    HOLDS_QUADS: bool
    HOLDS_DEPTH: bool
    HOLDS_MASKS: bool
    HOLDS_EMPTY: bool
    ANGLE_UNIT: str | None
    DATA: tuple[str, ...]

    def find(self, root: Path) -> list[Path]:
        """Its annotation files under ``root`` (a folder or one file), sorted, recursively,
        never editor backups (``*~``); one per sample where a sample has several files."""
        ...

    def sniff(self, path: Path) -> bool:
        """Whether one file looks like this format (used by ``detect``)."""
        ...

    def read_file(
        self, path: Path, root: Path | None = None, opts: ReadOptions | None = None
    ) -> tuple[list[Sample], list[Skip]]:
        """The samples of one annotation file and a Skip for every record it leaves out;
        DataError (file, line) for a file that cannot be read at all. A sample's image, depth
        and mask files are found with :func:`.images.locate`."""
        ...

    def write(self, ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
        """Write ``ds`` into the (staging) folder ``out``, every path through
        :func:`graspdata.outputs.safe_join`."""
        ...
