"""Drawing grasps as the community draws them, and contact sheets.

Each grasp is drawn from its kept corners: the two jaw edges (p1→p2 and p3→p0, the ``h``
edges) in one colour, the two opening edges (p0→p1 and p2→p3) in another, the centre marked.
With predictions, as in G-RCenterNet's Figure 9, ground truth is blue and the top predictions
red (jaw edges drawn thicker so the two edge kinds stay apart). Images are RGB uint8 arrays;
lines are drawn without antialiasing, so every drawn pixel has exactly its colour.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .dataset import Sample
from .errors import DataError
from .imageio import read_rgb8
from .schema import GraspSet

RED = (255, 0, 0)
GREEN = (0, 200, 0)
BLUE = (0, 0, 255)
YELLOW = (255, 255, 0)
MAGENTA = (255, 0, 255)
GREY = (150, 150, 150)
BLANK = (64, 64, 64)


@dataclass(frozen=True)
class Style:
    """Colours (RGB) of jaw edges, opening edges and centre; line widths in px."""

    jaw: tuple[int, int, int] = RED
    opening: tuple[int, int, int] = GREEN
    centre: tuple[int, int, int] = YELLOW
    jaw_width: int = 1
    opening_width: int = 1
    centre_radius: int = 2


POSITIVE = Style()
NEGATIVE = Style(jaw=MAGENTA, opening=GREY, centre=GREY)
GROUND_TRUTH = Style(jaw=BLUE, opening=BLUE, centre=BLUE, jaw_width=2)
PREDICTION = Style(jaw=RED, opening=RED, centre=RED, jaw_width=2)


def scaled(style: Style, image_shape) -> Style:
    """Thicker lines on large images (1 px per 480 px of the shorter side, at least 1)."""
    k = max(1, round(min(image_shape[:2]) / 480))
    return Style(
        style.jaw,
        style.opening,
        style.centre,
        style.jaw_width * k,
        style.opening_width * k,
        style.centre_radius * k,
    )


def draw_grasps(image: np.ndarray, grasps: GraspSet, style: Style = POSITIVE) -> np.ndarray:
    """Draw ``grasps`` on (a copy of) an RGB uint8 image. Grasps with a non-finite corner are
    left out (nothing to draw)."""
    import cv2

    out = np.ascontiguousarray(image.copy())
    c = grasps.corners
    ok = np.isfinite(c).all(axis=(1, 2))
    pts = np.round(c[ok]).astype(np.int32)
    if not len(pts):
        return out
    jaws = np.ascontiguousarray(np.concatenate([pts[:, [1, 2]], pts[:, [3, 0]]]))
    opens = np.ascontiguousarray(np.concatenate([pts[:, [0, 1]], pts[:, [2, 3]]]))
    cv2.polylines(out, list(opens), False, style.opening, style.opening_width, cv2.LINE_8)
    cv2.polylines(out, list(jaws), False, style.jaw, style.jaw_width, cv2.LINE_8)
    centres = np.round(np.stack([grasps.x[ok], grasps.y[ok]], axis=1)).astype(np.int32)
    for x, y in centres:
        cv2.circle(out, (int(x), int(y)), style.centre_radius, style.centre, -1, cv2.LINE_8)
    return out


def load_rgb(sample: Sample) -> tuple[np.ndarray, str | None]:
    """The sample's image as RGB uint8, or a grey canvas (and why) where there is none."""
    if sample.image is not None and Path(sample.image).is_file():
        try:
            return read_rgb8(sample.image), None
        except DataError:
            why = f"cannot decode {sample.image}"
    else:
        why = "no image" if sample.image is None else f"image {sample.image} not found"
    if sample.size is not None:
        w, h = sample.size
    else:
        c = sample.grasps.corners
        finite = c[np.isfinite(c).all(axis=(1, 2))]
        w, h = (int(np.ceil(finite[..., k].max())) + 10 if finite.size else 320 for k in (0, 1))
    return np.full((max(h, 1), max(w, 1), 3), BLANK, np.uint8), why


def top_predictions(preds: GraspSet, k: int) -> GraspSet:
    """The ``k`` highest-scoring predictions (NaN scores last; stable order for ties)."""
    score = np.where(np.isnan(preds.score), -np.inf, preds.score)
    order = np.argsort(-score, kind="stable")
    return preds[order[:k]]


def draw_sample(
    sample: Sample, preds: GraspSet | None = None, top: int = 1, negatives: bool = True
) -> tuple[np.ndarray, str | None]:
    """The sample's picture: its grasps (positives and, if asked, negatives), or with
    ``preds`` its positives in blue and its ``top`` predictions in red."""
    img, why = load_rgb(sample)
    g = sample.grasps
    if preds is None:
        if negatives:
            img = draw_grasps(img, g.negatives(), scaled(NEGATIVE, img.shape))
        img = draw_grasps(img, g.positives(), scaled(POSITIVE, img.shape))
    else:
        img = draw_grasps(img, g.positives(), scaled(GROUND_TRUTH, img.shape))
        img = draw_grasps(img, top_predictions(preds, top), scaled(PREDICTION, img.shape))
    return img, why


def contact_sheet(
    images: list[np.ndarray], captions: list[str] | None = None, cols: int = 4, tile: int = 320
) -> np.ndarray:
    """One RGB image of ``images`` in a grid, each fitted into a ``tile``-px-wide cell (aspect
    kept), with its caption on a dark band above."""
    import cv2

    if not images:
        raise ValueError("no images for a contact sheet")
    cols = max(1, min(cols, len(images)))
    rows = -(-len(images) // cols)
    aspect = max(im.shape[0] / im.shape[1] for im in images)
    cell_h = int(round(tile * aspect))
    band = 18
    sheet = np.full((rows * (cell_h + band), cols * tile, 3), 32, np.uint8)
    for i, im in enumerate(images):
        r, c = divmod(i, cols)
        s = min(tile / im.shape[1], cell_h / im.shape[0])
        small = cv2.resize(
            im,
            (max(1, round(im.shape[1] * s)), max(1, round(im.shape[0] * s))),
            interpolation=cv2.INTER_AREA,
        )
        y0, x0 = r * (cell_h + band) + band, c * tile
        sheet[y0 : y0 + small.shape[0], x0 : x0 + small.shape[1]] = small
        if captions:
            cv2.putText(
                sheet,
                captions[i][:40],
                (x0 + 3, y0 - 5),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.4,
                (230, 230, 230),
                1,
                cv2.LINE_AA,
            )
    return sheet
