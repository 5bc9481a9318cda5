//! Helpers of the tests that step the packed controller FMU: its outputs as
//! bits, and the scenario's closed loop with the in-process plant around it.

use crate::common::{controller_of, hov_at};
use controller::scenario::Scenario;
use controller::{State, Thrust, Uuv};
use fmi2::types::Status;
use fmu_tests::cosim::{HOV, THRUST, UUV};
use fmu_tests::Instance;

/// The Real outputs after the thrust ([`THRUST`]): the wrench and the reference.
pub const TAU_REF: [&str; 12] = [
    "tau.X", "tau.Y", "tau.Z", "tau.N", "ref.x", "ref.y", "ref.z", "ref.psi", "ref.u", "ref.v",
    "ref.w", "ref.r",
];

/// Every Real output: the thrust, then [`TAU_REF`].
pub fn reals_out() -> Vec<&'static str> {
    THRUST.iter().chain(&TAU_REF).copied().collect()
}

pub const COUNTERS: [&str; 6] = [
    "solves",
    "transmissions",
    "solverFailures",
    "rejectedSamples",
    "guard.frozenSamples",
    "guard.gatedSamples",
];

pub fn controller(name: &str, s: &Scenario) -> Instance {
    controller_of(name, s, |_| {})
}

/// Every output, as bits (Reals, then counters, then `triggered`).
pub fn outputs(c: &Instance) -> Vec<u64> {
    let (s1, r) = c.get(&reals_out());
    let (s2, i) = c.get_int(&COUNTERS);
    let (s3, b) = c.get_bool(&["triggered", "localMode"]);
    assert_eq!((s1, s2, s3), (Status::Ok, Status::Ok, Status::Ok));
    r.iter()
        .map(|v| v.to_bits())
        .chain(i.iter().map(|&v| v as u64))
        .chain(b.iter().map(|&v| v as u64))
        .collect()
}

pub fn thrust_of(c: &Instance) -> Thrust {
    Thrust::from_column_slice(&c.get(&THRUST).1)
}

/// The scenario's closed loop with the in-process plant, the controller being an FMU.
pub struct Loop {
    s: Scenario,
    plant: Uuv,
    pub x: State,
    pub k: usize,
}

impl Loop {
    pub fn new(case: u8) -> Self {
        let s = Scenario::case(case).unwrap();
        Self {
            plant: s.controller.uuv().unwrap(),
            x: State::from(s.uuv0),
            s,
            k: 0,
        }
    }

    pub fn t(&self) -> f64 {
        self.k as f64 * self.s.dt()
    }

    /// One 0.01 s step: inputs (as `edit` changes them) in, thrust out, plant on.
    pub fn step_with(
        &mut self,
        c: &Instance,
        edit: impl Fn(&mut [f64; 8], &mut [f64; 6]),
    ) -> (Status, Vec<u64>) {
        let mut x: [f64; 8] = self.x.into();
        let mut hov = hov_at(&self.s, self.t());
        edit(&mut x, &mut hov);
        assert_eq!(c.set(&UUV, &x), Status::Ok);
        assert_eq!(c.set(&HOV, &hov), Status::Ok);
        let st = c.step(self.t(), self.s.dt());
        let out = outputs(c);
        let u = thrust_of(c);
        self.x = self
            .plant
            .rk4(&self.x, &u, &self.s.disturbance(&self.x), self.s.dt());
        self.k += 1;
        (st, out)
    }

    pub fn step(&mut self, c: &Instance) -> Vec<u64> {
        let (st, out) = self.step_with(c, |_, _| {});
        assert_eq!(st, Status::Ok, "{:?}", c.take_log());
        out
    }

    pub fn run(&mut self, c: &Instance, n: usize) -> Vec<u64> {
        (0..n).flat_map(|_| self.step(c)).collect()
    }
}
