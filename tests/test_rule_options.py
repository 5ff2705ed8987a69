"""The scoring-rule flags (``cli.common.rule_options``, ``pred_options``): one definition, so
score, draw and report offer the same flags with the same help, and each judges by them as
score does."""

from __future__ import annotations

import json

import click
import pytest
from conftest import run
from test_report import jittered

from graspdata.cli.draw import draw
from graspdata.cli.report import report
from graspdata.cli.score import score

RULE = ["iou_threshold", "angle_deg", "top_k", "iou_mode", "default_jaw"]
PREDS = ["pred_format", "ignore_unknown"]


def _params(cmd: click.Command) -> dict[str, click.Parameter]:
    return {p.name: p for p in cmd.params if p.name}


@pytest.mark.parametrize(
    ("cmd", "names"), [(draw, RULE), (report, RULE + PREDS)], ids=["draw", "report"]
)
def test_flags_as_score_has_them(cmd, names):
    ours, theirs = _params(cmd), _params(score)
    for n in names:
        a, b = ours[n], theirs[n]
        assert (a.opts, a.help, a.default, repr(a.type)) == (
            b.opts,
            b.help,
            b.default,
            repr(b.type),
        )


@pytest.mark.parametrize("k", ["1", "2", "all"])
def test_draw_judges_top_k_as_score_does(tmp_path, sample_data, k):
    data = sample_data / "cornell"
    preds = jittered(data, tmp_path / "preds.json")
    r = run("score", preds, "--gt", data, "--top-k", k, "--iou", "0.4", "--json")
    assert r.exit_code == 0, r.output
    want = json.loads(r.stdout)["correct"]
    out = tmp_path / "d"
    r = run("draw", data, "--out", out, "--preds", preds, "--top-k", k, "--iou", "0.4")
    assert r.exit_code == 0, r.output
    assert f"{want} correct" in r.output
    r = run("draw", data, "--out", out, "--preds", preds, "--top-k", "0", "--overwrite")
    assert r.exit_code == 2 and "'all'" in r.output
