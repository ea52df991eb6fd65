//! Checking a scene: its structure (names, references, finite numbers, frame ranges of attachments)
//! before any clip is read, unknown constraint fields by JSON path, and every frame and joint reference
//! once the clips are loaded.

#![allow(clippy::wildcard_imports)]

use super::*;

impl Scene {
    /// Checks what can be checked without loading clips: version, names, numbers, references.
    #[allow(clippy::too_many_lines)]
    pub fn check_structure(&self, file: &str) -> Result<(), MotionError> {
        if self.version != SCENE_VERSION {
            return Err(json_err(
                file,
                "version",
                format!(
                    "unsupported scene version {} (this build reads version {SCENE_VERSION})",
                    self.version
                ),
            ));
        }
        if !(self.frame_rate.is_finite() && self.frame_rate > 0.0 && self.frame_rate <= 1000.0) {
            return Err(json_err(
                file,
                "frame_rate",
                format!("{} is not a frame rate in (0, 1000]", self.frame_rate),
            ));
        }
        let mut names = BTreeMap::new();
        for (i, c) in self.characters.iter().enumerate() {
            let at = |field: &str| format!("characters[{i}].{field}");
            if c.name.trim().is_empty() {
                return Err(json_err(file, at("name"), "a character needs a name"));
            }
            if let Some(first) = names.insert(c.name.as_str(), i) {
                return Err(json_err(
                    file,
                    at("name"),
                    format!(
                        "character name \"{}\" is already used by characters[{first}]",
                        c.name
                    ),
                ));
            }
            if c.segments.is_empty() {
                return Err(json_err(
                    file,
                    at("segments"),
                    format!("character \"{}\" has no segments", c.name),
                ));
            }
            for (k, s) in c.segments.iter().enumerate() {
                if let Some(to) = s.to
                    && to <= s.from
                {
                    return Err(json_err(
                        file,
                        format!("characters[{i}].segments[{k}].to"),
                        format!("segment end {to} is not after its start {}", s.from),
                    ));
                }
                if let Some(sc) = s.import.scale
                    && !(sc.is_finite() && (1e-6..=1e6).contains(&sc))
                {
                    return Err(json_err(
                        file,
                        format!("characters[{i}].segments[{k}].import.scale"),
                        "scale must be a positive number between 1e-6 and 1e6",
                    ));
                }
                if let Some(fps) = s.import.fps
                    && !(fps.is_finite() && fps > 0.0)
                {
                    return Err(json_err(
                        file,
                        format!("characters[{i}].segments[{k}].import.fps"),
                        "fps must be a positive number",
                    ));
                }
            }
            if let Some(p) = &c.placement
                && !(p
                    .position
                    .iter()
                    .all(|v| v.is_finite() && v.abs() <= MAX_PLACEMENT)
                    && p.heading_deg.is_finite()
                    && p.heading_deg.abs() <= 1e6)
            {
                return Err(json_err(
                    file,
                    at("placement"),
                    format!("placement must be finite, within {MAX_PLACEMENT:e} m of the origin"),
                ));
            }
            if !(c.time_offset.is_finite() && c.time_offset.abs() <= MAX_TIME_OFFSET) {
                return Err(json_err(
                    file,
                    at("time_offset"),
                    format!("time offset must be finite, within ±{MAX_TIME_OFFSET} s"),
                ));
            }
        }
        let mut props = BTreeMap::new();
        for (i, p) in self.props.iter().enumerate() {
            if let Some(first) = props.insert(p.name.as_str(), i) {
                return Err(json_err(
                    file,
                    format!("props[{i}].name"),
                    format!("prop name \"{}\" is already used by props[{first}]", p.name),
                ));
            }
            if !p
                .size
                .iter()
                .all(|s| s.is_finite() && *s > 0.0 && *s <= 1e3)
            {
                return Err(json_err(
                    file,
                    format!("props[{i}].size"),
                    "sizes must be positive numbers up to 1000 m",
                ));
            }
            if !(p
                .placement
                .position
                .iter()
                .all(|v| v.is_finite() && v.abs() <= MAX_PLACEMENT)
                && p.placement.heading_deg.is_finite()
                && p.height.is_finite()
                && p.height.abs() <= MAX_PLACEMENT)
            {
                return Err(json_err(
                    file,
                    format!("props[{i}].placement"),
                    "placement must be finite",
                ));
            }
            let mut last_end = f64::NEG_INFINITY;
            for (k, a) in p.attachments.iter().enumerate() {
                let at = |field: &str| format!("props[{i}].attachments[{k}].{field}");
                if a.characters.is_empty() || a.characters.len() > 2 {
                    return Err(json_err(file, at("characters"), "one or two carriers"));
                }
                for (c, name) in a.characters.iter().enumerate() {
                    if !names.contains_key(name.as_str()) {
                        return Err(json_err(
                            file,
                            format!("props[{i}].attachments[{k}].characters[{c}]"),
                            format!("unknown character \"{name}\""),
                        ));
                    }
                }
                if !(a.pick_up.is_finite() && a.put_down.is_finite() && a.pick_up < a.put_down) {
                    return Err(json_err(
                        file,
                        at("put_down"),
                        "an attachment needs pick_up < put_down",
                    ));
                }
                if a.pick_up < last_end {
                    return Err(json_err(
                        file,
                        at("pick_up"),
                        format!(
                            "attachment overlaps the previous one (picked up at {} s, the previous is put down at {last_end} s)",
                            a.pick_up
                        ),
                    ));
                }
                last_end = a.put_down;
            }
        }
        for (i, d) in self.script.iter().enumerate() {
            let ok = matches!(
                self.constraints.get(d.constraint),
                Some(Constraint::PinPosition { .. })
            );
            if !ok {
                return Err(json_err(
                    file,
                    format!("script[{i}].constraint"),
                    format!(
                        "constraint {} is not a pin_position (a scripted drag moves a pin)",
                        d.constraint
                    ),
                ));
            }
            if d.targets.is_empty() || d.targets.iter().flatten().any(|v| !v.is_finite()) {
                return Err(json_err(
                    file,
                    format!("script[{i}].targets"),
                    "a scripted drag needs finite targets",
                ));
            }
        }
        for (i, c) in self.constraints.iter().enumerate() {
            let at = |field: &str| format!("constraints[{i}].{field}");
            let character_ref = |name: &str, field: &str| -> Result<(), MotionError> {
                if names.contains_key(name) {
                    Ok(())
                } else {
                    Err(json_err(
                        file,
                        at(field),
                        format!("{} refers to unknown character \"{name}\"", c.kind()),
                    ))
                }
            };
            character_ref(c.character(), "character")?;
            let s = c.strength();
            if !(s.weight.is_finite() && s.weight > 0.0) {
                return Err(json_err(
                    file,
                    at("weight"),
                    format!("weight {} must be a positive number", s.weight),
                ));
            }
            let check_frames = |frames: &Frames| -> Result<(), MotionError> {
                if let Frames::Range {
                    frames: [a, b],
                    sample_every,
                } = frames
                {
                    if a >= b {
                        return Err(json_err(
                            file,
                            at("frames"),
                            format!("range [{a}, {b}] is empty or reversed"),
                        ));
                    }
                    if *sample_every == 0 {
                        return Err(json_err(file, at("sample_every"), "must be at least 1"));
                    }
                }
                Ok(())
            };
            let finite = |v: &[f64], field: &str| -> Result<(), MotionError> {
                if v.iter().all(|x| x.is_finite()) {
                    Ok(())
                } else {
                    Err(json_err(file, at(field), "values must be finite"))
                }
            };
            let partner = |other: &str| -> Result<(), MotionError> {
                character_ref(other, "other")?;
                if other == c.character() {
                    return Err(json_err(
                        file,
                        at("other"),
                        "a relative constraint needs two different characters",
                    ));
                }
                Ok(())
            };
            match c {
                Constraint::PinPosition { frames, target, .. } => {
                    check_frames(frames)?;
                    finite(target, "target")?;
                }
                Constraint::PinDirection {
                    frames, direction, ..
                } => {
                    check_frames(frames)?;
                    finite(direction, "direction")?;
                    if DVec2::from(*direction).length() < 1e-9 {
                        return Err(json_err(
                            file,
                            at("direction"),
                            "direction must not be zero",
                        ));
                    }
                }
                Constraint::RelativePosition {
                    frames,
                    other,
                    offset,
                    ..
                } => {
                    check_frames(frames)?;
                    partner(other)?;
                    if let Some(o) = offset {
                        finite(o, "offset")?;
                    }
                }
                Constraint::RelativeDirection {
                    frames,
                    other,
                    angle,
                    ..
                } => {
                    check_frames(frames)?;
                    partner(other)?;
                    if let Some(a) = angle {
                        finite(&[*a], "angle")?;
                    }
                }
                Constraint::PropRelative {
                    frames,
                    prop,
                    offset,
                    ..
                } => {
                    check_frames(frames)?;
                    if !props.contains_key(prop.as_str()) {
                        return Err(json_err(
                            file,
                            at("prop"),
                            format!("unknown prop \"{prop}\""),
                        ));
                    }
                    if let Some(o) = offset {
                        finite(o, "offset")?;
                    }
                }
                Constraint::EndEffector {
                    frames,
                    target,
                    orientation,
                    ..
                } => {
                    check_frames(frames)?;
                    match target {
                        EffectorTarget::World(p) => finite(p, "target.world")?,
                        EffectorTarget::Prop { prop, offset } => {
                            finite(offset, "target.prop.offset")?;
                            if !props.contains_key(prop.as_str()) {
                                return Err(json_err(
                                    file,
                                    at("target.prop.prop"),
                                    format!("unknown prop \"{prop}\""),
                                ));
                            }
                        }
                        EffectorTarget::Joint {
                            character, offset, ..
                        } => {
                            finite(offset, "target.joint.offset")?;
                            character_ref(character, "target.joint.character")?;
                        }
                    }
                    if let Some(q) = orientation {
                        finite(q, "orientation")?;
                        if DQuat::from_array(*q).length() < 1e-9 {
                            return Err(json_err(
                                file,
                                at("orientation"),
                                "orientation quaternion must not be zero",
                            ));
                        }
                    }
                }
                Constraint::AbsoluteTime { time, .. } => finite(&[*time], "time")?,
                Constraint::Duration {
                    from, to, duration, ..
                } => {
                    finite(&[*duration], "duration")?;
                    if to <= from {
                        return Err(json_err(
                            file,
                            at("to"),
                            format!("frame {to} is not after frame {from}"),
                        ));
                    }
                    if *duration <= 0.0 {
                        return Err(json_err(file, at("duration"), "duration must be positive"));
                    }
                }
                Constraint::Sync { other, offset, .. } => {
                    character_ref(other, "other")?;
                    finite(&[*offset], "offset")?;
                }
            }
        }
        let d = &self.discrete;
        if !(d.min_interval_s.is_finite()
            && d.max_interval_s.is_finite()
            && 0.0 < d.min_interval_s
            && d.min_interval_s <= d.max_interval_s)
        {
            return Err(json_err(
                file,
                "discrete.min_interval_s",
                "intervals must satisfy 0 < min_interval_s <= max_interval_s",
            ));
        }
        for (i, name) in d.characters.iter().enumerate() {
            if !names.contains_key(name.as_str()) {
                return Err(json_err(
                    file,
                    format!("discrete.characters[{i}]"),
                    format!("unknown character \"{name}\""),
                ));
            }
        }
        for (i, z) in d.time_zones.iter().enumerate() {
            if !(z[0].is_finite() && z[1].is_finite() && z[0] < z[1]) {
                return Err(json_err(
                    file,
                    format!("discrete.time_zones[{i}]"),
                    "a time zone is [t0, t1] with t0 < t1",
                ));
            }
        }
        for (i, r) in d.regions.iter().enumerate() {
            if !(r.min.iter().chain(&r.max).all(|v| v.is_finite())
                && r.min[0] < r.max[0]
                && r.min[1] < r.max[1])
            {
                return Err(json_err(
                    file,
                    format!("discrete.regions[{i}]"),
                    "a region needs finite min < max",
                ));
            }
        }
        Ok(())
    }
}

#[cfg(feature = "json")]
/// Fields each constraint type accepts (besides `type`).
pub(super) fn constraint_fields(kind: &str) -> Option<&'static [&'static str]> {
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

#[cfg(feature = "json")]
/// Rejects unknown fields in constraints, naming the JSON path (serde cannot, through `flatten`).
pub(super) fn check_constraint_keys(
    value: &serde_json::Value,
    file: &str,
) -> Result<(), MotionError> {
    let Some(list) = value.get("constraints").and_then(|c| c.as_array()) else {
        return Ok(());
    };
    for (i, c) in list.iter().enumerate() {
        let Some(obj) = c.as_object() else { continue };
        let Some(kind) = obj.get("type").and_then(|t| t.as_str()) else {
            continue;
        };
        let Some(allowed) = constraint_fields(kind) else {
            continue;
        };
        for key in obj.keys() {
            if key != "type" && !allowed.contains(&key.as_str()) {
                return Err(json_err(
                    file,
                    format!("constraints[{i}].{key}"),
                    format!(
                        "unknown field for a {kind} constraint (expected one of: {})",
                        allowed.join(", ")
                    ),
                ));
            }
        }
        if obj.contains_key("frame") && obj.contains_key("frames") {
            return Err(json_err(
                file,
                format!("constraints[{i}].frames"),
                "give either \"frame\" or \"frames\", not both",
            ));
        }
    }
    Ok(())
}

pub(super) fn check_frames(scene: &LoadedScene, file: &str) -> Result<(), MotionError> {
    let count = |name: &str| {
        scene
            .character_index(name)
            .map_or(0, |i| scene.characters[i].clip.frame_count())
    };
    let out_of_range = |i: usize, field: &str, frame: usize, name: &str| {
        json_err(
            file,
            format!("constraints[{i}].{field}"),
            format!(
                "frame {frame} out of range 0..{} for character \"{name}\"",
                count(name)
            ),
        )
    };
    for (i, c) in scene.scene.constraints.iter().enumerate() {
        let me = c.character();
        let n = count(me);
        let frames_field = |f: &Frames| {
            if matches!(f, Frames::Instant { .. }) {
                "frame"
            } else {
                "frames"
            }
        };
        let check = |f: &Frames| -> Result<(), MotionError> {
            let (_, b) = f.bounds();
            if b >= n {
                Err(out_of_range(i, frames_field(f), b, me))
            } else {
                Ok(())
            }
        };
        match c {
            Constraint::PinPosition { frames, .. } | Constraint::PinDirection { frames, .. } => {
                check(frames)?;
            }
            Constraint::RelativePosition {
                frames,
                other,
                other_frame,
                ..
            }
            | Constraint::RelativeDirection {
                frames,
                other,
                other_frame,
                ..
            } => {
                check(frames)?;
                let (a, b) = frames.bounds();
                let last = other_frame.saturating_add(b - a);
                if last >= count(other) {
                    return Err(out_of_range(i, "other_frame", last, other));
                }
            }
            Constraint::PropRelative { frames, .. } => check(frames)?,
            Constraint::EndEffector {
                frames,
                joint,
                target,
                ..
            } => {
                check(frames)?;
                let ci = scene.character_index(me).unwrap_or(0);
                if scene.characters[ci].skeleton.find(joint).is_none() {
                    return Err(json_err(
                        file,
                        format!("constraints[{i}].joint"),
                        format!("character \"{me}\" has no joint \"{joint}\""),
                    ));
                }
                if let EffectorTarget::Joint {
                    character,
                    joint,
                    frame,
                    ..
                } = target
                {
                    let oi = scene.character_index(character).unwrap_or(0);
                    if scene.characters[oi].skeleton.find(joint).is_none() {
                        return Err(json_err(
                            file,
                            format!("constraints[{i}].target.joint.joint"),
                            format!("character \"{character}\" has no joint \"{joint}\""),
                        ));
                    }
                    if let Some(f) = frame
                        && *f >= count(character)
                    {
                        return Err(out_of_range(i, "target.joint.frame", *f, character));
                    }
                }
            }
            Constraint::AbsoluteTime { frame, .. } => {
                if *frame >= n {
                    return Err(out_of_range(i, "frame", *frame, me));
                }
            }
            Constraint::Duration { from, to, .. } => {
                if *to >= n {
                    return Err(out_of_range(i, "to", *to, me));
                }
                let _ = from;
            }
            Constraint::Sync {
                frame,
                other,
                other_frame,
                ..
            } => {
                if *frame >= n {
                    return Err(out_of_range(i, "frame", *frame, me));
                }
                if *other_frame >= count(other) {
                    return Err(out_of_range(i, "other_frame", *other_frame, other));
                }
            }
        }
    }
    Ok(())
}
