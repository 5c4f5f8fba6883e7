# gloved: the two-command start is `make demo` and `make test`.
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: venv test check lint demo bench models report soak clean

$(STAMP): pyproject.toml setup.py estimator/_kernel.pyx
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

## The whole suite: unit, property, pty, Zenoh and process tests, plus a short soak.
test: $(STAMP)
	$(BIN)/python -m pytest -q

## The inner loop, under a minute: lint, then the tests that need no pty, Zenoh, other process
## or real recordings.
check: lint
	$(BIN)/python -m pytest -q -m "not system and not slow and not realdata"

## ruff (lint and format) and mypy over the whole project as the one package gloved.
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

## gloved on a fake glove playing recorded motion, watched live (DEMO_SECONDS=10 bounds it).
demo: $(STAMP)
	$(BIN)/python deploy/demo.py

## Every benchmark of the project; writes bench/RESULTS.md.
bench: $(STAMP)
	$(BIN)/python bench/run_all.py

## The default soak: the real daemon on 2 fake gloves (VHand + LucidGloves) at 1 kHz for
## 30 minutes, a fault every 20-40 s; report in out/soak-report.md (+ .json); exit 1 if a check
## failed. SOAK_ARGS adds or overrides options, e.g. SOAK_ARGS="--duration 5m --seed 2".
soak: $(STAMP)
	mkdir -p out
	$(BIN)/python -m gloved.soak --duration 30m --rate 1000 --gloves 2 \
		--protocols dg5-vhand,lucidgloves --fault-every 20-40 --seed 1 --require-all-faults \
		--report out/soak-report.md $(SOAK_ARGS)

## The shipped default models gloved/models/<glove_type>.npz, fitted on the West & Hogan
## recordings in ../shared/data (one line and the committed files kept without them).
models: $(STAMP)
	$(BIN)/python -m gloved.modelling.build_models

## The paper's experiments reproduced (Markdown + PNG) into report/ (gitignored; uses the
## West & Hogan recordings in ../shared/data when present).
report: $(STAMP)
	$(BIN)/python -m gloved.modelling.report --out report

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
	rm -f estimator/_kernel.c estimator/_kernel.*.so
