"""Anisotropic translational added mass that MuJoCo's joint armature cannot hold.

The SPEC §2 translational added mass differs per body axis (167.6, 477.2, 383 kg),
so it cannot be one isotropic body mass, and body-frame directions turn with the
vehicle, so it cannot be joint armature on world-frame joints either. (MuJoCo's
tendon armature adds inertia along a tendon's length; no tendon's length rate is a
body-frame velocity of a yawing vehicle, so it does not help here.)

Split used by the plant
-----------------------
* Where the inertia is constant in the joint coordinates it goes into armature,
  exactly: yaw (matched: hinge about world z; fluid: the free joint's rotational
  dofs, which are body-frame) and heave in matched mode (slide along world z).
* The translational part in the horizontal plane (and, in fluid mode, in 3-D) gets
  an isotropic armature equal to the LARGEST added mass, the sway one (477.2 kg),
  on the world-frame slide/free translational dofs. This is exact for an isotropic
  mass (its kinetic energy 1/2 m |v|^2 does not depend on the heading).
* The remainder ``dM = diag(dx, dy, dz) <= 0`` (matched: dx = 167.6 - 477.2 = -309.6;
  fluid also dz = 383 - 477.2 = -94.2) is applied as a body-frame wrench from the
  Kirchhoff equations of a body with added mass dM:

      f = -(dM nudot + omega x (dM nu)),    g = -(nu x (dM nu)),

  (plus the gyroscopic torque of rotational armature, see ``rot_armature``),

  with nudot = R^T a - omega x nu the body-frame derivative of the body velocity nu.
  With the isotropic part m_iso = m + 477.2 in MuJoCo this reproduces, for the 4-DOF
  case, exactly SPEC §2's ``M nudot + C(nu) nu`` with M11 = 283.6, M22 = 593.2 (the
  Munk moment (M22 - M11) u v and the term M11 u r come out of it).

  In a sea current the plant passes nu and nudot relative to the water (nu - R'c and
  its body-frame derivative), as added mass is the water's inertia: Fossen's
  relative-velocity model for a constant, irrotational current. The isotropic part in
  MuJoCo needs nothing: its world-frame acceleration is the same relative to the water.

Why it is stable
----------------
nudot is what MuJoCo is computing, so the wrench is found by fixed-point iteration:
``a_{k+1} = M_mj^-1 (F - dM a_k)``. Its error obeys ``e_{k+1} = -M_mj^-1 dM e_k``,
a contraction with factor ``max|d_i| / m_iso = 309.6 / 593.2 = 0.52 < 1``
(had the smallest added mass gone into MuJoCo, the remainder would be +309.6 kg on
a 283.6 kg iso mass, factor 1.09, and the iteration would diverge). The plant warm
starts each step from the previous step's acceleration and runs a few iterations, so
each step's residual is a small multiple of 0.52^n of the step-to-step change.
"""

from __future__ import annotations

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3-vector cross product (np.cross costs ~40 us a call, this ~2 us)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class AddedMassRemainder:
    """Body-frame wrench of a diagonal, non-positive added-mass remainder dM.

    All vectors are in one right-handed body frame (the plant uses MuJoCo's FLU;
    a diagonal dM is the same in FLU and FRD) except `accel_world`, which is in
    the world frame that `rot` maps the body frame to.
    """

    def __init__(self, delta: np.ndarray, m_iso: float, rot_armature: np.ndarray = (0.0, 0.0, 0.0)):
        self.delta = np.asarray(delta, dtype=float)
        #: Rotational added inertia held as armature on body-frame angular dofs: MuJoCo
        #: adds armature to the mass matrix only, so its gyroscopic torque
        #: -omega x (I_A omega) is added here (zero for pure yaw).
        self.rot_armature = np.asarray(rot_armature, dtype=float)
        if self.delta.shape != (3,) or np.any(self.delta > 0):
            raise ValueError(f"added-mass remainder must be 3 non-positive numbers, got {delta}")
        if m_iso <= 0:
            raise ValueError(f"isotropic mass must be positive, got {m_iso}")
        #: Fixed-point contraction factor of the explicit treatment.
        self.contraction = float(np.abs(self.delta).max() / m_iso)
        if self.contraction >= 1.0:
            raise ValueError(f"contraction factor {self.contraction:.3f} >= 1: unstable split")

    @staticmethod
    def body_acceleration(rot: np.ndarray, accel_world: np.ndarray,
                          nu: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """nudot = R^T a_world - omega x nu (derivative of body-frame velocity components)."""
        return rot.T @ accel_world - cross(omega, nu)

    def wrench(self, nu: np.ndarray, omega: np.ndarray, nudot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(force, torque) in the body frame for body velocity nu, rate omega, accel nudot."""
        p = self.delta * nu  # remainder's momentum
        force = -(self.delta * nudot + cross(omega, p))
        torque = -cross(nu, p) - cross(omega, self.rot_armature * omega)
        return force, torque
