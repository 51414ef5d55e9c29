# dualarm: `make install`, `make test`, `make demo`, `make bench`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: install test demo bench objects clean

install: $(BIN)/dualarm

$(BIN)/dualarm: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	@touch $@

test: install
	$(BIN)/python -m pytest

demo: install
	PATH="$(abspath $(BIN)):$$PATH" bash scripts/demo.sh

bench: install
	$(BIN)/python bench/clustering.py
	$(BIN)/python bench/ik.py
	$(BIN)/python bench/collision.py

objects: install
	$(BIN)/python objects/make_objects.py

clean:
	rm -rf $(VENV) databases/*.h5 .pytest_cache
