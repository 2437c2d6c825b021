# td3lab: `make quickstart` sets up .venv and trains; `make test` runs ruff and the whole test suite.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.td3lab-installed

.PHONY: setup quickstart test lint clean

setup: $(STAMP)

# torch first, pinned to the CPU build on this disk; the project's own range is then already satisfied.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

# The main job: TD3 learns Pendulum-v1 in about 2 minutes on one core (eval mean from about -1200 to about -200).
quickstart: $(STAMP)
	$(BIN)/td3lab-train env=pendulum train.total_steps=15000 train.eval_every=1000 \
	    hydra.run.dir=runs/quickstart/baseline/seed_0
	@echo "Run dir: runs/quickstart/baseline/seed_0 (evals.csv has the learning curve)"
	@cat runs/quickstart/baseline/seed_0/evals.csv | cut -d, -f1,3

lint: $(STAMP)
	$(BIN)/ruff check .

# pytest's exit code 5 (no tests collected) is a failure here, not a pass.
test: $(STAMP) lint
	$(BIN)/pytest; rc=$$?; if [ $$rc -eq 5 ]; then echo "pytest collected no tests"; exit 1; fi; exit $$rc

clean:
	rm -rf $(VENV) runs outputs multirun reports
