//! Joining clip segments: the ground alignment and the short pose blend of a motion-graph transition.
//!
//! A character's motion is a sequence of segments (frame ranges of clips, [`crate::scene::Segment`]).
//! Appending the range `from..to` of a source clip after a motion whose last frame is `L`:
//!
//! - **Alignment.** When the source has a frame `from − 1`, that frame is taken to coincide with `L` (they
//!   are the two similar frames of a transition, Section 5.1): the source is moved on the ground (root
//!   position and facing turn) so that its frame `from − 1` stands where `L` stands, and frame `from` then
//!   follows with the source's own step. A segment that starts at frame 0 continues `L`'s last step instead.
//! - **Blend.** The two similar frames still differ a little in pose. The difference `d_j = q_L,j ·
//!   q_{from−1},j⁻¹` of every joint's local rotation (and of the root height) is added to the appended frames
//!   with a weight falling smoothly from 1 to 0 over [`BLEND_FRAMES`] frames (`1 − s²(3 − 2s)`), so the pose
//!   is continuous at the join and the source's own motion takes over within a third of a second — the
//!   displacement-map splice of Lee et al. 2002. A segment from frame 0 is not blended.

use glam::{DAffine3, DQuat, DVec2, DVec3};

use crate::body::clip::{Clip, slerp_short};
use crate::body::path::{PathOptions, RootPath};
use crate::body::skeleton::Skeleton;
use crate::error::MotionError;

/// Frames over which the pose difference at a join is blended out (0.33 s at 30 fps).
pub const BLEND_FRAMES: usize = 10;

/// Ground frame (position and facing turn) of frame `f` of a root path.
#[must_use]
pub fn ground_frame(path: &RootPath, f: usize) -> DAffine3 {
    let p = path.points[f];
    DAffine3::from_rotation_translation(
        DQuat::from_rotation_y(path.facings[f]),
        DVec3::new(p.x, 0.0, p.y),
    )
}

/// Blend weight of the `k`-th appended frame (0-based): 1 at the join, 0 after [`BLEND_FRAMES`].
#[must_use]
pub fn blend_weight(k: usize) -> f64 {
    let s = ((k + 1) as f64 / (BLEND_FRAMES + 1) as f64).min(1.0);
    1.0 - s * s * (3.0 - 2.0 * s)
}

/// Appends frames `from..to` of `source` (same skeleton and frame time) to `clip`, aligned and blended as
/// the module describes.
///
/// # Errors
/// An empty or out-of-range frame range, or clips that do not match.
pub fn append_segment(
    skeleton: &Skeleton,
    clip: &mut Clip,
    source: &Clip,
    from: usize,
    to: usize,
) -> Result<(), MotionError> {
    if from >= to || to > source.frame_count() {
        return Err(MotionError::Invalid(format!(
            "segment {from}..{to} is outside 0..{} of its clip",
            source.frame_count()
        )));
    }
    if clip.frame_count() == 0 {
        *clip = source.trimmed(from..to)?;
        return Ok(());
    }
    let opts = PathOptions::default();
    let last = clip.frame_count() - 1;
    let tail = clip.trimmed(last.saturating_sub(1)..last + 1)?;
    let a = RootPath::extract(skeleton, &tail, &opts);
    let la = a.len() - 1;
    let (start, mut target) = if from > 0 {
        (from - 1, ground_frame(&a, la))
    } else {
        // Continue with the previous segment's last step so that the joint between segments moves on.
        let step = if la > 0 {
            a.points[la] - a.points[la - 1]
        } else {
            DVec2::ZERO
        };
        let mut t = ground_frame(&a, la);
        t.translation += DVec3::new(step.x, 0.0, step.y);
        (from, t)
    };
    let mut part = source.trimmed(start..to)?;
    let b = RootPath::extract(skeleton, &part.trimmed(0..1)?, &opts);
    // Where the body moves on from `L`'s ground frame to the ground frame of `part`'s frame 0.
    let advance = target * ground_frame(&a, la).inverse();
    target *= ground_frame(&b, 0).inverse();
    part.transform_root(target);
    carry_root(skeleton, clip, &mut part, advance);
    if from > 0 {
        blend_join(skeleton, clip, &mut part);
        part = part.trimmed(1..part.frame_count())?;
    }
    clip.concatenate(&part)
}

/// Keeps a root joint above the pelvis continuous across the join (Bandai's `joint_Root`).
///
/// The alignment puts the *body* where it belongs; a root above the pelvis comes along wherever the
/// source had it relative to the body, and in a capture whose travel is on the hips the root stands at
/// the source's origin all along — every join would move it by metres in one frame, a teleport for
/// anything that takes root motion from the root bone. The root of `part` is therefore moved by the one
/// rigid transform `C` that puts its frame 0 where `clip`'s last root stands (moved on by `advance`, the
/// body's step when the segment continues without a similar frame), and the root's children are
/// re-expressed under the moved root so that every world transform below it is unchanged.
fn carry_root(skeleton: &Skeleton, clip: &Clip, part: &mut Clip, advance: DAffine3) {
    if skeleton.pelvis() == 0 || part.frame_count() == 0 || clip.frame_count() == 0 {
        return;
    }
    let pose = |c: &Clip, f: usize, k: usize| {
        DAffine3::from_rotation_translation(c.rotations(f)[k], c.translations(f)[k])
    };
    let last = clip.frame_count() - 1;
    let correction = advance * pose(clip, last, 0) * pose(part, 0, 0).inverse();
    let children: Vec<usize> = skeleton.children(0).collect();
    for f in 0..part.frame_count() {
        let old_root = pose(part, f, 0);
        let new_root = correction * old_root;
        let reexpress = new_root.inverse() * old_root;
        for &c in &children {
            let local = reexpress * pose(part, f, c);
            part.translations_mut(f)[c] = local.translation;
            part.rotations_mut(f)[c] = rotation(&local);
        }
        part.translations_mut(f)[0] = new_root.translation;
        part.rotations_mut(f)[0] = rotation(&new_root);
    }
}

/// Blends out the pose difference between `clip`'s last frame and `part`'s frame 0 (the two similar
/// frames, already ground-aligned) over `part`'s next [`BLEND_FRAMES`] frames.
///
/// Joints below the pelvis take the difference of their local rotations. The pelvis takes the difference
/// of its *world* rotation (tilt and roll: the facing turns already agree) and of its world position
/// (height), applied below its parent; joints above the pelvis (a root such as Bandai's `joint_Root`)
/// carry the ground alignment and [`carry_root`]'s continuity, and are not blended.
fn blend_join(skeleton: &Skeleton, clip: &Clip, part: &mut Clip) {
    let last = clip.frame_count() - 1;
    let j = clip.joint_count();
    let pelvis = skeleton.pelvis();
    let parents = skeleton.parents();
    let mut above = vec![false; j];
    let mut k = parents.get(pelvis).copied().flatten();
    while let Some(a) = k {
        above[a] = true;
        k = parents[a];
    }
    let (mut wl, mut wp) = (Vec::new(), Vec::new());
    clip.world_transforms(skeleton, last, &mut wl);
    part.world_transforms(skeleton, 0, &mut wp);
    let d_pelvis = (rotation(&wl[pelvis]) * rotation(&wp[pelvis]).inverse()).normalize();
    let d_pos = wl[pelvis].translation - wp[pelvis].translation;
    let d: Vec<DQuat> = (0..j)
        .map(|k| (clip.rotations(last)[k] * part.rotations(0)[k].inverse()).normalize())
        .collect();
    let mut world = Vec::new();
    for f in 1..part.frame_count() {
        let w = blend_weight(f - 1);
        if w <= 0.0 {
            break;
        }
        let parent_rot = match parents.get(pelvis).copied().flatten() {
            Some(p) => {
                part.world_transforms(skeleton, f, &mut world);
                rotation(&world[p])
            }
            None => DQuat::IDENTITY,
        };
        for (k, dk) in d.iter().enumerate() {
            if above[k] {
                continue;
            }
            let q = part.rotations(f)[k];
            part.rotations_mut(f)[k] = if k == pelvis {
                let dw = slerp_short(DQuat::IDENTITY, d_pelvis, w);
                (parent_rot.inverse() * dw * parent_rot * q).normalize()
            } else {
                (slerp_short(DQuat::IDENTITY, *dk, w) * q).normalize()
            };
        }
        // The pelvis' height and position: in world space on a pelvis that is the root; through its
        // parent's rotation on a pelvis below a root (which then stays where `carry_root` put it).
        if pelvis == 0 {
            part.translations_mut(f)[0] += w * d_pos;
        } else {
            part.translations_mut(f)[pelvis] += parent_rot.inverse() * (w * d_pos);
        }
    }
}

fn rotation(t: &DAffine3) -> DQuat {
    DQuat::from_mat3(&t.matrix3).normalize()
}

/// Largest frame-to-frame change of any joint's local rotation (radians) in frames `range` of `clip`.
#[must_use]
pub fn max_rotation_step(clip: &Clip, range: std::ops::Range<usize>) -> f64 {
    let mut m: f64 = 0.0;
    for f in range.start.max(1)..range.end.min(clip.frame_count()) {
        for (a, b) in clip.rotations(f - 1).iter().zip(clip.rotations(f)) {
            m = m.max(a.angle_between(*b));
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blend_weight_falls_from_one_to_zero() {
        assert!(blend_weight(0) > 0.95);
        assert!(blend_weight(BLEND_FRAMES) <= 1e-12);
        for k in 1..=BLEND_FRAMES {
            assert!(blend_weight(k) <= blend_weight(k - 1));
        }
    }
}
