//! Clip annotations: the moments of a clip where something touches something — a box grasped or let go,
//! a slap, a hand-over, a push — with where the hands (and the prop or partner) are relative to the root
//! at that moment. This is the paper's workflow of Section 6: interactions are marked once on a clip, and
//! placing the clip in a scene turns them into constraints (a relative root constraint plus end-effector
//! constraints, Section 4.3).
//!
//! Positions are in the root's **ground frame** at the event's frame: origin at the pelvis's ground point
//! (the motion-path point of Section 3.1), +Z along the facing direction, +X to the character's left, +Y up;
//! metres. An annotation file (`NAME.events.json` beside `NAME.bvh`) holds one [`ClipAnnotations`].

use std::collections::BTreeMap;
#[cfg(feature = "json")]
use std::path::Path;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::body::clip::Clip;
use crate::body::path::{PathOptions, RootPath};
use crate::body::skeleton::Skeleton;
#[cfg(feature = "json")]
use crate::error::MotionError;

/// Version of the annotation file format.
pub const ANNOTATION_VERSION: u32 = 1;

/// What happens at an annotated moment.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The hands take hold of a prop (pick-up, or the receiving side of a hand-over).
    Grasp,
    /// The hands let go of a prop (put-down, or the giving side of a hand-over).
    Release,
    /// A hand meets a partner's hand (a high five).
    Slap,
    /// The hands push a partner.
    Push,
    /// The body is pushed by a partner's hands.
    Hit,
    /// The pelvis settles on a seat.
    Sit,
    /// Both feet leave the ground.
    Takeoff,
    /// The feet touch down again.
    Land,
    /// Any other contact.
    Contact,
}

/// One annotated moment of a clip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipEvent {
    /// Name, unique within the clip (`"grasp"`, `"give"`, `"slap"`, …).
    pub name: String,
    /// What happens.
    pub kind: EventKind,
    /// Frame of the clip (at the clip's own rate).
    pub frame: usize,
    /// The joints in contact, with their positions in the root's ground frame at `frame`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub joints: BTreeMap<String, [f64; 3]>,
    /// Where the prop's origin (the centre of its base) is, in the root's ground frame, when a prop is
    /// involved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prop: Option<[f64; 3]>,
    /// Size of that prop `(x, y, z)`, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prop_size: Option<[f64; 3]>,
    /// Where a partner's root stands, `(forward, left)` in this root's ground frame, and the partner's
    /// facing relative to this one (degrees), for two-person events.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partner: Option<Partner>,
}

/// Where a partner stands for a two-person event.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Partner {
    /// `(forward, left)` metres in this character's root ground frame.
    pub offset: [f64; 2],
    /// The partner's facing relative to this character's, degrees (180: face to face).
    pub heading_deg: f64,
}

/// The annotations of one clip file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipAnnotations {
    /// Format version; must be [`ANNOTATION_VERSION`].
    pub version: u32,
    /// The clip file these annotate (file name, relative to the annotation file).
    pub clip: String,
    /// Frames per second of the clip the frames count at.
    pub frame_rate: f64,
    /// The events, in frame order.
    pub events: Vec<ClipEvent>,
}

impl ClipAnnotations {
    /// The event called `name`.
    #[must_use]
    pub fn event(&self, name: &str) -> Option<&ClipEvent> {
        self.events.iter().find(|e| e.name == name)
    }

    #[cfg(feature = "json")]
    /// Reads an annotation file; errors name the file and the JSON path.
    pub fn load(path: &Path) -> Result<Self, MotionError> {
        let bytes = crate::io::read_file(path)?;
        let text = String::from_utf8(bytes).map_err(|_| MotionError::Format {
            file: path.display().to_string(),
            message: "not UTF-8 text".into(),
        })?;
        let file = path.display().to_string();
        let de = &mut serde_json::Deserializer::from_str(&text);
        let a: Self = serde_path_to_error::deserialize(de).map_err(|e| MotionError::Json {
            file: file.clone(),
            path: e.path().to_string(),
            message: e.inner().to_string(),
        })?;
        if a.version != ANNOTATION_VERSION {
            return Err(MotionError::Json {
                file,
                path: "version".into(),
                message: format!(
                    "annotation version {} is not supported (expected {ANNOTATION_VERSION})",
                    a.version
                ),
            });
        }
        Ok(a)
    }

    #[cfg(feature = "json")]
    /// Writes the annotations as pretty JSON, atomically.
    pub fn save(&self, path: &Path) -> Result<(), MotionError> {
        let text = serde_json::to_string_pretty(self).map_err(|e| MotionError::Json {
            file: path.display().to_string(),
            path: String::new(),
            message: e.to_string(),
        })?;
        crate::io::write_atomic(path, format!("{text}\n").as_bytes())
    }
}

/// The root's ground frame at every frame of `clip`: ground point `(x, 0, z)` and facing heading (radians,
/// 0 faces +Z), from the motion path of Section 3.1.
#[must_use]
pub fn root_frames(skeleton: &Skeleton, clip: &Clip) -> Vec<(DVec3, f64)> {
    let path = RootPath::extract(skeleton, clip, &PathOptions::default());
    path.points
        .iter()
        .zip(&path.facings)
        .map(|(p, psi)| (DVec3::new(p.x, 0.0, p.y), *psi))
        .collect()
}

/// World position `world` expressed in the ground frame `(origin, heading)`.
#[must_use]
pub fn to_ground_frame(frame: (DVec3, f64), world: DVec3) -> DVec3 {
    DQuat::from_rotation_y(-frame.1) * (world - frame.0)
}

/// A position `local` in the ground frame `(origin, heading)`, in world coordinates.
#[must_use]
pub fn from_ground_frame(frame: (DVec3, f64), local: DVec3) -> DVec3 {
    frame.0 + DQuat::from_rotation_y(frame.1) * local
}

/// Measures an event on a clip: the named joints' positions in the root's ground frame at `frame`
/// (unknown joint names are skipped; a frame past the end is clamped to the last).
#[must_use]
pub fn measure(
    skeleton: &Skeleton,
    clip: &Clip,
    frames: &[(DVec3, f64)],
    name: &str,
    kind: EventKind,
    frame: usize,
    joints: &[&str],
) -> ClipEvent {
    let frame = frame.min(clip.frame_count().saturating_sub(1));
    let mut world = Vec::new();
    clip.world_positions(skeleton, frame, &mut world);
    let mut out = BTreeMap::new();
    for j in joints {
        if let Some(i) = skeleton.find(j) {
            let local = to_ground_frame(frames[frame], world[i]);
            out.insert((*j).to_owned(), round_mm(local));
        }
    }
    ClipEvent {
        name: name.to_owned(),
        kind,
        frame,
        joints: out,
        prop: None,
        prop_size: None,
        partner: None,
    }
}

/// A position rounded to 0.1 mm, so annotation files are short and stable.
#[must_use]
pub fn round_mm(v: DVec3) -> [f64; 3] {
    let r = |x: f64| (x * 1e4).round() / 1e4;
    [r(v.x), r(v.y), r(v.z)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ground_frame_round_trip() {
        let frame = (DVec3::new(1.0, 0.0, 2.0), 0.7);
        let p = DVec3::new(-0.3, 1.2, 0.4);
        let back = to_ground_frame(frame, from_ground_frame(frame, p));
        assert!((back - p).length() < 1e-12);
        // Facing +X (heading 90°), a point one metre ahead is one metre along +X.
        let f = (DVec3::ZERO, std::f64::consts::FRAC_PI_2);
        let w = from_ground_frame(f, DVec3::Z);
        assert!((w - DVec3::X).length() < 1e-12, "{w}");
    }

    #[cfg(feature = "json")]
    #[test]
    fn load_names_the_json_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.events.json");
        std::fs::write(
            &path,
            r#"{"version": 1, "clip": "x.bvh", "frame_rate": 30, "events": [{"name": "a", "kind": "nope", "frame": 1}]}"#,
        )
        .unwrap();
        let e = ClipAnnotations::load(&path).unwrap_err().to_string();
        assert!(e.contains("events[0].kind"), "{e}");
        assert!(e.contains("x.events.json"), "{e}");
    }
}
