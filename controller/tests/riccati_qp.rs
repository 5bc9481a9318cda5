//! The structured (Riccati) interior-point QP solver against Clarabel on 10,000
//! random stage-structured QPs (issue #6): N = 1..50, Jacobians near the model's,
//! random active bounds, degenerate cases and active slacks, plus the error path;
//! and both against the exact solution of every one of them (`exact_qp`:
//! condensed, solved on the face Clarabel's answer lies on and checked against
//! the optimality conditions), which shows how far each interior point stops
//! from it, on all QPs and on those where only the thrust box binds.

use controller::model::{State, Uuv};
use controller::nmpc::qp::{ClarabelQp, QpData, QpSolution, QpStatus, Velocity, VEL};
use controller::nmpc::riccati::RiccatiQp;
use controller::nmpc::{NmpcSettings, MIN_HORIZON_NEVER};
use controller::{Thrust, Wrench};
use std::collections::BTreeMap;

mod exact_qp;
use exact_qp::{condense, exact_qp};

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
    let e = d.terminal_error(&s.dx[d.n]);
    v.max(-s.st)
        .max((e.norm() - d.term_radius - s.st) / d.term_radius.max(1.0))
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p) as usize]
}

/// The QP with its thrust box widened until it cannot bind.
fn without_thrust_box(d: &QpData) -> QpData {
    let mut wide = d.clone();
    wide.u_ub.iter_mut().for_each(|v| v.fill(1e5));
    wide.u_lb.iter_mut().for_each(|v| v.fill(-1e5));
    wide
}

/// Move one random thrust bound per stage onto `at`'s thrust (the optimum of
/// the QP without its box), only where that lies inside the box: weakly
/// active bounds, zero multipliers, no strict complementarity.
fn bounds_at_optimum(rng: &mut Rng, d: &mut QpData, at: &QpSolution) {
    for k in 0..d.n {
        let i = rng.below(6);
        let v = at.du[k][i];
        if v > d.u_lb[k][i] && v < d.u_ub[k][i] {
            if rng.uniform() < 0.5 {
                d.u_ub[k][i] = v;
            } else {
                d.u_lb[k][i] = v;
            }
        }
    }
}

/// One Clarabel (set up on a canonical QP of its horizon, as the SQP does) and
/// one Riccati solver per horizon, kept across cases.
#[derive(Default)]
struct Solvers {
    clarabel: BTreeMap<usize, ClarabelQp>,
    riccati: BTreeMap<usize, RiccatiQp>,
}

impl Solvers {
    fn get(&mut self, st: &NmpcSettings, model: &Uuv) -> (&mut ClarabelQp, &mut RiccatiQp) {
        let n = st.horizon;
        let cl = self.clarabel.entry(n).or_insert_with(|| {
            let mut c = ClarabelQp::new(st);
            c.setup(&random_qp(&mut Rng(7 + n as u64), st, model, Kind::Mild))
                .unwrap();
            c
        });
        let rc = self.riccati.entry(n).or_insert_with(|| RiccatiQp::new(st));
        (cl, rc)
    }
}

#[test]
fn riccati_agrees_with_clarabel_on_random_qps() {
    let model = Uuv::default();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut solvers = Solvers::default();
    let count = 10_000;
    let (mut trouble_r, mut trouble_c) = (0, 0);
    let mut diffs: Vec<[f64; 4]> = Vec::with_capacity(count);
    // Per kind: (Riccati, Clarabel) differences from the exact solution.
    let mut to_exact: BTreeMap<usize, Vec<Pair>> = BTreeMap::new();
    let (mut no_exact, mut worst_above) = (0, 0.0_f64);
    for case in 0..count {
        let n = 1 + rng.below(50);
        let kind = KINDS[case % KINDS.len()];
        let st = settings(n);
        let (cl, rc) = solvers.get(&st, &model);
        let mut d = random_qp(&mut rng, &st, &model, kind);
        let (mut sc, mut sr) = (QpSolution::new(n), QpSolution::new(n));
        if kind == Kind::BoundAtOptimum {
            if !cl.solve(&without_thrust_box(&d), &mut sc).solved() {
                trouble_c += 1;
                continue;
            }
            bounds_at_optimum(&mut rng, &mut d, &sc);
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
        // The exact solution: Clarabel's answer polished (its face's optimum,
        // checked against the optimality conditions), else found from ours.
        let Some(exact) = exact_qp(&d, &sc).or_else(|| exact_qp(&d, &sr)) else {
            no_exact += 1;
            continue;
        };
        // It is the optimum, checked without trusting its construction:
        // feasible to rounding, no higher than Clarabel's beyond 1e-9 relative
        // (measured at most 2.4e-10; Clarabel's point is feasible to 5e-11, so
        // a little below the optimum is possible), and Riccati's no lower than
        // it beyond Riccati's own gap tolerance (the rule above).
        let je = d.objective(&exact);
        let scale = je.abs().max(1.0);
        worst_above = worst_above.max((je - jc) / scale);
        assert!(
            viol(&d, &exact) < 1e-9,
            "case {case}: exact point infeasible"
        );
        assert!(
            je - jc <= 1e-9 * scale,
            "case {case}: exact {je} vs Clarabel {jc}"
        );
        assert!(
            jr - je <= gap_bound(or.status) * scale,
            "case {case}: objective {jr} vs exact {je}"
        );
        to_exact
            .entry(case % KINDS.len())
            .or_default()
            .push((differences(&d, &sr, &exact), differences(&d, &sc, &exact)));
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
    // bound. Most QPs agree to 1e-6. The tail is not the weights (with every
    // inequality removed both solvers match the exact LQR solution to 1e-10):
    // it is the active constraints, near which an interior point fixes its
    // primal point only to about the square root of its gap tolerance where
    // complementarity is weak. It is Clarabel's: measured against the exact
    // solution below, ours is within 1e-6 of it in 99 % of the QPs (the
    // crossover and the polish end on the face's exact optimum), Clarabel in
    // 77 %, and these differences are Clarabel's distance from it.
    assert!(percentile(&mut ex, 0.5) < 1e-6 && percentile(&mut eb, 0.5) < 1e-6);
    assert!(percentile(&mut ex, 0.99) < 1e-4 && percentile(&mut eb, 0.99) < 1e-4);
    assert!(percentile(&mut eu, 0.5) < 1e-5);
    let total: usize = to_exact.values().map(Vec::len).sum();
    eprintln!(
        "exact solution found for {total} of {}; its objective above Clarabel's by at most {worst_above:.1e} (relative)",
        total + no_exact
    );
    report_against_exact(&to_exact, &KINDS);
    let all: Vec<Pair> = to_exact.values().flatten().copied().collect();
    let within = |clarabel: bool| {
        all.iter()
            .filter(|(o, c)| {
                let e = if clarabel { c } else { o };
                e[0] < 1e-6 && e[1] < 1e-6
            })
            .count()
    };
    let (ours, theirs) = (within(false), within(true));
    let pct = |clarabel, metric, p| pair_percentile(&all, clarabel, metric, p);
    for (name, clarabel) in [("Riccati", false), ("Clarabel", true)] {
        eprintln!(
            "{name} from the exact solution (states, B du): median {:.1e} {:.1e}, p90 {:.1e} {:.1e}, p99 {:.1e} {:.1e}",
            pct(clarabel, 0, 0.5),
            pct(clarabel, 1, 0.5),
            pct(clarabel, 0, 0.9),
            pct(clarabel, 1, 0.9),
            pct(clarabel, 0, 0.99),
            pct(clarabel, 1, 0.99)
        );
    }
    eprintln!("within 1e-6 of the exact solution: Riccati {ours}, Clarabel {theirs} of {total}");
    // The exact solution is found for nearly every QP: not where the rows on
    // their kinks are linearly dependent on the free thrusts (a singular KKT
    // system; measured 11 of 9993, most of them saturated).
    assert!(no_exact * 100 <= total, "no exact solution for {no_exact}");
    // Against it (measured): Riccati within 1e-6 in 9887 of 9982 QPs, Clarabel
    // in 7718. Riccati's median is rounding (1e-12 and below) in every kind:
    // the crossover to the active-set Newton, or the polish of the interior
    // point's answer, ends on the face's exact optimum, velocity rows on or
    // beyond their bound included (Clarabel 3e-8 to 1e-6 at the median).
    // Without the velocity rows in the Newton the saturated and box-violated
    // medians were 2.7e-7 and 1.6e-7, and without the polish 2.5e-7 and
    // 1.5e-7 (the crossover alone rarely reaches those faces); with the
    // Newton's stop at 1e-12 alone, not at its rounding floor (`STALL` in
    // active_set.rs: with many rows held and the cone's penalty the steps
    // stall near 1e-10), 9772 of 9978 within 1e-6 and p99 3.1e-6. So the
    // median is asserted at 1e-9 per kind, the share within 1e-6 at 98.5 %
    // and above Clarabel's, and the p99 at 2e-6 (measured 8.2e-7 and 7.6e-7;
    // a wrong gradient or a dropped constraint moves the solution by 1e-3
    // and more).
    for (kind, v) in &to_exact {
        let (x, b) = (
            pair_percentile(v, false, 0, 0.5),
            pair_percentile(v, false, 1, 0.5),
        );
        assert!(
            x < 1e-9 && b < 1e-9,
            "{:?}: median {x:.1e} {b:.1e}",
            KINDS[*kind]
        );
    }
    assert!(
        ours * 1000 >= total * 985 && ours > theirs,
        "Riccati {ours}, Clarabel {theirs} of {total} within 1e-6"
    );
    assert!(pct(false, 0, 0.99) < 2e-6 && pct(false, 1, 0.99) < 2e-6);
}

/// A percentile of one metric of [`differences`] over pairs, of the Riccati
/// solutions' (`clarabel` false) or of Clarabel's.
fn pair_percentile(v: &[Pair], clarabel: bool, metric: usize, p: f64) -> f64 {
    let mut x: Vec<f64> = v
        .iter()
        .map(|(o, c)| if clarabel { c[metric] } else { o[metric] })
        .collect();
    percentile(&mut x, p)
}

/// Per kind of QP (`diffs` keyed by its index in `kinds`), how far the Riccati
/// and the Clarabel solutions lie from the exact one (states, thrust through
/// B, thrust), as percentiles.
fn report_against_exact(diffs: &BTreeMap<usize, Vec<Pair>>, kinds: &[Kind]) {
    let pct = pair_percentile;
    for (i, v) in diffs {
        for (m, name) in ["states", "B du", "du / u_max"].iter().enumerate() {
            eprintln!(
                "{:?} {name}: Riccati p50 {:.1e} p90 {:.1e} p99 {:.1e} | Clarabel p50 {:.1e} p90 {:.1e} p99 {:.1e}",
                kinds[*i],
                pct(v, false, m, 0.5),
                pct(v, false, m, 0.9),
                pct(v, false, m, 0.99),
                pct(v, true, m, 0.5),
                pct(v, true, m, 0.9),
                pct(v, true, m, 0.99)
            );
        }
    }
}

/// The rules of the cold comparison above for a solution `sol` of `d` (with
/// status `status`) against Clarabel's `clarabel`: feasible to the primal
/// tolerance, and no worse than Clarabel beyond the relative gap tolerance
/// (1e-9; 1e-7 almost solved).
fn as_good_as_clarabel(
    d: &QpData,
    sol: &QpSolution,
    status: QpStatus,
    clarabel: &QpSolution,
    what: &str,
) {
    let (j, jc) = (d.objective(sol), d.objective(clarabel));
    assert!(
        j - jc <= gap_bound(status) * jc.abs().max(1.0),
        "{what}: objective {j} vs Clarabel {jc}"
    );
    assert!(
        viol(d, sol) < viol_bound(status),
        "{what}: violation {:.1e} ({status:?})",
        viol(d, sol)
    );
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
        as_good_as_clarabel(
            &e,
            &sw,
            ow.status,
            &sc,
            &format!("case {case} N = {n} {kind:?}"),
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

/// The QP of the next SQP iteration after `d` ([`next_sqp_qp`]) and its
/// `solve_warm` and Clarabel solutions: the former's status and whether the
/// active-set Newton gave it.
struct Answers {
    e: QpData,
    sa: QpSolution,
    status: QpStatus,
    sc: QpSolution,
    by_newton: bool,
}

/// Solve `d` cold with `rc`, then the next SQP iteration's QP with
/// `solve_warm` and with Clarabel; with `moved`, that QP's targets moved at
/// every stage by up to 2 cm (or rad, m/s), farther from the last QP than one
/// SQP step. `None` unless all three solved.
fn answers_on_the_next_qp(
    rc: &mut RiccatiQp,
    st: &NmpcSettings,
    d: &QpData,
    moved: Option<&mut Rng>,
) -> Option<Answers> {
    let mut s1 = QpSolution::new(d.n);
    if !rc.solve(d, &mut s1).solved() {
        return None;
    }
    let mut e = next_sqp_qp(d, &s1);
    if let Some(rng) = moved {
        for k in 0..=e.n {
            let shift = State::from_fn(|_, _| rng.sym(0.02));
            e.q_lin[k] -= e.q_diag[k].component_mul(&shift);
        }
    }
    let mut cl = ClarabelQp::new(st);
    cl.setup(&e).unwrap();
    let (mut sa, mut sc) = (QpSolution::new(e.n), QpSolution::new(e.n));
    let before = rc.active_set_solves();
    let oa = rc.solve_warm(&e, &mut sa);
    let oc = cl.solve(&e, &mut sc);
    (oa.solved() && oc.solved()).then(|| Answers {
        sa,
        status: oa.status,
        sc,
        by_newton: rc.active_set_solves() > before,
        e,
    })
}

/// An adjoint iteration's QP (`QpData::jacobians_kept`: the last QP's
/// matrices, new gradients and bounds) reuses the factorisation of the last
/// QP's active set where the Newton starts on that set, and its answer is bit
/// for bit the one a refactorisation gives; where the set changes it
/// refactors.
#[test]
fn a_kept_factorisation_gives_the_refactored_answer() {
    let model = Uuv::default();
    let mut rng = Rng(0x1405_7b7e_f767_814f);
    let (mut compared, mut reused, mut refactored) = (0, 0, 0);
    for case in 0..300 {
        let n = 1 + rng.below(50);
        let kind = [Kind::Mild, Kind::Saturated, Kind::BoundAtOptimum][case % 3];
        let st = NmpcSettings {
            qp_active_set: true,
            ..settings(n)
        };
        let d = box_only(random_qp(&mut rng, &st, &model, kind));
        let (mut kept, mut fresh) = (RiccatiQp::new(&st), RiccatiQp::new(&st));
        let Some(Answers {
            e, sa, by_newton, ..
        }) = answers_on_the_next_qp(&mut kept, &st, &d, None)
        else {
            continue;
        };
        if !(by_newton && kept.solved_on_thrust_bounds()) {
            continue;
        }
        // The same two QPs for the solver that refactors.
        let (mut s1, mut s2) = (QpSolution::new(n), QpSolution::new(n));
        assert!(fresh.solve(&d, &mut s1).solved() && fresh.solve_warm(&e, &mut s2).solved());
        // The next QP: targets moved by up to 1e-4 (an adjoint step's size), or
        // in every fourth case by 2 cm, so that the set changes.
        let mut f = next_sqp_qp(&e, &sa);
        let size = if case % 4 == 0 { 0.02 } else { 1e-4 };
        for k in 0..=n {
            let shift = State::from_fn(|_, _| rng.sym(size));
            f.q_lin[k] -= f.q_diag[k].component_mul(&shift);
        }
        let g = f.clone();
        f.jacobians_kept = true;
        let (mut sf, mut sg) = (QpSolution::new(n), QpSolution::new(n));
        let of = kept.solve_warm(&f, &mut sf);
        let og = fresh.solve_warm(&g, &mut sg);
        assert_eq!(of.status, og.status, "case {case}");
        if !of.solved() {
            continue;
        }
        compared += 1;
        if of.iterations < og.iterations {
            reused += 1;
        } else {
            refactored += 1;
        }
        assert!(
            sf.du == sg.du && sf.dx == sg.dx && sf.st == sg.st,
            "case {case} N = {n} {kind:?}: {of:?} against {og:?}"
        );
    }
    eprintln!("{compared} compared: {reused} reused the factorisation, {refactored} refactored");
    assert!(reused >= 100 && refactored >= 10, "{reused} {refactored}");
}

/// The active-set Newton (`qp_active_set`) on the next SQP iteration's QP:
/// where it answers, the answer is as good as Clarabel's (objective and
/// feasibility, the rules above) and is the exact solution (half of the QPs
/// with the thrust box alone binding, half with the cone and the velocity box
/// in play too).
#[test]
fn active_set_solves_the_next_sqp_qp() {
    let model = Uuv::default();
    let mut rng = Rng(0x5851_f42d_4c95_7f2d);
    let (mut compared, mut by_newton) = (0, 0);
    let mut worst_exact = 0.0_f64;
    for case in 0..1000 {
        let n = 1 + rng.below(50);
        let kind = KINDS[case % KINDS.len()];
        let st = NmpcSettings {
            qp_active_set: true,
            ..settings(n)
        };
        let only_thrust = case % 2 == 0 && kind != Kind::BoxViolated;
        let d = random_qp(&mut rng, &st, &model, kind);
        let d = if only_thrust { box_only(d) } else { d };
        let mut rc = RiccatiQp::new(&st);
        // Every third QP farther from the last one: the last active set is
        // partly wrong and has to be corrected (or the interior point takes over).
        let moved = (case % 3 == 1).then_some(&mut rng);
        let Some(Answers {
            e,
            sa,
            sc,
            status,
            by_newton: newton,
        }) = answers_on_the_next_qp(&mut rc, &st, &d, moved)
        else {
            continue;
        };
        compared += 1;
        as_good_as_clarabel(
            &e,
            &sa,
            status,
            &sc,
            &format!("case {case} N = {n} {kind:?}"),
        );
        if !newton {
            continue;
        }
        by_newton += 1;
        let exact = exact_qp(&e, &sa)
            .or_else(|| exact_qp(&e, &sc))
            .unwrap_or_else(|| panic!("case {case}: no exact solution"));
        let df = differences(&e, &sa, &exact);
        worst_exact = worst_exact.max(df[0]).max(df[1]);
    }
    eprintln!(
        "{compared} compared, {by_newton} by the active-set Newton; their worst from \
         the exact solution {worst_exact:.1e}"
    );
    // Measured: 999 compared, 697 by the Newton (the others hold an active
    // velocity row, which it leaves to the interior point, or their set did not
    // settle; 423 before it modelled the cone on its boundary), every one of
    // them within 1e-11 of the exact solution, those with the cone on its
    // boundary or in its penalty regime included. 1e-9 is rounding with room:
    // a wrong multiplier sign or a dropped bound is off by the bound's effect,
    // 1e-3 and more (checked: with wrong-signed upper bounds kept held the
    // objective check above fails at once).
    assert!(by_newton >= 600, "{by_newton} by the active-set Newton");
    assert!(worst_exact < 1e-9);
}

/// The active-set Newton with the terminal cone on its boundary (slack zero,
/// `|e| = r` held as an equality): QPs whose radius is cut to 30-90 % of the
/// unconstrained terminal error, so that the cone binds, half with the targets
/// moved so that the last QP's regime is wrong. Where the Newton answers with
/// the cone on its boundary, the optimality conditions hold to rounding,
/// checked in the condensed thrust, independently of both solvers
/// ([`cone_boundary_kkt`]), and the objective is at most Clarabel's plus its
/// error (Clarabel is not that exact here: at its 1e-10 tolerances its
/// objective is up to 2.7e-8 below, or 1.8e-5 above, the Newton's).
#[test]
fn active_set_holds_the_cone_on_its_boundary() {
    let model = Uuv::default();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut compared, mut by_newton, mut on_boundary, mut with_bounds) = (0, 0, 0, 0);
    // Worst |e| - r (over max(1, r)), stationarity, wrong-signed bound
    // multiplier, box violation, objective above Clarabel's.
    let mut worst = [0.0_f64; 5];
    let (mut mult_lo, mut mult_hi) = (f64::INFINITY, 0.0_f64);
    for case in 0..300 {
        let n = 1 + rng.below(30);
        let st = NmpcSettings {
            qp_active_set: true,
            ..settings(n)
        };
        let kind = [Kind::Mild, Kind::Saturated, Kind::BoundAtOptimum][case % 3];
        let mut d = box_only(random_qp(&mut rng, &st, &model, kind));
        let mut rc = RiccatiQp::new(&st);
        let mut free = QpSolution::new(n);
        if !rc.solve(&d, &mut free).solved() {
            continue;
        }
        d.term_radius = d.terminal_error(&free.dx[n]).norm() * (0.3 + 0.6 * rng.uniform());
        // Every second QP farther from the last one: the cone may leave its
        // boundary or move onto it from the last regime.
        let moved = (case % 2 == 1).then_some(&mut rng);
        let Some(Answers {
            e,
            sa,
            sc,
            by_newton: newton,
            ..
        }) = answers_on_the_next_qp(&mut rc, &st, &d, moved)
        else {
            continue;
        };
        compared += 1;
        if !newton {
            continue;
        }
        by_newton += 1;
        let ne = e.terminal_error(&sa.dx[n]).norm();
        if !(sa.st == 0.0 && ne > e.term_radius * (1.0 - 1e-6)) {
            continue;
        }
        on_boundary += 1;
        let kkt = cone_boundary_kkt(&e, &sa);
        with_bounds += usize::from(kkt.held > 0);
        let (j, jc) = (e.objective(&sa), e.objective(&sc));
        let this = [
            (ne - e.term_radius).abs() / e.term_radius.max(1.0),
            kkt.stationarity,
            kkt.wrong_sign,
            kkt.box_violation,
            (j - jc) / jc.abs().max(1.0),
        ];
        for (w, t) in worst.iter_mut().zip(this) {
            *w = w.max(t);
        }
        mult_lo = mult_lo.min(kkt.mult);
        mult_hi = mult_hi.max(kkt.mult);
    }
    eprintln!(
        "{compared} compared, {by_newton} by the active-set Newton, {on_boundary} of them on \
         the cone's boundary ({with_bounds} with thrust bounds held): worst |e| - r {:.1e}, \
         stationarity {:.1e}, wrong sign {:.1e}, box {:.1e}, objective above Clarabel's {:.1e}; \
         multiplier {mult_lo:.1e}..{mult_hi:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
    // Measured: 289 compared, 235 by the Newton, 156 on the boundary (81 with
    // bounds held); |e| - r 6e-16, stationarity 1.1e-14, no wrong sign, box
    // 6e-17; multipliers 1.4 to 9.8e3 (l1 = 1e4). 1e-12 is rounding with room:
    // a wrong multiplier (a linearisation that misses the norm's gradient, a
    // step stopped short) leaves the stationarity of the free thrusts off by
    // the multiplier's effect, 1e-6 and more.
    assert!(compared >= 250 && by_newton >= 200 && on_boundary >= 120 && with_bounds >= 50);
    assert!(worst[..4].iter().all(|w| *w < 1e-12), "{worst:?}");
    let l1 = settings(1).terminal_slack_linear;
    assert!(mult_lo >= 0.0 && mult_hi <= l1, "{mult_lo} {mult_hi}");
    assert!(
        worst[4] < 1e-7,
        "objective above Clarabel's by {:.1e}",
        worst[4]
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

/// [`cone_boundary_kkt`]: the cone's multiplier `nu`, the stationarity
/// residual of the free thrusts over max(1, |grad J|), the worst wrong-signed
/// bound multiplier over the same scale, the worst bound violation over u_max,
/// and how many thrusts are held at a bound (within 1e-9 u_max: rounding).
struct ConeKkt {
    mult: f64,
    stationarity: f64,
    wrong_sign: f64,
    box_violation: f64,
    held: usize,
}

/// The optimality conditions of `d` (velocity box inactive) at a solution
/// `sol` with the terminal cone on its boundary (`|e| = r`, slack zero), in
/// the condensed thrust (independent of either solver), with the cone's
/// multiplier `nu` fitted by least squares to the stationarity of the free
/// thrusts (`grad J + nu grad |e| = 0` there).
fn cone_boundary_kkt(d: &QpData, sol: &QpSolution) -> ConeKkt {
    use nalgebra::DVector;
    let c = condense(d);
    let nu = 6 * d.n;
    let u = DVector::from_fn(nu, |i, _| sol.du[i / 6][i % 6]);
    let x = DVector::from_column_slice(c.f[d.n].as_slice()) + &c.g[d.n] * &u;
    let e = d.terminal_error(&State::from_column_slice(x.as_slice()));
    // grad_u |e| = G_N' (-W e / |e|).
    let w_e = DVector::from_fn(8, |i, _| -d.term_scale[i] * e[i] / e.norm());
    let v = c.g[d.n].transpose() * w_e;
    let grad = &c.h * &u + &c.q;
    // At a bound within 1e-9 u_max (rounding), the thrust is held there.
    let at = |i: usize| {
        if u[i] >= c.ub[i] - 1e-9 * U_MAX {
            1
        } else if u[i] <= c.lb[i] + 1e-9 * U_MAX {
            -1
        } else {
            0
        }
    };
    let free: Vec<usize> = (0..nu).filter(|&i| at(i) == 0).collect();
    let (gv, vv) = free.iter().fold((0.0, 0.0), |(a, b), &i| {
        (a + grad[i] * v[i], b + v[i] * v[i])
    });
    let mult = -gv / vv;
    let scale = grad.amax().max(1.0);
    let full = &grad + &v * mult;
    let (mut stat, mut sign, mut box_viol) = (0.0_f64, 0.0_f64, 0.0_f64);
    let held = nu - free.len();
    for i in 0..nu {
        match at(i) {
            0 => stat = stat.max(full[i].abs() / scale),
            // Upper bound held: its multiplier -full[i] >= 0.
            1 => sign = sign.max(full[i] / scale),
            _ => sign = sign.max(-full[i] / scale),
        }
        box_viol = box_viol
            .max((u[i] - c.ub[i]) / U_MAX)
            .max((c.lb[i] - u[i]) / U_MAX);
    }
    ConeKkt {
        mult,
        stationarity: stat,
        wrong_sign: sign,
        box_violation: box_viol,
        held,
    }
}

/// The random QP of `kind` with the velocity box and the terminal cone widened
/// until they cannot bind (their slacks stay zero), so that only the thrust box
/// constrains it.
fn box_only(mut d: QpData) -> QpData {
    d.term_radius = 1e4;
    d.v_ub.iter_mut().for_each(|v| v.fill(1e4));
    d.v_lb.iter_mut().for_each(|v| v.fill(-1e4));
    d
}

/// [`differences`] of the Riccati and of the Clarabel solution from another.
type Pair = ([f64; 4], [f64; 4]);

/// Against the exact solution: where the solution is determined to 1e-6 the
/// Riccati solver finds it to 1e-6, and it is at least as close to it as
/// Clarabel is. Clarabel's own distance from the exact solution is measured
/// too, because it is what limits the comparison with Clarabel above (on all
/// the random QPs, in `riccati_agrees_with_clarabel_on_random_qps`).
#[test]
fn riccati_matches_the_exact_solution_of_box_qps() {
    let model = Uuv::default();
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let mut solvers = Solvers::default();
    // Per kind: (ours, Clarabel) differences from the exact solution.
    let mut diffs: BTreeMap<usize, Vec<Pair>> = BTreeMap::new();
    let kinds = [
        Kind::Mild,
        Kind::Saturated,
        Kind::DegenerateB,
        Kind::BoundAtOptimum,
    ];
    let count = 1600;
    let mut lqr_worst = 0.0_f64;
    for case in 0..count {
        let n = 1 + rng.below(50);
        let kind = kinds[case % kinds.len()];
        let st = settings(n);
        let (cl, rc) = solvers.get(&st, &model);
        let mut d = box_only(random_qp(&mut rng, &st, &model, kind));
        let (mut sc, mut sr) = (QpSolution::new(n), QpSolution::new(n));
        if kind == Kind::BoundAtOptimum {
            // Bounds exactly at the unconstrained optimum, from the exact solver.
            let wide = without_thrust_box(&d);
            let free = exact_qp(&wide, &QpSolution::new(n)).expect("unconstrained LQR");
            // With nothing binding the QP is an LQR, and the interior point's
            // answer is the exact one to rounding (measured: at most 5e-11).
            assert!(rc.solve(&wide, &mut sr).solved());
            let e = differences(&wide, &sr, &free);
            lqr_worst = lqr_worst.max(e[0]).max(e[1]).max(e[2]);
            assert!(
                e[0] < 1e-9 && e[1] < 1e-9 && e[2] < 1e-9,
                "case {case}: LQR {e:?}"
            );
            bounds_at_optimum(&mut rng, &mut d, &free);
        }
        let (oc, or) = (cl.solve(&d, &mut sc), rc.solve(&d, &mut sr));
        assert!(or.solved() && oc.solved(), "case {case}: {or:?} {oc:?}");
        // Started from Clarabel's active set, then from ours; either way the
        // result is checked against the optimality conditions, not trusted.
        let exact = exact_qp(&d, &sc)
            .or_else(|| exact_qp(&d, &sr))
            .unwrap_or_else(|| panic!("case {case}: no exact solution"));
        assert!(
            viol(&d, &exact) < 1e-9,
            "case {case}: exact point infeasible"
        );
        diffs
            .entry(case % kinds.len())
            .or_default()
            .push((differences(&d, &sr, &exact), differences(&d, &sc, &exact)));
    }
    eprintln!("LQR: worst {lqr_worst:.1e}");
    report_against_exact(&diffs, &kinds);
    let pct = pair_percentile;
    // Random bounds (strict complementarity almost surely): states and thrust
    // through B within 1e-6 of the exact solution in 97 % of the QPs (measured:
    // 99.0 %, the interior point's crossover to the active-set Newton ending
    // most of them on the exact solution; 95.6 % without it, which this
    // catches; p99 3e-12 mild, 4e-12 degenerate B, 2e-5 saturated, where ~150
    // bounds are active and some nearly weakly, and where Clarabel's p90 and
    // p99 are as far), every one within 1e-3 (measured 2e-4).
    // A wrong sign, a dropped bound or a wrong gradient moves the solution by
    // far more than 1e-3.
    let strict: Vec<_> = diffs
        .iter()
        .filter(|(i, _)| kinds[**i] != Kind::BoundAtOptimum)
        .flat_map(|(_, v)| v.iter().copied())
        .collect();
    let close = strict
        .iter()
        .filter(|(o, _)| o[0] < 1e-6 && o[1] < 1e-6)
        .count();
    let worst = strict
        .iter()
        .fold(0.0_f64, |m, (o, _)| m.max(o[0]).max(o[1]));
    eprintln!(
        "within 1e-6: {close} of {}; worst {worst:.1e}",
        strict.len()
    );
    assert!(
        close * 100 >= strict.len() * 97,
        "{close} of {}",
        strict.len()
    );
    assert!(strict.iter().all(|(o, _)| o[0] < 1e-3 && o[1] < 1e-3));
    // Thrust itself (over u_max): median 1e-6 (measured 2e-8 saturated, 1e-11
    // otherwise); its tail is larger because the allocation's null space has
    // curvature 2 dt R only.
    assert!(pct(&strict, false, 2, 0.5) < 1e-6);
    for (i, v) in &diffs {
        // At least as close to the exact solution as Clarabel (p90 of the
        // state error, within a factor of 1.5 or 1e-6; measured: ours 2e-12 vs
        // 8e-7 mild, 2e-10 vs 1.8e-6 saturated, 2e-12 vs 6e-8 degenerate B,
        // 2e-12 vs 9e-5 weakly active).
        let (ours, theirs) = (pct(v, false, 0, 0.9), pct(v, true, 0, 0.9));
        assert!(
            ours <= (1.5 * theirs).max(1e-6),
            "{:?}: p90 {ours:.1e} vs Clarabel {theirs:.1e}",
            kinds[*i]
        );
    }
    // Weakly active bounds (zero multipliers): no strict complementarity, so an
    // interior point's primal point converges like the square root of the gap
    // only (measured median 4e-6 without the crossover; Clarabel 7e-5); the
    // crossover's Newton, given the set, solves the face exactly (measured
    // median 4e-13), so 1e-9 catches a crossover that stopped answering.
    let weak = &diffs[&3];
    assert!(pct(weak, false, 0, 0.5) < 1e-9 && pct(weak, false, 1, 0.5) < 1e-9);
}

/// The interior point's crossover to the active-set Newton: where it verifies,
/// its answer is the exact solution, and the interior point's to the interior
/// point's own accuracy (that is the interior point's distance from the
/// exact solution); where it does not, the interior point goes on
/// from the iterate it had, so its answer and iteration count are bit for bit
/// those of the interior point alone (a restore that missed a field, or
/// residuals left stale, would change them), unless the polish of that
/// answer verifies, which is then the exact solution too; a polish that does
/// not verify leaves the answer bit for bit as it was, likewise.
#[test]
fn a_crossover_that_does_not_verify_leaves_the_interior_point_as_it_was() {
    let model = Uuv::default();
    let mut rng = Rng(0x5eed_c0ff_ee00_0001);
    let (mut verified, mut failed, mut polished) = (0, 0, 0);
    let mut close = Vec::new();
    for case in 0..1500 {
        let n = 1 + rng.below(30);
        let kind = KINDS[case % KINDS.len()];
        let st = NmpcSettings {
            qp_first_active_set_min_horizon: MIN_HORIZON_NEVER,
            ..settings(n)
        };
        let d = random_qp(&mut rng, &st, &model, kind);
        let mut plain = RiccatiQp::with_tolerance(n, st.qp_tol, st.qp_max_iter);
        let mut crossing = RiccatiQp::new(&st);
        let (mut sp, mut sc) = (QpSolution::new(n), QpSolution::new(n));
        let op = plain.solve(&d, &mut sp);
        let oc = crossing.solve(&d, &mut sc);
        let exact_within = |sc: &QpSolution, tol: f64| {
            let exact =
                exact_qp(&d, sc).unwrap_or_else(|| panic!("case {case}: no exact solution"));
            let e = differences(&d, sc, &exact);
            assert!(e[0] < tol && e[1] < tol, "case {case}: {e:?} from exact");
        };
        if crossing.crossover_solves() == 1 {
            verified += 1;
            assert!(op.solved(), "case {case}: {op:?}");
            let (jc, jp) = (d.objective(&sc), d.objective(&sp));
            assert!(
                jc - jp <= gap_bound(op.status) * jp.abs().max(1.0),
                "case {case}: objective {jc} vs the interior point's {jp}"
            );
            assert!(viol(&d, &sc) < 1e-9, "case {case}: violation");
            let e = differences(&d, &sc, &sp);
            close.push(e[0].max(e[1]));
            // And it is the exact solution (measured: all within 1e-11; 1e-9
            // is rounding with room, a wrong face is off by 1e-3 and more).
            exact_within(&sc, 1e-9);
        } else if crossing.polish_solves() == 1 {
            polished += 1;
            assert_eq!(oc.status, QpStatus::Solved, "case {case}");
            exact_within(&sc, 1e-9);
        } else {
            failed += usize::from(crossing.crossover_tries() == 1);
            assert_eq!(oc, op, "case {case}");
            assert_eq!(sc, sp, "case {case}");
        }
    }
    let (median, p99) = (percentile(&mut close, 0.5), percentile(&mut close, 0.99));
    eprintln!(
        "of 1500: crossover verified in {verified}; the answer polished in {polished}; \
         crossover tried, not verified, and the answer left as it was in {failed}; \
         difference from the interior point: median {median:.1e}, p99 {p99:.1e}"
    );
    // Every branch is exercised (measured: 869 verified, 619 polished, 10
    // left; dropping the crossover's or the polish's restore fails the last).
    assert!(verified >= 500, "{verified} verified");
    assert!(polished >= 200, "{polished} polished");
    assert!(failed >= 5, "{failed} failed");
    // The two answers are one optimum reached two ways: measured median 7e-7,
    // p99 2e-5, max 1.2e-4 (a DegenerateB QP whose objectives agree to 2e-9:
    // the point is determined only that well there, as against Clarabel in
    // the 10,000-QP test, so the per-QP checks are the objective and the
    // violation, and the spread is checked on median and p99).
    assert!(
        median < 1e-5 && p99 < 1e-4,
        "median {median:.1e} p99 {p99:.1e}"
    );
}

/// The input-rate term (`s > 0`, Clarabel only: the Riccati path refuses it)
/// as [`QpData`] documents it, `0.5 sum_{k>=0} (du_k - du_{k-1})' diag(rate)
/// (..)` with `du_{-1} = 0`: the SQP's gradient and NLP cost price the first
/// thrust's change against the thrust applied before, so its curvature is in
/// the Hessian too. Before, Clarabel's Hessian left the k = 0 term out and
/// solved another QP: over these 200 QPs its objective was up to 1.5 (relative)
/// and its thrust's effect on the states 7.9e-2 off the exact solution's. Now
/// (measured) 2.4e-10 and 1.1e-5, against the exact solution (`exact_qp`, which
/// condenses the term independently). Bounds: objective 1e-7, effect through B
/// 1e-4 (Clarabel's own accuracy on such QPs; the thrust itself is not
/// compared, as R = 1e-4 leaves it flat along Theta's null space: 2.7e-4 of
/// u_max there).
#[test]
fn clarabel_solves_the_input_rate_term_it_documents() {
    let model = Uuv::default();
    let mut rng = Rng(0x5e_ed0f_4a7e);
    let mut solvers = Solvers::default();
    let (mut worst_u, mut worst_b, mut worst_j) = (0.0_f64, 0.0_f64, 0.0_f64);
    for case in 0..200 {
        let n = 1 + rng.below(12);
        let kind = [Kind::Mild, Kind::Saturated][case % 2];
        let st = settings(n);
        let (cl, _) = solvers.get(&st, &model);
        let mut d = box_only(random_qp(&mut rng, &st, &model, kind));
        // rate = 2 dt S, S from 1e-4 to 1e-2 per thruster (the study's is 1e-3).
        d.rate = Thrust::from_fn(|_, _| 2.0 * st.dt * 10f64.powf(-4.0 + 2.0 * rng.uniform()));
        let mut sc = QpSolution::new(n);
        assert!(cl.solve(&d, &mut sc).solved(), "case {case}");
        let exact = exact_qp(&d, &sc).expect("exact solution");
        let e = differences(&d, &sc, &exact);
        worst_u = worst_u.max(e[2]);
        worst_b = worst_b.max(e[1]);
        worst_j = worst_j.max(e[3]);
    }
    println!(
        "rate term: Clarabel against exact, thrust {worst_u:.1e} of u_max, through B {worst_b:.1e}, \
         objective {worst_j:.1e}"
    );
    assert!(worst_b < 1e-4, "thrust through B {worst_b:e}");
    assert!(worst_j < 1e-7, "objective {worst_j:e}");
}
