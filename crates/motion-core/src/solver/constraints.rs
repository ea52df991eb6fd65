//! Constraints on motion paths, time tracks and joints: one type for the scene file, the solver and
//! `troupe solve`.
//!
//! Spatial constraints (Section 3.1) act on the stacked path points `p`, temporal ones (Section 3.2) on the
//! stacked frame times `t`. Each is soft or hard ([`Strength`]) and, for the spatial kinds, instant or
//! variational ([`Frames`]). [`Constraint`] is generic over how it names a character: a scene file
//! uses names (`Constraint<String>`, [`crate::scene::Constraint`]), the solver path indices
//! (`Constraint<usize>`, the default). [`Constraint::map_characters`] turns one into the other; both
//! share one JSON schema ([`Constraint::json_fields`], documented in `docs/scene-format.md` and
//! `docs/solve-format.md`), one check of values ([`Constraint::check_values`]) and frames
//! ([`Constraint::check_frames`]), and one frame renumbering ([`Constraint::remap_frames`]).
//!
//! Two kinds need a scene: [`Constraint::PropRelative`] becomes a pin once the prop's rest pose is known,
//! and [`Constraint::EndEffector`] is met by full-body refinement, not by the path solver, which rejects
//! both ([`crate::solver::laplacian::validate`]).
//!
//! About 1 000 lines: nine variants documented field by field, and the mapping, checks, renumbering and
//! field table that must change with them, kept in one file so that the two file formats cannot drift
//! apart again.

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

/// Where an end effector should be. `C` names a character as in [`Constraint`].
#[non_exhaustive]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum EffectorTarget<C = usize> {
    /// A world position `(x, y, z)`.
    World([f64; 3]),
    /// An offset in a prop's frame.
    Prop {
        /// The prop.
        prop: String,
        /// Offset from the prop's origin in its frame, metres.
        #[serde(default)]
        offset: [f64; 3],
    },
    /// An offset from a joint of another character.
    Joint {
        /// The other character.
        character: C,
        /// Its joint.
        joint: String,
        /// Offset in that joint's frame, metres.
        #[serde(default)]
        offset: [f64; 3],
        /// The other character's frame (defaults to the same frame on the scene clock).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        frame: Option<usize>,
    },
}

/// One constraint. Every kind of the paper (Sections 3.1 and 3.2) has a variant; `C` is how it names a
/// character: `String` in scene files, a path index (`usize`, the default) in the solver. The JSON field
/// is `character` in both; `troupe solve`'s format 1 spelling `path` is read as the same field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
// `deny_unknown_fields` does not work with `flatten`; [`check_json_keys`] rejects unknown fields instead.
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Constraint<C = usize> {
    /// `p_i = c`.
    PinPosition {
        /// Character.
        #[serde(alias = "path")]
        character: C,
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
        /// Character.
        #[serde(alias = "path")]
        character: C,
        /// Timing.
        #[serde(flatten)]
        frames: Frames,
        /// Ground direction `(x, z)`, any non-zero length.
        direction: DVec2,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// Eq. (1): the character's position in the partner's local frame.
    RelativePosition {
        /// Character.
        #[serde(alias = "path")]
        character: C,
        /// Timing.
        #[serde(flatten)]
        frames: Frames,
        /// The partner.
        other: C,
        /// Partner's frame (for a range: the partner's first frame; frames advance together).
        other_frame: usize,
        /// `(forward, left)` metres in the partner's frame; `None` keeps the original relation.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        offset: Option<DVec2>,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// Eq. (2): the character's direction in the partner's local frame.
    RelativeDirection {
        /// Character.
        #[serde(alias = "path")]
        character: C,
        /// Timing.
        #[serde(flatten)]
        frames: Frames,
        /// The partner.
        other: C,
        /// Partner's frame.
        other_frame: usize,
        /// Angle (radians, counter-clockwise seen from above, i.e. towards the partner's left) of this
        /// path's tangent from the partner's; `None` keeps the original relation.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        angle: Option<f64>,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// The character's root near a resting prop: its ground position in the prop's frame (Section 4.3's
    /// root constraint that goes with hands on a prop). Scene only: it becomes a pin at the prop's rest
    /// pose, so moving the prop moves the character.
    PropRelative {
        /// Character.
        #[serde(alias = "path")]
        character: C,
        /// Timing (the prop must rest, not be carried, at these frames).
        #[serde(flatten)]
        frames: Frames,
        /// The prop.
        prop: String,
        /// `(forward, left)` metres in the prop's frame; absent keeps the original relation.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        offset: Option<DVec2>,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// A joint's position (and optionally orientation) at a target. Scene only: full-body refinement
    /// meets it, with its strength (a hard effector is met as closely as the limbs reach, a soft one is
    /// blended in by its weight).
    EndEffector {
        /// Character.
        #[serde(alias = "path")]
        character: C,
        /// Joint name.
        joint: String,
        /// Timing.
        #[serde(flatten)]
        frames: Frames,
        /// Target.
        target: EffectorTarget<C>,
        /// Orientation as a quaternion `(x, y, z, w)` in the target's frame, optional.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        orientation: Option<[f64; 4]>,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// `t_i = c`.
    AbsoluteTime {
        /// Character.
        #[serde(alias = "path")]
        character: C,
        /// Frame.
        frame: usize,
        /// Scene time, seconds.
        time: f64,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// `t_j − t_i = d`.
    Duration {
        /// Character.
        #[serde(alias = "path")]
        character: C,
        /// Frame `i`.
        from: usize,
        /// Frame `j > i`.
        to: usize,
        /// Seconds.
        duration: f64,
        /// Strength.
        #[serde(flatten)]
        strength: Strength,
    },
    /// `t_i^a = t_k^b + e`.
    Sync {
        /// Character `a`.
        #[serde(alias = "path")]
        character: C,
        /// Frame `i`.
        frame: usize,
        /// Character `b`.
        other: C,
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

/// What is wrong with a constraint: the JSON field at fault (`target`, `frames`, `other_frame`, …) and
/// why. The scene check and the solver wrap it with the file, the constraint's index and its kind.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Fault {
    /// The field, as written in JSON (`target.joint.offset` for a nested one).
    pub field: &'static str,
    /// The problem.
    pub message: String,
}

fn fault(field: &'static str, message: impl Into<String>) -> Fault {
    Fault {
        field,
        message: message.into(),
    }
}

/// A number for a message: plain when it reads well, in exponent form when it is huge or tiny (never
/// three hundred digits).
#[must_use]
pub(crate) fn short_number(v: f64) -> String {
    if v == 0.0 || (1e-4..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

impl<C> Constraint<C> {
    /// The type name as written in JSON.
    #[must_use]
    pub fn kind(&self) -> &'static str {
        match self {
            Self::PinPosition { .. } => "pin_position",
            Self::PinDirection { .. } => "pin_direction",
            Self::RelativePosition { .. } => "relative_position",
            Self::RelativeDirection { .. } => "relative_direction",
            Self::PropRelative { .. } => "prop_relative",
            Self::EndEffector { .. } => "end_effector",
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

    /// Whether only a scene can resolve it (a prop's rest pose, a skeleton's joint), not the path solver.
    #[must_use]
    pub fn is_scene_only(&self) -> bool {
        matches!(self, Self::PropRelative { .. } | Self::EndEffector { .. })
    }

    /// The constrained character.
    #[must_use]
    pub fn character(&self) -> &C {
        match self {
            Self::PinPosition { character, .. }
            | Self::PinDirection { character, .. }
            | Self::RelativePosition { character, .. }
            | Self::RelativeDirection { character, .. }
            | Self::PropRelative { character, .. }
            | Self::EndEffector { character, .. }
            | Self::AbsoluteTime { character, .. }
            | Self::Duration { character, .. }
            | Self::Sync { character, .. } => character,
        }
    }

    /// The partner of a relative or sync constraint.
    #[must_use]
    pub fn partner(&self) -> Option<&C> {
        match self {
            Self::RelativePosition { other, .. }
            | Self::RelativeDirection { other, .. }
            | Self::Sync { other, .. } => Some(other),
            _ => None,
        }
    }

    /// The timing of a path or joint constraint (`None` for the temporal kinds, which name frames).
    #[must_use]
    pub fn frames(&self) -> Option<&Frames> {
        match self {
            Self::PinPosition { frames, .. }
            | Self::PinDirection { frames, .. }
            | Self::RelativePosition { frames, .. }
            | Self::RelativeDirection { frames, .. }
            | Self::PropRelative { frames, .. }
            | Self::EndEffector { frames, .. } => Some(frames),
            _ => None,
        }
    }

    /// First and last frame of the character's own that it names: a timing's bounds, an instant's frame
    /// twice, a duration's `from` and `to`.
    #[must_use]
    pub fn frame_span(&self) -> (usize, usize) {
        match self {
            Self::AbsoluteTime { frame, .. } | Self::Sync { frame, .. } => (*frame, *frame),
            Self::Duration { from, to, .. } => (*from, *to),
            _ => self.frames().map_or((0, 0), Frames::bounds),
        }
    }

    /// The partner's (first) frame of a relative or sync constraint.
    #[must_use]
    pub fn partner_frame(&self) -> Option<usize> {
        match self {
            Self::RelativePosition { other_frame, .. }
            | Self::RelativeDirection { other_frame, .. }
            | Self::Sync { other_frame, .. } => Some(*other_frame),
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
            | Self::PropRelative { strength, .. }
            | Self::EndEffector { strength, .. }
            | Self::AbsoluteTime { strength, .. }
            | Self::Duration { strength, .. }
            | Self::Sync { strength, .. } => strength,
        }
    }

    /// The same constraint naming characters another way (names to path indices, or back): `f` maps each
    /// reference (the character, the partner, an effector's target character) and may refuse one, which
    /// is then the error.
    pub fn map_characters<D, E>(
        &self,
        mut f: impl FnMut(&C) -> Result<D, E>,
    ) -> Result<Constraint<D>, E> {
        Ok(match self {
            Self::PinPosition {
                character,
                frames,
                target,
                strength,
            } => Constraint::PinPosition {
                character: f(character)?,
                frames: frames.clone(),
                target: *target,
                strength: strength.clone(),
            },
            Self::PinDirection {
                character,
                frames,
                direction,
                strength,
            } => Constraint::PinDirection {
                character: f(character)?,
                frames: frames.clone(),
                direction: *direction,
                strength: strength.clone(),
            },
            Self::RelativePosition {
                character,
                frames,
                other,
                other_frame,
                offset,
                strength,
            } => Constraint::RelativePosition {
                character: f(character)?,
                frames: frames.clone(),
                other: f(other)?,
                other_frame: *other_frame,
                offset: *offset,
                strength: strength.clone(),
            },
            Self::RelativeDirection {
                character,
                frames,
                other,
                other_frame,
                angle,
                strength,
            } => Constraint::RelativeDirection {
                character: f(character)?,
                frames: frames.clone(),
                other: f(other)?,
                other_frame: *other_frame,
                angle: *angle,
                strength: strength.clone(),
            },
            Self::PropRelative {
                character,
                frames,
                prop,
                offset,
                strength,
            } => Constraint::PropRelative {
                character: f(character)?,
                frames: frames.clone(),
                prop: prop.clone(),
                offset: *offset,
                strength: strength.clone(),
            },
            Self::EndEffector {
                character,
                joint,
                frames,
                target,
                orientation,
                strength,
            } => Constraint::EndEffector {
                character: f(character)?,
                joint: joint.clone(),
                frames: frames.clone(),
                target: match target {
                    EffectorTarget::World(p) => EffectorTarget::World(*p),
                    EffectorTarget::Prop { prop, offset } => EffectorTarget::Prop {
                        prop: prop.clone(),
                        offset: *offset,
                    },
                    EffectorTarget::Joint {
                        character,
                        joint,
                        offset,
                        frame,
                    } => EffectorTarget::Joint {
                        character: f(character)?,
                        joint: joint.clone(),
                        offset: *offset,
                        frame: *frame,
                    },
                },
                orientation: *orientation,
                strength: strength.clone(),
            },
            Self::AbsoluteTime {
                character,
                frame,
                time,
                strength,
            } => Constraint::AbsoluteTime {
                character: f(character)?,
                frame: *frame,
                time: *time,
                strength: strength.clone(),
            },
            Self::Duration {
                character,
                from,
                to,
                duration,
                strength,
            } => Constraint::Duration {
                character: f(character)?,
                from: *from,
                to: *to,
                duration: *duration,
                strength: strength.clone(),
            },
            Self::Sync {
                character,
                frame,
                other,
                other_frame,
                offset,
                strength,
            } => Constraint::Sync {
                character: f(character)?,
                frame: *frame,
                other: f(other)?,
                other_frame: *other_frame,
                offset: *offset,
                strength: strength.clone(),
            },
        })
    }

    /// Checks the values a constraint carries, whatever it refers to: a weight in `(0, MAX_WEIGHT]`,
    /// non-empty ranges sampled at least every frame, finite targets within
    /// [`MAX_COORDINATE`](crate::solver::laplacian::MAX_COORDINATE), non-zero directions and
    /// orientations, times within [`MAX_TIME`](crate::solver::laplacian::MAX_TIME), a duration's `to`
    /// after its `from` and a positive duration. References (names, indices, frames against motion
    /// lengths) are [`Self::check_frames`]' and the caller's.
    pub fn check_values(&self) -> Result<(), Fault> {
        use crate::solver::laplacian::{MAX_COORDINATE, MAX_TIME, MAX_WEIGHT};
        let w = self.strength().weight;
        if !(w.is_finite() && w > 0.0 && w <= MAX_WEIGHT) {
            return Err(fault(
                "weight",
                format!(
                    "weight {} is not a positive number up to {MAX_WEIGHT:e}",
                    short_number(w)
                ),
            ));
        }
        if let Some(Frames::Range {
            frames: [a, b],
            sample_every,
        }) = self.frames()
        {
            if a >= b {
                return Err(fault(
                    "frames",
                    format!("range [{a}, {b}] is empty or reversed"),
                ));
            }
            if *sample_every == 0 {
                return Err(fault("sample_every", "must be at least 1"));
            }
        }
        let within = |v: &[f64], limit: f64| v.iter().all(|x| x.is_finite() && x.abs() <= limit);
        let point = |v: DVec2, field: &'static str| -> Result<(), Fault> {
            if within(&v.to_array(), MAX_COORDINATE) {
                Ok(())
            } else {
                Err(fault(
                    field,
                    format!(
                        "{field} [{}, {}] is not finite within {MAX_COORDINATE:e} m",
                        short_number(v.x),
                        short_number(v.y)
                    ),
                ))
            }
        };
        let metres = |v: &[f64], field: &'static str| -> Result<(), Fault> {
            if within(v, MAX_COORDINATE) {
                Ok(())
            } else {
                Err(fault(
                    field,
                    format!("values must be finite within {MAX_COORDINATE:e} m"),
                ))
            }
        };
        let time = |t: f64, field: &'static str| -> Result<(), Fault> {
            if within(&[t], MAX_TIME) {
                Ok(())
            } else {
                Err(fault(
                    field,
                    format!(
                        "{field} {} s is not within ±{MAX_TIME:e} s",
                        short_number(t)
                    ),
                ))
            }
        };
        match self {
            Self::PinPosition { target, .. } => point(*target, "target")?,
            Self::PinDirection { direction, .. } => {
                point(*direction, "direction")?;
                if direction.length() < 1e-9 {
                    return Err(fault("direction", "direction must not be zero"));
                }
            }
            Self::RelativePosition { offset, .. } | Self::PropRelative { offset, .. } => {
                if let Some(o) = offset {
                    point(*o, "offset")?;
                }
            }
            Self::RelativeDirection { angle, .. } => {
                if let Some(a) = angle
                    && !a.is_finite()
                {
                    return Err(fault("angle", format!("angle {a} is not finite")));
                }
            }
            Self::EndEffector {
                target,
                orientation,
                ..
            } => {
                match target {
                    EffectorTarget::World(p) => metres(p, "target.world")?,
                    EffectorTarget::Prop { offset, .. } => metres(offset, "target.prop.offset")?,
                    EffectorTarget::Joint { offset, .. } => {
                        metres(offset, "target.joint.offset")?;
                    }
                }
                if let Some(q) = orientation {
                    if !q.iter().all(|x| x.is_finite()) {
                        return Err(fault("orientation", "values must be finite"));
                    }
                    if q.iter().map(|x| x * x).sum::<f64>().sqrt() < 1e-9 {
                        return Err(fault(
                            "orientation",
                            "orientation quaternion must not be zero",
                        ));
                    }
                }
            }
            Self::AbsoluteTime { time: t, .. } => time(*t, "time")?,
            Self::Duration {
                from, to, duration, ..
            } => {
                time(*duration, "duration")?;
                if to <= from {
                    return Err(fault("to", format!("frame {to} is not after frame {from}")));
                }
                if *duration <= 0.0 {
                    return Err(fault("duration", "duration must be positive"));
                }
            }
            Self::Sync { offset, .. } => time(*offset, "offset")?,
        }
        Ok(())
    }

    /// Checks every frame the constraint names against the motion it names it in: `count` gives a
    /// character's frame count (`None` when the character does not exist, which the caller reports), and
    /// `describe` names a character in the message (`character "B"`, `path 1`). A relative constraint's
    /// range pairs frame `a + k` with the partner's `other_frame + k`, so the partner needs `b − a` frames
    /// after `other_frame`.
    pub fn check_frames(
        &self,
        count: impl Fn(&C) -> Option<usize>,
        describe: impl Fn(&C) -> String,
    ) -> Result<(), Fault> {
        let check = |who: &C, field: &'static str, frame: usize| -> Result<(), Fault> {
            match count(who) {
                Some(n) if frame >= n => Err(fault(
                    field,
                    format!("frame {frame} out of range 0..{n} for {}", describe(who)),
                )),
                _ => Ok(()),
            }
        };
        let me = self.character();
        if let Some(frames) = self.frames() {
            let field = if frames.is_range() { "frames" } else { "frame" };
            check(me, field, frames.bounds().1)?;
        }
        match self {
            Self::RelativePosition {
                frames,
                other,
                other_frame,
                ..
            }
            | Self::RelativeDirection {
                frames,
                other,
                other_frame,
                ..
            } => {
                let (a, b) = frames.bounds();
                check(other, "other_frame", other_frame.saturating_add(b - a))?;
            }
            Self::EndEffector {
                target:
                    EffectorTarget::Joint {
                        character,
                        frame: Some(f),
                        ..
                    },
                ..
            } => check(character, "target.joint.frame", *f)?,
            Self::AbsoluteTime { frame, .. } => check(me, "frame", *frame)?,
            Self::Duration { from, to, .. } => {
                check(me, "from", *from)?;
                check(me, "to", *to)?;
            }
            Self::Sync {
                frame,
                other,
                other_frame,
                ..
            } => {
                check(me, "frame", *frame)?;
                check(other, "other_frame", *other_frame)?;
            }
            _ => {}
        }
        Ok(())
    }

    /// The fields a constraint type accepts in JSON besides `type` (`path`, the solve format's first
    /// spelling of `character`, is accepted too), `None` for an unknown type.
    #[must_use]
    pub fn json_fields(kind: &str) -> Option<&'static [&'static str]> {
        Some(match kind {
            "pin_position" => &[
                "character",
                "frame",
                "frames",
                "sample_every",
                "target",
                "hard",
                "weight",
            ],
            "pin_direction" => &[
                "character",
                "frame",
                "frames",
                "sample_every",
                "direction",
                "hard",
                "weight",
            ],
            "relative_position" => &[
                "character",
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
                "character",
                "frame",
                "frames",
                "sample_every",
                "other",
                "other_frame",
                "angle",
                "hard",
                "weight",
            ],
            "prop_relative" => &[
                "character",
                "frame",
                "frames",
                "sample_every",
                "prop",
                "offset",
                "hard",
                "weight",
            ],
            "end_effector" => &[
                "character",
                "joint",
                "frame",
                "frames",
                "sample_every",
                "target",
                "orientation",
                "hard",
                "weight",
            ],
            "absolute_time" => &["character", "frame", "time", "hard", "weight"],
            "duration" => &["character", "from", "to", "duration", "hard", "weight"],
            "sync" => &[
                "character",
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

impl<C: PartialEq> Constraint<C> {
    /// Renumbers the frames of character `who` through `map` (the new frame of an old one, `None` when
    /// the frame was removed), as a discrete transformation of that character's motion requires (Section
    /// 5's constraint rule). Returns false, leaving the constraint partly renumbered, when the
    /// transformation breaks it: an instant frame, a range's boundary or a partner frame removed, or —
    /// for relative constraints over a range, whose frames pair one to one with the partner's — a range
    /// whose length would change.
    pub fn remap_frames(&mut self, who: &C, map: &dyn Fn(usize) -> Option<usize>) -> bool {
        let mine = self.character() == who;
        let theirs = self.partner() == Some(who);
        let frames_map = |f: &mut Frames, keep_length: bool| -> bool {
            match f {
                Frames::Instant { frame } => match map(*frame) {
                    Some(g) => {
                        *frame = g;
                        true
                    }
                    None => false,
                },
                Frames::Range { frames, .. } => match (map(frames[0]), map(frames[1])) {
                    (Some(a), Some(b)) if !keep_length || b - a == frames[1] - frames[0] => {
                        *frames = [a, b];
                        true
                    }
                    _ => false,
                },
            }
        };
        let one = |f: &mut usize| -> bool {
            match map(*f) {
                Some(g) => {
                    *f = g;
                    true
                }
                None => false,
            }
        };
        match self {
            Self::PinPosition { frames, .. }
            | Self::PinDirection { frames, .. }
            | Self::PropRelative { frames, .. } => !mine || frames_map(frames, false),
            Self::RelativePosition {
                frames,
                other_frame,
                ..
            }
            | Self::RelativeDirection {
                frames,
                other_frame,
                ..
            } => {
                let (a, b) = frames.bounds();
                if theirs {
                    let (o, len) = (*other_frame, b - a);
                    match (map(o), map(o.saturating_add(len))) {
                        (Some(o2), Some(e2)) if e2.checked_sub(o2) == Some(len) => {
                            *other_frame = o2;
                        }
                        _ => return false,
                    }
                }
                !mine || frames_map(frames, true)
            }
            Self::EndEffector { frames, target, .. } => {
                let ok = !mine || frames_map(frames, false);
                match target {
                    EffectorTarget::Joint {
                        character,
                        frame: Some(f),
                        ..
                    } if character == who => ok && one(f),
                    _ => ok,
                }
            }
            Self::AbsoluteTime { frame, .. } => !mine || one(frame),
            Self::Duration { from, to, .. } => !mine || (one(from) && one(to)),
            Self::Sync {
                frame, other_frame, ..
            } => (!mine || one(frame)) && (!theirs || one(other_frame)),
        }
    }
}

impl Constraint<usize> {
    /// The constrained path.
    #[must_use]
    pub fn path(&self) -> usize {
        *self.character()
    }

    /// The partner path of a relative or sync constraint.
    #[must_use]
    pub fn other(&self) -> Option<usize> {
        self.partner().copied()
    }
}

#[cfg(feature = "json")]
/// Rejects unknown fields in the constraints of a scene or problem document (serde cannot, through
/// `flatten`) and a constraint giving both `frame` and `frames`; the error is the JSON path and the
/// problem.
pub fn check_json_keys(value: &serde_json::Value) -> Result<(), (String, String)> {
    let Some(list) = value.get("constraints").and_then(|c| c.as_array()) else {
        return Ok(());
    };
    for (i, c) in list.iter().enumerate() {
        let Some(obj) = c.as_object() else { continue };
        let Some(kind) = obj.get("type").and_then(|t| t.as_str()) else {
            continue;
        };
        let Some(allowed) = Constraint::<usize>::json_fields(kind) else {
            continue;
        };
        for key in obj.keys() {
            if key != "type" && key != "path" && !allowed.contains(&key.as_str()) {
                return Err((
                    format!("constraints[{i}].{key}"),
                    format!(
                        "unknown field for a {kind} constraint (expected one of: {})",
                        allowed.join(", ")
                    ),
                ));
            }
        }
        if obj.contains_key("frame") && obj.contains_key("frames") {
            return Err((
                format!("constraints[{i}].frames"),
                "give either \"frame\" or \"frames\", not both".to_owned(),
            ));
        }
    }
    Ok(())
}

/// A new value for a constraint's target, for dragging.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// A ground point or vector: pin position target, pin direction, relative offset.
    Point(DVec2),
    /// A scalar: time, duration, sync offset, relative angle.
    Scalar(f64),
}

#[cfg(all(test, feature = "json"))]
mod tests;
