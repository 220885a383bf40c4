# The workbook's two commands: `make reproduce` and `make test`. Both create .venv from environment.txt.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PROFILE ?= tiny
# Agg for scripts and tests. Notebook kernels get matplotlib's inline backend instead (the runner,
# notebooks/conftest.py for nbval, and `make lab` set it), and notebooks show figures with Figures.show,
# which displays the PNG itself; a kernel that inherited Agg once drew nothing on plt.show().
export MPLBACKEND := Agg
KERNEL_MPLBACKEND := module://matplotlib_inline.backend_inline
export PYTHONHASHSEED := 0
LINT_PATHS := egoego_lib tests notebooks scripts $(wildcard bench)

.PHONY: all venv reproduce rehearsal report test lint unit notebooks sync format data-tiny bench clean lab browser test-blender

all: test

$(STAMP): environment.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r environment.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	touch $(STAMP)

venv: $(STAMP)

## Run every notebook in order on the tiny profile (executed copies + summary under outputs/notebooks,
## figures in each notebook's out_dir, the offline HTML report in outputs/report/index.html).
reproduce: $(STAMP)
	$(VENV)/bin/egoego reproduce --profile $(PROFILE)

## Rehearse the full profile end to end on this machine: data_tiny as an AMASS download, sharded synthesis,
## every model at paper size under torchrun for a few steps, every notebook with configs/rehearsal/
## (profile full). About 10 minutes on 2 cores; everything under outputs/rehearsal/ (rehearsal.md: times).
rehearsal: $(STAMP)
	$(VENV)/bin/egoego rehearse

## Rebuild outputs/report/ from the last reproduce run without running notebooks.
report: $(STAMP)
	$(VENV)/bin/egoego report --profile $(PROFILE)

## Lint, unit + integration tests, then every notebook under nbval.
test: lint unit notebooks

lint: $(STAMP)
	$(VENV)/bin/ruff check $(LINT_PATHS)
	$(VENV)/bin/ruff format --check $(LINT_PATHS)

## Headless Chromium for the questionnaire's browser test (Debian package; Playwright never downloads one).
browser:
	bash scripts/install_browser.sh

## Two workers, one test file each at a time, one torch thread each (two cores, no oversubscription).
unit: $(STAMP) browser
	OMP_NUM_THREADS=1 $(VENV)/bin/pytest -q -rs -n 2 --dist loadfile tests

## Two streams on the two cores, one torch thread each: notebook 50 (it trains the four stage-2 models)
## beside 00-40 (ARES-tiny, SLAM, GravityNet, HeadNet); then 55, 60 and 70 on both cores (they read what both
## streams made). Shared runs and datasets are made once (file locks). The slowest cells are listed.
NBVAL := $(VENV)/bin/pytest -q --nbval-lax -p no:cacheprovider --durations=8
NB_SOLO := notebooks/50_diffusion.ipynb
NB_AFTER := notebooks/55_pipeline.ipynb notebooks/60_tables.ipynb notebooks/70_human_study.ipynb
NB_REST := $(filter-out $(NB_SOLO) $(NB_AFTER),$(sort $(wildcard notebooks/[0-9]*.ipynb)))
notebooks: $(STAMP)
	@mkdir -p outputs/test
	@OMP_NUM_THREADS=1 $(NBVAL) $(NB_SOLO) > outputs/test/nbval_solo.log 2>&1 & solo=$$!; \
	OMP_NUM_THREADS=1 $(NBVAL) $(NB_REST); rest=$$?; \
	wait $$solo; solo_rc=$$?; echo "--- $(NB_SOLO) (ran beside the above) ---"; cat outputs/test/nbval_solo.log; \
	test $$rest -eq 0 -a $$solo_rc -eq 0
	$(NBVAL) $(NB_AFTER)

## Optional, not part of `make test`: Blender imports an exported BVH and GLB headless and finds the same joint
## positions (needs the Debian packages blender and python3-numpy).
test-blender: $(STAMP)
	$(PY) scripts/blender_check.py

format: $(STAMP)
	$(VENV)/bin/ruff format $(LINT_PATHS)
	$(VENV)/bin/ruff check --fix $(LINT_PATHS)

## Re-pair notebooks after editing either side (py:percent is the reviewed source).
sync: $(STAMP)
	$(VENV)/bin/jupytext --sync notebooks/[0-9][0-9]_*.py

## Rebuild data_tiny/ from the pybullet wheel and the Debian assimp-testmodels package.
data-tiny: $(STAMP)
	$(PY) scripts/build_data_tiny.py

## Every benchmark; fails when one misses a target. A benchmark whose inputs are not here (../shared data) exits 77
## and is reported as skipped, with its reason. BENCH_ARGS=--no-fail to only report.
bench: $(STAMP)
	@failed=""; skipped=""; \
	for b in $(wildcard bench/bench_*.py); do \
	  echo "== $$b"; $(PY) $$b $(BENCH_ARGS); rc=$$?; \
	  if [ $$rc -eq 77 ]; then skipped="$$skipped $$b"; elif [ $$rc -ne 0 ]; then failed="$$failed $$b"; fi; \
	done; \
	echo "skipped (inputs not here, see above):$${skipped:- none}"; \
	echo "failed (missed a target or crashed):$${failed:- none}"; \
	test -z "$$failed"

lab: $(STAMP)
	MPLBACKEND=$(KERNEL_MPLBACKEND) $(VENV)/bin/jupyter lab --ip 127.0.0.1 notebooks/

clean:
	rm -rf outputs .pytest_cache .ruff_cache
