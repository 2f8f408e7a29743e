//! Reusable quadratic-programming layer: a persistent `clarabel` solver with a
//! fixed sparsity pattern ([`SparseQp`]) and a dense-condensed front end with
//! an exact unconstrained fast path ([`DenseQp`]).
//!
//! Both solve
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
//! The `clarabel` solver itself is created on the first solve, with the first
//! real problem data, so that its equilibration (row/column scaling, which is
//! computed once at construction and re-applied to every update) is computed
//! from representative numbers rather than from placeholder zeros.

use crate::MpcError;
use clarabel::algebra::{CscMatrix, TriangularMatrixChecks};
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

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
    /// Try the unconstrained optimum first ([`DenseQp`] only).
    pub fast_path: bool,
    /// Constraint violation accepted by the fast-path feasibility check
    /// (absolute, in the units of each constraint row).
    pub feas_tol: f64,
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
            feas_tol: 1e-9,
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
        if !(self.feas_tol.is_finite() && self.feas_tol >= 0.0) {
            return Err(MpcError::InvalidConfig(format!(
                "qp.feas_tol must be non-negative and finite, got {}",
                self.feas_tol
            )));
        }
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
    /// The unconstrained optimum satisfied every constraint; no interior-point
    /// iteration was run. It is the exact constrained optimum.
    Unconstrained,
    /// `clarabel` converged to its tolerance.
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

/// Result of [`DenseQp::solve`] / [`SparseQp::solve`]; `x` borrows the
/// solver's preallocated solution buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpResult<'a> {
    /// What happened.
    pub status: QpStatus,
    /// Interior-point iterations (0 on the fast path).
    pub iterations: u32,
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
        let all_finite = self.p.nzval.iter().all(|v| v.is_finite())
            && self.a.nzval.iter().all(|v| v.is_finite())
            && self.q.iter().all(|v| v.is_finite())
            && self.b.iter().all(|v| v.is_finite());
        if !all_finite {
            return QpResult {
                status: QpStatus::Failed,
                iterations: 0,
                x: &self.x,
            };
        }
        if self.solver.is_none() {
            match DefaultSolver::new(
                &self.p,
                &self.q,
                &self.a,
                &self.b,
                &self.cones,
                self.settings.clone(),
            ) {
                Ok(s) => self.solver = Some(s),
                Err(_) => {
                    return QpResult {
                        status: QpStatus::Failed,
                        iterations: 0,
                        x: &self.x,
                    }
                }
            }
        } else if let Some(s) = self.solver.as_mut() {
            let ok = s.update_P(&self.p.nzval).is_ok()
                && s.update_A(&self.a.nzval).is_ok()
                && s.update_q(&self.q).is_ok()
                && s.update_b(&self.b).is_ok();
            if !ok {
                return QpResult {
                    status: QpStatus::Failed,
                    iterations: 0,
                    x: &self.x,
                };
            }
        }
        let Some(s) = self.solver.as_mut() else {
            return QpResult {
                status: QpStatus::Failed,
                iterations: 0,
                x: &self.x,
            };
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

/// A dense QP with two-sided bounds and an exact unconstrained fast path:
///
/// ```text
/// minimise ½ xᵀ P x + qᵀ x   s.t.   l ≤ A x ≤ u
/// ```
///
/// `P` is dense `n × n` (symmetric; both triangles must be filled; the
/// slack candidates may only have diagonal entries and must not couple to
/// other variables), `A` is
/// dense `m × n` with a structural pattern fixed at construction (entries
/// outside the pattern must stay zero). A bound that is infinite at construction
/// is absent for good (no huge numbers are handed to the solver); a bound that
/// is finite at construction must stay finite.
///
/// The last `n_slack` variables are *slack candidates*: the fast path fixes
/// them at zero, minimises over the others with a dense Cholesky solve (the
/// factor is cached while `P` does not change) and accepts the point when it
/// satisfies every row of `l ≤ A x ≤ u` and the cost gradient with respect to
/// each slack is non-negative. Those are exactly the KKT conditions when the
/// slacks carry a `≥ 0` bound row, so the accepted point is the constrained
/// optimum. Otherwise the problem goes to the persistent `clarabel` solver.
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
    chol: Option<Cholesky<f64, Dyn>>,
    chol_src: DMatrix<f64>,
    chol_valid: bool,
    xf: DVector<f64>,
    x: Vec<f64>,
    // clarabel mapping
    core: SparseQp,
    p_map: Vec<usize>,
    a_map: Vec<(usize, f64)>,
    b_map: Vec<(usize, bool)>,
    /// Cholesky factorisations done (diagnostic).
    factorizations: u64,
}

impl std::fmt::Debug for DenseQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DenseQp")
            .field("n", &self.n)
            .field("n_free", &self.n_free)
            .field("m", &self.m)
            .field("core", &self.core)
            .finish()
    }
}

impl DenseQp {
    /// Create the problem.
    ///
    /// `n` variables, the last `n_slack` of them slack candidates (see the
    /// type docs); `a_pattern` is the structural pattern of `A` (`m × n`,
    /// `None` = fully dense); `lower` / `upper` (length `m`) say by their
    /// finiteness which bounds exist (the values are the initial bounds).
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
        let n_free_pat = n - n_slack;
        let pc = csc_from_mask(n, n, |i, j| i <= j && (j < n_free_pat || i == j));
        let mut p_map = Vec::with_capacity(pc.nzval.len());
        for j in 0..n {
            for k in pc.colptr[j]..pc.colptr[j + 1] {
                p_map.push(pc.rowval[k] + j * n);
            }
        }
        let core = SparseQp::new(pc, ac, 0, settings)?;
        let n_free = n - n_slack;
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
            chol: None,
            chol_src: DMatrix::from_element(n_free, n_free, f64::NAN),
            chol_valid: false,
            xf: DVector::zeros(n_free),
            x: vec![0.0; n],
            core,
            p_map,
            a_map,
            b_map,
            factorizations: 0,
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

    /// Number of Cholesky factorisations done so far (the factor is reused
    /// while the free block of `P` does not change).
    pub fn factorizations(&self) -> u64 {
        self.factorizations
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

    /// Solve with the current numbers: fast path first (when enabled), then
    /// `clarabel`. Allocates nothing (except inside `clarabel`'s own solve and
    /// on the first call, which builds the interior-point solver).
    pub fn solve(&mut self) -> QpResult<'_> {
        // Present bounds must be finite (a NaN/inf there is a caller bug).
        let bounds_ok = (0..self.m).all(|i| {
            (!self.has_l[i] || self.l[i].is_finite()) && (!self.has_u[i] || self.u[i].is_finite())
        });
        // Slack candidates must not couple to other variables in P.
        let nf = self.n_free;
        let slack_ok = (nf..self.n).all(|s| (0..self.n).all(|j| j == s || self.p[(s, j)] == 0.0));
        let data_ok = bounds_ok
            && slack_ok
            && self.p.iter().all(|v| v.is_finite())
            && self.q.iter().all(|v| v.is_finite())
            && self.a.iter().all(|v| v.is_finite());
        if !data_ok {
            return QpResult {
                status: QpStatus::Failed,
                iterations: 0,
                x: &self.x,
            };
        }
        if self.settings.fast_path && self.try_fast_path() {
            return QpResult {
                status: QpStatus::Unconstrained,
                iterations: 0,
                x: &self.x,
            };
        }
        self.solve_clarabel()
    }

    /// Solve with `clarabel` only (no fast path), e.g. to compare both paths.
    pub fn solve_clarabel(&mut self) -> QpResult<'_> {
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
        let r = self.core.solve();
        let (status, iterations) = (r.status, r.iterations);
        self.x.copy_from_slice(r.x);
        QpResult {
            status,
            iterations,
            x: &self.x,
        }
    }

    fn try_fast_path(&mut self) -> bool {
        let nf = self.n_free;
        if nf == 0 {
            return false;
        }
        // Refactor only when the free block of P changed.
        let changed = !self.chol_valid
            || (0..nf).any(|j| (0..nf).any(|i| self.chol_src[(i, j)] != self.p[(i, j)]));
        if changed {
            self.chol_valid = false;
            let mut buf = match self.chol.take() {
                Some(c) => c.unpack_dirty(),
                None => DMatrix::zeros(nf, nf),
            };
            for j in 0..nf {
                for i in 0..nf {
                    let v = self.p[(i, j)];
                    buf[(i, j)] = v;
                    self.chol_src[(i, j)] = v;
                }
            }
            self.factorizations += 1;
            match Cholesky::new(buf) {
                Some(c) => {
                    self.chol = Some(c);
                    self.chol_valid = true;
                }
                None => return false,
            }
        }
        let Some(chol) = self.chol.as_ref() else {
            return false;
        };
        for i in 0..nf {
            self.xf[i] = -self.q[i];
        }
        chol.solve_mut(&mut self.xf);
        for i in 0..nf {
            self.x[i] = self.xf[i];
        }
        for v in self.x[nf..].iter_mut() {
            *v = 0.0;
        }
        if !self.x.iter().all(|v| v.is_finite()) {
            return false;
        }
        let tol = self.settings.feas_tol;
        for i in 0..self.m {
            let mut ax = 0.0;
            for j in 0..nf {
                ax += self.a[(i, j)] * self.x[j];
            }
            if (self.has_u[i] && ax > self.u[i] + tol) || (self.has_l[i] && ax < self.l[i] - tol) {
                return false;
            }
        }
        // Dual feasibility for the slacks held at their zero bound.
        for s in nf..self.n {
            let mut g = self.q[s];
            for j in 0..nf {
                g += self.p[(s, j)] * self.x[j];
            }
            if g < -tol {
                return false;
            }
        }
        true
    }
}
