"""CasADi 3.8 peer: the exact same softened NLP as ours, multiple shooting over RK4,
solved with `sqpmethod` + `qrqp` (mode "sqp") or IPOPT (mode "ipopt").

Decision vector `[vec(X) (8 x N+1), vec(U) (6 x N), s_term, vec(S) (4 x N)]`, parameters
`[x0, vec(refs)]`. Constraints: `X_0 = x0`, `X_k+1 = F(X_k, U_k)`,
`|vel_k,c| <= bound_c + S_c,k` (k = 1..N, one slack per velocity row and stage, each
priced `l1 s + l2 s^2`: our QP's softening, controller/src/nmpc/qp/mod.rs),
`e_N'Pe_N <= (eps + s_term)^2` (the SOC
`||sqrt(P) e_N|| <= eps + s_term` squared, smooth; equivalent for s_term >= 0),
`|U| <= Umax`, slacks >= 0. Timed by CasADi's own `t_wall_total`.

Usage: python peer_casadi.py PROBLEM.json...   (then the worker protocol on stdin)
"""

import sys

import casadi as ca
import numpy as np

import ocp as O
from worker import Replay, load_problems, serve

TOL = 1e-6


def build_nlp(problem):
    n = problem["n"]
    F = O.rk4_function(problem)
    X = ca.SX.sym("X", O.NX, n + 1)
    U = ca.SX.sym("U", O.NU, n)
    s_t = ca.SX.sym("s_t")
    s_b = ca.SX.sym("s_b", 4, n)  # column k-1: the velocity rows' slacks of stage k
    x0 = ca.SX.sym("x0", O.NX)
    refs = ca.SX.sym("refs", O.NX, n + 1)
    w = ca.vertcat(ca.vec(X), ca.vec(U), s_t, ca.vec(s_b))
    par = ca.vertcat(x0, ca.vec(refs))
    g = [X[:, 0] - x0]
    for k in range(n):
        g.append(X[:, k + 1] - F(X[:, k], U[:, k]))
    vb = problem["velocity_bounds"]
    for k in range(1, n + 1):
        for c in range(4):
            g.append(X[4 + c, k] - s_b[c, k - 1] - vb[c])
            g.append(-X[4 + c, k] - s_b[c, k - 1] - vb[c])
    _, _, p = O.stage_weights(problem)
    e = refs[:, n] - X[:, n]
    g.append(ca.dot(p * e, e) - (np.sqrt(problem["terminal_eps2"]) + s_t) ** 2)
    g = ca.vertcat(*g)
    n_eq = O.NX * (n + 1)
    lbg = np.concatenate([np.zeros(n_eq), -np.inf * np.ones(g.shape[0] - n_eq)])
    ubg = np.zeros(g.shape[0])
    umax = problem["u_max"]
    nw = w.shape[0]
    lbw = -np.inf * np.ones(nw)
    ubw = np.inf * np.ones(nw)
    iu = O.NX * (n + 1)
    lbw[iu : iu + O.NU * n] = -umax
    ubw[iu : iu + O.NU * n] = umax
    lbw[iu + O.NU * n :] = 0.0  # the slacks
    f = O.softened_cost(problem, n, X, U, refs, s_t, s_b)
    nlp = {"x": w, "p": par, "f": f, "g": g}
    return nlp, dict(lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)


def solver_options(mode, tol):
    if mode == "sqp":
        return "sqpmethod", {
            "qpsol": "qrqp",
            "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False},
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "print_time": False,
            "record_time": True,
            "tol_pr": tol,
            "tol_du": tol,
            "max_iter": 50,
            "error_on_fail": False,
        }
    if mode == "ipopt":
        return "ipopt", {
            "print_time": False,
            "record_time": True,
            "error_on_fail": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": tol,
            "ipopt.max_iter": 200,
            "ipopt.warm_start_init_point": "yes",
            "ipopt.warm_start_bound_push": 1e-9,
            "ipopt.warm_start_mult_bound_push": 1e-9,
            "ipopt.mu_init": 1e-6,
        }
    raise ValueError(f"mode must be sqp or ipopt, got {mode!r}")


class Solver:
    def __init__(self, problem, mode, tol=TOL):
        self.problem = problem
        self.n = problem["n"]
        nlp, self.bounds = build_nlp(problem)
        plugin, opts = solver_options(mode, tol)
        self.solver = ca.nlpsol(f"{mode}_{self.n}", plugin, nlp, opts)
        self.guess = None

    def initial_guess(self, x0):
        """Cold: zero thrust rolled out from x0. Warm: the previous solution and
        multipliers shifted by one stage (last stage repeated)."""
        n, nx, nu = self.n, O.NX, O.NU
        iu, isb = nx * (n + 1), nx * (n + 1) + nu * n + 1  # where the thrusts and box slacks start
        if self.guess is None:
            F = O.rk4_function(self.problem)
            xs = [np.asarray(x0)]
            for _ in range(n):
                xs.append(np.asarray(F(xs[-1], np.zeros(nu))).ravel())
            w = np.concatenate([np.concatenate(xs), np.zeros(nu * n), np.zeros(1 + 4 * n)])
            # The slacks start on their lower bound 0 with that bound active (multiplier
            # -l1, the price of a first unit of violation): without it qrqp starts with no
            # active bound, its first step takes every slack to -l1 / (2 l2) = -0.5, and
            # from there it stops on an infeasible QP answer (measured at N = 10: every
            # solve ended "Search_Direction_Becomes_Too_Small").
            lx = np.zeros_like(w)
            lx[isb - 1] = -self.problem["terminal_slack_linear"]
            lx[isb:] = -self.problem["box_slack_linear"]
            return {"x0": w, "lam_x0": lx}
        w, lam_x, lam_g = self.guess

        def shifted(v, start, width):  # per-stage blocks moved one stage, last repeated
            b = v[start : start + width * n].reshape(n, width)
            return np.vstack([b[1:], b[-1:]]).ravel()

        X = w[:iu].reshape(n + 1, nx)
        X = np.vstack([X[1:], X[-1:]])
        X[0] = x0
        w = np.concatenate([X.ravel(), shifted(w, iu, nu), w[isb - 1 : isb], shifted(w, isb, 4)])
        lx = lam_x.copy()
        lx[iu : iu + nu * n] = shifted(lam_x, iu, nu)
        lx[isb:] = shifted(lam_x, isb, 4)
        lg = lam_g.copy()
        dyn = lg[nx : nx * (n + 1)].reshape(n, nx)
        lg[nx : nx * (n + 1)] = np.vstack([dyn[1:], dyn[-1:]]).ravel()
        box = lg[nx * (n + 1) : nx * (n + 1) + 8 * n].reshape(n, 8)
        lg[nx * (n + 1) : nx * (n + 1) + 8 * n] = np.vstack([box[1:], box[-1:]]).ravel()
        return {"x0": w, "lam_x0": lx, "lam_g0": lg}

    def solve(self, i):
        x0 = np.array(self.problem["solves"][i]["x0"])
        refs = O.refs_window(self.problem, i)
        par = np.concatenate([x0, refs.T.ravel()])
        sol = self.solver(p=par, **self.initial_guess(x0), **self.bounds)
        st = self.solver.stats()
        w = np.asarray(sol["x"]).ravel()
        self.guess = (w, np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        n = self.n
        u = w[O.NX * (n + 1) : O.NX * (n + 1) + O.NU * n]
        return {
            "time_us": st["t_wall_total"] * 1e6,
            "iterations": int(st.get("iter_count", -1)),
            "converged": bool(st["success"]),
            "status": st.get("return_status", ""),
            "u": u.tolist(),
        }


def main(paths):
    problems = load_problems(paths)
    replays = {}

    def handle(req):
        if req.get("op") == "crosscheck":
            return crosscheck(problems[req["n"]], req.get("every", 20))
        key = (req["n"], req["mode"])
        if req["start"] == 0 or key not in replays:
            replays[key] = Replay(Solver(problems[req["n"]], req["mode"]))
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

    serve(handle, {"tool": "casadi", "version": ca.__version__})


def crosscheck(problem, every):
    """IPOPT at tol 1e-10 from a cold start on every `every`-th replay solve: an
    independent check of the reference solution (ours at kkt 1e-10)."""
    out = {"index": [], "u": [], "converged": []}
    s = Solver(problem, "ipopt", tol=1e-10)
    for i in range(0, len(problem["solves"]), every):
        s.guess = None  # cold: zero thrust rolled out from x0
        r = s.solve(i)
        out["index"].append(i)
        out["u"].append(r["u"])
        out["converged"].append(r["converged"])
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
