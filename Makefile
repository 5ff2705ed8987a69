# Quick start: `make demo` (set up, then convert sample_data's LabelImg2 set to Cornell) and
# `make test` (set up, then run the whole test suite). Both create .venv on first use.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
BASE := $(VENV)/.installed-base

.PHONY: setup demo test lint bench docs-images clean

setup: $(STAMP)

# What the demo needs: graspdata and its dependencies (no torch: converting needs none).
$(BASE): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e .
	touch $(BASE)

# What the tests need besides: the trainer's torch and the dev extra.
$(STAMP): $(BASE)
	# A CPU build of torch where none is installed (a bare `torch` pulls a multi-GB CUDA build).
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev,train]'
	# The report's browser tests drive the system Chromium (they skip, saying why, without one).
	command -v chromium >/dev/null || [ "$$(id -u)" != 0 ] || \
		(apt-get update -qq && apt-get install -y -qq chromium) || \
		echo "no Chromium: the browser tests of the report will skip"
	touch $(STAMP)

demo: $(BASE)
	rm -rf demo_out
	$(VENV)/bin/graspdata convert sample_data/labelimg2 demo_out/cornell --to cornell

test: $(STAMP)
	$(PY) -m pytest

lint: $(STAMP)
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check . && $(PY) -m mypy

bench: $(STAMP)
	for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

# The pictures of README.md and docs/ (docs/img/), from sample_data/ and, for the Jacquard
# depth picture, the conformance corpus beside the checkout. Needs the trainer and matplotlib.
docs-images: $(STAMP)
	$(PY) docs/make_images.py

clean:
	rm -rf $(VENV) demo_out .pytest_cache
