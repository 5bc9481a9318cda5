//! `uuv_plant.fmu`: the nominal 4-DOF UUV model (SPEC §2) with its six thrusters
//! (SPEC §3) as an FMI 2.0 Co-Simulation FMU (SPEC §10, last bullet).
//!
//! - Inputs `thrust[1..6]` (N), `dist.X`, `dist.Y`, `dist.Z` (NED force, N) and
//!   `dist.N` (yaw moment, N m), held over each communication step.
//! - Outputs `x y z psi u v w r`: the state at the end of the last step; after
//!   initialization, the initial state `init.*`.
//! - `fmi2DoStep(t, h)` splits [t, t+h] into `n = ceil(h / maxSubstep)` equal RK4
//!   sub-steps (`maxSubstep` defaults to 0.01 s, so one sub-step per 0.01 s step).
//!   The NED disturbance force is rotated into the body frame, `R(psi)^T F`, with
//!   the heading at the start of each sub-step and held over it: exactly what the
//!   in-process scenario runner does per 0.01 s tick, so both agree bit for bit.
//! - Non-finite inputs make `fmi2DoStep` fail (fmi2Error, naming the input) rather
//!   than integrate NaN.

use controller::frames::ned_to_body;
use controller::{State, Thrust, Uuv, Wrench};
use fmi2::{DefaultExperiment, Log, Model, ModelInfo, Variable};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use controller::model::{STATE_MEANINGS, STATE_NAMES, STATE_UNITS};
use controller::thrusters::{WRENCH_NAMES, WRENCH_UNITS};

/// Everything that defines the run; serialized as the FMU state.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Data {
    thrust: [f64; 6],
    /// `[X, Y, Z]` NED force and `N` yaw moment.
    dist: [f64; 4],
    init: [f64; 8],
    max_substep: f64,
    x: [f64; 8],
}

pub struct Plant {
    data: Data,
    uuv: Uuv,
}

impl Plant {
    fn check_inputs(&self) -> Result<(), String> {
        let named = (0..6)
            .map(|i| (format!("thrust[{}]", i + 1), self.data.thrust[i]))
            .chain((0..4).map(|i| (format!("dist.{}", WRENCH_NAMES[i]), self.data.dist[i])));
        for (name, v) in named {
            if !v.is_finite() {
                return Err(format!("input `{name}` is {v}; refusing to integrate it"));
            }
        }
        Ok(())
    }
}

impl Model for Plant {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "uuv_plant",
        model_name: "uuv_plant",
        description:
            "Nominal 4-DOF UUV (x, y, z, psi) with six thrusters, RK4, inputs held per step",
        version: env!("CARGO_PKG_VERSION"),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 20.0,
            step_size: 0.01,
        },
    };

    fn variables() -> Vec<Variable<Self>> {
        let mut v = Vec::new();
        for i in 0..6 {
            v.push(
                Variable::real(format!("thrust[{}]", i + 1), move |p: &mut Self| {
                    &mut p.data.thrust[i]
                })
                .input()
                .unit("N")
                .describe(format!("force of thruster T{} (SPEC §3)", i + 1)),
            );
        }
        for i in 0..4 {
            let what = match ["north", "east", "down"].get(i) {
                Some(axis) => {
                    format!("disturbance force along {axis} (NED; rotated into the body frame)")
                }
                None => "disturbance yaw moment".to_string(),
            };
            v.push(
                Variable::real(format!("dist.{}", WRENCH_NAMES[i]), move |p: &mut Self| {
                    &mut p.data.dist[i]
                })
                .input()
                .unit(WRENCH_UNITS[i])
                .describe(what),
            );
        }
        for i in 0..8 {
            v.push(
                Variable::real(STATE_NAMES[i], move |p: &mut Self| &mut p.data.x[i])
                    .output()
                    .unit(STATE_UNITS[i])
                    .describe(STATE_MEANINGS[i]),
            );
        }
        for i in 0..8 {
            v.push(
                Variable::real(format!("init.{}", STATE_NAMES[i]), move |p: &mut Self| {
                    &mut p.data.init[i]
                })
                .parameter()
                .unit(STATE_UNITS[i])
                .describe(format!("initial {}", STATE_MEANINGS[i])),
            );
        }
        v.push(
            Variable::real("maxSubstep", |p: &mut Self| &mut p.data.max_substep)
                .parameter()
                .unit("s")
                .describe("longest RK4 sub-step; a step of length h takes ceil(h / maxSubstep) equal sub-steps"),
        );
        v
    }

    fn new() -> Self {
        Self {
            data: Data {
                max_substep: 0.01,
                ..Data::default()
            },
            uuv: Uuv::default(),
        }
    }

    fn calculate_initial_unknowns(&mut self) {
        self.data.x = self.data.init;
    }

    fn exit_initialization(&mut self, _log: &mut Log) -> Result<(), String> {
        for (i, v) in self.data.init.iter().enumerate() {
            if !v.is_finite() {
                return Err(format!(
                    "parameter `init.{}` must be finite, got {v}",
                    STATE_NAMES[i]
                ));
            }
        }
        let h = self.data.max_substep;
        if !(h.is_finite() && h > 0.0) {
            return Err(format!("parameter `maxSubstep` must be > 0 s, got {h}"));
        }
        self.data.x = self.data.init;
        Ok(())
    }

    fn do_step(&mut self, _t: f64, h: f64, _log: &mut Log) -> Result<(), String> {
        self.check_inputs()?;
        // 1e-9 slack so that h = k * maxSubstep in floating point gives k sub-steps.
        let n = ((h / self.data.max_substep) - 1e-9).ceil().max(1.0);
        if n > 1e7 {
            return Err(format!(
                "step {h} s would take {n} sub-steps of at most maxSubstep = {} s",
                self.data.max_substep
            ));
        }
        let n = n as usize;
        let hs = h / n as f64;
        let thrust = Thrust::from_column_slice(&self.data.thrust);
        let [dx, dy, dz, dn] = self.data.dist;
        let f_ned = Vector3::new(dx, dy, dz);
        let mut x = State::from_column_slice(&self.data.x);
        for _ in 0..n {
            let f = ned_to_body(x[3], &f_ned);
            let tau_d = Wrench::new(f[0], f[1], f[2], dn);
            x = self.uuv.rk4(&x, &thrust, &tau_d, hs);
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "state `{}` became non-finite; the step of {h} s is unstable",
                STATE_NAMES[i]
            ));
        }
        self.data.x.copy_from_slice(x.as_slice());
        Ok(())
    }

    fn save_state(&self) -> Result<Vec<u8>, String> {
        fmi2::blob::to_bytes(&self.data)
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        // Nothing restored sizes an allocation or indexes: `maxSubstep` only sets
        // the sub-step count, which `do_step` bounds; non-finite inputs are kept
        // as set (fmi2GetReal returns them) and refused by the next step.
        self.data = fmi2::blob::from_bytes(bytes)?;
        Ok(())
    }
}

fmi2::export_fmi2!(Plant);

#[cfg(test)]
mod tests {
    use super::*;
    use fmi2::xml;

    /// README.md shows `uuv_plant.fmu`'s variables as `fmu-pack --markdown uuv_plant` prints them.
    #[test]
    fn readme_shows_this_variable_table() {
        xml::documented_in::<Plant>(include_str!("../../../README.md")).unwrap();
    }

    #[test]
    fn table_is_valid_and_names_match_spec() {
        let vars = Plant::variables();
        fmi2::vars::validate(&vars).unwrap();
        let names: Vec<&str> = vars.iter().map(|v| v.name.as_str()).collect();
        for n in [
            "thrust[1]",
            "thrust[6]",
            "dist.X",
            "dist.N",
            "x",
            "r",
            "init.psi",
        ] {
            assert!(names.contains(&n), "{n}");
        }
        let outs: Vec<&str> = xml::output_indices(&vars)
            .into_iter()
            .map(|i| names[i - 1])
            .collect();
        assert_eq!(outs, STATE_NAMES);
    }

    #[test]
    fn model_description_lists_outputs_and_guid() {
        let md = xml::model_description::<Plant>();
        let guid = xml::guid(&Plant::variables());
        assert!(md.contains(&format!(r#"guid="{guid}""#)));
        assert!(md.contains(r#"modelIdentifier="uuv_plant""#));
        assert!(md.contains(r#"<ScalarVariable name="maxSubstep" valueReference="26""#));
        assert_eq!(md.matches("<Unknown index=").count(), 16);
    }
}
