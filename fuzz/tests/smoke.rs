//! A small-count run of every fuzz target (the full runs are `make fuzz`,
//! 10^6 cases each): each must finish without a panic or broken property.

use lanempc_fuzz::TARGETS;

#[test]
fn every_target_survives_a_short_run() {
    for t in TARGETS {
        // A fixed seed: `make test` is never flaky; `make fuzz` varies seeds.
        let r = (t.run)(150, 1);
        assert!(r.failure.is_none(), "{}: {:?}", t.name, r.failure);
        assert_eq!(r.cases, 150);
        assert!(r.accepted > 0, "{}: no input was accepted", t.name);
    }
}
