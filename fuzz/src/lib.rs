//! Fuzz harnesses for lanempc on stable Rust: proptest strategies generate
//! structured and raw inputs for every parser a user can feed and for the
//! MPC step, and a proptest `TestRunner` runs each target for a given number
//! of cases (a caught panic fails the target and is shrunk to a minimal
//! input; an abort kills the process, which `make fuzz` reports).
//!
//! Targets ([`TARGETS`]):
//!
//! | name | input | property checked beyond "no panic" |
//! |---|---|---|
//! | `scenario` | raw bytes, generated TOML/JSON scenario files, mutated example files | a file that builds gives a scenario that validates and round-trips through TOML |
//! | `camera-yaml` | raw bytes, generated ROS `camera_info` YAML, mutated YAML | a parsed camera validates and `from_yaml(to_yaml(x)) == x` |
//! | `image` | raw bytes, mutated PNG/JPEG encodings, noise and synthetic road frames | decoded images stay within `io::ImageLimits`; the pipeline's estimate has finite scalars and a confidence in [0, 1] unless the lane is lost |
//! | `mpc` | random configurations (valid and not), vehicle states and paths | a command is finite and within `±steer_max`, or an error |
//!
//! The Python side (the MAVLink message handling of `examples/mavlink/drive.py`)
//! is fuzzed with hypothesis by `fuzz/python/fuzz_mavlink.py`.

pub mod camera_yaml;
pub mod gen;
pub mod image_pipeline;
pub mod mpc_step;
pub mod scenario;

use std::cell::Cell;
use std::time::{Duration, Instant};

use proptest::strategy::Strategy;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};

/// What one case of a target did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The input was accepted and every property held.
    Accepted,
    /// The input was refused with a clean error.
    Rejected,
}

/// The result of running one target.
#[derive(Debug, Clone)]
pub struct Report {
    /// Target name.
    pub target: &'static str,
    /// Cases run.
    pub cases: u64,
    /// Cases accepted (the rest were clean errors).
    pub accepted: u64,
    /// Wall time.
    pub elapsed: Duration,
    /// `None`, or the failure: a broken property or a caught panic, with
    /// the minimal (shrunk) input.
    pub failure: Option<String>,
}

/// A fuzz target: a name and its runner.
pub struct Target {
    /// Name on the command line.
    pub name: &'static str,
    /// Runs `cases` cases from `seed`.
    pub run: fn(cases: u32, seed: u64) -> Report,
}

/// Every target, in the order `make fuzz` runs them.
pub const TARGETS: [Target; 4] = [
    Target {
        name: "scenario",
        run: scenario::run,
    },
    Target {
        name: "camera-yaml",
        run: camera_yaml::run,
    },
    Target {
        name: "image",
        run: image_pipeline::run,
    },
    Target {
        name: "mpc",
        run: mpc_step::run,
    },
];

/// Runs `case` on `cases` inputs of `strategy` with a runner seeded by
/// `seed` (no failure persistence: the seed reproduces a run).
pub fn run_target<S, F>(name: &'static str, strategy: S, cases: u32, seed: u64, case: F) -> Report
where
    S: Strategy,
    S::Value: std::fmt::Debug,
    F: Fn(S::Value) -> Result<Outcome, String>,
{
    let mut bytes = [0u8; 32];
    bytes[..8].copy_from_slice(&seed.to_le_bytes());
    let cfg = Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 2000,
        ..Config::default()
    };
    let mut runner =
        TestRunner::new_with_rng(cfg, TestRng::from_seed(RngAlgorithm::ChaCha, &bytes));
    let (count, accepted) = (Cell::new(0u64), Cell::new(0u64));
    let t0 = Instant::now();
    let r = runner.run(&strategy, |v| {
        count.set(count.get() + 1);
        match case(v) {
            Ok(Outcome::Accepted) => {
                accepted.set(accepted.get() + 1);
                Ok(())
            }
            Ok(Outcome::Rejected) => Ok(()),
            Err(m) => Err(TestCaseError::fail(m)),
        }
    });
    Report {
        target: name,
        cases: u64::from(cases),
        accepted: accepted.get(),
        elapsed: t0.elapsed(),
        failure: r.err().map(|e| e.to_string()),
    }
}

/// `Err(msg)` unless `cond`.
pub fn check(cond: bool, msg: impl FnOnce() -> String) -> Result<(), String> {
    if cond {
        Ok(())
    } else {
        Err(msg())
    }
}
