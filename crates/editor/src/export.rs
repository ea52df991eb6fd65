//! Writing an edited scene out: one BVH per character and a GLB of them all (the command line's
//! `troupe edit` and the editor's Export share this).

use std::path::{Path, PathBuf};

use motion_core::io::{bvh, gltf};
use motion_core::scene::LoadedScene;
use motion_core::{Clip, MotionError};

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

/// The GLB of the scene's characters playing `clips` (one "edited" animation each), with a generated
/// mannequin mesh per character when `meshes` is set.
pub fn scene_glb(
    loaded: &LoadedScene,
    clips: &[Clip],
    meshes: bool,
) -> Result<Vec<u8>, MotionError> {
    let mesh_lists: Vec<Vec<gltf::SkinnedMesh>> = loaded
        .characters
        .iter()
        .map(|c| {
            if meshes {
                vec![gltf::mannequin_mesh(
                    &c.skeleton,
                    gltf::DEFAULT_MANNEQUIN_RADIUS,
                )]
            } else {
                Vec::new()
            }
        })
        .collect();
    let named: Vec<Vec<(String, Clip)>> = clips
        .iter()
        .map(|c| vec![("edited".to_owned(), c.clone())])
        .collect();
    let characters: Vec<gltf::GlbCharacter<'_>> = loaded
        .characters
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let mut g = gltf::GlbCharacter::new(&c.name, &c.skeleton);
            g.clips = &named[k];
            g.meshes = &mesh_lists[k];
            g
        })
        .collect();
    gltf::write_scene_glb(&characters)
}

/// Writes `clips[k]` of every character `k` to `dir/NAME.bvh` (each file atomically); returns the paths.
pub fn write_bvhs(
    loaded: &LoadedScene,
    clips: &[Clip],
    dir: &Path,
) -> Result<Vec<PathBuf>, MotionError> {
    let mut written = Vec::new();
    for (c, clip) in loaded.characters.iter().zip(clips) {
        let path = dir.join(format!("{}.bvh", file_stem(&c.name)));
        bvh::write_file(&path, &c.skeleton, clip, &bvh::BvhWriteOptions::default())?;
        written.push(path);
    }
    Ok(written)
}
