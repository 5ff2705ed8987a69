"""Safe YAML loading for the small YAML files datasets ship (ultralytics' ``data.yaml``):
PyYAML's safe loader (plain data, no Python objects) with the document bounded before anything
is built: at most :data:`MAX_BYTES` bytes on disk, no alias (``*name``, so no "billion laughs"
expansion, and no ``<<: *name`` merge), at most :data:`MAX_DEPTH` nested collections. Every
failure is one DataError naming the file and, where known, the line."""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from ..errors import DataError
from .base import read_text

MAX_BYTES = 1 << 20  # a data.yaml is a few hundred bytes; names of 10 000 classes fit
MAX_DEPTH = 16  # nested mappings / sequences (data.yaml needs 2)


class _Refused(yaml.YAMLError):
    def __init__(self, problem: str, mark) -> None:
        super().__init__(problem)
        self.problem = problem
        self.problem_mark = mark


class _Loader(yaml.SafeLoader):
    """The safe loader, refusing aliases and deep nesting while the node tree is composed
    (before any value is constructed)."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):  # type: ignore[no-untyped-def]
        if self.check_event(yaml.AliasEvent):
            ev = self.peek_event()
            raise _Refused(f"alias *{ev.anchor} not allowed (aliases are not read)", ev.start_mark)
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise _Refused(f"nested deeper than {MAX_DEPTH} levels", mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def load(path: Path | str) -> object:
    """The one YAML document of ``path`` as plain Python values (see the module docstring)."""
    size = os.stat(path).st_size
    if size > MAX_BYTES:
        raise DataError(f"YAML file of {size} bytes: more than the {MAX_BYTES} read", path)
    loader = _Loader(read_text(Path(path)))
    try:
        return loader.get_single_data()
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        line = None if mark is None else mark.line + 1
        what = "YAML refused" if isinstance(e, _Refused) else "malformed YAML"
        raise DataError(f"{what}: {getattr(e, 'problem', None) or e}", path, line) from None
    except (ValueError, OverflowError, RecursionError) as e:  # an int of > 4300 digits, ...
        raise DataError(f"YAML value not readable ({str(e)[:80]})", path) from None
    finally:
        loader.dispose()
