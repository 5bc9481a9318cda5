//! The structured (Riccati) interior-point QP solver against Clarabel on 10,000
//! random stage-structured QPs (issue #6): N = 1..50, Jacobians near the model's,
//! random active bounds, degenerate cases and active slacks, plus the error path;
//! and both against the exact solution of every one of them (`exact_qp`:
//! condensed, solved on the face Clarabel's answer lies on and checked against
//! the optimality conditions), which shows how far each interior point stops
//! from it, on all QPs and on those where only the thrust box binds. The
//! solver's warm start, active-set Newton and crossover are tested in
//! `riccati_active_set.rs`.

use controller::model::Uuv;
use controller::nmpc::qp::{ClarabelQp, QpData, QpSolution, QpStatus};
use controller::nmpc::riccati::RiccatiQp;
use controller::nmpc::NmpcSettings;
use controller::Thrust;
use std::collections::BTreeMap;

mod exact_qp;
mod random_qp;
use exact_qp::exact_qp;
use random_qp::*;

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
