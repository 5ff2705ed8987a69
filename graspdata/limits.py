"""Upper bounds on the sizes a user chooses, checked before anything is allocated, so that a
typo (``100000x100000``) is a usage error instead of tens of GB of memory."""

from __future__ import annotations

from .errors import UsageError

#: Largest image side in pixels that graspdata makes (synthetic scenes, depth images from
#: point clouds, augmentation crops): an 8192 × 8192 RGB image is 192 MiB.
MAX_IMAGE_SIDE = 8192
#: Largest network input side of the trainer (letterboxed images, a few GB of activations).
MAX_INPUT_SIZE = 2048


def check_image_size(what: str, size: tuple[int, int]) -> tuple[int, int]:
    """``size`` (width, height) unchanged; UsageError naming the bound when a side is over it."""
    if max(size) > MAX_IMAGE_SIDE:
        raise UsageError(
            f"{what}: {size[0]}x{size[1]} is too large; each side may be at most "
            f"{MAX_IMAGE_SIDE} px"
        )
    return size
