//! The SQP's converged cost against a fine-tolerance solve of the same NLP at 50
//! random states near the Case I trajectory (issue #3).

mod common;

use common::{case_one_plan, off_reference};
use controller::nmpc::{min_horizon_everywhere, Nmpc, NmpcSettings};
use controller::{Thrust, Uuv};

fn rng(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn converged_cost_matches_a_fine_solve() {
    let plan = case_one_plan();
    let uuv = Uuv::default();
    let fine = NmpcSettings {
        kkt_tol: 1e-10,
        max_iter: 200,
        qp_tol: 1e-11,
        line_search: true,
        ..Default::default()
    };
    // Ours: the default KKT tolerance, with an iteration cap that does not bind,
    // so what is compared is the converged solution.
    let converged = NmpcSettings {
        max_iter: 100,
        ..Default::default()
    };
    let mut ours = Nmpc::new(converged, uuv.clone()).unwrap();
    let mut reference = Nmpc::new(fine, uuv).unwrap();
    let mut seed = 99;
    for _ in 0..50 {
        let t = 20.0 * rng(&mut seed);
        // Perturb around the reference by up to 2 cm, 0.01 rad, 2 cm/s, 0.01 rad/s:
        // the deviations closed-loop solves meet (quantizer steps of ~1 cm).
        let mut x = plan.reference(t);
        for i in 0..8 {
            let scale = [0.02, 0.02, 0.02, 0.01, 0.02, 0.02, 0.02, 0.01][i];
            x[i] += scale * (2.0 * rng(&mut seed) - 1.0);
        }
        for nm in [&mut ours, &mut reference] {
            nm.sample_references(t, |s| plan.reference(s));
            nm.reset();
        }
        let a = ours.solve(&x, &Thrust::zeros(), 0).unwrap();
        let b = reference.solve(&x, &Thrust::zeros(), 0).unwrap();
        assert!(a.converged, "ours did not converge at t = {t}: {a:?}");
        assert!(b.converged, "reference did not converge at t = {t}: {b:?}");
        // 1e-6 relative: the default KKT tolerance's promise. A wrong gradient,
        // a missing cost term or an early stop misses it by orders of magnitude.
        let rel = (a.cost - b.cost).abs() / b.cost.abs().max(1e-12);
        assert!(
            rel < 1e-6,
            "t = {t}: cost {} vs fine {} (rel {rel:.2e})",
            a.cost,
            b.cost
        );
    }
}

/// The adjoint iterations (`NmpcSettings::adjoint_iterations_min_horizon`) keep the
/// converged SQP's answer: a warm-started closed loop at N = 100 on the nominal
/// model (every solve three SQP iterations, the third an adjoint one), solved
/// with them and without on the same states.
#[test]
fn adjoint_iterations_keep_the_converged_answer() {
    let plan = case_one_plan();
    let uuv = Uuv::default();
    let u_max = uuv.thrusters().u_max();
    let settings = |on| NmpcSettings {
        horizon: 100,
        adjoint_iterations_min_horizon: min_horizon_everywhere(on),
        ..Default::default()
    };
    let mut with = Nmpc::new(settings(true), uuv.clone()).unwrap();
    let mut without = Nmpc::new(settings(false), uuv.clone()).unwrap();
    let t0 = 2.0;
    let mut x = off_reference(&plan, t0);
    let mut u = Thrust::zeros();
    let (mut adjoint, mut du, mut dcost) = (0, Vec::new(), 0.0_f64);
    for tick in 0..60 {
        let t = t0 + 0.01 * tick as f64;
        for nm in [&mut with, &mut without] {
            nm.sample_references(t, |s| plan.reference(s));
        }
        let shift = usize::from(tick > 0);
        let a = with.solve(&x, &u, shift).unwrap();
        let b = without.solve(&x, &u, shift).unwrap();
        assert!(a.converged && b.converged, "tick {tick}: {a:?} {b:?}");
        assert_eq!(b.adjoint_iterations, 0);
        // No more iterations for keeping the Jacobians: their error is the
        // last step's size, about 1e-3 of the first's.
        assert!(a.iterations <= b.iterations, "tick {tick}: {a:?} {b:?}");
        adjoint += a.adjoint_iterations;
        let (ua, ub) = (with.planned_thrust()[0], without.planned_thrust()[0]);
        du.push((ua - ub).amax() / u_max);
        dcost = dcost.max((a.cost - b.cost).abs() / b.cost);
        u = ub;
        x = uuv.rk4(&x, &u, &Default::default(), 0.01);
    }
    du.sort_by(f64::total_cmp);
    eprintln!(
        "{adjoint} adjoint iterations; u0 difference / u_max median {:.1e} max {:.1e}; cost {dcost:.1e}",
        du[du.len() / 2],
        du[du.len() - 1]
    );
    assert!(adjoint >= 50, "{adjoint} adjoint iterations");
    // Measured: median 1.9e-10, max 5.2e-10. Without the gradient correction
    // (the kept Jacobians alone) the answer moves by 2.1e-7 (median) and
    // 3.8e-7 (max), as stopping after the second iteration does: 1e-8 sits
    // 20x from both.
    assert!(du[du.len() - 1] < 1e-8);
    assert!(dcost < 1e-9, "cost differs by {dcost:.1e} (relative)");
}
