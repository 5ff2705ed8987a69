"""Upper bounds, checked before anything is allocated: on the sizes a user chooses, so that a
typo (``100000x100000``) is a usage error instead of tens of GB of memory, and on what an input
file may declare or hold (arrays, JSON nesting and numbers), so that a crafted file is a data
error instead of a crash."""

from __future__ import annotations

from .errors import UsageError

#: Largest image side in pixels that graspdata makes (synthetic scenes, depth images from
#: point clouds, augmentation crops): an 8192 × 8192 RGB image is 192 MiB.
MAX_IMAGE_SIDE = 8192
#: Largest network input side of the trainer (letterboxed images, a few GB of activations).
MAX_INPUT_SIZE = 2048
#: Largest channel count of a model config value a checkpoint may name (``head_channels``).
MAX_CHANNELS = 4096
#: Largest data of one ``.npy`` file, or of all members of one ``.npz`` file, in bytes (a
#: GraspNet-1Billion label file is a few MB, a 640 × 480 float32 map 1.2 MB).
MAX_ARRAY_BYTES = 1 << 30
#: Deepest nesting of arrays and objects in a JSON input (a predictions file with poses: 8).
MAX_JSON_DEPTH = 64
#: Longest number in a JSON input, in characters (a float64 needs at most 24).
MAX_JSON_NUMBER = 100


def check_image_size(what: str, size: tuple[int, int]) -> tuple[int, int]:
    """``size`` (width, height) unchanged; UsageError naming the bound when a side is over it."""
    if max(size) > MAX_IMAGE_SIDE:
        raise UsageError(
            f"{what}: {size[0]}x{size[1]} is too large; each side may be at most "
            f"{MAX_IMAGE_SIDE} px"
        )
    return size
