use super::*;
use crate::frames::state_difference;
use crate::nmpc::MIN_HORIZON_ALWAYS;

/// A reference moving at constant body speed `speed` on heading `psi`
/// (a trajectory the nominal model can follow exactly with constant thrust).
fn straight_line(t: f64, speed: f64, psi: f64) -> State {
    let (s, c) = psi.sin_cos();
    State::from_column_slice(&[speed * t * c, speed * t * s, 0.5, psi, speed, 0.0, 0.0, 0.0])
}

fn closed_loop(settings: NmpcSettings, steps: usize, x0: State) -> (Nmpc, State, State) {
    let model = Uuv::default();
    let mut nmpc = Nmpc::new(settings.clone(), model.clone()).unwrap();
    let mut x = x0;
    let mut u = Thrust::zeros();
    for k in 0..steps {
        let t = k as f64 * settings.dt;
        nmpc.sample_references(t, |s| straight_line(s, 0.5, 0.7));
        nmpc.solve(&x, &u, 1).unwrap();
        u = nmpc.planned_thrust()[0];
        assert!(u.amax() <= 500.0);
        x = model.rk4(&x, &u, &Wrench::zeros(), settings.dt);
    }
    let t = steps as f64 * settings.dt;
    (nmpc, x, straight_line(t, 0.5, 0.7))
}

#[test]
fn tracks_a_straight_line_from_an_offset() {
    let mut x0 = straight_line(0.0, 0.5, 0.7);
    x0[0] += 0.05;
    x0[1] -= 0.05;
    x0[4] = 0.0;
    let (_, x, xd) = closed_loop(NmpcSettings::default(), 500, x0);
    let e = state_difference(&xd, &x);
    // 5 s after a 7 cm offset the exact-feedback NMPC has converged; 1 mm
    // would not be reached by a mis-signed gradient or a stale Jacobian.
    assert!(e.fixed_rows::<3>(0).norm() < 1e-3, "error {e:?}");
}

/// `solve_from_law` after the plan has run out (shift = N, the shifted
/// guess the held last thrust): a law that returns the optimum's own
/// thrusts is the cheaper guess, is taken, and ends the solve after one
/// iteration at the optimum's cost, called at the rollout's states and
/// the references stage by stage; a law that returns zero thrust is the
/// dearer guess, and the solve is bit for bit the plain one from the
/// shifted plan.
/// The law warm start's tests: on at every horizon, the straight line's
/// references sampled, and a start 5 cm off them, at rest in surge.
fn law_warm_start_case() -> (Nmpc, State) {
    let st = NmpcSettings {
        law_warm_start_min_horizon: MIN_HORIZON_ALWAYS,
        ..Default::default()
    };
    let mut nmpc = Nmpc::new(st, Uuv::default()).unwrap();
    nmpc.sample_references(0.0, |s| straight_line(s, 0.5, 0.7));
    let mut x0 = straight_line(0.0, 0.5, 0.7);
    x0[0] += 0.05;
    x0[4] = 0.0;
    (nmpc, x0)
}

/// Two solves of [`law_warm_start_case`] (a plan made, then run out: shift
/// = N), one through `solve_from_law` with `law`, one plain: a law the
/// guess rule refuses leaves the solve bit for bit the plain one.
fn assert_refused_law_gives_the_plain_solve(law: impl Fn(&State, &State) -> Thrust) {
    let (mut a, x0) = law_warm_start_case();
    let (mut b, _) = law_warm_start_case();
    let n = a.horizon();
    a.solve(&x0, &Thrust::zeros(), 0).unwrap();
    b.solve(&x0, &Thrust::zeros(), 0).unwrap();
    let ia = a.solve_from_law(&x0, &Thrust::zeros(), n, law).unwrap();
    let ib = b.solve(&x0, &Thrust::zeros(), n).unwrap();
    assert!(!ia.law_guess && !ia.reference_guess, "{ia:?}");
    assert_eq!((ia.cost, ia.iterations), (ib.cost, ib.iterations));
    assert_eq!(a.planned_thrust(), b.planned_thrust());
}

/// A law that asks for `on[k]` on the references' stage k (where `x` is
/// the reference itself) and for `off` anywhere else.
fn law_on_references<'a>(
    refs: &'a [State],
    on: &'a [Thrust],
    off: Thrust,
) -> impl Fn(&State, &State) -> Thrust + 'a {
    move |x, x_ref| match refs[..on.len()].iter().position(|r| r == x_ref) {
        Some(k) if x == x_ref => on[k],
        _ => off,
    }
}

#[test]
fn solve_from_law_takes_the_cheaper_guess() {
    let st = law_warm_start_case().0.settings().clone();
    let n = st.horizon;
    let model = Uuv::default();
    let solved = || {
        let (mut nmpc, x0) = law_warm_start_case();
        let info = nmpc.solve(&x0, &Thrust::zeros(), 0).unwrap();
        (nmpc, x0, info)
    };
    let (mut nmpc, x0, cold) = solved();
    assert!(cold.converged && cold.iterations >= 2, "{cold:?}");
    let optimum = nmpc.planned_thrust().to_vec();
    let refs = nmpc.refs.clone();
    // The law is called on the references (the third guess's price), then
    // stage by stage along its rollout: both get the optimum's thrust, so
    // the rollout is the optimum and the references' price is as dear, not
    // dearer: the law's rollout is taken.
    let calls = std::cell::RefCell::new(Vec::new());
    let warm = nmpc
        .solve_from_law(&x0, &Thrust::zeros(), n, |x, x_ref| {
            let mut calls = calls.borrow_mut();
            calls.push((*x, *x_ref));
            optimum[(calls.len() - 1) % n]
        })
        .unwrap();
    assert!(
        warm.law_guess && !warm.reference_guess && warm.converged && warm.iterations == 1,
        "{warm:?}"
    );
    // The same optimum: the cost to the SQP's own tolerance (kkt 1e-6 is the
    // relative cost change of a step). The thrusts are not compared: with
    // R = 1e-4 the cost is so flat in them that that one step moves a
    // saturated plan's wrench by up to 51 N (measured) at a cost change
    // under 1e-6.
    assert!(
        (warm.cost - cold.cost).abs() <= 1e-6 * cold.cost,
        "{warm:?} {cold:?}"
    );
    let calls = calls.into_inner();
    assert_eq!(calls.len(), 2 * n);
    let mut x = x0;
    for (k, (xk, rk)) in calls[..n].iter().enumerate() {
        assert_eq!((xk, rk), (&refs[k], &refs[k]), "reference stage {k}");
    }
    for (k, (xk, rk)) in calls[n..].iter().enumerate() {
        assert_eq!((xk, rk), (&x, &refs[k]), "stage {k}");
        x = model.rk4(&x, &optimum[k], &Wrench::zeros(), st.dt);
    }
    // Zero thrust is the dearer guess than the held last thrust here.
    assert_refused_law_gives_the_plain_solve(|_, _| Thrust::zeros());
}

/// A law that saturates away from the references but asks for the
/// optimum's thrust on them: its rollout is dearer than the references'
/// price, so the SQP starts on the references (states there, defects and
/// all, with the law's saturated thrust) and reaches the optimum of the
/// cold solve.
#[test]
fn solve_from_law_starts_on_the_references_where_those_are_cheapest() {
    let (mut nmpc, x0) = law_warm_start_case();
    let n = nmpc.horizon();
    let cold = nmpc.solve(&x0, &Thrust::zeros(), 0).unwrap();
    let optimum = nmpc.planned_thrust().to_vec();
    let refs = nmpc.refs.clone();
    let law = law_on_references(&refs, &optimum, Thrust::from_element(500.0));
    let warm = nmpc.solve_from_law(&x0, &Thrust::zeros(), n, law).unwrap();
    assert!(
        warm.reference_guess && !warm.law_guess && warm.converged,
        "{warm:?}"
    );
    // The same optimum to the SQP's tolerance (the test above says why the
    // cost and not the thrusts). Started on the references, the first
    // step has defects to close, so it takes more than one iteration.
    assert!(
        (warm.cost - cold.cost).abs() <= 1e-6 * cold.cost,
        "{warm:?} {cold:?}"
    );
    assert!(warm.iterations >= 2, "{warm:?}");
    // A law that is not finite off the references: neither its rollout nor
    // the references (which would start with its thrust) is taken.
    assert_refused_law_gives_the_plain_solve(law_on_references(
        &refs,
        &optimum,
        Thrust::from_element(f64::NAN),
    ));
}

#[test]
fn rti_tracks_too() {
    let settings = NmpcSettings {
        rti: true,
        ..Default::default()
    };
    let mut x0 = straight_line(0.0, 0.5, 0.7);
    x0[4] = 0.0;
    let (_, x, xd) = closed_loop(settings, 500, x0);
    let e = state_difference(&xd, &x);
    assert!(e.fixed_rows::<3>(0).norm() < 1e-3, "error {e:?}");
}
