//! The two packed FMUs in closed loop, Gauss-Seidel at h = 0.01 s, as a master
//! would run them: plant state -> controller inputs, controller thrust -> plant.
//! The HOV moves in a straight line from the controller's default dock start
//! (`hov.*` start values) at its surge and sway speed, as `DockMotion` does; an
//! optional constant NED current acts on the plant. Used by the valgrind run
//! (`fmi-fuzz`) and the soak test.

use crate::{Fmu, Instance};
use fmi2::types::Status;
use std::cell::Cell;

/// SPEC §10 variable names, written once for the harness and its tests.
pub const UUV: [&str; 8] = [
    "uuv.x", "uuv.y", "uuv.z", "uuv.psi", "uuv.u", "uuv.v", "uuv.w", "uuv.r",
];
/// SPEC §10 variable names, written once for the harness and its tests.
pub const HOV: [&str; 6] = ["hov.x", "hov.y", "hov.z", "hov.psi", "hov.u", "hov.v"];
/// SPEC §10 variable names, written once for the harness and its tests.
pub const THRUST: [&str; 6] = [
    "thrust[1]",
    "thrust[2]",
    "thrust[3]",
    "thrust[4]",
    "thrust[5]",
    "thrust[6]",
];
/// SPEC §10 variable names, written once for the harness and its tests.
pub const PLANT_STATE: [&str; 8] = ["x", "y", "z", "psi", "u", "v", "w", "r"];
/// SPEC §10 variable names, written once for the harness and its tests.
pub const DIST: [&str; 4] = ["dist.X", "dist.Y", "dist.Z", "dist.N"];
/// The plant's inputs in order: [`THRUST`], then [`DIST`].
pub const PLANT_IN: [&str; 10] = [
    THRUST[0], THRUST[1], THRUST[2], THRUST[3], THRUST[4], THRUST[5], DIST[0], DIST[1], DIST[2],
    DIST[3],
];
/// The plant's initial-state parameters, in [`PLANT_STATE`]'s order.
pub const PLANT_INIT: [&str; 8] = [
    "init.x", "init.y", "init.z", "init.psi", "init.u", "init.v", "init.w", "init.r",
];

pub struct Cosim {
    pub controller: Instance,
    pub plant: Instance,
    hov0: [f64; 6],
    dist: [f64; 4],
    k: Cell<u64>,
    pub dt: f64,
}

fn ok(what: &str, st: Status, inst: &Instance) -> Result<(), String> {
    if matches!(st, Status::Ok) {
        Ok(())
    } else {
        Err(format!("{what}: {st:?}: {:?}", inst.take_log()))
    }
}

impl Cosim {
    /// Case I conditions (no current).
    pub fn new() -> Self {
        Self::with_current([0.0; 4]).expect("closed loop initializes")
    }

    /// With a constant NED disturbance `[X, Y, Z, N]` on the plant.
    pub fn with_current(dist: [f64; 4]) -> Result<Self, String> {
        Self::with_setup(dist, |_| Ok(()))
    }

    /// As [`Cosim::with_current`]; `configure` sets controller parameters in
    /// InitializationMode.
    pub fn with_setup(
        dist: [f64; 4],
        configure: impl Fn(&Instance) -> Result<(), String>,
    ) -> Result<Self, String> {
        let controller = Instance::new(Fmu::controller(), "cosim-controller");
        let plant = Instance::new(Fmu::plant(), "cosim-plant");
        for i in [&controller, &plant] {
            ok("setup", i.setup(0.0), i)?;
            ok("enter init", i.enter_init(), i)?;
        }
        let (st, hov) = controller.get(&HOV);
        ok("hov start values", st, &controller)?;
        let (st, x0) = plant.get(&PLANT_STATE);
        ok("plant start", st, &plant)?;
        ok("uuv inputs", controller.set(&UUV, &x0), &controller)?;
        configure(&controller)?;
        for i in [&controller, &plant] {
            ok("exit init", i.exit_init(), i)?;
        }
        Ok(Self {
            controller,
            plant,
            hov0: hov.try_into().map_err(|_| "six hov values")?,
            dist,
            k: Cell::new(0),
            dt: 0.01,
        })
    }

    pub fn t(&self) -> f64 {
        self.k.get() as f64 * self.dt
    }

    fn hov_at(&self, t: f64) -> [f64; 6] {
        let [x, y, z, psi, u, v] = self.hov0;
        let (s, c) = psi.sin_cos();
        [
            x + (u * c - v * s) * t,
            y + (u * s + v * c) * t,
            z,
            psi,
            u,
            v,
        ]
    }

    /// One communication step of both FMUs; returns the plant state it started
    /// from and the thrust commanded.
    pub fn step(&self) -> Result<([f64; 8], [f64; 6]), String> {
        let (c, p) = (&self.controller, &self.plant);
        let t = self.t();
        let (st, x) = p.get(&PLANT_STATE);
        ok("plant outputs", st, p)?;
        ok("uuv inputs", c.set(&UUV, &x), c)?;
        ok("hov inputs", c.set(&HOV, &self.hov_at(t)), c)?;
        ok("controller step", c.step(t, self.dt), c)?;
        let (st, u) = c.get(&THRUST);
        ok("thrust", st, c)?;
        ok("plant thrust", p.set(&THRUST, &u), p)?;
        ok("plant disturbance", p.set(&DIST, &self.dist), p)?;
        ok("plant step", p.step(t, self.dt), p)?;
        self.k.set(self.k.get() + 1);
        let x: [f64; 8] = x.try_into().map_err(|_| "eight states")?;
        let u: [f64; 6] = u.try_into().map_err(|_| "six thrusts")?;
        Ok((x, u))
    }

    /// The HOV's pose `[x, y, z, psi]` at the current time.
    pub fn hov_pose(&self) -> [f64; 4] {
        let h = self.hov_at(self.t());
        [h[0], h[1], h[2], h[3]]
    }
}

impl Default for Cosim {
    fn default() -> Self {
        Self::new()
    }
}
