//! DARE solver against scipy.linalg.solve_discrete_are (fixture written by
//! scripts/fixtures/riccati_scipy.py) and against analytic properties.
#![allow(clippy::unwrap_used)]

use mpc_core::riccati::{dare, dare_residual};
use mpc_core::MpcError;
use nalgebra::{Matrix1, Matrix2, Matrix2x1, SMatrix};
use serde_json::Value;

const FIXTURE: &str = include_str!("data/riccati_scipy.json");

fn mat<const R: usize, const C: usize>(v: &Value) -> SMatrix<f64, R, C> {
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), R);
    SMatrix::from_fn(|i, j| {
        let row = rows[i].as_array().unwrap();
        assert_eq!(row.len(), C);
        row[j].as_f64().unwrap()
    })
}

fn rel_err<const R: usize, const C: usize>(x: &SMatrix<f64, R, C>, y: &SMatrix<f64, R, C>) -> f64 {
    (x - y).norm() / y.norm().max(1e-300)
}

fn check_case<const N: usize, const M: usize>(c: &Value) {
    let name = c["name"].as_str().unwrap();
    let a: SMatrix<f64, N, N> = mat(&c["a"]);
    let b: SMatrix<f64, N, M> = mat(&c["b"]);
    let q: SMatrix<f64, N, N> = mat(&c["q"]);
    let r: SMatrix<f64, M, M> = mat(&c["r"]);
    let p_ref: SMatrix<f64, N, N> = mat(&c["p"]);
    let k_ref: SMatrix<f64, M, N> = mat(&c["k"]);
    let sol = dare(&a, &b, &q, &r).unwrap_or_else(|e| panic!("{name}: {e}"));
    let ep = rel_err(&sol.p, &p_ref);
    let ek = rel_err(&sol.k, &k_ref);
    assert!(ep < 1e-8, "{name}: P relative error {ep:e}");
    assert!(ek < 1e-8, "{name}: K relative error {ek:e}");
    // Our own residual, independently of scipy.
    let res = dare_residual(&a, &b, &q, &r, &sol.p);
    assert!(res < 1e-10, "{name}: residual {res:e}");
    // P symmetric.
    assert!((sol.p - sol.p.transpose()).norm() <= 1e-12 * sol.p.norm());
    assert!(sol.iterations >= 1 && sol.iterations <= 64);
}

#[test]
fn matches_scipy_on_every_fixture_case() {
    let v: Value = serde_json::from_str(FIXTURE).unwrap();
    let cases = v["cases"].as_array().unwrap();
    assert!(cases.len() >= 8);
    let mut seen = 0;
    for c in cases {
        let n = c["n"].as_u64().unwrap();
        let m = c["m"].as_u64().unwrap();
        match (n, m) {
            (2, 1) => check_case::<2, 1>(c),
            (3, 1) => check_case::<3, 1>(c),
            (3, 2) => check_case::<3, 2>(c),
            (4, 1) => check_case::<4, 1>(c),
            (5, 2) => check_case::<5, 2>(c),
            other => panic!("unhandled fixture dimensions {other:?}"),
        }
        seen += 1;
    }
    assert_eq!(seen, cases.len());
}

#[test]
fn lqr_cost_is_optimal_against_perturbed_gains() {
    // J(K) = x0' P_K x0 where P_K solves the closed-loop Lyapunov equation; the
    // DARE gain must give the smallest cost. Evaluate by simulating long enough.
    let dt = 0.1;
    let a = Matrix2::new(1.0, dt, 0.0, 1.0);
    let b = Matrix2x1::new(0.5 * dt * dt, dt);
    let q = Matrix2::new(1.0, 0.0, 0.0, 0.1);
    let r = Matrix1::new(0.01);
    let sol = dare(&a, &b, &q, &r).unwrap();
    let cost = |k: &SMatrix<f64, 1, 2>| {
        let mut x = nalgebra::Vector2::new(1.0, -0.5);
        let mut j = 0.0;
        for _ in 0..20_000 {
            let u = -(k * x);
            j += (x.transpose() * q * x)[(0, 0)] + (u.transpose() * r * u)[(0, 0)];
            x = a * x + b * u;
        }
        j
    };
    let x0 = nalgebra::Vector2::new(1.0, -0.5);
    let j_opt = cost(&sol.k);
    // Optimal cost equals x0' P x0.
    let j_p = (x0.transpose() * sol.p * x0)[(0, 0)];
    assert!((j_opt - j_p).abs() < 1e-9 * j_p, "{j_opt} vs {j_p}");
    for d in [
        SMatrix::<f64, 1, 2>::new(0.05, 0.0),
        SMatrix::<f64, 1, 2>::new(-0.05, 0.0),
        SMatrix::<f64, 1, 2>::new(0.0, 0.05),
        SMatrix::<f64, 1, 2>::new(0.0, -0.05),
    ] {
        let kp = sol.k + d * sol.k.norm();
        assert!(cost(&kp) > j_opt, "perturbed gain {kp} beats the DARE gain");
    }
}

#[test]
fn invalid_inputs_are_config_errors() {
    let a = Matrix2::new(1.0, 0.1, 0.0, 1.0);
    let b = Matrix2x1::new(0.0, 0.1);
    let q = Matrix2::identity();
    let r = Matrix1::new(1.0);
    let mut a_nan = a;
    a_nan[(0, 1)] = f64::NAN;
    assert!(matches!(
        dare(&a_nan, &b, &q, &r),
        Err(MpcError::InvalidConfig(_))
    ));
    let q_asym = Matrix2::new(1.0, 0.5, 0.0, 1.0);
    assert!(matches!(
        dare(&a, &b, &q_asym, &r),
        Err(MpcError::InvalidConfig(_))
    ));
    let q_indef = Matrix2::new(1.0, 0.0, 0.0, -1.0);
    assert!(matches!(
        dare(&a, &b, &q_indef, &r),
        Err(MpcError::InvalidConfig(_))
    ));
    assert!(matches!(
        dare(&a, &b, &q, &Matrix1::new(0.0)),
        Err(MpcError::InvalidConfig(_))
    ));
    assert!(matches!(
        dare(&a, &b, &q, &Matrix1::new(-1.0)),
        Err(MpcError::InvalidConfig(_))
    ));
    assert!(matches!(
        dare(&a, &b, &q, &Matrix1::new(f64::INFINITY)),
        Err(MpcError::InvalidConfig(_))
    ));
}

#[test]
fn non_stabilisable_or_undetectable_is_numerical_error() {
    let r = Matrix1::new(1.0);
    // Uncontrollable unstable mode.
    let a = Matrix2::new(1.2, 0.0, 0.0, 0.5);
    let b = Matrix2x1::new(0.0, 1.0);
    assert!(matches!(
        dare(&a, &b, &Matrix2::identity(), &r),
        Err(MpcError::Numerical(_))
    ));
    // Uncontrollable mode exactly on the unit circle.
    let a = Matrix2::new(1.0, 0.0, 0.0, 0.5);
    assert!(matches!(
        dare(&a, &b, &Matrix2::identity(), &r),
        Err(MpcError::Numerical(_))
    ));
    // Marginal mode (eigenvalue 1) unobservable through Q = 0: the stabilising
    // solution does not exist (the minimal-cost solution leaves it marginal).
    let a = Matrix2::new(1.0, 0.0, 0.0, 0.5);
    let b = Matrix2x1::new(1.0, 1.0);
    let q = Matrix2::new(0.0, 0.0, 0.0, 1.0);
    assert!(matches!(dare(&a, &b, &q, &r), Err(MpcError::Numerical(_))));
}

#[test]
fn zero_q_stable_system_gives_zero_gain() {
    // With Q = 0 and A Schur stable the optimum is u = 0, P = 0.
    let a = Matrix2::new(0.5, 0.2, 0.0, 0.8);
    let b = Matrix2x1::new(0.0, 1.0);
    let sol = dare(&a, &b, &Matrix2::zeros(), &Matrix1::new(1.0)).unwrap();
    assert!(sol.p.norm() < 1e-14);
    assert!(sol.k.norm() < 1e-14);
}

/// Regression (issue 16): a weakly controllable system on which the doubling
/// iteration alone stopped at a relative residual of 1.7e-8 (found by the
/// proptest below with 10^5 cases; also in `riccati.proptest-regressions`).
/// Newton refinement must bring the residual far below the tolerance.
#[test]
fn weakly_controllable_system_is_refined() {
    let a = SMatrix::<f64, 3, 3>::from_row_slice(&[
        -1.3846794032512262,
        -1.3795258656729636,
        0.2263973921071368,
        -0.9341446503504067,
        -1.3454930607420517,
        1.0606092903140445,
        0.7035334814526537,
        -1.383210480457709,
        -0.6119083337310266,
    ]);
    let b = SMatrix::<f64, 3, 1>::new(
        0.3341688190976956,
        -0.7793981035409961,
        -0.33239935063418025,
    );
    let q = SMatrix::<f64, 3, 3>::identity() * 0.1;
    let r = Matrix1::new(0.01);
    let sol = dare(&a, &b, &q, &r).unwrap();
    let res = dare_residual(&a, &b, &q, &r, &sol.p);
    // Doubling alone: about 5e-9; refined: about 8e-12 (P is large here).
    assert!(res < 1e-10, "residual {res:e}");
    // The stabilising solution: A - BK Schur.
    let acl = a - b * sol.k;
    assert!(acl.complex_eigenvalues().iter().all(|z| z.norm() < 1.0));
}

mod random {
    use super::*;
    use nalgebra::{Matrix3, Matrix3x1};
    use proptest::prelude::*;

    proptest! {
        // 200 cases in `make test`; `PROPTEST_CASES=100000` was run once with
        // the Newton refinement (0 failures; the doubling alone failed about
        // once in 8000 cases). Past failures are replayed first from
        // `riccati.proptest-regressions` beside this file. Rejections (the
        // controllability filter) are ~5 %, so allow enough of them for large
        // case counts.
        #![proptest_config(ProptestConfig {
            cases: 200,
            max_global_rejects: 1_000_000,
            ..ProptestConfig::default()
        })]
        /// For random controllable 3-state systems with Q ≻ 0 the stabilising
        /// solution exists: the solver must return it, with a small residual,
        /// a Schur-stable closed loop and P ⪰ Q (P = Q + Acl' P Acl + K'RK).
        #[test]
        fn random_controllable_systems(
            a in proptest::collection::vec(-1.5f64..1.5, 9),
            b in proptest::collection::vec(-1.0f64..1.0, 3),
            qd in proptest::collection::vec(0.1f64..10.0, 3),
            r in 0.01f64..10.0,
        ) {
            let a = Matrix3::from_row_slice(&a);
            let b = Matrix3x1::from_column_slice(&b);
            let ctrb = Matrix3::from_columns(&[b, a * b, a * a * b]);
            prop_assume!(ctrb.determinant().abs() > 1e-2);
            let q = Matrix3::from_diagonal(&nalgebra::Vector3::from_column_slice(&qd));
            let r = Matrix1::new(r);
            let sol = dare(&a, &b, &q, &r).unwrap();
            prop_assert!(dare_residual(&a, &b, &q, &r, &sol.p) < 1e-9);
            let acl = a - b * sol.k;
            let ev = acl.complex_eigenvalues();
            prop_assert!(ev.iter().all(|z| z.norm() < 1.0));
            let min_eig = (sol.p - q).symmetric_eigenvalues().min();
            prop_assert!(min_eig > -1e-9 * sol.p.norm());
        }
    }
}
