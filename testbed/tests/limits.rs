//! Issue 16 as a hostile user: scenario files that are devices, FIFOs or
//! too large, names that point outside `--out`, runs that cannot record a
//! single metric, `--jobs 100000`, repeated controllers and calibration
//! photos of mixed sizes. Each is a clean error (or stays inside `--out`).
//!
//! The reads that once grew until the kernel killed the process (a symlink
//! to `/dev/zero`) or blocked forever (a FIFO) run the built `testbed`
//! binary under `ulimit -v` and a timeout, so a regression fails the test
//! instead of exhausting the machine.
#![allow(clippy::unwrap_used)]
#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use testbed::controllers::ControllerKind;
use testbed::experiment::{self, SeedOptions};
use testbed::perception::PerceptionConfig;
use testbed::scenario::{Scale, Scenario, MAX_SCENARIO_FILE_BYTES, MAX_VERTICES};
use testbed::sim::{self, SimConfig, MIN_RUN_SAMPLES};
use testbed::TestbedError;

/// Runs the `testbed` binary with at most 2 GB of address space, killed
/// after `timeout`; `None` when it had to be killed.
fn testbed_limited(args: &[&str], timeout: Duration) -> Option<Output> {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 2000000; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_testbed"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Some(child.wait_with_output().unwrap())
}

fn testbed(args: &[&str]) -> Output {
    testbed_limited(args, Duration::from_secs(120)).expect("testbed timed out")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `testbed args` fails with exit status `code` and a message containing `what`.
fn fails_with(args: &[&str], code: i32, what: &str) {
    let o = testbed(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(code), "{args:?}: {e}");
    assert!(e.contains(what), "{args:?}: {e:?} should contain {what:?}");
}

fn truth_run(scenario: &str, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "run",
        "--scenario",
        scenario,
        "--controller",
        "pid",
        "--perception",
        "truth",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn scenario_files_that_are_devices_or_fifos_are_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    for dev in ["/dev/zero", "/dev/urandom"] {
        let p = dir.path().join("road.toml");
        let _ = std::fs::remove_file(&p);
        std::os::unix::fs::symlink(dev, &p).unwrap();
        let args = truth_run(p.to_str().unwrap(), &["--duration", "1"]);
        let o = testbed_limited(&strs(&args), Duration::from_secs(20))
            .unwrap_or_else(|| panic!("{dev}: testbed did not stop"));
        assert_eq!(o.status.code(), Some(1), "{dev}: {}", stderr(&o));
        assert!(stderr(&o).contains("character device"), "{}", stderr(&o));
        let e = Scenario::load(&p).unwrap_err();
        assert!(matches!(e, TestbedError::Io { .. }), "{e}");
    }
    let fifo = dir.path().join("fifo.json");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let args = truth_run(fifo.to_str().unwrap(), &["--duration", "1"]);
    let o = testbed_limited(&strs(&args), Duration::from_secs(20))
        .expect("a FIFO with no writer blocked the testbed");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("FIFO"), "{}", stderr(&o));
}

#[test]
fn scenario_files_and_roads_are_bounded_in_size() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("big.toml");
    let mut text = String::from("kind = \"builtin\"\nname = \"straight\"\n");
    std::fs::write(&p, &text).unwrap();
    assert_eq!(Scenario::load(&p).unwrap().name, "straight");
    text.push('#');
    text.push_str(&" ".repeat(MAX_SCENARIO_FILE_BYTES as usize + 1 - text.len()));
    std::fs::write(&p, &text).unwrap();
    let e = Scenario::load(&p).unwrap_err();
    assert!(
        matches!(&e, TestbedError::Io { source, .. } if source.kind() == std::io::ErrorKind::FileTooLarge),
        "{e}"
    );
    assert!(e.to_string().contains(&MAX_SCENARIO_FILE_BYTES.to_string()));
    // More waypoints than a road may have, from text (no file limit).
    let wp: Vec<String> = (0..=MAX_VERTICES).map(|i| format!("[{i},0]")).collect();
    let json = format!("{{\"kind\":\"road\",\"waypoints\":[{}]}}", wp.join(","));
    let e = Scenario::from_json_str(&json).unwrap_err();
    assert!(e.to_string().contains(&MAX_VERTICES.to_string()), "{e}");
}

fn file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Every file below `root`, recursively.
fn files_under(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![root.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out
}

#[test]
fn scenario_names_never_write_outside_out() {
    let tmp = tempfile::tempdir().unwrap();
    let top = tmp.path();
    let inner = top.join("a/b");
    std::fs::create_dir_all(&inner).unwrap();
    let abs = top.join("abs").display().to_string();
    for name in ["../escaped", "../../escaped2", abs.as_str(), "x/../../y"] {
        let sc = file(
            top,
            "sc.toml",
            &format!("kind = \"builtin\"\nname = \"straight\"\nlabel = {name:?}\n"),
        );
        let out = inner.join("out");
        for sub in ["run", "compare"] {
            let mut args = vec![sub, "--scenario", sc.to_str().unwrap()];
            if sub == "run" {
                args.extend(["--controller", "pid"]);
            } else {
                args.extend(["--controllers", "pid,mpc"]);
            }
            args.extend([
                "--perception",
                "truth",
                "--duration",
                "0.5",
                "--out",
                out.to_str().unwrap(),
            ]);
            let o = testbed(&args);
            assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        }
        let o = testbed(&[
            "--scenarios",
            sc.to_str().unwrap(),
            "--perception",
            "truth",
            "--duration",
            "0.5",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(0), "seed: {}", stderr(&o));
        let outside: Vec<PathBuf> = files_under(top)
            .into_iter()
            .filter(|p| !p.starts_with(&out) && p != &sc)
            .collect();
        assert!(
            outside.is_empty(),
            "{name}: written outside --out: {outside:?}"
        );
        let inside = files_under(&out);
        assert!(
            inside
                .iter()
                .any(|p| p.extension().is_some_and(|e| e == "csv")),
            "{inside:?}"
        );
        std::fs::remove_dir_all(&out).unwrap();
    }
    // The library's seed experiment (what Python's seed_experiment calls).
    let sc = file(
        top,
        "sc.toml",
        "kind = \"builtin\"\nname = \"straight\"\nlabel = \"../lib-escaped\"\n",
    );
    let out = inner.join("lib");
    let rep = experiment::seed_experiment(&SeedOptions {
        out_dir: out.clone(),
        scenarios: vec![sc.display().to_string()],
        sim: SimConfig {
            perception: PerceptionConfig::truth(),
            duration_s: Some(0.5),
            ..SimConfig::default()
        },
        ..SeedOptions::default()
    })
    .unwrap();
    assert!(
        rep.files.iter().all(|f| f.starts_with(&out)),
        "{:?}",
        rep.files
    );
    assert_eq!(rep.summaries[0].scenario, "../lib-escaped");
    assert!(!inner.join("lib-escaped_truth_mpc.csv").exists());
}

#[test]
fn runs_that_cannot_record_two_periods_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let wide = file(
        tmp.path(),
        "wide.toml",
        "kind = \"road\"\nwaypoints = [[0, 0], [20, 0]]\nlane_width = 100\n",
    );
    let tiny = file(
        tmp.path(),
        "tiny.toml",
        "kind = \"road\"\nwaypoints = [[0, 0], [0.001, 0]]\n",
    );
    let off_road = file(
        tmp.path(),
        "off.toml",
        "kind = \"builtin\"\nname = \"straight\"\ninitial = { e_y = 2.0 }\n",
    );
    let fast_file = file(
        tmp.path(),
        "fast.toml",
        "kind = \"builtin\"\nname = \"straight\"\nspeed = 1e9\n",
    );
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            truth_run(wide.to_str().unwrap(), &[]),
            "would stop before it starts",
        ),
        (
            truth_run(tiny.to_str().unwrap(), &[]),
            "would stop before it starts",
        ),
        (
            truth_run("straight", &["--duration", "1e-9"]),
            "control periods",
        ),
        (truth_run("straight", &["--speed", "1e9"]), "top speed"),
        (truth_run("straight", &["--speed", "1e308"]), "top speed"),
        (truth_run(fast_file.to_str().unwrap(), &[]), "top speed"),
        (truth_run(off_road.to_str().unwrap(), &[]), "left the road"),
    ];
    for (args, what) in &cases {
        fails_with(&strs(args), 1, what);
    }
    // The same rules in the library the Python bindings call.
    let sc = Scenario::builtin("straight", Scale::Tenth).unwrap();
    let cfg = SimConfig {
        perception: PerceptionConfig::truth(),
        ..SimConfig::default()
    };
    let bad = [
        SimConfig {
            end_margin_lane_widths: 1e9,
            ..cfg.clone()
        },
        SimConfig {
            duration_s: Some(1e-9),
            ..cfg.clone()
        },
        SimConfig {
            speed: Some(1e9),
            ..cfg.clone()
        },
    ];
    for c in &bad {
        assert!(matches!(
            c.validate_for(&sc),
            Err(TestbedError::InvalidConfig(_))
        ));
        assert!(sim::run(&sc, ControllerKind::Pid, c).is_err());
    }
    let off = Scenario::load(&off_road).unwrap();
    match sim::run(&off, ControllerKind::Pid, &cfg) {
        Err(TestbedError::TooFewSamples { samples, min, .. }) => {
            assert!(samples < MIN_RUN_SAMPLES);
            assert_eq!(min, MIN_RUN_SAMPLES);
        }
        other => panic!(
            "expected TooFewSamples, got {:?}",
            other.map(|r| r.completed)
        ),
    }
    // Just enough: two periods give a run with every metric finite.
    let two = SimConfig {
        duration_s: Some(2.0 / 30.0),
        ..cfg
    };
    let r = sim::run(&sc, ControllerKind::Pid, &two).unwrap();
    assert_eq!(r.series.len(), 2);
    let m = testbed::metrics::summarize(&r);
    assert!(m.rmse_lateral_m.is_finite() && m.rms_yaw_accel_radps2.is_finite());
}

#[test]
fn jobs_and_repeated_controllers_are_usage_errors() {
    let t0 = Instant::now();
    fails_with(&["--jobs", "100000", "list"], 2, "256");
    fails_with(&["--jobs", "0", "list"], 2, "256");
    assert!(t0.elapsed() < Duration::from_secs(30));
    let o = testbed(&["--jobs", "256", "list"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let dur = ["--perception", "truth", "--duration", "0.2"];
    let mut a = vec![
        "compare",
        "--scenario",
        "straight",
        "--controllers",
        "mpc,mpc",
    ];
    a.extend(dur);
    fails_with(&a, 1, "given twice");
    let mut a = vec![
        "sweep",
        "--scenarios",
        "straight",
        "--controllers",
        "pid,lqr,pid",
    ];
    a.extend(["--duration", "0.2"]);
    fails_with(&a, 1, "given twice");
    let sc = Scenario::builtin("straight", Scale::Tenth).unwrap();
    let e = experiment::compare(
        &sc,
        &[ControllerKind::Mpc, ControllerKind::Mpc],
        &SimConfig::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("given twice"), "{e}");
}

fn photo(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../data/udacity/CarND-Advanced-Lane-Lines/camera_cal")
        .join(name)
}

#[test]
fn calibration_photos_of_another_size_are_rejected_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let full = image::open(photo("calibration2.jpg")).unwrap().to_rgb8();
    assert_eq!(full.dimensions(), (1280, 720));
    let half = image::imageops::resize(&full, 640, 360, image::imageops::FilterType::Triangle);
    let small = tmp.path().join("small.png");
    half.save(&small).unwrap();
    let rotated = tmp.path().join("rotated.png");
    image::imageops::rotate90(&full).save(&rotated).unwrap();
    let p = |x: &Path| x.to_str().unwrap().to_string();
    let (f2, f3) = (p(&photo("calibration2.jpg")), p(&photo("calibration3.jpg")));
    // The case: a 640x360 photo first, 1280x720 ones after it.
    let args = ["calibrate", &p(&small), &f2, &f3];
    let o = testbed(&args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("small.png is 640x360") && e.contains("calibration2.jpg is 1280x720"),
        "{e}"
    );
    // A portrait photo among landscape ones.
    let o = testbed(&["calibrate", &f2, &p(&rotated), &f3]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("rotated.png is 720x1280"), "{e}");
}

#[test]
fn deeply_nested_files_are_refused_before_parsing() {
    // Found by `make fuzz` (scenario): 127 nested JSON arrays, inside
    // serde_json's own recursion limit, overflowed a 2 MB thread stack in a
    // debug build and aborted the process. Run on such a thread.
    use testbed::scenario::{ScenarioFile, MAX_NESTING_DEPTH};
    let h = std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(|| {
            for n in [MAX_NESTING_DEPTH + 1, 127, 100_000] {
                let (o, c) = ("[".repeat(n), "]".repeat(n));
                let json = format!("{{\"kind\": \"road\", \"waypoints\": {o}{c}}}");
                let toml = format!("kind = \"road\"\nwaypoints = {o}{c}\n");
                for e in [
                    ScenarioFile::from_json_str(&json).unwrap_err(),
                    ScenarioFile::from_toml_str(&toml).unwrap_err(),
                ] {
                    assert!(matches!(e, TestbedError::Parse { .. }), "{e}");
                    assert!(e.to_string().contains("MAX_NESTING_DEPTH"), "{e}");
                }
            }
        })
        .unwrap();
    h.join().unwrap();
    // Brackets inside strings and comments do not count.
    let deep = "[".repeat(100);
    let toml = format!("# {deep}\nkind = \"builtin\"\nname = \"straight\"\nlabel = \"{deep}\"\n");
    assert_eq!(Scenario::from_toml_str(&toml).unwrap().name, deep);
    let toml = format!("kind = \"builtin\"\nname = \"straight\"\nlabel = '''{deep}\\'''\n");
    assert!(Scenario::from_toml_str(&toml).is_ok());
    let json =
        format!("{{\"kind\": \"builtin\", \"name\": \"straight\", \"label\": \"\\\"{deep}\"}}");
    assert_eq!(
        Scenario::from_json_str(&json).unwrap().name,
        format!("\"{deep}")
    );
}
