"""Smoke test of the benchmark's problem definitions (not timing; not in `make test`):
CasADi's exact NLP (peer_casadi.py) and our SQP's tight reference solution
(etqmpc-bench problem) must give the same first thrust at N = 5, and the shared
cost evaluator must reproduce our cost. Run: `make bench-test`."""

import json
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import ocp as O  # noqa: E402
import peer_casadi  # noqa: E402

BIN = os.environ.get("ETQMPC_BENCH_BIN", os.path.join(HERE, "..", "target/release/etqmpc-bench"))


def test_casadi_and_ours_agree_at_n5(tmp_path):
    path = tmp_path / "p5.json"
    subprocess.run([BIN, "problem", "--n", "5", "--count", "5", "--out", str(path)], check=True)
    problem = json.loads(path.read_text())
    cost = O.cost_function(problem, 5)
    solver = peer_casadi.Solver(problem, "sqp")
    for i in range(5):
        ref = problem["solves"][i]
        r = solver.solve(i)
        assert r["converged"], r["status"]
        u = np.array(r["u"])
        assert np.max(np.abs(u[:6] - ref["u"][:6])) / problem["u_max"] < 1e-4
        j = float(cost(np.array(ref["x0"]), O.refs_window(problem, i), O.plan_matrix(ref["u"], 5))[0])
        assert abs(j - ref["cost"]) <= 1e-9 * ref["cost"]
