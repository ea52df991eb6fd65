//! The motion path of a clip: ground-plane points, directions relative to the path, and the residual.
//!
//! Section 3.1 of the paper represents a character's motion by its path `{(p_i, θ_i)}`: the pelvis
//! projected on the ground, `p_i ∈ ℝ²` (our `(x, z)`), and its facing direction `θ_i` measured in the
//! path's own frame, the tangent `t_i = p_{i+1} − p_{i−1}` and normal `n_i = R t_i`. Editing moves only the
//! points; the directions follow the deformed path (measured over a chord of at least
//! [`TURN_CHORD_M`], so that a slow frame's centimetre-long tangent does not set them).
//!
//! We split each frame's root transform `W_i` (world from root joint) as
//!
//! `W_i = F_i · E_i`,   `F_i = T(p_i) · R_y(φ_i + θ_i)`,
//!
//! where `φ_i` is the heading of the tangent `t_i`, `ψ_i = φ_i + θ_i` the body's facing (from the hip
//! joints: forward `= (left − right) × up`), and the residual `E_i = F_i^{-1} W_i` carries the height, the
//! tilt and the rest of the root rotation. [`RootPath::recompose`] rebuilds `W'_i = F'_i · E_i` from new
//! points `p'_i`; with the original points it returns the original transforms to rounding error.
//!
//! Degenerate tangents (a character standing still, `|t_i| / 2h` below a speed threshold) take the
//! heading interpolated linearly between the nearest good tangents (by angle, so opposite neighbours do
//! not cancel); a path that never moves uses the facing direction. Headings are unwrapped so that `θ_i`
//! is continuous.
//!
//! The path joint is the pelvis ([`Skeleton::pelvis`]); the residual is taken for the root joint (joint
//! 0), which may be a parent of the pelvis (Bandai's `joint_Root`), so the whole body follows.

use glam::{DAffine3, DQuat, DVec2, DVec3};

use crate::body::clip::Clip;
use crate::body::skeleton::Skeleton;

/// Options for [`RootPath::extract`].
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathOptions {
    /// Ground speed (m/s) under which a tangent counts as degenerate.
    pub degenerate_speed: f64,
}

impl PathOptions {
    /// These options with [`PathOptions::degenerate_speed`] set to `value`.
    #[must_use]
    pub fn with_degenerate_speed(mut self, value: f64) -> Self {
        self.degenerate_speed = value;
        self
    }
}

impl Default for PathOptions {
    fn default() -> Self {
        Self {
            degenerate_speed: 0.05,
        }
    }
}

/// A clip's motion path and what rides on it.
#[derive(Clone, Debug, PartialEq)]
pub struct RootPath {
    /// Ground-plane pelvis positions `p_i = (x, z)`, metres.
    pub points: Vec<DVec2>,
    /// Facing relative to the tangent, `θ_i = ψ_i − φ_i`, radians.
    pub directions: Vec<f64>,
    /// Root transform relative to the facing frame, `E_i = F_i^{-1} W_i`.
    pub residuals: Vec<DAffine3>,
    /// Body facing `ψ_i` (unwrapped), radians; the heading used where no tangent is good.
    pub facings: Vec<f64>,
    /// Whether the tangent at `i` was degenerate (and interpolated).
    pub degenerate: Vec<bool>,
    /// Seconds between frames.
    pub frame_time: f64,
    /// Speed threshold used for degeneracy, m/s.
    pub degenerate_speed: f64,
}

/// Heading angle of a ground vector `(x, z)`: the rotation about +Y taking +Z onto it.
#[must_use]
pub fn heading(v: DVec2) -> f64 {
    v.x.atan2(v.y)
}

/// Brings `a` within π of `reference` by whole turns.
#[must_use]
pub fn unwrap_near(a: f64, reference: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    a - tau * ((a - reference) / tau).round()
}

/// Raw tangents `t_i = p_{i+1} − p_{i−1}`, one-sided (doubled) at the ends.
#[must_use]
pub fn raw_tangents(points: &[DVec2]) -> Vec<DVec2> {
    let n = points.len();
    (0..n)
        .map(|i| match (i, n) {
            (_, 0 | 1) => DVec2::ZERO,
            (0, _) => 2.0 * (points[1] - points[0]),
            (i, n) if i == n - 1 => 2.0 * (points[n - 1] - points[n - 2]),
            (i, _) => points[i + 1] - points[i - 1],
        })
        .collect()
}

/// Unwrapped tangent headings `φ_i`, with degenerate ones interpolated between good neighbours.
///
/// `fallback` supplies the heading where no tangent of the path is good (the facing direction).
#[must_use]
pub fn tangent_headings(points: &[DVec2], degenerate: &[bool], fallback: &[f64]) -> Vec<f64> {
    let tangents = raw_tangents(points);
    let n = points.len();
    let good: Vec<usize> = (0..n).filter(|&i| !degenerate[i]).collect();
    if good.is_empty() {
        return fallback.to_vec();
    }
    // Unwrapped headings at good frames.
    let mut good_heading = Vec::with_capacity(good.len());
    let mut prev = heading(tangents[good[0]]);
    for &i in &good {
        let h = unwrap_near(heading(tangents[i]), prev);
        good_heading.push(h);
        prev = h;
    }
    let mut out = vec![0.0; n];
    let mut g = 0; // index into `good` of the next good frame at or after i
    for (i, slot) in out.iter_mut().enumerate() {
        while g < good.len() && good[g] < i {
            g += 1;
        }
        *slot = if g < good.len() && good[g] == i {
            good_heading[g]
        } else if g == 0 {
            good_heading[0]
        } else if g == good.len() {
            good_heading[good.len() - 1]
        } else {
            let (a, b) = (good[g - 1], good[g]);
            let s = (i - a) as f64 / (b - a) as f64;
            good_heading[g - 1] + s * (good_heading[g] - good_heading[g - 1])
        };
    }
    out
}

/// Facing heading `ψ` of the body from its world joint transforms.
fn facing(hips: Option<(usize, usize)>, world: &[DAffine3], path_joint: usize) -> Option<f64> {
    let forward = match hips {
        Some((l, r)) => (world[l].translation - world[r].translation).cross(DVec3::Y),
        None => world[path_joint].transform_vector3(DVec3::Z),
    };
    let g = DVec2::new(forward.x, forward.z);
    (g.length() > 1e-9).then(|| heading(g))
}

/// Shortest chord (metres, on the original path) over which a frame's turn is measured: a frame's own
/// tangent is a centimetre long where a character walks slowly or reverses, and a bend turns it by
/// whatever the noise of a few millimetres says, which the body would follow as a twitch.
pub const TURN_CHORD_M: f64 = 0.1;

/// Least ratio of a turn's chord to the original path's length along it: below it (a reversal, or a
/// corner sharper than about 74° within the chord) the chord's direction says little about the motion,
/// and the frame's turn is interpolated from the frames beside it.
pub const TURN_CHORD_STRAIGHTNESS: f64 = 0.8;

/// Most frames a turn's chord reaches to each side: bounds the work per frame where a character
/// stands (the chord never grows) and keeps the chord local.
pub const TURN_CHORD_REACH: usize = 90;

/// The turn of every frame from the original path to the new one (radians, continuous along the
/// path): the heading change of the chord `p_hi − p_lo` around it, widened symmetrically until the
/// original chord is [`TURN_CHORD_M`] long or reaches [`TURN_CHORD_REACH`] frames to each side (a
/// plain central difference wherever the path moves at walking speed). Frames in `masked` (tangent
/// flips being repaired), and frames whose chord bends back on itself (shorter than
/// [`TURN_CHORD_STRAIGHTNESS`] times the path along it: a dancer reversing), take the turn interpolated
/// from their neighbours.
fn chord_turns(old: &[DVec2], new: &[DVec2], masked: &[bool]) -> Vec<f64> {
    let n = old.len();
    let mut raw: Vec<Option<f64>> = vec![None; n];
    let mut prev = 0.0;
    // Path length from frame 0 to every frame: the length along any window is a difference.
    let along: Vec<f64> = std::iter::once(0.0)
        .chain(old.windows(2).scan(0.0, |s, w| {
            *s += (w[1] - w[0]).length();
            Some(*s)
        }))
        .collect();
    for (i, slot) in raw.iter_mut().enumerate() {
        if masked.get(i).copied().unwrap_or(false) || n < 2 {
            continue;
        }
        let (mut lo, mut hi) = (i.saturating_sub(1), (i + 1).min(n - 1));
        let mut reach = 1;
        while (old[hi] - old[lo]).length() < TURN_CHORD_M && (lo > 0 || hi + 1 < n) {
            if reach == TURN_CHORD_REACH {
                break;
            }
            lo = lo.saturating_sub(1);
            hi = (hi + 1).min(n - 1);
            reach += 1;
        }
        let (a, b) = (old[hi] - old[lo], new[hi] - new[lo]);
        if a.length() < 1e-9 || b.length() < 1e-9 {
            continue;
        }
        // A chord across a reversal or a sharp corner points between the ways in and out, which a bend
        // turns differently from either: the frame takes the turn of the steps around it instead.
        if a.length() < TURN_CHORD_STRAIGHTNESS * (along[hi] - along[lo]) {
            continue;
        }
        let t = unwrap_near(heading(b) - heading(a), prev);
        prev = t;
        *slot = Some(t);
    }
    let known: Vec<usize> = (0..n).filter(|&i| raw[i].is_some()).collect();
    let Some((&first, &last)) = known.first().zip(known.last()) else {
        return vec![0.0; n];
    };
    let mut out = vec![0.0; n];
    let mut g = 0;
    for (i, slot) in out.iter_mut().enumerate() {
        while g < known.len() && known[g] < i {
            g += 1;
        }
        *slot = match raw[i] {
            Some(t) => t,
            None if i < first => raw[first].unwrap_or(0.0),
            None if i > last => raw[last].unwrap_or(0.0),
            None => {
                let (a, b) = (known[g - 1], known[g]);
                let (ta, tb) = (raw[a].unwrap_or(0.0), raw[b].unwrap_or(0.0));
                ta + (tb - ta) * (i - a) as f64 / (b - a) as f64
            }
        };
    }
    out
}

/// How long (seconds) the body's turn takes to pass from a stationary run's rigid turn to the turn of
/// the path's tangent beside it.
pub const RUN_BLEND_S: f64 = 0.33;

/// Eases the turns of the free frames beside each rigid run (`alpha[i]` is `Some` on run frames) from
/// the run's turn to their own over [`RUN_BLEND_S`]: a run turns by its anchors' chord and the frames
/// beside it by their tangents, which a large bend can set tens of degrees apart — a body that snapped
/// from one to the other in one frame would spin. Where the two agree (an unedited path) nothing
/// changes. A gap between two runs no longer than the two blends passes linearly from one run's turn
/// to the other's.
fn blend_into_runs(turn: &mut [f64], alpha: &[Option<f64>], frame_time: f64) {
    let n = turn.len();
    let width = ((RUN_BLEND_S / frame_time).round() as usize).max(1);
    let own = turn.to_vec();
    // For every free frame: the nearest run frame on each side within `width`, with its turn.
    let mut weight = vec![0.0f64; n];
    let mut target = vec![0.0f64; n];
    for (i, a) in alpha.iter().enumerate() {
        let Some(a) = *a else { continue };
        let free = |j: usize| alpha[j].is_none();
        let mut spread = |j: usize, d: usize| {
            let w = 1.0 - d as f64 / (width + 1) as f64;
            if w > weight[j] {
                weight[j] = w;
                target[j] = crate::body::path::unwrap_near(a, own[j]);
            }
        };
        if i + 1 < n && free(i + 1) {
            for d in 1..=width {
                let j = i + d;
                if j >= n || !free(j) {
                    break;
                }
                spread(j, d);
            }
        }
        if i > 0 && free(i - 1) {
            for d in 1..=width {
                let Some(j) = i.checked_sub(d) else { break };
                if !free(j) {
                    break;
                }
                spread(j, d);
            }
        }
    }
    for j in 0..n {
        if weight[j] > 0.0 {
            turn[j] = own[j] + weight[j] * (target[j] - own[j]);
        }
    }
    // A short gap between two runs (a shuffle between two stands, no longer than the two blends) never
    // reaches a turn of its own: it passes from one run's turn to the other's, linearly. Its chord
    // reaches into both runs and says more about how the bend stretched the gap than how the body turns.
    let mut i = 0;
    while i < n {
        if alpha[i].is_some() {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && alpha[i].is_none() {
            i += 1;
        }
        let (Some(before), Some(after)) = (
            start.checked_sub(1).and_then(|b| alpha[b]),
            alpha.get(i).copied().flatten(),
        ) else {
            continue;
        };
        let gap = i - start;
        if gap > 2 * width {
            continue;
        }
        let after = crate::body::path::unwrap_near(after, before);
        for (k, j) in (start..i).enumerate() {
            let s = (k + 1) as f64 / (gap + 1) as f64;
            turn[j] = crate::body::path::unwrap_near(before + s * (after - before), own[j]);
        }
    }
}

fn frame_transform(p: DVec2, yaw: f64) -> DAffine3 {
    DAffine3::from_rotation_translation(DQuat::from_rotation_y(yaw), DVec3::new(p.x, 0.0, p.y))
}

impl RootPath {
    /// Decomposes `clip` into its motion path (Section 3.1).
    #[must_use]
    pub fn extract(skeleton: &Skeleton, clip: &Clip, options: &PathOptions) -> Self {
        let n = clip.frame_count();
        let pelvis = skeleton.pelvis();
        let hips = skeleton.hip_pair();
        let mut world = Vec::new();
        let mut points = Vec::with_capacity(n);
        let mut facings = Vec::with_capacity(n);
        let mut roots = Vec::with_capacity(n);
        let mut prev_facing = 0.0;
        for f in 0..n {
            clip.world_transforms(skeleton, f, &mut world);
            let p = world[pelvis].translation;
            points.push(DVec2::new(p.x, p.z));
            let psi = facing(hips, &world, pelvis).unwrap_or(prev_facing);
            let psi = if f == 0 {
                psi
            } else {
                unwrap_near(psi, prev_facing)
            };
            prev_facing = psi;
            facings.push(psi);
            roots.push(world[0]);
        }
        let h = clip.frame_time();
        let tangents = raw_tangents(&points);
        let degenerate: Vec<bool> = tangents
            .iter()
            .map(|t| t.length() / (2.0 * h) < options.degenerate_speed)
            .collect();
        let phi = tangent_headings(&points, &degenerate, &facings);
        let mut directions = Vec::with_capacity(n);
        let mut residuals = Vec::with_capacity(n);
        for i in 0..n {
            let reference = directions.last().copied().unwrap_or(0.0);
            let theta = unwrap_near(facings[i] - phi[i], reference);
            directions.push(theta);
            let frame = frame_transform(points[i], phi[i] + theta);
            residuals.push(frame.inverse() * roots[i]);
        }
        Self {
            points,
            directions,
            residuals,
            facings,
            degenerate,
            frame_time: h,
            degenerate_speed: options.degenerate_speed,
        }
    }

    /// Number of frames.
    #[must_use]
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the path has no frames.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Root (joint 0) world transforms along new path points `p'_i`: `W'_i = T(p'_i) R_y(ψ_i + Δ_i) E_i`,
    /// `Δ_i` the turn of the path around frame `i` (see [`RootPath::recompose_with`], with no frame
    /// interpolated and no rigid run).
    #[must_use]
    pub fn recompose(&self, new_points: &[DVec2]) -> Vec<DAffine3> {
        self.recompose_with(new_points, &[], &[])
    }

    /// Like [`RootPath::recompose`], with frames whose heading is interpolated (`interpolate`, e.g. tangent
    /// flipping) and frames that turn rigidly by a given angle (`rotation`, radians: rigid stationary runs,
    /// whose facing becomes `ψ_i + α`).
    #[must_use]
    pub fn recompose_with(
        &self,
        new_points: &[DVec2],
        interpolate: &[bool],
        rotation: &[Option<f64>],
    ) -> Vec<DAffine3> {
        assert_eq!(
            new_points.len(),
            self.points.len(),
            "recompose needs one point per frame"
        );
        let mut mask = self.degenerate.clone();
        for (m, x) in mask.iter_mut().zip(interpolate) {
            *m |= *x;
        }
        let n = new_points.len();
        // The turn of every frame: a rigid run's α, or the turn of the path's chord around it.
        let alpha: Vec<Option<f64>> = (0..n).map(|i| rotation.get(i).copied().flatten()).collect();
        let chord = chord_turns(&self.points, new_points, &mask);
        let mut turn: Vec<f64> = (0..n).map(|i| alpha[i].unwrap_or(chord[i])).collect();
        blend_into_runs(&mut turn, &alpha, self.frame_time);
        (0..n)
            .map(|i| frame_transform(new_points[i], self.facings[i] + turn[i]) * self.residuals[i])
            .collect()
    }

    /// Writes the clip's root along new points into a copy of `clip` (the rest of the body rides along),
    /// turned by the bend of the points alone. For the solver's result use
    /// [`crate::solver::edit::EditedPath::apply_to`], which also applies its rigid rotations and
    /// flipped-tangent headings (without them a turned stationary stretch faces the old way).
    #[must_use]
    pub fn apply(&self, clip: &Clip, new_points: &[DVec2]) -> Clip {
        let roots = self.recompose(new_points);
        let mut out = clip.clone();
        for (f, w) in roots.iter().enumerate() {
            let (_, r, t) = w.to_scale_rotation_translation();
            out.translations_mut(f)[0] = t;
            out.rotations_mut(f)[0] = r.normalize();
        }
        out.make_rotations_continuous();
        out
    }

    /// Total length `Σ |p_{i+1} − p_i|`, metres.
    #[must_use]
    pub fn length(&self) -> f64 {
        self.points.windows(2).map(|w| (w[1] - w[0]).length()).sum()
    }

    /// Ground speeds per frame step, m/s.
    #[must_use]
    pub fn speeds(&self) -> Vec<f64> {
        self.points
            .windows(2)
            .map(|w| (w[1] - w[0]).length() / self.frame_time)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degenerate_headings_interpolate_by_angle() {
        // Good tangents heading +Z then +X, with a stop in between.
        let pts: Vec<DVec2> = [
            (0.0, 0.0),
            (0.0, 1.0),
            (0.0, 2.0),
            (0.0, 2.0),
            (0.0, 2.0),
            (0.0, 2.0),
            (1.0, 2.0),
            (2.0, 2.0),
        ]
        .iter()
        .map(|&(x, z)| DVec2::new(x, z))
        .collect();
        let deg = vec![false, false, false, true, true, false, false, false];
        let h = tangent_headings(&pts, &deg, &[0.0; 8]);
        assert!((h[0] - 0.0).abs() < 1e-12);
        assert!(h[3] > h[2] && h[3] < h[5], "{h:?}");
        assert!((h[7] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn unwrap_keeps_within_half_turn() {
        let a = unwrap_near(-3.1, 3.1);
        assert!((a - 3.1).abs() < 0.2);
    }
}
