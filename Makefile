# Two commands for a fresh machine: `make benchmark` (the main job) and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: benchmark test clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e '.[dev,rl,render,formats,cluster]'
	touch $(STAMP)

benchmark: $(STAMP)
	$(BIN)/trax-gym benchmark

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy
	$(BIN)/pytest -m "not realtime"
	$(BIN)/pytest -m realtime -n 0  # alone: a 10 Hz loop and its watchdog must not share the cores

clean:
	rm -rf $(VENV) build dist *.egg-info
