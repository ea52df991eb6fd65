//! The figure the viewport draws for a character without a mesh of its own: a shaded humanoid built
//! from its skeleton — tapered limbs with rounded joints, a torso, a head, hands and feet — so that a
//! contact (a hand on a box, feet on the ground, two hands meeting) can be judged by eye.
//!
//! Body parts are found the way the refinement finds them ([`motion_core::body::ik::leg_chains`],
//! [`motion_core::body::ik::arm_chains`], a joint named `head`), so every skeleton family of the shared
//! captures (CMU, Daz, iClone, Bandai) gets the same figure; a skeleton where they are not found still
//! gets a limb on every bone. Every part is rigid on one joint; the bind space is the rest pose, as for
//! [`motion_core::io::gltf::mannequin_mesh`].

use glam::{DMat4, DVec3};
use motion_core::Skeleton;
use motion_core::io::gltf::SkinnedMesh;

/// Sides of a limb's cross-section (and of the head's ellipsoid).
const SIDES: usize = 10;
/// Rings of the head's ellipsoid, pole to pole.
const RINGS: usize = 8;
/// Sides and rings of a joint's ball (small on screen: fewer triangles for crowds).
const BALL: (usize, usize) = (8, 5);

/// What a bone is part of, which sets its thickness.
#[derive(Clone, Copy, PartialEq)]
enum Part {
    Thigh,
    Shin,
    UpperArm,
    Forearm,
    /// Below a wrist.
    Finger,
    /// Below an ankle.
    Toe,
    /// Pelvis, spine, chest, neck, collar and hip bones.
    Trunk,
}

impl Part {
    /// Radius at the bone's start and end, for a figure 1.75 m tall.
    fn radii(self) -> (f64, f64) {
        match self {
            Part::Thigh => (0.075, 0.055),
            Part::Shin => (0.05, 0.04),
            Part::UpperArm => (0.045, 0.038),
            Part::Forearm => (0.036, 0.03),
            Part::Finger => (0.011, 0.009),
            Part::Toe => (0.03, 0.025),
            Part::Trunk => (0.085, 0.075),
        }
    }
}

/// Rest-pose world positions of every joint.
fn rest_positions(skeleton: &Skeleton) -> Vec<DVec3> {
    let mut world: Vec<DVec3> = Vec::with_capacity(skeleton.joint_count());
    for (offset, parent) in skeleton.offsets().iter().zip(skeleton.parents()) {
        let p = parent
            .and_then(|p| world.get(p).copied())
            .unwrap_or(DVec3::ZERO);
        world.push(p + *offset);
    }
    world
}

/// Whether joint `j` is `ancestor` or below it.
fn below(skeleton: &Skeleton, mut j: usize, ancestor: usize) -> bool {
    loop {
        if j == ancestor {
            return true;
        }
        match skeleton.parents()[j] {
            Some(p) => j = p,
            None => return false,
        }
    }
}

/// A shaded humanoid for `skeleton` (see the module documentation).
#[must_use]
pub fn humanoid_mesh(skeleton: &Skeleton) -> SkinnedMesh {
    let world = rest_positions(skeleton);
    let n = world.len();
    let mut mesh = SkinnedMesh {
        name: "figure".to_owned(),
        positions: Vec::new(),
        normals: Vec::new(),
        joints: Vec::new(),
        weights: Vec::new(),
        indices: Vec::new(),
        inverse_bind: world.iter().map(|p| DMat4::from_translation(-*p)).collect(),
        world_from_node: DMat4::IDENTITY,
        tex_coords: Vec::new(),
        material: None,
    };
    if n == 0 {
        return mesh;
    }
    // Size: the rest pose's height (end sites included), as a fraction of 1.75 m.
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (j, p) in world.iter().enumerate() {
        let e = skeleton.end_sites()[j].map_or(*p, |e| *p + e);
        lo = lo.min(p.y).min(e.y);
        hi = hi.max(p.y).max(e.y);
    }
    let height = hi - lo;
    let s = if height.is_finite() && height > 0.2 {
        height / 1.75
    } else {
        1.0
    };
    let legs = motion_core::body::ik::leg_chains(skeleton);
    let arms = motion_core::body::ik::arm_chains(skeleton);
    let part_of = |j: usize| -> Part {
        for c in legs.iter().flatten() {
            if j == c.middle {
                return Part::Thigh;
            }
            if j == c.end {
                return Part::Shin;
            }
            if j != c.end && below(skeleton, j, c.end) {
                return Part::Toe;
            }
        }
        for c in arms.iter().flatten() {
            if j == c.middle {
                return Part::UpperArm;
            }
            if j == c.end {
                return Part::Forearm;
            }
            if j != c.end && below(skeleton, j, c.end) {
                return Part::Finger;
            }
        }
        Part::Trunk
    };
    let head = skeleton
        .names()
        .iter()
        .position(|name| name.to_ascii_lowercase().contains("head"));
    // Bones: a tapered limb from the parent to the joint, rigid on the parent, with a ball at the
    // joint. The head's own bone (and anything below it) is the head.
    for (j, parent) in skeleton.parents().iter().enumerate() {
        let Some(p) = *parent else { continue };
        if head.is_some_and(|h| p != h && below(skeleton, p, h)) || head == Some(p) {
            continue;
        }
        let part = part_of(j);
        let (ra, rb) = part.radii();
        let (ra, rb) = (ra * s, rb * s);
        if world[p].distance(world[j]) < 1e-4 {
            continue;
        }
        add_limb(&mut mesh, world[p], world[j], ra, rb, p);
        if !matches!(part, Part::Finger) {
            add_ball(&mut mesh, world[j], rb, j);
        }
    }
    // End sites below the head and the feet are covered by the head and the feet; others (fingers,
    // CMU's thumbs) get a short limb.
    for (j, end) in skeleton.end_sites().iter().enumerate() {
        let Some(e) = end else { continue };
        let part = part_of(j);
        if head.is_some_and(|h| below(skeleton, j, h))
            || matches!(part, Part::Toe | Part::Shin)
            || e.length() < 1e-4
        {
            continue;
        }
        let (_, rb) = part.radii();
        add_limb(&mut mesh, world[j], world[j] + *e, rb * s, 0.8 * rb * s, j);
    }
    // The head: an ellipsoid over the head joint's bone (to its end site or first child), or above it.
    if let Some(h) = head {
        let top = skeleton.end_sites()[h]
            .map(|e| world[h] + e)
            .or_else(|| skeleton.children(h).next().map(|c| world[c]))
            .filter(|t| t.distance(world[h]) > 0.05 * s)
            .unwrap_or(world[h] + DVec3::Y * 0.2 * s);
        let centre = world[h] + 0.55 * (top - world[h]);
        add_ellipsoid(
            &mut mesh,
            centre,
            DVec3::new(0.095 * s, 0.12 * s, 0.105 * s),
            h,
        );
    }
    // Hands: a paddle along the forearm past the wrist.
    for c in arms.iter().flatten() {
        let d = (world[c.end] - world[c.middle]).normalize_or_zero();
        if d == DVec3::ZERO {
            continue;
        }
        let side = if d.y.abs() < 0.9 { DVec3::Y } else { DVec3::Z };
        let across = d.cross(side).normalize();
        let thick = d.cross(across);
        add_box(
            &mut mesh,
            world[c.end] + d * 0.085 * s,
            [d * 0.17 * s, across * 0.085 * s, thick * 0.035 * s],
            c.end,
        );
    }
    // Feet: a block from behind the ankle to the toes, its sole on the rest pose's floor.
    let floor = lo;
    for c in legs.iter().flatten() {
        let ankle = world[c.end];
        let toe = skeleton.children(c.end).next().map(|t| world[t]);
        let tip = toe
            .and_then(|t| {
                let below_toe = skeleton.children(c.end).next()?;
                Some(
                    skeleton.end_sites()[below_toe]
                        .map(|e| t + e)
                        .or_else(|| skeleton.children(below_toe).next().map(|x| world[x]))
                        .unwrap_or(t + (t - ankle).normalize_or_zero() * 0.05 * s),
                )
            })
            .or_else(|| skeleton.end_sites()[c.end].map(|e| ankle + e));
        let mut forward = tip.map_or(DVec3::Z, |t| t - ankle);
        forward.y = 0.0;
        let forward = forward.try_normalize().unwrap_or(DVec3::Z);
        let reach = tip.map_or(0.17 * s, |t| (t - ankle).dot(forward).max(0.1 * s));
        let heel = 0.06 * s;
        let top = ankle.y + 0.03 * s;
        let bottom = if (ankle.y - floor) < 0.25 * s {
            floor
        } else {
            ankle.y - 0.08 * s
        };
        let length = reach + heel;
        let centre =
            DVec3::new(ankle.x, 0.5 * (top + bottom), ankle.z) + forward * (0.5 * length - heel);
        let across = forward.cross(DVec3::Y);
        add_box(
            &mut mesh,
            centre,
            [
                forward * length,
                DVec3::Y * (top - bottom),
                across * 0.095 * s,
            ],
            c.end,
        );
    }
    if mesh.positions.is_empty() {
        add_ellipsoid(&mut mesh, world[0], DVec3::splat(0.1 * s), 0);
    }
    mesh
}

fn push_vertex(mesh: &mut SkinnedMesh, p: DVec3, n: DVec3, joint: usize) {
    mesh.positions.push(p.as_vec3().to_array());
    mesh.normals.push(n.as_vec3().to_array());
    mesh.joints
        .push([u16::try_from(joint).unwrap_or(0), 0, 0, 0]);
    mesh.weights.push([1.0, 0.0, 0.0, 0.0]);
}

/// A truncated cone from `a` (radius `ra`) to `b` (radius `rb`), open at the ends (balls close them).
fn add_limb(mesh: &mut SkinnedMesh, a: DVec3, b: DVec3, ra: f64, rb: f64, joint: usize) {
    let axis = b - a;
    let length = axis.length();
    if !(length > 1e-9 && length.is_finite()) {
        return;
    }
    let d = axis / length;
    let helper = if d.y.abs() < 0.9 { DVec3::Y } else { DVec3::X };
    let u = d.cross(helper).normalize();
    let v = d.cross(u);
    // The side's normal leans towards the thinner end.
    let lean = (ra - rb) / length;
    let first = mesh.positions.len() as u32;
    for k in 0..SIDES {
        let angle = k as f64 * std::f64::consts::TAU / SIDES as f64;
        let dir = u * angle.cos() + v * angle.sin();
        let n = (dir + d * lean).normalize();
        push_vertex(mesh, a + dir * ra, n, joint);
        push_vertex(mesh, b + dir * rb, n, joint);
    }
    for k in 0..SIDES as u32 {
        let next = (k + 1) % SIDES as u32;
        let (a0, b0, a1, b1) = (
            first + 2 * k,
            first + 2 * k + 1,
            first + 2 * next,
            first + 2 * next + 1,
        );
        mesh.indices.extend([a0, a1, b1, a0, b1, b0]);
    }
}

/// An ellipsoid at `centre` with half-axes `radii` along x, y and z.
fn add_ellipsoid(mesh: &mut SkinnedMesh, centre: DVec3, radii: DVec3, joint: usize) {
    add_ellipsoid_with(mesh, centre, radii, joint, (SIDES, RINGS));
}

/// A joint's ball.
fn add_ball(mesh: &mut SkinnedMesh, centre: DVec3, radius: f64, joint: usize) {
    add_ellipsoid_with(mesh, centre, DVec3::splat(radius), joint, BALL);
}

/// An ellipsoid of `sides` around and `rings` pole to pole.
fn add_ellipsoid_with(
    mesh: &mut SkinnedMesh,
    centre: DVec3,
    radii: DVec3,
    joint: usize,
    (sides, rings): (usize, usize),
) {
    let first = mesh.positions.len() as u32;
    for i in 0..=rings {
        let theta = i as f64 * std::f64::consts::PI / rings as f64;
        for k in 0..=sides {
            let phi = k as f64 * std::f64::consts::TAU / sides as f64;
            let unit = DVec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            let normal = (unit / radii).normalize();
            push_vertex(mesh, centre + unit * radii, normal, joint);
        }
    }
    let row = sides as u32 + 1;
    for i in 0..rings as u32 {
        for k in 0..sides as u32 {
            let a = first + i * row + k;
            let b = a + row;
            mesh.indices.extend([a, a + 1, b + 1, a, b + 1, b]);
        }
    }
}

/// A box at `centre` whose edges are the three (orthogonal) vectors `edges`.
fn add_box(mesh: &mut SkinnedMesh, centre: DVec3, edges: [DVec3; 3], joint: usize) {
    for axis in 0..3 {
        let (u, v) = (edges[(axis + 1) % 3], edges[(axis + 2) % 3]);
        for sign in [-1.0, 1.0] {
            let w = edges[axis] * (0.5 * sign);
            let normal = w.normalize_or_zero();
            let base = mesh.positions.len() as u32;
            for (x, y) in [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)] {
                push_vertex(mesh, centre + w + u * x + v * y, normal, joint);
            }
            // Counter-clockwise seen from outside.
            let outward = u.cross(v).dot(w) > 0.0;
            if outward {
                mesh.indices
                    .extend([base, base + 1, base + 2, base, base + 2, base + 3]);
            } else {
                mesh.indices
                    .extend([base, base + 2, base + 1, base, base + 3, base + 2]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The figure of every skeleton family the shared captures use has a head above the shoulders,
    /// hands beyond the wrists and soles on the floor: parts found, not only tubes.
    #[test]
    fn the_demo_skeleton_gets_a_head_hands_and_feet() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/clips/walk_start_stop.bvh");
        let bvh =
            motion_core::io::bvh::read_file(&path, &motion_core::io::bvh::BvhOptions::default())
                .unwrap();
        let mesh = humanoid_mesh(&bvh.skeleton);
        let world = rest_positions(&bvh.skeleton);
        let top = mesh
            .positions
            .iter()
            .map(|p| p[1])
            .fold(f32::NEG_INFINITY, f32::max);
        let bottom = mesh
            .positions
            .iter()
            .map(|p| p[1])
            .fold(f32::INFINITY, f32::min);
        let (lo, hi) = world
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.y), b.max(p.y))
            });
        assert!(f64::from(top) > hi + 0.05, "no head above {hi}: top {top}");
        assert!(f64::from(bottom) <= lo + 1e-3, "feet above the floor");
        let head = bvh
            .skeleton
            .names()
            .iter()
            .position(|n| n.to_ascii_lowercase().contains("head"))
            .unwrap();
        let on_head = mesh
            .joints
            .iter()
            .filter(|j| usize::from(j[0]) == head)
            .count();
        assert!(
            on_head >= (RINGS + 1) * (SIDES + 1),
            "head has {on_head} vertices"
        );
        let arms = motion_core::body::ik::arm_chains(&bvh.skeleton).unwrap();
        for c in arms {
            assert!(
                mesh.joints
                    .iter()
                    .filter(|j| usize::from(j[0]) == c.end)
                    .count()
                    >= 24,
                "no hand on joint {}",
                c.end
            );
        }
        assert_eq!(mesh.indices.len() % 3, 0);
        assert!(
            mesh.indices
                .iter()
                .all(|&i| (i as usize) < mesh.positions.len())
        );
        for n in &mesh.normals {
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((l - 1.0).abs() < 1e-3, "normal {n:?}");
        }
    }
}
