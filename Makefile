# scppl: every entry point. `make run` and `make test` work on a fresh clone.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
export VIRTUAL_ENV := $(abspath $(VENV))
export PATH := $(abspath $(VENV))/bin:$(PATH)

.PHONY: install venv build run test test-rust test-py test-slow bench lint fmt clean

$(PY):
	python3 -m venv $(VENV)
	$(PIP) install --no-cache-dir --upgrade pip

# Python deps are pinned in requirements.txt; the stamp makes re-runs instant.
# PyPI's Linux torch pulls ~3.5 GB of CUDA wheels (4.4 GB installed), which filled
# CI's disk once. So: no wheel cache, and torch first, on its own, so its
# downloaded wheels are deleted before the rest arrive.
$(VENV)/.deps: requirements.txt | $(PY)
	$(PIP) install --no-cache-dir "$$(sed -n 's/^\(torch==[^ ]*\).*/\1/p' requirements.txt)"
	$(PIP) install --no-cache-dir -r requirements.txt
	touch $@

venv: $(VENV)/.deps

# Builds the Rust core in release mode and installs it into the venv (editable).
build: venv
	$(VENV)/bin/maturin develop --release --quiet

install: build

# A smoke-sized study (its Table I is printed), then the committed study's policies on two
# held-out routes and where its figures and recordings are.
run: install
	$(VENV)/bin/scppl reproduce --quick --out results/quick
	$(VENV)/bin/scppl showcase --routes 2

test: install test-rust test-py

test-rust:
	cargo test --workspace --release

test-py: install
	$(PY) -m pytest -q tests

# Soaks: 100K-step random runs that must stay finite and flat in memory (a few minutes).
test-slow: install
	$(PY) -m pytest -q tests -m slow

bench: install
	cargo bench --workspace
	$(PY) benches/env_throughput.py

lint: venv
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets --release -- -D warnings
	$(VENV)/bin/ruff check python tests benches tools
	$(VENV)/bin/ruff format --check python tests benches tools

fmt: venv
	cargo fmt --all
	$(VENV)/bin/ruff format python tests benches tools
	$(VENV)/bin/ruff check --fix python tests benches tools

clean:
	cargo clean
	rm -rf $(VENV)
