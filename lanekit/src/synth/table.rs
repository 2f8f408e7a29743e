//! The ray-to-ground table: per pixel, where its ray meets the ground in
//! the vehicle frame and how large its ground footprint is. It depends only
//! on the camera and its mount, so it is built once per camera.

use nalgebra::Vector3;

use super::analytic::FOOTPRINT_CAP_M;
use super::MAX_RANGE_M;
use crate::camera::CameraModel;
use crate::geometry::CameraMount;

/// The ray meets the ground within [`MAX_RANGE_M`].
pub(super) const KIND_GROUND: u8 = 0;
/// The ray meets the ground beyond [`MAX_RANGE_M`] (featureless far ground).
pub(super) const KIND_FAR: u8 = 1;
/// The ray does not go down.
pub(super) const KIND_SKY: u8 = 2;
/// The pixel has no ray (the distortion cannot be inverted there).
pub(super) const KIND_VOID: u8 = 3;

/// One pixel of the precomputed table (vehicle frame).
#[derive(Clone, Copy, Debug)]
pub(super) struct Ray {
    /// Ground point of the pixel centre (m).
    pub(super) g: [f32; 2],
    /// d(ground)/du (x, y) then d(ground)/dv (x, y), metres per pixel.
    pub(super) j: [f32; 4],
    /// sqrt(|det J|): the side of a square with the footprint's area (m).
    pub(super) fp: f32,
    /// Singular values of J: the footprint's smallest and largest extent (m).
    pub(super) sv: [f32; 2],
    /// KIND_*.
    pub(super) kind: u8,
    /// Mip level for texture grounds.
    pub(super) lod: u8,
}

/// Singular values (smallest, largest) of the 2 × 2 matrix with columns
/// `ju`, `jv`.
fn singular_values(ju: [f64; 2], jv: [f64; 2]) -> [f64; 2] {
    let s = ju[0] * ju[0] + ju[1] * ju[1] + jv[0] * jv[0] + jv[1] * jv[1];
    let det = ju[0] * jv[1] - ju[1] * jv[0];
    let disc = (s * s - 4.0 * det * det).max(0.0).sqrt();
    [
        ((s - disc) / 2.0).max(0.0).sqrt(),
        ((s + disc) / 2.0).sqrt(),
    ]
}

enum Hit {
    Ground([f64; 2], f64),
    Sky,
    Void,
}

/// Builds the table: one [`CameraModel::unproject`] per pixel centre and
/// per pixel corner; the footprint Jacobian from the four corners.
pub(super) fn build_table(cam: &CameraModel, mount: &CameraMount) -> Vec<Ray> {
    let (r, t) = mount.camera_to_vehicle();
    let hit = |u: f64, v: f64| -> Hit {
        let Ok(ray) = cam.unproject([u, v]) else {
            return Hit::Void;
        };
        let d = r * Vector3::new(ray[0], ray[1], ray[2]);
        if !(d.x.is_finite() && d.y.is_finite() && d.z.is_finite()) {
            return Hit::Void;
        }
        if d.z >= -1e-12 {
            return Hit::Sky;
        }
        let lam = -t.z / d.z;
        let gx = t.x + lam * d.x;
        let gy = t.y + lam * d.y;
        Hit::Ground([gx, gy], lam * (d.x * d.x + d.y * d.y).sqrt())
    };
    let w = cam.intrinsics.width as usize;
    let h = cam.intrinsics.height as usize;
    // Pixel corners (u - 0.5, v - 0.5), (w + 1) x (h + 1).
    let mut corners: Vec<Option<[f64; 2]>> = Vec::with_capacity((w + 1) * (h + 1));
    for cv in 0..=h {
        for cu in 0..=w {
            corners.push(match hit(cu as f64 - 0.5, cv as f64 - 0.5) {
                Hit::Ground(g, range) if range <= MAX_RANGE_M * 4.0 => Some(g),
                _ => None,
            });
        }
    }
    let big = FOOTPRINT_CAP_M * 4.0;
    let mut table = Vec::with_capacity(w * h);
    for v in 0..h {
        for u in 0..w {
            let (g, kind) = match hit(u as f64, v as f64) {
                Hit::Ground(g, range) if range <= MAX_RANGE_M => (g, KIND_GROUND),
                Hit::Ground(g, _) => (g, KIND_FAR),
                Hit::Sky => ([0.0, 0.0], KIND_SKY),
                Hit::Void => ([0.0, 0.0], KIND_VOID),
            };
            let c00 = corners[v * (w + 1) + u];
            let c10 = corners[v * (w + 1) + u + 1];
            let c01 = corners[(v + 1) * (w + 1) + u];
            let c11 = corners[(v + 1) * (w + 1) + u + 1];
            let (j, fp, sv) = match (c00, c10, c01, c11) {
                (Some(a), Some(b), Some(c), Some(d)) if kind == KIND_GROUND => {
                    let ju = [
                        (b[0] + d[0] - a[0] - c[0]) / 2.0,
                        (b[1] + d[1] - a[1] - c[1]) / 2.0,
                    ];
                    let jv = [
                        (c[0] + d[0] - a[0] - b[0]) / 2.0,
                        (c[1] + d[1] - a[1] - b[1]) / 2.0,
                    ];
                    let det = (ju[0] * jv[1] - ju[1] * jv[0]).abs().sqrt();
                    ([ju[0], ju[1], jv[0], jv[1]], det, singular_values(ju, jv))
                }
                _ => ([big, 0.0, 0.0, big], big, [big, big]),
            };
            table.push(Ray {
                g: [g[0] as f32, g[1] as f32],
                j: [j[0] as f32, j[1] as f32, j[2] as f32, j[3] as f32],
                fp: fp as f32,
                sv: sv.map(|v| v as f32),
                kind,
                lod: 0,
            });
        }
    }
    table
}
