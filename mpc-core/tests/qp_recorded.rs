//! Recorded condensed MPC QPs (a committed subset of the shared sequences,
//! written by `scripts/fixtures/qp_seq_subset.py`): `DenseQp::solve` (the
//! warm-started active-set solver) reproduces the reference optimum `U_star`
//! of the dense active-set solver (daqp) that drove the recording, step after
//! step, and agrees with `clarabel` on the first input.
#![allow(clippy::unwrap_used)]

use mpc_core::mpc::qp::{DenseQp, QpSettings, QpSolver, QpStatus};
use nalgebra::DMatrix;
use serde_json::Value;

const FIXTURE: &str = include_str!("data/qp_seq_subset.json");

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// `[I; D]`: N box rows, then N rate rows (D = first difference, D[0] = e_0).
fn box_rate(n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(2 * n, n, |i, j| {
        if i < n {
            f64::from(u8::from(i == j))
        } else if i - n == j {
            1.0
        } else if i - n == j + 1 {
            -1.0
        } else {
            0.0
        }
    })
}

fn p_from_upper(n: usize, up: &[f64]) -> DMatrix<f64> {
    let mut p = DMatrix::zeros(n, n);
    let mut k = 0;
    for i in 0..n {
        for j in i..n {
            p[(i, j)] = up[k];
            p[(j, i)] = up[k];
            k += 1;
        }
    }
    p
}

#[test]
fn recorded_qps_match_reference_optimum() {
    let fx: Value = serde_json::from_str(FIXTURE).unwrap();
    let mut constrained = 0;
    for seq in fx["sequences"].as_array().unwrap() {
        let n = seq["n"].as_u64().unwrap() as usize;
        let a = box_rate(n);
        let pattern = a.map(|v| v != 0.0);
        let qps = seq["qps"].as_array().unwrap();
        let l0 = vecf(&qps[0]["l"]);
        let u0 = vecf(&qps[0]["u"]);
        let s = QpSettings::default();
        let mut warm = DenseQp::new(n, 0, Some(&pattern), 2 * n, &l0, &u0, &s).unwrap();
        let mut reference = DenseQp::new(n, 0, Some(&pattern), 2 * n, &l0, &u0, &s).unwrap();
        for qp in qps {
            let step = qp["step"].as_u64().unwrap();
            let p = p_from_upper(n, &vecf(&qp["p_upper"]));
            let (q, l, u) = (vecf(&qp["q"]), vecf(&qp["l"]), vecf(&qp["u"]));
            let u_star = vecf(&qp["u_star"]);
            let free = qp["unc_feasible"].as_bool().unwrap();
            warm.update(&p, &q, Some(&a), &l, &u).unwrap();
            let r = warm.solve();
            let tag = format!("N={n} step {step}");
            assert_eq!(r.solver, QpSolver::ActiveSet, "{tag}");
            let expect = if free {
                QpStatus::Unconstrained
            } else {
                QpStatus::Solved
            };
            assert_eq!(r.status, expect, "{tag}");
            let err =
                r.x.iter()
                    .zip(&u_star)
                    .fold(0.0f64, |e, (x, y)| e.max((x - y).abs()));
            assert!(err < 1e-8, "{tag}: |U - U_star| = {err:e}");
            let u_first = r.x[0];
            if !free {
                constrained += 1;
            }
            reference.update(&p, &q, Some(&a), &l, &u).unwrap();
            let rc = reference.solve_clarabel();
            assert_eq!(rc.status, QpStatus::Solved, "{tag}: clarabel");
            // clarabel at tol 1e-8 is itself only within a few 1e-6 of the
            // exact optimum on these problems (as the recording's own
            // clarabel and OSQP inputs are).
            assert!(
                (rc.x[0] - u_first).abs() < 2e-5,
                "{tag}: u0 {u_first} vs clarabel {}",
                rc.x[0]
            );
        }
    }
    assert!(constrained >= 10, "only {constrained} constrained steps");
}
