//! Full-body refinement after path editing (Section 4.3): feet stay planted where they touched the ground.
//!
//! Path editing moves and turns the whole body frame by frame, so a foot that was still on the ground in
//! the source clip slides in the edited one. For every contact of the source clip (found by
//! [`crate::body::contact`]) we take the rigid ground motion `T = W'_m W_m^{-1}` of the root at the contact's
//! middle frame `m` (edited root times inverse source root: a turn about +Y and a shift on the ground) and
//! ask the edited foot to follow `T` applied to the *source* foot during the whole contact — position and
//! orientation. So the foot keeps exactly the source's own small motions during contact (the heel rolling
//! off, the toe pivoting) and the sliding after refinement is the source clip's own.
//!
//! Where a planted ankle is out of reach (a stretched stride), the pelvis is lowered just enough, and that
//! drop is smoothed over time by a displacement map of its own. At every contact frame an analytic two-bone IK ([`crate::body::ik`]) bends hip and knee to put the ankle on
//! its target and sets the ankle to its target orientation. Those per-frame corrections (rotation vectors
//! of hip, knee and ankle) become a hierarchical B-spline displacement map ([`crate::body::displacement`]) added
//! to the whole clip, so a corrected contact blends in and out over the swing instead of popping; a last IK
//! pass at contact frames removes what the map leaves (a fraction of a millimetre).
//!
//! [`RefineReport`] measures what a person would see: foot sliding (mean horizontal speed of each planted
//! ankle over its contact frames) in the source clip, after path editing and after refinement; the largest
//! IK error; and the largest angular acceleration of the leg joints before and after, to show refinement
//! adds no pops.

use glam::{DAffine3, DQuat, DVec3};
use serde::Serialize;

use crate::body::clip::Clip;
use crate::body::contact::{self, ContactOptions, Contacts};
use crate::body::displacement;
use crate::body::ik::{self, Chain, rotation_of};
use crate::body::skeleton::Skeleton;

/// Measurements of one refinement.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RefineReport {
    /// Mean horizontal speed of planted ankles over contact frames, m/s: source clip, after path editing,
    /// after refinement (see [`FrameTiming`] for how the frames are timed).
    pub foot_sliding_m_s: [f64; 3],
    /// Contact frames (both feet counted).
    pub contact_frames: usize,
    /// Largest distance of a planted ankle from its target after refinement, metres.
    pub max_contact_error_m: f64,
    /// Contact frames whose target was out of the leg's reach.
    pub unreachable_frames: usize,
    /// Largest angular acceleration (rad/s²) of the joints refinement changes (hips, knees, ankles), after
    /// path editing and after refinement; the other joints are untouched.
    pub max_angular_acceleration: [f64; 2],
    /// Whether the skeleton had two recognisable legs (otherwise nothing is refined).
    pub legs_found: bool,
}

/// Rotation vector (axis times angle) of a unit quaternion, shortest way round.
fn log(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        return v * 2.0;
    }
    v * (2.0 * s.atan2(q.w) / s)
}

fn exp(v: DVec3) -> DQuat {
    let angle = v.length();
    if angle < 1e-12 {
        return DQuat::from_xyzw(v.x * 0.5, v.y * 0.5, v.z * 0.5, 1.0).normalize();
    }
    DQuat::from_axis_angle(v / angle, angle)
}

fn closure(skeleton: &Skeleton, joints: &[usize]) -> Vec<usize> {
    skeleton.ancestors_closure(joints)
}

fn partial_world(
    skeleton: &Skeleton,
    clip: &Clip,
    f: usize,
    set: &[usize],
    out: &mut Vec<DAffine3>,
) {
    clip.world_transforms_of(skeleton, f, set, out);
}

/// [`partial_world`] for every frame.
fn world_all(skeleton: &Skeleton, clip: &Clip, set: &[usize]) -> Vec<Vec<DAffine3>> {
    (0..clip.frame_count())
        .map(|f| {
            let mut w = Vec::new();
            partial_world(skeleton, clip, f, set, &mut w);
            w
        })
        .collect()
}

/// Contact intervals `[a, b]` of one side.
fn intervals(planted: &[bool]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut f = 0;
    while f < planted.len() {
        if planted[f] {
            let a = f;
            while f + 1 < planted.len() && planted[f + 1] {
                f += 1;
            }
            out.push((a, f));
        }
        f += 1;
    }
    out
}

/// Mean horizontal ankle speed over consecutive contact frames of both legs; the step from frame `f`
/// to `f + 1` takes `dt(f)` seconds, and steps where `skip(f)` are left out.
fn sliding(
    world: &[Vec<DAffine3>],
    legs: &[Chain; 2],
    contacts: &Contacts,
    dt: &dyn Fn(usize) -> f64,
    skip: &dyn Fn(usize) -> bool,
) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for (s, leg) in legs.iter().enumerate() {
        for (a, b) in intervals(&contacts.planted[s]) {
            for f in (a..b).filter(|&f| !skip(f)) {
                let step = dt(f);
                if step <= 0.0 {
                    continue;
                }
                let d = world[f + 1][leg.end].translation - world[f][leg.end].translation;
                sum += d.x.hypot(d.z) / step;
                count += 1;
            }
        }
    }
    if count == 0 { 0.0 } else { sum / count as f64 }
}

/// How the frames of a refinement play: when each frame of the edited motion plays (seconds; `None`:
/// the source's own frame time) and where the source is spliced from several clips (frames where a
/// segment starts, [`crate::scene::LoadedCharacter::joins`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameTiming<'a> {
    /// Scene time of every frame of the edited motion (the time warp's), when it is retimed.
    pub times: Option<&'a [f64]>,
    /// Frames at which a spliced segment starts: the source's own sliding is measured without the
    /// steps into them and through the blend after them ([`crate::body::splice::BLEND_FRAMES`]), which no
    /// source file has, so that sliding a splice causes shows as the edit's.
    pub joins: &'a [usize],
}

/// Largest frame-to-frame change of any joint's angular velocity, over the frame time squared.
#[must_use]
pub fn max_angular_acceleration(clip: &Clip) -> f64 {
    let all: Vec<usize> = (0..clip.joint_count()).collect();
    max_angular_acceleration_of(clip, &all)
}

/// [`max_angular_acceleration`] over the joints in `joints` only.
#[must_use]
pub fn max_angular_acceleration_of(clip: &Clip, joints: &[usize]) -> f64 {
    let n = clip.frame_count();
    let h = clip.frame_time();
    let mut worst = 0.0f64;
    for &j in joints {
        let mut prev: Option<DVec3> = None;
        for f in 0..n.saturating_sub(1) {
            let v = log(clip.rotations(f)[j].inverse() * clip.rotations(f + 1)[j]) / h;
            if let Some(p) = prev {
                worst = worst.max((v - p).length() / h);
            }
            prev = Some(v);
        }
    }
    worst
}

/// Target world transform of the ankle at every contact frame of side `s`, or `None` off contact.
fn targets(
    src: &[Vec<DAffine3>],
    edit: &[Vec<DAffine3>],
    leg: Chain,
    planted: &[bool],
) -> Vec<Option<(DVec3, DQuat)>> {
    let mut out = vec![None; planted.len()];
    for (a, b) in intervals(planted) {
        let m = usize::midpoint(a, b);
        let t = edit[m][0] * src[m][0].inverse();
        let turn = rotation_of(&t);
        for f in a..=b {
            let ankle = &src[f][leg.end];
            out[f] = Some((
                t.transform_point3(ankle.translation),
                (turn * rotation_of(ankle)).normalize(),
            ));
        }
    }
    out
}

/// IK on one frame: ankle to `target`, ankle orientation to `orientation`. Returns the new local
/// rotations of the three joints and the result.
fn solve_frame(
    skeleton: &Skeleton,
    world: &mut [DAffine3],
    local: &mut [DQuat],
    leg: Chain,
    target: DVec3,
    orientation: DQuat,
    set: &[usize],
) -> ik::IkResult {
    let r = ik::solve_two_bone_in(skeleton, world, local, leg, target, Some(set));
    let delta = (orientation * rotation_of(&world[leg.end]).inverse()).normalize();
    ik::apply_world_delta_in(skeleton, world, local, leg.end, delta, Some(set));
    r
}

/// Applies per-frame IK fixes smoothly: at each of `frames`, `solve(clip, f)` gives the fixed local
/// rotations; their differences on `joints` (at most `D / 3`), as rotation vectors, become a displacement
/// map added to the whole clip — twice, the second round fitting what the first left — and a last pass sets
/// the fixes exactly at `frames`. Returns the last pass's IK results.
fn blend_fixes<const D: usize>(
    out: &mut Clip,
    joints: &[usize],
    frames: &[usize],
    solve: impl Fn(&Clip, usize) -> (Vec<DQuat>, ik::IkResult),
) -> Vec<ik::IkResult> {
    let n = out.frame_count();
    debug_assert!(joints.len() * 3 <= D, "at most D / 3 joints");
    for _ in 0..2 {
        let mut samples: Vec<(usize, [f64; D])> = Vec::with_capacity(frames.len());
        for &f in frames {
            let (local, _) = solve(out, f);
            let mut v = [0.0; D];
            for (m, j) in joints.iter().enumerate() {
                let d = log(out.rotations(f)[*j].inverse() * local[*j]);
                v[3 * m..3 * m + 3].copy_from_slice(&d.to_array());
            }
            samples.push((f, v));
        }
        let map = displacement::fit(n, &samples);
        for (f, d) in map.iter().enumerate() {
            let rots = out.rotations_mut(f);
            for (m, j) in joints.iter().enumerate() {
                rots[*j] =
                    (rots[*j] * exp(DVec3::new(d[3 * m], d[3 * m + 1], d[3 * m + 2]))).normalize();
            }
        }
    }
    frames
        .iter()
        .map(|&f| {
            let (local, r) = solve(out, f);
            out.rotations_mut(f).copy_from_slice(&local);
            r
        })
        .collect()
}

/// Refines `edited` (the source clip moved along its edited path, at the source's frames) so that every
/// source contact stays planted. `source` gives the contacts and the foot motion during them.
#[must_use]
pub fn refine_feet(
    skeleton: &Skeleton,
    source: &Clip,
    edited: &Clip,
    options: &ContactOptions,
) -> (Clip, RefineReport) {
    refine_feet_timed(skeleton, source, edited, options, FrameTiming::default())
}

/// [`refine_feet`], with the sliding figures of the report measured as the frames play: the edited and
/// refined motions at the warped times of `timing`, the source within its spliced segments.
#[must_use]
pub fn refine_feet_timed(
    skeleton: &Skeleton,
    source: &Clip,
    edited: &Clip,
    options: &ContactOptions,
    timing: FrameTiming<'_>,
) -> (Clip, RefineReport) {
    let mut report = RefineReport::default();
    let n = source.frame_count();
    let Some(legs) = ik::leg_chains(skeleton) else {
        return (edited.clone(), report);
    };
    if n != edited.frame_count() || n < 2 {
        return (edited.clone(), report);
    }
    report.legs_found = true;
    let h = source.frame_time();
    let contacts = contact::detect(skeleton, source, options);
    // Forward kinematics only where it is read: the root and the two legs with their ancestors.
    let leg_joints: Vec<usize> = legs
        .iter()
        .flat_map(|l| [l.upper, l.middle, l.end])
        .collect();
    let mut wanted = leg_joints.clone();
    wanted.push(0);
    let set = closure(skeleton, &wanted);
    let src_world = world_all(skeleton, source, &set);
    let edit_world = world_all(skeleton, edited, &set);
    report.contact_frames = contacts
        .planted
        .iter()
        .map(|p| p.iter().filter(|x| **x).count())
        .sum();
    let own_step = |_: usize| h;
    let warped_step = |f: usize| match timing.times {
        Some(t) if t.len() == n => t[f + 1] - t[f],
        _ => h,
    };
    let in_splice = |f: usize| {
        timing
            .joins
            .iter()
            .any(|&j| f + 1 >= j && f < j + crate::body::splice::BLEND_FRAMES)
    };
    let never = |_: usize| false;
    report.foot_sliding_m_s[0] = sliding(&src_world, &legs, &contacts, &own_step, &in_splice);
    report.foot_sliding_m_s[1] = sliding(&edit_world, &legs, &contacts, &warped_step, &never);
    report.max_angular_acceleration[0] = max_angular_acceleration_of(edited, &leg_joints);

    let mut out = edited.clone();
    let tgs: Vec<Vec<Option<(DVec3, DQuat)>>> = legs
        .iter()
        .enumerate()
        .map(|(s, leg)| targets(&src_world, &edit_world, *leg, &contacts.planted[s]))
        .collect();
    // Lower the pelvis where a planted ankle is out of the leg's reach (a longer stride needs a lower
    // hip), smoothed over time like the joint corrections.
    // Three rounds: the smoothed drop falls a little short of a sharp need, the next round adds the rest.
    for round in 0..3 {
        // The first round looks at the edited pose itself, whose transforms are already at hand.
        let computed;
        let world_now = if round == 0 {
            &edit_world
        } else {
            computed = world_all(skeleton, &out, &set);
            &computed
        };
        let mut drops: Vec<(usize, [f64; 1])> = Vec::new();
        let mut worst = 0.0f64;
        for f in 0..n {
            let mut drop = 0.0f64;
            let mut any = false;
            for (leg, tg) in legs.iter().zip(&tgs) {
                let Some((t, _)) = tg[f] else { continue };
                any = true;
                let w = &world_now[f];
                let hip = w[leg.upper].translation;
                let reach = 0.999
                    * ((w[leg.middle].translation - hip).length()
                        + (w[leg.end].translation - w[leg.middle].translation).length());
                let v = hip - t;
                let flat2 = v.x * v.x + v.z * v.z;
                if v.length() > reach && reach * reach > flat2 {
                    drop = drop.max(v.y - (reach * reach - flat2).sqrt());
                }
            }
            if any {
                worst = worst.max(drop);
                drops.push((f, [drop]));
            }
        }
        if worst < 1e-5 {
            break;
        }
        let map = displacement::fit(n, &drops);
        for (f, d) in map.iter().enumerate() {
            out.translations_mut(f)[0].y -= d[0].max(0.0);
        }
    }
    for (leg, tg) in legs.iter().zip(&tgs) {
        let frames: Vec<usize> = (0..n).filter(|f| tg[*f].is_some()).collect();
        // Forward kinematics for this leg only (and its ancestors).
        let set = closure(skeleton, &[leg.upper, leg.middle, leg.end]);
        let results = blend_fixes::<9>(
            &mut out,
            &[leg.upper, leg.middle, leg.end],
            &frames,
            |clip, f| {
                let (pos, rot) = tg[f].unwrap_or((DVec3::ZERO, DQuat::IDENTITY));
                let mut world = Vec::new();
                partial_world(skeleton, clip, f, &set, &mut world);
                let mut local = clip.rotations(f).to_vec();
                let r = solve_frame(skeleton, &mut world, &mut local, *leg, pos, rot, &set);
                (local, r)
            },
        );
        for r in results {
            report.max_contact_error_m = report.max_contact_error_m.max(r.error);
            report.unreachable_frames += usize::from(!r.reachable);
        }
    }
    out.make_rotations_continuous();
    let refined_world = world_all(skeleton, &out, &set);
    report.foot_sliding_m_s[2] = sliding(&refined_world, &legs, &contacts, &warped_step, &never);
    report.max_angular_acceleration[1] = max_angular_acceleration_of(&out, &leg_joints);
    (out, report)
}

/// An end-effector goal for one character: joint `joint` at `targets[k]` (world) at frame `frames[k]`,
/// optionally with a world orientation.
#[derive(Clone, Debug, PartialEq)]
pub struct EffectorGoal {
    /// Index of the scene constraint it comes from (for reports).
    pub constraint: usize,
    /// The constrained joint.
    pub joint: usize,
    /// Frames of the character's own motion.
    pub frames: Vec<usize>,
    /// World target position per frame.
    pub targets: Vec<DVec3>,
    /// World target orientation per frame, if constrained.
    pub orientations: Option<Vec<DQuat>>,
    /// How far the joint goes from where the motion has it to the target: 1 for a hard effector (all
    /// the way), less for a soft one ([`soft_pull`]).
    pub pull: f64,
}

/// The pull of a soft end effector of weight `weight` on a character at `frame_time` seconds per frame:
/// `w·h / (1 + w·h)`, the fraction of the way to its target where the joint minimises
/// `|x − x₀|² + w·h·|x − c|²` (x₀ where the motion has the joint, c the target). Soft rows are weighted
/// by `w·h` throughout (see [`crate::solver::constraints::Strength`]), so weight `1/h` (30 at 30 fps)
/// goes half way, like a soft path constraint against one frame's shape row; weight 300 goes 91 % of the
/// way, weight 1 only 3 %.
#[must_use]
pub fn soft_pull(weight: f64, frame_time: f64) -> f64 {
    let wh = (weight * frame_time).max(0.0);
    if wh.is_finite() { wh / (1.0 + wh) } else { 1.0 }
}

/// How well an end-effector goal was met.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EffectorReport {
    /// Scene constraint index.
    pub constraint: usize,
    /// Largest distance of the joint from its target over the goal's frames, metres.
    pub max_distance_m: f64,
    /// Frames where the target was out of the limb's reach (the joint then points at it from as close as
    /// it gets, and `max_distance_m` says how far it stayed).
    pub unreachable_frames: usize,
}

/// Puts joints on end-effector targets (hands on a box, a hand on a partner's hand): two-bone IK on the
/// chain above each joint at its goal frames — with up to three joints above the limb (shoulder, chest,
/// spine) leaning towards a target the limb cannot reach, each by at most 30° (two sweeps of
/// [`ik::lean_towards`]) —
/// blended in and out with a displacement map, exact at the goal frames where reachable. A soft goal
/// (`pull` < 1) aims at the point that fraction of the way from where `clip` has the joint to the target
/// (and turns that fraction of the way to its orientation). Goals are applied in order; later goals win
/// where chains overlap.
#[must_use]
pub fn refine_effectors(
    skeleton: &Skeleton,
    clip: &Clip,
    goals: &[EffectorGoal],
) -> (Clip, Vec<EffectorReport>) {
    let mut out = clip.clone();
    let n = clip.frame_count();
    let mut reports = Vec::with_capacity(goals.len());
    for goal in goals {
        let mut report = EffectorReport {
            constraint: goal.constraint,
            ..EffectorReport::default()
        };
        let Some(chain) = ik::chain_to(skeleton, goal.joint) else {
            report.unreachable_frames = goal.frames.len();
            report.max_distance_m = f64::INFINITY;
            reports.push(report);
            continue;
        };
        // Up to three joints above the limb (shoulder, chest, spine) may bend when a target is out of the
        // limb's reach; the pelvis and root stay (the path decides where the body is).
        let pelvis = skeleton.pelvis();
        let mut spine = Vec::new();
        let mut up = skeleton.parents()[chain.upper];
        while let Some(j) = up {
            if j == pelvis || j == 0 || spine.len() == 3 {
                break;
            }
            spine.push(j);
            up = skeleton.parents()[j];
        }
        let moved: Vec<usize> = spine
            .iter()
            .copied()
            .chain([chain.upper, chain.middle, chain.end])
            .collect();
        let set = closure(skeleton, &[chain.upper, chain.middle, chain.end]);
        // A soft goal's aim, from the joint as the input motion has it (fixed before any fix blends in).
        let pull = goal.pull.clamp(0.0, 1.0);
        let (aims, aim_orientations) = if pull < 1.0 {
            let mut world = Vec::new();
            let mut aims = Vec::with_capacity(goal.targets.len());
            let mut turns = Vec::with_capacity(goal.targets.len());
            for (k, target) in goal.targets.iter().enumerate() {
                let f = goal
                    .frames
                    .get(k)
                    .copied()
                    .unwrap_or(0)
                    .min(n.saturating_sub(1));
                partial_world(skeleton, clip, f, &set, &mut world);
                let here = world[chain.end];
                aims.push(here.translation.lerp(*target, pull));
                if let Some(o) = goal.orientations.as_ref().and_then(|o| o.get(k)) {
                    turns.push(rotation_of(&here).slerp(*o, pull).normalize());
                }
            }
            let turns = goal.orientations.as_ref().map(|_| turns);
            (aims, turns)
        } else {
            (goal.targets.clone(), goal.orientations.clone())
        };
        let solve = |out: &Clip,
                     k: usize,
                     world: &mut Vec<DAffine3>|
         -> (Vec<DQuat>, ik::IkResult) {
            let f = goal.frames[k];
            partial_world(skeleton, out, f, &set, world);
            let mut local = out.rotations(f).to_vec();
            let target = aims[k];
            let mut r =
                ik::solve_two_bone_in(skeleton, world, &mut local, chain, target, Some(&set));
            // Two leaning sweeps at most: each spine joint turns by no more than 2 × MAX_LEAN (30°).
            for _ in 0..2 {
                if r.reachable || spine.is_empty() {
                    break;
                }
                ik::lean_towards(skeleton, world, &mut local, &spine, chain.end, target, &set);
                r = ik::solve_two_bone_in(skeleton, world, &mut local, chain, target, Some(&set));
            }
            if let Some(o) = &aim_orientations {
                let delta = (o[k] * rotation_of(&world[chain.end]).inverse()).normalize();
                ik::apply_world_delta_in(skeleton, world, &mut local, chain.end, delta, Some(&set));
            }
            (local, r)
        };
        let index_of: std::collections::BTreeMap<usize, usize> = goal
            .frames
            .iter()
            .enumerate()
            .filter(|(k, f)| *k < goal.targets.len() && **f < n)
            .map(|(k, f)| (*f, k))
            .collect();
        let frames: Vec<usize> = index_of.keys().copied().collect();
        let results = blend_fixes::<18>(&mut out, &moved, &frames, |clip, f| {
            let mut world = Vec::new();
            solve(clip, index_of[&f], &mut world)
        });
        for r in results {
            report.max_distance_m = report.max_distance_m.max(r.error);
            report.unreachable_frames += usize::from(!r.reachable);
        }
        reports.push(report);
    }
    out.make_rotations_continuous();
    (out, reports)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_and_exp_are_inverse() {
        for v in [
            DVec3::new(0.3, -0.2, 0.1),
            DVec3::new(0.0, 3.0, 0.0),
            DVec3::ZERO,
        ] {
            let back = log(exp(v));
            assert!((back - v).length() < 1e-12, "{v:?} -> {back:?}");
        }
    }
}
