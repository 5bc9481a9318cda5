//! The structured (Riccati) interior-point QP solver against Clarabel on 10,000
//! random stage-structured QPs (issue #6): N = 1..50, Jacobians near the model's,
//! random active bounds, degenerate cases and active slacks, plus the error path.

use controller::model::{State, Uuv};
use controller::nmpc::qp::{ClarabelQp, QpData, QpSolution, QpStatus, Velocity, VEL};
use controller::nmpc::riccati::RiccatiQp;
use controller::nmpc::NmpcSettings;
use controller::{Thrust, Wrench};
use std::collections::BTreeMap;

struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        let s = &mut self.0;
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [-a, a].
    fn sym(&mut self, a: f64) -> f64 {
        a * (2.0 * self.uniform() - 1.0)
    }
    fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }
}

/// What kind of QP to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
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

const KINDS: [Kind; 5] = [
    Kind::Mild,
    Kind::Saturated,
    Kind::BoxViolated,
    Kind::DegenerateB,
    Kind::BoundAtOptimum,
];

const U_MAX: f64 = 500.0;

fn settings(n: usize) -> NmpcSettings {
    NmpcSettings {
        horizon: n,
        qp_tol: 1e-10,
        qp_max_iter: 200,
        ..Default::default()
    }
}

/// A random QP of horizon `n`, linearised along a random trajectory of the model.
fn random_qp(rng: &mut Rng, st: &NmpcSettings, model: &Uuv, kind: Kind) -> QpData {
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
fn differences(d: &QpData, a: &QpSolution, b: &QpSolution) -> [f64; 4] {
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
fn gap_bound(status: QpStatus) -> f64 {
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
fn viol_bound(status: QpStatus) -> f64 {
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
fn viol(d: &QpData, s: &QpSolution) -> f64 {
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
    let e = d.term_scale.component_mul(&(d.term_center - s.dx[d.n]));
    v.max(-s.st)
        .max((e.norm() - d.term_radius - s.st) / d.term_radius.max(1.0))
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p) as usize]
}

#[test]
fn riccati_agrees_with_clarabel_on_random_qps() {
    let model = Uuv::default();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut clarabel: BTreeMap<usize, ClarabelQp> = BTreeMap::new();
    let mut riccati: BTreeMap<usize, RiccatiQp> = BTreeMap::new();
    let count = 10_000;
    let (mut trouble_r, mut trouble_c) = (0, 0);
    let mut diffs: Vec<[f64; 4]> = Vec::with_capacity(count);
    for case in 0..count {
        let n = 1 + rng.below(50);
        let kind = KINDS[case % KINDS.len()];
        let st = settings(n);
        let cl = clarabel.entry(n).or_insert_with(|| {
            let mut c = ClarabelQp::new(&st);
            c.setup(&random_qp(&mut Rng(7 + n as u64), &st, &model, Kind::Mild))
                .unwrap();
            c
        });
        let rc = riccati.entry(n).or_insert_with(|| RiccatiQp::new(&st));
        let mut d = random_qp(&mut rng, &st, &model, kind);
        let (mut sc, mut sr) = (QpSolution::new(n), QpSolution::new(n));
        if kind == Kind::BoundAtOptimum {
            let mut wide = d.clone();
            wide.u_ub.iter_mut().for_each(|v| v.fill(1e5));
            wide.u_lb.iter_mut().for_each(|v| v.fill(-1e5));
            if !cl.solve(&wide, &mut sc).solved() {
                trouble_c += 1;
                continue;
            }
            for k in 0..n {
                let i = rng.below(6);
                let v = sc.du[k][i];
                // Only where the unconstrained optimum is feasible for the box.
                if v > d.u_lb[k][i] && v < d.u_ub[k][i] {
                    if rng.uniform() < 0.5 {
                        d.u_ub[k][i] = v;
                    } else {
                        d.u_lb[k][i] = v;
                    }
                }
            }
        }
        let oc = cl.solve(&d, &mut sc);
        let or = rc.solve(&d, &mut sr);
        // With the slacks every QP is feasible: neither may report infeasibility.
        assert_ne!(or.status, QpStatus::Infeasible, "case {case}");
        assert_ne!(oc.status, QpStatus::Infeasible, "case {case}");
        trouble_r += usize::from(!or.solved());
        trouble_c += usize::from(!oc.solved());
        if !(or.solved() && oc.solved()) {
            continue;
        }
        // Riccati's point is feasible to its primal tolerance ...
        assert!(
            viol(&d, &sr) < viol_bound(or.status),
            "case {case}: violation {:.1e}",
            viol(&d, &sr)
        );
        // ... and optimal: its objective is no worse than Clarabel's beyond its
        // relative gap tolerance (1e-9 solved, 1e-7 almost solved; measured: at
        // most 2e-8, and Riccati is the lower one in about a fifth of the cases
        // that differ). A wrong gradient, a dropped constraint or a wrong cone
        // block costs 1e-4 and more.
        let (jr, jc) = (d.objective(&sr), d.objective(&sc));
        assert!(
            jr - jc <= gap_bound(or.status) * jc.abs().max(1.0),
            "case {case} N = {n} {kind:?}: objective {jr} vs Clarabel {jc}"
        );
        diffs.push(differences(&d, &sr, &sc));
    }
    let col = |i: usize| diffs.iter().map(|e| e[i]).collect::<Vec<_>>();
    let (mut ex, mut eb, mut eu) = (col(0), col(1), col(2));
    eprintln!(
        "{} compared; trouble: Riccati {trouble_r}, Clarabel {trouble_c}",
        diffs.len()
    );
    for (name, v) in [
        ("states", &mut ex),
        ("B du", &mut eb),
        ("du / u_max", &mut eu),
    ] {
        eprintln!(
            "{name}: median {:.1e} p90 {:.1e} p99 {:.1e} max {:.1e}",
            percentile(v, 0.5),
            percentile(v, 0.9),
            percentile(v, 0.99),
            percentile(v, 1.0)
        );
    }
    // Trouble (a status other than solved; the SQP then falls back) is rare for both.
    assert!(
        trouble_r <= count / 200,
        "Riccati trouble in {trouble_r} QPs"
    );
    assert!(diffs.len() >= count * 9 / 10);
    // The solutions: states (m, rad, m/s) and slacks relative to max(1, size),
    // thrust through B (its effect on the next state) likewise, thrust over its
    // bound. Most QPs agree to 1e-6; the tail is the QPs' own conditioning:
    // R = 1e-4 against P up to 1e7 leaves directions (the allocation's null
    // space, stages between saturated thrusters) along which the objective
    // changes by 1e-10 relative over newtons, and there both interior points,
    // Clarabel included, stop within their tolerance of different points.
    assert!(percentile(&mut ex, 0.5) < 1e-6 && percentile(&mut eb, 0.5) < 1e-6);
    assert!(percentile(&mut ex, 0.99) < 1e-4 && percentile(&mut eb, 0.99) < 1e-4);
    assert!(percentile(&mut eu, 0.5) < 1e-5);
}

/// The QP of the next SQP iteration after taking the full step `sol` of `d`
/// (same Jacobians, defects shrunk a hundredfold, bounds and gradients moved to
/// the new linearisation point): what `solve_warm` is called on.
fn next_sqp_qp(d: &QpData, sol: &QpSolution) -> QpData {
    let mut e = d.clone();
    e.dx0 = State::zeros();
    for k in 0..=d.n {
        e.q_lin[k] += d.q_diag[k].component_mul(&sol.dx[k]);
    }
    for k in 0..d.n {
        e.r_lin[k] += d.r_diag[k].component_mul(&sol.du[k]);
        e.u_ub[k] -= sol.du[k];
        e.u_lb[k] -= sol.du[k];
        e.c[k] *= 0.01;
        let v = sol.dx[k + 1].fixed_rows::<4>(4).into_owned();
        e.v_ub[k] -= v;
        e.v_lb[k] -= v;
    }
    e.term_center -= sol.dx[d.n];
    e
}

/// The warm start (the next SQP iteration's QP from the last one's multipliers)
/// reaches the same optimum as a cold start and Clarabel, in fewer iterations.
#[test]
fn warm_start_solves_the_next_sqp_qp() {
    let model = Uuv::default();
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let (mut warm_its, mut cold_its, mut compared) = (0u64, 0u64, 0);
    for case in 0..500 {
        let n = 1 + rng.below(50);
        let kind = KINDS[case % KINDS.len()];
        let st = settings(n);
        let d = random_qp(&mut rng, &st, &model, kind);
        let mut rc = RiccatiQp::new(&st);
        let mut cold = RiccatiQp::new(&st);
        let mut cl = ClarabelQp::new(&st);
        cl.setup(&d).unwrap();
        let (mut s1, mut sw, mut sc, mut sk) = (
            QpSolution::new(n),
            QpSolution::new(n),
            QpSolution::new(n),
            QpSolution::new(n),
        );
        let first = rc.solve(&d, &mut s1);
        if first.status != QpStatus::Solved || first.iterations == 0 {
            // Only an interior-point solution carries multipliers to start from.
            continue;
        }
        let e = next_sqp_qp(&d, &s1);
        let ow = rc.solve_warm(&e, &mut sw);
        let ok = cold.solve(&e, &mut sk);
        let oc = cl.solve(&e, &mut sc);
        if !(ok.solved() && oc.solved()) {
            continue;
        }
        assert!(
            ow.solved(),
            "case {case} N = {n} {kind:?}: warm start {ow:?}"
        );
        // The same rule as the cold comparison above: no worse than Clarabel
        // beyond the relative gap tolerance (1e-9; 1e-7 almost solved).
        let (jw, jc) = (e.objective(&sw), e.objective(&sc));
        assert!(
            jw - jc <= gap_bound(ow.status) * jc.abs().max(1.0),
            "case {case} N = {n} {kind:?}: warm objective {jw} vs Clarabel {jc}"
        );
        assert!(
            viol(&e, &sw) < viol_bound(ow.status),
            "case {case}: violation {:.1e} {ow:?} cold {:.1e} {ok:?}",
            viol(&e, &sw),
            viol(&e, &sk)
        );
        warm_its += u64::from(ow.iterations);
        cold_its += u64::from(ok.iterations);
        compared += 1;
    }
    eprintln!("{compared} compared; interior-point iterations warm {warm_its}, cold {cold_its}");
    assert!(
        compared >= 200,
        "only {compared} QPs needed the interior point"
    );
    // Iteration counts are deterministic: a warm start that does not start
    // near the solution (wrong multipliers, a lost slack) fails and is retried
    // cold, so it costs more iterations than a cold start alone (measured: 5399
    // warm, failed attempts and retries included, against 7921 cold on the 398
    // QPs compared; most of these end almost solved at this 1e-10 tolerance,
    // which the warm path counts as a failure).
    assert!(
        warm_its * 10 < cold_its * 9,
        "warm {warm_its} vs cold {cold_its} iterations"
    );
}

/// Non-finite data is an error for both, never a NaN plan.
#[test]
fn non_finite_data_is_reported() {
    let model = Uuv::default();
    let st = settings(5);
    let mut d = random_qp(&mut Rng(3), &st, &model, Kind::Mild);
    let mut cl = ClarabelQp::new(&st);
    cl.setup(&d).unwrap();
    let mut rc = RiccatiQp::new(&st);
    let mut sol = QpSolution::new(5);
    assert_eq!(rc.solve(&d, &mut sol).status, QpStatus::Solved);
    d.a[2][(4, 1)] = f64::NAN;
    assert_eq!(rc.solve(&d, &mut sol).status, QpStatus::InvalidData);
    assert_eq!(cl.solve(&d, &mut sol).status, QpStatus::InvalidData);
    d.a[2][(4, 1)] = 0.0;
    d.u_lb[1][3] = d.u_ub[1][3] + 1.0;
    assert_eq!(rc.solve(&d, &mut sol).status, QpStatus::InvalidData);
    d.u_lb[1][3] = d.u_ub[1][3] - 1.0;
    d.rate[0] = 1e-3;
    assert_eq!(rc.solve(&d, &mut sol).status, QpStatus::Unsupported);
}
