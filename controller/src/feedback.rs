//! The feedback channel: what the controller sees of the measured state
//! (SPEC §7 "what is quantized"). Quantization happens in one of three frames,
//! and the result is always returned as an absolute quantized state `X_q` so
//! every control law works on the same kind of input.

use crate::error::{self, ConfigError};
use crate::frames::{ned_to_body, state_difference, wrap_angle};
use crate::model::{State, PSI, R, U, V, W, Z};
use crate::quantizer::{Quantizer, QuantizerSettings, QuantizerStats};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Pose and body velocity of the dock origin O at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DockState {
    /// `[x, y, z, psi]` of O in NED, m and rad.
    pub pose: [f64; 4],
    /// Body surge and sway velocity of the HOV, m/s.
    pub u: f64,
    pub v: f64,
}

impl DockState {
    /// NED velocity of O (constant depth: no vertical component).
    pub fn ned_velocity(&self) -> Vector3<f64> {
        crate::frames::body_to_ned(self.pose[3], &Vector3::new(self.u, self.v, 0.0))
    }

    pub fn is_finite(&self) -> bool {
        self.pose.iter().all(|v| v.is_finite()) && self.u.is_finite() && self.v.is_finite()
    }
}

/// Which quantity is quantized.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QuantFrame {
    /// The NED state itself (the paper).
    Absolute,
    /// Pose relative to the dock origin O, velocity relative to the HOV (what a
    /// USBL or visual docking sensor measures).
    DockRelative,
    /// The tracking error `X_d - X`.
    Error,
}

impl QuantFrame {
    pub fn as_str(&self) -> &'static str {
        match self {
            QuantFrame::Absolute => "absolute",
            QuantFrame::DockRelative => "dock_relative",
            QuantFrame::Error => "error",
        }
    }

    /// Integer code used by the FMU parameter `quant.frame`.
    pub fn from_code(code: i64) -> Option<Self> {
        match code {
            0 => Some(QuantFrame::Absolute),
            1 => Some(QuantFrame::DockRelative),
            2 => Some(QuantFrame::Error),
            _ => None,
        }
    }
}

/// Feedback settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeedbackSettings {
    /// Quantize the feedback (default true); false feeds the exact state.
    pub quantize: bool,
    /// Frame of the quantization (default `absolute`).
    pub frame: QuantFrame,
    /// The quantizer itself.
    pub quantizer: QuantizerSettings,
}

impl Default for FeedbackSettings {
    fn default() -> Self {
        Self {
            quantize: true,
            frame: QuantFrame::Absolute,
            quantizer: QuantizerSettings::default(),
        }
    }
}

impl FeedbackSettings {
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.quantizer.validate().map_err(|e| e.within("quantizer"))
    }
}

/// The sampled, possibly quantized, state the controller works on (serde: its
/// full memory, for `docking::ControllerSnapshot`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Feedback {
    settings: FeedbackSettings,
    quantizer: Quantizer,
    last: State,
    has_sample: bool,
    lost: u64,
}

impl Feedback {
    pub fn new(settings: FeedbackSettings) -> Result<Self, ConfigError> {
        settings.validate()?;
        Ok(Self {
            quantizer: Quantizer::new(settings.quantizer.clone())?,
            settings,
            last: State::zeros(),
            has_sample: false,
            lost: 0,
        })
    }

    pub fn settings(&self) -> &FeedbackSettings {
        &self.settings
    }

    /// Sample the measured state `x` at an instant where the dock is at `dock` and
    /// the reference is `x_d`. A sample with a non-finite entry (state or dock) is
    /// lost: the previous `X_q` is held and counted. Returns `X_q`.
    pub fn sample(&mut self, x: &State, dock: &DockState, x_d: &State) -> State {
        let finite = x.iter().all(|v| v.is_finite()) && dock.is_finite();
        if !finite {
            self.lost += 1;
            if self.settings.quantize {
                self.quantizer.hold();
            }
            return self.last;
        }
        let xq = if !self.settings.quantize {
            *x
        } else {
            match self.settings.frame {
                QuantFrame::Absolute => self.quantizer.quantize(x),
                QuantFrame::DockRelative => {
                    let rel = to_dock_frame(x, dock);
                    let q = self.quantizer.quantize(&rel);
                    from_dock_frame(&q, dock)
                }
                QuantFrame::Error => {
                    let e = state_difference(x_d, x);
                    let q = self.quantizer.quantize(&e);
                    let mut xq = x_d - q;
                    xq[PSI] = wrap_angle(xq[PSI]);
                    xq
                }
            }
        };
        self.last = xq;
        self.has_sample = true;
        xq
    }

    /// A sample withheld by the measurement guard (frozen or implausible): the
    /// previous `X_q` is held, nothing is transmitted, and it is not counted as lost.
    pub fn hold(&mut self) -> State {
        if self.settings.quantize {
            self.quantizer.hold();
        }
        self.last
    }

    /// The latest `X_q`.
    pub fn last(&self) -> &State {
        &self.last
    }

    /// Whether `saved`, a deserialized copy, is a state of a feedback channel
    /// built like this one after `ticks` samples (one per control tick): the same
    /// settings, a finite last `X_q`, a quantizer state that fits (see
    /// [`Quantizer::check_restorable`]) and no more lost samples than ticks. The
    /// error names the field.
    pub fn check_restorable(&self, saved: &Feedback, ticks: u64) -> Result<(), ConfigError> {
        if saved.settings != self.settings {
            return Err(ConfigError::new(
                "settings",
                "feedback settings differ from this controller's",
            ));
        }
        self.quantizer
            .check_restorable(&saved.quantizer, ticks)
            .map_err(|e| e.within("quantizer"))?;
        error::first_broken(
            [
                ("last", error::all_finite(saved.last.as_slice())),
                ("lost", saved.lost <= ticks),
            ],
            &format!("is no state of this feedback channel after {ticks} ticks"),
        )
    }

    /// Samples lost to non-finite input.
    pub fn lost_samples(&self) -> u64 {
        self.lost
    }

    /// Quantizer counters (transmissions and their bits).
    pub fn quantizer_stats(&self) -> &QuantizerStats {
        self.quantizer.stats()
    }

    /// Bits of one full-state transmission (eight channel updates).
    pub fn bits_per_state(&self) -> u64 {
        if self.settings.quantize {
            self.quantizer
                .bits_per_update()
                .iter()
                .map(|&b| b as u64)
                .sum()
        } else {
            8 * 64
        }
    }
}

/// Pose relative to O and body velocity relative to the HOV's, in the UUV's body frame.
pub fn to_dock_frame(x: &State, dock: &DockState) -> State {
    let mut rel = *x;
    for i in 0..3 {
        rel[i] = x[i] - dock.pose[i];
    }
    rel[PSI] = wrap_angle(x[PSI] - dock.pose[3]);
    let hov = ned_to_body(x[PSI], &dock.ned_velocity());
    rel[U] = x[U] - hov.x;
    rel[V] = x[V] - hov.y;
    rel[W] = x[W] - hov.z;
    rel[R] = x[R];
    rel
}

/// Inverse of [`to_dock_frame`], using the quantized heading for the rotation
/// (the controller knows no better heading).
pub fn from_dock_frame(q: &State, dock: &DockState) -> State {
    let mut x = *q;
    for i in 0..3 {
        x[i] = q[i] + dock.pose[i];
    }
    x[PSI] = wrap_angle(q[PSI] + dock.pose[3]);
    let hov = ned_to_body(x[PSI], &dock.ned_velocity());
    x[U] = q[U] + hov.x;
    x[V] = q[V] + hov.y;
    x[W] = q[W] + hov.z;
    debug_assert_eq!(Z, 2);
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dock() -> DockState {
        DockState {
            pose: [8.0, 4.0, 3.0, 1.0],
            u: 0.5,
            v: 0.1,
        }
    }

    fn state() -> State {
        State::from_column_slice(&[7.9, 4.05, 2.98, 0.97, 0.45, 0.12, 0.01, 0.02])
    }

    #[test]
    fn dock_frame_round_trips() {
        let x = state();
        let back = from_dock_frame(&to_dock_frame(&x, &dock()), &dock());
        assert!((back - x).amax() < 1e-14);
    }

    #[test]
    fn every_frame_stays_within_quantizer_resolution() {
        // Relative resolution delta = 1e-3 of the quantized quantity: absolute
        // errors scale with |X| (~8 m -> 8 mm), relative ones with the offset
        // to the dock (~0.1 m -> 0.1 mm). Bounds are the quantizer's own.
        for (frame, tol) in [
            (QuantFrame::Absolute, 1e-2),
            (QuantFrame::DockRelative, 1e-3),
            (QuantFrame::Error, 1e-3),
        ] {
            let mut fb = Feedback::new(FeedbackSettings {
                frame,
                ..Default::default()
            })
            .unwrap();
            let x = state();
            let mut xd = x;
            xd[0] += 0.1;
            let xq = fb.sample(&x, &dock(), &xd);
            let e = state_difference(&xq, &x);
            assert!(e.amax() < tol, "{frame:?}: {e:?}");
        }
    }

    #[test]
    fn exact_feedback_passes_through_and_nan_is_held() {
        let mut fb = Feedback::new(FeedbackSettings {
            quantize: false,
            ..Default::default()
        })
        .unwrap();
        let x = state();
        assert_eq!(fb.sample(&x, &dock(), &x), x);
        let mut bad = x;
        bad[2] = f64::NAN;
        let mut x2 = x;
        x2[0] += 1.0;
        assert_eq!(fb.sample(&bad, &dock(), &x2), x);
        assert_eq!(fb.lost_samples(), 1);
        assert_eq!(fb.sample(&x2, &dock(), &x2), x2);
    }
}
