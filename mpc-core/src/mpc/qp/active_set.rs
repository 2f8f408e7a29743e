//! Dense dual active-set QP solver for small strictly convex problems
//!
//! ```text
//! minimise ½ zᵀ P z + qᵀ z   s.t.   l ≤ A z ≤ u          (P ≻ 0, n ≲ 100)
//! ```
//!
//! The method is the dual active-set method of Goldfarb and Idnani in the
//! least-distance form used by DAQP (Arnström, Bemporad, Axehill, *A dual
//! active-set solver for embedded quadratic programming using recursive LDLᵀ
//! updates*, IEEE TAC 2022). With the Cholesky factor `P = L Lᵀ` and the
//! unconstrained minimiser `z_u = −P⁻¹ q`, the change of variables
//! `v = Lᵀ (z − z_u)` turns the QP into the least-distance problem
//!
//! ```text
//! minimise ½ ‖v‖²   s.t.   l − A z_u ≤ M v ≤ u − A z_u,     M = A L⁻ᵀ,
//! ```
//!
//! whose dual is a bound-constrained quadratic in the multipliers `λ`
//! (`λ_i ≥ 0` for a row held at its upper bound, `≤ 0` at its lower bound,
//! free for an equality). The solver keeps a working set `W` of rows held at
//! one of their bounds and the `LDLᵀ` factor of the Gram matrix
//! `M_W M_Wᵀ`, updated by one row/column per iteration:
//!
//! 1. solve `M_W M_Wᵀ λ* = −d_W` (the stationary point of the dual on `W`);
//! 2. if a component of `λ*` has the wrong sign, step from the current dual
//!    iterate towards `λ*` until the first multiplier reaches zero and drop
//!    that row (the dual objective decreases);
//! 3. otherwise accept `λ = λ*`, form `v = −M_Wᵀ λ`, `z = z_u + L⁻ᵀ v`, and
//!    add the most violated row (in the row's own units); if no row is
//!    violated by more than the primal tolerance, `z` satisfies the KKT
//!    conditions: stop.
//! 4. A row whose `M` row is linearly dependent on the working set's (a
//!    singular Gram update) is handled by a step along the null direction of
//!    the extended Gram matrix, which frees one of the old rows; if no old
//!    row blocks that step, the dual is unbounded and the QP is infeasible.
//!
//! Warm start: the working set and multipliers of the previous solve are kept.
//! When `P` and the working set's rows of `A` are bit-for-bit those of the
//! previous solve, their Gram factor is reused as it is, so a step whose active
//! set did not change costs two triangular solves and one pass over the rows.
//! Otherwise the previous working set is re-factored row by row (rows that
//! have become linearly dependent are dropped).
//!
//! Rows of `M` are computed lazily (only for rows that enter the working set)
//! from the sparsity pattern of `A`: a box row `z_j ≤ u` costs one forward
//! substitution started at column `j`. The Cholesky factor is recomputed only
//! when `P` changes (compared bit for bit).
//!
//! Safeguards: an iteration limit, a wall-clock deadline, a cycling guard
//! (no increase of the dual objective `‖v‖²` for `cycle_limit` consecutive
//! additions) and non-finite checks; each ends the solve with a status, so
//! that the caller can fall back to the interior-point solver. Nothing is
//! allocated after construction.

// Index loops mirror the linear algebra (row i, column j).
#![allow(clippy::needless_range_loop)]

use crate::MpcError;
use nalgebra::DMatrix;
use std::time::Instant;

/// Why the active-set solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActiveSetStatus {
    /// Primal feasible to `primal_tol`, dual feasible to `dual_tol`: the
    /// optimum.
    Optimal,
    /// The constraints admit no point (dual unbounded, or `l_i > u_i`).
    Infeasible,
    /// `P` is not positive definite (its Cholesky factorisation failed).
    NotConvex,
    /// Iteration limit reached.
    MaxIterations,
    /// Deadline reached.
    MaxTime,
    /// No progress of the dual objective over `cycle_limit` additions.
    Cycling,
    /// Non-finite numbers in the data or the iterates.
    NonFinite,
}

/// Settings of [`DualActiveSet`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveSetSettings {
    /// Iteration limit (one iteration = one row added or removed).
    pub max_iter: u32,
    /// Accepted constraint violation, in the units of each row of `A z`.
    pub primal_tol: f64,
    /// Accepted wrong-sign multiplier (absolute).
    pub dual_tol: f64,
    /// A row is linearly dependent on the working set when its Gram pivot is
    /// below `sing_tol · ‖m_i‖²` (relative).
    pub sing_tol: f64,
    /// Consecutive additions without increase of the dual objective before
    /// the solve is declared cycling.
    pub cycle_limit: u32,
}

impl Default for ActiveSetSettings {
    fn default() -> Self {
        Self {
            max_iter: 500,
            primal_tol: 1e-9,
            dual_tol: 1e-12,
            sing_tol: 1e-11,
            cycle_limit: 20,
        }
    }
}

impl ActiveSetSettings {
    /// Check the settings: at least one iteration, non-negative finite
    /// tolerances, a positive singularity tolerance.
    pub fn validate(&self) -> Result<(), MpcError> {
        let bad = |name: &str, v: f64| {
            MpcError::InvalidConfig(format!(
                "active set: {name} must be finite and >= 0, got {v}"
            ))
        };
        if self.max_iter == 0 {
            return Err(MpcError::InvalidConfig(
                "active set: max_iter must be >= 1".into(),
            ));
        }
        for (name, v) in [("primal_tol", self.primal_tol), ("dual_tol", self.dual_tol)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(name, v));
            }
        }
        if !(self.sing_tol.is_finite() && self.sing_tol > 0.0 && self.sing_tol < 1.0) {
            return Err(MpcError::InvalidConfig(format!(
                "active set: sing_tol must lie in (0, 1), got {}",
                self.sing_tol
            )));
        }
        Ok(())
    }
}

/// Side of a row in the working set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Held at its lower bound (`λ ≤ 0`).
    Lower,
    /// Held at its upper bound (`λ ≥ 0`).
    Upper,
    /// An equality row (`l = u`, `λ` free).
    Equal,
}

const INACTIVE: u8 = 0;

fn side_code(s: Side) -> u8 {
    match s {
        Side::Lower => 1,
        Side::Upper => 2,
        Side::Equal => 3,
    }
}

/// Dense dual active-set solver with warm start (see the module docs).
///
/// The structure is fixed at construction: `n` variables, `m` rows, the
/// sparsity pattern of `A` and which rows have a lower / upper bound at all.
/// Each [`DualActiveSet::solve`] takes the numbers.
#[derive(Debug, Clone)]
pub struct DualActiveSet {
    n: usize,
    m: usize,
    settings: ActiveSetSettings,
    // A's pattern as compressed rows; values gathered at each solve.
    row_ptr: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    has_l: Vec<bool>,
    has_u: Vec<bool>,
    // Cholesky factor of P (lower, column-major) and the P it belongs to.
    p_seen: Vec<f64>,
    chol: Vec<f64>,
    chol_ok: bool,
    factorizations: u64,
    // Unconstrained minimiser and its row values A z_u.
    zu: Vec<f64>,
    azu: Vec<f64>,
    // Rows of M = A L⁻ᵀ (row-major), valid where m_gen[i] == gen; each row
    // is zero before m_start[i].
    mrows: Vec<f64>,
    m_gen: Vec<u64>,
    m_start: Vec<usize>,
    gen: u64,
    // Working set, its multipliers and the LDLᵀ factor of its Gram matrix
    // (unit lower, row-major, stride kmax).
    state: Vec<u8>,
    ws: Vec<usize>,
    side: Vec<Side>,
    lam: Vec<f64>,
    lam_star: Vec<f64>,
    gl: Vec<f64>,
    gd: Vec<f64>,
    kmax: usize,
    /// The last row of the working set is linearly dependent (pivot zero).
    singular: bool,
    /// The factor of the working set is consistent with the current M.
    factor_ok: bool,
    // Scratch and the solution.
    v: Vec<f64>,
    z: Vec<f64>,
    t1: Vec<f64>,
    t2: Vec<f64>,
    prev_ws: Vec<(usize, Side, f64)>,
    iterations: u32,
}

impl DualActiveSet {
    /// Preallocate for `n` variables and `m` rows. `pattern` (`m × n`, `None`
    /// = dense) is the structural pattern of `A`: entries outside it are
    /// never read. `has_l[i]` / `has_u[i]` say whether row `i` has a lower /
    /// upper bound at all (absent bounds are ignored at every solve).
    pub fn new(
        n: usize,
        m: usize,
        pattern: Option<&DMatrix<bool>>,
        has_l: &[bool],
        has_u: &[bool],
        settings: ActiveSetSettings,
    ) -> Result<Self, MpcError> {
        settings.validate()?;
        if n == 0 {
            return Err(MpcError::InvalidConfig("active set: no variables".into()));
        }
        if has_l.len() != m || has_u.len() != m {
            return Err(MpcError::InvalidConfig(format!(
                "active set: bound flags must have length m = {m}"
            )));
        }
        if let Some(p) = pattern {
            if p.nrows() != m || p.ncols() != n {
                return Err(MpcError::InvalidConfig(format!(
                    "active set: pattern is {}x{}, expected {m}x{n}",
                    p.nrows(),
                    p.ncols()
                )));
            }
        }
        let mut row_ptr = Vec::with_capacity(m + 1);
        let mut cols = Vec::new();
        row_ptr.push(0);
        for i in 0..m {
            for j in 0..n {
                if pattern.map(|p| p[(i, j)]).unwrap_or(true) {
                    cols.push(j);
                }
            }
            row_ptr.push(cols.len());
        }
        let m_start = (0..m)
            .map(|i| {
                if row_ptr[i] < row_ptr[i + 1] {
                    cols[row_ptr[i]]
                } else {
                    n
                }
            })
            .collect();
        let nnz = cols.len();
        let kmax = n + 1;
        Ok(Self {
            n,
            m,
            settings,
            row_ptr,
            cols,
            vals: vec![f64::NAN; nnz],
            has_l: has_l.to_vec(),
            has_u: has_u.to_vec(),
            p_seen: vec![f64::NAN; n * n],
            chol: vec![0.0; n * n],
            chol_ok: false,
            factorizations: 0,
            zu: vec![0.0; n],
            azu: vec![0.0; m],
            mrows: vec![0.0; m * n],
            m_gen: vec![0; m],
            m_start,
            gen: 1,
            state: vec![INACTIVE; m],
            ws: Vec::with_capacity(kmax),
            side: Vec::with_capacity(kmax),
            lam: vec![0.0; kmax],
            lam_star: vec![0.0; kmax],
            gl: vec![0.0; kmax * kmax],
            gd: vec![0.0; kmax],
            kmax,
            singular: false,
            factor_ok: false,
            v: vec![0.0; n],
            z: vec![0.0; n],
            t1: vec![0.0; n.max(kmax)],
            t2: vec![0.0; n.max(kmax)],
            prev_ws: Vec::with_capacity(kmax),
            iterations: 0,
        })
    }

    /// Number of variables.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of rows.
    pub fn m(&self) -> usize {
        self.m
    }

    /// The settings in use.
    pub fn settings(&self) -> &ActiveSetSettings {
        &self.settings
    }

    /// Solution of the last solve (meaningful after [`ActiveSetStatus::Optimal`]).
    pub fn solution(&self) -> &[f64] {
        &self.z
    }

    /// Iterations of the last solve (rows added plus rows removed).
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// Cholesky factorisations of `P` done so far (the factor is reused while
    /// `P` does not change).
    pub fn factorizations(&self) -> u64 {
        self.factorizations
    }

    /// Number of rows in the working set (the active rows at the optimum).
    pub fn active_len(&self) -> usize {
        self.ws.len()
    }

    /// The working set: row index and side, in the order they were added.
    pub fn active_set(&self) -> impl Iterator<Item = (usize, Side)> + '_ {
        self.ws.iter().copied().zip(self.side.iter().copied())
    }

    /// Multipliers of the last solve, one per row (`out.len() == m`): `y_i > 0`
    /// at an active upper bound, `< 0` at an active lower bound, 0 for
    /// inactive rows, so that `P z + q + Aᵀ y = 0` at the optimum.
    pub fn duals(&self, out: &mut [f64]) {
        out.fill(0.0);
        for (k, &i) in self.ws.iter().enumerate() {
            if i < out.len() {
                out[i] = self.lam[k];
            }
        }
    }

    /// Forget the warm start (the next solve starts from the empty working set).
    pub fn reset(&mut self) {
        self.clear_ws();
        self.prev_ws.clear();
    }

    fn clear_ws(&mut self) {
        for &i in &self.ws {
            self.state[i] = INACTIVE;
        }
        self.ws.clear();
        self.side.clear();
        self.singular = false;
        self.factor_ok = true;
    }

    /// Solve `min ½ zᵀPz + qᵀz s.t. l ≤ Az ≤ u` for these numbers, warm
    /// started from the previous working set. `p` (`n × n`, symmetric, both
    /// triangles read) and `a` (`m × n`, pattern entries read) are dense;
    /// `l`, `u` have length `m` (entries of absent bounds are ignored).
    /// Errors only on wrong sizes; numerical trouble is a status.
    pub fn solve(
        &mut self,
        p: &DMatrix<f64>,
        q: &[f64],
        a: &DMatrix<f64>,
        l: &[f64],
        u: &[f64],
        deadline: Option<Instant>,
    ) -> Result<ActiveSetStatus, MpcError> {
        let (n, m) = (self.n, self.m);
        if p.nrows() != n || p.ncols() != n || q.len() != n {
            return Err(MpcError::InvalidConfig("active set: P/q size".into()));
        }
        if a.nrows() != m || a.ncols() != n || l.len() != m || u.len() != m {
            return Err(MpcError::InvalidConfig("active set: A/l/u size".into()));
        }
        self.iterations = 0;
        if !q.iter().all(|v| v.is_finite()) {
            return Ok(ActiveSetStatus::NonFinite);
        }
        for i in 0..m {
            let lo = self.has_l[i] && !l[i].is_finite();
            let up = self.has_u[i] && !u[i].is_finite();
            if lo || up {
                return Ok(ActiveSetStatus::NonFinite);
            }
            if self.has_l[i] && self.has_u[i] && l[i] > u[i] {
                return Ok(ActiveSetStatus::Infeasible);
            }
        }
        if let Some(st) = self.load_p(p) {
            return Ok(st);
        }
        if !self.load_a(a) {
            return Ok(ActiveSetStatus::NonFinite);
        }
        self.unconstrained(q);
        self.prepare_working_set(l, u);
        Ok(self.iterate(l, u, deadline))
    }

    /// Factor `P` when it differs from the last one. `Some(status)` on failure.
    fn load_p(&mut self, p: &DMatrix<f64>) -> Option<ActiveSetStatus> {
        let ps = p.as_slice();
        if self.chol_ok && ps == self.p_seen.as_slice() {
            return None;
        }
        if !ps.iter().all(|v| v.is_finite()) {
            self.chol_ok = false;
            return Some(ActiveSetStatus::NonFinite);
        }
        self.p_seen.copy_from_slice(ps);
        self.gen += 1; // every row of M changes
        self.factor_ok = false;
        self.factorizations += 1;
        self.chol_ok = cholesky_lower(self.n, ps, &mut self.chol);
        if self.chol_ok {
            None
        } else {
            Some(ActiveSetStatus::NotConvex)
        }
    }

    /// Gather the pattern values of `A`; invalidate the `M` rows that changed.
    /// `false` on non-finite entries.
    fn load_a(&mut self, a: &DMatrix<f64>) -> bool {
        let m = self.m;
        let av = a.as_slice();
        for i in 0..m {
            let mut changed = false;
            for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                let x = av[i + self.cols[k] * m];
                if !x.is_finite() {
                    return false;
                }
                if x.to_bits() != self.vals[k].to_bits() {
                    self.vals[k] = x;
                    changed = true;
                }
            }
            if changed {
                self.m_gen[i] = 0;
                if self.state[i] != INACTIVE {
                    self.factor_ok = false;
                }
            }
        }
        true
    }

    fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let mut s = 0.0;
        for k in self.row_ptr[i]..self.row_ptr[i + 1] {
            s += self.vals[k] * x[self.cols[k]];
        }
        s
    }

    /// `z_u = −P⁻¹ q` and `A z_u`.
    fn unconstrained(&mut self, q: &[f64]) {
        for (t, &qi) in self.t1.iter_mut().zip(q) {
            *t = -qi;
        }
        forward_subst(self.n, &self.chol, &mut self.t1[..self.n], 0);
        back_subst(self.n, &self.chol, &mut self.t1[..self.n]);
        self.zu.copy_from_slice(&self.t1[..self.n]);
        for i in 0..self.m {
            self.azu[i] = self.row_dot(i, &self.zu);
        }
    }

    fn is_eq(&self, i: usize, l: &[f64], u: &[f64]) -> bool {
        self.has_l[i] && self.has_u[i] && l[i] == u[i]
    }

    /// Keep the previous working set (its factor if still valid, else
    /// re-factored); equality rows always enter first.
    fn prepare_working_set(&mut self, l: &[f64], u: &[f64]) {
        // Sides must still exist and equalities must still be equalities.
        let mut consistent = !self.singular;
        for k in 0..self.ws.len() {
            let i = self.ws[k];
            let ok = match self.side[k] {
                Side::Equal => self.is_eq(i, l, u),
                Side::Lower => self.has_l[i] && !self.is_eq(i, l, u),
                Side::Upper => self.has_u[i] && !self.is_eq(i, l, u),
            };
            consistent &= ok;
        }
        let n_eq_ws = self.side.iter().filter(|s| **s == Side::Equal).count();
        let n_eq = (0..self.m).filter(|&i| self.is_eq(i, l, u)).count();
        consistent &= n_eq_ws == n_eq;
        if self.factor_ok && consistent {
            return;
        }
        self.prev_ws.clear();
        for k in 0..self.ws.len() {
            self.prev_ws.push((self.ws[k], self.side[k], self.lam[k]));
        }
        self.clear_ws();
        for i in 0..self.m {
            if self.is_eq(i, l, u) && !self.add_row(i, Side::Equal, 0.0) {
                self.drop_last();
            }
        }
        for k in 0..self.prev_ws.len() {
            let (i, s, lam) = self.prev_ws[k];
            let s_now = if self.is_eq(i, l, u) {
                continue; // already in
            } else {
                match s {
                    Side::Equal => {
                        if lam >= 0.0 {
                            Side::Upper
                        } else {
                            Side::Lower
                        }
                    }
                    other => other,
                }
            };
            let exists = match s_now {
                Side::Upper => self.has_u[i],
                Side::Lower => self.has_l[i],
                Side::Equal => true,
            };
            if !exists || self.ws.len() >= self.n {
                continue;
            }
            let lam0 = match s_now {
                Side::Upper => lam.max(0.0),
                Side::Lower => lam.min(0.0),
                Side::Equal => lam,
            };
            if !self.add_row(i, s_now, lam0) {
                self.drop_last();
            }
        }
    }

    /// Active bound of working-set entry `k`, shifted to the LDP: `d = b − a_iᵀ z_u`.
    fn d_of(&self, k: usize, l: &[f64], u: &[f64]) -> f64 {
        let i = self.ws[k];
        let b = match self.side[k] {
            Side::Lower => l[i],
            Side::Upper | Side::Equal => u[i],
        };
        b - self.azu[i]
    }

    fn iterate(&mut self, l: &[f64], u: &[f64], deadline: Option<Instant>) -> ActiveSetStatus {
        let s = self.settings;
        let mut best = f64::NEG_INFINITY;
        let mut stall = 0u32;
        loop {
            if self.iterations >= s.max_iter {
                return ActiveSetStatus::MaxIterations;
            }
            if let Some(d) = deadline {
                if self.iterations % 4 == 0 && Instant::now() >= d {
                    return ActiveSetStatus::MaxTime;
                }
            }
            if self.singular {
                self.iterations += 1;
                if !self.singular_step() {
                    return ActiveSetStatus::Infeasible;
                }
                continue;
            }
            self.compute_csp(l, u);
            if self.remove_blocking() {
                self.iterations += 1;
                continue;
            }
            let k = self.ws.len();
            self.lam[..k].copy_from_slice(&self.lam_star[..k]);
            if !self.primal() {
                return ActiveSetStatus::NonFinite;
            }
            let Some((j, side)) = self.most_violated(l, u) else {
                return ActiveSetStatus::Optimal;
            };
            // Dual objective ‖v‖² must grow; otherwise count a stall.
            let fval: f64 = self.v.iter().map(|x| x * x).sum();
            if fval > best * (1.0 + 1e-14) + 1e-300 {
                best = fval;
                stall = 0;
            } else {
                stall += 1;
                if stall > s.cycle_limit {
                    return ActiveSetStatus::Cycling;
                }
            }
            if self.ws.len() > self.n {
                return ActiveSetStatus::Infeasible;
            }
            self.iterations += 1;
            self.add_row(j, side, 0.0);
        }
    }

    /// Most violated row outside the working set, by more than `primal_tol`.
    fn most_violated(&self, l: &[f64], u: &[f64]) -> Option<(usize, Side)> {
        let tol = self.settings.primal_tol;
        let mut best: Option<(usize, Side)> = None;
        let mut worst = tol;
        for i in 0..self.m {
            if self.state[i] != INACTIVE {
                continue;
            }
            let ax = self.row_dot(i, &self.z);
            if self.has_u[i] && ax - u[i] > worst {
                worst = ax - u[i];
                best = Some((i, Side::Upper));
            }
            if self.has_l[i] && l[i] - ax > worst {
                worst = l[i] - ax;
                best = Some((i, Side::Lower));
            }
        }
        best.map(|(i, s)| (i, if self.is_eq(i, l, u) { Side::Equal } else { s }))
    }

    /// Row `i` of `M` (computed on first use after a change).
    fn ensure_mrow(&mut self, i: usize) {
        if self.m_gen[i] == self.gen {
            return;
        }
        let n = self.n;
        let row = &mut self.mrows[i * n..(i + 1) * n];
        row.fill(0.0);
        for k in self.row_ptr[i]..self.row_ptr[i + 1] {
            row[self.cols[k]] = self.vals[k];
        }
        let start = self.m_start[i].min(n);
        forward_subst(n, &self.chol, row, start);
        self.m_gen[i] = self.gen;
    }

    fn mrow(&self, i: usize) -> &[f64] {
        &self.mrows[i * self.n..(i + 1) * self.n]
    }

    fn mdot(&self, i: usize, j: usize) -> f64 {
        let s = self.m_start[i].max(self.m_start[j]);
        dot(&self.mrow(i)[s..], &self.mrow(j)[s..])
    }

    /// Append row `i` to the working set with multiplier `lam`, updating the
    /// Gram factor. Returns `false` (and flags `singular`) when the row is
    /// linearly dependent on the working set.
    fn add_row(&mut self, i: usize, side: Side, lam: f64) -> bool {
        self.ensure_mrow(i);
        let k = self.ws.len();
        let km = self.kmax;
        let nrm = self.mdot(i, i);
        // g = M_W m_i, then y = L⁻¹ g (unit lower), l = y ./ D.
        for r in 0..k {
            let w = self.ws[r];
            self.t1[r] = self.mdot(w, i);
        }
        for r in 0..k {
            let mut sum = self.t1[r];
            let row = &self.gl[r * km..r * km + r];
            for c in 0..r {
                sum -= row[c] * self.t1[c];
            }
            self.t1[r] = sum;
        }
        let mut dnew = nrm;
        for r in 0..k {
            let lr = self.t1[r] / self.gd[r];
            dnew -= self.t1[r] * lr;
            self.gl[k * km + r] = lr;
        }
        self.gl[k * km + k] = 1.0;
        self.ws.push(i);
        self.side.push(side);
        self.lam[k] = lam;
        self.state[i] = side_code(side);
        let singular = !regular_pivot(dnew, nrm, self.settings.sing_tol) || k >= self.n;
        if singular {
            self.gd[k] = 0.0;
            self.singular = true;
            false
        } else {
            self.gd[k] = dnew;
            true
        }
    }

    /// Remove the last working-set entry (used for a singular addition that
    /// is simply skipped).
    fn drop_last(&mut self) {
        if let Some(i) = self.ws.pop() {
            self.side.pop();
            self.state[i] = INACTIVE;
        }
        self.singular = false;
    }

    /// Remove working-set entry `r`, downdating the Gram factor (rank-one
    /// update of the trailing block, Gill–Golub–Murray–Saunders method C1).
    fn remove_at(&mut self, r: usize) {
        let k = self.ws.len();
        let km = self.kmax;
        let i = self.ws[r];
        self.state[i] = INACTIVE;
        let mut alpha = self.gd[r];
        // w = column r below the diagonal; alpha = D_r.
        let cnt = k - r - 1;
        for t in 0..cnt {
            self.t2[t] = self.gl[(r + 1 + t) * km + r];
        }
        // Shift rows r+1.. up by one and columns > r left by one.
        for row in r + 1..k {
            for c in 0..row {
                if c == r {
                    continue;
                }
                let dst_c = if c > r { c - 1 } else { c };
                self.gl[(row - 1) * km + dst_c] = self.gl[row * km + c];
            }
            self.gl[(row - 1) * km + (row - 1)] = 1.0;
        }
        for t in r..k - 1 {
            self.gd[t] = self.gd[t + 1];
            self.lam[t] = self.lam[t + 1];
            self.lam_star[t] = self.lam_star[t + 1];
            self.ws[t] = self.ws[t + 1];
            self.side[t] = self.side[t + 1];
        }
        self.ws.pop();
        self.side.pop();
        // Rank-one update of the trailing block (rows/cols r..k-1 now) with
        // alpha w wᵀ.
        for j in 0..cnt {
            let pj = self.t2[j];
            let dj = self.gd[r + j];
            let dbar = dj + alpha * pj * pj;
            let beta = if dbar > 0.0 { pj * alpha / dbar } else { 0.0 };
            alpha = if dbar > 0.0 { dj * alpha / dbar } else { 0.0 };
            self.gd[r + j] = dbar;
            for t in j + 1..cnt {
                let idx = (r + t) * km + (r + j);
                self.t2[t] -= pj * self.gl[idx];
                self.gl[idx] += beta * self.t2[t];
            }
        }
        // The last pivot may have been the singular zero; it is regular now
        // if the removed row carried the dependency.
        let k2 = self.ws.len();
        if k2 > 0 {
            let last = self.ws[k2 - 1];
            let nrm = self.mdot(last, last);
            self.singular = !regular_pivot(self.gd[k2 - 1], nrm, self.settings.sing_tol);
            if self.singular {
                self.gd[k2 - 1] = 0.0;
            }
        } else {
            self.singular = false;
        }
    }

    /// λ* = −(M_W M_Wᵀ)⁻¹ d_W.
    fn compute_csp(&mut self, l: &[f64], u: &[f64]) {
        let k = self.ws.len();
        let km = self.kmax;
        for r in 0..k {
            let mut sum = -self.d_of(r, l, u);
            for c in 0..r {
                sum -= self.gl[r * km + c] * self.t1[c];
            }
            self.t1[r] = sum;
        }
        for r in 0..k {
            self.t1[r] /= self.gd[r];
        }
        for r in (0..k).rev() {
            let mut sum = self.t1[r];
            for c in r + 1..k {
                sum -= self.gl[c * km + r] * self.lam_star[c];
            }
            self.lam_star[r] = sum;
        }
    }

    /// If λ* has a wrong-sign component, step towards it until the first
    /// multiplier hits zero and remove that row. Returns whether it did.
    fn remove_blocking(&mut self) -> bool {
        let tol = self.settings.dual_tol;
        let mut best: Option<usize> = None;
        let mut alpha = f64::INFINITY;
        for r in 0..self.ws.len() {
            let wrong = match self.side[r] {
                Side::Upper => self.lam_star[r] < -tol,
                Side::Lower => self.lam_star[r] > tol,
                Side::Equal => false,
            };
            if !wrong {
                continue;
            }
            let den = self.lam[r] - self.lam_star[r];
            let a = if den != 0.0 { self.lam[r] / den } else { 0.0 };
            let a = a.max(0.0);
            if a < alpha {
                alpha = a;
                best = Some(r);
            }
        }
        let Some(r) = best else {
            return false;
        };
        for t in 0..self.ws.len() {
            self.lam[t] += alpha * (self.lam_star[t] - self.lam[t]);
        }
        self.remove_at(r);
        true
    }

    /// Step along the null direction of the extended Gram matrix (the last
    /// working-set row is dependent): frees the first old row whose
    /// multiplier reaches zero. `false` when nothing blocks (infeasible).
    fn singular_step(&mut self) -> bool {
        let k = self.ws.len();
        let km = self.kmax;
        let last = k - 1;
        // p_old = −L⁻ᵀ l (l = the last row of L), p_last = 1.
        for r in (0..last).rev() {
            let mut sum = -self.gl[last * km + r];
            for c in r + 1..last {
                sum -= self.gl[c * km + r] * self.lam_star[c];
            }
            self.lam_star[r] = sum;
        }
        self.lam_star[last] = 1.0;
        if self.side[last] == Side::Lower {
            for r in 0..k {
                self.lam_star[r] = -self.lam_star[r];
            }
        }
        let mut best: Option<usize> = None;
        let mut alpha = f64::INFINITY;
        for r in 0..last {
            let p = self.lam_star[r];
            let blocks = match self.side[r] {
                Side::Upper => p < 0.0,
                Side::Lower => p > 0.0,
                Side::Equal => false,
            };
            if !blocks {
                continue;
            }
            let a = (-self.lam[r] / p).max(0.0);
            if a < alpha {
                alpha = a;
                best = Some(r);
            }
        }
        let Some(r) = best else {
            return false;
        };
        for t in 0..k {
            self.lam[t] += alpha * self.lam_star[t];
        }
        self.remove_at(r);
        true
    }

    /// `v = −M_Wᵀ λ`, `z = z_u + L⁻ᵀ v`. `false` on non-finite values.
    fn primal(&mut self) -> bool {
        let n = self.n;
        self.v.fill(0.0);
        for r in 0..self.ws.len() {
            let i = self.ws[r];
            let lr = self.lam[r];
            let s = self.m_start[i].min(n);
            let row = &self.mrows[i * n..(i + 1) * n];
            for (vj, mj) in self.v[s..].iter_mut().zip(&row[s..]) {
                *vj -= lr * mj;
            }
        }
        self.t1[..n].copy_from_slice(&self.v);
        back_subst(n, &self.chol, &mut self.t1[..n]);
        let mut ok = true;
        for j in 0..n {
            self.z[j] = self.zu[j] + self.t1[j];
            ok &= self.z[j].is_finite();
        }
        ok
    }
}

/// A Gram pivot `d` of a row with squared norm `nrm` is regular (the row is
/// linearly independent of the working set) when `d > tol · nrm`.
fn regular_pivot(d: f64, nrm: f64, tol: f64) -> bool {
    d.is_finite() && d > tol * nrm
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        t += x * y;
    }
    t
}

/// In-place Cholesky `P = L Lᵀ` of a column-major `n × n` matrix into `l`
/// (lower triangle, column-major; the strict upper triangle is zeroed).
/// `false` when `P` is not (numerically) positive definite.
fn cholesky_lower(n: usize, p: &[f64], l: &mut [f64]) -> bool {
    l.copy_from_slice(p);
    for j in 0..n {
        for i in 0..j {
            l[i + j * n] = 0.0;
        }
        // l_jj = sqrt(p_jj − Σ_k l_jk²)
        let mut d = l[j + j * n];
        for k in 0..j {
            d -= l[j + k * n] * l[j + k * n];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let djj = d.sqrt();
        l[j + j * n] = djj;
        for i in j + 1..n {
            let mut s = l[i + j * n];
            for k in 0..j {
                s -= l[i + k * n] * l[j + k * n];
            }
            l[i + j * n] = s / djj;
        }
    }
    true
}

/// Solve `L y = b` in place (column-major lower `L`), with `b` zero before `start`.
fn forward_subst(n: usize, l: &[f64], b: &mut [f64], start: usize) {
    for j in start..n {
        let col = &l[j * n..(j + 1) * n];
        let yj = b[j] / col[j];
        b[j] = yj;
        if yj != 0.0 {
            for i in j + 1..n {
                b[i] -= col[i] * yj;
            }
        }
    }
}

/// Solve `Lᵀ x = y` in place (column-major lower `L`).
fn back_subst(n: usize, l: &[f64], y: &mut [f64]) {
    for j in (0..n).rev() {
        let col = &l[j * n..(j + 1) * n];
        let s = dot(&col[j + 1..], &y[j + 1..]);
        y[j] = (y[j] - s) / col[j];
    }
}
