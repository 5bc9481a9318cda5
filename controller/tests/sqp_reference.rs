//! The SQP's converged cost against a fine-tolerance solve of the same NLP at 50
//! random states near the Case I trajectory (issue #3).

use controller::nmpc::{Nmpc, NmpcSettings};
use controller::planner::{DockMotion, DockingPlan, PlannerSettings};
use controller::{State, Thrust, Uuv};

fn rng(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn converged_cost_matches_a_fine_solve() {
    let plan = DockingPlan::plan(
        &PlannerSettings::default(),
        &State::zeros(),
        &DockMotion::default(),
    )
    .unwrap();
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
            for (j, r) in nm.references_mut().iter_mut().enumerate() {
                *r = plan.reference(t + 0.01 * j as f64);
            }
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
