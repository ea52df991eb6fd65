//! Laplacian path editing of many characters at once (Sections 4.1 and 4.2).
//!
//! The unknowns are the stacked ground points of all paths, `p = (p_0^α p_1^α ⋯ p_0^β ⋯)`, solved for as
//! displacements from the original points. Two least-squares problems run one after the other, each
//! subject to the hard constraints `H_s p = h_s` through the KKT system of Eq. (6) ([`crate::solver::sparse`]):
//!
//! 1. **Shape-preserving phase.** Every interior point keeps its local coordinates `(x_i, y_i)` of
//!    Eq. (3), `p_i = p_{i−1} + x_i (p_{i+1} − p_{i−1}) + y_i R (p_{i+1} − p_{i−1})`, where `R` turns a
//!    ground vector 90° to the left. These rows `A^k`, stacked with the weighted soft constraints `B_s`,
//!    form `M_s` of Eq. (4); we minimise Eq. (5).
//! 2. **Scale compensation.** With `v̄_i = (p̄_{i+1} − p̄_i) ‖p_{i+1} − p_i‖ / ‖p̄_{i+1} − p̄_i‖` (the
//!    phase-1 segment rescaled to its *original* length; the paper's text garbles the numerator), the
//!    segment rows `v̂_i = v̄_i` (weight 1) and the rows of Eq. (7), `v̂_i − v̂_{i−1} = v̄_i − v̄_{i−1}`
//!    (weight [`Options::scale_smoothing`], 4 by default), replace the shape rows; the same constraints
//!    apply. Why both: with Eq. (7) alone the correction `v̂ − v̄` is as smooth as possible, hence
//!    constant along any stretch without constraints, so a free tail beyond a dragged handle inherits the
//!    handle's stretch and the length error hardly falls (we measured 1.92 m → 1.76 m on a 6.5 m arc pulled
//!    30% at a third of its length). The segment rows are Igarashi et al.'s edge fitting, which Eq. (7)
//!    cites: they give each free segment its length back, and the second-difference rows keep the
//!    correction smooth near pins (it decays over a few frames instead of kinking). A straight path
//!    stretched between two pins still keeps phase 1's uniform stretch: no row can shorten it (only
//!    discrete editing adds steps).
//!
//! Degenerate cases (Section 4.2):
//! - **Stationary sub-paths** (ground speed under a threshold, or frames the caller marks as both feet
//!   planted, for at least a minimum duration) are rigid. In phase 1 each of their points is written in
//!   the frame of two *anchor* points outside the run (the nearest moving frames on either side, or two
//!   on one side for a run at a path's end, widened until they are apart), and these Eq. (3)-like rows
//!   are hard; this couples the headings across a stop, which the literal rows `p_i = p_{i−1}` would not
//!   (the singular case of DESIGN.md's pitfalls). In phase 2 the run keeps its original segment vectors
//!   rotated by the anchors' phase-1 rotation `α`, `p̂_{i+1} − p̂_i = R(α) (p_{i+1} − p_i)`, hard: it moves
//!   exactly rigidly. Rows of a run are independent of each other by construction (no duplicates).
//! - **Tangent flipping**: after phase 2, `φ_i = ∠(t_i, t̂_i)`; a jump `|φ_{i+1} − φ_i|` beyond a threshold
//!   marks the frames, whose headings are then interpolated in reconstruction ([`crate::body::path`]).
//!
//! Paths that no relative constraint links are separate systems (components). Each component keeps its
//! factorisations: the phase-1 and phase-2 matrices depend only on the original paths, the constraint
//! structure and the relative-constraint coefficients, so moving a pin or a direction target changes
//! right-hand sides only, and a drag costs one back-substitution per phase.
//!
//! About 2 100 lines: the spatial system — shape rows, rigid runs of stationary stretches, relative
//! constraints (Eqs. (1)–(2)), components, phase 1 (Eqs. (4)–(6)) and phase 2 (Eq. (7)) — is one
//! system whose row numbering and factorisations its parts share.

use glam::DVec2;

use crate::solver::constraints::{Constraint, Frames, Strength, short_number};
use crate::solver::sparse::{Kkt, KktError, Refine, RowMatrix};

/// Root of `x` in a union-find forest (with path halving).
pub(crate) fn union_find_root(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Turns a ground vector `(x, z)` 90° to the left of a character facing along it: `R(x, z) = (z, −x)`.
#[must_use]
pub fn rot_left(v: DVec2) -> DVec2 {
    DVec2::new(v.y, -v.x)
}

/// A path to edit.
#[derive(Clone, Debug, PartialEq)]
pub struct PathSpec {
    /// Ground points `(x, z)`, metres.
    pub points: Vec<DVec2>,
    /// Seconds between frames.
    pub frame_time: f64,
    /// Time of frame 0 on the reference clock, seconds.
    pub t0: f64,
    /// Facing headings (radians, [`crate::body::path::heading`] convention), used for relative offsets in a
    /// partner's frame; the tangent heading when absent.
    pub facings: Option<Vec<f64>>,
    /// Frames with both feet planted (counted as stationary), if known.
    pub planted: Option<Vec<bool>>,
    /// Extra rigid frame ranges (both ends included).
    pub rigid: Vec<[usize; 2]>,
    /// Original durations of the steps between consecutive points (seconds, `len − 1` of them) when the
    /// points are not uniformly spaced in time, as on the subsampled paths of discrete editing; `None`
    /// means every step is `frame_time`.
    pub steps: Option<Vec<f64>>,
}

impl PathSpec {
    /// The solver input for a captured motion, as a scene builds it, with the root path it comes from:
    /// the root's ground points and facings (the frame relative offsets are measured in,
    /// [`crate::body::path::RootPath::extract`]) and the frames where both feet are planted
    /// ([`crate::body::contact::detect`], held stationary like a standing stretch), frame 0 at `t0`
    /// seconds. [`PathSpec::new`] knows neither facings nor contacts, so it finds fewer stationary frames
    /// on the same motion; use it for bare points.
    #[must_use]
    pub fn from_clip(
        skeleton: &crate::body::skeleton::Skeleton,
        clip: &crate::body::clip::Clip,
        t0: f64,
    ) -> (Self, crate::body::path::RootPath) {
        use crate::body::contact::{self, ContactOptions};
        use crate::body::path::{PathOptions, RootPath};
        let rp = RootPath::extract(skeleton, clip, &PathOptions::default());
        let contacts = contact::detect(skeleton, clip, &ContactOptions::default());
        let spec = Self {
            points: rp.points.clone(),
            frame_time: clip.frame_time(),
            t0,
            facings: Some(rp.facings.clone()),
            planted: contacts.found_feet.then(|| contacts.both()),
            rigid: Vec::new(),
            steps: None,
        };
        (spec, rp)
    }

    /// A path from points alone (no facings, no planted frames: see [`PathSpec::from_clip`]).
    #[must_use]
    pub fn new(points: Vec<DVec2>, frame_time: f64) -> Self {
        Self {
            points,
            frame_time,
            t0: 0.0,
            facings: None,
            planted: None,
            rigid: Vec::new(),
            steps: None,
        }
    }

    /// Original duration of step `i` (from point `i` to `i + 1`).
    #[must_use]
    pub fn step(&self, i: usize) -> f64 {
        self.steps
            .as_ref()
            .and_then(|s| s.get(i).copied())
            .unwrap_or(self.frame_time)
    }

    /// Original time of every point: `t0` plus the steps before it.
    #[must_use]
    pub fn original_times(&self) -> Vec<f64> {
        let mut t = self.t0;
        let mut v = Vec::with_capacity(self.points.len());
        for i in 0..self.points.len() {
            v.push(t);
            t += self.step(i);
        }
        v
    }
}

/// Solver settings.
#[non_exhaustive]
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Options {
    /// Smallest time step as a fraction of the original (`h_min = ratio · h`; dimensionless, default
    /// 0.5): Section 4.4's bound, so that no motion plays more than twice as fast.
    pub h_min_ratio: f64,
    /// Largest time step as a multiple of the original (dimensionless, default 2): no motion plays
    /// slower than half speed.
    pub h_max_ratio: f64,
    /// Detect stationary sub-paths automatically (Section 4.2) and keep them rigid.
    pub auto_stationary: bool,
    /// Ground speed (m/s, averaged over ±5 frames; default 0.2, well below a slow walk's 0.8–1.2 m/s)
    /// under which a frame is stationary.
    pub stationary_speed: f64,
    /// Shortest stationary run made rigid, seconds (default 0.25: shorter pauses are part of a step).
    pub min_stationary_s: f64,
    /// Weight of the second-difference rows of Eq. (7) against the first-difference (segment) rows in
    /// scale compensation (dimensionless, default 4); 0 keeps only segments (Igarashi et al.'s edge
    /// fitting), large values approach the literal Eq. (7) (heavy rows are solved in the augmented
    /// block, so any value up to 10⁶ solves). See the module docs.
    pub scale_smoothing: f64,
    /// Angle jump (degrees; default 45, far above a walk's per-frame turn of a few degrees) between
    /// successive `φ_i` that counts as tangent flipping.
    pub flip_threshold_deg: f64,
    /// Anchors of a rigid run are widened until at least this far apart, metres (default 0.1: far enough
    /// that their direction, which turns the run, is not set by capture noise of a few millimetres).
    pub anchor_separation: f64,
    /// Most rounds of the time-warp active set (count, default 200: each round holds at least one more
    /// step at a bound, so this bounds the steps held).
    pub max_inequality_iterations: usize,
}

impl Options {
    /// These options with [`Options::h_min_ratio`] set to `value`.
    #[must_use]
    pub fn with_h_min_ratio(mut self, value: f64) -> Self {
        self.h_min_ratio = value;
        self
    }

    /// These options with [`Options::h_max_ratio`] set to `value`.
    #[must_use]
    pub fn with_h_max_ratio(mut self, value: f64) -> Self {
        self.h_max_ratio = value;
        self
    }

    /// These options with [`Options::auto_stationary`] set to `value`.
    #[must_use]
    pub fn with_auto_stationary(mut self, value: bool) -> Self {
        self.auto_stationary = value;
        self
    }

    /// These options with [`Options::stationary_speed`] set to `value`.
    #[must_use]
    pub fn with_stationary_speed(mut self, value: f64) -> Self {
        self.stationary_speed = value;
        self
    }

    /// These options with [`Options::min_stationary_s`] set to `value`.
    #[must_use]
    pub fn with_min_stationary_s(mut self, value: f64) -> Self {
        self.min_stationary_s = value;
        self
    }

    /// These options with [`Options::scale_smoothing`] set to `value`.
    #[must_use]
    pub fn with_scale_smoothing(mut self, value: f64) -> Self {
        self.scale_smoothing = value;
        self
    }

    /// These options with [`Options::flip_threshold_deg`] set to `value`.
    #[must_use]
    pub fn with_flip_threshold_deg(mut self, value: f64) -> Self {
        self.flip_threshold_deg = value;
        self
    }

    /// These options with [`Options::anchor_separation`] set to `value`.
    #[must_use]
    pub fn with_anchor_separation(mut self, value: f64) -> Self {
        self.anchor_separation = value;
        self
    }

    /// These options with [`Options::max_inequality_iterations`] set to `value`.
    #[must_use]
    pub fn with_max_inequality_iterations(mut self, value: usize) -> Self {
        self.max_inequality_iterations = value;
        self
    }
}

impl Default for Options {
    fn default() -> Self {
        Self {
            h_min_ratio: 0.5,
            h_max_ratio: 2.0,
            auto_stationary: true,
            stationary_speed: 0.2,
            min_stationary_s: 0.25,
            scale_smoothing: 4.0,
            flip_threshold_deg: 45.0,
            anchor_separation: 0.1,
            max_inequality_iterations: 200,
        }
    }
}

/// Why an edit failed; names the constraints (by index in the caller's list) at fault.
#[non_exhaustive]
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EditError {
    /// A constraint refers to a path or frame that does not exist, or is malformed.
    #[error("constraint {index} ({kind}): {message}")]
    Invalid {
        /// Index of the constraint.
        index: usize,
        /// Its type.
        kind: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A path is unusable (too short, non-finite).
    #[error("path {path}: {message}")]
    Path {
        /// The path.
        path: usize,
        /// What is wrong.
        message: String,
    },
    /// Hard constraints contradict each other: a combination of their rows (with the rigid rows of
    /// stationary stretches) has a zero left-hand side and a non-zero right-hand side.
    #[error(
        "hard constraints {constraints:?} conflict (rigid stretches (path, frame) {rigid:?}; {detail})"
    )]
    Conflict {
        /// The constraints whose rows make up the contradiction.
        constraints: Vec<usize>,
        /// Stationary stretches whose rigid rows take part, as `(path, frame)`.
        rigid: Vec<(usize, usize)>,
        /// Detail (phase, by how much the combination misses).
        detail: String,
    },
    /// The solver finished but its answer is not usable: a hard constraint missed by more than
    /// [`HARD_TOLERANCE`], a non-finite energy or point, times that do not increase.
    #[error("the solution is not usable: {detail}")]
    Unsolved {
        /// What is wrong with it.
        detail: String,
    },
    /// The time-warp bounds cannot be met together with these hard temporal constraints.
    #[error(
        "time constraints {constraints:?} cannot be met with steps in [h_min, h_max] ({detail})"
    )]
    TimeBounds {
        /// The temporal constraints involved.
        constraints: Vec<usize>,
        /// Detail.
        detail: String,
    },
    /// The solver options are out of range (e.g. `h_min_ratio` above 1).
    #[error("options: {message}")]
    Options {
        /// What is wrong.
        message: String,
    },
    /// [`crate::solver::edit::PathEditor::drag_to`] without a drag begun.
    #[error("no drag in progress (begin_drag first)")]
    NoDrag,
}

/// How a constraint frame's local tangent is measured: `T = p_hi − p_lo`, or a fixed vector for a path
/// that never moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Stencil {
    /// Two frames of the same path.
    Frames {
        /// Lower frame.
        lo: usize,
        /// Upper frame.
        hi: usize,
    },
    /// A constant direction (the path is one rigid body).
    Fixed(DVec2),
}

/// The rigid structure of one path: stationary runs and their anchors.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct RigidRuns {
    /// Rigid runs `[a, b]` (both included), sorted, disjoint.
    pub(crate) runs: Vec<[usize; 2]>,
    /// Anchor frames `(lo, hi)` of each run; `None` when the whole path is one rigid body.
    pub(crate) anchors: Vec<Option<(usize, usize)>>,
    /// Per frame: index of its run.
    pub(crate) run_of: Vec<Option<usize>>,
    /// The path never moves (all frames rigid with no anchors): it may only translate.
    pub(crate) whole: bool,
}

/// The local tangent `T = p_hi − p_lo` the solver measures at each frame of a path (the frame of Eq. 3's
/// shape rows and of Eq. 1 and Eq. 2's relative constraints): across a stationary run the chord between
/// its anchors, elsewhere the neighbouring frames, widened where they coincide. A sub-problem that
/// restates a constraint in its own terms (discrete editing's subsampled evaluation) measures directions
/// with these so that it agrees with the solver on the unchanged motion; a central difference does not
/// where a character stands (its neighbours are a few millimetres of sway apart).
#[derive(Clone, Debug)]
pub struct Tangents {
    /// `(lo, hi)` per frame; `None` for every frame of a path that never moves.
    frames: Vec<Option<(usize, usize)>>,
}

impl Tangents {
    /// The stencils of `path` under `options` (its stationary runs found as the solver finds them).
    #[must_use]
    pub fn new(path: &PathSpec, options: &Options) -> Self {
        let rigid = RigidRuns::detect(path, options);
        let n = path.points.len();
        let frames = (0..n)
            .map(
                |f| match stencil(&path.points, &rigid, f, options.anchor_separation) {
                    Stencil::Frames { lo, hi } => Some((lo, hi)),
                    Stencil::Fixed(_) => None,
                },
            )
            .collect();
        Self { frames }
    }

    /// The frames `(lo, hi)` whose difference is frame `f`'s tangent, if the path moves at all.
    #[must_use]
    pub fn frames(&self, f: usize) -> Option<(usize, usize)> {
        self.frames.get(f).copied().flatten()
    }

    /// Frame `f`'s tangent on `points` (the path's original points or an edited version of them); zero
    /// when the path never moves or `f` is out of range.
    #[must_use]
    pub fn at(&self, points: &[DVec2], f: usize) -> DVec2 {
        match self.frames(f) {
            Some((lo, hi)) if hi < points.len() => points[hi] - points[lo],
            _ => DVec2::ZERO,
        }
    }
}

/// The frame ranges `[a, b]` (both included, sorted, disjoint) that the solver keeps rigid on `path`
/// under `options` (Section 4.2's stationary sub-paths, found automatically, with `path.rigid` and the
/// planted frames): what a sub-problem over some of its frames must keep rigid too.
#[must_use]
pub fn stationary_runs(path: &PathSpec, options: &Options) -> Vec<[usize; 2]> {
    RigidRuns::detect(path, options).runs
}

fn smoothed_speeds(points: &[DVec2], h: f64) -> Vec<f64> {
    let n = points.len();
    let half = 5usize;
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(half);
            let b = (i + half).min(n - 1);
            if b == a {
                0.0
            } else {
                (points[b] - points[a]).length() / ((b - a) as f64 * h)
            }
        })
        .collect()
}

impl RigidRuns {
    /// Finds the rigid runs of `path` under `options`.
    #[must_use]
    pub(crate) fn detect(path: &PathSpec, options: &Options) -> Self {
        let n = path.points.len();
        let mut rigid = vec![false; n];
        if options.auto_stationary && n > 1 {
            let speeds = smoothed_speeds(&path.points, path.frame_time);
            for i in 0..n {
                let planted = path
                    .planted
                    .as_ref()
                    .is_some_and(|p| p.get(i).copied().unwrap_or(false));
                rigid[i] = speeds[i] < options.stationary_speed || planted;
            }
            // Keep runs of at least the minimum duration; merge gaps shorter than a few frames.
            let min_len = ((options.min_stationary_s / path.frame_time).ceil() as usize).max(2);
            close_gaps(&mut rigid, 3);
            drop_short_runs(&mut rigid, min_len);
        }
        for r in &path.rigid {
            if n > 0 && r[0] < n {
                for flag in &mut rigid[r[0]..=r[1].min(n - 1)] {
                    *flag = true;
                }
            }
        }
        let mut runs = Vec::new();
        let mut i = 0;
        while i < n {
            if rigid[i] {
                let a = i;
                while i + 1 < n && rigid[i + 1] {
                    i += 1;
                }
                runs.push([a, i]);
            }
            i += 1;
        }
        let mut run_of = vec![None; n];
        for (k, r) in runs.iter().enumerate() {
            for slot in &mut run_of[r[0]..=r[1]] {
                *slot = Some(k);
            }
        }
        let extent_ok = {
            let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
            for p in &path.points {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
            n > 1 && (hi - lo).length() >= options.anchor_separation
        };
        let mut anchors = Vec::with_capacity(runs.len());
        let mut whole = !extent_ok || runs.first().is_some_and(|r| r[0] == 0 && r[1] == n - 1);
        if !whole {
            for r in &runs {
                let a = find_anchors(&path.points, &run_of, *r, options.anchor_separation);
                if a.is_none() {
                    whole = true;
                }
                anchors.push(a);
            }
        }
        if whole {
            return Self {
                runs: vec![[0, n.saturating_sub(1)]],
                anchors: vec![None],
                run_of: vec![Some(0); n],
                whole: true,
            };
        }
        Self {
            runs,
            anchors,
            run_of,
            whole: false,
        }
    }

    /// Whether frame `i` is rigid.
    #[must_use]
    pub(crate) fn is_rigid(&self, i: usize) -> bool {
        self.run_of.get(i).is_some_and(Option::is_some)
    }
}

fn close_gaps(flags: &mut [bool], max_gap: usize) {
    let n = flags.len();
    let mut i = 0;
    while i < n {
        if flags[i] {
            i += 1;
        } else {
            let a = i;
            while i < n && !flags[i] {
                i += 1;
            }
            // Gap [a, i) between two rigid frames.
            if a > 0 && i < n && i - a <= max_gap {
                flags[a..i].iter_mut().for_each(|f| *f = true);
            }
        }
    }
}

fn drop_short_runs(flags: &mut [bool], min_len: usize) {
    let n = flags.len();
    let mut i = 0;
    while i < n {
        if flags[i] {
            let a = i;
            while i < n && flags[i] {
                i += 1;
            }
            if i - a < min_len {
                flags[a..i].iter_mut().for_each(|f| *f = false);
            }
        } else {
            i += 1;
        }
    }
}

/// Two non-rigid frames around (or beside) run `[a, b]`, at least `sep` apart if possible.
///
/// First choice: the frames just outside the run, widened on both sides until they are `sep` apart (both
/// on one side for a run at a path's end). If that pair is a poor frame for the run — its segment short
/// against the run's distance from it, as for a character that walks up, stops and walks back the way it
/// came (CMU `19_01`), where both sides meet in nearly the same place — a pair on one side of the run is
/// taken instead when it conditions the run's rows better.
fn find_anchors(
    points: &[DVec2],
    run_of: &[Option<usize>],
    run: [usize; 2],
    sep: f64,
) -> Option<(usize, usize)> {
    let first = straddling_anchors(points, run_of, run, sep)?;
    let cost = |(lo, hi): (usize, usize)| -> f64 {
        let len = (points[hi] - points[lo]).length();
        (run[0]..=run[1])
            .map(|i| (points[i] - points[lo]).length())
            .fold(0.0, f64::max)
            / len.max(1e-12)
    };
    let c0 = cost(first);
    if c0 <= 3.0 {
        return Some(first);
    }
    let n = points.len();
    let free = |i: usize| run_of[i].is_none();
    let before: Vec<usize> = (run[0].saturating_sub(ANCHOR_REACH)..run[0])
        .rev()
        .take_while(|i| free(*i))
        .collect();
    let after: Vec<usize> = (run[1] + 1..(run[1] + 1 + ANCHOR_REACH).min(n))
        .take_while(|i| free(*i))
        .collect();
    let mut best = (c0, first);
    let mut consider = |pair: (usize, usize)| {
        if (points[pair.1] - points[pair.0]).length() >= sep {
            let c = cost(pair);
            if c < best.0 {
                best = (c, pair);
            }
        }
    };
    if let Some(&hi) = before.first() {
        before[1..].iter().for_each(|&lo| consider((lo, hi)));
    }
    if let Some(&lo) = after.first() {
        after[1..].iter().for_each(|&hi| consider((lo, hi)));
    }
    Some(best.1)
}

/// How far (frames) one-sided anchor candidates are looked for.
const ANCHOR_REACH: usize = 45;

/// The frames just outside run `[a, b]`, widened until `sep` apart (see [`find_anchors`]).
fn straddling_anchors(
    points: &[DVec2],
    run_of: &[Option<usize>],
    run: [usize; 2],
    sep: f64,
) -> Option<(usize, usize)> {
    let n = points.len();
    let free = |i: usize| run_of[i].is_none();
    let mut lo = (run[0] > 0 && free(run[0] - 1)).then(|| run[0] - 1);
    let mut hi = (run[1] + 1 < n && free(run[1] + 1)).then(|| run[1] + 1);
    let step_down = |f: usize| -> Option<usize> { (f > 0 && free(f - 1)).then(|| f - 1) };
    let step_up = |f: usize| -> Option<usize> { (f + 1 < n && free(f + 1)).then(|| f + 1) };
    match (lo, hi) {
        (None, None) => return None,
        (Some(l), None) => {
            // Both anchors before the run: hi = l, lo walks down.
            hi = Some(l);
            lo = step_down(l);
            lo?;
        }
        (None, Some(h)) => {
            lo = Some(h);
            hi = step_up(h);
            hi?;
        }
        _ => {}
    }
    let (mut l, mut h) = (lo?, hi?);
    let before_run = h < run[0];
    let after_run = l > run[1];
    while (points[h] - points[l]).length() < sep {
        let moved = if before_run {
            step_down(l).map(|x| l = x).is_some()
        } else if after_run {
            step_up(h).map(|x| h = x).is_some()
        } else {
            let a = step_down(l).map(|x| l = x).is_some();
            let b = step_up(h).map(|x| h = x).is_some();
            a || b
        };
        if !moved {
            break;
        }
    }
    ((points[h] - points[l]).length() > 1e-9).then_some((l, h))
}

/// The stencil `f − 1, f + 1` of a frame (one-sided at a path's ends), widened on both sides until its
/// ends are at least `min_len` apart or it spans the path.
fn widened_stencil(points: &[DVec2], f: usize, min_len: f64) -> (usize, usize) {
    let n = points.len();
    let (mut lo, mut hi) = match f {
        0 => (0, 1.min(n - 1)),
        f if f == n - 1 => (f - 1, f),
        f => (f - 1, f + 1),
    };
    while (points[hi] - points[lo]).length() < min_len && (lo > 0 || hi + 1 < n) {
        lo = lo.saturating_sub(1);
        hi = (hi + 1).min(n - 1);
    }
    (lo, hi)
}

/// The phase-1 shape row (Eq. 4) of frame `i` of path `k` on the stencil `lo, hi`:
/// `p_i − p_lo − (xI + yR)(p_hi − p_lo) = 0` with `(x, y)` the original local coordinates of `p_i`;
/// `None` when the stencil's ends coincide.
fn shape_row(points: &[DVec2], k: usize, i: usize, lo: usize, hi: usize) -> Option<Row2> {
    let t = points[hi] - points[lo];
    if t.length() < 1e-12 {
        return None;
    }
    let (x, y) = local_coords(points[i] - points[lo], t);
    let l = local2(x, y);
    Some(
        Row2::default()
            .term(k, i, I2)
            .term(k, lo, add2(scale2(I2, -1.0), l))
            .term(k, hi, scale2(l, -1.0)),
    )
}

/// Row builder for one component: maps (path, frame, axis) to columns.
#[derive(Debug)]
struct Layout {
    /// Column base of each path in the component (or `usize::MAX` when not in it).
    base: Vec<usize>,
    n: usize,
}

impl Layout {
    fn col(&self, path: usize, frame: usize, axis: usize) -> usize {
        self.base[path] + 2 * frame + axis
    }

    /// Gauge rows: first differences `x_{i+1} − x_i` of the displacement along every path, per axis.
    /// Where the constraints leave a component free (a path held by a single pin may rotate and scale
    /// about it in the shape phase), the solver returns the exact solution that deforms least, so a
    /// moved pin translates its path rigidly.
    fn gauge(&self) -> RowMatrix {
        let mut bases: Vec<usize> = self
            .base
            .iter()
            .copied()
            .filter(|b| *b != usize::MAX)
            .collect();
        bases.sort_unstable();
        let mut g = RowMatrix::new();
        for (i, &b) in bases.iter().enumerate() {
            let end = bases.get(i + 1).copied().unwrap_or(self.n);
            let frames = (end - b) / 2;
            for f in 1..frames {
                for axis in 0..2 {
                    g.push(&[(b + 2 * f + axis, 1.0), (b + 2 * (f - 1) + axis, -1.0)]);
                }
            }
        }
        g
    }
}

/// One (2-D) linear row pair `Σ_k c_k · p_{path_k, frame_k}` with 2×2 coefficient blocks.
#[derive(Clone, Debug, Default)]
struct Row2 {
    /// `(path, frame, [[a, b], [c, d]])`: contributes `[a b; c d] · p` to the (x, z) rows. Inline storage:
    /// no row has more than four terms (a relative constraint: two points and a partner's stencil).
    slots: [(usize, usize, [[f64; 2]; 2]); 4],
    len: usize,
    /// Target `(x, z)` of `Σ c_k p_k` (in absolute coordinates).
    target: DVec2,
}

const I2: [[f64; 2]; 2] = [[1.0, 0.0], [0.0, 1.0]];

fn scale2(m: [[f64; 2]; 2], s: f64) -> [[f64; 2]; 2] {
    [[m[0][0] * s, m[0][1] * s], [m[1][0] * s, m[1][1] * s]]
}
fn add2(a: [[f64; 2]; 2], b: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    [
        [a[0][0] + b[0][0], a[0][1] + b[0][1]],
        [a[1][0] + b[1][0], a[1][1] + b[1][1]],
    ]
}
/// Matrix of `v ↦ x v + y R v` with `R(x, z) = (z, −x)`.
fn local2(x: f64, y: f64) -> [[f64; 2]; 2] {
    [[x, y], [-y, x]]
}
fn apply2(m: [[f64; 2]; 2], v: DVec2) -> DVec2 {
    DVec2::new(m[0][0] * v.x + m[0][1] * v.y, m[1][0] * v.x + m[1][1] * v.y)
}
fn rotation2(alpha: f64) -> [[f64; 2]; 2] {
    // Rotation by alpha about +Y expressed on (x, z): heading a ↦ a + alpha.
    let (s, c) = alpha.sin_cos();
    [[c, s], [-s, c]]
}

impl Row2 {
    fn term(mut self, path: usize, frame: usize, m: [[f64; 2]; 2]) -> Self {
        assert!(self.len < self.slots.len(), "a row has at most four terms");
        self.slots[self.len] = (path, frame, m);
        self.len += 1;
        self
    }
    fn terms(&self) -> &[(usize, usize, [[f64; 2]; 2])] {
        &self.slots[..self.len]
    }
    fn target(mut self, t: DVec2) -> Self {
        self.target = t;
        self
    }
    /// Pushes the two scalar rows' coefficients (scaled by `w`) into `mat`.
    fn push_lhs(&self, layout: &Layout, w: f64, mat: &mut RowMatrix) {
        for axis in 0..2 {
            let mut entries: [(usize, f64); 8] = [(0, 0.0); 8];
            let mut count = 0;
            for (k, f, m) in self.terms() {
                for (c, coef) in m[axis].iter().enumerate() {
                    if *coef != 0.0 {
                        entries[count] = (layout.col(*k, *f, c), coef * w);
                        count += 1;
                    }
                }
            }
            mat.push(&entries[..count]);
        }
    }
}

/// A constraint row in both phases. Phase 2 re-linearises relative constraints about the current
/// result: their rows become `p_i^a − p_j^b = R(Δ_j) o` (position) or `T_i^a = R(Δ_j) d` (direction),
/// where `o`/`d` is the original relation in the world and `Δ_j` the partner's heading change at frame
/// `j` (its rigid run's rotation, or the turn of its tangent). This keeps the relation in metres in the
/// partner's facing frame, where Eq. (1) alone would scale it with the partner's tangent length.
#[derive(Clone, Debug)]
struct Sample {
    /// The phase-1 row (the paper's Eq. 1 or 2 for relative constraints).
    row1: Row2,
    /// The phase-2 row; `None` when it is `row1`.
    relative: Option<Relative2>,
}

#[derive(Clone, Debug)]
struct Relative2 {
    /// Left-hand side of the phase-2 row (its target is set per solve).
    lhs: Row2,
    /// Original relation vector in the world.
    base: DVec2,
    /// Partner path and frame whose heading change rotates `base`.
    partner: (usize, usize),
}

impl Sample {
    fn plain(row1: Row2) -> Self {
        Self {
            row1,
            relative: None,
        }
    }
}

/// Where each user constraint's rows are, to update right-hand sides and name conflicts.
#[derive(Clone, Debug)]
struct ConstraintRows {
    /// Index in the caller's list.
    index: usize,
    /// Soft row pairs (indices into the component's soft `Row2` list) and hard ones.
    soft: Vec<usize>,
    hard: Vec<usize>,
}

/// One independent system: paths linked by relative constraints.
#[derive(Debug)]
pub(crate) struct Component {
    paths: Vec<usize>,
    layout: Layout,
    /// Phase-1 rows: shape (soft, weight 1), rigid (hard), then constraint rows.
    soft1: Vec<(Row2, f64)>,
    hard1: Vec<Row2>,
    /// Phase-2 constraint rows are the same `Row2`s; phase-2 shape rows are built per solve.
    soft_constraint_rows: Vec<(Row2, f64)>,
    hard_constraint_rows: Vec<Row2>,
    /// Phase-2 forms of the constraint rows (parallel to the two lists above).
    soft_relative2: Vec<Option<Relative2>>,
    hard_relative2: Vec<Option<Relative2>>,
    constraint_rows: Vec<ConstraintRows>,
    /// Assembled and factored phases, reused while only targets move.
    phase1: Option<Phase>,
    phase2: Option<Phase>,
    /// Factorisations taken over from a previous structure, reused if their pattern matches.
    adopted: (Option<Kkt>, Option<Kkt>),
    /// Phase-1 row values at the original paths (the base point of every phase-1 solve).
    at1: Option<Based>,
    /// Phase-2 structural rows (second differences, soft) and rigid rows (hard), as matrices of `Row2`
    /// without targets.
    shape2: Vec<(usize, usize, bool, f64)>,
    rigid2: Vec<(usize, usize)>,
}

/// Result of the spatial solve for one path.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SpatialPath {
    /// Final points (after phase 2).
    pub points: Vec<DVec2>,
    /// Phase-1 points.
    pub phase1: Vec<DVec2>,
    /// Rigid frames.
    pub rigid: Vec<bool>,
    /// Rotation `α` of each rigid run's frames (radians), per frame.
    pub rigid_rotation: Vec<Option<f64>>,
    /// Frames flagged for tangent flipping.
    pub flipped: Vec<bool>,
}

/// Energies and residuals of a spatial solve.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SpatialStats {
    /// Phase-1 shape energy `Σ ‖A p̄‖²` (m²).
    pub shape: f64,
    /// Phase-2 scale energy `Σ ‖Â p̂ − â‖²` (m²).
    pub scale: f64,
    /// Per path, its share of `shape + scale` (the rows of its own shape and scale terms), m².
    pub path_energy: Vec<f64>,
    /// Largest hard-row residual (m).
    pub hard_max: f64,
    /// Root mean square of the (unweighted) soft constraint residuals (m).
    pub soft_rms: f64,
    /// Number of soft constraint rows.
    pub soft_rows: usize,
    /// Number of hard rows (constraints and rigid segments).
    pub hard_rows: usize,
    /// Largest condition estimate of the factorisations (of the equilibrated matrices factored).
    pub condition: f64,
    /// Hard rows found to be combinations of others and met through them (both phases).
    pub dependent_rows: usize,
    /// Soft rows solved in the augmented block instead of the normal equations (both phases).
    pub heavy_rows: usize,
    /// Largest quasi-definite regularisation `δ / mean(diag MᵀM)` of the hard rows' block that was
    /// factored (refinement against the exact system removes it).
    pub quasi_definite: f64,
    /// Largest gauge weight `ε_g / mean(diag MᵀM)` factored (likewise removed by refinement; it only
    /// selects the least-deformation solution where the rows leave freedom).
    pub gauge: f64,
}

impl SpatialStats {
    fn note(&mut self, kkt: &Kkt) {
        self.condition = self.condition.max(kkt.condition());
        self.dependent_rows += kkt.dependent_rows();
        self.heavy_rows += kkt.heavy_rows();
        self.quasi_definite = self.quasi_definite.max(kkt.quasi_definite());
        self.gauge = self.gauge.max(kkt.gauge_regularisation());
    }
}

/// Spatial side of the editor: structure, cached factorisations and the latest result.
#[derive(Debug)]
pub(crate) struct SpatialSystem {
    pub(crate) rigid: Vec<RigidRuns>,
    pub(crate) components: Vec<Component>,
    /// The original points of every path.
    originals: Vec<Vec<DVec2>>,
}

fn local_coords(v: DVec2, t: DVec2) -> (f64, f64) {
    let l2 = t.length_squared();
    (v.dot(t) / l2, v.dot(rot_left(t)) / l2)
}

/// Local tangent stencil of `path` at `frame`.
fn stencil(points: &[DVec2], rigid: &RigidRuns, frame: usize, sep: f64) -> Stencil {
    if rigid.whole {
        return Stencil::Fixed(DVec2::Y);
    }
    if let Some(r) = rigid.run_of[frame]
        && let Some((lo, hi)) = rigid.anchors[r]
    {
        return Stencil::Frames { lo, hi };
    }
    let (lo, hi) = widened_stencil(points, frame, sep.min(1e-3));
    Stencil::Frames { lo, hi }
}

/// Largest residual (metres for paths, seconds for times) a hard constraint may keep in an accepted
/// solution: a tenth of a millimetre, far above rounding at [`MAX_COORDINATE`] (1e-10 m) and far below
/// anything visible.
pub const HARD_TOLERANCE: f64 = 1e-4;

/// Largest coordinate magnitude (metres) of a path point or a constraint target: a thousand kilometres.
/// Beyond it squared distances lose every digit a centimetre needs, so such input is taken as corrupt.
pub const MAX_COORDINATE: f64 = 1e6;

/// Largest time magnitude (seconds) of a path's start `t0` or a temporal constraint: about four months.
/// Frame instants `t0 + i·h` stay distinct at 1 ms steps up to about 1e12 s; 1e7 leaves room for warps.
pub const MAX_TIME: f64 = 1e7;

/// Largest weight of a soft constraint: beyond it a soft row outweighs a frame's shape row by more than
/// double precision can resolve (make the constraint hard instead).
pub const MAX_WEIGHT: f64 = 1e12;

/// Most constraint samples (frames of instant constraints plus samples of variational ones) in one
/// problem: each costs a few rows, and ten million rows would take gigabytes.
pub const MAX_CONSTRAINT_SAMPLES: usize = 1_000_000;

/// Checks every input before anything is indexed or allocated: paths (at least 3 finite points within
/// [`MAX_COORDINATE`], a positive frame time, `t0` within [`MAX_TIME`]) and constraints (paths and frames
/// that exist, a partner other than the path itself, weights in `(0, MAX_WEIGHT]`, finite targets within
/// the limits, at most [`MAX_CONSTRAINT_SAMPLES`] samples). `troupe solve`, scenes and the library all
/// come through here, so the formats cannot disagree.
pub fn validate(paths: &[PathSpec], constraints: &[Constraint]) -> Result<(), EditError> {
    for (k, p) in paths.iter().enumerate() {
        let bad = |message: String| EditError::Path { path: k, message };
        if p.points.len() < 3 {
            return Err(bad(format!(
                "needs at least 3 points, has {}",
                p.points.len()
            )));
        }
        if let Some(i) = p
            .points
            .iter()
            .position(|q| !(q.is_finite() && q.abs().max_element() <= MAX_COORDINATE))
        {
            return Err(bad(format!(
                "point {i} is not a finite coordinate within {MAX_COORDINATE:e} m"
            )));
        }
        if !(p.frame_time.is_finite() && p.frame_time > 1e-6 && p.frame_time <= 1e3) {
            return Err(bad(format!(
                "frame time {:e} s is not between 1e-6 and 1e3",
                p.frame_time
            )));
        }
        if !(p.t0.is_finite() && p.t0.abs() <= MAX_TIME) {
            return Err(bad(format!(
                "t0 {} s is not within ±{MAX_TIME:e} s",
                short_number(p.t0)
            )));
        }
    }
    validate_constraints(paths, constraints)
}

/// The constraint half of [`validate`], for constraints over paths already checked (a drag's new
/// target): it does not scan the paths' points.
pub fn validate_constraints(
    paths: &[PathSpec],
    constraints: &[Constraint],
) -> Result<(), EditError> {
    let n = |k: &usize| paths.get(*k).map(|p| p.points.len());
    let mut samples = 0usize;
    for (index, c) in constraints.iter().enumerate() {
        let fail = |message: String| invalid(index, c, message);
        if c.is_scene_only() {
            return Err(fail(
                "needs a scene (a prop's rest pose or a skeleton's joint): the path solver does not take it"
                    .into(),
            ));
        }
        for k in std::iter::once(c.path()).chain(c.other()) {
            if n(&k).is_none() {
                return Err(fail(format!(
                    "path {k} does not exist ({} paths)",
                    paths.len()
                )));
            }
        }
        if c.other() == Some(c.path()) {
            return Err(fail(
                "a relative constraint needs two different paths".into(),
            ));
        }
        c.check_values().map_err(|f| fail(f.message))?;
        c.check_frames(n, |k| format!("path {k}"))
            .map_err(|f| fail(f.message))?;
        samples = samples.saturating_add(match c.frames() {
            None | Some(Frames::Instant { .. }) => 1,
            Some(Frames::Range {
                frames: [a, b],
                sample_every,
            }) => (b - a) / (*sample_every).max(1) + 2,
        });
        if samples > MAX_CONSTRAINT_SAMPLES {
            return Err(fail(format!(
                "the constraints reach {samples} samples, more than the limit of {MAX_CONSTRAINT_SAMPLES}"
            )));
        }
    }
    Ok(())
}

impl SpatialSystem {
    /// Builds the structure (components, rows, factorisations) for `paths` under `constraints`.
    #[allow(clippy::too_many_lines)]
    pub(crate) fn build(
        paths: &[PathSpec],
        constraints: &[Constraint],
        options: &Options,
    ) -> Result<Self, EditError> {
        validate(paths, constraints)?;
        let np = paths.len();
        for (k, p) in paths.iter().enumerate() {
            if p.points.len() < 3 {
                return Err(EditError::Path {
                    path: k,
                    message: format!("needs at least 3 points, has {}", p.points.len()),
                });
            }
            let good_time = p.frame_time.is_finite()
                && p.frame_time > 0.0
                && p.steps.as_ref().is_none_or(|s| {
                    s.len() + 1 == p.points.len() && s.iter().all(|x| x.is_finite() && *x > 0.0)
                });
            if !good_time || !p.points.iter().all(|q| q.is_finite()) {
                return Err(EditError::Path {
                    path: k,
                    message: "points, frame time and steps must be finite (steps positive, one fewer than points)".into(),
                });
            }
        }
        let rigid: Vec<RigidRuns> = paths
            .iter()
            .map(|p| RigidRuns::detect(p, options))
            .collect();
        // Union-find over paths linked by relative constraints.
        let mut parent: Vec<usize> = (0..np).collect();
        let mut constrained = vec![false; np];
        for c in constraints.iter().filter(|c| !c.is_temporal()) {
            let a = c.path();
            constrained[a] = true;
            if let Some(b) = c.other() {
                constrained[b] = true;
                let (ra, rb) = (
                    union_find_root(&mut parent, a),
                    union_find_root(&mut parent, b),
                );
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
        let mut groups: std::collections::BTreeMap<usize, Vec<usize>> =
            std::collections::BTreeMap::new();
        for (k, &linked) in constrained.iter().enumerate() {
            if linked {
                let r = union_find_root(&mut parent, k);
                groups.entry(r).or_default().push(k);
            }
        }
        let originals: Vec<Vec<DVec2>> = paths.iter().map(|p| p.points.clone()).collect();
        let mut components = Vec::new();
        for (_, members) in groups {
            let mut base = vec![usize::MAX; np];
            let mut n = 0;
            for &k in &members {
                base[k] = n;
                n += 2 * paths[k].points.len();
            }
            let layout = Layout { base, n };
            let mut soft1 = Vec::new();
            let mut hard1 = Vec::new();
            let mut shape2 = Vec::new();
            let mut rigid2 = Vec::new();
            for &k in &members {
                let pts = &paths[k].points;
                let rr = &rigid[k];
                let nk = pts.len();
                for i in 0..nk {
                    if rr.whole {
                        if i > 0 {
                            // Translation only: p_i − p_{i−1} = original difference (hard).
                            hard1.push(
                                Row2::default()
                                    .term(k, i, I2)
                                    .term(k, i - 1, scale2(I2, -1.0))
                                    .target(pts[i] - pts[i - 1]),
                            );
                            rigid2.push((k, i - 1));
                        }
                        continue;
                    }
                    if let Some(r) = rr.run_of[i] {
                        let Some((lo, hi)) = rr.anchors[r] else {
                            continue;
                        };
                        let (x, y) = local_coords(pts[i] - pts[lo], pts[hi] - pts[lo]);
                        // p_i − p_lo − (xI + yR)(p_hi − p_lo) = 0
                        let l = local2(x, y);
                        let row = Row2::default()
                            .term(k, i, I2)
                            .term(k, lo, add2(scale2(I2, -1.0), l))
                            .term(k, hi, scale2(l, -1.0));
                        hard1.push(row);
                        if i < rr.runs[r][1] {
                            rigid2.push((k, i));
                        }
                        continue;
                    }
                    if i == 0 || i == nk - 1 {
                        continue;
                    }
                    let Stencil::Frames { lo, hi } = stencil(pts, rr, i, options.anchor_separation)
                    else {
                        continue;
                    };
                    if let Some(row) = shape_row(pts, k, i, lo, hi) {
                        soft1.push((row, 1.0));
                    }
                }
                // A run's own frames carry rigid rows instead of shape rows, so the stretch beside a
                // run hangs on it by a single point and would turn freely about it (a walk-in that
                // does not follow its standing run) — unless that side holds the run's anchors, which
                // tie it already. One shape row centred on such an end of a run, reaching into the free
                // frames, carries the run's turn into its neighbours; it is similarity-invariant, so a
                // run that moves rigidly meets it exactly.
                for (r, run) in rr.runs.iter().enumerate() {
                    let Some((lo, hi)) = rr.anchors[r] else {
                        continue;
                    };
                    let anchored = |f: usize| f == lo || f == hi;
                    let mut ends = Vec::with_capacity(2);
                    if run[0] > 0 && !rr.is_rigid(run[0] - 1) && !anchored(run[0] - 1) {
                        ends.push(run[0]);
                    }
                    if run[1] + 1 < nk
                        && !rr.is_rigid(run[1] + 1)
                        && !anchored(run[1] + 1)
                        && run[1] != run[0]
                    {
                        ends.push(run[1]);
                    }
                    for f in ends {
                        let (lo, hi) = widened_stencil(pts, f, options.anchor_separation.min(1e-3));
                        if let Some(row) = shape_row(pts, k, f, lo, hi) {
                            soft1.push((row, 1.0));
                        }
                    }
                }
                // Eq. (7) rows: each segment keeps its rescaled phase-1 vector (first differences, weight
                // 1) and the correction stays smooth (second differences, weight `scale_smoothing`).
                for i in 0..nk - 1 {
                    if !(rr.is_rigid(i) && rr.is_rigid(i + 1)) {
                        shape2.push((k, i, false, 1.0));
                    }
                    if i > 0
                        && options.scale_smoothing > 0.0
                        && !(rr.is_rigid(i) && rr.is_rigid(i - 1) && rr.is_rigid(i + 1))
                    {
                        shape2.push((k, i, true, options.scale_smoothing));
                    }
                }
            }
            // User constraint rows.
            let mut soft_constraint_rows = Vec::new();
            let mut hard_constraint_rows = Vec::new();
            let mut soft_relative2 = Vec::new();
            let mut hard_relative2 = Vec::new();
            let mut constraint_rows = Vec::new();
            for (index, c) in constraints.iter().enumerate() {
                if c.is_temporal() || layout.base[c.path()] == usize::MAX {
                    continue;
                }
                let rows = constraint_rows2(index, c, paths, &originals, &rigid, options)?;
                let strength = c.strength();
                let mut cr = ConstraintRows {
                    index,
                    soft: Vec::new(),
                    hard: Vec::new(),
                };
                let n_rows = rows.len();
                for (s, sample) in rows.into_iter().enumerate() {
                    let boundary = s == 0 || s + 1 == n_rows;
                    if strength.hard && boundary {
                        cr.hard.push(hard_constraint_rows.len());
                        hard_constraint_rows.push(sample.row1);
                        hard_relative2.push(sample.relative);
                    } else {
                        let w = soft_weight(strength, paths[c.path()].frame_time);
                        cr.soft.push(soft_constraint_rows.len());
                        soft_constraint_rows.push((sample.row1, w));
                        soft_relative2.push(sample.relative);
                    }
                }
                constraint_rows.push(cr);
            }
            // Gauge: the shape rows of Eq. (3) are invariant under a turn and a scaling of each path, so a
            // component held by a single pinned frame (and no direction pin) would be fixed only by the
            // tiny Tikhonov term, whose 1/ε amplification ruins the factorisation. Such a component gets,
            // per path, one soft row keeping its first-to-last vector: a translation still meets every row,
            // so the answer is the expected one (the path moves rigidly with its pin), now well-posed.
            let mut pinned_frames = std::collections::BTreeSet::new();
            let mut directed = false;
            for c in constraints
                .iter()
                .filter(|c| !c.is_temporal() && layout.base[c.path()] != usize::MAX)
            {
                match c {
                    Constraint::PinPosition {
                        character: path,
                        frames,
                        ..
                    } => {
                        for f in frames.samples() {
                            pinned_frames.insert((*path, f));
                        }
                    }
                    Constraint::PinDirection { .. } => directed = true,
                    _ => {}
                }
            }
            if pinned_frames.is_empty() {
                // Nothing places the component: keep the first path's first frame softly where it was.
                let k = members[0];
                let row = Row2::default().term(k, 0, I2).target(paths[k].points[0]);
                soft1.push((row, 1e-3));
            }
            if (pinned_frames.is_empty() || !directed) && pinned_frames.len() < 2 {
                for &k in &members {
                    let pts = &paths[k].points;
                    let last = pts.len() - 1;
                    if !rigid[k].whole {
                        let row = Row2::default()
                            .term(k, last, I2)
                            .term(k, 0, scale2(I2, -1.0))
                            .target(pts[last] - pts[0]);
                        soft1.push((row, 1.0));
                    }
                }
            }
            components.push(Component {
                paths: members,
                layout,
                soft1,
                hard1,
                soft_constraint_rows,
                hard_constraint_rows,
                soft_relative2,
                hard_relative2,
                constraint_rows,
                phase1: None,
                phase2: None,
                adopted: (None, None),
                at1: None,
                shape2,
                rigid2,
            });
        }
        Ok(Self {
            rigid,
            components,
            originals,
        })
    }

    /// Solves both phases for every component. Factorisations are made when missing and reused otherwise.
    pub(crate) fn solve(
        &mut self,
        paths: &[PathSpec],
        options: &Options,
    ) -> Result<(Vec<SpatialPath>, SpatialStats), EditError> {
        let originals = &self.originals;
        let mut out: Vec<SpatialPath> = paths
            .iter()
            .zip(&self.rigid)
            .map(|(p, r)| SpatialPath {
                points: p.points.clone(),
                phase1: p.points.clone(),
                rigid: (0..p.points.len()).map(|i| r.is_rigid(i)).collect(),
                rigid_rotation: (0..p.points.len())
                    .map(|i| r.is_rigid(i).then_some(0.0))
                    .collect(),
                flipped: vec![false; p.points.len()],
            })
            .collect();
        let mut stats = SpatialStats {
            path_energy: vec![0.0; paths.len()],
            ..SpatialStats::default()
        };
        let mut soft_sq = 0.0;
        for comp in &mut self.components {
            solve_component(
                comp,
                originals,
                &self.rigid,
                &mut out,
                &mut stats,
                &mut soft_sq,
            )?;
        }
        stats.soft_rms = if stats.soft_rows > 0 {
            (soft_sq / stats.soft_rows as f64).sqrt()
        } else {
            0.0
        };
        for (k, sp) in out.iter_mut().enumerate() {
            sp.flipped = detect_flips(
                &originals[k],
                &sp.points,
                &self.rigid[k],
                options.flip_threshold_deg.to_radians(),
            );
        }
        Ok((out, stats))
    }

    /// Takes over the factorisations of `old` for components over the same paths (their patterns are
    /// checked before reuse, so a changed structure simply refactors).
    pub(crate) fn adopt_factors(&mut self, old: SpatialSystem) {
        for (new, old) in self.components.iter_mut().zip(old.components) {
            if new.paths == old.paths {
                new.adopted = (old.phase1.map(|p| p.kkt), old.phase2.map(|p| p.kkt));
            }
        }
    }

    /// Replaces the target of constraint `index` (rows keep their coefficients: right-hand side only).
    ///
    /// Returns `false` when the constraint's coefficients depend on the target (relative constraints with
    /// an offset or angle), in which case the caller rebuilds.
    pub(crate) fn retarget(
        &mut self,
        index: usize,
        constraint: &Constraint,
        paths: &[PathSpec],
        options: &Options,
    ) -> Result<bool, EditError> {
        if matches!(
            constraint,
            Constraint::RelativePosition { .. } | Constraint::RelativeDirection { .. }
        ) {
            return Ok(false);
        }
        let originals = &self.originals;
        for comp in &mut self.components {
            let Some(cr) = comp.constraint_rows.iter().find(|c| c.index == index) else {
                continue;
            };
            let rows = constraint_rows2(index, constraint, paths, originals, &self.rigid, options)?;
            let n_rows = rows.len();
            if n_rows != cr.soft.len() + cr.hard.len() {
                return Ok(false);
            }
            let strength = constraint.strength();
            let (mut si, mut hi) = (0, 0);
            for (s, sample) in rows.into_iter().enumerate() {
                let row = sample.row1;
                let boundary = s == 0 || s + 1 == n_rows;
                if strength.hard && boundary {
                    comp.hard_constraint_rows[cr.hard[hi]].target = row.target;
                    hi += 1;
                } else {
                    comp.soft_constraint_rows[cr.soft[si]].0.target = row.target;
                    si += 1;
                }
            }
            return Ok(true);
        }
        Ok(true)
    }
}

/// Row weight of a soft constraint: `weight · h`.
fn soft_weight(strength: &Strength, frame_time: f64) -> f64 {
    strength.weight * frame_time
}

fn invalid(index: usize, c: &Constraint, message: impl Into<String>) -> EditError {
    EditError::Invalid {
        index,
        kind: c.kind(),
        message: message.into(),
    }
}

/// Facing unit vector of `path` at `frame` (facing heading, or tangent direction).
fn facing_dir(
    path: &PathSpec,
    points: &[DVec2],
    rigid: &RigidRuns,
    frame: usize,
    sep: f64,
) -> DVec2 {
    if let Some(f) = path.facings.as_ref().and_then(|f| f.get(frame)) {
        return DVec2::new(f.sin(), f.cos());
    }
    match stencil(points, rigid, frame, sep) {
        Stencil::Frames { lo, hi } => (points[hi] - points[lo]).normalize_or(DVec2::Y),
        Stencil::Fixed(d) => d,
    }
}

/// Builds the `Row2`s of one constraint (one per sample frame).
#[allow(clippy::too_many_lines)]
fn constraint_rows2(
    index: usize,
    c: &Constraint,
    paths: &[PathSpec],
    originals: &[Vec<DVec2>],
    rigid: &[RigidRuns],
    options: &Options,
) -> Result<Vec<Sample>, EditError> {
    let sep = options.anchor_separation;
    let check_path = |k: usize| -> Result<(), EditError> {
        if k < paths.len() {
            Ok(())
        } else {
            Err(invalid(
                index,
                c,
                format!("path {k} does not exist ({} paths)", paths.len()),
            ))
        }
    };
    let check_frames = |k: usize, frames: &Frames| -> Result<Vec<usize>, EditError> {
        let n = paths[k].points.len();
        if let Frames::Range {
            frames: [a, b],
            sample_every,
        } = frames
            && (a >= b || *sample_every == 0)
        {
            return Err(invalid(
                index,
                c,
                format!("frame range [{a}, {b}] every {sample_every} is empty"),
            ));
        }
        let (_, b) = frames.bounds();
        if b >= n {
            return Err(invalid(
                index,
                c,
                format!("frame {b} out of range 0..{n} for path {k}"),
            ));
        }
        Ok(frames.samples())
    };
    let tangent = |k: usize, f: usize| -> (Stencil, DVec2) {
        let st = stencil(&originals[k], &rigid[k], f, sep);
        let t = match st {
            Stencil::Frames { lo, hi } => originals[k][hi] - originals[k][lo],
            Stencil::Fixed(d) => d,
        };
        (st, t)
    };
    // Σ terms representing the stencil vector T of path k (zero terms for a fixed stencil).
    let stencil_terms = |row: Row2, k: usize, st: Stencil, m: [[f64; 2]; 2]| -> Row2 {
        match st {
            Stencil::Frames { lo, hi } => row.term(k, hi, m).term(k, lo, scale2(m, -1.0)),
            Stencil::Fixed(_) => row,
        }
    };
    // Samples of a relative constraint, with the partner's frames (which advance with them) checked.
    let partner_frames = |path: usize,
                          frames: &Frames,
                          other: usize,
                          other_frame: usize|
     -> Result<(Vec<usize>, usize), EditError> {
        let samples = check_frames(path, frames)?;
        let (first, last) = frames.bounds();
        let n_other = paths[other].points.len();
        let last_other = other_frame.saturating_add(last - first);
        if last_other >= n_other {
            return Err(invalid(
                index,
                c,
                format!("partner frame {last_other} out of range 0..{n_other} for path {other}"),
            ));
        }
        Ok((samples, first))
    };
    check_path(c.path())?;
    if let Some(o) = c.other() {
        check_path(o)?;
        if o == c.path() {
            return Err(invalid(
                index,
                c,
                "a relative constraint needs two different paths",
            ));
        }
    }
    let mut rows = Vec::new();
    match c {
        Constraint::PinPosition {
            character: path,
            frames,
            target,
            ..
        } => {
            if !target.is_finite() {
                return Err(invalid(index, c, "target must be finite"));
            }
            for f in check_frames(*path, frames)? {
                rows.push(Sample::plain(
                    Row2::default().term(*path, f, I2).target(*target),
                ));
            }
        }
        Constraint::PinDirection {
            character: path,
            frames,
            direction,
            ..
        } => {
            if !(direction.is_finite() && direction.length() > 1e-12) {
                return Err(invalid(
                    index,
                    c,
                    "direction must be a finite non-zero vector",
                ));
            }
            if rigid[*path].whole {
                return Err(invalid(
                    index,
                    c,
                    format!("path {path} never moves: it has no tangent to direct"),
                ));
            }
            for f in check_frames(*path, frames)? {
                let (st, t) = tangent(*path, f);
                let d = direction.normalize() * t.length();
                rows.push(Sample::plain(
                    stencil_terms(Row2::default(), *path, st, I2).target(d),
                ));
            }
        }
        Constraint::RelativePosition {
            character: path,
            frames,
            other,
            other_frame,
            offset,
            ..
        } => {
            let (samples, first) = partner_frames(*path, frames, *other, *other_frame)?;
            if let Some(o) = offset
                && !o.is_finite()
            {
                return Err(invalid(index, c, "offset must be finite"));
            }
            for f in samples {
                let j = other_frame + (f - first);
                let (st, t) = tangent(*other, j);
                let world_offset = match offset {
                    None => originals[*path][f] - originals[*other][j],
                    Some(o) => {
                        let fwd =
                            facing_dir(&paths[*other], &originals[*other], &rigid[*other], j, sep);
                        fwd * o.x + rot_left(fwd) * o.y
                    }
                };
                // p_i^a − p_j^b − (c_x I + c_y R) T = 0, or with a fixed partner frame p_i^a − p_j^b = offset.
                let lhs = Row2::default()
                    .term(*path, f, I2)
                    .term(*other, j, scale2(I2, -1.0));
                rows.push(match st {
                    Stencil::Frames { .. } => {
                        let (cx, cy) = local_coords(world_offset, t);
                        Sample {
                            row1: stencil_terms(
                                lhs.clone(),
                                *other,
                                st,
                                scale2(local2(cx, cy), -1.0),
                            ),
                            relative: Some(Relative2 {
                                lhs,
                                base: world_offset,
                                partner: (*other, j),
                            }),
                        }
                    }
                    Stencil::Fixed(_) => Sample::plain(lhs.target(world_offset)),
                });
            }
        }
        Constraint::RelativeDirection {
            character: path,
            frames,
            other,
            other_frame,
            angle,
            ..
        } => {
            let (samples, first) = partner_frames(*path, frames, *other, *other_frame)?;
            if rigid[*path].whole {
                return Err(invalid(
                    index,
                    c,
                    format!("path {path} never moves: it has no tangent to direct"),
                ));
            }
            if let Some(a) = angle
                && !a.is_finite()
            {
                return Err(invalid(index, c, "angle must be finite"));
            }
            for f in samples {
                let j = other_frame + (f - first);
                let (sa, ta) = tangent(*path, f);
                let (sb, tb) = tangent(*other, j);
                let d = match angle {
                    None => local_coords(ta, tb),
                    Some(a) => {
                        let s = ta.length() / tb.length();
                        (s * a.cos(), s * a.sin())
                    }
                };
                let lhs = stencil_terms(Row2::default(), *path, sa, I2);
                rows.push(match sb {
                    Stencil::Frames { .. } => Sample {
                        row1: stencil_terms(
                            lhs.clone(),
                            *other,
                            sb,
                            scale2(local2(d.0, d.1), -1.0),
                        ),
                        relative: Some(Relative2 {
                            lhs,
                            base: apply2(local2(d.0, d.1), tb),
                            partner: (*other, j),
                        }),
                    },
                    Stencil::Fixed(v) => Sample::plain(lhs.target(apply2(local2(d.0, d.1), v))),
                });
            }
        }
        // Temporal rows are the time warp's; scene-only kinds never pass `validate`.
        Constraint::AbsoluteTime { .. }
        | Constraint::Duration { .. }
        | Constraint::Sync { .. }
        | Constraint::PropRelative { .. }
        | Constraint::EndEffector { .. } => {}
    }
    Ok(rows)
}

/// The error for a failed phase: a conflict named by the user constraints (and rigid stretches) whose
/// hard rows combine to `0 = residual` (the certificate of [`crate::solver::sparse::Kkt`]'s rank analysis),
/// or a numerical failure that is not a conflict.
///
/// `rigid_at(j)` gives the path and frame of the phase's `j`-th rigid row pair (they come first).
fn phase_error(
    comp: &Component,
    phase: &str,
    err: &KktError,
    rigid_count: usize,
    rigid_at: &dyn Fn(usize) -> (usize, usize),
) -> EditError {
    match err {
        KktError::Conflict { rows, residual } => {
            let mut owner = vec![usize::MAX; comp.hard_constraint_rows.len()];
            for cr in &comp.constraint_rows {
                for &h in &cr.hard {
                    if let Some(o) = owner.get_mut(h) {
                        *o = cr.index;
                    }
                }
            }
            let mut constraints = Vec::new();
            let mut stretches: Vec<(usize, usize)> = Vec::new();
            for &r in rows {
                let pair = r / 2;
                if pair < rigid_count {
                    stretches.push(rigid_at(pair));
                } else if let Some(&c) = owner.get(pair - rigid_count)
                    && c != usize::MAX
                {
                    constraints.push(c);
                }
            }
            constraints.sort_unstable();
            constraints.dedup();
            stretches.sort_unstable();
            stretches.dedup_by_key(|s| s.0);
            EditError::Conflict {
                constraints,
                rigid: stretches,
                detail: format!("{phase}: their hard rows combine to 0 = {residual:.3e} m"),
            }
        }
        other => EditError::Unsolved {
            detail: format!("{phase}: {other}"),
        },
    }
}

fn shape_error(comp: &Component, e: &KktError) -> EditError {
    let at = |j: usize| {
        comp.hard1
            .get(j)
            .map_or((0, 0), |r| (r.terms()[0].0, r.terms()[0].1))
    };
    phase_error(comp, "shape phase", e, comp.hard1.len(), &at)
}

fn scale_error(comp: &Component, e: &KktError) -> EditError {
    let at = |j: usize| comp.rigid2.get(j).copied().unwrap_or((0, 0));
    phase_error(comp, "scale phase", e, comp.rigid2.len(), &at)
}

/// Row values `M p` and `H p` at the base point of a solve (computed once, reused across rounds).
#[derive(Debug)]
struct Based {
    soft: Vec<f64>,
    hard: Vec<f64>,
}

impl Phase {
    fn at(&self, p: &[f64]) -> Based {
        Based {
            soft: self.soft.mul(p),
            hard: self.hard.mul(p),
        }
    }
}

/// One assembled, factored phase: left-hand sides (weighted), the weight of every scalar soft row.
#[derive(Debug)]
struct Phase {
    soft: RowMatrix,
    weights: Vec<f64>,
    hard: RowMatrix,
    kkt: Kkt,
}

impl Phase {
    /// Assembles the left-hand sides of `soft` and `hard` rows and factors them, reusing `old`'s symbolic
    /// analysis when the pattern matches.
    fn new<'a>(
        layout: &Layout,
        soft: impl Iterator<Item = (&'a Row2, f64)>,
        hard: impl Iterator<Item = &'a Row2>,
        old: Option<Kkt>,
    ) -> Result<Self, KktError> {
        let mut sm = RowMatrix::new();
        let mut weights = Vec::new();
        for (row, w) in soft {
            row.push_lhs(layout, w, &mut sm);
            weights.extend([w, w]);
        }
        let mut hm = RowMatrix::new();
        for row in hard {
            row.push_lhs(layout, 1.0, &mut hm);
        }
        let kkt = match old {
            Some(mut k) if k.matches(layout.n, &sm, &hm) => k.refactor(&sm, &hm).map(|()| k)?,
            _ => Kkt::with_gauge(layout.n, &sm, &hm, Some(&layout.gauge()))?,
        };
        Ok(Self {
            soft: sm,
            weights,
            hard: hm,
            kkt,
        })
    }

    /// Solves for the displacement from `base` (stacked) given the row targets.
    fn solve(
        &self,
        soft_targets: &[DVec2],
        hard_targets: &[DVec2],
        base: &Based,
        refine: Refine,
        check: bool,
    ) -> Result<Vec<f64>, KktError> {
        let mut soft_rhs = base.soft.clone();
        for (r, t) in soft_targets.iter().enumerate() {
            let w = self.weights[2 * r];
            soft_rhs[2 * r] = w * t.x - soft_rhs[2 * r];
            soft_rhs[2 * r + 1] = w * t.y - soft_rhs[2 * r + 1];
        }
        let mut hard_rhs = base.hard.clone();
        for (r, t) in hard_targets.iter().enumerate() {
            hard_rhs[2 * r] = t.x - hard_rhs[2 * r];
            hard_rhs[2 * r + 1] = t.y - hard_rhs[2 * r + 1];
        }
        self.kkt
            .solve_with(&self.soft, &soft_rhs, &self.hard, &hard_rhs, refine, check)
            .map(|(x, _)| x)
    }

    /// Row values `M p` of the soft rows at stacked `p`, divided by their weights, as 2-vectors.
    fn soft_values(&self, p: &[f64]) -> Vec<DVec2> {
        let v = self.soft.mul(p);
        (0..v.len() / 2)
            .map(|r| DVec2::new(v[2 * r], v[2 * r + 1]) / self.weights[2 * r])
            .collect()
    }

    fn hard_values(&self, p: &[f64]) -> Vec<DVec2> {
        let v = self.hard.mul(p);
        (0..v.len() / 2)
            .map(|r| DVec2::new(v[2 * r], v[2 * r + 1]))
            .collect()
    }
}

fn stack(layout: &Layout, members: &[usize], pts: &[Vec<DVec2>]) -> Vec<f64> {
    let mut x = vec![0.0; layout.n];
    for &k in members {
        for (f, p) in pts[k].iter().enumerate() {
            x[layout.col(k, f, 0)] = p.x;
            x[layout.col(k, f, 1)] = p.y;
        }
    }
    x
}

fn add_displacement(
    layout: &Layout,
    members: &[usize],
    base: &[Vec<DVec2>],
    x: &[f64],
) -> Vec<Vec<DVec2>> {
    let mut out = base.to_vec();
    for &k in members {
        for (f, p) in out[k].iter_mut().enumerate() {
            *p += DVec2::new(x[layout.col(k, f, 0)], x[layout.col(k, f, 1)]);
        }
    }
    out
}

#[allow(clippy::too_many_lines)]
fn solve_component(
    comp: &mut Component,
    originals: &[Vec<DVec2>],
    rigid: &[RigidRuns],
    out: &mut [SpatialPath],
    stats: &mut SpatialStats,
    soft_sq: &mut f64,
) -> Result<(), EditError> {
    let x0 = stack(&comp.layout, &comp.paths, originals);
    // ---- Phase 1 (Eq. 4–6) ----
    if comp.phase1.is_none() {
        let old = comp.adopted.0.take();
        let phase = Phase::new(
            &comp.layout,
            comp.soft1
                .iter()
                .chain(&comp.soft_constraint_rows)
                .map(|(r, w)| (r, *w)),
            comp.hard1.iter().chain(&comp.hard_constraint_rows),
            old,
        );
        match phase {
            Ok(p) => {
                comp.at1 = Some(p.at(&x0));
                comp.phase1 = Some(p);
            }
            Err(e) => return Err(shape_error(comp, &e)),
        }
    }
    let soft_t1: Vec<DVec2> = comp
        .soft1
        .iter()
        .chain(&comp.soft_constraint_rows)
        .map(|(r, _)| r.target)
        .collect();
    let hard_t1: Vec<DVec2> = comp
        .hard1
        .iter()
        .chain(&comp.hard_constraint_rows)
        .map(|r| r.target)
        .collect();
    let (Some(phase1), Some(at1)) = (comp.phase1.as_ref(), comp.at1.as_ref()) else {
        unreachable!("assembled above")
    };
    stats.note(&phase1.kkt);
    // Phase 1 is solved in full at every update, drags included: a solve is one fixed linear map of
    // its targets (refined a fixed number of steps), so a drag step gives bit for bit the answer a
    // fresh solve of the state it reaches gives. (Updating along cached unit responses instead was
    // 5–30% cheaper but agreed with a fresh solve only to the rounding of each response, which the
    // weakly held stretches of a scene amplified to 1e-4 m.)
    let x1 = phase1
        .solve(
            &soft_t1,
            &hard_t1,
            at1,
            Refine::Fixed(crate::solver::sparse::REFINE_STEPS),
            true,
        )
        .map_err(|e| shape_error(comp, &e))?;
    let bar = add_displacement(&comp.layout, &comp.paths, originals, &x1);
    let bar_stack = stack(&comp.layout, &comp.paths, &bar);
    let shape_vals = phase1.soft_values(&bar_stack);
    for ((row, _), v) in comp.soft1.iter().zip(&shape_vals) {
        let e = v.length_squared();
        stats.shape += e;
        if let Some(pe) = stats.path_energy.get_mut(row.slots[0].0) {
            *pe += e;
        }
    }

    // ---- Phase 2 (Eq. 7) ----
    // Rotation of each rigid run, from its anchors' phase-1 turn.
    let run_alpha: Vec<Vec<f64>> = (0..rigid.len())
        .map(|k| {
            if comp.layout.base[k] == usize::MAX {
                return Vec::new();
            }
            rigid[k]
                .anchors
                .iter()
                .map(|a| match a {
                    Some((lo, hi)) => crate::body::path::unwrap_near(
                        crate::body::path::heading(bar[k][*hi] - bar[k][*lo])
                            - crate::body::path::heading(originals[k][*hi] - originals[k][*lo]),
                        0.0,
                    ),
                    None => 0.0,
                })
                .collect()
        })
        .collect();
    let alpha_at = |k: usize, i: usize| {
        rigid[k].run_of[i].map_or(0.0, |r| run_alpha[k].get(r).copied().unwrap_or(0.0))
    };
    if comp.phase2.is_none() {
        let shape_rows: Vec<(Row2, f64)> = comp
            .shape2
            .iter()
            .map(|&(k, i, second, w)| {
                let row = if second {
                    Row2::default()
                        .term(k, i + 1, I2)
                        .term(k, i, scale2(I2, -2.0))
                        .term(k, i - 1, I2)
                } else {
                    Row2::default()
                        .term(k, i + 1, I2)
                        .term(k, i, scale2(I2, -1.0))
                };
                (row, w)
            })
            .collect();
        let rigid_rows: Vec<Row2> = comp
            .rigid2
            .iter()
            .map(|&(k, i)| {
                Row2::default()
                    .term(k, i + 1, I2)
                    .term(k, i, scale2(I2, -1.0))
            })
            .collect();
        let lhs = |row: &Row2, rel: &Option<Relative2>| -> Row2 {
            rel.as_ref().map_or_else(|| row.clone(), |r| r.lhs.clone())
        };
        let soft_c: Vec<(Row2, f64)> = comp
            .soft_constraint_rows
            .iter()
            .zip(&comp.soft_relative2)
            .map(|((r, w), rel)| (lhs(r, rel), *w))
            .collect();
        let hard_c: Vec<Row2> = comp
            .hard_constraint_rows
            .iter()
            .zip(&comp.hard_relative2)
            .map(|(r, rel)| lhs(r, rel))
            .collect();
        let old = comp.adopted.1.take();
        let phase = Phase::new(
            &comp.layout,
            shape_rows.iter().chain(&soft_c).map(|(r, w)| (r, *w)),
            rigid_rows.iter().chain(&hard_c),
            old,
        )
        .map_err(|e| scale_error(comp, &e))?;
        comp.phase2 = Some(phase);
    }
    let Some(phase2) = comp.phase2.as_ref() else {
        unreachable!("assembled above")
    };
    stats.note(&phase2.kkt);
    // Targets: segments rescaled to their original lengths (Eq. 7) and rigid segments rotated by α.
    let mut soft_t2: Vec<DVec2> =
        Vec::with_capacity(comp.shape2.len() + comp.soft_constraint_rows.len());
    for &(k, i, second, _) in &comp.shape2 {
        let (o, b) = (&originals[k], &bar[k]);
        let vbar = |j: usize| -> DVec2 {
            let d = b[j + 1] - b[j];
            let len = d.length();
            if len < 1e-12 {
                o[j + 1] - o[j]
            } else {
                d * ((o[j + 1] - o[j]).length() / len)
            }
        };
        soft_t2.push(if second {
            vbar(i) - vbar(i - 1)
        } else {
            vbar(i)
        });
    }
    let shape_rows = soft_t2.len();
    let mut hard_t2: Vec<DVec2> = comp
        .rigid2
        .iter()
        .map(|&(k, i)| {
            apply2(
                rotation2(alpha_at(k, i)),
                originals[k][i + 1] - originals[k][i],
            )
        })
        .collect();
    let rigid_rows = hard_t2.len();
    // Heading change of path k at frame j in the current iterate.
    let delta = |k: usize, j: usize, cur: &[Vec<DVec2>]| -> f64 {
        let rr = &rigid[k];
        if rr.whole {
            return 0.0;
        }
        if rr.run_of[j].is_some() {
            return alpha_at(k, j);
        }
        match stencil(&originals[k], rr, j, 0.0) {
            Stencil::Frames { lo, hi } => crate::body::path::unwrap_near(
                crate::body::path::heading(cur[k][hi] - cur[k][lo])
                    - crate::body::path::heading(originals[k][hi] - originals[k][lo]),
                0.0,
            ),
            Stencil::Fixed(_) => 0.0,
        }
    };
    let target2 = |row: &Row2, rel: &Option<Relative2>, cur: &[Vec<DVec2>]| -> DVec2 {
        rel.as_ref().map_or(row.target, |r| {
            apply2(rotation2(delta(r.partner.0, r.partner.1, cur)), r.base)
        })
    };
    let relinearise = comp
        .soft_relative2
        .iter()
        .chain(&comp.hard_relative2)
        .any(Option::is_some);
    let rounds = if relinearise { 2 } else { 1 };
    let at_bar = phase2.at(&bar_stack);
    let mut hat = bar.clone();
    for round in 0..rounds {
        let last = round + 1 == rounds;
        soft_t2.truncate(shape_rows);
        soft_t2.extend(
            comp.soft_constraint_rows
                .iter()
                .zip(&comp.soft_relative2)
                .map(|((r, _), rel)| target2(r, rel, &hat)),
        );
        hard_t2.truncate(rigid_rows);
        hard_t2.extend(
            comp.hard_constraint_rows
                .iter()
                .zip(&comp.hard_relative2)
                .map(|(r, rel)| target2(r, rel, &hat)),
        );
        let x2 = phase2
            .solve(
                &soft_t2,
                &hard_t2,
                &at_bar,
                Refine::Converged(if last {
                    2 * crate::solver::sparse::REFINE_STEPS
                } else {
                    0
                }),
                last,
            )
            .map_err(|e| scale_error(comp, &e))?;
        hat = add_displacement(&comp.layout, &comp.paths, &bar, &x2);
    }
    let hat_stack = stack(&comp.layout, &comp.paths, &hat);
    let vals = phase2.soft_values(&hat_stack);
    for (r, (v, t)) in vals.iter().zip(&soft_t2).enumerate() {
        let e = (*v - *t).length_squared();
        if r < shape_rows {
            let w = phase2.weights[2 * r];
            stats.scale += w * w * e;
            if let Some(pe) = stats.path_energy.get_mut(comp.shape2[r].0) {
                *pe += w * w * e;
            }
        } else {
            *soft_sq += e;
            stats.soft_rows += 2;
        }
    }
    for (v, t) in phase2.hard_values(&hat_stack).iter().zip(&hard_t2) {
        stats.hard_max = stats.hard_max.max((*v - *t).abs().max_element());
    }
    stats.hard_rows += hard_t2.len() * 2;
    for &k in &comp.paths {
        out[k].points.clone_from(&hat[k]);
        out[k].phase1.clone_from(&bar[k]);
    }
    for &(k, i) in &comp.rigid2 {
        let alpha = alpha_at(k, i);
        out[k].rigid_rotation[i] = Some(alpha);
        out[k].rigid_rotation[i + 1] = Some(alpha);
    }
    Ok(())
}

/// Frames whose tangent turned abruptly relative to its neighbours' (Section 4.2, tangent flipping).
///
/// With `u_i = t̂_i · conj(t_i)` (complex numbers on the ground plane: the turn from the original to the
/// deformed tangent, `arg u_i = φ_i`), the jump `|φ_{i+1} − φ_i|` exceeds `threshold` exactly when
/// `Re(u_{i+1} conj(u_i)) < cos(threshold) · |u_{i+1}| |u_i|` — no trigonometry per frame.
fn detect_flips(
    original: &[DVec2],
    edited: &[DVec2],
    rigid: &RigidRuns,
    threshold: f64,
) -> Vec<bool> {
    let n = original.len();
    let mut flipped = vec![false; n];
    if n < 3 || rigid.whole {
        return flipped;
    }
    let cos_t = threshold.cos();
    let tangent = |p: &[DVec2], i: usize| -> DVec2 {
        match i {
            0 => p[1] - p[0],
            i if i == n - 1 => p[n - 1] - p[n - 2],
            i => p[i + 1] - p[i - 1],
        }
    };
    // u = t̂ · conj(t) with points (x, z) read as complex x + i z.
    let turn = |i: usize| -> Option<DVec2> {
        if rigid.is_rigid(i) {
            return None;
        }
        let (t0, t1) = (tangent(original, i), tangent(edited, i));
        let u = DVec2::new(t1.x * t0.x + t1.y * t0.y, t1.y * t0.x - t1.x * t0.y);
        (u.length_squared() > 1e-24).then_some(u)
    };
    let mut prev = turn(0);
    for i in 0..n - 1 {
        let next = turn(i + 1);
        if let (Some(a), Some(b)) = (prev, next) {
            let re = b.x * a.x + b.y * a.y;
            if re < cos_t * a.length() * b.length() {
                flipped[i] = true;
                flipped[i + 1] = true;
            }
        }
        prev = next;
    }
    flipped
}

#[cfg(test)]
mod tests;
