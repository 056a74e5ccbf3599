# Everything a fresh clone needs, in two commands:
#   make demo   builds growpath into .venv and runs the paper's example end to end
#   make test   builds growpath into .venv and runs every test (Rust and Python)
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test install rust-test python-test clean

demo: install
	$(BIN)/growpath demo --out out/demo

test: rust-test python-test

rust-test:
	cargo test --release --workspace --exclude growpath-python

python-test: install
	$(BIN)/python -m pytest -q

# The virtual environment with the test references (Pinocchio, Coal, scipy) and the package,
# built from the crate by maturin in release mode.
install: $(BIN)/.deps-installed
	$(BIN)/maturin develop --release --quiet

$(BIN)/.deps-installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet maturin numpy scipy matplotlib pytest pin coal example-robot-data yourdfpy trimesh pyyaml
	touch $@

clean:
	rm -rf $(VENV) target out
