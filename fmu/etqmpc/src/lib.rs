//! `etqmpc.fmu`: the docking controller (SPEC §8: `etqmpc`, `mpc` or `bsc`) as an
//! FMI 2.0 Co-Simulation FMU (SPEC §10). A thin adapter over
//! [`controller::docking::DockingController`]; the FMI machinery is `fmi2`'s.
//!
//! - Inputs `uuv.*` (the measured UUV state) and `hov.*` (pose and body velocity of
//!   the dock origin O). Headings may be wrapped or not: a heading outside
//!   (-pi, pi] is wrapped before the controller sees it, one inside is passed on
//!   untouched, so both give the same commands.
//! - `fmi2ExitInitializationMode` validates the parameters (an error names the FMU
//!   parameter) and plans the docking reference from the inputs set before it;
//!   in Initialization Mode `ref.*` already read that reference (InitialUnknowns).
//! - `fmi2DoStep(t, h)`: `h` must be `k Ts` (k >= 1, to 1e-9 relative), else
//!   fmi2Error with the reason logged. The inputs sampled at `t` are held over the
//!   k internal ticks at `t + j Ts`; the outputs are the command for [t, t+h): for
//!   h = Ts the tick's command, for k > 1 the mean of the k tick commands (the
//!   constant thrust with the same impulse over the step). `ref.*` is the
//!   reference at `t`, `triggered` whether any tick of the step started a solve.
//!   Tick times are `tick * Ts` from the start, counted internally, so a master's
//!   accumulated `t` does not perturb the reference.
//! - A sample with a non-finite input is lost: the last quantized state is held,
//!   a warning is logged (fmi2Warning), outputs stay finite; `rejectedSamples`
//!   counts such samples.
//! - `link.*` parameters put the acoustic link of `controller::link` between the
//!   inputs and the controller (all zero: no link, the default): the inputs are the
//!   sensors' readings, quantized and sent by the link's sensor side; each tick the
//!   controller gets the newest delivered state, rolled forward over its age (with
//!   `link.compensateLatency`), or a lost sample. The same code as the scenario
//!   runner's `run_linked`, so an FMU run and a Rust run agree bit for bit.
//! - The variables, their value references and descriptions: `variables.rs`.
//! - FMU state (`snapshot.rs`): parameters, inputs (non-finite ones as set),
//!   outputs, a [`controller::docking::ControllerSnapshot`] and the link's memory;
//!   on restore the controller and link are rebuilt from the stored parameters
//!   and initial inputs (planning is deterministic) unless the instance already
//!   holds that run, and the memory is checked against them and restored into
//!   it: the run continues bit for bit. A state that does not fit is refused
//!   (fmi2Error naming the field).

use controller::docking::DockingController;
// The FMU keeps `measurement.frozen_after` at its default; `guard.enabled` turns
// the check (and the gate) on or off.
use controller::faults::DEFAULT_FROZEN_AFTER;
use controller::feedback::DockState;
use controller::frames::wrap_angle;
use controller::link::LinkedSensor;
use controller::scenario::whole_ticks;
use controller::{DockMotion, Error, State, Thrust, Uuv};
use fmi2::{DefaultExperiment, Log, Model, ModelInfo, Variable};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

mod params;
mod snapshot;
mod variables;
use params::{describe, Params};

pub(crate) use controller::model::STATE_NAMES;
/// The dock inputs are the first six state channels' quantities for the HOV.
pub(crate) const HOV_NAMES: [&str; 6] = [
    STATE_NAMES[0],
    STATE_NAMES[1],
    STATE_NAMES[2],
    STATE_NAMES[3],
    STATE_NAMES[4],
    STATE_NAMES[5],
];

/// The inputs at `fmi2ExitInitializationMode`, from which the reference is planned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Start {
    uuv: [f64; 8],
    hov: [f64; 6],
}

/// Everything the master sees plus what defines the run; part of the FMU state.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Data {
    uuv: [f64; 8],
    hov: [f64; 6],
    thrust: [f64; 6],
    tau: [f64; 4],
    reference: [f64; 8],
    triggered: bool,
    local_mode: bool,
    solves: i32,
    transmissions: i32,
    solver_failures: i32,
    rejected_samples: i32,
    frozen_samples: i32,
    gated_samples: i32,
    link_messages_lost: i32,
    link_bits_sent: i32,
    params: Params,
    /// Set by `fmi2ExitInitializationMode`.
    start: Option<Start>,
    /// Internal ticks run so far; tick j runs at `j * Ts` after the start.
    ticks: u64,
}

/// The run the instance holds: built from `(params, start)`.
struct Run {
    params: Params,
    start: Start,
    ctrl: DockingController,
    /// The nominal model: its thrusters turn commands into `tau.*`, and the link's
    /// latency compensation rolls states forward on it.
    model: Uuv,
    /// The acoustic link, if the `link.*` parameters ask for one.
    link: Option<LinkedSensor>,
}

impl Run {
    /// `held` if it is the run planned from these parameters and inputs (planning
    /// takes a while), else that run planned afresh.
    fn reuse_or_build(held: Option<Run>, params: &Params, start: &Start) -> Result<Self, String> {
        match held.filter(|r| r.params == *params && r.start == *start) {
            Some(run) => Ok(run),
            None => Self::build(params, start),
        }
    }

    fn build(params: &Params, start: &Start) -> Result<Self, String> {
        let (kind, mut settings) = params.settings()?;
        let link = match params.link.settings()? {
            None => None,
            Some(l) => {
                // The sensor side quantizes; the controller gets the state as sent.
                let sensor = LinkedSensor::new(l, &settings.feedback, settings.nmpc.dt)
                    .map_err(|e| format!("parameter `link.{}`: {}", e.field, e.message))?;
                settings.feedback.quantize = false;
                Some(sensor)
            }
        };
        let mut uuv0 = State::from(start.uuv);
        uuv0[3] = heading(uuv0[3]);
        let h = &start.hov;
        let dock = DockMotion {
            pose0: [h[0], h[1], h[2], heading(h[3])],
            u: h[4],
            v: h[5],
        };
        let mut ctrl =
            DockingController::new(kind, &settings, &uuv0, &dock).map_err(|e| match e {
                Error::Config(c) => describe(&c.field, &c.message),
                Error::Infeasible(m) => format!(
                    "no docking reference within Td = {} s from the inputs at initialization: {m}",
                    params.td
                ),
                Error::Solver(m) => format!("planning the docking reference failed: {m}"),
            })?;
        // The per-solve history grows by one entry per solve (several MB over an
        // hour); the FMU reports only counters, so it keeps memory flat instead.
        ctrl.set_history(false);
        Ok(Self {
            params: params.clone(),
            start: start.clone(),
            ctrl,
            model: settings.uuv().map_err(|e| e.to_string())?,
            link,
        })
    }
}

/// A heading inside (-pi, pi] as is (bit for bit), any other wrapped into it.
fn heading(a: f64) -> f64 {
    if a > -PI && a <= PI {
        a
    } else {
        wrap_angle(a)
    }
}

fn count(n: u64) -> i32 {
    n.min(i32::MAX as u64) as i32
}

pub struct Controller {
    data: Data,
    run: Option<Run>,
}

impl Controller {
    fn publish(&mut self) {
        let Some(run) = &self.run else { return };
        let c = &run.ctrl;
        let st = c.stats();
        self.data.solves = count(st.solves);
        self.data.solver_failures = count(st.solver_failures);
        self.data.rejected_samples = count(c.feedback().lost_samples());
        self.data.frozen_samples = count(st.measurement.frozen);
        self.data.gated_samples = count(st.measurement.rejected);
        match &run.link {
            None => self.data.transmissions = count(c.transmissions()),
            Some(link) => {
                let ls = link.stats();
                self.data.transmissions = count(ls.channel_updates);
                self.data.link_messages_lost = count(ls.messages_lost);
                self.data.link_bits_sent = count(ls.bits_sent);
            }
        }
    }

    /// The inputs as set, from which a run is planned.
    fn inputs(&self) -> Start {
        Start {
            uuv: self.data.uuv,
            hov: self.data.hov,
        }
    }

    fn non_finite_inputs(&self) -> Vec<String> {
        let uuv = (0..8)
            .filter(|&i| !self.data.uuv[i].is_finite())
            .map(|i| format!("uuv.{}", STATE_NAMES[i]));
        let hov = (0..6)
            .filter(|&i| !self.data.hov[i].is_finite())
            .map(|i| format!("hov.{}", HOV_NAMES[i]));
        uuv.chain(hov).collect()
    }
}

impl Model for Controller {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "etqmpc",
        model_name: "etqmpc",
        description: "Docking controller for a UUV and a moving HOV: event-triggered quantized NMPC (ETQMPC), periodic NMPC or backstepping",
        version: env!("CARGO_PKG_VERSION"),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 20.0,
            step_size: 0.01,
        },
    };

    fn variables() -> Vec<Variable<Self>> {
        Self::variable_table()
    }

    fn new() -> Self {
        let dock = DockMotion::default();
        Self {
            data: Data {
                uuv: [0.0; 8],
                hov: [
                    dock.pose0[0],
                    dock.pose0[1],
                    dock.pose0[2],
                    dock.pose0[3],
                    dock.u,
                    dock.v,
                ],
                thrust: [0.0; 6],
                tau: [0.0; 4],
                reference: [0.0; 8],
                triggered: false,
                local_mode: false,
                solves: 0,
                transmissions: 0,
                solver_failures: 0,
                rejected_samples: 0,
                frozen_samples: 0,
                gated_samples: 0,
                link_messages_lost: 0,
                link_bits_sent: 0,
                params: Params::default(),
                start: None,
                ticks: 0,
            },
            run: None,
        }
    }

    /// `ref.*` are InitialUnknowns: in Initialization Mode they read the reference
    /// at the start, planned from the parameters and inputs set so far. The run is
    /// kept for `fmi2ExitInitializationMode` (planning takes a while) and planned
    /// again only when a parameter or input changed. Where it cannot be planned
    /// yet, `ref.*` read 0 (their start values, as before any plan);
    /// `fmi2ExitInitializationMode` names the reason.
    fn calculate_initial_unknowns(&mut self) {
        let start = self.inputs();
        self.run = Run::reuse_or_build(self.run.take(), &self.data.params, &start).ok();
        self.data.reference = match &self.run {
            Some(run) => run.ctrl.plan().reference(0.0).into(),
            None => [0.0; 8],
        };
    }

    fn exit_initialization(&mut self, log: &mut Log) -> Result<(), String> {
        let start = self.inputs();
        let run = Run::reuse_or_build(self.run.take(), &self.data.params, &start)?;
        for caveat in run.ctrl.caveats() {
            log.warning(format!("parameter {caveat}"));
        }
        let x_d = run.ctrl.plan().reference(0.0);
        self.data.reference.copy_from_slice(x_d.as_slice());
        self.data.thrust = [0.0; 6];
        self.data.tau = [0.0; 4];
        self.data.triggered = false;
        self.data.local_mode = false;
        self.data.start = Some(start);
        self.data.ticks = 0;
        self.run = Some(run);
        self.publish();
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, log: &mut Log) -> Result<(), String> {
        let ts = self.data.params.ts;
        let Some(k) = whole_ticks(h, ts) else {
            return Err(format!(
                "communication step h = {h} s is not a positive integer multiple of Ts = {ts} s \
                 (h / Ts = {}); use h = k * Ts, k = 1, 2, ...",
                h / ts
            ));
        };
        if k > 1e7 {
            return Err(format!(
                "communication step h = {h} s is {k} ticks of Ts; at most 1e7"
            ));
        }
        let lost = self.non_finite_inputs();
        if !lost.is_empty() {
            log.warning(format!(
                "non-finite input(s) {} at t = {t} s: sample treated as lost, last quantized state held",
                lost.join(", ")
            ));
        }
        let d = &self.data;
        let mut x = State::from(d.uuv);
        x[3] = heading(x[3]);
        let dock = DockState {
            pose: [d.hov[0], d.hov[1], d.hov[2], heading(d.hov[3])],
            u: d.hov[4],
            v: d.hov[5],
        };
        let run = self
            .run
            .as_mut()
            .ok_or("no controller: fmi2ExitInitializationMode did not succeed")?;
        let k = k as usize;
        let mut sum = Thrust::zeros();
        let mut triggered = false;
        let guarded = |c: &DockingController| {
            let m = &c.stats().measurement;
            (m.frozen, m.rejected)
        };
        let guarded_before = guarded(&run.ctrl);
        for j in 0..k {
            let t_tick = self.data.ticks as f64 * ts;
            // The inputs are one sample, held over the step's ticks: its later
            // ticks are no new samples of a frozen sensor.
            let tick = |c: &mut DockingController, x: &State| {
                if j == 0 {
                    c.step(t_tick, x, &dock)
                } else {
                    c.step_held(t_tick, x, &dock)
                }
            };
            let out = match &mut run.link {
                None => tick(&mut run.ctrl, &x),
                Some(link) => {
                    let x_d = run.ctrl.plan().reference(t_tick);
                    let x_meas = link.sample(&x, &dock, &x_d, &run.model);
                    let out = tick(&mut run.ctrl, &x_meas);
                    link.record(&out.thrust);
                    out
                }
            };
            self.data.ticks += 1;
            if j == 0 {
                self.data.reference.copy_from_slice(out.x_d.as_slice());
                sum = out.thrust;
            } else {
                sum += out.thrust;
            }
            triggered |= out.triggered();
            self.data.local_mode = out.local_mode;
        }
        let (frozen, gated) = guarded(&run.ctrl);
        let (frozen, gated) = (frozen - guarded_before.0, gated - guarded_before.1);
        if frozen + gated > 0 {
            log.warning(format!(
                "measurement guard at t = {t} s: {frozen} tick(s) on a sample taken as frozen \
                 (bit-identical at {DEFAULT_FROZEN_AFTER} communication points in a row), {gated} on a sample \
                 the plausibility gate rejected; the controller used its model's prediction \
                 instead (parameter `guard.enabled` = false turns the guard off)"
            ));
        }
        let umax = run.model.thrusters().u_max();
        let thrust = if k == 1 {
            sum
        } else {
            (sum / k as f64).map(|v| v.clamp(-umax, umax))
        };
        let tau = run.model.thrusters().wrench(&thrust);
        self.data.thrust.copy_from_slice(thrust.as_slice());
        self.data.tau.copy_from_slice(tau.as_slice());
        self.data.triggered = triggered;
        self.publish();
        Ok(())
    }

    fn save_state(&self) -> Result<Vec<u8>, String> {
        snapshot::save(self)
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        snapshot::load(self, bytes)
    }
}

fmi2::export_fmi2!(Controller);

#[cfg(test)]
mod tests {
    use super::*;
    use controller::thrusters::WRENCH_NAMES;
    use fmi2::xml;

    /// README.md shows `etqmpc.fmu`'s variables as `fmu-pack --markdown etqmpc` prints them.
    #[test]
    fn readme_shows_this_variable_table() {
        xml::documented_in::<Controller>(include_str!("../../../README.md")).unwrap();
    }

    #[test]
    fn table_is_valid_and_names_match_spec() {
        let vars = Controller::variables();
        fmi2::vars::validate(&vars).unwrap();
        let names: Vec<&str> = vars.iter().map(|v| v.name.as_str()).collect();
        let mut expected: Vec<String> = STATE_NAMES.iter().map(|n| format!("uuv.{n}")).collect();
        expected.extend(HOV_NAMES.iter().map(|n| format!("hov.{n}")));
        expected.extend((1..=6).map(|i| format!("thrust[{i}]")));
        expected.extend(WRENCH_NAMES.iter().map(|n| format!("tau.{n}")));
        expected.extend(STATE_NAMES.iter().map(|n| format!("ref.{n}")));
        for n in [
            "triggered",
            "localMode",
            "solves",
            "transmissions",
            "solverFailures",
            "rejectedSamples",
            "controller",
            "Ts",
            "N",
            "sigma",
            "Td",
            "thrustMax",
            "quant.xmin",
            "quant.delta",
            "quantize",
            "quant.frame",
            "link.loss",
            "link.burstLength",
            "link.latency",
            "link.bandwidth",
            "link.seed",
            "link.compensateLatency",
            "link.messagesLost",
            "link.bitsSent",
            "nmpc.qpActiveSet",
            "nmpc.qpFirstActiveSetMinHorizon",
            "nmpc.lawWarmStartMinHorizon",
            "nmpc.adjointIterationsMinHorizon",
            "nmpc.rti",
            "guard.frozenSamples",
            "guard.gatedSamples",
            "guard.enabled",
        ] {
            expected.push(n.into());
        }
        assert_eq!(names, expected);
    }

    #[test]
    fn headings_in_range_pass_untouched() {
        for a in [0.3, -0.3, PI, -PI + 1e-12, 1e-300] {
            assert_eq!(heading(a).to_bits(), a.to_bits());
        }
        assert!((heading(0.3 + 2.0 * PI) - 0.3).abs() < 1e-15);
        assert_eq!(heading(-PI), wrap_angle(-PI));
    }

    #[test]
    fn model_description_has_every_output() {
        let md = xml::model_description::<Controller>();
        assert!(md.contains(r#"modelIdentifier="etqmpc""#));
        // 6 thrust + 4 tau + 8 ref + 2 Booleans + 6 counters + 2 of the guard.
        assert_eq!(xml::output_indices(&Controller::variables()).len(), 28);
        assert!(md.contains(r#"<ScalarVariable name="quant.frame""#));
    }
}
