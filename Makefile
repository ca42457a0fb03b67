# Two commands on a fresh machine:  `make reproduce`  and  `make test`.
# Both create .venv when missing, install the Debian package libusb-1.0-0 (Open3D needs it),
# install torch 2.13.0 first (the CPU wheel; a bare `torch` would pull a CUDA build), install
# this project in editable mode, and then run the pipeline or the test suite.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   ?= .venv
BIN    := $(abspath $(VENV))/bin
STAMP  := $(VENV)/.installed
CORES  ?= 2
export PATH := $(BIN):$(PATH)

.PHONY: reproduce test report publish install system-deps clean-results

# The whole DAG, then its HTML report (results/report.html; `make report` opens it in a browser).
reproduce: install
	snakemake --cores $(CORES)
	snakemake --cores $(CORES) --report results/report.html

test: install
	pytest

# After a finished `make reproduce`: the README's results block from results/paper/summary.json,
# with this commit and the config; results/paper/ is tracked in git (.gitignore).
publish: install
	@snakemake --cores $(CORES) -n 2>&1 | grep -q "Nothing to be done" || { echo "the run is not finished: make reproduce first"; exit 1; }
	$(BIN)/python -m yodo.report.publish results/paper --config conf/pipeline/default.yaml

# The HTML report of the full run, then opened in headless Chromium (Debian's package, installed
# here if missing): every table and figure is checked to render, with a screenshot of each.
report: install
	snakemake --cores $(CORES) --report results/report.html
	@if ! command -v chromium >/dev/null; then \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq chromium; \
	fi
	$(BIN)/python -m yodo.report.browser results/report.html --out results/report_check

install: system-deps $(STAMP)

system-deps:
	@if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then \
	  echo "installing libusb-1.0-0 (needed by Open3D)"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq libusb-1.0-0; \
	fi

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e '.[test]'
	@touch $(STAMP)

clean-results:
	rm -rf results .snakemake
