//! The backstepping baseline of SPEC §8 (paper eq. 28, after Fossen):
//!
//! `tau = M nudot_r + C(nu_r) nu_r + D(nu_r) nu_r - J^T Kp eta~ - J^T Kd s`
//!
//! with `eta = [x, y, z, psi]`, `nu = [u, v, w, r]`, `J = J(psi)` (the yaw rotation
//! on x, y, z and 1 on psi), `eta~ = eta - eta_d` (heading wrapped),
//! `etadot_r = etadot_d - Lambda eta~`, `nu_r = J^T etadot_r`, `s = etadot - etadot_r`
//! and `nudot_r = d/dt (J^T etadot_r)`, taken analytically from the reference and
//! its derivative (no numerical differentiation), including the `Jdot` terms.
//! The tau is then allocated with the saturation-aware allocation of SPEC §3.

use crate::error::{self, ConfigError};
use crate::frames::wrap_angle;
use crate::model::{State, Uuv, PSI, R, U, V, W, X, Y, Z};
use crate::thrusters::{Command, Wrench};
use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Serialize};

/// Gains of the backstepping controller (diagonal, per DOF `[x, y, z, psi]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BscSettings {
    /// Pose gain Kp, N/m (x, y, z) and N m/rad (psi) (default 1e3 each); > 0.
    pub kp: [f64; 4],
    /// Velocity-error gain Kd on `s`, N s/m and N m s/rad (default 1e3 each); > 0.
    pub kd: [f64; 4],
    /// Error-convergence rate Lambda of `etadot_r`, 1/s (default 1 each); > 0.
    pub lambda: [f64; 4],
}

impl Default for BscSettings {
    fn default() -> Self {
        Self {
            kp: [1e3; 4],
            kd: [1e3; 4],
            lambda: [1.0; 4],
        }
    }
}

impl BscSettings {
    pub fn validate(&self) -> Result<(), ConfigError> {
        error::all_positive("kp", &self.kp, error::MAX_GAIN)?;
        error::all_positive("kd", &self.kd, error::MAX_GAIN)?;
        error::all_positive("lambda", &self.lambda, error::MAX_GAIN)
    }
}

/// `J(psi)`: body velocities `nu` to NED pose rates `etadot`.
fn jacobian(psi: f64) -> Matrix4<f64> {
    let (s, c) = psi.sin_cos();
    Matrix4::new(
        c, -s, 0.0, 0.0, //
        s, c, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    )
}

/// `S v` with `S` the yaw skew matrix, so that `d/dt J(psi) = r J(psi) S`.
fn skew(v: &Vector4<f64>) -> Vector4<f64> {
    Vector4::new(-v[1], v[0], 0.0, 0.0)
}

fn pose(x: &State) -> Vector4<f64> {
    Vector4::new(x[X], x[Y], x[Z], x[PSI])
}

fn velocity(x: &State) -> Vector4<f64> {
    Vector4::new(x[U], x[V], x[W], x[R])
}

/// The backstepping controller; holds the model it compensates. No allocation per call.
#[derive(Debug, Clone, PartialEq)]
pub struct Bsc {
    settings: BscSettings,
    uuv: Uuv,
    kp: Vector4<f64>,
    kd: Vector4<f64>,
    lambda: Vector4<f64>,
    m: Vector4<f64>,
}

impl Bsc {
    pub fn new(settings: BscSettings, uuv: Uuv) -> Result<Self, ConfigError> {
        settings.validate()?;
        Ok(Self {
            kp: Vector4::from(settings.kp),
            kd: Vector4::from(settings.kd),
            lambda: Vector4::from(settings.lambda),
            m: Vector4::from(uuv.inertia()),
            settings,
            uuv,
        })
    }

    pub fn settings(&self) -> &BscSettings {
        &self.settings
    }

    /// The wrench eq. 28 asks for at state `x`, for the reference `x_d` and its time
    /// derivative `xdot_d` (both as planned, SPEC §4).
    pub fn tau(&self, x: &State, x_d: &State, xdot_d: &State) -> Wrench {
        let j = jacobian(x[PSI]);
        let jt = j.transpose();
        let nu = velocity(x);
        let nu_d = velocity(x_d);
        let nudot_d = velocity(xdot_d);

        let mut eta_t = pose(x) - pose(x_d);
        eta_t[3] = wrap_angle(eta_t[3]);

        // Reference rates from the body-frame reference velocity (eq. 17), and their
        // derivative: d/dt (J(psi_d) nu_d) = J(psi_d) (r_d S nu_d + nudot_d).
        let j_d = jacobian(x_d[PSI]);
        let etadot_d = j_d * nu_d;
        let etaddot_d = j_d * (skew(&nu_d) * x_d[R] + nudot_d);

        let etadot = j * nu;
        let etadot_r = etadot_d - self.lambda.component_mul(&eta_t);
        let etaddot_r = etaddot_d - self.lambda.component_mul(&(etadot - etadot_d));
        let nu_r = jt * etadot_r;
        // d/dt J^T = (r J S)^T = -r S J^T, so d/dt (J^T etadot_r) = J^T etaddot_r - r S nu_r.
        let nudot_r = jt * etaddot_r - skew(&nu_r) * x[R];
        let s = etadot - etadot_r;

        let cd = self
            .uuv
            .coriolis_damping(&[nu_r[0], nu_r[1], nu_r[2], nu_r[3]]);
        self.m.component_mul(&nudot_r) + cd
            - jt * (self.kp.component_mul(&eta_t) + self.kd.component_mul(&s))
    }

    /// The wrench of [`Bsc::tau`] and its saturation-aware allocation.
    pub fn command(&self, x: &State, x_d: &State, xdot_d: &State) -> Command {
        self.uuv.thrusters().command(self.tau(x, x_d, xdot_d))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const H: f64 = 0.01;

    /// A circle of radius 10 m at 0.5 m/s, heading tangent, with a slow heave
    /// oscillation: every channel of the reference moves. Returns (X_d, dX_d/dt).
    fn circle(t: f64) -> (State, State) {
        let (rc, om) = (10.0, 0.05);
        let psi = om * t;
        let (s, c) = psi.sin_cos();
        let (sz, cz) = (0.2 * t).sin_cos();
        let x_d = State::from_column_slice(&[
            rc * s,
            rc * (1.0 - c),
            2.0 + 0.5 * sz,
            psi,
            rc * om,
            0.0,
            0.1 * cz,
            om,
        ]);
        let xdot_d = State::from_column_slice(&[
            rc * om * c,
            rc * om * s,
            0.1 * cz,
            om,
            0.0,
            0.0,
            -0.02 * sz,
            0.0,
        ]);
        (x_d, xdot_d)
    }

    #[test]
    fn tracks_a_circle_on_the_nominal_model() {
        let uuv = Uuv::default();
        let bsc = Bsc::new(BscSettings::default(), uuv.clone()).unwrap();
        let (x_d0, _) = circle(0.0);
        let mut x = x_d0 + State::from_column_slice(&[0.3, -0.2, 0.1, 0.1, 0.0, 0.0, 0.0, 0.0]);
        let zero = Wrench::zeros();
        let mut worst_late = 0.0_f64;
        for k in 0..3000 {
            let t = k as f64 * H;
            let (x_d, xdot_d) = circle(t);
            let cmd = bsc.command(&x, &x_d, &xdot_d);
            assert!(cmd.thrust.amax() <= 500.0 + 1e-9);
            if t >= 25.0 {
                let e = (pose(&x) - pose(&x_d)).fixed_rows::<3>(0).norm();
                worst_late = worst_late.max(e);
            }
            x = uuv.rk4(&x, &cmd.thrust, &zero, H);
        }
        // Lambda = 1/s: the 0.37 m initial error decays like e^-t, far below 1 mm
        // after 25 s; a wrong feed-forward or Jdot term leaves a steady offset.
        assert!(
            worst_late < 1e-3,
            "position error {worst_late} m after 25 s"
        );
    }

    #[test]
    fn zero_error_reproduces_feed_forward() {
        // A reference produced by the model itself under a smooth tau(t).
        let uuv = Uuv::default();
        let bsc = Bsc::new(BscSettings::default(), uuv.clone()).unwrap();
        let tau_ff = |t: f64| {
            Wrench::new(
                150.0 + 80.0 * (0.7 * t).sin(),
                60.0 * (0.4 * t).cos(),
                -40.0 + 30.0 * (0.9 * t).sin(),
                10.0 * (0.5 * t).sin(),
            )
        };
        let mut x_d = State::from_column_slice(&[1.0, -2.0, 3.0, 2.5, 0.2, 0.1, -0.05, 0.02]);
        for k in 0..500 {
            let t = k as f64 * H;
            let tau = tau_ff(t);
            let xdot_d = uuv.f_tau(&x_d, &tau);
            let got = bsc.tau(&x_d, &x_d, &xdot_d);
            assert!(
                (got - tau).amax() < 1e-9 * tau.amax(),
                "t {t}: {got:?} vs {tau:?}"
            );
            x_d = uuv.rk4_tau(&x_d, &tau, H);
        }
    }

    #[test]
    fn thrust_stays_within_bounds() {
        let bsc = Bsc::new(BscSettings::default(), Uuv::default()).unwrap();
        let mut seed = 17u64;
        let mut rnd = |scale: f64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            ((seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * scale
        };
        for _ in 0..1000 {
            let x = State::from_fn(|i, _| rnd([20.0, 20.0, 10.0, 4.0, 2.5, 2.0, 2.0, 1.0][i]));
            let x_d = State::from_fn(|i, _| rnd([20.0, 20.0, 10.0, 4.0, 2.0, 1.0, 1.0, 0.5][i]));
            let xdot_d = State::from_fn(|_, _| rnd(1.0));
            let cmd = bsc.command(&x, &x_d, &xdot_d);
            assert!(cmd.thrust.amax() <= 500.0 + 1e-9);
            assert!(cmd.tau.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn heading_wrap_gives_same_tau() {
        let bsc = Bsc::new(BscSettings::default(), Uuv::default()).unwrap();
        let x = State::from_column_slice(&[1.0, 2.0, 0.5, 3.1, 0.4, 0.1, 0.0, 0.05]);
        let x_d = State::from_column_slice(&[1.2, 1.9, 0.6, -3.1, 0.5, 0.0, 0.0, 0.03]);
        let xdot_d = State::from_column_slice(&[0.0, 0.0, 0.0, 0.03, 0.01, 0.0, 0.0, 0.0]);
        let base = bsc.tau(&x, &x_d, &xdot_d);
        for (dk, dk_d) in [(1.0, 0.0), (0.0, 1.0), (-3.0, 2.0)] {
            let mut xw = x;
            let mut x_dw = x_d;
            xw[PSI] += 2.0 * PI * dk;
            x_dw[PSI] += 2.0 * PI * dk_d;
            let t = bsc.tau(&xw, &x_dw, &xdot_d);
            assert!((t - base).amax() < 1e-9 * base.amax(), "{t:?} vs {base:?}");
        }
        // The heading error is the short way round: 3.1 vs -3.1 is 0.083 rad, so
        // the yaw moment is modest, not the 6.2 rad unwrapped difference.
        assert!(base[3].abs() < 300.0, "yaw moment {}", base[3]);
    }

    #[test]
    fn invalid_gains_name_field() {
        let s = BscSettings {
            kd: [1e3, 1e3, 0.0, 1e3],
            ..Default::default()
        };
        assert_eq!(Bsc::new(s, Uuv::default()).unwrap_err().field, "kd[2]");
        let s = BscSettings {
            lambda: [1.0, f64::NAN, 1.0, 1.0],
            ..Default::default()
        };
        assert_eq!(s.validate().unwrap_err().field, "lambda[1]");
    }
}
