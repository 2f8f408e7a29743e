//! Continuous-time algebraic Riccati equation (CARE) with a cross term, and
//! the Lyapunov equation it needs.
//!
//! [`care`] solves
//!
//! ```text
//! Aᵀ P + P A − (P B + S) R⁻¹ (Bᵀ P + Sᵀ) + Q = 0
//! ```
//!
//! for the stabilising `P = Pᵀ ⪰ 0` and returns the gain `K = R⁻¹ (Bᵀ P + Sᵀ)`
//! of the law `u = −K x`, which minimises `∫₀^∞ xᵀQx + 2xᵀSu + uᵀRu dt`
//! subject to `ẋ = A x + B u`; the optimal cost from `x₀` is `x₀ᵀ P x₀`.
//!
//! # Method
//!
//! The matrix sign function of the Hamiltonian (Roberts 1980; Byers,
//! "Solving the algebraic Riccati equation with the matrix sign function",
//! Linear Algebra Appl. 85, 1987): with `Ā = A − B R⁻¹ Sᵀ`,
//! `G = B R⁻¹ Bᵀ` and `Q̄ = Q − S R⁻¹ Sᵀ`,
//!
//! ```text
//! H = [ Ā   −G  ]      Z₀ = H,  Zₖ₊₁ = (cₖ Zₖ + (cₖ Zₖ)⁻¹) / 2,  cₖ = |det Zₖ|^(−1/2N)
//!     [ −Q̄  −Āᵀ ]
//! ```
//!
//! converges quadratically to `W = sign(H)` when `H` has no eigenvalue on the
//! imaginary axis (`(A, B)` stabilisable and `(Ā, Q̄)` without an
//! unobservable mode there). The stable invariant subspace `[I; P]` is the
//! null space of `W + I`, so `P` solves the `2N × N` least-squares problem
//! `[W₁₂; W₂₂ + I] P = −[W₁₁ + I; W₂₁]`. The result is polished by at most
//! [`NEWTON_STEPS`] Newton–Kleinman steps (each a Lyapunov equation of the
//! closed loop, [`lyapunov`]); the iterate with the smallest residual is
//! kept. It is accepted only if `A − BK` is Hurwitz (every eigenvalue's real
//! part below −1e-10 times the matrix's norm, by a bounded Schur iteration,
//! or by Lyapunov's theorem where that does not converge) and the relative
//! residual is at most 1e-8; otherwise [`MpcError::Numerical`].
//!
//! Both functions allocate (the `2N × 2N` Hamiltonian, the `N² × N²`
//! Kronecker system): they are for design time, not for a control step.

use crate::MpcError;
use nalgebra::{Cholesky, DMatrix, SMatrix};

/// Most Newton–Kleinman polishing steps after the sign iteration. On
/// weakly controllable systems (`‖P‖` up to 1e7) the sign iteration's
/// subspace can be far from the solution; Newton's method then needs more
/// steps from it (4 were not enough).
pub const NEWTON_STEPS: usize = 30;
/// Relative residual below which the polishing stops.
const NEWTON_DONE: f64 = 1e-15;
/// Most sign-function iterations (quadratic convergence needs 10–30).
const MAX_SIGN_ITERATIONS: usize = 100;
/// Relative step tolerance of the sign iteration.
const SIGN_TOL: f64 = 1e-13;
/// Largest accepted relative CARE residual.
const RESIDUAL_TOL: f64 = 1e-8;

/// Stabilising solution of the CARE and its gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContinuousRiccati<const N: usize, const M: usize> {
    /// Stabilising solution `P = Pᵀ ⪰ 0`: the optimal cost from `x₀` is `x₀ᵀ P x₀`.
    pub p: SMatrix<f64, N, N>,
    /// Optimal gain `K = R⁻¹ (Bᵀ P + Sᵀ)`; the control is `u = −K x`.
    pub k: SMatrix<f64, M, N>,
    /// Sign-function iterations taken.
    pub iterations: usize,
}

/// Solves the CARE with cross weight `s` (`N × M`; zeros for none) for the
/// stabilising solution (module docs).
///
/// # Errors
/// * [`MpcError::InvalidConfig`] when an entry is non-finite, `r` is not
///   symmetric positive definite or the joint weight `[Q S; Sᵀ R]` is not
///   symmetric positive semidefinite;
/// * [`MpcError::Numerical`] when the iteration fails or its result is not
///   stabilising (an eigenvalue of the Hamiltonian on the imaginary axis:
///   `(A, B)` not stabilisable, or an undetectable mode there).
///
/// # Example
///
/// Scalar `ẋ = a x + b u`, `Q = q`, `R = r`: `P = r (a + √(a² + b² q / r)) / b²`.
///
/// ```
/// use mpc_core::care::care;
/// use nalgebra::Matrix1;
/// let m = |v| Matrix1::new(v);
/// let sol = care(&m(1.0), &m(2.0), &m(3.0), &m(0.5), &m(0.0)).unwrap();
/// let p = 0.5 * (1.0 + (1.0f64 + 4.0 * 3.0 / 0.5).sqrt()) / 4.0;
/// assert!((sol.p[(0, 0)] - p).abs() < 1e-12);
/// ```
pub fn care<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    s: &SMatrix<f64, N, M>,
) -> Result<ContinuousRiccati<N, M>, MpcError> {
    validate(a, b, q, r, s)?;
    let invalid = |m: &str| MpcError::InvalidConfig(format!("care: {m}"));
    let r_inv = Cholesky::new(*r)
        .ok_or_else(|| invalid("R must be symmetric positive definite"))?
        .inverse();
    let a_bar = a - b * r_inv * s.transpose();
    let g = b * r_inv * b.transpose();
    let q_bar = q - s * r_inv * s.transpose();
    let mut h = DMatrix::<f64>::zeros(2 * N, 2 * N);
    h.view_mut((0, 0), (N, N)).copy_from(&a_bar);
    h.view_mut((0, N), (N, N)).copy_from(&(-g));
    h.view_mut((N, 0), (N, N)).copy_from(&(-q_bar));
    h.view_mut((N, N), (N, N)).copy_from(&(-a_bar.transpose()));
    let (w, iterations) = sign(h)?;
    let mut lhs = DMatrix::<f64>::zeros(2 * N, N);
    let mut rhs = DMatrix::<f64>::zeros(2 * N, N);
    lhs.view_mut((0, 0), (N, N))
        .copy_from(&w.view((0, N), (N, N)));
    lhs.view_mut((N, 0), (N, N))
        .copy_from(&(w.view((N, N), (N, N)) + DMatrix::identity(N, N)));
    rhs.view_mut((0, 0), (N, N))
        .copy_from(&(-(w.view((0, 0), (N, N)) + DMatrix::identity(N, N))));
    rhs.view_mut((N, 0), (N, N))
        .copy_from(&(-w.view((N, 0), (N, N))));
    let sol = lhs
        .svd(true, true)
        .solve(&rhs, 1e-14)
        .map_err(|e| MpcError::Numerical(format!("care: subspace solve failed: {e}")))?;
    let mut p = SMatrix::<f64, N, N>::from_fn(|i, j| 0.5 * (sol[(i, j)] + sol[(j, i)]));
    let gain = |p: &SMatrix<f64, N, N>| r_inv * (b.transpose() * p + s.transpose());
    let mut best = (care_residual(a, b, q, r, s, &p), p);
    for _ in 0..NEWTON_STEPS {
        if best.0 <= NEWTON_DONE {
            break;
        }
        let k = gain(&p);
        let acl = a - b * k;
        let qk = q - s * k - k.transpose() * s.transpose() + k.transpose() * r * k;
        let Ok(next) = lyapunov(&acl, &qk) else { break };
        p = next;
        let res = care_residual(a, b, q, r, s, &p);
        if res < best.0 {
            best = (res, p);
        }
    }
    let (res, p) = best;
    let k = gain(&p);
    if res.is_nan() || res > RESIDUAL_TOL {
        return Err(MpcError::Numerical(format!(
            "care: relative residual {res:.1e} too large"
        )));
    }
    check_hurwitz(&(a - b * k))?;
    Ok(ContinuousRiccati { p, k, iterations })
}

/// Solves the Lyapunov equation `Aᵀ X + X A + Q = 0` (vectorised,
/// `N² × N²` LU). For a Hurwitz `A` and `Q = CᵀC`, `x₀ᵀ X x₀ = ∫₀^∞ ‖C x(t)‖² dt`
/// along `ẋ = A x` (the observability Gramian).
///
/// # Errors
/// [`MpcError::Numerical`] when the system is singular (`A` and `−A` share
/// an eigenvalue) or the result is not finite.
pub fn lyapunov<const N: usize>(
    a: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>, MpcError> {
    // Column-major vec: vec(AᵀX) = (I ⊗ Aᵀ) vec X, vec(XA) = (Aᵀ ⊗ I) vec X.
    let n2 = N * N;
    let mut kron = DMatrix::<f64>::zeros(n2, n2);
    for j in 0..N {
        for i in 0..N {
            let row = j * N + i;
            for k in 0..N {
                kron[(row, j * N + k)] += a[(k, i)];
                kron[(row, k * N + i)] += a[(k, j)];
            }
        }
    }
    let rhs = DMatrix::from_iterator(n2, 1, q.iter().map(|v| -v));
    let x = kron
        .lu()
        .solve(&rhs)
        .ok_or_else(|| MpcError::Numerical("lyapunov: singular system".into()))?;
    let x = SMatrix::<f64, N, N>::from_fn(|i, j| 0.5 * (x[j * N + i] + x[i * N + j]));
    if x.iter().all(|v| v.is_finite()) {
        Ok(x)
    } else {
        Err(MpcError::Numerical("lyapunov: non-finite solution".into()))
    }
}

/// Relative CARE residual `‖Res‖_F / (‖AᵀP‖_F + ‖PA‖_F + ‖(PB+S)R⁻¹(BᵀP+Sᵀ)‖_F
/// + ‖Q‖_F)`, `Res` the left side of the CARE (module docs); infinite when
/// `R` is singular.
pub fn care_residual<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    s: &SMatrix<f64, N, M>,
    p: &SMatrix<f64, N, N>,
) -> f64 {
    let Some(r_inv) = r.try_inverse() else {
        return f64::INFINITY;
    };
    let pbs = p * b + s;
    let quad = pbs * r_inv * pbs.transpose();
    let (ap, pa) = (a.transpose() * p, p * a);
    let res = ap + pa - quad + q;
    let scale = ap.norm() + pa.norm() + quad.norm() + q.norm();
    if scale > 0.0 {
        res.norm() / scale
    } else {
        res.norm()
    }
}

/// `sign(h)` by the scaled Newton iteration, and the iterations taken.
fn sign(mut z: DMatrix<f64>) -> Result<(DMatrix<f64>, usize), MpcError> {
    let n = z.nrows() as f64;
    let fail = |m: &str| MpcError::Numerical(format!("care: sign iteration {m}"));
    for it in 1..=MAX_SIGN_ITERATIONS {
        let det = z.clone().lu().determinant().abs();
        let c = if det.is_finite() && det > 0.0 {
            det.powf(-1.0 / n)
        } else {
            1.0
        };
        let scaled = &z * c;
        let inv = scaled
            .clone()
            .try_inverse()
            .ok_or_else(|| fail("met a singular matrix (eigenvalue on the imaginary axis)"))?;
        let next = (scaled + inv) * 0.5;
        if !next.iter().all(|v| v.is_finite()) {
            return Err(fail("diverged"));
        }
        let step = (&next - &z).norm();
        let done = step <= SIGN_TOL * next.norm();
        z = next;
        if done {
            return Ok((z, it));
        }
    }
    Err(fail("did not converge"))
}

/// Checks the finiteness and the weights' definiteness (see [`care`]).
fn validate<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    s: &SMatrix<f64, N, M>,
) -> Result<(), MpcError> {
    let finite = |m: &[f64]| m.iter().all(|v| v.is_finite());
    if !(finite(a.as_slice())
        && finite(b.as_slice())
        && finite(q.as_slice())
        && finite(r.as_slice())
        && finite(s.as_slice()))
    {
        return Err(MpcError::InvalidConfig(
            "care: non-finite matrix entry".into(),
        ));
    }
    let mut joint = DMatrix::<f64>::zeros(N + M, N + M);
    joint.view_mut((0, 0), (N, N)).copy_from(q);
    joint.view_mut((0, N), (N, M)).copy_from(s);
    joint.view_mut((N, 0), (M, N)).copy_from(&s.transpose());
    joint.view_mut((N, N), (M, M)).copy_from(r);
    let asym = (&joint - joint.transpose()).norm();
    let scale = joint.norm().max(f64::MIN_POSITIVE);
    if asym > 1e-12 * scale {
        return Err(MpcError::InvalidConfig(
            "care: Q and R must be symmetric".into(),
        ));
    }
    let min_eig = joint
        .try_symmetric_eigen(f64::EPSILON, 10_000)
        .ok_or_else(|| MpcError::Numerical("care: eigenvalues of the joint weight failed".into()))?
        .eigenvalues
        .min();
    if min_eig < -1e-12 * scale {
        return Err(MpcError::InvalidConfig(format!(
            "care: the joint weight [Q S; Sᵀ R] must be positive semidefinite (smallest eigenvalue {min_eig:.3e})"
        )));
    }
    Ok(())
}

/// Checks that every eigenvalue of `acl` has a negative real part: by a
/// bounded Schur iteration, or where that does not converge (nalgebra's
/// unbounded one never returned on the closed loop of an intermediate
/// solution of the system in the test
/// `weakly_controllable_system_is_solved_in_bounded_time`), by Lyapunov's
/// theorem (`aclᵀX + X acl = −I` has a positive definite solution).
fn check_hurwitz<const N: usize>(acl: &SMatrix<f64, N, N>) -> Result<(), MpcError> {
    let d = DMatrix::from_iterator(N, N, acl.iter().copied());
    let tol = 1e-10 * d.norm().max(1.0);
    let stable = match d.try_schur(f64::EPSILON, 10_000) {
        Some(schur) => schur.complex_eigenvalues().iter().all(|z| z.re < -tol),
        None => lyapunov(acl, &SMatrix::<f64, N, N>::identity())
            .ok()
            .and_then(Cholesky::new)
            .is_some(),
    };
    if stable {
        Ok(())
    } else {
        Err(MpcError::Numerical("care: closed loop not stable".into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Matrix3, Vector3};

    /// Triple integrator `e''' = k u`, cost `∫ e² + ρ u²`: the optimal closed
    /// loop is the third-order Butterworth polynomial
    /// `s³ + 2ω s² + 2ω² s + ω³` with `ω⁶ = k²/ρ` (spectral factorisation of
    /// `ρ + k² / ((−s)³ s³)`), so `K = (ω³, 2ω², 2ω) / k`.
    #[test]
    fn triple_integrator_gives_the_butterworth_gain() {
        for &(k, rho) in &[(1.0, 1.0), (6.8, 1e-3), (0.3, 25.0), (150.0, 1e-6)] {
            let a = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
            let b = Vector3::new(0.0, 0.0, k);
            let q = Matrix3::from_diagonal(&Vector3::new(1.0, 0.0, 0.0));
            let sol = care(&a, &b, &q, &Matrix1::new(rho), &Vector3::zeros()).unwrap();
            let w = (k * k / rho).powf(1.0 / 6.0);
            let expect = [w.powi(3) / k, 2.0 * w * w / k, 2.0 * w / k];
            for (got, want) in sol.k.iter().zip(expect) {
                assert!(
                    (got - want).abs() <= 1e-9 * want.abs(),
                    "k {k} rho {rho}: {got} vs {want}"
                );
            }
        }
    }

    /// A cross term is a change of variables: `u = v − R⁻¹Sᵀx` turns the
    /// problem into one without it, with `A − BR⁻¹Sᵀ` and `Q − SR⁻¹Sᵀ`.
    #[test]
    fn cross_term_equals_the_transformed_problem() {
        let a = Matrix3::new(0.0, 1.5, 0.3, 0.0, -2.0, 1.0, 0.5, 0.0, -0.1);
        let b = Vector3::new(0.0, 0.4, 1.2);
        let c = Vector3::new(1.0, -0.5, 0.2);
        let d = 0.7;
        // Cost (cᵀx + d u)² + 0.1 u².
        let q = c * c.transpose();
        let s = c * d;
        let r = Matrix1::new(d * d + 0.1);
        let with = care(&a, &b, &q, &r, &s).unwrap();
        let shift = s / r[(0, 0)];
        let without = care(
            &(a - b * shift.transpose()),
            &b,
            &(q - s * shift.transpose()),
            &r,
            &Vector3::zeros(),
        )
        .unwrap();
        assert!((with.p - without.p).norm() <= 1e-9 * with.p.norm());
        assert!((with.k - (without.k + shift.transpose())).norm() <= 1e-9 * with.k.norm());
    }

    /// A weakly controllable system (a random one of a property test: the
    /// controllability matrix's determinant is about 0.012, with a cross
    /// weight). Four Newton steps after the sign iteration left a relative
    /// residual of 3e-7 (an error), and before the Schur iteration was
    /// bounded the stability check of an intermediate closed loop never
    /// returned.
    #[test]
    fn weakly_controllable_system_is_solved_in_bounded_time() {
        let a = Matrix3::<f64>::new(
            1.0336879272140387,
            0.4093328036856315,
            0.7165736212203352,
            0.7856017823421259,
            1.224746940384076,
            1.4635066152376859,
            0.0,
            1.3040360905830262,
            -0.6113159113386417,
        );
        let b = Vector3::new(
            0.0024045460573703823,
            0.1978816436034286,
            -0.15383611663077099,
        );
        let q = Matrix3::from_diagonal(&Vector3::new(
            2.584026217535149,
            2.083005042113479,
            2.768538255667838,
        ));
        let r: f64 = 9.993483481949953;
        let s = Vector3::new(0.5536729483556773, 0.41060354604586025, -0.5838761298354341)
            * (0.5 * 2.083005042113479 * r).sqrt();
        let ctrb = Matrix3::from_columns(&[b, a * b, a * a * b]);
        assert!(ctrb.determinant().abs() < 0.02);
        let r = Matrix1::new(r);
        let sol = care(&a, &b, &q, &r, &s).unwrap();
        assert!(care_residual(&a, &b, &q, &r, &s, &sol.p) <= 1e-8);
        // Hurwitz by Routh-Hurwitz on s³ + c₂s² + c₁s + c₀.
        let acl = a - b * sol.k;
        let c2 = -acl.trace();
        let c1 = acl[(0, 0)] * acl[(1, 1)] - acl[(0, 1)] * acl[(1, 0)] + acl[(0, 0)] * acl[(2, 2)]
            - acl[(0, 2)] * acl[(2, 0)]
            + acl[(1, 1)] * acl[(2, 2)]
            - acl[(1, 2)] * acl[(2, 1)];
        let c0 = -acl.determinant();
        assert!(c2 > 0.0 && c0 > 0.0 && c2 * c1 > c0, "{c2} {c1} {c0}");
    }

    #[test]
    fn lyapunov_gives_the_integral_of_a_decaying_exponential() {
        // ẋ = −λ x: ∫ x² = x₀² / (2λ).
        let x = lyapunov(&Matrix1::new(-4.0), &Matrix1::new(1.0)).unwrap();
        assert!((x[(0, 0)] - 1.0 / 8.0).abs() < 1e-15);
    }

    #[test]
    fn unstabilisable_and_invalid_inputs_are_errors() {
        // Unstable mode that the input cannot reach.
        let a = nalgebra::Matrix2::new(1.0, 0.0, 0.0, -1.0);
        let b = nalgebra::Vector2::new(0.0, 1.0);
        let q = nalgebra::Matrix2::identity();
        let r = Matrix1::new(1.0);
        let z = nalgebra::Vector2::zeros();
        assert!(matches!(
            care(&a, &b, &q, &r, &z),
            Err(MpcError::Numerical(_))
        ));
        assert!(matches!(
            care(&a, &b, &q, &Matrix1::new(-1.0), &z),
            Err(MpcError::InvalidConfig(_))
        ));
        assert!(matches!(
            care(&a, &b, &q, &r, &nalgebra::Vector2::new(5.0, 0.0)),
            Err(MpcError::InvalidConfig(_))
        ));
        assert!(matches!(
            care(&a, &b, &(q * f64::NAN), &r, &z),
            Err(MpcError::InvalidConfig(_))
        ));
    }
}
