//! What the 3D view shows of an [`EditorState`]: characters skinned at the playhead, props, the ground
//! grid, every character's motion path (original faint, edited bold, a tick every ten frames) and the
//! constraint glyphs — as a [`Frame`] for [`crate::render3d::Renderer3d`].

use glam::{DAffine3, DMat4, DVec2, DVec3, Mat4, Vec3};
use motion_core::io::gltf::SkinnedMesh;
use motion_core::scene;
use motion_core::scene::props::PropMotion;
use motion_core::solver::constraints::Frames;

use crate::render3d::{DrawMesh, Frame, LineVertex, OrbitCamera, box_mesh};
use crate::state::EditorState;

/// Colours given to characters without one of their own (linear RGB).
pub const PALETTE: [[f32; 3]; 8] = [
    [0.85, 0.35, 0.25],
    [0.25, 0.55, 0.85],
    [0.35, 0.75, 0.35],
    [0.85, 0.70, 0.25],
    [0.65, 0.40, 0.80],
    [0.25, 0.75, 0.75],
    [0.85, 0.50, 0.65],
    [0.60, 0.60, 0.60],
];

/// Meshes of a scene (each character's own skinned meshes when its clip is a glTF/GLB file with
/// them, a humanoid figure built from the skeleton otherwise ([`crate::figure`]); then a box for props and
/// the floor) and how to draw them.
#[derive(Debug)]
pub struct SceneView {
    /// The meshes, for [`crate::render3d::Renderer3d::new`].
    pub meshes: Vec<SkinnedMesh>,
    /// Per character, the indices of its meshes.
    pub character_meshes: Vec<Vec<usize>>,
    box_index: usize,
    /// The original paths' lines and the key of the paths they were drawn from.
    static_lines: std::sync::Mutex<Option<(u64, std::sync::Arc<Vec<LineVertex>>)>>,
    /// The edited paths' lines and the key of the paths they were drawn from.
    edited_cache: std::sync::Mutex<Option<(u64, std::sync::Arc<Vec<LineVertex>>)>>,
}

/// The skinned meshes of a character whose first segment is a glTF/GLB file, if it has any
/// ([`motion_core::io::gltf::meshes_for`]; no more joints than the renderer's limit).
fn own_meshes(state: &EditorState, k: usize) -> Option<Vec<SkinnedMesh>> {
    let seg = state.scene.scene.characters[k].segments.first()?;
    let path = state.scene.base_dir.join(&seg.clip);
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    if ext != "glb" && ext != "gltf" {
        return None;
    }
    let import =
        motion_core::io::gltf::read_file(&path, &motion_core::io::gltf::GltfOptions::default())
            .ok()?;
    let skeleton = &state.scene.characters[k].skeleton;
    if skeleton.joint_count() > crate::render3d::MAX_JOINTS {
        return None;
    }
    let meshes = motion_core::io::gltf::meshes_for(&import, skeleton);
    (!meshes.is_empty()).then_some(meshes)
}

/// The colour of character `k`.
#[must_use]
pub fn color_of(state: &EditorState, k: usize) -> [f32; 3] {
    state.scene.scene.characters[k]
        .color
        .unwrap_or(PALETTE[k % PALETTE.len()])
}

fn push_line(out: &mut Vec<LineVertex>, a: Vec3, b: Vec3, color: [f32; 4]) {
    out.push(LineVertex {
        position: a.to_array(),
        color,
    });
    out.push(LineVertex {
        position: b.to_array(),
        color,
    });
}

fn ground(p: DVec2, y: f32) -> Vec3 {
    Vec3::new(p.x as f32, y, p.y as f32)
}

/// What the viewport shows beyond the scene itself: hover and selection highlights, the constraints
/// the fault panel points at, onion-skin ghosts and the move gizmo.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overlay {
    /// The character under the pointer (drawn brighter, its path thicker).
    pub hovered: Option<usize>,
    /// The selected characters (a ring on the ground under each).
    pub selected: Vec<usize>,
    /// Constraints (scene indices) to point at: a red marker on every frame they hold.
    pub highlighted: Vec<usize>,
    /// Scene times at which the selected characters are also drawn as ghosts (onion skin).
    pub ghosts: Vec<f64>,
    /// The move gizmo: its ground centre and radius (metres).
    pub gizmo: Option<(DVec2, f64)>,
}

/// The frames constraint `c` holds, as (character name, frame): every instant, a range's ends, the
/// partner's frame.
#[must_use]
pub fn constraint_frames(c: &scene::Constraint) -> Vec<(&str, usize)> {
    use scene::Constraint as C;
    let ends = |f: &Frames| match f {
        Frames::Instant { frame } => vec![*frame],
        Frames::Range { frames, .. } => vec![frames[0], frames[1]],
    };
    let mut out: Vec<(&str, usize)> = Vec::new();
    match c {
        C::PinPosition {
            character, frames, ..
        }
        | C::PinDirection {
            character, frames, ..
        }
        | C::PropRelative {
            character, frames, ..
        }
        | C::EndEffector {
            character, frames, ..
        } => out.extend(ends(frames).into_iter().map(|f| (character.as_str(), f))),
        C::RelativePosition {
            character,
            frames,
            other,
            other_frame,
            ..
        }
        | C::RelativeDirection {
            character,
            frames,
            other,
            other_frame,
            ..
        } => {
            out.extend(ends(frames).into_iter().map(|f| (character.as_str(), f)));
            out.push((other.as_str(), *other_frame));
        }
        C::AbsoluteTime {
            character, frame, ..
        } => out.push((character.as_str(), *frame)),
        C::Duration {
            character,
            from,
            to,
            ..
        } => out.extend([(character.as_str(), *from), (character.as_str(), *to)]),
        C::Sync {
            character,
            frame,
            other,
            other_frame,
            ..
        } => out.extend([(character.as_str(), *frame), (other.as_str(), *other_frame)]),
    }
    out
}

/// A circle of `radius` on the ground at `centre`, height `y`.
fn push_circle(out: &mut Vec<LineVertex>, centre: DVec2, radius: f64, y: f32, color: [f32; 4]) {
    let n = 32;
    for i in 0..n {
        let a = |i: usize| {
            let t = i as f64 * std::f64::consts::TAU / n as f64;
            centre + DVec2::new(t.cos(), t.sin()) * radius
        };
        push_line(out, ground(a(i), y), ground(a(i + 1), y), color);
    }
}

impl SceneView {
    /// Meshes for the characters of `state` (their own, or a figure built from each skeleton).
    #[must_use]
    pub fn new(state: &EditorState) -> Self {
        let mut meshes: Vec<SkinnedMesh> = Vec::new();
        let mut character_meshes = Vec::new();
        for (k, c) in state.scene.characters.iter().enumerate() {
            let own = own_meshes(state, k)
                .unwrap_or_else(|| vec![crate::figure::humanoid_mesh(&c.skeleton)]);
            character_meshes.push((meshes.len()..meshes.len() + own.len()).collect());
            meshes.extend(own);
        }
        meshes.push(box_mesh());
        Self {
            box_index: meshes.len() - 1,
            meshes,
            character_meshes,
            static_lines: std::sync::Mutex::new(None),
            edited_cache: std::sync::Mutex::new(None),
        }
    }

    /// Ground bounds `(min, max)` of every path, edited and original.
    #[must_use]
    pub fn bounds(state: &EditorState) -> (Vec3, Vec3) {
        let mut min = Vec3::splat(f32::INFINITY);
        let mut max = Vec3::splat(f32::NEG_INFINITY);
        for k in 0..state.scene.characters.len() {
            for p in state
                .edited_points(k)
                .iter()
                .chain(state.original_points(k))
            {
                let g = ground(*p, 0.0);
                min = min.min(g);
                max = max.max(g + Vec3::Y * 1.8);
            }
        }
        if !min.is_finite() {
            return (Vec3::splat(-1.0), Vec3::splat(1.0));
        }
        (min, max)
    }

    /// The frame to draw at the playhead, seen by `camera` in an image of `aspect`.
    #[must_use]
    pub fn frame(
        &self,
        state: &EditorState,
        camera: &OrbitCamera,
        aspect: f32,
        overlay: &Overlay,
    ) -> Frame {
        let t = state.playhead;
        let mut frame = Frame {
            view_proj: camera.view_proj(aspect),
            ..Frame::default()
        };
        // The floor: a slab whose top lies just below the grid, three metres past everything.
        let (min, max) = Self::bounds(state);
        let (lo, hi) = (min - Vec3::splat(3.0), max + Vec3::splat(3.0));
        let floor = DMat4::from_translation(glam::DVec3::new(
            0.5 * f64::from(lo.x + hi.x),
            -0.012,
            0.5 * f64::from(lo.z + hi.z),
        )) * DMat4::from_scale(glam::DVec3::new(
            f64::from(hi.x - lo.x),
            0.02,
            f64::from(hi.z - lo.z),
        ));
        frame.meshes.push(DrawMesh {
            mesh: self.box_index,
            color: [0.15, 0.155, 0.165],
            joints: vec![floor.as_mat4()],
            alpha: 1.0,
            shadow: false,
        });
        let poses: Vec<Vec<DAffine3>> = (0..state.scene.characters.len())
            .map(|k| state.pose_at(k, t))
            .collect();
        let mut push_character = |k: usize, pose: &[DAffine3], color: [f32; 3], alpha: f32| {
            for &m in &self.character_meshes[k] {
                let mesh = &self.meshes[m];
                let joints = pose
                    .iter()
                    .zip(&mesh.inverse_bind)
                    .map(|(w, ib)| (DMat4::from(*w) * *ib).as_mat4())
                    .collect();
                frame.meshes.push(DrawMesh {
                    mesh: m,
                    color,
                    joints,
                    alpha,
                    shadow: alpha >= 1.0,
                });
            }
        };
        for (k, pose) in poses.iter().enumerate() {
            let c = color_of(state, k);
            let c = if overlay.hovered == Some(k) {
                c.map(|x| (x * 1.3 + 0.12).min(1.0))
            } else {
                c
            };
            push_character(k, pose, c, 1.0);
        }
        // Onion skin: the selected characters at the ghost times, faint.
        for &k in &overlay.selected {
            for &g in &overlay.ghosts {
                if k < poses.len() && (g - t).abs() > 1e-6 {
                    push_character(k, &state.pose_at(k, g), color_of(state, k), 0.28);
                }
            }
        }
        // Props at the playhead.
        let root_at = |c: usize, time: f64| state.root_at(c, time);
        let hands_at = |c: usize, time: f64| state.hands_at(c, time);
        for spec in &state.scene.scene.props {
            let motion = PropMotion::new(spec, &state.scene, &root_at, &hands_at);
            let pose = DMat4::from(motion.pose(t, &root_at, &hands_at));
            for (centre, size) in motion_core::scene::props::prop_parts(spec) {
                let m = pose * DMat4::from_translation(centre) * DMat4::from_scale(size);
                frame.meshes.push(DrawMesh {
                    mesh: self.box_index,
                    color: [0.62, 0.47, 0.30],
                    joints: vec![m.as_mat4()],
                    alpha: 1.0,
                    shadow: true,
                });
            }
        }
        frame.layers = [self.original_lines(state), self.edited_lines(state)];
        Self::lines(state, &mut frame.lines);
        Self::effector_lines(state, &poses, &mut frame.lines);
        Self::overlay_lines(state, &poses, overlay, &mut frame.lines);
        frame
    }

    /// The original paths, faint: built and uploaded again only when they change (a new scene, a
    /// discrete change), keyed by every path's length and its points at both ends and the middle.
    fn original_lines(&self, state: &EditorState) -> (u64, std::sync::Arc<Vec<LineVertex>>) {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for k in 0..state.scene.characters.len() {
            let p = state.original_points(k);
            p.len().hash(&mut h);
            for q in [p.first(), p.get(p.len() / 2), p.last()]
                .into_iter()
                .flatten()
            {
                q.x.to_bits().hash(&mut h);
                q.y.to_bits().hash(&mut h);
            }
            color_of(state, k).map(f32::to_bits).hash(&mut h);
        }
        let key = h.finish();
        let mut cache = self
            .static_lines
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some((k, lines)) = cache.as_ref()
            && *k == key
        {
            return (key, lines.clone());
        }
        let mut out = Vec::new();
        for k in 0..state.scene.characters.len() {
            let [r, g, b] = color_of(state, k);
            for w in state.original_points(k).windows(2) {
                push_line(
                    &mut out,
                    ground(w[0], 0.01),
                    ground(w[1], 0.01),
                    [r, g, b, 0.3],
                );
            }
        }
        let lines = std::sync::Arc::new(out);
        *cache = Some((key, lines.clone()));
        (key, lines)
    }

    /// The edited paths (bold, a tick every ten frames, arrowheads, start and end marks): built and
    /// uploaded again only when a path changed (a drag step, not a frame of playback), keyed by a hash
    /// of every edited point.
    fn edited_lines(&self, state: &EditorState) -> (u64, std::sync::Arc<Vec<LineVertex>>) {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for k in 0..state.scene.characters.len() {
            let p = state.edited_points(k);
            p.len().hash(&mut h);
            for q in p {
                q.x.to_bits().hash(&mut h);
                q.y.to_bits().hash(&mut h);
            }
            color_of(state, k).map(f32::to_bits).hash(&mut h);
        }
        let key = h.finish();
        let mut cache = self
            .edited_cache
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some((k, lines)) = cache.as_ref()
            && *k == key
        {
            return (key, lines.clone());
        }
        let mut out = Vec::new();
        for k in 0..state.scene.characters.len() {
            let [r, g, b] = color_of(state, k);
            let edited = state.edited_points(k);
            for w in edited.windows(2) {
                push_line(
                    &mut out,
                    ground(w[0], 0.02),
                    ground(w[1], 0.02),
                    [r, g, b, 1.0],
                );
            }
            for (i, p) in edited.iter().enumerate().step_by(10) {
                let tangent = edited[(i + 1).min(edited.len() - 1)] - edited[i.saturating_sub(1)];
                let n = DVec2::new(tangent.y, -tangent.x).normalize_or_zero() * 0.06;
                push_line(
                    &mut out,
                    ground(*p - n, 0.02),
                    ground(*p + n, 0.02),
                    [r, g, b, 0.9],
                );
            }
            // Which way the path runs: an arrowhead every 30 frames, a ring at the start, a square at the end.
            for i in (15..edited.len().saturating_sub(5)).step_by(30) {
                let d = (edited[(i + 2).min(edited.len() - 1)] - edited[i.saturating_sub(2)])
                    .normalize_or_zero();
                if d == DVec2::ZERO {
                    continue;
                }
                let side = DVec2::new(-d.y, d.x) * 0.08;
                let tip = edited[i] + d * 0.08;
                for s in [side, -side] {
                    push_line(
                        &mut out,
                        ground(tip, 0.025),
                        ground(tip - d * 0.16 + s, 0.025),
                        [r, g, b, 1.0],
                    );
                }
            }
            if let (Some(first), Some(last)) = (edited.first(), edited.last()) {
                push_circle(&mut out, *first, 0.15, 0.02, [r, g, b, 1.0]);
                let e = 0.13;
                let corners = [
                    DVec2::new(-e, -e),
                    DVec2::new(e, -e),
                    DVec2::new(e, e),
                    DVec2::new(-e, e),
                    DVec2::new(-e, -e),
                ];
                for w in corners.windows(2) {
                    push_line(
                        &mut out,
                        ground(*last + w[0], 0.02),
                        ground(*last + w[1], 0.02),
                        [r, g, b, 1.0],
                    );
                }
                push_line(
                    &mut out,
                    ground(*last + corners[0], 0.02),
                    ground(*last + corners[2], 0.02),
                    [r, g, b, 1.0],
                );
            }
        }
        let lines = std::sync::Arc::new(out);
        *cache = Some((key, lines.clone()));
        (key, lines)
    }

    fn lines(state: &EditorState, out: &mut Vec<LineVertex>) {
        // Ground grid, one metre apart, around everything.
        let (min, max) = Self::bounds(state);
        let (x0, x1) = ((min.x - 3.0).floor() as i32, (max.x + 3.0).ceil() as i32);
        let (z0, z1) = ((min.z - 3.0).floor() as i32, (max.z + 3.0).ceil() as i32);
        let grid = [0.55, 0.57, 0.60, 0.28];
        for x in x0..=x1 {
            let c = if x == 0 { [0.8, 0.3, 0.3, 0.7] } else { grid };
            push_line(
                out,
                Vec3::new(x as f32, 0.0, z0 as f32),
                Vec3::new(x as f32, 0.0, z1 as f32),
                c,
            );
        }
        for z in z0..=z1 {
            let c = if z == 0 { [0.3, 0.4, 0.85, 0.7] } else { grid };
            push_line(
                out,
                Vec3::new(x0 as f32, 0.0, z as f32),
                Vec3::new(x1 as f32, 0.0, z as f32),
                c,
            );
        }
        // Every character's own point at the playhead (its edited path is a cached layer).
        for k in 0..state.scene.characters.len() {
            let [r, g, b] = color_of(state, k);
            let edited = state.edited_points(k);
            let u = state.frame_at(k, state.playhead);
            if let Some(p) = edited.get(u.round() as usize) {
                push_line(out, ground(*p, 0.0), ground(*p, 0.25), [r, g, b, 1.0]);
            }
        }
        // Constraint glyphs.
        for c in &state.scene.scene.constraints {
            match c {
                scene::Constraint::PinPosition {
                    target, strength, ..
                } => {
                    let p = *target;
                    let col = if strength.hard {
                        [1.0, 1.0, 1.0, 0.95]
                    } else {
                        [1.0, 0.85, 0.3, 0.95]
                    };
                    push_line(out, ground(p, 0.0), ground(p, 0.6), col);
                    for d in [DVec2::new(0.12, 0.12), DVec2::new(0.12, -0.12)] {
                        push_line(out, ground(p - d, 0.02), ground(p + d, 0.02), col);
                    }
                }
                scene::Constraint::RelativePosition {
                    character,
                    frames,
                    other,
                    other_frame,
                    ..
                } => {
                    let (Some(a), Some(b)) = (
                        state.scene.character_index(character),
                        state.scene.character_index(other),
                    ) else {
                        continue;
                    };
                    let f = match frames {
                        Frames::Instant { frame } => *frame,
                        Frames::Range { frames, .. } => frames[0],
                    };
                    if let (Some(p), Some(q)) = (
                        state.edited_points(a).get(f),
                        state.edited_points(b).get(*other_frame),
                    ) {
                        push_line(
                            out,
                            ground(*p, 0.05),
                            ground(*q, 0.05),
                            [0.3, 0.9, 0.9, 0.9],
                        );
                    }
                }
                _ => {}
            }
        }
        if let Some(s) = state.selection
            && let Some(p) = state.edited_points(s.character).get(s.frame)
        {
            push_line(out, ground(*p, 0.0), ground(*p, 1.0), [1.0, 0.55, 0.1, 1.0]);
            // The selected range, drawn three times a little apart so that it reads as a thick stroke.
            if let Some(end) = state.selection_end {
                let pts = state.edited_points(s.character);
                let (a, b) = (s.frame.min(end), s.frame.max(end).min(pts.len() - 1));
                for lift in [0.03f32, 0.045, 0.06] {
                    for w in pts[a..=b].windows(2) {
                        push_line(
                            out,
                            ground(w[0], lift),
                            ground(w[1], lift),
                            [1.0, 0.55, 0.1, 1.0],
                        );
                    }
                }
            }
        }
        // Discrete-editing regions.
        if state.discrete {
            for r in &state.scene.scene.discrete.regions {
                let (a, b) = (DVec2::from(r.min), DVec2::from(r.max));
                let corners = [a, DVec2::new(b.x, a.y), b, DVec2::new(a.x, b.y), a];
                for w in corners.windows(2) {
                    push_line(
                        out,
                        ground(w[0], 0.03),
                        ground(w[1], 0.03),
                        [0.9, 0.3, 0.9, 0.9],
                    );
                }
            }
        }
    }

    /// Selection rings, highlighted constraints and the gizmo.
    fn overlay_lines(
        state: &EditorState,
        poses: &[Vec<DAffine3>],
        overlay: &Overlay,
        out: &mut Vec<LineVertex>,
    ) {
        for &k in &overlay.selected {
            if let Some(root) = poses.get(k).and_then(|p| p.first()) {
                let c = DVec2::new(root.translation.x, root.translation.z);
                push_circle(out, c, 0.45, 0.03, [1.0, 0.55, 0.1, 1.0]);
                push_circle(out, c, 0.47, 0.03, [1.0, 0.55, 0.1, 1.0]);
            }
        }
        if let Some(k) = overlay.hovered
            && let Some(root) = poses.get(k).and_then(|p| p.first())
        {
            let c = DVec2::new(root.translation.x, root.translation.z);
            push_circle(out, c, 0.4, 0.03, [1.0, 1.0, 1.0, 0.7]);
        }
        let red = [1.0, 0.2, 0.15, 1.0];
        for &i in &overlay.highlighted {
            let Some(c) = state.scene.scene.constraints.get(i) else {
                continue;
            };
            for (name, f) in constraint_frames(c) {
                if let Some(k) = state.scene.character_index(name)
                    && let Some(p) = state.edited_points(k).get(f)
                {
                    push_line(out, ground(*p, 0.0), ground(*p, 2.2), red);
                    push_circle(out, *p, 0.25, 0.04, red);
                    push_circle(out, *p, 0.27, 0.04, red);
                }
            }
        }
        if let Some((c, r)) = overlay.gizmo {
            let ring = [0.95, 0.85, 0.2, 1.0];
            push_circle(out, c, r, 0.05, ring);
            push_circle(out, c, r * 1.03, 0.05, ring);
            // The move handle: a cross with arrowheads at its centre.
            let h = r * 0.3;
            for d in [DVec2::X, DVec2::Y, -DVec2::X, -DVec2::Y] {
                let tip = c + d * h;
                push_line(out, ground(c, 0.05), ground(tip, 0.05), ring);
                let side = DVec2::new(-d.y, d.x) * (0.3 * h);
                push_line(
                    out,
                    ground(tip, 0.05),
                    ground(tip - d * 0.3 * h + side, 0.05),
                    ring,
                );
                push_line(
                    out,
                    ground(tip, 0.05),
                    ground(tip - d * 0.3 * h - side, 0.05),
                    ring,
                );
            }
        }
    }

    /// End-effector targets at the playhead: a cross at a world target, a line from the hand to the
    /// partner's joint for a joint target.
    fn effector_lines(state: &EditorState, poses: &[Vec<DAffine3>], out: &mut Vec<LineVertex>) {
        for c in &state.scene.scene.constraints {
            let scene::Constraint::EndEffector {
                character,
                joint,
                frames,
                target,
                ..
            } = c
            else {
                continue;
            };
            let Some(k) = state.scene.character_index(character) else {
                continue;
            };
            let u = state.frame_at(k, state.playhead);
            let (a, b) = frames.bounds();
            if u < a as f64 - 0.5 || u > b as f64 + 0.5 {
                continue;
            }
            let col = [0.4, 1.0, 0.6, 0.95];
            match target {
                scene::EffectorTarget::World(p) => {
                    let p = DVec3::from(*p).as_vec3();
                    for d in [Vec3::X, Vec3::Y, Vec3::Z] {
                        push_line(out, p - d * 0.06, p + d * 0.06, col);
                    }
                }
                scene::EffectorTarget::Joint {
                    character: other,
                    joint: other_joint,
                    ..
                } => {
                    let (Some(o), Some(j), Some(oj)) = (
                        state.scene.character_index(other),
                        state.scene.characters[k].skeleton.find(joint),
                        state
                            .scene
                            .character_index(other)
                            .and_then(|o| state.scene.characters[o].skeleton.find(other_joint)),
                    ) else {
                        continue;
                    };
                    if let (Some(x), Some(y)) = (poses[k].get(j), poses[o].get(oj)) {
                        push_line(out, x.translation.as_vec3(), y.translation.as_vec3(), col);
                    }
                }
                _ => {}
            }
        }
    }
}

/// Projects a world point to pixel coordinates of an image `size` (x right, y down); `None` behind the
/// camera.
#[must_use]
pub fn project(view_proj: &Mat4, p: Vec3, size: [f32; 2]) -> Option<[f32; 2]> {
    let c = *view_proj * p.extend(1.0);
    if c.w <= 1e-6 {
        return None;
    }
    let ndc = c.truncate() / c.w;
    Some([(ndc.x * 0.5 + 0.5) * size[0], (0.5 - ndc.y * 0.5) * size[1]])
}

/// The ground point (y = 0) under pixel `px` of an image `size`, if the ray meets the ground ahead.
#[must_use]
pub fn ground_under(view_proj: &Mat4, px: [f32; 2], size: [f32; 2]) -> Option<DVec2> {
    let inv = view_proj.inverse();
    let ndc = [px[0] / size[0] * 2.0 - 1.0, 1.0 - px[1] / size[1] * 2.0];
    let near = inv * glam::Vec4::new(ndc[0], ndc[1], 0.0, 1.0);
    let far = inv * glam::Vec4::new(ndc[0], ndc[1], 1.0, 1.0);
    let (a, b) = (near.truncate() / near.w, far.truncate() / far.w);
    let d = b - a;
    if d.y.abs() < 1e-9 {
        return None;
    }
    let s = -a.y / d.y;
    if s <= 0.0 {
        return None;
    }
    let g = a + d * s;
    Some(DVec2::new(f64::from(g.x), f64::from(g.z)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shared characters draw with their own meshes: `CesiumMan`'s skin, and `RobotExpressive`'s four
    /// skinned hands with the fifteen body parts that hang under its joints.
    #[test]
    fn the_shared_glb_characters_draw_with_their_own_meshes() {
        let chars =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/characters");
        if !chars.join("RobotExpressive.glb").is_file() {
            // Outside CI a checkout without `../shared` skips this; CI must have it.
            assert!(
                std::env::var("CI").map_or(true, |v| v != "true"),
                "{}: the shared characters are missing, and CI needs them",
                chars.display()
            );
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let scene = dir.path().join("glb.json");
        let clip = |f: &str| chars.join(f).to_string_lossy().replace('\\', "/");
        let text = serde_json::json!({"version": 1, "characters": [
            {"name": "Robot", "segments": [{"clip": clip("RobotExpressive.glb"), "animation": "Walking"}],
             "placement": {"position": [0, 0]}},
            {"name": "Cesium", "segments": [{"clip": clip("CesiumMan.glb")}],
             "placement": {"position": [3, 0]}}]});
        std::fs::write(&scene, text.to_string()).unwrap();
        let state = EditorState::open(&scene).unwrap();
        let view = SceneView::new(&state);
        let count = |k: usize| view.character_meshes[k].len();
        assert_eq!(count(0), 19, "the robot's own meshes");
        assert_eq!(count(1), 1, "CesiumMan's mesh");
        // Not the mannequin: the robot's first mesh has its file's vertex count.
        assert_eq!(
            view.meshes[view.character_meshes[0][0]].positions.len(),
            256
        );
    }
}
