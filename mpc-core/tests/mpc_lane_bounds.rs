//! Closed loop: soft lane bounds keep the car in its lane after a disturbance
//! that makes the hard-bounded problem infeasible.
//!
//! The car starts inside the lane but heading sharply towards its left edge.
//! With the steering angle and rate limits no input sequence keeps the CoG
//! within `half_width − car_half_width` (checked below: even the soft-bounded
//! run, whose exact L1 penalty would pick a zero-slack plan if one existed,
//! crosses the margin), so the hard-constrained QP is infeasible for the
//! first steps. The soft bounds must still give a solution every step, keep
//! the CoG inside the lane (|e_y| < half_width), and keep the excursion
//! smaller than the same MPC without lane bounds.
#![allow(clippy::unwrap_used)]

mod common;

use common::{run, Scenario, SimConfig};
use mpc_core::mpc::{LaneBounds, LateralMpc, MpcConfig, MpcWeights};
use mpc_core::SolveStatus;
use nalgebra::SVector;
use vehicle_models::models::st::{PSI, SY, V};
use vehicle_models::Path;

fn scenario() -> Scenario {
    let mut x0 = SVector::<f64, 7>::zeros();
    x0[SY] = 0.15; // m, inside the 0.245 m margin
    x0[PSI] = 0.35; // rad, heading towards the left edge
    x0[V] = 3.0; // m/s
    Scenario {
        name: "outward heading",
        path: Path::straight([-1.0, 0.0], 0.0, 60.0).unwrap(),
        x0,
        v_ref: 3.0,
        duration_s: 3.0,
    }
}

#[test]
fn soft_lane_bounds_keep_the_car_in_the_lane() {
    let lane = LaneBounds {
        half_width: 0.4,
        car_half_width: 0.155,
        slack_weight_l1: 50.0,
        slack_weight_l2: 500.0,
    };
    let base = MpcConfig {
        v_ref: 3.0,
        time_budget_s: f64::INFINITY,
        // A weak lateral weight: without lane bounds the MPC recovers lazily.
        weights: MpcWeights {
            q_ey: 0.2,
            ..MpcWeights::default()
        },
        ..MpcConfig::default()
    };
    let sim = SimConfig::default();
    let sc = scenario();

    let mut soft = LateralMpc::new(MpcConfig {
        lane_bounds: Some(lane),
        ..base.clone()
    })
    .unwrap();
    let with = run(&mut soft, &sc, &sim).unwrap();
    let mut free = LateralMpc::new(MpcConfig {
        lane_bounds: None,
        ..base
    })
    .unwrap();
    let without = run(&mut free, &sc, &sim).unwrap();

    let margin = lane.margin();
    // The disturbance really makes the hard bounds infeasible.
    assert!(
        with.max_abs_e_y > margin,
        "max e_y {} never crossed the margin {margin}: the scenario is too easy",
        with.max_abs_e_y
    );
    // Every step was solved (no fallback), the CoG never left the lane.
    assert!(
        with.status.iter().all(|s| matches!(
            s,
            SolveStatus::Solved | SolveStatus::SolvedInaccurate | SolveStatus::Unconstrained
        )),
        "{:?}",
        with.status
    );
    assert!(
        with.max_abs_e_y < lane.half_width,
        "soft bounds: max e_y {} left the lane (half width {})",
        with.max_abs_e_y,
        lane.half_width
    );
    assert!(
        with.max_abs_e_y < without.max_abs_e_y - 0.01,
        "soft bounds {} vs none {}",
        with.max_abs_e_y,
        without.max_abs_e_y
    );
    // Both recover to the centre line.
    assert!(with.final_abs_e_y < 0.05, "{}", with.final_abs_e_y);
    eprintln!(
        "max e_y: soft lane bounds {:.3} m, none {:.3} m (margin {:.3}, half width {:.3})",
        with.max_abs_e_y, without.max_abs_e_y, margin, lane.half_width
    );
}
