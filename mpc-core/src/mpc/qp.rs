//! Reusable quadratic-programming layer: a persistent `clarabel` solver with a
//! fixed sparsity pattern ([`SparseQp`]), a dense dual active-set solver with
//! warm start ([`DualActiveSet`], module [`active_set`]) and the dense front
//! end that combines them ([`DenseQp`]: active set first, `clarabel` as the
//! fallback).
//!
//! All solve
//!
//! ```text
//! minimise ½ xᵀ P x + qᵀ x
//! ```
//!
//! under linear constraints. The structure (sizes, sparsity patterns, which
//! bounds exist) is fixed at construction; each solve only overwrites numbers
//! in place (`update_P/q/A/b` on the persistent `clarabel::DefaultSolver`,
//! presolve off, explicit zeros kept in the patterns), so the per-solve path
//! allocates nothing on our side.
//!
//! The `clarabel` solver itself is created on the first solve that needs it,
//! with the real problem data, so that its equilibration (row/column scaling,
//! which is computed once at construction and re-applied to every update) is
//! computed from representative numbers rather than from placeholder zeros.

pub mod active_set;

pub use active_set::{ActiveSetSettings, ActiveSetStatus, DualActiveSet, Side};

use crate::MpcError;
use clarabel::algebra::{CscMatrix, TriangularMatrixChecks};
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};
use std::time::{Duration, Instant};

/// Settings of the QP layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSettings {
    /// Interior-point iteration limit (`clarabel` `max_iter`).
    pub max_iter: u32,
    /// Wall-clock budget of one interior-point solve, seconds (`clarabel`
    /// `time_limit`); `f64::INFINITY` or any non-positive value disables it.
    pub time_limit_s: f64,
    /// Absolute and relative duality-gap and feasibility tolerance handed to
    /// `clarabel` (`tol_gap_abs`, `tol_gap_rel`, `tol_feas`).
    pub tol: f64,
    /// Solve with the dense dual active-set method first ([`DenseQp`] only;
    /// exact, warm started, and free of iterations when no constraint is
    /// active); `clarabel` is then only the fallback. `false`: `clarabel`
    /// on every solve.
    pub fast_path: bool,
    /// Settings of the dense active-set solver ([`DenseQp`] only); its
    /// `primal_tol` is the constraint violation accepted, absolute, in the
    /// units of each constraint row.
    pub active_set: ActiveSetSettings,
    /// Let `clarabel` equilibrate (scale) the problem. The scaling is computed
    /// from the first problem and re-applied to later updates.
    pub equilibrate: bool,
}

impl Default for QpSettings {
    fn default() -> Self {
        Self {
            max_iter: 100,
            time_limit_s: f64::INFINITY,
            tol: 1e-8,
            fast_path: true,
            active_set: ActiveSetSettings::default(),
            equilibrate: true,
        }
    }
}

impl QpSettings {
    /// Check the settings: positive tolerances, at least one iteration.
    pub fn validate(&self) -> Result<(), MpcError> {
        if self.max_iter == 0 {
            return Err(MpcError::InvalidConfig("qp.max_iter must be >= 1".into()));
        }
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return Err(MpcError::InvalidConfig(format!(
                "qp.tol must be positive and finite, got {}",
                self.tol
            )));
        }
        self.active_set.validate()?;
        if self.time_limit_s.is_nan() {
            return Err(MpcError::InvalidConfig("qp.time_limit_s is NaN".into()));
        }
        Ok(())
    }

    fn clarabel(&self) -> Result<DefaultSettings<f64>, MpcError> {
        let time_limit = if self.time_limit_s > 0.0 {
            self.time_limit_s
        } else {
            f64::INFINITY
        };
        DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(self.max_iter)
            .time_limit(time_limit)
            .tol_gap_abs(self.tol)
            .tol_gap_rel(self.tol)
            .tol_feas(self.tol)
            .equilibrate_enable(self.equilibrate)
            .build()
            .map_err(|e| MpcError::InvalidConfig(format!("clarabel settings: {e}")))
    }
}

/// Outcome of one QP solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// No constraint is active at the optimum: the unconstrained minimiser
    /// satisfies every constraint ([`DenseQp`]: found by the active-set
    /// solver, exact; rows on slack candidates alone, such as `σ ≥ 0`, may
    /// be active, i.e. the slacks are at zero).
    Unconstrained,
    /// Converged with active constraints: the active-set solver's KKT point
    /// (exact up to round-off), or `clarabel` at its tolerance (see
    /// [`QpResult::solver`]).
    Solved,
    /// `clarabel` stopped at reduced accuracy (`AlmostSolved`).
    SolvedInaccurate,
    /// Iteration limit reached.
    MaxIterations,
    /// Time limit reached.
    MaxTime,
    /// Infeasible, numerical error, insufficient progress, or a non-finite
    /// solution.
    Failed,
}

impl QpStatus {
    /// `true` when the solution can be used (`Unconstrained`, `Solved`,
    /// `SolvedInaccurate`).
    pub fn is_usable(self) -> bool {
        matches!(
            self,
            QpStatus::Unconstrained | QpStatus::Solved | QpStatus::SolvedInaccurate
        )
    }
}

/// Which solver produced a [`QpResult`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpSolver {
    /// The dense dual active-set solver ([`DualActiveSet`]).
    ActiveSet,
    /// The interior-point solver `clarabel`.
    Clarabel,
}

/// Result of [`DenseQp::solve`] / [`SparseQp::solve`]; `x` borrows the
/// solver's preallocated solution buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpResult<'a> {
    /// What happened.
    pub status: QpStatus,
    /// Iterations of the solver that produced the result (active-set
    /// additions and removals, or interior-point iterations).
    pub iterations: u32,
    /// The solver whose answer this is.
    pub solver: QpSolver,
    /// The minimiser (when `status.is_usable()`), otherwise the solver's
    /// last iterate (may be meaningless; finite values are not guaranteed).
    pub x: &'a [f64],
}

fn map_status(s: SolverStatus) -> QpStatus {
    match s {
        SolverStatus::Solved => QpStatus::Solved,
        SolverStatus::AlmostSolved => QpStatus::SolvedInaccurate,
        SolverStatus::MaxIterations => QpStatus::MaxIterations,
        SolverStatus::MaxTime => QpStatus::MaxTime,
        _ => QpStatus::Failed,
    }
}

/// A QP in `clarabel`'s native form with a fixed sparsity pattern:
///
/// ```text
/// minimise ½ xᵀ P x + qᵀ x   s.t.   A x + s = b,  s ∈ {0}^m_eq × R₊^(m − m_eq)
/// ```
///
/// i.e. the first `m_eq` rows are equalities `A_i x = b_i` and the remaining
/// rows are inequalities `A_i x ≤ b_i`. `P` is given as its upper triangle.
/// Overwrite the numbers through [`SparseQp::p_values_mut`],
/// [`SparseQp::a_values_mut`], [`SparseQp::q_mut`], [`SparseQp::b_mut`]
/// (CSC `nzval` order, pattern unchanged) and call [`SparseQp::solve`].
pub struct SparseQp {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: [SupportedConeT<f64>; 2],
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    x: Vec<f64>,
}

impl std::fmt::Debug for SparseQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseQp")
            .field("n", &self.q.len())
            .field("m", &self.b.len())
            .field("nnz_p", &self.p.nzval.len())
            .field("nnz_a", &self.a.nzval.len())
            .field("solver_built", &self.solver.is_some())
            .finish()
    }
}

impl SparseQp {
    /// Build the problem from `P` (upper triangle only, explicit zeros kept),
    /// `A` (explicit zeros kept) and the number of leading equality rows.
    /// `q` and `b` start at zero.
    pub fn new(
        p_upper: CscMatrix<f64>,
        a: CscMatrix<f64>,
        m_eq: usize,
        settings: &QpSettings,
    ) -> Result<Self, MpcError> {
        settings.validate()?;
        let n = p_upper.n;
        if p_upper.m != n {
            return Err(MpcError::InvalidConfig("qp: P must be square".into()));
        }
        if a.n != n {
            return Err(MpcError::InvalidConfig(
                "qp: A must have as many columns as P".into(),
            ));
        }
        if m_eq > a.m {
            return Err(MpcError::InvalidConfig(
                "qp: more equality rows than rows of A".into(),
            ));
        }
        if !p_upper.is_triu() {
            return Err(MpcError::InvalidConfig(
                "qp: P must be given as its upper triangle".into(),
            ));
        }
        p_upper
            .check_format()
            .map_err(|e| MpcError::InvalidConfig(format!("qp: P: {e}")))?;
        a.check_format()
            .map_err(|e| MpcError::InvalidConfig(format!("qp: A: {e}")))?;
        let m = a.m;
        Ok(Self {
            q: vec![0.0; n],
            b: vec![0.0; m],
            cones: [
                SupportedConeT::ZeroConeT(m_eq),
                SupportedConeT::NonnegativeConeT(m - m_eq),
            ],
            settings: settings.clarabel()?,
            solver: None,
            x: vec![0.0; n],
            p: p_upper,
            a,
        })
    }

    /// Number of variables.
    pub fn n(&self) -> usize {
        self.q.len()
    }

    /// Number of constraint rows.
    pub fn m(&self) -> usize {
        self.b.len()
    }

    /// The nonzero values of `P`'s upper triangle (CSC order).
    pub fn p_values_mut(&mut self) -> &mut [f64] {
        &mut self.p.nzval
    }

    /// The nonzero values of `A` (CSC order).
    pub fn a_values_mut(&mut self) -> &mut [f64] {
        &mut self.a.nzval
    }

    /// The linear cost.
    pub fn q_mut(&mut self) -> &mut [f64] {
        &mut self.q
    }

    /// The right-hand side `b`.
    pub fn b_mut(&mut self) -> &mut [f64] {
        &mut self.b
    }

    /// Solution buffer of the last [`SparseQp::solve`].
    pub fn solution(&self) -> &[f64] {
        &self.x
    }

    /// The pattern of `P` (upper triangle).
    pub fn p_pattern(&self) -> &CscMatrix<f64> {
        &self.p
    }

    /// The pattern of `A`.
    pub fn a_pattern(&self) -> &CscMatrix<f64> {
        &self.a
    }

    /// Solve with the current numbers. Builds the `clarabel` solver on the
    /// first call; afterwards only pushes the numbers into it.
    pub fn solve(&mut self) -> QpResult<'_> {
        self.solve_within(self.settings.time_limit)
    }

    fn failed(&self) -> QpResult<'_> {
        QpResult {
            status: QpStatus::Failed,
            iterations: 0,
            solver: QpSolver::Clarabel,
            x: &self.x,
        }
    }

    /// [`SparseQp::solve`] with the time limit `limit_s` (seconds, `> 0`;
    /// infinite = none) for this solve instead of the configured one (e.g.
    /// what is left of a budget another solver used first).
    pub fn solve_within(&mut self, limit_s: f64) -> QpResult<'_> {
        let all_finite = self.p.nzval.iter().all(|v| v.is_finite())
            && self.a.nzval.iter().all(|v| v.is_finite())
            && self.q.iter().all(|v| v.is_finite())
            && self.b.iter().all(|v| v.is_finite());
        if !all_finite || limit_s.is_nan() || limit_s <= 0.0 {
            return self.failed();
        }
        if self.solver.is_none() {
            let mut settings = self.settings.clone();
            settings.time_limit = limit_s;
            match DefaultSolver::new(&self.p, &self.q, &self.a, &self.b, &self.cones, settings) {
                Ok(s) => self.solver = Some(s),
                Err(_) => return self.failed(),
            }
        } else if let Some(s) = self.solver.as_mut() {
            let mut ok = s.update_P(&self.p.nzval).is_ok()
                && s.update_A(&self.a.nzval).is_ok()
                && s.update_q(&self.q).is_ok()
                && s.update_b(&self.b).is_ok();
            if ok && s.settings().time_limit != limit_s {
                let mut settings = s.settings().clone();
                settings.time_limit = limit_s;
                ok = s.update_settings(settings).is_ok();
            }
            if !ok {
                return self.failed();
            }
        }
        let Some(s) = self.solver.as_mut() else {
            return self.failed();
        };
        s.solve();
        let mut status = map_status(s.solution.status);
        let iterations = s.solution.iterations;
        if s.solution.x.len() == self.x.len() {
            self.x.copy_from_slice(&s.solution.x);
        }
        if status.is_usable() && !self.x.iter().all(|v| v.is_finite()) {
            status = QpStatus::Failed;
        }
        QpResult {
            status,
            iterations,
            solver: QpSolver::Clarabel,
            x: &self.x,
        }
    }
}

/// Build a CSC matrix from a column-major boolean mask (`mask[i + j*m]`),
/// values zero, keeping every masked entry (explicit zeros).
fn csc_from_mask(m: usize, n: usize, mask: impl Fn(usize, usize) -> bool) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        for i in 0..m {
            if mask(i, j) {
                rowval.push(i);
            }
        }
        colptr.push(rowval.len());
    }
    let nnz = rowval.len();
    CscMatrix::new(m, n, colptr, rowval, vec![0.0; nnz])
}

/// A dense QP with two-sided bounds, solved by the warm-started dual
/// active-set method with `clarabel` as the fallback:
///
/// ```text
/// minimise ½ xᵀ P x + qᵀ x   s.t.   l ≤ A x ≤ u
/// ```
///
/// `P` is dense `n × n` (symmetric, positive definite for the active-set
/// path; both triangles must be filled; the last `n_slack` variables may only
/// have diagonal entries, which the `clarabel` pattern relies on), `A` is
/// dense `m × n` with a structural pattern fixed at construction (entries
/// outside the pattern must stay zero). A bound that is infinite at
/// construction is absent for good (no huge numbers are handed to the
/// solvers); a bound that is finite at construction must stay finite.
///
/// [`DenseQp::solve`] runs [`DualActiveSet`] (warm started from the previous
/// solve's active set; `P`'s factor is reused while `P` is bit-for-bit
/// unchanged) within the time budget [`QpSettings::time_limit_s`]. Only if it
/// stops without an optimum for another reason than the budget (not positive
/// definite, cycling, iteration limit, numerical trouble, infeasible) is the
/// problem handed to the persistent `clarabel` solver, with what is left of
/// the budget.
pub struct DenseQp {
    n: usize,
    n_free: usize,
    m: usize,
    p: DMatrix<f64>,
    q: DVector<f64>,
    a: DMatrix<f64>,
    l: DVector<f64>,
    u: DVector<f64>,
    has_l: Vec<bool>,
    has_u: Vec<bool>,
    settings: QpSettings,
    active: DualActiveSet,
    last_active_set: Option<ActiveSetStatus>,
    /// Rows whose pattern touches only slack candidates (their activity at
    /// the optimum does not make a solve "constrained").
    slack_row: Vec<bool>,
    x: Vec<f64>,
    // clarabel mapping
    core: SparseQp,
    p_map: Vec<usize>,
    a_map: Vec<(usize, f64)>,
    b_map: Vec<(usize, bool)>,
}

impl std::fmt::Debug for DenseQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DenseQp")
            .field("n", &self.n)
            .field("n_free", &self.n_free)
            .field("m", &self.m)
            .field("active_set", &self.active.active_len())
            .field("core", &self.core)
            .finish()
    }
}

impl DenseQp {
    /// Create the problem.
    ///
    /// `n` variables, the last `n_slack` of them slack candidates (diagonal
    /// entries of `P` only); `a_pattern` is the structural pattern of `A`
    /// (`m × n`, `None` = fully dense); `lower` / `upper` (length `m`) say by
    /// their finiteness which bounds exist (the values are the initial
    /// bounds).
    pub fn new(
        n: usize,
        n_slack: usize,
        a_pattern: Option<&DMatrix<bool>>,
        m: usize,
        lower: &[f64],
        upper: &[f64],
        settings: &QpSettings,
    ) -> Result<Self, MpcError> {
        settings.validate()?;
        if n == 0 {
            return Err(MpcError::InvalidConfig("qp: no variables".into()));
        }
        if n_slack > n {
            return Err(MpcError::InvalidConfig(
                "qp: more slack candidates than variables".into(),
            ));
        }
        if lower.len() != m || upper.len() != m {
            return Err(MpcError::InvalidConfig(format!(
                "qp: bounds must have length m = {m}"
            )));
        }
        if let Some(pat) = a_pattern {
            if pat.nrows() != m || pat.ncols() != n {
                return Err(MpcError::InvalidConfig(format!(
                    "qp: A pattern is {}x{}, expected {m}x{n}",
                    pat.nrows(),
                    pat.ncols()
                )));
            }
        }
        if lower.iter().chain(upper.iter()).any(|v| v.is_nan()) {
            return Err(MpcError::NonFinite("QP bounds"));
        }
        let has_l: Vec<bool> = lower.iter().map(|v| v.is_finite()).collect();
        let has_u: Vec<bool> = upper.iter().map(|v| v.is_finite()).collect();
        let in_pat = |i: usize, j: usize| a_pattern.map(|p| p[(i, j)]).unwrap_or(true);

        // clarabel rows: first every row with an upper bound (+A_i x <= u_i),
        // then every row with a lower bound (-A_i x <= -l_i).
        let mut b_map = Vec::new();
        for (i, &h) in has_u.iter().enumerate() {
            if h {
                b_map.push((i, true));
            }
        }
        for (i, &h) in has_l.iter().enumerate() {
            if h {
                b_map.push((i, false));
            }
        }
        let mc = b_map.len();
        let ac = csc_from_mask(mc, n, |r, j| in_pat(b_map[r].0, j));
        let mut a_map = Vec::with_capacity(ac.nzval.len());
        for j in 0..n {
            for k in ac.colptr[j]..ac.colptr[j + 1] {
                let (row, upper_side) = b_map[ac.rowval[k]];
                a_map.push((row + j * m, if upper_side { 1.0 } else { -1.0 }));
            }
        }
        // P pattern: the full upper triangle of the free block, and only the
        // diagonal for the slack candidates (their cross terms are
        // structurally zero; entries there are ignored by clarabel and must
        // be zero).
        let n_free = n - n_slack;
        let pc = csc_from_mask(n, n, |i, j| i <= j && (j < n_free || i == j));
        let mut p_map = Vec::with_capacity(pc.nzval.len());
        for j in 0..n {
            for k in pc.colptr[j]..pc.colptr[j + 1] {
                p_map.push(pc.rowval[k] + j * n);
            }
        }
        let core = SparseQp::new(pc, ac, 0, settings)?;
        let active = DualActiveSet::new(n, m, a_pattern, &has_l, &has_u, settings.active_set)?;
        let slack_row = (0..m)
            .map(|i| n_slack > 0 && (0..n).all(|j| j >= n_free || !in_pat(i, j)))
            .collect();
        Ok(Self {
            n,
            n_free,
            m,
            p: DMatrix::zeros(n, n),
            q: DVector::zeros(n),
            a: DMatrix::zeros(m, n),
            l: DVector::from_column_slice(lower),
            u: DVector::from_column_slice(upper),
            has_l,
            has_u,
            settings: *settings,
            active,
            last_active_set: None,
            slack_row,
            x: vec![0.0; n],
            core,
            p_map,
            a_map,
            b_map,
        })
    }

    /// Number of variables.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of constraint rows of `l ≤ A x ≤ u`.
    pub fn m(&self) -> usize {
        self.m
    }

    /// Number of Cholesky factorisations of `P` done by the active-set solver
    /// so far (the factor is reused while `P` does not change).
    pub fn factorizations(&self) -> u64 {
        self.active.factorizations()
    }

    /// The active-set solver (its working set, multipliers, counters).
    pub fn active_set(&self) -> &DualActiveSet {
        &self.active
    }

    /// How the active-set solver ended in the last [`DenseQp::solve`]
    /// (`None` when it was not run).
    pub fn last_active_set_status(&self) -> Option<ActiveSetStatus> {
        self.last_active_set
    }

    /// Forget the active-set warm start.
    pub fn reset_warm_start(&mut self) {
        self.active.reset();
    }

    /// The Hessian, to be overwritten in place (fill both triangles).
    pub fn p_mut(&mut self) -> &mut DMatrix<f64> {
        &mut self.p
    }

    /// The linear cost, to be overwritten in place.
    pub fn q_mut(&mut self) -> &mut DVector<f64> {
        &mut self.q
    }

    /// The constraint matrix, to be overwritten in place (only entries in the
    /// pattern are used).
    pub fn a_mut(&mut self) -> &mut DMatrix<f64> {
        &mut self.a
    }

    /// Lower bounds (entries that were infinite at construction are ignored).
    pub fn l_mut(&mut self) -> &mut DVector<f64> {
        &mut self.l
    }

    /// Upper bounds (entries that were infinite at construction are ignored).
    pub fn u_mut(&mut self) -> &mut DVector<f64> {
        &mut self.u
    }

    /// Solution buffer of the last [`DenseQp::solve`].
    pub fn solution(&self) -> &[f64] {
        &self.x
    }

    /// Hessian currently stored.
    pub fn p(&self) -> &DMatrix<f64> {
        &self.p
    }

    /// Linear cost currently stored.
    pub fn q(&self) -> &DVector<f64> {
        &self.q
    }

    /// Constraint matrix currently stored (`m × n`).
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }

    /// Lower bounds currently stored (`-∞` where a row has no lower bound).
    pub fn l(&self) -> &DVector<f64> {
        &self.l
    }

    /// Upper bounds currently stored (`+∞` where a row has no upper bound).
    pub fn u(&self) -> &DVector<f64> {
        &self.u
    }

    /// Copy a whole problem in (dimensions must match; `a = None` keeps the
    /// current `A`). Errors on wrong sizes; non-finite numbers make the
    /// following [`DenseQp::solve`] report `Failed`.
    pub fn update(
        &mut self,
        p: &DMatrix<f64>,
        q: &[f64],
        a: Option<&DMatrix<f64>>,
        l: &[f64],
        u: &[f64],
    ) -> Result<(), MpcError> {
        if p.nrows() != self.n || p.ncols() != self.n || q.len() != self.n {
            return Err(MpcError::InvalidConfig("qp update: P/q size".into()));
        }
        if l.len() != self.m || u.len() != self.m {
            return Err(MpcError::InvalidConfig("qp update: bound size".into()));
        }
        if let Some(a) = a {
            if a.nrows() != self.m || a.ncols() != self.n {
                return Err(MpcError::InvalidConfig("qp update: A size".into()));
            }
            self.a.copy_from(a);
        }
        self.p.copy_from(p);
        self.q.as_mut_slice().copy_from_slice(q);
        self.l.as_mut_slice().copy_from_slice(l);
        self.u.as_mut_slice().copy_from_slice(u);
        Ok(())
    }

    fn failed(&self, solver: QpSolver) -> QpResult<'_> {
        QpResult {
            status: QpStatus::Failed,
            iterations: 0,
            solver,
            x: &self.x,
        }
    }

    /// Solve with the current numbers: the active-set solver first (when
    /// [`QpSettings::fast_path`] is on), `clarabel` if it fails. Allocates
    /// nothing on the active-set path (`clarabel` allocates inside its own
    /// solve and on the first call, which builds the interior-point solver).
    pub fn solve(&mut self) -> QpResult<'_> {
        let t0 = Instant::now();
        self.last_active_set = None;
        // Present bounds must be finite (a NaN/inf there is a caller bug).
        let bounds_ok = (0..self.m).all(|i| {
            (!self.has_l[i] || self.l[i].is_finite()) && (!self.has_u[i] || self.u[i].is_finite())
        });
        // Slack candidates must not couple to other variables in P.
        let nf = self.n_free;
        let slack_ok = (nf..self.n).all(|s| (0..self.n).all(|j| j == s || self.p[(s, j)] == 0.0));
        // The active-set solver checks P, q and A itself (P only when it
        // changed); a full scan is needed only without it or when it
        // reports non-finite numbers (in the data, or only in its iterates).
        if !(bounds_ok && slack_ok) || (!self.settings.fast_path && !self.numbers_finite()) {
            return self.failed(QpSolver::ActiveSet);
        }
        let budget = self.settings.time_limit_s;
        let budget = if budget > 0.0 { budget } else { f64::INFINITY };
        if self.settings.fast_path {
            // A budget too long for a Duration (found by the fuzzer: 1e44 s
            // panicked in from_secs_f64) is no deadline, like an infinite one.
            let deadline = Duration::try_from_secs_f64(budget)
                .ok()
                .and_then(|d| t0.checked_add(d));
            let st = self.active.solve(
                &self.p,
                self.q.as_slice(),
                &self.a,
                self.l.as_slice(),
                self.u.as_slice(),
                deadline,
            );
            let Ok(st) = st else {
                return self.failed(QpSolver::ActiveSet);
            };
            if st == ActiveSetStatus::NonFinite && !self.numbers_finite() {
                return self.failed(QpSolver::ActiveSet);
            }
            self.last_active_set = Some(st);
            let iterations = self.active.iterations();
            match st {
                ActiveSetStatus::Optimal => {
                    self.x.copy_from_slice(self.active.solution());
                    let only_slacks = self.active.active_set().all(|(i, _)| self.slack_row[i]);
                    let status = if only_slacks {
                        QpStatus::Unconstrained
                    } else {
                        QpStatus::Solved
                    };
                    return QpResult {
                        status,
                        iterations,
                        solver: QpSolver::ActiveSet,
                        x: &self.x,
                    };
                }
                ActiveSetStatus::MaxTime => {
                    self.x.copy_from_slice(self.active.solution());
                    return QpResult {
                        status: QpStatus::MaxTime,
                        iterations,
                        solver: QpSolver::ActiveSet,
                        x: &self.x,
                    };
                }
                _ => {}
            }
        }
        let left = budget - t0.elapsed().as_secs_f64();
        if left <= 0.0 {
            return QpResult {
                status: QpStatus::MaxTime,
                iterations: 0,
                solver: QpSolver::Clarabel,
                x: &self.x,
            };
        }
        self.clarabel_within(left)
    }

    /// Whether `P`, `q` and `A` are all finite.
    fn numbers_finite(&self) -> bool {
        self.p.iter().all(|v| v.is_finite())
            && self.q.iter().all(|v| v.is_finite())
            && self.a.iter().all(|v| v.is_finite())
    }

    /// Solve with `clarabel` only (no active set), e.g. to compare both
    /// solvers; its time limit is [`QpSettings::time_limit_s`].
    pub fn solve_clarabel(&mut self) -> QpResult<'_> {
        let budget = self.settings.time_limit_s;
        self.clarabel_within(if budget > 0.0 { budget } else { f64::INFINITY })
    }

    fn clarabel_within(&mut self, limit_s: f64) -> QpResult<'_> {
        {
            let pv = self.core.p_values_mut();
            for (dst, &src) in pv.iter_mut().zip(self.p_map.iter()) {
                *dst = self.p.as_slice()[src];
            }
        }
        {
            let av = self.core.a_values_mut();
            for (dst, &(src, sign)) in av.iter_mut().zip(self.a_map.iter()) {
                *dst = sign * self.a.as_slice()[src];
            }
        }
        self.core.q_mut().copy_from_slice(self.q.as_slice());
        {
            let b = self.core.b_mut();
            for (dst, &(row, upper)) in b.iter_mut().zip(self.b_map.iter()) {
                *dst = if upper { self.u[row] } else { -self.l[row] };
            }
        }
        let r = self.core.solve_within(limit_s);
        let (status, iterations) = (r.status, r.iterations);
        self.x.copy_from_slice(r.x);
        QpResult {
            status,
            iterations,
            solver: QpSolver::Clarabel,
            x: &self.x,
        }
    }
}
