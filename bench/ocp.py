"""The benchmark's optimal control problem (SPEC §2, §3, §5) in CasADi symbols.

Every number comes from the problem file that `etqmpc-bench problem` writes (model
parameters, thruster matrix, weights, bounds, slack penalties), so the peers solve
the same problem as ours. Shared by the CasADi worker, the acados worker (whose
wheel ships its own CasADi) and the harness (cost evaluation).
"""

import casadi as ca
import numpy as np

NX, NU = 8, 6


def continuous_dynamics(ocp):
    """`xdot = f(x, U)` of SPEC §2 with `tau = Theta U` (SPEC §3), as SX."""
    m = ocp["model"]["inertia"]
    dl = ocp["model"]["linear_damping"]
    dq = ocp["model"]["quadratic_damping"]
    theta = ca.DM(np.array(ocp["model"]["theta"]))
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    psi, su, sv, sw, sr = x[3], x[4], x[5], x[6], x[7]
    tau = ca.mtimes(theta, u)

    def damp(i, s):
        return (dl[i] + dq[i] * ca.fabs(s)) * s

    cd = [
        -m[1] * sv * sr + damp(0, su),
        m[0] * su * sr + damp(1, sv),
        damp(2, sw),
        (m[1] - m[0]) * su * sv + damp(3, sr),
    ]
    c, s = ca.cos(psi), ca.sin(psi)
    xdot = ca.vertcat(
        su * c - sv * s,
        su * s + sv * c,
        sw,
        sr,
        (tau[0] - cd[0]) / m[0],
        (tau[1] - cd[1]) / m[1],
        (tau[2] - cd[2]) / m[2],
        (tau[3] - cd[3]) / m[3],
    )
    return x, u, xdot


def rk4_function(ocp):
    """One classical RK4 step of length dt, as a CasADi Function F(x, u)."""
    x, u, xdot = continuous_dynamics(ocp)
    f = ca.Function("f", [x, u], [xdot])
    h = ocp["dt"]
    k1 = f(x, u)
    k2 = f(x + 0.5 * h * k1, u)
    k3 = f(x + 0.5 * h * k2, u)
    k4 = f(x + h * k3, u)
    return ca.Function("F", [x, u], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


def stage_weights(ocp):
    return np.array(ocp["q"]), np.array(ocp["r"]), np.array(ocp["p"])


def softened_cost(ocp, n, xs, us, refs, s_term, s_box):
    """Our softened objective (`Nmpc::cost`, controller/src/nmpc/sqp.rs) for symbolic
    states/thrusts and explicit slacks: `sum_k dt (e'Qe + U'RU) + e_N'Pe_N`, the terminal
    slack priced `l1 s + l2 s^2`, and one slack per velocity row c and stage k = 1..N
    (`s_box`, 4 x N, column k-1), each priced `l1 s + l2 s^2` (our QP's softening)."""
    q, r, p = stage_weights(ocp)
    dt = ocp["dt"]
    j = 0
    for k in range(n):
        e = refs[:, k] - xs[:, k]
        j += dt * (ca.dot(q * e, e) + ca.dot(r * us[:, k], us[:, k]))
    e = refs[:, n] - xs[:, n]
    j += ca.dot(p * e, e)
    j += ocp["terminal_slack_linear"] * s_term + ocp["terminal_slack_quadratic"] * s_term**2
    j += ocp["box_slack_linear"] * ca.sum1(ca.sum2(s_box))
    j += ocp["box_slack_quadratic"] * ca.sumsqr(s_box)
    return j


def cost_function(ocp, n):
    """`J(x0, refs, U)`: roll U out from x0 on the nominal model and price it with
    the softened objective, the slacks at their smallest feasible values (exactly
    what our `Nmpc::cost` computes). Used to score every tool's plan alike."""
    F = rk4_function(ocp)
    x0 = ca.SX.sym("x0", NX)
    refs = ca.SX.sym("refs", NX, n + 1)
    us = ca.SX.sym("us", NU, n)
    xs = [x0]
    for k in range(n):
        xs.append(F(xs[-1], us[:, k]))
    xs = ca.horzcat(*xs)
    _, _, p = stage_weights(ocp)
    e = refs[:, n] - xs[:, n]
    v = ca.dot(p * e, e)
    s_term = ca.fmax(ca.sqrt(v) - np.sqrt(ocp["terminal_eps2"]), 0)
    # Each velocity row's slack at its smallest feasible value, per stage k = 1..N.
    vb = ca.DM(ocp["velocity_bounds"])
    s_box = ca.fmax(ca.fabs(xs[4:8, 1:]) - ca.repmat(vb, 1, n), 0)
    j = softened_cost(ocp, n, xs, us, refs, s_term, s_box)
    return ca.Function("J", [x0, refs, us], [j, v])


def refs_window(problem, i):
    """The reference X_d(t0 + (i + k) dt), k = 0..N, of replay solve i (8 x N+1)."""
    n = problem["n"]
    return np.array(problem["refs"][i : i + n + 1]).T


def plan_matrix(flat, n):
    """A flat plan [U_0, U_1, ...] as a 6 x N matrix."""
    return np.asarray(flat, dtype=float).reshape(n, NU).T
