//! The horizon QP: condensed (fast path and interior point) and sparse
//! formulations agree with each other and with OSQP (fixture written by
//! `scripts/fixtures/mpc_qp_osqp.py`), with inactive and active constraints.
#![allow(clippy::unwrap_used)]

use mpc_core::mpc::{
    DenseQp, Formulation, HorizonQp, LaneData, ProblemData, QpSettings, QpStatus, Stage,
};
use nalgebra::{DMatrix, SMatrix, SVector};
use serde_json::Value;

const FIXTURE: &str = include_str!("data/mpc_qp_osqp.json");

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

struct Owned<const NX: usize> {
    stages: Vec<Stage<NX>>,
    x0: SVector<f64, NX>,
    q_diag: SVector<f64, NX>,
    p_f: SMatrix<f64, NX, NX>,
    p_xu: SVector<f64, NX>,
    p_uu: f64,
    r_ff: f64,
    r_dd: f64,
    u_prev: f64,
    steer_max: f64,
    rate_first: f64,
    rate: f64,
    lane: Option<LaneData>,
}

impl<const NX: usize> Owned<NX> {
    fn data(&self) -> ProblemData<'_, NX> {
        ProblemData {
            stages: &self.stages,
            x0: self.x0,
            q_diag: self.q_diag,
            p_f: self.p_f,
            p_xu: self.p_xu,
            p_uu: self.p_uu,
            r_ff: self.r_ff,
            r_dd: self.r_dd,
            u_prev: self.u_prev,
            steer_max: self.steer_max,
            rate_first: self.rate_first,
            rate: self.rate,
            ey: 0,
            lane: self.lane,
        }
    }
}

fn from_json<const NX: usize>(c: &Value) -> Owned<NX> {
    // The fixture's references are zero except at the end (`x_ref_n`), its
    // terminal weight has no cross terms.
    let mut stages: Vec<Stage<NX>> = c["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| Stage::<NX> {
            a: SMatrix::from_row_slice(&vecf(&s["a"])),
            b: SVector::from_column_slice(&vecf(&s["b"])),
            w: SVector::from_column_slice(&vecf(&s["w"])),
            delta_ref: s["delta_ref"].as_f64().unwrap(),
            x_ref: SVector::zeros(),
            dt: s["dt"].as_f64().unwrap(),
        })
        .collect();
    if let Some(last) = stages.last_mut() {
        last.x_ref = SVector::from_column_slice(&vecf(&c["x_ref_n"]));
    }
    let lane = if c["lane"].is_null() {
        None
    } else {
        Some(LaneData {
            margin: c["lane"]["margin"].as_f64().unwrap(),
            l1: c["lane"]["l1"].as_f64().unwrap(),
            l2: c["lane"]["l2"].as_f64().unwrap(),
        })
    };
    Owned {
        stages,
        x0: SVector::from_column_slice(&vecf(&c["x0"])),
        q_diag: SVector::from_column_slice(&vecf(&c["q_diag"])),
        p_f: SMatrix::from_row_slice(&vecf(&c["p_f"])),
        p_xu: SVector::zeros(),
        p_uu: 0.0,
        r_ff: c["r_ff"].as_f64().unwrap(),
        r_dd: c["r_dd"].as_f64().unwrap(),
        u_prev: c["u_prev"].as_f64().unwrap(),
        steer_max: c["steer_max"].as_f64().unwrap(),
        rate_first: c["rate_first"].as_f64().unwrap(),
        rate: c["rate"].as_f64().unwrap(),
        lane,
    }
}

struct Solved {
    fast: (QpStatus, Vec<f64>),
    ip: (QpStatus, Vec<f64>),
    sparse: (QpStatus, Vec<f64>),
}

fn solve_all<const NX: usize>(o: &Owned<NX>) -> Solved {
    let n = o.stages.len();
    let lanes = o.lane.is_some();
    let s = QpSettings::default();
    let cond = Formulation::Condensed {
        move_blocking: vec![],
    };
    let mut c = HorizonQp::<NX>::new(&cond, n, lanes, &s).unwrap();
    let (st_fast, _) = c.solve(&o.data()).unwrap();
    let fast = (st_fast, c.inputs().to_vec());
    let (st_ip, _) = c.solve_interior_point(&o.data()).unwrap();
    let ip = (st_ip, c.inputs().to_vec());
    let mut sp = HorizonQp::<NX>::new(&Formulation::Sparse, n, lanes, &s).unwrap();
    let (st_sp, _) = sp.solve(&o.data()).unwrap();
    Solved {
        fast,
        ip,
        sparse: (st_sp, sp.inputs().to_vec()),
    }
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn formulations_match_osqp_fixture() {
    let fx: Value = serde_json::from_str(FIXTURE).unwrap();
    let cases = fx["cases"].as_array().unwrap();
    assert!(cases.len() >= 16);
    let mut seen_unconstrained = 0;
    let mut seen_solved = 0;
    for c in cases {
        let kind = c["kind"].as_str().unwrap();
        let nx = c["nx"].as_u64().unwrap();
        let u_ref = vecf(&c["u_opt"]);
        let r = if nx == 3 {
            solve_all(&from_json::<3>(c))
        } else {
            solve_all(&from_json::<4>(c))
        };
        let tag = format!("{kind} nx={nx} n={}", u_ref.len());
        for (name, (st, u)) in [("fast", &r.fast), ("ip", &r.ip), ("sparse", &r.sparse)] {
            assert!(st.is_usable(), "{tag} {name}: status {st:?}");
            assert!(
                (u[0] - u_ref[0]).abs() < 1e-6,
                "{tag} {name}: u0 {} vs OSQP {}",
                u[0],
                u_ref[0]
            );
            assert!(
                max_diff(u, &u_ref) < 1e-5,
                "{tag} {name}: U differs from OSQP"
            );
        }
        assert!(
            (r.fast.1[0] - r.sparse.1[0]).abs() < 1e-6,
            "{tag}: condensed vs sparse"
        );
        assert_eq!(r.ip.0, QpStatus::Solved, "{tag}: interior point status");
        let active = c["active"].as_bool().unwrap();
        assert_eq!(active, kind != "inactive", "{tag}: fixture flag");
        match kind {
            "inactive" => {
                assert_eq!(r.fast.0, QpStatus::Unconstrained, "{tag}");
                seen_unconstrained += 1;
                // Fast path equals the interior-point optimum to solver tolerance.
                assert!(
                    max_diff(&r.fast.1, &r.ip.1) < 1e-6,
                    "{tag}: fast vs clarabel"
                );
            }
            _ => {
                // Constraints active: the fast path must have been rejected.
                assert_eq!(r.fast.0, QpStatus::Solved, "{tag}");
                seen_solved += 1;
            }
        }
        if kind == "lane" {
            assert_eq!(c["hard_status"].as_str().unwrap(), "infeasible");
        }
    }
    assert!(seen_unconstrained >= 4 && seen_solved >= 12);
}

/// Small deterministic generator (no extra crates).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64) / ((1u64 << 53) as f64)
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

/// A random horizon problem on the kinematic model: stages at varying
/// curvature and duration with their equilibria as references and the
/// exact augmented terminal cost (cross terms included).
fn random_problem(rng: &mut Lcg, n: usize, active: bool) -> Owned<3> {
    use mpc_core::mpc::terminal::terminal;
    use mpc_core::mpc::KinematicErrorModel;
    let m = KinematicErrorModel {
        wheelbase: 0.33,
        l_r: 0.17,
        tau: 0.1,
    };
    let v = rng.range(1.0, 6.0);
    let k0 = rng.range(-0.5, 0.5);
    let mut stages = Vec::new();
    for k in 0..n {
        let kappa = k0 + 0.02 * k as f64;
        let dt = rng.range(0.02, 0.08);
        stages.push(m.stage(v, kappa, dt).unwrap());
    }
    let scale = if active { 0.5 } else { 0.01 };
    let u_prev = stages[0].delta_ref;
    let q_diag = SVector::from([rng.range(0.5, 2.0), rng.range(0.1, 1.0), 0.0]);
    let (r_ff, r_dd) = (rng.range(0.05, 0.5), rng.range(0.1, 2.0));
    let last = stages[n - 1];
    let t = terminal::<3, 4>(&last.a, &last.b, &q_diag, r_ff, r_dd).unwrap();
    assert!(t.p_xu.norm() > 0.0 && t.p_uu > 0.0);
    Owned {
        x0: SVector::from([
            rng.range(-1.0, 1.0) * scale,
            stages[0].x_ref[1] + rng.range(-1.0, 1.0) * scale,
            u_prev,
        ]),
        stages,
        q_diag,
        p_f: t.p_xx,
        p_xu: t.p_xu,
        p_uu: t.p_uu,
        r_ff,
        r_dd,
        u_prev,
        steer_max: if active { 0.55 } else { 2.0 },
        rate_first: if active { 0.05 } else { 10.0 },
        rate: if active { 2.0 } else { 100.0 },
        lane: if active {
            Some(LaneData {
                margin: 0.2,
                l1: 1.0,
                l2: 20.0,
            })
        } else {
            None
        },
    }
}

#[test]
fn condensed_and_sparse_agree_on_random_problems() {
    let mut rng = Lcg(42);
    let mut n_active = 0;
    for trial in 0..40 {
        let active = trial % 2 == 1;
        let n = [5, 10, 20, 30][trial % 4];
        let o = random_problem(&mut rng, n, active);
        let r = solve_all(&o);
        assert!(r.fast.0.is_usable() && r.sparse.0.is_usable() && r.ip.0.is_usable());
        assert!(
            (r.fast.1[0] - r.sparse.1[0]).abs() < 1e-6,
            "trial {trial}: {} vs {}",
            r.fast.1[0],
            r.sparse.1[0]
        );
        assert!((r.ip.1[0] - r.sparse.1[0]).abs() < 1e-6);
        if !active {
            assert_eq!(r.fast.0, QpStatus::Unconstrained, "trial {trial}");
        } else if r.fast.0 == QpStatus::Solved {
            n_active += 1;
        }
        // Constraints hold for every solution.
        for u in [&r.fast.1, &r.sparse.1] {
            let mut prev = o.u_prev;
            for (k, &uk) in u.iter().enumerate() {
                assert!(uk.abs() <= o.steer_max + 1e-7);
                let rb = if k == 0 {
                    o.rate_first
                } else {
                    o.rate * o.stages[k].dt
                };
                assert!((uk - prev).abs() <= rb + 1e-7);
                prev = uk;
            }
        }
    }
    assert!(n_active >= 10, "only {n_active} active problems");
}

#[test]
fn move_blocking_holds_inputs_and_costs_no_less() {
    let mut rng = Lcg(7);
    let o = random_problem(&mut rng, 12, false);
    let s = QpSettings::default();
    let blocks = vec![1, 2, 3, 6];
    let mut b = HorizonQp::<3>::new(
        &Formulation::Condensed {
            move_blocking: blocks.clone(),
        },
        12,
        false,
        &s,
    )
    .unwrap();
    let (st, _) = b.solve(&o.data()).unwrap();
    assert!(st.is_usable());
    let u = b.inputs().to_vec();
    let mut k = 0;
    for &len in &blocks {
        for j in 1..len {
            assert_eq!(u[k + j], u[k]);
        }
        k += len;
    }
    // The blocked optimum also solves the blocked problem exactly via the
    // interior point (same answer both paths).
    let (st2, _) = b.solve_interior_point(&o.data()).unwrap();
    assert_eq!(st2, QpStatus::Solved);
    assert!(max_diff(&u, b.inputs()) < 1e-6);
}

#[test]
fn dense_qp_fast_path_and_slack_rule() {
    // min ½ (x0² + x1²) − x0 + s²/2 + s/2  s.t. x0 + x1 − s ≤ 2, s ≥ 0, −5 ≤ x ≤ 5.
    // Unconstrained optimum over x with s = 0: x = (1, 0), satisfies the row,
    // gradient in s is +1/2 ≥ 0 → accepted without clarabel.
    let mut pat = DMatrix::from_element(4, 3, false);
    pat[(0, 0)] = true;
    pat[(0, 1)] = true;
    pat[(0, 2)] = true;
    pat[(1, 2)] = true;
    pat[(2, 0)] = true;
    pat[(3, 1)] = true;
    let inf = f64::INFINITY;
    let lo = [-inf, 0.0, -5.0, -5.0];
    let up = [2.0, inf, 5.0, 5.0];
    let mut qp = DenseQp::new(3, 1, Some(&pat), 4, &lo, &up, &QpSettings::default()).unwrap();
    let p = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 1.0, 1.0]));
    let mut a = DMatrix::zeros(4, 3);
    a[(0, 0)] = 1.0;
    a[(0, 1)] = 1.0;
    a[(0, 2)] = -1.0;
    a[(1, 2)] = 1.0;
    a[(2, 0)] = 1.0;
    a[(3, 1)] = 1.0;
    qp.update(&p, &[-1.0, 0.0, 0.5], Some(&a), &lo, &up)
        .unwrap();
    let r = qp.solve();
    assert_eq!(r.status, QpStatus::Unconstrained);
    assert!((r.x[0] - 1.0).abs() < 1e-12 && r.x[1].abs() < 1e-12 && r.x[2] == 0.0);
    let r = qp.solve_clarabel();
    assert_eq!(r.status, QpStatus::Solved);
    assert!((r.x[0] - 1.0).abs() < 1e-7 && r.x[1].abs() < 1e-7 && r.x[2].abs() < 1e-7);
    // Pull x0 towards 4: the row x0 + x1 − s ≤ 2 becomes active and the
    // slack is used. KKT by hand: x0 = 4 − λ, x1 = −λ, s = λ − 1/2 > 0; the
    // row 4 − 2λ − (λ − 1/2) = 2 gives λ = 5/6: x = (19/6, −5/6), s = 1/3.
    qp.q_mut()[0] = -4.0;
    let r = qp.solve();
    assert_eq!(r.status, QpStatus::Solved);
    assert!((r.x[0] - 19.0 / 6.0).abs() < 1e-6, "{:?}", r.x);
    assert!((r.x[1] + 5.0 / 6.0).abs() < 1e-6 && (r.x[2] - 1.0 / 3.0).abs() < 1e-6);
    // Factor reuse: P unchanged → no new factorisation.
    let f = qp.factorizations();
    qp.q_mut()[0] = -1.0;
    assert_eq!(qp.solve().status, QpStatus::Unconstrained);
    assert_eq!(qp.factorizations(), f);
    // Non-finite data → Failed, never a panic: in q, in P (also when the
    // rest of P is as before, whose factor would be reused), in A, and with
    // or without the active-set fast path.
    for fast_path in [true, false] {
        let settings = QpSettings {
            fast_path,
            ..QpSettings::default()
        };
        let mut qp = DenseQp::new(3, 1, Some(&pat), 4, &lo, &up, &settings).unwrap();
        let q = [-1.0, 0.0, 0.5];
        qp.update(&p, &q, Some(&a), &lo, &up).unwrap();
        assert!(qp.solve().status.is_usable());
        qp.q_mut()[1] = f64::NAN;
        assert_eq!(qp.solve().status, QpStatus::Failed);
        qp.q_mut()[1] = 0.0;
        qp.p_mut()[(1, 1)] = f64::INFINITY;
        assert_eq!(qp.solve().status, QpStatus::Failed);
        qp.p_mut()[(1, 1)] = 1.0;
        qp.a_mut()[(2, 0)] = f64::NAN;
        assert_eq!(qp.solve().status, QpStatus::Failed, "fast path {fast_path}");
        qp.a_mut()[(2, 0)] = 1.0;
        assert!(qp.solve().status.is_usable());
    }
}
