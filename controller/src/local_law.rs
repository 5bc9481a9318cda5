//! The dual-mode local law of SPEC §5 (paper Section 3.4), applied instead of a
//! solve while `V(e) = ||e||_P^2 <= eps^2`.
//!
//! The paper gives `U = K e` with `K = [5e3, 5e3, 5e3, 1e2]` per DOF; SPEC reads it
//! as a PD law in tau space on body-frame errors:
//!
//! `tau = Kp [R(psi)^T (p_d - p); wrap(psi_d - psi)] + Kd (nu_d - nu) [+ C(nu_d) nu_d + D(nu_d) nu_d]`
//!
//! allocated with the saturation-aware allocation of SPEC §3. The position error
//! is rotated into the body frame because tau acts there; the velocities already
//! are body-frame quantities. (`nu_d` is expressed in the reference's body frame;
//! inside the terminal set the heading error is below 1e-3 rad, so the two frames
//! agree to that order.)

use crate::error::{self, ConfigError};
use crate::frames::{ned_to_body, wrap_angle};
use crate::model::{State, Uuv, PSI, R, U, V, W, X, Y, Z};
use crate::thrusters::{Command, Wrench};
use nalgebra::{Vector3, Vector4};
use serde::{Deserialize, Serialize};

/// Gains of the local law (diagonal, per DOF `[surge, sway, heave, yaw]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocalLawSettings {
    /// Pose gain Kp on the body-frame position error and the heading error, N/m and
    /// N m/rad (default the paper's K = `[5e3, 5e3, 5e3, 1e2]`); each > 0.
    pub kp: [f64; 4],
    /// Velocity gain Kd on `nu_d - nu`, N s/m and N m s/rad (default
    /// `[2400, 3400, 3200, 110]`); each > 0. The default is `2 sqrt(Kp M)` rounded
    /// (M the model's inertia with added mass, `[283.6, 593.2, 499, 29]`): each DOF,
    /// as `M e'' + Kd e' + Kp e = 0`, is then critically damped, with natural
    /// frequencies of 4.2, 2.9, 3.2 and 1.9 rad/s, so the error neither overshoots
    /// (the law runs next to the dock) nor rings against the 100 Hz sampling. The
    /// hydrodynamic damping adds a little more.
    pub kd: [f64; 4],
    /// Velocity-dependent feed-forward (default `measured`, see [`FeedForward`]): `off`, `reference`
    /// (`C(nu_d) nu_d + D(nu_d) nu_d`) or `measured` (`C(nu) nu + D(nu) nu`). The dock
    /// moves at 0.5 m/s; without a feed-forward a pure PD law can only produce the
    /// 74 N of surge drag from a steady error, about 1.5 cm with Kp = 5e3 N/m.
    pub feed_forward: FeedForward,
}

/// Which velocity the local law's `C(nu) nu + D(nu) nu` feed-forward is evaluated at.
///
/// `reference` holds the reference speed with zero steady error but leaves the
/// sway-yaw coupling of the plant in the loop: the Munk moment `(M22 - M11) u v`
/// (155 N m per m/s of sway at u = 0.5 m/s) against the paper's weak yaw gain
/// (1e2 N m/rad) gives a slow closed-loop mode (rate 0.135 1/s at 0.5 m/s, linearised)
/// and an unstable one above about 0.8 m/s of reference surge. `measured` cancels the
/// coupling with the measured velocity (the state is read every tick in local mode),
/// which leaves per-DOF PD loops stable at any speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeedForward {
    Off,
    Reference,
    Measured,
}

impl Default for LocalLawSettings {
    fn default() -> Self {
        Self {
            kp: [5e3, 5e3, 5e3, 1e2],
            kd: [2.4e3, 3.4e3, 3.2e3, 1.1e2],
            feed_forward: FeedForward::Measured,
        }
    }
}

impl LocalLawSettings {
    pub fn validate(&self) -> Result<(), ConfigError> {
        error::all_positive("kp", &self.kp, error::MAX_GAIN)?;
        error::all_positive("kd", &self.kd, error::MAX_GAIN)
    }
}

/// The local law with the model it compensates. No allocation per call.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalLaw {
    settings: LocalLawSettings,
    uuv: Uuv,
    kp: Vector4<f64>,
    kd: Vector4<f64>,
}

impl LocalLaw {
    pub fn new(settings: LocalLawSettings, uuv: Uuv) -> Result<Self, ConfigError> {
        settings.validate()?;
        Ok(Self {
            kp: Vector4::from(settings.kp),
            kd: Vector4::from(settings.kd),
            settings,
            uuv,
        })
    }

    pub fn settings(&self) -> &LocalLawSettings {
        &self.settings
    }

    /// The wrench the law asks for at state `x` and reference `x_d`.
    pub fn tau(&self, x: &State, x_d: &State) -> Wrench {
        let e_ned = Vector3::new(x_d[X] - x[X], x_d[Y] - x[Y], x_d[Z] - x[Z]);
        let e_b = ned_to_body(x[PSI], &e_ned);
        let e_pose = Vector4::new(e_b[0], e_b[1], e_b[2], wrap_angle(x_d[PSI] - x[PSI]));
        let e_nu = Vector4::new(x_d[U] - x[U], x_d[V] - x[V], x_d[W] - x[W], x_d[R] - x[R]);
        let pd = self.kp.component_mul(&e_pose) + self.kd.component_mul(&e_nu);
        match self.settings.feed_forward {
            FeedForward::Off => pd,
            FeedForward::Reference => {
                pd + self.uuv.coriolis_damping(&[x_d[U], x_d[V], x_d[W], x_d[R]])
            }
            FeedForward::Measured => pd + self.uuv.coriolis_damping(&[x[U], x[V], x[W], x[R]]),
        }
    }

    /// The wrench of [`LocalLaw::tau`] and its saturation-aware allocation.
    pub fn command(&self, x: &State, x_d: &State) -> Command {
        self.uuv.thrusters().command(self.tau(x, x_d))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const H: f64 = 0.01;
    const SPEED: f64 = 0.5;
    const HEADING: f64 = PI / 3.0;

    /// The dock of SPEC §9: straight at `speed` (0.5 m/s there), heading pi/3,
    /// constant depth.
    fn dock(t: f64, speed: f64) -> State {
        let (s, c) = HEADING.sin_cos();
        State::from_column_slice(&[
            8.0 + speed * c * t,
            4.0 + speed * s * t,
            3.0,
            HEADING,
            speed,
            0.0,
            0.0,
            0.0,
        ])
    }

    /// Closed loop on the nominal model from a small error 2 cm behind the dock;
    /// returns the initial and per-second error norms and the peak thrust.
    fn run(settings: LocalLawSettings, speed: f64, seconds: usize) -> (f64, Vec<f64>, f64) {
        let uuv = Uuv::default();
        let law = LocalLaw::new(settings, uuv.clone()).unwrap();
        let (s, c) = HEADING.sin_cos();
        let offset = State::from_column_slice(&[
            -0.02 * c + 0.01 * s,
            -0.02 * s - 0.01 * c,
            0.02,
            0.01,
            -0.02,
            0.02,
            -0.02,
            0.01,
        ]);
        let mut x = dock(0.0, speed) + offset;
        let err = |x: &State, t: f64| {
            let mut e = dock(t, speed) - x;
            e[PSI] = wrap_angle(e[PSI]);
            e.norm()
        };
        let e0 = err(&x, 0.0);
        let mut per_second = Vec::new();
        let mut peak = 0.0_f64;
        for k in 0..seconds * 100 {
            let t = k as f64 * H;
            let cmd = law.command(&x, &dock(t, speed));
            peak = peak.max(cmd.thrust.amax());
            x = uuv.rk4(&x, &cmd.thrust, &Wrench::zeros(), H);
            if (k + 1) % 100 == 0 {
                per_second.push(err(&x, t + H));
            }
        }
        (e0, per_second, peak)
    }

    #[test]
    fn converges_behind_a_moving_dock() {
        let (e0, e, peak) = run(LocalLawSettings::default(), SPEED, 20);
        assert!(peak <= 500.0 + 1e-9);
        // 10x smaller within 10 s (the default measured feed-forward gives far
        // more; the reference one about 90x, limited by its slow sway-yaw mode).
        assert!(e[9] < 0.1 * e0, "error {} after 10 s from {e0}", e[9]);
        // No drag-holding offset (1.5 cm without the feed-forward).
        assert!(e[19] < 1e-3, "error {:?}", e);
    }

    #[test]
    fn measured_feed_forward_removes_the_slow_and_unstable_modes() {
        let measured = LocalLawSettings {
            feed_forward: FeedForward::Measured,
            ..Default::default()
        };
        let (e0, e, peak) = run(measured.clone(), SPEED, 20);
        assert!(peak <= 500.0 + 1e-9);
        assert!(e[9] < 1e-4 * e0, "measured at 0.5 m/s: {e:?}");
        // At 1.5 m/s the reference feed-forward loop is unstable (linearised growth
        // rate 1.5 1/s); the measured one converges as at 0.5 m/s.
        let reference = LocalLawSettings {
            feed_forward: FeedForward::Reference,
            ..Default::default()
        };
        let (e0, e, _) = run(reference, 1.5, 5);
        assert!(
            e[4] > 10.0 * e0,
            "reference at 1.5 m/s did not diverge: {e:?}"
        );
        let (e0, e, peak) = run(measured, 1.5, 10);
        assert!(peak <= 500.0 + 1e-9);
        assert!(e[9] < 1e-4 * e0, "measured at 1.5 m/s: {e:?}");
    }

    #[test]
    fn without_feed_forward_drag_needs_a_steady_error() {
        let settings = LocalLawSettings {
            feed_forward: FeedForward::Off,
            ..Default::default()
        };
        let (_, e, _) = run(settings, SPEED, 20);
        // Kp e_x = Xu u + X|u|u u^2 = 73.8 N at 0.5 m/s, so e_x = 1.48 cm.
        let expect = (26.9 * SPEED + 241.3 * SPEED * SPEED) / 5e3;
        assert!(
            (e[19] - expect).abs() < 0.05 * expect,
            "{} vs {expect}",
            e[19]
        );
    }

    #[test]
    fn default_kd_is_critically_damped() {
        let s = LocalLawSettings::default();
        let m = Uuv::default().inertia();
        for (i, mi) in m.iter().enumerate() {
            let zeta = s.kd[i] / (2.0 * (s.kp[i] * mi).sqrt());
            assert!((zeta - 1.0).abs() < 0.03, "DOF {i}: damping ratio {zeta}");
        }
    }

    #[test]
    fn heading_wrap_gives_same_tau() {
        let law = LocalLaw::new(LocalLawSettings::default(), Uuv::default()).unwrap();
        let x = State::from_column_slice(&[1.0, 2.0, 0.5, 3.13, 0.4, 0.1, 0.0, 0.05]);
        let x_d = State::from_column_slice(&[1.01, 1.99, 0.51, -3.13, 0.5, 0.0, 0.0, 0.03]);
        let base = law.tau(&x, &x_d);
        for (dk, dk_d) in [(1.0, 0.0), (0.0, -1.0), (4.0, 2.0)] {
            let mut xw = x;
            let mut x_dw = x_d;
            xw[PSI] += 2.0 * PI * dk;
            x_dw[PSI] += 2.0 * PI * dk_d;
            let t = law.tau(&xw, &x_dw);
            assert!((t - base).amax() < 1e-9 * base.amax(), "{t:?} vs {base:?}");
        }
        // Short way round: 3.13 to -3.13 is +0.023 rad, so a small yaw moment
        // (Kp 1e2: about 2.3 N m plus the rate terms), not the unwrapped -6.26 rad.
        assert!(base[3].abs() < 20.0, "yaw moment {}", base[3]);
    }

    #[test]
    fn position_error_is_taken_in_the_body_frame() {
        let law = LocalLaw::new(
            LocalLawSettings {
                feed_forward: FeedForward::Off,
                ..Default::default()
            },
            Uuv::default(),
        )
        .unwrap();
        // Heading east; the reference 1 cm further east is 1 cm ahead (surge).
        let x = State::from_column_slice(&[0.0, 0.0, 0.0, PI / 2.0, 0.0, 0.0, 0.0, 0.0]);
        let mut x_d = x;
        x_d[Y] += 0.01;
        let tau = law.tau(&x, &x_d);
        assert!(
            (tau - Wrench::new(50.0, 0.0, 0.0, 0.0)).amax() < 1e-9,
            "{tau:?}"
        );
        let cmd = law.command(&x, &x_d);
        assert!((law.uuv.thrusters().wrench(&cmd.thrust) - tau).amax() < 1e-9);
    }

    #[test]
    fn invalid_gains_name_field() {
        let s = LocalLawSettings {
            kp: [5e3, -1.0, 5e3, 1e2],
            ..Default::default()
        };
        assert_eq!(LocalLaw::new(s, Uuv::default()).unwrap_err().field, "kp[1]");
        let e = serde_json::from_str::<LocalLawSettings>(r#"{"feedforward": "off"}"#).unwrap_err();
        assert!(e.to_string().contains("feedforward"));
        let s: LocalLawSettings = serde_json::from_str(r#"{"feed_forward": "measured"}"#).unwrap();
        assert_eq!(s.feed_forward, FeedForward::Measured);
    }
}
