# firesight — every target makes its own virtual environment in .venv/ and installs what it needs.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench lint install clean system-deps

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 11), "firesight needs Python 3.11+"'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev,train]'
	@touch $(STAMP)

install: $(STAMP)  ## create .venv/ with firesight, its test tools and the train extra

demo: $(STAMP)  ## run the built-in demo; outputs in demo-output/
	$(BIN)/firesight demo --out demo-output

test: $(STAMP)  ## run the test suite (real-data tests use ../shared/data when present)
	$(BIN)/pytest -q

bench: $(STAMP)  ## speed table, pinned to one core
	taskset -c 0 $(BIN)/firesight bench

lint: $(STAMP)
	$(BIN)/ruff check src tests

clean:
	rm -rf $(VENV) demo-output .pytest_cache

system-deps:  ## Debian packages the tests need (root)
	bash scripts/install-system-deps.sh
