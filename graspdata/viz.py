"""Drawing grasps as the community draws them, and contact sheets.

Each grasp is drawn from its kept corners: the two jaw edges (p1→p2 and p3→p0, the ``h``
edges) in one colour, the two opening edges (p0→p1 and p2→p3) in another, the centre marked,
every line over a dark outline so it shows on any background. With predictions, as in
G-RCenterNet's Figure 9, ground truth is one colour and each prediction is coloured by the
scoring rule (correct or wrong, :func:`verdicts`). Images are RGB uint8 arrays; lines are
drawn without antialiasing, so every drawn pixel has exactly its colour (text is antialiased).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import scoring
from .dataset import Sample
from .errors import DataError
from .imageio import read_plane, read_rgb8
from .schema import GraspSet

RGB = tuple[int, int, int]
RED = (255, 0, 0)
GREEN = (0, 200, 0)
BLUE = (0, 0, 255)
YELLOW = (255, 255, 0)
MAGENTA = (255, 0, 255)
GREY = (150, 150, 150)
CYAN = (0, 255, 255)
BLANK = (64, 64, 64)
OUTLINE = (0, 0, 0)
HOLE = (255, 255, 255)  # depth without a reading: outside every colour of the depth map
BAND = (32, 32, 32)
TEXT = (230, 230, 230)
# Okabe & Ito's colour-blind-safe set
CB_VERMILLION = (213, 94, 0)
CB_SKY = (86, 180, 233)
CB_BLUE = (0, 114, 178)
CB_YELLOW = (240, 228, 66)
CB_PURPLE = (204, 121, 167)


@dataclass(frozen=True)
class Style:
    """Colours (RGB) of jaw edges, opening edges and centre; line widths in px; ``outline``:
    px of dark edge on each side of every line (0: none)."""

    jaw: RGB = RED
    opening: RGB = GREEN
    centre: RGB = YELLOW
    jaw_width: int = 1
    opening_width: int = 1
    centre_radius: int = 2
    outline: int = 1


POSITIVE = Style()
NEGATIVE = Style(jaw=MAGENTA, opening=GREY, centre=GREY)
GROUND_TRUTH = Style(jaw=BLUE, opening=BLUE, centre=BLUE, jaw_width=2)
PREDICTION = Style(jaw=RED, opening=RED, centre=RED, jaw_width=2)
CORRECT = Style(jaw=GREEN, opening=GREEN, centre=GREEN, jaw_width=2)
HIGHLIGHT = Style(jaw=CYAN, opening=CYAN, centre=CYAN, jaw_width=3, opening_width=3)


def _one(colour: RGB) -> Style:
    return Style(colour, colour, colour, jaw_width=2)


@dataclass(frozen=True)
class Palette:
    """The styles of one colour scheme: positives and negatives of a dataset; ground truth,
    correct and wrong predictions; the colour of depth holes."""

    positive: Style
    negative: Style
    truth: Style
    correct: Style
    wrong: Style
    hole: RGB = HOLE


PALETTES = {
    "default": Palette(POSITIVE, NEGATIVE, GROUND_TRUTH, CORRECT, PREDICTION),
    "colourblind": Palette(
        Style(CB_VERMILLION, CB_SKY, CB_YELLOW),
        Style(CB_PURPLE, GREY, GREY),
        _one(CB_YELLOW),
        _one(CB_BLUE),
        _one(CB_VERMILLION),
    ),
}


def scale_factor(image_shape) -> int:
    """Line-width multiplier: 1 per 480 px of the shorter side, at least 1."""
    return max(1, round(min(image_shape[:2]) / 480))


def scaled(style: Style, image_shape) -> Style:
    """Thicker lines on large images (:func:`scale_factor`)."""
    k = scale_factor(image_shape)
    return Style(
        style.jaw,
        style.opening,
        style.centre,
        style.jaw_width * k,
        style.opening_width * k,
        style.centre_radius * k,
        style.outline * k,
    )


def _polylines(out: np.ndarray, segs: np.ndarray, colour: RGB, width: int) -> None:
    import cv2

    if len(segs) and width > 0:
        cv2.polylines(out, list(np.ascontiguousarray(segs)), False, colour, width, cv2.LINE_8)


def draw_grasps(
    image: np.ndarray, grasps: GraspSet, style: Style = POSITIVE, *, scale: float = 1.0
) -> np.ndarray:
    """Draw ``grasps`` on (a copy of) an RGB uint8 image, their coordinates times ``scale``.
    Grasps with a non-finite corner are left out (nothing to draw). Outlines of all the grasps
    go down first, so an outline never covers another grasp's line."""
    import cv2

    out = np.ascontiguousarray(image.copy())
    c = grasps.corners
    ok = np.isfinite(c).all(axis=(1, 2))
    pts = np.round(c[ok] * scale).astype(np.int32)
    if not len(pts):
        return out
    jaws = np.concatenate([pts[:, [1, 2]], pts[:, [3, 0]]])
    opens = np.concatenate([pts[:, [0, 1]], pts[:, [2, 3]]])
    xy = np.stack([grasps.x[ok], grasps.y[ok]], axis=1) * scale
    centres = np.round(np.nan_to_num(xy)).astype(np.int32)
    o = style.outline
    if o:
        _polylines(out, opens, OUTLINE, style.opening_width + 2 * o)
        _polylines(out, jaws, OUTLINE, style.jaw_width + 2 * o)
        for x, y in centres:
            cv2.circle(out, (int(x), int(y)), style.centre_radius + o, OUTLINE, -1, cv2.LINE_8)
    _polylines(out, opens, style.opening, style.opening_width)
    _polylines(out, jaws, style.jaw, style.jaw_width)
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


def top_predictions(preds: GraspSet, k: int | None) -> GraspSet:
    """The ``k`` highest-scoring predictions (None: all), ranked as :func:`graspdata.scoring.score`
    ranks them (NaN scores last; ties in file order)."""
    return preds[scoring.rank_order(preds.score)[:k]]


def spread(grasps: GraspSet, n: int | None) -> GraspSet:
    """At most ``n`` of ``grasps``, spread over the image: farthest-point sampling of the
    centres from the first grasp (repeated centres, such as Jacquard's jaw sizes, come last);
    file order kept."""
    if n is None or len(grasps) <= n:
        return grasps
    pts = np.nan_to_num(np.stack([grasps.x, grasps.y], axis=1), nan=-1e9)
    chosen = [0]
    dist = np.hypot(*(pts - pts[0]).T)
    for _ in range(n - 1):
        i = int(np.argmax(dist))
        chosen.append(i)
        dist = np.minimum(dist, np.hypot(*(pts - pts[i]).T))
    return grasps[np.sort(chosen)]


@dataclass(frozen=True)
class Rule:
    """The scoring rule predictions are judged by (:func:`graspdata.scoring.score`):
    IoU > ``iou`` and angle difference ≤ ``angle`` (radians), IoU computed as ``iou_mode``."""

    iou: float = scoring.IOU_THRESHOLD
    angle: float = scoring.ANGLE_THRESHOLD
    iou_mode: str = "exact"


def verdicts(
    truth: GraspSet, preds: GraspSet, rule: Rule = Rule()
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each prediction scored alone against ``truth`` by :func:`graspdata.scoring.score`:
    (correct, IoU, angle error in radians). IoU is that of the matching ground truth for a
    correct prediction, else the best at any angle (NaN without positive ground truth); the
    angle error is to the best-overlapping ground truth."""
    keys = [str(i) for i in range(len(preds))]
    rep = scoring.score(
        {k: truth for k in keys},
        {k: preds[[i]] for i, k in enumerate(keys)},
        rule.iou,
        rule.angle,
        top_k=1,
        iou_mode=rule.iou_mode,
    )
    return rep.correct, np.where(rep.correct, rep.match_iou, rep.top1_iou), rep.top1_angle_error


def depth_colours(depth: np.ndarray, hole: RGB = HOLE) -> tuple[np.ndarray, tuple | None]:
    """RGB uint8 picture of a depth map (viridis, near bright, far dark, stretched over the
    1st–99th percentile of the readings) with holes (≤ 0 or not finite) in ``hole``; and that
    (near, far) range, None when every pixel is a hole."""
    import cv2

    d = np.asarray(depth, dtype=np.float64)
    holes = ~np.isfinite(d) | (d <= 0)
    valid = d[~holes]
    rng = None
    t = np.zeros(d.shape)
    if valid.size:
        lo, hi = (float(v) for v in np.percentile(valid, [1, 99]))
        rng = (lo, hi)
        t = np.clip((np.where(holes, lo, d) - lo) / max(hi - lo, 1e-12), 0, 1)
    grey = np.round((1 - t) * 255).astype(np.uint8)
    rgb = np.ascontiguousarray(cv2.applyColorMap(grey, cv2.COLORMAP_VIRIDIS)[..., ::-1])
    rgb[holes] = hole
    return rgb, rng


def ramp(n: int = 8) -> np.ndarray:
    """The depth map's colours from near to far, (n, 3) RGB."""
    import cv2

    grey = np.linspace(255, 0, n).round().astype(np.uint8)[:, None]
    return cv2.applyColorMap(grey, cv2.COLORMAP_VIRIDIS)[:, 0, ::-1]


# -- text bands ------------------------------------------------------------------------------
def _text(img: np.ndarray, s: str, x: int, y: int, k: int = 1, colour: RGB = TEXT) -> None:
    import cv2

    cv2.putText(img, s, (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4 * k, colour, k, cv2.LINE_AA)


def _text_width(s: str, k: int = 1) -> int:
    import cv2

    return cv2.getTextSize(s, cv2.FONT_HERSHEY_SIMPLEX, 0.4 * k, k)[0][0]


#: One legend entry: its label and its colour, or a row of colours for a gradient.
Entry = tuple[str, "RGB | np.ndarray"]
SWATCH = 20  # px (times the scale factor) of each entry's line


def band(width: int, lines: list[str], legend: list[Entry], k: int = 1) -> np.ndarray:
    """A dark band ``width`` px wide: the caption ``lines``, then the ``legend`` entries side
    by side (wrapped), each a swatch line (on a dark outline) and its label."""
    row = 16 * k
    pad = 6 * k
    placed: list[tuple[int, int, Entry]] = []
    x, r = pad, 0
    for e in legend:
        w = SWATCH * k + 4 * k + _text_width(e[0], k)
        if x > pad and x + w > width - pad:
            x, r = pad, r + 1
        placed.append((x, r, e))
        x += w + 12 * k
    n_rows = len(lines) + (r + 1 if legend else 0)
    out = np.full((n_rows * row + pad, width, 3), BAND, np.uint8)
    for i, s in enumerate(lines):
        _text(out, s, pad, (i + 1) * row, k)
    for x, r, (label, colour) in placed:
        y = (len(lines) + r) * row + row // 2 + pad // 2
        sw = SWATCH * k
        out[y - 2 * k : y + 2 * k, x - k : x + sw + k] = OUTLINE
        cols = np.atleast_2d(np.asarray(colour, np.uint8))
        idx = np.minimum(np.arange(sw) * len(cols) // sw, len(cols) - 1)
        out[y - k : y + k, x : x + sw] = cols[idx][None]
        _text(out, label, x + sw + 4 * k, y + 4 * k, k)
    return out


def stack_band(image: np.ndarray, lines: list[str], legend: list[Entry]) -> np.ndarray:
    """``image`` with :func:`band` below it (the image's rows are unchanged)."""
    if not lines and not legend:
        return image
    return np.vstack([image, band(image.shape[1], lines, legend, scale_factor(image.shape))])


# -- one sample's picture --------------------------------------------------------------------
@dataclass
class Picture:
    """A drawn sample: ``image`` (the RGB, and its depth panel at the right when there is
    one), a short ``title``, ``caption`` lines, its ``legend``; ``correct`` for each drawn
    prediction (None without predictions); ``notes``: what could not be drawn, and why."""

    image: np.ndarray
    title: str
    caption: list[str] = field(default_factory=list)
    legend: list[Entry] = field(default_factory=list)
    correct: np.ndarray | None = None
    depth_panel: bool = False
    why: str | None = None
    notes: list[str] = field(default_factory=list)

    def with_band(self) -> np.ndarray:
        """The image with its caption and legend below."""
        return stack_band(self.image, self.caption, self.legend)


def _depth(sample: Sample, shape, notes: list[str]) -> np.ndarray | None:
    """The sample's depth at the image's size, or None (and a note) when unreadable."""
    import cv2

    if sample.depth is None:
        return None
    try:
        d = read_plane(sample.depth, "depth")
    except DataError as e:
        notes.append(f"{sample.id}: no depth panel ({e})")
        return None
    if d.shape[:2] != tuple(shape[:2]):
        notes.append(f"{sample.id}: depth is {d.shape[1]}×{d.shape[0]}, resized to the image's")
        d = cv2.resize(d, (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)
    return d


def _legend_of(pal: Palette, preds: bool, negatives: bool, depth: bool) -> list[Entry]:
    if preds:
        out: list[Entry] = [
            ("ground truth", pal.truth.jaw),
            ("correct", pal.correct.jaw),
            ("wrong", pal.wrong.jaw),
        ]
    else:
        out = [("jaw", pal.positive.jaw), ("opening", pal.positive.opening)]
        out += [("negative", pal.negative.jaw)] if negatives else []
    if depth:
        out += [("depth near-far", ramp()), ("no depth", pal.hole)]
    return out


def render(
    sample: Sample,
    preds: GraspSet | None = None,
    *,
    top: int | None = 1,
    negatives: bool = True,
    palette: str = "default",
    max_grasps: int | None = None,
    depth: bool = True,
    rule: Rule = Rule(),
    width: int | None = None,
    size: int | None = None,
    highlight: Sequence[int] = (),
    image: np.ndarray | None = None,
) -> Picture:
    """The sample's picture: its grasps (positives and, if asked, negatives), or with
    ``preds`` its positives as ground truth and its ``top`` predictions (None: all) coloured
    by ``rule`` (judged at full size). ``max_grasps``: at most this many of each kind
    (:func:`spread`). ``depth``: a depth panel at the right where the sample has a depth
    file. ``width``: the picture resized to this many px wide before drawing (lines stay
    crisp); ``size``: fitted into this many px on its longest side, never enlarged.
    ``highlight``: indices of the sample's grasps drawn over the rest in HIGHLIGHT.
    ``image``: draw on this RGB array instead of the sample's file."""
    import cv2

    pal = PALETTES[palette]
    why = None
    if image is None:
        image, why = load_rgb(sample)
    notes: list[str] = []
    d = _depth(sample, image.shape, notes) if depth else None
    g = sample.grasps
    layers: list[tuple[GraspSet, Style]] = []
    caption: list[str] = []
    title = sample.id
    correct = None
    pos = g.positives()
    if preds is None:
        neg = g.negatives() if negatives else GraspSet.empty()
        layers += [(spread(neg, max_grasps), pal.negative), (spread(pos, max_grasps), pal.positive)]
        shown = sum(len(layer) for layer, _ in layers)
        if shown < len(pos) + len(neg):
            caption.append(f"{shown} of {len(pos) + len(neg)} grasps shown")
    else:
        best = top_predictions(preds, top)
        correct, iou, err = verdicts(pos, best, rule)
        layers += [(spread(pos, max_grasps), pal.truth)]
        layers += [(best[~correct], pal.wrong), (best[correct], pal.correct)]
        for r in range(len(best)):
            sc = best.score[r]
            line = f"#{r + 1} score {sc:.2f}" if np.isfinite(sc) else f"#{r + 1} no score"
            line += f"  IoU {iou[r]:.2f}" if np.isfinite(iou[r]) else "  no ground truth"
            if not correct[r] and np.isfinite(err[r]):
                line += f"  angle off {np.degrees(err[r]):.0f} deg"
            caption.append(line + ("  correct" if correct[r] else "  wrong"))
        title += "  " + (caption[0].split(" ", 1)[1] if len(best) else "no prediction")
        if len(spread(pos, max_grasps)) < len(pos):
            caption.append(f"{max_grasps} of {len(pos)} ground-truth grasps shown")
    if len(highlight):
        layers.append((g[np.asarray(highlight, np.int64)], HIGHLIGHT))
    panel, rng = (None, None) if d is None else depth_colours(d, pal.hole)
    if rng is not None:
        caption.append(f"depth {rng[0]:.3g} (near) to {rng[1]:.3g} (far), holes white")
    full_w = image.shape[1] * (1 if panel is None else 2)
    s = 1.0 if width is None else width / full_w
    if size is not None:
        s = min(s, size / max(image.shape[0], full_w))
    if s != 1.0:
        dims = (max(1, round(image.shape[1] * s)), max(1, round(image.shape[0] * s)))
        image = cv2.resize(image, dims, interpolation=cv2.INTER_AREA)
        if panel is not None:
            panel = cv2.resize(panel, dims, interpolation=cv2.INTER_NEAREST)
    for layer, style in layers:
        st = scaled(style, image.shape)
        image = draw_grasps(image, layer, st, scale=s)
        if panel is not None:
            panel = draw_grasps(panel, layer, st, scale=s)
    out = image if panel is None else np.hstack([image, panel])
    has_neg = negatives and preds is None and bool(len(g.negatives()))
    legend = _legend_of(pal, preds is not None, has_neg, panel is not None)
    legend += [("highlighted", HIGHLIGHT.jaw)] if len(highlight) else []
    return Picture(out, title, caption, legend, correct, panel is not None, why, notes)


def draw_sample(
    sample: Sample, preds: GraspSet | None = None, top: int = 1, negatives: bool = True, **kw
) -> tuple[np.ndarray, str | None]:
    """The sample's picture (:func:`render`, no depth panel unless ``depth=True``) and why
    it has no image (None when it has)."""
    kw.setdefault("depth", False)
    pic = render(sample, preds, top=top, negatives=negatives, **kw)
    return pic.image, pic.why


def contact_sheet(
    images: list[np.ndarray],
    captions: list[str] | None = None,
    cols: int = 4,
    tile: int = 320,
    *,
    colours: list[RGB] | None = None,
) -> np.ndarray:
    """One RGB image of ``images`` in a grid, each fitted into a ``tile``-px-wide cell (aspect
    kept), with its caption (in ``colours``, default light grey) on a dark band above."""
    import cv2

    if not images:
        raise ValueError("no images for a contact sheet")
    cols = max(1, min(cols, len(images)))
    rows = -(-len(images) // cols)
    aspect = max(im.shape[0] / im.shape[1] for im in images)
    cell_h = int(round(tile * aspect))
    band_h = 18
    sheet = np.full((rows * (cell_h + band_h), cols * tile, 3), 32, np.uint8)
    for i, im in enumerate(images):
        r, c = divmod(i, cols)
        s = min(tile / im.shape[1], cell_h / im.shape[0])
        small = cv2.resize(
            im,
            (max(1, round(im.shape[1] * s)), max(1, round(im.shape[0] * s))),
            interpolation=cv2.INTER_AREA,
        )
        y0, x0 = r * (cell_h + band_h) + band_h, c * tile
        sheet[y0 : y0 + small.shape[0], x0 : x0 + small.shape[1]] = small
        if captions:
            chars = max(8, tile // 8)
            _text(sheet, captions[i][:chars], x0 + 3, y0 - 5, 1, colours[i] if colours else TEXT)
    return sheet
