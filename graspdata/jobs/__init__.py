"""What each command does, as library calls: one module per job.

A job takes its options (a frozen dataclass, or keywords) and an optional
``progress(done, total)`` callback, does the work, and returns a report: a dataclass whose
``to_dict()`` is what the command's ``--json`` prints. Its errors are graspdata errors whose
messages name library options, never command-line flags. Import the job modules one by one:
``graspdata.jobs.augment`` loads albumentations, ``graspdata.jobs.predict`` and ``train`` torch.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

#: ``progress(done, total)``: called as the work goes on; None for no calls.
Progress = Callable[[int, int], None] | None


def as_paths(opts, *names: str) -> None:
    """Make the named fields of a frozen options dataclass Paths (None stays None), so that
    callers may give strings."""
    for name in names:
        value = getattr(opts, name)
        if value is not None and not isinstance(value, Path):
            object.__setattr__(opts, name, Path(value))
