//! The structured (Riccati) QP solver's paths beyond the cold interior point
//! (issue #6), on the random QPs of `random_qp`: the warm start and the
//! active-set Newton on the next SQP iteration's QP, the factorisation an
//! adjoint iteration keeps, the terminal cone held on its boundary, and the
//! interior point's crossover to the Newton. Each answer is checked against
//! Clarabel's and, where the Newton gives it, against the exact solution.

use controller::model::{State, Uuv};
use controller::nmpc::qp::{ClarabelQp, QpData, QpSolution, QpStatus};
use controller::nmpc::riccati::RiccatiQp;
use controller::nmpc::{NmpcSettings, MIN_HORIZON_NEVER};

mod exact_qp;
mod random_qp;
use exact_qp::{condense, exact_qp};
use random_qp::*;

/// The rules of `riccati_agrees_with_clarabel_on_random_qps` (riccati_qp.rs)
/// for a solution `sol` of `d` (with status `status`) against Clarabel's
/// `clarabel`: feasible to the primal tolerance, and no worse than Clarabel
/// beyond the relative gap tolerance (1e-9; 1e-7 almost solved).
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
