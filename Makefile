# ETQMPC docking: one entry point for building, testing and running everything.
# `make demo` and `make test` are the two commands a new user needs (README.md).

CARGO ?= cargo
RELEASE_BIN := target/release/etqmpc

# FMUs packed by `make fmu` into target/fmu/<id>.fmu; each is a cdylib crate built
# with fmi2::export_fmi2! (fmu/uuv_plant, fmu/etqmpc).
FMUS := uuv_plant etqmpc
# Built beside them for the importer tests only (not packed).
FMU_FIXTURES := panic_fixture
# SSP 1.0 systems of those FMUs (fmu/ssp/<name>/SystemStructure.ssd), packed by
# `make fmu` after them into target/fmu/<name>.ssp.
SSPS := docking

.PHONY: all build demo test lint rust-test fmu fmu-valgrind report-test clean

# The MuJoCo plant's virtual environment and pytest suite (py-venv, py-test).
include plant_mujoco/plant.mk
# `make bench`: solve times against CasADi and acados (issue #6; not part of `make test`).
include bench/bench.mk

all: build

build:
	$(CARGO) build --release --workspace

RESULTS ?= results

# The main job: plan the docking, run the paper's two cases with every controller
# (tables beside the paper's), the trigger-level sweep and the design study.
demo: build fmu py-venv
	@echo "== [1/8] Case I docking reference"
	$(RELEASE_BIN) plan --case 1
	@echo "== [2/8] Case I: ETQMPC, MPC, BSC (quantized and exact feedback)"
	$(RELEASE_BIN) dock --case 1 --controller all --out $(RESULTS)/case1
	@echo "== [3/8] Case II: the same under a 100 N current"
	$(RELEASE_BIN) dock --case 2 --controller all --out $(RESULTS)/case2
	@echo "== [4/8] Trigger level sigma against solves and MSE (Figs. 11, 18)"
	$(RELEASE_BIN) sweep --case 1 --sigma 0.001,0.002,0.006,0.01,0.02 --out $(RESULTS)/sweep1
	$(RELEASE_BIN) sweep --case 2 --sigma 0.001,0.002,0.006,0.01,0.02 --out $(RESULTS)/sweep2
	@echo "== [5/8] Quantizer frame, input-rate weight and trigger weight"
	$(RELEASE_BIN) study --case 1 --out $(RESULTS)/study1
	$(RELEASE_BIN) study --case 2 --out $(RESULTS)/study2
	@echo "== [6/8] The controller and plant FMUs in closed loop in fmpy, libcosim and ecos (Case I), by hand and from the SSP package"
	$(VENV)/bin/python fmu/examples/crosstool.py --fmu-dir target/fmu --ssp target/fmu/docking.ssp \
		--rust-csv $(RESULTS)/case1/etqmpc.csv --out $(RESULTS)/fmu
	@echo "== [7/8] The controller FMU against the MuJoCo fluid plant (Case II, renders)"
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/plant_mujoco dock --fmu target/fmu/etqmpc.fmu --case 2 \
		--fidelity fluid --out $(RESULTS)/mujoco_case2
	@echo "== [8/8] The report: figures, tables beside the paper's, cross-tool, bench, reliability"
	$(VENV)/bin/python report/make_report.py --results $(RESULTS)
	@echo "== done: results in $(RESULTS)/; open $(abspath $(RESULTS))/report.html"

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

# Release cdylibs and the packer, then one archive per FMU and per SSP system.
fmu:
	$(CARGO) build --release $(addprefix -p ,$(FMUS) $(FMU_FIXTURES)) -p fmu-pack
	$(foreach id,$(FMUS),target/release/fmu-pack $(id) target &&) true
	$(foreach sys,$(SSPS),target/release/fmu-pack --ssp fmu/ssp/$(sys) target &&) true

# The importer tests in fmu/tests load the packed target/fmu/*.fmu.
rust-test: fmu
	$(CARGO) test --workspace --release

# A short FMI misuse fuzz of both FMUs (2,000 calls) and one closed loop of 300
# steps under valgrind memcheck: any invalid access, uninitialised read or leak
# fails (issue #7). The full fuzz (120,000 calls) runs in rust-test.
VALGRIND ?= valgrind
fmu-valgrind: fmu
	$(CARGO) build --release -p fmu-tests --bin fmi-fuzz
	$(VALGRIND) --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite,possible \
		-q target/release/fmi-fuzz 2000 7 300

# The FMU cross-tool tests (tests/python/test_fmu_*.py) need the packed FMUs and the CLI.
py-test: fmu build

# The demo's report in headless Chromium on a 2 s demo: every image loads; screenshot
# target/report.png (report/check_report.py).
report-test: build fmu py-venv
	$(VENV)/bin/python report/check_report.py --screenshot target/report.png

test: lint rust-test fmu-valgrind py-test report-test

clean:
	$(CARGO) clean
	rm -rf results $(VENV) bench/.venv-casadi bench/.venv-acados bench/.acados-root
