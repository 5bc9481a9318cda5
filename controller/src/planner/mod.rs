//! Docking trajectory planner (SPEC §4, paper eqs. 12-17).
//!
//! The HOV's dock origin `O` moves at constant depth and heading
//! ([`DockMotion`]). For each DOF `mu` in `{x, y, z, psi}` the planner finds the
//! offset `Gamma_e` between the dock and the UUV's reference as `m` piecewise
//! Bezier curves of degree `n` on `[0, Td]` with minimum snap (`min_snap`),
//! and the reference pose is `Gamma_d = Gamma_m - Gamma_e`. For `t > Td`,
//! `Gamma_e = 0`: the reference rides with the dock.
//!
//! Heading convention: the dock heading is wrapped to (-pi, pi] and
//! `Gamma_e,psi(0) = wrap(psi_m - psi(0))`, so `psi_d` is continuous in time,
//! ends exactly on the dock heading and starts on the UUV heading modulo 2 pi
//! (heading errors are always wrapped, SPEC §1).
//!
//! [`DockingPlan::reference`] and [`DockingPlan::reference_derivative`] run in
//! the control loop: they evaluate stored control points on stack arrays and
//! never allocate.

pub mod bezier;
mod min_snap;

use crate::error::{self, ConfigError, Error};
use crate::frames::{wrap_angle, yaw_rotation};
use crate::model::{State, PSI, R, U, V, W, X, Y, Z};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Names of the planned DOFs, in order.
pub const DOF_NAMES: [&str; 4] = ["x", "y", "z", "psi"];
/// Largest number of segments accepted.
pub const MAX_SEGMENTS: usize = 50;
/// Smallest degree: C3 joints plus four boundary conditions at each end.
pub const MIN_DEGREE: usize = 7;

/// Motion of the HOV's dock origin `O`: constant depth, heading and body
/// velocity (SPEC §4). Defaults are SPEC §9's scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DockMotion {
    /// Pose `[x, y, z, psi]` of `O` at `t = 0`, NED m and rad (default `[8, 4, 3, pi/3]`);
    /// |x|, |y|, |z| <= 1e4, |psi| <= 100.
    pub pose0: [f64; 4],
    /// Body surge velocity of the HOV, m/s (default 0.5), in [-10, 10].
    pub u: f64,
    /// Body sway velocity of the HOV, m/s (default 0), in [-10, 10].
    pub v: f64,
}

impl Default for DockMotion {
    fn default() -> Self {
        Self {
            pose0: [8.0, 4.0, 3.0, std::f64::consts::FRAC_PI_3],
            u: 0.5,
            v: 0.0,
        }
    }
}

impl DockMotion {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bounds = [1e4, 1e4, 1e4, 100.0];
        for (i, (&p, &b)) in self.pose0.iter().zip(&bounds).enumerate() {
            error::in_range(&format!("pose0[{i}]"), p, -b, b)?;
        }
        error::in_range("u", self.u, -10.0, 10.0)?;
        error::in_range("v", self.v, -10.0, 10.0)
    }

    /// NED velocity of `O`: `R(psi_m) [u, v, 0]`, m/s.
    pub fn ned_velocity(&self) -> Vector3<f64> {
        yaw_rotation(self.pose0[3]) * Vector3::new(self.u, self.v, 0.0)
    }

    /// Pose `[x, y, z, psi]` of `O` at time `t`, heading wrapped to (-pi, pi].
    pub fn pose_at(&self, t: f64) -> [f64; 4] {
        let vel = self.ned_velocity();
        [
            self.pose0[0] + vel[0] * t,
            self.pose0[1] + vel[1] * t,
            self.pose0[2] + vel[2] * t,
            wrap_angle(self.pose0[3]),
        ]
    }

    /// Body velocity `[u, v, w, r]` of the HOV: `[u, v, 0, 0]`.
    pub fn body_velocity(&self) -> [f64; 4] {
        [self.u, self.v, 0.0, 0.0]
    }

    /// `d/dt Gamma_m`: `[NED velocity, 0]`.
    fn pose_rate(&self) -> [f64; 4] {
        let vel = self.ned_velocity();
        [vel[0], vel[1], vel[2], 0.0]
    }
}

/// A box for the control points of `Gamma_d` on one segment (SPEC §4's
/// `c_j in Lambda_j`), per DOF `[x, y, z, psi]`; m and rad, same heading
/// convention as the reference. Infinite entries leave that side free.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Corridor {
    /// Lower bounds `[x, y, z, psi]`.
    pub lower: [f64; 4],
    /// Upper bounds `[x, y, z, psi]`.
    pub upper: [f64; 4],
}

/// Settings of the docking planner (SPEC §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSettings {
    /// Number of Bezier segments m (default 3), in [1, 50]; equal durations `td / m`.
    pub segments: usize,
    /// Degree n of each segment (default 7), in [7, 15].
    pub degree: usize,
    /// Docking time Td, s (default 15), in (0, 3600].
    pub td: f64,
    /// Bound on |xdot_d|, |ydot_d|, |zdot_d|, m/s (default 2), in (0, 100].
    pub v_max: f64,
    /// Bound on |psidot_d|, rad/s (default 0.5), in (0, 100].
    pub psi_rate_max: f64,
    /// Bound on the x, y, z reference accelerations, m/s^2 (default 1), in (0, 1000].
    pub a_max: f64,
    /// Bound on the reference yaw acceleration, rad/s^2 (default 1), in (0, 1000].
    pub psi_acc_max: f64,
    /// Optional safe-corridor box per segment (default none); exactly `segments` boxes.
    pub corridors: Option<Vec<Corridor>>,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self {
            segments: 3,
            degree: 7,
            td: 15.0,
            v_max: 2.0,
            psi_rate_max: 0.5,
            a_max: 1.0,
            psi_acc_max: 1.0,
            corridors: None,
        }
    }
}

impl PlannerSettings {
    pub fn validate(&self) -> Result<(), ConfigError> {
        error::int_in_range("segments", self.segments, 1, MAX_SEGMENTS)?;
        if !(MIN_DEGREE..=bezier::MAX_DEGREE).contains(&self.degree) {
            return Err(ConfigError::new(
                "degree",
                format!(
                    "must be an integer in [{MIN_DEGREE}, {}] (C3 joints and four boundary \
                     conditions per end need >= {MIN_DEGREE}), got {}",
                    bezier::MAX_DEGREE,
                    self.degree
                ),
            ));
        }
        // An hour: the reference's summary samples it every millisecond.
        error::positive("td", self.td, 3600.0)?;
        error::positive("v_max", self.v_max, 100.0)?;
        error::positive("psi_rate_max", self.psi_rate_max, 100.0)?;
        error::positive("a_max", self.a_max, 1000.0)?;
        error::positive("psi_acc_max", self.psi_acc_max, 1000.0)?;
        if let Some(boxes) = &self.corridors {
            if boxes.len() != self.segments {
                return Err(ConfigError::new(
                    "corridors",
                    format!(
                        "must hold one box per segment ({}), got {}",
                        self.segments,
                        boxes.len()
                    ),
                ));
            }
            for (j, b) in boxes.iter().enumerate() {
                for d in 0..4 {
                    let (lo, hi) = (b.lower[d], b.upper[d]);
                    if lo.is_nan() || hi.is_nan() || lo > hi || lo == f64::INFINITY {
                        return Err(ConfigError::new(
                            format!("corridors[{j}].lower[{d}]"),
                            format!(
                                "must be a number <= upper[{d}] = {hi} (and not +inf), got {lo}"
                            ),
                        ));
                    }
                    if hi == f64::NEG_INFINITY {
                        return Err(ConfigError::new(
                            format!("corridors[{j}].upper[{d}]"),
                            "must not be -inf".to_string(),
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

/// Figures of a plan, for reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanSummary {
    /// Docking time Td, s.
    pub duration: f64,
    /// Length of the reference path in position over [0, Td], m.
    pub path_length: f64,
    /// Distance between the reference positions at 0 and Td, m.
    pub straight_line_distance: f64,
    /// Largest norm of the reference NED velocity on [0, Td] (1 ms grid), m/s.
    pub peak_speed: f64,
    /// Time of that peak, s.
    pub peak_speed_time: f64,
    /// Total snap cost, sum over the four DOFs (m^2/s^7 and rad^2/s^7 mixed, as the paper).
    pub snap_cost: f64,
}

/// A planned docking reference (SPEC §4).
#[derive(Debug, Clone)]
pub struct DockingPlan {
    segments: usize,
    degree: usize,
    td: f64,
    seg_duration: f64,
    /// Control points of `Gamma_e` per DOF, segment-major.
    ctrl: [Vec<f64>; 4],
    /// Snap cost per DOF.
    snap: [f64; 4],
    /// Dock motion, heading wrapped.
    dock: DockMotion,
    /// Dock pose at t = 0 (heading wrapped) and its constant rate.
    dock_pose0: [f64; 4],
    dock_rate: [f64; 4],
}

impl DockingPlan {
    /// Plan the docking reference from the UUV's state `uuv0` at `t = 0` to the
    /// moving dock. `Error::Config` for bad settings or a non-finite input,
    /// `Error::Infeasible` when no reference meets the bounds within `td`.
    pub fn plan(
        settings: &PlannerSettings,
        uuv0: &State,
        dock: &DockMotion,
    ) -> Result<DockingPlan, Error> {
        settings.validate()?;
        dock.validate().map_err(|e| e.within("dock"))?;
        for (i, &v) in uuv0.iter().enumerate() {
            error::finite(&format!("uuv0[{i}]"), v)?;
        }
        let mut dock = dock.clone();
        dock.pose0[3] = wrap_angle(dock.pose0[3]);
        let dock_pose0 = dock.pose_at(0.0);
        let dock_rate = dock.pose_rate();

        let uuv_vel = yaw_rotation(uuv0[PSI]) * Vector3::new(uuv0[U], uuv0[V], uuv0[W]);
        let uuv_rate = [uuv_vel[0], uuv_vel[1], uuv_vel[2], uuv0[R]];
        let uuv_pose = [uuv0[X], uuv0[Y], uuv0[Z], uuv0[PSI]];

        let layout = min_snap::Layout {
            segments: settings.segments,
            degree: settings.degree,
            td: settings.td,
        };
        let mut ctrl: [Vec<f64>; 4] = Default::default();
        let mut snap = [0.0; 4];
        for d in 0..4 {
            let mut e0 = dock_pose0[d] - uuv_pose[d];
            if d == 3 {
                e0 = wrap_angle(e0);
            }
            let corridor: Option<Vec<(f64, f64)>> = settings
                .corridors
                .as_ref()
                .map(|boxes| boxes.iter().map(|b| (b.lower[d], b.upper[d])).collect());
            let (rate_max, acc_max, unit) = if d == 3 {
                (
                    (settings.psi_rate_max, "psi_rate_max"),
                    (settings.psi_acc_max, "psi_acc_max"),
                    "rad",
                )
            } else {
                ((settings.v_max, "v_max"), (settings.a_max, "a_max"), "m")
            };
            let req = min_snap::DofRequest {
                name: DOF_NAMES[d],
                unit,
                start: [e0, dock_rate[d] - uuv_rate[d], 0.0, 0.0],
                dock_value0: dock_pose0[d],
                dock_rate: dock_rate[d],
                rate_max,
                acc_max,
                corridor: corridor.as_deref(),
            };
            let sol = min_snap::solve(&layout, &req)?;
            ctrl[d] = sol.ctrl;
            snap[d] = sol.snap_cost;
        }
        Ok(DockingPlan {
            segments: settings.segments,
            degree: settings.degree,
            td: settings.td,
            seg_duration: layout.seg_duration(),
            ctrl,
            snap,
            dock,
            dock_pose0,
            dock_rate,
        })
    }

    /// Docking time Td, s.
    pub fn td(&self) -> f64 {
        self.td
    }

    /// The dock motion the plan was made for (heading wrapped).
    pub fn dock(&self) -> &DockMotion {
        &self.dock
    }

    /// Total snap cost `sum_mu int_0^Td (Gamma_e,mu'''')^2 dt`.
    pub fn snap_cost(&self) -> f64 {
        self.snap.iter().sum()
    }

    /// Snap cost per DOF `[x, y, z, psi]`.
    pub fn snap_cost_per_dof(&self) -> [f64; 4] {
        self.snap
    }

    /// Control points of `Gamma_e` of DOF `dof` (0..4) on segment `seg`.
    /// Panics on an index out of range (API misuse).
    pub fn control_points(&self, dof: usize, seg: usize) -> &[f64] {
        let np = self.degree + 1;
        &self.ctrl[dof][seg * np..(seg + 1) * np]
    }

    /// Segment and local parameter of time `t` (`t < 0` treated as 0); `None`
    /// for `t > Td`. NaN propagates into `s`.
    fn locate(&self, t: f64) -> Option<(usize, f64)> {
        if t > self.td {
            return None;
        }
        let t = if t < 0.0 { 0.0 } else { t };
        let seg = ((t / self.seg_duration) as usize).min(self.segments - 1);
        Some((
            seg,
            (t - seg as f64 * self.seg_duration) / self.seg_duration,
        ))
    }

    /// k-th time derivative of the offset `Gamma_e` at `t`, `[x, y, z, psi]`
    /// (zero for `t > Td`; `t < 0` is evaluated at 0). Does not allocate.
    pub fn offset(&self, t: f64, k: usize) -> [f64; 4] {
        let mut out = [0.0; 4];
        if let Some((seg, s)) = self.locate(t) {
            for (d, o) in out.iter_mut().enumerate() {
                *o = bezier::eval_derivative(self.control_points(d, seg), k, self.seg_duration, s);
            }
        }
        out
    }

    /// k-th time derivative of the reference pose `Gamma_d = Gamma_m - Gamma_e`
    /// at `t` (`t < 0` is evaluated at 0). Does not allocate.
    pub fn pose_derivative(&self, t: f64, k: usize) -> [f64; 4] {
        let e = self.offset(t, k);
        let tc = if t < 0.0 { 0.0 } else { t };
        std::array::from_fn(|d| {
            let m = match k {
                0 => self.dock_pose0[d] + self.dock_rate[d] * tc,
                1 => self.dock_rate[d],
                _ => 0.0,
            };
            m - e[d]
        })
    }

    /// Reference state `X_d(t) = [Gamma_d, u_d, v_d, w_d, r_d]` with
    /// `[u_d, v_d, w_d] = R(psi_d)^T d/dt [x_d, y_d, z_d]`, `r_d = psidot_d`
    /// (paper eq. 17). `t < 0` is evaluated at 0. Does not allocate.
    pub fn reference(&self, t: f64) -> State {
        let p = self.pose_derivative(t, 0);
        let p1 = self.pose_derivative(t, 1);
        let body = yaw_rotation(p[3]).transpose() * Vector3::new(p1[0], p1[1], p1[2]);
        State::from([p[0], p[1], p[2], p[3], body[0], body[1], body[2], p1[3]])
    }

    /// Exact time derivative of [`reference`](Self::reference):
    /// `[Gamma_d', R^T p'' + r_d [v_d, -u_d, 0], psi_d'']`. `t < 0` is evaluated
    /// at 0 (the value at 0, not the zero slope of the clamp). Does not allocate.
    pub fn reference_derivative(&self, t: f64) -> State {
        let p = self.pose_derivative(t, 0);
        let p1 = self.pose_derivative(t, 1);
        let p2 = self.pose_derivative(t, 2);
        let rt = yaw_rotation(p[3]).transpose();
        let body = rt * Vector3::new(p1[0], p1[1], p1[2]);
        let r = p1[3];
        let body_dot =
            rt * Vector3::new(p2[0], p2[1], p2[2]) + r * Vector3::new(body[1], -body[0], 0.0);
        State::from([
            p1[0],
            p1[1],
            p1[2],
            p1[3],
            body_dot[0],
            body_dot[1],
            body_dot[2],
            p2[3],
        ])
    }

    /// Path length, straight-line distance, peak speed (1 ms grid) and cost.
    pub fn summary(&self) -> PlanSummary {
        let samples = ((self.td / 1e-3).ceil() as usize).max(1000);
        let dt = self.td / samples as f64;
        let speed = |t: f64| {
            let v = self.pose_derivative(t, 1);
            (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
        };
        let (mut length, mut peak, mut peak_t) = (0.0, speed(0.0), 0.0);
        let mut prev = peak;
        for i in 1..=samples {
            let t = i as f64 * dt;
            let s = speed(t);
            length += 0.5 * (prev + s) * dt;
            if s > peak {
                peak = s;
                peak_t = t;
            }
            prev = s;
        }
        let a = self.pose_derivative(0.0, 0);
        let b = self.pose_derivative(self.td, 0);
        let straight =
            ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
        PlanSummary {
            duration: self.td,
            path_length: length,
            straight_line_distance: straight,
            peak_speed: peak,
            peak_speed_time: peak_t,
            snap_cost: self.snap_cost(),
        }
    }
}

#[cfg(test)]
mod tests;
