//! The SQP loop of the NMPC (SPEC §5): multiple shooting over RK4, Gauss-Newton
//! Hessian (the cost is quadratic, so its Hessian is exact; the dynamics'
//! curvature is dropped), warm start from the shifted previous plan, a step-size
//! based KKT stop, an iteration cap, and a real-time-iteration mode.
//!
//! All buffers are sized at construction; a solve allocates nothing of ours.

use super::qp::{ClarabelQp, Linearization, QpData, QpOutcome, QpSolution, QpStatus};
use super::riccati::RiccatiQp;
use super::settings::{NmpcSettings, QpSolverKind};
use crate::error::ConfigError;
use crate::model::{InputJacobian, State, StateJacobian, Uuv};
use crate::thrusters::{Thrust, Wrench};
use serde::{Deserialize, Serialize};

mod linearize;
mod step;
pub use step::rollout;

/// Why a solve did not produce a plan (the caller falls back, SPEC §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SolveFailure {
    /// The QP solver (after the fallback, if any) ended with a status other than solved.
    Qp(QpStatus),
    /// A non-finite number appeared in the step or the plan.
    NonFinite,
}

impl std::fmt::Display for SolveFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SolveFailure::Qp(s) => write!(f, "QP status {s:?}"),
            SolveFailure::NonFinite => write!(f, "non-finite numbers in the SQP iterate"),
        }
    }
}

/// Statistics of a successful solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveInfo {
    /// SQP iterations (QPs solved).
    pub iterations: usize,
    /// Interior-point iterations summed over the QPs.
    pub qp_iterations: u32,
    /// Last stop measure: max of the largest defect and the cost change of the
    /// last step relative to max(1, cost).
    pub kkt: f64,
    /// Whether the KKT tolerance was met (always false in RTI mode after one QP
    /// unless the first step was already below it).
    pub converged: bool,
    /// NLP cost of the plan.
    pub cost: f64,
    /// Terminal-set slack (> 0: the terminal constraint is softened).
    pub terminal_slack: f64,
    /// Largest velocity-box slack.
    pub box_slack: f64,
    /// QPs of this solve that the Riccati solver handed to Clarabel.
    pub qp_fallbacks: u32,
    /// QPs of this solve that the active-set Newton solved (`qp_active_set`),
    /// its crossover from the interior point and its polish of the interior
    /// point's answer included.
    pub qp_active_set: u32,
    /// Of `qp_active_set`, the QPs the crossover solved.
    pub qp_crossover: u32,
    /// Of `qp_active_set`, the interior point's answers the Newton polished.
    pub qp_polished: u32,
    /// Whether the SQP started from the law's rollout ([`Nmpc::solve_from_law`]).
    pub law_guess: bool,
    /// Whether it started on the references, with the law's rollout thrust
    /// ([`Nmpc::solve_from_law`]'s third guess).
    pub reference_guess: bool,
    /// Of `iterations`, those that kept the Jacobians
    /// ([`NmpcSettings::adjoint_iterations_min_horizon`]).
    pub adjoint_iterations: usize,
}

/// Largest relative cost change of the last step after which the next
/// iteration may keep the Jacobians. The kept ones are that step away from the
/// guess, and their error slows the iteration in proportion: at N = 100 the
/// second step changes the cost by about 7e-6, the first by about 0.4.
const ADJOINT_MAX_CHANGE: f64 = 1e-4;

/// The QP solver(s) behind the SQP.
enum QpBackend {
    Clarabel(ClarabelQp),
    /// The structured solver, with Clarabel set up beside it as the fallback.
    Riccati {
        riccati: Box<RiccatiQp>,
        fallback: ClarabelQp,
    },
}

/// The part of an [`Nmpc`] that carries over from one solve to the next: the last
/// plan (warm start, trigger prediction, open-loop thrust). Everything else is
/// rebuilt by each solve, and the QP is set up on a canonical linearisation at
/// construction, so a fresh `Nmpc` with these buffers imported computes
/// bit-identical results (FMU state snapshots).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanBuffers {
    /// `Xhat*(t_k + j dt | t_k)`, j = 0..=N.
    pub xs: Vec<State>,
    /// `U*(j | t_k)`, j = 0..N-1.
    pub us: Vec<Thrust>,
    pub has_plan: bool,
}

/// Nonlinear MPC over the nominal model.
pub struct Nmpc {
    settings: NmpcSettings,
    model: Uuv,
    qp: QpBackend,
    data: QpData,
    step: QpSolution,
    fallbacks: u64,
    refs: Vec<State>,
    xs: Vec<State>,
    us: Vec<Thrust>,
    errors: Vec<State>,
    a: Vec<StateJacobian>,
    b: Vec<InputJacobian>,
    defects: Vec<State>,
    trial_xs: Vec<State>,
    trial_us: Vec<Thrust>,
    plan_xs: Vec<State>,
    plan_us: Vec<Thrust>,
    has_plan: bool,
}

impl Nmpc {
    pub fn new(settings: NmpcSettings, model: Uuv) -> Result<Self, ConfigError> {
        settings.validate()?;
        let n = settings.horizon;
        let qp = match settings.qp_solver {
            QpSolverKind::Clarabel => QpBackend::Clarabel(ClarabelQp::new(&settings)),
            QpSolverKind::Riccati => QpBackend::Riccati {
                riccati: Box::new(RiccatiQp::new(&settings)),
                fallback: ClarabelQp::new(&settings),
            },
        };
        let mut nmpc = Self {
            qp,
            data: QpData::new(&settings),
            step: QpSolution::new(n),
            fallbacks: 0,
            refs: vec![State::zeros(); n + 1],
            xs: vec![State::zeros(); n + 1],
            us: vec![Thrust::zeros(); n],
            errors: vec![State::zeros(); n + 1],
            a: vec![StateJacobian::zeros(); n],
            b: vec![InputJacobian::zeros(); n],
            defects: vec![State::zeros(); n],
            trial_xs: vec![State::zeros(); n + 1],
            trial_us: vec![Thrust::zeros(); n],
            plan_xs: vec![State::zeros(); n + 1],
            plan_us: vec![Thrust::zeros(); n],
            has_plan: false,
            settings,
            model,
        };
        nmpc.setup_canonical()?;
        Ok(nmpc)
    }

    /// Set the QP up on a fixed, representative linearisation: cruising at 1 m/s
    /// with some sway, heave and turn, 1 cm / 1 cm/s behind the reference.
    fn setup_canonical(&mut self) -> Result<(), ConfigError> {
        let x = State::from_column_slice(&[0.0, 0.0, 0.0, 0.3, 1.0, 0.2, 0.2, 0.1]);
        let e = State::from_element(0.01);
        let zero = Thrust::zeros();
        let u_max = self.model.thrusters().u_max();
        self.xs.iter_mut().for_each(|v| *v = x);
        self.errors.iter_mut().for_each(|v| *v = e);
        self.defects.iter_mut().for_each(|v| *v = State::zeros());
        let (_, a, b) =
            self.model
                .rk4_with_jacobians(&x, &zero, &Wrench::zeros(), self.settings.dt);
        self.a.iter_mut().for_each(|m| *m = a);
        self.b.iter_mut().for_each(|m| *m = b);
        self.data.fill(
            &self.settings,
            &Linearization {
                x0: &x,
                xs: &self.xs,
                us: &self.us,
                errors: &self.errors,
                a: &self.a,
                b: &self.b,
                defects: &self.defects,
                u_prev: &zero,
                u_max,
                jacobians_kept: false,
            },
        );
        let clarabel = match &mut self.qp {
            QpBackend::Clarabel(c) => c,
            QpBackend::Riccati { fallback, .. } => fallback,
        };
        clarabel
            .setup(&self.data)
            .map_err(|e| ConfigError::new("horizon", e))
    }

    /// Solve the QP in `data` into `step`: with the Riccati backend, fall back to
    /// Clarabel when it reports anything but solved (or a non-finite step).
    fn solve_qp(&mut self, info: &mut SolveInfo) -> QpOutcome {
        match &mut self.qp {
            QpBackend::Clarabel(c) => c.solve(&self.data, &mut self.step),
            QpBackend::Riccati { riccati, fallback } => {
                // After the first QP of a solve the next differs by one step: its
                // interior point starts from the last one's multipliers.
                let before = (
                    riccati.active_set_solves(),
                    riccati.crossover_solves(),
                    riccati.polish_solves(),
                );
                let outcome = if info.iterations > 0 {
                    riccati.solve_warm(&self.data, &mut self.step)
                } else {
                    riccati.solve(&self.data, &mut self.step)
                };
                info.qp_active_set += (riccati.active_set_solves() - before.0) as u32;
                info.qp_crossover += (riccati.crossover_solves() - before.1) as u32;
                info.qp_polished += (riccati.polish_solves() - before.2) as u32;
                if outcome.solved() && self.step.is_finite() {
                    return outcome;
                }
                self.fallbacks += 1;
                info.qp_fallbacks += 1;
                let second = fallback.solve(&self.data, &mut self.step);
                QpOutcome {
                    status: second.status,
                    iterations: outcome.iterations + second.iterations,
                }
            }
        }
    }

    /// QPs handed from the Riccati solver to Clarabel since construction.
    pub fn qp_fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// The last QP (data) and its solution: for tests and benchmarks.
    pub fn last_qp(&self) -> (&QpData, &QpSolution) {
        (&self.data, &self.step)
    }

    pub fn settings(&self) -> &NmpcSettings {
        &self.settings
    }

    pub fn horizon(&self) -> usize {
        self.settings.horizon
    }

    pub fn model(&self) -> &Uuv {
        &self.model
    }

    /// The reference `X_d(t + k dt)`, k = 0..=N, for the next solve; fill before `solve`.
    pub fn references_mut(&mut self) -> &mut [State] {
        &mut self.refs
    }

    /// Fill the references from a trajectory: `X_d(t + k dt) = reference(t + k dt)`,
    /// k = 0..=N, at the NMPC's own `dt`.
    pub fn sample_references(&mut self, t: f64, reference: impl Fn(f64) -> State) {
        let dt = self.settings.dt;
        for (k, r) in self.refs.iter_mut().enumerate() {
            *r = reference(t + k as f64 * dt);
        }
    }

    /// Predicted states `Xhat*(t_k + j dt | t_k)`, j = 0..=N, of the last successful solve
    /// (the nominal model rolled out under the planned thrust).
    pub fn predicted_states(&self) -> &[State] {
        &self.plan_xs
    }

    /// Planned thrusts `U*(j | t_k)`, j = 0..N-1, of the last successful solve.
    pub fn planned_thrust(&self) -> &[Thrust] {
        &self.plan_us
    }

    pub fn has_plan(&self) -> bool {
        self.has_plan
    }

    /// A copy of the plan buffers (see [`PlanBuffers`]).
    pub fn export_plan(&self) -> PlanBuffers {
        PlanBuffers {
            xs: self.plan_xs.clone(),
            us: self.plan_us.clone(),
            has_plan: self.has_plan,
        }
    }

    /// Restore plan buffers from [`Nmpc::export_plan`] of an instance with the same
    /// settings; rejects buffers of another horizon or with non-finite entries.
    pub fn import_plan(&mut self, plan: &PlanBuffers) -> Result<(), ConfigError> {
        let n = self.settings.horizon;
        if plan.xs.len() != n + 1 || plan.us.len() != n {
            return Err(ConfigError::new(
                "horizon",
                format!(
                    "plan buffers hold {} states and {} inputs, this NMPC needs {} and {n}",
                    plan.xs.len(),
                    plan.us.len(),
                    n + 1
                ),
            ));
        }
        let finite = plan.xs.iter().flatten().chain(plan.us.iter().flatten());
        if !finite.into_iter().all(|v| v.is_finite()) {
            return Err(ConfigError::new(
                "plan",
                "non-finite entry in the plan buffers",
            ));
        }
        self.plan_xs.copy_from_slice(&plan.xs);
        self.plan_us.copy_from_slice(&plan.us);
        self.has_plan = plan.has_plan;
        Ok(())
    }

    /// Forget the previous plan (the next solve starts cold).
    pub fn reset(&mut self) {
        self.has_plan = false;
    }

    /// Solve from the measured state `x0`. The initial guess is the previous plan
    /// shifted by `shift` ticks (cold: zero thrust), rolled out from `x0`.
    /// `u_prev` is the thrust applied just before (for the rate weight).
    /// On failure the previous plan is kept untouched.
    pub fn solve(
        &mut self,
        x0: &State,
        u_prev: &Thrust,
        shift: usize,
    ) -> Result<SolveInfo, SolveFailure> {
        self.check_inputs(x0)?;
        self.shifted_guess(x0, shift);
        self.iterate(x0, u_prev, None)
    }

    /// As [`Nmpc::solve`], but where the plan has run out (`shift >= N`: the
    /// shifted plan holds its last thrust over the whole horizon) and
    /// [`NmpcSettings::law_warm_start`] allows it, started from whichever of
    /// three guesses has the lowest NLP cost: the shifted plan, the rollout
    /// from `x0` along the references of a feedback law `law(x, x_ref)`
    /// ([`SolveInfo::law_guess`]), or the references themselves
    /// ([`SolveInfo::reference_guess`]), priced by the rollout of the thrust
    /// the law asks for on them, `law(x_ref, x_ref)` (its feedforward).
    /// Otherwise it is [`Nmpc::solve`].
    ///
    /// The third guess starts the SQP on the references: multiple shooting,
    /// states `X_d,k` (k >= 1) with their defects, so the first QP is
    /// linearised along the trajectory the plan should follow, and with the
    /// thrust of the law's rollout, so the bounds the law saturates are the
    /// ones the first QP's active-set Newton holds. The solve it is for: Case I
    /// at N = 100 on exact feedback, t = 6.54 s, where the vehicle leaves the
    /// terminal set with a velocity error the law answers by saturating (the
    /// law's rollout costs 2.2e8, the held thrust 1.5e8, the feedforward's
    /// rollout 1.1e8, the solution 80). From the held thrust it took 7 SQP and
    /// 21 QP iterations (the first two QPs 8 interior-point iterations each);
    /// on the references with the feedforward 7 and 11; with the law's thrust
    /// 5 and 5, every QP the Newton's. On the feedforward's rollout (single
    /// shooting) it took 8 and 27.
    /// With the local law: the dual-mode warm start. Measured on Case I at N = 100, exact feedback: the
    /// solves after the local law held the vehicle for a whole horizon took
    /// 6-7 SQP iterations and up to 9 ms from the held thrust, 4 from the law.
    /// Taken unconditionally, the law's guess made the SQP stop at a worse
    /// plan in the saturated phase of Case I at N = 5 with an input-rate
    /// weight (a 6.6 cm excursion, position MSE 3.8e-5 against 1.1e-5), where
    /// the law, far outside its terminal set, is the worse guess; the cost
    /// comparison keeps the held thrust there. Why it is on only from
    /// `NmpcSettings::law_warm_start_min_horizon` up: that setting's
    /// documentation.
    pub fn solve_from_law(
        &mut self,
        x0: &State,
        u_prev: &Thrust,
        shift: usize,
        law: impl Fn(&State, &State) -> Thrust,
    ) -> Result<SolveInfo, SolveFailure> {
        if shift < self.settings.horizon || !self.has_plan || !self.settings.law_warm_start() {
            return self.solve(x0, u_prev, shift);
        }
        self.check_inputs(x0)?;
        self.shifted_guess(x0, shift);
        let held_cost = self.cost(&self.xs, &self.us, u_prev);
        // The law's thrust on the references (its feedforward), priced by its rollout.
        let (dt, xs, us) = (self.settings.dt, &mut self.trial_xs, &mut self.trial_us);
        for (u, r) in us.iter_mut().zip(&self.refs) {
            *u = law(r, r);
        }
        rollout(&self.model, dt, x0, us, xs);
        let reference_cost = self.cost(&self.trial_xs, &self.trial_us, u_prev);
        // The law's rollout along the references.
        let (xs, us) = (&mut self.trial_xs, &mut self.trial_us);
        xs[0] = *x0;
        for k in 0..us.len() {
            us[k] = law(&xs[k], &self.refs[k]);
            xs[k + 1] = self.model.rk4(&xs[k], &us[k], &Wrench::zeros(), dt);
        }
        // (A non-finite guess compares false and is not taken; the references
        // start with the law's thrust, so they need its rollout priced.)
        let law_cost = self.cost(&self.trial_xs, &self.trial_us, u_prev);
        let on_references = law_cost.is_finite() && reference_cost < law_cost.min(held_cost);
        let from_law = !on_references && law_cost < held_cost;
        if on_references || from_law {
            std::mem::swap(&mut self.xs, &mut self.trial_xs);
            std::mem::swap(&mut self.us, &mut self.trial_us);
        }
        if on_references {
            self.xs[1..].copy_from_slice(&self.refs[1..]);
        }
        // The line search prices its trials against the rollout of the thrust
        // it starts from.
        let guess_cost = if on_references || from_law {
            law_cost
        } else {
            held_cost
        };
        let mut info = self.iterate(x0, u_prev, Some(guess_cost))?;
        info.law_guess = from_law;
        info.reference_guess = on_references;
        Ok(info)
    }

    /// The previous plan shifted by `shift` ticks (its last thrust held;
    /// cold: zero thrust), rolled out from `x0`, into `us`, `xs`.
    fn shifted_guess(&mut self, x0: &State, shift: usize) {
        let n = self.settings.horizon;
        for k in 0..n {
            self.us[k] = if self.has_plan {
                self.plan_us[(k + shift).min(n - 1)]
            } else {
                Thrust::zeros()
            };
        }
        rollout(&self.model, self.settings.dt, x0, &self.us, &mut self.xs);
    }

    fn check_inputs(&self, x0: &State) -> Result<(), SolveFailure> {
        if !x0.iter().all(|v| v.is_finite()) || !self.refs.iter().flatten().all(|v| v.is_finite()) {
            return Err(SolveFailure::NonFinite);
        }
        Ok(())
    }

    /// The SQP iterations from the guess in `us`, `xs` (its NLP cost
    /// `guess_cost` where the caller has it already); on success the result
    /// becomes the plan.
    fn iterate(
        &mut self,
        x0: &State,
        u_prev: &Thrust,
        guess_cost: Option<f64>,
    ) -> Result<SolveInfo, SolveFailure> {
        let u_max = self.model.thrusters().u_max();
        let max_iter = if self.settings.rti {
            1
        } else {
            self.settings.max_iter
        };
        let mut info = SolveInfo::default();
        let mut converged = false;
        let mut last_change = f64::INFINITY;
        // The NLP cost of the guess: after the first step, the last step's end.
        let mut cost_before = guess_cost.unwrap_or_else(|| self.cost(&self.xs, &self.us, u_prev));
        for it in 0..max_iter {
            let keep =
                it >= 2 && last_change <= ADJOINT_MAX_CHANGE && self.adjoint_iteration_applies();
            if keep {
                self.refresh_errors();
            } else {
                self.linearize();
            }
            self.data.fill(
                &self.settings,
                &Linearization {
                    x0,
                    xs: &self.xs,
                    us: &self.us,
                    errors: &self.errors,
                    a: &self.a,
                    b: &self.b,
                    defects: &self.defects,
                    u_prev,
                    u_max,
                    jacobians_kept: keep,
                },
            );
            if keep {
                self.correct_gradient();
                info.adjoint_iterations += 1;
            }
            let outcome = self.solve_qp(&mut info);
            info.iterations += 1;
            info.qp_iterations += outcome.iterations;
            if !outcome.solved() {
                return Err(SolveFailure::Qp(outcome.status));
            }
            if !self.step.is_finite() {
                return Err(SolveFailure::NonFinite);
            }
            // Stop measure: the largest defect of the linearisation point and the
            // relative change of the (softened) NLP cost over the step. Thrust steps
            // are not in it: with R = 1e-4 the cost is nearly flat along Theta's null
            // space, where the QP fixes U only to ~1e-3 N while the cost is settled.
            let defect = self
                .defects
                .iter()
                .flatten()
                .fold(0.0_f64, |m, v| m.max(v.abs()));
            info.terminal_slack = self.step.st.max(0.0);
            info.box_slack = self.step.max_box_slack();
            let cost_after = if self.settings.line_search {
                self.line_search(x0, u_prev, cost_before)
            } else {
                self.apply_step(1.0);
                self.cost(&self.xs, &self.us, u_prev)
            };
            last_change = (cost_after - cost_before).abs() / cost_before.max(1.0);
            cost_before = cost_after;
            let measure = defect.max(last_change);
            info.kkt = measure;
            if measure <= self.settings.kkt_tol {
                converged = true;
                break;
            }
        }
        info.converged = converged;
        // Thrust bounds hold up to the QP tolerance; clip the rounding away.
        for u in self.us.iter_mut() {
            u.iter_mut().for_each(|v| *v = v.clamp(-u_max, u_max));
        }
        rollout(
            &self.model,
            self.settings.dt,
            x0,
            &self.us,
            &mut self.trial_xs,
        );
        if !self.trial_xs.iter().flatten().all(|v| v.is_finite()) {
            return Err(SolveFailure::NonFinite);
        }
        info.cost = self.cost(&self.trial_xs, &self.us, u_prev);
        self.plan_xs.copy_from_slice(&self.trial_xs);
        self.plan_us.copy_from_slice(&self.us);
        self.has_plan = true;
        Ok(info)
    }
}

#[cfg(test)]
mod tests;
