//! Matrix exponential and ZOH against scipy reference values
//! (scripts/fixtures/zoh_scipy.py -> tests/data/zoh_scipy.json) and analytic cases.
#![allow(clippy::unwrap_used)]

use nalgebra::{DMatrix, Matrix2, SMatrix, Vector2};
use serde_json::Value;
use vehicle_models::discretize::{expm, expm_dyn, try_expm, zoh, zoh_dyn};

fn fixture() -> Value {
    serde_json::from_str(include_str!("data/zoh_scipy.json")).unwrap()
}

fn to_dmatrix(v: &Value) -> DMatrix<f64> {
    let rows = v.as_array().unwrap();
    let nr = rows.len();
    let nc = rows[0].as_array().unwrap().len();
    DMatrix::from_fn(nr, nc, |i, j| rows[i][j].as_f64().unwrap())
}

fn to_smatrix<const R: usize, const C: usize>(v: &Value) -> SMatrix<f64, R, C> {
    let d = to_dmatrix(v);
    assert_eq!(d.shape(), (R, C));
    SMatrix::from_fn(|i, j| d[(i, j)])
}

/// Relative error in the Frobenius norm (absolute when the reference is ~0).
fn rel_err(got: &DMatrix<f64>, want: &DMatrix<f64>) -> f64 {
    assert_eq!(got.shape(), want.shape());
    (got - want).norm() / want.norm().max(1.0e-300)
}

#[test]
fn expm_matches_scipy() {
    let f = fixture();
    let cases = f["expm"].as_array().unwrap();
    assert!(cases.len() >= 8);
    for c in cases {
        let name = c["name"].as_str().unwrap();
        let a = to_dmatrix(&c["a"]);
        let want = to_dmatrix(&c["expm"]);
        let got = expm_dyn(&a).unwrap();
        let e = rel_err(&got, &want);
        assert!(e < 1e-12, "{name}: relative error {e:e}");
        // The fixed-size path must agree with the dynamic one.
        if a.nrows() == 4 {
            let s: SMatrix<f64, 4, 4> = to_smatrix(&c["a"]);
            let gs = expm(&s);
            let gs = DMatrix::from_fn(4, 4, |i, j| gs[(i, j)]);
            assert!(rel_err(&gs, &want) < 1e-12, "{name} fixed-size");
        }
    }
}

fn check_zoh_fixed<const N: usize, const M: usize, const NM: usize>(c: &Value) {
    let a: SMatrix<f64, N, N> = to_smatrix(&c["a"]);
    let b: SMatrix<f64, N, M> = to_smatrix(&c["b"]);
    let dt = c["dt"].as_f64().unwrap();
    let (ad, bd) = zoh::<N, M, NM>(&a, &b, dt).unwrap();
    let want_ad = to_dmatrix(&c["ad"]);
    let want_bd = to_dmatrix(&c["bd"]);
    let ad = DMatrix::from_fn(N, N, |i, j| ad[(i, j)]);
    let bd = DMatrix::from_fn(N, M, |i, j| bd[(i, j)]);
    let name = c["name"].as_str().unwrap();
    let (ea, eb) = (rel_err(&ad, &want_ad), rel_err(&bd, &want_bd));
    assert!(
        ea < 1e-12 && eb < 1e-12,
        "{name} dt={dt}: Ad {ea:e}, Bd {eb:e}"
    );
}

#[test]
fn zoh_matches_scipy_cont2discrete() {
    let f = fixture();
    let cases = f["zoh"].as_array().unwrap();
    let mut seen = std::collections::BTreeSet::new();
    for c in cases {
        let name = c["name"].as_str().unwrap();
        seen.insert(name.to_string());
        let a = to_dmatrix(&c["a"]);
        let b = to_dmatrix(&c["b"]);
        let dt = c["dt"].as_f64().unwrap();
        let (ad, bd) = zoh_dyn(&a, &b, dt).unwrap();
        let (ea, eb) = (
            rel_err(&ad, &to_dmatrix(&c["ad"])),
            rel_err(&bd, &to_dmatrix(&c["bd"])),
        );
        assert!(
            ea < 1e-12 && eb < 1e-12,
            "{name} dt={dt}: Ad {ea:e}, Bd {eb:e}"
        );
        match (a.nrows(), b.ncols()) {
            (2, 1) => check_zoh_fixed::<2, 1, 3>(c),
            (3, 2) => check_zoh_fixed::<3, 2, 5>(c),
            (4, 2) => check_zoh_fixed::<4, 2, 6>(c),
            (5, 3) => check_zoh_fixed::<5, 3, 8>(c),
            other => panic!("unexpected shape {other:?}"),
        }
    }
    for want in [
        "double_integrator",
        "unstable",
        "stiff",
        "lateral_error_4x4",
        "random_5x5_3in",
    ] {
        assert!(seen.contains(want), "fixture lacks {want}");
    }
}

#[test]
fn double_integrator_is_analytic() {
    let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
    let b = Vector2::new(0.0, 1.0);
    for &t in &[1e-4, 0.05, 0.1, 1.0, 7.5] {
        let (ad, bd) = zoh::<2, 1, 3>(&a, &b, t).unwrap();
        let want_ad = Matrix2::new(1.0, t, 0.0, 1.0);
        let want_bd = Vector2::new(t * t / 2.0, t);
        assert!((ad - want_ad).norm() <= 1e-14 * (1.0 + t), "T={t}");
        assert!((bd - want_bd).norm() <= 1e-14 * (1.0 + t * t), "T={t}");
    }
}

#[test]
fn scalar_first_order_lag_is_analytic() {
    // ẋ = -x/τ + u/τ: A_d = e^{-T/τ}, B_d = 1 - e^{-T/τ}.
    let tau = 0.07;
    let a = SMatrix::<f64, 1, 1>::new(-1.0 / tau);
    let b = SMatrix::<f64, 1, 1>::new(1.0 / tau);
    for &t in &[0.001, 0.02, 0.5, 3.0] {
        let (ad, bd) = zoh::<1, 1, 2>(&a, &b, t).unwrap();
        let e = (-t / tau).exp();
        assert!((ad[0] - e).abs() <= 1e-14);
        assert!((bd[0] - (1.0 - e)).abs() <= 1e-14);
    }
}

#[test]
fn expm_semigroup_property() {
    // e^{2A} = (e^{A})^2 for a non-normal matrix across the Padé/scaling thresholds.
    let base = nalgebra::Matrix3::new(0.1, 2.0, -0.3, 0.0, -0.4, 1.1, 0.7, 0.0, 0.2);
    for &k in &[0.01, 0.3, 1.0, 3.0, 8.0] {
        let a = base * k;
        let e1 = expm(&a);
        let e2 = expm(&(a * 2.0));
        let err = (e1 * e1 - e2).norm() / e2.norm();
        assert!(err < 1e-13, "k={k}: {err:e}");
    }
}

#[test]
fn non_finite_is_error_not_nan() {
    let a = Matrix2::new(0.0, f64::INFINITY, 0.0, 0.0);
    assert!(try_expm(&a).is_err());
    let b = Vector2::new(0.0, f64::NAN);
    assert!(zoh::<2, 1, 3>(&Matrix2::zeros(), &b, 0.1).is_err());
    assert!(zoh::<2, 1, 3>(&Matrix2::zeros(), &Vector2::zeros(), -0.1).is_err());
}
