# graspforce — the two commands a newcomer needs: `make serve` and `make test`.
# A fresh machine needs only Python 3.11, pip and make: the virtual environment is created here.

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
HOST   ?= 127.0.0.1
PORT   ?= 8000
WORKERS ?= 2

# Small dense linear algebra: BLAS threads only add contention; the service scales with worker processes.
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

.PHONY: install install-serve serve test fuzz campaign quality-campaign batch-check bench bench-analysis bench-optimize bench-http bench-models bench-quality bench-cli bench-targets bench-datasets load-test container-check chaos screenshots worst-case clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# The viewer's three.js, pinned in app/static/package-lock.json, from the npm registry (no CDN at run time).
THREE := app/static/node_modules/three/build/three.module.js
$(THREE): app/static/package.json app/static/package-lock.json
	cd app/static && npm ci --no-audit --no-fund --loglevel=error
	touch $@

# What serving needs (the library, the server and the hand-model extras); the test tools, the extra solvers and Ray
# come on top for `make test`. The viewer's three.js is installed first: it ships inside the package. The editable
# install compiles the KKT kernels in place, so an edit of their source installs again.
$(VENV)/.installed-serve: pyproject.toml solver/conic/_kkt.pyx solver/conic/_interior_point.pyx solver/conic/_dense_lu.pxi solver/_grasp_kernels.pyx $(THREE) | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[server,models]'
	touch $@

$(VENV)/.installed: pyproject.toml $(VENV)/.installed-serve
	$(BIN)/python -m pip install --quiet -e '.[server,models,solvers,ray,dev]'
	touch $@


# The project's modules byte-compiled where the editable install imports them from, as pip compiles an installed
# package: where PYTHONDONTWRITEBYTECODE is set, every process would otherwise compile them again at its start (0.15 s
# of each `graspforce run`, server and test subprocess). Up-to-date files are only looked at.
COMPILE := $(BIN)/python -m compileall -q -j 0 graspforce app solver schemas bench tests

install: $(VENV)/.installed $(THREE)
	@$(COMPILE) > /dev/null

install-serve: $(VENV)/.installed-serve $(THREE)
	@$(COMPILE) > /dev/null

serve: install-serve
	$(BIN)/graspforce serve --host $(HOST) --port $(PORT) --workers $(WORKERS)

# pytest's exit code 5 (no tests collected) is a failure too.
test: install
	@$(BIN)/python -m pytest; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "pytest collected no tests"; exit 1; fi; exit $$rc

fuzz: install
	GRASPFORCE_FUZZ_EXAMPLES=$${GRASPFORCE_FUZZ_EXAMPLES:-1000} $(BIN)/python -m pytest tests/api/test_fuzz.py -q

# Fresh random seeds: optimize answers against the independent cvxpy statement (tests/campaign.py).
campaign: install
	$(BIN)/python -m tests.campaign --seeds $${SEEDS:-300} $${START:+--start $$START}

# Fresh random seeds: quality answers against a plain scipy hull and cvxpy programs (tests/quality_campaign.py).
quality-campaign: install
	$(BIN)/python -m tests.quality_campaign --seeds $${SEEDS:-300} $${START:+--start $$START}

bench: bench-analysis bench-optimize bench-http bench-models bench-quality bench-cli bench-targets bench-datasets

bench-analysis: install
	$(BIN)/python -m bench.bench_analysis

bench-optimize: install
	$(BIN)/python -m bench.bench_optimize

bench-http: install
	$(BIN)/python -m bench.bench_http

# The request-path targets, each printed with its measured value and PASS/MISS (wrk: apt-get install wrk).
bench-targets: install
	$(BIN)/python -m bench.targets

bench-models: install
	$(BIN)/python -m bench.bench_models

bench-quality: install
	$(BIN)/python -m bench.bench_quality

bench-cli: install
	$(BIN)/python -m bench.bench_cli

# The dataset targets (issue: grasp datasets at the solver's speed), each printed with its value and PASS/MISS.
bench-datasets: install
	$(BIN)/python -m bench.datasets

# Batch answers against single answers, byte for byte, on 2,160 lines of mixed grasps and options.
batch-check: install
	$(BIN)/python -m bench.batch_check --seed $${SEED:-11}

load-test: install
	$(BIN)/python -m bench.load_test --seconds $${SECONDS_LIMIT:-120}

container-check: install
	bash .ci/container-check

# Screenshots of the paper's grasps in the viewer (docs/img/), through Debian's chromium.
screenshots: install
	$(BIN)/python -m bench.screenshots

# The slowest request the limits allow, and /healthz while a flood of them runs.
worst-case: install
	$(BIN)/python -m bench.worst_case

# A worker SIGKILLed under load, then SIGTERM: 0 wrong answers, 0 5xx, back to full strength within 10 s.
chaos: install
	$(BIN)/python -m bench.chaos

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis *.egg-info
