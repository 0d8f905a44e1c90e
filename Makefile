# Two set-up commands, each self-contained on a fresh Debian/Ubuntu machine with
# python3 and make:  `make demo`  and  `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast bench toolchain clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip setuptools wheel
	$(PY) -m pip install -q -e '.[test,plot]'
	touch $@

# The firmware tests need avr-gcc, avr-libc and simavr from the system's packages.
toolchain:
	@sh firmware_bridge/tools/install-toolchain.sh

demo: $(STAMP)
	$(VENV)/bin/gimbalkit demo

# Whole suite: the fast default set plus the tests marked slow.
test: $(STAMP) toolchain
	$(PY) -m pytest -m 'not hardware' -q

# The fast default set only, for the edit-test loop.
test-fast: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) -m pip install -q -e '.[test,bench]'
	$(PY) benchmarks/quat.py
	$(PY) benchmarks/broad.py

clean:
	rm -rf $(VENV) build firmware_bridge/build src/*.egg-info
