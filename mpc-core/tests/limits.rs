//! Every size a user controls in the controllers' configurations is bounded
//! by a documented constant, and going past it is an `InvalidConfig` error
//! naming the limit, at once, instead of an allocation that aborts the
//! process (issue 16: `horizon = 100000` tried to allocate 20 GB).
#![allow(clippy::unwrap_used)]

use std::time::{Duration, Instant};

use mpc_core::lqr::{Lqr, LqrConfig, MAX_SPEED_POINTS};
use mpc_core::mpc::{Formulation, LateralMpc, MpcConfig, MAX_HORIZON};
use mpc_core::MpcError;

fn invalid_naming(r: Result<(), MpcError>, what: &str) {
    match r {
        Err(MpcError::InvalidConfig(m)) => assert!(m.contains(what), "{m} should name {what}"),
        other => panic!("expected InvalidConfig naming {what}, got {other:?}"),
    }
}

#[test]
fn horizon_is_bounded() {
    for horizon in [MAX_HORIZON + 1, 10_000, 100_000, usize::MAX] {
        let cfg = MpcConfig {
            horizon,
            ..MpcConfig::default()
        };
        invalid_naming(cfg.validate(), &MAX_HORIZON.to_string());
        // Construction is only tried where a regression fails safely: just
        // past the limit (builds, so the test fails) or usize::MAX (a
        // capacity overflow); 10^4..10^5 stages would allocate gigabytes.
        if !(horizon == MAX_HORIZON + 1 || horizon == usize::MAX) {
            continue;
        }
        for formulation in [
            Formulation::Sparse,
            Formulation::Condensed {
                move_blocking: Vec::new(),
            },
        ] {
            let t0 = Instant::now();
            let r = LateralMpc::new(MpcConfig {
                formulation,
                ..cfg.clone()
            });
            assert!(matches!(r, Err(MpcError::InvalidConfig(_))));
            assert!(t0.elapsed() < Duration::from_secs(1));
        }
    }
    let ok = MpcConfig {
        horizon: MAX_HORIZON,
        ..MpcConfig::default()
    };
    ok.validate().unwrap();
}

#[test]
fn move_blocks_are_bounded_by_the_horizon() {
    // Block lengths that overflow a plain sum (a panic in debug builds) or
    // exceed the horizon are configuration errors.
    for blocks in [
        vec![usize::MAX, 2],
        vec![usize::MAX; 3],
        vec![21],
        vec![1; 10_000],
    ] {
        let cfg = MpcConfig {
            horizon: 20,
            formulation: Formulation::Condensed {
                move_blocking: blocks.clone(),
            },
            ..MpcConfig::default()
        };
        invalid_naming(cfg.validate(), "move_blocking");
    }
    let cfg = MpcConfig {
        horizon: 20,
        formulation: Formulation::Condensed {
            move_blocking: vec![5, 5, 10],
        },
        ..MpcConfig::default()
    };
    cfg.validate().unwrap();
}

#[test]
fn lqr_speed_points_are_bounded() {
    let cfg = LqrConfig {
        speed_points: MAX_SPEED_POINTS + 1,
        ..LqrConfig::default()
    };
    invalid_naming(cfg.validate(), &MAX_SPEED_POINTS.to_string());
    assert!(Lqr::new(cfg).is_err());
}
