//! The QP of [`QpData`] as one Clarabel conic program whose sparsity pattern is
//! fixed per horizon: it is set up once and its data (Hessian, Jacobians,
//! defects, bounds, gradient) is overwritten in place before each solve.
//!
//! Variables: `[dx_0, du_0, ..., dx_{N-1}, du_{N-1}, dx_N, st, sv_1, ..., sv_N]`
//! (stage-interleaved, then the terminal slack and the 4 velocity-box slacks of
//! each stage k = 1..N). Rows, in Clarabel's `A z + s = b, s in K` form:
//! - zero cone: `dx_0 = dx0` (8) and `dx_{k+1} - A_k dx_k - B_k du_k = c_k` (8N);
//! - non-negative cone: thrust bounds (12N), softened velocity box (8N),
//!   `sv >= 0` (4N), `st >= 0` (1);
//! - second-order cone (9): `|| diag(term_scale)(term_center - dx_N) || <= radius + st`.

// Index loops over parallel stage arrays read closer to the maths than zipped iterators.
#![allow(clippy::needless_range_loop)]

use super::{QpData, QpOutcome, QpSolution, QpStatus};
use crate::nmpc::settings::NmpcSettings;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

const NX: usize = 8;
const NU: usize = 6;

/// Index arithmetic of the layout.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
}

impl Layout {
    fn x(&self, k: usize) -> usize {
        k * (NX + NU)
    }
    fn u(&self, k: usize) -> usize {
        k * (NX + NU) + NX
    }
    fn st(&self) -> usize {
        self.n * (NX + NU) + NX
    }
    /// Slack of velocity row `c` of stage `k` (1..=N).
    fn sv(&self, k: usize, c: usize) -> usize {
        self.st() + 1 + 4 * (k - 1) + c
    }
    fn n_var(&self) -> usize {
        self.st() + 1 + 4 * self.n
    }
    fn n_eq(&self) -> usize {
        NX * (self.n + 1)
    }
    fn thrust_row(&self, k: usize) -> usize {
        self.n_eq() + 2 * NU * k
    }
    fn box_row(&self, k: usize) -> usize {
        self.n_eq() + 2 * NU * self.n + 8 * (k - 1)
    }
    fn slack_rows(&self) -> usize {
        self.n_eq() + 2 * NU * self.n + 8 * self.n
    }
    fn n_nonneg(&self) -> usize {
        2 * NU * self.n + 8 * self.n + 4 * self.n + 1
    }
    fn soc_row(&self) -> usize {
        self.n_eq() + self.n_nonneg()
    }
    fn n_con(&self) -> usize {
        self.soc_row() + NX + 1
    }
}

/// The Clarabel backend with its buffers.
pub struct ClarabelQp {
    layout: Layout,
    settings: NmpcSettings,
    p_mat: CscMatrix<f64>,
    /// Positions in `p_mat.nzval` of the diagonal of each variable, of the rate
    /// couplings (k, i) -> (k+1, i), and in `a_mat.nzval` of `-A_k(i, j)`,
    /// `-B_k(i, j)` and the cone's `term_scale` entries.
    p_diag: Vec<usize>,
    p_rate: Vec<usize>,
    a_mat: CscMatrix<f64>,
    a_pos: Vec<usize>,
    b_pos: Vec<usize>,
    scale_pos: Vec<usize>,
    q: Vec<f64>,
    rhs: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    solver: Option<DefaultSolver<f64>>,
}

impl ClarabelQp {
    pub fn new(settings: &NmpcSettings) -> Self {
        let layout = Layout {
            n: settings.horizon,
        };
        let (p_mat, p_diag, p_rate) = hessian_pattern(&layout);
        let (a_mat, a_pos, b_pos, scale_pos) = constraint_pattern(&layout);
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
            p_mat,
            p_diag,
            p_rate,
            a_mat,
            a_pos,
            b_pos,
            scale_pos,
            cones,
            solver: None,
        }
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

    /// Set the solver up on a QP. Clarabel computes its equilibration here, once;
    /// the caller passes a canonical QP (not the first closed-loop one) so the
    /// scaling, and with it every later result, depends only on the settings and
    /// the model: two instances, or one restored from a snapshot, compute
    /// bit-identical plans.
    pub fn setup(&mut self, data: &QpData) -> Result<(), String> {
        self.fill(data);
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

    /// Overwrite the problem data and solve; on success the step is in `sol`.
    pub fn solve(&mut self, data: &QpData, sol: &mut QpSolution) -> QpOutcome {
        if data.n != self.layout.n || !data.is_valid() {
            return QpOutcome::failed(QpStatus::InvalidData);
        }
        self.fill(data);
        let Some(solver) = self.solver.as_mut() else {
            return QpOutcome::failed(QpStatus::NumericalError);
        };
        let updated = solver
            .update_P(&self.p_mat.nzval)
            .and_then(|_| solver.update_A(&self.a_mat.nzval))
            .and_then(|_| solver.update_b(&self.rhs))
            .and_then(|_| solver.update_q(&self.q));
        if updated.is_err() {
            return QpOutcome::failed(QpStatus::NumericalError);
        }
        solver.solve();
        let status = match solver.solution.status {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            SolverStatus::PrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::AlmostDualInfeasible => QpStatus::Infeasible,
            _ => QpStatus::NumericalError,
        };
        let z = &solver.solution.x;
        let l = self.layout;
        for k in 0..=l.n {
            sol.dx[k] = crate::State::from_column_slice(&z[l.x(k)..l.x(k) + NX]);
        }
        for k in 0..l.n {
            sol.du[k] = crate::Thrust::from_column_slice(&z[l.u(k)..l.u(k) + NU]);
            for c in 0..4 {
                sol.sv[k][c] = z[l.sv(k + 1, c)];
            }
        }
        sol.st = z[l.st()];
        QpOutcome {
            status,
            iterations: solver.solution.iterations,
        }
    }

    fn fill(&mut self, d: &QpData) {
        let l = self.layout;
        let n = l.n;
        // Hessian.
        let pv = &mut self.p_mat.nzval;
        for k in 0..=n {
            for i in 0..NX {
                pv[self.p_diag[l.x(k) + i]] = d.q_diag[k][i];
            }
        }
        for k in 0..n {
            for i in 0..NU {
                // The rate term `0.5 sum_{k>=0} (du_k - du_{k-1})' S (..)`: its
                // own term (for k = 0 against the thrust applied before, as the
                // NLP cost and the gradient have it) and the next one's.
                let mut r = d.r_diag[k][i] + d.rate[i];
                if k + 1 < n {
                    r += d.rate[i];
                    pv[self.p_rate[k * NU + i]] = -d.rate[i];
                }
                pv[self.p_diag[l.u(k) + i]] = r;
            }
        }
        pv[self.p_diag[l.st()]] = 2.0 * d.term_l2;
        for k in 1..=n {
            for c in 0..4 {
                pv[self.p_diag[l.sv(k, c)]] = 2.0 * d.box_l2;
            }
        }

        // Gradient.
        for k in 0..=n {
            self.q[l.x(k)..l.x(k) + NX].copy_from_slice(d.q_lin[k].as_slice());
        }
        for k in 0..n {
            self.q[l.u(k)..l.u(k) + NU].copy_from_slice(d.r_lin[k].as_slice());
        }
        self.q[l.st()] = d.term_l1;
        for k in 1..=n {
            for c in 0..4 {
                self.q[l.sv(k, c)] = d.box_l1;
            }
        }

        // Jacobian entries.
        let nz = &mut self.a_mat.nzval;
        for k in 0..n {
            for i in 0..NX {
                for j in 0..NX {
                    nz[self.a_pos[(k * NX + i) * NX + j]] = -d.a[k][(i, j)];
                }
                for j in 0..NU {
                    nz[self.b_pos[(k * NX + i) * NU + j]] = -d.b[k][(i, j)];
                }
            }
        }
        for i in 0..NX {
            nz[self.scale_pos[i]] = d.term_scale[i];
        }

        // Right-hand sides.
        let b = &mut self.rhs;
        b[..NX].copy_from_slice(d.dx0.as_slice());
        for k in 0..n {
            b[NX * (k + 1)..NX * (k + 2)].copy_from_slice(d.c[k].as_slice());
            let r = l.thrust_row(k);
            for i in 0..NU {
                b[r + i] = d.u_ub[k][i];
                b[r + NU + i] = -d.u_lb[k][i];
            }
        }
        for k in 1..=n {
            let r = l.box_row(k);
            for c in 0..4 {
                b[r + 2 * c] = d.v_ub[k - 1][c];
                b[r + 2 * c + 1] = -d.v_lb[k - 1][c];
            }
        }
        let r = l.slack_rows();
        b[r..r + 4 * n + 1].iter_mut().for_each(|v| *v = 0.0);
        let r = l.soc_row();
        b[r] = d.term_radius;
        for i in 0..NX {
            b[r + 1 + i] = d.term_scale[i] * d.term_center[i];
        }
    }
}

/// Build a CSC matrix from (col, row, value, tag) entries with every entry kept;
/// returns it and, for each tag >= 1, the entry's position in `nzval`.
fn assemble(
    m: usize,
    ncol: usize,
    mut entries: Vec<(usize, usize, f64, usize)>,
    n_tags: usize,
) -> (CscMatrix<f64>, Vec<usize>) {
    entries.sort_by_key(|e| (e.0, e.1));
    let mut colptr = vec![0usize; ncol + 1];
    let mut rowval = Vec::with_capacity(entries.len());
    let mut nzval = Vec::with_capacity(entries.len());
    let mut pos_of = vec![usize::MAX; n_tags];
    for (pos, &(c, r, v, tag)) in entries.iter().enumerate() {
        colptr[c + 1] += 1;
        rowval.push(r);
        nzval.push(v);
        if tag >= 1 {
            pos_of[tag - 1] = pos;
        }
    }
    for c in 0..ncol {
        colptr[c + 1] += colptr[c];
    }
    (CscMatrix::new(m, ncol, colptr, rowval, nzval), pos_of)
}

/// Upper triangle of the Hessian: every diagonal entry, and the rate couplings
/// `(u_k, u_{k+1})` (present even when the rate weight is zero).
fn hessian_pattern(l: &Layout) -> (CscMatrix<f64>, Vec<usize>, Vec<usize>) {
    let nv = l.n_var();
    let n_rate = l.n.saturating_sub(1) * NU;
    let mut entries = Vec::new();
    for v in 0..nv {
        entries.push((v, v, 0.0, 1 + v));
    }
    for k in 0..l.n.saturating_sub(1) {
        for i in 0..NU {
            entries.push((l.u(k + 1) + i, l.u(k) + i, 0.0, 1 + nv + k * NU + i));
        }
    }
    let (p, pos) = assemble(nv, nv, entries, nv + n_rate);
    (p, pos[..nv].to_vec(), pos[nv..].to_vec())
}

/// Constraint matrix with every structural entry present (Jacobian blocks dense,
/// so values that happen to be zero at one linearisation stay in the pattern),
/// and the positions of the Jacobian and cone-scale entries in `nzval`.
fn constraint_pattern(l: &Layout) -> (CscMatrix<f64>, Vec<usize>, Vec<usize>, Vec<usize>) {
    let n = l.n;
    let n_a = n * NX * NX;
    let n_b = n * NX * NU;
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
            entries.push((l.sv(k, c), r + 2 * c, -1.0, 0));
            entries.push((l.sv(k, c), r + 2 * c + 1, -1.0, 0));
        }
    }
    let r = l.slack_rows();
    for k in 1..=n {
        for c in 0..4 {
            entries.push((l.sv(k, c), r + 4 * (k - 1) + c, -1.0, 0));
        }
    }
    entries.push((l.st(), r + 4 * n, -1.0, 0));
    let r = l.soc_row();
    entries.push((l.st(), r, -1.0, 0));
    for i in 0..NX {
        entries.push((l.x(n) + i, r + 1 + i, 0.0, 1 + n_a + n_b + i));
    }
    let (a, pos) = assemble(l.n_con(), l.n_var(), entries, n_a + n_b + NX);
    let a_pos = pos[..n_a].to_vec();
    let b_pos = pos[n_a..n_a + n_b].to_vec();
    let scale_pos = pos[n_a + n_b..].to_vec();
    (a, a_pos, b_pos, scale_pos)
}
