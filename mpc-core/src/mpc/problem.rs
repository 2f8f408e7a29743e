//! The per-step problem data shared by both QP formulations.
//!
//! Objective (both formulations, identical optimum):
//!
//! ```text
//! J = Σ_{k=1}^{N−1} (x_k − x̄_k)ᵀ Q (x_k − x̄_k)
//!   + Σ_{k=0}^{N−1} r_ff (δ_k − δ̄_k)² + r_dd (δ_k − δ_{k−1})²          (δ_{−1} = previous command)
//!   + (x_N − x̄_N)ᵀ P_f (x_N − x̄_N) + 2 (x_N − x̄_N)ᵀ p_xu (δ_{N−1} − δ̄_N) + p_uu (δ_{N−1} − δ̄_N)²
//!   + Σ_{k=1}^{N} (l1 σ_k + l2 σ_k²)                                     (lane slacks)
//! ```
//!
//! with the references `x̄_{k+1} = stages[k].x_ref`, `δ̄_k = stages[k].delta_ref`
//! (the equilibrium of each stage, `δ̄_N = δ̄_{N−1}`). The terminal term is the
//! cost-to-go of the stage cost in the augmented state `[x; δ_prev]`
//! (`super::terminal`); with `p_xu = 0`, `p_uu = 0` it is a plain
//! terminal weight.
//!
//! handed to the solvers as `½ zᵀ P z + qᵀ z` with `P`, `q` equal to half the
//! Hessian/gradient of `J`, subject to `x_{k+1} = A_k x_k + B_k δ_k + w_k`,
//! `|δ_k| ≤ δ_max`, `|δ_k − δ_{k−1}| ≤ ρ_k`, and (lane bounds)
//! `|e_y,k| ≤ m + σ_k`, `σ_k ≥ 0`.

use super::model::Stage;
use nalgebra::{SMatrix, SVector};

/// Soft lane-bound data of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneData {
    /// Admissible |e_y| without slack, metres.
    pub margin: f64,
    /// Linear slack weight.
    pub l1: f64,
    /// Quadratic slack weight.
    pub l2: f64,
}

/// One step's QP data, formulation independent. Index conventions: stage `k`
/// (0-based) maps `x_k` to `x_{k+1}` with input `δ_k`.
#[derive(Debug, Clone, Copy)]
pub struct ProblemData<'a, const NX: usize> {
    /// Discrete stages, length N.
    pub stages: &'a [Stage<NX>],
    /// Initial (delay-compensated) state.
    pub x0: SVector<f64, NX>,
    /// Diagonal of the stage state weight `Q`.
    pub q_diag: SVector<f64, NX>,
    /// Terminal weight `P_f` on `x_N − x̄_N` (symmetric).
    pub p_f: SMatrix<f64, NX, NX>,
    /// Terminal cross weight between `x_N − x̄_N` and `δ_{N−1} − δ̄_{N−1}`.
    pub p_xu: SVector<f64, NX>,
    /// Terminal weight on `δ_{N−1} − δ̄_{N−1}`.
    pub p_uu: f64,
    /// Weight on δ − δ_ref.
    pub r_ff: f64,
    /// Weight on δ_k − δ_{k−1}.
    pub r_dd: f64,
    /// Previously applied command, radians.
    pub u_prev: f64,
    /// Steering limit, radians.
    pub steer_max: f64,
    /// Rate bound of the first move (from `u_prev`), radians.
    pub rate_first: f64,
    /// Steering rate limit, rad/s (stage k ≥ 1 bound is `rate · stages[k].dt`).
    pub rate: f64,
    /// Index of e_y in the state.
    pub ey: usize,
    /// Lane bounds, when enabled.
    pub lane: Option<LaneData>,
}

impl<const NX: usize> ProblemData<'_, NX> {
    /// Horizon length.
    pub fn n(&self) -> usize {
        self.stages.len()
    }

    /// Bound on `|δ_k − δ_{k−1}|` for stage `k`.
    pub fn rate_bound(&self, k: usize) -> f64 {
        if k == 0 {
            self.rate_first
        } else {
            self.rate * self.stages[k].dt
        }
    }

    /// State weight of state `x_{k+1}` (stage index k): `Q` for k < N−1, `P_f` at the end.
    pub fn weight(&self, k: usize) -> SMatrix<f64, NX, NX> {
        if k + 1 == self.n() {
            self.p_f
        } else {
            SMatrix::from_diagonal(&self.q_diag)
        }
    }

    /// Reference of state `x_{k+1}`: the equilibrium of stage `k`.
    pub fn x_ref(&self, k: usize) -> SVector<f64, NX> {
        self.stages[k].x_ref
    }
}
