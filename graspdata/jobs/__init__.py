"""What each command does, as library calls: one module per job.

A job takes its options (a frozen dataclass, or keywords) and an optional
``progress(done, total)`` callback, does the work, and returns a report: a dataclass whose
``to_dict()`` is what the command's ``--json`` prints. Its errors are graspdata errors whose
messages name library options, never command-line flags. Import the job modules one by one:
``graspdata.jobs.augment`` loads albumentations, ``graspdata.jobs.predict`` and ``train`` torch.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from pathlib import Path

from ..errors import Skip

#: ``progress(done, total)``: called as the work goes on; None for no calls.
Progress = Callable[[int, int], None] | None


def as_paths(opts, *names: str) -> None:
    """Make the named fields of a frozen options dataclass Paths (None stays None), so that
    callers may give strings."""
    for name in names:
        value = getattr(opts, name)
        if value is not None and not isinstance(value, Path):
            object.__setattr__(opts, name, Path(value))


# What varies between records of one reason: quoted names, paths, numbers.
_VARYING = re.compile(r"'[^']*'|\"[^\"]*\"|\S*[/\\]\S*|\d+(?:\.\d+)?")


def reason_key(reason: str) -> str:
    """``reason`` with its names, paths and numbers masked: the reasons of one kind (one
    sample's missing image and another's) share a key, so that they are told as one."""
    return _VARYING.sub("#", reason)


def loss_reasons(skips: Iterable[Skip]) -> list[tuple[str, int]]:
    """(reason, grasps lost) for each kind of reason that lost grasps, most first; each
    told by its first reason."""
    lost: dict[str, int] = {}
    first: dict[str, str] = {}
    for s in skips:
        if s.count:
            key = reason_key(s.reason)
            first.setdefault(key, s.reason)
            lost[key] = lost.get(key, 0) + s.count
    return [(first[k], n) for k, n in sorted(lost.items(), key=lambda kv: -kv[1])]
