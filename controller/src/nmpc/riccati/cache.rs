//! Memory of the structured interior-point method, sized once for the horizon
//! (acados' "carve once"): iterate, residuals, search direction, scaling and the
//! Riccati factors. Nothing here is reallocated by a solve.

use super::chol6::Chol6;
use super::{Mat68, Mat8, Mat86, Mat9, Vec12, Vec9};
use crate::model::{State, StateJacobian};
use crate::nmpc::qp::Velocity;
use crate::thrusters::Thrust;

/// Primal-dual point (or a direction): every variable of the QP, stage by stage.
///
/// Inequality groups, each `G z + s = h, s >= 0`:
/// - `su`/`zu` (k = 0..N-1): rows 0..6 `du + s = u_ub`, rows 6..12 `-du + s = -u_lb`;
/// - `sb`/`zb` (stage k = 1..N at k - 1): rows c `v_c - sv_c + s = v_ub_c`,
///   rows 4 + c `-v_c - sv_c + s = -v_lb_c`, rows 8 + c `-sv_c + s = 0`;
/// - `st0`/`zt0`: `-st + s = 0`;
/// - `sc`/`zc` (second-order cone): `s = (radius + st, diag(scale)(center - dx_N))`.
#[derive(Debug, Clone, Default)]
pub struct Point {
    pub x: Vec<State>,
    pub u: Vec<Thrust>,
    pub sv: Vec<Velocity>,
    pub st: f64,
    /// Multipliers of the dynamics `x_{k+1} - A_k x_k - B_k u_k = c_k`.
    pub y: Vec<State>,
    pub su: Vec<Vec12>,
    pub zu: Vec<Vec12>,
    pub sb: Vec<Vec12>,
    pub zb: Vec<Vec12>,
    pub st0: f64,
    pub zt0: f64,
    pub sc: Vec9,
    pub zc: Vec9,
}

impl Point {
    pub fn new(n: usize) -> Self {
        Self {
            x: vec![State::zeros(); n + 1],
            u: vec![Thrust::zeros(); n],
            sv: vec![Velocity::zeros(); n],
            st: 0.0,
            y: vec![State::zeros(); n],
            su: vec![Vec12::zeros(); n],
            zu: vec![Vec12::zeros(); n],
            sb: vec![Vec12::zeros(); n],
            zb: vec![Vec12::zeros(); n],
            st0: 0.0,
            zt0: 0.0,
            sc: Vec9::zeros(),
            zc: Vec9::zeros(),
        }
    }
}

impl Point {
    /// `self = a + b` (all but `x[0]`, which both share).
    pub fn assign_sum(&mut self, a: &Point, b: &Point) {
        self.assign(a);
        self.add_assign(b, 1.0);
    }

    /// `self = a`, in place (a derived `clone_from` would allocate).
    pub fn assign(&mut self, a: &Point) {
        self.x.copy_from_slice(&a.x);
        self.u.copy_from_slice(&a.u);
        self.sv.copy_from_slice(&a.sv);
        self.y.copy_from_slice(&a.y);
        self.su.copy_from_slice(&a.su);
        self.zu.copy_from_slice(&a.zu);
        self.sb.copy_from_slice(&a.sb);
        self.zb.copy_from_slice(&a.zb);
        self.st = a.st;
        self.st0 = a.st0;
        self.zt0 = a.zt0;
        self.sc = a.sc;
        self.zc = a.zc;
    }

    /// `self += t b` (all but `x[0]`).
    pub fn add_assign(&mut self, b: &Point, t: f64) {
        for k in 0..self.u.len() {
            self.x[k + 1] += b.x[k + 1] * t;
            self.u[k] += b.u[k] * t;
            self.sv[k] += b.sv[k] * t;
            self.y[k] += b.y[k] * t;
            self.su[k] += b.su[k] * t;
            self.zu[k] += b.zu[k] * t;
            self.sb[k] += b.sb[k] * t;
            self.zb[k] += b.zb[k] * t;
        }
        self.st += t * b.st;
        self.st0 += t * b.st0;
        self.zt0 += t * b.zt0;
        self.sc += b.sc * t;
        self.zc += b.zc * t;
    }
}

/// Residuals of the KKT conditions at a point (same layout as [`Point`]):
/// `x`, `u`, `sv`, `st` hold the stationarity residuals, `y` the dynamics
/// residuals, `su`/`sb`/`st0`/`sc` the inequality residuals `G z + s - h`.
pub type Residuals = Point;

/// Everything the solver touches during a solve.
pub struct RiccatiCache {
    pub n: usize,
    /// Thrust in units of `u_scale`: `B * u_scale`, `R u_scale^2`, `r u_scale`, bounds / `u_scale`.
    pub b: Vec<Mat86>,
    pub r_diag: Vec<Thrust>,
    pub r_lin: Vec<Thrust>,
    pub u_lb: Vec<Thrust>,
    pub u_ub: Vec<Thrust>,
    /// The iterate, its residuals and the search direction.
    pub pt: Point,
    pub res: Residuals,
    pub dir: Point,
    /// Scratch for iterative refinement: `pt + dir` and its residuals.
    pub trial: Point,
    pub kres: Residuals,
    /// Right-hand side terms `rho = W^-2 (r_z + W xi)` of each inequality group.
    pub rho: Point,
    /// Mehrotra's second-order term `(W^-1 ds_aff) o (W dz_aff)` per group.
    pub corr: Point,
    /// Nesterov-Todd scaling of the cone: `W`, `W^-1`, `W^-2` and `lambda = W z`.
    pub w: Mat9,
    pub w_inv: Mat9,
    pub w_inv2: Mat9,
    pub lambda_c: Vec9,
    /// Reduced (condensed) stage Hessian diagonals and gradients.
    pub q_red: Vec<State>,
    pub g_x: Vec<State>,
    pub r_red: Vec<Thrust>,
    pub g_u: Vec<Thrust>,
    /// Soft-box elimination coefficients `H_vs`, `H_ss` (stage k at k - 1).
    pub h_vs: Vec<Velocity>,
    pub h_ss: Vec<Velocity>,
    /// Terminal-slack elimination: `H_{x,st}`, `H_{st,st}` and the slack's gradient.
    pub h_xst: State,
    pub h_stst: f64,
    pub g_st: f64,
    /// Riccati factors: cost-to-go `P_k`, `p_k` (k = 1..=N), gains and the
    /// Cholesky factor `L` of `R + B' P B` (k = 0..N-1; see `chol6`).
    pub p_mat: Vec<Mat8>,
    pub p_vec: Vec<State>,
    pub gain: Vec<Mat68>,
    /// The gains transposed: `K' v` in the Riccati pass (`matvec`) and the
    /// cost-to-go's `K' hux` (`stage`) read its contiguous columns.
    pub gain_t: Vec<Mat86>,
    pub feedforward: Vec<Thrust>,
    pub chol: Vec<Chol6>,
    /// Nonzero rows of each column of `A_k` and of `B_k` (`sparse::column_masks`,
    /// set with the data by the solver's `load_data`): the products skip the rest.
    pub mask_a: Vec<[u8; 8]>,
    pub mask_b: Vec<[u8; 6]>,
    /// Scales of the data for the relative stopping tests.
    pub norm_h: f64,
    pub norm_q: f64,
    /// Whether the factors above are the active-set Newton's, on the thrusts
    /// held in `factored_held` with the cone inactive: with the same matrices
    /// (`QpData::jacobians_kept`) they are what `factor` would compute again.
    /// `factor` clears it; the Newton and the QP without inequalities (the
    /// Newton's empty set) set it.
    pub factored_on_set: bool,
    pub factored_held: Vec<[i8; 6]>,
}

impl RiccatiCache {
    pub fn new(n: usize) -> Self {
        Self {
            n,
            b: vec![Mat86::zeros(); n],
            r_diag: vec![Thrust::zeros(); n],
            r_lin: vec![Thrust::zeros(); n],
            u_lb: vec![Thrust::zeros(); n],
            u_ub: vec![Thrust::zeros(); n],
            pt: Point::new(n),
            res: Point::new(n),
            dir: Point::new(n),
            trial: Point::new(n),
            kres: Point::new(n),
            rho: Point::new(n),
            corr: Point::new(n),
            w: Mat9::identity(),
            w_inv: Mat9::identity(),
            w_inv2: Mat9::identity(),
            lambda_c: Vec9::zeros(),
            q_red: vec![State::zeros(); n + 1],
            g_x: vec![State::zeros(); n + 1],
            r_red: vec![Thrust::zeros(); n],
            g_u: vec![Thrust::zeros(); n],
            h_vs: vec![Velocity::zeros(); n],
            h_ss: vec![Velocity::zeros(); n],
            h_xst: State::zeros(),
            h_stst: 1.0,
            g_st: 0.0,
            p_mat: vec![StateJacobian::zeros(); n + 1],
            p_vec: vec![State::zeros(); n + 1],
            gain: vec![Mat68::zeros(); n],
            gain_t: vec![Mat86::zeros(); n],
            feedforward: vec![Thrust::zeros(); n],
            chol: vec![Chol6::default(); n],
            mask_a: vec![[u8::MAX; 8]; n],
            mask_b: vec![[u8::MAX; 6]; n],
            norm_h: 1.0,
            norm_q: 1.0,
            factored_on_set: false,
            factored_held: vec![[0; 6]; n],
        }
    }
}
