# thermodem's checks. `make test` needs only cargo/rustc (with clippy and rustfmt) and
# python3 (>= 3.9, with venv) on PATH: it makes its own venv, installs the test dependencies,
# builds and installs the package (once, in release), and runs every check.

SHELL := bash
.SHELLFLAGS := -euo pipefail -c
.DEFAULT_GOAL := test

PYTHON ?= python3
VENV ?= .venv-test
VPY := $(VENV)/bin/python

.PHONY: test quick toolchain deps install cargo-test cargo-unit clippy fmt layout pytest pytest-quick \
	bench bench-abi3 bench-work-precision docs-stability wheel wheel-check sdist-check clean

test: toolchain fmt layout cargo-test clippy pytest
	@echo "make test: rustfmt, the layout checks, cargo test, clippy and pytest all passed"

# The developer loop: the Rust unit tests (no integration tests) and the pytest tests not marked
# `slow` (pyproject.toml: [tool.pytest.ini_options] markers), against the installed package.
quick: toolchain layout cargo-unit pytest-quick
	@echo "make quick: Rust unit tests and the fast pytest subset passed (make test runs everything)"

toolchain:
	@missing=0; \
	for tool in cargo rustc $(PYTHON); do \
	  if ! command -v $$tool >/dev/null 2>&1; then \
	    echo "make test: '$$tool' is not on PATH." >&2; missing=1; fi; \
	done; \
	if [ $$missing = 1 ]; then \
	  echo "make test: install Rust with rustup (https://rustup.rs) and Python >= 3.9 with venv." >&2; \
	  exit 1; fi
	@cargo clippy --version >/dev/null 2>&1 || { echo "make test: clippy is missing: rustup component add clippy" >&2; exit 1; }
	@cargo fmt --version >/dev/null 2>&1 || { echo "make test: rustfmt is missing: rustup component add rustfmt" >&2; exit 1; }
	@$(PYTHON) -c 'import sys, venv, ensurepip; sys.exit(sys.version_info < (3, 9))' 2>/dev/null || { \
	  echo "make test: $(PYTHON) must be Python >= 3.9 with the venv and ensurepip modules (Debian: apt-get install python3-venv)" >&2; exit 1; }
	@echo "make test: $$(cargo --version), $$(rustc --version), $$($(PYTHON) --version)"

# The venv and the test dependencies, redone when requirements-test.txt changes.
$(VENV)/.deps: requirements-test.txt
	$(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --disable-pip-version-check -r requirements-test.txt
	touch $@

deps: toolchain $(VENV)/.deps

# Builds the extension in release (maturin, through pip) and installs it into the venv.
install: deps
	$(VPY) -m pip install --quiet --disable-pip-version-check --no-build-isolation --no-deps --force-reinstall .

cargo-test: toolchain
	cargo test --workspace

cargo-unit: toolchain
	cargo test --workspace --lib

# The code's layout (docs/ARCHITECTURE.md): the core's modules depend one way, crates/py and
# the Python package have no import cycle, and no file or function of the core is over its
# size unless ARCHITECTURE.md names it. The self-test plants back-imports and checks that they
# are caught.
layout: toolchain
	$(PYTHON) tools/check_layers.py
	$(PYTHON) tools/check_layers.py --self-test
	$(PYTHON) tools/check_sizes.py

clippy: toolchain
	cargo clippy --workspace --all-targets -- -D warnings

fmt: toolchain
	cargo fmt --all --check

# pytest exits 5 when it collects no test: that is a failure here too.
PYTEST = rc=0; $(VPY) -m pytest tests/python -q -p no:cacheprovider $(1) || rc=$$?; \
	if [ $$rc = 5 ]; then echo "make: pytest collected no tests" >&2; exit 1; fi; \
	exit $$rc

pytest: install
	@$(call PYTEST,)

pytest-quick: install
	@$(call PYTEST,-m "not slow")

# Python's overhead over Rust on the paper's run (not part of `test`: it measures time).
bench: install
	$(VPY) benches/python_overhead.py

# Per-call overhead of the abi3 extension against one built for this interpreter only
# (both built into target/bench-abi3, each installed into its own venv; a few minutes).
bench-abi3: deps
	$(VPY) benches/python_overhead.py --abi3

# The wheel and the sdist, into dist/: one `cp39-abi3-manylinux_2_34_x86_64` wheel for CPython
# >= 3.9, checked by maturin's own manylinux audit (WHEEL_TAG: the glibc 2.34 symbols a build
# against this machine's glibc uses; README "From a wheel"). Release build, a few minutes.
# WHEEL_ARGS=--no-default-features builds a wheel for $(PYTHON)'s version only instead (no abi3).
DIST ?= dist
WHEEL_TAG ?= manylinux_2_34
WHEEL_ARGS ?=
wheel: deps
	rm -rf $(DIST)
	$(VENV)/bin/maturin build --release --compatibility $(WHEEL_TAG) --interpreter $(VPY) --out $(DIST) $(WHEEL_ARGS)
	$(VENV)/bin/maturin sdist --out $(DIST)
	@ls -l $(DIST)

# The wheel of dist/ installed into fresh venvs of CPython 3.9 and 3.13 (pyenv) with no cargo or
# rustc on PATH: `thermodem paper` and a pytest subset against the installed package
# (tools/wheel_check.py; about a minute). Not part of `test`: it fetches wheels from PyPI.
WHEEL_PYTHONS ?= 3.9 3.13
wheel-check:
	$(PYTHON) tools/wheel_check.py --dist $(DIST) $(foreach v,$(WHEEL_PYTHONS),--python $(v))

# The sdist of dist/ built from scratch by pip in a fresh venv, outside the repository, then
# `thermodem paper` (a release build from nothing: about 5 minutes on 2 cores).
sdist-check:
	$(PYTHON) tools/wheel_check.py --sdist --dist $(DIST)

# The work-precision benchmark with the peers (benches/peers; numba and scipy: pip install
# '.[bench]' into the venv), written into docs/img.
bench-work-precision: install
	$(VPY) benches/work_precision.py

# docs/STABILITY.md and docs/img/stability_*.png from the stress suite, stamped with the commit
# (about 15-25 minutes on 2 cores).
docs-stability: install
	$(VPY) tools/regen_stability.py

clean:
	rm -rf $(VENV) $(DIST)
