//! The ROS `camera_info` YAML reader (`lanekit::camera::CameraInfo::from_yaml`).

use lanekit::camera::{CameraInfo, CameraIntrinsics, CameraModel, Distortion};
use proptest::collection::vec;
use proptest::prelude::*;

use crate::gen::{apply, edits, float, float_in, Edit};
use crate::{check, run_target, Outcome, Report};

/// The fields of a generated camera_info file.
#[derive(Debug, Clone)]
pub struct Fields {
    width: String,
    height: String,
    name: Option<String>,
    k: Vec<f64>,
    k_rows: String,
    k_cols: String,
    model: Option<String>,
    d: Option<Vec<f64>>,
    rect: Option<Vec<f64>>,
    proj: Option<Vec<f64>>,
    block_lists: bool,
    crlf: bool,
    comments: bool,
    document_markers: bool,
}

/// One input of the target.
#[derive(Debug, Clone)]
pub enum Input {
    /// Any bytes (lossy UTF-8).
    Raw(Vec<u8>),
    /// Generated fields.
    Fields(Box<Fields>),
    /// A valid file with byte edits (camera index, edits).
    Mutated(u8, Vec<Edit>),
}

fn int_text() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => (1u32..2000).prop_map(|v| v.to_string()),
        1 => proptest::sample::select(vec![
            "0", "-1", "4294967295", "4294967296", "16384", "16385", "1e3", "abc", "", "'640'",
            "18446744073709551616", "3.0",
        ])
        .prop_map(String::from),
        1 => any::<u64>().prop_map(|v| v.to_string()),
    ]
}

fn k_matrix() -> impl Strategy<Value = Vec<f64>> {
    prop_oneof![
        6 => (float_in(100.0, 1500.0), float_in(-1.0, 1.0), float_in(0.0, 1000.0),
              float_in(100.0, 1500.0), float_in(0.0, 800.0))
            .prop_map(|(fx, s, cx, fy, cy)| vec![fx, s, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]),
        1 => vec(float(1e3), 0..12),
    ]
}

fn fields() -> impl Strategy<Value = Fields> {
    (
        (int_text(), int_text(), proptest::option::of("[ -~]{0,12}")),
        (k_matrix(), int_text(), int_text()),
        (
            proptest::option::of(proptest::sample::select(vec![
                "plumb_bob",
                "rational_polynomial",
                "equidistant",
                "",
            ])),
            proptest::option::of(vec(float_in(-0.5, 0.5), 0..9)),
            proptest::option::weighted(0.3, vec(float(2.0), 0..12)),
            proptest::option::weighted(0.3, vec(float(1e3), 0..14)),
        ),
        (any::<bool>(), any::<bool>(), any::<bool>(), any::<bool>()),
    )
        .prop_map(|(a, b, c, d)| Fields {
            width: a.0,
            height: a.1,
            name: a.2,
            k: b.0,
            k_rows: if b.1.len() % 3 == 0 { "3".into() } else { b.1 },
            k_cols: if b.2.len() % 3 == 0 { "3".into() } else { b.2 },
            model: c.0.map(String::from),
            d: c.1,
            rect: c.2,
            proj: c.3,
            block_lists: d.0,
            crlf: d.1,
            comments: d.2,
            document_markers: d.3,
        })
}

/// The strategy of the target's inputs.
pub fn input() -> impl Strategy<Value = Input> {
    prop_oneof![
        1 => vec(any::<u8>(), 0..300).prop_map(Input::Raw),
        4 => fields().prop_map(|f| Input::Fields(Box::new(f))),
        3 => (any::<u8>(), edits(6)).prop_map(|(c, e)| Input::Mutated(c, e)),
    ]
}

fn num(v: f64) -> String {
    if v.is_nan() {
        ".nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { ".inf" } else { "-.inf" }.into()
    } else {
        format!("{v:?}")
    }
}

fn matrix(f: &Fields, key: &str, rows: &str, cols: &str, data: &[f64]) -> String {
    let mut s = format!("{key}:\n  rows: {rows}\n  cols: {cols}\n");
    if f.block_lists {
        s.push_str("  data:\n");
        for v in data {
            s.push_str(&format!("  - {}\n", num(*v)));
        }
    } else {
        let items: Vec<String> = data.iter().map(|v| num(*v)).collect();
        s.push_str(&format!("  data: [{}]\n", items.join(", ")));
    }
    s
}

/// Writes `f` as camera_info YAML.
pub fn render(f: &Fields) -> String {
    let mut s = String::new();
    if f.document_markers {
        s.push_str("---\n");
    }
    if f.comments {
        s.push_str("# generated # camera\n");
    }
    s.push_str(&format!(
        "image_width: {}\nimage_height: {}\n",
        f.width, f.height
    ));
    if let Some(n) = &f.name {
        s.push_str(&format!("camera_name: \"{}\"\n", n.replace('"', "'")));
    }
    s.push_str(&matrix(f, "camera_matrix", &f.k_rows, &f.k_cols, &f.k));
    if let Some(m) = &f.model {
        s.push_str(&format!("distortion_model: {m}\n"));
    }
    if let Some(d) = &f.d {
        s.push_str(&matrix(
            f,
            "distortion_coefficients",
            "1",
            &d.len().to_string(),
            d,
        ));
    }
    if let Some(r) = &f.rect {
        s.push_str(&matrix(f, "rectification_matrix", "3", "3", r));
    }
    if let Some(p) = &f.proj {
        s.push_str(&matrix(f, "projection_matrix", "3", "4", p));
    }
    if f.document_markers {
        s.push_str("...\n");
    }
    if f.crlf {
        s = s.replace('\n', "\r\n");
    }
    s
}

/// Valid files to mutate: a pinhole, a distorted (Udacity-like) camera and
/// a skewed one, with plain and quoted names.
fn corpus(i: u8) -> String {
    let k = |fx, skew, cx, fy, cy, width, height| CameraIntrinsics {
        fx,
        fy,
        cx,
        cy,
        skew,
        width,
        height,
    };
    let cam = match i % 3 {
        0 => CameraModel::new(
            k(400.0, 0.0, 320.0, 400.0, 240.0, 640, 480),
            Distortion::default(),
        ),
        1 => CameraModel::new(
            k(1156.9, 0.0, 665.9, 1152.1, 388.1, 1280, 720),
            Distortion::from_array([-0.2376, -0.0854, -0.0008, 0.0001, 0.1057]),
        ),
        _ => CameraModel::new(
            k(500.0, 1.5, 300.5, 498.0, 201.25, 600, 400),
            Distortion::default(),
        ),
    };
    match cam {
        Ok(c) => c.to_camera_info_yaml(if i % 2 == 0 { "cam" } else { "a: 'b' # c" }),
        Err(e) => format!("# {e}"),
    }
}

fn case(input: Input) -> Result<Outcome, String> {
    let text = match input {
        Input::Raw(b) => String::from_utf8_lossy(&b).into_owned(),
        Input::Fields(f) => render(&f),
        Input::Mutated(i, e) => {
            String::from_utf8_lossy(&apply(corpus(i).as_bytes(), &e)).into_owned()
        }
    };
    let Ok(info) = CameraInfo::from_yaml(&text) else {
        return Ok(Outcome::Rejected);
    };
    info.camera
        .validate()
        .map_err(|e| format!("a parsed camera does not validate: {e}\n{text}"))?;
    let again = info.to_yaml();
    let back = CameraInfo::from_yaml(&again).map_err(|e| format!("{e}\n{again}"))?;
    let same = back.camera == info.camera
        && back.camera_name == info.camera_name
        && back.distortion_model == info.distortion_model
        && back
            .rectification
            .iter()
            .zip(&info.rectification)
            .all(|(a, b)| a.to_bits() == b.to_bits())
        && back
            .projection
            .iter()
            .zip(&info.projection)
            .all(|(a, b)| a.to_bits() == b.to_bits());
    check(same, || {
        format!("round trip changed {info:?} into {back:?}")
    })?;
    Ok(Outcome::Accepted)
}

/// Runs the target.
pub fn run(cases: u32, seed: u64) -> Report {
    run_target("camera-yaml", input(), cases, seed, case)
}
