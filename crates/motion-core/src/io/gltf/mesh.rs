//! Meshes for characters: a file's skinned meshes fitted to a skeleton, and generated geometry (the
//! mannequin drawn for a skeleton without a mesh, boxes for props).

#![allow(clippy::wildcard_imports)]

use super::*;

/// The meshes of `import`, skinned and rigid, fitted to `skeleton`: the same joints as the import's
/// (by name), possibly rescaled by a scene (units detected from the figure's height). Meshes whose
/// inverse binds do not agree with the imported skeleton are left out (see below); an empty list when
/// the joints differ.
///
/// With joints `W' = S W S⁻¹` (`S` a uniform scale, the ratio of the skeletons' total bone lengths),
/// vertices `S v` and inverse binds `S B S⁻¹` skin to `S (W B v)`. A mesh is kept when at the rest pose
/// every vertex lies within the joints' bounding box grown by half its diagonal and 30 cm: a file whose
/// inverse binds do not agree with its skeleton puts its vertices metres away, scattered pieces.
#[must_use]
pub fn meshes_for(import: &GltfImport, skeleton: &Skeleton) -> Vec<SkinnedMesh> {
    let joints = skeleton.joint_count();
    if import.skeleton.names() != skeleton.names() {
        return Vec::new();
    }
    let mut rest = Vec::new();
    import
        .rest_pose
        .world_transforms(&import.skeleton, 0, &mut rest);
    let length = |sk: &Skeleton| sk.offsets().iter().map(|o| o.length()).sum::<f64>();
    let file_length = length(&import.skeleton);
    let scale = if file_length > 1e-9 {
        length(skeleton) / file_length
    } else {
        1.0
    };
    let s = DMat4::from_scale(DVec3::splat(scale));
    let s_inv = DMat4::from_scale(DVec3::splat(1.0 / scale));
    import
        .meshes
        .iter()
        .chain(&import.rigid_meshes)
        .filter(|m| m.inverse_bind.len() == joints && bound_at_rest(m, &rest))
        .map(|m| {
            let mut m = m.clone();
            if (scale - 1.0).abs() > 1e-9 {
                for p in &mut m.positions {
                    *p = p.map(|x| (f64::from(x) * scale) as f32);
                }
                for b in &mut m.inverse_bind {
                    *b = s * *b * s_inv;
                }
            }
            m
        })
        .collect()
}

/// Whether `mesh` skins onto the skeleton at the rest pose `rest` (see [`meshes_for`]).
pub(super) fn bound_at_rest(mesh: &SkinnedMesh, rest: &[DAffine3]) -> bool {
    if rest.is_empty() || mesh.positions.is_empty() {
        return false;
    }
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for w in rest {
        lo = lo.min(w.translation);
        hi = hi.max(w.translation);
    }
    let margin = 0.5 * (hi - lo).length() + 0.3;
    let (lo, hi) = (lo - DVec3::splat(margin), hi + DVec3::splat(margin));
    mesh.skinned_positions(rest)
        .iter()
        .all(|p| p.is_finite() && p.cmpge(lo).all() && p.cmple(hi).all())
}

/// Triangles of boxes `(centre, size)`: positions, unit normals and indices.
pub(super) fn boxes_geometry(parts: &[(DVec3, DVec3)]) -> (Vec<f32>, Vec<f32>, Vec<u32>) {
    let unit = box_mesh();
    let (mut positions, mut normals, mut indices) = (Vec::new(), Vec::new(), Vec::new());
    for (centre, size) in parts {
        let base = (positions.len() / 3) as u32;
        for (p, n) in unit.positions.iter().zip(&unit.normals) {
            let p = *centre + DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) * *size;
            positions.extend([p.x as f32, p.y as f32, p.z as f32]);
            normals.extend_from_slice(n);
        }
        indices.extend(unit.indices.iter().map(|i| base + i));
    }
    (positions, normals, indices)
}

/// A unit box (−0.5 … 0.5 on every axis) as a one-joint skinned mesh: joint 0's matrix places it.
#[must_use]
pub fn box_mesh() -> SkinnedMesh {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut indices = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = [0.0f32; 3];
            n[axis] = sign;
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = positions.len() as u32;
            for (a, b) in [(-0.5f32, -0.5f32), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)] {
                let mut p = [0.0f32; 3];
                p[axis] = 0.5 * sign;
                p[u] = a;
                p[v] = b;
                positions.push(p);
                normals.push(n);
            }
            if sign > 0.0 {
                indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
            } else {
                indices.extend([base, base + 2, base + 1, base, base + 3, base + 2]);
            }
        }
    }
    let count = positions.len();
    SkinnedMesh {
        name: "box".into(),
        positions,
        normals,
        joints: vec![[0; 4]; count],
        weights: vec![[1.0, 0.0, 0.0, 0.0]; count],
        indices,
        inverse_bind: vec![DMat4::IDENTITY],
        world_from_node: DMat4::IDENTITY,
        tex_coords: Vec::new(),
        material: None,
    }
}

// ---------------------------------------------------------------------------------------------------
// Mannequin
// ---------------------------------------------------------------------------------------------------

/// Sides of each [`mannequin_mesh`] tube.
pub(super) const TUBE_SIDES: usize = 8;

/// A simple skinned mesh for a skeleton: an 8-sided tube with flat caps along every bone.
///
/// Bones run from each joint's parent to the joint, and from a joint to its end site, in the skeleton's
/// rest pose (offsets with identity rotations); zero-length bones are skipped. Each tube is rigidly
/// weighted to the bone's upper joint. The tube radius is `radius` metres, or half the bone's length if
/// that is less; a radius that is not a positive number means [`DEFAULT_MANNEQUIN_RADIUS`]. A skeleton
/// without any bone gets one upright tube at the root, so the mesh is never empty.
#[must_use]
pub fn mannequin_mesh(skeleton: &Skeleton, radius: f64) -> SkinnedMesh {
    let radius = if radius.is_finite() && radius > 0.0 {
        radius
    } else {
        DEFAULT_MANNEQUIN_RADIUS
    };
    let mut world: Vec<DVec3> = Vec::with_capacity(skeleton.joint_count());
    for (offset, parent) in skeleton.offsets().iter().zip(skeleton.parents()) {
        let p = parent
            .and_then(|p| world.get(p).copied())
            .unwrap_or(DVec3::ZERO);
        world.push(p + *offset);
    }
    let mut mesh = SkinnedMesh {
        name: "mannequin".to_owned(),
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
    for (j, parent) in skeleton.parents().iter().enumerate() {
        if let (Some(p), Some(b)) = (*parent, world.get(j))
            && let Some(a) = world.get(p)
        {
            add_tube(&mut mesh, *a, *b, radius, p);
        }
    }
    for (j, end) in skeleton.end_sites().iter().enumerate() {
        if let (Some(e), Some(a)) = (end, world.get(j)) {
            add_tube(&mut mesh, *a, *a + *e, radius, j);
        }
    }
    if mesh.positions.is_empty() {
        let a = world.first().copied().unwrap_or(DVec3::ZERO);
        add_tube(&mut mesh, a, a + DVec3::Y * (2.0 * radius), radius, 0);
    }
    mesh
}

pub(super) fn add_tube(mesh: &mut SkinnedMesh, a: DVec3, b: DVec3, radius: f64, joint: usize) {
    let axis = b - a;
    let length = axis.length();
    if !(length > 1e-9 && length.is_finite()) {
        return;
    }
    let d = axis / length;
    let r = radius.min(0.5 * length);
    let helper = if d.y.abs() < 0.9 { DVec3::Y } else { DVec3::X };
    let u = d.cross(helper).normalize();
    let v = d.cross(u);
    let joint = u16::try_from(joint).unwrap_or(0);
    let ring: Vec<DVec3> = (0..TUBE_SIDES)
        .map(|k| {
            let angle = k as f64 * std::f64::consts::TAU / TUBE_SIDES as f64;
            u * angle.cos() + v * angle.sin()
        })
        .collect();
    let first = mesh.positions.len() as u32;
    let mut push = |p: DVec3, n: DVec3| {
        mesh.positions.push([p.x as f32, p.y as f32, p.z as f32]);
        mesh.normals.push([n.x as f32, n.y as f32, n.z as f32]);
        mesh.joints.push([joint, 0, 0, 0]);
        mesh.weights.push([1.0, 0.0, 0.0, 0.0]);
    };
    // Side: ring at a (first .. first+8), ring at b (first+8 .. first+16), radial normals.
    for dir in &ring {
        push(a + *dir * r, *dir);
    }
    for dir in &ring {
        push(b + *dir * r, *dir);
    }
    // Caps: centre then ring, at a (normal -d) and at b (normal +d).
    push(a, -d);
    for dir in &ring {
        push(a + *dir * r, -d);
    }
    push(b, d);
    for dir in &ring {
        push(b + *dir * r, d);
    }
    let s = TUBE_SIDES as u32;
    let (side_a, side_b, cap_a, cap_b) = (first, first + s, first + 2 * s, first + 3 * s + 1);
    for k in 0..s {
        let k1 = (k + 1) % s;
        mesh.indices.extend_from_slice(&[
            side_a + k,
            side_a + k1,
            side_b + k1,
            side_a + k,
            side_b + k1,
            side_b + k,
        ]);
        mesh.indices
            .extend_from_slice(&[cap_a, cap_a + 1 + k1, cap_a + 1 + k]);
        mesh.indices
            .extend_from_slice(&[cap_b, cap_b + 1 + k, cap_b + 1 + k1]);
    }
}

pub(super) fn unit_or_up(v: DVec3) -> [f32; 3] {
    let n = v.normalize_or_zero();
    let n = if n == DVec3::ZERO { DVec3::Y } else { n };
    [n.x as f32, n.y as f32, n.z as f32]
}

/// Area-weighted vertex normals of a triangle list.
pub(super) fn compute_normals(positions: &[[f32; 3]], indices: &[u32]) -> Vec<[f32; 3]> {
    let p = |i: u32| {
        positions.get(i as usize).map_or(DVec3::ZERO, |v| {
            DVec3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
        })
    };
    let mut sums = vec![DVec3::ZERO; positions.len()];
    for tri in indices.chunks_exact(3) {
        let (a, b, c) = (tri[0], tri[1], tri[2]);
        let n = (p(b) - p(a)).cross(p(c) - p(a));
        for i in [a, b, c] {
            if let Some(s) = sums.get_mut(i as usize) {
                *s += n;
            }
        }
    }
    sums.into_iter().map(unit_or_up).collect()
}
