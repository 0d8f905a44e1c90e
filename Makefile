# Two set-up commands, each self-contained on a fresh Debian/Ubuntu machine with
# python3 and make:  `make demo`  and  `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast test-asan fuzz bench toolchain clean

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

# Whole suite: the fast default set plus the tests marked slow, then the compiled core's
# tests again on an AddressSanitizer + UndefinedBehaviorSanitizer build.
test: $(STAMP) toolchain
	$(PY) -m pytest -m 'not hardware' -q
	$(MAKE) test-asan

# tests/ccore on a sanitizer build of the C core (build/asan/); skipped, with a notice,
# where the compiler has no sanitizer runtime.
test-asan: $(STAMP)
	sh csrc/sanitize.sh $(PY)

# The fast default set only, for the edit-test loop.
test-fast: $(STAMP)
	$(PY) -m pytest -q

# Long coverage-guided fuzz runs of every reader (tests/fuzz/README.md).
FUZZ_RUNS ?= 20000
fuzz: $(STAMP)
	$(PY) -m pip install -q atheris
	for h in tests/fuzz/fuzz_*.py; do \
		case $$h in */fuzz_target.py) continue;; esac; \
		echo "== $$h"; $(PY) $$h -runs=$(FUZZ_RUNS) tests/data || exit 1; \
	done

bench: $(STAMP)
	$(PY) -m pip install -q -e '.[test,bench]'
	$(PY) benchmarks/quat.py
	$(PY) benchmarks/broad.py

clean:
	rm -rf $(VENV) build firmware_bridge/build src/*.egg-info
