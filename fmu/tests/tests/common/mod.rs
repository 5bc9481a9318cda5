//! Helpers shared by the integration tests that drive the packed controller FMU
//! against the Rust scenarios.

use controller::scenario::Scenario;
use fmi2::types::Status;
use fmu_tests::cosim::{HOV, UUV};
use fmu_tests::{Fmu, Instance};

/// The controller's `hov.*` inputs at `t`: the scenario's dock pose and speeds.
pub fn hov_at(s: &Scenario, t: f64) -> [f64; 6] {
    let d = s.dock_state(t);
    [d.pose[0], d.pose[1], d.pose[2], d.pose[3], d.u, d.v]
}

/// A controller instance initialized with `x0` and the scenario's dock at t = 0;
/// `configure` sets parameters in InitializationMode. Returns exitInit's status.
pub fn try_controller(
    name: &str,
    s: &Scenario,
    x0: &[f64; 8],
    configure: impl Fn(&Instance),
) -> (Instance, Status) {
    let c = Instance::new(Fmu::controller(), name);
    assert_eq!(c.setup(0.0), Status::Ok);
    assert_eq!(c.enter_init(), Status::Ok);
    assert_eq!(c.set(&UUV, x0), Status::Ok);
    assert_eq!(c.set(&HOV, &hov_at(s, 0.0)), Status::Ok);
    configure(&c);
    let st = c.exit_init();
    (c, st)
}

/// [`try_controller`] from the scenario's start, asserted to initialize.
pub fn controller_of(name: &str, s: &Scenario, configure: impl Fn(&Instance)) -> Instance {
    let (c, st) = try_controller(name, s, &s.uuv0, configure);
    assert_eq!(st, Status::Ok, "{:?}", c.take_log());
    c
}
