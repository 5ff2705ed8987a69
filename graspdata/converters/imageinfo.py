"""Image size and layout from a file's header (PNG, JPEG, BMP), without decoding pixels."""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}  # IHDR colour type → decoded channels


@dataclass(frozen=True)
class ImageHeader:
    """What a header says. ``channels`` as decoded (a palette PNG decodes to 3); ``color_type``
    is the PNG IHDR colour type (None for other formats)."""

    format: str
    width: int
    height: int
    channels: int
    bit_depth: int = 8
    color_type: int | None = None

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


def _jpeg_header(f) -> ImageHeader | None:
    f.seek(2)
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
            return ImageHeader("jpeg", w, h, seg[5], seg[0])
        f.seek(length - 2, 1)
