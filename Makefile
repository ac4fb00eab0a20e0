# Two commands for a fresh machine (see README.md):
#   make demo   set up .venv and run the main job: an Optuna sweep of a descent the baseline fails (the
#               paper's parabolic landing on a 0.05 rad slope, where it saturates the IDUs) on the embedded
#               journal storage (runs/sweeps/), printing the safe set found against the baseline and
#               writing runs/sweeps/slope/landing_comparison.png
#   make test   set up .venv and run lint + the test suite (what CI runs)
# and: make parabolic (the same sweep of the paper's parabolic case, for which the baseline was calibrated),
#      make reproduce (the paper's two baseline landings, table + figures in runs/reproduce/),
#      make docs (install the docs extra and serve the documentation site at http://127.0.0.1:8000)
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
export MPLBACKEND := Agg

DEMO_TRIALS ?= 200
DEMO_CONDITION ?= --preset parabolic --slope 0.05

.PHONY: setup demo parabolic reproduce test docs docs-build

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	# torch first, pinned to the CPU build on this machine's disk: otherwise pip pulls a multi-GB CUDA build.
	$(VENV)/bin/pip install -q torch==2.13.0
	$(VENV)/bin/pip install -q -e ".[dev]"
	touch $@

setup: $(VENV)/.installed

demo: setup
	$(PY) -m train.sweep --study slope $(DEMO_CONDITION) --n-trials $(DEMO_TRIALS)

parabolic: setup
	$(PY) -m train.sweep --preset parabolic --n-trials $(DEMO_TRIALS)

reproduce: setup
	$(PY) -m evaluate.reproduce_paper --out runs/reproduce

test: setup
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m pytest -q

$(VENV)/.docs-installed: $(VENV)/.installed pyproject.toml
	$(VENV)/bin/pip install -q -e ".[docs]"
	touch $@

docs: $(VENV)/.docs-installed
	$(PY) -m mkdocs serve

docs-build: $(VENV)/.docs-installed
	$(PY) -m mkdocs build --strict --site-dir $${DOCS_SITE_DIR:-build/site}
