"""Grasp-aware augmentation on albumentations: images, their grasps and depth move together.

``GraspAugmenter(pipeline)(image, grasps, depth, seed=...)`` → ``(image, grasps, depth,
dropped)``; ``DefaultPipeline`` is the paper's crop / rotate / translate / scale / blur-or-sharpen;
``load_pipeline`` reads albumentations' JSON and refuses steps that break grasp geometry.

The names below are loaded on first use, and with them albumentations, quietly (see
``_albumentations``: no network update check, no torch): a process that only imports a
submodule (``augment`` with worker processes, whose parent never augments) skips that import.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .augmenter import AugmentResult, GraspAugmenter
    from .checks import RefusedTransform, check_transforms, refusal
    from .pipeline import DefaultPipeline, FixedPipeline, from_dict, load_pipeline
    from .seeding import sample_seed

_HOME = {
    "AugmentResult": "augmenter",
    "GraspAugmenter": "augmenter",
    "RefusedTransform": "checks",
    "check_transforms": "checks",
    "refusal": "checks",
    "DefaultPipeline": "pipeline",
    "FixedPipeline": "pipeline",
    "from_dict": "pipeline",
    "load_pipeline": "pipeline",
    "sample_seed": "seeding",
}
__all__ = [
    "AugmentResult",
    "DefaultPipeline",
    "FixedPipeline",
    "GraspAugmenter",
    "RefusedTransform",
    "check_transforms",
    "from_dict",
    "load_pipeline",
    "refusal",
    "sample_seed",
]


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from . import _albumentations  # noqa: F401  (albumentations, imported quietly)

    value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
    globals()[name] = value
    return value
