//! The FMU parameters of SPEC §10 and their mapping onto [`ControllerSettings`];
//! errors name the FMU parameter (or initial input), not the settings field.

use crate::{HOV_NAMES, STATE_NAMES};
use controller::docking::{ControllerKind, ControllerSettings};
use controller::feedback::QuantFrame;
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
        }
    }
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
        if self.n < 1 {
            return Err(format!("parameter `N` must be >= 1, got {}", self.n));
        }
        let mut s = ControllerSettings::default();
        s.nmpc.dt = self.ts;
        s.nmpc.horizon = self.n as usize;
        s.trigger.sigma = self.sigma;
        s.planner.td = self.td;
        s.thrusters.u_max = self.thrust_max;
        s.feedback.quantizer.xmin = self.quant_xmin;
        s.feedback.quantizer.delta = self.quant_delta;
        s.feedback.quantize = self.quantize;
        s.feedback.frame = frame;
        s.validate()
            .map_err(|e| format!("{} ({}): {}", fmu_name(&e.field), e.field, e.message))?;
        Ok((kind, s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Breaker = fn(&mut Params);

    #[test]
    fn invalid_parameters_name_the_fmu_parameter() {
        let cases: [(Breaker, &str); 8] = [
            (|p| p.sigma = 0.0, "`sigma`"),
            (|p| p.n = 0, "`N`"),
            (|p| p.ts = -0.01, "`Ts`"),
            (|p| p.thrust_max = 0.0, "`thrustMax`"),
            (|p| p.td = f64::NAN, "`Td`"),
            (|p| p.quant_delta = 1.5, "`quant.delta`"),
            (|p| p.controller = 3, "`controller`"),
            (|p| p.quant_frame = -1, "`quant.frame`"),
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
    fn names_map_to_fmu_variables() {
        assert_eq!(fmu_name("uuv0[3]"), "input `uuv.psi`");
        assert_eq!(fmu_name("dock.pose0[0]"), "input `hov.x`");
        assert_eq!(fmu_name("nmpc.horizon"), "parameter `N`");
        assert_eq!(fmu_name("nmpc.q[2]"), "setting `nmpc.q[2]`");
    }
}
