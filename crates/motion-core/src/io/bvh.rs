//! BVH (Biovision hierarchy) reading and writing.
//!
//! Reading happens in two stages, as ozz separates raw from runtime data: [`parse_raw`] turns text into a
//! [`RawBvh`] (joints, channels and numbers exactly as written), and [`import`] validates it into a
//! [`Skeleton`] and [`Clip`] in metres, recording every conversion in an [`ImportReport`].
//!
//! What real files do, and what we do about it (see `../shared/mocap/SOURCES.md` for the families):
//! - channel orders differ per joint: each joint's Euler angles compose in the order its `CHANNELS` line
//!   lists them, `R = R_{c1} R_{c2} R_{c3}`;
//! - position channels on non-root joints (Bandai gives every joint six): they set the joint's local
//!   translation, replacing its `OFFSET`; on the root they are added to the `OFFSET` (iClone's
//!   `CC_Base_Hip` roots carry the hip height in the offset; every other root offset we have is zero);
//! - Euler angles wrapping at ±180° are harmless once converted to quaternions, and the quaternion tracks
//!   are made sign-continuous so that slerp never takes the long way round;
//! - CRLF, tabs, scientific notation and numbers without a leading zero (`.0083333`) all parse;
//!   `NaN`, `inf` and magnitudes above 1e9 are rejected with the line they are on;
//! - a first frame holding the zero pose (cgspeed and Daz converters add a T-pose there) is detected and,
//!   by default, dropped;
//! - units are detected from the figure's height ([`crate::io::units`]) unless a scale is given.
//!
//! Hierarchy parsing and forward kinematics are iterative, so a 100 000-joint chain is fine.
//!
//! About 1 300 lines of code: the tokenizer, the hierarchy and motion parsers, the import (units,
//! T-pose, channel orders, the real files' quirks listed above) and the writer share the raw types and
//! the error reporting by line; the quirks are the bulk, each next to the code that handles it.

use std::fmt::Write as _;
use std::path::Path;

use glam::{DQuat, DVec3, EulerRot};
use serde::Serialize;

use crate::body::clip::Clip;
use crate::body::skeleton::Skeleton;
use crate::error::MotionError;
use crate::io::units::{LengthUnit, detect_unit};

/// Largest magnitude accepted for any number in a BVH file; beyond it a file is taken as corrupt.
pub const MAX_ABS_VALUE: f64 = 1e9;

/// Default largest `frames × joints` a BVH file may hold (see [`crate::body::clip::max_transforms`], which is
/// the limit in force): joints without channels cost no text per frame, so without this cap a small
/// file could demand terabytes.
pub const MAX_CLIP_TRANSFORMS: usize = crate::body::clip::MAX_TRANSFORMS;

/// One channel of a BVH joint.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Channel {
    /// `Xposition`
    PosX,
    /// `Yposition`
    PosY,
    /// `Zposition`
    PosZ,
    /// `Xrotation`
    RotX,
    /// `Yrotation`
    RotY,
    /// `Zrotation`
    RotZ,
}

impl Channel {
    fn parse(token: &str) -> Option<Self> {
        Some(match token.to_ascii_lowercase().as_str() {
            "xposition" => Self::PosX,
            "yposition" => Self::PosY,
            "zposition" => Self::PosZ,
            "xrotation" => Self::RotX,
            "yrotation" => Self::RotY,
            "zrotation" => Self::RotZ,
            _ => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            Self::PosX => "Xposition",
            Self::PosY => "Yposition",
            Self::PosZ => "Zposition",
            Self::RotX => "Xrotation",
            Self::RotY => "Yrotation",
            Self::RotZ => "Zrotation",
        }
    }

    fn is_rotation(self) -> bool {
        matches!(self, Self::RotX | Self::RotY | Self::RotZ)
    }
}

/// A joint as written in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct RawJoint {
    /// Joint name.
    pub name: String,
    /// Parent index (`None` for the root).
    pub parent: Option<usize>,
    /// `OFFSET`, in file units.
    pub offset: DVec3,
    /// `CHANNELS`, in the order written.
    pub channels: Vec<Channel>,
    /// `End Site` offset, if the joint has one.
    pub end_site: Option<DVec3>,
    /// Line of the joint's `ROOT`/`JOINT` keyword.
    pub line: usize,
}

/// A BVH file as written: hierarchy, frame time and the raw channel numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct RawBvh {
    /// Joints in file order (parents precede children).
    pub joints: Vec<RawJoint>,
    /// `Frame Time`, seconds.
    pub frame_time: f64,
    /// All channel values, frame-major (`frames * channel_count`).
    pub values: Vec<f64>,
    /// Number of frames.
    pub frames: usize,
    /// Line endings were CRLF.
    pub crlf: bool,
}

impl RawBvh {
    /// Total channels per frame.
    #[must_use]
    pub fn channel_count(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }
}

/// What to do with a T-pose (zero-pose) first frame.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub enum TPoseMode {
    /// Drop it when detected (the default).
    #[default]
    Auto,
    /// Keep every frame.
    Keep,
    /// Drop frame 0 whether or not it looks like a T-pose.
    Drop,
}

/// Options for [`import`].
#[non_exhaustive]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BvhOptions {
    /// Metres per file unit; `None` detects it from the figure's height.
    pub scale: Option<f64>,
    /// Frames per second overriding the header (the salsa files say 120 and are 60).
    pub fps: Option<f64>,
    /// T-pose handling.
    pub tpose: TPoseMode,
}

impl BvhOptions {
    /// These options with [`BvhOptions::scale`] set to `value`.
    #[must_use]
    pub fn with_scale(mut self, value: Option<f64>) -> Self {
        self.scale = value;
        self
    }

    /// These options with [`BvhOptions::fps`] set to `value`.
    #[must_use]
    pub fn with_fps(mut self, value: Option<f64>) -> Self {
        self.fps = value;
        self
    }

    /// These options with [`BvhOptions::tpose`] set to `value`.
    #[must_use]
    pub fn with_tpose(mut self, value: TPoseMode) -> Self {
        self.tpose = value;
        self
    }
}

/// What an import found and converted.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImportReport {
    /// Metres per file unit that was applied.
    pub metres_per_unit: f64,
    /// Name of the unit ("centimetres", "CMU units", "explicit").
    pub unit: String,
    /// Whether the unit was detected (false: given by the caller).
    pub unit_detected: bool,
    /// The figure's height in metres after scaling (median vertical extent over frames).
    pub figure_height_m: f64,
    /// Frame 0 looked like a T-pose / zero pose.
    pub tpose_detected: bool,
    /// Frame 0 was dropped.
    pub tpose_dropped: bool,
    /// Frame time stated in the file.
    pub file_frame_time: f64,
    /// Frame time applied (differs when overridden).
    pub frame_time: f64,
    /// Frames in the file.
    pub file_frames: usize,
    /// Channels per frame.
    pub channels: usize,
    /// Number of End Sites.
    pub end_sites: usize,
    /// Family quirks seen and handled, one sentence each.
    pub quirks: Vec<String>,
}

/// A BVH file turned into a validated skeleton and clip in metres.
#[derive(Clone, Debug)]
pub struct BvhImport {
    /// The skeleton, in metres.
    pub skeleton: Skeleton,
    /// The motion, in metres, with sign-continuous quaternions.
    pub clip: Clip,
    /// What was found and converted.
    pub report: ImportReport,
}

/// Reads and imports a BVH file.
pub fn read_file(path: &Path, options: &BvhOptions) -> Result<BvhImport, MotionError> {
    let bytes = crate::io::read_file(path)?;
    let name = path.display().to_string();
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()].split(|b| *b == b'\n').count();
        MotionError::Parse {
            file: name.clone(),
            line,
            message: "not UTF-8 text (binary data?)".into(),
        }
    })?;
    import(&parse_raw(text, &name)?, &name, options)
}

/// Parses and imports BVH text held in memory; `file` names it in errors.
pub fn read_str(text: &str, file: &str, options: &BvhOptions) -> Result<BvhImport, MotionError> {
    import(&parse_raw(text, file)?, file, options)
}

struct Lines<'a> {
    inner: std::iter::Enumerate<std::str::Split<'a, char>>,
}

impl<'a> Lines<'a> {
    /// Next non-blank line as (1-based number, tokens).
    fn next_tokens(&mut self) -> Option<(usize, Vec<&'a str>)> {
        for (i, line) in self.inner.by_ref() {
            let tokens: Vec<&str> = line.split_ascii_whitespace().collect();
            if !tokens.is_empty() {
                return Some((i + 1, tokens));
            }
        }
        None
    }
}

fn parse_number(token: &str, file: &str, line: usize) -> Result<f64, MotionError> {
    let err = |message: String| MotionError::Parse {
        file: file.to_owned(),
        line,
        message,
    };
    let v: f64 = token
        .parse()
        .map_err(|_| err(format!("\"{}\" is not a number", truncate(token))))?;
    if !v.is_finite() {
        return Err(err(format!(
            "\"{}\" is not a finite number",
            truncate(token)
        )));
    }
    if v.abs() > MAX_ABS_VALUE {
        return Err(err(format!(
            "{v:e} is out of range (|value| > {MAX_ABS_VALUE:e})"
        )));
    }
    Ok(v)
}

/// A token as quoted in an error message: at most 24 characters, control characters escaped (so that a
/// binary file cannot put a terminal escape sequence or a NUL into the one-line message).
fn truncate(s: &str) -> String {
    let mut out: String = s.chars().take(24).flat_map(char::escape_debug).collect();
    if s.chars().nth(24).is_some() {
        out.push('…');
    }
    out
}

fn parse_vec3(tokens: &[&str], file: &str, line: usize) -> Result<DVec3, MotionError> {
    if tokens.len() != 4 {
        return Err(MotionError::Parse {
            file: file.to_owned(),
            line,
            message: format!("OFFSET needs 3 numbers, found {}", tokens.len() - 1),
        });
    }
    Ok(DVec3::new(
        parse_number(tokens[1], file, line)?,
        parse_number(tokens[2], file, line)?,
        parse_number(tokens[3], file, line)?,
    ))
}

// Joint being filled, or an End Site under a joint.
enum Open {
    Joint(usize),
    EndSite(usize),
}

/// Parses BVH text into its raw form. `file` names the input in errors.
#[allow(clippy::too_many_lines)]
pub fn parse_raw(text: &str, file: &str) -> Result<RawBvh, MotionError> {
    let err = |line: usize, message: String| MotionError::Parse {
        file: file.to_owned(),
        line,
        message,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let crlf = text.contains("\r\n");
    let mut lines = Lines {
        inner: text.split('\n').enumerate(),
    };

    let Some((line, tokens)) = lines.next_tokens() else {
        return Err(err(1, "empty file: expected HIERARCHY".into()));
    };
    // The file's own text is not quoted here: a file that is no BVH at all may be anything.
    if !tokens[0].eq_ignore_ascii_case("HIERARCHY") {
        return Err(err(
            line,
            "not a BVH file: it does not start with HIERARCHY".into(),
        ));
    }
    if tokens.len() > 1 {
        return Err(err(line, "unexpected text after HIERARCHY".into()));
    }
    let mut names = std::collections::HashSet::new();
    let mut offset_seen: Vec<bool> = Vec::new();

    let mut joints: Vec<RawJoint> = Vec::new();
    let mut stack: Vec<Open> = Vec::new();
    // A ROOT/JOINT/End Site keyword seen, waiting for its "{".
    let mut pending: Option<Open> = None;
    let mut last_line = line;
    let mut saw_root = false;
    loop {
        let Some((line, tokens)) = lines.next_tokens() else {
            return Err(err(
                last_line,
                "unexpected end of file inside HIERARCHY (truncated file?)".into(),
            ));
        };
        last_line = line;
        let keyword = tokens[0];
        let upper = keyword.to_ascii_uppercase();
        if pending.is_some() && keyword != "{" {
            return Err(err(
                line,
                format!("expected \"{{\", found \"{}\"", truncate(keyword)),
            ));
        }
        match upper.as_str() {
            "ROOT" | "JOINT" => {
                let is_root = upper == "ROOT";
                if is_root && saw_root {
                    return Err(err(
                        line,
                        "a second ROOT: only one skeleton per file is supported".into(),
                    ));
                }
                if !is_root && !saw_root {
                    return Err(err(line, "JOINT before ROOT".into()));
                }
                let parent = match stack.last() {
                    Some(Open::Joint(p)) => Some(*p),
                    Some(Open::EndSite(_)) => {
                        return Err(err(line, "JOINT inside an End Site".into()));
                    }
                    None if is_root => None,
                    None => return Err(err(line, "JOINT outside the ROOT's braces".into())),
                };
                let mut name_tokens = &tokens[1..];
                let opens = name_tokens.last() == Some(&"{");
                if opens {
                    name_tokens = &name_tokens[..name_tokens.len() - 1];
                }
                if name_tokens.is_empty() {
                    return Err(err(line, format!("{keyword} without a name")));
                }
                // A name ending in a lone brace would be written back as an opening brace.
                if name_tokens.iter().any(|t| *t == "{" || *t == "}") {
                    return Err(err(
                        line,
                        format!(
                            "{keyword} name \"{}\" contains a lone brace",
                            truncate(&name_tokens.join(" "))
                        ),
                    ));
                }
                saw_root = true;
                let name = name_tokens.join(" ");
                if !names.insert(name.clone()) {
                    return Err(err(
                        line,
                        format!("a second joint called \"{}\"", truncate(&name)),
                    ));
                }
                if joints.len() >= crate::body::skeleton::MAX_JOINTS {
                    return Err(err(
                        line,
                        format!(
                            "more than the {} joints a skeleton may have",
                            crate::body::skeleton::MAX_JOINTS
                        ),
                    ));
                }
                offset_seen.push(false);
                joints.push(RawJoint {
                    name,
                    parent,
                    offset: DVec3::ZERO,
                    channels: Vec::new(),
                    end_site: None,
                    line,
                });
                let open = Open::Joint(joints.len() - 1);
                if opens {
                    stack.push(open);
                } else {
                    pending = Some(open);
                }
            }
            "END" => {
                let Some(Open::Joint(j)) = stack.last() else {
                    return Err(err(line, "End Site outside a joint".into()));
                };
                let j = *j;
                if joints[j].end_site.is_some() {
                    return Err(err(
                        line,
                        format!("joint \"{}\" has a second End Site", joints[j].name),
                    ));
                }
                let rest = &tokens[1..];
                if !(rest.first().is_some_and(|t| t.eq_ignore_ascii_case("Site"))
                    && (rest.len() == 1 || (rest.len() == 2 && rest[1] == "{")))
                {
                    return Err(err(line, "expected \"End Site\"".into()));
                }
                let open = Open::EndSite(j);
                if tokens.last() == Some(&"{") {
                    stack.push(open);
                } else {
                    pending = Some(open);
                }
            }
            "{" | "}" if tokens.len() > 1 => {
                return Err(err(
                    line,
                    format!(
                        "unexpected \"{}\" after \"{keyword}\" (one keyword per line)",
                        truncate(tokens[1])
                    ),
                ));
            }
            "{" => match pending.take() {
                Some(open) => stack.push(open),
                None => return Err(err(line, "\"{\" without a ROOT, JOINT or End Site".into())),
            },
            "}" => match stack.pop() {
                Some(Open::EndSite(j)) if joints[j].end_site.is_none() => {
                    return Err(err(
                        line,
                        format!("End Site of \"{}\" has no OFFSET", joints[j].name),
                    ));
                }
                Some(_) => {
                    if stack.is_empty() {
                        break;
                    }
                }
                None => return Err(err(line, "unbalanced \"}\"".into())),
            },
            "OFFSET" => {
                let v = parse_vec3(&tokens, file, line)?;
                match stack.last() {
                    Some(Open::Joint(j)) => {
                        if std::mem::replace(&mut offset_seen[*j], true) {
                            return Err(err(
                                line,
                                format!("joint \"{}\" has a second OFFSET", joints[*j].name),
                            ));
                        }
                        joints[*j].offset = v;
                    }
                    Some(Open::EndSite(j)) if joints[*j].end_site.is_some() => {
                        return Err(err(line, "End Site with a second OFFSET".into()));
                    }
                    Some(Open::EndSite(j)) => joints[*j].end_site = Some(v),
                    None => return Err(err(line, "OFFSET outside a joint".into())),
                }
            }
            "CHANNELS" => {
                let Some(Open::Joint(j)) = stack.last() else {
                    return Err(err(line, "CHANNELS outside a joint".into()));
                };
                let j = *j;
                if !joints[j].channels.is_empty() {
                    return Err(err(
                        line,
                        format!("joint \"{}\" has a second CHANNELS line", joints[j].name),
                    ));
                }
                let Some(count) = tokens.get(1).and_then(|t| t.parse::<usize>().ok()) else {
                    return Err(err(line, "CHANNELS needs a count".into()));
                };
                let names = &tokens[2..];
                if names.len() != count {
                    return Err(err(
                        line,
                        format!(
                            "CHANNELS says {count} channels but lists {} for joint \"{}\"",
                            names.len(),
                            joints[j].name
                        ),
                    ));
                }
                let mut channels = Vec::with_capacity(count);
                for name in names {
                    let Some(c) = Channel::parse(name) else {
                        return Err(err(line, format!("unknown channel \"{}\"", truncate(name))));
                    };
                    if channels.contains(&c) {
                        return Err(err(line, format!("channel {} listed twice", c.name())));
                    }
                    channels.push(c);
                }
                joints[j].channels = channels;
            }
            "MOTION" => {
                return Err(err(
                    line,
                    "MOTION before the hierarchy was closed (missing \"}\")".into(),
                ));
            }
            _ => {
                return Err(err(
                    line,
                    format!("unexpected \"{}\" in HIERARCHY", truncate(keyword)),
                ));
            }
        }
    }
    if joints.is_empty() {
        return Err(err(last_line, "no joints".into()));
    }

    // MOTION header.
    let Some((line, tokens)) = lines.next_tokens() else {
        return Err(err(last_line, "no MOTION section (truncated file?)".into()));
    };
    if !tokens[0].eq_ignore_ascii_case("MOTION") {
        let message = match tokens[0].to_ascii_uppercase().as_str() {
            "ROOT" => "a second ROOT: only one skeleton per file is supported".into(),
            "}" => "unbalanced \"}\": the ROOT's braces are already closed".into(),
            "JOINT" | "END" | "OFFSET" | "CHANNELS" | "{" => format!(
                "\"{}\" after the ROOT's closing brace (unbalanced braces?)",
                truncate(tokens[0])
            ),
            _ => format!("expected MOTION, found \"{}\"", truncate(tokens[0])),
        };
        return Err(err(line, message));
    }
    if tokens.len() > 1 {
        return Err(err(line, "unexpected text after MOTION".into()));
    }
    let Some((line, tokens)) = lines.next_tokens() else {
        return Err(err(line, "no \"Frames:\" line (truncated file?)".into()));
    };
    let frames_line = line;
    let frames = match tokens.as_slice() {
        [key, n] if key.eq_ignore_ascii_case("Frames:") => n.parse::<usize>().ok(),
        [key, colon, n] if key.eq_ignore_ascii_case("Frames") && *colon == ":" => {
            n.parse::<usize>().ok()
        }
        _ => None,
    }
    .ok_or_else(|| err(line, "expected \"Frames: N\" with a whole number".into()))?;
    let Some((line, tokens)) = lines.next_tokens() else {
        return Err(err(
            line,
            "no \"Frame Time:\" line (truncated file?)".into(),
        ));
    };
    let frame_time = match tokens.as_slice() {
        [a, b, t] if a.eq_ignore_ascii_case("Frame") && b.eq_ignore_ascii_case("Time:") => Some(*t),
        _ => None,
    }
    .ok_or_else(|| err(line, "expected \"Frame Time: seconds\"".into()))?;
    let frame_time = parse_number(frame_time, file, line)?;
    if frame_time <= 0.0 {
        return Err(err(
            line,
            format!("frame time {frame_time} is not positive"),
        ));
    }
    let header_line = line;

    let channel_count: usize = joints.iter().map(|j| j.channels.len()).sum();
    if frames == 0 {
        return Err(err(
            frames_line,
            "\"Frames: 0\": the file has no motion".into(),
        ));
    }
    if channel_count == 0 {
        return Err(err(header_line, "no joint has CHANNELS".into()));
    }
    // Guard the allocation against a header claiming absurd frame counts: every number takes at least two
    // bytes of text (a digit and a separator), so the text bounds what can arrive.
    let mut values: Vec<f64> =
        Vec::with_capacity(channel_count.saturating_mul(frames).min(text.len() / 2 + 1));
    let mut read = 0usize;
    let mut last = header_line;
    for (i, raw_line) in lines.inner.by_ref() {
        let mut count = 0usize;
        let start = values.len();
        for token in raw_line.split_ascii_whitespace() {
            if count == channel_count {
                return Err(err(
                    i + 1,
                    format!("frame {read} has more than {channel_count} numbers"),
                ));
            }
            values.push(parse_number(token, file, i + 1)?);
            count += 1;
        }
        if count == 0 {
            continue;
        }
        last = i + 1;
        if count != channel_count {
            values.truncate(start);
            return Err(err(
                i + 1,
                format!("frame {read} has {count} numbers, expected {channel_count}"),
            ));
        }
        read += 1;
        if read > frames {
            return Err(err(
                i + 1,
                format!("more frame lines than the {frames} that \"Frames:\" states"),
            ));
        }
    }
    if read < frames {
        return Err(err(
            last,
            format!("file ends after {read} of {frames} frames (truncated file?)"),
        ));
    }
    // Checked once the frames are there (a header may lie), before `import` allocates for every joint.
    let limit = crate::body::clip::max_transforms();
    if frames.saturating_mul(joints.len()) > limit {
        return Err(err(
            frames_line,
            format!(
                "{frames} frames of {} joints is more than the {limit} joint transforms a clip may hold (TROUPE_MAX_TRANSFORMS raises the limit)",
                joints.len()
            ),
        ));
    }
    Ok(RawBvh {
        joints,
        frame_time,
        values,
        frames,
        crlf,
    })
}

/// Euler angles (degrees) in `channels` order composed as `R = R_{c1} R_{c2} R_{c3}`.
fn euler_to_quat(channels: &[Channel], values: &[f64]) -> DQuat {
    let mut q = DQuat::IDENTITY;
    for (c, v) in channels.iter().zip(values) {
        let a = v.to_radians();
        let r = match c {
            Channel::RotX => DQuat::from_rotation_x(a),
            Channel::RotY => DQuat::from_rotation_y(a),
            Channel::RotZ => DQuat::from_rotation_z(a),
            _ => continue,
        };
        q *= r;
    }
    q
}

/// Validates a raw BVH into a skeleton and clip in metres.
#[allow(clippy::too_many_lines)]
pub fn import(raw: &RawBvh, file: &str, options: &BvhOptions) -> Result<BvhImport, MotionError> {
    let n = raw.joints.len();
    let channel_count = raw.channel_count();
    // `RawBvh` has public fields: check what the loops below index by before trusting it.
    if raw.frames.checked_mul(channel_count) != Some(raw.values.len())
        || raw.frames.saturating_mul(n) > crate::body::clip::max_transforms()
    {
        return Err(MotionError::invalid(format!(
            "{file}: raw BVH holds {} values for {} frames of {channel_count} channels ({n} joints)",
            raw.values.len(),
            raw.frames
        )));
    }
    let mut quirks = Vec::new();

    // Raw (file-unit) local transforms per frame.
    let mut translations = Vec::with_capacity(raw.frames * n);
    let mut rotations = Vec::with_capacity(raw.frames * n);
    let mut rot_values = [0.0f64; 3];
    let mut rot_channels = [Channel::RotX; 3];
    let mut nonroot_pos = false;
    let mut mixed_orders = std::collections::BTreeSet::new();
    for joint in &raw.joints {
        let order: String = joint
            .channels
            .iter()
            .filter(|c| c.is_rotation())
            .map(|c| match c {
                Channel::RotX => 'X',
                Channel::RotY => 'Y',
                _ => 'Z',
            })
            .collect();
        if !order.is_empty() {
            mixed_orders.insert(order);
        }
        if joint.parent.is_some() && joint.channels.iter().any(|c| !c.is_rotation()) {
            nonroot_pos = true;
        }
    }
    for f in 0..raw.frames {
        let frame = &raw.values[f * channel_count..(f + 1) * channel_count];
        let mut k = 0;
        for joint in &raw.joints {
            let vals = &frame[k..k + joint.channels.len()];
            k += joint.channels.len();
            let mut t = if joint.parent.is_none() {
                joint.offset
            } else {
                DVec3::ZERO
            };
            let mut has_pos = [false; 3];
            let mut nrot = 0;
            for (c, v) in joint.channels.iter().zip(vals) {
                match c {
                    Channel::PosX => {
                        t.x += v;
                        has_pos[0] = true;
                    }
                    Channel::PosY => {
                        t.y += v;
                        has_pos[1] = true;
                    }
                    Channel::PosZ => {
                        t.z += v;
                        has_pos[2] = true;
                    }
                    rot => {
                        rot_channels[nrot] = *rot;
                        rot_values[nrot] = *v;
                        nrot += 1;
                    }
                }
            }
            if joint.parent.is_some() {
                // Non-root position channels replace the offset; missing axes keep it.
                for (axis, has) in has_pos.iter().enumerate() {
                    if !has {
                        t[axis] = joint.offset[axis];
                    }
                }
            }
            translations.push(t);
            rotations.push(euler_to_quat(&rot_channels[..nrot], &rot_values[..nrot]));
        }
    }
    if nonroot_pos {
        quirks.push(
            "position channels below the root: used as the joints' local translations".into(),
        );
    }
    if mixed_orders.len() > 1 {
        quirks.push(format!(
            "rotation orders differ between joints ({}): each joint composes in its own order",
            mixed_orders.into_iter().collect::<Vec<_>>().join(", ")
        ));
    }
    if raw.crlf {
        quirks.push("CRLF line endings".into());
    }
    // Euler wrap: a channel that jumps by more than 180 degrees between frames.
    if raw.frames > 1 {
        let mut wraps = 0usize;
        let mut k = 0;
        for joint in &raw.joints {
            for (ci, c) in joint.channels.iter().enumerate() {
                if c.is_rotation() {
                    for f in 1..raw.frames {
                        let a = raw.values[(f - 1) * channel_count + k + ci];
                        let b = raw.values[f * channel_count + k + ci];
                        if (b - a).abs() > 180.0 {
                            wraps += 1;
                        }
                    }
                }
            }
            k += joint.channels.len();
        }
        if wraps > 0 {
            quirks.push(format!(
                "Euler angles wrap at ±180° ({wraps} jumps): removed by quaternion conversion"
            ));
        }
    }

    let names: Vec<String> = raw.joints.iter().map(|j| j.name.clone()).collect();
    let parents: Vec<Option<usize>> = raw.joints.iter().map(|j| j.parent).collect();
    let offsets: Vec<DVec3> = raw.joints.iter().map(|j| j.offset).collect();
    let end_sites: Vec<Option<DVec3>> = raw.joints.iter().map(|j| j.end_site).collect();
    let skeleton_raw =
        Skeleton::new(names, parents, offsets, end_sites).map_err(|e| MotionError::Parse {
            file: file.to_owned(),
            line: 1,
            message: e.to_string(),
        })?;
    let end_site_count = skeleton_raw.end_sites().iter().flatten().count();
    if raw.frames == 0 {
        return Err(MotionError::Parse {
            file: file.to_owned(),
            line: 1,
            message: "the file has no frames".into(),
        });
    }
    let mut clip_raw =
        Clip::new(raw.frame_time, n, translations, rotations, None).map_err(|e| {
            MotionError::Parse {
                file: file.to_owned(),
                line: 1,
                message: e.to_string(),
            }
        })?;

    // T-pose: frame 0 has the arms spread (horizontal span close to the height) and the motion leaves it
    // at once: frame 1 is no T-pose, or the step from frame 0 to 1 is a jump (converters prepend the pose).
    let tpose_detected = raw.frames > 2
        && is_tpose(&skeleton_raw, &clip_raw, 0)
        && nearer_zero_than_the_rest(&clip_raw)
        && (!is_tpose(&skeleton_raw, &clip_raw, 1) || starts_with_jump(&skeleton_raw, &clip_raw));
    let drop = match options.tpose {
        TPoseMode::Auto => tpose_detected,
        TPoseMode::Keep => false,
        TPoseMode::Drop => raw.frames > 1,
    };
    if tpose_detected {
        quirks.push(if drop {
            "frame 0 is a T-pose (zero pose) added by the converter: dropped".into()
        } else {
            "frame 0 is a T-pose (zero pose): kept".into()
        });
    }
    if drop {
        clip_raw = clip_raw.trimmed(1..raw.frames)?;
    }
    // An ease-in: converters that prepend a T-pose may blend out of it over a frame or two, so the body
    // jumps metres per second in the first frames. They are dropped unless every frame is to be kept.
    if options.tpose != TPoseMode::Keep {
        let eased = ease_in_frames(&skeleton_raw, &clip_raw);
        if eased > 0 {
            quirks.push(format!(
                "the first {eased} frame(s) jump or swing into the motion (a converter's ease-in): dropped"
            ));
            clip_raw = clip_raw.trimmed(eased..clip_raw.frame_count())?;
        }
    }

    // Units from the figure's height.
    let height_units = figure_height(&skeleton_raw, &clip_raw);
    let (unit, detected) = match options.scale {
        Some(s) if s.is_finite() && s > 0.0 => (
            LengthUnit {
                name: "explicit",
                metres_per_unit: s,
            },
            false,
        ),
        Some(s) => {
            return Err(MotionError::invalid(format!(
                "scale {s} is not a positive number"
            )));
        }
        None => (detect_unit(height_units), true),
    };
    let scale = unit.metres_per_unit;
    let skeleton = skeleton_raw.scaled(scale);
    let mut clip = clip_raw;
    for f in 0..clip.frame_count() {
        for t in clip.translations_mut(f) {
            *t *= scale;
        }
    }
    let mut frame_time = raw.frame_time;
    if let Some(fps) = options.fps {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(MotionError::invalid(format!(
                "frame rate {fps} is not a positive number"
            )));
        }
        frame_time = 1.0 / fps;
        clip.set_frame_time(frame_time)?;
        quirks.push(format!(
            "frame rate overridden: file says {:.3} fps, using {fps:.3}",
            1.0 / raw.frame_time
        ));
    }
    clip.make_rotations_continuous();
    Ok(BvhImport {
        report: ImportReport {
            metres_per_unit: scale,
            unit: unit.name.to_owned(),
            unit_detected: detected,
            figure_height_m: height_units * scale,
            tpose_detected,
            tpose_dropped: drop,
            file_frame_time: raw.frame_time,
            frame_time,
            file_frames: raw.frames,
            channels: channel_count,
            end_sites: end_site_count,
            quirks,
        },
        skeleton,
        clip,
    })
}

/// Longest ease-in at the start of a clip that [`ease_in_frames`] drops, seconds.
const EASE_IN_MAX_S: f64 = 0.15;
/// A first frame is an ease-in when the pelvis, or the pose about the root, moves this many times the
/// clip's median step to the next.
const EASE_IN_RATIO: f64 = 6.0;

/// Frames at the start of `clip` from which the body jumps or swings into the motion, counted from
/// frame 0: each moves the pelvis, or some point of the body relative to the root
/// ([`swing`]), more than [`EASE_IN_RATIO`] times the median of that step over the following
/// frames (up to 240) and more than 1 % of the figure's height; at most [`EASE_IN_MAX_S`] of them.
/// Converters that prepend a zero pose blend out of it so: the Daz-friendly CMU salsa files swing the
/// arms 10° a frame for five frames at 60 fps (0.25° a frame after), another Daz file jumps the root
/// 0.26 and 0.12 m.
fn ease_in_frames(skel: &Skeleton, clip: &Clip) -> usize {
    let n = clip.frame_count();
    // At most 64 frames whatever the frame time says (a file may claim a nanosecond per frame).
    let most = (EASE_IN_MAX_S / clip.frame_time()).ceil().clamp(1.0, 64.0) as usize;
    if n < 4 * most + 8 {
        return 0;
    }
    let pelvis = skel.pelvis();
    let end = n.min(most + 240);
    // Forward kinematics once per frame: the pelvis's moves and the pose's swings both read it.
    let points: Vec<Vec<DVec3>> = (0..end)
        .map(|f| clip.world_points_with_end_sites(skel, f))
        .collect();
    let moves: Vec<f64> = points
        .windows(2)
        .map(|w| w[0][pelvis].distance(w[1][pelvis]))
        .collect();
    let swings: Vec<f64> = points.windows(2).map(|w| swing(&w[0], &w[1])).collect();
    let median = |v: &[f64]| {
        let mut rest = v[most..].to_vec();
        rest.sort_by(f64::total_cmp);
        rest[rest.len() / 2]
    };
    let (m_move, m_swing) = (median(&moves), median(&swings));
    let floor = 0.01 * figure_height(skel, clip);
    (0..most)
        .take_while(|&f| {
            (moves[f] > EASE_IN_RATIO * m_move && moves[f] > floor)
                || (swings[f] > EASE_IN_RATIO * m_swing && swings[f] > floor)
        })
        .count()
}

/// Root-mean-square rotation angle (radians) of the joints below the root at frame `f`.
fn rms_joint_angle(clip: &Clip, f: usize) -> f64 {
    let r = clip.rotations(f);
    let below = r.len().saturating_sub(1).max(1);
    (r.iter()
        .skip(1)
        .map(|q| q.angle_between(DQuat::IDENTITY).powi(2))
        .sum::<f64>()
        / below as f64)
        .sqrt()
}

/// Whether frame 0 is a converter's zero pose rather than the motion's first pose: its joints' RMS
/// rotation is under 0.7 of the least of any of the next 240 frames. (The shared converters' T-poses
/// measure 0.12–0.47 of it; a file whose first frame is a real pose with the arms out — a dancer's,
/// written back by Troupe — about 1.)
fn nearer_zero_than_the_rest(clip: &Clip) -> bool {
    let n = clip.frame_count();
    let least = (1..n.min(241))
        .map(|f| rms_joint_angle(clip, f))
        .fold(f64::INFINITY, f64::min);
    least.is_finite() && rms_joint_angle(clip, 0) < 0.7 * least
}

/// Ratio of horizontal span to vertical extent above which a pose counts as a T-pose.
///
/// Arms spread sideways give a span about equal to the height (ratio near 1); walking, standing and even
/// a wide stance stay below 0.7.
pub const TPOSE_SPAN_RATIO: f64 = 0.8;

/// Whether frame `f` is a T-pose: arms spread so that the figure is about as wide as it is tall.
#[must_use]
pub fn is_tpose(skeleton: &Skeleton, clip: &Clip, f: usize) -> bool {
    let points = clip.world_points_with_end_sites(skeleton, f);
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.y), hi.max(p.y))
        });
    let height = hi - lo;
    if !(height.is_finite() && height > 0.0) || points.len() > 4096 {
        return false;
    }
    let mut span = 0.0f64;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            span = span.max((a.x - b.x).hypot(a.z - b.z));
        }
    }
    span > TPOSE_SPAN_RATIO * height
}

/// Largest displacement of any point relative to the root between frames `f` and `f + 1`.
fn pose_step(skeleton: &Skeleton, clip: &Clip, f: usize) -> f64 {
    swing(
        &clip.world_points_with_end_sites(skeleton, f),
        &clip.world_points_with_end_sites(skeleton, f + 1),
    )
}

/// Largest displacement of any point relative to the root (point 0) from the points `a` to `b`.
fn swing(a: &[DVec3], b: &[DVec3]) -> f64 {
    let (ra, rb) = (a[0], b[0]);
    a.iter()
        .zip(b)
        .map(|(p, q)| ((*q - rb) - (*p - ra)).length())
        .fold(0.0, f64::max)
}

/// The step from frame 0 to frame 1 is more than four times the median of the next ten steps.
fn starts_with_jump(skeleton: &Skeleton, clip: &Clip) -> bool {
    let n = clip.frame_count();
    let mut steps: Vec<f64> = (1..n.saturating_sub(1).min(11))
        .map(|f| pose_step(skeleton, clip, f))
        .collect();
    if steps.is_empty() {
        return false;
    }
    steps.sort_by(f64::total_cmp);
    let median = steps[steps.len() / 2];
    pose_step(skeleton, clip, 0) > 4.0 * median.max(1e-9)
}

/// Median over (up to 64 evenly spread) frames of the figure's vertical extent, end sites included.
#[must_use]
pub fn figure_height(skeleton: &Skeleton, clip: &Clip) -> f64 {
    let frames = clip.frame_count();
    let step = (frames / 64).max(1);
    let mut extents: Vec<f64> = (0..frames)
        .step_by(step)
        .map(|f| {
            let points = clip.world_points_with_end_sites(skeleton, f);
            let (lo, hi) = points
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p.y), hi.max(p.y))
                });
            hi - lo
        })
        .filter(|e| e.is_finite())
        .collect();
    if extents.is_empty() {
        return 0.0;
    }
    extents.sort_by(f64::total_cmp);
    extents[extents.len() / 2]
}

/// Options for [`fn@write`].
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BvhWriteOptions {
    /// File units per metre (1 writes metres, 100 centimetres).
    pub units_per_metre: f64,
    /// Write CRLF line endings.
    pub crlf: bool,
}

impl BvhWriteOptions {
    /// These options with [`BvhWriteOptions::units_per_metre`] set to `value`.
    #[must_use]
    pub fn with_units_per_metre(mut self, value: f64) -> Self {
        self.units_per_metre = value;
        self
    }

    /// These options with [`BvhWriteOptions::crlf`] set to `value`.
    #[must_use]
    pub fn with_crlf(mut self, value: bool) -> Self {
        self.crlf = value;
        self
    }
}

impl Default for BvhWriteOptions {
    fn default() -> Self {
        Self {
            units_per_metre: 1.0,
            crlf: false,
        }
    }
}

/// Converts a unit quaternion to `Z Y X` Euler angles (degrees) with `R = R_z R_y R_x`, choosing of
/// the two equivalent triples and of their 360° multiples the one nearest `previous`.
fn quat_to_zyx_continuous(q: DQuat, previous: Option<[f64; 3]>) -> [f64; 3] {
    let (z, y, x) = q.to_euler(EulerRot::ZYX);
    let a = [z.to_degrees(), y.to_degrees(), x.to_degrees()];
    let Some(prev) = previous else { return a };
    let b = [a[0] + 180.0, 180.0 - a[1], a[2] + 180.0];
    let unwrap = |v: [f64; 3]| -> [f64; 3] {
        let mut out = v;
        for i in 0..3 {
            out[i] = v[i] - 360.0 * ((v[i] - prev[i]) / 360.0).round();
        }
        out
    };
    let (a, b) = (unwrap(a), unwrap(b));
    let dist = |v: &[f64; 3]| (0..3).map(|i| (v[i] - prev[i]).abs()).sum::<f64>();
    if dist(&b) < dist(&a) { b } else { a }
}

/// Largest change (metres) of a non-root joint's local translation over a clip for which it is still
/// written as a fixed `OFFSET` with three rotation channels: a micrometre, the resolution of the six
/// decimals written in metres, so that no reader can see the difference.
pub const CONSTANT_TRANSLATION_TOLERANCE: f64 = 1e-6;

/// Writes a skeleton and clip as BVH text.
///
/// The layout is the one every reader agrees on, whatever it does with position channels (Blender and
/// bvhio take them as the joint's whole local translation, three.js adds them to its `OFFSET`, Troupe's
/// reader adds on the root and replaces below it):
/// - the root is written with `OFFSET 0 0 0` and six channels holding its absolute position;
/// - a joint whose local translation stays within [`CONSTANT_TRANSLATION_TOLERANCE`] of its first frame's
///   is written with that translation as its `OFFSET` and three rotation channels `Zrotation Yrotation
///   Xrotation` (Bandai's six channels per joint and glTF rest translations that differ from the
///   skeleton's offsets come out this way);
/// - a joint whose translation does change is written like the root: `OFFSET 0 0 0` and six channels
///   holding the translation itself, so that adding and replacing agree.
///
/// Euler angles are unwrapped to be continuous.
pub fn write(
    skeleton: &Skeleton,
    clip: &Clip,
    options: &BvhWriteOptions,
) -> Result<String, MotionError> {
    clip.check_skeleton(skeleton)?;
    let n = skeleton.joint_count();
    let frames = clip.frame_count();
    let s = options.units_per_metre;
    let nl = if options.crlf { "\r\n" } else { "\n" };
    // Per joint: `Some(offset)` when it is written as a fixed OFFSET, `None` when it carries
    // position channels (and an OFFSET of zero).
    let fixed: Vec<Option<DVec3>> = (0..n)
        .map(|j| {
            if j == 0 || frames == 0 {
                return if j == 0 {
                    None
                } else {
                    Some(skeleton.offsets()[j])
                };
            }
            let first = clip.translations(0)[j];
            let constant = (1..frames).all(|f| {
                (clip.translations(f)[j] - first).abs().max_element()
                    <= CONSTANT_TRANSLATION_TOLERANCE
            });
            constant.then_some(first)
        })
        .collect();
    // Nothing is written that the reader would refuse (it takes magnitudes beyond MAX_ABS_VALUE as
    // corrupt).
    let largest = (0..frames)
        .flat_map(|f| {
            clip.translations(f)
                .iter()
                .map(|t| t.abs().max_element() * s)
        })
        .chain(skeleton.offsets().iter().map(|o| o.abs().max_element() * s))
        .chain(
            skeleton
                .end_sites()
                .iter()
                .flatten()
                .map(|e| e.abs().max_element() * s),
        )
        .fold(0.0, f64::max);
    if !(largest.is_finite() && largest <= MAX_ABS_VALUE) {
        return Err(MotionError::invalid(format!(
            "a translation of {largest:e} file units is beyond what a BVH reader accepts ({MAX_ABS_VALUE:e})"
        )));
    }
    let mut out = String::with_capacity(64 * n + frames * n * 30);
    out.push_str("HIERARCHY");
    out.push_str(nl);
    // Iterative depth-first emission: children are listed after their parent in joint order.
    let children: Vec<Vec<usize>> = {
        let mut c = vec![Vec::new(); n];
        for j in 1..n {
            if let Some(p) = skeleton.parents()[j] {
                c[p].push(j);
            }
        }
        c
    };
    let indent = |depth: usize| "\t".repeat(depth.min(32));
    let mut order = Vec::with_capacity(n);
    // Stack of (joint, next child index).
    let mut stack: Vec<(usize, usize)> = vec![(0, 0)];
    let fmt = |v: f64| format!("{v:.6}");
    let open = |out: &mut String, j: usize, depth: usize| {
        let kw = if j == 0 { "ROOT" } else { "JOINT" };
        let _ = write!(
            out,
            "{}{kw} {}{nl}{}{{{nl}",
            indent(depth),
            skeleton.names()[j],
            indent(depth)
        );
        let o = fixed[j].unwrap_or(DVec3::ZERO) * s;
        let _ = write!(
            out,
            "{}OFFSET {} {} {}{nl}",
            indent(depth + 1),
            fmt(o.x),
            fmt(o.y),
            fmt(o.z)
        );
        let channels = if fixed[j].is_none() {
            "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
        } else {
            "CHANNELS 3 Zrotation Yrotation Xrotation"
        };
        let _ = write!(out, "{}{channels}{nl}", indent(depth + 1));
    };
    open(&mut out, 0, 0);
    order.push(0);
    while let Some(&(j, next)) = stack.last() {
        let depth = stack.len() - 1;
        if let Some(&c) = children[j].get(next) {
            if let Some(top) = stack.last_mut() {
                top.1 += 1;
            }
            open(&mut out, c, depth + 1);
            order.push(c);
            stack.push((c, 0));
        } else {
            if let Some(e) = skeleton.end_sites()[j] {
                let e = e * s;
                let d = depth + 1;
                let _ = write!(
                    out,
                    "{}End Site{nl}{}{{{nl}{}OFFSET {} {} {}{nl}{}}}{nl}",
                    indent(d),
                    indent(d),
                    indent(d + 1),
                    fmt(e.x),
                    fmt(e.y),
                    fmt(e.z),
                    indent(d)
                );
            }
            let _ = write!(out, "{}}}{nl}", indent(depth));
            stack.pop();
        }
    }
    // Nine decimals for every real rate; a frame time below a millisecond in full, so that it never
    // rounds to an unreadable `0.000000000`.
    let frame_time = clip.frame_time();
    let frame_time = if frame_time >= 1e-3 {
        format!("{frame_time:.9}")
    } else {
        format!("{frame_time}")
    };
    let _ = write!(
        out,
        "MOTION{nl}Frames: {frames}{nl}Frame Time: {frame_time}{nl}"
    );
    let mut previous: Vec<Option<[f64; 3]>> = vec![None; n];
    for f in 0..frames {
        let t = clip.translations(f);
        let r = clip.rotations(f);
        let mut first = true;
        let mut push = |out: &mut String, v: f64| {
            if !first {
                out.push(' ');
            }
            first = false;
            let _ = write!(out, "{v:.6}");
        };
        for &j in &order {
            if fixed[j].is_none() {
                let p = t[j] * s;
                push(&mut out, p.x);
                push(&mut out, p.y);
                push(&mut out, p.z);
            }
            let e = quat_to_zyx_continuous(r[j], previous[j]);
            previous[j] = Some(e);
            for v in e {
                push(&mut out, v);
            }
        }
        out.push_str(nl);
    }
    Ok(out)
}

/// Writes a BVH file atomically.
pub fn write_file(
    path: &Path,
    skeleton: &Skeleton,
    clip: &Clip,
    options: &BvhWriteOptions,
) -> Result<(), MotionError> {
    let text = write(skeleton, clip, options)?;
    crate::io::write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "HIERARCHY\r\nROOT Hips\r\n{\r\n\tOFFSET 0 0 0\r\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\r\n\tJOINT Chest\r\n\t{\r\n\t\tOFFSET 0 10 0\r\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\r\n\t\tEnd Site\r\n\t\t{\r\n\t\t\tOFFSET 0 5 0\r\n\t\t}\r\n\t}\r\n}\r\nMOTION\r\nFrames:\t2\r\nFrame Time: .0333333\r\n1 2 3 0 0 0 10 -5.1e-1 179\r\n1 2 4 0 0 0 10 .5 -179\r\n";

    #[test]
    fn parses_quirky_text() {
        let raw = parse_raw(SMALL, "small.bvh").unwrap();
        assert_eq!(raw.joints.len(), 2);
        assert_eq!(raw.frames, 2);
        assert!((raw.frame_time - 0.033_333_3).abs() < 1e-12);
        assert!(raw.crlf);
        assert!((raw.values[7] + 0.51).abs() < 1e-15);
        let imp = import(
            &raw,
            "small.bvh",
            &BvhOptions {
                scale: Some(0.01),
                ..Default::default()
            },
        )
        .unwrap();
        // Wrap from 179 to -179 is a 2-degree step after conversion.
        let q0 = imp.clip.rotations(0)[1];
        let q1 = imp.clip.rotations(1)[1];
        assert!(q0.dot(q1) > 0.0);
        assert!(q0.angle_between(q1).to_degrees() < 3.0);
        assert!(imp.report.quirks.iter().any(|q| q.contains("wrap")));
    }

    #[test]
    fn euler_order_is_per_joint() {
        let q = euler_to_quat(
            &[Channel::RotZ, Channel::RotX, Channel::RotY],
            &[30.0, 40.0, 50.0],
        );
        let expected = DQuat::from_rotation_z(30f64.to_radians())
            * DQuat::from_rotation_x(40f64.to_radians())
            * DQuat::from_rotation_y(50f64.to_radians());
        assert!(q.angle_between(expected) < 1e-12);
    }

    #[test]
    fn zyx_conversion_round_trips_and_stays_continuous() {
        let mut prev = None;
        for k in 0..200 {
            let a = k as f64 * 0.05;
            let q = DQuat::from_euler(EulerRot::ZYX, a, 0.3 * a.sin(), -a);
            let e = quat_to_zyx_continuous(q, prev);
            if let Some(p) = prev {
                for i in 0..3 {
                    assert!((e[i] - p[i]).abs() < 10.0, "jump at {k}: {e:?} after {p:?}");
                }
            }
            prev = Some(e);
            let back = euler_to_quat(&[Channel::RotZ, Channel::RotY, Channel::RotX], &e);
            // Compare rotations by |q·q'| (acos near 1 would amplify rounding to ~1e-8 rad).
            assert!(
                1.0 - back.dot(q).abs() < 1e-14,
                "frame {k}: {back:?} vs {q:?}"
            );
        }
    }

    /// The written layout: root `OFFSET 0 0 0` with its absolute position in the channels; a joint with a
    /// constant translation gets it as its `OFFSET` and three channels; one whose translation changes
    /// gets `OFFSET 0 0 0` and six channels. Reading the text back gives the same joints.
    #[test]
    fn writes_position_channels_only_where_the_offset_is_zero() {
        let imp = read_str(
            SMALL,
            "small.bvh",
            &BvhOptions {
                scale: Some(1.0),
                tpose: TPoseMode::Keep,
                ..Default::default()
            },
        )
        .unwrap();
        let mut clip = imp.clip.clone();
        // Chest keeps one translation, different from its rest offset.
        for f in 0..clip.frame_count() {
            clip.translations_mut(f)[1] = DVec3::new(0.0, 12.0, 0.5);
        }
        let text = write(&imp.skeleton, &clip, &BvhWriteOptions::default()).unwrap();
        let lines: Vec<&str> = text.lines().map(str::trim).collect();
        assert_eq!(lines[3], "OFFSET 0.000000 0.000000 0.000000", "{text}");
        assert!(lines[4].starts_with("CHANNELS 6"), "{text}");
        assert_eq!(lines[7], "OFFSET 0.000000 12.000000 0.500000", "{text}");
        assert!(lines[8].starts_with("CHANNELS 3"), "{text}");
        // Now it moves: zero OFFSET, six channels.
        clip.translations_mut(1)[1] = DVec3::new(0.0, 12.5, 0.5);
        let text = write(&imp.skeleton, &clip, &BvhWriteOptions::default()).unwrap();
        let lines: Vec<&str> = text.lines().map(str::trim).collect();
        assert_eq!(lines[7], "OFFSET 0.000000 0.000000 0.000000", "{text}");
        assert!(lines[8].starts_with("CHANNELS 6"), "{text}");
        let back = read_str(
            &text,
            "written.bvh",
            &BvhOptions {
                scale: Some(1.0),
                tpose: TPoseMode::Keep,
                ..Default::default()
            },
        )
        .unwrap();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for f in 0..clip.frame_count() {
            clip.world_positions(&imp.skeleton, f, &mut a);
            back.clip.world_positions(&back.skeleton, f, &mut b);
            for (p, q) in a.iter().zip(&b) {
                assert!((*p - *q).length() < 1e-5, "frame {f}: {p} vs {q}");
            }
        }
    }

    #[test]
    fn errors_name_the_line() {
        let bad = SMALL.replace("1 2 4 0 0 0 10 .5 -179", "1 2 4 0 0 0 10 .5");
        let e = parse_raw(&bad, "bad.bvh").unwrap_err().to_string();
        assert!(e.starts_with("bad.bvh:20:"), "{e}");
        assert!(e.contains("8 numbers, expected 9"), "{e}");
        let nan = SMALL.replace("10 .5 -179", "10 NaN -179");
        assert!(
            parse_raw(&nan, "nan.bvh")
                .unwrap_err()
                .to_string()
                .contains("not a finite number")
        );
    }
}
