//! The interior-point loop (Mehrotra predictor-corrector, CVXOPT's `coneqp`
//! without the homogeneous embedding: with the slacks every QP is feasible),
//! with an iteration cap and checks for non-finite numbers and stalls.

use super::active_set::ActiveSet;
use super::cache::{Point, RiccatiCache};
use super::engine::Rhs;
use super::sparse;
use crate::nmpc::qp::{QpData, QpOutcome, QpSolution, QpStatus};
use crate::nmpc::settings::NmpcSettings;

/// Fraction of the step to the cone boundary taken.
const STEP: f64 = 0.99;
/// Steps shorter than this mean the method has stalled.
const MIN_STEP: f64 = 1e-10;
/// Smallest complementarity product `s z` of a warm start (a cold start has
/// about 1 in the solver's units). Interior-point iterations per solve of the
/// Case I ETQMPC run, against 31.6 cold: 21.8, 20.2, 21.3, 24.2 at 1e-3, 1e-2,
/// 0.1, 1 (the quantized run's trigger decisions move with any change, so
/// differences under ~10 % are noise); 0.1 sits inside the flat range.
const WARM_MU: f64 = 0.1;

/// With the active-set Newton on, an interior point whose residuals and
/// relative gap are below this hands over to the Newton once, on the set its
/// iterate suggests (the crossover); where that does not verify, it goes on
/// from the iterate it had. Chosen on the Case I ETQMPC run (counted with
/// temporary code): at 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 246, 482, 550, 581, 593
/// crossovers verify and 182, 122, 39, 11, 5 do not; the interior point's
/// iterations over the run are 9942, 7487, 6564, 6482, 6935 against 8297
/// without it, plus 1.5-1.7 thousand Newton factorisations (about half an
/// interior-point iteration's work each, estimated). Closed loop, three
/// alternating rounds (x86-64-v3): ETQMPC 0.0045-0.0048 CPU s per simulated s
/// at 1e-4 against 0.0055-0.0062 without, 0.0044-0.0061 at 1e-5 and 1e-6, which
/// lie within the rounds' spread of it; periodic MPC 0.0073-0.0089 against
/// 0.0100-0.0112.
const CROSSOVER_TOL: f64 = 1e-4;

/// The structured QP solver; `solve` allocates nothing.
pub struct RiccatiQp {
    cache: RiccatiCache,
    tol: f64,
    max_iter: u32,
    /// Whether `cache.pt` holds the interior-point solution of the last solve.
    warm_ready: bool,
    /// Whether QPs after the first try the active-set Newton, and the active
    /// set of the last solve (`set.ready`: it is that solution's).
    active_set: bool,
    /// Whether the first QP of a solve tries the Newton too
    /// ([`NmpcSettings::first_qp_active_set`]).
    first_active_set: bool,
    set: ActiveSet,
    /// The interior point's iterate, kept while a crossover or a polish is tried.
    saved: Point,
    /// QPs solved by the active-set Newton since construction, of those the
    /// ones its crossover from the interior point solved and the ones its
    /// polish of the interior point's answer solved, and the crossovers tried.
    active_set_solves: u64,
    crossover_solves: u64,
    polish_solves: u64,
    crossover_tries: u64,
}

impl RiccatiQp {
    pub fn new(settings: &NmpcSettings) -> Self {
        let mut qp = Self::with_tolerance(settings.horizon, settings.qp_tol, settings.qp_max_iter);
        qp.active_set = settings.qp_active_set;
        qp.first_active_set = settings.first_qp_active_set();
        qp
    }

    /// A solver for horizon `n`, stopping when the residuals (relative to the
    /// data) and the gap (relative to max(1, |objective|)) are below `tol`.
    pub fn with_tolerance(n: usize, tol: f64, max_iter: u32) -> Self {
        Self {
            cache: RiccatiCache::new(n),
            tol,
            max_iter,
            warm_ready: false,
            active_set: false,
            first_active_set: false,
            set: ActiveSet::new(n),
            saved: Point::new(n),
            active_set_solves: 0,
            crossover_solves: 0,
            polish_solves: 0,
            crossover_tries: 0,
        }
    }

    /// Whether the last solve ended on an active set that holds thrust bounds
    /// alone (the Newton's, verified, or the QP without inequalities): no
    /// velocity row held and the terminal cone inactive at its solution.
    pub fn solved_on_thrust_bounds(&self) -> bool {
        self.set.ready && self.set.on_thrust_bounds()
    }

    /// QPs solved by the active-set Newton since construction.
    pub fn active_set_solves(&self) -> u64 {
        self.active_set_solves
    }

    /// Of [`RiccatiQp::active_set_solves`], those the crossover solved.
    pub fn crossover_solves(&self) -> u64 {
        self.crossover_solves
    }

    /// Of [`RiccatiQp::active_set_solves`], the interior point's answers
    /// the Newton polished.
    pub fn polish_solves(&self) -> u64 {
        self.polish_solves
    }

    /// Crossovers tried since construction (verified or not).
    pub fn crossover_tries(&self) -> u64 {
        self.crossover_tries
    }

    /// Solve `data`; on success the solution is in `sol`. Any other status
    /// leaves `sol` unspecified (the caller falls back to Clarabel).
    ///
    /// With [`NmpcSettings::first_qp_active_set`] the active-set Newton is tried first, on the
    /// thrusts the linearisation point holds at a bound and the cone inactive
    /// (nothing from an earlier solve: the guess comes from the data alone, so
    /// FMU state snapshots stay exact); where it does not verify, the interior
    /// point as without it.
    pub fn solve(&mut self, data: &QpData, sol: &mut QpSolution) -> QpOutcome {
        self.set.ready = false;
        if let Some(failed) = self.check_and_load(data) {
            return failed;
        }
        if self.first_active_set {
            self.reset_point(data, false);
            self.cache.guess_held_thrusts(&mut self.set, self.tol);
            if let Some(outcome) = self.solve_on_set(data, sol, false) {
                return outcome;
            }
        }
        self.interior_point(data, sol, false)
    }

    /// The active-set Newton on `set`, from the point `reset_point` left or
    /// (`from_point`) from the crossover's iterate in `cache.pt`; the solution
    /// into `sol` where it verifies, else `None` (`set` then unspecified).
    /// Either way the point is no interior-point solution, so no later QP
    /// warm-starts from it (which would make a solve depend on an earlier
    /// one's multipliers).
    fn solve_on_set(
        &mut self,
        data: &QpData,
        sol: &mut QpSolution,
        from_point: bool,
    ) -> Option<QpOutcome> {
        self.warm_ready = false;
        let factorisations = self
            .cache
            .solve_active_set(data, &mut self.set, from_point)?;
        self.set.ready = true;
        self.active_set_solves += 1;
        self.write(data, sol);
        Some(QpOutcome {
            status: QpStatus::Solved,
            iterations: factorisations,
        })
    }

    /// The active-set Newton on the set the unfinished interior point in
    /// `cache.pt` suggests; the solution where it verifies, else `None` with
    /// the iterate (and its residuals) as they were.
    fn crossover(&mut self, data: &QpData, sol: &mut QpSolution) -> Option<QpOutcome> {
        if !self.cache.guess_active_set_midway(data, &mut self.set) {
            return None;
        }
        self.crossover_tries += 1;
        let outcome = self.newton_from_point(data, sol)?;
        self.crossover_solves += 1;
        Some(outcome)
    }

    /// The interior point's answer (solved or almost solved) polished: the
    /// active-set Newton on the set the answer holds active, from it. Where
    /// that verifies it is the face's exact optimum, else `None` with the
    /// answer and its residuals as they were. (An interior point fixes its
    /// primal point only to about the square root of its gap where
    /// complementarity is weak, and with a velocity slack active, whose
    /// multipliers are of `box_l1` = 1e6, its relative gap stalls near 5e-10
    /// and ends almost solved: 2e-7 from the exact solution at the median of
    /// the random saturated QPs, against 1e-15 polished.)
    fn polish(&mut self, data: &QpData, sol: &mut QpSolution) -> Option<QpOutcome> {
        if !self.cache.guess_active_set(&mut self.set) {
            return None;
        }
        let outcome = self.newton_from_point(data, sol)?;
        self.polish_solves += 1;
        Some(outcome)
    }

    /// The Newton on the set just guessed into `set`, from the interior
    /// point's point in `cache.pt`: the solution where it verifies, else
    /// `None` with the point and its residuals restored and no set ready.
    fn newton_from_point(&mut self, data: &QpData, sol: &mut QpSolution) -> Option<QpOutcome> {
        self.saved.assign(&self.cache.pt);
        if let Some(outcome) = self.solve_on_set(data, sol, true) {
            return Some(outcome);
        }
        self.cache.pt.assign(&self.saved);
        self.cache.residuals(data);
        self.set.ready = false;
        None
    }

    /// As [`RiccatiQp::solve`], for a QP that differs from the last one solved
    /// by one SQP step: the interior point starts from the last solve's
    /// multipliers and slacks where that one ended solved by the interior point
    /// (`RiccatiCache::warm_point`), and starts cold if the warm start ends
    /// short of solved (almost solved included: a warm start that breaks down
    /// early can stop at a point a cold start improves on, measured 1e-6
    /// against 1e-19 in the dynamics of one random QP).
    ///
    /// With the active-set Newton on, that is tried first, on the last solve's
    /// active set; where it does not verify, or no set can be guessed, the
    /// interior point starts cold. (The attempt overwrites only the primal
    /// point and the dynamics multipliers, so a warm restart would be possible:
    /// measured 6.75 instead of 7.0 later-QP iterations per Case I ETQMPC solve
    /// before the Newton modelled the cone's boundary, which left it fewer
    /// failures to restart after: too little to be worth moving every quantized
    /// result.)
    pub fn solve_warm(&mut self, data: &QpData, sol: &mut QpSolution) -> QpOutcome {
        if let Some(failed) = self.check_and_load(data) {
            self.set.ready = false;
            return failed;
        }
        if self.active_set && (self.set.ready || self.warm_ready) {
            let guessed = self.set.ready || self.cache.guess_active_set(&mut self.set);
            if guessed {
                self.reset_point(data, true);
                if let Some(outcome) = self.solve_on_set(data, sol, false) {
                    return outcome;
                }
            }
            self.set.ready = false;
            return self.interior_point(data, sol, false);
        }
        if !self.warm_ready {
            return self.interior_point(data, sol, false);
        }
        let first = self.interior_point(data, sol, true);
        if first.status == QpStatus::Solved {
            return first;
        }
        let second = self.interior_point(data, sol, false);
        QpOutcome {
            status: second.status,
            iterations: first.iterations + second.iterations,
        }
    }

    /// The status a solve of `data` fails with before it starts, if any.
    fn check(&self, data: &QpData) -> Option<QpStatus> {
        if data.n != self.cache.n
            || !data.is_valid()
            || data.u_scale.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            return Some(QpStatus::InvalidData);
        }
        if data.rate.iter().any(|v| *v != 0.0) {
            return Some(QpStatus::Unsupported);
        }
        None
    }

    /// `check`, and where the data pass it `load_data`; the failed outcome otherwise.
    fn check_and_load(&mut self, data: &QpData) -> Option<QpOutcome> {
        if let Some(status) = self.check(data) {
            self.warm_ready = false;
            return Some(QpOutcome::failed(status));
        }
        self.load_data(data);
        None
    }

    /// One interior-point solve of the data `load_data` set, from a point
    /// reset here (so also after a Newton that did not verify); `warm` only
    /// where `warm_ready` holds. With the active-set Newton on, the iterate
    /// crosses over to it once, and a solved or almost-solved answer is
    /// polished by it ([`RiccatiQp::polish`]); an answer the polish verified
    /// is the Newton's, so no later QP warm-starts from it.
    fn interior_point(&mut self, data: &QpData, sol: &mut QpSolution, warm: bool) -> QpOutcome {
        self.warm_ready = false;
        self.reset_point(data, warm);
        if self.cache.solve_unconstrained(data) {
            // Nothing active: the next QP's active-set Newton starts from that.
            self.set.clear();
            self.set.ready = true;
            self.write(data, sol);
            return QpOutcome {
                status: QpStatus::Solved,
                iterations: 0,
            };
        }
        let c = &mut self.cache;
        if warm {
            c.warm_point(data, WARM_MU);
        } else {
            // Start point: the Newton step from zero with identity scaling, i.e. the
            // minimiser of f + 0.5 ||G z - h||^2 on the dynamics, shifted inside.
            c.residuals(data);
            c.condense_hessian(data, true);
            if !c.factor(data) {
                return QpOutcome::failed(QpStatus::NumericalError);
            }
            c.set_rho(Rhs::Init);
            c.condense_gradient(data);
            c.solve_newton(data, true);
            c.step(1.0);
            c.start_point(data);
        }

        // Whether the current point meets 1000 x the tolerance: where the
        // numbers break down (the cone's s and z both within rounding of its
        // boundary) such a point is returned as almost solved.
        let mut acceptable = false;
        let loose = 1e3 * self.tol;
        let mut crossed = false;
        let fail = |this: &mut Self, sol: &mut QpSolution, acceptable: bool, it: u32| {
            if acceptable {
                this.answer(data, sol, QpStatus::AlmostSolved, it)
            } else {
                QpOutcome {
                    status: QpStatus::NumericalError,
                    iterations: it,
                }
            }
        };
        for it in 0..self.max_iter {
            let c = &mut self.cache;
            c.residuals(data);
            let (pres, dres) = c.residual_norms(data);
            let (gap, degree) = c.gap();
            let cost = c.objective(data);
            if !(pres.is_finite() && dres.is_finite() && gap.is_finite() && cost.is_finite()) {
                return QpOutcome::failed(QpStatus::NumericalError);
            }
            // The stopping test's measure: residuals and relative gap.
            let worst = pres.max(dres).max(gap / cost.abs().max(1.0));
            if worst <= self.tol {
                return self.answer(data, sol, QpStatus::Solved, it);
            }
            acceptable = worst <= loose;
            if self.active_set && !crossed && worst <= CROSSOVER_TOL {
                crossed = true;
                if let Some(mut outcome) = self.crossover(data, sol) {
                    outcome.iterations += it;
                    return outcome;
                }
            }
            let c = &mut self.cache;
            if !c.scale() {
                return fail(self, sol, acceptable, it);
            }
            c.condense_hessian(data, false);
            if !c.factor(data) {
                return fail(self, sol, acceptable, it);
            }
            // Predictor: it only sets the centring and the second-order term, so
            // it is not refined (measured: 12 % less time on the Case I QPs at
            // the same iteration count; the random-QP test sends 16 of 10,000
            // QPs to the Clarabel fallback without it, 22 with it).
            c.set_rho(Rhs::Affine);
            c.condense_gradient(data);
            c.solve_newton(data, false);
            let a_aff = c.max_step(1.0);
            c.save_correction();
            // Corrector with Mehrotra's centring.
            let mu = gap / degree as f64;
            let sigma = (1.0 - a_aff).powi(3);
            c.set_rho(Rhs::Combined(sigma * mu));
            c.condense_gradient(data);
            c.solve_newton(data, false);
            // The step taken is refined once against the unreduced equations.
            c.refine(data);
            let a = (STEP * c.max_step(1.0 / STEP)).min(1.0);
            if a.is_nan() || a < MIN_STEP {
                return fail(self, sol, acceptable, it);
            }
            c.step(a);
        }
        if acceptable {
            return fail(self, sol, true, self.max_iter);
        }
        QpOutcome {
            status: QpStatus::MaxIterations,
            iterations: self.max_iter,
        }
    }

    /// The interior point's answer after `it` iterations, solved or almost
    /// solved (`status`): polished by the active-set Newton where that is on
    /// and verifies, else written as it is; a solved one the next QP may
    /// warm-start from.
    fn answer(
        &mut self,
        data: &QpData,
        sol: &mut QpSolution,
        status: QpStatus,
        it: u32,
    ) -> QpOutcome {
        if self.active_set {
            if let Some(mut outcome) = self.polish(data, sol) {
                outcome.iterations += it;
                return outcome;
            }
        }
        self.warm_ready = status == QpStatus::Solved;
        self.write(data, sol);
        QpOutcome {
            status,
            iterations: it,
        }
    }

    /// Copy the data the solver rescales (thrust in units of `u_scale`), the
    /// column masks of `A_k` and `B_k`, and the data norms of the stopping test.
    fn load_data(&mut self, d: &QpData) {
        let c = &mut self.cache;
        let s = d.u_scale;
        let mut nh = d
            .term_radius
            .max(d.term_scale.component_mul(&d.term_center).amax());
        let mut nq = d.box_l1.max(d.term_l1);
        for k in 0..c.n {
            // Kept Jacobians (and `u_scale`, a constant of the SQP): as loaded.
            if !d.jacobians_kept {
                c.b[k] = d.b[k] * s;
                c.mask_a[k] = sparse::column_masks(&d.a[k]);
                c.mask_b[k] = sparse::column_masks(&c.b[k]);
            }
            c.r_diag[k] = d.r_diag[k] * (s * s);
            c.r_lin[k] = d.r_lin[k] * s;
            c.u_lb[k] = d.u_lb[k] / s;
            c.u_ub[k] = d.u_ub[k] / s;
            nh = nh
                .max(d.c[k].amax())
                .max(c.u_lb[k].amax())
                .max(c.u_ub[k].amax())
                .max(d.v_lb[k].amax())
                .max(d.v_ub[k].amax());
            nq = nq.max(c.r_lin[k].amax()).max(d.q_lin[k + 1].amax());
        }
        c.norm_h = nh.max(d.dx0.amax());
        c.norm_q = nq;
    }

    /// The start of a solve: zero deltas (x_0 = dx0), and with `warm` false
    /// every multiplier and slack zero.
    fn reset_point(&mut self, d: &QpData, warm: bool) {
        let pt = &mut self.cache.pt;
        // The unconstrained try starts from zero deltas either way.
        pt.x.iter_mut().for_each(|v| v.fill(0.0));
        pt.x[0] = d.dx0;
        pt.u.iter_mut().for_each(|v| v.fill(0.0));
        if warm {
            // Multipliers and slacks stay for `warm_point`.
            return;
        }
        pt.sv.iter_mut().for_each(|v| v.fill(0.0));
        pt.y.iter_mut().for_each(|v| v.fill(0.0));
        for v in [&mut pt.su, &mut pt.zu, &mut pt.sb, &mut pt.zb] {
            v.iter_mut().for_each(|v| v.fill(0.0));
        }
        pt.st = 0.0;
        pt.st0 = 0.0;
        pt.zt0 = 0.0;
        pt.sc.fill(0.0);
        pt.zc.fill(0.0);
    }

    fn write(&self, d: &QpData, sol: &mut QpSolution) {
        let pt = &self.cache.pt;
        sol.dx.copy_from_slice(&pt.x);
        for k in 0..self.cache.n {
            sol.du[k] = pt.u[k] * d.u_scale;
        }
        sol.sv.copy_from_slice(&pt.sv);
        sol.st = pt.st;
    }
}
