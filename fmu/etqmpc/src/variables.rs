//! The FMU's variable table, the single source of truth for the value
//! references, the accessors and the generated `modelDescription.xml`: SPEC
//! §10's inputs, outputs and parameters, then those beyond it (weights,
//! geometry, bounds, the link, the guard), each with its unit and description.

use super::{Controller, HOV_NAMES};
use controller::faults::DEFAULT_FROZEN_AFTER;
use controller::model::{STATE_MEANINGS, STATE_NAMES, STATE_UNITS};
use controller::nmpc::{MIN_HORIZON_ALWAYS, MIN_HORIZON_NEVER};
use controller::thrusters::{WRENCH_NAMES, WRENCH_UNITS};
use fmi2::Variable;

const HOV_UNITS: [&str; 6] = [
    STATE_UNITS[0],
    STATE_UNITS[1],
    STATE_UNITS[2],
    STATE_UNITS[3],
    STATE_UNITS[4],
    STATE_UNITS[5],
];
const HOV_MEANING: [&str; 6] = [
    "north position of the dock origin O (NED)",
    "east position of O (NED)",
    "depth of O (NED, down)",
    "heading of the HOV",
    "surge velocity of the HOV (body)",
    "sway velocity of the HOV (body)",
];

/// An Integer output: name, field, description.
type Counter = (&'static str, fn(&mut Controller) -> &mut i32, &'static str);

/// A `*MinHorizon` parameter: its name, its place, the feature it switches on
/// from its horizon up, and a note on where that pays.
type MinHorizon = (
    &'static str,
    fn(&mut Controller) -> &mut i32,
    &'static str,
    &'static str,
);

impl Controller {
    /// Every variable of the controller FMU; a variable's value reference is its
    /// index here (`fmi2::vars`), so a new one goes at the end.
    pub(crate) fn variable_table() -> Vec<Variable<Self>> {
        let mut v = Vec::new();
        for i in 0..8 {
            v.push(
                Variable::real(format!("uuv.{}", STATE_NAMES[i]), move |m: &mut Self| {
                    &mut m.data.uuv[i]
                })
                .input()
                .unit(STATE_UNITS[i])
                .describe(format!(
                    "measured UUV state `{}` (SPEC §1): {}",
                    STATE_NAMES[i], STATE_MEANINGS[i]
                )),
            );
        }
        for i in 0..6 {
            v.push(
                Variable::real(format!("hov.{}", HOV_NAMES[i]), move |m: &mut Self| {
                    &mut m.data.hov[i]
                })
                .input()
                .unit(HOV_UNITS[i])
                .describe(HOV_MEANING[i]),
            );
        }
        for i in 0..6 {
            v.push(
                Variable::real(format!("thrust[{}]", i + 1), move |m: &mut Self| {
                    &mut m.data.thrust[i]
                })
                .output()
                .unit("N")
                .describe(format!(
                    "command of thruster T{} for the step, within +-thrustMax",
                    i + 1
                )),
            );
        }
        for i in 0..4 {
            v.push(
                Variable::real(format!("tau.{}", WRENCH_NAMES[i]), move |m: &mut Self| {
                    &mut m.data.tau[i]
                })
                .output()
                .unit(WRENCH_UNITS[i])
                .describe("body wrench of the command, Theta * thrust"),
            );
        }
        for i in 0..8 {
            v.push(
                Variable::real(format!("ref.{}", STATE_NAMES[i]), move |m: &mut Self| {
                    &mut m.data.reference[i]
                })
                .output()
                .unit(STATE_UNITS[i])
                .describe("reference state X_d at the step's start"),
            );
        }
        v.push(
            Variable::boolean("triggered", |m: &mut Self| &mut m.data.triggered)
                .output()
                .describe("a tick of this step started a new NMPC solve"),
        );
        v.push(
            Variable::boolean("localMode", |m: &mut Self| &mut m.data.local_mode)
                .output()
                .describe("the last tick ran the dual-mode local law"),
        );
        let counters: [Counter; 4] = [
            ("solves", |m| &mut m.data.solves, "NMPC solves so far"),
            (
                "transmissions",
                |m| &mut m.data.transmissions,
                "transmitted quantized channel updates so far (with a link: sent over it)",
            ),
            (
                "solverFailures",
                |m| &mut m.data.solver_failures,
                "failed solves (SPEC §5 fallback) so far",
            ),
            (
                "rejectedSamples",
                |m| &mut m.data.rejected_samples,
                "samples lost to non-finite values or, with a link, ticks at which nothing arrived",
            ),
        ];
        for (name, place, what) in counters {
            v.push(Variable::integer(name, place).output().describe(what));
        }
        v.push(
            Variable::integer("controller", |m: &mut Self| &mut m.data.params.controller)
                .parameter()
                .describe("control law: 0 etqmpc, 1 mpc (solve every tick), 2 bsc (backstepping)"),
        );
        v.push(
            Variable::real("Ts", |m: &mut Self| &mut m.data.params.ts)
                .parameter()
                .unit("s")
                .describe("control period delta; communication steps must be multiples of it"),
        );
        v.push(
            Variable::integer("N", |m: &mut Self| &mut m.data.params.n)
                .parameter()
                .describe("NMPC horizon in ticks"),
        );
        v.push(
            Variable::real("sigma", |m: &mut Self| &mut m.data.params.sigma)
                .parameter()
                .describe("event-trigger level on ||X_q - Xhat*||_W"),
        );
        v.push(
            Variable::real("Td", |m: &mut Self| &mut m.data.params.td)
                .parameter()
                .unit("s")
                .describe("docking time of the planned reference"),
        );
        v.push(
            Variable::real("thrustMax", |m: &mut Self| &mut m.data.params.thrust_max)
                .parameter()
                .unit("N")
                .describe("thruster bound Umax"),
        );
        v.push(
            Variable::real("quant.xmin", |m: &mut Self| &mut m.data.params.quant_xmin)
                .parameter()
                .describe("smallest quantizer level Xmin (units of each channel)"),
        );
        v.push(
            Variable::real("quant.delta", |m: &mut Self| &mut m.data.params.quant_delta)
                .parameter()
                .describe("quantizer half-level ratio delta_q, in (0, 1)"),
        );
        v.push(
            Variable::boolean("quantize", |m: &mut Self| &mut m.data.params.quantize)
                .parameter()
                .describe("quantize the feedback (false: exact state)"),
        );
        v.push(
            Variable::integer("quant.frame", |m: &mut Self| &mut m.data.params.quant_frame)
                .parameter()
                .describe("what is quantized: 0 absolute, 1 dock_relative, 2 error"),
        );
        v.push(
            Variable::real("link.loss", |m: &mut Self| &mut m.data.params.link.loss)
                .parameter()
                .describe("acoustic link: mean fraction of messages lost, in [0, 1] (0 with latency and bandwidth 0: no link)"),
        );
        v.push(
            Variable::real("link.burstLength", |m: &mut Self| {
                &mut m.data.params.link.burst_length
            })
            .parameter()
            .describe("mean loss burst in messages (Gilbert model); 0: independent loss"),
        );
        v.push(
            Variable::real("link.latency", |m: &mut Self| {
                &mut m.data.params.link.latency
            })
            .parameter()
            .unit("s")
            .describe("delay from the end of a message's transmission to its arrival, in [0, 10]"),
        );
        v.push(
            Variable::real("link.bandwidth", |m: &mut Self| {
                &mut m.data.params.link.bandwidth
            })
            .parameter()
            .unit("bit/s")
            .describe("link capacity; 0: unlimited"),
        );
        v.push(
            Variable::integer("link.seed", |m: &mut Self| &mut m.data.params.link.seed)
                .parameter()
                .describe("seed of the link's loss draws, >= 0"),
        );
        v.push(
            Variable::boolean("link.compensateLatency", |m: &mut Self| {
                &mut m.data.params.link.compensate_latency
            })
            .parameter()
            .describe("roll each delivered state forward over its age on the nominal model"),
        );
        // Last, so that the value references of the SPEC §10 variables stay as they were.
        let link_counters: [Counter; 2] = [
            (
                "link.messagesLost",
                |m| &mut m.data.link_messages_lost,
                "messages the link lost so far (0 without a link)",
            ),
            (
                "link.bitsSent",
                |m| &mut m.data.link_bits_sent,
                "bits put on the link so far (0 without a link)",
            ),
        ];
        for (name, place, what) in link_counters {
            v.push(Variable::integer(name, place).output().describe(what));
        }
        // After the link's, so that the earlier value references stay as they were.
        v.push(
            Variable::boolean("nmpc.qpActiveSet", |m: &mut Self| {
                &mut m.data.params.qp_active_set
            })
            .parameter()
            .describe(
                "solve the QPs after the first of each NMPC solve by an active-set Newton \
                 (verified; the interior point where it does not verify), and polish the interior \
                 point's answers by it; false: interior point only",
            ),
        );
        // The `*MinHorizon` parameters: a feature of the NMPC from a horizon up.
        let min_horizons: [MinHorizon; 3] = [
            (
                "nmpc.qpFirstActiveSetMinHorizon",
                |m| &mut m.data.params.qp_first_active_set_min_horizon,
                "try the active-set Newton on the first QP of each NMPC solve too, from the \
                 thrusts the warm start holds at a bound (verified, else the interior point)",
                "it pays where the terminal slack is rarely active; Case I: from N = 8",
            ),
            (
                "nmpc.lawWarmStartMinHorizon",
                |m| &mut m.data.params.law_warm_start_min_horizon,
                "an NMPC solve whose plan has run out starts from the cheapest of the local \
                 law's rollout along the references, holding the last thrust, and the \
                 references themselves (priced by the rollout of the law's thrust on them)",
                "it saves SQP iterations at long horizons; at N = 5 with sparse triggering \
                 Case I tracks worse with it",
            ),
            (
                "nmpc.adjointIterationsMinHorizon",
                |m| &mut m.data.params.adjoint_iterations_min_horizon,
                "the NMPC's SQP may keep its Jacobians and the QP's factorisation from the \
                 third iteration on, with the gradient corrected by an adjoint sweep (the same \
                 converged answer, cheaper iterations)",
                "it saves 6-18 % per solve from N = 10 up and nothing at N = 5",
            ),
        ];
        for (name, place, feature, note) in min_horizons {
            v.push(Variable::integer(name, place).parameter().describe(format!(
                "from this horizon N up, {feature}, in [{always}, {never}]: {always} at every \
                 N, {never} at none ({note})",
                always = MIN_HORIZON_ALWAYS,
                never = MIN_HORIZON_NEVER,
            )));
        }
        v.push(
            Variable::boolean("nmpc.rti", |m: &mut Self| &mut m.data.params.rti)
                .parameter()
                .describe(
                    "real-time iteration: each NMPC solve takes one SQP iteration (one QP from \
                     the shifted plan) instead of iterating to the KKT tolerance; with the event \
                     trigger for short horizons only (Case I: the same tracking up to N = 20 at \
                     0.7x the CPU; from N = 50 up far worse, as an unconverged plan triggers no \
                     re-solve)",
                ),
        );
        // The measurement guard (issue #7): what it did, and a switch.
        v.push(
            Variable::integer("guard.frozenSamples", |m: &mut Self| {
                &mut m.data.frozen_samples
            })
            .output()
            .describe(format!(
                "controller ticks on a sample the measurement guard took as frozen (uuv.* \
                 bit-identical at {DEFAULT_FROZEN_AFTER} communication points in a row), the model's \
                 prediction used instead"
            )),
        );
        v.push(
            Variable::integer("guard.gatedSamples", |m: &mut Self| {
                &mut m.data.gated_samples
            })
            .output()
            .describe(
                "controller ticks on a sample the measurement guard's plausibility gate \
                 rejected (further from the last accepted one than the vehicle can move), the \
                 model's prediction used instead",
            ),
        );
        v.push(
            Variable::boolean("guard.enabled", |m: &mut Self| &mut m.data.params.guard)
                .parameter()
                .describe(
                    "the measurement guard's frozen-sensor check and plausibility gate; false: \
                     every finite sample is used as it comes (non-finite ones are still lost)",
                ),
        );
        v
    }
}
