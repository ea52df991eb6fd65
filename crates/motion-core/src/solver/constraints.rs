//! Constraints on motion paths and time tracks, as the solver sees them (paths by index).
//!
//! Spatial constraints (Section 3.1) act on the stacked path points `p`, temporal ones (Section 3.2) on the
//! stacked frame times `t`. Each is soft or hard ([`Strength`]) and, for the spatial kinds, instant or
//! variational ([`Frames`]). The scene file names characters; [`crate::scene`] maps those names to path
//! indices and produces these. The JSON form is that of `troupe solve` (`docs/solve-format.md`).

use glam::DVec2;
use serde::{Deserialize, Serialize};

fn default_weight() -> f64 {
    1.0
}
fn default_sample_every() -> usize {
    10
}

/// Instant (`frame`) or variational (`frames`) timing of a constraint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Frames {
    /// One frame.
    Instant {
        /// The frame.
        frame: usize,
    },
    /// A frame range (both ends included), sampled as soft rows.
    Range {
        /// First and last frame.
        frames: [usize; 2],
        /// Sample every this many frames (the paper uses 10).
        #[serde(default = "default_sample_every")]
        sample_every: usize,
    },
}

impl Frames {
    /// The constrained frames (one, or the samples of the range with both ends).
    #[must_use]
    pub fn samples(&self) -> Vec<usize> {
        match *self {
            Self::Instant { frame } => vec![frame],
            Self::Range {
                frames: [a, b],
                sample_every,
            } => {
                let step = sample_every.max(1);
                let mut v: Vec<usize> = (a..=b).step_by(step).collect();
                if v.last() != Some(&b) {
                    v.push(b);
                }
                v
            }
        }
    }

    /// First and last frame.
    #[must_use]
    pub fn bounds(&self) -> (usize, usize) {
        match *self {
            Self::Instant { frame } => (frame, frame),
            Self::Range { frames: [a, b], .. } => (a, b),
        }
    }

    /// Whether this is a range.
    #[must_use]
    pub fn is_range(&self) -> bool {
        matches!(self, Self::Range { .. })
    }
}

/// How strongly a constraint holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Strength {
    /// Exact (a Lagrange multiplier) rather than least squares. For a variational constraint, the two
    /// boundary frames are exact and the samples between them soft.
    #[serde(default)]
    pub hard: bool,
    /// Weight of a soft constraint. Its rows are scaled by `weight · h` (h: the path's frame time in
    /// seconds), so weight `1/h` (30 at 30 fps) counts as much as one frame's shape row. Measured on the
    /// demo scene, where a hard constraint pulls an 8-second walk 1.56 m away from a soft pin at its
    /// other end: weight 1 gives way by 1.32 m (a gentle pull), 10 by 9 cm, 100 by 1 mm.
    #[serde(default = "default_weight")]
    pub weight: f64,
}

impl Default for Strength {
    fn default() -> Self {
        Self {
            hard: false,
            weight: 1.0,
        }
    }
}

impl Strength {
    /// A hard constraint.
    #[must_use]
    pub fn hard() -> Self {
        Self {
            hard: true,
            weight: 1.0,
        }
    }

    /// A soft constraint of weight `w`.
    #[must_use]
    pub fn soft(w: f64) -> Self {
        Self {
            hard: false,
            weight: w,
        }
    }
}

/// A constraint on paths (by index) and their time tracks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Constraint {
    /// `p_i = c`.
    PinPosition {
        /// Path.
        path: usize,
        /// Timing.
        #[serde(flatten)]
        frames: Frames,
        /// Ground target `(x, z)`.
        target: DVec2,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// `p_{i+1} − p_{i−1} = d`, with `d` the unit `direction` scaled by the original tangent length.
    PinDirection {
        /// Path.
        path: usize,
        /// Timing.
        #[serde(flatten)]
        frames: Frames,
        /// Ground direction `(x, z)`, any non-zero length.
        direction: DVec2,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// Eq. (1): position in the partner's local frame.
    RelativePosition {
        /// Path.
        path: usize,
        /// Timing.
        #[serde(flatten)]
        frames: Frames,
        /// Partner path.
        other: usize,
        /// Partner frame (of the first sample; later samples advance together).
        other_frame: usize,
        /// `(forward, left)` metres in the partner's frame; `None` keeps the original relation.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        offset: Option<DVec2>,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// Eq. (2): direction in the partner's local frame.
    RelativeDirection {
        /// Path.
        path: usize,
        /// Timing.
        #[serde(flatten)]
        frames: Frames,
        /// Partner path.
        other: usize,
        /// Partner frame.
        other_frame: usize,
        /// Angle (radians, counter-clockwise seen from above, i.e. towards the partner's left) of this
        /// path's tangent from the partner's; `None` keeps the original relation.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        angle: Option<f64>,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// `t_i = c`.
    AbsoluteTime {
        /// Path.
        path: usize,
        /// Frame.
        frame: usize,
        /// Time, seconds.
        time: f64,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// `t_j − t_i = d`.
    Duration {
        /// Path.
        path: usize,
        /// Frame `i`.
        from: usize,
        /// Frame `j`.
        to: usize,
        /// Seconds.
        duration: f64,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// `t_i^a = t_k^b + e`.
    Sync {
        /// Path `a`.
        path: usize,
        /// Frame `i`.
        frame: usize,
        /// Path `b`.
        other: usize,
        /// Frame `k`.
        other_frame: usize,
        /// `e`, seconds.
        #[serde(default)]
        offset: f64,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
}

impl Constraint {
    /// The JSON type name.
    #[must_use]
    pub fn kind(&self) -> &'static str {
        match self {
            Self::PinPosition { .. } => "pin_position",
            Self::PinDirection { .. } => "pin_direction",
            Self::RelativePosition { .. } => "relative_position",
            Self::RelativeDirection { .. } => "relative_direction",
            Self::AbsoluteTime { .. } => "absolute_time",
            Self::Duration { .. } => "duration",
            Self::Sync { .. } => "sync",
        }
    }

    /// Whether it constrains time rather than space.
    #[must_use]
    pub fn is_temporal(&self) -> bool {
        matches!(
            self,
            Self::AbsoluteTime { .. } | Self::Duration { .. } | Self::Sync { .. }
        )
    }

    /// The constrained path.
    #[must_use]
    pub fn path(&self) -> usize {
        match self {
            Self::PinPosition { path, .. }
            | Self::PinDirection { path, .. }
            | Self::RelativePosition { path, .. }
            | Self::RelativeDirection { path, .. }
            | Self::AbsoluteTime { path, .. }
            | Self::Duration { path, .. }
            | Self::Sync { path, .. } => *path,
        }
    }

    /// The partner path of a relative or sync constraint.
    #[must_use]
    pub fn other(&self) -> Option<usize> {
        match self {
            Self::RelativePosition { other, .. }
            | Self::RelativeDirection { other, .. }
            | Self::Sync { other, .. } => Some(*other),
            _ => None,
        }
    }

    /// Strength.
    #[must_use]
    pub fn strength(&self) -> &Strength {
        match self {
            Self::PinPosition { strength, .. }
            | Self::PinDirection { strength, .. }
            | Self::RelativePosition { strength, .. }
            | Self::RelativeDirection { strength, .. }
            | Self::AbsoluteTime { strength, .. }
            | Self::Duration { strength, .. }
            | Self::Sync { strength, .. } => strength,
        }
    }

    /// The fields this type accepts in JSON (besides `type`).
    #[must_use]
    pub fn json_fields(kind: &str) -> Option<&'static [&'static str]> {
        Some(match kind {
            "pin_position" => &[
                "path",
                "frame",
                "frames",
                "sample_every",
                "target",
                "hard",
                "weight",
            ],
            "pin_direction" => &[
                "path",
                "frame",
                "frames",
                "sample_every",
                "direction",
                "hard",
                "weight",
            ],
            "relative_position" => &[
                "path",
                "frame",
                "frames",
                "sample_every",
                "other",
                "other_frame",
                "offset",
                "hard",
                "weight",
            ],
            "relative_direction" => &[
                "path",
                "frame",
                "frames",
                "sample_every",
                "other",
                "other_frame",
                "angle",
                "hard",
                "weight",
            ],
            "absolute_time" => &["path", "frame", "time", "hard", "weight"],
            "duration" => &["path", "from", "to", "duration", "hard", "weight"],
            "sync" => &[
                "path",
                "frame",
                "other",
                "other_frame",
                "offset",
                "hard",
                "weight",
            ],
            _ => return None,
        })
    }
}

/// A new value for a constraint's target, for dragging.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// A ground point or vector: pin position target, pin direction, relative offset.
    Point(DVec2),
    /// A scalar: time, duration, sync offset, relative angle.
    Scalar(f64),
}
