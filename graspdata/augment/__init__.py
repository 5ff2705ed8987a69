"""Grasp-aware augmentation on albumentations: images, their grasps and depth move together.

``GraspAugmenter(pipeline)(image, grasps, depth, seed=...)`` → ``(image, grasps, depth,
dropped)``; ``DefaultPipeline`` is the paper's crop / rotate / translate / scale / blur-or-sharpen;
``load_pipeline`` reads albumentations' JSON and refuses steps that break grasp geometry.
"""

from __future__ import annotations

# First, before any submodule: albumentations without its network update check or torch.
from . import _albumentations  # noqa: F401
from .augmenter import AugmentResult, GraspAugmenter
from .checks import RefusedTransform, check_transforms, refusal
from .pipeline import DefaultPipeline, FixedPipeline, from_dict, load_pipeline
from .seeding import sample_seed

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
