"""Shared fixtures: the conformance corpus beside the checkout, and the bundled sample data."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CORPUS = REPO.parent / "shared" / "corpus"
SAMPLE_DATA = REPO / "sample_data"


@pytest.fixture
def corpus() -> Path:
    """The conformance corpus beside the checkout (in CI); skips, saying why, where absent."""
    if not CORPUS.is_dir():
        pytest.skip(f"conformance corpus not found at {CORPUS}")
    return CORPUS


@pytest.fixture
def sample_data() -> Path:
    return SAMPLE_DATA
