"""Small pictures of samples for pages: the image shrunk first, the grasps drawn on the small
image (so that lines stay one crisp pixel wide), encoded as a JPEG ``data:`` URI.

Colours are :mod:`graspdata.viz`'s: positives red / green, negatives magenta / grey; with
predictions the ground truth blue, predictions green where correct and red where not; grasps a
problem is about are drawn over the rest in cyan, thicker.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass

import numpy as np

from .dataset import Sample
from .schema import GraspSet
from .viz import GROUND_TRUTH, NEGATIVE, POSITIVE, Style, draw_grasps, load_rgb

SIZE = 320  # px: the longest side of a thumbnail
QUALITY = 80  # JPEG
CYAN = (0, 255, 255)
HIGHLIGHT = Style(jaw=CYAN, opening=CYAN, centre=CYAN, jaw_width=3, opening_width=3)
CORRECT = Style(
    jaw=(0, 200, 0), opening=(0, 200, 0), centre=(0, 200, 0), jaw_width=2, opening_width=2
)
WRONG = Style(
    jaw=(255, 0, 0), opening=(255, 0, 0), centre=(255, 0, 0), jaw_width=2, opening_width=2
)


@dataclass
class Picture:
    """A thumbnail (RGB uint8), the scale it was shrunk by, and why it has no image (or None)."""

    image: np.ndarray
    scale: float
    why: str | None

    def draw(self, grasps: GraspSet, style: Style) -> None:
        """Draw ``grasps`` (in the full image's pixels) on the thumbnail."""
        if len(grasps):
            small = grasps.with_corners(grasps.corners * self.scale)
            self.image = draw_grasps(self.image, small, style)

    def uri(self) -> str:
        """The thumbnail as a ``data:image/jpeg;base64,`` URI."""
        from .imageio import encode_image

        data = encode_image(self.image, ".jpg", quality=QUALITY)
        return "data:image/jpeg;base64," + base64.b64encode(data).decode("ascii")


def picture(sample: Sample, size: int = SIZE) -> Picture:
    """The sample's image (or viz's grey canvas) fitted into ``size`` px, never enlarged."""
    import cv2

    img, why = load_rgb(sample)
    s = min(1.0, size / max(img.shape[:2]))
    if s < 1.0:
        dims = (max(1, round(img.shape[1] * s)), max(1, round(img.shape[0] * s)))
        img = cv2.resize(img, dims, interpolation=cv2.INTER_AREA)
    return Picture(np.ascontiguousarray(img), s, why)


def annotated(sample: Sample, highlight: tuple[int, ...] = ()) -> Picture:
    """Negatives, positives, then the grasps of index ``highlight`` in HIGHLIGHT."""
    p = picture(sample)
    g = sample.grasps
    p.draw(g.negatives(), NEGATIVE)
    p.draw(g.positives(), POSITIVE)
    if highlight:
        p.draw(g[np.asarray(highlight, np.int64)], HIGHLIGHT)
    return p


def scored(sample: Sample, preds: GraspSet, correct_rank: int, top: int) -> Picture:
    """Positive ground truth in blue and the ``top`` best-ranked predictions, the one of
    1-based rank ``correct_rank`` in CORRECT and the others in WRONG (0: none correct)."""
    from .scoring import rank_order

    p = picture(sample)
    p.draw(sample.grasps.positives(), GROUND_TRUTH)
    order = rank_order(preds.score)[:top]
    hit = order[correct_rank - 1 : correct_rank] if 0 < correct_rank <= top else order[:0]
    p.draw(preds[np.setdiff1d(order, hit)], WRONG)
    p.draw(preds[hit], CORRECT)
    return p
