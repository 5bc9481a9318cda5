//! Thruster geometry, the configuration matrix `Theta` and saturation-aware
//! allocation `tau -> U` (SPEC §3).
//!
//! The four horizontal thrusters T1..T4 act on surge, sway and yaw; the two
//! vertical ones T5, T6 act on heave only. Allocation therefore splits into a
//! 3x4 horizontal block with a one-dimensional null space and a 1x2 vertical
//! block. Within the null space we pick the least-norm thrust that respects
//! `|U_i| <= u_max`; when no such thrust exists the tau is unattainable and the
//! thrust of smallest peak magnitude is scaled uniformly so that its largest
//! entry is exactly `u_max` (the direction of tau is kept). All of it is closed
//! form and allocation-free, so the local law and the backstepping baseline can
//! call it every tick.

use crate::error::{self, ConfigError};
use nalgebra::{SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

/// Thruster forces `[u1..u6]` in N.
pub type Thrust = SVector<f64, 6>;
/// Generalised force `[X, Y, Z, N]` (N, N, N, N m) in the body frame.
pub type Wrench = SVector<f64, 4>;
/// Channel names of a [`Wrench`], in order, and their SI units (FMI unit names).
pub const WRENCH_NAMES: [&str; 4] = ["X", "Y", "Z", "N"];
pub const WRENCH_UNITS: [&str; 4] = ["N", "N", "N", "N.m"];
/// The thrust configuration matrix `Theta` (tau = Theta U).
pub type ThetaMatrix = SMatrix<f64, 4, 6>;

/// Geometry and limits of the six thrusters (paper Fig. 2; the paper gives no
/// numbers, these defaults are SPEC §3's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThrusterParams {
    /// Angle of the horizontal thrusters to the surge axis, rad (default pi/4), in (0, pi/2).
    pub chi: f64,
    /// Tilt of the vertical thrusters from the heave axis, rad (default 0), in [0, pi/2).
    pub beta: f64,
    /// Lateral spacing of the horizontal thrusters, m (default 0.4), in (0, 100].
    pub a: f64,
    /// Longitudinal spacing of the horizontal thrusters, m (default 0.8), in (0, 100].
    pub b: f64,
    /// Largest force of one thruster, N (default 500), in (0, 1e6].
    pub u_max: f64,
}

impl Default for ThrusterParams {
    fn default() -> Self {
        Self {
            chi: std::f64::consts::FRAC_PI_4,
            beta: 0.0,
            a: 0.4,
            b: 0.8,
            u_max: 500.0,
        }
    }
}

impl ThrusterParams {
    pub fn validate(&self) -> Result<(), ConfigError> {
        use std::f64::consts::FRAC_PI_2;
        error::in_open_range("chi", self.chi, 0.0, FRAC_PI_2)?;
        error::finite("beta", self.beta)?;
        if !(0.0..FRAC_PI_2).contains(&self.beta) {
            return Err(ConfigError::new(
                "beta",
                format!("must be in [0, {FRAC_PI_2}), got {}", self.beta),
            ));
        }
        error::positive("a", self.a, 100.0)?;
        error::positive("b", self.b, 100.0)?;
        error::positive("u_max", self.u_max, 1e6)
    }

    /// Moment arm of the horizontal thrusters about the yaw axis, m:
    /// `(b/2) sin chi + (a/2) cos chi` (0.4243 m by default).
    pub fn moment_arm(&self) -> f64 {
        0.5 * self.b * self.chi.sin() + 0.5 * self.a * self.chi.cos()
    }

    /// Position `(x, y, z)` of thruster `i` (0-based) in the body frame, m.
    pub fn position(&self, i: usize) -> Vector3<f64> {
        let (a2, b2) = (0.5 * self.a, 0.5 * self.b);
        match i {
            0 => Vector3::new(b2, a2, 0.0),
            1 => Vector3::new(b2, -a2, 0.0),
            2 => Vector3::new(-b2, a2, 0.0),
            3 => Vector3::new(-b2, -a2, 0.0),
            4 => Vector3::new(0.5 * b2, 0.0, 0.0),
            _ => Vector3::new(-0.5 * b2, 0.0, 0.0),
        }
    }

    /// Unit direction of the force of thruster `i` (0-based) in the body frame
    /// (SPEC §3's table; the vertical ones carry `cos beta` as the table does).
    pub fn direction(&self, i: usize) -> Vector3<f64> {
        let (s, c) = self.chi.sin_cos();
        match i {
            0 | 3 => Vector3::new(c, -s, 0.0),
            1 | 2 => Vector3::new(c, s, 0.0),
            _ => Vector3::new(0.0, 0.0, self.beta.cos()),
        }
    }

    /// `Theta`, built from the geometry: rows surge, sway, heave force and the
    /// yaw moment `p_x d_y - p_y d_x`.
    pub fn theta(&self) -> ThetaMatrix {
        let mut t = ThetaMatrix::zeros();
        for i in 0..6 {
            let (p, d) = (self.position(i), self.direction(i));
            t[(0, i)] = d.x;
            t[(1, i)] = d.y;
            t[(2, i)] = d.z;
            t[(3, i)] = p.x * d.y - p.y * d.x;
        }
        t
    }
}

/// `Theta` and the precomputed pieces of the allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct Thrusters {
    params: ThrusterParams,
    theta: ThetaMatrix,
    /// Least-norm inverse of the horizontal block (4x3, columns X, Y, N).
    horiz_pinv: SMatrix<f64, 4, 3>,
    /// Unit null vector of the horizontal block.
    null: SVector<f64, 4>,
}

impl Thrusters {
    pub fn new(params: ThrusterParams) -> Result<Self, ConfigError> {
        params.validate()?;
        let theta = params.theta();
        let h = SMatrix::<f64, 3, 4>::from_fn(|r, c| theta[(if r == 2 { 3 } else { r }, c)]);
        let hht = h * h.transpose();
        let inv = hht
            .try_inverse()
            .ok_or_else(|| ConfigError::new("chi", "horizontal thrusters are not of rank 3"))?;
        let horiz_pinv = h.transpose() * inv;
        // The null space of a full-rank 3x4 matrix is one-dimensional: project a
        // basis vector off the row space and keep the largest residual.
        let mut null = SVector::<f64, 4>::zeros();
        for k in 0..4 {
            let e = SVector::<f64, 4>::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
            let r = e - horiz_pinv * (h * e);
            if r.norm() > null.norm() {
                null = r;
            }
        }
        null.normalize_mut();
        Ok(Self {
            params,
            theta,
            horiz_pinv,
            null,
        })
    }

    pub fn params(&self) -> &ThrusterParams {
        &self.params
    }

    pub fn u_max(&self) -> f64 {
        self.params.u_max
    }

    pub fn theta(&self) -> &ThetaMatrix {
        &self.theta
    }

    /// `tau = Theta U`.
    pub fn wrench(&self, u: &Thrust) -> Wrench {
        self.theta * u
    }

    /// Saturation-aware allocation: the least-norm `U` with `Theta U = tau` and
    /// `|U_i| <= u_max` when one exists; otherwise the minimum-peak realisation
    /// of tau scaled so its largest entry is exactly `u_max`. Non-finite tau gives
    /// zero thrust (a caller's bug must not reach the thrusters).
    pub fn allocate(&self, tau: &Wrench) -> Thrust {
        if !tau.iter().all(|v| v.is_finite()) {
            return Thrust::zeros();
        }
        let umax = self.params.u_max;
        let p = self.horiz_pinv * Vector3::new(tau[0], tau[1], tau[3]);
        // Vertical block: equal split is both least-norm and minimum-peak.
        let vert = 0.5 * tau[2] / self.params.beta.cos();
        let n = &self.null;
        // |p_i + l n_i| <= t  <=>  l in [c_i - t/|n_i|, c_i + t/|n_i|], c_i = -p_i/n_i.
        let interval = |t: f64| {
            let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
            for i in 0..4 {
                if n[i].abs() > 1e-12 {
                    let c = -p[i] / n[i];
                    let r = t / n[i].abs();
                    lo = lo.max(c - r);
                    hi = hi.min(c + r);
                }
            }
            (lo, hi)
        };
        let fixed_peak = (0..4)
            .filter(|&i| n[i].abs() <= 1e-12)
            .fold(vert.abs(), |m, i| m.max(p[i].abs()));
        let (lo, hi) = interval(umax);
        let lambda = if fixed_peak <= umax && lo <= hi {
            // Attainable: the point of the feasible interval nearest 0 (p is
            // orthogonal to n, so this is the least-norm thrust).
            0.0_f64.clamp(lo, hi)
        } else {
            // Unattainable: minimum peak. In one dimension intervals that meet
            // pairwise meet in common (Helly), so the smallest peak is the
            // largest pairwise requirement.
            let mut t_star = 0.0_f64;
            for i in 0..4 {
                for j in (i + 1)..4 {
                    let (ni, nj) = (n[i].abs(), n[j].abs());
                    if ni > 1e-12 && nj > 1e-12 {
                        let (ci, cj) = (-p[i] / n[i], -p[j] / n[j]);
                        t_star = t_star.max(ni * nj * (ci - cj).abs() / (ni + nj));
                    }
                }
            }
            let (lo, hi) = interval(t_star);
            0.5 * (lo + hi)
        };
        let mut u = Thrust::zeros();
        for i in 0..4 {
            u[i] = p[i] + lambda * n[i];
        }
        u[4] = vert;
        u[5] = vert;
        let peak = u.amax();
        if peak > umax {
            u *= umax / peak;
            // Rounding may leave the peak a few ulps above the bound.
            u.iter_mut().for_each(|v| *v = v.clamp(-umax, umax));
        }
        u
    }
}

/// What a tau-space controller (backstepping, the local law) commands: the wrench
/// it asked for and the thrust allocated for it. `Theta * thrust` equals `tau`
/// whenever `tau` is attainable (SPEC §3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Requested body-frame wrench `[X, Y, Z, N]`, N and N m.
    pub tau: Wrench,
    /// Allocated thruster forces, N, each within `+-u_max`.
    pub thrust: Thrust,
}

impl Thrusters {
    /// Allocate `tau` and keep both (see [`Thrusters::allocate`]).
    pub fn command(&self, tau: Wrench) -> Command {
        Command {
            thrust: self.allocate(&tau),
            tau,
        }
    }
}

impl Default for Thrusters {
    fn default() -> Self {
        Self::new(ThrusterParams::default()).expect("default thruster geometry is valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Small deterministic generator for test inputs (xorshift).
    fn rng(seed: &mut u64) -> f64 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn theta_matches_spec_table() {
        let t = Thrusters::default();
        let th = t.theta();
        let (c, s) = (
            std::f64::consts::FRAC_1_SQRT_2,
            std::f64::consts::FRAC_1_SQRT_2,
        );
        let z = 0.4 * s + 0.2 * c;
        assert!((t.params().moment_arm() - 0.424264).abs() < 1e-6);
        let expect = ThetaMatrix::from_row_slice(&[
            c, c, c, c, 0.0, 0.0, //
            -s, s, s, -s, 0.0, 0.0, //
            0.0, 0.0, 0.0, 0.0, 1.0, 1.0, //
            -z, z, -z, z, 0.0, 0.0,
        ]);
        assert!((th - expect).amax() < 1e-15);
        assert_eq!(th.rank(1e-9), 4);
    }

    #[test]
    fn attainable_tau_is_reproduced() {
        let t = Thrusters::default();
        let mut seed = 42;
        let mut n_checked = 0;
        for _ in 0..2000 {
            let tau = Wrench::from_fn(|i, _| {
                let scale = [1200.0, 1200.0, 900.0, 350.0][i];
                (2.0 * rng(&mut seed) - 1.0) * scale
            });
            let u = t.allocate(&tau);
            assert!(u.amax() <= 500.0 + 1e-12);
            // Attainable iff the allocation reproduces it; check that whenever the
            // peak is below the bound the result is exact to 1e-9.
            if u.amax() < 500.0 - 1e-9 {
                assert!((t.wrench(&u) - tau).amax() < 1e-9, "tau {tau:?}");
                n_checked += 1;
            }
        }
        assert!(n_checked > 200);
    }

    #[test]
    fn attainable_by_null_space_only_is_exact() {
        // U* = [500, -500, -500, -500] is attainable, but its least-norm
        // realisation is U* - 250 [1, 1, -1, -1] = [250, -750, -250, -250],
        // over the bound: only the null-space shift brings it back in.
        let t = Thrusters::default();
        let target = Thrust::from_column_slice(&[500.0, -500.0, -500.0, -500.0, 0.0, 0.0]);
        let tau = t.wrench(&target);
        let u = t.allocate(&tau);
        assert!(u.amax() <= 500.0 + 1e-12);
        assert!((t.wrench(&u) - tau).amax() < 1e-9);
    }

    #[test]
    fn unattainable_tau_scales_to_bound() {
        let t = Thrusters::default();
        for tau in [
            Wrench::new(5000.0, 0.0, 0.0, 0.0),
            Wrench::new(1000.0, 1000.0, 2000.0, 300.0),
            Wrench::new(0.0, 0.0, -3000.0, 0.0),
            Wrench::new(-800.0, 2500.0, 100.0, -50.0),
        ] {
            let u = t.allocate(&tau);
            assert!((u.amax() - 500.0).abs() < 1e-9, "peak {}", u.amax());
            // Direction kept: the realised wrench is a positive multiple of tau.
            let w = t.wrench(&u);
            let k = w.dot(&tau) / tau.norm_squared();
            assert!(k > 0.0 && k < 1.0);
            assert!((w - tau * k).amax() < 1e-9 * tau.amax());
        }
    }

    #[test]
    fn non_finite_tau_gives_zero() {
        let t = Thrusters::default();
        assert_eq!(
            t.allocate(&Wrench::new(f64::NAN, 0.0, 0.0, 0.0)),
            Thrust::zeros()
        );
    }

    #[test]
    fn invalid_geometry_names_field() {
        let p = ThrusterParams {
            u_max: 0.0,
            ..Default::default()
        };
        assert_eq!(Thrusters::new(p).unwrap_err().field, "u_max");
        let p = ThrusterParams {
            chi: 2.0,
            ..Default::default()
        };
        assert_eq!(Thrusters::new(p).unwrap_err().field, "chi");
    }
}
