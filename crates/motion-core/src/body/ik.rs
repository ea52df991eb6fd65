//! Analytic two-bone inverse kinematics for legs and arms (Section 4.3's "hybrid IK", limb part).
//!
//! A chain is three joints `a` (hip or shoulder), `b` (knee or elbow), `c` (ankle or wrist) with fixed bone
//! lengths `l₁ = |b − a|`, `l₂ = |c − b|`. To put `c` at a target `t`, the law of cosines gives the inner
//! angle at `b` for the distance `d = |t − a|` (clamped to the reachable range `[|l₁ − l₂|, l₁ + l₂]`), and the
//! chain stays in the plane that contains `a`, `t` and the *original* knee or elbow (the pole), so the knee
//! keeps bending the way it did in the source pose and never flips. The result is written as new local
//! rotations of `a` and `b`; the rest of the skeleton is untouched.

use glam::{DAffine3, DQuat, DVec3};

use crate::body::skeleton::{Skeleton, side_of};

/// Three joints of a limb.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Chain {
    /// Upper joint (hip, shoulder).
    pub upper: usize,
    /// Middle joint (knee, elbow).
    pub middle: usize,
    /// End joint (ankle, wrist).
    pub end: usize,
}

/// What a solve achieved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkResult {
    /// Distance of the end joint from the target after the solve, metres.
    pub error: f64,
    /// Whether the target was within reach.
    pub reachable: bool,
}

/// The chain ending at `end`: its parent and grandparent, if the bones have length.
#[must_use]
pub fn chain_to(skeleton: &Skeleton, end: usize) -> Option<Chain> {
    // Skip zero-length joints (CMU's LHipJoint and the like) when walking up.
    let parent_with_length = |j: usize| -> Option<usize> {
        let mut p = skeleton.parents()[j]?;
        let mut len = skeleton.offsets()[j].length();
        while len < 1e-6 {
            len = skeleton.offsets()[p].length();
            p = skeleton.parents()[p]?;
        }
        Some(p)
    };
    let middle = parent_with_length(end)?;
    let upper = parent_with_length(middle)?;
    Some(Chain { upper, middle, end })
}

/// Left and right legs (upper leg, knee, ankle), found by name.
#[must_use]
pub fn leg_chains(skeleton: &Skeleton) -> Option<[Chain; 2]> {
    limb_chains(skeleton, &["foot", "ankle"])
}

/// Left and right arms (upper arm, elbow, wrist), found by name.
#[must_use]
pub fn arm_chains(skeleton: &Skeleton) -> Option<[Chain; 2]> {
    limb_chains(skeleton, &["hand", "wrist"])
}

fn limb_chains(skeleton: &Skeleton, ends: &[&str]) -> Option<[Chain; 2]> {
    let mut out = [None, None];
    for (j, name) in skeleton.names().iter().enumerate() {
        let lower = name.to_ascii_lowercase();
        if !ends.iter().any(|k| lower.contains(k))
            || lower.contains("index")
            || lower.contains("thumb")
        {
            continue;
        }
        let Some(left) = side_of(&lower) else {
            continue;
        };
        let slot = &mut out[usize::from(!left)];
        // The first match in joint order is the highest in the chain (ankle before toe, hand before fingers).
        if slot.is_none() {
            *slot = chain_to(skeleton, j);
        }
    }
    Some([out[0]?, out[1]?])
}

/// Puts `chain.end` at `target` by rotating `chain.upper` and `chain.middle`.
///
/// `world` holds the frame's world transforms (from forward kinematics) and is updated for the chain's
/// joints and everything below them; `local` the frame's local rotations, of which the two joints' are
/// replaced.
pub fn solve_two_bone(
    skeleton: &Skeleton,
    world: &mut [DAffine3],
    local: &mut [DQuat],
    chain: Chain,
    target: DVec3,
) -> IkResult {
    solve_two_bone_in(skeleton, world, local, chain, target, None)
}

/// [`solve_two_bone`] that keeps only the world transforms of `only` (sorted joint indices, closed under
/// ancestors) up to date below the chain, which is all a caller that reads those joints needs.
pub fn solve_two_bone_in(
    skeleton: &Skeleton,
    world: &mut [DAffine3],
    local: &mut [DQuat],
    chain: Chain,
    target: DVec3,
    only: Option<&[usize]>,
) -> IkResult {
    let a = world[chain.upper].translation;
    let b = world[chain.middle].translation;
    let c = world[chain.end].translation;
    let l1 = (b - a).length();
    let l2 = (c - b).length();
    if l1 < 1e-9 || l2 < 1e-9 || !target.is_finite() {
        return IkResult {
            error: (c - target).length(),
            reachable: false,
        };
    }
    let to_target = target - a;
    let d_raw = to_target.length();
    let (lo, hi) = ((l1 - l2).abs() + 1e-9, l1 + l2 - 1e-9);
    // Degenerate or non-finite limbs (coordinates so large that lengths overflow): nothing to solve.
    if !(lo <= hi && d_raw.is_finite() && l1.is_finite() && l2.is_finite()) {
        return IkResult {
            error: (c - target).length(),
            reachable: false,
        };
    }
    let reachable = (lo..=hi).contains(&d_raw);
    let d = d_raw.clamp(lo, hi);
    // Pole: the side the middle joint bends to in the current pose, relative to the current upper-to-end
    // axis, turned with that axis onto the target direction (so the knee keeps its side of the limb).
    let axis_dir = if d_raw > 1e-12 {
        to_target / d_raw
    } else {
        (c - a).normalize_or(DVec3::Y)
    };
    let axis_now = (c - a).normalize_or(axis_dir);
    let mut bend = (b - a) - axis_now * (b - a).dot(axis_now);
    if bend.length_squared() < 1e-18 {
        // Straight limb: bend towards the upper joint's forward.
        bend = world[chain.upper].transform_vector3(DVec3::Z);
        bend -= axis_now * bend.dot(axis_now);
    }
    let turn = DQuat::from_rotation_arc(axis_now, axis_dir);
    let mut pole = turn * bend;
    pole -= axis_dir * pole.dot(axis_dir);
    let pole = pole.normalize_or(DVec3::X);
    // Law of cosines: the angle at `a` between the target direction and the upper bone.
    let cos_a = ((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d)).clamp(-1.0, 1.0);
    let sin_a = (1.0 - cos_a * cos_a).sqrt();
    let b_new = a + (axis_dir * cos_a + pole * sin_a) * l1;
    let c_new = a + axis_dir * d;
    // Rotate the upper bone onto (b_new − a), then the lower bone onto (c_new − b_new), as world deltas.
    let rot_upper = DQuat::from_rotation_arc((b - a).normalize(), (b_new - a).normalize());
    let c_after_upper = a + rot_upper * (c - a);
    let rot_middle = DQuat::from_rotation_arc(
        (c_after_upper - b_new).normalize(),
        (c_new - b_new).normalize(),
    );
    apply_world_delta_in(skeleton, world, local, chain.upper, rot_upper, only);
    apply_world_delta_in(skeleton, world, local, chain.middle, rot_middle, only);
    IkResult {
        error: (world[chain.end].translation - target).length(),
        reachable,
    }
}

/// Pre-multiplies joint `j`'s world rotation by `delta` (about its own position) and updates its local
/// rotation and the world transforms of its descendants.
pub fn apply_world_delta(
    skeleton: &Skeleton,
    world: &mut [DAffine3],
    local: &mut [DQuat],
    j: usize,
    delta: DQuat,
) {
    apply_world_delta_in(skeleton, world, local, j, delta, None);
}

/// [`apply_world_delta`] updating only the descendants listed in `only` (all when `None`).
pub fn apply_world_delta_in(
    skeleton: &Skeleton,
    world: &mut [DAffine3],
    local: &mut [DQuat],
    j: usize,
    delta: DQuat,
    only: Option<&[usize]>,
) {
    let parent_rot = skeleton.parents()[j].map_or(DQuat::IDENTITY, |p| rotation_of(&world[p]));
    let world_rot = rotation_of(&world[j]);
    let new_world = (delta * world_rot).normalize();
    local[j] = (parent_rot.inverse() * new_world).normalize();
    // Re-run forward kinematics below j: a descendant d moves as x ↦ p + delta (x − p).
    let pivot = world[j].translation;
    let about = DAffine3::from_translation(pivot)
        * DAffine3::from_quat(delta)
        * DAffine3::from_translation(-pivot);
    world[j] = about * world[j];
    match only {
        Some(joints) => {
            for &d in joints.iter().filter(|d| **d > j) {
                if is_descendant(skeleton, d, j) {
                    world[d] = about * world[d];
                }
            }
        }
        None => {
            for (d, w) in world.iter_mut().enumerate().skip(j + 1) {
                if is_descendant(skeleton, d, j) {
                    *w = about * *w;
                }
            }
        }
    }
}

/// Largest turn of one spine joint in [`lean_towards`], radians (15°): enough to reach a little farther,
/// little enough to keep the pose plausible.
pub const MAX_LEAN: f64 = 0.26;

/// Turns the `spine` joints (nearest the limb first) so that `end` comes closer to `target`: each joint
/// rotates the direction from itself to `end` towards the direction to `target`, by at most
/// [`MAX_LEAN`] (cyclic coordinate descent, one sweep). `world` is kept up to date for `only`.
pub fn lean_towards(
    skeleton: &Skeleton,
    world: &mut [DAffine3],
    local: &mut [DQuat],
    spine: &[usize],
    end: usize,
    target: DVec3,
    only: &[usize],
) {
    for &j in spine {
        let pivot = world[j].translation;
        let (a, b) = (world[end].translation - pivot, target - pivot);
        if a.length_squared() < 1e-12 || b.length_squared() < 1e-12 {
            continue;
        }
        let full = DQuat::from_rotation_arc(a.normalize(), b.normalize());
        let (axis, angle) = full.to_axis_angle();
        if angle < 1e-9 {
            continue;
        }
        let delta = DQuat::from_axis_angle(axis, angle.min(MAX_LEAN));
        apply_world_delta_in(skeleton, world, local, j, delta, Some(only));
    }
}

/// Rotation part of a rigid transform.
#[must_use]
pub fn rotation_of(t: &DAffine3) -> DQuat {
    DQuat::from_mat3(&t.matrix3).normalize()
}

fn is_descendant(skeleton: &Skeleton, mut d: usize, j: usize) -> bool {
    while let Some(p) = skeleton.parents()[d] {
        if p == j {
            return true;
        }
        if p < j {
            return false;
        }
        d = p;
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::clip::Clip;

    fn leg() -> Skeleton {
        Skeleton::new(
            vec![
                "Hips".into(),
                "LeftUpLeg".into(),
                "LeftLeg".into(),
                "LeftFoot".into(),
            ],
            vec![None, Some(0), Some(1), Some(2)],
            vec![
                DVec3::new(0.0, 1.0, 0.0),
                DVec3::new(0.1, 0.0, 0.0),
                DVec3::new(0.0, -0.45, 0.0),
                DVec3::new(0.0, -0.45, 0.0),
            ],
            vec![None; 4],
        )
        .unwrap()
    }

    #[test]
    fn reaches_targets_and_keeps_the_knee_forward() {
        let s = leg();
        let mut clip = Clip::rest(&s, 1, 1.0 / 30.0);
        // Bend the knee forward a little so the pole is defined.
        clip.rotations_mut(0)[1] = DQuat::from_rotation_x(-0.2);
        clip.rotations_mut(0)[2] = DQuat::from_rotation_x(0.4);
        let chain = chain_to(&s, 3).unwrap();
        assert_eq!(
            chain,
            Chain {
                upper: 1,
                middle: 2,
                end: 3
            }
        );
        for target in [
            DVec3::new(0.1, 0.3, 0.2),
            DVec3::new(0.25, 0.2, -0.1),
            DVec3::new(0.1, 0.5, 0.3),
        ] {
            let mut world = Vec::new();
            clip.world_transforms(&s, 0, &mut world);
            let mut local: Vec<DQuat> = clip.rotations(0).to_vec();
            let r = solve_two_bone(&s, &mut world, &mut local, chain, target);
            assert!(r.reachable && r.error < 1e-9, "{target:?}: {r:?}");
            // The world transforms agree with forward kinematics of the new local rotations.
            let mut check = clip.clone();
            check.rotations_mut(0).copy_from_slice(&local);
            let mut fk = Vec::new();
            check.world_positions(&s, 0, &mut fk);
            assert!((fk[3] - target).length() < 1e-9);
            // The knee keeps its side of the limb: its bend off the hip–ankle axis points the way the
            // original bend (+z off a vertical leg) points once turned with that axis.
            let (a, b, c) = (fk[1], fk[2], fk[3]);
            let axis = (c - a).normalize();
            let bend = (b - a) - axis * (b - a).dot(axis);
            let expected = DQuat::from_rotation_arc(DVec3::NEG_Y, axis) * DVec3::Z;
            assert!(
                bend.dot(expected) > 0.0,
                "knee flipped: {bend:?} vs {expected:?}"
            );
        }
    }

    #[test]
    fn unreachable_targets_are_reported() {
        let s = leg();
        let clip = Clip::rest(&s, 1, 1.0 / 30.0);
        let mut world = Vec::new();
        clip.world_transforms(&s, 0, &mut world);
        let mut local: Vec<DQuat> = clip.rotations(0).to_vec();
        let r = solve_two_bone(
            &s,
            &mut world,
            &mut local,
            chain_to(&s, 3).unwrap(),
            DVec3::new(0.1, -1.0, 0.0),
        );
        assert!(!r.reachable && r.error > 0.5 && r.error.is_finite());
        assert!(local.iter().all(|q| q.is_finite()));
    }
}
