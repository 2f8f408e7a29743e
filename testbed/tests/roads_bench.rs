//! The generated-road bench: its summary against the per-road rows it
//! summarises (percentiles recomputed here), determinism across thread
//! counts and input orders, the JSON schema, and closed-loop runs on a
//! self-crossing track.
#![allow(clippy::unwrap_used)]

use testbed::controllers::ControllerKind;
use testbed::perception::PerceptionConfig;
use testbed::roads::bench::{bench_roads, bench_run_on, bench_runs, summarize, BenchConfig};
use testbed::roads::{generate, RoadGenConfig, RoadKind};
use testbed::scenario::Scale;
use testbed::sim::{self, SimConfig};

fn small(scale: Scale) -> BenchConfig {
    BenchConfig {
        controllers: vec![ControllerKind::Pid, ControllerKind::Lqr],
        sim: SimConfig {
            perception: PerceptionConfig::truth(),
            duration_s: Some(6.0),
            ..SimConfig::default()
        },
        ..BenchConfig::new(scale, 40, 4)
    }
}

/// numpy's default (linear) percentile, written out again.
fn pct(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let r = p / 100.0 * (v.len() - 1) as f64;
    let (lo, hi) = (r.floor() as usize, r.ceil() as usize);
    v[lo] + (r - lo as f64) * (v[hi] - v[lo])
}

#[test]
fn the_summary_is_the_statistics_of_its_rows() {
    let s = bench_roads(&small(Scale::Tenth)).unwrap();
    assert_eq!(s.count, 4);
    assert_eq!(s.seed, 40);
    assert_eq!(
        s.roads.iter().map(|r| r.seed).collect::<Vec<_>>(),
        [40, 41, 42, 43]
    );
    assert_eq!(
        s.controllers
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>(),
        ["pid", "lqr"]
    );
    for (i, c) in s.controllers.iter().enumerate() {
        let rows: Vec<_> = s.roads.iter().map(|r| &r.results[i]).collect();
        assert!(rows.iter().all(|r| r.controller == c.name));
        let done: Vec<_> = rows.iter().filter(|r| r.completed).collect();
        assert_eq!(c.runs, 4);
        assert_eq!(c.completed, done.len());
        assert_eq!(c.completion_rate, done.len() as f64 / 4.0);
        assert_eq!(
            c.lane_departures,
            rows.iter().map(|r| r.lane_departures).sum::<usize>()
        );
        let e: Vec<f64> = done.iter().map(|r| r.rmse_lateral_m).collect();
        let y: Vec<f64> = done.iter().map(|r| r.rms_yaw_accel_radps2).collect();
        assert_eq!(c.rmse_lateral_m.median, pct(e.clone(), 50.0));
        assert_eq!(c.rmse_lateral_m.p95, pct(e.clone(), 95.0));
        assert_eq!(
            c.rmse_lateral_m.max,
            e.iter().copied().fold(f64::MIN, f64::max)
        );
        assert_eq!(c.rms_yaw_accel_radps2.median, pct(y.clone(), 50.0));
        assert_eq!(c.rms_yaw_accel_radps2.p95, pct(y, 95.0));
    }
    // The rows are the runs of the roads the generator draws for the seeds.
    for r in &s.roads {
        let g = generate(r.seed, &RoadGenConfig::new(Scale::Tenth)).unwrap();
        assert_eq!(r.road, g.scenario.name);
        assert_eq!(r.kind, g.kind);
        assert_eq!(r.closed, g.scenario.closed);
    }
}

#[test]
fn results_do_not_depend_on_threads_or_order() {
    let cfg = small(Scale::Full);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| bench_runs(&cfg).unwrap());
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| bench_runs(&cfg).unwrap());
    assert_eq!(one, two);
    let mut shuffled = one.clone();
    shuffled.reverse();
    shuffled.swap(0, 3);
    assert_eq!(summarize(&shuffled).unwrap(), summarize(&one).unwrap());
    // Through JSON (what a distributed map ships) nothing changes either.
    let text = serde_json::to_string(&one).unwrap();
    let back: Vec<testbed::roads::bench::BenchRun> = serde_json::from_str(&text).unwrap();
    assert_eq!(summarize(&back).unwrap(), summarize(&one).unwrap());
    // A run given twice is refused, as are mixed scales.
    let mut twice = one.clone();
    twice.push(one[0].clone());
    assert!(summarize(&twice).is_err());
    let mut mixed = one.clone();
    mixed[0].scale = Scale::Tenth;
    assert!(summarize(&mixed).is_err());
    assert!(summarize(&[]).is_err());
}

#[test]
fn the_json_summary_has_the_documented_keys() {
    let s = bench_roads(&BenchConfig {
        count: 2,
        ..small(Scale::Tenth)
    })
    .unwrap();
    let v = serde_json::to_value(&s).unwrap();
    let keys = |x: &serde_json::Value| -> Vec<String> {
        let mut k: Vec<String> = x.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    };
    assert_eq!(
        keys(&v),
        [
            "controllers",
            "count",
            "perception",
            "roads",
            "scale",
            "schema_version",
            "seed"
        ]
    );
    assert_eq!(v["schema_version"], 1);
    assert_eq!(v["scale"], "tenth");
    assert_eq!(v["perception"], "truth");
    assert_eq!(
        keys(&v["controllers"][0]),
        [
            "completed",
            "completion_rate",
            "failed_seeds",
            "lane_departures",
            "name",
            "rms_yaw_accel_radps2",
            "rmse_lateral_m",
            "runs"
        ]
    );
    assert_eq!(
        keys(&v["controllers"][0]["rmse_lateral_m"]),
        ["max", "mean", "median", "p95"]
    );
    assert_eq!(
        keys(&v["roads"][0]),
        [
            "closed",
            "features",
            "kind",
            "length_m",
            "min_radius_m",
            "results",
            "road",
            "seed",
            "speed_kind",
            "v_max_mps"
        ]
    );
    assert_eq!(
        keys(&v["roads"][0]["results"][0]),
        [
            "abort_reason",
            "completed",
            "controller",
            "lane_departures",
            "max_abs_lateral_m",
            "rms_yaw_accel_radps2",
            "rmse_lateral_m"
        ]
    );
}

#[test]
fn bad_bench_configs_are_errors() {
    for cfg in [
        BenchConfig {
            count: 0,
            ..small(Scale::Tenth)
        },
        BenchConfig {
            controllers: vec![],
            ..small(Scale::Tenth)
        },
        BenchConfig {
            controllers: vec![ControllerKind::Pid, ControllerKind::Pid],
            ..small(Scale::Tenth)
        },
        BenchConfig {
            seed: u64::MAX,
            ..small(Scale::Tenth)
        },
    ] {
        assert!(bench_roads(&cfg).is_err());
    }
}

#[test]
fn a_figure_eight_lap_stays_on_its_branch_through_the_crossing() {
    // Every controller laps a self-crossing track with exact perception:
    // the simulator's and the controllers' projections take hints, so the
    // recorded arc length runs on monotonically through the crossing.
    let g = generate(
        3,
        &RoadGenConfig {
            kind: Some(RoadKind::FigureEight),
            ..RoadGenConfig::new(Scale::Tenth)
        },
    )
    .unwrap();
    let sc = &g.scenario;
    let cfg = SimConfig {
        perception: PerceptionConfig::truth(),
        ..SimConfig::default()
    };
    let lap = sc.path().unwrap().length();
    for kind in ControllerKind::ALL {
        let r = sim::run(sc, kind, &cfg).unwrap();
        assert!(r.completed, "{kind}: {:?}", r.abort_reason);
        let s = &r.series.s;
        let t = &r.series.t;
        for i in 1..s.len() {
            let mut ds = s[i] - s[i - 1];
            if ds < -0.5 * lap {
                ds += lap; // the lap's wrap
            }
            let step = r.series.v[i - 1] * (t[i] - t[i - 1]);
            assert!(
                ds > 0.0 && ds < 2.0 * step + 1e-3,
                "{kind}: s jumps by {ds} m at t = {}",
                t[i]
            );
        }
        // Nearly one lap was driven (the duration is one lap).
        let driven: f64 = (1..s.len())
            .map(|i| (s[i] - s[i - 1]).rem_euclid(lap))
            .sum();
        assert!(driven > 0.9 * lap, "{kind}: {driven} of {lap} m");
        let worst = r.series.e_y.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        assert!(
            worst < 0.25 * sc.road.lane_width,
            "{kind}: |e_y| up to {worst}"
        );
    }
}

#[test]
fn a_road_runs_with_the_knobs_tuned_for_its_scale() {
    let road = generate(40, &RoadGenConfig::new(Scale::Full)).unwrap();
    let sim = small(Scale::Full).sim;
    for kind in [ControllerKind::Pid, ControllerKind::Lqr] {
        let (full, tenth) = (
            kind.tuned_knobs(Scale::Full),
            kind.tuned_knobs(Scale::Tenth),
        );
        assert_ne!(full, tenth, "{kind}");
        let rmse = |knobs| {
            bench_run_on(&road, kind, knobs, &sim)
                .unwrap()
                .rmse_lateral_m
        };
        let tuned = rmse(None);
        assert!(tuned.is_finite(), "{kind}");
        assert_eq!(tuned, rmse(Some(full)), "{kind}");
        assert_ne!(tuned, rmse(Some(tenth)), "{kind}");
    }
}
