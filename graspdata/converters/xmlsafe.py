"""Safe XML parsing: :func:`parse` opens one file and nothing else.

lxml with entity expansion, DTD loading and network access off, and a resolver that loads
nothing; a DOCTYPE with an internal or external subset (a DTD, entities) and XInclude are
refused, in any encoding. Comments and processing instructions are dropped, blank text too.
"""

from __future__ import annotations

import re
from pathlib import Path

from lxml import etree

from ..errors import DataError


class _NoExternal(etree.Resolver):
    """Answers every request for an external DTD or entity with an empty document, so that no
    file or URL is opened whatever libxml2 is asked to load (a second line of defence: the
    options below already load nothing, and such documents are refused)."""

    def resolve(self, system_url, public_id, context):
        return self.resolve_string("", context)


def _parser() -> etree.XMLParser:
    # collect_ids stays at its default: collect_ids=False makes libxml2 (2.14) load external DTDs.
    p = etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        huge_tree=False,
        remove_blank_text=True,
        remove_comments=True,
        remove_pis=True,
    )
    p.resolvers.add(_NoExternal())
    return p


_PARSER = _parser()


def parse(path: Path) -> etree._Element:
    """The root element of ``path``; DataError for an unreadable or empty file, an XML syntax
    error (with its line; an undeclared entity is one), a DOCTYPE with an internal or external
    subset (DTD, entities: refused in any encoding, before parsing where the bytes show it) and
    an XInclude element. Nothing but ``path`` is ever opened."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise DataError(f"cannot read the file: {e.strerror or e}", path) from None
    body = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    if not body.strip():
        raise DataError("empty file", path)
    i = data.find(b"<!DOCTYPE")
    if i >= 0 and not _BARE_DOCTYPE.match(data, i):
        raise DataError(_DOCTYPE_MSG, path, data.count(b"\n", 0, i) + 1)
    try:
        root = etree.fromstring(data, _PARSER)
    except etree.XMLSyntaxError as e:
        raise DataError(f"XML syntax error: {e.msg}", path, e.lineno) from None
    tree = root.getroottree()
    if tree.docinfo.internalDTD is not None and not _is_bare(tree):
        # A DOCTYPE in an encoding the byte scan cannot read (UTF-16, UTF-7, ...).
        raise DataError(_DOCTYPE_MSG, path)
    inc = next(root.iter(*_XINCLUDE), None)
    if inc is not None:
        raise DataError("XInclude element: refused (never followed)", path, inc.sourceline)
    return root


_BARE_DOCTYPE = re.compile(rb"<!DOCTYPE\s+[^\s\[>]+\s*>")
_XINCLUDE = ("{http://www.w3.org/2001/XInclude}*", "{http://www.w3.org/2003/XInclude}*")
_DOCTYPE_MSG = (
    "DOCTYPE with an internal or external subset (a DTD, entities): refused, nothing read "
    "(it could make the reader open other files or explode in size)"
)


def _is_bare(tree: etree._ElementTree) -> bool:
    """Whether the document's DOCTYPE is ``<!DOCTYPE name>``: no SYSTEM/PUBLIC id, no subset."""
    info = tree.docinfo
    bare = f"<!DOCTYPE {info.root_name}>"
    return info.doctype == bare and etree.tostring(tree).startswith(bare.encode() + b"\n")
