# Two entry points (see README): `make demo` and `make test`.
# Both bootstrap a virtual environment in .venv from the system python3.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test lint typecheck docs unit unit-fast sample-data bench bench-pipeline clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,fast,mujoco]'
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(BIN)/ballbot demo --out reports/demo

lint: $(STAMP)
	$(BIN)/ruff check ballbot_analysis tests benchmarks examples docs
	$(BIN)/lint-imports

typecheck: $(STAMP)
	$(BIN)/mypy ballbot_analysis

unit: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n auto --dist loadfile

test: lint typecheck docs unit

sample-data: $(STAMP)
	$(BIN)/ballbot sample-data --out sample_data --overwrite

bench: $(STAMP)
	$(BIN)/python benchmarks/sim_batch.py
	$(BIN)/python benchmarks/ingest.py

bench-pipeline: $(STAMP)  # about an hour on 2 cores: 100 logs, three ways, and a baseline
	$(BIN)/python benchmarks/pipeline.py --logs 100

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache

docs: $(STAMP)  # the documentation site, warnings are errors
	$(BIN)/python -m sphinx -W --keep-going -q -b html docs build/docs
	$(BIN)/python docs/check_api.py build/docs  # every exported name is on the site

unit-fast: $(STAMP)  # a quicker loop while developing: the tests not marked slow
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n auto --dist loadfile -m "not slow"
