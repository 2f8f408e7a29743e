//! Ackermann geometry: identity cot δ_out − cot δ_in = W/L, round trip,
//! instantaneous-centre geometry and δ = 0.
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use vehicle_models::ackermann::Ackermann;
use vehicle_models::{VehicleError, VehicleParams};

fn cot(x: f64) -> f64 {
    1.0 / x.tan()
}

proptest! {
    #[test]
    fn cot_identity_holds(l in 0.2f64..5.0, w in 0.05f64..2.0, delta in -1.3f64..1.3) {
        prop_assume!(delta.abs() > 1e-3);
        let a = Ackermann::new(l, w).unwrap();
        let wa = a.wheel_angles(delta);
        // Signed form (right minus left) and magnitude form (outer minus inner).
        let signed = cot(wa.right) - cot(wa.left);
        prop_assert!((signed - w / l).abs() <= 1e-9 * (1.0 + cot(delta).abs()), "{signed} vs {}", w / l);
        let (inner, outer) = if delta > 0.0 { (wa.left, wa.right) } else { (wa.right, wa.left) };
        prop_assert!(inner.abs() >= outer.abs());
        prop_assert!((cot(outer.abs()) - cot(inner.abs()) - w / l).abs() <= 1e-9 * (1.0 + cot(delta).abs()));
        // Both wheels turn the same way as the bicycle angle.
        prop_assert!(wa.left.signum() == delta.signum() && wa.right.signum() == delta.signum());
        // Defining relations with the centre wheel.
        prop_assert!((cot(wa.left) - (cot(delta) - w / (2.0 * l))).abs() <= 1e-9 * (1.0 + cot(delta).abs()));
    }

    #[test]
    fn round_trip(l in 0.2f64..5.0, w in 0.0f64..2.0, delta in -1.3f64..1.3) {
        let a = Ackermann::new(l, w).unwrap();
        let wa = a.wheel_angles(delta);
        let back = a.bicycle_angle(wa.left, wa.right).unwrap();
        prop_assert!((back - delta).abs() < 1e-12, "{back} vs {delta}");
    }

    #[test]
    fn wheels_point_at_the_instantaneous_centre(l in 0.2f64..5.0, w in 0.05f64..2.0, delta in -1.3f64..1.3) {
        prop_assume!(delta.abs() > 1e-3);
        // Independent geometry: ICR at (0, R) in the rear-axle frame; the wheel at
        // (L, ±W/2) must be perpendicular to the line to the ICR.
        let a = Ackermann::new(l, w).unwrap();
        let r = a.turning_radius(delta);
        prop_assert!((r - l / delta.tan()).abs() <= 1e-9 * r.abs());
        let wa = a.wheel_angles(delta);
        // Wheel axis direction is defined modulo π (beyond 90° when W/2 > |R|),
        // so compare the lines: sin(actual − expected) = 0.
        let want_left = l.atan2(r - w / 2.0);
        let want_right = l.atan2(r + w / 2.0);
        prop_assert!((wa.left - want_left).sin().abs() < 1e-12, "{} vs {want_left}", wa.left);
        prop_assert!((wa.right - want_right).sin().abs() < 1e-12, "{} vs {want_right}", wa.right);
        // In the usual range (ICR outside the track) the angles match exactly.
        if r.abs() > w {
            let fold = |x: f64| if x > std::f64::consts::FRAC_PI_2 { x - std::f64::consts::PI } else { x };
            prop_assert!((wa.left - fold(want_left)).abs() < 1e-12);
            prop_assert!((wa.right - fold(want_right)).abs() < 1e-12);
        }
    }
}

#[test]
fn zero_angle_and_straight() {
    let a = Ackermann::new(2.6, 1.5).unwrap();
    let wa = a.wheel_angles(0.0);
    assert_eq!(wa.left, 0.0);
    assert_eq!(wa.right, 0.0);
    assert_eq!(a.turning_radius(0.0), f64::INFINITY);
    assert_eq!(a.turning_radius(-0.0), f64::INFINITY);
    assert_eq!(a.bicycle_angle(0.0, 0.0).unwrap(), 0.0);
    assert_eq!(a.curvature(0.0), 0.0);
    // Turning radius sign follows the steering sign.
    assert!(a.turning_radius(0.1) > 0.0 && a.turning_radius(-0.1) < 0.0);
    // Zero track width reduces to the bicycle.
    let b = Ackermann::new(2.6, 0.0).unwrap();
    let wb = b.wheel_angles(0.3);
    assert!((wb.left - 0.3).abs() < 1e-15 && (wb.right - 0.3).abs() < 1e-15);
}

#[test]
fn known_value() {
    // L = 2, W = 1, δ = atan(2/10) (R = 10): left wheel atan(2/9.5), right atan(2/10.5).
    let a = Ackermann::new(2.0, 1.0).unwrap();
    let d = (0.2f64).atan();
    let wa = a.wheel_angles(d);
    assert!((wa.left - (2.0f64 / 9.5).atan()).abs() < 1e-15);
    assert!((wa.right - (2.0f64 / 10.5).atan()).abs() < 1e-15);
    assert!((a.turning_radius(d) - 10.0).abs() < 1e-12);
}

#[test]
fn invalid_inputs() {
    assert!(matches!(
        Ackermann::new(0.0, 1.0),
        Err(VehicleError::InvalidParameter { .. })
    ));
    assert!(Ackermann::new(f64::NAN, 1.0).is_err());
    assert!(Ackermann::new(2.0, -0.1).is_err());
    assert!(Ackermann::new(2.0, f64::INFINITY).is_err());
    let a = Ackermann::new(2.0, 1.0).unwrap();
    assert!(matches!(
        a.bicycle_angle(f64::NAN, 0.1),
        Err(VehicleError::NonFinite { .. })
    ));
    // Parallel steering (equal angles) violates the Ackermann relation.
    assert!(matches!(
        a.bicycle_angle(0.2, 0.2),
        Err(VehicleError::InvalidParameter { .. })
    ));
    assert!(a.wheel_angles(f64::NAN).left.is_nan());
    let p = Ackermann::from_params(&VehicleParams::f1tenth()).unwrap();
    assert!((p.wheelbase - VehicleParams::f1tenth().wheelbase()).abs() < 1e-15);
    assert_eq!(Ackermann::default(), p);
}
