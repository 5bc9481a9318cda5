//! The 4-DOF nominal UUV model of SPEC §2 (paper eqs. 1-8, Appendix D):
//! continuous dynamics, analytic Jacobians, and an RK4 step with its Jacobians.
//!
//! State `X = [x, y, z, psi, u, v, w, r]` (NED position, heading, body
//! velocities), input `U` = six thruster forces, `tau_d` = body-frame
//! disturbance wrench.

use crate::error::{self, ConfigError};
use crate::thrusters::{Thrust, Thrusters, Wrench};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// `[x, y, z, psi, u, v, w, r]`.
pub type State = SVector<f64, 8>;
/// d(state)/d(state).
pub type StateJacobian = SMatrix<f64, 8, 8>;
/// d(state)/d(thrust).
pub type InputJacobian = SMatrix<f64, 8, 6>;

/// Indices into [`State`], so code reads `x[PSI]` rather than `x[3]`.
pub const X: usize = 0;
pub const Y: usize = 1;
pub const Z: usize = 2;
pub const PSI: usize = 3;
pub const U: usize = 4;
pub const V: usize = 5;
pub const W: usize = 6;
pub const R: usize = 7;
/// Channel names in state order, as used in files and reports.
pub const STATE_NAMES: [&str; 8] = ["x", "y", "z", "psi", "u", "v", "w", "r"];
/// SI units of the state channels, in [`STATE_NAMES`] order (FMI unit names).
pub const STATE_UNITS: [&str; 8] = ["m", "m", "m", "rad", "m/s", "m/s", "m/s", "rad/s"];
/// What each state channel is, in [`STATE_NAMES`] order (FMU variable descriptions).
pub const STATE_MEANINGS: [&str; 8] = [
    "north position (NED)",
    "east position (NED)",
    "depth (NED, down)",
    "heading",
    "surge velocity (body)",
    "sway velocity (body)",
    "heave velocity (body)",
    "yaw rate",
];

/// Hydrodynamic and rigid-body parameters (Appendix D). Added-mass derivatives
/// carry their sign (negative); damping coefficients are positive magnitudes.
/// The roll/pitch entries are not used by the 4-DOF model; they document the
/// 6-DOF plant (MuJoCo) from the same source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelParams {
    /// Rigid-body mass m, kg (116).
    pub mass: f64,
    /// Roll inertia Ix, kg m^2 (9.3; 6-DOF plant only).
    pub ix: f64,
    /// Pitch inertia Iy, kg m^2 (14.9; 6-DOF plant only).
    pub iy: f64,
    /// Yaw inertia Iz, kg m^2 (13.1).
    pub iz: f64,
    /// Surge added mass X_udot, kg (-167.6).
    pub x_udot: f64,
    /// Sway added mass Y_vdot, kg (-477.2).
    pub y_vdot: f64,
    /// Heave added mass Z_wdot, kg (-383).
    pub z_wdot: f64,
    /// Roll added inertia K_pdot, kg m^2 (-11.6; 6-DOF only).
    pub k_pdot: f64,
    /// Pitch added inertia M_qdot, kg m^2 (-15.5; 6-DOF only).
    pub m_qdot: f64,
    /// Yaw added inertia N_rdot, kg m^2 (-15.9).
    pub n_rdot: f64,
    /// Linear surge damping X_u, N s/m (26.9).
    pub x_u: f64,
    /// Linear sway damping Y_v, N s/m (35.8).
    pub y_v: f64,
    /// Linear heave damping Z_w, N s/m (0).
    pub z_w: f64,
    /// Linear roll damping K_p, N m s (3.0; 6-DOF only).
    pub k_p: f64,
    /// Linear pitch damping M_q, N m s (4.9; 6-DOF only).
    pub m_q: f64,
    /// Linear yaw damping N_r, N m s (3.5).
    pub n_r: f64,
    /// Quadratic surge damping X_|u|u, N s^2/m^2 (241.3).
    pub x_uu: f64,
    /// Quadratic sway damping Y_|v|v, N s^2/m^2 (503.8).
    pub y_vv: f64,
    /// Quadratic heave damping Z_|w|w, N s^2/m^2 (265.6).
    pub z_ww: f64,
    /// Quadratic roll damping K_|p|p, N m s^2 (101.6; 6-DOF only).
    pub k_pp: f64,
    /// Quadratic pitch damping M_|q|q, N m s^2 (59.9; 6-DOF only).
    pub m_qq: f64,
    /// Quadratic yaw damping N_|r|r, N m s^2 (76.9).
    pub n_rr: f64,
}

impl Default for ModelParams {
    fn default() -> Self {
        Self {
            mass: 116.0,
            ix: 9.3,
            iy: 14.9,
            iz: 13.1,
            x_udot: -167.6,
            y_vdot: -477.2,
            z_wdot: -383.0,
            k_pdot: -11.6,
            m_qdot: -15.5,
            n_rdot: -15.9,
            x_u: 26.9,
            y_v: 35.8,
            z_w: 0.0,
            k_p: 3.0,
            m_q: 4.9,
            n_r: 3.5,
            x_uu: 241.3,
            y_vv: 503.8,
            z_ww: 265.6,
            k_pp: 101.6,
            m_qq: 59.9,
            n_rr: 76.9,
        }
    }
}

/// Bound of the masses (kg), inertias (kg m^2) and added masses: a thousand
/// times a work-class vehicle's.
const MAX_INERTIA: f64 = 1e7;

/// Bound of the damping coefficients (N s/m, N s^2/m^2 and their moments).
const MAX_DAMPING: f64 = 1e7;

impl ModelParams {
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, v) in [
            ("mass", self.mass),
            ("ix", self.ix),
            ("iy", self.iy),
            ("iz", self.iz),
        ] {
            error::positive(name, v, MAX_INERTIA)?;
        }
        for (name, v) in [
            ("x_udot", self.x_udot),
            ("y_vdot", self.y_vdot),
            ("z_wdot", self.z_wdot),
            ("k_pdot", self.k_pdot),
            ("m_qdot", self.m_qdot),
            ("n_rdot", self.n_rdot),
        ] {
            error::in_range(name, v, -MAX_INERTIA, MAX_INERTIA)?;
        }
        for (name, v) in [
            ("x_u", self.x_u),
            ("y_v", self.y_v),
            ("z_w", self.z_w),
            ("k_p", self.k_p),
            ("m_q", self.m_q),
            ("n_r", self.n_r),
            ("x_uu", self.x_uu),
            ("y_vv", self.y_vv),
            ("z_ww", self.z_ww),
            ("k_pp", self.k_pp),
            ("m_qq", self.m_qq),
            ("n_rr", self.n_rr),
        ] {
            error::non_negative(name, v, MAX_DAMPING)?;
        }
        // The effective inertia (rigid body minus added mass) must be positive.
        for (name, v) in [
            ("x_udot", self.mass - self.x_udot),
            ("y_vdot", self.mass - self.y_vdot),
            ("z_wdot", self.mass - self.z_wdot),
            ("n_rdot", self.iz - self.n_rdot),
        ] {
            if v <= 0.0 {
                return Err(ConfigError::new(
                    name,
                    format!("makes the effective inertia {v} <= 0 (needs m or Iz minus it > 0)"),
                ));
            }
        }
        Ok(())
    }

    /// Diagonal of the 4-DOF inertia `M = diag(m - Xudot, m - Yvdot, m - Zwdot, Iz - Nrdot)`.
    pub fn inertia(&self) -> [f64; 4] {
        [
            self.mass - self.x_udot,
            self.mass - self.y_vdot,
            self.mass - self.z_wdot,
            self.iz - self.n_rdot,
        ]
    }

    /// Linear damping `[Xu, Yv, Zw, Nr]`.
    pub fn linear_damping(&self) -> [f64; 4] {
        [self.x_u, self.y_v, self.z_w, self.n_r]
    }

    /// Quadratic damping `[X|u|u, Y|v|v, Z|w|w, N|r|r]`.
    pub fn quadratic_damping(&self) -> [f64; 4] {
        [self.x_uu, self.y_vv, self.z_ww, self.n_rr]
    }
}

/// The nominal model with its thrusters; cheap to copy around, no allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct Uuv {
    params: ModelParams,
    thrusters: Thrusters,
    m: [f64; 4],
    dl: [f64; 4],
    dq: [f64; 4],
    /// `d nudot / dU = M^-1 Theta`, constant.
    b: InputJacobian,
}

impl Uuv {
    pub fn new(params: ModelParams, thrusters: Thrusters) -> Result<Self, ConfigError> {
        params.validate()?;
        let m = params.inertia();
        let mut b = InputJacobian::zeros();
        for i in 0..4 {
            for j in 0..6 {
                b[(4 + i, j)] = thrusters.theta()[(i, j)] / m[i];
            }
        }
        Ok(Self {
            dl: params.linear_damping(),
            dq: params.quadratic_damping(),
            params,
            thrusters,
            m,
            b,
        })
    }

    pub fn params(&self) -> &ModelParams {
        &self.params
    }

    pub fn thrusters(&self) -> &Thrusters {
        &self.thrusters
    }

    /// Diagonal of M.
    pub fn inertia(&self) -> [f64; 4] {
        self.m
    }

    /// `C(nu) nu + D(nu) nu`, the velocity-dependent forces the thrust must overcome.
    pub fn coriolis_damping(&self, nu: &[f64; 4]) -> Wrench {
        let [u, v, w, r] = *nu;
        let m = &self.m;
        let d = |i: usize, s: f64| (self.dl[i] + self.dq[i] * s.abs()) * s;
        Wrench::new(
            -m[1] * v * r + d(0, u),
            m[0] * u * r + d(1, v),
            d(2, w),
            (m[1] - m[0]) * u * v + d(3, r),
        )
    }

    /// Continuous dynamics `Xdot = f(X, U, tau_d)` with a generalised body-frame force
    /// `tau` already including thrust (used by controllers that reason in tau).
    pub fn f_tau(&self, x: &State, tau: &Wrench) -> State {
        let (s, c) = x[PSI].sin_cos();
        let (u, v, w, r) = (x[U], x[V], x[W], x[R]);
        let cd = self.coriolis_damping(&[u, v, w, r]);
        State::from_column_slice(&[
            u * c - v * s,
            u * s + v * c,
            w,
            r,
            (tau[0] - cd[0]) / self.m[0],
            (tau[1] - cd[1]) / self.m[1],
            (tau[2] - cd[2]) / self.m[2],
            (tau[3] - cd[3]) / self.m[3],
        ])
    }

    /// Continuous dynamics `Xdot = f(X, U, tau_d)`.
    pub fn f(&self, x: &State, thrust: &Thrust, tau_d: &Wrench) -> State {
        self.f_tau(x, &(self.thrusters.wrench(thrust) + tau_d))
    }

    /// `df/dX` (analytic). Does not depend on U or tau_d.
    pub fn jacobian_x(&self, x: &State) -> StateJacobian {
        let (s, c) = x[PSI].sin_cos();
        let (u, v, w, r) = (x[U], x[V], x[W], x[R]);
        let m = &self.m;
        // d/ds of (dl + dq|s|) s = dl + 2 dq |s|.
        let dd = |i: usize, s: f64| self.dl[i] + 2.0 * self.dq[i] * s.abs();
        let mut a = StateJacobian::zeros();
        a[(X, PSI)] = -u * s - v * c;
        a[(X, U)] = c;
        a[(X, V)] = -s;
        a[(Y, PSI)] = u * c - v * s;
        a[(Y, U)] = s;
        a[(Y, V)] = c;
        a[(Z, W)] = 1.0;
        a[(PSI, R)] = 1.0;
        a[(U, U)] = -dd(0, u) / m[0];
        a[(U, V)] = m[1] * r / m[0];
        a[(U, R)] = m[1] * v / m[0];
        a[(V, U)] = -m[0] * r / m[1];
        a[(V, V)] = -dd(1, v) / m[1];
        a[(V, R)] = -m[0] * u / m[1];
        a[(W, W)] = -dd(2, w) / m[2];
        a[(R, U)] = -(m[1] - m[0]) * v / m[3];
        a[(R, V)] = -(m[1] - m[0]) * u / m[3];
        a[(R, R)] = -dd(3, r) / m[3];
        a
    }

    /// `df/dU` (constant: `[0; M^-1 Theta]`).
    pub fn jacobian_u(&self) -> &InputJacobian {
        &self.b
    }

    /// One classical RK4 step of length `h` with U and tau_d held.
    pub fn rk4(&self, x: &State, thrust: &Thrust, tau_d: &Wrench, h: f64) -> State {
        let tau = self.thrusters.wrench(thrust) + tau_d;
        self.rk4_tau(x, &tau, h)
    }

    /// One RK4 step with a constant generalised force `tau` (thrust plus disturbance).
    pub fn rk4_tau(&self, x: &State, tau: &Wrench, h: f64) -> State {
        let k1 = self.f_tau(x, tau);
        let k2 = self.f_tau(&(x + k1 * (0.5 * h)), tau);
        let k3 = self.f_tau(&(x + k2 * (0.5 * h)), tau);
        let k4 = self.f_tau(&(x + k3 * h), tau);
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    }

    /// RK4 step and its exact Jacobians `(x_next, d x_next/dx, d x_next/dU)`,
    /// obtained by differentiating the four stages (chain rule through each;
    /// the products with `df/dX` leave out its zero position columns).
    pub fn rk4_with_jacobians(
        &self,
        x: &State,
        thrust: &Thrust,
        tau_d: &Wrench,
        h: f64,
    ) -> (State, StateJacobian, InputJacobian) {
        let tau = self.thrusters.wrench(thrust) + tau_d;
        let b = &self.b;
        let eye = StateJacobian::identity();

        let k1 = self.f_tau(x, &tau);
        let a1 = self.jacobian_x(x);
        let (k1x, k1u) = (a1, *b);

        let x2 = x + k1 * (0.5 * h);
        let a2 = self.jacobian_x(&x2);
        let k2x = jacobian_mul(&a2, &(eye + k1x * (0.5 * h)));
        let k2u = jacobian_mul(&a2, &(k1u * (0.5 * h))) + b;
        let k2 = self.f_tau(&x2, &tau);

        let x3 = x + k2 * (0.5 * h);
        let a3 = self.jacobian_x(&x3);
        let k3x = jacobian_mul(&a3, &(eye + k2x * (0.5 * h)));
        let k3u = jacobian_mul(&a3, &(k2u * (0.5 * h))) + b;
        let k3 = self.f_tau(&x3, &tau);

        let x4 = x + k3 * h;
        let a4 = self.jacobian_x(&x4);
        let k4x = jacobian_mul(&a4, &(eye + k3x * h));
        let k4u = jacobian_mul(&a4, &(k3u * h)) + b;
        let k4 = self.f_tau(&x4, &tau);

        let w = h / 6.0;
        let xn = x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * w;
        let ax = eye + (k1x + k2x * 2.0 + k3x * 2.0 + k4x) * w;
        let bu = (k1u + k2u * 2.0 + k3u * 2.0 + k4u) * w;
        (xn, ax, bu)
    }

    /// `(d x_next/dX' v, d x_next/dU' v)` for one RK4 step: the products of `v`
    /// with the transposes of [`Uuv::rk4_with_jacobians`]'s Jacobians, by
    /// reverse accumulation through the four stages. It forms `df/dX` at the
    /// four stage points but none of the chain products, so it costs about half
    /// of the Jacobians.
    pub fn rk4_vjp(
        &self,
        x: &State,
        thrust: &Thrust,
        tau_d: &Wrench,
        h: f64,
        v: &State,
    ) -> (State, Thrust) {
        let tau = self.thrusters.wrench(thrust) + tau_d;
        let k1 = self.f_tau(x, &tau);
        let x2 = x + k1 * (0.5 * h);
        let k2 = self.f_tau(&x2, &tau);
        let x3 = x + k2 * (0.5 * h);
        let k3 = self.f_tau(&x3, &tau);
        let x4 = x + k3 * h;
        let w = h / 6.0;
        // Cotangents of the stage slopes k4..k1 and of the stage points x4..x2.
        let g4 = v * w;
        let x4b = self.jacobian_x(&x4).tr_mul(&g4);
        let g3 = v * (2.0 * w) + x4b * h;
        let x3b = self.jacobian_x(&x3).tr_mul(&g3);
        let g2 = v * (2.0 * w) + x3b * (0.5 * h);
        let x2b = self.jacobian_x(&x2).tr_mul(&g2);
        let g1 = v * w + x2b * (0.5 * h);
        let xb = v + x4b + x3b + x2b + self.jacobian_x(x).tr_mul(&g1);
        let ub = self.b.tr_mul(&(g1 + g2 + g3 + g4));
        (xb, ub)
    }

    /// Kinetic energy `0.5 nu' M nu` (added mass included).
    pub fn kinetic_energy(&self, x: &State) -> f64 {
        0.5 * (self.m[0] * x[U] * x[U]
            + self.m[1] * x[V] * x[V]
            + self.m[2] * x[W] * x[W]
            + self.m[3] * x[R] * x[R])
    }
}

/// `a m` for `a = df/dX`, whose position columns are zero (nothing in `f`
/// depends on the position): the terms of those columns are left out, and the
/// rest is summed in the order of nalgebra's dense product (ascending column of
/// `a`), so the result is bit-identical to `a * m`.
fn jacobian_mul<const C: usize>(a: &StateJacobian, m: &SMatrix<f64, 8, C>) -> SMatrix<f64, 8, C> {
    let mut out = SMatrix::<f64, 8, C>::zeros();
    for j in 0..C {
        let mut col = a.column(PSI) * m[(PSI, j)];
        for r in [U, V, W, R] {
            col += a.column(r) * m[(r, j)];
        }
        out.set_column(j, &col);
    }
    out
}

impl Default for Uuv {
    fn default() -> Self {
        Self::new(ModelParams::default(), Thrusters::default())
            .expect("default model parameters are valid")
    }
}

#[cfg(test)]
mod tests;
