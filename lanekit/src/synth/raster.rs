//! The world raster of the fast renderer: the procedural world's paint and
//! light rasterised once, in world coordinates, into a sparse mip pyramid.
//!
//! - Level 0 has square texels of `t0` metres (chosen per camera from the
//!   smallest ground footprint of its pixels, see [`texel_for_footprint`],
//!   and doubled until the road fits the memory budget); level `l` has
//!   texels of `t0 · 2^l`, each the box average of four level `l − 1` texels.
//! - Each level is cut into tiles of [`TILE`] × [`TILE`] texels stored with a
//!   one-texel apron (the first row and column of the right / lower
//!   neighbours), so a bilinear lookup never leaves its tile. Only tiles with
//!   paint or a shadow edge hold data: a two-level directory maps a tile to a
//!   [`Group`] (its paint tile per colour, its light tile or constant light).
//!   Tiles without paint and light 1 are group 0 ("plain asphalt").
//! - Paint: per colour, the coverage (0..255) of each level-0 texel by the
//!   markings, the exact box filter of the texel from the same analytic
//!   stripe model as the reference renderer ([`super::analytic::Seg::coverage`],
//!   the maximum over overlapping segments), times the wear mask at the
//!   texel centre.
//! - Light: the product of the shadows' factors, anti-aliased over each
//!   level-0 texel by 4 × 4 supersampling near polygon edges; tiles away from
//!   edges hold one constant.
//! - Asphalt: the noise pattern is periodic ([`ASPHALT_PERIOD_M`]), so it is
//!   one small mip-mapped raster shared by every camera ([`AsphaltNoise`]),
//!   shifted per seed.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use super::analytic::{
    lattice, sagitta, Poly, ProcWorld, Seg, ASPHALT_PERIOD_M, LATTICE_N, NOISE_CELLS, NOISE_WEIGHTS,
};
use super::MarkingColor;

/// log2 of the tile side.
pub(super) const TILE_SHIFT: u32 = 4;
/// Tile side in texels.
pub(super) const TILE: usize = 1 << TILE_SHIFT;
/// Stored tile side (with the apron).
pub(super) const TS: usize = TILE + 1;
/// Texels of a stored tile.
pub(super) const TILE_LEN: usize = TS * TS;
const BLOCK_SHIFT: u32 = 4;
const BLOCK: usize = 1 << BLOCK_SHIFT;
const NCOL: usize = MarkingColor::COUNT;
/// The group of a plain tile beside one with paint or light, where a
/// pixel's footprint may reach over the border (the taps need checking).
pub(super) const NEAR: u32 = 1;
/// Tag of a uniform directory block / a constant light tile.
const TAG: u32 = 1 << 31;
/// Budget of level-0 tiles (paint tiles per colour plus shadow-edge tiles);
/// the texel is doubled until the estimate fits (about 19 MB of paint).
const MAX_TILES: f64 = 65_536.0;
/// Most pyramid levels.
const MAX_LEVELS: usize = 20;
/// Most texels of the asphalt noise raster's side (`ASPHALT_PERIOD_M` / 4096 = 2.5 mm).
pub(super) const ASPHALT_MAX_LOG2: u32 = 12;

/// A map from tile coordinates in `[0, ntx) × [0, nty)` to `u32` (0 =
/// nothing): blocks of BLOCK × BLOCK tiles allocated on first write; a block
/// whose entries are all equal may be stored as `TAG | value` in `top`.
#[derive(Clone, Debug)]
pub(super) struct SparseGrid {
    ntx: usize,
    nty: usize,
    nbx: usize,
    top: Vec<u32>,
    blocks: Vec<u32>,
}

impl SparseGrid {
    fn new(ntx: usize, nty: usize) -> Self {
        let nbx = ntx.div_ceil(BLOCK).max(1);
        let nby = nty.div_ceil(BLOCK).max(1);
        Self {
            ntx,
            nty,
            nbx,
            top: vec![0; nbx * nby],
            blocks: Vec::new(),
        }
    }

    /// The entry of tile (tx, ty); 0 outside the grid.
    #[inline]
    pub(super) fn get(&self, tx: i64, ty: i64) -> u32 {
        if tx < 0 || ty < 0 || tx as usize >= self.ntx || ty as usize >= self.nty {
            return 0;
        }
        let (tx, ty) = (tx as usize, ty as usize);
        let t = self.top[(ty >> BLOCK_SHIFT) * self.nbx + (tx >> BLOCK_SHIFT)];
        if t & TAG != 0 {
            return t & !TAG;
        }
        if t == 0 {
            return 0;
        }
        let i = ((ty & (BLOCK - 1)) << BLOCK_SHIFT) | (tx & (BLOCK - 1));
        self.blocks[(t as usize - 1) * BLOCK * BLOCK + i]
    }

    fn set(&mut self, tx: usize, ty: usize, v: u32) {
        let b = (ty >> BLOCK_SHIFT) * self.nbx + (tx >> BLOCK_SHIFT);
        if self.top[b] == 0 {
            self.blocks.resize(self.blocks.len() + BLOCK * BLOCK, 0);
            self.top[b] = (self.blocks.len() / (BLOCK * BLOCK)) as u32;
        }
        let i = ((ty & (BLOCK - 1)) << BLOCK_SHIFT) | (tx & (BLOCK - 1));
        self.blocks[(self.top[b] as usize - 1) * BLOCK * BLOCK + i] = v;
    }

    /// The tiles of the next coarser level (half the resolution) that
    /// cover this grid's tiles, sorted, each once.
    fn parent_keys(&self) -> Vec<(usize, usize)> {
        let mut parents: Vec<(usize, usize)> = self
            .keys()
            .into_iter()
            .map(|(x, y)| (x / 2, y / 2))
            .collect();
        parents.sort_unstable();
        parents.dedup();
        parents
    }

    /// Coordinates of the non-zero entries (blocks must not be compressed).
    fn keys(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for (b, &t) in self.top.iter().enumerate() {
            if t == 0 {
                continue;
            }
            let (bx, by) = ((b % self.nbx) * BLOCK, (b / self.nbx) * BLOCK);
            let blk = &self.blocks[(t as usize - 1) * BLOCK * BLOCK..t as usize * BLOCK * BLOCK];
            for (i, &v) in blk.iter().enumerate() {
                if v != 0 {
                    out.push((bx + (i & (BLOCK - 1)), by + (i >> BLOCK_SHIFT)));
                }
            }
        }
        out
    }

    /// Stores blocks whose entries are all equal as a tag in `top` and drops them.
    fn compress(&mut self) {
        let mut blocks = Vec::with_capacity(self.blocks.len());
        for t in self.top.iter_mut() {
            if *t == 0 {
                continue;
            }
            let blk = &self.blocks[(*t as usize - 1) * BLOCK * BLOCK..*t as usize * BLOCK * BLOCK];
            if blk.iter().all(|&v| v == blk[0]) {
                *t = if blk[0] == 0 { 0 } else { TAG | blk[0] };
            } else {
                blocks.extend_from_slice(blk);
                *t = (blocks.len() / (BLOCK * BLOCK)) as u32;
            }
        }
        self.blocks = blocks;
    }
}

/// What a tile of a level holds: per colour its paint tile (index + 1 into
/// [`WorldRaster::paint`], 0 = none) and its light (index + 1 into
/// [`WorldRaster::light`], or 0 with the constant `light_const`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Group {
    pub(super) paint: [u32; NCOL],
    pub(super) light: u32,
    pub(super) light_const: f32,
    /// Bit `8 cy + cx` set where the texels `[2cx, 2cx + 2] × [2cy, 2cy + 2]`
    /// (what a bilinear lookup in cell (cx, cy) reads) hold paint or a light
    /// other than `plain_light`.
    pub(super) occ: u64,
    /// The light where `occ` is clear.
    pub(super) plain_light: f32,
}

impl Group {
    const PLAIN: Group = Group {
        paint: [0; NCOL],
        light: 0,
        light_const: 1.0,
        occ: 0,
        plain_light: 1.0,
    };

    /// `occ` and `plain_light` from the tiles' data.
    fn occupancy(&mut self, paint: &[[u8; TILE_LEN]], light: &[[f32; TILE_LEN]]) {
        let mut occ = 0u64;
        for cy in 0..8 {
            for cx in 0..8 {
                let cell = |f: &dyn Fn(usize) -> bool| {
                    (2 * cy..=2 * cy + 2).any(|j| (2 * cx..=2 * cx + 2).any(|i| f(j * TS + i)))
                };
                let painted = self
                    .paint
                    .iter()
                    .filter(|&&r| r != 0)
                    .any(|&r| cell(&|k| paint[r as usize - 1][k] != 0));
                let lit = self.light != 0 && cell(&|k| light[self.light as usize - 1][k] != 1.0);
                if painted || lit {
                    occ |= 1 << (8 * cy + cx);
                }
            }
        }
        self.occ = occ;
        self.plain_light = if self.light != 0 {
            1.0
        } else {
            self.light_const
        };
    }

    fn key(&self) -> ([u32; NCOL], u32, u32) {
        (self.paint, self.light, self.light_const.to_bits())
    }
}

/// The rasterised paint and light of a procedural world.
#[derive(Debug)]
pub(super) struct WorldRaster {
    /// Level-0 texel side (m).
    pub(super) t0: f64,
    /// World point (m) of the corner of texel (0, 0) at every level.
    pub(super) origin: [f64; 2],
    /// Per level: tile → group index.
    pub(super) levels: Vec<SparseGrid>,
    /// Group 0 is [`Group::PLAIN`].
    pub(super) groups: Vec<Group>,
    /// Paint coverage tiles (0..255).
    pub(super) paint: Vec<[u8; TILE_LEN]>,
    /// Light factor tiles.
    pub(super) light: Vec<[f32; TILE_LEN]>,
}

/// Level-0 texel (m) for a camera whose smallest ground footprint extent is
/// `min_footprint_m`: twice that (a texel of about two pixels where the
/// camera looks closest), rounded to `ASPHALT_PERIOD_M / 2^n` so the
/// asphalt raster's texel is a power-of-two multiple of it, within
/// [0.3 mm, 0.16 m].
pub(super) fn texel_for_footprint(min_footprint_m: f64) -> f64 {
    let want = (3.0 * min_footprint_m).clamp(3e-4, 0.16);
    let n = (ASPHALT_PERIOD_M / want).log2().round().clamp(6.0, 15.0);
    ASPHALT_PERIOD_M / n.exp2()
}

/// Per-level planes while building.
struct Planes {
    paint: [SparseGrid; NCOL],
    light: SparseGrid,
}

struct Builder {
    t0: f64,
    origin: [f64; 2],
    paint: Vec<[u8; TILE_LEN]>,
    light: Vec<[f32; TILE_LEN]>,
    consts: Vec<f32>,
}

/// Reach of a segment's stripe (lateral, m) and its extension beyond the ends
/// (m), for texels of side `t`.
fn seg_reach(s: &Seg, t: f64) -> (f64, f64) {
    (s.half_w + t + sagitta(s), s.half_w + t)
}

/// Estimated level-0 tiles of a world at texel `t0`.
fn tile_estimate(world: &ProcWorld, t0: f64) -> f64 {
    let tile = TILE as f64 * t0;
    let paint: f64 = world
        .segs
        .iter()
        .map(|s| {
            let (r, e) = seg_reach(s, t0);
            (s.len + 2.0 * e + tile) * (2.0 * r + tile) / (tile * tile)
        })
        .sum();
    let edges: f64 = world
        .shadows
        .iter()
        .flat_map(|p| ring(&p.pts))
        .map(|(a, b)| 3.0 * (super::dist(a, b) / tile + 1.0))
        .sum();
    paint + edges
}

/// The edges of a closed polygon.
fn ring(pts: &[[f64; 2]]) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
    (0..pts.len()).map(move |i| (pts[i], pts[(i + 1) % pts.len()]))
}

impl WorldRaster {
    /// Rasterises `world` with level-0 texels of `t0` metres (doubled while
    /// the world would need more than the tile budget).
    pub(super) fn build(world: &ProcWorld, t0: f64) -> Self {
        let mut t0 = t0;
        while tile_estimate(world, t0) > MAX_TILES && t0 < 0.5 {
            t0 *= 2.0;
        }
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut grow = |p: [f64; 2], r: f64| {
            lo = [lo[0].min(p[0] - r), lo[1].min(p[1] - r)];
            hi = [hi[0].max(p[0] + r), hi[1].max(p[1] + r)];
        };
        for s in &world.segs {
            let (r, e) = seg_reach(s, t0);
            let b = [s.a[0] + s.dir[0] * s.len, s.a[1] + s.dir[1] * s.len];
            grow(s.a, r + e);
            grow(b, r + e);
        }
        for p in &world.shadows {
            grow([p.bbox[0], p.bbox[1]], t0);
            grow([p.bbox[2], p.bbox[3]], t0);
        }
        let tile = TILE as f64 * t0;
        if !(lo[0].is_finite() && hi[0].is_finite()) {
            lo = [0.0; 2];
            hi = [tile; 2];
        }
        // One tile of margin; the origin on the texel grid of the top level.
        let origin = [lo[0] - tile, lo[1] - tile];
        let ntx = ((hi[0] - origin[0]) / tile).ceil() as usize + 1;
        let nty = ((hi[1] - origin[1]) / tile).ceil() as usize + 1;
        let mut b = Builder {
            t0,
            origin,
            paint: Vec::new(),
            light: Vec::new(),
            consts: Vec::new(),
        };
        let mut planes = vec![b.level0(world, ntx, nty)];
        while planes.len() < MAX_LEVELS {
            let prev = &planes[planes.len() - 1];
            if prev.light.ntx <= 1 && prev.light.nty <= 1 {
                break;
            }
            let next = b.reduce(prev);
            planes.push(next);
        }
        for p in planes.iter_mut() {
            b.complete_aprons(p);
        }
        // Group 1: plain, beside a tile that is not (see `NEAR`).
        let mut groups = vec![Group::PLAIN, Group::PLAIN];
        let mut index: HashMap<([u32; NCOL], u32, u32), u32> = HashMap::new();
        index.insert(Group::PLAIN.key(), 0);
        let levels = planes
            .iter()
            .map(|p| {
                let mut dir = SparseGrid::new(p.light.ntx, p.light.nty);
                let mut keys: Vec<(usize, usize)> = p
                    .paint
                    .iter()
                    .chain([&p.light])
                    .flat_map(SparseGrid::keys)
                    .collect();
                keys.sort_unstable();
                keys.dedup();
                for (tx, ty) in keys {
                    let (txi, tyi) = (tx as i64, ty as i64);
                    let lr = p.light.get(txi, tyi);
                    let mut g = Group {
                        paint: std::array::from_fn(|k| p.paint[k].get(txi, tyi)),
                        light: if lr & TAG == 0 { lr } else { 0 },
                        light_const: if lr & TAG != 0 {
                            b.consts[(lr & !TAG) as usize]
                        } else {
                            1.0
                        },
                        ..Group::PLAIN
                    };
                    let n = groups.len() as u32;
                    let gi = *index.entry(g.key()).or_insert_with(|| {
                        g.occupancy(&b.paint, &b.light);
                        groups.push(g);
                        n
                    });
                    if gi != 0 {
                        dir.set(tx, ty, gi);
                    }
                }
                for (tx, ty) in dir.keys() {
                    for dy in -1..=1 {
                        for dx in -1..=1 {
                            let (nx, ny) = (tx as i64 + dx, ty as i64 + dy);
                            let inside = nx >= 0
                                && ny >= 0
                                && (nx as usize) < dir.ntx
                                && (ny as usize) < dir.nty;
                            if inside && dir.get(nx, ny) == 0 {
                                dir.set(nx as usize, ny as usize, NEAR);
                            }
                        }
                    }
                }
                dir.compress();
                dir
            })
            .collect();
        Self {
            t0,
            origin,
            levels,
            groups,
            paint: b.paint,
            light: b.light,
        }
    }

    /// Number of levels.
    pub(super) fn level_count(&self) -> usize {
        self.levels.len()
    }
}

impl Builder {
    fn texel_centre(&self, t: f64, tx: usize, ty: usize, i: usize, j: usize) -> [f64; 2] {
        [
            self.origin[0] + ((tx * TILE + i) as f64 + 0.5) * t,
            self.origin[1] + ((ty * TILE + j) as f64 + 0.5) * t,
        ]
    }

    /// The paint tile of colour `c` at (tx, ty), allocated if new.
    fn paint_tile(&mut self, grid: &mut SparseGrid, tx: usize, ty: usize) -> usize {
        match grid.get(tx as i64, ty as i64) {
            0 => {
                self.paint.push([0; TILE_LEN]);
                grid.set(tx, ty, self.paint.len() as u32);
                self.paint.len() - 1
            }
            r => r as usize - 1,
        }
    }

    fn level0(&mut self, world: &ProcWorld, ntx: usize, nty: usize) -> Planes {
        let mut paint: [SparseGrid; NCOL] = std::array::from_fn(|_| SparseGrid::new(ntx, nty));
        let t = self.t0;
        let tile = TILE as f64 * t;
        let ju = [t, 0.0];
        let jv = [0.0, t];
        for s in &world.segs {
            let (r, e) = seg_reach(s, t);
            let b = [s.a[0] + s.dir[0] * s.len, s.a[1] + s.dir[1] * s.len];
            let x0 = s.a[0].min(b[0]) - r - e;
            let x1 = s.a[0].max(b[0]) + r + e;
            let y0 = s.a[1].min(b[1]) - r - e;
            let y1 = s.a[1].max(b[1]) + r + e;
            let tr =
                |v: f64, o: f64, n: usize| (((v - o) / tile).floor().max(0.0) as usize).min(n - 1);
            let grid = &mut paint[s.color as usize];
            for ty in tr(y0, self.origin[1], nty)..=tr(y1, self.origin[1], nty) {
                for tx in tr(x0, self.origin[0], ntx)..=tr(x1, self.origin[0], ntx) {
                    // Skip tiles the stripe cannot reach.
                    let centre = [
                        self.origin[0] + (tx as f64 + 0.5) * tile,
                        self.origin[1] + (ty as f64 + 0.5) * tile,
                    ];
                    let d = [centre[0] - s.a[0], centre[1] - s.a[1]];
                    let a = d[0] * s.dir[0] + d[1] * s.dir[1];
                    let lat = (s.dir[0] * d[1] - s.dir[1] * d[0]).abs();
                    let half_diag = tile * std::f64::consts::FRAC_1_SQRT_2;
                    let along_out = (-e - a).max(a - s.len - e).max(0.0);
                    let lat_out = (lat - r - sagitta(s)).max(0.0);
                    if along_out.hypot(lat_out) > half_diag {
                        continue;
                    }
                    let mut vals = [0u8; TILE * TILE];
                    let mut any = false;
                    for j in 0..TILE {
                        for i in 0..TILE {
                            let p = self.texel_centre(t, tx, ty, i, j);
                            let cov = s.coverage(p, ju, jv);
                            if cov > 0.0 {
                                vals[j * TILE + i] = (cov.min(1.0) * 255.0 + 0.5) as u8;
                                any = true;
                            }
                        }
                    }
                    if any {
                        let k = self.paint_tile(grid, tx, ty);
                        let dst = &mut self.paint[k];
                        for j in 0..TILE {
                            for i in 0..TILE {
                                let v = vals[j * TILE + i];
                                if v > dst[j * TS + i] {
                                    dst[j * TS + i] = v;
                                }
                            }
                        }
                    }
                }
            }
        }
        if !world.wear.is_empty() {
            for grid in &paint {
                for (tx, ty) in grid.keys() {
                    let k = grid.get(tx as i64, ty as i64) as usize - 1;
                    for j in 0..TILE {
                        for i in 0..TILE {
                            let v = self.paint[k][j * TS + i];
                            if v > 0 {
                                let p = self.texel_centre(t, tx, ty, i, j);
                                let m = world.wear_mask(p[0], p[1]);
                                self.paint[k][j * TS + i] = (f64::from(v) * m + 0.5) as u8;
                            }
                        }
                    }
                }
            }
        }
        let mut light = SparseGrid::new(ntx, nty);
        for poly in &world.shadows {
            self.rasterise_shadow(&mut light, poly);
        }
        Planes { paint, light }
    }

    /// Multiplies the light of tile (tx, ty) by `f` everywhere (`Const`) or
    /// by the texel factors `tex`.
    fn mul_light(
        &mut self,
        grid: &mut SparseGrid,
        tx: usize,
        ty: usize,
        f: Option<f32>,
        tex: &[f32],
    ) {
        let r = grid.get(tx as i64, ty as i64);
        let current: Option<f32> = if r == 0 {
            Some(1.0)
        } else if r & TAG != 0 {
            Some(self.consts[(r & !TAG) as usize])
        } else {
            None
        };
        match (current, f) {
            (Some(a), Some(b)) => {
                self.consts.push(a * b);
                grid.set(tx, ty, TAG | (self.consts.len() as u32 - 1));
            }
            (Some(a), None) => {
                let mut d = [a; TILE_LEN];
                for j in 0..TILE {
                    for i in 0..TILE {
                        d[j * TS + i] = a * tex[j * TILE + i];
                    }
                }
                self.light.push(d);
                grid.set(tx, ty, self.light.len() as u32);
            }
            (None, f) => {
                let d = &mut self.light[r as usize - 1];
                for j in 0..TILE {
                    for i in 0..TILE {
                        d[j * TS + i] *= f.unwrap_or(tex[j * TILE + i]);
                    }
                }
            }
        }
    }

    fn rasterise_shadow(&mut self, grid: &mut SparseGrid, poly: &Poly) {
        let t = self.t0;
        let tile = TILE as f64 * t;
        let (ntx, nty) = (grid.ntx, grid.nty);
        let tcoord = |v: f64, o: f64| ((v - o) / tile).floor();
        // Tiles crossed by an edge (sampled every texel along it, with the
        // neighbours of samples within a texel of a tile border).
        let mut edge_tiles: Vec<(usize, usize)> = Vec::new();
        for (a, b) in ring(&poly.pts) {
            let n = (super::dist(a, b) / t).ceil().max(1.0) as usize;
            for k in 0..=n {
                let f = k as f64 / n as f64;
                let p = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
                for dy in [-t, 0.0, t] {
                    for dx in [-t, 0.0, t] {
                        let (fx, fy) = (
                            tcoord(p[0] + dx, self.origin[0]),
                            tcoord(p[1] + dy, self.origin[1]),
                        );
                        if fx >= 0.0 && fy >= 0.0 && (fx as usize) < ntx && (fy as usize) < nty {
                            edge_tiles.push((fx as usize, fy as usize));
                        }
                    }
                }
            }
        }
        edge_tiles.sort_unstable();
        edge_tiles.dedup();
        let factor = poly.value;
        let mut tex = [1.0f32; TILE * TILE];
        for &(tx, ty) in &edge_tiles {
            for j in 0..TILE {
                for i in 0..TILE {
                    let c = self.texel_centre(t, tx, ty, i, j);
                    let mut inside = 0u32;
                    for sy in 0..4 {
                        for sx in 0..4 {
                            let p = [
                                c[0] + (f64::from(sx) - 1.5) * t / 4.0,
                                c[1] + (f64::from(sy) - 1.5) * t / 4.0,
                            ];
                            inside += u32::from(poly.contains(p[0], p[1]));
                        }
                    }
                    let cov = inside as f32 / 16.0;
                    tex[j * TILE + i] = 1.0 - cov * (1.0 - factor);
                }
            }
            self.mul_light(grid, tx, ty, None, &tex);
        }
        // Tiles away from the edges: inside or outside as their centre.
        let ty0 = tcoord(poly.bbox[1], self.origin[1]).max(0.0) as usize;
        let ty1 = (tcoord(poly.bbox[3], self.origin[1]).max(0.0) as usize).min(nty - 1);
        let mut xs: Vec<f64> = Vec::new();
        for ty in ty0..=ty1 {
            let yc = self.origin[1] + (ty as f64 + 0.5) * tile;
            xs.clear();
            for (a, b) in ring(&poly.pts) {
                if (a[1] > yc) != (b[1] > yc) {
                    xs.push(a[0] + (yc - a[1]) / (b[1] - a[1]) * (b[0] - a[0]));
                }
            }
            xs.sort_by(f64::total_cmp);
            for span in xs.chunks_exact(2) {
                let c0 = (((span[0] - self.origin[0]) / tile - 0.5).ceil().max(0.0)) as usize;
                let c1 = ((span[1] - self.origin[0]) / tile - 0.5).floor();
                if c1 < 0.0 {
                    continue;
                }
                for tx in c0..=(c1 as usize).min(ntx - 1) {
                    if edge_tiles.binary_search(&(tx, ty)).is_err() {
                        self.mul_light(grid, tx, ty, Some(factor), &tex);
                    }
                }
            }
        }
    }

    /// Level `l + 1` from level `l`: 2 × 2 box averages.
    fn reduce(&mut self, prev: &Planes) -> Planes {
        let (ntx, nty) = (prev.light.ntx.div_ceil(2), prev.light.nty.div_ceil(2));
        let mut paint: [SparseGrid; NCOL] = std::array::from_fn(|_| SparseGrid::new(ntx, nty));
        for (k, grid) in prev.paint.iter().enumerate() {
            for (px, py) in grid.parent_keys() {
                let mut d = [0u8; TILE_LEN];
                for j in 0..TILE {
                    for i in 0..TILE {
                        let mut sum = 0u32;
                        for (di, dj) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                            let (ci, cj) = (2 * i + di, 2 * j + dj);
                            let (cx, cy) = (2 * px + ci / TILE, 2 * py + cj / TILE);
                            let r = grid.get(cx as i64, cy as i64);
                            if r != 0 {
                                let t = &self.paint[r as usize - 1];
                                sum += u32::from(t[(cj % TILE) * TS + ci % TILE]);
                            }
                        }
                        d[j * TS + i] = ((sum + 2) / 4) as u8;
                    }
                }
                self.paint.push(d);
                paint[k].set(px, py, self.paint.len() as u32);
            }
        }
        let mut light = SparseGrid::new(ntx, nty);
        for (px, py) in prev.light.parent_keys() {
            let child = |b: &Builder, cx: usize, cy: usize| -> Result<f32, usize> {
                let r = prev.light.get(cx as i64, cy as i64);
                if r == 0 {
                    Ok(1.0)
                } else if r & TAG != 0 {
                    Ok(b.consts[(r & !TAG) as usize])
                } else {
                    Err(r as usize - 1)
                }
            };
            let kids: Vec<Result<f32, usize>> = [(0, 0), (1, 0), (0, 1), (1, 1)]
                .iter()
                .map(|&(dx, dy)| child(self, 2 * px + dx, 2 * py + dy))
                .collect();
            if let Ok(c0) = kids[0] {
                if kids.iter().all(|k| *k == Ok(c0)) {
                    if c0 != 1.0 {
                        self.consts.push(c0);
                        light.set(px, py, TAG | (self.consts.len() as u32 - 1));
                    }
                    continue;
                }
            }
            let mut d = [1.0f32; TILE_LEN];
            for j in 0..TILE {
                for i in 0..TILE {
                    let mut sum = 0.0;
                    for (di, dj) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let (ci, cj) = (2 * i + di, 2 * j + dj);
                        let kid = kids[(cj / TILE) * 2 + ci / TILE];
                        sum += match kid {
                            Ok(c) => c,
                            Err(t) => self.light[t][(cj % TILE) * TS + ci % TILE],
                        };
                    }
                    d[j * TS + i] = sum / 4.0;
                }
            }
            self.light.push(d);
            light.set(px, py, self.light.len() as u32);
        }
        Planes { paint, light }
    }

    /// Fills every data tile's apron (row and column TILE) from its right,
    /// lower and lower-right neighbours, after giving a data tile to every
    /// left / upper neighbour that a bilinear lookup near this tile's first
    /// row or column would need.
    fn complete_aprons(&mut self, p: &mut Planes) {
        for grid in p.paint.iter_mut() {
            for (tx, ty) in grid.keys() {
                for (dx, dy) in [(1, 0), (0, 1), (1, 1)] {
                    if tx >= dx && ty >= dy && grid.get((tx - dx) as i64, (ty - dy) as i64) == 0 {
                        self.paint_tile(grid, tx - dx, ty - dy);
                    }
                }
            }
            for (tx, ty) in grid.keys() {
                let k = grid.get(tx as i64, ty as i64) as usize - 1;
                let nb = |dx: usize, dy: usize| grid.get((tx + dx) as i64, (ty + dy) as i64);
                let (right, down, diag) = (nb(1, 0), nb(0, 1), nb(1, 1));
                for j in 0..TILE {
                    self.paint[k][j * TS + TILE] = match right {
                        0 => 0,
                        r => self.paint[r as usize - 1][j * TS],
                    };
                }
                for i in 0..TILE {
                    self.paint[k][TILE * TS + i] = match down {
                        0 => 0,
                        r => self.paint[r as usize - 1][i],
                    };
                }
                self.paint[k][TILE * TS + TILE] = match diag {
                    0 => 0,
                    r => self.paint[r as usize - 1][0],
                };
            }
        }
        let grid = &mut p.light;
        let keys = grid.keys();
        for &(tx, ty) in &keys {
            if grid.get(tx as i64, ty as i64) & TAG != 0 {
                continue;
            }
            for (dx, dy) in [(1, 0), (0, 1), (1, 1)] {
                if tx < dx || ty < dy {
                    continue;
                }
                let r = grid.get((tx - dx) as i64, (ty - dy) as i64);
                if r == 0 || r & TAG != 0 {
                    let c = if r == 0 {
                        1.0
                    } else {
                        self.consts[(r & !TAG) as usize]
                    };
                    self.light.push([c; TILE_LEN]);
                    grid.set(tx - dx, ty - dy, self.light.len() as u32);
                }
            }
        }
        for (tx, ty) in grid.keys() {
            let r = grid.get(tx as i64, ty as i64);
            if r & TAG != 0 {
                continue;
            }
            let k = r as usize - 1;
            let value = |b: &Builder, dx: usize, dy: usize, idx: usize| -> f32 {
                match grid.get((tx + dx) as i64, (ty + dy) as i64) {
                    0 => 1.0,
                    r if r & TAG != 0 => b.consts[(r & !TAG) as usize],
                    r => b.light[r as usize - 1][idx],
                }
            };
            for j in 0..TILE {
                self.light[k][j * TS + TILE] = value(self, 1, 0, j * TS);
            }
            for i in 0..TILE {
                self.light[k][TILE * TS + i] = value(self, 0, 1, i);
            }
            self.light[k][TILE * TS + TILE] = value(self, 1, 1, 0);
        }
    }
}

/// The fast renderer's asphalt noise (two octaves of value noise over
/// [`super::analytic::lattice`] with [`NOISE_CELLS`] cells per period,
/// weighted, in [-1, 1] × 127) baked over one period into a square raster of
/// `2^log2` texels a side with its mip levels; the same for every camera
/// and seed (seeds shift it), so it is built once per size and process.
#[derive(Debug)]
pub(super) struct AsphaltNoise {
    /// log2 of the level-0 side.
    pub(super) log2: u32,
    /// Per level: offset into `data` (the side is `2^(log2 − level)`).
    pub(super) offsets: Vec<usize>,
    pub(super) data: Vec<i8>,
}

impl AsphaltNoise {
    /// The shared raster with texels of `ASPHALT_PERIOD_M / 2^log2` metres
    /// (`log2` clamped to [0, 11]).
    pub(super) fn shared(log2: u32) -> Arc<AsphaltNoise> {
        static CACHE: OnceLock<Mutex<Vec<Arc<AsphaltNoise>>>> = OnceLock::new();
        let log2 = log2.min(ASPHALT_MAX_LOG2);
        let cache = CACHE.get_or_init(|| Mutex::new(Vec::new()));
        let mut guard = match cache.lock() {
            Ok(g) => g,
            Err(poisoned) => poisoned.into_inner(),
        };
        if let Some(a) = guard.iter().find(|a| a.log2 == log2) {
            return Arc::clone(a);
        }
        let a = Arc::new(Self::bake(log2));
        guard.push(Arc::clone(&a));
        a
    }

    fn bake(log2: u32) -> Self {
        let n = 1usize << log2;
        let mut acc = vec![0.0f32; n * n];
        for k in 0..2 {
            // The octave's value noise at the texel centres, row by row: per
            // column its lattice cell and smoothstep weight.
            let cells = NOISE_CELLS[k];
            let per = cells as f64 / n as f64;
            let cell_w = |i: usize| {
                let f = (i as f64 + 0.5) * per;
                let c = f.floor();
                let w = (f - c) as f32;
                (c as usize % cells, w * w * (3.0 - 2.0 * w))
            };
            let cols: Vec<(usize, f32)> = (0..n).map(cell_w).collect();
            let lat = lattice();
            let (sxo, syo) = ((k * 101) & (LATTICE_N - 1), (k * 101 * 7) & (LATTICE_N - 1));
            let at = |x: usize, y: usize| {
                lat[((y + syo) & (LATTICE_N - 1)) * LATTICE_N + ((x + sxo) & (LATTICE_N - 1))]
            };
            for (j, row) in acc.chunks_exact_mut(n).enumerate() {
                let (y0, sy) = cell_w(j);
                let y1 = (y0 + 1) % cells;
                for (o, &(x0, sx)) in row.iter_mut().zip(&cols) {
                    let x1 = (x0 + 1) % cells;
                    let top = at(x0, y0) + (at(x1, y0) - at(x0, y0)) * sx;
                    let bot = at(x0, y1) + (at(x1, y1) - at(x0, y1)) * sx;
                    *o += NOISE_WEIGHTS[k] * (top + (bot - top) * sy);
                }
            }
        }
        let mut data: Vec<i8> = Vec::with_capacity(n * n * 4 / 3 + 1);
        data.extend(
            acc.iter()
                .map(|v| (v * 127.0).round().clamp(-127.0, 127.0) as i8),
        );
        let mut offsets = vec![0];
        let mut side = n;
        while side > 1 {
            let off = offsets[offsets.len() - 1];
            let half = side / 2;
            for j in 0..half {
                for i in 0..half {
                    let at = |x: usize, y: usize| i32::from(data[off + y * side + x]);
                    let s = at(2 * i, 2 * j)
                        + at(2 * i + 1, 2 * j)
                        + at(2 * i, 2 * j + 1)
                        + at(2 * i + 1, 2 * j + 1);
                    data.push(((s + 2).div_euclid(4)) as i8);
                }
            }
            offsets.push(off + side * side);
            side = half;
        }
        // Every level in blocks of 64 × 64 texels (4 KiB, one page): an image
        // row crossing the raster touches a few pages, not one per texel row.
        let mut tiled = vec![0i8; data.len()];
        for (l, &off) in offsets.iter().enumerate() {
            let lg = log2 as usize - l;
            for y in 0..1usize << lg {
                for x in 0..1usize << lg {
                    tiled[off + texel_index(x, y, lg)] = data[off + (y << lg) + x];
                }
            }
        }
        Self {
            log2,
            offsets,
            data: tiled,
        }
    }
}

/// Offset of texel (x, y) in a square level of side `2^lg` stored in blocks
/// of 64 × 64 texels (row-major blocks, row-major inside; one block below 64).
#[inline]
pub(super) fn texel_index(x: usize, y: usize, lg: usize) -> usize {
    if lg > 6 {
        ((((y >> 6) << (lg - 6)) | (x >> 6)) << 12) | ((y & 63) << 6) | (x & 63)
    } else {
        (y << lg) | x
    }
}
