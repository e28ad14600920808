# Two entry points, each doing all of its setup: `make bench` and `make test`.
VENV  := .venv
BIN   := $(VENV)/bin
STAMP := $(VENV)/.robobench-installed

.PHONY: setup bench test test-slow lint clean

setup: $(STAMP)

$(STAMP): pyproject.toml scripts/setup.sh
	bash scripts/setup.sh
	touch $(STAMP)

bench: setup
	$(BIN)/robobench suite smoke -j 2
	$(BIN)/robobench report

test: setup
	$(BIN)/python -m pytest

test-slow: setup
	$(BIN)/python -m pytest -m slow

lint: setup
	$(BIN)/ruff check robobench tests

clean:
	rm -rf $(VENV) results reports
