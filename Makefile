# tltlc — developer entry points. `make demo` and `make test` work on a fresh machine.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup test demo bench lint clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest

demo: $(STAMP)
	$(BIN)/tltlc compile specs/paper/spec.tltl --world specs/paper/world.yaml -o build/paper/spec
	$(BIN)/tltlc compile specs/paper/literal.tltl -o build/paper/literal
	$(BIN)/tltlc check specs/paper/spec.tltl --world specs/paper/world.yaml
	$(BIN)/tltlc plan specs/paper/spec.tltl --world specs/paper/world.yaml
	@echo "demo: artifacts in build/paper/spec/ and build/paper/literal/"

bench: $(STAMP)
	$(BIN)/python benchmarks/compile.py
	$(BIN)/python benchmarks/env.py

lint: $(STAMP)
	$(BIN)/ruff check tltlc tests benchmarks
	$(BIN)/mypy

clean:
	rm -rf build .pytest_cache .ruff_cache .mypy_cache
