//! Generated crowds for the benchmarks. The editor's ([`crowd_scene`]): `characters` walkers 1.5 m
//! apart, each pinned at its start, held 1.5 m to the right of the previous one at frames 40 and 100 and
//! synchronised with it at frame 70; the first one's end pin is the drag handle. The scaling
//! benchmark's ([`relay_crowd`]): the spiral relay's procedure at 10 to 1 000 characters.

use std::path::{Path, PathBuf};

use motion_core::MotionError;

/// Writes the crowd of `characters` walkers playing `walk_clip` as `dir/crowd{characters}.json`
/// (atomically) and returns its path.
pub fn crowd_scene(
    dir: &Path,
    characters: usize,
    walk_clip: &Path,
) -> Result<PathBuf, MotionError> {
    let clip = std::fs::canonicalize(walk_clip).map_err(|e| MotionError::io(walk_clip, e))?;
    let mut chars = Vec::new();
    let mut constraints = Vec::new();
    for c in 0..characters {
        let name = format!("W{c}");
        chars.push(
            serde_json::json!({"name": name, "segments": [{"clip": clip.to_string_lossy()}],
            "placement": {"position": [1.5 * c as f64, 0.0], "heading_deg": 0}}),
        );
        constraints.push(
            serde_json::json!({"type": "pin_position", "character": name, "frame": 0,
            "target": [1.5 * c as f64, 0.0], "hard": true}),
        );
        if c > 0 {
            let prev = format!("W{}", c - 1);
            for f in [40, 100] {
                constraints.push(
                    serde_json::json!({"type": "relative_position", "character": name,
                    "frame": f, "other": prev, "other_frame": f, "hard": true}),
                );
            }
            constraints.push(
                serde_json::json!({"type": "sync", "character": name, "frame": 70,
                "other": prev, "other_frame": 70, "hard": true}),
            );
        }
    }
    let scene = serde_json::json!({"version": 1, "name": format!("crowd of {characters}"),
        "characters": chars, "constraints": constraints});
    let path = dir.join(format!("crowd{characters}.json"));
    let text = serde_json::to_string_pretty(&scene).expect("a JSON value always serialises");
    motion_core::io::write_atomic(&path, text.as_bytes())?;
    Ok(path)
}

/// Sizes of the scaling benchmark (`troupe bench scale`, criterion `scale`): relay groups of the spiral
/// relay's procedure ([`crate::demo_scenes::relay_crowd`]) and the characters they make (4 per group and
/// two bystanders): about 10, 78, 300 and 1 000.
pub const SCALE_GROUPS: [usize; 4] = [2, 19, 75, 250];

/// The relay crowd of `groups` groups over the clips in `clips_dir` (the project's `assets/clips`),
/// loaded in memory: no scene file is written.
pub fn relay_crowd(
    clips_dir: &Path,
    groups: usize,
) -> Result<motion_core::scene::LoadedScene, MotionError> {
    let scene = crate::demo_scenes::relay_crowd(clips_dir, ".", groups)?;
    let name = format!("relay crowd of {} characters", 4 * groups + 2);
    scene.resolve(clips_dir, &name)
}
