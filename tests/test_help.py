"""``graspdata --help`` and the README's opening paragraph name every format the registry
reads and every command of the group."""

from __future__ import annotations

from conftest import REPO, run

from graspdata import converters
from graspdata.cli import COMMANDS


def test_group_help_and_readme_name_every_format():
    text = run("--help").output.split("Options:")[0].lower()
    intro = REPO.joinpath("README.md").read_text(encoding="utf-8").split("\n\n")[1].lower()
    for fmt in converters.FORMATS:
        assert fmt in text.replace("\n  ", " "), fmt
        assert fmt in intro.replace("\n", " "), fmt


def test_group_help_lists_every_command():
    listed = run("--help").output.split("Commands:")[1].split()
    assert set(COMMANDS) <= set(listed)
