"""GraspAugmenter: one albumentations pipeline applied to an image, its grasps and its depth.

Grasps travel as their four corners, keypoints in ``format="xy"`` with ``remove_invisible=False``,
tied to their grasp and corner by label fields, and are rebuilt with the schema's first-edge
rule (:meth:`GraspSet.with_corners`). Depth (and an object mask) go through albumentations as
mask targets: only the geometric steps touch them, with nearest-neighbour resampling, so no
depth is invented across object edges and blur/colour steps never reach them.

Fits a torch ``Dataset.__getitem__``: no torch import, one augmenter per worker, a seed per call.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import NamedTuple

import cv2
import numpy as np

from ..errors import DataError, UsageError
from ..geometry import first_edge_rectangles, is_rectangle
from ..schema import GraspSet
from .checks import similarity_error
from .pipeline import DefaultPipeline, FixedPipeline, Pipeline
from .seeding import random_state

#: Largest distortion of a grasp's corner distances (px, plus this fraction of its size) that
#: still counts as a similarity; above it the pipeline is reported as breaking rectangles.
SIMILARITY_TOL_PX = 0.1
SIMILARITY_TOL_REL = 0.005


_COMPOSES = ("Compose", "ReplayCompose")


class AugmentResult(NamedTuple):
    image: np.ndarray
    grasps: GraspSet
    depth: np.ndarray | None
    dropped: int
    mask: np.ndarray | None = None
    #: For each output grasp, its index in the input set (the grasps kept, in order).
    kept: np.ndarray | None = None


def _as_pipeline(pipeline) -> Pipeline:
    if pipeline is None:
        return DefaultPipeline()
    if hasattr(pipeline, "build") and hasattr(pipeline, "size_dependent"):
        return pipeline
    from ._albumentations import load

    load()  # albumentations, imported quietly, before its submodules
    from albumentations.core.composition import BaseCompose

    if isinstance(pipeline, BaseCompose) and type(pipeline).__name__ in _COMPOSES:
        return FixedPipeline(list(pipeline.transforms))
    if isinstance(pipeline, Sequence):
        return FixedPipeline(list(pipeline))
    return FixedPipeline([pipeline])


def snap_rectangles(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Grasps that were exact rectangles before come out as exact rectangles: albumentations
    rounds keypoints to float32 (≈1e-4 px at 1000 px), which would make every rectangle a
    'hand-clicked quad' to the writers. Other quads (real Cornell clicks) are left as moved."""
    if not len(before):
        return after
    exact = is_rectangle(before)
    if not exact.any():
        return after
    out = after.copy()
    out[exact] = first_edge_rectangles(after[exact])
    return out


class GraspAugmenter:
    """Apply ``pipeline`` (a :class:`DefaultPipeline`, a loaded :class:`FixedPipeline`, an
    ``A.Compose`` or a list of transforms; checked, refused steps raise) to samples.

    Call it with a seed (an int) or a numpy ``rng`` to draw one from; the same seed gives the
    same output. Grasps whose centre leaves the output image (0 ≤ x < W, 0 ≤ y < H) or whose
    corners are not finite are dropped and counted; the others keep all four corners even
    where some lie outside. Raises UsageError if the pipeline turns rectangles into other
    shapes (checked on every call) or changes the number of corners.
    """

    def __init__(self, pipeline=None):
        self.pipeline = _as_pipeline(pipeline)
        self._composes: dict = {}

    def __getstate__(self) -> dict:
        # Pickled into DataLoader / pool workers: the pipeline only, Composes are rebuilt there.
        return {"pipeline": self.pipeline, "_composes": {}}

    def compose(self, width: int, height: int):
        """The albumentations Compose used for images of this size (built once, cached)."""
        key = (width, height) if self.pipeline.size_dependent else None
        c = self._composes.get(key)
        if c is None:
            from ._albumentations import load

            A = load()

            with warnings.catch_warnings():
                # A pipeline of pixel-only steps is fine: the corners just stay where they are.
                warnings.filterwarnings("ignore", "Got processor for keypoints", UserWarning)
                c = self._new_compose(A, width, height)
            if len(self._composes) > 64:
                self._composes.clear()
            self._composes[key] = c
        return c

    def _new_compose(self, A, width: int, height: int):
        return A.Compose(
            self.pipeline.build(width, height),
            keypoint_params=A.KeypointParams(
                format="xy",
                remove_invisible=False,
                label_fields=["grasp_index", "corner_index"],
                check_each_transform=False,
            ),
            additional_targets={"depth": "mask", "objmask": "mask"},
            mask_interpolation=cv2.INTER_NEAREST,
            is_check_shapes=True,
        )

    def __call__(
        self,
        image: np.ndarray,
        grasps: GraspSet,
        depth: np.ndarray | None = None,
        seed: int | None = None,
        rng: np.random.Generator | None = None,
        mask: np.ndarray | None = None,
    ) -> AugmentResult:
        image = np.asarray(image)
        if image.ndim not in (2, 3):
            raise DataError(f"image must be H×W or H×W×C, got shape {image.shape}")
        h, w = image.shape[:2]
        for name, extra in (("depth", depth), ("mask", mask)):
            if extra is not None and np.asarray(extra).shape[:2] != (h, w):
                raise DataError(
                    f"{name} is {extra.shape[1]}×{extra.shape[0]} but the image is {w}×{h}"
                )
        if seed is None:
            rng = rng if rng is not None else np.random.default_rng()
            seed = int(rng.integers(0, 2**63))

        finite = np.isfinite(grasps.corners).all(axis=(1, 2))
        kept = grasps if finite.all() else grasps[finite]
        n = len(kept)
        data = {
            "image": image,
            "keypoints": kept.corners.reshape(-1, 2),
            "grasp_index": np.repeat(np.arange(n), 4),
            "corner_index": np.tile(np.arange(4), n),
        }
        if depth is not None:
            data["depth"] = depth
        if mask is not None:
            data["objmask"] = mask

        compose = self.compose(w, h)
        compose.set_random_state(*random_state(seed))
        out = compose(**data)

        corners = self._reassemble(out, n)
        self._check_similarity(kept.corners, corners)
        corners = snap_rectangles(kept.corners, corners)
        moved = kept.with_corners(corners)
        oh, ow = out["image"].shape[:2]
        inside = (moved.x >= 0) & (moved.x < ow) & (moved.y >= 0) & (moved.y < oh)
        dropped = int((~finite).sum() + (~inside).sum())
        return AugmentResult(
            out["image"],
            moved if inside.all() else moved[inside],
            out.get("depth"),
            dropped,
            out.get("objmask"),
            np.flatnonzero(finite)[inside],
        )

    @staticmethod
    def _reassemble(out: dict, n: int) -> np.ndarray:
        kp = np.asarray(out["keypoints"], dtype=np.float64).reshape(-1, 2)
        gi = np.asarray(out["grasp_index"]).astype(np.int64).reshape(-1)
        ci = np.asarray(out["corner_index"]).astype(np.int64).reshape(-1)
        if kp.shape[0] != 4 * n or gi.shape[0] != 4 * n:
            raise UsageError(
                f"the pipeline returned {kp.shape[0]} grasp corners for {4 * n}: a step adds or "
                "removes keypoints (reflected borders, dropout with remove_invisible?)"
            )
        slot = gi * 4 + ci
        if n and (np.bincount(slot, minlength=4 * n) != 1).any():
            raise UsageError("the pipeline mixed up grasp corners (corner labels not one-to-one)")
        corners = np.empty((4 * n, 2))
        corners[slot] = kp
        return corners.reshape(n, 4, 2)

    @staticmethod
    def _check_similarity(before: np.ndarray, after: np.ndarray) -> None:
        err = similarity_error(before, after)
        if not len(err):
            return
        size = np.linalg.norm(after[:, 2] - after[:, 0], axis=-1)
        bad = err > SIMILARITY_TOL_PX + SIMILARITY_TOL_REL * size
        if bad.any():
            i = int(np.argmax(bad))
            raise UsageError(
                f"the pipeline distorts grasp rectangles (a corner distance off by {err[i]:.2f} "
                "px against a uniform scale): it shears or scales x and y differently, e.g. "
                "Resize to another aspect ratio; keep the aspect ratio"
            )
