//! The FMU parameters of SPEC §10 and their mapping onto [`ControllerSettings`];
//! errors name the FMU parameter (or initial input), not the settings field.

use crate::{HOV_NAMES, STATE_NAMES};
use controller::docking::{ControllerKind, ControllerSettings};
use controller::feedback::QuantFrame;
use controller::link::{LinkSettings, LossModel};
use serde::{Deserialize, Serialize};

/// The FMU parameters (SPEC §10), mapped onto [`ControllerSettings`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Params {
    pub(crate) controller: i32,
    pub(crate) ts: f64,
    pub(crate) n: i32,
    pub(crate) sigma: f64,
    pub(crate) td: f64,
    pub(crate) thrust_max: f64,
    pub(crate) quant_xmin: f64,
    pub(crate) quant_delta: f64,
    pub(crate) quantize: bool,
    pub(crate) quant_frame: i32,
    pub(crate) link: LinkParams,
    /// `nmpc.qp_active_set`: the active-set Newton for the QPs after the first.
    pub(crate) qp_active_set: bool,
    /// `nmpc.qp_first_active_set_min_horizon`: from this horizon up, the Newton
    /// is tried on the first QP too.
    pub(crate) qp_first_active_set_min_horizon: i32,
    /// `nmpc.law_warm_start_min_horizon`: from this horizon up, a solve whose
    /// plan has run out may start from the local law's rollout.
    pub(crate) law_warm_start_min_horizon: i32,
    /// `nmpc.adjoint_iterations_min_horizon`: from this horizon up, the SQP
    /// may take adjoint iterations.
    pub(crate) adjoint_iterations_min_horizon: i32,
    /// `nmpc.rti`: one SQP iteration (one QP) per solve, the real-time iteration.
    pub(crate) rti: bool,
    /// `guard.enabled`: the measurement guard's frozen check and gate
    /// (`measurement.frozen_after`, `measurement.gate`); off: both off.
    pub(crate) guard: bool,
}

/// The acoustic link between the sensors and this controller (SPEC §10 extension,
/// issue #7); all zero is no link at all (the inputs reach the controller as is).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct LinkParams {
    /// Mean fraction of messages lost, [0, 1] (below 1 with bursts).
    pub(crate) loss: f64,
    /// Mean burst length in messages (Gilbert model), 0 for independent loss, else [1, 1e6].
    pub(crate) burst_length: f64,
    pub(crate) latency: f64,
    pub(crate) bandwidth: f64,
    pub(crate) seed: i32,
    pub(crate) compensate_latency: bool,
}

impl Default for LinkParams {
    fn default() -> Self {
        let l = LinkSettings::default();
        Self {
            loss: 0.0,
            burst_length: 0.0,
            latency: l.latency,
            bandwidth: l.bandwidth,
            seed: l.seed as i32,
            compensate_latency: l.compensate_latency,
        }
    }
}

impl LinkParams {
    /// The link settings, or `None` for no link (ideal: no loss, latency, bandwidth limit).
    pub(crate) fn settings(&self) -> Result<Option<LinkSettings>, String> {
        let param = |name: &str, range: &str, v: f64| {
            format!("parameter `link.{name}` must be {range}, got {v}")
        };
        if !(0.0..=1.0).contains(&self.loss) {
            return Err(param("loss", "in [0, 1]", self.loss));
        }
        let b = self.burst_length;
        if !(b == 0.0 || (1.0..=1e6).contains(&b)) {
            return Err(param(
                "burstLength",
                "0 (independent loss) or in [1, 1e6]",
                b,
            ));
        }
        if self.seed < 0 {
            return Err(format!(
                "parameter `link.seed` must be >= 0, got {}",
                self.seed
            ));
        }
        let loss = if self.loss == 0.0 {
            LossModel::None
        } else if b == 0.0 {
            LossModel::Independent { p: self.loss }
        } else {
            // Gilbert: P(good -> bad) = loss / (1 - loss) / burst must be a probability.
            let max = b / (1.0 + b);
            if self.loss > max {
                return Err(param(
                    "loss",
                    &format!("at most burstLength / (1 + burstLength) = {max:.6} with bursts"),
                    self.loss,
                ));
            }
            LossModel::bursty(self.loss, b)
        };
        let s = LinkSettings {
            seed: self.seed as u64,
            loss,
            latency: self.latency,
            bandwidth: self.bandwidth,
            compensate_latency: self.compensate_latency,
            ..LinkSettings::default()
        };
        s.validate()
            .map_err(|e| describe(&format!("link.{}", e.field), &e.message))?;
        Ok((!s.is_ideal()).then_some(s))
    }
}

impl Default for Params {
    fn default() -> Self {
        let s = ControllerSettings::default();
        Self {
            controller: 0,
            ts: s.nmpc.dt,
            n: s.nmpc.horizon as i32,
            sigma: s.trigger.sigma,
            td: s.planner.td,
            thrust_max: s.thrusters.u_max,
            quant_xmin: s.feedback.quantizer.xmin,
            quant_delta: s.feedback.quantizer.delta,
            quantize: s.feedback.quantize,
            quant_frame: 0,
            link: LinkParams::default(),
            qp_active_set: s.nmpc.qp_active_set,
            qp_first_active_set_min_horizon: s.nmpc.qp_first_active_set_min_horizon as i32,
            law_warm_start_min_horizon: s.nmpc.law_warm_start_min_horizon as i32,
            adjoint_iterations_min_horizon: s.nmpc.adjoint_iterations_min_horizon as i32,
            rti: s.nmpc.rti,
            guard: s.measurement.gate && s.measurement.frozen_after > 0,
        }
    }
}

/// An error in a [`ControllerSettings`] field as the FMU user sees it: the FMU
/// name, then the settings key where that differs from it (`parameter `N`
/// (nmpc.horizon)`, but not `parameter `link.latency` (link.latency)`).
pub(crate) fn describe(field: &str, message: &str) -> String {
    let name = fmu_name(field);
    if name.contains(&format!("`{field}`")) {
        format!("{name}: {message}")
    } else {
        format!("{name} ({field}): {message}")
    }
}

/// An integer FMU parameter as the settings' `usize` field `field`, whose
/// range the settings check as `[lo, hi]`. A negative value would wrap in the
/// conversion, so it gets here the message that check gives an over-range one.
fn to_usize(value: i32, field: &str, lo: usize, hi: usize) -> Result<usize, String> {
    usize::try_from(value)
        .map_err(|_| describe(field, &controller::error::int_range_message(lo, hi, value)))
}

/// A `*MinHorizon` parameter as the settings' `usize` (see [`to_usize`]).
fn min_horizon(value: i32, field: &str) -> Result<usize, String> {
    use controller::nmpc::{MIN_HORIZON_ALWAYS, MIN_HORIZON_NEVER};
    to_usize(value, field, MIN_HORIZON_ALWAYS, MIN_HORIZON_NEVER)
}

/// FMU name of a [`ControllerSettings`] field (or an initial input), for messages.
pub(crate) fn fmu_name(field: &str) -> String {
    let known = [
        ("nmpc.dt", "parameter `Ts`"),
        ("nmpc.horizon", "parameter `N`"),
        ("trigger.sigma", "parameter `sigma`"),
        ("planner.td", "parameter `Td`"),
        ("thrusters.u_max", "parameter `thrustMax`"),
        ("feedback.quantizer.xmin", "parameter `quant.xmin`"),
        ("feedback.quantizer.delta", "parameter `quant.delta`"),
        ("link.latency", "parameter `link.latency`"),
        (
            "nmpc.qp_first_active_set_min_horizon",
            "parameter `nmpc.qpFirstActiveSetMinHorizon`",
        ),
        (
            "nmpc.law_warm_start_min_horizon",
            "parameter `nmpc.lawWarmStartMinHorizon`",
        ),
        (
            "nmpc.adjoint_iterations_min_horizon",
            "parameter `nmpc.adjointIterationsMinHorizon`",
        ),
        ("link.bandwidth", "parameter `link.bandwidth`"),
        ("dock.u", "input `hov.u`"),
        ("dock.v", "input `hov.v`"),
    ];
    if let Some((_, n)) = known.iter().find(|(f, _)| *f == field) {
        return n.to_string();
    }
    let index = |prefix: &str| {
        field
            .strip_prefix(prefix)
            .and_then(|r| r.strip_suffix(']'))
            .and_then(|i| i.parse::<usize>().ok())
    };
    if let Some(i) = index("uuv0[").filter(|&i| i < 8) {
        return format!("input `uuv.{}`", STATE_NAMES[i]);
    }
    if let Some(i) = index("dock.pose0[").filter(|&i| i < 4) {
        return format!("input `hov.{}`", HOV_NAMES[i]);
    }
    format!("setting `{field}`")
}

impl Params {
    /// The controller kind and settings, or an error naming the FMU parameter.
    pub(crate) fn settings(&self) -> Result<(ControllerKind, ControllerSettings), String> {
        let kind = ControllerKind::from_code(self.controller as i64).ok_or_else(|| {
            format!(
                "parameter `controller` must be 0 (etqmpc), 1 (mpc) or 2 (bsc), got {}",
                self.controller
            )
        })?;
        let frame = QuantFrame::from_code(self.quant_frame as i64).ok_or_else(|| {
            format!(
                "parameter `quant.frame` must be 0 (absolute), 1 (dock_relative) or 2 (error), got {}",
                self.quant_frame
            )
        })?;
        let horizon = to_usize(self.n, "nmpc.horizon", 1, controller::nmpc::MAX_HORIZON)?;
        let first_qp_min_horizon = min_horizon(
            self.qp_first_active_set_min_horizon,
            "nmpc.qp_first_active_set_min_horizon",
        )?;
        let law_min_horizon = min_horizon(
            self.law_warm_start_min_horizon,
            "nmpc.law_warm_start_min_horizon",
        )?;
        let adjoint_min_horizon = min_horizon(
            self.adjoint_iterations_min_horizon,
            "nmpc.adjoint_iterations_min_horizon",
        )?;
        let mut s = ControllerSettings::default();
        s.nmpc.dt = self.ts;
        s.nmpc.horizon = horizon;
        s.trigger.sigma = self.sigma;
        s.planner.td = self.td;
        s.thrusters.u_max = self.thrust_max;
        s.feedback.quantizer.xmin = self.quant_xmin;
        s.feedback.quantizer.delta = self.quant_delta;
        s.feedback.quantize = self.quantize;
        s.nmpc.qp_active_set = self.qp_active_set;
        s.nmpc.qp_first_active_set_min_horizon = first_qp_min_horizon;
        s.nmpc.law_warm_start_min_horizon = law_min_horizon;
        s.nmpc.adjoint_iterations_min_horizon = adjoint_min_horizon;
        s.nmpc.rti = self.rti;
        if !self.guard {
            s.measurement.gate = false;
            s.measurement.frozen_after = 0;
        }
        s.feedback.frame = frame;
        s.validate().map_err(|e| describe(&e.field, &e.message))?;
        Ok((kind, s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Breaker = fn(&mut Params);

    #[test]
    fn invalid_parameters_name_the_fmu_parameter() {
        let cases: [(Breaker, &str); 14] = [
            (|p| p.sigma = 0.0, "`sigma`"),
            (|p| p.n = 0, "`N`"),
            (|p| p.ts = -0.01, "`Ts`"),
            (|p| p.thrust_max = 0.0, "`thrustMax`"),
            (|p| p.td = f64::NAN, "`Td`"),
            (|p| p.quant_delta = 1.5, "`quant.delta`"),
            (|p| p.controller = 3, "`controller`"),
            (|p| p.quant_frame = -1, "`quant.frame`"),
            (
                |p| p.qp_first_active_set_min_horizon = -1,
                "`nmpc.qpFirstActiveSetMinHorizon`",
            ),
            (
                |p| p.qp_first_active_set_min_horizon = 202,
                "`nmpc.qpFirstActiveSetMinHorizon`",
            ),
            (
                |p| p.law_warm_start_min_horizon = -1,
                "`nmpc.lawWarmStartMinHorizon`",
            ),
            (
                |p| p.law_warm_start_min_horizon = 0,
                "`nmpc.lawWarmStartMinHorizon`",
            ),
            (
                |p| p.adjoint_iterations_min_horizon = -1,
                "`nmpc.adjointIterationsMinHorizon`",
            ),
            (
                |p| p.adjoint_iterations_min_horizon = 202,
                "`nmpc.adjointIterationsMinHorizon`",
            ),
        ];
        for (break_it, name) in cases {
            let mut p = Params::default();
            break_it(&mut p);
            let e = p.settings().unwrap_err();
            assert!(e.contains(name), "{name}: {e}");
        }
        assert!(Params::default().settings().is_ok());
    }

    #[test]
    fn an_out_of_range_horizon_names_its_range_on_either_side() {
        for n in [-3, 0, 201] {
            let p = Params {
                n,
                ..Params::default()
            };
            let e = p.settings().unwrap_err();
            let want =
                format!("parameter `N` (nmpc.horizon): must be an integer in [1, 200], got {n}");
            assert_eq!(e, want);
        }
        for v in [-1, 202] {
            let p = Params {
                law_warm_start_min_horizon: v,
                ..Params::default()
            };
            let want = format!(
                "parameter `nmpc.lawWarmStartMinHorizon` (nmpc.law_warm_start_min_horizon): \
                 must be an integer in [1, 201], got {v}"
            );
            assert_eq!(p.settings().unwrap_err(), want);
        }
    }

    #[test]
    fn invalid_link_parameters_name_the_fmu_parameter() {
        type LinkBreaker = fn(&mut LinkParams);
        let cases: [(LinkBreaker, &str); 6] = [
            (|l| l.loss = 1.5, "`link.loss`"),
            (|l| l.burst_length = 0.5, "`link.burstLength`"),
            (
                |l| {
                    l.loss = 0.99;
                    l.burst_length = 10.0
                },
                "`link.loss`",
            ),
            (|l| l.latency = -1.0, "`link.latency`"),
            (|l| l.bandwidth = 0.5, "`link.bandwidth`"),
            (|l| l.seed = -1, "`link.seed`"),
        ];
        for (break_it, name) in cases {
            let mut l = LinkParams::default();
            break_it(&mut l);
            let e = l.settings().unwrap_err();
            assert!(e.contains(name), "{name}: {e}");
        }
        assert_eq!(LinkParams::default().settings(), Ok(None));
        let l = LinkParams {
            loss: 0.1,
            burst_length: 50.0,
            ..Default::default()
        };
        let s = l.settings().unwrap().unwrap();
        assert!((s.loss.mean_loss() - 0.1).abs() < 1e-12);
    }

    #[test]
    fn names_map_to_fmu_variables() {
        assert_eq!(fmu_name("uuv0[3]"), "input `uuv.psi`");
        assert_eq!(fmu_name("dock.pose0[0]"), "input `hov.x`");
        assert_eq!(fmu_name("nmpc.horizon"), "parameter `N`");
        assert_eq!(fmu_name("nmpc.q[2]"), "setting `nmpc.q[2]`");
        // The settings key only where the FMU name does not already say it.
        assert_eq!(
            describe("nmpc.horizon", "too long"),
            "parameter `N` (nmpc.horizon): too long"
        );
        assert_eq!(
            describe("link.latency", "negative"),
            "parameter `link.latency`: negative"
        );
        assert_eq!(describe("nmpc.q[2]", "bad"), "setting `nmpc.q[2]`: bad");
    }
}
