//! `testbed roads`, `testbed bench-roads` and `--speed-plan`, run as the
//! built binary.
#![allow(clippy::unwrap_used)]

use std::process::{Command, Output};

use serde_json::Value;

fn testbed(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_testbed"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(args: &[&str]) -> String {
    let o = testbed(args);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn json(args: &[&str]) -> Value {
    let s = ok(args);
    serde_json::from_str(&s).unwrap_or_else(|e| panic!("{args:?}: not JSON ({e}):\n{s}"))
}

fn fails(args: &[&str], code: i32, needle: &str) {
    let o = testbed(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: {err:?} lacks {needle:?}");
}

#[test]
fn roads_writes_files_that_run_loads() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let text = ok(&["roads", "--count", "3", "--seed", "5", "--out", d]);
    for s in 5..8 {
        assert!(text.contains(&format!("gen-tenth-{s}")), "{text}");
    }
    let v = json(&["--json", "roads", "--count", "3", "--seed", "5", "--out", d]);
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 3);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r["seed"], 5 + i as u64);
        let f = r["file"].as_str().unwrap();
        // The file is what the library generates for that seed.
        let want = testbed::roads::generate(
            5 + i as u64,
            &testbed::roads::RoadGenConfig::new(testbed::scenario::Scale::Tenth),
        )
        .unwrap();
        assert_eq!(
            std::fs::read_to_string(f).unwrap(),
            want.file.to_toml_string().unwrap()
        );
        let run = json(&[
            "--json",
            "run",
            "--scenario",
            f,
            "--controller",
            "pid",
            "--perception",
            "truth",
            "--duration",
            "1",
        ]);
        assert_eq!(run["scenario"], r["name"]);
        assert!(run["controllers"][0]["completed"].as_bool().unwrap());
    }
    // Kinds and speed kinds are honoured; full size too.
    let v = json(&[
        "--json",
        "roads",
        "--count",
        "2",
        "--kind",
        "figure-eight",
        "--speed-kind",
        "ramp",
        "--scale",
        "full",
    ]);
    for r in v.as_array().unwrap() {
        assert_eq!(r["kind"], "figure-eight");
        assert_eq!(r["speed_kind"], "ramp");
        assert!(r["closed"].as_bool().unwrap());
        assert!(r["name"].as_str().unwrap().starts_with("gen-full-"));
    }
}

#[test]
fn bench_roads_prints_and_writes_the_same_summary_for_any_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let args = [
        "bench-roads",
        "--count",
        "3",
        "--seed",
        "9",
        "--controllers",
        "pid,lqr",
        "--duration",
        "4",
        "--out",
        d,
    ];
    let one = json(&[&["--json", "--jobs", "1"], &args[..]].concat());
    let two = json(&[&["--json", "--jobs", "2"], &args[..]].concat());
    assert_eq!(one, two);
    let file: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("bench-roads.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(file, one);
    assert_eq!(one["count"], 3);
    assert_eq!(one["seed"], 9);
    assert_eq!(one["roads"].as_array().unwrap().len(), 3);
    let names: Vec<&str> = one["controllers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["pid", "lqr"]);
    // The markdown table names every controller.
    let text = ok(&args[..args.len() - 2]);
    assert!(
        text.contains("| pid |") && text.contains("| lqr |"),
        "{text}"
    );
}

#[test]
fn speed_plan_replaces_the_profile_for_every_controller() {
    let v = json(&[
        "--json",
        "compare",
        "--scenario",
        "curve",
        "--controllers",
        "pid,lqr",
        "--perception",
        "truth",
        "--speed-plan",
        "4",
        "--duration",
        "3",
    ]);
    // The nominal speed is the plan's top speed: the 4 m/s target on the
    // straight approach.
    assert_eq!(v["speed_mps"], 4.0);
    fails(
        &[
            "compare",
            "--scenario",
            "curve",
            "--speed",
            "2",
            "--speed-plan",
            "4",
        ],
        2,
        "cannot be used with",
    );
    fails(
        &[
            "run",
            "--scenario",
            "curve",
            "--controller",
            "pid",
            "--speed-plan",
            "0",
        ],
        1,
        "target",
    );
}

#[test]
fn bad_road_arguments_are_errors() {
    fails(&["roads", "--count", "0"], 1, "--count");
    fails(&["bench-roads", "--count", "0"], 1, "--count");
    fails(&["roads", "--kind", "spiral"], 2, "road kind");
    fails(&["roads", "--speed-kind", "warp"], 2, "speed kind");
    fails(
        &["bench-roads", "--controllers", "pid,pid", "--count", "1"],
        1,
        "twice",
    );
    fails(
        &["roads", "--seed", "18446744073709551615", "--count", "2"],
        1,
        "overflow",
    );
}

/// `roads --appearance random` writes the painting into the files (the
/// library's road for that seed and appearance), a camera run reads them,
/// and an unknown appearance is a usage error naming the known ones.
#[test]
fn random_appearance_is_written_and_driven_with_the_camera() {
    use testbed::roads::{generate, Appearance, RoadGenConfig};
    use testbed::scenario::Scale;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let v = json(&[
        "--json",
        "roads",
        "--count",
        "4",
        "--seed",
        "20",
        "--appearance",
        "random",
        "--out",
        d,
    ]);
    let mut painted = 0;
    for (i, r) in v.as_array().unwrap().iter().enumerate() {
        let text = std::fs::read_to_string(r["file"].as_str().unwrap()).unwrap();
        let cfg = RoadGenConfig {
            appearance: Appearance::Random,
            ..RoadGenConfig::new(Scale::Tenth)
        };
        let want = generate(20 + i as u64, &cfg).unwrap();
        assert_eq!(text, want.file.to_toml_string().unwrap());
        painted += usize::from(text.contains("[left]"));
    }
    assert_eq!(painted, 4, "every random road has its own line styles");
    let f = v[0]["file"].as_str().unwrap();
    let run = json(&[
        "--json",
        "run",
        "--scenario",
        f,
        "--controller",
        "pid",
        "--duration",
        "1",
        "--renderer",
        "fast",
    ]);
    assert!(
        run["controllers"][0]["perception_time_us_p50"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    fails(&["roads", "--appearance", "shiny"], 2, "plain, random");
}
