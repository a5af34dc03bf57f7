# One-command set-up: both targets create .venv and install the project into it.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench clean tbb

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(BIN)/python -m fmus.native.core  # the compiled core; without a C compiler one line says so
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/contouring paper --out results/paper

# ecos (ecospy, the native FMUs' third host in the tests) needs Debian's libtbb12: installed
# here only when it is missing, and only as root (otherwise say how; its tests then skip)
tbb:
	@if ! /sbin/ldconfig -p 2>/dev/null | grep -q 'libtbb\.so\.12'; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get install -y -qq libtbb12 >/dev/null || (apt-get update -qq && apt-get install -y -qq libtbb12 >/dev/null); \
	  else echo "note: the ecos tests need libtbb12 (sudo apt-get install libtbb12)"; fi; fi

test: $(STAMP) tbb
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/python -m benchmarks

clean:
	rm -rf $(VENV) build .pytest_cache
