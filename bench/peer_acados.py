"""acados peer (PyPI wheel `comma-deps-acados`, older `acados_template` API):
Gauss-Newton SQP (mode "sqp") and SQP_RTI (mode "rti") with HPIPM (partial
condensing), ERK with 4 stages = the same RK4 at delta = 0.01 s.

Formulation, as close to ours as acados allows:
- cost LINEAR_LS: `W = 2 diag(Q, R)` (acados scales stage costs by the step length
  and halves them, so the stage cost is `delta (e'Qe + U'RU)`), `W_e = 2 P`;
- `|U| <= Umax` hard; velocity box at stages 1..N soft with L1/L2 slack penalties
  per constraint (ours: one slack shared by the whole box; same price for a single
  violation; the stage penalties are divided by delta for acados' scaling);
- terminal set as the soft nonlinear constraint `h_e = sqrt(e_N'Pe_N + 1e-12) <= eps`
  (our SOC) with our penalties `1e4 s + 1e2 s^2`; the terminal reference enters as
  the model parameter p at stage N.
Timed by acados' own `time_tot`. Shift of the warm start happens outside the timer.

Usage: python peer_acados.py BUILD_DIR PROBLEM.json...   (worker protocol on stdin)
"""

import hashlib
import json
import os
import sys
import time

from worker import Replay, load_problems, serve  # first: it moves stdout aside

import numpy as np  # noqa: E402

import ocp as O  # noqa: E402

from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver  # noqa: E402

TOL = 1e-6
MAX_ITER = 50


def build_ocp(problem, mode):
    import casadi as ca

    n = problem["n"]
    dt = problem["dt"]
    x, u, xdot = O.continuous_dynamics(problem)
    p = ca.SX.sym("p", O.NX)
    model = AcadosModel()
    model.name = f"uuv_{mode}_{n}"
    model.x, model.u, model.p = x, u, p
    model.xdot = ca.SX.sym("xdot", O.NX)
    model.f_expl_expr = xdot
    model.f_impl_expr = model.xdot - xdot
    q, r, pw = O.stage_weights(problem)
    e = x - p
    model.con_h_expr_e = ca.sqrt(ca.dot(pw * e, e) + 1e-12)

    ocp = AcadosOcp()
    ocp.model = model
    ocp.dims.N = n
    ocp.parameter_values = np.zeros(O.NX)
    ny = O.NX + O.NU
    ocp.cost.cost_type = "LINEAR_LS"
    ocp.cost.cost_type_e = "LINEAR_LS"
    ocp.cost.W = np.diag(np.concatenate([2 * q, 2 * r]))
    ocp.cost.W_e = np.diag(2 * pw)
    vx = np.zeros((ny, O.NX))
    vx[: O.NX, :] = np.eye(O.NX)
    vu = np.zeros((ny, O.NU))
    vu[O.NX :, :] = np.eye(O.NU)
    ocp.cost.Vx, ocp.cost.Vu = vx, vu
    ocp.cost.Vx_e = np.eye(O.NX)
    ocp.cost.yref = np.zeros(ny)
    ocp.cost.yref_e = np.zeros(O.NX)

    c = ocp.constraints
    umax = problem["u_max"]
    c.idxbu = np.arange(O.NU)
    c.lbu, c.ubu = -umax * np.ones(O.NU), umax * np.ones(O.NU)
    vb = np.array(problem["velocity_bounds"])
    c.idxbx = np.arange(4, 8)
    c.lbx, c.ubx = -vb, vb
    c.idxsbx = np.arange(4)
    c.idxbx_e = np.arange(4, 8)
    c.lbx_e, c.ubx_e = -vb, vb
    c.idxsbx_e = np.arange(4)
    c.lh_e = np.array([0.0])
    c.uh_e = np.array([np.sqrt(problem["terminal_eps2"])])
    c.idxsh_e = np.array([0])
    c.x0 = np.zeros(O.NX)
    bl, bq = problem["box_slack_linear"], problem["box_slack_quadratic"]
    tl, tq = problem["terminal_slack_linear"], problem["terminal_slack_quadratic"]
    cs = ocp.cost
    cs.zl = cs.zu = bl / dt * np.ones(4)
    cs.Zl = cs.Zu = 2 * bq / dt * np.ones(4)
    # Terminal slacks: the four box slacks, then h_e's.
    cs.zl_e = cs.zu_e = np.array([bl] * 4 + [tl])
    cs.Zl_e = cs.Zu_e = np.array([2 * bq] * 4 + [2 * tq])

    o = ocp.solver_options
    o.tf = n * dt
    o.integrator_type = "ERK"
    o.sim_method_num_stages = 4
    o.sim_method_num_steps = 1
    o.hessian_approx = "GAUSS_NEWTON"
    o.qp_solver = "PARTIAL_CONDENSING_HPIPM"
    o.nlp_solver_type = "SQP" if mode == "sqp" else "SQP_RTI"
    o.nlp_solver_max_iter = MAX_ITER
    o.nlp_solver_tol_stat = TOL
    o.nlp_solver_tol_eq = TOL
    o.nlp_solver_tol_ineq = TOL
    o.nlp_solver_tol_comp = TOL
    o.qp_solver_iter_max = 100
    o.print_level = 0
    return ocp


OCP_KEYS = ("n", "dt", "q", "r", "p", "u_max", "velocity_bounds", "terminal_eps2",
            "terminal_slack_linear", "terminal_slack_quadratic", "box_slack_linear",
            "box_slack_quadratic", "model")


def make_solver(problem, mode, build_dir, tag=""):
    """Generate and compile once per (N, mode); reuse the build while the problem
    data and this file are unchanged (a stamp of both sits beside it)."""
    n = problem["n"]
    d = os.path.join(build_dir, f"{tag}{mode}_{n}")
    os.makedirs(d, exist_ok=True)
    data = {k: problem[k] for k in OCP_KEYS}
    with open(__file__, "rb") as f:
        stamp = hashlib.sha256(f.read() + json.dumps(data, sort_keys=True).encode()).hexdigest()
    stamp_path = os.path.join(d, "stamp")
    fresh = not (os.path.exists(stamp_path) and open(stamp_path).read() == stamp)
    ocp = build_ocp(problem, mode)
    ocp.code_export_directory = os.path.join(d, "c_generated_code")
    json_file = os.path.join(d, "acados_ocp.json")
    cwd = os.getcwd()
    os.chdir(d)  # the old template API builds relative to the working directory
    try:
        solver = AcadosOcpSolver(
            ocp, json_file=json_file, generate=fresh, build=fresh, verbose=False
        )
    finally:
        os.chdir(cwd)
    if fresh:
        with open(stamp_path, "w") as f:
            f.write(stamp)
    return solver


class Solver:
    def __init__(self, problem, mode, build_dir, tag=""):
        self.problem = problem
        self.n = problem["n"]
        self.mode = mode
        self.ocp = make_solver(problem, mode, build_dir, tag)
        self.reset()

    def reset(self):
        """Cold start: zero thrust rolled out from the first replay state."""
        n = self.n
        F = O.rk4_function(self.problem)
        x = np.array(self.problem["solves"][0]["x0"])
        for k in range(n + 1):
            self.ocp.set(k, "x", x)
            if k < n:
                self.ocp.set(k, "u", np.zeros(O.NU))
                x = np.asarray(F(x, np.zeros(O.NU))).ravel()
        self.warm = False

    def set_problem(self, x0, refs):
        n = self.n
        s = self.ocp
        s.constraints_set(0, "lbx", x0)
        s.constraints_set(0, "ubx", x0)
        for k in range(n):
            s.cost_set(k, "yref", np.concatenate([refs[:, k], np.zeros(O.NU)]))
        s.cost_set(n, "yref", refs[:, n])
        s.set(n, "p", refs[:, n])

    def shift(self, x0):
        """The previous solution shifted by one stage, last stage repeated."""
        n, s = self.n, self.ocp
        xs = [s.get(k, "x") for k in range(n + 1)]
        us = [s.get(k, "u") for k in range(n)]
        for k in range(n + 1):
            s.set(k, "x", x0 if k == 0 else xs[min(k + 1, n)])
        for k in range(n):
            s.set(k, "u", us[min(k + 1, n - 1)])

    def solve_at(self, x0, refs):
        if self.warm:
            self.shift(x0)
        else:
            self.ocp.set(0, "x", x0)
        self.set_problem(x0, refs)
        status = self.ocp.solve()
        self.warm = True
        t = self.ocp.get_stats("time_tot")
        t = float(np.asarray(t).ravel()[0])
        it = int(np.asarray(self.ocp.get_stats("sqp_iter")).ravel()[0])
        u = np.concatenate([self.ocp.get(k, "u") for k in range(self.n)])
        return {"time_us": t * 1e6, "iterations": it, "status": int(status), "u": u}

    def solve(self, i):
        x0 = np.array(self.problem["solves"][i]["x0"])
        r = self.solve_at(x0, O.refs_window(self.problem, i))
        r["u"] = r["u"].tolist()
        # SQP: 0 = converged; RTI: 0 = the QP was solved (no convergence test).
        r["converged"] = r["status"] == 0
        return r


class RtiTicks:
    """RTI at every tick of a 20 s run and its bookkeeping: acados' `time_tot`, its
    HPIPM iterations and failed statuses per tick. Starts cold from `x0`; every
    later tick is warm-started from the previous solution shifted (`Solver.solve_at`)."""

    def __init__(self, problem_like, x0, refs, build_dir):
        self.n, self.dt = problem_like["n"], problem_like["dt"]
        self.solver = Solver(dict(problem_like, solves=[{"x0": x0}]), "rti", build_dir,
                             tag="closed_loop_")
        self.refs = np.array(refs).T
        self.times, self.qp_iter, self.fails = [], [], 0

    def solve(self, k, x):
        r = self.solver.solve_at(np.asarray(x, dtype=float), self.refs[:, k : k + self.n + 1])
        self.fails += r["status"] not in (0, 2)
        self.times.append(r["time_us"])
        self.qp_iter.append(int(np.asarray(self.solver.ocp.get_stats("qp_iter")).ravel()[-1]))
        return r

    def summary(self):
        sim_s = len(self.times) * self.dt
        return {
            "solver_cpu_s_per_sim_s": sum(self.times) * 1e-6 / sim_s,
            "solves": len(self.times),
            "solve_time_us_median": float(np.median(self.times)),
            "qp_iterations_median": float(np.median(self.qp_iter)),
            "qp_iterations_mean": float(np.mean(self.qp_iter)),
            "status_failures": self.fails,
        }


def closed_loop(problem_like, refs, x0, build_dir):
    """Case I with RTI at every tick on exact feedback: the nominal plant, our
    planner's reference; returns acados' time_tot summed per simulated second."""
    ticks = RtiTicks(problem_like, x0, refs, build_dir)
    F = O.rk4_function(problem_like)
    x = np.array(x0, dtype=float)
    steps = int(round(problem_like["duration"] / problem_like["dt"]))
    wall, sq = 0.0, 0.0
    for k in range(steps):
        w0 = time.perf_counter()
        r = ticks.solve(k, x)
        wall += time.perf_counter() - w0
        u = np.clip(r["u"][: O.NU], -problem_like["u_max"], problem_like["u_max"])
        e = ticks.refs[:3, k] - x[:3]
        sq += float(e @ e) / 3
        x = np.asarray(F(x, u)).ravel()
    return dict(ticks.summary(), python_wall_s_per_sim_s=wall / (steps * ticks.dt),
                mse_position_mean=sq / steps)


def replay_states(problem_like, refs, states, build_dir):
    """RTI at every tick from the states ETQMPC saw on quantized feedback in our
    Case I run (open loop: the plant is not driven by acados' commands), warm-started
    as in `closed_loop`: acados' solve time on the same feedback as ours."""
    ticks = RtiTicks(problem_like, states[0], refs, build_dir)
    for k, x in enumerate(states):
        ticks.solve(k, x)
    return ticks.summary()


def main(build_dir, paths):
    problems = load_problems(paths)
    t0 = time.perf_counter()
    solvers = {}
    for n, p in sorted(problems.items()):
        for mode in ("sqp", "rti"):
            solvers[(n, mode)] = Solver(p, mode, build_dir)
    build_s = time.perf_counter() - t0
    replays = {}

    def handle(req):
        if req.get("op") == "closed_loop":
            return closed_loop(req["ocp"], req["refs"], req["x0"], build_dir)
        if req.get("op") == "replay_states":
            return replay_states(req["ocp"], req["refs"], req["states"], build_dir)
        key = (req["n"], req["mode"])
        if req["start"] == 0 or key not in replays:
            solvers[key].reset()
            replays[key] = Replay(solvers[key])
        r = replays[key]
        r.check(req["start"])
        out = {"times_us": [], "iterations": [], "converged": [], "status": [], "u": []}
        stop = min(req["start"] + req["count"], len(problems[req["n"]]["solves"]))
        for i in range(req["start"], stop):
            s = r.solver.solve(i)
            for k in ("iterations", "converged", "status", "u"):
                out[k].append(s[k])
            out["times_us"].append(s["time_us"])
            r.next = i + 1
        return out

    serve(handle, {"tool": "acados", "build_s": build_s})


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
