//! The `testbed` command, run as a built binary with short durations.
#![allow(clippy::unwrap_used)]

use std::process::{Command, Output};

use serde_json::Value;

fn testbed(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_testbed"))
        .args(args)
        .output()
        .unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn ok(args: &[&str]) -> String {
    let o = testbed(args);
    assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
    stdout(&o)
}

fn json(args: &[&str]) -> Value {
    let s = ok(args);
    serde_json::from_str(&s).unwrap_or_else(|e| panic!("{args:?}: not JSON ({e}):\n{s}"))
}

const CONTROLLERS: [&str; 5] = ["mpc", "pid", "stanley", "pure-pursuit", "lqr"];

#[test]
fn list_names_every_scenario_controller_and_perception() {
    let text = ok(&["list"]);
    for s in testbed::scenario::Scenario::BUILTIN {
        assert!(text.contains(s), "{s} missing:\n{text}");
    }
    for c in CONTROLLERS {
        assert!(text.contains(c), "{c} missing:\n{text}");
    }
    assert!(text.contains("truth") && text.contains("camera"));
    let v = json(&["list", "--json"]);
    let names = |k: &str| -> Vec<String> {
        v[k].as_array()
            .unwrap()
            .iter()
            .map(|i| i["name"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(names("scenarios"), testbed::scenario::Scenario::BUILTIN);
    assert_eq!(names("controllers"), CONTROLLERS);
    assert_eq!(names("perceptions"), ["truth", "camera"]);
    // Global options go before or after the subcommand.
    assert_eq!(json(&["--json", "list"]), v);
    assert_eq!(json(&["--jobs", "1", "list", "--json"]), v);
}

#[test]
fn run_prints_the_summary_json_and_writes_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let v = json(&[
        "run",
        "--scenario",
        "straight",
        "--controller",
        "pid",
        "--perception",
        "truth",
        "--speed",
        "1.2",
        "--seed",
        "7",
        "--duration",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["scenario"], "straight");
    assert_eq!(v["perception"], "truth");
    assert_eq!(v["speed_mps"].as_f64(), Some(1.2));
    assert_eq!(v["seed"].as_u64(), Some(7));
    let cs = v["controllers"].as_array().unwrap();
    assert_eq!(cs.len(), 1);
    assert_eq!(cs[0]["name"], "pid");
    assert!(cs[0]["perception_time_us_p50"].is_null());
    let d = cs[0]["duration_s"].as_f64().unwrap();
    assert!((1.8..=2.0).contains(&d), "duration {d}");
    for f in [
        "straight_truth_pid_summary.json",
        "straight_truth_pid.csv",
        "straight_truth_pid_trajectory.png",
        "straight_truth_pid_lateral_error.png",
        "straight_truth_pid_yaw_rate.png",
        "straight_truth_pid_steering.png",
    ] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 0, "{f}");
    }
    let file: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("straight_truth_pid_summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(file, v);
    // Without --json: the markdown table.
    let md = ok(&[
        "run",
        "--scenario",
        "straight",
        "--controller",
        "mpc",
        "--perception",
        "truth",
        "--duration",
        "1",
    ]);
    assert!(md.contains("| mpc |"), "{md}");
}

/// `--renderer fast` draws the camera's frames with the other renderer: the
/// run succeeds, its perceived lane differs from the reference's and its
/// summary names the renderer (`null` under truth perception); an unknown
/// renderer is a usage error naming the known ones.
#[test]
fn the_renderer_option_switches_the_camera_renderer() {
    let summary = |r: &str, perception: &str| {
        json(&[
            "run",
            "--scenario",
            "curve",
            "--controller",
            "pid",
            "--duration",
            "1",
            "--perception",
            perception,
            "--renderer",
            r,
            "--json",
        ])
    };
    let run = |r: &str| {
        let s = summary(r, "camera");
        assert_eq!(s["renderer"], r, "{s}");
        s["controllers"][0].clone()
    };
    assert!(summary("fast", "truth")["renderer"].is_null());
    let (reference, fast) = (run("reference"), run("fast"));
    for c in [&reference, &fast] {
        assert_eq!(c["completed"], true, "{c}");
        assert!(c["perception_time_us_p50"].as_f64().unwrap() > 0.0, "{c}");
    }
    assert_ne!(
        reference["rmse_lateral_m"], fast["rmse_lateral_m"],
        "other frames, other run"
    );
    fails(
        &[
            "run",
            "--scenario",
            "curve",
            "--controller",
            "pid",
            "--renderer",
            "raytrace",
        ],
        2,
        &["raytrace", "reference", "fast"],
    );
}

#[test]
fn compare_runs_every_controller_in_order() {
    let v = json(&[
        "compare",
        "--scenario",
        "curve",
        "--controllers",
        "mpc,pid,stanley,pure-pursuit,lqr",
        "--perception",
        "truth",
        "--noise",
        "0.01",
        "--duration",
        "2",
        "--json",
    ]);
    assert_eq!(v["scenario"], "curve");
    assert_eq!(v["noise"].as_f64(), Some(0.01));
    let names: Vec<&str> = v["controllers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, CONTROLLERS);
    for c in v["controllers"].as_array().unwrap() {
        assert_eq!(c["completed"], true, "{c}");
    }
}

#[test]
fn sweep_covers_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let v = json(&[
        "sweep",
        "--scenarios",
        "straight,curve",
        "--speeds",
        "1.0,1.5",
        "--noise",
        "0,0.02",
        "--controllers",
        "mpc,pid",
        "--duration",
        "1",
        "--out",
        dir.path().to_str().unwrap(),
        "--json",
    ]);
    let arr = v.as_array().unwrap();
    assert_eq!(arr.len(), 2 * 2 * 2);
    let mut cells = Vec::new();
    for s in arr {
        assert_eq!(s["perception"], "truth");
        assert_eq!(s["controllers"].as_array().unwrap().len(), 2);
        cells.push((
            s["scenario"].as_str().unwrap().to_string(),
            s["speed_mps"].as_f64().unwrap(),
            s["noise"].as_f64().unwrap(),
        ));
    }
    let mut want = Vec::new();
    for sc in ["straight", "curve"] {
        for v in [1.0, 1.5] {
            for n in [0.0, 0.02] {
                want.push((sc.to_string(), v, n));
            }
        }
    }
    assert_eq!(cells, want);
    let csv = std::fs::read_to_string(dir.path().join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 8 * 2);
    let file: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("sweep.json")).unwrap())
            .unwrap();
    assert_eq!(file, v);
}

/// The no-argument path (the seed experiment) with the camera in the loop,
/// shortened to 2 s.
#[test]
fn seed_experiment_with_the_camera() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("testbed-out");
    let o = testbed(&["--duration", "2", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("| mpc |") && text.contains("| pid |"),
        "{text}"
    );
    let last = text.trim_end().lines().last().unwrap();
    assert!(
        last.starts_with("Lateral RMSE change of MPC against PID:"),
        "{last}"
    );
    assert!(last.contains("smoothness ratio"), "{last}");
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let arr = v.as_array().unwrap();
    assert_eq!(arr.len(), 2);
    for s in arr {
        assert_eq!(s["perception"], "camera");
        for c in s["controllers"].as_array().unwrap() {
            assert!(c["perception_time_us_p50"].as_f64().unwrap() > 0.0, "{c}");
        }
    }
    for f in [
        "comparison.json",
        "report.md",
        "straight_camera_mpc.csv",
        "lane-change_camera_pid.csv",
        "straight_camera_trajectory.png",
        "straight_camera_lateral_error.png",
        "straight_camera_yaw_rate.png",
        "lane-change_camera_steering.png",
    ] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 0, "{f}");
    }
}

#[test]
fn help_on_every_level() {
    let top = ok(&["--help"]);
    for w in [
        "Usage",
        "list",
        "run",
        "compare",
        "sweep",
        "tune",
        "--out",
        "--json",
        "--duration",
    ] {
        assert!(top.contains(w), "top-level help lacks {w}:\n{top}");
    }
    let cases: [(&[&str], &[&str]); 6] = [
        (
            &["tune", "--help"],
            &["--controllers", "--scenarios", "--factors", "--json"],
        ),
        (&["list", "--help"], &["--json"]),
        (
            &["run", "--help"],
            &[
                "--scenario",
                "--controller",
                "--perception",
                "--speed",
                "--seed",
                "--out",
                "--duration",
                "--json",
            ],
        ),
        (
            &["compare", "--help"],
            &["--scenario", "--controllers", "--perception", "--json"],
        ),
        (
            &["sweep", "--help"],
            &[
                "--scenarios",
                "--speeds",
                "--noise",
                "--controllers",
                "--json",
            ],
        ),
        (&["help", "run"], &["--scenario"]),
    ];
    for (args, words) in cases {
        let h = ok(args);
        assert!(h.contains("Usage"), "{args:?}");
        for w in words {
            assert!(h.contains(w), "{args:?} help lacks {w}:\n{h}");
        }
    }
}

/// Runs `args`, expects failure with `code` and every word of `words` on stderr.
fn fails(args: &[&str], code: i32, words: &[&str]) {
    let o = testbed(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(code), "{args:?}: {e}");
    for w in words {
        assert!(e.contains(w), "{args:?}: stderr lacks {w:?}:\n{e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn bad_arguments_fail_with_a_helpful_message() {
    // unknown scenario: the known names are listed
    fails(
        &[
            "run",
            "--scenario",
            "nowhere",
            "--controller",
            "mpc",
            "--perception",
            "truth",
        ],
        1,
        &["nowhere", "straight", "lane-change"],
    );
    // unknown controller: clap reports our parse error with the known names
    fails(
        &["run", "--scenario", "straight", "--controller", "fuzzy"],
        2,
        &["fuzzy", "pure-pursuit"],
    );
    fails(
        &[
            "compare",
            "--scenario",
            "straight",
            "--controllers",
            "mpc,bogus",
        ],
        2,
        &["bogus"],
    );
    fails(
        &[
            "run",
            "--scenario",
            "straight",
            "--controller",
            "mpc",
            "--perception",
            "radar",
        ],
        2,
        &["radar", "truth", "camera"],
    );
    fails(&["run", "--controller", "mpc"], 2, &["--scenario"]);
    fails(&["fly"], 2, &["fly"]);
    // a seed-experiment option before a subcommand would be ignored: refused
    fails(&["--seed", "3", "list"], 2, &["--seed", "list"]);
    fails(
        &[
            "--out",
            "x",
            "run",
            "--scenario",
            "straight",
            "--controller",
            "pid",
        ],
        2,
        &["--out", "testbed run --help"],
    );
    fails(
        &[
            "run",
            "--scenario",
            "straight",
            "--controller",
            "mpc",
            "--perception",
            "truth",
            "--speed=-1",
        ],
        1,
        &["speed"],
    );
    fails(
        &[
            "run",
            "--scenario",
            "straight",
            "--controller",
            "mpc",
            "--perception",
            "truth",
            "--duration=0",
        ],
        1,
        &["duration"],
    );
    fails(
        &[
            "run",
            "--scenario",
            "straight",
            "--controller",
            "mpc",
            "--perception",
            "truth",
            "--safe-stop-predicted-timeout=0",
        ],
        1,
        &["predicted_timeout_s"],
    );
    fails(&["list", "--jobs", "0"], 2, &["--jobs", "1..="]);
    fails(
        &[
            "sweep",
            "--noise=-0.1",
            "--controllers",
            "pid",
            "--scenarios",
            "straight",
        ],
        1,
        &["noise"],
    );
}

#[test]
fn seed_experiment_json_has_summaries_and_comparisons() {
    let dir = tempfile::tempdir().unwrap();
    let v = json(&[
        "--perception",
        "truth",
        "--duration",
        "1",
        "--no-series",
        "--out",
        dir.path().to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(
        v["schema_version"].as_u64(),
        Some(u64::from(testbed::metrics::SCHEMA_VERSION))
    );
    let scen: Vec<&str> = v["summaries"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["scenario"].as_str().unwrap())
        .collect();
    assert_eq!(scen, ["straight", "lane-change"]);
    let c = v["comparisons"].as_array().unwrap();
    assert_eq!(c.len(), 3);
    assert_eq!(c[2]["scope"], "all");
    assert_eq!(c[2]["candidate"], "mpc");
    assert_eq!(c[2]["baseline"], "pid");
    assert!(c[2]["rmse_lateral_reduction_pct"].is_number());
    assert!(c[2]["yaw_smoothness_ratio"].is_number());
    // --no-series: JSON and report only.
    let mut files: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(files, ["comparison.json", "report.md", "summary.json"]);
}

/// `testbed --json tune` of PID on the 2 × 2 grid of factors {0.5, 1} with
/// 3 s runs, plus `extra` arguments.
fn tune_pid_2x2(extra: &[&str]) -> Value {
    let mut a = vec![
        "--json",
        "tune",
        "--controllers",
        "pid",
        "--factors",
        "0.5,1",
        "--duration",
        "3",
    ];
    a.extend_from_slice(extra);
    json(&a)
}

#[test]
fn tune_evaluates_the_grid_and_reports_the_best() {
    // Two factors → a 2 × 2 grid for PID on short straight and curve runs.
    let v = tune_pid_2x2(&[]);
    let r = &v.as_array().unwrap()[0];
    assert_eq!(r["controller"], "pid");
    let cands = r["candidates"].as_array().unwrap();
    assert_eq!(cands.len(), 4);
    let best = r["best"]["objective"].as_f64().unwrap();
    for c in cands {
        let j = c["objective"].as_f64().unwrap();
        assert!(j.is_finite() && j > 0.0 && j >= best, "{c}");
    }
}

#[test]
fn tune_around_in_use_scales_the_grid_by_the_knobs_in_use() {
    // The same 2 × 2 factors, centred on the full-size PID's knobs in use:
    // the candidates are those knobs times the factors, and the candidate
    // at factors (1, 1) is the controller as every full-size run builds it.
    let full = ["--scale", "full", "--train-count", "1"];
    let v = tune_pid_2x2(&[&full[..], &["--around-in-use"]].concat());
    let r = &v.as_array().unwrap()[0];
    let k = testbed::controllers::ControllerKind::Pid.tuned_knobs(testbed::scenario::Scale::Full);
    let got: Vec<[f64; 2]> = r["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let k = c["knobs"].as_array().unwrap();
            [k[0].as_f64().unwrap(), k[1].as_f64().unwrap()]
        })
        .collect();
    let want: Vec<[f64; 2]> = [0.5, 1.0]
        .iter()
        .flat_map(|a| [0.5, 1.0].map(|b| [k[0] * a, k[1] * b]))
        .collect();
    assert_eq!(got, want);
    assert_eq!(r["candidates"][3]["objective"], r["in_use"]["objective"]);
    // Centred on the defaults, the grid does not contain the knobs in use.
    let plain = tune_pid_2x2(&full);
    assert_ne!(
        plain[0]["candidates"][3]["knobs"],
        r["candidates"][3]["knobs"]
    );
}
