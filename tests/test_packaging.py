"""What the wheel ships (the licence, the py.typed marker) and the one place the version is set
(``graspdata.__version__``, which pyproject reads and ``graspdata --version`` prints)."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
import zipfile

import pytest
from conftest import REPO, run_cli

import graspdata


def test_version_option_prints_the_package_version():
    code, out = run_cli("--version")
    assert code == 0 and out.split()[-1] == graspdata.__version__


@pytest.mark.slow
def test_wheel_ships_licence_and_py_typed_with_the_package_version(tmp_path):
    if importlib.util.find_spec("setuptools") is None:
        pytest.skip("building the wheel offline needs setuptools in this environment")
    src = tmp_path / "src"  # a copy: building writes build/ and *.egg-info beside pyproject
    shutil.copytree(
        REPO / "graspdata", src / "graspdata", ignore=shutil.ignore_patterns("__pycache__")
    )
    for f in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(REPO / f, src / f)
    cmd = [sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "--no-build-isolation"]
    subprocess.run([*cmd, "-q", "-w", str(tmp_path / "dist")], check=True)
    (wheel,) = (tmp_path / "dist").glob("graspdata-*.whl")
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        info = next(n.split("/")[0] for n in names if n.endswith(".dist-info/METADATA"))
        meta = z.read(f"{info}/METADATA").decode().splitlines()
        licence = z.read(f"{info}/licenses/LICENSE").decode()
    assert "graspdata/py.typed" in names
    assert f"Version: {graspdata.__version__}" in meta
    assert "License-Expression: MIT" in meta
    assert licence.startswith("MIT License") and "graspdata contributors" in licence
    assert licence == (REPO / "LICENSE").read_text()
