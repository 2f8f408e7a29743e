//! JSON schema, CSV columns, markdown table, comparison and PNG figures.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeSet;
use std::path::Path;

use serde_json::Value;
use testbed::controllers::ControllerKind;
use testbed::experiment::{self, SeedOptions};
use testbed::metrics::{ControllerSummary, Summary, SCHEMA_VERSION};
use testbed::perception::PerceptionConfig;
use testbed::plot::{self, FIGURE_SIZE};
use testbed::record::Run;
use testbed::report::{self, CSV_COLUMNS, SUMMARY_CSV_COLUMNS};
use testbed::scenario::{Scale, Scenario};
use testbed::sim::SimConfig;

/// Keys of a summary object: the schema plus the documented additions.
const SUMMARY_KEYS: [&str; 8] = [
    "schema_version",
    "scenario",
    "perception",
    "renderer",
    "speed_mps",
    "seed",
    "noise",
    "controllers",
];

/// Keys of a controller object: the schema plus the documented additions.
const CONTROLLER_KEYS: [&str; 19] = [
    "name",
    "rmse_lateral_m",
    "max_abs_lateral_m",
    "rmse_heading_rad",
    "rms_yaw_rate_radps",
    "rms_yaw_accel_radps2",
    "steering_tv_rad",
    "rms_steer_rate_radps",
    "lane_departures",
    "completed",
    "step_time_us_p50",
    "step_time_us_p99",
    "perception_time_us_p50",
    "perception_time_us_p99",
    "duration_s",
    "samples",
    "lane_lost_periods",
    "safe_stop",
    "abort_reason",
];

/// The keys the issue requires, never to be removed or renamed.
const REQUIRED_CONTROLLER_KEYS: [&str; 12] = [
    "name",
    "rmse_lateral_m",
    "max_abs_lateral_m",
    "rmse_heading_rad",
    "rms_yaw_rate_radps",
    "rms_yaw_accel_radps2",
    "steering_tv_rad",
    "lane_departures",
    "completed",
    "step_time_us_p50",
    "step_time_us_p99",
    "perception_time_us_p50",
];

fn truth_cfg(duration: f64) -> SimConfig {
    SimConfig {
        perception: PerceptionConfig::truth(),
        duration_s: Some(duration),
        ..SimConfig::default()
    }
}

fn short_compare() -> (Vec<Run>, Summary) {
    let sc = Scenario::builtin("straight", Scale::Tenth).unwrap();
    experiment::compare(
        &sc,
        &[ControllerKind::Mpc, ControllerKind::Pid],
        &truth_cfg(2.0),
    )
    .unwrap()
}

fn keys(v: &Value) -> BTreeSet<String> {
    v.as_object().unwrap().keys().cloned().collect()
}

/// Checks one summary object against the schema; `truth` says whether
/// perception times must be null.
fn check_summary_json(v: &Value, truth: bool) {
    let want: BTreeSet<String> = SUMMARY_KEYS.iter().map(|s| s.to_string()).collect();
    assert_eq!(keys(v), want);
    assert_eq!(
        v["schema_version"].as_u64(),
        Some(u64::from(SCHEMA_VERSION))
    );
    assert!(v["scenario"].is_string());
    assert!(v["perception"].is_string());
    if truth {
        assert!(v["renderer"].is_null());
    } else {
        assert!(["reference", "fast"].contains(&v["renderer"].as_str().unwrap()));
    }
    assert!(v["speed_mps"].as_f64().unwrap() > 0.0);
    assert!(v["seed"].is_u64());
    assert!(v["noise"].is_number() || v["noise"].is_null());
    let cs = v["controllers"].as_array().unwrap();
    assert!(!cs.is_empty());
    let want: BTreeSet<String> = CONTROLLER_KEYS.iter().map(|s| s.to_string()).collect();
    for c in cs {
        assert_eq!(keys(c), want);
        for k in REQUIRED_CONTROLLER_KEYS {
            assert!(c.get(k).is_some(), "missing {k}");
        }
        assert!(c["name"].is_string());
        for k in [
            "rmse_lateral_m",
            "max_abs_lateral_m",
            "rmse_heading_rad",
            "rms_yaw_rate_radps",
            "rms_yaw_accel_radps2",
            "steering_tv_rad",
            "rms_steer_rate_radps",
            "step_time_us_p50",
            "step_time_us_p99",
            "duration_s",
        ] {
            let x = c[k]
                .as_f64()
                .unwrap_or_else(|| panic!("{k} not a number: {}", c[k]));
            assert!(x >= 0.0, "{k} = {x}");
        }
        for k in ["perception_time_us_p50", "perception_time_us_p99"] {
            if truth {
                assert!(c[k].is_null(), "{k} must be null under truth perception");
            } else {
                assert!(c[k].as_f64().unwrap() > 0.0, "{k}");
            }
        }
        assert!(c["lane_departures"].is_u64());
        assert!(c["samples"].is_u64());
        assert!(c["lane_lost_periods"].is_u64());
        assert!(c["completed"].is_boolean());
        assert!(c["abort_reason"].is_null() || c["abort_reason"].is_string());
        assert!(c["max_abs_lateral_m"].as_f64() >= c["rmse_lateral_m"].as_f64());
        assert!(c["step_time_us_p99"].as_f64() >= c["step_time_us_p50"].as_f64());
    }
}

#[test]
fn json_summary_has_the_documented_keys_and_types_and_round_trips() {
    let (runs, summary) = short_compare();
    let text = report::to_json(&summary).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    check_summary_json(&v, true);
    assert_eq!(v["scenario"], "straight");
    assert_eq!(v["perception"], "truth");
    assert_eq!(v["controllers"][0]["name"], "mpc");
    assert_eq!(v["controllers"][1]["name"], "pid");
    assert_eq!(
        v["controllers"][0]["samples"].as_u64().unwrap() as usize,
        runs[0].series.len()
    );
    // Reads back (null → NaN) and writes the same text again.
    let back: Summary = serde_json::from_str(&text).unwrap();
    assert!(back.controllers[0].perception_time_us_p50.is_nan());
    assert_eq!(report::to_json(&back).unwrap(), text);
    // The file writer writes the same JSON.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("sub/summary.json");
    report::write_json(&p, &summary).unwrap();
    let file: Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    assert_eq!(file, v);
}

#[test]
fn non_finite_numbers_are_null_in_json() {
    let (_, mut summary) = short_compare();
    summary.controllers[0].rmse_lateral_m = f64::NAN;
    summary.controllers[0].step_time_us_p99 = f64::INFINITY;
    let v: Value = serde_json::from_str(&report::to_json(&summary).unwrap()).unwrap();
    assert!(v["controllers"][0]["rmse_lateral_m"].is_null());
    assert!(v["controllers"][0]["step_time_us_p99"].is_null());
    assert!(v["controllers"][1]["rmse_lateral_m"].is_number());
}

/// Splits a CSV line without quoted fields.
fn fields(line: &str) -> Vec<&str> {
    line.split(',').collect()
}

#[test]
fn csv_has_the_time_series_columns_and_one_row_per_period() {
    let (runs, _) = short_compare();
    let run = &runs[0];
    // The header is the TimeSeries field names (as serde sees them)...
    let ts_fields: BTreeSet<String> = keys(&serde_json::to_value(&run.series).unwrap());
    let csv_set: BTreeSet<String> = CSV_COLUMNS.iter().map(|s| s.to_string()).collect();
    assert_eq!(ts_fields, csv_set);
    // ...in the declaration order.
    assert_eq!(
        CSV_COLUMNS,
        [
            "t",
            "x",
            "y",
            "yaw",
            "v",
            "steer",
            "steer_cmd",
            "yaw_rate",
            "s",
            "e_y",
            "e_psi",
            "e_y_perceived",
            "lane",
            "solve_status",
            "step_time_us",
            "perception_time_us"
        ]
    );
    let dir = tempfile::tempdir().unwrap();
    let path = report::write_csv(dir.path(), run).unwrap();
    assert_eq!(
        path.file_name().unwrap().to_str().unwrap(),
        "straight_truth_mpc.csv"
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(fields(lines.next().unwrap()), CSV_COLUMNS);
    let rows: Vec<Vec<&str>> = lines.map(fields).collect();
    assert_eq!(rows.len(), run.series.len());
    assert!(rows.len() >= 50, "2 s at 30 Hz: {} rows", rows.len());
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), CSV_COLUMNS.len());
        // numbers read back exactly
        assert_eq!(r[0].parse::<f64>().unwrap(), run.series.t[i]);
        assert_eq!(r[9].parse::<f64>().unwrap(), run.series.e_y[i]);
        assert_eq!(r[12], run.series.lane[i].as_str());
        assert_eq!(r[13], run.series.solve_status[i]);
        // truth perception: no detection time
        assert!(r[15].parse::<f64>().unwrap().is_nan());
    }
}

#[test]
fn summaries_csv_has_one_row_per_controller() {
    let (_, mut summary) = short_compare();
    summary.controllers[1].abort_reason = Some("left the road, badly \"fast\"".into());
    let text = report::summaries_csv(&[summary.clone(), summary]);
    let mut lines = text.lines();
    assert_eq!(fields(lines.next().unwrap()), SUMMARY_CSV_COLUMNS);
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 4);
    assert_eq!(fields(rows[0]).len(), SUMMARY_CSV_COLUMNS.len());
    assert!(rows[0].starts_with("straight,truth,"));
    assert!(rows[1].ends_with(",\"left the road, badly \"\"fast\"\"\""));
}

#[test]
fn markdown_table_has_a_row_per_controller_with_units() {
    let (_, summary) = short_compare();
    let md = report::markdown_table(&summary);
    let table: Vec<&str> = md.lines().filter(|l| l.starts_with('|')).collect();
    assert_eq!(table.len(), 2 + 2, "header, rule, two rows:\n{md}");
    let cells = |l: &str| l.replace("\\|", "¦").matches('|').count() - 1;
    assert_eq!(cells(table[0]), 14);
    for l in &table[1..] {
        assert_eq!(cells(l), 14, "{l}");
    }
    assert!(table[0].contains("(m)") && table[0].contains("(rad/s²)") && table[0].contains("(µs)"));
    assert!(table[2].starts_with("| mpc |"));
    assert!(table[3].starts_with("| pid |"));
    assert!(md.contains("straight"));
}

fn hand_summary(
    name: &str,
    rmse: f64,
    yaw_rate: f64,
    yaw_accel: f64,
    tv: f64,
) -> ControllerSummary {
    let (_, s) = short_compare();
    ControllerSummary {
        name: name.into(),
        rmse_lateral_m: rmse,
        rms_yaw_rate_radps: yaw_rate,
        rms_yaw_accel_radps2: yaw_accel,
        steering_tv_rad: tv,
        ..s.controllers[0].clone()
    }
}

#[test]
fn comparison_percent_and_ratios_by_hand() {
    let mpc = hand_summary("mpc", 0.7235, 0.5, 0.5, 1.0);
    let pid = hand_summary("pid", 1.0, 0.6, 2.0, 3.0);
    let c = report::comparison("straight", &mpc, &pid);
    // (1 − 0.7235) / 1 · 100 = 27.65 %
    assert!((c.rmse_lateral_reduction_pct - 27.65).abs() < 1e-9);
    assert!((c.yaw_smoothness_ratio - 4.0).abs() < 1e-12);
    assert!((c.yaw_rate_rms_ratio - 1.2).abs() < 1e-12);
    assert!((c.steering_tv_ratio - 3.0).abs() < 1e-12);
    let s = c.sentence();
    assert!(s.contains("27.65% reduction"), "{s}");
    assert!(s.contains("4.00x"), "{s}");
    // MPC worse: an increase; a zero baseline: undefined, no panic.
    let worse = report::comparison("x", &pid, &mpc);
    assert!(worse.rmse_lateral_reduction_pct < 0.0);
    assert!(worse.sentence().contains("increase"));
    // Both zero (e.g. a run with no motion): every ratio undefined.
    let zero = hand_summary("pid", 0.0, 0.0, 0.0, 0.0);
    let zero_mpc = hand_summary("mpc", 0.0, 0.0, 0.0, 0.0);
    let u = report::comparison("x", &zero_mpc, &zero);
    assert!(u.rmse_lateral_reduction_pct.is_nan() && u.yaw_smoothness_ratio.is_nan());
    assert!(u.sentence().contains("undefined"));
    let v: Value = serde_json::from_str(&report::to_json(&u).unwrap()).unwrap();
    assert!(v["rmse_lateral_reduction_pct"].is_null());
}

/// Decodes a PNG and checks its size, that it is not one colour, that the
/// caption has dark (text) pixels, and that every colour in `colors` is drawn.
fn check_png(path: &Path, colors: &[[u8; 3]]) {
    let meta = std::fs::metadata(path).unwrap();
    assert!(
        meta.len() > 1000,
        "{} is {} bytes",
        path.display(),
        meta.len()
    );
    let img = image::open(path).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), FIGURE_SIZE);
    let first = *img.get_pixel(0, 0);
    assert!(
        img.pixels().any(|p| *p != first),
        "{} is one colour",
        path.display()
    );
    let dark_in_caption = (0..img.width())
        .flat_map(|x| (0..40).map(move |y| (x, y)))
        .filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|c| *c < 80))
        .count();
    assert!(dark_in_caption > 50, "{}: no caption text", path.display());
    for c in colors {
        let n = img.pixels().filter(|p| p.0 == *c).count();
        assert!(n > 100, "{}: colour {c:?} drawn on {n} px", path.display());
    }
}

#[test]
fn figures_are_written_non_empty_with_every_controller() {
    let (runs, _) = short_compare();
    let dir = tempfile::tempdir().unwrap();
    let files = plot::write_figures(dir.path(), "straight_truth", &runs).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "straight_truth_trajectory.png",
            "straight_truth_lateral_error.png",
            "straight_truth_yaw_rate.png",
            "straight_truth_steering.png"
        ]
    );
    let mpc = plot::controller_color("mpc", 0);
    let pid = plot::controller_color("pid", 1);
    for f in &files {
        check_png(f, &[[mpc.0, mpc.1, mpc.2], [pid.0, pid.1, pid.2]]);
    }
    // No runs: an error, not a panic or an empty file.
    assert!(plot::write_figures(dir.path(), "none", &[]).is_err());
    assert!(!dir.path().join("none_trajectory.png").exists());
}

#[test]
fn seed_experiment_writes_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let opts = SeedOptions {
        out_dir: dir.path().join("out"),
        sim: truth_cfg(1.5),
        ..SeedOptions::default()
    };
    let rep = experiment::seed_experiment(&opts).unwrap();
    // Only the straight has a recovery bound, and both of its runs (1.5 s,
    // the finite-horizon bound) lie above it.
    assert_eq!(rep.bounds.len(), 1);
    let b = &rep.bounds[0];
    assert_eq!(b.scenario, "straight");
    assert!(
        b.mpc_over_bound >= 0.97 && b.pid_over_bound >= 0.97,
        "{b:?}"
    );
    assert!(b.max_pooled_reduction_pct > 0.0 && b.max_pooled_reduction_pct < 100.0);
    assert!(rep.text.contains("## What any controller can reach"));
    assert!(rep
        .text
        .trim_end()
        .lines()
        .last()
        .unwrap()
        .starts_with("Lateral RMSE change"));
    let out = &opts.out_dir;
    for sc in ["straight", "lane-change"] {
        for c in ["mpc", "pid"] {
            let csv = out.join(format!("{sc}_truth_{c}.csv"));
            assert!(std::fs::metadata(&csv).unwrap().len() > 100);
        }
        for q in ["trajectory", "lateral_error", "yaw_rate", "steering"] {
            assert!(
                std::fs::metadata(out.join(format!("{sc}_truth_{q}.png")))
                    .unwrap()
                    .len()
                    > 1000
            );
        }
    }
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let arr = v.as_array().unwrap();
    assert_eq!(arr.len(), 2);
    for s in arr {
        check_summary_json(s, true);
        assert_eq!(s["controllers"].as_array().unwrap().len(), 2);
    }
    assert_eq!(arr[0]["scenario"], "straight");
    assert_eq!(arr[1]["scenario"], "lane-change");
    let cmp: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("comparison.json")).unwrap())
            .unwrap();
    let scopes: Vec<&str> = cmp
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["scope"].as_str().unwrap())
        .collect();
    assert_eq!(scopes, ["straight", "lane-change", "all"]);
    // The pooled reduction agrees with the summaries it was pooled from.
    let all = &rep.comparisons[2];
    let m: Vec<&ControllerSummary> = rep
        .summaries
        .iter()
        .filter_map(|s| s.controller("mpc"))
        .collect();
    let p: Vec<&ControllerSummary> = rep
        .summaries
        .iter()
        .filter_map(|s| s.controller("pid"))
        .collect();
    let (pm, pp) = (experiment::pool(&m).unwrap(), experiment::pool(&p).unwrap());
    let want = (pp.rmse_lateral_m - pm.rmse_lateral_m) / pp.rmse_lateral_m * 100.0;
    assert!((all.rmse_lateral_reduction_pct - want).abs() < 1e-9);
    // The report ends with the statement.
    let last = rep.text.trim_end().lines().last().unwrap();
    assert!(
        last.starts_with("Lateral RMSE change of MPC against PID:"),
        "{last}"
    );
    assert!(
        last.contains('%') && last.contains("smoothness ratio"),
        "{last}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("report.md")).unwrap(),
        rep.text
    );
    assert_eq!(rep.files.len(), 4 + 8 + 3);
}
