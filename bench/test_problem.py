"""Smoke test of the benchmark's problem definitions (not timing; not in `make test`):
CasADi's exact NLP (peer_casadi.py) and our SQP's tight reference solution
(etqmpc-bench problem) must give the same first thrust at N = 5, and the shared
cost evaluator (ocp.cost_function) and CasADi's NLP objective must reproduce our
cost (`etqmpc-bench cost`, our `Nmpc::cost`), also on plans that violate the velocity
box. Run: `make bench-test`."""

import json
import os
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import ocp as O  # noqa: E402
import peer_casadi  # noqa: E402

BIN = os.environ.get("ETQMPC_BENCH_BIN", os.path.join(HERE, "..", "target/release/etqmpc-bench"))
N = 5
# Relative tolerance of the evaluator against our cost. Both roll the plan out with the
# same RK4 in double precision and differ only in the order of operations: measured
# <= 3e-15 relative. Each check plan below is built so that every single term of the
# velocity-box penalty (one row at one stage, l1 s + l2 s^2 with l1 = 1e6) is more than
# 1e3 times this tolerance of the cost, so a formulation error (one slack for the whole
# box at its largest violation, as this evaluator had; slacks shared over stages or rows;
# stage 0 priced or stage N left out; a wrong weight) fails by orders of magnitude.
COST_RTOL = 1e-12


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "p5.json"
    subprocess.run([BIN, "problem", "--n", str(N), "--count", "5", "--out", str(path)], check=True)
    return json.loads(path.read_text())


def ours_cost(plans):
    """Our `Nmpc::cost` of each plan and our rollout, from `etqmpc-bench cost`."""
    out = subprocess.run([BIN, "cost", "--n", str(N)], input=json.dumps({"plans": plans}),
                         capture_output=True, text=True, check=True)
    d = json.loads(out.stdout)
    return d["costs"], [np.array(xs) for xs in d["xs"]]


def violating_plans(problem):
    """Plans whose rollouts leave the velocity box in several rows, at some stages and
    not at others (x0 itself outside it too, which must not be priced: stage 0 has no
    slack), and the terminal set: the replay's states with their velocities pushed
    beyond the bounds, flown with the reference plan or with random thrusts."""
    vb = np.array(problem["velocity_bounds"])
    rng = np.random.default_rng(7)
    plans = []
    for i in range(4):
        s = problem["solves"][i]
        x0 = np.array(s["x0"])
        x0[4:8] = vb * np.array([1.05, -1.03, 1.02, -1.04]) if i % 2 == 0 else \
            vb * np.array([1.08, 1.05, -1.03, 1.006])
        u = np.array(s["u"]) if i < 2 else rng.uniform(-1, 1, O.NU * N) * problem["u_max"]
        plans.append({"x0": x0.tolist(), "refs": O.refs_window(problem, i).T.tolist(), "u": u.tolist()})
    return plans


def box_slacks(problem, xs):
    """The smallest feasible velocity-box slacks of rollout `xs`: stages 1..N x rows."""
    return np.maximum(np.abs(xs[1:, 4:8]) - np.array(problem["velocity_bounds"]), 0)


def stale_box_cost(problem, j, xs):
    """`j` with the velocity penalty of the stale formulation (one slack for the whole box
    at its largest violation) in place of ours: how far a formulation error moves it."""
    s = box_slacks(problem, xs)
    l1, l2 = problem["box_slack_linear"], problem["box_slack_quadratic"]
    return j - (l1 * s.sum() + l2 * (s**2).sum()) + l1 * s.max() + l2 * s.max() ** 2


def test_casadi_and_ours_agree_at_n5(problem):
    cost = O.cost_function(problem, N)
    solver = peer_casadi.Solver(problem, "sqp")
    for i in range(5):
        ref = problem["solves"][i]
        r = solver.solve(i)
        assert r["converged"], r["status"]
        u = np.array(r["u"])
        assert np.max(np.abs(u[:6] - ref["u"][:6])) / problem["u_max"] < 1e-4
        j = float(cost(np.array(ref["x0"]), O.refs_window(problem, i), O.plan_matrix(ref["u"], N))[0])
        assert abs(j - ref["cost"]) <= 1e-9 * ref["cost"]


def test_evaluator_reproduces_our_cost_with_the_velocity_box_violated(problem):
    plans = violating_plans(problem)
    costs, rollouts = ours_cost(plans)
    cost = O.cost_function(problem, N)
    l1, l2 = problem["box_slack_linear"], problem["box_slack_quadratic"]
    rows_violated = np.zeros(4, dtype=bool)
    for p, j_ours, xs in zip(plans, costs, rollouts):
        s = box_slacks(problem, xs)
        hit = s > 0
        rows_violated |= hit.any(axis=0)
        # The plan tests the formulation: several slacks, each priced above the tolerance,
        # not every stage violated, and the stale formulation far off.
        assert hit.sum() >= 2 and not hit.all()
        assert (l1 * s[hit] + l2 * s[hit] ** 2).min() > 1e3 * COST_RTOL * j_ours
        assert abs(stale_box_cost(problem, j_ours, xs) - j_ours) > 1e3 * COST_RTOL * j_ours
        j = float(cost(np.array(p["x0"]), np.array(p["refs"]).T, O.plan_matrix(p["u"], N))[0])
        assert abs(j - j_ours) <= COST_RTOL * j_ours, (j, j_ours)
    assert rows_violated.sum() >= 3


def test_casadi_nlp_objective_is_ours_with_the_velocity_box_violated(problem):
    """CasADi's NLP (peer_casadi.build_nlp) at our rollout of each plan, with every slack
    at its smallest feasible value: feasible, those slacks' constraints active, and the
    objective our cost."""
    nlp, b = peer_casadi.build_nlp(problem)
    fg = ca.Function("fg", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    plans = violating_plans(problem)
    costs, rollouts = ours_cost(plans)
    _, _, pw = O.stage_weights(problem)
    n_eq = O.NX * (N + 1)
    for p, j_ours, xs in zip(plans, costs, rollouts):
        refs = np.array(p["refs"])
        e = refs[N] - xs[N]
        s_term = max(np.sqrt(pw @ (e * e)) - np.sqrt(problem["terminal_eps2"]), 0.0)
        s_box = box_slacks(problem, xs)  # N x 4: stage-major = vec(4 x N)
        w = np.concatenate([xs.ravel(), p["u"], [s_term], s_box.ravel()])
        assert np.all(w >= b["lbx"]) and np.all(w <= b["ubx"])
        f, g = fg(w, np.concatenate([p["x0"], refs.ravel()]))
        g = np.asarray(g).ravel()
        assert np.max(np.abs(g[:n_eq])) < 1e-12  # our rollout satisfies CasADi's dynamics
        box = g[n_eq:-1].reshape(N, 4, 2)  # stage, row, (upper, lower)
        assert np.max(box) < 1e-12
        active = np.abs(box).min(axis=2) < 1e-12
        assert np.array_equal(active, s_box > 0)
        assert g[-1] <= 1e-12 * (pw @ (e * e))  # the terminal set's row (active: s_term > 0)
        assert abs(float(f) - j_ours) <= COST_RTOL * j_ours, (float(f), j_ours)
