//! The SQP subproblem as one Clarabel conic QP whose sparsity pattern is fixed
//! per horizon: it is set up once and its data (Jacobians, defects, bounds,
//! gradient) is overwritten in place before each solve.
//!
//! Variables (deltas around the current guess), stage-interleaved:
//! `[dx_0, du_0, dx_1, du_1, ..., dx_{N-1}, du_{N-1}, dx_N, s_term, s_box]`.
//! Rows, in Clarabel's `A z + s = b, s in K` form:
//! - zero cone: `dx_0 = x0 - X0` (8) and `dx_{k+1} - A_k dx_k - B_k du_k = c_k` (8N);
//! - non-negative cone: thrust bounds (12N), softened velocity box for
//!   k = 1..N (8N), `s_term >= 0`, `s_box >= 0`;
//! - second-order cone (9): `|| sqrt(P) (e_N - dx_N) || <= eps + s_term`.

// Index loops over parallel stage arrays read closer to the maths than zipped iterators.
#![allow(clippy::needless_range_loop)]

use super::settings::NmpcSettings;
use crate::model::{InputJacobian, State, StateJacobian};
use crate::thrusters::Thrust;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

const NX: usize = 8;
const NU: usize = 6;

/// Index arithmetic of the stage-interleaved layout.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    pub n: usize,
}

impl Layout {
    pub fn x(&self, k: usize) -> usize {
        k * (NX + NU)
    }
    pub fn u(&self, k: usize) -> usize {
        k * (NX + NU) + NX
    }
    pub fn s_term(&self) -> usize {
        self.n * (NX + NU) + NX
    }
    pub fn s_box(&self) -> usize {
        self.s_term() + 1
    }
    pub fn n_var(&self) -> usize {
        self.s_box() + 1
    }
    fn n_eq(&self) -> usize {
        NX * (self.n + 1)
    }
    fn thrust_row(&self, k: usize) -> usize {
        self.n_eq() + 2 * NU * k
    }
    fn box_row(&self, k: usize) -> usize {
        // k = 1..=N
        self.n_eq() + 2 * NU * self.n + 8 * (k - 1)
    }
    fn slack_rows(&self) -> usize {
        self.n_eq() + 2 * NU * self.n + 8 * self.n
    }
    fn n_nonneg(&self) -> usize {
        2 * NU * self.n + 8 * self.n + 2
    }
    fn soc_row(&self) -> usize {
        self.n_eq() + self.n_nonneg()
    }
    pub fn n_con(&self) -> usize {
        self.soc_row() + NX + 1
    }
}

/// Data of one SQP linearisation, filled by the caller.
pub struct Linearization<'a> {
    /// Measured initial state.
    pub x0: &'a State,
    /// Current guess of states (N+1) and thrusts (N).
    pub xs: &'a [State],
    pub us: &'a [Thrust],
    /// Wrapped tracking errors `X_d,k - X_k` at the guess (N+1).
    pub errors: &'a [State],
    /// Stage Jacobians (N) and defects `F(X_k, U_k) - X_{k+1}` (N).
    pub a: &'a [StateJacobian],
    pub b: &'a [InputJacobian],
    pub defects: &'a [State],
    /// Thrust applied before the horizon, for the rate weight.
    pub u_prev: &'a Thrust,
    /// Thruster bound, N.
    pub u_max: f64,
}

/// Outcome of one QP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpOutcome {
    pub status: SolverStatus,
    pub iterations: u32,
    /// QP objective at the step, `0.5 z'Hz + q'z`: the model's predicted change of
    /// the NLP cost (plus the slack penalties).
    pub objective: f64,
}

impl QpOutcome {
    fn failed() -> Self {
        Self {
            status: SolverStatus::NumericalError,
            iterations: 0,
            objective: f64::NAN,
        }
    }

    pub fn solved(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
    }
}

/// The QP with its buffers; `solve` performs no allocation of ours after setup.
pub struct StageQp {
    layout: Layout,
    settings: NmpcSettings,
    sqrt_p: [f64; 8],
    p_mat: CscMatrix<f64>,
    a_mat: CscMatrix<f64>,
    /// Positions in `a_mat.nzval` of `-A_k(i, j)` (k, i, j) and `-B_k(i, j)`.
    a_pos: Vec<usize>,
    b_pos: Vec<usize>,
    q: Vec<f64>,
    rhs: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    solver: Option<DefaultSolver<f64>>,
}

impl StageQp {
    pub fn new(settings: &NmpcSettings) -> Self {
        let layout = Layout {
            n: settings.horizon,
        };
        let sqrt_p = settings.p.map(f64::sqrt);
        let p_mat = hessian(&layout, settings);
        let (a_mat, a_pos, b_pos) = constraint_pattern(&layout, &sqrt_p);
        let cones = vec![
            SupportedConeT::ZeroConeT(layout.n_eq()),
            SupportedConeT::NonnegativeConeT(layout.n_nonneg()),
            SupportedConeT::SecondOrderConeT(NX + 1),
        ];
        Self {
            q: vec![0.0; layout.n_var()],
            rhs: vec![0.0; layout.n_con()],
            layout,
            settings: settings.clone(),
            sqrt_p,
            p_mat,
            a_mat,
            a_pos,
            b_pos,
            cones,
            solver: None,
        }
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    fn clarabel_settings(&self) -> DefaultSettings<f64> {
        let tol = self.settings.qp_tol;
        DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(self.settings.qp_max_iter)
            .tol_gap_abs(tol)
            .tol_gap_rel(tol)
            .tol_feas(tol)
            .tol_ktratio(tol.max(1e-8))
            .static_regularization_constant(self.settings.qp_static_regularization)
            .build()
            .expect("QP settings are validated by NmpcSettings::validate")
    }

    /// Set the solver up on a linearisation. Clarabel computes its equilibration
    /// here, once; the caller passes a canonical linearisation (not the first
    /// closed-loop one) so the scaling, and with it every later result, depends
    /// only on the settings and the model: two instances, or one restored from a
    /// snapshot, compute bit-identical plans.
    pub fn setup(&mut self, lin: &Linearization) -> Result<(), String> {
        self.fill(lin);
        let solver = DefaultSolver::new(
            &self.p_mat,
            &self.q,
            &self.a_mat,
            &self.rhs,
            &self.cones,
            self.clarabel_settings(),
        )
        .map_err(|e| format!("QP setup failed: {e}"))?;
        self.solver = Some(solver);
        Ok(())
    }

    /// Overwrite the problem data from a linearisation and solve. On return the
    /// step is in `solution()`.
    pub fn solve(&mut self, lin: &Linearization) -> QpOutcome {
        self.fill(lin);
        let Some(solver) = self.solver.as_mut() else {
            return QpOutcome::failed();
        };
        let updated = solver
            .update_A(&self.a_mat.nzval)
            .and_then(|_| solver.update_b(&self.rhs))
            .and_then(|_| solver.update_q(&self.q));
        if updated.is_err() {
            return QpOutcome::failed();
        }
        let solver = self.solver.as_mut().expect("set up above");
        solver.solve();
        QpOutcome {
            status: solver.solution.status,
            iterations: solver.solution.iterations,
            objective: solver.solution.obj_val,
        }
    }

    /// The primal solution of the last solve (the SQP step).
    pub fn solution(&self) -> &[f64] {
        self.solver
            .as_ref()
            .map(|s| s.solution.x.as_slice())
            .unwrap_or(&[])
    }

    fn fill(&mut self, lin: &Linearization) {
        let l = self.layout;
        let st = &self.settings;
        let dt = st.dt;
        let n = l.n;
        // Gradient.
        self.q.iter_mut().for_each(|v| *v = 0.0);
        for k in 0..=n {
            let w: &[f64; 8] = if k < n { &st.q } else { &st.p };
            let scale = if k < n { dt } else { 1.0 };
            for i in 0..NX {
                self.q[l.x(k) + i] = -2.0 * scale * w[i] * lin.errors[k][i];
            }
        }
        for k in 0..n {
            for i in 0..NU {
                let mut g = 2.0 * dt * st.r[i] * lin.us[k][i];
                if st.s[i] > 0.0 {
                    let prev = if k == 0 {
                        lin.u_prev[i]
                    } else {
                        lin.us[k - 1][i]
                    };
                    g += 2.0 * dt * st.s[i] * (lin.us[k][i] - prev);
                    if k + 1 < n {
                        g -= 2.0 * dt * st.s[i] * (lin.us[k + 1][i] - lin.us[k][i]);
                    }
                }
                self.q[l.u(k) + i] = g;
            }
        }
        self.q[l.s_term()] = st.terminal_slack_linear;
        self.q[l.s_box()] = st.box_slack_linear;

        // Jacobian entries.
        let nz = &mut self.a_mat.nzval;
        for k in 0..n {
            for i in 0..NX {
                for j in 0..NX {
                    nz[self.a_pos[(k * NX + i) * NX + j]] = -lin.a[k][(i, j)];
                }
                for j in 0..NU {
                    nz[self.b_pos[(k * NX + i) * NU + j]] = -lin.b[k][(i, j)];
                }
            }
        }

        // Right-hand sides.
        let b = &mut self.rhs;
        for i in 0..NX {
            b[i] = lin.x0[i] - lin.xs[0][i];
        }
        for k in 0..n {
            for i in 0..NX {
                b[NX * (k + 1) + i] = lin.defects[k][i];
            }
            let r = l.thrust_row(k);
            for i in 0..NU {
                b[r + i] = lin.u_max - lin.us[k][i];
                b[r + NU + i] = lin.u_max + lin.us[k][i];
            }
        }
        for k in 1..=n {
            let r = l.box_row(k);
            for c in 0..4 {
                let ub = st.velocity_bounds[c] - st.tightening(k, 4 + c);
                let xk = lin.xs[k][4 + c];
                b[r + 2 * c] = ub - xk;
                b[r + 2 * c + 1] = ub + xk;
            }
        }
        let r = l.slack_rows();
        b[r] = 0.0;
        b[r + 1] = 0.0;
        let r = l.soc_row();
        b[r] = st.terminal_eps2.sqrt();
        for i in 0..NX {
            b[r + 1 + i] = self.sqrt_p[i] * lin.errors[n][i];
        }
    }
}

/// Constant Hessian of the QP objective `0.5 z' H z + q' z` (upper triangle).
fn hessian(l: &Layout, st: &NmpcSettings) -> CscMatrix<f64> {
    let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    let mut push = |r: usize, c: usize, v: f64| {
        rows.push(r);
        cols.push(c);
        vals.push(v);
    };
    let dt = st.dt;
    let n = l.n;
    for k in 0..=n {
        for i in 0..NX {
            let w = if k < n {
                2.0 * dt * st.q[i]
            } else {
                2.0 * st.p[i]
            };
            push(l.x(k) + i, l.x(k) + i, w);
        }
    }
    for k in 0..n {
        for i in 0..NU {
            // Rate weight: U_k appears in the differences k and k+1.
            let mut d = 2.0 * dt * st.r[i] + 2.0 * dt * st.s[i];
            if k + 1 < n {
                d += 2.0 * dt * st.s[i];
            }
            push(l.u(k) + i, l.u(k) + i, d);
            if st.s[i] > 0.0 && k + 1 < n {
                push(l.u(k) + i, l.u(k + 1) + i, -2.0 * dt * st.s[i]);
            }
        }
    }
    push(l.s_term(), l.s_term(), 2.0 * st.terminal_slack_quadratic);
    push(l.s_box(), l.s_box(), 2.0 * st.box_slack_quadratic);
    CscMatrix::new_from_triplets(l.n_var(), l.n_var(), rows, cols, vals)
}

/// Constraint matrix with every structural entry present (Jacobian blocks dense,
/// so values that happen to be zero at one linearisation stay in the pattern),
/// and the positions of the Jacobian entries in `nzval`.
fn constraint_pattern(l: &Layout, sqrt_p: &[f64; 8]) -> (CscMatrix<f64>, Vec<usize>, Vec<usize>) {
    // (col, row, value, tag): tag 0 = constant, 1 + idx = A entry, 1 + nA + idx = B entry.
    let n = l.n;
    let n_a = n * NX * NX;
    let mut entries: Vec<(usize, usize, f64, usize)> = Vec::new();
    for i in 0..NX {
        entries.push((l.x(0) + i, i, 1.0, 0));
    }
    for k in 0..n {
        let row = NX * (k + 1);
        for i in 0..NX {
            entries.push((l.x(k + 1) + i, row + i, 1.0, 0));
            for j in 0..NX {
                entries.push((l.x(k) + j, row + i, 0.0, 1 + (k * NX + i) * NX + j));
            }
            for j in 0..NU {
                entries.push((l.u(k) + j, row + i, 0.0, 1 + n_a + (k * NX + i) * NU + j));
            }
        }
        let r = l.thrust_row(k);
        for i in 0..NU {
            entries.push((l.u(k) + i, r + i, 1.0, 0));
            entries.push((l.u(k) + i, r + NU + i, -1.0, 0));
        }
    }
    for k in 1..=n {
        let r = l.box_row(k);
        for c in 0..4 {
            entries.push((l.x(k) + 4 + c, r + 2 * c, 1.0, 0));
            entries.push((l.x(k) + 4 + c, r + 2 * c + 1, -1.0, 0));
            entries.push((l.s_box(), r + 2 * c, -1.0, 0));
            entries.push((l.s_box(), r + 2 * c + 1, -1.0, 0));
        }
    }
    let r = l.slack_rows();
    entries.push((l.s_term(), r, -1.0, 0));
    entries.push((l.s_box(), r + 1, -1.0, 0));
    let r = l.soc_row();
    entries.push((l.s_term(), r, -1.0, 0));
    for i in 0..NX {
        entries.push((l.x(n) + i, r + 1 + i, sqrt_p[i], 0));
    }
    entries.sort_by_key(|e| (e.0, e.1));

    let (m, ncol) = (l.n_con(), l.n_var());
    let mut colptr = vec![0usize; ncol + 1];
    let mut rowval = Vec::with_capacity(entries.len());
    let mut nzval = Vec::with_capacity(entries.len());
    let mut a_pos = vec![0usize; n_a];
    let mut b_pos = vec![0usize; n * NX * NU];
    for (pos, &(c, r, v, tag)) in entries.iter().enumerate() {
        colptr[c + 1] += 1;
        rowval.push(r);
        nzval.push(v);
        if tag >= 1 && tag <= n_a {
            a_pos[tag - 1] = pos;
        } else if tag > n_a {
            b_pos[tag - 1 - n_a] = pos;
        }
    }
    for c in 0..ncol {
        colptr[c + 1] += colptr[c];
    }
    (CscMatrix::new(m, ncol, colptr, rowval, nzval), a_pos, b_pos)
}
