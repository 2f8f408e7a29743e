//! Steering actuator and speed limits: lag step response, rate limit, delay
//! and config validation.
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use vehicle_models::actuators::{SpeedLimits, SteeringActuator, SteeringConfig};
use vehicle_models::VehicleError;

fn cfg(tau: f64, rate: f64, delay: usize) -> SteeringConfig {
    SteeringConfig {
        min: -0.5,
        max: 0.5,
        rate_max: rate,
        time_constant: tau,
        delay_steps: delay,
    }
}

#[test]
fn lag_step_response_is_exact_exponential() {
    let (tau, dt) = (0.08, 0.01);
    let mut a = SteeringActuator::new(cfg(tau, f64::INFINITY, 0)).unwrap();
    let target = 0.3;
    for k in 1..=60 {
        let d = a.step(target, dt);
        let t = k as f64 * dt;
        let want = target * (1.0 - (-t / tau).exp());
        assert!((d - want).abs() < 1e-14, "t={t}: {d} vs {want}");
    }
    // Variable step sizes: exact discretisation composes.
    let mut b = SteeringActuator::new(cfg(tau, f64::INFINITY, 0)).unwrap();
    let mut t = 0.0;
    for &dt in &[0.003, 0.02, 0.011, 0.05] {
        t += dt;
        let d = b.step(target, dt);
        assert!((d - target * (1.0 - (-t / tau).exp())).abs() < 1e-14);
    }
}

#[test]
fn delay_is_exactly_k_steps() {
    for k in [0usize, 1, 3, 7] {
        let mut a = SteeringActuator::new(cfg(0.0, f64::INFINITY, k)).unwrap();
        let cmds: Vec<f64> = (0..40).map(|i| 0.4 * ((i as f64) * 0.7).sin()).collect();
        for (i, &c) in cmds.iter().enumerate() {
            let out = a.step(c, 0.02);
            let want = if i >= k { cmds[i - k] } else { 0.0 };
            assert_eq!(out, want, "k={k} i={i}");
        }
    }
    // reset() refills the delay line.
    let mut a = SteeringActuator::new(cfg(0.0, f64::INFINITY, 2)).unwrap();
    a.reset(0.25);
    assert_eq!(a.angle(), 0.25);
    assert_eq!(a.step(-0.1, 0.01), 0.25);
    assert_eq!(a.step(-0.2, 0.01), 0.25);
    assert_eq!(a.step(0.0, 0.01), -0.1);
}

#[test]
fn angle_limit_holds_and_reset_clips() {
    let mut a = SteeringActuator::new(cfg(0.0, f64::INFINITY, 0)).unwrap();
    assert_eq!(a.step(3.0, 0.01), 0.5);
    assert_eq!(a.step(-3.0, 0.01), -0.5);
    a.reset(10.0);
    assert_eq!(a.angle(), 0.5);
}

proptest! {
    #[test]
    fn rate_and_angle_limits_never_exceeded(
        cmds in proptest::collection::vec(-2.0f64..2.0, 1..200),
        dt in 0.001f64..0.1,
        tau in 0.0f64..0.2,
        rate in 0.1f64..10.0,
        delay in 0usize..5,
    ) {
        let mut a = SteeringActuator::new(cfg(tau, rate, delay)).unwrap();
        let mut prev = a.angle();
        for c in cmds {
            let d = a.step(c, dt);
            prop_assert!((d - prev).abs() <= rate * dt * (1.0 + 1e-12) + 1e-15);
            prop_assert!((-0.5..=0.5).contains(&d));
            // The ST rate helper respects the same limit and reproduces the step
            // when there is no delay.
            let v = a.rate_for_st(prev, c, dt);
            prop_assert!(v.abs() <= rate * (1.0 + 1e-12));
            if delay == 0 {
                prop_assert!((prev + v * dt - d).abs() < 1e-12);
            }
            prev = d;
        }
    }
}

#[test]
fn rate_limited_ramp_reaches_target_linearly() {
    let mut a = SteeringActuator::new(cfg(0.0, 2.0, 0)).unwrap();
    for k in 1..=10 {
        let d = a.step(0.45, 0.01);
        assert!((d - (0.02 * k as f64).min(0.45)).abs() < 1e-15);
    }
}

#[test]
fn safe_branches_and_invalid_config() {
    let mut a = SteeringActuator::new(cfg(0.05, 3.0, 2)).unwrap();
    a.step(0.2, 0.01);
    let before = a.angle();
    assert_eq!(a.step(0.4, 0.0), before);
    assert_eq!(a.step(0.4, f64::NAN), before);
    assert!(a.step(f64::NAN, 0.01).is_finite());
    assert!(a.try_step(f64::NAN, 0.01).is_err());
    assert!(a.try_step(0.1, -1.0).is_err());
    assert_eq!(a.rate_for_st(0.0, 0.1, 0.0), 0.0);
    for bad in [
        SteeringConfig {
            min: 0.5,
            max: -0.5,
            ..cfg(0.0, 1.0, 0)
        },
        SteeringConfig {
            min: f64::NAN,
            ..cfg(0.0, 1.0, 0)
        },
        cfg(0.0, 0.0, 0),
        cfg(0.0, f64::NAN, 0),
        cfg(-0.1, 1.0, 0),
        cfg(f64::INFINITY, 1.0, 0),
    ] {
        assert!(matches!(
            SteeringActuator::new(bad),
            Err(VehicleError::InvalidParameter { .. })
        ));
    }
    assert!(SteeringConfig::default().validate().is_ok());
}

#[test]
fn speed_limits() {
    let l = SpeedLimits {
        v_min: 0.0,
        v_max: 10.0,
        accel_max: 3.0,
        decel_max: 6.0,
    };
    l.validate().unwrap();
    assert_eq!(l.clamp_speed(-1.0), 0.0);
    assert_eq!(l.clamp_speed(12.0), 10.0);
    assert_eq!(l.clamp_speed(4.0), 4.0);
    assert_eq!(l.clamp_accel(5.0), 3.0);
    assert_eq!(l.clamp_accel(-9.0), -6.0);
    // Near v_max the acceleration is reduced so that v + a dt = v_max.
    assert!((l.clamp_accel_at(9.9, 3.0, 0.1) - 1.0).abs() < 1e-12);
    assert!((l.clamp_accel_at(0.2, -6.0, 0.1) + 2.0).abs() < 1e-12);
    assert_eq!(l.clamp_accel_at(5.0, 2.0, 0.1), 2.0);
    for bad in [
        SpeedLimits { v_max: -1.0, ..l },
        SpeedLimits {
            accel_max: 0.0,
            ..l
        },
        SpeedLimits {
            decel_max: f64::NAN,
            ..l
        },
        SpeedLimits {
            v_min: f64::NEG_INFINITY,
            ..l
        },
    ] {
        assert!(bad.validate().is_err());
    }
    // Unvalidated inverted limits do not panic.
    let inv = SpeedLimits {
        v_min: 5.0,
        v_max: 1.0,
        ..l
    };
    assert!(inv.clamp_speed(3.0).is_finite());
    assert!(SpeedLimits::default().validate().is_ok());
}
