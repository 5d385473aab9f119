# viip — quick start: `make demo`, `make test` (each sets up .venv first).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed


.PHONY: demo test mutants venv bench bench-peers clean

$(STAMP): pyproject.toml setup.py src/viip/core/_core.cpp src/viip/core/buffers.hpp src/viip/core/contact.hpp src/viip/core/solver.hpp src/viip/core/fastcall.hpp \
		src/viip/sim/_harness.cpp src/viip/estimation/_estimator.cpp
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	@$(BIN)/python -c "import viip.render as r; r.check_backend()"
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/viip jump --out runs/demo-jump --overwrite  # a second demo replaces the first (only a folder viip wrote)

test: $(STAMP)
	$(BIN)/python -m pytest
	VIIP_NO_CORE=1 $(BIN)/python -m pytest -m closed_loop

mutants: $(STAMP)
	$(BIN)/python tools/mutants.py --jobs 2

# the whole table: pink and mink (the [bench] extra), PlaCo and TSID (their venvs, bench-peers)
bench: $(STAMP) bench-peers
	$(BIN)/python -m pip install --quiet -e ".[bench]"
	$(BIN)/viip bench

# PlaCo and TSID need other pinocchio versions: each gets its own virtual environment (the
# first run builds libtsid, about 10 minutes on 2 cores; later runs skip what is done)
bench-peers:
	bash bench/peers/setup.sh

clean:
	rm -rf $(VENV) .venv-placo .venv-tsid build *.egg-info src/*.egg-info src/viip/core/_core*.so src/viip/_core*.so \
		src/viip/sim/_harness*.so src/viip/estimation/_estimator*.so
