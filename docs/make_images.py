"""Make the pictures of the docs (``make docs-images``) into docs/img/, from sample_data/ and,
for the real Jacquard scene with depth, the conformance corpus beside the checkout.

Each picture is made through the same job the command runs (``graspdata draw``,
``graspdata augment --preview``), so what the docs show is what the commands write. Run from
anywhere: ``python docs/make_images.py``. Deterministic: fixed seeds throughout.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from graspdata import converters, predictions  # noqa: E402
from graspdata.imageio import read_rgb8, write_image  # noqa: E402
from graspdata.schema import GraspSet  # noqa: E402
from graspdata.viz import stack_band  # noqa: E402

IMG = REPO / "docs" / "img"
SAMPLES = REPO / "sample_data"
CORPUS = REPO.parent / "shared" / "corpus"  # the conformance corpus: this dev script only
JACQUARD_SCENE = "1a9fa4c269cfcc1b738e43095496b061"
SEED = 0


def _save(name: str, rgb: np.ndarray) -> None:
    write_image(IMG / name, rgb, level=9)
    print(f"wrote docs/img/{name} ({rgb.shape[1]}×{rgb.shape[0]})")


def draw_sheet(tmp: Path) -> None:
    """``graspdata draw sample_data/cornell``: the contact sheet of 8 samples."""
    from graspdata.jobs.draw import DrawOptions, draw

    out = tmp / "draw"
    draw(DrawOptions(SAMPLES / "cornell", out, sheet_max=8, limit=8))
    _save("draw_sheet.png", read_rgb8(out / "contact_sheet.png"))


def jittered(gt: GraspSet, rng: np.random.Generator, n: int = 3) -> GraspSet:
    """``n`` predictions an image: random positives of ``gt`` moved (centre σ 8 px, angle σ
    20°, opening ×(1 ± 15 %)), random scores. Stands in for a model in the pictures."""
    pos = gt.positives()
    pick = rng.integers(0, len(pos), n)
    p = pos[pick]
    return GraspSet.from_params(
        p.x + rng.normal(0, 8, n),
        p.y + rng.normal(0, 8, n),
        p.w * (1 + rng.normal(0, 0.15, n)),
        p.h,
        p.theta + np.radians(rng.normal(0, 20, n)),
        score=rng.uniform(0, 1, n),
    )


def draw_preds(tmp: Path) -> None:
    """``graspdata draw --preds``: jittered ground truth, judged by score's rule."""
    from graspdata.jobs.draw import DrawOptions, draw

    ds = converters.read(SAMPLES / "cornell")
    rng = np.random.default_rng(SEED)
    preds = {s.id: jittered(s.grasps, rng) for s in ds.samples}
    pfile = tmp / "preds.json"
    predictions.write(pfile, preds)  # through the predictions writer, as a model's would be
    out = tmp / "preds"
    rep = draw(DrawOptions(SAMPLES / "cornell", out, preds=pfile, limit=8, sheet_max=8))
    note = f"predictions: the ground truth jittered (seed {SEED}), not a model's"
    sheet = stack_band(read_rgb8(out / "contact_sheet.png"), [note], [])
    _save("draw_preds.png", sheet)
    print(f"  {rep.correct} correct, {rep.wrong} wrong by score's rule")


def augment_preview(tmp: Path) -> None:
    """``graspdata augment sample_data/cornell preview.png --preview 3 --flip 0.5``."""
    from graspdata.augment import DefaultPipeline
    from graspdata.jobs.augment_preview import PreviewOptions, preview

    out = tmp / "preview.png"
    preview(PreviewOptions(SAMPLES / "cornell", out, DefaultPipeline(flip=0.5), n=3, seed=SEED))
    _save("augment_preview.png", read_rgb8(out))


def jacquard_depth(tmp: Path) -> bool:
    """``graspdata draw`` of a real Jacquard scene: RGB and its depth panel, 30 grasps."""
    from graspdata.jobs.draw import DrawOptions, draw

    scene = CORPUS / "jacquard" / "Samples" / JACQUARD_SCENE
    if not scene.is_dir():
        print(
            f"skipped docs/img/jacquard_depth.png: the conformance corpus is not at {CORPUS} "
            "(it holds the real Jacquard scene with depth; sample_data/ has no depth)",
            file=sys.stderr,
        )
        return False
    out = tmp / "jacquard"
    draw(DrawOptions(scene, out, limit=1, max_grasps=30, width=1000, sheet=False))
    _save("jacquard_depth.png", read_rgb8(next(out.glob("*.png"))))
    return True


def stats_plot(tmp: Path) -> None:
    """``graspdata stats sample_data/jacquard --plot DIR``: the θ rose and w against h."""
    from graspdata import plots

    files = plots.write_plots(plots.dataset_plots(converters.read(SAMPLES / "jacquard")), tmp)
    by_name = {f.name: f for f in files}
    rose, wh = (read_rgb8(by_name[k]) for k in ("theta_rose.png", "w_vs_h.png"))
    _save("stats_plot.png", np.hstack([rose, wh]))


def training_curve(tmp: Path) -> None:
    """``graspdata train`` on 48 synthetic scenes for 20 epochs (ResNet18 at 128 px, CPU, a few
    minutes): the ``curves.png`` the run folder holds."""
    from graspdata.jobs.synth import SynthOptions, synth
    from graspdata.jobs.train import TrainOptions, train

    data = tmp / "synth"
    synth(SynthOptions(data, n=48, seed=SEED, size=(160, 120)))
    run = tmp / "run"
    cfg = {"epochs": 20, "input_size": 128, "batch_size": 8, "pictures": 0}
    train(TrainOptions(data, run, preset="smoke", config=cfg), notify=lambda line: None)
    _save("training_curve.png", read_rgb8(run / "curves.png"))


def main() -> int:
    IMG.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        draw_sheet(tmp)
        draw_preds(tmp)
        augment_preview(tmp)
        ok = jacquard_depth(tmp)
        stats_plot(tmp)
        training_curve(tmp)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
