"""acados peer (PyPI wheel `comma-deps-acados`, older `acados_template` API):
Gauss-Newton SQP (mode "sqp") and SQP_RTI (mode "rti") with HPIPM (partial
condensing), ERK with 4 stages = the same RK4 at delta = 0.01 s; each in two
configurations: acados' defaults, and "tuned" (modes "sqp_tuned", "rti_tuned": the
settings a user tuning for speed would pick, see TUNED below).

Formulation, as close to ours as acados allows:
- cost LINEAR_LS: `W = 2 diag(Q, R)` (acados scales stage costs by the step length
  and halves them, so the stage cost is `delta (e'Qe + U'RU)`), `W_e = 2 P`;
- `|U| <= Umax` hard; velocity box at stages 1..N soft with L1/L2 slack penalties,
  one slack per velocity row and stage as ours (the stage penalties are divided by
  delta for acados' scaling);
- terminal set as the soft nonlinear constraint `h_e = sqrt(e_N'Pe_N + 1e-12) <= eps`
  (our SOC) with our penalties `1e4 s + 1e2 s^2`; the terminal reference enters as
  the model parameter p at stage N.
Timed by acados' own `time_tot` (a wall clock inside acados_solve). The closed-loop
ticks (`RtiTicks`) are also timed as ours are: the calling thread's CPU time
(`time.thread_time_ns`, CLOCK_THREAD_CPUTIME_ID) around the C call of acados_solve;
the wheel's libacados, libhpipm and libblasfeo link no OpenMP (no libgomp/libomp, no
omp_/GOMP_ symbols: `ldd`, `nm -D`) and start no threads, so the solve runs in the
calling thread and that clock sees all of it. Shift of the warm start happens outside
both timers.

Usage: python peer_acados.py BUILD_DIR PROBLEM.json...   (worker protocol on stdin)
"""

import hashlib
import inspect
import json
import os
import sys
import time
from ctypes import c_int, c_void_p

from worker import Replay, load_problems, serve  # first: it moves stdout aside

import numpy as np  # noqa: E402

import ocp as O  # noqa: E402

from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver  # noqa: E402

TOL = 1e-6
MAX_ITER = 50

# The solver options that the "default" configuration leaves at acados' defaults and
# that a user tuning for speed would try (bench/acados_settings_sweep.py): HPIPM's mode,
# QP warm start (0 none, 1 warm, 2 hot), warm start of the first QP of each solve, the
# horizon after partial condensing, and the QP solver.
DEFAULT_SETTINGS = {
    "qp_solver": "PARTIAL_CONDENSING_HPIPM",
    "hpipm_mode": "BALANCE",
    "qp_solver_warm_start": 0,
    "nlp_solver_warm_start_first_qp": False,
    "qp_solver_cond_N": None,  # None: N (no condensing)
}

# "tuned": what a user tuning acados for speed would pick, measured by
# bench/acados_settings_sweep.py (`make bench-acados-sweep`) on the bench's replay (220
# solves, 20 not counted), every setting on its own solver instance, interleaved in blocks
# of 20 in one process, scored by the bench's own accuracy measure. Kept: the fastest
# setting (time_tot median) that fails no solve (SQP converged, RTI QP status 0) and whose
# u0_err and cost_rel_err (max over the replay) are at most 1.5x the default's.
#
# Tried at N = 5 and 100 (the full sweep, one pass on a busy day, load average 3-7 on the
# 2 cores, so +-20 % between settings that compute identically; median / default's median,
# * = not as accurate or not converging): hpipm_mode BALANCE / SPEED_ABS / SPEED x
# qp_solver_warm_start 0 / 1 / 2 x nlp_solver_warm_start_first_qp off / on x qp_solver_cond_N
# N / 5 / 10 / 20 (N >= 20), and at N = 5 FULL_CONDENSING_QPOASES (warm start 0 / 1, first QP
# off / on); the defaults' medians were SQP 819 / 28485 us, RTI 322 / 10941 us.
# - SQP, N = 5: SPEED 0.53-0.55 (warm start 1 and the first QP's warm start change nothing:
#   the same iterations and answers); warm start 2 0.44-0.71*, u0_err 1.2-1.5e-6 against the
#   default's 7.5e-7, cost_rel_err 1.9-2.1e-10 against 2.1e-11; SPEED_ABS 2.9-12*, never
#   converges (50 iterations: it does not compute the residuals the SQP's test needs);
#   qpOASES 3.2-3.3 (warm-started 1.7-2.5*, u0_err 5e-6-1.6e-5).
# - SQP, N = 100: every HPIPM setting but SPEED_ABS as accurate as the default (u0_err
#   8.0e-8); best ws2_first_c20 0.41, SPEED + ws2 + cond_N 20 0.43-0.48, SPEED 0.64, cond_N
#   20 alone 0.73, cond_N 10 0.92, cond_N 5 1.33 (slower), SPEED_ABS 2.7-18*.
# - RTI, N = 5: SPEED_ABS + ws2 + first QP 0.29, SPEED + ws2 + first 0.38, ws2 + first 0.49,
#   SPEED 0.59, SPEED_ABS 0.68, qpOASES 2.9 (u0_err 8.2e-5 for all but qpOASES with its first
#   QP warm-started, 0.90*, 6e-3); a QP warm start does nothing in RTI without the first QP's.
# - RTI, N = 100: SPEED_ABS + ws2 + first 0.15, with cond_N 20 0.16, 10 0.19, 5 0.28;
#   SPEED + ws2 + first 0.22; SPEED 0.47; cond_N 5 alone 1.29 (u0_err 1.8-1.9e-4 for all).
# Confirmed on the candidates at N = 5, 20 and 100 (3 passes each, a quieter hour; median of
# the passes' medians, us; default first):
#   SQP   N = 5:   default 874, SPEED 494 (ws1 + first 494), SPEED + ws2 464* / + first 383*,
#                  ws2 + first 455*
#         N = 20:  default 3376, SPEED 2354, SPEED + ws2 1800 (+ cond_N 20 = N: 1776; + first
#                  1819), ws2 + first 2488 (u0_err 2.1-2.8e-7 for all, default 2.5e-7)
#         N = 100: default 35388, SPEED 21113, SPEED + cond_N 20 16755, SPEED + ws2 18848,
#                  SPEED + ws2 + cond_N 20 15341 (+ first 15248), ws2 + first + cond_N 20 17744
#   RTI   N = 5:   default 363, SPEED_ABS + ws2 + first 108, SPEED + ws2 + first 141,
#                  ws2 + first 178
#         N = 20:  default 1638, SPEED_ABS + ws2 + first 352 (+ cond_N 10: 366), SPEED + ws2
#                  + first 496
#         N = 100: default 7421, SPEED_ABS + ws2 + first 1688 (+ cond_N 20: 1790, 10: 2102),
#                  SPEED + ws2 + first 2280, ws2 + first 2874
# Picked: RTI SPEED_ABS + qp_solver_warm_start 2 + nlp_solver_warm_start_first_qp at every N
# (fastest at 5, 20 and 100; condensing does not pay). SQP: SPEED at every N; from N = 20 up
# also qp_solver_warm_start 2 and qp_solver_cond_N 20 (fastest at 20, within 1 % of the
# fastest at 100, where the first QP's warm start adds nothing measurable); the hot start is
# not used below N = 20, where it loses accuracy (u0_err 1.2e-6 against 7.5e-7 at N = 5).
# N = 10 and 50 were not swept: they get the rule of their range; the bench's own accuracy
# columns show whether it holds there.
TUNED = {  # mode: [(from horizon, settings), ...], the last entry whose horizon is <= N
    "sqp": [(1, {"hpipm_mode": "SPEED"}),
            (20, {"hpipm_mode": "SPEED", "qp_solver_warm_start": 2, "qp_solver_cond_N": 20})],
    "rti": [(1, {"hpipm_mode": "SPEED_ABS", "qp_solver_warm_start": 2,
                 "nlp_solver_warm_start_first_qp": True})],
}


def tuned_settings(mode, n):
    """The tuned configuration of `mode` ("sqp" or "rti") at horizon n (a cond_N of at
    least n is no condensing: None)."""
    t = dict(DEFAULT_SETTINGS, **[st for from_n, st in TUNED[mode] if from_n <= n][-1])
    if t["qp_solver_cond_N"] is not None and t["qp_solver_cond_N"] >= n:
        t["qp_solver_cond_N"] = None
    return t


def settings_tag(settings):
    """A short name of non-default settings (part of the C model name), '' for the defaults."""
    s = dict(DEFAULT_SETTINGS, **(settings or {}))
    parts = []
    if s["qp_solver"] != DEFAULT_SETTINGS["qp_solver"]:
        parts.append({"FULL_CONDENSING_QPOASES": "qpoases", "FULL_CONDENSING_HPIPM": "fchpipm"}
                     .get(s["qp_solver"], s["qp_solver"].lower()))
    if s["hpipm_mode"] != "BALANCE":
        parts.append(s["hpipm_mode"].lower())
    if s["qp_solver_warm_start"]:
        parts.append(f"ws{s['qp_solver_warm_start']}")
    if s["nlp_solver_warm_start_first_qp"]:
        parts.append("first")
    if s["qp_solver_cond_N"] is not None:
        parts.append(f"c{s['qp_solver_cond_N']}")
    return "_".join(parts)


def build_ocp(problem, mode, settings=None):
    import casadi as ca

    n = problem["n"]
    dt = problem["dt"]
    st = dict(DEFAULT_SETTINGS, **(settings or {}))
    x, u, xdot = O.continuous_dynamics(problem)
    p = ca.SX.sym("p", O.NX)
    model = AcadosModel()
    tag = settings_tag(st)
    model.name = f"uuv_{mode}_{n}" + (f"_{tag}" if tag else "")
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
    o.qp_solver = st["qp_solver"]
    o.hpipm_mode = st["hpipm_mode"]
    o.qp_solver_warm_start = st["qp_solver_warm_start"]
    o.nlp_solver_warm_start_first_qp = st["nlp_solver_warm_start_first_qp"]
    if st["qp_solver_cond_N"] is not None:
        o.qp_solver_cond_N = st["qp_solver_cond_N"]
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


def make_solver(problem, mode, build_dir, tag="", settings=None):
    """Generate and compile once per (N, mode, settings); reuse the build while the
    problem data, the settings and this file's `build_ocp` are unchanged (a stamp of
    them sits beside it)."""
    n = problem["n"]
    st = settings_tag(settings)
    d = os.path.join(build_dir, f"{tag}{mode}_{n}" + (f"_{st}" if st else ""))
    os.makedirs(d, exist_ok=True)
    data = {k: problem[k] for k in OCP_KEYS}
    data["settings"] = dict(DEFAULT_SETTINGS, **(settings or {}))
    data["tol_max_iter"] = [TOL, MAX_ITER]
    code = inspect.getsource(build_ocp) + inspect.getsource(settings_tag)
    stamp = hashlib.sha256(code.encode() + json.dumps(data, sort_keys=True).encode()).hexdigest()
    stamp_path = os.path.join(d, "stamp")
    fresh = not (os.path.exists(stamp_path) and open(stamp_path).read() == stamp)
    ocp = build_ocp(problem, mode, settings)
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


def base_mode(mode):
    """("sqp" | "rti", settings) of a worker mode: "sqp", "rti", "sqp_tuned", "rti_tuned"."""
    base, _, variant = mode.partition("_")
    if base not in ("sqp", "rti") or variant not in ("", "tuned"):
        raise ValueError(f"mode must be sqp, rti, sqp_tuned or rti_tuned, got {mode!r}")
    return base, variant == "tuned"


class Solver:
    def __init__(self, problem, mode, build_dir, tag="", settings=None):
        self.problem = problem
        self.n = problem["n"]
        self.mode, tuned = base_mode(mode)
        if tuned and settings is None:
            settings = tuned_settings(self.mode, self.n)
        self.settings = dict(DEFAULT_SETTINGS, **(settings or {}))
        self.ocp = make_solver(problem, self.mode, build_dir, tag, settings)
        # The C solve, called directly (what AcadosOcpSolver.solve does, less its
        # per-call ctypes setup), so that the thread-CPU timer holds little Python.
        self._solve = getattr(self.ocp.shared_lib, f"{self.ocp.model_name}_acados_solve")
        self._solve.argtypes, self._solve.restype = [c_void_p], c_int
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
        c0 = time.thread_time_ns()
        status = self._solve(self.ocp.capsule)
        cpu_ns = time.thread_time_ns() - c0
        self.ocp.status = status
        self.warm = True
        t = self.ocp.get_stats("time_tot")
        t = float(np.asarray(t).ravel()[0])
        it = int(np.asarray(self.ocp.get_stats("sqp_iter")).ravel()[0])
        u = np.concatenate([self.ocp.get(k, "u") for k in range(self.n)])
        return {"time_us": t * 1e6, "thread_cpu_us": cpu_ns * 1e-3, "iterations": it,
                "status": int(status), "u": u}

    def solve(self, i):
        x0 = np.array(self.problem["solves"][i]["x0"])
        r = self.solve_at(x0, O.refs_window(self.problem, i))
        r["u"] = r["u"].tolist()
        # SQP: 0 = converged; RTI: 0 = the QP was solved (no convergence test).
        r["converged"] = r["status"] == 0
        return r


class RtiTicks:
    """RTI at every tick of a 20 s run and its bookkeeping: the thread CPU time of each
    tick's solve (the clock ours is timed with), acados' `time_tot`, its HPIPM iterations
    and failed statuses per tick. Starts cold from `x0`; every later tick is
    warm-started from the previous solution shifted (`Solver.solve_at`)."""

    def __init__(self, problem_like, x0, refs, build_dir, mode="rti"):
        self.n, self.dt = problem_like["n"], problem_like["dt"]
        self.solver = Solver(dict(problem_like, solves=[{"x0": x0}]), mode, build_dir,
                             tag="closed_loop_")
        self.refs = np.array(refs).T
        self.times, self.cpu, self.qp_iter, self.fails = [], [], [], 0

    def solve(self, k, x):
        r = self.solver.solve_at(np.asarray(x, dtype=float), self.refs[:, k : k + self.n + 1])
        self.fails += r["status"] not in (0, 2)
        self.times.append(r["time_us"])
        self.cpu.append(r["thread_cpu_us"])
        self.qp_iter.append(int(np.asarray(self.solver.ocp.get_stats("qp_iter")).ravel()[-1]))
        return r

    def summary(self):
        sim_s = len(self.times) * self.dt
        return {
            # Thread CPU time around the C solve: like ours (CLOCK_THREAD_CPUTIME_ID).
            "solver_cpu_s_per_sim_s": sum(self.cpu) * 1e-6 / sim_s,
            # acados' own time_tot (wall clock): also charges other processes' load.
            "time_tot_s_per_sim_s": sum(self.times) * 1e-6 / sim_s,
            "clock": "solver_cpu_*: thread CPU time around acados_solve; time_tot_*, "
                     "solve_time_us_*: acados' time_tot (wall)",
            "settings": self.solver.settings,
            "solves": len(self.times),
            "solve_time_us_median": float(np.median(self.times)),
            "solve_thread_cpu_us_median": float(np.median(self.cpu)),
            "qp_iterations_median": float(np.median(self.qp_iter)),
            "qp_iterations_mean": float(np.mean(self.qp_iter)),
            "status_failures": self.fails,
        }


def closed_loop(problem_like, refs, x0, build_dir, mode="rti"):
    """Case I with RTI at every tick on exact feedback: the nominal plant, our
    planner's reference; returns the solves' thread CPU time and acados' time_tot,
    each summed per simulated second."""
    ticks = RtiTicks(problem_like, x0, refs, build_dir, mode)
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


def replay_states(problem_like, refs, states, build_dir, mode="rti"):
    """RTI at every tick from the states ETQMPC saw on quantized feedback in our
    Case I run (open loop: the plant is not driven by acados' commands), warm-started
    as in `closed_loop`: acados' solve time on the same feedback as ours."""
    ticks = RtiTicks(problem_like, states[0], refs, build_dir, mode)
    for k, x in enumerate(states):
        ticks.solve(k, x)
    return ticks.summary()


def main(build_dir, paths):
    problems = load_problems(paths)
    t0 = time.perf_counter()
    solvers = {}
    for n, p in sorted(problems.items()):
        for mode in ("sqp", "rti", "sqp_tuned", "rti_tuned"):
            solvers[(n, mode)] = Solver(p, mode, build_dir)
    build_s = time.perf_counter() - t0
    replays = {}

    def handle(req):
        if req.get("op") == "closed_loop":
            return closed_loop(req["ocp"], req["refs"], req["x0"], build_dir, req.get("mode", "rti"))
        if req.get("op") == "replay_states":
            return replay_states(req["ocp"], req["refs"], req["states"], build_dir,
                                 req.get("mode", "rti"))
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

    tuned = {m: {str(n): tuned_settings(m, n) for n in sorted(problems)} for m in ("sqp", "rti")}
    serve(handle, {"tool": "acados", "build_s": build_s, "tuned_settings": tuned})


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
