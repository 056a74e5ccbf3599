# Everything a fresh clone needs, in two commands:
#   make demo   builds growpath into .venv and runs the paper's example end to end
#   make test   builds growpath into .venv and runs every test (Rust and Python)
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test install rust-test python-test docs clean

demo: install
	$(BIN)/growpath demo --out out/demo

test: rust-test python-test

rust-test:
	cargo test --release --workspace --exclude growpath-python

# The quick benchmark first, so that pytest's summary closes the output.
python-test: install docs
	$(BIN)/growpath bench --quick
	$(BIN)/python -m pytest -q

# The docs site (mkdocs.yml, docs/): --strict fails on a broken link, a page missing from the nav
# or an API name mkdocstrings cannot resolve (not with --quiet, which hides the warnings that
# --strict counts). The site goes to site/ (not versioned).
docs: install
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

# The virtual environment with the test references (Pinocchio, Coal, scipy) and the package,
# built from the crate by maturin in release mode.
install: $(BIN)/.deps-installed
	$(BIN)/maturin develop --release --quiet

$(BIN)/.deps-installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet maturin numpy scipy matplotlib pytest pin coal toppra selenium example-robot-data yourdfpy trimesh pyyaml "ray>=2.9" coacd mkdocs mkdocs-material "mkdocstrings[python]"
	touch $@

# Rebuild the environment when this file's dependency list changes.
$(BIN)/.deps-installed: Makefile

# three.js for viewer.html: the ES-module build of the version pinned in viewer/package.json +
# package-lock.json is vendored in python/growpath/assets/three (2.2 MB, MIT), so that a wheel or
# sdist built by pip needs no npm. After changing the pin, `make three-update` fetches it with
# `npm ci` and copies it there; tests/test_install.py checks the copy against npm's files.
.PHONY: three-update
THREE_ASSETS := python/growpath/assets/three
three-update:
	cd viewer && npm ci --ignore-scripts --no-audit --no-fund
	rm -rf $(THREE_ASSETS)
	mkdir -p $(THREE_ASSETS)/build $(THREE_ASSETS)/examples/jsm/controls
	cp viewer/node_modules/three/build/three.core.js viewer/node_modules/three/build/three.module.js $(THREE_ASSETS)/build/
	cp viewer/node_modules/three/examples/jsm/controls/OrbitControls.js $(THREE_ASSETS)/examples/jsm/controls/
	cp viewer/node_modules/three/LICENSE viewer/node_modules/three/package.json $(THREE_ASSETS)/

# Headless Chromium and its driver for the viewer's browser test (Debian packages).
.PHONY: test-deps
python-test: test-deps
test-deps:
	@if [ ! -x /usr/bin/chromium ] || [ ! -x /usr/bin/chromedriver ]; then \
		apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium chromium-driver; fi

clean:
	rm -rf $(VENV) target out site
