# Two set-up commands: `make repro` (install + dvc repro on the defaults), `make test` (ruff, then pytest).
# A robot needs only the base install: pip install . (docs/shipping.md).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
export MUJOCO_GL ?= egl
export PATH := $(CURDIR)/$(BIN):$(PATH)

.PHONY: install repro test bench sysdeps clean

$(STAMP): pyproject.toml
	bash scripts/sysdeps.sh
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[pipeline,dev,ship]"
	touch $@

install: $(STAMP)

sysdeps:
	bash scripts/sysdeps.sh

repro: install
	$(BIN)/dvc repro

test: install
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) data dvclive .dvc/tmp .dvc/cache
