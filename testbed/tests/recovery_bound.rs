//! The recovery bound (`testbed::bound`) against the closed loop: no
//! controller of the testbed, at any knob setting and with the camera or
//! exact perception, recovers from the `straight` scenario's offset with a
//! lateral RMSE below the bound at its own yaw smoothness; and the MPC comes
//! close to it.
#![allow(clippy::unwrap_used)]

use testbed::bound::RecoveryProblem;
use testbed::controllers::{self, ControllerKind, Servo};
use testbed::metrics::summarize;
use testbed::perception::{PerceptionConfig, Renderer, TruthConfig};
use testbed::scenario::{Scale, Scenario};
use testbed::sim::{self, SimConfig};

/// How far below the continuous bound a sampled run may sit (module docs of
/// `testbed::bound`: forward differences average the yaw acceleration).
const SAMPLING_SLACK: f64 = 0.97;

/// `(lateral RMSE, RMS yaw acceleration, duration)` of `kind` at `knobs`;
/// `None` when the run does not complete (an unstable knob setting).
fn run(
    sc: &Scenario,
    kind: ControllerKind,
    knobs: [f64; 2],
    cfg: &SimConfig,
) -> Option<(f64, f64, f64)> {
    let mut ctrl = controllers::build_for(
        kind,
        &cfg.vehicle_for(sc),
        cfg.nominal_speed(sc),
        1.0 / cfg.control_rate_hz,
        knobs,
        Servo::of(cfg),
    )
    .unwrap();
    let r = sim::run_with(sc, ctrl.as_mut(), cfg).unwrap();
    let s = summarize(&r);
    s.completed
        .then_some((s.rmse_lateral_m, s.rms_yaw_accel_radps2, s.duration_s))
}

fn truth() -> SimConfig {
    SimConfig {
        perception: PerceptionConfig::Truth(TruthConfig::default()),
        ..SimConfig::default()
    }
}

/// Ratio of a run's RMSE to the bound at its smoothness.
fn excess(p: &RecoveryProblem, (rmse, ya, t): (f64, f64, f64)) -> f64 {
    rmse / p.min_rmse(t, ya).unwrap().rmse_lateral_m
}

#[test]
fn no_controller_beats_the_bound_on_the_straight() {
    let knobs = [[1.0, 1.0], [4.0, 0.25], [0.25, 4.0], [4.0, 4.0]];
    for scale in [Scale::Tenth, Scale::Full] {
        let sc = Scenario::straight(scale);
        let p = RecoveryProblem::for_scenario(&sc).unwrap().unwrap();
        let mut checked = 0;
        for kind in ControllerKind::ALL {
            let tuned = kind.tuned_knobs(scale);
            for k in std::iter::once(tuned).chain(knobs) {
                let Some(r) = run(&sc, kind, k, &truth()) else {
                    continue;
                };
                let e = excess(&p, r);
                checked += 1;
                assert!(
                    e >= SAMPLING_SLACK,
                    "{scale:?} {} {k:?}: RMSE {e:.3} x the bound",
                    kind.name()
                );
            }
        }
        // 20 of 25 complete at 1:10, 15 at full size (where the tuned
        // Stanley and LQR leave the road from this offset).
        assert!(checked >= 15, "{scale:?}: only {checked} runs completed");
    }
}

#[test]
fn the_seed_runs_lie_above_the_bound_and_the_mpc_near_it() {
    let sc = Scenario::straight(Scale::Tenth);
    let p = RecoveryProblem::for_scenario(&sc).unwrap().unwrap();
    let mut camera = SimConfig::default();
    if let PerceptionConfig::Camera(c) = &mut camera.perception {
        c.renderer = Renderer::Fast;
    }
    for cfg in [truth(), camera] {
        let mut mpc_excess = f64::NAN;
        for kind in [ControllerKind::Mpc, ControllerKind::Pid] {
            let r = run(&sc, kind, kind.tuned_knobs(Scale::Tenth), &cfg).unwrap();
            let e = excess(&p, r);
            assert!(e >= SAMPLING_SLACK, "{}: {e:.3}", kind.name());
            if kind == ControllerKind::Mpc {
                mpc_excess = e;
            }
        }
        // The MPC recovers within 15 % of the best any steering can do at
        // its smoothness (measured: about 1.1 with the camera).
        assert!(mpc_excess <= 1.15, "MPC at {mpc_excess:.3} x the bound");
    }
}
