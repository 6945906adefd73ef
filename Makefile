# tltlc — developer entry points. `make demo` and `make test` work on a fresh machine.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
BASE := $(VENV)/.installed-base

.PHONY: setup test test-fast demo docs-img docs-api generate identity bench reproduce suite scale gaps-study table1-gaps lint clean

# the package alone (enough for the demo), then the development extras (tests, lint)
$(BASE): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e .
	touch $(BASE)

$(STAMP): $(BASE)
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest

# the quick subset (about a minute on 2 cores): leaves out the tests marked slow, the
# modules and test functions listed in tests/slow_tests.txt (tests/conftest.py)
test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

PAPER := specs/paper
OUT := build/paper

# the paper example end to end: compile, check, plan, train a small batch with the default
# recipe (PPO, original+phi), evaluate, render
demo: $(BASE)
	$(BIN)/tltlc compile $(PAPER)/spec.tltl --world $(PAPER)/world.yaml -o $(OUT)
	$(BIN)/tltlc compile $(PAPER)/literal.tltl -o $(OUT)/literal
	$(BIN)/tltlc check $(PAPER)/spec.tltl --world $(PAPER)/world.yaml
	$(BIN)/tltlc plan $(PAPER)/spec.tltl --world $(PAPER)/world.yaml
	rm -rf $(OUT)/run
	$(BIN)/tltlc train --spec $(PAPER)/spec.tltl --world $(PAPER)/world.yaml \
	  --episodes 10000 --seeds 32 --out $(OUT)/run --quiet
	$(BIN)/tltlc evaluate $(OUT)/run --episodes 10
	$(BIN)/tltlc render fspa $(OUT)/fspa.json -o $(OUT)/fspa.svg
	$(BIN)/tltlc render world $(PAPER)/world.yaml -o $(OUT)/world.png
	$(BIN)/tltlc render world $(PAPER)/world.yaml --run $(OUT)/run --seed 0 -o $(OUT)/trajectory.png
	$(BIN)/tltlc render curves $(OUT)/run -o $(OUT)/curves.png
	@echo "demo: $(OUT)/fspa.svg $(OUT)/world.png $(OUT)/trajectory.png $(OUT)/curves.png"
	@echo "demo: artifacts in $(OUT)/ (fspa.json, energy.json, energy.world.json, run/)"

# the README's pictures (no training: the automaton and the worlds)
docs-img: $(BASE)
	$(BIN)/tltlc compile $(PAPER)/spec.tltl --world $(PAPER)/world.yaml -o build/docs-img
	$(BIN)/tltlc render fspa build/docs-img/fspa.json -o docs/img/fspa.svg
	$(BIN)/tltlc render world $(PAPER)/world.yaml -o docs/img/world.png
	$(BIN)/tltlc render world specs/warehouse/world.yaml -o docs/img/warehouse.png
	$(BIN)/python -m tltlc.docs_cli > docs/cli.md

docs-api: $(BASE)
	$(BIN)/python -m tltlc.docs_api > docs/api.md

# the files derived from the settings' declarations (tltlc/train_options.py, the settings
# table of docs/learning.md), and the API reference that documents them
generate: $(BASE)
	$(BIN)/python -m tltlc.learn.generate
	$(BIN)/python -m tltlc.docs_api > docs/api.md

# the eight check configurations and their resumed twins, hashed (benchmarks/identity.py);
# IDENTITY=FILE compares with the hashes of another tree
identity: $(BASE)
	$(BIN)/python benchmarks/identity.py $(if $(IDENTITY),--compare $(IDENTITY),)

bench: $(STAMP)
	$(BIN)/python benchmarks/compile.py
	$(BIN)/python benchmarks/env.py
	$(BIN)/python benchmarks/train.py
	$(BIN)/python benchmarks/startup.py
	$(BIN)/python benchmarks/scale.py
	$(BIN)/python benchmarks/stochastic.py

# the paper's Table 1 (experiments/table1.sweep.yaml: 7 configurations x 500 seeds x 10 000
# episodes: 25 minutes on a 2-core Xeon, about an hour on a 2-core EPYC) through
# `tltlc sweep`: results/table1.md and results/table1.json (the sweep's summary),
# results/curves.png; reuses finished runs in build/table1 and resumes interrupted ones
TABLE1_RUNS := $(addprefix build/table1/paper/,gaps-original+rho gaps-original+rho+J \
  gaps-original qlearning-original+rho+J ppo-default ppo-former gaps-default-reward)
reproduce: $(BASE)
	$(BIN)/tltlc sweep experiments/table1.sweep.yaml --allow-outside --out build/table1 --resume --quiet
	mkdir -p results
	cp build/table1/summary.md results/table1.md
	cp build/table1/summary.json results/table1.json
	$(BIN)/tltlc render curves $(TABLE1_RUNS) -o results/curves.png

# GAPS's sensitivity study (issue 28; docs/learning.md "GAPS's defaults"): 27 configurations
# on the paper's task, GAPS's defaults on the suite and on fresh seeds, 64 seeds x 10 000
# episodes each, through `tltlc sweep`: results/gaps.md, results/gaps*.json (the summaries),
# results/gaps-curves.png; reuses finished runs in build/gaps*
GAPS_RUNS := $(addprefix build/gaps/paper/,paper defaults defaults-lambda1 defaults-no-baseline \
  defaults-no-step-cost defaults-dead-start)
gaps-study: $(BASE)
	$(BIN)/tltlc sweep experiments/gaps.sweep.yaml --allow-outside --out build/gaps --resume --quiet
	$(BIN)/tltlc sweep experiments/gaps-suite.sweep.yaml --allow-outside --out build/gaps-suite --resume --quiet
	$(BIN)/tltlc sweep experiments/gaps-fresh.sweep.yaml --allow-outside --out build/gaps-fresh --resume --quiet
	mkdir -p results
	$(BIN)/python experiments/gaps_study.py build/gaps build/gaps-suite build/gaps-fresh results/gaps.md
	cp build/gaps/summary.json results/gaps.json
	cp build/gaps-suite/summary.json results/gaps-suite.json
	cp build/gaps-fresh/summary.json results/gaps-fresh.json
	$(BIN)/tltlc render curves $(GAPS_RUNS) --all-seeds -o results/gaps-curves.png

# Table 1's GAPS columns of tltlc 0.1.2 alone (experiments/table1-gaps.sweep.yaml: 4
# configurations x 500 seeds x 10 000 episodes, about 30 minutes on 2 cores):
# results/table1-gaps.md and .json; `make reproduce` trains the same runs in build/table1
table1-gaps: $(BASE)
	$(BIN)/tltlc sweep experiments/table1-gaps.sweep.yaml --allow-outside --out build/table1-gaps --resume --quiet
	mkdir -p results
	cp build/table1-gaps/summary.md results/table1-gaps.md
	cp build/table1-gaps/summary.json results/table1-gaps.json

# the task suite (experiments/suite.sweep.yaml: the 10 tasks of specs/suite/ x 3
# configurations x 64 seeds x 10 000 episodes, about 45 minutes on 2 cores) through
# `tltlc sweep`: results/suite.md and results/suite.json; reuses finished runs in build/suite
suite: $(BASE)
	$(BIN)/tltlc sweep experiments/suite.sweep.yaml --allow-outside --out build/suite --resume --quiet
	mkdir -p results
	cp build/suite/summary.md results/suite.md
	cp build/suite/summary.json results/suite.json

# the scale suite (specs/scale/scale.json: 6 to 12 robots, joint products of 10^12 and more):
# each task trained with `tltlc train --seeds 32` and nothing else (the default recipe),
# evaluated, and measured against issue 24's targets (success, makespan against the
# sub-team optimum, peak memory, minutes): results/scale.md and results/scale.json
# (experiments/scale.py; runs in build/scale, kept with SCALE_RESUME=1)
scale: $(BASE)
	$(BIN)/python experiments/scale.py --out build/scale $(if $(SCALE_RESUME),--resume,)

lint: $(STAMP)
	$(BIN)/ruff check tltlc tests benchmarks experiments
	$(BIN)/mypy

clean:
	rm -rf build .pytest_cache .ruff_cache .mypy_cache
