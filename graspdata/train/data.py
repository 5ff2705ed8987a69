"""A torch Dataset over a graspdata Dataset: decode once, letterbox to the network size,
augment on the fly, build targets.

Letterbox: the image (or, with ``crop``, its centred W×H region) is resized by
s = size / max(W, H) (per axis exactly n_w / W and n_h / H, the sizes ``cv2.resize`` produced)
and centred on a square canvas filled with the ImageNet mean.
Points map with cv2's pixel-centre convention, x' = (x − x₀ + ½)·s_x − ½ + pad_x, x₀ the
crop's left edge (0 without one): a grasp at a pixel's centre stays at the same pixel's
centre. Grasps map through their corners, so :meth:`Letterbox.inverse` is the exact inverse of
:meth:`Letterbox.forward`. A non-square image thus keeps its aspect ratio; without ``crop``
nothing is cut off.

Depth (``channels`` ``depth`` or ``rgbd``) is normalised the GG-CNN / GR-ConvNet way: holes
(0, negative or non-finite values) are filled with their OpenCV Navier–Stokes inpainting,
then d ← clip(d − mean(d), −1, 1) (metres, per image). It is letterboxed with
nearest-neighbour resampling and padded with 0 (the mean), and the augmentation moves it with
the image's geometric steps only. The network input is RGB (ImageNet mean/std) then depth.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..dataset import Sample
from ..errors import DataError
from ..imageio import read_plane, read_rgb8
from ..schema import GraspSet
from .choices import CHANNELS
from .targets import TargetConfig, build_targets

MEAN = np.array([0.485, 0.456, 0.406], np.float32)
STD = np.array([0.229, 0.224, 0.225], np.float32)
PAD_VALUE = tuple(int(round(255 * m)) for m in MEAN)

# augment(image HxWx3 uint8 RGB, grasps in its pixels, seed, depth HxW or None)
#   -> (image, grasps, depth); same size out
Augment = Callable[
    [np.ndarray, GraspSet, int, np.ndarray | None],
    tuple[np.ndarray, GraspSet, np.ndarray | None],
]


@dataclass(frozen=True)
class Letterbox:
    src: tuple[int, int]  # original (W, H)
    size: int
    new: tuple[int, int]  # resized (w, h) before padding
    pad: tuple[int, int]  # (left, top)
    origin: tuple[int, int] = (0, 0)  # the crop's top-left corner in the original
    region: tuple[int, int] | None = None  # the crop's (w, h); None: the whole image

    @classmethod
    def fit(
        cls, width: int, height: int, size: int, crop: tuple[int, int] | None = None
    ) -> Letterbox:
        """``crop``: a centred (w, h) region of the image (clipped to it) letterboxed in place
        of the whole image."""
        cw, ch = (width, height) if crop is None else (min(crop[0], width), min(crop[1], height))
        x0, y0 = (width - cw) // 2, (height - ch) // 2
        s = size / max(cw, ch)
        nw, nh = max(1, round(cw * s)), max(1, round(ch * s))
        region = None if (cw, ch) == (width, height) else (cw, ch)
        return cls(
            (width, height), size, (nw, nh), ((size - nw) // 2, (size - nh) // 2), (x0, y0), region
        )

    @property
    def seen(self) -> tuple[int, int]:
        """The (w, h) of the part of the original that is letterboxed."""
        return self.src if self.region is None else self.region

    @property
    def scale(self) -> tuple[float, float]:
        return self.new[0] / self.seen[0], self.new[1] / self.seen[1]

    def inside(self, u, v):
        """Whether points (u, v) of the canvas, in pixel-edge coordinates (a pixel's centre is
        i + ½), lie on the letterboxed image rather than its padding; numpy or torch arrays,
        broadcast."""
        (px, py), (nw, nh) = self.pad, self.new
        return (u >= px) & (u < px + nw) & (v >= py) & (v < py + nh)

    def _cut(self, a: np.ndarray, what: str) -> np.ndarray:
        h, w = a.shape[:2]
        if (w, h) != self.src:
            raise ValueError(f"{what} is {w}×{h}, letterbox was fitted to {self.src}")
        (x0, y0), (cw, ch) = self.origin, self.seen
        return a[y0 : y0 + ch, x0 : x0 + cw]

    def image(self, img: np.ndarray) -> np.ndarray:
        import cv2

        img = self._cut(img, "image")
        h, w = img.shape[:2]
        interp = cv2.INTER_AREA if self.new[0] < w else cv2.INTER_LINEAR
        small = cv2.resize(img, self.new, interpolation=interp) if self.new != (w, h) else img
        out = np.empty((self.size, self.size, 3), np.uint8)
        out[:] = PAD_VALUE
        x0, y0 = self.pad
        out[y0 : y0 + self.new[1], x0 : x0 + self.new[0]] = small
        return out

    def plane(self, d: np.ndarray) -> np.ndarray:
        """A float map (depth) letterboxed with nearest-neighbour resampling, padded with 0."""
        import cv2

        d = self._cut(d, "depth")
        h, w = d.shape[:2]
        small = (
            cv2.resize(d, self.new, interpolation=cv2.INTER_NEAREST) if self.new != (w, h) else d
        )
        out = np.zeros((self.size, self.size), np.float32)
        x0, y0 = self.pad
        out[y0 : y0 + self.new[1], x0 : x0 + self.new[0]] = small
        return out

    def points(self, xy: np.ndarray) -> np.ndarray:
        (sx, sy), (px, py), (ox, oy) = self.scale, self.pad, self.origin
        return (xy - np.array([ox, oy]) + 0.5) * np.array([sx, sy]) - 0.5 + np.array([px, py])

    def points_inverse(self, xy: np.ndarray) -> np.ndarray:
        (sx, sy), (px, py), (ox, oy) = self.scale, self.pad, self.origin
        return (xy + 0.5 - np.array([px, py])) / np.array([sx, sy]) - 0.5 + np.array([ox, oy])

    def forward(self, g: GraspSet) -> GraspSet:
        """Grasps in original pixels → network pixels (rectangles through their exact corners)."""
        return g.with_corners(self.points(g.rect_corners)) if len(g) else g

    def inverse(self, rows: np.ndarray, sample: str = "") -> GraspSet:
        """(N, 6) decoded rows x, y, w, h, θ, score in network pixels → GraspSet in original
        pixels, with scores."""
        rows = np.asarray(rows, np.float64).reshape(-1, 6)
        net = GraspSet.from_params(*rows[:, :5].T)
        g = GraspSet.from_corners(self.points_inverse(net.corners))
        return g.replace(score=rows[:, 5], sample=np.full(len(g), sample, dtype=object))


def read_depth(path) -> np.ndarray:
    """H×W float32 depth, holes filled and normalised (see the module docstring); DataError
    naming the file when it cannot be read or holds no valid value."""
    from ..converters.pointcloud import inpaint_holes

    d = read_plane(path, "depth").astype(np.float64)
    hole = ~np.isfinite(d) | (d <= 0)
    if hole.all():
        raise DataError("depth image has no valid value (all 0, negative or NaN)", path)
    if hole.any():
        d[hole] = 0.0
        d = inpaint_holes(d).astype(np.float64)
    return np.clip(d - d.mean(), -1.0, 1.0).astype(np.float32)


def load_frame(
    sid: str,
    image,
    depth,
    channels: str,
    size: int,
    expect: tuple[int, int] | None = None,
    where=None,
    crop: tuple[int, int] | None = None,
) -> tuple[np.ndarray | None, np.ndarray | None, Letterbox]:
    """Read and letterbox what ``channels`` needs of one sample: (image S×S×3 uint8 or None,
    depth S×S float32 or None, the letterbox). ``expect``: the (W, H) the annotation states.
    DataError naming the file (or ``where`` and the sample) for a missing or mismatched one."""
    img = d = None
    if channels != "depth":
        img = read_rgb8(image)
    if channels != "rgb":
        if depth is None:
            raise DataError(f"sample {sid!r} has no depth file ({channels} input needs one)", where)
        d = read_depth(depth)
    frame, src = (img, image) if img is not None else (d, depth)
    assert frame is not None  # every channels choice reads the image, the depth or both
    h, w = frame.shape[:2]
    if expect is not None and tuple(expect) != (w, h):
        raise DataError(f"image is {w}×{h} but the annotation says {expect[0]}×{expect[1]}", src)
    if img is not None and d is not None and d.shape != (h, w):
        raise DataError(f"depth is {d.shape[1]}×{d.shape[0]} but the image is {w}×{h}", depth)
    lb = Letterbox.fit(w, h, size, crop)
    return (
        None if img is None else lb.image(img),
        None if d is None else lb.plane(d),
        lb,
    )


def to_tensor(img: np.ndarray | None, depth: np.ndarray | None = None) -> torch.Tensor:
    """(C, S, S) float: RGB normalised with the ImageNet mean/std, then depth (as given)."""
    parts = []
    if img is not None:
        parts.append(((img.astype(np.float32) / 255.0 - MEAN) / STD).transpose(2, 0, 1))
    if depth is not None:
        parts.append(np.asarray(depth, np.float32)[None])
    return torch.from_numpy(np.ascontiguousarray(np.concatenate(parts, axis=0)))


class GraspTorchDataset(torch.utils.data.Dataset):
    """Items: ``image`` (C, S, S) float (C from ``channels``), the targets of
    :func:`build_targets` as tensors, and ``index``. Letterboxed inputs are cached in memory
    (per worker) after the first read."""

    def __init__(
        self,
        samples: Sequence[Sample],
        size: int,
        targets: TargetConfig,
        augment: Augment | None = None,
        seed: int = 0,
        cache: bool = True,
        channels: str = "rgb",
        crop: tuple[int, int] | None = None,
    ):
        if channels not in CHANNELS:
            raise ValueError(f"unknown channels {channels!r}; known: {', '.join(CHANNELS)}")
        self.samples = list(samples)
        self.channels = channels
        self.crop = crop
        self.size = size
        self.targets = targets
        self.augment = augment
        self.seed = seed
        self.epoch = 0
        self.cache = cache
        self._images: dict[int, tuple[np.ndarray | None, np.ndarray | None, Letterbox]] = {}

    def __len__(self) -> int:
        return len(self.samples)

    def preload(self, progress: Callable[[int, int], None] | None = None) -> None:
        """Decode and letterbox every image now (so an unreadable one fails before training,
        naming its file, and DataLoader workers share the cache)."""
        for i in range(len(self.samples)):
            self.letterbox(i)
            if progress is not None:
                progress(i + 1, len(self.samples))

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def letterbox(self, i: int) -> tuple[np.ndarray | None, np.ndarray | None, Letterbox]:
        """(image or None, depth or None, letterbox) of sample ``i``: see :func:`load_frame`."""
        if i in self._images:
            return self._images[i]
        s = self.samples[i]
        where = s.annotation or s.image
        item = load_frame(
            s.id, s.image, s.depth, self.channels, self.size, s.size, where, self.crop
        )
        if self.cache:
            self._images[i] = item
        return item

    def __getitem__(self, i: int) -> dict:
        img, depth, lb = self.letterbox(i)
        g = lb.forward(self.samples[i].grasps)
        if lb.region is not None and len(g):  # grasps centred outside the crop are not seen
            g = g[lb.inside(g.x + 0.5, g.y + 0.5)]
        if self.augment is not None:
            seed = int(np.random.SeedSequence([self.seed, self.epoch, i]).generate_state(1)[0])
            # depth alone still needs an image to carry through the pipeline
            carrier = img if img is not None else np.zeros((self.size, self.size, 3), np.uint8)
            carrier, g, depth = self.augment(carrier, g, seed, depth)
            img = carrier if img is not None else None
            if carrier.shape[:2] != (self.size, self.size):
                raise DataError(
                    f"the augmentation pipeline changed the image size to {carrier.shape[1]}×"
                    f"{carrier.shape[0]}; it must keep {self.size}×{self.size}"
                )
        out = self.size // self.targets.stride
        t = build_targets(g, (out, out), self.targets)
        item: dict[str, torch.Tensor | int] = {k: torch.from_numpy(v) for k, v in t.items()}
        item["image"] = to_tensor(img, depth)
        item["index"] = i
        return item


class GraspAugment:
    """:class:`graspdata.augment.GraspAugmenter` as an :data:`Augment` (picklable, for
    DataLoader workers). ``pipeline``: None for the paper's default, or an albumentations JSON
    file (checked by graspdata.augment). ``quarter_turns``: the default pipeline with its free
    rotation replaced by quarter turns and flips (the 8 symmetries of the square), which keep
    every grasp's angle among 4 exact pairs of the original's: the angle head learns from
    them within a few hundred steps, where under free rotation it does not (docs/train.md)."""

    def __init__(self, pipeline: str | None = None, quarter_turns: bool = False):
        from ..augment import DefaultPipeline, FixedPipeline, GraspAugmenter, load_pipeline

        chosen: DefaultPipeline | FixedPipeline | None = None  # None: the paper's default
        if quarter_turns and pipeline is not None:
            raise ValueError("quarter turns replace the default pipeline's rotation only")
        if quarter_turns:
            chosen = DefaultPipeline(rotate=0.0, flip=0.5, quarter_turns=True)
        elif pipeline is not None:
            chosen = load_pipeline(Path(pipeline))
        self.augmenter = GraspAugmenter(chosen)

    def __call__(
        self, img: np.ndarray, g: GraspSet, seed: int, depth: np.ndarray | None = None
    ) -> tuple[np.ndarray, GraspSet, np.ndarray | None]:
        r = self.augmenter(img, g, depth, seed=seed)
        return r.image, r.grasps, r.depth
