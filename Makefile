# `make tour` and `make test` each set up .venv first (python3 -m venv + pip).
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: setup test tour models bench docs clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	# The CPU build of torch first: a looser requirement would pull a multi-GB CUDA build.
	$(VENV)/bin/pip install torch==2.13.0
	$(VENV)/bin/pip install -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadfile -p no:cacheprovider tests

tour: $(STAMP)
	$(VENV)/bin/inspectlang tour

models: $(STAMP)
	$(VENV)/bin/inspectlang models

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

docs: $(STAMP)
	$(PY) -m inspectlang.cli._reference docs/cli.md

clean:
	rm -rf $(VENV) build dist *.egg-info tour-out
