"""Image size and layout from a file's header (PNG, JPEG, BMP), without decoding pixels.

A JPEG's size is the **displayed** size: its EXIF orientation (tag 0x0112 of the APP1 Exif
segment) is applied, as OpenCV's ``imread`` applies it to the pixels (and
:mod:`graspdata.imageio` does), so orientations 5–8 (a quarter turn, or a transpose) swap
width and height. ultralytics' ``exif_size`` swaps for 6 and 8 only, the two that cameras
write; 5 and 7 (a turn and a mirror) are the same size question and OpenCV turns them too.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}  # IHDR colour type → decoded channels


@dataclass(frozen=True)
class ImageHeader:
    """What a header says. ``width`` and ``height`` as displayed (see the module docstring);
    ``channels`` as decoded (a palette PNG decodes to 3); ``color_type`` is the PNG IHDR
    colour type (None for other formats); ``orientation`` the EXIF orientation (1–8, 1 for
    none) that turns the stored pixels into the displayed ones."""

    format: str
    width: int
    height: int
    channels: int
    bit_depth: int = 8
    color_type: int | None = None
    orientation: int = 1

    @property
    def size(self) -> tuple[int, int]:
        return self.width, self.height

    @property
    def is_rgb8_png(self) -> bool:
        """An 8-bit, 3-channel PNG (colour type 2): what the GG-CNN family's loaders expect."""
        return self.format == "png" and self.bit_depth == 8 and self.color_type == 2


def read_header(path: Path | str | None) -> ImageHeader | None:
    """The header of a PNG, JPEG or BMP file; None for other or unreadable files."""
    if path is None:
        return None
    try:
        with open(path, "rb") as f:
            return header_of(f)
    except OSError:
        return None


def header_of(f: BinaryIO) -> ImageHeader | None:
    """:func:`read_header` of an open binary file (or ``io.BytesIO`` of a file's bytes)."""
    try:
        head = f.read(32)
        if head.startswith(PNG_SIGNATURE) and len(head) >= 26 and head[12:16] == b"IHDR":
            w, h = struct.unpack(">II", head[16:24])
            return ImageHeader("png", w, h, _PNG_CHANNELS.get(head[25], 3), head[24], head[25])
        if head.startswith(b"BM") and len(head) >= 30:
            w, h = struct.unpack("<ii", head[18:26])
            (bits,) = struct.unpack("<H", head[28:30])
            return ImageHeader("bmp", w, abs(h), 1 if bits <= 8 else bits // 8)
        if head.startswith(b"\xff\xd8"):
            return _jpeg_header(f)
    except (OSError, struct.error, IndexError):
        return None
    return None


def image_size(path: Path | str | None) -> tuple[int, int] | None:
    """(width, height) from the header, or None."""
    hdr = read_header(path)
    return None if hdr is None else hdr.size


def _jpeg_header(f: BinaryIO) -> ImageHeader | None:
    """The frame header (SOFn) of a JPEG, with the orientation of an APP1 Exif segment before
    it (where the JPEG/Exif standard puts it)."""
    f.seek(2)
    orientation = 1
    while True:
        b = f.read(1)
        while b == b"\xff":
            b = f.read(1)
        if not b:
            return None
        marker = b[0]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            continue
        (length,) = struct.unpack(">H", f.read(2))
        if length < 2:
            return None
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            seg = f.read(6)
            h, w = struct.unpack(">HH", seg[1:5])
            if orientation >= 5:
                w, h = h, w
            return ImageHeader("jpeg", w, h, seg[5], seg[0], orientation=orientation)
        if marker == 0xE1 and orientation == 1:
            orientation = exif_orientation(f.read(length - 2))
            continue
        f.seek(length - 2, 1)


def exif_orientation(app1: bytes) -> int:
    """The Orientation tag (0x0112) of IFD0 of an APP1 segment's body (``Exif\\0\\0`` and a
    TIFF structure); 1 where there is none, or it is not a value 1–8 (as OpenCV takes it)."""
    if not app1.startswith(b"Exif\x00\x00") or len(app1) < 14:
        return 1
    tiff = app1[6:]
    order = {b"II": "<", b"MM": ">"}.get(tiff[:2])
    if order is None:
        return 1
    try:
        (ifd,) = struct.unpack_from(order + "I", tiff, 4)
        (count,) = struct.unpack_from(order + "H", tiff, ifd)
        for i in range(min(count, (len(tiff) - ifd - 2) // 12)):
            tag, kind, n = struct.unpack_from(order + "HHI", tiff, ifd + 2 + 12 * i)
            if tag == 0x0112:
                if kind != 3 or n < 1:  # SHORT
                    return 1
                (v,) = struct.unpack_from(order + "H", tiff, ifd + 2 + 12 * i + 8)
                return v if 1 <= v <= 8 else 1
    except struct.error:
        return 1
    return 1
