# `make bench` (issue #6): ours against CasADi and acados, one run, one machine.
# Included from the root Makefile. BENCH_QUICK=1: N = 5, 20 and fewer solves (smoke).
# BENCH_QP_SOLVER=riccati|clarabel passes nmpc.qp_solver to ours (default: whatever
# NmpcSettings::default() says). Results: target/bench/summary.json.

BENCH_DIR := bench
BENCH_OUT ?= target/bench
BENCH_PY311 ?= python3
# A pyenv shim named python3.12 may exist without working: test that it runs.
BENCH_PY312 ?= $(shell python3.12 --version >/dev/null 2>&1 && command -v python3.12 || echo $(HOME)/.pyenv/versions/3.12.1/bin/python3.12)
# Ours is built for the instruction set of the peer it is compared with: the wheel's
# BLASFEO is built for HASWELL (AVX2, FMA), so ours gets x86-64-v3 where this CPU
# has it, in its own target folder (the default build, and the FMU, stay portable
# x86-64; the closed loop is also run on that build). Rust contracts no a*b+c into an
# FMA, so both builds give bit-identical results (checked: `etqmpc dock` CSVs).
BENCH_RUSTFLAGS ?= $(shell [ "$$(uname -m)" = x86_64 ] && grep -qw avx2 /proc/cpuinfo && \
	grep -qw fma /proc/cpuinfo && grep -qw bmi2 /proc/cpuinfo && echo "-C target-cpu=x86-64-v3")
BENCH_TARGET ?= target/bench-build
BENCH_CARGO = RUSTFLAGS="$(BENCH_RUSTFLAGS)" CARGO_TARGET_DIR=$(BENCH_TARGET) $(CARGO)
BENCH_ACADOS_PKG = $(BENCH_DIR)/.venv-acados/lib/python3.12/site-packages/acados

.PHONY: bench bench-venvs bench-inner bench-test bench-acados-sweep

$(BENCH_DIR)/.venv-casadi/.installed: $(BENCH_DIR)/requirements-casadi.txt
	$(BENCH_PY311) -m venv $(BENCH_DIR)/.venv-casadi
	$(BENCH_DIR)/.venv-casadi/bin/pip install -q -r $<
	touch $@

# acados_template wants ACADOS_SOURCE_DIR with lib/, include/, bin/t_renderer and
# interfaces/acados_template/acados_template: links into the wheel's files.
$(BENCH_DIR)/.venv-acados/.installed: $(BENCH_DIR)/requirements-acados.txt
	$(BENCH_PY312) -m venv $(BENCH_DIR)/.venv-acados
	$(BENCH_DIR)/.venv-acados/bin/pip install -q -r $<
	rm -rf $(BENCH_DIR)/.acados-root
	mkdir -p $(BENCH_DIR)/.acados-root/interfaces/acados_template
	for d in lib include bin; do ln -s $(abspath $(BENCH_ACADOS_PKG))/install/$$d $(BENCH_DIR)/.acados-root/$$d; done
	ln -s $(abspath $(BENCH_ACADOS_PKG))/acados_template $(BENCH_DIR)/.acados-root/interfaces/acados_template/acados_template
	touch $@

bench-venvs: $(BENCH_DIR)/.venv-casadi/.installed $(BENCH_DIR)/.venv-acados/.installed

bench-inner:
	mkdir -p $(BENCH_OUT)
	$(BENCH_CARGO) bench -q -p controller --bench inner > $(BENCH_OUT)/inner.json

bench: bench-venvs
	@start=$$(date +%s); \
	$(BENCH_CARGO) build --release -p controller -p etqmpc-bench && \
	$(CARGO) build --release -p etqmpc-bench && \
	$(MAKE) --no-print-directory bench-inner && \
	$(BENCH_DIR)/.venv-casadi/bin/python $(BENCH_DIR)/harness.py \
	  --bin $(BENCH_TARGET)/release/etqmpc-bench --bin-portable target/release/etqmpc-bench \
	  --rustflags "$(BENCH_RUSTFLAGS)" --out $(BENCH_OUT) --inner $(BENCH_OUT)/inner.json \
	  $(if $(BENCH_QUICK),--quick) $(if $(BENCH_QP_SOLVER),--qp-solver $(BENCH_QP_SOLVER)) && \
	echo "make bench: $$(( $$(date +%s) - start )) s"

# Correctness smoke test of the problem definitions (CasADi vs ours at N = 5).
bench-test: $(BENCH_DIR)/.venv-casadi/.installed
	$(CARGO) build --release -p etqmpc-bench
	$(BENCH_DIR)/.venv-casadi/bin/python -m pytest -q $(BENCH_DIR)/test_problem.py

# The sweep of acados' speed settings (HPIPM mode, QP warm starts, partial condensing,
# qpOASES) on the bench's replay at N = 5 and 100 that chose peer_acados.TUNED
# (15-45 min here). Results: $(BENCH_OUT)/acados_sweep/sweep.json.
bench-acados-sweep: $(BENCH_DIR)/.venv-acados/.installed
	$(CARGO) build --release -p etqmpc-bench
	ACADOS_SOURCE_DIR=$(abspath $(BENCH_DIR)/.acados-root) LD_LIBRARY_PATH=$(abspath $(BENCH_DIR)/.acados-root/lib) \
	  $(BENCH_DIR)/.venv-acados/bin/python $(BENCH_DIR)/acados_settings_sweep.py \
	  --bin target/release/etqmpc-bench --out $(BENCH_OUT)/acados_sweep
