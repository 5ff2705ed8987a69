"""One command line: every command's --help, -q / -v / --progress everywhere, one progress bar
on stderr that never mixes into --json, skips one line per reason, `-` for stdin / stdout,
one-line errors for what a user can do."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import REPO, run

from graspdata.cli import COMMANDS, main
from graspdata.cli import progress as P
from graspdata.cli.common import skip_lines
from graspdata.errors import Skip

SUBCOMMANDS = [[name] for name in COMMANDS if name != "cornell"] + [["cornell", "depth"]]


def lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


# -- --help -------------------------------------------------------------------------------------
@pytest.mark.parametrize("cmd", SUBCOMMANDS, ids=" ".join)
def test_every_help_works_and_lists_the_shared_options(cmd):
    r = run(*cmd, "--help")
    assert r.exit_code == 0, r.output
    for flag in ("-q, --quiet", "-v, --verbose", "--progress / --no-progress"):
        assert flag in r.output, (cmd, flag)
    if cmd not in (["angles"],):
        assert "--json" in r.output


def test_group_help_and_group_level_quiet():
    r = run("--help")
    assert r.exit_code == 0 and "-q, --quiet" in r.output
    assert all(name in r.output for name in COMMANDS)


# -- every command on sample_data, with and without -q ------------------------------------------
def _checkpoint(path: Path) -> Path:
    """An untrained G-RCenterNet checkpoint at 64 px, as train writes it (no training)."""
    torch = pytest.importorskip("torch", reason="predict needs torch (graspdata[train])")
    from graspdata.train.checkpoint import CKPT_FORMAT, save_checkpoint
    from graspdata.train.model import STRIDE, GRCenterNet, ModelConfig

    torch.manual_seed(0)
    cfg = ModelConfig("resnet18", "eca-cbam", "gsconv", "sincos")
    model = GRCenterNet(cfg).eval()
    save_checkpoint(
        path,
        {
            "format": CKPT_FORMAT,
            "model_config": cfg.to_dict(),
            "input_size": 64,
            "stride": STRIDE,
            "state_dict": model.state_dict(),
        },
    )
    return path


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> Path:
    return _checkpoint(tmp_path_factory.mktemp("ckpt") / "m.pt")


def _cases(sd: Path, tmp: Path, name: str, request) -> tuple[list, str]:
    """(arguments, regex of the one result line -q prints) of command ``name``, writing
    under ``tmp`` (a fresh folder per call); ``request``: pytest's, for the checkpoint."""
    if name == "predict":
        return (
            [request.getfixturevalue("ckpt"), sd / "cornell", "--out", tmp / "p.json"],
            r"wrote \d+ grasps for 12 images to .*p\.json",
        )
    cloud = tmp / "cloud"
    if name == "cornell depth" and not cloud.exists():
        shutil.copytree(sd / "cornell_cloud", cloud)
    n = len(list((sd / "cornell").glob("pcd*cpos.txt")))
    return {
        "convert": (
            [sd / "cornell", tmp / "o", "--to", "csv", "--images", "none"],
            rf"wrote {re.escape(str(tmp))}/o",
        ),
        "detect": ([sd / "cornell"], r"cornell"),
        "angles": (["--from", "jacquard", "--to", "image", "-45"], r"2\.356194490192345"),
        "score": (
            [sd / "cornell", "--gt", sd / "cornell"],
            rf"accuracy 100\.00 % \({n}/{n} images\)",
        ),
        "augment": ([sd / "cornell", tmp / "a"], rf"{n} samples × 1 copy → {n} samples .*"),
        "stats": ([sd / "cornell"], rf".*cornell \(cornell\): samples {n}\s+grasps \d+ .*"),
        "validate": ([sd / "cornell"], rf".*cornell \(cornell\): {n} samples, 0 error\(s\).*"),
        "draw": ([sd / "cornell", "--out", tmp / "d", "--limit", 2], r"drew 2 sample\(s\) .*"),
        "synth": ([tmp / "s", "-n", 2, "--size", "64x48"], r"wrote 2 scenes, .*"),
        "cornell depth": ([cloud, "--overwrite"], r"wrote 1 depth image\(s\).*"),
    }[name]


FAST = ["convert", "detect", "angles", "score", "augment", "stats", "validate", "draw", "synth"]
FAST += ["cornell depth", pytest.param("predict", marks=pytest.mark.slow)]  # predict: ~15 s


@pytest.mark.parametrize("name", FAST)
def test_each_command_runs_and_quiet_prints_only_the_result(name, sample_data, tmp_path, request):
    args, result = _cases(sample_data, tmp_path / "plain", name, request)
    r = run(*name.split(), *args)
    assert r.exit_code == 0, r.output
    assert lines(r.output), r.output
    for i, where in enumerate(("group", "command")):  # graspdata -q CMD ... / CMD ... -q
        args, result = _cases(sample_data, tmp_path / f"quiet{i}", name, request)
        argv = ["-q", *name.split(), *args] if where == "group" else [*name.split(), *args, "-q"]
        r = run(*argv)
        assert r.exit_code == 0, r.output
        got = lines(r.output)
        assert len(got) == 1 and re.fullmatch(result, got[0]), (where, r.output)


@pytest.mark.parametrize("name", FAST)
def test_json_is_one_object_with_the_bar_forced_on(
    name, sample_data, tmp_path, monkeypatch, request
):
    monkeypatch.setenv(P.ENV, "1")
    args, _ = _cases(sample_data, tmp_path, name, request)
    r = run(*name.split(), *args, "--json")
    assert r.exit_code == 0, r.output
    assert isinstance(json.loads(r.stdout), dict), r.stdout
    if name not in ("detect", "angles"):  # the rest take long enough on real data to show it
        assert re.search(r"\[#+\] \d+/\d+ 100%", r.stderr), r.stderr
        assert "[" not in r.stdout.split("{", 1)[0]


def test_angles_json_takes_negative_values():
    r = run("angles", "--from", "jacquard", "--to", "image", "-45", "--json", "30")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["values"] == pytest.approx([3 * 3.141592653589793 / 4, 3.141592653589793 / 6])


def test_no_progress_beats_the_environment(sample_data, tmp_path, monkeypatch):
    monkeypatch.setenv(P.ENV, "1")
    r = run("stats", sample_data / "cornell", "--no-progress")
    assert r.exit_code == 0 and "[#" not in r.stderr
    monkeypatch.setenv(P.ENV, "0")
    r = run("stats", sample_data / "cornell", "--progress")
    assert r.exit_code == 0 and "[#" in r.stderr


def test_verbose_adds_timings(sample_data):
    r = run("-v", "stats", sample_data / "cornell")
    assert r.exit_code == 0
    assert re.search(r"^took \d+\.\d\d s$", r.stderr, re.M), r.stderr
    assert "took" not in run("stats", sample_data / "cornell").output


# -- the bar ------------------------------------------------------------------------------------
class _Clock:
    def __init__(self):
        self.t = 100.0

    def monotonic(self) -> float:
        return self.t


def test_bar_line_percent_and_eta():
    # 10 of 40 in 30 s: 30 more items at 3 s each = 1:30 left; 25 % = 6 of 24 marks
    assert P.line("x", 10, 40, 30.0) == "x [######..................] 10/40  25%  1:30 left"
    # timed from item 4: 6 items in 30 s → 5 s each, 30 left = 2:30
    assert P.line("x", 10, 40, 30.0, first=4).endswith("2:30 left")
    assert P.line("x", 40, 40, 3725.0).endswith("100%  1:02:05")
    assert P.line("x", 0, 40, 0.0).endswith("0/40   0%")


def test_bar_draws_on_stderr_restarts_and_wipes(monkeypatch, capsys):
    clock = _Clock()
    monkeypatch.setattr(P, "time", clock)
    bar = P.Bar("epoch", show=True, transient=True)
    bar(1, 4)
    clock.t += 1
    bar(2, 4)  # 1 s for 1 item: 2 left = 0:02
    err = capsys.readouterr()
    assert err.out == "" and err.err.endswith("2/4  50%  0:02 left")
    bar.echo("epoch 1 done")
    bar(4, 4)
    bar(1, 4)  # done went back: a new bar (the finished one was wiped, transient)
    bar.close()
    err = capsys.readouterr().err
    assert "epoch 1 done\n" in err and err.count("1/4") == 1
    assert err.endswith("\r")  # closing a transient bar leaves an empty line
    quiet = P.Bar("x", show=False)
    quiet(1, 2)
    quiet.close()
    assert capsys.readouterr().err == ""


# -- skips -------------------------------------------------------------------------------------
def test_skips_one_line_per_reason_with_two_examples():
    skips = [Skip(f"f{i}.txt", "negative grasp", None, 3) for i in range(5)]
    skips.append(Skip("g.txt", "NaN corner", 9))
    out = skip_lines(skips, verbose=False)
    assert out == [
        "      5 record(s), 15 grasp(s): negative grasp (e.g. f0.txt, f1.txt, ...)",
        "      1 record(s), 1 grasp(s): NaN corner (e.g. g.txt:9)",
    ]
    assert skip_lines(skips, verbose=True)[0] == "  f0.txt: negative grasp (3 grasps)"
    assert len(skip_lines(skips, verbose=True)) == 6


def test_convert_skips_scale_and_name_the_cneg_file(sample_data, tmp_path):
    """Negatives come from cneg files: the writer's skip names those, one line per reason;
    --json and -v list every one."""
    src = sample_data / "cornell"
    negs = sorted(p for p in src.glob("pcd*cneg.txt") if p.read_text().strip())
    r = run("convert", src, tmp_path / "x", "--to", "labelimg2", "--images", "none")
    assert r.exit_code == 0, r.output
    neg_lines = [ln for ln in r.stdout.splitlines() if "XML holds positives only" in ln]
    assert len(neg_lines) == 1 and f"{len(negs)} record(s)" in neg_lines[0]
    assert str(negs[0]) in neg_lines[0] and "cpos" not in neg_lines[0]
    r = run("convert", src, tmp_path / "j", "--to", "labelimg2", "--images", "none", "--json")
    skipped = [s["file"] for s in json.loads(r.stdout)["skips"] if "positives" in s["reason"]]
    assert skipped == [str(p) for p in negs]
    r = run("-v", "convert", src, tmp_path / "v", "--to", "labelimg2", "--images", "none")
    assert sum("XML holds positives only" in ln for ln in r.stdout.splitlines()) == len(negs)


# -- `-` for stdin / stdout ---------------------------------------------------------------------
@pytest.mark.slow
def test_predict_to_stdout_and_score_from_stdin(sample_data, tmp_path, ckpt):
    r = run("predict", ckpt, sample_data / "cornell", "--out", "-", "--top-k", 2)
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert len(doc["predictions"]) == 12 and "wrote" in r.stderr and "to stdout" in r.stderr
    r2 = run("predict", ckpt, sample_data / "cornell", "--out", tmp_path / "p.json", "--top-k", 2)
    assert r2.exit_code == 0 and json.loads((tmp_path / "p.json").read_text()) == doc
    from_file = run("score", tmp_path / "p.json", "--gt", sample_data / "cornell", "--json")
    piped = CliRunner().invoke(
        main, ["score", "-", "--gt", str(sample_data / "cornell"), "--json"], input=r.stdout
    )
    assert piped.exit_code == 0, piped.output
    a, b = json.loads(from_file.stdout), json.loads(piped.stdout)
    assert b["predictions"]["path"] == "<stdin>"
    a["predictions"]["path"] = b["predictions"]["path"]
    assert a == b


def test_score_stdin_errors_are_one_line(sample_data):
    r = CliRunner().invoke(main, ["score", "-", "--gt", str(sample_data / "cornell")], input="{")
    assert r.exit_code == 1 and r.exception is None or isinstance(r.exception, SystemExit)
    assert lines(r.stderr)[-1].startswith("error: <stdin>:1: malformed JSON"), r.stderr


# -- no tracebacks ------------------------------------------------------------------------------
def _one_error_line(r, *words) -> str:
    assert r.exit_code in (1, 2), r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    err = lines(r.stderr)
    assert len(err) == 1 and err[0].startswith("error: "), r.stderr
    assert all(w in err[0] for w in words), err[0]
    return err[0]


def test_output_under_a_file_is_one_line_for_every_writer(sample_data, tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    sd = sample_data
    cloud = tmp_path / "cloud"
    shutil.copytree(sd / "cornell_cloud", cloud)
    for args in (
        ["convert", sd / "cornell", f / "o", "--to", "csv"],
        ["synth", f / "o", "-n", 1, "--size", "48x40"],
        ["draw", sd / "cornell", "--out", f / "o"],
        ["augment", sd / "cornell", f / "o"],
        ["cornell", "depth", cloud, "--out", f / "o"],
        ["score", sd / "cornell", "--gt", sd / "cornell", "--per-image", f / "x.csv"],
        ["train", sd / "cornell", "--out", f / "run", "--preset", "smoke"],
    ):
        r = run(*args)
        _one_error_line(r, str(f), "which is a file")


def test_unwritable_folder_is_one_line(sample_data, tmp_path):
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
    elif Path("/sys").is_dir():
        ro = Path("/sys")  # root ignores permission bits; sysfs refuses new files even to root
    else:
        pytest.skip("running as root without /sys: no folder refuses writes")
    r = run("convert", sample_data / "cornell", ro / "graspdata-out", "--to", "csv")
    _one_error_line(r, str(ro))


@pytest.mark.parametrize("cmd", ["train", "predict", "export"])
def test_without_torch_says_which_extra(cmd, sample_data, tmp_path):
    args = {
        "train": ["train", sample_data / "cornell", "--out", tmp_path / "r", "--preset", "smoke"],
        "predict": ["predict", tmp_path / "m.pt", sample_data / "cornell", "--out", "-"],
        "export": ["export", tmp_path / "m.pt", "--onnx", tmp_path / "m.onnx"],
    }[cmd]
    (tmp_path / "m.pt").write_bytes(b"x")
    code = "import sys; sys.modules['torch'] = None\nfrom graspdata.cli import main\nmain()"
    p = subprocess.run(
        [sys.executable, "-c", code, *map(str, args)],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        timeout=120,
    )
    assert p.returncode == 2, p.stderr
    assert lines(p.stderr) == [
        "error: this command needs torch, which is not installed: pip install "
        "'graspdata[train]' (from a checkout: pip install -e '.[train]')"
    ]


def test_predict_on_a_file_that_is_not_a_checkpoint(sample_data, tmp_path):
    pytest.importorskip("torch", reason="predict needs torch (graspdata[train])")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x80\x02not a pickle at all" * 4)
    r = run("predict", junk, sample_data / "cornell", "--out", tmp_path / "p.json")
    line = _one_error_line(r, str(junk), "not a torch checkpoint")
    assert "weights_only" not in line  # torch's advice to load it unsafely is not ours
    (tmp_path / "t.pt").write_text("hello")
    _one_error_line(run("export", tmp_path / "t.pt", "--onnx", tmp_path / "o.onnx"), "t.pt")


# -- one name for one thing ---------------------------------------------------------------------
def test_synth_scenes_option_and_its_old_name(tmp_path):
    a = run("synth", tmp_path / "a", "-n", 2, "--size", "48x40", "--json")
    b = run("synth", tmp_path / "b", "--n", 2, "--size", "48x40", "--json")
    c = run("synth", tmp_path / "c", "--scenes", 2, "--size", "48x40", "--json")
    assert [json.loads(x.stdout)["samples"] for x in (a, b, c)] == [2, 2, 2]
    helptext = run("synth", "--help").output
    assert "-n, --scenes" in helptext and "--n " not in helptext  # the old name is hidden


def test_detect_json(sample_data):
    r = run("detect", sample_data / "jacquard", "--json")
    assert r.exit_code == 0
    assert json.loads(r.stdout) == {"path": str(sample_data / "jacquard"), "format": "jacquard"}


@pytest.mark.slow
def test_train_bar_through_each_epoch_and_the_run_named_at_the_end(
    sample_data, tmp_path, monkeypatch
):
    pytest.importorskip("torch", reason="train needs torch (graspdata[train])")
    monkeypatch.setenv(P.ENV, "1")
    args = ["train", sample_data / "cornell", "--preset", "smoke", "--epochs", 1]
    args += ["--input-size", 64, "--threads", 1]
    r = run(*args, "--out", tmp_path / "r", "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["epochs"] == 1
    # 9 training images, batch 4: 2 steps (the last batch of 1 is dropped)
    assert re.search(r"training \[#+\] 2/2 100%", r.stderr), r.stderr
    assert "epoch 1/1 step 2" in r.stderr
    q = tmp_path / "q"
    r = run(*args, "--out", q, "-q")
    assert r.exit_code == 0, r.output
    assert re.fullmatch(
        rf"run folder {q}: best checkpoint {q}/best\.pt \(val acc \d+\.\d% at epoch 1\), "
        rf"last {q}/last\.pt",
        "\n".join(lines(r.output)),
    ), r.output
