# SPADER Cell: every target sets up what it needs by itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
RUNTIME_STAMP := $(VENV)/.installed-runtime
DEV_STAMP     := $(VENV)/.installed-dev
CHECK_PLAN := ../shared/checks/check_plan.py
DOCKER_UP  := ../shared/tools/docker-up.sh
COMPOSE    := docker compose -f docker/compose.yaml
# The cell's documented ports and output (make cell MODBUS_PORT=1502 HTTP_PORT=8080 OUT=run1 to change them).
MODBUS_PORT ?= 5020
HTTP_PORT   ?= 8000
OUT         ?= out

.PHONY: install runtime test test-fast bench bench-parts docs soak lint check-plan cell compose clean

# The runtime and the simulated cell (the sim extra: pybullet, the operator, the plots); no PyTorch, no test tools.
# A real cell's service and gateway need the runtime alone: pip install . (docker/Dockerfile.service).
runtime: $(RUNTIME_STAMP)

$(RUNTIME_STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[sim]'
	$(BIN)/python -c "import service.core.bernstein, service.core.ik"  # compile the numba kernels into their cache
	touch $@

# The runtime, the test tools (dev) and the training stack (train: the training tests run too).
install: $(DEV_STAMP)

$(DEV_STAMP): $(RUNTIME_STAMP)
	@command -v mbpoll >/dev/null && command -v chromium >/dev/null && command -v faketime >/dev/null || \
		{ apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mbpoll chromium faketime; }
	$(BIN)/python -m pip install --quiet -e '.[sim,dev,train]'
	touch $@

test: install
	$(BIN)/ruff check service gateway models simulator tests bench
	$(BIN)/mypy
	$(BIN)/python -m pytest -q
	@if [ -f $(CHECK_PLAN) ]; then $(BIN)/python $(CHECK_PLAN) --cmd "$(BIN)/spader plan"; \
	else echo "no $(CHECK_PLAN) beside this clone: public planning check skipped"; fi

# The edit-test loop: everything but the tests with real processes and sockets (marked slow), in under a minute.
test-fast: install
	$(BIN)/python -m pytest -q -m "not slow"

cell: runtime
	$(BIN)/spader cell --scenario fig17 --out $(OUT) --modbus-port $(MODBUS_PORT) --http-port $(HTTP_PORT)

# The cell in containers (docker/compose.yaml): a Docker engine is brought up with ../shared/tools/docker-up.sh
# when none answers, the runtime image built, the four processes and the task runner started in order (each waits
# for the ones it needs); Fig. 17's report lands in out/compose/ (or SPADER_OUT).
compose:
	@timeout 10 docker info >/dev/null 2>&1 || { [ -x $(DOCKER_UP) ] && $(DOCKER_UP); } || \
		{ echo "make compose: no Docker engine, and $(DOCKER_UP) could not start one"; exit 1; }
	mkdir -p $${SPADER_OUT:-out/compose}
	export SPADER_OUT=$$(realpath $${SPADER_OUT:-out/compose}) \
		SPADER_TOKEN=$$($(PYTHON) -c 'import secrets; print(secrets.token_urlsafe(24))'); \
	rm -f $$SPADER_OUT/t0 $$SPADER_OUT/plc.jsonl; \
	$(COMPOSE) build && \
		$(COMPOSE) up --abort-on-container-exit --exit-code-from task; status=$$?; \
	$(COMPOSE) down --timeout 5 >/dev/null 2>&1; exit $$status

# The fuzzers in full (the bounded form runs in `make test`), then ten minutes of the cell under load.
# The gateway fuzzer in full sends 10,000 frames in batches of 20, each batch held 2.3 s (past the
# gateway's 2 s limit for an unfinished frame): about 20 minutes, hence the longer test timeout.
soak: install
	SPADER_FUZZ_EXAMPLES=1000 $(BIN)/python -m pytest -q --timeout 1800 tests/service/test_openapi_fuzz.py tests/gateway/test_fuzz.py
	$(BIN)/python -m bench.soak --doc docs/benchmarks.md

check-plan: install
	$(BIN)/python $(CHECK_PLAN) --cmd "$(BIN)/spader plan"

bench: install
	$(BIN)/python -m bench.run --out docs/benchmarks.md

# The parts section of docs/benchmarks.md alone (issue 35; `make bench` runs it too): four runs of 5 minutes.
bench-parts: install
	$(BIN)/python -m bench.parts --doc docs/benchmarks.md

# The documentation site from docs/ into out/site/; --strict fails on a broken link or anchor.
docs: install
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet

lint: install
	$(BIN)/ruff check service gateway models simulator tests bench
	$(BIN)/mypy

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis .mypy_cache .ruff_cache
