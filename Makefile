# The two set-up commands of the README: `make demo` (the main job) and `make test`.
# Both create .venv and install the package (editable) on first use, and leave the working tree
# clean (`git status` empty).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: hardware-results demo results test test-slow test-all lint install clean generated notebooks robustness-results

# The test extra pulls every extra ([all]: Pinocchio, example-robot-data, matplotlib, MuJoCo,
# SciPy, and Dask so that the Dask test runs rather than skips) and the test tools.
$(STAMP): pyproject.toml Makefile
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

# The closed-loop experiments on the realistic cell (both plants) and on the ideal plant (the
# reference); each prints PASS/FAIL per target. A FAIL does not stop the demo (simulate's own
# exit status is 1 then); a crash does.
EXPERIMENTS := track press surface control
# The demo runs in DEMO_DIR and so writes its results to DEMO_DIR/results/<experiment>/: by
# default build/demo (ignored), so that `make demo` leaves the working tree clean. The committed
# results/ (the figures and metrics the README shows) is a snapshot: `make results` refreshes it.
DEMO_DIR ?= build/demo
MULTIARM := $(CURDIR)/$(BIN)/multiarm

demo: $(STAMP)
	mkdir -p $(DEMO_DIR)
	cd $(DEMO_DIR) && $(MULTIARM) demo
	@cd $(DEMO_DIR) && for p in pinocchio mujoco; do for e in $(EXPERIMENTS); do \
	  $(MULTIARM) simulate $$e --plant $$p --quiet; test $$? -le 1 || exit 1; done; done
	@cd $(DEMO_DIR) && for e in $(EXPERIMENTS); do \
	  $(MULTIARM) simulate $$e --plant-profile ideal --quiet; test $$? -le 1 || exit 1; done
	@cd $(DEMO_DIR) && $(MULTIARM) simulate surface --plant-profile ideal --roughness --quiet; \
	  test $$? -le 1
	$(IGNORE_VERDICT)@cd $(DEMO_DIR) && $(MULTIARM) verdict

# The demo into the repository's results/ (the committed snapshot): run it deliberately.
results:
	$(MAKE) demo DEMO_DIR=$(CURDIR) IGNORE_VERDICT=-

# The paper's cell on both hardware options (results/hardware/, about 1.5 h on 2 cores): every
# experiment of the dual and the triple PUMA on both plants at --hardware paper and modern, full
# length (the runs' metrics.json under results/hardware/targets/<hardware>/, their verdict in
# results/hardware/targets_<hardware>.md), then the design space's 144 runs.
HARDWARE_SYSTEMS := dual_puma560_rod triple_puma560_plate
HARDWARE_EXPERIMENTS := track press surface
hardware-results: $(STAMP)
	@for h in paper modern; do for s in $(HARDWARE_SYSTEMS); do for p in pinocchio mujoco; do \
	  for e in $(HARDWARE_EXPERIMENTS); do run=build/hardware/$$h/$${s}_$${p}_$$e; \
	  $(MULTIARM) simulate $$e --hardware $$h --system $$s --plant $$p --quiet --out $$run; \
	  test $$? -le 1 || exit 1; mkdir -p results/hardware/targets/$$h/$${s}_$${p}_$$e; \
	  cp $$run/metrics.json results/hardware/targets/$$h/$${s}_$${p}_$$e/; \
	done; done; done; \
	{ echo "# The paper's cell on --hardware $$h: the verdict of \`make hardware-results\`"; \
	  echo; echo '```text'; $(MULTIARM) verdict results/hardware/targets/$$h; rc=$$?; \
	  echo '```'; } > results/hardware/targets_$$h.md; test $$rc -le 1 || exit 1; done
	$(BIN)/python -m generator.simulation.experiments.design_space --out results/hardware \
	  --joint-torque-sensing both

# The robustness snapshot (results/robustness*, hours on 2 cores): whole experiments, both plants,
# the grid and 8 Monte-Carlo draws, then the loop model's boundaries against full-length runs of
# three systems (results/robustness/boundaries; --run runs the grids it does not find).
robustness-results: $(STAMP)
	$(MULTIARM) robustness --plant pinocchio --out results/robustness
	$(MULTIARM) robustness --plant mujoco --out results/robustness_mujoco
	$(MULTIARM) robustness --plant pinocchio --samples 8 --out results/robustness
	$(MULTIARM) robustness --plant mujoco --samples 8 --out results/robustness_mujoco
	$(BIN)/python -m generator.simulation.experiments.boundaries --run

# -rs: every skipped test is listed with its reason; -n 2 --dist loadfile: both cores
# (pytest-xdist), a test file's tests on one worker so that its module fixtures are built once
# (16.6 min against 17.8 min spread test by test, measured side by side); the caches on disk are
# shared and written atomically. make test leaves the tests marked slow (pyproject.toml) to make test-all, which
# runs them after it (make test-slow alone); CI runs both.
PYTEST := $(BIN)/python -m pytest -q -rs -n 2 --dist loadfile --durations=10
test: $(STAMP)
	$(PYTEST) -m "not slow"

test-slow: $(STAMP)
	$(PYTEST) -m slow

test-all: test test-slow

# Lint and format check (ruff, configured in pyproject.toml) and the layer contracts.
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports

clean:
	rm -rf $(VENV) build *.egg-info

# Refresh the committed generated C (a test fails when it is stale).
generated: $(STAMP)
	$(BIN)/multiarm generate dual_puma560_rod -o generated/dual_puma560_rod

# Rewrite and execute the notebooks (their cells live in notebooks/make_notebooks.py).
notebooks: $(STAMP)
	$(BIN)/python notebooks/make_notebooks.py
