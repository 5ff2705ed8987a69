"""Where a sample's image (and depth, mask) file is, and which image files may be read or copied.

Every reader names the files it wants (``<filename>``, ``pcd0100r.png``, ``x_RGB.png``, a CSV
``image`` cell) and :func:`pick` takes the first one that exists among :func:`search`'s
candidates: beside the annotation, then the image folders beside the annotation's folder
(``JPEGImages/``, ``Images/``, ``images/``: Pascal VOC, ivalab), then the reading option
``images_dir``. A file is read only when its real path (symlinks followed) lies inside the
dataset folder, the image folders beside it, or ``images_dir``, unless the reading option
``allow_outside_images`` is set; a file found outside is a Skip naming it. The rule for users is
in docs/images.md.
"""

from __future__ import annotations

import errno
import os
import shutil
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import replace
from itertools import chain
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import DataError, Skip
from ..imageio import IMAGE_EXTS

if TYPE_CHECKING:
    from ..dataset import Dataset
    from .base import ReadOptions

_TRY_EXTS = IMAGE_EXTS + tuple(e.upper() for e in IMAGE_EXTS)
IMAGE_FOLDERS = ("JPEGImages", "Images", "images")
OUTSIDE = "outside the dataset folder"  # in every such Skip's reason (the CLI adds its hint)
#: How writers place image files (see :func:`place_file`).
IMAGE_MODES = ("copy", "link", "hardlink", "none")
LEFT_OUT = "image_left_out"  # Sample.meta key: the image was found outside, a reading Skip


def image_names(name: str) -> list[str]:
    """The file names an annotation's image name stands for: the name when it has an image
    extension; else the name with each image extension (either case), after the name itself
    when it has some other extension (``a.b`` may be ``a.b`` or ``a.b.png``). roLabelImg and
    many VOC sets write ``<filename>`` without its extension."""
    ext = os.path.splitext(name)[1]
    if ext.lower() in IMAGE_EXTS:
        return [name]
    return [*([name] if ext else []), *(name + e for e in _TRY_EXTS)]


def search_folders(
    annotation: Path,
    root: Path,
    images_dir: Path | None,
    siblings: Sequence[str] = (),
    listing: Listing | None = None,
) -> list[str]:
    """The folders looked in, in order, those that exist: the format's own ``siblings`` of
    the annotation's folder (OCID's ``rgb/``), the annotation's folder, the image folders
    beside it, then ``images_dir`` at the annotation's place under ``root`` and
    ``images_dir`` itself. Strings, not Paths: this runs for every sample."""
    d = os.path.dirname(os.fspath(annotation)) or "."
    up = os.path.join(d, os.pardir) if os.path.basename(d) in (".", "..") else os.path.dirname(d)

    def beside(names: Iterable[str]) -> list[str]:
        there = None if listing is None else listing.names(up)
        names = [n for n in names if there is None or _key(n) in there or _key(n) is None]
        return [f for f in (os.path.join(up, n) for n in names) if os.path.isdir(f)]

    folders = [*beside(siblings), d, *beside(IMAGE_FOLDERS)]
    if images_dir is not None:
        rel = os.path.relpath(d, root)
        extra = (
            [os.path.join(images_dir, rel)] if rel != "." and rel.split(os.sep)[0] != ".." else []
        )
        folders += [f for f in (*extra, os.fspath(images_dir)) if os.path.isdir(f)]
    return folders


def search(
    annotation: Path,
    root: Path,
    opts: ReadOptions,
    names: Sequence[str],
    siblings: Sequence[str] = (),
) -> Iterator[str]:
    """Candidate paths in order: in each of :func:`search_folders`, every name of ``names``."""
    listing = opts.listing
    if listing is None:
        for folder in search_folders(annotation, root, opts.images_dir, siblings):
            yield from (os.path.join(folder, n) for n in names)
        return
    keys = _keys(names)
    wanted = None if None in keys else frozenset(keys)
    for folder in listing.folders(annotation, root, opts.images_dir, siblings):
        there = listing.names(folder)
        if there is not None and wanted is not None and there.isdisjoint(wanted):
            continue  # the usual miss: no name is in the folder, one set operation
        for i, n in enumerate(names):
            if there is None or keys[i] is None or keys[i] in there:
                yield os.path.join(folder, n)


def allowed_folders(
    root: Path, images_dir: Path | None, siblings: Sequence[str] = ()
) -> list[Path]:
    """Real paths of the folders images may lie in: ``root``, the image folders (and the
    format's ``siblings``) beside it, for a dataset read from its ``Annotations/``, and
    ``images_dir``. A folder beside ``root`` that is a symlink does not carry its target in."""
    real = Path(os.path.realpath(root))
    out = [real, *(real.parent / f for f in (*siblings, *IMAGE_FOLDERS))]
    if images_dir is not None:
        out.append(Path(os.path.realpath(images_dir)))
    return out


def is_inside(path: Path, folders: Iterable[Path]) -> bool:
    """Whether the real path of ``path`` (every symlink followed) lies in one of ``folders``."""
    real = Path(os.path.realpath(path))
    return any(real.is_relative_to(f) for f in folders)


class Listing:
    """The names in each folder, listed once for a whole read, so that the image candidates
    that are not there cost no stat call each. Names are compared in lower case, and only
    plain ASCII names (a case-insensitive or normalising file system finds a file under
    another spelling): a candidate the listing may hold is still checked on disk."""

    def __init__(self) -> None:
        self._names: dict[str, frozenset[str] | None] = {}
        self._folders: dict[tuple, list[str]] = {}

    def names(self, folder: str) -> frozenset[str] | None:
        """The lower-case names in ``folder``; None when it cannot be listed."""
        if folder not in self._names:
            try:
                self._names[folder] = frozenset(n.lower() for n in os.listdir(folder or "."))
            except OSError:
                self._names[folder] = None
        return self._names[folder]

    def folders(
        self, annotation: Path, root: Path, images_dir: Path | None, siblings: Sequence[str]
    ) -> list[str]:
        """:func:`search_folders` with this listing, found once per annotation folder (the
        folders that exist are a snapshot of the read, as the names are)."""
        d = os.path.dirname(os.fspath(annotation))
        key = (d, None if images_dir is None else (os.fspath(root), images_dir), *siblings)
        if key not in self._folders:
            self._folders[key] = search_folders(annotation, root, images_dir, siblings, self)
        return self._folders[key]

    def may_hold(self, folder: str, name: str) -> bool:
        """False only when ``name`` is certainly not in ``folder`` (see the class)."""
        there, key = self.names(folder), _key(name)
        return there is None or key is None or key in there


def may_hold(opts: ReadOptions, folder: str, name: str) -> bool:
    """False where the read's listing (``opts.listing``) rules the file ``name`` in ``folder``
    out, with no stat; True where there is no listing or it cannot tell."""
    return opts.listing is None or opts.listing.may_hold(folder, name)


def _keys(names: Sequence[str]) -> list[str | None]:
    """:func:`_key` of each of ``names``: at once for plain ASCII names (the usual case)."""
    joined = "\x00".join(names)
    if joined.isascii() and all(s not in joined for s in _SEPS):
        low = joined.lower().split("\x00")
        if len(low) == len(names) and _ODD_NAMES.isdisjoint(low):
            return list(low)
    return [_key(n) for n in names]


_SEPS = tuple(s for s in (os.sep, os.altsep) if s)
_ODD_NAMES = frozenset(("", ".", ".."))


def _key(name: str) -> str | None:
    """``name`` as a :class:`Listing` holds it; None where a listing cannot tell."""
    plain = name.isascii() and os.sep not in name and name not in ("", ".", "..")
    plain = plain and (os.altsep is None or os.altsep not in name)
    return name.lower() if plain else None


def pick(
    candidates: Iterable[str | Path],
    annotation: Path,
    root: Path,
    opts: ReadOptions,
    what: str = "image",
    siblings: Sequence[str] = (),
) -> tuple[Path | None, Skip | None]:
    """The first candidate that is a file and may be read (see :func:`allowed_folders`).
    When none may but one exists, (None, a Skip naming it); when none exists, (None, None)."""
    outside: Path | None = None
    allowed: list[Path] | None = None
    for c in candidates:
        if not os.path.isfile(c):
            continue
        if opts.allow_outside_images:
            return Path(c), None
        if allowed is None:
            allowed = allowed_folders(root, opts.images_dir, siblings)
        if is_inside(Path(c), allowed):
            return Path(c), None
        outside = outside or Path(c)
    if outside is None:
        return None, None
    where = f"{root}" + ("" if opts.images_dir is None else f" and {opts.images_dir}")
    real = os.path.realpath(outside)
    really = "" if real == str(outside) else f" (really {real})"
    reason = (
        f"{what} {outside}{really} is {OUTSIDE} {where}: left out (`allow_outside_images` reads it)"
    )
    return None, Skip(str(annotation), reason, count=0)  # an image, not a grasp, is lost


def locate(
    annotation: Path,
    root: Path | None,
    opts: ReadOptions,
    names: Sequence[str],
    siblings: Sequence[str] = (),
    what: str = "image",
) -> tuple[Path | None, Skip | None]:
    """:func:`pick` over :func:`search`: the file one of ``names`` names, where the rule finds
    it. ``root`` None means the annotation's folder."""
    if not isinstance(root, Path):
        root = Path(root) if root is not None else Path(os.path.dirname(annotation) or ".")
    cands = search(annotation, root, opts, names, siblings)
    return pick(cands, annotation, root, opts, what, siblings)


def voc_image(
    annotation: Path,
    root: Path | None,
    opts: ReadOptions,
    filename: str | None,
    path_text: str | None,
) -> tuple[Path | None, Skip | None]:
    """A VOC XML's image: ``<filename>`` (see :func:`image_names`), then the XML's own stem
    (LabelImg names each XML after its image), in the search folders; then ``<path>`` (often
    the annotator's disk) where that file exists."""
    annotation = annotation if isinstance(annotation, Path) else Path(annotation)
    root = root if isinstance(root, Path) else annotation.parent if root is None else Path(root)
    names = dict.fromkeys(image_names(filename) if filename else ())
    names.update(dict.fromkeys(image_names(annotation.stem)))
    text = path_text.strip() if path_text else ""
    given = (  # only made when the search fails
        annotation.parent / t
        for t in (text,)
        if t and may_hold(opts, os.path.dirname(annotation) or ".", t)
    )
    cands: Iterable[str | Path] = chain(search(annotation, root, opts, list(names)), given)
    return pick(cands, annotation, root, opts)


def csv_image(
    annotation: Path, root: Path | None, opts: ReadOptions, cell: str, sample: str = ""
) -> tuple[Path | None, Skip | None]:
    """A CSV ``image`` cell: the path it names (relative to the CSV's folder, or absolute);
    where no file is there, its file name in the search folders. A named path where nothing
    exists and no file is found is kept (checks and writers report it)."""
    annotation = Path(annotation)
    root = Path(root) if root is not None else annotation.parent
    named = Path(cell) if os.path.isabs(cell) else annotation.parent / cell
    cands: list[str | Path] = [
        named,
        *search(annotation, root, opts, [Path(cell.replace("\\", "/")).name]),
    ]
    found, skip = pick(cands, annotation, root, opts, f"sample {sample!r} image")
    if found is None and skip is None and not os.path.exists(named):
        return named, None
    return found, skip


# -- writing ------------------------------------------------------------------------------------
def unplaced(ds: Dataset, mode: str) -> tuple[Dataset, list[Skip]]:
    """For ``mode`` "copy" / "link": the dataset with the image of every sample whose image
    file does not exist set to None, and a Skip for each (the writers then write the
    annotation alone), except where reading already left the image out (``meta[LEFT_OUT]``).
    "none" changes nothing."""
    if mode == "none":
        return ds, []
    done = {"copy": "copied", "link": "linked"}.get(mode, "placed")
    skips: list[Skip] = []
    samples = []
    for s in ds.samples:
        if s.image is None and s.meta.get(LEFT_OUT):
            pass  # counted when read
        elif s.image is None or not os.path.isfile(s.image):
            why = "no image file found" if s.image is None else f"image {s.image} does not exist"
            skips.append(
                Skip(str(s.annotation or s.id), f"sample {s.id!r}: {why}, none {done}", count=0)
            )
            s = replace(s, image=None)
        samples.append(s)
    return (replace(ds, samples=samples) if skips else ds), skips


def place_file(src: Path, dst: Path, mode: str) -> bool:
    """Copy or symlink ``src`` to ``dst`` (mode "copy" / "link"); "none" does nothing;
    "hardlink" makes a hard link where the file system allows one, else a copy: for files the
    caller made and removes afterwards (augment's scratch images), where it is a copy that
    costs nothing. Returns whether a file was placed."""
    if mode == "none" or src is None:
        return False
    src = Path(src)
    if not src.is_file():
        raise DataError("image file not found", src)
    dst.parent.mkdir(parents=True, exist_ok=True)
    if mode not in IMAGE_MODES:
        raise ValueError(f"unknown image mode {mode!r}")
    try:
        if mode == "link":  # relative: the output moves with its source (a file it reads
            # through the link must still lie in a folder the reader allows: docs/images.md)
            os.symlink(os.path.relpath(src.resolve(), dst.parent.resolve()), dst)
        elif mode == "hardlink" and _hard_link(src, dst):
            pass
        else:
            shutil.copyfile(src, dst)
    except OSError as e:
        if e.filename is not None:
            raise
        raise OSError(e.errno, e.strerror, str(dst)) from e  # write() errors name no file
    return True


def _hard_link(src: Path, dst: Path) -> bool:
    """Whether ``dst`` could be made a hard link to ``src`` (not across file systems, nor
    where the file system has none)."""
    try:
        os.link(src, dst)
    except OSError as e:
        if e.errno in (errno.EXDEV, errno.EPERM, errno.EMLINK, errno.ENOTSUP, errno.EOPNOTSUPP):
            return False
        raise
    return True
