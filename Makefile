# Two commands do all set-up on a fresh machine (Python >= 3.11):
#   make report   - the main job: every bundled scenario x variant x model, reports/ written
#   make test     - the test suite
# The virtual environment .venv is created on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.fwca-installed

.PHONY: report test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

report: $(STAMP)
	$(BIN)/fwca report

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/fwca bench

clean:
	rm -rf $(VENV) out .pytest_cache
