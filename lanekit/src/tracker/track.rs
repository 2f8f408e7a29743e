//! The per-frame tracker: acquisition by the sliding-window detector,
//! tracking by the lane filter, and the estimate.
//!
//! Each frame:
//! 1. while a lane is tracked, the filter predicts it to this frame
//!    ([`LaneFilter::predict`]); if the offset or heading standard deviation
//!    then exceeds the lost bound, the track ends;
//! 2. **tracking**: each predicted line's rows are collected in a band of
//!    `3σ` of its predicted position (at least
//!    [`FilterConfig::gate_floor_px`](super::FilterConfig::gate_floor_px), at most [`FilterConfig::gate_max_px`](super::FilterConfig::gate_max_px),
//!    plus half a painted line, and never wider than a quarter of the lane
//!    width plus half a painted line: [`MAX_BAND_LANE_WIDTHS`]), so a line is the left or right one by the
//!    prediction, whatever side of the image it is on; each line must pass
//!    the plausibility checks (rows, span, roughness, clutter) and the χ²
//!    gate; the accepted lines update the filter; none accepted: the
//!    estimate is the prediction (status [`LaneStatus::Predicted`]);
//! 3. **search anew**: after [`REACQUIRE_FRAMES`] consecutive tracked
//!    frames in which some line passed the row checks but none was
//!    accepted (a filter sure of a wrong curvature gates out the very lines
//!    that would correct it), the lane is acquired anew in the frame as in
//!    step 4; a lane found replaces the track, otherwise the track goes on;
//! 4. **acquisition** (no track): the per-frame detector
//!    ([`LaneTracker`], sliding windows and the concentric arc fit, a lone
//!    line's side by the image half) proposes a lane; its lines' rows are
//!    collected in a band of `search_margin_px`, checked for plausibility
//!    (and for coverage: [`MIN_ACQUISITION_COVERAGE`] a line, or
//!    [`MIN_PAIR_LINE_COVERAGE`] each of a pair) and fitted by the iterated
//!    update from a wide prior; the track starts when a line passes and the
//!    covariance is within the lost bound. A lane that passes with a
//!    covariance beyond the bound (a short dash of each line) is kept
//!    **tentative** for up to [`TENTATIVE_FRAMES`] frames: predicted by the
//!    odometry and updated as a track (step 2), reported `Lost`, and it
//!    starts the track once its covariance is within the bound.
//!
//! The status is `Ok` when both lines updated the filter this frame,
//! `OneSide` with one, `Predicted` with none while tracked, `Lost` without
//! a track. Noise never passes the plausibility checks (a painted line has
//! smooth row centroids and an empty band around it).

#![allow(clippy::needless_range_loop)] // the two lines are indexed 0/1 in parallel arrays

use image::GrayImage;

use super::clothoid::{
    Clothoid, LaneState, StateMatrix, StateVector, CURVATURE, CURVATURE_RATE, HEADING, OFFSET,
    WIDTH,
};
use super::measure::{collect_line, crossing_rows, Collect, LineRows};
use super::{chi2_999, Information, LaneFilter, Motion, RowInfo};
use crate::search::{
    LaneEstimate, LaneStatus, LaneTracker, MetricMap, Poly, PolyFitter, SearchMethod,
    SlidingResult, TrackerConfig, WindowConfig,
};
use crate::LaneError;

/// Fewest hits per row between a line's first and last hit for a lane to
/// be acquired (a dashed line's duty cycle is above it, scattered blobs
/// are below).
const MIN_ACQUISITION_FILL: f64 = 0.2;

/// Shortest run of consecutive rows along x counted as painted (lane
/// widths: 8 cm at 1:10, 0.37 m on a 3.7 m lane).
const MIN_SEGMENT_LANE_WIDTHS: f64 = 0.1;

/// Least fraction of a line's inlier rows in runs of at least
/// [`MIN_SEGMENT_LANE_WIDTHS`]: solid lines and dashes are long runs,
/// scattered noise blobs short ones.
const MIN_SEGMENT_FRACTION: f64 = 0.5;

/// Run length (lane widths) of a line acquired alone ([`Tracker::strong_single_line`]).
const SINGLE_SEGMENT_LANE_WIDTHS: f64 = 0.15;

/// Least fraction of the rows in view a lone line must cover (shadows may
/// cut half of it).
const SINGLE_COVERAGE: f64 = 0.35;

/// Fraction of a lone line's inlier rows in runs of [`SINGLE_SEGMENT_LANE_WIDTHS`].
const SINGLE_SEGMENT_FRACTION: f64 = 0.6;

/// Least median contrast of a line's rows against their flanks in the
/// blurred threshold channel (grey levels).
const MIN_CONTRAST: f64 = 50.0;

/// Least median relative contrast ([`super::measure::RowHit::relative_contrast`])
/// that passes a line whose absolute contrast is below [`MIN_CONTRAST`]:
/// 0.6 is those 50 grey levels over the synthetic presets' grey-80 asphalt,
/// so a shadow that darkens paint and asphalt alike keeps the line.
const MIN_RELATIVE_CONTRAST: f64 = 0.6;

/// Least fraction of the rows a line crosses in the search region that
/// must be inliers for a lane to be acquired (a 25 %-duty dashed line
/// passes, scattered salt-and-pepper blobs do not).
const MIN_ACQUISITION_COVERAGE: f64 = 0.2;

/// Least coverage (as [`MIN_ACQUISITION_COVERAGE`]) of each line of a pair
/// acquired together whose coverages add up to twice
/// [`MIN_ACQUISITION_COVERAGE`]: with sparse dashes on both sides (a 0.3 m
/// dash every 2.2 m at 1:10, 14 % duty) one dash of each line may be in
/// view, and neither line alone reaches the single bound, while the two,
/// parallel at a lane width, are a lane.
const MIN_PAIR_LINE_COVERAGE: f64 = 0.1;

/// Largest half width of a tracked line's search band beyond half a painted
/// line, in lane widths. A marking farther than a quarter lane from the
/// predicted line is nearer the lane's middle than the line: a painted
/// centre line half a lane away, the next lane's line, the other side of a
/// loop. In a wider band such a marking was taken for the line in the rows
/// where the line itself has a gap (between dashes, worn paint), or counted
/// as clutter against a good line, whenever the band grew wide (far ahead,
/// where the curvature-rate uncertainty of a possible bend entry makes the
/// prediction's `3σ` large).
const MAX_BAND_LANE_WIDTHS: f64 = 0.25;

/// Consecutive tracked frames in which every plausible line (a painted
/// line by the row checks) fails the χ² gates before the lane is searched
/// anew in the frame, as at acquisition; a lane found there replaces the
/// track, otherwise the track goes on (and the search is tried again next
/// frame). A filter can become sure of a wrong curvature (after a hairpin,
/// a curvature off by 0.02 1/m with a small standard deviation); the gates
/// then reject the very lines that would correct it, frame after frame,
/// and the lane is predicted into the roadside.
const REACQUIRE_FRAMES: usize = 3;

/// Frames a tentative lane is kept while it is not confirmed: a lane
/// acquired with every check passed but a covariance beyond the lost bound
/// (short dashes give a line's position, not its direction) is predicted
/// with the odometry and updated as a track, and starts the track once its
/// covariance is within the bound. Until then the estimate is `Lost`.
const TENTATIVE_FRAMES: usize = 10;

/// Gauss–Newton iterations of one update (at most).
const UPDATE_ITERATIONS: usize = 4;

/// The lane tracker: the per-frame detector for acquisition and the lane
/// filter for tracking (see the [module docs](crate::tracker)). Owns every buffer:
/// no allocation per frame once they have grown.
#[derive(Debug, Clone)]
pub struct Tracker {
    cfg: TrackerConfig,
    degree: usize,
    detector: LaneTracker,
    filter: Option<LaneFilter>,
    curve: Clothoid,
    rows: [LineRows; 2],
    pixels: [Vec<[u32; 2]>; 2],
    accepted: [bool; 2],
    method: SearchMethod,
    estimate: LaneEstimate,
    footprint: Vec<f64>,
    infos: [Information; 2],
    transition: bool,
    scratch: Vec<f64>,
    valid: Option<GrayImage>,
    /// Per bird's-eye row: a crossing's ([`measure::crossing_rows`]), and its scratch.
    crossing: Vec<bool>,
    crossing_used: Vec<bool>,
    /// Consecutive tracked frames whose plausible lines the gates all
    /// rejected ([`REACQUIRE_FRAMES`]).
    gated_frames: usize,
    /// A lane acquired but not yet within the lost bound, and the frames
    /// it has waited ([`TENTATIVE_FRAMES`]).
    tentative: Option<(LaneFilter, usize)>,
}

/// `+1` for the left line, `−1` for the right one.
const SIDES: [f64; 2] = [1.0, -1.0];

/// What one measurement of the lines did to the filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Measured {
    /// A line was accepted and updated the filter.
    Updated,
    /// Some line passed the row checks (a painted line), but none was
    /// accepted: gated out, or its update failed the width or state checks.
    Rejected,
    /// No line passed the row checks.
    NoLine,
}

/// Frame-level inputs.
struct Frame<'a> {
    collect: Collect<'a>,
    x_lo: f64,
    x_hi: f64,
}

impl Tracker {
    /// A tracker fitting display polynomials of `degree` (1..=3). Errors on
    /// an invalid configuration.
    pub fn new(
        cfg: TrackerConfig,
        windows: WindowConfig,
        degree: usize,
    ) -> Result<Self, LaneError> {
        let detector = LaneTracker::new(cfg, windows, degree)?;
        Ok(Self {
            cfg,
            degree,
            detector,
            filter: None,
            curve: Clothoid::default(),
            rows: [LineRows::default(), LineRows::default()],
            pixels: [Vec::new(), Vec::new()],
            accepted: [false; 2],
            method: SearchMethod::SlidingWindows,
            estimate: LaneEstimate::lost(cfg.reference_x, cfg.lane_width_nominal),
            footprint: Vec::new(),
            infos: [Information::default(); 2],
            transition: false,
            scratch: Vec::new(),
            valid: None,
            crossing: Vec::new(),
            crossing_used: Vec::new(),
            gated_frames: 0,
            tentative: None,
        })
    }

    /// Sets the lateral ground footprint of one camera pixel per bird's-eye
    /// row (m; empty = unknown): the row noise adds
    /// [`FilterConfig::row_noise_px`](super::FilterConfig::row_noise_px) of it, so far rows, resampled from
    /// fewer camera pixels, weigh less.
    pub fn set_camera_footprint(&mut self, per_row_m: Vec<f64>) {
        self.footprint = per_row_m;
    }

    /// Sets where the bird's-eye image sees the camera frame (non-zero;
    /// e.g. [`crate::pipeline::LanePipeline::valid_mask`]): a line's
    /// coverage counts only the rows where it is in view.
    pub fn set_valid_mask(&mut self, valid: GrayImage) {
        self.valid = Some(valid);
    }

    /// Forgets the track.
    pub fn reset(&mut self) {
        self.filter = None;
        self.gated_frames = 0;
        self.tentative = None;
        self.detector.reset();
        self.accepted = [false; 2];
        self.method = SearchMethod::SlidingWindows;
        for r in &mut self.rows {
            r.clear();
        }
        for p in &mut self.pixels {
            p.clear();
        }
        self.estimate = LaneEstimate::lost(self.cfg.reference_x, self.cfg.lane_width_nominal);
    }

    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// The last estimate.
    pub fn estimate(&self) -> &LaneEstimate {
        &self.estimate
    }

    /// The lane filter while a lane is tracked.
    pub fn filter(&self) -> Option<&LaneFilter> {
        self.filter.as_ref()
    }

    /// The per-frame detector (sliding windows; used for acquisition).
    pub fn detector(&self) -> &LaneTracker {
        &self.detector
    }

    /// The detector's last sliding-window result (stale while tracking).
    pub fn sliding(&self) -> &SlidingResult {
        self.detector.sliding()
    }

    /// How the last frame's lines were searched: around the prediction
    /// (tracking) or by sliding windows (acquisition).
    pub fn method(&self) -> SearchMethod {
        self.method
    }

    /// The pixels `[u, v]` of the left and right lines' kept runs in the last
    /// frame (with the filter disabled: the detector's pixels).
    pub fn line_pixels(&self) -> (&[[u32; 2]], &[[u32; 2]]) {
        if !self.cfg.filter.enabled {
            return self.detector.line_pixels();
        }
        (&self.pixels[0], &self.pixels[1])
    }

    /// The rows of the left (`0`) and right (`1`) lines in the last frame.
    pub fn line_rows(&self) -> &[LineRows; 2] {
        &self.rows
    }

    /// Whether the last frame's update chose the curvature-transition
    /// hypothesis over the smooth one ([`FilterConfig::transition_curvature_std`](super::FilterConfig::transition_curvature_std)).
    pub fn transition(&self) -> bool {
        self.transition
    }

    /// Which lines updated the filter in the last frame (left, right).
    pub fn lines_measured(&self) -> [bool; 2] {
        self.accepted
    }

    /// Processes one binary bird's-eye frame (`map` converts its pixels to
    /// metres, `row_top` is the first row of the search region, `intensity`
    /// optional weights as [`LaneTracker::update_with_intensity`]) after the
    /// car moved by `motion`. Errors on an empty image, a bad map or invalid
    /// motion; a lane that cannot be found is a status.
    pub fn update(
        &mut self,
        binary: &GrayImage,
        intensity: Option<(&GrayImage, u8)>,
        map: &MetricMap,
        row_top: u32,
        motion: Motion,
    ) -> Result<&LaneEstimate, LaneError> {
        motion.validate()?;
        map.validate()?;
        let (w, h) = binary.dimensions();
        if w == 0 || h == 0 {
            return Err(LaneError::BadImage("empty binary image".into()));
        }
        if !self.cfg.filter.enabled {
            let e = self
                .detector
                .update_with_intensity(binary, intensity, map, row_top)?;
            self.estimate = e.clone();
            self.method = self.detector.method();
            return Ok(&self.estimate);
        }
        let intensity = intensity.filter(|(img, _)| img.dimensions() == binary.dimensions());
        let row_top = row_top.min(h - 1);
        let (a, b) = (map.row_to_x((h - 1) as f64), map.row_to_x(row_top as f64));
        // The mask is moved out for the frame (the frame borrows it while
        // the tracker is updated) and put back below.
        let valid_mask = self.valid.take();
        let frame = Frame {
            collect: Collect {
                binary,
                intensity,
                map,
                row_top,
                max_line_width_px: self.cfg.max_line_width_px,
                valid: valid_mask
                    .as_ref()
                    .filter(|m| m.dimensions() == binary.dimensions()),
            },
            x_lo: a.min(b),
            x_hi: a.max(b),
        };
        self.clear_lines();
        if let Some(f) = self.filter.as_mut() {
            if !(f.predict(&motion) && f.within_bounds()) {
                self.filter = None;
            }
        }
        if self.filter.is_some() {
            self.method = SearchMethod::AroundPrevious;
            self.track(&frame);
            if self.filter.as_ref().is_some_and(|f| !f.within_bounds()) {
                self.filter = None;
            }
        }
        let acquired = if self.filter.is_none() {
            self.method = SearchMethod::SlidingWindows;
            if self.confirm_tentative(&frame, &motion) {
                Ok(())
            } else {
                self.acquire(&frame, intensity)
            }
        } else if self.gated_frames >= REACQUIRE_FRAMES {
            // The filter has become sure of a lane its painted lines no
            // longer fit: the lane found anew in this frame replaces it, if
            // one is found.
            let kept = self.filter.take();
            let method = self.method;
            self.method = SearchMethod::SlidingWindows;
            let r = self.acquire(&frame, intensity);
            if self.filter.is_none() {
                self.filter = kept;
                self.method = method;
            } else {
                self.gated_frames = 0;
            }
            r
        } else {
            Ok(())
        };
        if self.filter.is_some() {
            // A tentative lane is only carried while there is no track.
            self.tentative = None;
        }
        self.finish(&frame);
        let _ = frame;
        self.valid = valid_mask;
        acquired?;
        Ok(&self.estimate)
    }

    /// A wide prior around a detection: a quarter of the lane width on the
    /// offset, 0.5 rad, the largest curvature, the configured curvature
    /// rate and half the width range.
    fn acquisition_prior(&self) -> StateMatrix {
        let c = &self.cfg;
        StateMatrix::from_diagonal(&StateVector::new(
            (0.5 * c.lane_width_nominal).powi(2),
            0.25,
            c.max_curvature.powi(2),
            c.filter.init_curvature_rate_std.powi(2),
            (0.5 * (c.lane_width_max - c.lane_width_min)).powi(2),
        ))
    }

    /// Acquisition: the detector's lane refined by the filter's update.
    fn acquire(
        &mut self,
        frame: &Frame<'_>,
        intensity: Option<(&GrayImage, u8)>,
    ) -> Result<(), LaneError> {
        self.detector.reset();
        let c = frame.collect;
        let est = self
            .detector
            .update_with_intensity(c.binary, intensity, c.map, c.row_top)?
            .clone();
        if est.status == LaneStatus::Lost {
            return Ok(());
        }
        let w0 = if est.lane_width.is_finite() && est.lane_width > 0.0 {
            est.lane_width
                .clamp(self.cfg.lane_width_min, self.cfg.lane_width_max)
        } else {
            self.cfg.lane_width_nominal
        };
        let start = match est.center_arc {
            Some(a) => LaneState {
                offset: a.offset,
                heading: a.heading,
                curvature: a.curvature,
                curvature_rate: 0.0,
                width: w0,
                ..LaneState::default()
            },
            None => LaneState {
                offset: est.lateral_offset,
                heading: -est.heading_error,
                curvature: est.curvature,
                curvature_rate: 0.0,
                width: w0,
                ..LaneState::default()
            },
        };
        if !start.is_finite() {
            return Ok(());
        }
        let prior = self.acquisition_prior();
        let Ok(mut f) = LaneFilter::new(self.cfg.filter, start, prior) else {
            return Ok(());
        };
        let band = f64::from(self.cfg.search_margin_px) * c.map.dy_per_col.abs();
        let sides = [est.left_pixels > 0, est.right_pixels > 0];
        let m = self.measure_and_update(frame, &mut f, Some(band), sides);
        if m == Measured::Updated && f.within_bounds() {
            self.filter = Some(f);
            self.tentative = None;
        } else {
            if m == Measured::Updated && self.tentative.is_none() {
                self.tentative = Some((f, 0));
            }
            self.clear_lines();
        }
        Ok(())
    }

    /// A tentative lane ([`TENTATIVE_FRAMES`]) predicted by `motion` and
    /// updated as a track; returns whether it is now within the lost bound
    /// and starts the track. It is dropped when it cannot be predicted or
    /// has waited too long.
    fn confirm_tentative(&mut self, frame: &Frame<'_>, motion: &Motion) -> bool {
        let Some((mut f, waited)) = self.tentative.take() else {
            return false;
        };
        if !f.predict(motion) {
            return false;
        }
        let m = self.measure_and_update(frame, &mut f, None, [true, true]);
        if m == Measured::Updated && f.within_bounds() {
            self.filter = Some(f);
            self.method = SearchMethod::AroundPrevious;
            self.gated_frames = 0;
            return true;
        }
        self.clear_lines();
        if waited + 1 < TENTATIVE_FRAMES {
            self.tentative = Some((f, waited + 1));
        }
        false
    }

    /// No line accepted this frame, and none of their pixels.
    fn clear_lines(&mut self) {
        self.accepted = [false; 2];
        for p in &mut self.pixels {
            p.clear();
        }
    }

    /// Tracking: the predicted lines measured and the filter updated.
    fn track(&mut self, frame: &Frame<'_>) {
        let Some(mut f) = self.filter.take() else {
            return;
        };
        match self.measure_and_update(frame, &mut f, None, [true, true]) {
            Measured::Rejected => self.gated_frames += 1,
            Measured::Updated | Measured::NoLine => self.gated_frames = 0,
        }
        self.filter = Some(f);
    }

    /// The centroid noise of row `v` along the row (m): the bird's-eye
    /// pixel and, when known, the camera pixel's footprint.
    fn row_sigma(&self, v: u32, px_m: f64) -> f64 {
        let n = self.cfg.filter.row_noise_px;
        let cam = self.footprint.get(v as usize).copied().unwrap_or(0.0);
        (n * px_m).hypot(n * cam)
    }

    /// Collects both lines around `f`'s state, checks them, and runs the
    /// iterated update with the accepted ones. `band`: a fixed half band
    /// (m; acquisition, no χ² gate) or `None` (tracking: `3σ` bands, gates
    /// and the choice between the smooth and the transition hypotheses).
    /// `sides`: which lines to look for. Returns whether a line was
    /// accepted, and if not, whether a plausible one was seen.
    fn measure_and_update(
        &mut self,
        frame: &Frame<'_>,
        f: &mut LaneFilter,
        band: Option<f64>,
        sides: [bool; 2],
    ) -> Measured {
        let map = frame.collect.map;
        let px_m = map.dy_per_col.abs();
        let fc = self.cfg.filter;
        let prior_st = f.state();
        let start_st = prior_st;
        let smooth_p = *f.covariance();
        let tracking = band.is_none();
        // The widest prior (a transition at the car) sizes the bands.
        let mut wide_p = smooth_p;
        if tracking {
            wide_p[(CURVATURE, CURVATURE)] += fc.transition_curvature_std.powi(2);
            wide_p[(CURVATURE_RATE, CURVATURE_RATE)] += fc.transition_curvature_rate_std.powi(2);
        }
        self.set_curve(frame, &prior_st);
        self.collect(frame, band, &wide_p, sides);
        // Plausibility (from the rows alone) and the residuals of the smooth prior.
        let mut plausible = [false; 2];
        // Rows are gated once, against the widest prior: every hypothesis
        // below is compared on the same rows.
        for (k, &side) in SIDES.iter().enumerate() {
            self.line_information(k, side, px_m, tracking.then_some(&wide_p));
            plausible[k] = self.line_plausible(k, frame, px_m, tracking);
            self.infos[k] = self.line_information(k, side, px_m, None);
        }
        if !tracking {
            plausible = self.covered_lines(plausible);
        }
        if !(plausible[0] || plausible[1]) {
            return Measured::NoLine;
        }
        let (prior_st, prior_p, ok) = if tracking {
            match self.choose_hypothesis(frame, &prior_st, &smooth_p, plausible, px_m) {
                Some(h) => h,
                None => return Measured::Rejected,
            }
        } else {
            let mut ok = [0, 1].map(|k| plausible[k] && self.infos[k].rows >= fc.min_rows);
            if ok[0] != ok[1] {
                // One line alone starts a track only on stronger evidence.
                let k = if ok[0] { 0 } else { 1 };
                ok[k] = self.strong_single_line(k, frame);
            }
            (prior_st, smooth_p, ok)
        };
        if !(ok[0] || ok[1]) {
            return Measured::Rejected;
        }
        self.transition = tracking && (prior_p != smooth_p || prior_st != start_st);
        f.set(prior_st, prior_p);
        let mut accepted = self.iterate(frame, f, ok, px_m, tracking);
        if !tracking && accepted != ok {
            // The detector's lane does not fit all its lines' rows (its arc
            // fit took in clutter): fit the rows themselves.
            f.set(prior_st, prior_p);
            self.set_curve(frame, &prior_st);
            for (k, &side) in SIDES.iter().enumerate() {
                if ok[k] {
                    self.infos[k] = self.line_information(k, side, px_m, None);
                }
            }
            accepted = self.iterate(frame, f, ok, px_m, true);
        }
        let fails_width = accepted[0]
            && accepted[1]
            && !(self.cfg.lane_width_min..=self.cfg.lane_width_max).contains(&f.vector()[WIDTH]);
        if !(accepted[0] || accepted[1])
            || fails_width
            || !self.state_plausible(&f.state(), !tracking)
        {
            f.set(start_st, smooth_p);
            return Measured::Rejected;
        }
        self.accepted = accepted;
        for k in 0..2 {
            if accepted[k] {
                let (rows, px) = (&self.rows[k], &mut self.pixels[k]);
                for r in &rows.hits {
                    px.extend((r.u_lo..r.u_hi).map(|u| [u, r.v]));
                }
            }
        }
        Measured::Updated
    }

    /// Refills the curve cache for `st` over the search region.
    fn set_curve(&mut self, frame: &Frame<'_>, st: &LaneState) {
        let px_m = frame.collect.map.dy_per_col.abs();
        let (s_lo, s_hi) = (
            frame.x_lo.min(0.0) - st.width,
            1.3 * frame.x_hi.abs() + st.width,
        );
        self.curve.set(*st, s_lo, s_hi, 4.0 * px_m.max(1e-5));
    }

    /// Collects both lines' rows around the cached curve: in a fixed half
    /// band `band` (m), or in `3σ` of the line under covariance `p`.
    fn collect(&mut self, frame: &Frame<'_>, band: Option<f64>, p: &StateMatrix, sides: [bool; 2]) {
        let px_m = frame.collect.map.dy_per_col.abs();
        let fc = self.cfg.filter;
        let line_half = 0.5 * self.cfg.max_line_width_px * px_m;
        // The lane's interior: the middle 60 % of its width.
        let interior = 0.3 * self.curve.state().width;
        // A marking more than a quarter lane from the predicted line is
        // nearer the lane's middle than the line (a painted centre line, the
        // next lane's line, the other side of a loop): the band stops there.
        let band_max = MAX_BAND_LANE_WIDTHS * self.curve.state().width.abs() + line_half;
        let (mut crossing, mut used) = (
            std::mem::take(&mut self.crossing),
            std::mem::take(&mut self.crossing_used),
        );
        crossing_rows(
            &frame.collect,
            &self.curve,
            interior,
            &mut crossing,
            &mut used,
        );
        for (k, &side) in SIDES.iter().enumerate() {
            self.rows[k].clear();
            if !sides[k] {
                continue;
            }
            let curve = &self.curve;
            let half = |s: f64| -> f64 {
                match band {
                    Some(b) => b,
                    None => {
                        let c = curve.eval(s);
                        let g = curve.distance_gradient(&c, side);
                        let sd = (g.transpose() * p * g)[(0, 0)].max(0.0).sqrt();
                        ((3.0 * sd).clamp(fc.gate_floor_px * px_m, fc.gate_max_px * px_m)
                            + line_half)
                            .min(band_max)
                    }
                }
            };
            collect_line(
                &frame.collect,
                curve,
                side,
                half,
                &crossing,
                &mut self.rows[k],
            );
        }
        self.crossing = crossing;
        self.crossing_used = used;
    }

    /// The largest roughness of a painted line's row centroids (px):
    /// [`FilterConfig::max_roughness_px`](super::FilterConfig::max_roughness_px),
    /// or 40 % of [`TrackerConfig::parallel_max_rms_px`] where that is
    /// larger (wide painted lines in a fine bird's-eye grid, e.g. 12–15 px
    /// lines of the Udacity presets, scatter more in pixels).
    fn max_roughness_px(&self) -> f64 {
        self.cfg
            .filter
            .max_roughness_px
            .max(0.4 * self.cfg.parallel_max_rms_px)
    }

    /// The checks of a painted line on line `k`'s rows (see the module docs).
    fn line_plausible(&mut self, k: usize, frame: &Frame<'_>, px_m: f64, tracking: bool) -> bool {
        let mut scratch = std::mem::take(&mut self.scratch);
        // Rows already failing the prior's gate are no consensus candidates.
        let gated: usize = self.rows[k].hits.iter().filter(|h| !h.inlier).count();
        let tol = self.max_roughness_px().max(OUTLIER_FLOOR_PX);
        let (inliers, rough) = if gated * 2 > self.rows[k].hits.len() {
            (0, f64::INFINITY)
        } else {
            self.rows[k].consensus(px_m, tol, &mut scratch)
        };
        self.scratch = scratch;
        let consensus = inliers
            >= self
                .cfg
                .filter
                .min_rows
                .max(2 * self.rows[k].hits.len() / 5);
        let mut scratch = std::mem::take(&mut self.scratch);
        let contrast = self.rows[k].median_contrast(&mut scratch);
        let relative = self.rows[k].median_relative_contrast(&mut scratch);
        self.scratch = scratch;
        // Paint is brighter than what lies beside it; noise is not (checked
        // where the threshold channel's intensity is known). In a shadow the
        // difference shrinks with the light, the ratio does not.
        let contrast_ok =
            contrast.is_nan() || contrast >= MIN_CONTRAST || relative >= MIN_RELATIVE_CONTRAST;
        let m_per_row = frame.collect.map.dx_per_row;
        let segments = self.rows[k].segment_fraction(
            MIN_SEGMENT_LANE_WIDTHS * self.cfg.lane_width_nominal,
            m_per_row,
        );
        let fc = &self.cfg.filter;
        let rows = &self.rows[k];
        let region = (frame.x_hi - frame.x_lo).max(f64::MIN_POSITIVE);
        rows.hits.len() >= fc.min_rows
            && rows.core_pixels >= self.cfg.min_line_pixels
            && rows.span() >= 0.25 * self.cfg.min_row_coverage * region
            && consensus
            && contrast_ok
            && segments >= MIN_SEGMENT_FRACTION
            && rough <= self.max_roughness_px()
            && rows.clutter_ratio() <= fc.max_clutter_ratio
            && (tracking || rows.fill() >= MIN_ACQUISITION_FILL)
    }

    /// Acquisition: the lines among `plausible` that cover enough of the rows
    /// they cross with inliers: [`MIN_ACQUISITION_COVERAGE`] each, or as a
    /// pair [`MIN_PAIR_LINE_COVERAGE`] each and twice
    /// [`MIN_ACQUISITION_COVERAGE`] together.
    fn covered_lines(&self, plausible: [bool; 2]) -> [bool; 2] {
        let cov = [0, 1].map(|k| {
            let rows = &self.rows[k];
            let inliers = rows.hits.iter().filter(|h| h.inlier).count();
            if plausible[k] {
                inliers as f64 / rows.rows_crossed.max(1) as f64
            } else {
                0.0
            }
        });
        let pair = cov.iter().all(|&c| c >= MIN_PAIR_LINE_COVERAGE)
            && cov[0] + cov[1] >= 2.0 * MIN_ACQUISITION_COVERAGE;
        cov.map(|c| c >= MIN_ACQUISITION_COVERAGE || (pair && c > 0.0))
    }

    /// Tracking: the prior that explains the rows best (marginal
    /// likelihood) among the smooth prediction and the alternatives of
    /// [`transition_alternatives`]: a new curvature transition (curvature
    /// rate reset to 0 with
    /// [`FilterConfig::transition_curvature_rate_std`](super::FilterConfig::transition_curvature_rate_std),
    /// curvature loosened by
    /// [`FilterConfig::transition_curvature_std`](super::FilterConfig::transition_curvature_std))
    /// or the current one ending early. Alternatives are only tried when the
    /// smooth prediction leaves a line out or fits worse than 1.5 per degree
    /// of freedom, and are scored on every third row (the same rows for all).
    /// A hypothesis keeping more lines wins; on the same lines the
    /// likelihood decides. Lines failing the χ² gate under the chosen prior
    /// are left out. Returns the prior state, covariance and the lines
    /// kept, or `None` when none is kept.
    fn choose_hypothesis(
        &mut self,
        frame: &Frame<'_>,
        smooth: &LaneState,
        smooth_p: &StateMatrix,
        plausible: [bool; 2],
        px_m: f64,
    ) -> Option<(LaneState, StateMatrix, [bool; 2])> {
        let fc = self.cfg.filter;
        let gate = |info: &Information, p: &StateMatrix| {
            let (nis, dof) = info.nis(p);
            dof > 0 && nis <= fc.line_gate_scale * chi2_999(dof) && info.rows >= fc.min_rows
        };
        let mut p_new = *smooth_p;
        p_new[(CURVATURE, CURVATURE)] += fc.transition_curvature_std.powi(2);
        for i in 0..5 {
            p_new[(CURVATURE_RATE, i)] = 0.0;
            p_new[(i, CURVATURE_RATE)] = 0.0;
        }
        p_new[(CURVATURE_RATE, CURVATURE_RATE)] = fc.transition_curvature_rate_std.powi(2);
        let smooth_infos = self.infos;
        let ok0 = [0, 1].map(|k| plausible[k] && gate(&smooth_infos[k], smooth_p));
        let (nis0, dof0) = total(&smooth_infos, ok0).nis(smooth_p);
        let fits = ok0 == plausible && dof0 > 0 && nis0 <= 1.5 * dof0 as f64;
        if fits {
            return Some((*smooth, *smooth_p, ok0));
        }
        // Score every hypothesis on the same subsample of rows.
        let mut best: Option<(f64, usize, [bool; 2])> = None;
        let alts = transition_alternatives(frame, smooth, self.cfg.max_curvature);
        for (i, alt) in std::iter::once(None)
            .chain(alts.iter().map(Some))
            .enumerate()
        {
            let (st, p_h) = match alt {
                None => (*smooth, *smooth_p),
                Some((st, new_ramp)) => (st, if new_ramp { p_new } else { *smooth_p }),
            };
            if st.transition_length <= 0.0 {
                continue;
            }
            self.set_curve(frame, &st);
            let mut infos = [Information::default(); 2];
            for (k, &side) in SIDES.iter().enumerate() {
                if plausible[k] {
                    infos[k] = self.line_information_sub(k, side, px_m, 3);
                }
            }
            let ok = [0, 1].map(|k| plausible[k] && gate(&infos[k], &p_h));
            if !(ok[0] || ok[1]) {
                continue;
            }
            let ll = total(&infos, ok).log_likelihood(&p_h);
            let n_ok = |o: [bool; 2]| o[0] as u8 + o[1] as u8;
            let better = match &best {
                None => true,
                Some((bl, _, bok)) => n_ok(ok) > n_ok(*bok) || (ok == *bok && ll > *bl),
            };
            if better {
                best = Some((ll, i, ok));
            }
        }
        let (_, i, _) = best?;
        let (st, p) = match alts.get(i.wrapping_sub(1)) {
            Some((st, new_ramp)) if i > 0 => (st, if new_ramp { p_new } else { *smooth_p }),
            _ => (*smooth, *smooth_p),
        };
        // The chosen prior's information on all rows, and its gate.
        self.set_curve(frame, &st);
        for (k, &side) in SIDES.iter().enumerate() {
            self.infos[k] = if plausible[k] {
                self.line_information(k, side, px_m, None)
            } else {
                Information::default()
            };
        }
        let ok = [0, 1].map(|k| plausible[k] && gate(&self.infos[k], &p));
        (ok[0] || ok[1]).then_some((st, p, ok))
    }

    /// The iterated update (Gauss–Newton, relinearising at each iterate) of
    /// `f` (holding the chosen prior) with the lines `ok`; returns the lines
    /// that still fit the updated lane (RMS residual within twice
    /// [`FilterConfig::max_roughness_px`] + 1 px).
    fn iterate(
        &mut self,
        frame: &Frame<'_>,
        f: &mut LaneFilter,
        ok: [bool; 2],
        px_m: f64,
        move_mean: bool,
    ) -> [bool; 2] {
        let prior_x = *f.vector();
        let Some(prior_info) = f.information() else {
            return [false; 2];
        };
        if !move_mean {
            // Acquisition: the detector's lane is the estimate (its arc fit is
            // the single-frame estimator); the rows give its covariance.
            for (k, &side) in SIDES.iter().enumerate() {
                if ok[k] && self.trim_outliers(k, px_m) {
                    self.infos[k] = self.line_information(k, side, px_m, None);
                }
            }
            let mut t = total(&self.infos, ok);
            if !(ok[0] && ok[1]) {
                drop_width(&mut t);
            }
            if !f.condition(&prior_info, &t) {
                return [false; 2];
            }
            // The arc fit's concentric lines, not fitted to these rows,
            // are held to a looser bound.
            return self.fitting_lines(ok, px_m, 1.5);
        }
        // self.infos holds the rows' information at the prior.
        for it in 0..UPDATE_ITERATIONS {
            let mut total = Information::default();
            for k in 0..2 {
                if ok[k] {
                    total.a += self.infos[k].a;
                    total.b += self.infos[k].b;
                    total.rows += self.infos[k].rows;
                }
            }
            if !(ok[0] && ok[1]) {
                drop_width(&mut total);
            }
            let step = f.update_step(&prior_x, &prior_info, &total);
            if !step.is_finite() {
                return [false; 2];
            }
            self.set_curve(frame, &f.state());
            for (k, &side) in SIDES.iter().enumerate() {
                if ok[k] {
                    self.infos[k] = self.line_information(k, side, px_m, None);
                    if it == 0 && self.trim_outliers(k, px_m) {
                        self.infos[k] = self.line_information(k, side, px_m, None);
                    }
                }
            }
            if step < 1e-9 || it + 1 == UPDATE_ITERATIONS {
                break;
            }
        }
        self.fitting_lines(ok, px_m, 1.0)
    }

    /// The lines of `ok` whose inlier rows fit the current curve (RMS
    /// residual within `factor` times the bound of [`Self::iterate`]).
    fn fitting_lines(&self, ok: [bool; 2], px_m: f64, factor: f64) -> [bool; 2] {
        let fc = self.cfg.filter;
        let mut out = ok;
        for k in 0..2 {
            if ok[k] {
                let rms =
                    (info_rss(&self.rows[k]) / self.infos[k].rows.max(1) as f64).sqrt() / px_m;
                let bound = (2.0 * fc.max_roughness_px + 1.0).max(self.cfg.parallel_max_rms_px);
                if rms > factor * bound {
                    out[k] = false;
                }
            }
        }
        out
    }

    /// Acquisition from one line alone: most of its rows in long runs
    /// ([`SINGLE_SEGMENT_FRACTION`] of them in runs of
    /// [`SINGLE_SEGMENT_LANE_WIDTHS`]) and on one smooth curve (inliers on
    /// [`SINGLE_COVERAGE`] of the rows where it is in view). Scattered noise can pass the checks
    /// of one line by chance; a pair must also be a lane, one line must not.
    fn strong_single_line(&self, k: usize, frame: &Frame<'_>) -> bool {
        let rows = &self.rows[k];
        let inliers = rows.hits.iter().filter(|h| h.inlier).count();
        let long = rows.segment_fraction(
            SINGLE_SEGMENT_LANE_WIDTHS * self.cfg.lane_width_nominal,
            frame.collect.map.dx_per_row,
        );
        inliers as f64 >= SINGLE_COVERAGE * rows.rows_crossed as f64
            && long >= SINGLE_SEGMENT_FRACTION
    }

    /// A lane the car can be in: the rear axle within 0.75 lane widths of the
    /// centre (acquisition: 0.6), heading within 0.6 rad (acquisition 0.5),
    /// curvature within the configured maximum, width positive.
    fn state_plausible(&self, st: &LaneState, acquiring: bool) -> bool {
        let (e_max, th_max) = if acquiring { (0.6, 0.5) } else { (0.75, 0.6) };
        st.is_finite()
            && st.width > 0.0
            && st.offset.abs() <= e_max * st.width
            && st.heading.abs() <= th_max
            && st.curvature.abs() <= self.cfg.max_curvature
    }

    /// The information of line `k`'s rows at the current curve, with their
    /// residuals stored in the rows. With `gate` (a prior covariance) every
    /// row is tested and marked: rows beyond
    /// [`FilterConfig::row_gate_sigma`](super::FilterConfig::row_gate_sigma)
    /// standard deviations are outliers; without, only the rows marked
    /// inliers count. A row whose projection fails is an outlier.
    fn line_information(
        &mut self,
        k: usize,
        side: f64,
        px_m: f64,
        gate: Option<&StateMatrix>,
    ) -> Information {
        self.line_information_strided(k, side, px_m, gate, 1)
    }

    /// [`Self::line_information`] of the inliers on every `stride`-th row,
    /// each weighted `stride` times (to score hypotheses cheaply).
    fn line_information_sub(
        &mut self,
        k: usize,
        side: f64,
        px_m: f64,
        stride: usize,
    ) -> Information {
        self.line_information_strided(k, side, px_m, None, stride)
    }

    fn line_information_strided(
        &mut self,
        k: usize,
        side: f64,
        px_m: f64,
        gate: Option<&StateMatrix>,
        stride: usize,
    ) -> Information {
        let fc = self.cfg.filter;
        let n = self.rows[k].hits.len();
        let span = self.rows[k].span();
        let n_eff = (1.0 + span / fc.correlation_length_m).min(n.max(1) as f64);
        let inflation = (n as f64 / n_eff).max(1.0);
        let d = 0.5 * side * self.curve.state().width;
        let mut info = Information::default();
        let stride = stride.max(1);
        for i in (0..n).step_by(stride) {
            let hit = self.rows[k].hits[i];
            if gate.is_none() && !hit.inlier {
                continue;
            }
            let sigma = self.row_sigma(hit.v, px_m) * hit.cos_phi;
            let r = sigma * sigma * inflation / stride as f64;
            let Some((c, dist)) = self.curve.project([hit.x, hit.y], Some(hit.s)) else {
                let h = &mut self.rows[k].hits[i];
                h.residual = f64::NAN;
                h.inlier = false;
                continue;
            };
            let res = dist - d;
            // The crossing's arc length stays the projection's start: it
            // does not depend on the hypothesis tried last.
            self.rows[k].hits[i].residual = res;
            let g = self.curve.distance_gradient(&c, side);
            if let Some(p) = gate {
                // The gate uses the row's own noise (not the correlation
                // inflation, which is about the line as a whole).
                let var = (g.transpose() * p * g)[(0, 0)] + sigma * sigma;
                let inlier = res.abs() <= fc.row_gate_sigma * var.max(0.0).sqrt();
                self.rows[k].hits[i].inlier = inlier;
                if !inlier {
                    continue;
                }
            }
            info.add(&RowInfo { h: g, nu: -res, r });
        }
        info
    }

    /// Builds the estimate of this frame from the filter (or `Lost`).
    fn finish(&mut self, frame: &Frame<'_>) {
        let cfg = &self.cfg;
        let Some(f) = self.filter.as_ref() else {
            self.estimate = LaneEstimate::lost(cfg.reference_x, cfg.lane_width_nominal);
            return;
        };
        let st = f.state();
        let p = f.covariance();
        let status = match self.accepted {
            [true, true] => LaneStatus::Ok,
            [true, false] | [false, true] => LaneStatus::OneSide,
            _ => LaneStatus::Predicted,
        };
        let fc = &cfg.filter;
        let (se, sh) = (p[(OFFSET, OFFSET)].sqrt(), p[(HEADING, HEADING)].sqrt());
        let confidence =
            (1.0 - (se / fc.max_offset_std).max(sh / fc.max_heading_std)).clamp(0.0, 1.0);
        let xr = cfg.reference_x;
        let (offset, heading, curvature) = if xr == 0.0 {
            (st.offset, st.heading, st.curvature)
        } else {
            match self.curve.project([xr, 0.0], Some(xr)) {
                Some((c, d)) => (d, c.phi, st.curvature_at(c.s)),
                None => (st.offset, st.heading, st.curvature),
            }
        };
        let (left, right, center) = (
            self.display_poly(&st, 1.0, frame),
            self.display_poly(&st, -1.0, frame),
            self.display_poly(&st, 0.0, frame),
        );
        let mut cov = [[0.0; 5]; 5];
        for (i, row) in cov.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = p[(i, j)];
            }
        }
        self.estimate = LaneEstimate {
            status,
            confidence,
            left,
            right,
            center,
            lateral_offset: offset,
            heading_error: -heading,
            curvature,
            lane_width: st.width,
            left_pixels: if self.accepted[0] {
                self.rows[0].core_pixels
            } else {
                0
            },
            right_pixels: if self.accepted[1] {
                self.rows[1].core_pixels
            } else {
                0
            },
            reference_x: xr,
            center_arc: Some(st.center_arc()),
            state: Some(st),
            covariance: Some(cov),
        };
    }

    /// A polynomial `y(x)` of the configured degree through 9 points of the
    /// line `side · w/2` over the search region (for drawing and the
    /// polynomial fields).
    fn display_poly(&self, st: &LaneState, side: f64, frame: &Frame<'_>) -> Option<Poly> {
        let mut pts = [[0.0; 4]; 9];
        let dx = (frame.x_hi - frame.x_lo) / 8.0;
        if st.sample_x(frame.x_lo, dx, &mut pts) != 9 {
            return None;
        }
        let d = 0.5 * side * st.width;
        let mut fit = PolyFitter::new(self.degree, frame.x_lo, frame.x_hi).ok()?;
        for q in &pts {
            let (sn, cs) = q[2].sin_cos();
            fit.push(q[0] - d * sn, q[1] + d * cs);
        }
        fit.solve().ok()
    }
}

impl Tracker {
    /// Marks as outliers the inlier rows of line `k` whose residual exceeds
    /// three times the line's robust spread (1.4826 × the median absolute
    /// residual, at least [`OUTLIER_FLOOR_PX`]): a shadow edge, a blob
    /// touching the line. Returns whether any row was marked.
    fn trim_outliers(&mut self, k: usize, px_m: f64) -> bool {
        let rows = &mut self.rows[k];
        self.scratch.clear();
        self.scratch.extend(
            rows.hits
                .iter()
                .filter(|h| h.inlier && h.residual.is_finite())
                .map(|h| h.residual.abs()),
        );
        let n = self.scratch.len();
        if n < 8 {
            return false;
        }
        let mid = n / 2;
        let (_, med, _) = self.scratch.select_nth_unstable_by(mid, f64::total_cmp);
        let limit = (3.0 * 1.4826 * *med).max(OUTLIER_FLOOR_PX * px_m);
        let mut any = false;
        for h in rows.hits.iter_mut() {
            if h.inlier && (h.residual.is_nan() || h.residual.abs() > limit) {
                h.inlier = false;
                any = true;
            }
        }
        any
    }
}

/// Drops the information on the width (one line says nothing about it but
/// through the lines' curvature ratio in a bend, where model errors would
/// drift it).
fn drop_width(t: &mut Information) {
    for i in 0..5 {
        t.a[(WIDTH, i)] = 0.0;
        t.a[(i, WIDTH)] = 0.0;
    }
    t.b[WIDTH] = 0.0;
}

/// Smallest residual (px) that can make a row an outlier.
const OUTLIER_FLOOR_PX: f64 = 2.0;

/// The sum of the information of the lines in `use_`.
fn total(infos: &[Information; 2], use_: [bool; 2]) -> Information {
    let mut t = Information::default();
    for k in 0..2 {
        if use_[k] {
            t.a += infos[k].a;
            t.b += infos[k].b;
            t.rows += infos[k].rows;
        }
    }
    t
}

/// Fixed-capacity list of hypotheses (no allocation per frame).
#[derive(Debug, Clone, Copy, Default)]
struct Alternatives {
    items: [Option<(LaneState, bool)>; 28],
    n: usize,
}

impl Alternatives {
    fn push(&mut self, a: (LaneState, bool)) {
        if self.n < self.items.len() {
            self.items[self.n] = Some(a);
            self.n += 1;
        }
    }

    fn get(&self, i: usize) -> Option<(LaneState, bool)> {
        self.items.get(i).copied().flatten()
    }

    fn iter(&self) -> impl Iterator<Item = (LaneState, bool)> + '_ {
        self.items[..self.n].iter().flatten().copied()
    }
}

/// The alternatives to the smooth prediction `smooth` (state, and whether
/// it is a new transition): a new transition starting at the car, at the
/// region's near edge or 1/6 … 5/6 into it, open-ended or a sixth or a
/// third of the region long; and, when the current transition's rate
/// matters over the region (5 % of `max_curvature`), that transition
/// ending at the near edge or 1/6 … 5/6 into the region.
fn transition_alternatives(
    frame: &Frame<'_>,
    smooth: &LaneState,
    max_curvature: f64,
) -> Alternatives {
    let span = frame.x_hi - frame.x_lo;
    let at = |q: f64| (frame.x_lo + q * span).max(0.0);
    let mut out = Alternatives::default();
    let starts = [
        0.0,
        at(0.0),
        at(1.0 / 6.0),
        at(2.0 / 6.0),
        at(0.5),
        at(4.0 / 6.0),
        at(5.0 / 6.0),
    ];
    for s_t in starts {
        for len in [f64::INFINITY, span / 6.0, span / 3.0] {
            out.push((
                LaneState {
                    curvature_rate: 0.0,
                    transition: s_t,
                    transition_length: len,
                    ..*smooth
                },
                true,
            ));
        }
    }
    if smooth.curvature_rate.abs() * span > 0.05 * max_curvature {
        for s_e in starts.iter().skip(1) {
            let len = s_e - smooth.transition;
            if len > 0.0 && len < smooth.transition_length {
                out.push((
                    LaneState {
                        transition_length: len,
                        ..*smooth
                    },
                    false,
                ));
            }
        }
    }
    out
}

/// Sum of squared residuals (m²) of a line's inlier rows.
fn info_rss(rows: &LineRows) -> f64 {
    rows.hits
        .iter()
        .filter(|r| r.inlier && r.residual.is_finite())
        .map(|r| r.residual * r.residual)
        .sum()
}
