"""graspdata: planar robotic-grasp datasets in one five-parameter schema (x, y, w, h, θ)."""

from .dataset import Dataset, Sample
from .errors import DataError, GraspdataError, Skip, UsageError
from .imageio import read_image
from .schema import GraspSet, corners_from_params, params_from_corners, wrap_pi

__version__ = "0.1.0"
__all__ = [
    "DataError",
    "Dataset",
    "GraspSet",
    "GraspdataError",
    "Sample",
    "Skip",
    "UsageError",
    "corners_from_params",
    "params_from_corners",
    "read",
    "read_image",
    "score",
    "wrap_pi",
    "write",
]
_LAZY = ("read", "write", "score")  # graspdata.api, imported on first use


def __getattr__(name: str):
    if name in _LAZY:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'graspdata' has no attribute {name!r}")
