//! Writing an edited scene out: one BVH per character and a GLB of them all (the command line's
//! `troupe edit` and the editor's Export share this).

use std::path::{Path, PathBuf};

use crate::io::bvh;
#[cfg(feature = "json")]
use crate::io::gltf;
use crate::scene::LoadedScene;
#[cfg(feature = "json")]
use crate::scene::props::PropMotion;
#[cfg(feature = "json")]
use crate::scene::reconstruct::OutputClock;
use crate::{Clip, MotionError};
#[cfg(feature = "json")]
use glam::{DAffine3, DVec3};

/// A file-name-safe form of a character's name (letters, digits, `-` and `_` kept, the rest `_`).
#[must_use]
pub fn file_stem(name: &str) -> String {
    name.chars()
        .map(|ch| {
            if ch.is_ascii_alphanumeric() || ch == '-' || ch == '_' {
                ch
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(feature = "json")]
/// The glTF file a character's first segment plays, when it is one.
fn gltf_path(loaded: &LoadedScene, k: usize) -> Option<PathBuf> {
    let seg = loaded.scene.characters.get(k)?.segments.first()?;
    let path = loaded.base_dir.join(&seg.clip);
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    (ext == "glb" || ext == "gltf").then_some(path)
}

#[cfg(feature = "json")]
/// Pose of clip `clip` (uniform frames from scene time `start` every `frame_time`) at scene time `t`:
/// the frames around it and the blend between them.
fn frames_around(clip: &Clip, start: f64, frame_time: f64, t: f64) -> (usize, usize, f64) {
    let n = clip.frame_count().max(1);
    let u = ((t - start) / frame_time).clamp(0.0, (n - 1) as f64);
    let f0 = (u.floor() as usize).min(n - 1);
    (f0, (f0 + 1).min(n - 1), u - f0 as f64)
}

#[cfg(feature = "json")]
/// The GLB of the scene's characters playing `clips` (one "edited" animation each, on `clock`) and its
/// props moving with them. With `meshes`, a character whose clip comes from a glTF file wears that
/// file's own meshes, materials and textures (when they fit its skeleton); any other gets a generated
/// mannequin.
pub fn scene_glb(
    loaded: &LoadedScene,
    clips: &[Clip],
    clock: &OutputClock,
    meshes: bool,
) -> Result<Vec<u8>, MotionError> {
    // Each glTF file read once, however many characters play it (a crowd of one character).
    let mut read: std::collections::HashMap<PathBuf, Option<std::rc::Rc<gltf::GltfImport>>> =
        std::collections::HashMap::new();
    let sources: Vec<Option<std::rc::Rc<gltf::GltfImport>>> = (0..loaded.characters.len())
        .map(|k| {
            let path = gltf_path(loaded, k).filter(|_| meshes)?;
            read.entry(path)
                .or_insert_with_key(|p| {
                    gltf::read_file(p, &gltf::GltfOptions::default())
                        .ok()
                        .map(std::rc::Rc::new)
                })
                .clone()
        })
        .collect();
    let mesh_lists: Vec<Vec<gltf::SkinnedMesh>> = loaded
        .characters
        .iter()
        .zip(&sources)
        .map(|(c, source)| {
            if !meshes {
                return Vec::new();
            }
            let own = source
                .as_ref()
                .map(|imp| gltf::meshes_for(imp, &c.skeleton))
                .unwrap_or_default();
            if own.is_empty() {
                vec![gltf::mannequin_mesh(
                    &c.skeleton,
                    gltf::DEFAULT_MANNEQUIN_RADIUS,
                )]
            } else {
                own
            }
        })
        .collect();
    let named: Vec<Vec<(String, Clip)>> = clips
        .iter()
        .map(|c| vec![(ANIMATION.to_owned(), c.clone())])
        .collect();
    let characters: Vec<gltf::GlbCharacter<'_>> = loaded
        .characters
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let mut g = gltf::GlbCharacter::new(&c.name, &c.skeleton);
            g.clips = &named[k];
            g.meshes = &mesh_lists[k];
            if let Some(imp) = &sources[k]
                && mesh_lists[k]
                    .iter()
                    .any(|m| m.material.is_some() || !m.tex_coords.is_empty())
            {
                g.materials = Some(&imp.materials);
            }
            g
        })
        .collect();
    // Props, posed at every frame of the clock from the written motion.
    let root_at = |k: usize, t: f64| -> DAffine3 {
        let clip = &clips[k];
        let (f0, f1, s) = frames_around(clip, clock.start_s, clock.frame_time_s, t);
        let (a, b) = (clip.local(f0, 0), clip.local(f1, 0));
        DAffine3::from_rotation_translation(
            crate::body::clip::slerp_short(
                crate::body::ik::rotation_of(&a),
                crate::body::ik::rotation_of(&b),
                s,
            ),
            a.translation.lerp(b.translation, s),
        )
    };
    let hands_at = |k: usize, t: f64| -> Option<[DVec3; 2]> {
        let skeleton = &loaded.characters.get(k)?.skeleton;
        let [l, r] = crate::body::ik::arm_chains(skeleton)?;
        let clip = clips.get(k)?;
        let (f0, f1, s) = frames_around(clip, clock.start_s, clock.frame_time_s, t);
        let mut world = Vec::new();
        clip.world_positions(skeleton, f0, &mut world);
        let a = [world[l.end], world[r.end]];
        clip.world_positions(skeleton, f1, &mut world);
        Some([a[0].lerp(world[l.end], s), a[1].lerp(world[r.end], s)])
    };
    let prop_data: Vec<PropTrack> = loaded
        .scene
        .props
        .iter()
        .map(|spec| {
            let motion = PropMotion::new(spec, loaded, &root_at, &hands_at);
            let poses = (0..clock.frames)
                .map(|f| {
                    let t = clock.start_s + f as f64 * clock.frame_time_s;
                    motion.pose(t, &root_at, &hands_at)
                })
                .collect();
            (crate::scene::props::prop_parts(spec), poses)
        })
        .collect();
    let props: Vec<gltf::GlbProp<'_>> = loaded
        .scene
        .props
        .iter()
        .zip(&prop_data)
        .map(|(spec, (parts, poses))| gltf::GlbProp {
            name: &spec.name,
            parts,
            color: PROP_COLOR,
            animation: ANIMATION,
            frame_time: clock.frame_time_s,
            poses,
        })
        .collect();
    gltf::write_scene_glb_with_props(&characters, &props)
}

/// A prop's boxes `(centre, size)` and its pose at every frame of the output clock.
#[cfg(feature = "json")]
type PropTrack = (Vec<(DVec3, DVec3)>, Vec<DAffine3>);

/// Name of the animation `scene.glb` holds.
pub const ANIMATION: &str = "edited";

/// Colour of props in `scene.glb` (linear RGB; the editor draws them in the same brown).
pub const PROP_COLOR: [f64; 3] = [0.62, 0.47, 0.30];

/// File stems for the characters' BVHs: [`file_stem`] of each name, made unique (compared without
/// case, for case-insensitive file systems) by `-2`, `-3`, … in scene order, so that two names never map
/// to one file (`x/y` and `x_y`).
#[must_use]
pub fn unique_stems<'a>(names: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let mut taken = std::collections::HashSet::new();
    let mut out = Vec::new();
    for name in names {
        let mut stem = file_stem(name);
        if stem.is_empty() {
            "character".clone_into(&mut stem);
        }
        let mut candidate = stem.clone();
        let mut k = 2;
        while !taken.insert(candidate.to_ascii_lowercase()) {
            candidate = format!("{stem}-{k}");
            k += 1;
        }
        out.push(candidate);
    }
    out
}

/// Writes `clips[k]` of every character `k` to `dir/STEM.bvh` (stems from [`unique_stems`], each file
/// atomically); returns the paths.
pub fn write_bvhs(
    loaded: &LoadedScene,
    clips: &[Clip],
    dir: &Path,
) -> Result<Vec<PathBuf>, MotionError> {
    let stems = unique_stems(loaded.characters.iter().map(|c| c.name.as_str()));
    let mut written = Vec::new();
    for ((c, clip), stem) in loaded.characters.iter().zip(clips).zip(stems) {
        let path = dir.join(format!("{stem}.bvh"));
        bvh::write_file(&path, &c.skeleton, clip, &bvh::BvhWriteOptions::default())?;
        written.push(path);
    }
    Ok(written)
}
