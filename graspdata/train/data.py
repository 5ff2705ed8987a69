"""A torch Dataset over a graspdata Dataset: decode once, letterbox to the network size,
augment on the fly, build targets.

Letterbox: the image is resized by s = size / max(W, H) (per axis exactly n_w / W and n_h / H,
the sizes ``cv2.resize`` produced) and centred on a square canvas filled with the ImageNet mean.
Points map with cv2's pixel-centre convention, x' = (x + ½)·s_x − ½ + pad_x (a grasp at a
pixel's centre stays at the same pixel's centre); grasps map through their corners, so
:meth:`Letterbox.inverse` is the exact inverse of :meth:`Letterbox.forward`. A non-square image
thus keeps its aspect ratio; nothing is cropped.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ..dataset import Sample
from ..errors import DataError
from ..schema import GraspSet
from .targets import TargetConfig, build_targets

MEAN = np.array([0.485, 0.456, 0.406], np.float32)
STD = np.array([0.229, 0.224, 0.225], np.float32)
PAD_VALUE = tuple(int(round(255 * m)) for m in MEAN)

# augment(image HxWx3 uint8 RGB, grasps in its pixels, seed) -> (image, grasps); same size out
Augment = Callable[[np.ndarray, GraspSet, int], tuple[np.ndarray, GraspSet]]


@dataclass(frozen=True)
class Letterbox:
    src: tuple[int, int]  # original (W, H)
    size: int
    new: tuple[int, int]  # resized (w, h) before padding
    pad: tuple[int, int]  # (left, top)

    @classmethod
    def fit(cls, width: int, height: int, size: int) -> Letterbox:
        s = size / max(width, height)
        nw, nh = max(1, round(width * s)), max(1, round(height * s))
        return cls((width, height), size, (nw, nh), ((size - nw) // 2, (size - nh) // 2))

    @property
    def scale(self) -> tuple[float, float]:
        return self.new[0] / self.src[0], self.new[1] / self.src[1]

    def image(self, img: np.ndarray) -> np.ndarray:
        import cv2

        h, w = img.shape[:2]
        if (w, h) != self.src:
            raise ValueError(f"image is {w}×{h}, letterbox was fitted to {self.src}")
        interp = cv2.INTER_AREA if self.new[0] < w else cv2.INTER_LINEAR
        small = cv2.resize(img, self.new, interpolation=interp) if self.new != (w, h) else img
        out = np.empty((self.size, self.size, 3), np.uint8)
        out[:] = PAD_VALUE
        x0, y0 = self.pad
        out[y0 : y0 + self.new[1], x0 : x0 + self.new[0]] = small
        return out

    def points(self, xy: np.ndarray) -> np.ndarray:
        (sx, sy), (px, py) = self.scale, self.pad
        return (xy + 0.5) * np.array([sx, sy]) - 0.5 + np.array([px, py])

    def points_inverse(self, xy: np.ndarray) -> np.ndarray:
        (sx, sy), (px, py) = self.scale, self.pad
        return (xy + 0.5 - np.array([px, py])) / np.array([sx, sy]) - 0.5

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


def read_image(path) -> np.ndarray:
    """H×W×3 uint8 RGB; DataError naming the file when it is missing or cannot be decoded."""
    import cv2

    if path is None:
        raise DataError("sample has no image file")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DataError("cannot read image (missing, empty or not an image OpenCV decodes)", path)
    return np.ascontiguousarray(img[..., ::-1])


def to_tensor(img: np.ndarray) -> torch.Tensor:
    x = (img.astype(np.float32) / 255.0 - MEAN) / STD
    return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)))


class GraspTorchDataset(torch.utils.data.Dataset):
    """Items: ``image`` (3, S, S) float, the targets of :func:`build_targets` as tensors, and
    ``index``. Letterboxed images are cached in memory (per worker) after the first read."""

    def __init__(
        self,
        samples: Sequence[Sample],
        size: int,
        targets: TargetConfig,
        augment: Augment | None = None,
        seed: int = 0,
        cache: bool = True,
    ):
        self.samples = list(samples)
        self.size = size
        self.targets = targets
        self.augment = augment
        self.seed = seed
        self.epoch = 0
        self.cache = cache
        self._images: dict[int, tuple[np.ndarray, Letterbox]] = {}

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

    def letterbox(self, i: int) -> tuple[np.ndarray, Letterbox]:
        if i in self._images:
            return self._images[i]
        s = self.samples[i]
        img = read_image(s.image)
        h, w = img.shape[:2]
        if s.size is not None and tuple(s.size) != (w, h):
            raise DataError(
                f"image is {w}×{h} but the annotation says {s.size[0]}×{s.size[1]}", s.image
            )
        lb = Letterbox.fit(w, h, self.size)
        item = (lb.image(img), lb)
        if self.cache:
            self._images[i] = item
        return item

    def __getitem__(self, i: int) -> dict:
        img, lb = self.letterbox(i)
        g = lb.forward(self.samples[i].grasps)
        if self.augment is not None:
            seed = int(np.random.SeedSequence([self.seed, self.epoch, i]).generate_state(1)[0])
            img, g = self.augment(img, g, seed)
            if img.shape[:2] != (self.size, self.size):
                raise DataError(
                    f"the augmentation pipeline changed the image size to {img.shape[1]}×"
                    f"{img.shape[0]}; it must keep {self.size}×{self.size}"
                )
        out = self.size // self.targets.stride
        t = build_targets(g, (out, out), self.targets)
        item = {k: torch.from_numpy(v) for k, v in t.items()}
        item["image"] = to_tensor(img)
        item["index"] = i
        return item


class GraspAugment:
    """:class:`graspdata.augment.GraspAugmenter` as an :data:`Augment` (picklable, for
    DataLoader workers). ``pipeline``: None for the paper's default, or an albumentations JSON
    file (checked by graspdata.augment)."""

    def __init__(self, pipeline: str | None = None):
        from ..augment import GraspAugmenter, load_pipeline

        self.augmenter = GraspAugmenter(None if pipeline is None else load_pipeline(pipeline))

    def __call__(self, img: np.ndarray, g: GraspSet, seed: int) -> tuple[np.ndarray, GraspSet]:
        r = self.augmenter(img, g, seed=seed)
        return r.image, r.grasps
