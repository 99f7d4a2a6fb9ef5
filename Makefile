# One-command entry points. `make test` and `make reproduce` work on a fresh Debian machine with
# Python 3.11 (the setup installs what is missing); see README.md.

PY := .venv/bin/python
SMOKE_OUT := scratch/smoke
export MUJOCO_GL ?= egl

.PHONY: help setup test reproduce smoke bench clean distclean

help:
	@echo "make setup      create .venv, install pinned requirements, mw_lib and the 'mw_lib' kernel"
	@echo "make test       setup, then the full test suite (includes every notebook with SMOKE=True)"
	@echo "make reproduce  setup, then execute every notebook headless into results/executed/"
	@echo "make smoke      setup, then every notebook with SMOKE=True into $(SMOKE_OUT)/"
	@echo "make bench      setup, then the model and environment benchmark (python -m mw_lib bench)"
	@echo "make clean      remove scratch outputs and caches (keeps .venv and results/)"
	@echo "make distclean  clean, and remove .venv"

setup:
	@bash environment/setup.sh

test: setup
	$(PY) -m pytest -q

reproduce: setup
	$(PY) -m mw_lib.runner --out results/executed

smoke: setup
	$(PY) -m mw_lib.runner --smoke --out $(SMOKE_OUT)

bench: setup
	$(PY) -m mw_lib bench

clean:
	rm -rf scratch .pytest_cache
	find . -path ./.venv -prune -o -type d \( -name __pycache__ -o -name .ipynb_checkpoints \) -print0 | xargs -0 rm -rf

distclean: clean
	rm -rf .venv *.egg-info
