//! Discrete-time algebraic Riccati equation (DARE) for LQR design.
//!
//! Solves
//!
//! ```text
//! P = Aᵀ P A − Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A + Q
//! ```
//!
//! for the stabilising solution `P = Pᵀ ⪰ 0` and returns the optimal gain
//! `K = (R + Bᵀ P B)⁻¹ Bᵀ P A` for the control law `u = −K x`, which minimises
//! `Σ xₖᵀ Q xₖ + uₖᵀ R uₖ` subject to `xₖ₊₁ = A xₖ + B uₖ`.
//!
//! # Method
//!
//! The structured doubling algorithm (SDA) of Chu, Fan, Lin & Wang,
//! "Structure-preserving algorithms for periodic discrete-time algebraic
//! Riccati equations", Int. J. Control 77 (2004); see also Huang, Li & Lin,
//! *Structure-Preserving Doubling Algorithms for Nonlinear Matrix Equations*
//! (SIAM 2018), Alg. 3.1. With `A₀ = A`, `G₀ = B R⁻¹ Bᵀ`, `H₀ = Q`:
//!
//! ```text
//! Wₖ   = I + Gₖ Hₖ
//! Aₖ₊₁ = Aₖ Wₖ⁻¹ Aₖ
//! Gₖ₊₁ = Gₖ + Aₖ Wₖ⁻¹ Gₖ Aₖᵀ
//! Hₖ₊₁ = Hₖ + Aₖᵀ Hₖ Wₖ⁻¹ Aₖ
//! ```
//!
//! `Hₖ` increases monotonically to `P` and converges quadratically when
//! `(A, B)` is stabilisable and `(A, Q)` has no unobservable mode on the unit
//! circle; `Aₖ` behaves like `(A − BK)^(2ᵏ)` and goes to zero. The iteration
//! stops when `‖Hₖ₊₁ − Hₖ‖_F ≤ 1e-14 (1 + ‖Hₖ₊₁‖_F)` or after 64 doublings.
//! The doubling result is then polished by at most [`NEWTON_STEPS`] Newton
//! (Kleinman–Hewer) steps in defect-correction form: with `K` the gain of the
//! current `P`, `A_c = A − BK` and the DARE residual
//! `Res(P) = A_cᵀ P A_c + Kᵀ R K + Q − P`, the Stein equation
//! `X − A_cᵀ X A_c = Res(P)` is solved (vectorised, `N² × N²` LU) and
//! `P ← P + X`; the iterate with the smallest residual is kept. Doubling alone
//! loses digits on weakly controllable systems, where `P` is large and
//! `I + G H` ill-conditioned (relative residuals of about 1e-7 were seen);
//! Newton's method converges quadratically from the doubling result and
//! brings the residual to roundoff. See Benner & Byers, "Newton's method
//! with exact line search for solving the algebraic Riccati equation" (1998),
//! and Lancaster & Rodman, *Algebraic Riccati Equations* (1995), ch. 13.
//!
//! The solution is then accepted only if the closed loop `A − BK` is Schur
//! stable (spectral radius < 1 − 1e-10) and the relative DARE residual
//! ([`dare_residual`]) is at most 1e-8; otherwise [`MpcError::Numerical`] is
//! returned.
//!
//! The solver runs at construction time (e.g. when an LQR builds its gain
//! table); the stability check uses a heap-allocated Schur decomposition.

use crate::MpcError;
use nalgebra::{Cholesky, DMatrix, SMatrix};

/// Maximum number of doubling steps. Quadratic convergence needs far fewer
/// (typically 5–15); 64 doublings correspond to `A^(2⁶⁴)`.
const MAX_ITERATIONS: usize = 64;
/// Relative step tolerance on `‖Hₖ₊₁ − Hₖ‖_F / (1 + ‖Hₖ₊₁‖_F)`.
const STEP_TOL: f64 = 1e-14;
/// Largest relative DARE residual (see [`dare_residual`]) accepted.
const RESIDUAL_TOL: f64 = 1e-8;
/// Newton refinement steps after the doubling iteration (module docs).
pub const NEWTON_STEPS: usize = 4;
/// Largest accepted closed-loop spectral radius.
const SPECTRAL_RADIUS_MAX: f64 = 1.0 - 1e-10;

/// Stabilising solution of the DARE and the corresponding LQR gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Riccati<const N: usize, const M: usize> {
    /// Stabilising solution `P = Pᵀ ⪰ 0` (cost-to-go matrix, units of the cost per state²).
    pub p: SMatrix<f64, N, N>,
    /// Optimal feedback gain `K = (R + BᵀPB)⁻¹ BᵀPA`; the control is `u = −K x`.
    pub k: SMatrix<f64, M, N>,
    /// Number of doubling steps the solver took.
    pub iterations: usize,
}

/// Solve the discrete-time algebraic Riccati equation for the stabilising
/// solution and the LQR gain (control law `u = −K x`).
///
/// * `a` — state matrix (N×N), discrete time;
/// * `b` — input matrix (N×M);
/// * `q` — state weight, symmetric positive semidefinite;
/// * `r` — input weight, symmetric positive definite.
///
/// # Errors
///
/// * [`MpcError::InvalidConfig`] when an entry is non-finite, `q` is not
///   symmetric positive semidefinite or `r` is not symmetric positive definite;
/// * [`MpcError::Numerical`] when the iteration does not converge or the
///   result is not stabilising (e.g. `(A, B)` not stabilisable, or an
///   unobservable mode of `(A, Q)` on the unit circle).
///
/// # Example
///
/// Scalar system `x⁺ = 2x + u`, `Q = R = 1`: the DARE `p = 4p − 4p²/(1+p) + 1`
/// has the stabilising root `p = 2 + √5` and `K = 2p/(1+p)`.
///
/// ```
/// use mpc_core::riccati::dare;
/// use nalgebra::Matrix1;
/// let one = Matrix1::new(1.0);
/// let sol = dare(&Matrix1::new(2.0), &one, &one, &one).unwrap();
/// let p = 2.0 + 5f64.sqrt();
/// assert!((sol.p[(0, 0)] - p).abs() < 1e-12);
/// assert!((sol.k[(0, 0)] - 2.0 * p / (1.0 + p)).abs() < 1e-12);
/// ```
pub fn dare<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<Riccati<N, M>, MpcError> {
    validate_inputs(a, b, q, r)?;
    let r_chol = Cholesky::new(*r).ok_or_else(|| {
        MpcError::InvalidConfig("riccati: R must be symmetric positive definite".into())
    })?;

    // G0 = B R^{-1} B^T (symmetric PSD).
    let r_inv_bt = r_chol.solve(&b.transpose());
    let mut g = symmetrize(&(b * r_inv_bt));
    let mut h = *q;
    let mut ak = *a;
    let eye = SMatrix::<f64, N, N>::identity();

    let mut converged = false;
    let mut iterations = 0;
    for it in 1..=MAX_ITERATIONS {
        iterations = it;
        let w = eye + g * h;
        // W^{-1} A_k and W^{-1} G_k
        let w_inv_a = lu_solve(&w, &ak).ok_or_else(singular_w)?;
        let w_inv_g = lu_solve(&w, &g).ok_or_else(singular_w)?;
        let a_next = ak * w_inv_a;
        let g_next = symmetrize(&(g + ak * w_inv_g * ak.transpose()));
        // H_k W^{-1} A_k: note H W^{-1} = (W^{-T} H)^T and W^{-T} = (I + H G)^{-1}.
        let h_next = symmetrize(&(h + ak.transpose() * h * w_inv_a));
        if !(a_next.iter().all(|v| v.is_finite())
            && g_next.iter().all(|v| v.is_finite())
            && h_next.iter().all(|v| v.is_finite()))
        {
            return Err(MpcError::Numerical(format!(
                "riccati: doubling iteration diverged after {it} steps (system not stabilisable?)"
            )));
        }
        let step = (h_next - h).norm();
        let scale = 1.0 + h_next.norm();
        ak = a_next;
        g = g_next;
        h = h_next;
        if step <= STEP_TOL * scale {
            converged = true;
            break;
        }
    }
    // Without step convergence (roundoff can keep the relative step just above
    // STEP_TOL on ill-conditioned problems) the result is still accepted if it
    // passes the stability and residual checks below.
    let note = if converged {
        ""
    } else {
        " (no step convergence in the doubling iteration)"
    };

    let p = refine(a, b, q, r, symmetrize(&h));
    let k = gain(a, b, r, &p)?;
    // Closed-loop stability: the stabilising solution makes A - BK Schur.
    let a_cl = a - b * k;
    let rho = spectral_radius(&a_cl)?;
    if rho.is_nan() || rho >= SPECTRAL_RADIUS_MAX {
        return Err(MpcError::Numerical(format!(
            "riccati: closed loop not stable (spectral radius {rho}){note}; (A, B) not stabilisable or (A, Q) has an unobservable mode on the unit circle"
        )));
    }
    let res = dare_residual(a, b, q, r, &p);
    if res.is_nan() || res > RESIDUAL_TOL {
        return Err(MpcError::Numerical(format!(
            "riccati: relative residual {res:e} too large{note} (ill-conditioned problem)"
        )));
    }
    Ok(Riccati { p, k, iterations })
}

/// The LQR gain `K = (R + BᵀPB)⁻¹ BᵀPA` for a given cost-to-go matrix `P`.
///
/// # Errors
///
/// [`MpcError::Numerical`] when `R + BᵀPB` is not positive definite.
pub fn gain<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    r: &SMatrix<f64, M, M>,
    p: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, M, N>, MpcError> {
    let bt_p = b.transpose() * p;
    let s = symmetrize(&(r + bt_p * b));
    let chol = Cholesky::new(s)
        .ok_or_else(|| MpcError::Numerical("riccati: R + BᵀPB is not positive definite".into()))?;
    Ok(chol.solve(&(bt_p * a)))
}

/// Relative residual of the DARE at `P`:
/// `‖AᵀPA − P − AᵀPB (R + BᵀPB)⁻¹ BᵀPA + Q‖_F / max(1, ‖P‖_F, ‖Q‖_F)`.
///
/// Returns `f64::INFINITY` when `R + BᵀPB` is not positive definite.
pub fn dare_residual<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    p: &SMatrix<f64, N, N>,
) -> f64 {
    let Ok(k) = gain(a, b, r, p) else {
        return f64::INFINITY;
    };
    let at_p = a.transpose() * p;
    let lhs = at_p * a - p - at_p * b * k + q;
    lhs.norm() / 1.0_f64.max(p.norm()).max(q.norm())
}

/// Newton (Kleinman–Hewer) polishing of a DARE approximation `p0` (module
/// docs). Returns the iterate with the smallest relative residual; `p0` itself
/// when no step improves it (or a step cannot be computed).
fn refine<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    p0: SMatrix<f64, N, N>,
) -> SMatrix<f64, N, N> {
    let mut best = p0;
    let mut best_res = dare_residual(a, b, q, r, &p0);
    let mut p = p0;
    for _ in 0..NEWTON_STEPS {
        if best_res.is_nan() || best_res <= f64::EPSILON {
            break; // at roundoff already (or NaN: nothing to polish)
        }
        let Ok(k) = gain(a, b, r, &p) else { break };
        let a_cl = a - b * k;
        let defect = symmetrize(&(a_cl.transpose() * p * a_cl + k.transpose() * r * k + q - p));
        let Some(x) = stein_solve(&a_cl, &defect) else {
            break;
        };
        let next = symmetrize(&(p + x));
        if !next.iter().all(|v| v.is_finite()) {
            break;
        }
        let res = dare_residual(a, b, q, r, &next);
        p = next;
        if res < best_res {
            best = next;
            best_res = res;
        } else {
            break; // no longer improving: roundoff level reached
        }
    }
    best
}

/// Solves the Stein (discrete Lyapunov) equation `X − Aᵀ X A = C` by
/// vectorisation: `(I − Aᵀ ⊗ Aᵀ) vec X = vec C`. `None` when the system is
/// singular (an eigenvalue pair of `A` with product 1).
fn stein_solve<const N: usize>(
    a: &SMatrix<f64, N, N>,
    c: &SMatrix<f64, N, N>,
) -> Option<SMatrix<f64, N, N>> {
    let n2 = N * N;
    // vec is column-major: vec(X)[i + N j] = X[(i, j)].
    // (Aᵀ X A)[(i, j)] = Σ_{k,l} A[(k, i)] X[(k, l)] A[(l, j)].
    let m = DMatrix::from_fn(n2, n2, |row, col| {
        let (i, j) = (row % N, row / N);
        let (k, l) = (col % N, col / N);
        let kron = a[(k, i)] * a[(l, j)];
        if row == col {
            1.0 - kron
        } else {
            -kron
        }
    });
    let rhs = nalgebra::DVector::from_iterator(n2, c.iter().copied());
    let x = m.lu().solve(&rhs)?;
    if !x.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(SMatrix::from_iterator(x.iter().copied()))
}

fn singular_w() -> MpcError {
    MpcError::Numerical("riccati: singular I + G H in the doubling step".into())
}

/// Solves `W X = rhs` by Gaussian elimination with partial pivoting
/// (nalgebra's LU needs `DimMin` bounds that generic const sizes lack).
/// `None` when a pivot is zero or not finite.
fn lu_solve<const N: usize, const C: usize>(
    w: &SMatrix<f64, N, N>,
    rhs: &SMatrix<f64, N, C>,
) -> Option<SMatrix<f64, N, C>> {
    let mut a = *w;
    let mut x = *rhs;
    let scale = a.amax();
    for col in 0..N {
        let mut piv = col;
        for row in col + 1..N {
            if a[(row, col)].abs() > a[(piv, col)].abs() {
                piv = row;
            }
        }
        let p = a[(piv, col)];
        if !p.is_finite() || p.abs() <= f64::EPSILON * scale * N as f64 {
            return None;
        }
        if piv != col {
            a.swap_rows(piv, col);
            x.swap_rows(piv, col);
        }
        for row in col + 1..N {
            let f = a[(row, col)] / p;
            if f != 0.0 {
                for j in col..N {
                    a[(row, j)] -= f * a[(col, j)];
                }
                for j in 0..C {
                    x[(row, j)] -= f * x[(col, j)];
                }
            }
        }
    }
    for col in (0..N).rev() {
        let p = a[(col, col)];
        for j in 0..C {
            let mut v = x[(col, j)];
            for k in col + 1..N {
                v -= a[(col, k)] * x[(k, j)];
            }
            x[(col, j)] = v / p;
        }
    }
    Some(x)
}

fn symmetrize<const N: usize>(x: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (x + x.transpose()) * 0.5
}

fn spectral_radius<const N: usize>(m: &SMatrix<f64, N, N>) -> Result<f64, MpcError> {
    if N == 0 {
        return Ok(0.0);
    }
    let d = DMatrix::from_fn(N, N, |i, j| m[(i, j)]);
    let ev = d.try_schur(f64::EPSILON, 10_000).ok_or_else(|| {
        MpcError::Numerical("riccati: Schur decomposition of the closed loop failed".into())
    })?;
    Ok(ev
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max))
}

fn validate_inputs<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<(), MpcError> {
    if N == 0 || M == 0 {
        return Err(MpcError::InvalidConfig(
            "riccati: state and input dimensions must be positive".into(),
        ));
    }
    for (name, ok) in [
        ("A", a.iter().all(|v| v.is_finite())),
        ("B", b.iter().all(|v| v.is_finite())),
        ("Q", q.iter().all(|v| v.is_finite())),
        ("R", r.iter().all(|v| v.is_finite())),
    ] {
        if !ok {
            return Err(MpcError::InvalidConfig(format!(
                "riccati: {name} has a non-finite entry"
            )));
        }
    }
    let sym_tol = |x: f64| 1e-10 * x.max(f64::MIN_POSITIVE);
    let q_norm = q.norm();
    if (q - q.transpose()).norm() > sym_tol(q_norm) {
        return Err(MpcError::InvalidConfig(
            "riccati: Q must be symmetric".into(),
        ));
    }
    let r_norm = r.norm();
    if (r - r.transpose()).norm() > sym_tol(r_norm) {
        return Err(MpcError::InvalidConfig(
            "riccati: R must be symmetric".into(),
        ));
    }
    // Q positive semidefinite: smallest eigenvalue >= -tol * ||Q||.
    if q_norm > 0.0 {
        let qd = DMatrix::from_fn(N, N, |i, j| q[(i, j)]);
        let min_eig = qd
            .symmetric_eigenvalues()
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if min_eig < -1e-12 * q_norm {
            return Err(MpcError::InvalidConfig(format!(
                "riccati: Q must be positive semidefinite (smallest eigenvalue {min_eig:e})"
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Matrix2, Matrix2x1};

    #[test]
    fn scalar_closed_form() {
        // Scalar DARE p = a^2 p - a^2 b^2 p^2/(r + b^2 p) + q has the positive root of
        // b^2 p^2 + (r - a^2 r - q b^2) p - q r = 0.
        let (a, b, q, r) = (1.2_f64, 0.5_f64, 2.0_f64, 0.3_f64);
        let c1 = r - a * a * r - q * b * b;
        let p_true = (-c1 + (c1 * c1 + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
        let sol = dare(
            &Matrix1::new(a),
            &Matrix1::new(b),
            &Matrix1::new(q),
            &Matrix1::new(r),
        )
        .unwrap();
        assert!((sol.p[(0, 0)] - p_true).abs() < 1e-12 * p_true);
        let k_true = b * p_true * a / (r + b * b * p_true);
        assert!((sol.k[(0, 0)] - k_true).abs() < 1e-12 * k_true.abs());
    }

    #[test]
    fn rejects_non_stabilisable() {
        // Unstable uncontrollable mode (x2 with eigenvalue 1.5, no input).
        let a = Matrix2::new(0.5, 0.0, 0.0, 1.5);
        let b = Matrix2x1::new(1.0, 0.0);
        let q = Matrix2::identity();
        let r = Matrix1::new(1.0);
        assert!(matches!(dare(&a, &b, &q, &r), Err(MpcError::Numerical(_))));
    }
}
