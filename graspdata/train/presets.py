"""Training configuration and its presets.

``paper``: the published protocol (Adam, lr 1e-3, batch 8, 200 epochs, 512 px, ResNet50,
improved CBAM + GSConv, direct θ). ``cornell``: real Cornell-like data on a CPU budget
(docs/train.md gives each choice's measured reason). ``smoke``: the same architecture family
shrunk to run on a laptop CPU in seconds (ResNet18, 128 px, 2 epochs). ``synthetic``: the
benchmark's setting (ResNet18 from scratch, 256 px, batch 16, (cos 2θ, sin 2θ)). Any option
overrides a preset.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

from ..errors import UsageError
from ..limits import check_image_size
from .loss import LossWeights
from .model import ModelConfig, check_input_size


@dataclass(frozen=True)
class TrainConfig:
    model: ModelConfig = field(default_factory=ModelConfig)
    input_size: int = 512
    # a centred (w, h) region of each image (original pixels) letterboxed in place of the
    # whole image, by training and predict alike (None: the whole image)
    crop: tuple[int, int] | None = None
    batch_size: int = 8
    epochs: int = 200
    lr: float = 1e-3
    weight_decay: float = 0.0
    schedule: str = "constant"  # or "cosine": to 1 % of lr over the run's budget (see loop)
    warmup_steps: int = 0  # linear warm-up of the learning rate over the first steps
    loss: LossWeights = field(default_factory=LossWeights)
    max_objects: int = 256
    # "centre": size and angle regressed at each grasp's centre cell (CenterNet, the paper);
    # "gaussian": at every cell of its Gaussian, weighted (targets.py)
    regression: str = "centre"
    augment: bool = True
    augment_pipeline: str | None = None  # albumentations JSON (graspdata augment --pipeline)
    # fraction of the budget trained with quarter turns and flips in place of the default
    # pipeline's free rotation (0: never, 1: throughout); the default pipeline only
    curriculum: float = 0.0
    # training batches (letterboxed, not augmented) over which BatchNorm statistics are
    # re-estimated before each validation and checkpoint (0: keep the running averages)
    bn_batches: int = 16
    seed: int = 0
    workers: int = 0
    cache: bool = True  # decode + letterbox every image once, up front, kept in memory
    threads: int | None = None
    val_every: int = 1
    val_every_steps: int | None = None
    iou_mode: str = "exact"
    amp: bool = True  # CUDA only
    channels_last: bool = True  # CUDA and CPU (bench/bench_train_steps.py: faster on CPU)
    time_limit_min: float | None = None
    time_clock: str = "wall"  # or "cpu": the limit counts this process's CPU time (benchmarks)
    backbone_weights: str | None = None
    init: str | None = None  # a graspdata checkpoint whose weights (heads too) start the run
    log_every: int = 20
    pictures: int = 4  # validation images drawn with their predictions at each validation
    tensorboard: bool = False  # also write the log's scalars for TensorBoard

    def __post_init__(self) -> None:
        try:
            check_input_size(self.input_size)
        except ValueError as e:
            raise UsageError(str(e)) from None
        if self.batch_size < 1 or self.epochs < 1 or self.lr <= 0:
            raise UsageError("batch size and epochs must be ≥ 1 and the learning rate > 0")
        if self.init and self.backbone_weights:
            raise UsageError(
                "give backbone weights or an init checkpoint, not both: the checkpoint holds "
                "the backbone too"
            )
        if self.time_clock not in ("wall", "cpu"):
            raise UsageError(f"unknown time clock {self.time_clock!r}; known: wall, cpu")
        if self.pictures < 0:
            raise UsageError(f"pictures must be 0 or more, got {self.pictures}")
        if self.schedule not in ("constant", "cosine"):
            raise UsageError(f"unknown schedule {self.schedule!r}; known: constant, cosine")
        if self.crop is not None:
            crop = tuple(int(v) for v in self.crop)
            if len(crop) != 2 or min(crop) < 1:
                raise UsageError(f"crop: {self.crop} must be a positive width and height")
            object.__setattr__(self, "crop", check_image_size("crop", crop))
        if self.regression not in ("centre", "gaussian"):
            raise UsageError(f"unknown regression {self.regression!r}; known: centre, gaussian")
        if self.warmup_steps < 0 or self.bn_batches < 0:
            raise UsageError("warm-up steps and BatchNorm batches must be 0 or more")
        if not 0 <= self.curriculum <= 1:
            raise UsageError(f"curriculum: {self.curriculum} must be a fraction in [0, 1]")
        if self.curriculum and self.augment_pipeline:
            raise UsageError(
                "curriculum replaces the default pipeline's rotation; it cannot change a "
                "pipeline file's (give one or the other)"
            )

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        names = {f.name for f in fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        kw["model"] = ModelConfig.from_dict(d.get("model", {}))
        kw["loss"] = LossWeights(**d.get("loss", {}))
        return cls(**kw)


PRESETS: dict[str, TrainConfig] = {
    "paper": TrainConfig(),
    # Real Cornell-like data on a CPU budget: what bench/bench_train.py --real cornell measured
    # best at 12 CPU-minutes (docs/train.md): the crop doubles the object's pixels, quarter
    # turns let the angle head learn, gaussian regression gives it ~25 cells a grasp.
    "cornell": TrainConfig(
        model=ModelConfig("resnet18", "eca-cbam", "gsconv", "sincos"),
        input_size=256,
        crop=(320, 320),
        batch_size=8,
        epochs=300,
        schedule="cosine",
        warmup_steps=50,
        curriculum=1.0,
        regression="gaussian",
    ),
    "smoke": TrainConfig(
        model=ModelConfig("resnet18", "eca-cbam", "gsconv", "sincos"),
        input_size=128,
        batch_size=4,
        epochs=2,
        log_every=5,
    ),
    "synthetic": TrainConfig(
        model=ModelConfig("resnet18", "eca-cbam", "gsconv", "sincos"),
        input_size=256,
        batch_size=16,
        epochs=40,
    ),
}


def preset(name: str, **overrides) -> TrainConfig:
    """A preset with some fields replaced; ``model`` fields may be given flat (``backbone=``)."""
    if name not in PRESETS:
        raise UsageError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}")
    base = PRESETS[name]
    model_names = {f.name for f in fields(ModelConfig)}
    loss_names = {"mu_off": "offset", "mu_size": "size", "mu_angle": "angle"}
    m = {k: v for k, v in overrides.items() if k in model_names and v is not None}
    lw = {loss_names[k]: v for k, v in overrides.items() if k in loss_names and v is not None}
    rest = {
        k: v
        for k, v in overrides.items()
        if k not in model_names and k not in loss_names and v is not None
    }
    try:
        model = replace(base.model, **m)
    except ValueError as e:
        raise UsageError(str(e)) from None
    return replace(base, model=model, loss=replace(base.loss, **lw), **rest)
