//! Frame conventions (SPEC §1): NED world frame, FRD body frame, headings wrapped
//! to (-pi, pi]. Written once; every heading difference in the crate goes through
//! [`wrap_angle`].

use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;

/// Wrap an angle to the half-open interval (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    if !a.is_finite() {
        return a;
    }
    let mut w = a.rem_euclid(2.0 * PI); // [0, 2pi)
    if w > PI {
        w -= 2.0 * PI;
    }
    w
}

/// Rotation from body (FRD) to NED for a heading `psi` (yaw only).
pub fn yaw_rotation(psi: f64) -> Matrix3<f64> {
    let (s, c) = psi.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Body-frame vector of a NED vector at heading `psi` (`R(psi)^T v`).
pub fn ned_to_body(psi: f64, v_ned: &Vector3<f64>) -> Vector3<f64> {
    yaw_rotation(psi).transpose() * v_ned
}

/// NED vector of a body-frame vector at heading `psi` (`R(psi) v`).
pub fn body_to_ned(psi: f64, v_body: &Vector3<f64>) -> Vector3<f64> {
    yaw_rotation(psi) * v_body
}

/// `a - b` for two states, with the heading difference wrapped to (-pi, pi]
/// (tracking errors `X_d - X`, prediction deviations, quantizer residuals).
pub fn state_difference(a: &crate::model::State, b: &crate::model::State) -> crate::model::State {
    let mut d = a - b;
    d[crate::model::PSI] = wrap_angle(d[crate::model::PSI]);
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(7.0) - (7.0 - 2.0 * PI)).abs() < 1e-15);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
        for k in -5..5 {
            let a = 0.3 + 2.0 * PI * k as f64;
            assert!((wrap_angle(a) - 0.3).abs() < 1e-12);
        }
    }

    #[test]
    fn rotations_are_inverse() {
        let v = Vector3::new(1.0, -2.0, 0.5);
        let b = ned_to_body(1.1, &v);
        assert!((body_to_ned(1.1, &b) - v).norm() < 1e-14);
        // Heading pi/2: body forward points east.
        let e = body_to_ned(PI / 2.0, &Vector3::new(1.0, 0.0, 0.0));
        assert!((e - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
    }
}
