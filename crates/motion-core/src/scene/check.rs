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
            c.check_values()
                .map_err(|f| json_err(file, at(f.field), f.message))?;
            let prop_ref = |prop: &str, field: &str| -> Result<(), MotionError> {
                if props.contains_key(prop) {
                    Ok(())
                } else {
                    Err(json_err(
                        file,
                        at(field),
                        format!("unknown prop \"{prop}\""),
                    ))
                }
            };
            if let Some(other) = c.partner() {
                character_ref(other, "other")?;
                if other == c.character() {
                    return Err(json_err(
                        file,
                        at("other"),
                        "a relative constraint needs two different characters",
                    ));
                }
            }
            match c {
                Constraint::PropRelative { prop, .. } => prop_ref(prop, "prop")?,
                Constraint::EndEffector { target, .. } => match target {
                    EffectorTarget::Prop { prop, .. } => prop_ref(prop, "target.prop.prop")?,
                    EffectorTarget::Joint { character, .. } => {
                        character_ref(character, "target.joint.character")?;
                    }
                    _ => {}
                },
                _ => {}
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
/// Rejects unknown fields in constraints, naming the JSON path (serde cannot, through `flatten`).
pub(super) fn check_constraint_keys(
    value: &serde_json::Value,
    file: &str,
) -> Result<(), MotionError> {
    constraints::check_json_keys(value).map_err(|(path, message)| json_err(file, path, message))
}

pub(super) fn check_frames(scene: &LoadedScene, file: &str) -> Result<(), MotionError> {
    let count = |name: &String| {
        scene
            .character_index(name)
            .map(|i| scene.characters[i].clip.frame_count())
    };
    let has_joint = |name: &str, joint: &str| {
        scene
            .character_index(name)
            .is_none_or(|i| scene.characters[i].skeleton.find(joint).is_some())
    };
    for (i, c) in scene.scene.constraints.iter().enumerate() {
        c.check_frames(count, |name| format!("character \"{name}\""))
            .map_err(|f| json_err(file, format!("constraints[{i}].{}", f.field), f.message))?;
        if let Constraint::EndEffector {
            character,
            joint,
            target,
            ..
        } = c
        {
            if !has_joint(character, joint) {
                return Err(json_err(
                    file,
                    format!("constraints[{i}].joint"),
                    format!("character \"{character}\" has no joint \"{joint}\""),
                ));
            }
            if let EffectorTarget::Joint {
                character, joint, ..
            } = target
                && !has_joint(character, joint)
            {
                return Err(json_err(
                    file,
                    format!("constraints[{i}].target.joint.joint"),
                    format!("character \"{character}\" has no joint \"{joint}\""),
                ));
            }
        }
    }
    Ok(())
}
