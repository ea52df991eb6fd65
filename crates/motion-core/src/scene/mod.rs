//! The scene file: characters built from clip segments, props, constraints and discrete-editing settings.
//!
//! A scene is versioned JSON ([`SCENE_VERSION`]), documented in `docs/scene-format.md`. [`Scene::from_json`]
//! checks the structure (unknown fields are errors, so a typo never passes silently) and reports the JSON
//! path of the first problem; [`Scene::load`] also reads every clip (paths relative to the scene file),
//! builds each character's motion, and validates every reference: characters, props, joints and frames.
//!
//! Frames in constraints index a character's own motion (its segments concatenated, at the scene's frame
//! rate), from 0. A constraint is *instant* (`"frame": i`) or *variational* (`"frames": [a, b]`, both
//! ends included, sampled as soft rows every `sample_every` frames, 10 by default as in the paper).

pub mod annotation;
mod check;
mod load;
pub mod props;
pub mod reconstruct;

#[cfg(feature = "json")]
use check::check_constraint_keys;
use check::check_frames;
pub use load::load_segment_source;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{DAffine3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::body::clip::Clip;
use crate::body::path::{PathOptions, RootPath};
use crate::body::skeleton::Skeleton;
use crate::error::MotionError;
use crate::io::bvh::{self, BvhOptions, TPoseMode};
use crate::solver::constraints;
pub use crate::solver::constraints::{Fault, Frames, Strength};

/// Relative difference below which a clip's frame time is taken as the scene's own, rounded in its file
/// (`.0333333` for 1/30 s differs by 1e-6): its frames are kept as they are instead of resampled.
pub const SAME_RATE_TOLERANCE: f64 = 1e-4;

/// Largest distance (metres) of a character's or prop's placement from the origin: 100 km.
pub const MAX_PLACEMENT: f64 = 1e5;

/// Largest time offset (seconds) of a character: an hour. The output clock spans every character, so
/// memory grows with it.
pub const MAX_TIME_OFFSET: f64 = 3600.0;

/// The scene format version this library writes and reads.
pub const SCENE_VERSION: u32 = 1;

fn default_fps() -> f64 {
    30.0
}
#[allow(clippy::trivially_copy_pass_by_ref)] // serde's `skip_serializing_if` passes a reference
fn is_false(b: &bool) -> bool {
    !*b
}

/// A scene as stored on disk.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Format version; must be [`SCENE_VERSION`].
    pub version: u32,
    /// Display name.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub name: String,
    /// Editing frame rate (frames per second); clips are resampled to it.
    #[serde(default = "default_fps")]
    pub frame_rate: f64,
    /// The characters.
    pub characters: Vec<CharacterSpec>,
    /// Props (boxes, chairs).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub props: Vec<PropSpec>,
    /// Constraints on paths, times and end effectors.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub constraints: Vec<Constraint>,
    /// Discrete-editing settings (Section 5).
    #[serde(default)]
    pub discrete: DiscreteSettings,
    /// Scripted drags stored with the scene, replayed by `troupe bench table1`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub script: Vec<ScriptedDrag>,
}

/// A scripted drag: a `pin_position` constraint moved through a sequence of ground targets, one per
/// update, as a user dragging its handle would.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptedDrag {
    /// Index of the `pin_position` constraint whose target moves.
    pub constraint: usize,
    /// Its targets `(x, z)`, in order.
    pub targets: Vec<[f64; 2]>,
}

/// A character: a sequence of clip segments, placed on the ground and in time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CharacterSpec {
    /// Unique name, used by constraints.
    pub name: String,
    /// Clip segments played one after another, each joined to the previous by [`crate::body::splice`].
    pub segments: Vec<Segment>,
    /// Where the first frame stands and faces; absent keeps the clip's own coordinates (as captured pairs need).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<Placement>,
    /// Time on the scene clock at which frame 0 plays, seconds.
    #[serde(default)]
    pub time_offset: f64,
    /// Display colour (linear RGB, 0–1), optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color: Option<[f32; 3]>,
}

/// A frame range of one clip file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Clip file (BVH, or GLB/glTF), relative to the scene file.
    pub clip: String,
    /// Animation name inside a glTF file (first animation when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub animation: Option<String>,
    /// First frame (at the scene frame rate), included. Default 0.
    #[serde(default)]
    pub from: usize,
    /// Frame after the last one (exclusive). Default: the end of the clip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<usize>,
    /// Import settings for the file.
    #[serde(default, skip_serializing_if = "ImportSettings::is_default")]
    pub import: ImportSettings,
}

/// How a clip file is imported.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportSettings {
    /// Metres per file unit (detected when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// Frame rate overriding the file's header.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fps: Option<f64>,
    /// Keep a T-pose first frame (it is dropped when detected by default).
    #[serde(default, skip_serializing_if = "is_false")]
    pub keep_tpose: bool,
}

impl ImportSettings {
    fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// A ground-plane placement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// Ground position `(x, z)`, metres.
    pub position: [f64; 2],
    /// Facing, degrees: 0 faces +Z, 90 faces +X.
    #[serde(default)]
    pub heading_deg: f64,
}

/// Kinds of props.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PropKind {
    /// A box, carried in both hands.
    Box,
    /// A chair.
    Chair,
}

/// A prop and where it starts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PropSpec {
    /// Unique name.
    pub name: String,
    /// What it is.
    pub kind: PropKind,
    /// Size `(x, y, z)` in metres.
    pub size: [f64; 3],
    /// Where it rests at the start.
    pub placement: Placement,
    /// Height of its base above the ground, metres.
    #[serde(default)]
    pub height: f64,
    /// Times when characters carry it, in order (see [`crate::scene::props`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub attachments: Vec<Attachment>,
}

/// One or two characters carry a prop between a pick-up and a put-down time.
///
/// A hand-over is two attachments that meet: the first's `put_down` equals the second's `pick_up`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Attachment {
    /// The carriers (one or two character names).
    pub characters: Vec<String>,
    /// Scene time of the pick-up, seconds.
    pub pick_up: f64,
    /// Scene time of the put-down, seconds.
    pub put_down: f64,
    /// What carries it: the hands that take it (default), or the carriers' roots — for clips whose
    /// arms do not hold it (captured walks), which end-effector constraints then pose on it.
    #[serde(default, skip_serializing_if = "Hold::is_hands")]
    pub hold: Hold,
}

/// What a carried prop moves with (see [`crate::scene::props`]).
#[non_exhaustive]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hold {
    /// The carriers' hands that take it.
    #[default]
    Hands,
    /// The carriers' root ground frames.
    Root,
}

impl Hold {
    #[allow(clippy::trivially_copy_pass_by_ref)] // serde's `skip_serializing_if` passes a reference
    fn is_hands(&self) -> bool {
        *self == Self::Hands
    }
}

/// Where an end effector should be, naming characters by name (see [`constraints::EffectorTarget`]).
pub type EffectorTarget = constraints::EffectorTarget<String>;

/// One constraint of a scene file, naming characters by name: the solver's [`constraints::Constraint`]
/// with the same variants, fields, checks and JSON schema.
pub type Constraint = constraints::Constraint<String>;

/// A rectangle on the ground.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Minimum corner `(x, z)`.
    pub min: [f64; 2],
    /// Maximum corner `(x, z)`.
    pub max: [f64; 2],
}

/// Settings of discrete editing (Section 5) and its locality.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(clippy::struct_excessive_bools)] // independent on/off switches, as the file stores them
pub struct DiscreteSettings {
    /// Discrete editing on or off.
    #[serde(default)]
    pub enabled: bool,
    /// Shortest interval a transformation may span, seconds (paper: 0.3).
    #[serde(default = "DiscreteSettings::default_min")]
    pub min_interval_s: f64,
    /// Longest interval, seconds (paper: 2.0).
    #[serde(default = "DiscreteSettings::default_max")]
    pub max_interval_s: f64,
    /// Allow insertion and duplication (backward transitions).
    #[serde(default = "yes")]
    pub insertion: bool,
    /// Allow deletion (forward transitions).
    #[serde(default = "yes")]
    pub deletion: bool,
    /// Allow replacement.
    #[serde(default = "yes")]
    pub replacement: bool,
    /// Characters that may change (all when empty).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub characters: Vec<String>,
    /// Scene-time zones `[t0, t1]` where changes may happen (anywhere when empty).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub time_zones: Vec<[f64; 2]>,
    /// Ground regions where changes may happen (anywhere when empty).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub regions: Vec<Region>,
}

fn yes() -> bool {
    true
}

impl DiscreteSettings {
    fn default_min() -> f64 {
        0.3
    }
    fn default_max() -> f64 {
        2.0
    }
}

impl Default for DiscreteSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            min_interval_s: 0.3,
            max_interval_s: 2.0,
            insertion: true,
            deletion: true,
            replacement: true,
            characters: Vec::new(),
            time_zones: Vec::new(),
            regions: Vec::new(),
        }
    }
}

/// A character with its motion built.
#[derive(Clone, Debug)]
pub struct LoadedCharacter {
    /// Name.
    pub name: String,
    /// Skeleton (of the first segment; later segments must match it joint for joint).
    pub skeleton: Skeleton,
    /// The motion at the scene frame rate, segments concatenated and placed.
    pub clip: Clip,
    /// Resolved clip files, one per segment.
    pub files: Vec<PathBuf>,
    /// Frames of `clip` at which a later segment starts (one per segment after the first).
    pub joins: Vec<usize>,
}

/// `target` relative to the directory `base` (both made absolute, and canonical where they exist):
/// `../clips/walk.bvh` for a clip beside the scene's folder. With no common root (another drive), the
/// absolute path.
#[must_use]
pub fn relative_path(target: &Path, base: &Path) -> PathBuf {
    let abs = |p: &Path| {
        std::fs::canonicalize(p).unwrap_or_else(|_| {
            std::env::current_dir().map_or_else(|_| p.to_path_buf(), |d| d.join(p))
        })
    };
    let (t, b) = (abs(target), abs(base));
    let common = t
        .components()
        .zip(b.components())
        .take_while(|(x, y)| x == y)
        .count();
    if common == 0 {
        return t;
    }
    let mut out = PathBuf::new();
    for _ in b.components().skip(common) {
        out.push("..");
    }
    for c in t.components().skip(common) {
        out.push(c);
    }
    out
}

impl Scene {
    /// The scene as a file in the folder `to_dir` must say it, when it was read from `from_dir`: every
    /// relative segment clip path re-expressed from `to_dir` (absolute paths stay as they are), with
    /// `/` as the separator.
    #[must_use]
    pub fn rebased(&self, from_dir: &Path, to_dir: &Path) -> Self {
        let mut out = self.clone();
        for c in &mut out.characters {
            for seg in &mut c.segments {
                if Path::new(&seg.clip).is_absolute() {
                    continue;
                }
                let abs = from_dir.join(&seg.clip);
                seg.clip = relative_path(&abs, to_dir)
                    .to_string_lossy()
                    .replace('\\', "/");
            }
        }
        out
    }
}

/// Where [`Scene::resolve_with`] gets a segment's clip: given the segment's path (joined to the base
/// directory) and the segment, its skeleton and motion at the file's own rate.
pub type ClipLoader<'a> = dyn FnMut(&Path, &Segment) -> Result<(Skeleton, Clip), MotionError> + 'a;

/// A scene with every clip loaded and every reference checked.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// The scene as written.
    pub scene: Scene,
    /// Characters, in scene order.
    pub characters: Vec<LoadedCharacter>,
    /// Directory clip paths are relative to.
    pub base_dir: PathBuf,
}

impl LoadedScene {
    /// Index of the character called `name`.
    #[must_use]
    pub fn character_index(&self, name: &str) -> Option<usize> {
        self.characters.iter().position(|c| c.name == name)
    }
}

fn json_err(file: &str, path: impl Into<String>, message: impl Into<String>) -> MotionError {
    MotionError::Json {
        file: file.to_owned(),
        path: path.into(),
        message: message.into(),
    }
}

impl Scene {
    #[cfg(feature = "json")]
    /// Parses scene JSON; `file` names it in errors, which carry the JSON path.
    pub fn from_json(text: &str, file: &str) -> Result<Self, MotionError> {
        if let Ok(value) = serde_json::from_str::<serde_json::Value>(text) {
            check_constraint_keys(&value, file)?;
        }
        let mut de = serde_json::Deserializer::from_str(text);
        let scene: Self = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            // A syntax error inside an object before its key is known ends the path in `?`: drop it.
            let path = path.trim_end_matches('?').trim_end_matches('.');
            let path = if path.is_empty() {
                String::from("(document)")
            } else {
                path.to_owned()
            };
            json_err(file, path, format!("{inner}"))
        })?;
        // Nothing but white space may follow the document.
        de.end().map_err(|e| {
            json_err(
                file,
                "(document)",
                format!("text after the end of the JSON document ({e})"),
            )
        })?;
        scene.check_structure(file)?;
        Ok(scene)
    }

    #[cfg(feature = "json")]
    /// Serialises to pretty JSON.
    pub fn to_json(&self) -> Result<String, MotionError> {
        serde_json::to_string_pretty(self).map_err(|e| MotionError::invalid(e.to_string()))
    }

    #[cfg(feature = "json")]
    /// Writes the scene atomically.
    pub fn save(&self, path: &Path) -> Result<(), MotionError> {
        let mut text = self.to_json()?;
        text.push('\n');
        crate::io::write_atomic(path, text.as_bytes())
    }
}

#[cfg(all(test, feature = "json"))]
mod tests {
    use super::*;

    const SCENE: &str = r#"{
        "version": 1,
        "characters": [
            {"name": "A", "segments": [{"clip": "a.bvh"}]},
            {"name": "B", "segments": [{"clip": "b.bvh", "from": 5, "to": 50}], "placement": {"position": [1, 2], "heading_deg": 90}}
        ],
        "props": [{"name": "box", "kind": "box", "size": [0.4, 0.3, 0.3], "placement": {"position": [0, 1]}}],
        "constraints": [
            {"type": "pin_position", "character": "A", "frame": 3, "target": [0, 1], "hard": true},
            {"type": "relative_position", "character": "A", "frames": [0, 20], "other": "B", "other_frame": 0},
            {"type": "sync", "character": "A", "frame": 3, "other": "B", "other_frame": 4, "offset": 0.5, "weight": 2},
            {"type": "end_effector", "character": "A", "joint": "LeftHand", "frame": 2, "target": {"prop": {"prop": "box", "offset": [0.2, 0, 0]}}}
        ],
        "discrete": {"enabled": true, "time_zones": [[0, 2]]}
    }"#;

    #[test]
    fn parses_and_round_trips() {
        let s = Scene::from_json(SCENE, "s.json").unwrap();
        assert_eq!(s.constraints.len(), 4);
        assert!(s.constraints[0].strength().hard);
        assert!((s.constraints[2].strength().weight - 2.0).abs() < 1e-15);
        assert_eq!(
            match &s.constraints[1] {
                Constraint::RelativePosition { frames, .. } => frames.samples(),
                _ => vec![],
            },
            vec![0, 10, 20]
        );
        let again = Scene::from_json(&s.to_json().unwrap(), "s.json").unwrap();
        assert_eq!(again, s);
    }

    #[test]
    fn overlapping_attachments_are_errors() {
        let with = |attachments: &str| {
            SCENE.replace(
                "\"placement\": {\"position\": [0, 1]}}",
                &format!(
                    "\"placement\": {{\"position\": [0, 1]}}, \"attachments\": {attachments}}}"
                ),
            )
        };
        let ok = with(
            r#"[{"characters": ["A"], "pick_up": 1.0, "put_down": 2.0}, {"characters": ["B"], "pick_up": 2.0, "put_down": 3.0}]"#,
        );
        assert!(
            Scene::from_json(&ok, "s.json").is_ok(),
            "a hand-over is two attachments that meet"
        );
        let overlap = with(
            r#"[{"characters": ["A"], "pick_up": 1.0, "put_down": 2.5}, {"characters": ["B"], "pick_up": 2.0, "put_down": 3.0}]"#,
        );
        let e = Scene::from_json(&overlap, "s.json")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("s.json: props[0].attachments[1].pick_up: attachment overlaps"),
            "{e}"
        );
        let unknown = with(r#"[{"characters": ["Z"], "pick_up": 1.0, "put_down": 2.0}]"#);
        let e = Scene::from_json(&unknown, "s.json")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("props[0].attachments[0].characters[0]: unknown character \"Z\""),
            "{e}"
        );
    }

    #[test]
    fn errors_carry_json_paths() {
        let bad = SCENE.replace(
            "\"character\": \"A\", \"frame\": 3, \"other\"",
            "\"character\": \"C\", \"frame\": 3, \"other\"",
        );
        let e = Scene::from_json(&bad, "s.json").unwrap_err().to_string();
        assert_eq!(
            e,
            "s.json: constraints[2].character: sync refers to unknown character \"C\""
        );
        let bad = SCENE.replace("\"size\": [0.4, 0.3, 0.3]", "\"size\": [0.4, \"x\", 0.3]");
        let e = Scene::from_json(&bad, "s.json").unwrap_err().to_string();
        assert!(e.starts_with("s.json: props[0].size[1]:"), "{e}");
        let bad = SCENE.replace("\"hard\": true", "\"hardd\": true");
        let e = Scene::from_json(&bad, "s.json").unwrap_err().to_string();
        assert!(e.contains("constraints[0]"), "{e}");
    }
}
