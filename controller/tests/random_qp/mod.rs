//! Random stage-structured QPs for the Riccati solver's tests (issue #6): QPs
//! linearised along random trajectories of the model, in the kinds the tests
//! draw, and the measures they are checked with (distance between two
//! solutions, constraint violation, the tolerances each status allows).

use controller::model::{State, Uuv};
use controller::nmpc::qp::{QpData, QpSolution, QpStatus, Velocity, VEL};
use controller::nmpc::NmpcSettings;
use controller::{Thrust, Wrench};

pub struct Rng(pub u64);

impl Rng {
    pub fn uniform(&mut self) -> f64 {
        let s = &mut self.0;
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [-a, a].
    pub fn sym(&mut self, a: f64) -> f64 {
        a * (2.0 * self.uniform() - 1.0)
    }
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }
}

/// What kind of QP to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// Errors of closed-loop size: bounds mostly inactive.
    Mild,
    /// Large errors: thrust saturates, the terminal slack is active.
    Saturated,
    /// Velocity guesses beyond the box: the box slacks are active.
    BoxViolated,
    /// Duplicated and zero rows in B.
    DegenerateB,
    /// Thrust bounds placed exactly at the optimum of the QP without them
    /// (weakly active: zero multipliers, no strict complementarity).
    BoundAtOptimum,
}

pub const KINDS: [Kind; 5] = [
    Kind::Mild,
    Kind::Saturated,
    Kind::BoxViolated,
    Kind::DegenerateB,
    Kind::BoundAtOptimum,
];

pub const U_MAX: f64 = 500.0;

pub fn settings(n: usize) -> NmpcSettings {
    NmpcSettings {
        horizon: n,
        qp_tol: 1e-10,
        qp_max_iter: 200,
        ..Default::default()
    }
}

/// A random QP of horizon `n`, linearised along a random trajectory of the model.
pub fn random_qp(rng: &mut Rng, st: &NmpcSettings, model: &Uuv, kind: Kind) -> QpData {
    let n = st.horizon;
    let mut d = QpData::new(st);
    d.u_scale = U_MAX;
    let e_scale = match kind {
        Kind::Saturated => 1.0,
        _ => 0.02,
    };
    let mut x = State::from_fn(|i, _| match i {
        0..=2 => rng.sym(10.0),
        3 => rng.sym(3.0),
        7 => rng.sym(0.5),
        _ => rng.sym(1.5),
    });
    d.dx0 = State::from_fn(|_, _| rng.sym(0.01));
    for k in 0..=n {
        d.q_lin[k] = -d.q_diag[k].component_mul(&State::from_fn(|_, _| rng.sym(e_scale)));
    }
    d.term_center = State::from_fn(|_, _| rng.sym(e_scale));
    for k in 0..n {
        let u = Thrust::from_fn(|_, _| rng.sym(U_MAX));
        let (next, a, b) = model.rk4_with_jacobians(&x, &u, &Wrench::zeros(), st.dt);
        d.a[k] = a.map(|v| v * (1.0 + rng.sym(1e-2)));
        d.b[k] = b.map(|v| v * (1.0 + rng.sym(1e-2)));
        if kind == Kind::DegenerateB {
            let (i, j) = (4 + rng.below(4), rng.below(8));
            let row = d.b[k].row(i).into_owned();
            d.b[k].set_row(j, &row);
            d.b[k].row_mut(rng.below(8)).fill(0.0);
        }
        d.c[k] = State::from_fn(|_, _| rng.sym(1e-3));
        d.r_lin[k] = d.r_diag[k].component_mul(&u);
        d.u_ub[k] = Thrust::from_element(U_MAX) - u;
        d.u_lb[k] = Thrust::from_element(-U_MAX) - u;
        x = next;
        let v = Velocity::from_fn(|c, _| {
            let b = st.velocity_bounds[c];
            if kind == Kind::BoxViolated {
                b * (0.9 + rng.sym(0.2))
            } else {
                rng.sym(0.8 * b)
            }
        });
        for c in 0..4 {
            d.v_ub[k][c] = st.velocity_bounds[c] - v[c];
            d.v_lb[k][c] = -st.velocity_bounds[c] - v[c];
        }
    }
    d
}

/// Differences between two solutions of `d`, each against max(1, size of `b`):
/// `[states and slacks, thrust through B (its effect on the next state),
/// thrust / u_max, objective (relative)]`.
pub fn differences(d: &QpData, a: &QpSolution, b: &QpSolution) -> [f64; 4] {
    let mut size = 1.0_f64;
    let mut ex = 0.0_f64;
    for (x, y) in a.dx.iter().zip(&b.dx) {
        ex = ex.max((x - y).amax());
        size = size.max(y.amax());
    }
    for (s, t) in a.sv.iter().zip(&b.sv) {
        ex = ex.max((s - t).amax());
    }
    ex = ex.max((a.st - b.st).abs() / b.st.abs().max(1.0));
    let (mut eb, mut eu) = (0.0_f64, 0.0_f64);
    for k in 0..d.n {
        let du = a.du[k] - b.du[k];
        eb = eb.max((d.b[k] * du).amax());
        eu = eu.max(du.amax() / U_MAX);
    }
    let (ja, jb) = (d.objective(a), d.objective(b));
    [
        ex / size,
        eb / size,
        eu,
        (ja - jb).abs() / jb.abs().max(1.0),
    ]
}

/// How much worse than Clarabel's a Riccati objective may be, relative to
/// max(1, |objective|), for its status: the relative gap tolerance (1e-9 solved,
/// 1e-7 almost solved).
pub fn gap_bound(status: QpStatus) -> f64 {
    if status == QpStatus::Solved {
        1e-9
    } else {
        1e-7
    }
}

/// What [`viol`] may be for a status: the primal tolerance (1e-10 relative,
/// 1e-7 almost solved) times the rows' scale 1 + |h| (up to ~40 in these units).
/// Measured over the 10,000 random QPs: at most 1.6e-8 solved; 3.8e-6 almost
/// solved (5 QPs above 1e-7, all with active box slacks or saturated thrust;
/// Clarabel at most 4.7e-11). A slack under-reported by more than the bound
/// fails here: each 1e-7 m/s of it lowers the objective by 0.1 (l1 = 1e6), which
/// the one-sided objective check cannot see.
pub fn viol_bound(status: QpStatus) -> f64 {
    if status == QpStatus::Solved {
        1e-7
    } else {
        1e-5
    }
}

/// Largest violation of every constraint: the dynamics, the thrust box (over
/// u_max), and the rows the slacks soften, in their own units: the velocity box
/// (m/s, rad/s), the terminal cone (over max(1, radius)) and the slacks' signs.
/// The soft rows matter because the objective check is one-sided: a point that
/// under-reports a slack has a lower objective and would pass it.
pub fn viol(d: &QpData, s: &QpSolution) -> f64 {
    let mut v = (s.dx[0] - d.dx0).amax();
    for k in 0..d.n {
        v = v.max((s.dx[k + 1] - d.a[k] * s.dx[k] - d.b[k] * s.du[k] - d.c[k]).amax());
        for i in 0..6 {
            v = v
                .max((s.du[k][i] - d.u_ub[k][i]) / U_MAX)
                .max((d.u_lb[k][i] - s.du[k][i]) / U_MAX);
        }
        for c in 0..4 {
            let (x, sv) = (s.dx[k + 1][VEL + c], s.sv[k][c]);
            v = v
                .max(-sv)
                .max(x - d.v_ub[k][c] - sv)
                .max(d.v_lb[k][c] - sv - x);
        }
    }
    let e = d.terminal_error(&s.dx[d.n]);
    v.max(-s.st)
        .max((e.norm() - d.term_radius - s.st) / d.term_radius.max(1.0))
}

pub fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p) as usize]
}

/// The random QP of `kind` with the velocity box and the terminal cone widened
/// until they cannot bind (their slacks stay zero), so that only the thrust box
/// constrains it.
pub fn box_only(mut d: QpData) -> QpData {
    d.term_radius = 1e4;
    d.v_ub.iter_mut().for_each(|v| v.fill(1e4));
    d.v_lb.iter_mut().for_each(|v| v.fill(-1e4));
    d
}
