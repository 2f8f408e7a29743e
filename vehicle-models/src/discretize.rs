//! Matrix exponential and exact zero-order-hold (ZOH) discretisation.
//!
//! The matrix exponential uses the scaling-and-squaring algorithm with
//! diagonal Padé approximants of degree 3, 5, 7, 9 or 13 (Higham 2005,
//! "The scaling and squaring method for the matrix exponential revisited",
//! SIAM J. Matrix Anal. Appl. 26(4), Algorithm 2.3): the lowest degree whose
//! 1-norm bound `θ_m` covers `‖A‖₁` is used; above `θ₁₃` the matrix is scaled
//! by `2⁻ˢ`, the degree-13 approximant is evaluated and squared `s` times.
//!
//! Exact ZOH of `ẋ = A x + B u` with `u` held constant over a step `T`:
//! `exp([[A, B], [0, 0]] T) = [[A_d, B_d], [0, I]]`, so
//! `x[k+1] = A_d x[k] + B_d u[k]` with `A_d = e^{AT}` and
//! `B_d = ∫₀ᵀ e^{Aτ} dτ B`. Units follow the continuous model: `A` in 1/s,
//! `B` in (state unit)/(input unit · s), `T` in seconds; `A_d` and `B_d` are
//! per step (dimensionless and state unit / input unit).
//!
//! The fixed-size functions ([`expm`], [`try_expm`], [`zoh`]) work on
//! nalgebra stack matrices and allocate nothing on the heap; [`zoh_dyn`] and
//! [`expm_dyn`] are the heap-allocating versions for run-time sizes.

use nalgebra::{allocator::Allocator, DMatrix, DefaultAllocator, Dim, OMatrix, SMatrix};

use crate::VehicleError;

/// Padé degree-3 coefficients `b_0..b_3`.
const B3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
/// Padé degree-5 coefficients.
const B5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
/// Padé degree-7 coefficients.
const B7: [f64; 8] = [
    17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
];
/// Padé degree-9 coefficients.
const B9: [f64; 10] = [
    17643225600.0,
    8821612800.0,
    2075673600.0,
    302702400.0,
    30270240.0,
    2162160.0,
    110880.0,
    3960.0,
    90.0,
    1.0,
];
/// Padé degree-13 coefficients.
const B13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];
/// 1-norm thresholds θ_m for degrees 3, 5, 7, 9, 13 (Higham 2005, Table 2.3).
const THETA: [f64; 5] = [
    1.495585217958292e-2,
    2.53939833006323e-1,
    9.504178996162932e-1,
    2.097847961257068e0,
    5.371920351148152e0,
];

/// Largest number of squarings accepted; beyond this the input norm is
/// astronomically large (> 5.37 · 2¹⁰⁰⁰) and the result overflows anyway.
const MAX_SQUARINGS: i32 = 1000;

/// Matrix 1-norm (maximum absolute column sum).
fn norm1<D: Dim>(a: &OMatrix<f64, D, D>) -> f64
where
    DefaultAllocator: Allocator<D, D>,
{
    let mut best = 0.0_f64;
    for j in 0..a.ncols() {
        let mut s = 0.0;
        for i in 0..a.nrows() {
            s += a[(i, j)].abs();
        }
        // `max` would drop a NaN column sum; keep it visible instead.
        if s.is_nan() {
            return f64::NAN;
        }
        best = best.max(s);
    }
    best
}

/// Solves `lhs · X = rhs` in place (result in `rhs`) by Gaussian elimination
/// with partial pivoting. `lhs` is destroyed. Returns `false` when a pivot is
/// zero or non-finite. No heap allocation for fixed-size matrices.
fn solve_in_place<D: Dim>(lhs: &mut OMatrix<f64, D, D>, rhs: &mut OMatrix<f64, D, D>) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = lhs.nrows();
    for k in 0..n {
        // Pivot search.
        let mut p = k;
        let mut best = lhs[(k, k)].abs();
        for i in (k + 1)..n {
            let v = lhs[(i, k)].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return false;
        }
        if p != k {
            lhs.swap_rows(k, p);
            rhs.swap_rows(k, p);
        }
        let piv = lhs[(k, k)];
        for i in (k + 1)..n {
            let f = lhs[(i, k)] / piv;
            if f == 0.0 {
                continue;
            }
            lhs[(i, k)] = 0.0;
            for j in (k + 1)..n {
                lhs[(i, j)] -= f * lhs[(k, j)];
            }
            for j in 0..rhs.ncols() {
                rhs[(i, j)] -= f * rhs[(k, j)];
            }
        }
    }
    // Back substitution.
    for k in (0..n).rev() {
        let piv = lhs[(k, k)];
        for j in 0..rhs.ncols() {
            let mut v = rhs[(k, j)];
            for i in (k + 1)..n {
                v -= lhs[(k, i)] * rhs[(i, j)];
            }
            rhs[(k, j)] = v / piv;
        }
    }
    true
}

/// Generic scaling-and-squaring Padé matrix exponential (Higham 2005).
fn expm_generic<D: Dim>(a: &OMatrix<f64, D, D>) -> Result<OMatrix<f64, D, D>, VehicleError>
where
    DefaultAllocator: Allocator<D, D>,
{
    if a.iter().any(|v| !v.is_finite()) {
        return Err(VehicleError::NonFinite {
            what: "matrix exponential argument",
        });
    }
    let (r, c) = a.shape_generic();
    let ident = OMatrix::<f64, D, D>::identity_generic(r, c);
    let nrm = norm1(a);
    if nrm == 0.0 {
        return Ok(ident);
    }

    let a2 = a * a;
    // Low-degree approximants: U = A Σ_odd b_j A^{j-1}, V = Σ_even b_j A^j.
    let low: Option<&[f64]> = if nrm <= THETA[0] {
        Some(&B3)
    } else if nrm <= THETA[1] {
        Some(&B5)
    } else if nrm <= THETA[2] {
        Some(&B7)
    } else if nrm <= THETA[3] {
        Some(&B9)
    } else {
        None
    };

    let (u, v, squarings) = if let Some(b) = low {
        let m = b.len() - 1; // odd degree
        let mut u_inner = &ident * b[1];
        let mut v = &ident * b[0];
        let mut pow = a2.clone(); // A^{2k}
        let mut k = 1;
        while 2 * k <= m {
            u_inner += &pow * b[2 * k + 1];
            v += &pow * b[2 * k];
            if 2 * (k + 1) <= m {
                pow = &pow * &a2;
            }
            k += 1;
        }
        (a * u_inner, v, 0)
    } else {
        // Degree 13 with scaling by 2^-s.
        let ratio = nrm / THETA[4];
        let s_f = ratio.log2().ceil().max(0.0);
        if !s_f.is_finite() || s_f > f64::from(MAX_SQUARINGS) {
            return Err(VehicleError::InvalidParameter {
                name: "matrix norm",
                value: nrm,
                reason: "too large for the matrix exponential (result overflows)",
            });
        }
        // Bounded by MAX_SQUARINGS above, so the cast is exact.
        let s = s_f as i32;
        let scale = 2.0_f64.powi(-s);
        let a1 = a * scale;
        let a2 = a2 * (scale * scale);
        let a4 = &a2 * &a2;
        let a6 = &a4 * &a2;
        let b = &B13;
        let u_hi = &a6 * b[13] + &a4 * b[11] + &a2 * b[9];
        let u_inner = &a6 * &u_hi + &a6 * b[7] + &a4 * b[5] + &a2 * b[3] + &ident * b[1];
        let u = &a1 * u_inner;
        let v_hi = &a6 * b[12] + &a4 * b[10] + &a2 * b[8];
        let v = &a6 * &v_hi + &a6 * b[6] + &a4 * b[4] + &a2 * b[2] + &ident * b[0];
        (u, v, s)
    };

    let mut q = &v - &u;
    let mut r_mat = &v + &u;
    if !solve_in_place(&mut q, &mut r_mat) {
        return Err(VehicleError::Geometry(
            "matrix exponential: singular Padé denominator".to_string(),
        ));
    }
    for _ in 0..squarings {
        r_mat = &r_mat * &r_mat;
    }
    if r_mat.iter().any(|v| !v.is_finite()) {
        return Err(VehicleError::NonFinite {
            what: "matrix exponential result (overflow)",
        });
    }
    Ok(r_mat)
}

/// Matrix exponential `e^A` of a fixed-size square matrix, returning an error
/// instead of NaN.
///
/// Scaling and squaring with Padé approximants (Higham 2005). No heap
/// allocation. Errors: [`VehicleError::NonFinite`] when `a` contains NaN/∞ or
/// the result overflows, [`VehicleError::InvalidParameter`] when the norm is
/// so large that more than 1000 squarings would be needed.
pub fn try_expm<const N: usize>(
    a: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>, VehicleError> {
    expm_generic(a)
}

/// Matrix exponential `e^A` of a fixed-size square matrix (Padé 13 scaling
/// and squaring, Higham 2005; no heap allocation).
///
/// Safe branch: never panics; if `a` contains NaN/∞ or the result overflows,
/// every entry of the returned matrix is NaN. Use [`try_expm`] to get an
/// error instead.
///
/// ```
/// use nalgebra::Matrix2;
/// use vehicle_models::discretize::expm;
/// // Nilpotent: exp([[0, t], [0, 0]]) = [[1, t], [0, 1]].
/// let e = expm(&Matrix2::new(0.0, 0.3, 0.0, 0.0));
/// assert!((e - Matrix2::new(1.0, 0.3, 0.0, 1.0)).norm() < 1e-15);
/// ```
pub fn expm<const N: usize>(a: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    try_expm(a).unwrap_or_else(|_| SMatrix::<f64, N, N>::from_element(f64::NAN))
}

/// Matrix exponential of a run-time-sized square matrix (allocates).
///
/// Errors as [`try_expm`], plus [`VehicleError::Geometry`] if `a` is not square.
pub fn expm_dyn(a: &DMatrix<f64>) -> Result<DMatrix<f64>, VehicleError> {
    if a.nrows() != a.ncols() {
        return Err(VehicleError::Geometry(format!(
            "matrix exponential needs a square matrix, got {}x{}",
            a.nrows(),
            a.ncols()
        )));
    }
    expm_generic(a)
}

fn check_dt(dt: f64) -> Result<(), VehicleError> {
    if !dt.is_finite() || dt <= 0.0 {
        return Err(VehicleError::InvalidParameter {
            name: "dt",
            value: dt,
            reason: "sample time must be finite and > 0 s",
        });
    }
    Ok(())
}

/// Exact zero-order-hold discretisation of `ẋ = A x + B u` over `dt` seconds.
///
/// Returns `(A_d, B_d)` with `x[k+1] = A_d x[k] + B_d u[k]`, computed from
/// `exp([[A, B], [0, 0]] dt) = [[A_d, B_d], [0, I]]`. The const parameter
/// `NM` is the size of that block matrix and must equal `N + M` (Rust's
/// const generics cannot compute it), so call it as
/// `zoh::<4, 2, 6>(&a, &b, dt)` or let inference pick `N`, `M` and write
/// `zoh::<_, _, 6>`. No heap allocation.
///
/// Errors: [`VehicleError::InvalidParameter`] if `NM != N + M` or `dt` is not
/// finite and positive; [`VehicleError::NonFinite`] if `A`/`B` contain NaN/∞
/// or the result overflows.
///
/// ```
/// use nalgebra::{Matrix2, Vector2};
/// use vehicle_models::discretize::zoh;
/// // Double integrator: A_d = [[1, T], [0, 1]], B_d = [T²/2, T].
/// let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
/// let b = Vector2::new(0.0, 1.0);
/// let (ad, bd) = zoh::<2, 1, 3>(&a, &b, 0.1).unwrap();
/// assert!((ad[(0, 1)] - 0.1).abs() < 1e-15);
/// assert!((bd[0] - 0.005).abs() < 1e-15 && (bd[1] - 0.1).abs() < 1e-15);
/// ```
#[allow(clippy::type_complexity)]
pub fn zoh<const N: usize, const M: usize, const NM: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    dt: f64,
) -> Result<(SMatrix<f64, N, N>, SMatrix<f64, N, M>), VehicleError> {
    if NM != N + M {
        return Err(VehicleError::InvalidParameter {
            name: "NM",
            value: NM as f64,
            reason: "block size const parameter NM must equal N + M",
        });
    }
    check_dt(dt)?;
    let mut blk = SMatrix::<f64, NM, NM>::zeros();
    for i in 0..N {
        for j in 0..N {
            blk[(i, j)] = a[(i, j)] * dt;
        }
        for j in 0..M {
            blk[(i, N + j)] = b[(i, j)] * dt;
        }
    }
    let e = try_expm(&blk)?;
    let mut ad = SMatrix::<f64, N, N>::zeros();
    let mut bd = SMatrix::<f64, N, M>::zeros();
    for i in 0..N {
        for j in 0..N {
            ad[(i, j)] = e[(i, j)];
        }
        for j in 0..M {
            bd[(i, j)] = e[(i, N + j)];
        }
    }
    Ok((ad, bd))
}

/// Exact zero-order-hold discretisation for run-time-sized `A` (n×n) and
/// `B` (n×m); allocates. Same maths and errors as [`zoh`], plus
/// [`VehicleError::Geometry`] on inconsistent shapes.
pub fn zoh_dyn(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), VehicleError> {
    let n = a.nrows();
    if a.ncols() != n || b.nrows() != n {
        return Err(VehicleError::Geometry(format!(
            "zoh_dyn: A must be n×n and B n×m, got A {}x{}, B {}x{}",
            a.nrows(),
            a.ncols(),
            b.nrows(),
            b.ncols()
        )));
    }
    check_dt(dt)?;
    let m = b.ncols();
    let mut blk = DMatrix::<f64>::zeros(n + m, n + m);
    blk.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    blk.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    let e = expm_generic(&blk)?;
    Ok((
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Matrix3};

    #[test]
    fn rotation_generator_gives_rotation() {
        // exp([[0, -w], [w, 0]] t) = rotation by w t; exercise every Padé degree.
        for &th in &[1e-3, 0.2, 0.9, 2.0, 5.0, 30.0, 400.0] {
            let e = expm(&Matrix2::new(0.0, -th, th, 0.0));
            let want = Matrix2::new(th.cos(), -th.sin(), th.sin(), th.cos());
            assert!((e - want).norm() < 1e-13 * th.max(1.0), "theta {th}");
        }
    }

    #[test]
    fn diagonal_matches_scalar_exp() {
        let a = Matrix3::from_diagonal(&nalgebra::Vector3::new(-20.0, 0.5, 3.0));
        let e = expm(&a);
        for i in 0..3 {
            let want = a[(i, i)].exp();
            assert!((e[(i, i)] - want).abs() <= 1e-13 * want);
        }
    }

    #[test]
    fn bad_inputs_error() {
        let a = Matrix2::new(f64::NAN, 0.0, 0.0, 0.0);
        assert!(try_expm(&a).is_err());
        assert!(expm(&a).iter().all(|v| v.is_nan()));
        let a = Matrix2::new(1e6, 0.0, 0.0, 0.0);
        assert!(try_expm(&a).is_err()); // overflow
        let b = nalgebra::Vector2::new(0.0, 1.0);
        let z = Matrix2::zeros();
        assert!(zoh::<2, 1, 4>(&z, &b, 0.1).is_err());
        assert!(zoh::<2, 1, 3>(&z, &b, 0.0).is_err());
        assert!(zoh::<2, 1, 3>(&z, &b, f64::NAN).is_err());
        let d = DMatrix::<f64>::zeros(2, 3);
        assert!(zoh_dyn(&d, &DMatrix::zeros(2, 1), 0.1).is_err());
        assert!(expm_dyn(&d).is_err());
    }
}
