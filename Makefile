# Two set-up commands, each self-contained on a fresh Debian/Ubuntu machine with
# python3 and make:  `make demo`  and  `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast test-asan test-aarch64 lint fuzz bench docs toolchain clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip setuptools wheel
	$(PY) -m pip install -q -e '.[test,plot]'
	touch $@

# The firmware tests need avr-gcc, avr-libc and simavr from the system's packages, the
# aarch64 checks gcc-aarch64-linux-gnu, libc6-dev-arm64-cross and qemu-user.
toolchain:
	@sh firmware_bridge/tools/install-toolchain.sh

demo: $(STAMP)
	$(VENV)/bin/gimbalkit demo

# Everything CI checks: lint, format and type checks; the docs build (warnings are
# errors); the C cores cross-built for aarch64 under qemu-user; the compiled core's tests
# on an AddressSanitizer + UndefinedBehaviorSanitizer build; then the whole suite, the
# fast default set plus the tests marked slow (last, so its summary closes the run).
test: $(STAMP) toolchain lint docs
	$(MAKE) test-aarch64
	$(MAKE) test-asan
	$(PY) -m pytest -m 'not hardware' -q

# tests/ccore on a sanitizer build of the C core (build/asan/); skipped, with a notice,
# where the compiler has no sanitizer runtime.
test-asan: $(STAMP)
	sh csrc/sanitize.sh $(PY)

# The C core and the firmware's portable core cross-built for aarch64 (a Raspberry Pi's
# CPU) and tested under qemu-user: same bits as on this machine, shared vectors pass;
# skipped, with a notice, where the cross toolchain or qemu-user is missing.
test-aarch64:
	sh csrc/test_aarch64.sh

# The fast default set only, for the edit-test loop.
test-fast: $(STAMP)
	$(PY) -m pytest -q

# Lint, format check and type check of the library and the simulators (config in pyproject.toml).
LINT_STAMP := $(VENV)/.lint-installed
$(LINT_STAMP): $(STAMP) pyproject.toml
	$(PY) -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['optional-dependencies']['lint']))" > $(VENV)/lint-requirements.txt
	$(PY) -m pip install -q -r $(VENV)/lint-requirements.txt
	touch $@

lint: $(LINT_STAMP)
	$(VENV)/bin/ruff check src sim tests benchmarks
	$(VENV)/bin/ruff format --check src sim tests benchmarks
	$(VENV)/bin/mypy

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

# The documentation site (guides + API reference from the docstrings) into site/;
# --strict turns every warning (a broken link, a bad docstring) into an error.
DOCS_STAMP := $(VENV)/.docs-installed
# Only the extra's packages: the package itself is already installed (editable) by $(STAMP).
$(DOCS_STAMP): $(STAMP) pyproject.toml
	$(PY) -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['optional-dependencies']['docs']))" > $(VENV)/docs-requirements.txt
	$(PY) -m pip install -q -r $(VENV)/docs-requirements.txt
	touch $@

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) build firmware_bridge/build src/*.egg-info site
