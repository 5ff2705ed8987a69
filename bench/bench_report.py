"""Time and file size of ``graspdata report`` against --max-images, for 1,000 and 10,000
synthetic samples (with predictions, so every section is there). Baseline, measured in the same
run: what any report must do whatever it shows — read the dataset, ``stats``, ``validate``,
read and score the predictions. Run with `python bench/bench_report.py [--quick]` (--quick:
1,000 and 2,000 samples).

The claim: the page's size, and the time beyond the baseline ("extra": plots, thumbnails,
HTML), follow --max-images, not the number of samples.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from graspdata import converters, predictions, qa
from graspdata.converters.base import WriteOptions
from graspdata.dataset import Dataset, Sample
from graspdata.jobs.report import ReportOptions, report
from graspdata.jobs.score import ScoreOptions, score
from graspdata.schema import GraspSet
from graspdata.synth import synth_dataset

SCENES = 300  # distinct 320×240 images; the samples reuse them in turn


def dataset(root: Path, n: int, scenes: Dataset) -> tuple[Path, Path]:
    """A CSV dataset of ``n`` samples (images linked) and jittered predictions for it."""
    rng = np.random.default_rng(n)
    samples, preds = [], {}
    for i in range(n):
        s = scenes.samples[i % len(scenes.samples)]
        sid = f"s{i:05d}"
        samples.append(Sample(sid, s.grasps, s.image, size=s.size))
        g = s.grasps.positives()[:3]
        if len(g) and i % 5:
            p = g.params.copy()
            p[:, :2] += rng.normal(0, 6, (len(g), 2))
            preds[sid] = GraspSet.from_params(*p.T, score=np.linspace(0.9, 0.5, len(g)))
    folder = root / f"n{n}"
    converters.write(Dataset(samples, format="synth"), folder, "csv", WriteOptions(images="link"))
    predictions.write(root / f"preds{n}.json", preds)
    return folder, root / f"preds{n}.json"


def baseline(folder: Path, so: ScoreOptions) -> None:
    ds = converters.read(folder)
    qa.stats(ds)
    qa.validate(ds)
    score(so, gt_data=ds)


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    sizes = (1000, 2000) if "--quick" in sys.argv else (1000, 10000)
    caps = (50, 200)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        scenes = synth_dataset(root / "scenes", SCENES, size=(320, 240), png_level=1)
        heads = ("samples", "max-images", "baseline s", "report s", "extra s", "MB")
        print(" ".join(f"{h:>10}" for h in heads))
        for n in sizes:
            folder, preds = dataset(root, n, scenes)
            so = ScoreOptions(preds=preds, gt=folder)
            base = timed(lambda folder=folder, so=so: baseline(folder, so))
            for cap in caps:
                out = root / f"r{n}_{cap}.html"
                opts = ReportOptions(folder, out, score=so, max_images=cap)
                t = timed(lambda opts=opts: report(opts))
                mb = out.stat().st_size / 1e6
                print(f"{n:>10} {cap:>10} {base:>10.2f} {t:>10.2f} {t - base:>10.2f} {mb:>10.2f}")


if __name__ == "__main__":
    main()
