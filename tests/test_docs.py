"""Every shell block of README.md, docs/*.md and sample_data/README.md runs as written.

A shell block is a fenced block opened with ```sh, ```bash or ```console (in a console block
only the lines starting with ``$ `` are commands). The blocks of one page run in page order, in
one temporary folder per page that holds a copy of ``sample_data/`` (so the commands read it,
and may write anything, without touching the checkout), with the running interpreter's bin
folder first on PATH (this environment's ``graspdata``, ``python`` and ``torchrun``) and the
checkout first on PYTHONPATH, and ``OMP_NUM_THREADS=1`` (torch's threads spin against each other
on a busy machine: one thread costs a third of the CPU time there). Each block runs with
``bash -e -o pipefail``: every command in it must exit 0.

To keep a block from running, put this line right before its opening fence:

    <!-- docs-test: skip REASON -->

It is for blocks that need a GPU or a large download, setup commands that CI runs itself
(``make demo`` would rebuild the virtualenv), and commands that must not run inside the test
suite (``make test`` would recurse). The test is reported as skipped with REASON. Blocks fenced
```text (or with no language) never run: use them for synopses with placeholders and for output.
Commands that train must use the ``smoke`` preset or tiny sizes, so the whole file stays short.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md")), REPO / "sample_data/README.md"]
SHELL = ("sh", "bash", "console")
_FENCE = re.compile(r"^(\s*)(`{3,}|~{3,})\s*([\w+-]*)")
_SKIP = re.compile(r"^\s*<!--\s*docs-test:\s*skip\b\s*(.*?)\s*-->\s*$")


@dataclass(frozen=True)
class Block:
    """One fenced block: the 1-based line of its opening fence, its language, its code (console
    blocks: the commands only) and the reason it is skipped (None: it runs)."""

    line: int
    lang: str
    code: str
    skip: str | None


def blocks(text: str) -> list[Block]:
    """The fenced blocks of a Markdown text, with the skip marker of the line before each."""
    lines = text.splitlines()
    out, i = [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, lang, start = m.group(2), m.group(3).lower(), i
        body = []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            body.append(lines[i])
            i += 1
        i += 1
        if lang == "console":
            body = [b.strip()[2:] for b in body if b.strip().startswith("$ ")]
        mark = _SKIP.match(lines[start - 1]) if start else None
        skip = (mark.group(1) or "no reason given") if mark else None
        out.append(Block(start + 1, lang, "\n".join(body) + "\n", skip))
    return out


def _shell_blocks(page: Path) -> list[Block]:
    return [b for b in blocks(page.read_text(encoding="utf-8")) if b.lang in SHELL]


CASES = [(page, b) for page in PAGES for b in _shell_blocks(page)]


def test_blocks_finds_fences_languages_and_markers():
    text = (
        "intro\n"
        "```sh\ngraspdata stats x\n# a comment\n```\n"  # lines 2-5
        "<!-- docs-test: skip needs a GPU -->\n"
        "```bash\nmake demo\n```\n"  # line 7
        "```\ngraspdata SRC DST\n```\n"  # line 10: no language, never runs
        "````console\n$ graspdata angles --list\n  image  ...\n````\n"  # line 13
        "<!-- docs-test: skip -->\n```sh\nmake test\n```\n"
    )
    got = blocks(text)
    assert [(b.line, b.lang, b.skip) for b in got] == [
        (2, "sh", None),
        (7, "bash", "needs a GPU"),
        (10, "", None),
        (13, "console", None),
        (18, "sh", "no reason given"),
    ]
    assert got[0].code == "graspdata stats x\n# a comment\n"
    assert got[3].code == "graspdata angles --list\n"


def test_every_page_with_commands_has_runnable_blocks():
    # The pages whose examples this file guards: each must still have a block that runs.
    runnable = {page.relative_to(REPO).as_posix() for page, b in CASES if b.skip is None}
    for page in ("README.md", "docs/conventions.md", "docs/score.md", "docs/train.md"):
        assert page in runnable


def test_skips_say_why():
    for page, b in CASES:
        assert b.skip != "no reason given", f"{page.name}:{b.line}: a skip marker needs a reason"


def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def test_relative_links_and_anchors_resolve():
    link = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for target in link.findall(text):
            if re.match(r"^[a-z]+:", target):
                continue  # http(s), mailto: not checked here
            path, _, frag = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            assert dest.exists(), f"{page.name}: link to missing {target}"
            if frag:
                heads = [
                    _anchor(h)
                    for h in re.findall(r"^#+\s+(.*)$", dest.read_text(encoding="utf-8"), re.M)
                ]
                assert frag in heads, f"{page.name}: no heading #{frag} in {dest.name}"


@pytest.fixture(scope="session")
def page_dirs() -> dict:
    """Per page: its working folder and how many of its blocks have run there."""
    return {}


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env["NO_ALBUMENTATIONS_UPDATE"] = "1"
    env["OMP_NUM_THREADS"] = "1"
    return env


def _run(block: Block, cwd: Path, where: str) -> None:
    r = subprocess.run(
        ["bash", "-e", "-o", "pipefail", "-c", block.code],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, (
        f"{where}: exit {r.returncode}\n--- block\n{block.code}--- stdout\n{r.stdout[-3000:]}"
        f"--- stderr\n{r.stderr[-3000:]}"
    )


@pytest.mark.parametrize(
    ("page", "block"),
    CASES,
    ids=[f"{p.relative_to(REPO).as_posix()}:{b.line}" for p, b in CASES],
)
@pytest.mark.slow
def test_shell_block_runs(page: Path, block: Block, page_dirs, tmp_path_factory):
    if block.skip is not None:
        pytest.skip(block.skip)
    if page not in page_dirs:
        work = tmp_path_factory.mktemp(page.stem)
        shutil.copytree(REPO / "sample_data", work / "sample_data")
        page_dirs[page] = [work, 0]
    work, done = page_dirs[page]
    mine = [b for p, b in CASES if p == page and b.skip is None]
    # Earlier blocks of the page make files that later ones use: run those not yet run.
    for b in mine[done : mine.index(block) + 1]:
        _run(b, work, f"{page.relative_to(REPO)}:{b.line}")
    page_dirs[page][1] = max(done, mine.index(block) + 1)
