"""Safe XML parsing: :func:`parse` and :func:`iterparse` open one file and nothing else.

lxml with entity expansion, DTD loading and network access off, and a resolver that loads
nothing; a DOCTYPE with an internal or external subset (a DTD, entities) and XInclude are
refused, in any encoding. Comments and processing instructions are dropped, blank text too.
:func:`iterparse` streams: it holds about one chunk of the file and one child of the root.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

from lxml import etree

from ..errors import DataError


class _NoExternal(etree.Resolver):
    """Answers every request for an external DTD or entity with an empty document, so that no
    file or URL is opened whatever libxml2 is asked to load (a second line of defence: the
    options below already load nothing, and such documents are refused)."""

    def resolve(self, system_url, public_id, context):
        return self.resolve_string("", context)


# collect_ids stays at its default: collect_ids=False makes libxml2 (2.14) load external DTDs.
_OPTIONS = dict(
    resolve_entities=False,
    no_network=True,
    load_dtd=False,
    huge_tree=False,
    remove_blank_text=True,
    remove_comments=True,
    remove_pis=True,
)
CHUNK = 65536  # bytes iterparse feeds the parser at a time


def _parser() -> etree.XMLParser:
    p = etree.XMLParser(**_OPTIONS)
    p.resolvers.add(_NoExternal())
    return p


def _pull_parser(tags: tuple[str, ...] | None, head: bytes) -> etree.XMLPullParser:
    """A parser with :func:`_parser`'s hardening reporting the start and end of elements whose
    tag is in ``tags`` (every element's start when None) and of XInclude elements. ``head``:
    the file's first bytes (libxml2's push parser does not detect UTF-32 by itself)."""
    enc = next((e for sig, e in _UTF32 if head.startswith(sig)), None)
    if tags is None:
        p = etree.XMLPullParser(events=("start",), encoding=enc, **_OPTIONS)
    else:
        p = etree.XMLPullParser(
            events=("start", "end"), tag=(*tags, *_XINCLUDE), encoding=enc, **_OPTIONS
        )
    p.resolvers.add(_NoExternal())
    return p


_UTF32 = (
    (b"\xff\xfe\x00\x00", "UTF-32"),
    (b"\x00\x00\xfe\xff", "UTF-32"),
    (b"<\x00\x00\x00", "UTF-32LE"),
    (b"\x00\x00\x00<", "UTF-32BE"),
)


_PARSER = _parser()


def parse(path: Path) -> etree._Element:
    """The root element of ``path``; DataError for an unreadable or empty file, an XML syntax
    error (with its line; an undeclared entity is one), a DOCTYPE with an internal or external
    subset (DTD, entities: refused in any encoding, before parsing where the bytes show it) and
    an XInclude element. Nothing but ``path`` is ever opened."""
    path = path if isinstance(path, Path) else Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise _read_error(e, path) from None
    return _parse_bytes(data, path)


def _parse_bytes(data: bytes, path: Path) -> etree._Element:
    _check_head(data, True, path)
    try:
        root = etree.fromstring(data, _PARSER)
    except etree.XMLSyntaxError as e:
        raise DataError(f"XML syntax error: {e.msg}", path, e.lineno) from None
    _check_doctype(root, path)
    inc = next(root.iter(*_XINCLUDE), None)
    if inc is not None:
        raise _xinclude_error(inc, path)
    return root


def iterparse(path: Path, root: str, children: tuple[str, ...]) -> Iterator[etree._Element]:
    """Yields the root element of ``path`` (whose tag must be ``root``), then each child of it
    whose tag is in ``children``, complete. A file of one chunk (:data:`CHUNK`) is parsed
    whole, as :func:`parse` does (faster); a larger one is streamed, the root yielded at its
    start (attributes, no children yet) and the children read so far removed from the tree
    after each chunk (an element the caller keeps stays whole), so memory holds about one
    chunk and one child of the root, not the file. Refuses what :func:`parse` refuses."""
    path = path if isinstance(path, Path) else Path(path)
    try:
        with open(path, "rb") as f:
            chunk = f.read(CHUNK)
            if len(chunk) < CHUNK:
                top = _parse_bytes(chunk, path)
                _check_tag(top, root, path)
                yield top
                yield from (c for c in top if c.tag in children)
                return
            yield from _stream(f, chunk, path, root, children)
    except OSError as e:
        raise _read_error(e, path) from None


def _stream(f, chunk: bytes, path: Path, root: str, children: tuple[str, ...]):
    """:func:`iterparse` of a file larger than its first ``chunk``, read on from ``f``."""
    _check_head(chunk, False, path)
    head = chunk[:4]
    parser = _pull_parser((root, *children), head)
    probe = None  # finds the root when a chunk was read and no ``root`` element started
    top = None
    etree.clear_error_log()  # the thread's log, which a push parser's errors go to
    while True:
        try:
            parser.feed(chunk) if chunk else parser.close()
        except etree.XMLSyntaxError as e:
            if top is None:  # a refused DOCTYPE says so rather than what broke after it
                first = next(parser.read_events(), None)
                if first is not None:
                    _root(first[1], root, path)
            raise _syntax_error(e, path) from None
        for event, el in list(parser.read_events()):
            if event == "start":
                if top is None:
                    top = _root(el, root, path)
                    yield top
                elif el.tag.startswith(_XINCLUDE_NS):
                    raise _xinclude_error(el, path)
            elif top is not None and el.getparent() is top:
                yield el
        if top is None:
            probe = probe or _pull_parser(None, head)
            try:
                probe.feed(chunk) if chunk else probe.close()
            except etree.XMLSyntaxError as e:
                raise _syntax_error(e, path) from None
            first = next(probe.read_events(), None)
            if first is not None:
                _root(first[1], root, path)
        elif len(top) > 1:
            del top[:-1]  # complete; the last may still be being read
        if not chunk:
            return
        chunk = f.read(CHUNK)


def _root(el: etree._Element, tag: str, path: Path) -> etree._Element:
    """``el``'s document root, checked: its DOCTYPE and its tag."""
    top = el.getroottree().getroot()
    _check_doctype(top, path)
    _check_tag(top, tag, path)
    return top


def _check_tag(top: etree._Element, tag: str, path: Path) -> None:
    if top.tag != tag:
        raise DataError(f"root element is <{top.tag}>, not <{tag}>", path, top.sourceline)


def _check_head(data: bytes, whole: bool, path: Path) -> None:
    """The checks the bytes allow before parsing: an empty file (``whole``: ``data`` is all of
    it) and a DOCTYPE with a subset where the encoding shows it."""
    body = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    if whole and not body.strip():
        raise DataError("empty file", path)
    i = data.find(b"<!DOCTYPE")
    if i >= 0 and not _BARE_DOCTYPE.match(data, i) and (whole or data.find(b">", i) >= 0):
        raise DataError(_DOCTYPE_MSG, path, data.count(b"\n", 0, i) + 1)


def _check_doctype(root: etree._Element, path: Path) -> None:
    tree = root.getroottree()
    if tree.docinfo.internalDTD is not None and not _is_bare(tree):
        # A DOCTYPE in an encoding the byte scan cannot read (UTF-16, UTF-7, ...).
        raise DataError(_DOCTYPE_MSG, path)


def _read_error(e: OSError, path: Path) -> DataError:
    return DataError(f"cannot read the file: {e.strerror or e}", path)


def _syntax_error(e: etree.XMLSyntaxError, path: Path) -> DataError:
    """The first error libxml2 logged since :func:`iterparse` cleared the log (a push parser
    raises only a summary, "no element found", at its end)."""
    first = next((x for x in e.error_log if x.level >= etree.ErrorLevels.ERROR), None)
    if first is None:
        return DataError(f"XML syntax error: {e.msg}", path, e.lineno)
    return DataError(f"XML syntax error: {first.message}", path, first.line)


def _xinclude_error(el: etree._Element, path: Path) -> DataError:
    return DataError("XInclude element: refused (never followed)", path, el.sourceline)


_BARE_DOCTYPE = re.compile(rb"<!DOCTYPE\s+[^\s\[>]+\s*>")
_XINCLUDE_NS = ("{http://www.w3.org/2001/XInclude}", "{http://www.w3.org/2003/XInclude}")
_XINCLUDE = tuple(ns + "*" for ns in _XINCLUDE_NS)
_DOCTYPE_MSG = (
    "DOCTYPE with an internal or external subset (a DTD, entities): refused, nothing read "
    "(it could make the reader open other files or explode in size)"
)


def _is_bare(tree: etree._ElementTree) -> bool:
    """Whether the document's DOCTYPE is ``<!DOCTYPE name>``: no SYSTEM/PUBLIC id, no subset."""
    info = tree.docinfo
    bare = f"<!DOCTYPE {info.root_name}>"
    return info.doctype == bare and etree.tostring(tree).startswith(bare.encode() + b"\n")
