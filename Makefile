# Set-up, tests and the default comparison. `make evaluate` and `make test` work on a fresh clone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup test test-all evaluate results lint format bench export-target docs docs-check clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# torch first and pinned: an unpinned torch pulls a multi-GB CUDA build.
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e ".[test,train,export,ray,docs,clients]"
	touch $(STAMP)

# One pytest worker per core (pytest-xdist); the 15 slowest tests are printed after the run.
PYTEST := $(BIN)/python -m pytest -q -n auto --durations=15

test: setup
	$(PYTEST)

test-all: setup
	$(PYTEST) -m ""

evaluate: setup
	$(BIN)/python -m evaluate

# The default comparison again, then the docs' results page and the README's headline table
# made from it (python -m evaluate.pages; never typed by hand).
results: setup
	$(BIN)/python -m evaluate --output results
	$(BIN)/python -m evaluate.pages results

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

format: setup
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

# The documentation site, into build/site; broken links and missing references fail it.
docs: setup
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

# The built site's front page and the tabulated-controller page as seen in headless Chromium
# (Debian's chromium package, installed here when missing), into build/screenshots.
CHROMIUM_FLAGS := --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
	--disable-background-networking --disable-component-update --disable-sync \
	--hide-scrollbars --window-size=1280,1100
docs-check: docs
	@command -v chromium >/dev/null || { \
	  echo "installing Debian's chromium (for the screenshots)"; \
	  { apt-get update -qq && apt-get install -y -qq chromium >/dev/null; } || { \
	    echo "error: chromium is missing and could not be installed (needs root and Debian's" \
	      "package index): install the chromium package, then rerun make docs-check" >&2; \
	    exit 2; }; }
	mkdir -p build/screenshots
	for page in index:index.html tabulated:tabulated/index.html; do \
	  profile=$$(mktemp -d); \
	  chromium $(CHROMIUM_FLAGS) --user-data-dir=$$profile \
	    --screenshot=build/screenshots/$${page%%:*}.png "file://$(CURDIR)/build/site/$${page#*:}" \
	    2>/dev/null || exit 1; \
	  rm -rf $$profile; \
	done
	@ls -l build/screenshots

bench: setup
	$(BIN)/python benchmarks/env_throughput.py

# The C exports on the Crazyflie 2.1's instruction set: sizes for a Cortex-M4F and
# instructions per decision under QEMU. Installs Debian's cross compiler and QEMU if missing
# (apt-get, as root or through sudo).
ARM_PACKAGES := gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm
export-target: setup
	@if ! command -v arm-none-eabi-gcc >/dev/null || ! command -v qemu-system-arm >/dev/null \
	    || [ ! -f /usr/lib/arm-none-eabi/newlib/libm.a ]; then \
	  if ! command -v apt-get >/dev/null; then \
	    echo "export-target needs $(ARM_PACKAGES) (Debian packages); install them" >&2; exit 1; \
	  fi; \
	  SUDO=; [ "$$(id -u)" = 0 ] || SUDO="sudo -n"; \
	  echo "installing $(ARM_PACKAGES)"; \
	  $$SUDO apt-get install -y --no-install-recommends $(ARM_PACKAGES) || { \
	    echo "could not install $(ARM_PACKAGES): run as root, or install them yourself" >&2; \
	    exit 1; }; \
	fi
	$(BIN)/python benchmarks/c_export.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache build *.egg-info
