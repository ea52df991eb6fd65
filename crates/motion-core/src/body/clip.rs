//! A motion clip: per-frame local joint transforms sampled at a fixed frame time.
//!
//! Storage is frame-major: the transform of joint `j` at frame `f` lives at `f * joint_count + j`. Every
//! joint has a local translation and rotation per frame; for most joints the translation is just the
//! skeleton's rest offset, but BVH files with position channels below the root (Bandai) and glTF
//! animations may move any joint.

use glam::{DAffine3, DQuat, DVec3};

use crate::body::skeleton::Skeleton;
use crate::error::MotionError;

/// Default largest number of joint transforms (`frames × joints`) that readers and
/// [`Clip::resampled`] will produce: 2^23, about 470 MB of translations and rotations (twelve minutes at
/// 120 fps of a 100-joint body; the longest shared capture is 85 000). Beyond it the input is taken as
/// corrupt rather than exhausting memory: a small BVH of many channel-less joints would otherwise ask for
/// gigabytes. The environment variable `TROUPE_MAX_TRANSFORMS` raises it ([`max_transforms`]).
pub const MAX_TRANSFORMS: usize = 1 << 23;

/// The joint-transform limit in force: `TROUPE_MAX_TRANSFORMS` when set to a number, else
/// [`MAX_TRANSFORMS`].
#[must_use]
pub fn max_transforms() -> usize {
    crate::io::env_limit("TROUPE_MAX_TRANSFORMS", MAX_TRANSFORMS)
}

/// Local transforms of every joint over time. Lengths in metres, time in seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    frame_time: f64,
    joint_count: usize,
    translations: Vec<DVec3>,
    rotations: Vec<DQuat>,
    scales: Option<Vec<DVec3>>,
}

impl Clip {
    /// Builds a clip from frame-major arrays (`frames * joint_count` entries each).
    ///
    /// Rotations are normalised; a zero or non-finite quaternion, a non-finite translation or a
    /// non-positive frame time is an error.
    pub fn new(
        frame_time: f64,
        joint_count: usize,
        translations: Vec<DVec3>,
        mut rotations: Vec<DQuat>,
        scales: Option<Vec<DVec3>>,
    ) -> Result<Self, MotionError> {
        if !(frame_time.is_finite() && frame_time > 0.0) {
            return Err(MotionError::invalid(format!(
                "frame time {frame_time} is not a positive number"
            )));
        }
        if joint_count == 0 {
            return Err(MotionError::invalid("a clip needs at least one joint"));
        }
        if translations.len() != rotations.len() || !translations.len().is_multiple_of(joint_count)
        {
            return Err(MotionError::invalid(format!(
                "clip arrays disagree: {} translations, {} rotations for {joint_count} joints",
                translations.len(),
                rotations.len()
            )));
        }
        if let Some(s) = &scales
            && (s.len() != translations.len() || !s.iter().all(|v| v.is_finite()))
        {
            return Err(MotionError::invalid(
                "clip scales are inconsistent or not finite",
            ));
        }
        if let Some(i) = translations.iter().position(|t| !t.is_finite()) {
            return Err(MotionError::invalid(format!(
                "translation of joint {} at frame {} is not finite",
                i % joint_count,
                i / joint_count
            )));
        }
        for (i, q) in rotations.iter_mut().enumerate() {
            let len = q.length();
            if !(len.is_finite() && len > 1e-12) {
                return Err(MotionError::invalid(format!(
                    "rotation of joint {} at frame {} is not a valid quaternion",
                    i % joint_count,
                    i / joint_count
                )));
            }
            *q /= len;
        }
        Ok(Self {
            frame_time,
            joint_count,
            translations,
            rotations,
            scales,
        })
    }

    /// A clip of `frames` frames holding the skeleton's rest pose.
    #[must_use]
    pub fn rest(skeleton: &Skeleton, frames: usize, frame_time: f64) -> Self {
        let j = skeleton.joint_count();
        let mut translations = Vec::with_capacity(frames * j);
        for _ in 0..frames {
            translations.extend_from_slice(skeleton.offsets());
        }
        Self {
            frame_time,
            joint_count: j,
            translations,
            rotations: vec![DQuat::IDENTITY; frames * j],
            scales: None,
        }
    }

    /// Seconds between frames.
    #[must_use]
    pub fn frame_time(&self) -> f64 {
        self.frame_time
    }

    /// Frames per second.
    #[must_use]
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// Number of frames.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        self.translations.len() / self.joint_count
    }

    /// Number of joints per frame.
    #[must_use]
    pub fn joint_count(&self) -> usize {
        self.joint_count
    }

    /// Duration from the first to the last frame, in seconds.
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.frame_count().saturating_sub(1) as f64 * self.frame_time
    }

    /// Overrides the frame time (for files whose header states the wrong rate).
    pub fn set_frame_time(&mut self, frame_time: f64) -> Result<(), MotionError> {
        if !(frame_time.is_finite() && frame_time > 0.0) {
            return Err(MotionError::invalid(format!(
                "frame time {frame_time} is not a positive number"
            )));
        }
        self.frame_time = frame_time;
        Ok(())
    }

    /// Local translations of all joints at frame `f`.
    #[must_use]
    pub fn translations(&self, f: usize) -> &[DVec3] {
        &self.translations[f * self.joint_count..(f + 1) * self.joint_count]
    }

    /// Mutable local translations of all joints at frame `f`.
    pub fn translations_mut(&mut self, f: usize) -> &mut [DVec3] {
        let j = self.joint_count;
        &mut self.translations[f * j..(f + 1) * j]
    }

    /// Local rotations of all joints at frame `f`.
    #[must_use]
    pub fn rotations(&self, f: usize) -> &[DQuat] {
        &self.rotations[f * self.joint_count..(f + 1) * self.joint_count]
    }

    /// Mutable local rotations of all joints at frame `f` (keep them unit length).
    pub fn rotations_mut(&mut self, f: usize) -> &mut [DQuat] {
        let j = self.joint_count;
        &mut self.rotations[f * j..(f + 1) * j]
    }

    /// Local scales of all joints at frame `f`, if the clip animates scale.
    #[must_use]
    pub fn scales(&self, f: usize) -> Option<&[DVec3]> {
        self.scales
            .as_ref()
            .map(|s| &s[f * self.joint_count..(f + 1) * self.joint_count])
    }

    /// Root (joint 0) translation at frame `f`.
    #[must_use]
    pub fn root_translation(&self, f: usize) -> DVec3 {
        self.translations[f * self.joint_count]
    }

    /// Local transform of joint `j` at frame `f` as an affine matrix.
    #[must_use]
    pub fn local(&self, f: usize, j: usize) -> DAffine3 {
        let i = f * self.joint_count + j;
        let s = self.scales.as_ref().map_or(DVec3::ONE, |s| s[i]);
        DAffine3::from_scale_rotation_translation(s, self.rotations[i], self.translations[i])
    }

    /// Checks that this clip animates `skeleton` (same joint count).
    pub fn check_skeleton(&self, skeleton: &Skeleton) -> Result<(), MotionError> {
        if skeleton.joint_count() == self.joint_count {
            Ok(())
        } else {
            Err(MotionError::invalid(format!(
                "clip has {} joints, skeleton has {}",
                self.joint_count,
                skeleton.joint_count()
            )))
        }
    }

    /// Forward kinematics: world transform of every joint at frame `f`, written into `out`.
    ///
    /// `out` is resized to the joint count. Parents precede children (a [`Skeleton`] invariant), so this
    /// is a single pass.
    pub fn world_transforms(&self, skeleton: &Skeleton, f: usize, out: &mut Vec<DAffine3>) {
        out.clear();
        out.reserve(self.joint_count);
        for j in 0..self.joint_count {
            let local = self.local(f, j);
            let world = match skeleton.parents()[j] {
                Some(p) => out[p] * local,
                None => local,
            };
            out.push(world);
        }
    }

    /// World transforms at frame `f` of the joints in `set` only (sorted, closed under ancestors — see
    /// [`Skeleton::ancestors_closure`]); other entries of `out` (resized to the joint count) are left as
    /// they are. Forward kinematics for a limb costs a few joints instead of the whole skeleton.
    pub fn world_transforms_of(
        &self,
        skeleton: &Skeleton,
        f: usize,
        set: &[usize],
        out: &mut Vec<DAffine3>,
    ) {
        out.resize(self.joint_count, DAffine3::IDENTITY);
        for &j in set {
            let local = self.local(f, j);
            out[j] = match skeleton.parents()[j] {
                Some(p) => out[p] * local,
                None => local,
            };
        }
    }

    /// World positions of every joint at frame `f`, written into `out`.
    pub fn world_positions(&self, skeleton: &Skeleton, f: usize, out: &mut Vec<DVec3>) {
        let mut transforms = Vec::new();
        self.world_transforms(skeleton, f, &mut transforms);
        out.clear();
        out.extend(transforms.iter().map(|t| t.translation));
    }

    /// World positions of joints followed by those of end sites (in joint order), at frame `f`.
    #[must_use]
    pub fn world_points_with_end_sites(&self, skeleton: &Skeleton, f: usize) -> Vec<DVec3> {
        let mut transforms = Vec::new();
        self.world_transforms(skeleton, f, &mut transforms);
        let mut points: Vec<DVec3> = transforms.iter().map(|t| t.translation).collect();
        for (j, e) in skeleton.end_sites().iter().enumerate() {
            if let Some(e) = e {
                points.push(transforms[j].transform_point3(*e));
            }
        }
        points
    }

    /// Frames `range` as a new clip.
    pub fn trimmed(&self, range: std::ops::Range<usize>) -> Result<Self, MotionError> {
        if range.start >= range.end || range.end > self.frame_count() {
            return Err(MotionError::invalid(format!(
                "frame range {}..{} is outside 0..{}",
                range.start,
                range.end,
                self.frame_count()
            )));
        }
        let j = self.joint_count;
        let span = range.start * j..range.end * j;
        Ok(Self {
            frame_time: self.frame_time,
            joint_count: j,
            translations: self.translations[span.clone()].to_vec(),
            rotations: self.rotations[span.clone()].to_vec(),
            scales: self.scales.as_ref().map(|s| s[span].to_vec()),
        })
    }

    /// Appends `other` (same joints and frame time) after this clip, frame for frame.
    ///
    /// No alignment or blending is done: that is the motion graph's job.
    pub fn concatenate(&mut self, other: &Self) -> Result<(), MotionError> {
        if other.joint_count != self.joint_count {
            return Err(MotionError::invalid(format!(
                "cannot concatenate clips of {} and {} joints",
                self.joint_count, other.joint_count
            )));
        }
        if (other.frame_time - self.frame_time).abs() > 1e-9 * self.frame_time.max(other.frame_time)
        {
            return Err(MotionError::invalid(format!(
                "cannot concatenate clips at {} fps and {} fps; resample first",
                self.fps(),
                other.fps()
            )));
        }
        self.translations.extend_from_slice(&other.translations);
        self.rotations.extend_from_slice(&other.rotations);
        match (&mut self.scales, &other.scales) {
            (None, None) => {}
            (Some(a), Some(b)) => a.extend_from_slice(b),
            (Some(a), None) => a.extend(std::iter::repeat_n(DVec3::ONE, other.translations.len())),
            (s @ None, Some(b)) => {
                let mut a = vec![DVec3::ONE; self.translations.len() - other.translations.len()];
                a.extend_from_slice(b);
                *s = Some(a);
            }
        }
        Ok(())
    }

    /// Resamples to `frame_time` over the same duration: translations interpolate linearly, rotations by slerp.
    ///
    /// The last frame is kept when the duration is a whole number of new frames; otherwise the clip ends at
    /// the last new frame inside the original duration. A frame time within
    /// [`crate::scene::SAME_RATE_TOLERANCE`] of the clip's own (`Frame Time: .0333333` read as 1/30 s)
    /// keeps every frame as it is and only takes the new frame time: resampling it would lose the last
    /// frame to rounding.
    pub fn resampled(&self, frame_time: f64) -> Result<Self, MotionError> {
        if !(frame_time.is_finite() && frame_time > 0.0) {
            return Err(MotionError::invalid(format!(
                "frame time {frame_time} is not a positive number"
            )));
        }
        if (self.frame_time - frame_time).abs() <= crate::scene::SAME_RATE_TOLERANCE * frame_time {
            let mut same = self.clone();
            same.frame_time = frame_time;
            return Ok(same);
        }
        let n_old = self.frame_count();
        let duration = self.duration();
        let n_new = ((duration / frame_time) + 1e-6).floor() as usize;
        let n_new = n_new.saturating_add(1);
        let j = self.joint_count;
        let limit = max_transforms();
        if n_new.saturating_mul(j) > limit {
            return Err(MotionError::invalid(format!(
                "resampling {:.3} s at {:.3} fps gives {n_new} frames of {j} joints, more than the \
                 {limit} joint transforms a clip may hold (TROUPE_MAX_TRANSFORMS raises the limit)",
                duration,
                1.0 / frame_time
            )));
        }
        let mut translations = Vec::with_capacity(n_new * j);
        let mut rotations = Vec::with_capacity(n_new * j);
        let mut scales = self.scales.as_ref().map(|_| Vec::with_capacity(n_new * j));
        for k in 0..n_new {
            let x = (k as f64 * frame_time / self.frame_time).min((n_old - 1) as f64);
            let f0 = (x.floor() as usize).min(n_old - 1);
            let f1 = (f0 + 1).min(n_old - 1);
            let a = x - f0 as f64;
            for i in 0..j {
                let (i0, i1) = (f0 * j + i, f1 * j + i);
                translations.push(self.translations[i0].lerp(self.translations[i1], a));
                rotations.push(slerp_short(self.rotations[i0], self.rotations[i1], a));
                if let (Some(out), Some(s)) = (&mut scales, &self.scales) {
                    out.push(s[i0].lerp(s[i1], a));
                }
            }
        }
        Self::new(frame_time, j, translations, rotations, scales)
    }

    /// Makes each joint's quaternion track continuous (`q_f · q_{f-1} ≥ 0`), which slerp and blending need.
    pub fn make_rotations_continuous(&mut self) {
        let j = self.joint_count;
        for f in 1..self.frame_count() {
            for i in 0..j {
                let prev = self.rotations[(f - 1) * j + i];
                let q = &mut self.rotations[f * j + i];
                if q.dot(prev) < 0.0 {
                    *q = -*q;
                }
            }
        }
    }

    /// Rigidly transforms the whole clip on the ground: `world_from_old` is applied to the root.
    pub fn transform_root(&mut self, world_from_old: DAffine3) {
        let rot = DQuat::from_mat3(&world_from_old.matrix3).normalize();
        let j = self.joint_count;
        for f in 0..self.frame_count() {
            let t = &mut self.translations[f * j];
            *t = world_from_old.transform_point3(*t);
            let r = &mut self.rotations[f * j];
            *r = (rot * *r).normalize();
        }
    }
}

/// Shortest-arc spherical interpolation between unit quaternions.
#[must_use]
pub fn slerp_short(a: DQuat, b: DQuat, t: f64) -> DQuat {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    a.slerp(b, t).normalize()
}

/// World transforms of every joint at fractional frame `u` of `clip` (clamped to its frames): positions
/// interpolated linearly and rotations by the shorter slerp between the two frames around `u`.
#[must_use]
pub fn pose_at(skeleton: &Skeleton, clip: &Clip, u: f64) -> Vec<DAffine3> {
    let n = clip.frame_count();
    if n == 0 {
        return Vec::new();
    }
    let u = u.clamp(0.0, (n - 1) as f64);
    let f0 = (u.floor() as usize).min(n - 1);
    let f1 = (f0 + 1).min(n - 1);
    let s = u - f0 as f64;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    clip.world_transforms(skeleton, f0, &mut a);
    if f1 == f0 || s <= 0.0 {
        return a;
    }
    clip.world_transforms(skeleton, f1, &mut b);
    a.iter()
        .zip(&b)
        .map(|(x, y)| {
            let (rx, ry) = (
                crate::body::ik::rotation_of(x),
                crate::body::ik::rotation_of(y),
            );
            DAffine3::from_rotation_translation(
                slerp_short(rx, ry, s),
                x.translation.lerp(y.translation, s),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_joint() -> (Skeleton, Clip) {
        let skel = Skeleton::new(
            vec!["root".into(), "child".into()],
            vec![None, Some(0)],
            vec![DVec3::ZERO, DVec3::new(0.0, 1.0, 0.0)],
            vec![None, Some(DVec3::new(0.0, 0.5, 0.0))],
        )
        .unwrap();
        let mut clip = Clip::rest(&skel, 3, 0.1);
        for f in 0..3 {
            clip.rotations_mut(f)[0] = DQuat::from_rotation_z(f as f64 * 0.5);
            clip.translations_mut(f)[0] = DVec3::new(f as f64, 0.0, 0.0);
        }
        (skel, clip)
    }

    #[test]
    fn forward_kinematics_composes_parent_first() {
        let (skel, clip) = two_joint();
        let mut out = Vec::new();
        clip.world_positions(&skel, 2, &mut out);
        let expected = DVec3::new(2.0, 0.0, 0.0) + DQuat::from_rotation_z(1.0) * DVec3::Y;
        assert!((out[1] - expected).length() < 1e-12);
    }

    #[test]
    fn resample_keeps_end_points_and_interpolates() {
        let (_, clip) = two_joint();
        let r = clip.resampled(0.05).unwrap();
        assert_eq!(r.frame_count(), 5);
        assert!((r.root_translation(1).x - 0.5).abs() < 1e-12);
        assert!((r.root_translation(4).x - 2.0).abs() < 1e-12);
        let q = r.rotations(1)[0];
        assert!(q.angle_between(DQuat::from_rotation_z(0.25)) < 1e-9);
    }

    #[test]
    fn trim_and_concatenate_round_trip() {
        let (_, clip) = two_joint();
        let mut a = clip.trimmed(0..1).unwrap();
        a.concatenate(&clip.trimmed(1..3).unwrap()).unwrap();
        assert_eq!(a, clip);
        assert!(clip.trimmed(2..5).is_err());
    }
}
