//! The scenario-file parser (`testbed::scenario`): TOML and JSON text,
//! raw, generated from random fields, or mutated from the example files.

use proptest::collection::vec;
use proptest::option;
use proptest::prelude::*;
use testbed::perception::PerceptionConfig;
use testbed::scenario::{Scale, ScenarioFile, MAX_VERTICES};
use testbed::sim::SimConfig;

use crate::gen::{apply, edits, float_in, json_f64, toml_f64, Edit};
use crate::{check, run_target, Outcome, Report};

/// A speed: a number or a table.
#[derive(Debug, Clone)]
pub enum Speed {
    /// m/s.
    Constant(f64),
    /// `[s, v]` rows.
    Table(Vec<[f64; 2]>),
}

/// The fields of a scenario file, each optional.
#[derive(Debug, Clone)]
pub struct Fields {
    kind: &'static str,
    name: Option<String>,
    label: Option<String>,
    scale: Option<&'static str>,
    waypoints: Option<Vec<[f64; 2]>>,
    closed: Option<bool>,
    lane_width: Option<f64>,
    marking_width: Option<f64>,
    dashes: Option<[f64; 2]>,
    color: Option<&'static str>,
    center_line: Option<bool>,
    asphalt_gray: Option<i64>,
    noise_amplitude: Option<i64>,
    speed: Option<Speed>,
    duration_s: Option<f64>,
    initial: Option<[Option<f64>; 4]>,
    extra_key: bool,
}

/// One input of the target.
#[derive(Debug, Clone)]
pub enum Input {
    /// Any bytes, read as (lossy) UTF-8 and parsed as TOML and as JSON.
    Raw(Vec<u8>),
    /// Generated fields written as TOML.
    Toml(Box<Fields>),
    /// Generated fields written as JSON.
    Json(Box<Fields>),
    /// An example file (index into [`CORPUS`]) with byte edits.
    Mutated(usize, Vec<Edit>, bool),
}

/// The example files mutated by [`Input::Mutated`].
pub const CORPUS: [&str; 5] = [
    include_str!("../../testbed/scenarios/chicane.toml"),
    include_str!("../../testbed/scenarios/painted-street.toml"),
    include_str!("../../testbed/scenarios/oval.toml"),
    include_str!("../../testbed/scenarios/lane-change-offset.toml"),
    r#"{"kind": "road", "name": "j", "waypoints": [[0, 0], [5, 0.5], [10, 0]], "lane_width": 0.8,
 "dashes": [0.3, 0.3], "speed": [[0, 1.0], [5, 1.5]], "initial": {"e_y": 0.1}}"#,
];

fn name() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => proptest::sample::select(vec![
            "straight", "curve", "lane-change", "double-lane-change", "s-curve",
            "monosim-track", "custom", "../escaped", "/abs/x", "", "a\"b\\c", "Kurve ü",
        ])
        .prop_map(String::from),
        1 => "[ -~]{0,24}",
    ]
}

fn waypoints() -> BoxedStrategy<Vec<[f64; 2]>> {
    prop_oneof![
        // Roads that go somewhere (x increasing, gentle wiggles): the common case.
        4 => (vec((0.5f64..8.0, -1.0f64..1.0), 1..10)).prop_map(|steps| {
            let mut x = 0.0;
            let mut pts = vec![[0.0, 0.0]];
            for (dx, dy) in steps {
                x += dx;
                pts.push([x, dy]);
            }
            pts
        }),
        1 => vec([float_in(-30.0, 30.0), float_in(-30.0, 30.0)], 0..8),
    ]
    .boxed()
}

fn speed() -> impl Strategy<Value = Speed> {
    prop_oneof![
        3 => float_in(0.1, 5.0).prop_map(Speed::Constant),
        1 => vec([float_in(0.0, 40.0), float_in(0.1, 5.0)], 0..5).prop_map(Speed::Table),
    ]
}

fn fields() -> BoxedStrategy<Fields> {
    let geometry = (
        prop_oneof![4 => Just("road"), 2 => Just("builtin"), 1 => Just("other")],
        option::of(name()),
        option::weighted(0.2, name()),
        option::weighted(0.3, proptest::sample::select(vec!["tenth", "full", "half"])),
        option::weighted(0.9, waypoints()),
        option::of(any::<bool>()),
        option::weighted(0.5, float_in(0.3, 4.0)),
        option::weighted(0.3, float_in(0.01, 0.2)),
    )
        .boxed();
    let paint = (
        option::weighted(0.2, [float_in(0.05, 1.0), float_in(0.05, 1.0)]),
        option::weighted(
            0.2,
            proptest::sample::select(vec!["white", "yellow", "red"]),
        ),
        option::weighted(0.2, any::<bool>()),
        option::weighted(0.2, -10i64..300),
        option::weighted(0.2, -10i64..300),
    )
        .boxed();
    let motion = (
        option::weighted(0.5, speed()),
        option::weighted(0.4, float_in(0.1, 30.0)),
        option::weighted(
            0.4,
            [
                option::of(float_in(0.0, 5.0)),
                option::of(float_in(-0.5, 0.5)),
                option::of(float_in(-0.5, 0.5)),
                option::of(float_in(0.0, 5.0)),
            ],
        ),
        proptest::bool::weighted(0.05),
    )
        .boxed();
    (geometry, paint, motion)
        .prop_map(|(g, p, m)| Fields {
            kind: g.0,
            name: g.1,
            label: g.2,
            scale: g.3,
            waypoints: g.4,
            closed: g.5,
            lane_width: g.6,
            marking_width: g.7,
            dashes: p.0,
            color: p.1,
            center_line: p.2,
            asphalt_gray: p.3,
            noise_amplitude: p.4,
            speed: m.0,
            duration_s: m.1,
            initial: m.2,
            extra_key: m.3,
        })
        .boxed()
}

/// The strategy of the target's inputs.
pub fn input() -> BoxedStrategy<Input> {
    prop_oneof![
        1 => vec(any::<u8>(), 0..200).prop_map(Input::Raw).boxed(),
        4 => fields().prop_map(|f| Input::Toml(Box::new(f))).boxed(),
        2 => fields().prop_map(|f| Input::Json(Box::new(f))).boxed(),
        3 => (0..CORPUS.len(), edits(6).boxed(), any::<bool>())
            .prop_map(|(i, e, json)| Input::Mutated(i, e, json))
            .boxed(),
    ]
    .boxed()
}

/// A string literal valid in TOML basic strings and JSON (both accept the
/// escapes Rust's `{:?}` writes for printable ASCII).
fn quoted(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if (c as u32) < 0x20 => o.push_str(&format!("\\u{:04x}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// Writes `f` as TOML (`json = false`) or JSON.
pub fn render(f: &Fields, json: bool) -> String {
    let num = |v: f64| if json { json_f64(v) } else { toml_f64(v) };
    let pair = |p: &[f64; 2]| format!("[{}, {}]", num(p[0]), num(p[1]));
    let list =
        |ps: &[[f64; 2]]| format!("[{}]", ps.iter().map(pair).collect::<Vec<_>>().join(", "));
    let mut kv: Vec<(String, String)> = vec![("kind".into(), quoted(f.kind))];
    let mut put = |k: &str, v: String| kv.push((k.to_string(), v));
    if let Some(n) = &f.name {
        put("name", quoted(n));
    }
    if let Some(n) = &f.label {
        put("label", quoted(n));
    }
    if let Some(s) = f.scale {
        put("scale", quoted(s));
    }
    if let Some(w) = &f.waypoints {
        put("waypoints", list(w));
    }
    if let Some(c) = f.closed {
        put("closed", c.to_string());
    }
    if let Some(v) = f.lane_width {
        put("lane_width", num(v));
    }
    if let Some(v) = f.marking_width {
        put("marking_width", num(v));
    }
    if let Some(d) = &f.dashes {
        put("dashes", pair(d));
    }
    if let Some(c) = f.color {
        put("color", quoted(c));
    }
    if let Some(c) = f.center_line {
        put("center_line", c.to_string());
    }
    if let Some(g) = f.asphalt_gray {
        put("asphalt_gray", g.to_string());
    }
    if let Some(g) = f.noise_amplitude {
        put("noise_amplitude", g.to_string());
    }
    match &f.speed {
        Some(Speed::Constant(v)) => put("speed", num(*v)),
        Some(Speed::Table(t)) => put("speed", list(t)),
        None => {}
    }
    if let Some(d) = f.duration_s {
        put("duration_s", num(d));
    }
    if let Some(i) = &f.initial {
        let parts: Vec<String> = ["s", "e_y", "e_psi", "v"]
            .iter()
            .zip(i)
            .filter_map(|(k, v)| {
                v.map(|v| {
                    if json {
                        format!("\"{k}\": {}", num(v))
                    } else {
                        format!("{k} = {}", num(v))
                    }
                })
            })
            .collect();
        put("initial", format!("{{ {} }}", parts.join(", ")));
    }
    if f.extra_key {
        put("colour", quoted("white"));
    }
    if json {
        let body: Vec<String> = kv
            .iter()
            .map(|(k, v)| format!("{}: {v}", quoted(k)))
            .collect();
        format!("{{{}}}", body.join(", "))
    } else {
        kv.iter().map(|(k, v)| format!("{k} = {v}\n")).collect()
    }
}

/// Parses, builds and checks one text.
fn one(text: &str, json: bool, deep: bool) -> Result<Outcome, String> {
    let file = if json {
        ScenarioFile::from_json_str(text)
    } else {
        ScenarioFile::from_toml_str(text)
    };
    let Ok(file) = file else {
        return Ok(Outcome::Rejected);
    };
    let Ok(sc) = file.build(Scale::Tenth) else {
        return Ok(Outcome::Rejected);
    };
    sc.validate()
        .map_err(|e| format!("a built scenario does not validate: {e}"))?;
    check(sc.centerline.len() <= MAX_VERTICES + 1, || {
        format!("{} vertices", sc.centerline.len())
    })?;
    sc.path().map_err(|e| format!("no path: {e}"))?;
    let toml = file
        .to_toml_string()
        .map_err(|e| format!("cannot write TOML: {e}"))?;
    let back = ScenarioFile::from_toml_str(&toml).map_err(|e| format!("{e}\n{toml}"))?;
    check(back == file, || {
        format!("TOML round trip: {file:?} -> {back:?}")
    })?;
    let cfg = SimConfig {
        perception: PerceptionConfig::truth(),
        duration_s: Some(0.3),
        ..SimConfig::default()
    };
    if cfg.validate_for(&sc).is_ok() && deep {
        // A short closed-loop run: an error is fine, a panic is not.
        let _ = testbed::sim::run(&sc, testbed::controllers::ControllerKind::Pid, &cfg);
    }
    Ok(Outcome::Accepted)
}

fn case(input: Input) -> Result<Outcome, String> {
    // One input in 64 also gets a short simulation (deterministic choice).
    let deep = |s: &str| s.len() % 64 == 0;
    match input {
        Input::Raw(b) => {
            let t = String::from_utf8_lossy(&b);
            let a = one(&t, false, false)?;
            let b = one(&t, true, false)?;
            Ok(if a == Outcome::Accepted { a } else { b })
        }
        Input::Toml(f) => {
            let t = render(&f, false);
            one(&t, false, deep(&t))
        }
        Input::Json(f) => {
            let t = render(&f, true);
            one(&t, true, deep(&t))
        }
        Input::Mutated(i, e, json) => {
            let t = String::from_utf8_lossy(&apply(CORPUS[i % CORPUS.len()].as_bytes(), &e))
                .into_owned();
            let is_json = json || t.trim_start().starts_with('{');
            one(&t, is_json, deep(&t))
        }
    }
}

/// Runs the target.
pub fn run(cases: u32, seed: u64) -> Report {
    run_target("scenario", input(), cases, seed, case)
}
