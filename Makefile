# make demo: set up .venv and run pincal's end-to-end demo (simulated UR10 + laser tracker).
# make test: set up .venv and run the test suite (dependencies pinned by constraints.txt).
# make test-newest: the same in .venv-newest with the newest releases the ranges in pyproject.toml admit.
# make docs: build the documentation site into site/ (strict: a broken link or reference fails the build).
# make dist: the sdist and the wheel, in dist/.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

NEWEST := .venv-newest

.PHONY: demo test test-newest constraints venv clean docs dist

venv: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[test,docs]"
	touch $(STAMP)

demo: $(STAMP)
	mkdir -p out
	$(BIN)/pincal demo --out-dir out/demo

test: $(STAMP)
	$(BIN)/python -m pytest -n 2

# The command-line reference is generated from the parsers by a MkDocs hook (docs/hooks/cli_reference.py).
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

dist: $(STAMP)
	rm -rf dist
	$(BIN)/python -m build --no-isolation --outdir dist .
	$(BIN)/python -m twine check --strict dist/*

test-newest:
	$(PYTHON) -m venv $(NEWEST)
	$(NEWEST)/bin/python -m pip install --quiet --upgrade pip
	$(NEWEST)/bin/python -m pip install --quiet --upgrade --upgrade-strategy eager -e ".[test,docs]"
	$(NEWEST)/bin/python -m pip freeze --exclude-editable
	$(NEWEST)/bin/python -m pytest -n 2

constraints: $(STAMP)
	{ sed -n '1,3p' constraints.txt; $(BIN)/python -m pip freeze --all --exclude-editable --exclude pip; } > constraints.txt.new
	mv constraints.txt.new constraints.txt

clean:
	rm -rf $(VENV) $(NEWEST) out .pytest_cache site dist
