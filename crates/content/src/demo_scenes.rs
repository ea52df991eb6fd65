//! The paper's example scenes (Fig. 1, Fig. 3 and Fig. 8), built from the project's annotated procedural
//! clips ([`crate::procedural::action_library`]): high five, chair carrying, adventure, box stacking, box
//! relay, and the 78-character spiral relay made by duplicating the relay group along a spiral.
//!
//! Every scene is built the way the paper's Section 6 describes its workflow: clips are placed so that
//! their annotated moments meet (a slap, a push, a hand-over, a grasp), and each meeting becomes
//! constraints — a hard relative position of the two roots (Eq. 1) and a hard synchronisation of the two
//! frames (Section 3.2), plus end-effector constraints putting the hands on the prop or the partner
//! (Section 4.3). One character's start is pinned hard and anchored in time; the handle of the scene's
//! scripted drag ([`motion_core::scene::ScriptedDrag`]), which `troupe bench table1` replays, is a hard pin at a
//! moment that moves the interaction (where a chair or the first box is set down, the first hand-over),
//! or the start itself where nothing rests on the ground (high five, adventure).
//!
//! [`build_all`] returns the scenes; `troupe scenes DIR` writes them (the committed files in
//! `assets/scenes/` are its output, and a test checks they equal a fresh build).
//!
//! About 1 600 lines: a small scene builder and one function per paper scene (high five, chair,
//! adventure, stacking, relay, spiral relay, and the real-capture scenes), each read as the script of
//! its scene.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};
use serde_json::{Value, json};

use crate::procedural;
use motion_core::error::MotionError;
use motion_core::scene::annotation::{ClipAnnotations, ClipEvent, from_ground_frame, root_frames};
use motion_core::scene::{Scene, load_segment_source};
use motion_core::solver::laplacian::{Options, PathSpec, stationary_runs};

/// A segment of a character being placed: clip name (in the clips directory, without `.bvh`), first
/// frame and end frame (exclusive; `None` = the clip's end).
#[derive(Clone, Copy, Debug)]
pub struct Seg<'a> {
    /// Clip name.
    pub clip: &'a str,
    /// First frame.
    pub from: usize,
    /// End frame (exclusive).
    pub to: Option<usize>,
}

/// A whole clip as one segment.
#[must_use]
pub fn whole(clip: &str) -> Seg<'_> {
    Seg {
        clip,
        from: 0,
        to: None,
    }
}

/// A root ground frame in the world: position on the ground and heading (radians, 0 faces +Z).
pub type Frame = (DVec3, f64);

const PALETTE: [[f32; 3]; 10] = [
    [0.85, 0.35, 0.25],
    [0.25, 0.5, 0.85],
    [0.3, 0.7, 0.35],
    [0.9, 0.75, 0.2],
    [0.65, 0.4, 0.8],
    [0.2, 0.75, 0.75],
    [0.9, 0.5, 0.7],
    [0.55, 0.55, 0.55],
    [0.6, 0.45, 0.3],
    [0.45, 0.8, 0.9],
];

#[derive(Clone, Debug)]
struct Placed {
    value: Value,
    skeleton: motion_core::Skeleton,
    clip: motion_core::Clip,
    frames: Vec<Frame>,
    seg_starts: Vec<usize>,
    froms: Vec<usize>,
    t0: f64,
}

/// Builds one scene: characters placed so that annotated moments meet, props, constraints, a script.
#[derive(Debug)]
pub struct SceneBuilder {
    clips_dir: PathBuf,
    clips_rel: String,
    notes: HashMap<String, ClipAnnotations>,
    chars: Vec<Placed>,
    props: Vec<Value>,
    attachments: HashMap<String, Vec<Value>>,
    constraints: Vec<Value>,
    script: Vec<Value>,
    fps: f64,
    /// Relative positions of meetings are soft (weight 30) rather than hard.
    pub soft_meetings: bool,
    /// Props are carried with the carriers' roots, not their hands (clips whose arms do not hold them).
    pub hold_by_root: bool,
}

fn err(m: impl Into<String>) -> MotionError {
    MotionError::invalid(m.into())
}

fn round(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

impl SceneBuilder {
    /// A builder reading clips from `clips_dir`, which the scene files name as `clips_rel/NAME.bvh`.
    #[must_use]
    pub fn new(clips_dir: &Path, clips_rel: &str) -> Self {
        let notes = procedural::action_library()
            .into_iter()
            .map(|(n, _, a)| (n, a))
            .collect();
        Self {
            clips_dir: std::fs::canonicalize(clips_dir).unwrap_or_else(|_| clips_dir.to_path_buf()),
            clips_rel: clips_rel.to_owned(),
            notes,
            chars: Vec::new(),
            props: Vec::new(),
            attachments: HashMap::new(),
            constraints: Vec::new(),
            script: Vec::new(),
            fps: procedural::FPS,
            soft_meetings: false,
            hold_by_root: false,
        }
    }

    /// The annotated event `name` of clip `clip`.
    pub fn event(&self, clip: &str, name: &str) -> Result<&ClipEvent, MotionError> {
        self.notes
            .get(clip)
            .and_then(|a| a.event(name))
            .ok_or_else(|| err(format!("clip \"{clip}\" has no event \"{name}\"")))
    }

    fn load(
        &self,
        segs: &[Seg<'_>],
        placement: Option<([f64; 2], f64)>,
    ) -> Result<Placed, MotionError> {
        let segments: Vec<Value> = segs
            .iter()
            .map(|s| {
                let mut v = json!({"clip": format!("{}/{}.bvh", self.clips_rel, s.clip)});
                if s.from > 0 {
                    v["from"] = json!(s.from);
                }
                if let Some(to) = s.to {
                    v["to"] = json!(to);
                }
                v
            })
            .collect();
        let mut value = json!({"name": "x", "segments": segments});
        if let Some((pos, heading_deg)) = placement {
            value["placement"] = json!({"position": [round(pos[0]), round(pos[1])],
                "heading_deg": round(heading_deg)});
        }
        // Load it as the scene loader will, with clip paths resolved in the clips directory's parent.
        let mut probe = value.clone();
        for s in probe["segments"].as_array_mut().into_iter().flatten() {
            let name = s["clip"]
                .as_str()
                .unwrap_or_default()
                .rsplit('/')
                .next()
                .unwrap_or_default()
                .to_owned();
            s["clip"] = json!(self.clips_dir.join(name).to_string_lossy());
        }
        let text = json!({"version": 1, "characters": [probe]}).to_string();
        let loaded = Scene::from_json(&text, "builder")?.resolve(&self.clips_dir, "builder")?;
        let c = &loaded.characters[0];
        let frames = root_frames(&c.skeleton, &c.clip);
        let mut seg_starts = Vec::new();
        let mut start = 0;
        for s in segs {
            seg_starts.push(start);
            let seg = motion_core::scene::Segment {
                clip: self
                    .clips_dir
                    .join(format!("{}.bvh", s.clip))
                    .to_string_lossy()
                    .into_owned(),
                animation: None,
                from: s.from,
                to: s.to,
                import: motion_core::scene::ImportSettings::default(),
            };
            let (_, clip) = load_segment_source(&self.clips_dir, &seg, 1.0 / self.fps)?;
            start += s.to.unwrap_or(clip.frame_count()) - s.from;
        }
        let (skeleton, clip) = (c.skeleton.clone(), c.clip.clone());
        Ok(Placed {
            value,
            skeleton,
            clip,
            frames,
            seg_starts,
            froms: segs.iter().map(|s| s.from).collect(),
            t0: 0.0,
        })
    }

    /// Adds a character at a placement; returns its index.
    pub fn add(
        &mut self,
        name: &str,
        segs: &[Seg<'_>],
        pos: [f64; 2],
        heading_deg: f64,
        t0: f64,
    ) -> Result<usize, MotionError> {
        let p = self.load(segs, Some((pos, heading_deg)))?;
        Ok(self.push(name, p, t0))
    }

    /// Adds a character that keeps its clip's own world coordinates (a captured pair); returns its index.
    pub fn add_captured(
        &mut self,
        name: &str,
        segs: &[Seg<'_>],
        t0: f64,
    ) -> Result<usize, MotionError> {
        let p = self.load(segs, None)?;
        Ok(self.push(name, p, t0))
    }

    /// World position of joint `joint` of character `k` at frame `f` (before any editing).
    #[must_use]
    pub fn joint_world(&self, k: usize, f: usize, joint: &str) -> Option<DVec3> {
        self.joint_transform(k, f, joint).map(|t| t.translation)
    }

    /// World transform of joint `joint` of character `k` at frame `f` (before any editing).
    #[must_use]
    pub fn joint_transform(&self, k: usize, f: usize, joint: &str) -> Option<glam::DAffine3> {
        let c = &self.chars[k];
        let j = c.skeleton.find(joint)?;
        let mut w = Vec::new();
        let f = f.min(c.clip.frame_count().saturating_sub(1));
        c.clip.world_transforms(&c.skeleton, f, &mut w);
        Some(w[j])
    }

    fn push(&mut self, name: &str, mut p: Placed, t0: f64) -> usize {
        p.value["name"] = json!(name);
        p.value["time_offset"] = json!(round(t0));
        p.value["color"] = json!(PALETTE[self.chars.len() % PALETTE.len()]);
        p.t0 = round(t0);
        self.chars.push(p);
        self.chars.len() - 1
    }

    /// Adds a character placed so that at segment `seg`'s event `event` its root stands at `at` (world
    /// ground frame) and plays at scene time `time`; returns its index.
    #[allow(clippy::too_many_arguments)]
    pub fn add_at_event(
        &mut self,
        name: &str,
        segs: &[Seg<'_>],
        seg: usize,
        event: &str,
        at: Frame,
        time: f64,
    ) -> Result<usize, MotionError> {
        let e = self.event(segs[seg].clip, event)?.frame;
        let probe = self.load(segs, Some(([0.0, 0.0], 0.0)))?;
        let f = probe.seg_starts[seg] + e - probe.froms[seg];
        self.place_probe(name, segs, &probe, f, at, time)
    }

    /// Adds a character placed so that at its frame `f` its root stands at `at` and plays at `time`.
    pub fn add_at_frame(
        &mut self,
        name: &str,
        segs: &[Seg<'_>],
        f: usize,
        at: Frame,
        time: f64,
    ) -> Result<usize, MotionError> {
        let probe = self.load(segs, Some(([0.0, 0.0], 0.0)))?;
        self.place_probe(name, segs, &probe, f, at, time)
    }

    fn place_probe(
        &mut self,
        name: &str,
        segs: &[Seg<'_>],
        probe: &Placed,
        f: usize,
        at: Frame,
        time: f64,
    ) -> Result<usize, MotionError> {
        let f = f.min(probe.frames.len().saturating_sub(1));
        let (pe, psi) = probe.frames[f];
        let h = at.1 - psi;
        let pos = at.0 - DQuat::from_rotation_y(h) * pe;
        let t0 = time - f as f64 / self.fps;
        self.add(name, segs, [pos.x, pos.z], h.to_degrees(), t0)
    }

    /// Character `k`'s frame of segment `seg`'s event `event`.
    pub fn frame(
        &self,
        k: usize,
        seg: usize,
        clip: &str,
        event: &str,
    ) -> Result<usize, MotionError> {
        let e = self.event(clip, event)?;
        Ok(self.chars[k].seg_starts[seg] + e.frame - self.chars[k].froms[seg])
    }

    /// Number of frames of character `k`.
    #[must_use]
    pub fn frames(&self, k: usize) -> usize {
        self.chars[k].frames.len()
    }

    /// Character `k`'s root ground frame at frame `f` (world).
    #[must_use]
    pub fn root(&self, k: usize, f: usize) -> Frame {
        self.chars[k].frames[f.min(self.chars[k].frames.len() - 1)]
    }

    /// A point of character `k`'s ground frame at frame `f`, in the world.
    #[must_use]
    pub fn world(&self, k: usize, f: usize, local: [f64; 3]) -> DVec3 {
        from_ground_frame(self.root(k, f), DVec3::from_array(local))
    }

    /// The ground frame `(forward, left)` metres ahead of character `k`'s root at frame `f`, turned by
    /// `turn_deg`.
    #[must_use]
    pub fn ahead(&self, k: usize, f: usize, offset: [f64; 2], turn_deg: f64) -> Frame {
        let (p, psi) = self.root(k, f);
        let q = DQuat::from_rotation_y(psi);
        (
            p + q * DVec3::new(offset[1], 0.0, offset[0]),
            psi + turn_deg.to_radians(),
        )
    }

    /// Scene time of character `k`'s frame `f`.
    #[must_use]
    pub fn time(&self, k: usize, f: usize) -> f64 {
        self.chars[k].t0 + f as f64 / self.fps
    }

    fn name(&self, k: usize) -> String {
        self.chars[k].value["name"]
            .as_str()
            .unwrap_or_default()
            .to_owned()
    }

    /// Pins character `k`'s root at frame `f` where it is (hard or soft); returns the constraint index.
    pub fn pin(&mut self, k: usize, f: usize, hard: bool) -> usize {
        let (p, _) = self.root(k, f);
        let mut c = json!({"type": "pin_position", "character": self.name(k), "frame": f,
            "target": [round(p.x), round(p.z)], "hard": hard});
        if !hard {
            c["weight"] = json!(30.0);
        }
        self.constraints.push(c);
        self.constraints.len() - 1
    }

    /// Fixes the scene time of character `k`'s frame `f` where it plays now (hard): the clock's anchor,
    /// without which synchronisations alone leave the whole scene free to slide in time.
    pub fn anchor_time(&mut self, k: usize, f: usize) {
        let t = self.time(k, f);
        self.constraints.push(
            json!({"type": "absolute_time", "character": self.name(k), "frame": f,
            "time": round(t), "hard": true}),
        );
    }

    /// Holds `k` at frame `fk` where it stands relative to `j` at frame `fj` (Eq. 1, hard), and
    /// synchronises the two frames (hard).
    pub fn meet(&mut self, k: usize, fk: usize, j: usize, fj: usize) {
        self.meet_space(k, fk, j, fj, !self.soft_meetings);
        let (a, b) = (self.name(k), self.name(j));
        self.constraints
            .push(json!({"type": "sync", "character": a, "frame": fk,
            "other": b, "other_frame": fj, "hard": true}));
    }

    /// Keeps `k`'s facing at frame `fk` relative to `j`'s at `fj` as it is (Eq. 2, hard).
    pub fn face(&mut self, k: usize, fk: usize, j: usize, fj: usize) {
        let (a, b) = (self.name(k), self.name(j));
        self.constraints.push(
            json!({"type": "relative_direction", "character": a, "frame": fk,
            "other": b, "other_frame": fj, "hard": true}),
        );
    }

    /// Holds `k` relative to `j` over frames `[a, b]` of `k` (paired with `j`'s from `fj`; soft samples).
    pub fn keep_beside(&mut self, k: usize, range: [usize; 2], j: usize, fj: usize) {
        let (a, b) = (self.name(k), self.name(j));
        self.constraints.push(
            json!({"type": "relative_position", "character": a, "frames": range,
            "other": b, "other_frame": fj, "weight": 30.0}),
        );
    }

    /// Synchronises `k`'s frame `fk` with `j`'s frame `fj` plus `offset` seconds (hard).
    pub fn sync(&mut self, k: usize, fk: usize, j: usize, fj: usize, offset: f64) {
        let (a, b) = (self.name(k), self.name(j));
        self.constraints
            .push(json!({"type": "sync", "character": a, "frame": fk,
            "other": b, "other_frame": fj, "offset": round(offset), "hard": true}));
    }

    /// Puts joint `joint` of `k` on joint `other_joint` of `j` at `j`'s frame `fj`, at `k`'s frame `fk`.
    #[allow(clippy::too_many_arguments)]
    pub fn hand_on_joint(
        &mut self,
        k: usize,
        joint: &str,
        fk: usize,
        j: usize,
        other_joint: &str,
        fj: usize,
        offset: [f64; 3],
    ) {
        let (a, b) = (self.name(k), self.name(j));
        self.constraints.push(json!({"type": "end_effector", "character": a, "joint": joint, "frame": fk,
            "target": {"joint": {"character": b, "joint": other_joint, "offset": offset, "frame": fj}},
            "hard": true}));
    }

    /// Puts the hands of `k` named in the clip event on prop `prop` at `k`'s frame `f`, the offsets
    /// measured from the annotation (hand and prop in `k`'s ground frame; the prop's own heading
    /// `prop_heading` in the world).
    #[allow(clippy::too_many_arguments)]
    pub fn hands_on_prop(
        &mut self,
        k: usize,
        f: usize,
        clip: &str,
        event: &str,
        prop: &str,
        prop_origin: DVec3,
        prop_heading: f64,
        range: Option<[usize; 2]>,
    ) -> Result<(), MotionError> {
        let e = self.event(clip, event)?.clone();
        for (joint, local) in &e.joints {
            let hand = self.world(k, f, *local);
            let off = DQuat::from_rotation_y(-prop_heading) * (hand - prop_origin);
            let mut c = json!({"type": "end_effector", "character": self.name(k), "joint": joint,
                "target": {"prop": {"prop": prop, "offset": [round(off.x), round(off.y), round(off.z)]}},
                "hard": true});
            match range {
                Some(r) => c["frames"] = json!(r),
                None => c["frame"] = json!(f),
            }
            self.constraints.push(c);
        }
        Ok(())
    }

    /// Where clip event `event` of `k` (at frame `f`) puts its prop: origin and heading in the world.
    pub fn prop_at(
        &self,
        k: usize,
        f: usize,
        clip: &str,
        event: &str,
    ) -> Result<Frame, MotionError> {
        let e = self.event(clip, event)?;
        let local = e
            .prop
            .ok_or_else(|| err(format!("event \"{event}\" of \"{clip}\" has no prop")))?;
        Ok((self.world(k, f, local), self.root(k, f).1))
    }

    /// Adds a prop resting at `at` (origin on the ground unless `height`).
    pub fn prop(&mut self, name: &str, kind: &str, size: [f64; 3], at: Frame) {
        self.props.push(json!({"name": name, "kind": kind, "size": size,
            "placement": {"position": [round(at.0.x), round(at.0.z)], "heading_deg": round(at.1.to_degrees())},
            "height": round(at.0.y.max(0.0))}));
    }

    /// Characters `carriers` carry prop `prop` from `pick_up` to `put_down` (scene times), in their
    /// hands (or with their roots when [`SceneBuilder::hold_by_root`] is set).
    pub fn carry(&mut self, prop: &str, carriers: &[usize], pick_up: f64, put_down: f64) {
        let names: Vec<String> = carriers.iter().map(|&k| self.name(k)).collect();
        let mut a =
            json!({"characters": names, "pick_up": round(pick_up), "put_down": round(put_down)});
        if self.hold_by_root {
            a["hold"] = json!("root");
        }
        self.attachments.entry(prop.to_owned()).or_default().push(a);
    }

    /// Like [`SceneBuilder::carry`], the prop riding with the carriers' roots (a box pushed along the
    /// ground slides with the pusher instead of bobbing with the hands).
    pub fn carry_by_root(&mut self, prop: &str, carriers: &[usize], pick_up: f64, put_down: f64) {
        let names: Vec<String> = carriers.iter().map(|&k| self.name(k)).collect();
        let a = json!({"characters": names, "pick_up": round(pick_up), "put_down": round(put_down),
            "hold": "root"});
        self.attachments.entry(prop.to_owned()).or_default().push(a);
    }

    /// Adds a scripted drag of pin constraint `constraint`: `steps` targets moving it by `by` (x, z)
    /// metres in a straight line.
    pub fn script(
        &mut self,
        constraint: usize,
        by: [f64; 2],
        steps: usize,
    ) -> Result<(), MotionError> {
        let c = &self.constraints[constraint];
        let t = c["target"]
            .as_array()
            .ok_or_else(|| err("the scripted drag needs a pin_position"))?;
        let (x, z) = (t[0].as_f64().unwrap_or(0.0), t[1].as_f64().unwrap_or(0.0));
        let targets: Vec<Value> = (1..=steps)
            .map(|s| {
                let u = s as f64 / steps as f64;
                json!([round(x + by[0] * u), round(z + by[1] * u)])
            })
            .collect();
        self.script
            .push(json!({"constraint": constraint, "targets": targets}));
        Ok(())
    }

    /// The finished scene, checked by the scene parser.
    pub fn finish(mut self, name: &str, discrete: bool) -> Result<Scene, MotionError> {
        for p in &mut self.props {
            let n = p["name"].as_str().unwrap_or_default().to_owned();
            if let Some(a) = self.attachments.remove(&n) {
                p["attachments"] = json!(a);
            }
        }
        let chars: Vec<Value> = self.chars.into_iter().map(|c| c.value).collect();
        let mut v = json!({"version": 1, "name": name, "frame_rate": self.fps, "characters": chars,
            "props": self.props, "constraints": self.constraints, "script": self.script});
        if discrete {
            v["discrete"] = json!({"enabled": true});
        }
        Scene::from_json(&v.to_string(), name)
    }
}

/// Two pairs walk past each other and slap hands, both slaps at the same moment.
pub fn high_five(clips: &Path) -> Result<Scene, MotionError> {
    let mut b = SceneBuilder::new(clips, "../clips");
    let slap = b.event("high_five", "slap")?.clone();
    let partner = slap
        .partner
        .ok_or_else(|| err("high_five has no partner"))?;
    let a = b.add("A", &[whole("high_five")], [0.0, 0.0], 0.0, 0.0)?;
    let fa = b.frame(a, 0, "high_five", "slap")?;
    let at = b.ahead(a, fa, partner.offset, partner.heading_deg);
    let bb = b.add_at_event("B", &[whole("high_five")], 0, "slap", at, b.time(a, fa))?;
    let c = b.add("C", &[whole("high_five")], [4.0, 3.5], -90.0, 0.3)?;
    let fc = b.frame(c, 0, "high_five", "slap")?;
    let at = b.ahead(c, fc, partner.offset, partner.heading_deg);
    let d = b.add_at_event("D", &[whole("high_five")], 0, "slap", at, b.time(c, fc))?;
    let handle = b.pin(a, 0, true);
    b.anchor_time(a, 0);
    b.pin(c, 0, true);
    let last = b.frames(bb) - 1;
    b.pin(bb, last, false);
    let last = b.frames(d) - 1;
    b.pin(d, last, false);
    for (x, fx, y) in [(bb, fa, a), (d, fc, c)] {
        b.meet(x, fx, y, fx);
        b.hand_on_joint(x, "RightHand", fx, y, "RightHand", fx, [0.0, 0.0, 0.0]);
    }
    // Both slaps at the same moment.
    b.sync(c, fc, a, fa, 0.0);
    b.script(handle, [-1.2, -0.8], 24)?;
    b.handles(10, 2.0);
    b.finish("high five: two pairs slap hands at the same moment", true)
}

/// Two carriers bring a chair; a third person walks up, waits and sits on it.
pub fn chair(clips: &Path) -> Result<Scene, MotionError> {
    let mut b = SceneBuilder::new(clips, "../clips");
    // The sitter: walks along −X, turns left to face +Z, slows to a stop, sits down.
    let sitter_segs = [
        Seg {
            clip: "turn_left",
            from: 0,
            to: Some(105),
        },
        Seg {
            clip: "walk_start_stop",
            from: 165,
            to: None,
        },
        whole("sit_down"),
    ];
    let s = b.add("S", &sitter_segs, [4.0, 0.0], -90.0, 0.0)?;
    let fs = b.frame(s, 2, "sit_down", "sit")?;
    let chair_at = b.prop_at(s, fs, "sit_down", "sit")?;
    // The carrier on the chair's left puts it down there 1.2 s before the sitter is seated.
    let rel = b.event("carry_chair_left", "release")?.clone();
    let local = rel
        .prop
        .ok_or_else(|| err("no chair in carry_chair_left"))?;
    let q = DQuat::from_rotation_y(chair_at.1);
    let root = chair_at.0 - q * DVec3::new(local[0], 0.0, local[2]);
    let l = b.add_at_event(
        "L",
        &[whole("carry_chair_left")],
        0,
        "release",
        (DVec3::new(root.x, 0.0, root.z), chair_at.1),
        b.time(s, fs) - 1.2,
    )?;
    let fl_grasp = b.frame(l, 0, "carry_chair_left", "grasp")?;
    let fl_release = b.frame(l, 0, "carry_chair_left", "release")?;
    let partner = rel
        .partner
        .ok_or_else(|| err("no partner in carry_chair_left"))?;
    let at = b.ahead(l, fl_grasp, partner.offset, 0.0);
    let r = b.add_at_event(
        "R",
        &[whole("carry_chair_right")],
        0,
        "grasp",
        at,
        b.time(l, fl_grasp),
    )?;
    let fr_grasp = b.frame(r, 0, "carry_chair_right", "grasp")?;
    let fr_release = b.frame(r, 0, "carry_chair_right", "release")?;
    let start = b.prop_at(l, fl_grasp, "carry_chair_left", "grasp")?;
    b.prop(
        "chair",
        "chair",
        procedural::CHAIR_SIZE,
        (DVec3::new(start.0.x, 0.0, start.0.z), start.1),
    );
    b.carry("chair", &[l, r], b.time(l, fl_grasp), b.time(l, fl_release));
    // The start holds; the handle is where the chair is put down (the sitter follows it).
    b.pin(l, 0, true);
    b.anchor_time(l, 0);
    let handle = b.pin(l, fl_release, true);
    b.pin(s, 0, true);
    b.meet(r, fr_grasp, l, fl_grasp);
    b.meet(r, fr_release, l, fl_release);
    b.keep_beside(r, [fr_grasp, fr_release], l, fl_grasp);
    b.meet_space(s, fs, l, fl_release, true);
    b.sync(s, fs, l, fl_release, 1.2);
    let (origin, heading) = (DVec3::new(start.0.x, 0.0, start.0.z), start.1);
    b.hands_on_prop(
        l,
        fl_grasp,
        "carry_chair_left",
        "grasp",
        "chair",
        origin,
        heading,
        Some([fl_grasp, fl_release]),
    )?;
    b.hands_on_prop(
        r,
        fr_grasp,
        "carry_chair_right",
        "grasp",
        "chair",
        origin,
        heading,
        Some([fr_grasp, fr_release]),
    )?;
    b.script(handle, [-1.5, 0.0], 24)?;
    // The sitter's handles are light (weight 0.1; 2.0 elsewhere). It is held in the left carrier's frame
    // where the chair is set down (Eq. 1, hard), so under the scripted 1.5 m drag its handles pull on
    // that frame like a lever: at weight 0.2 or more they turn the carriers round the set-down (a small
    // loop of the left carrier's path before it turns the rigid stretch there by 180°; Eq. 3's rows are
    // rotation and scale invariant, so the loop costs little) and the chair leaves their hands by
    // 0.21-0.23 m. The carriers get none (`handles` leaves out a pair held side by side over the carry).
    b.handles(10, 0.1);
    b.finish("chair: two carry a chair, a third sits on it", true)
}

/// Eight characters interacting in sequence: a pusher dodged by one, pushes another, who stumbles back
/// into a third (who shrinks back); a vaulter jumps over a duck-walker, hands on its back; the same again
/// further on, chained by synchronisation.
pub fn adventure(clips: &Path) -> Result<Scene, MotionError> {
    let mut b = SceneBuilder::new(clips, "../clips");
    let mut prev_end: Option<(usize, usize)> = None;
    let mut handle = 0;
    for g in 0..2 {
        let x0 = 7.0 * g as f64;
        let t0 = 3.0 * g as f64;
        let sfx = g + 1;
        let p = b.add(&format!("push{sfx}"), &[whole("push")], [x0, 0.0], 0.0, t0)?;
        let fp = b.frame(p, 0, "push", "push")?;
        let ev = b.event("push", "push")?.clone();
        let partner = ev.partner.ok_or_else(|| err("push has no partner"))?;
        let at = b.ahead(p, fp, partner.offset, partner.heading_deg);
        let v = b.add_at_event(
            &format!("pushed{sfx}"),
            &[whole("pushed")],
            0,
            "hit",
            at,
            b.time(p, fp),
        )?;
        let fv = b.frame(v, 0, "pushed", "hit")?;
        b.meet(v, fv, p, fp);
        b.hand_on_joint(p, "LeftHand", fp, v, "Chest", fv, [0.17, 0.05, 0.12]);
        b.hand_on_joint(p, "RightHand", fp, v, "Chest", fv, [-0.17, 0.05, 0.12]);
        if g == 1 {
            if let Some((k, f)) = prev_end {
                b.meet_space(p, 0, k, f, true);
            }
            continue;
        }
        // Behind the pushed one, facing it: shrinks back as it stumbles close.
        let at = b.ahead(v, fv + 12, [-1.6, 0.0], 180.0);
        let s = b.add_at_event(
            &format!("shrink{sfx}"),
            &[whole("shrink_back")],
            0,
            "flinch",
            at,
            b.time(v, fv) + 0.4,
        )?;
        let fs = b.frame(s, 0, "shrink_back", "flinch")?;
        b.meet(s, fs, v, fv + 12);
        // On the pusher's way in, 0.8 m to its left: dodges as the pusher comes by.
        let at = b.ahead(p, 18, [1.4, 0.45], 180.0);
        let d = b.add_at_event(
            &format!("dodge{sfx}"),
            &[whole("dodge")],
            0,
            "dodge",
            at,
            b.time(p, 18),
        )?;
        let fd = b.frame(d, 0, "dodge", "dodge")?;
        b.meet(d, fd, p, 18);
        handle = b.pin(p, 0, true);
        b.anchor_time(p, 0);
        // A squat vault over the duck-walker, chained after the shove: the vaulter comes from the
        // duck-walker's left, puts both hands on its lower back and leaps over it as it walks on.
        {
            let w = b.add(
                "duck1",
                &[whole("duck_walk")],
                [x0 + 3.5, -2.0],
                0.0,
                t0 + 1.0,
            )?;
            let fw = 60;
            let back = b
                .joint_transform(w, fw, "Spine")
                .ok_or_else(|| err("duck_walk has no Spine"))?;
            let heading = b.root(w, fw).1 - std::f64::consts::FRAC_PI_2;
            let plant = b.event("vault", "plant")?.clone();
            let hand = |name: &str| {
                plant
                    .joints
                    .get(name)
                    .map(|p| DVec3::from_array(*p))
                    .ok_or_else(|| err(format!("the vault's plant has no {name}")))
            };
            let mid = 0.5 * (hand("LeftHand")? + hand("RightHand")?);
            let root = back.translation - DQuat::from_rotation_y(heading) * mid;
            let j = b.add_at_event(
                "vault1",
                &[whole("vault")],
                0,
                "plant",
                (DVec3::new(root.x, 0.0, root.z), heading),
                b.time(w, fw),
            )?;
            let fj = b.frame(j, 0, "vault", "plant")?;
            b.meet(j, fj, w, fw);
            // Both hands on the back where they come down: hard end-effector constraints against the
            // duck-walker's Spine, met by full-body refinement (Section 4.3).
            for side in ["LeftHand", "RightHand"] {
                let at = b
                    .joint_world(j, fj, side)
                    .ok_or_else(|| err(format!("vault has no {side}")))?;
                let offset = back.inverse().transform_point3(at);
                b.hand_on_joint(j, side, fj, w, "Spine", fw, offset.to_array().map(round));
            }
            b.sync(j, fj, v, fv, 1.5);
            b.meet_space(w, 0, v, fv, true);
            prev_end = Some((w, b.frames(w) - 1));
        }
    }
    b.script(handle, [-0.8, -1.0], 24)?;
    b.handles(10, 2.0);
    b.finish(
        "adventure: dodge, push, stumble, shrink back, vault over a duck-walker",
        true,
    )
}

/// Where the stacking scene's three towers stand (x, metres; z = 0), 1.4 m apart.
pub const STACK_TOWERS: [f64; 3] = [-1.4, 0.0, 1.4];

/// Box stacking (Fig. 8, Table 1): ten characters build three towers of boxes, three boxes high. Two
/// push a box each along the ground into place (the bases of the first two towers, pushed along +X);
/// two carry a box between them side by side and set it down as the third base; three carriers come
/// from behind the towers, pick a box up from the ground, carry it and set it on a base (a put-down
/// reaching to a stack one box high); three come from the front and set theirs on top (reaching to a
/// stack two boxes high). Table 1's stacking lists the same ten: pick up, carry, put down, push move,
/// carry side.
///
/// Each box put on a tower is held where it is relative to the one who placed the box below it, at
/// the put-downs (Eq. 1 and Eq. 2, hard), and put down a second later (hard synchronisation); the
/// bases are held relative to the second pusher's put-down, the scripted drag's handle, so a drag
/// moves the three towers as one. Every start is pinned where it is.
pub fn stacking(clips: &Path) -> Result<Scene, MotionError> {
    use std::f64::consts::{FRAC_PI_2, PI};
    let mut b = SceneBuilder::new(clips, "../clips");
    let box_h = procedural::BOX_SIZE[1];
    // Places a character so that the prop of its event lands at `target` with heading `heading`.
    let place = |b: &SceneBuilder, clip: &str, event: &str, target: DVec3, heading: f64| {
        let local = b
            .event(clip, event)?
            .prop
            .ok_or_else(|| err(format!("event \"{event}\" of \"{clip}\" has no prop")))?;
        let q = DQuat::from_rotation_y(heading);
        let root = target - q * DVec3::new(local[0], 0.0, local[2]);
        Ok::<Frame, MotionError>((DVec3::new(root.x, 0.0, root.z), heading))
    };
    // The bases. The second tower's, pushed first, is the handle.
    let mut bases = [(0usize, 0usize); 3];
    let mut handle = 0;
    for (tag, tower, t) in [("push2", 1, 6.0), ("push1", 0, 8.0)] {
        let target = DVec3::new(STACK_TOWERS[tower], 0.0, 0.0);
        let at = place(&b, "push_box", "release", target, FRAC_PI_2)?;
        let p = b.add_at_event(tag, &[whole("push_box")], 0, "release", at, t)?;
        let (fc, fr) = (
            b.frame(p, 0, "push_box", "contact")?,
            b.frame(p, 0, "push_box", "release")?,
        );
        let name = format!("box{}", tower + 1);
        let start = b.prop_at(p, fc, "push_box", "contact")?;
        let origin = DVec3::new(start.0.x, 0.0, start.0.z);
        b.prop(&name, "box", procedural::BOX_SIZE, (origin, start.1));
        b.carry_by_root(&name, &[p], b.time(p, fc), b.time(p, fr));
        b.hands_on_prop(p, fc, "push_box", "contact", &name, origin, start.1, None)?;
        let put = b.prop_at(p, fr, "push_box", "release")?;
        b.hands_on_prop(p, fr, "push_box", "release", &name, put.0, put.1, None)?;
        b.pin(p, 0, true);
        if tower == 1 {
            b.anchor_time(p, 0);
            handle = b.pin(p, fr, true);
        } else {
            let (q, fq) = bases[1];
            b.meet_space(p, fr, q, fq, true);
            b.sync(p, fr, q, fq, 2.0);
        }
        bases[tower] = (p, fr);
    }
    // The third base, carried side by side (the box between the two, each by the inner hand).
    {
        let target = DVec3::new(STACK_TOWERS[2], 0.0, 0.0);
        let at = place(&b, "carry_box_side_left", "release", target, 0.0)?;
        let l = b.add_at_event(
            "side1",
            &[whole("carry_box_side_left")],
            0,
            "release",
            at,
            8.0,
        )?;
        let (flg, flr) = (
            b.frame(l, 0, "carry_box_side_left", "grasp")?,
            b.frame(l, 0, "carry_box_side_left", "release")?,
        );
        let partner = b
            .event("carry_box_side_left", "grasp")?
            .partner
            .ok_or_else(|| err("no partner in carry_box_side_left"))?;
        let at = b.ahead(l, flg, partner.offset, 0.0);
        let r = b.add_at_event(
            "side2",
            &[whole("carry_box_side_right")],
            0,
            "grasp",
            at,
            b.time(l, flg),
        )?;
        let (frg, frr) = (
            b.frame(r, 0, "carry_box_side_right", "grasp")?,
            b.frame(r, 0, "carry_box_side_right", "release")?,
        );
        let start = b.prop_at(l, flg, "carry_box_side_left", "grasp")?;
        let origin = DVec3::new(start.0.x, 0.0, start.0.z);
        b.prop("box3", "box", procedural::BOX_SIZE, (origin, start.1));
        b.carry("box3", &[l, r], b.time(l, flg), b.time(l, flr));
        for (k, clip, f0, f1) in [
            (l, "carry_box_side_left", flg, flr),
            (r, "carry_box_side_right", frg, frr),
        ] {
            b.hands_on_prop(
                k,
                f0,
                clip,
                "grasp",
                "box3",
                origin,
                start.1,
                Some([f0, f1]),
            )?;
        }
        // The second carrier is held by the first where they take the box (pinning its start too
        // would make the two stationary stretches' rows redundant).
        b.pin(l, 0, true);
        b.meet(r, frg, l, flg);
        b.meet(r, frr, l, flr);
        b.keep_beside(r, [frg, frr], l, flg);
        let (q, fq) = bases[1];
        b.meet_space(l, flr, q, fq, true);
        b.sync(l, flr, q, fq, 2.0);
        bases[2] = (l, flr);
    }
    // The second and third rows: carriers from behind (facing −Z) reach to one box, from the front
    // (facing +Z) to two.
    let mut below = bases;
    for (row, clip, heading, t0) in [
        (1usize, "put_down_on_one", PI, 10.0),
        (2, "put_down_on_two", 0.0, 13.5),
    ] {
        for (tower, x) in STACK_TOWERS.into_iter().enumerate() {
            let target = DVec3::new(x, row as f64 * box_h, 0.0);
            let at = place(&b, clip, "release", target, heading)?;
            let segs = [
                whole("pick_up"),
                whole("carry"),
                whole("carry"),
                whole(clip),
            ];
            let tag = format!("row{}_{}", row + 1, tower + 1);
            let time = t0 + tower as f64;
            let c = b.add_at_event(&tag, &segs, 3, "release", at, time)?;
            let fg = b.frame(c, 0, "pick_up", "grasp")?;
            let fr = b.frame(c, 3, clip, "release")?;
            let name = format!("box{}", 4 + 3 * (row - 1) + tower);
            let pick = b.prop_at(c, fg, "pick_up", "grasp")?;
            let origin = DVec3::new(pick.0.x, 0.0, pick.0.z);
            b.prop(&name, "box", procedural::BOX_SIZE, (origin, pick.1));
            b.carry(&name, &[c], b.time(c, fg), b.time(c, fr));
            b.hands_on_prop(c, fg, "pick_up", "grasp", &name, origin, pick.1, None)?;
            let put = b.prop_at(c, fr, clip, "release")?;
            b.hands_on_prop(c, fr, clip, "release", &name, put.0, put.1, None)?;
            b.pin(c, 0, true);
            let (q, fq) = below[tower];
            b.meet_space(c, fr, q, fq, true);
            b.face(c, fr, q, fq);
            let dt = time - b.time(q, fq);
            b.sync(c, fr, q, fq, dt);
            below[tower] = (c, fr);
        }
    }
    b.script(handle, [-0.8, 0.4], 24)?;
    b.handles(10, 2.0);
    b.finish(
        "stacking: ten characters push, carry and stack boxes into three towers",
        true,
    )
}

/// Adds one relay group (`carriers` members passing a box: the first picks it up, the last puts it
/// down) with its first member's root at `start` at scene time `t0`; returns the members.
///
/// `turn(builder, giver, frame)` gives the angle (radians, positive to the left) by which each
/// receiver's way turns from its giver's: the receiver stands turned by it about the box the two hold
/// (so both pairs of hands stay on the box), and since it turns round with the box before it walks, its
/// leg of the relay is turned by the same angle. A straight relay returns 0.
fn relay_group(
    b: &mut SceneBuilder,
    tag: &str,
    start: [f64; 2],
    heading_deg: f64,
    t0: f64,
    carriers: usize,
    turn: &mut dyn FnMut(&SceneBuilder, usize, usize) -> f64,
) -> Result<Vec<usize>, MotionError> {
    const NAMES: [&str; 8] = ["A", "B", "C", "D", "E", "F", "G", "H"];
    if !(2..=NAMES.len()).contains(&carriers) {
        return Err(err(format!(
            "a relay group has 2 to {} carriers, not {carriers}",
            NAMES.len()
        )));
    }
    let give = b.event("relay", "give")?.clone();
    let recv_frame = b.event("relay", "receive")?.frame;
    let stop = give.frame - 24;
    let partner = give.partner.ok_or_else(|| err("relay has no partner"))?;
    let first = [
        whole("pick_up"),
        Seg {
            clip: "relay",
            from: recv_frame + 15,
            to: None,
        },
    ];
    let a = b.add(&format!("{tag}A"), &first, start, heading_deg, t0)?;
    let fg = b.frame(a, 0, "pick_up", "grasp")?;
    let box_at = b.prop_at(a, fg, "pick_up", "grasp")?;
    let name = format!("{tag}box");
    let origin = DVec3::new(box_at.0.x, 0.0, box_at.0.z);
    b.prop(&name, "box", procedural::BOX_SIZE, (origin, box_at.1));
    b.hands_on_prop(a, fg, "pick_up", "grasp", &name, origin, box_at.1, None)?;
    // Where it takes the box, the first member's root stays by the resting box (Section 4.3's root
    // constraint), so a drag elsewhere does not pull it away from its box.
    let who = b.name(a);
    b.constraints.push(
        json!({"type": "prop_relative", "character": who, "frame": fg,
        "prop": name, "hard": true}),
    );
    let mut members = vec![a];
    let mut give_frame = b.frame(a, 1, "relay", "give")?;
    let mut picked = b.time(a, fg);
    for (i, m) in NAMES[1..carriers].iter().enumerate() {
        let prev = members[members.len() - 1];
        let last = i + 2 == carriers;
        let segs_mid = [whole("relay")];
        let segs_last = [
            Seg {
                clip: "relay",
                from: 0,
                to: Some(stop),
            },
            whole("put_down"),
        ];
        let segs: &[Seg<'_>] = if last { &segs_last } else { &segs_mid };
        // The box where the giver holds it out; the receiver faces the giver across it, turned about
        // the box by the relay's turn here.
        let held = b.prop_at(prev, give_frame, "relay", "give")?;
        let facing = b.ahead(prev, give_frame, partner.offset, partner.heading_deg);
        let delta = turn(b, prev, give_frame);
        let centre = DVec3::new(held.0.x, 0.0, held.0.z);
        let at = (
            centre + DQuat::from_rotation_y(delta) * (facing.0 - centre),
            facing.1 + delta,
        );
        let t = b.time(prev, give_frame);
        let k = b.add_at_event(&format!("{tag}{m}"), segs, 0, "receive", at, t)?;
        let fr = b.frame(k, 0, "relay", "receive")?;
        b.meet(k, fr, prev, give_frame);
        b.face(k, fr, prev, give_frame);
        // Both pairs of hands on the box.
        b.hands_on_prop(
            prev, give_frame, "relay", "give", &name, held.0, held.1, None,
        )?;
        b.hands_on_prop(k, fr, "relay", "receive", &name, held.0, held.1, None)?;
        b.carry(&name, &[prev], picked, t);
        picked = t;
        members.push(k);
        give_frame = if last {
            b.frame(k, 1, "put_down", "release")?
        } else {
            b.frame(k, 0, "relay", "give")?
        };
    }
    let d = members[members.len() - 1];
    let put = b.prop_at(d, give_frame, "put_down", "release")?;
    b.hands_on_prop(
        d, give_frame, "put_down", "release", &name, put.0, put.1, None,
    )?;
    b.carry(&name, &[d], picked, b.time(d, give_frame));
    Ok(members)
}

/// The frame of character `k` in `range` whose root is nearest the point a fraction `u` of the way
/// from its root at the range's first frame to its root at the last (a point along a straight leg).
fn along(b: &SceneBuilder, k: usize, range: [usize; 2], u: f64) -> usize {
    let (p0, p1) = (b.root(k, range[0]).0, b.root(k, range[1]).0);
    let target = p0.lerp(p1, u);
    (range[0]..=range[1])
        .min_by(|&i, &j| {
            b.root(k, i)
                .0
                .distance(target)
                .total_cmp(&b.root(k, j).0.distance(target))
        })
        .unwrap_or(range[0])
}

/// Character `k`'s relay leg: from where it holds the box first (grasp or receive) to where it lets
/// go (give or release).
fn relay_leg(
    b: &SceneBuilder,
    k: usize,
    first: bool,
    last: bool,
) -> Result<[usize; 2], MotionError> {
    let from = if first {
        b.frame(k, 0, "pick_up", "grasp")?
    } else {
        b.frame(k, 0, "relay", "receive")?
    };
    let to = match (first, last) {
        (true, _) => b.frame(k, 1, "relay", "give")?,
        (false, true) => b.frame(k, 1, "put_down", "release")?,
        (false, false) => b.frame(k, 0, "relay", "give")?,
    };
    Ok([from, to])
}

/// The box relay of Fig. 8 and Table 1: six carriers pass a box along (the first picks it up, each
/// turns round with it, walks 3.4 m and hands it to the next, who faces it; the last sets it down),
/// and four get in the way — a side-stepper crosses just behind the second and the fourth carrier, a
/// jumper leaps across the way just behind the third and the fifth (ten characters, as Table 1's relay
/// lists: relay box 1–6, side step 1–2, jump 1–2). Fig. 8 shows the unit of it, a group of four (two
/// carriers in relay, two who get in the way); Table 1's scene, which this follows, has six carriers
/// and four in the way.
pub fn relay(clips: &Path) -> Result<Scene, MotionError> {
    let mut b = SceneBuilder::new(clips, "../clips");
    let members = relay_group(&mut b, "", [0.0, 0.0], 0.0, 0.0, 6, &mut |_, _, _| 0.0)?;
    // The first carrier's start holds; the handle is the first hand-over, which the others follow.
    b.pin(members[0], 0, true);
    b.anchor_time(members[0], 0);
    let first_give = b.frame(members[0], 1, "relay", "give")?;
    let handle = b.pin(members[0], first_give, true);
    let n = members.len();
    let legs: Vec<[usize; 2]> = (0..n)
        .map(|i| relay_leg(&b, members[i], i == 0, i + 1 == n))
        .collect::<Result<_, _>>()?;
    // The side-steppers: facing the way the relay comes from, 0.75 m to the side of a leg's middle,
    // stepping across it (three 0.4 m side steps) just after the carrier has passed.
    let step_cross = (2.5 * b.fps).round() as usize;
    for (tag, i, side) in [("step1", 1, 1.0), ("step2", 3, -1.0)] {
        let k = members[i];
        let mid = along(&b, k, legs[i], 0.5);
        let passed = along(&b, k, legs[i], 0.8);
        let clip = if side > 0.0 {
            "side_step_right"
        } else {
            "side_step_left"
        };
        // At the crossing frame the stepper is 0.5 m into its 1.2 m, so it starts 0.5 m + 0.25 m out.
        let at = b.ahead(k, mid, [0.0, 0.25 * side], 180.0);
        let s = b.add_at_frame(tag, &[whole(clip)], step_cross, at, b.time(k, passed))?;
        b.meet(s, step_cross, k, passed);
    }
    // The jumpers: facing across a leg 0.55 m to its side, landing 0.25 m beyond it just after the
    // carrier has passed.
    for (tag, i, side) in [("jump1", 2, 1.0), ("jump2", 4, -1.0)] {
        let k = members[i];
        let mid = along(&b, k, legs[i], 0.4);
        let passed = along(&b, k, legs[i], 0.75);
        let at = b.ahead(k, mid, [0.0, -0.25 * side], -90.0 * side);
        let j = b.add_at_event(tag, &[whole("jump")], 0, "land", at, b.time(k, passed))?;
        let fj = b.frame(j, 0, "jump", "land")?;
        b.meet(j, fj, k, passed);
    }
    b.script(handle, [1.0, -1.0], 24)?;
    b.handles(10, 2.0);
    b.finish(
        "relay: six pass a box along, four get in the way (side steps and jumps)",
        true,
    )
}

/// Turns of the spiral relay, as the curvature of an Archimedean spiral walked inwards: at arc length
/// `s` from its outer end its radius is `r(s) = sqrt(r0² − d·s/π)` (from dr/dθ = −d/2π and
/// ds = r dθ, for a spiral whose turns are `d` apart), and a straight stretch of length `Δs` ending at
/// `s` is followed by a turn of `Δs / r(s)`.
#[derive(Clone, Debug)]
struct SpiralTurns {
    r0: f64,
    spacing: f64,
    s: f64,
    last: Option<DVec3>,
}

impl SpiralTurns {
    /// A spiral whose radius is `r_end` after `length` metres, its turns `spacing` apart.
    fn new(length: f64, r_end: f64, spacing: f64) -> Self {
        Self {
            r0: (r_end * r_end + spacing * length / std::f64::consts::PI).sqrt(),
            spacing,
            s: 0.0,
            last: None,
        }
    }

    fn radius(&self, s: f64) -> f64 {
        (self.r0 * self.r0 - self.spacing * s / std::f64::consts::PI)
            .max(1.0)
            .sqrt()
    }

    /// The turn at a corner at `p` (radians, to the left).
    fn turn_at(&mut self, p: DVec3) -> f64 {
        let ds = self.last.map_or(0.0, |q| q.distance(p));
        self.last = Some(p);
        self.s += ds;
        ds / self.radius(self.s)
    }
}

/// The spiral relay of Fig. 1: 19 relay groups of four carriers, each with its box and constraints,
/// laid along a smooth inward spiral, and two bystanders at its centre: 78 characters.
///
/// Procedure: the groups are chained as one long relay — group `g`'s first member starts 1.2 m beyond
/// the spot where group `g − 1` set its box down, facing back towards it (it turns round with its box,
/// as every member does), 0.8 s later. The chain follows an Archimedean spiral walked inwards, its
/// turns 4 m apart and its inner end 11 m from the centre (`SpiralTurns`): at every hand-over the
/// receiver stands turned about the box by the spiral's turn over the stretch since the last corner,
/// and so does the next group's first member at the group's end. Each carrier's straight walk is then
/// bent onto the spiral's arc by soft pins (weight 10) every 0.4 of a metre of its leg — the handles an
/// animator drags to shape the spiral, as the paper did — which the solve meets as it opens the scene.
/// Group `g`'s first frame is held relative to the previous group's last member where that one takes
/// its box (Eq. 1, hard), so the copies form one chain that follows a drag; the first group's start is
/// pinned hard and its first hand-over is the scripted drag's handle.
pub fn spiral_relay(clips: &Path) -> Result<Scene, MotionError> {
    relay_crowd(clips, "../clips", 19)
}

/// The spiral relay's procedure at any size: `groups` relay groups of four chained along the spiral,
/// and the two bystanders, `4 · groups + 2` characters (19 groups are [`spiral_relay`]; 2, 75 and 250
/// give the crowds of 10, 302 and 1 002 that `troupe bench scale` measures). The scene names its clips
/// `clips_rel/NAME.bvh` (an absolute directory lets the scene live anywhere).
pub fn relay_crowd(clips: &Path, clips_rel: &str, groups: usize) -> Result<Scene, MotionError> {
    if groups == 0 {
        return Err(err("a relay crowd needs at least one group"));
    }
    // The chain's length along its corners, measured on a straight build (the corners' spacing does
    // not depend on the turns), sets the spiral's outer radius.
    let length = spiral_chain(
        clips,
        clips_rel,
        groups,
        SpiralTurns::new(0.0, 11.0, 0.0),
        0.0,
    )?
    .1
    .s;
    Ok(spiral_chain(
        clips,
        clips_rel,
        groups,
        SpiralTurns::new(length, 11.0, 4.0),
        1.0,
    )?
    .0)
}

/// Builds `groups` relay groups along the spiral with the corners' turns from `turns` scaled by `bend`
/// (0: straight).
fn spiral_chain(
    clips: &Path,
    clips_rel: &str,
    groups_wanted: usize,
    mut turns: SpiralTurns,
    bend: f64,
) -> Result<(Scene, SpiralTurns), MotionError> {
    let mut b = SceneBuilder::new(clips, clips_rel);
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut start = ([0.0, 0.0], 0.0);
    // The radius at each carrier's leg, for bending it.
    let mut radii: Vec<(usize, f64)> = Vec::new();
    // A corner of the chain at character `k`'s root `p` (the end of its leg): the spiral's turn there,
    // and the radius its leg is bent to.
    let corner = |turns: &mut SpiralTurns, radii: &mut Vec<(usize, f64)>, k: usize, p: DVec3| {
        let a = turns.turn_at(p);
        radii.push((k, turns.radius(turns.s)));
        bend * a
    };
    for g in 0..groups_wanted {
        let mut turn = |b: &SceneBuilder, k: usize, f: usize| {
            corner(&mut turns, &mut radii, k, b.root(k, f).0)
        };
        let members = relay_group(
            &mut b,
            &format!("g{g:02}"),
            start.0,
            start.1,
            0.8 * g as f64,
            4,
            &mut turn,
        )?;
        let d = members[3];
        let last = b.frames(d) - 1;
        let (p, _) = b.root(d, last);
        let turn = corner(&mut turns, &mut radii, d, p);
        if let Some(prev) = groups.last() {
            // Held where it stands relative to the previous group's last member as that one takes its
            // box (Eq. 1, hard, as Fig. 1 is built): the copies form one chain.
            let pd = prev[3];
            let fr = b.frame(pd, 0, "relay", "receive")?;
            b.meet_space(members[0], 0, pd, fr, true);
        }
        // The next group picks its box up facing back along the way, turned by the spiral's turn.
        let next = b.ahead(d, last, [1.2, 0.0], 180.0 + turn.to_degrees());
        start = ([next.0.x, next.0.z], next.1.to_degrees());
        groups.push(members);
    }
    if bend > 0.0 {
        // Bend every carrier's straight leg onto the arc of the spiral's radius there: the arc through
        // the leg's ends lies `L² u (1 − u) / 2r` to the outside of the chord at the fraction `u`.
        for members in &groups {
            for (i, &k) in members.iter().enumerate() {
                let leg = relay_leg(&b, k, i == 0, i == 3)?;
                let r = radii
                    .iter()
                    .find(|(m, _)| *m == k)
                    .map_or(f64::INFINITY, |(_, r)| *r);
                b.bend_leg(k, leg, r, 10.0);
            }
        }
    }
    b.pin(groups[0][0], 0, true);
    b.anchor_time(groups[0][0], 0);
    let first_give = b.frame(groups[0][0], 1, "relay", "give")?;
    let handle = b.pin(groups[0][0], first_give, true);
    // Two bystanders at the spiral's centre.
    // The spiral's centre: the centre of curvature at its inner end (to the left of the last carrier).
    let last = groups[groups.len() - 1][3];
    let (p, psi) = b.root(last, b.frames(last) - 1);
    let centre = p + DQuat::from_rotation_y(psi) * DVec3::X * turns.radius(turns.s);
    let w1 = b.add(
        "watcher1",
        &[whole("wave")],
        [centre.x + 0.5, centre.z],
        0.0,
        0.0,
    )?;
    let w2 = b.add(
        "watcher2",
        &[whole("idle")],
        [centre.x - 0.5, centre.z],
        180.0,
        0.0,
    )?;
    // A standing character is one rigid stretch: without a pin nothing holds it in place.
    b.pin(w1, 0, true);
    b.pin(w2, 0, true);
    b.script(handle, [-1.2, -0.8], 24)?;
    let scene = b.finish(
        &format!(
            "spiral relay: {groups_wanted} relay groups along a spiral ({} characters)",
            4 * groups_wanted + 2
        ),
        false,
    )?;
    Ok((scene, turns))
}

impl SceneBuilder {
    /// Bends character `k`'s straight leg over frames `leg` onto an arc of radius `r` turning left:
    /// soft pins (weight `weight`) about every 0.4 m of the leg, each `L² u (1 − u) / 2r` to the right
    /// of the chord at the fraction `u` (the arc through the leg's ends; `L` its length).
    pub fn bend_leg(&mut self, k: usize, leg: [usize; 2], r: f64, weight: f64) {
        let (p0, p1) = (self.root(k, leg[0]).0, self.root(k, leg[1]).0);
        let l = p0.distance(p1);
        if l < 0.5 || !r.is_finite() {
            return;
        }
        let chord = (p1 - p0) / l;
        let right = -(DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2) * chord);
        let n = ((l / 0.4).round() as usize).max(2);
        let mut used = Vec::new();
        for i in 1..=n {
            let u = i as f64 / (n + 1) as f64;
            let f = along(self, k, leg, u);
            if used.contains(&f) {
                continue;
            }
            used.push(f);
            let (p, _) = self.root(k, f);
            let v = ((p - p0).dot(chord) / l).clamp(0.0, 1.0);
            let q = p + right * (l * l * v * (1.0 - v) / (2.0 * r));
            self.constraints
                .push(json!({"type": "pin_position", "character": self.name(k),
                "frame": f, "target": [round(q.x), round(q.z)], "hard": false, "weight": weight}));
        }
    }

    /// The animator's path handles, as the paper's scenes carry them (about ten soft user constraints
    /// per character, Table 1): for every character, soft pins (weight `weight`) at its root where it
    /// is, at evenly spaced frames more than a second from any constraint on it and off any stationary
    /// stretch that holds one (as the solver finds them, [`stationary_runs`]), until it has
    /// `per_character` soft path constraints (fewer where its free stretches are short).
    pub fn handles(&mut self, per_character: usize, weight: f64) {
        for k in 0..self.chars.len() {
            let name = self.name(k);
            // Two who carry one prop between them, held side by side over the carry (a variational
            // relative constraint), get none: a handle on one's walk pulls the pair apart under a
            // sideways drag and the prop leaves their hands (0.1–0.25 m, measured on the chair).
            let paired = self.constraints.iter().any(|c| {
                c["frames"].is_array()
                    && c["type"] == "relative_position"
                    && (c["character"] == name.as_str() || c["other"] == name.as_str())
            });
            if paired {
                continue;
            }
            // Counted as Table 1 counts: a soft constraint over a range as its samples every tenth
            // frame.
            let soft: usize = self
                .constraints
                .iter()
                .filter(|c| {
                    c["character"] == name.as_str()
                        && c["hard"] == false
                        && c["type"] != "end_effector"
                })
                .map(|c| match c["frames"].as_array().map(Vec::as_slice) {
                    Some([a, b]) => {
                        let (a, b) = (a.as_u64().unwrap_or(0), b.as_u64().unwrap_or(0));
                        usize::try_from(b.abs_diff(a).div_ceil(10) + 1).unwrap_or(1)
                    }
                    _ => 1,
                })
                .sum();
            // Not within a second of a constrained instant of the character, nor where it stands at a
            // constrained instant's spot (the same stationary stretch): a handle beside a hard pin or
            // a meeting would only fight it (a stationary stretch is rigid), so the handles sit on the
            // free stretches an animator shapes.
            let near = self.fps.round() as usize;
            let busy: Vec<usize> = self
                .constraints
                .iter()
                .filter(|c| c["type"] != "end_effector")
                .filter_map(|c| {
                    if c["character"] == name.as_str() {
                        c["frame"].as_u64()
                    } else if c["other"] == name.as_str() {
                        c["other_frame"].as_u64()
                    } else {
                        None
                    }
                })
                .filter_map(|f| usize::try_from(f).ok())
                .collect();
            // And not over a stretch held relative to a partner (a variational constraint): the
            // partner shapes it.
            let held: Vec<[u64; 2]> = self
                .constraints
                .iter()
                .filter(|c| c["type"] != "end_effector" && c["character"] == name.as_str())
                .filter_map(|c| {
                    let r = c["frames"].as_array()?;
                    Some([r.first()?.as_u64()?, r.get(1)?.as_u64()?])
                })
                .collect();
            // The stationary stretches the solver holds rigid, as it finds them on this clip: one that
            // holds a constrained instant is that instant's (the sitter's wait by the chair and its
            // sitting down are one such stretch).
            let c = &self.chars[k];
            let (spec, _) = PathSpec::from_clip(&c.skeleton, &c.clip, 0.0);
            let runs = stationary_runs(&spec, &Options::default());
            let tied: Vec<[usize; 2]> = runs
                .into_iter()
                .filter(|[a, b]| busy.iter().any(|g| (*a..=*b).contains(g)))
                .collect();
            let free: Vec<usize> = (0..self.frames(k))
                .filter(|&f| !held.iter().any(|[a, b]| (*a..=*b).contains(&(f as u64))))
                .filter(|&f| !tied.iter().any(|[a, b]| (*a..=*b).contains(&f)))
                .filter(|&f| {
                    busy.iter().all(|&g| {
                        f.abs_diff(g) > near && self.root(k, f).0.distance(self.root(k, g).0) > 0.1
                    })
                })
                .collect();
            let want = per_character.saturating_sub(soft).min(free.len());
            for i in 0..want {
                // Evenly spaced over the free frames.
                let f = free[((2 * i + 1) * free.len() / (2 * want)).min(free.len() - 1)];
                let (p, _) = self.root(k, f);
                self.constraints.push(json!({"type": "pin_position", "character": name,
                    "frame": f, "target": [round(p.x), round(p.z)], "hard": false, "weight": weight}));
            }
        }
    }
}

impl SceneBuilder {
    /// Index of the first `pin_position` constraint on character `k` (0 when it has none).
    #[must_use]
    pub fn constraint_of_pin(&self, k: usize) -> usize {
        let name = self.name(k);
        self.constraints
            .iter()
            .position(|c| c["type"] == "pin_position" && c["character"] == name.as_str())
            .unwrap_or(0)
    }

    /// Holds `k` at frame `fk` where it stands relative to `j` at frame `fj` (Eq. 1; hard, or soft with
    /// weight 30), without synchronising them.
    pub fn meet_space(&mut self, k: usize, fk: usize, j: usize, fj: usize, hard: bool) {
        let (a, b) = (self.name(k), self.name(j));
        let mut c = json!({"type": "relative_position", "character": a, "frame": fk,
            "other": b, "other_frame": fj, "hard": hard});
        if !hard {
            c["weight"] = json!(30.0);
        }
        self.constraints.push(c);
    }
}

/// The high-five scene's shape from captured data (`../shared/mocap`): the CMU `18_01`/`19_01` pair walking
/// up to each other and shaking hands, kept in its captured world frame, and a copy of the pair 4 m to
/// the side whose handshake is synchronised with the first's. At each handshake the roots are held
/// together (Eq. 1 and a synchronisation, hard) and A's right hand is put on B's (end effector over
/// seven frames); the first pair's start is pinned and is the scripted drag's handle.
pub fn high_five_from_mocap(mocap: &Path) -> Result<Scene, MotionError> {
    let dir = std::fs::canonicalize(mocap).map_err(|e| MotionError::io(mocap, e))?;
    high_five_from_mocap_as(&dir, &dir.to_string_lossy().replace('\\', "/"))
}

/// [`high_five_from_mocap`] with the clips named `PREFIX/NAME.bvh` in the scene.
fn high_five_from_mocap_as(dir: &Path, prefix: &str) -> Result<Scene, MotionError> {
    let mut b = SceneBuilder::new(dir, prefix);
    let (sa, sb) = (
        "cmu_18_01_walk_shake_hands_subjA",
        "cmu_19_01_walk_shake_hands_subjB",
    );
    let a = b.add_captured("A", &[whole(sa)], 0.0)?;
    let bb = b.add_captured("B", &[whole(sb)], 0.0)?;
    let n = b.frames(a).min(b.frames(bb));
    let gap = |f: usize| match (
        b.joint_world(a, f, "RightHand"),
        b.joint_world(bb, f, "RightHand"),
    ) {
        (Some(p), Some(q)) => p.distance(q),
        _ => f64::INFINITY,
    };
    let shake = (0..n)
        .min_by(|&i, &j| gap(i).total_cmp(&gap(j)))
        .ok_or_else(|| err("the handshake pair has no frames"))?;
    let ((pa, ha), (pb, hb)) = (b.root(a, 0), b.root(bb, 0));
    let c = b.add("C", &[whole(sa)], [pa.x + 4.0, pa.z], ha.to_degrees(), 0.3)?;
    let d = b.add("D", &[whole(sb)], [pb.x + 4.0, pb.z], hb.to_degrees(), 0.3)?;
    let handle = b.pin(a, 0, true);
    b.anchor_time(a, 0);
    b.pin(c, 0, true);
    for (x, y) in [(bb, a), (d, c)] {
        b.meet(x, shake, y, shake);
        b.face(x, shake, y, shake);
    }
    b.sync(c, shake, a, shake, 0.0);
    // The captured grip: A's wrist in B's hand frame at the handshake (the wrists are centimetres
    // apart, not coincident), which the end effector keeps.
    let (ta, tb) = (
        b.joint_transform(a, shake, "RightHand"),
        b.joint_transform(bb, shake, "RightHand"),
    );
    let grip = match (ta, tb) {
        (Some(ta), Some(tb)) => tb.inverse().transform_point3(ta.translation),
        _ => return Err(err("the handshake pair has no right hands")),
    };
    let grip = [round(grip.x), round(grip.y), round(grip.z)];
    for (x, y) in [(a, bb), (c, d)] {
        let (name, other) = (b.name(x), b.name(y));
        b.constraints.push(json!({"type": "end_effector", "character": name, "joint": "RightHand",
            "frames": [shake.saturating_sub(3), shake + 3],
            "target": {"joint": {"character": other, "joint": "RightHand", "offset": grip}}, "hard": true}));
    }
    b.script(handle, [-1.0, 0.6], 24)?;
    b.finish(
        "high five from captured data: two handshake pairs (CMU 18_01/19_01)",
        false,
    )
}

/// The relay scene's shape from captured data (`../shared/mocap`): four walkers (CMU `02_01`) crossing in
/// alternate directions, 0.44 m apart, each handing a box to the next as they pass; the box rides at each
/// carrier's right front and both hands are held on it over the whole carry by end-effector constraints
/// (the captured arms swing: refinement puts them on the box). Two standing bystanders (CMU `141_16`).
pub fn relay_from_mocap(mocap: &Path) -> Result<Scene, MotionError> {
    let dir = std::fs::canonicalize(mocap).map_err(|e| MotionError::io(mocap, e))?;
    relay_from_mocap_as(&dir, &dir.to_string_lossy().replace('\\', "/"))
}

/// [`relay_from_mocap`] with the clips named `PREFIX/NAME.bvh` in the scene.
fn relay_from_mocap_as(dir: &Path, prefix: &str) -> Result<Scene, MotionError> {
    let mut b = SceneBuilder::new(dir, prefix);
    // The captured arms swing: the box rides with the roots, and end effectors pose the arms on it.
    b.hold_by_root = true;
    let walk = "cmu_02_01_walk";
    let a = b.add("A", &[whole(walk)], [0.0, 0.0], 0.0, 0.0)?;
    let last = b.frames(a) - 1;
    let (give, take) = ((last * 7) / 10, (last * 3) / 10);
    // The box at the carrier's right front, its centre at 0.9 m.
    let size = [0.36, 0.3, 0.3];
    let box_local = [-0.22, 0.9 - 0.5 * size[1], 0.25];
    let origin = b.world(a, 0, box_local);
    let heading = b.root(a, 0).1;
    b.prop("box", "box", size, (origin, heading));
    b.pin(a, 0, true);
    b.anchor_time(a, 0);
    let handle = b.pin(a, give, true);
    let mut members = vec![a];
    let mut picked = 0.0;
    for (i, name) in ["B", "C", "D"].iter().enumerate() {
        let prev = members[i];
        let at = b.ahead(prev, give, [0.5, -0.44], 180.0);
        let t = b.time(prev, give);
        let k = b.add_at_frame(name, &[whole(walk)], take, at, t)?;
        b.meet(k, take, prev, give);
        b.face(k, take, prev, give);
        b.carry("box", &[prev], picked, t);
        picked = t;
        members.push(k);
    }
    let d = members[3];
    b.carry("box", &[d], picked, b.time(d, last));
    // Both hands on the box over each carry: box-local x is the first carrier's left.
    for (i, &k) in members.iter().enumerate() {
        let range = if i == 0 {
            [0, give]
        } else if i == 3 {
            [take, last]
        } else {
            [take, give]
        };
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        for (joint, x) in [("LeftHand", 0.2 * sign), ("RightHand", -0.2 * sign)] {
            b.constraints.push(json!({"type": "end_effector", "character": b.name(k), "joint": joint,
                "frames": range, "target": {"prop": {"prop": "box", "offset": [x, 0.5 * size[1], 0.0]}},
                "hard": true}));
        }
    }
    for (name, k, side) in [("E", members[1], 1.6), ("F", members[2], -1.6)] {
        let at = b.ahead(k, take, [0.0, side], if side > 0.0 { -90.0 } else { 90.0 });
        let w = b.add(
            name,
            &[whole("cmu_141_16_wave_hello")],
            [at.0.x, at.0.z],
            at.1.to_degrees(),
            0.0,
        )?;
        b.pin(w, 0, true);
    }
    b.script(handle, [1.0, -0.8], 24)?;
    b.finish(
        "relay from captured data: four walkers hand a box on (CMU 02_01)",
        false,
    )
}

/// The names of the demo scenes (`NAME.json`), in the order of the paper's Table 1 and then Fig. 1.
pub const SCENES: [&str; 6] = [
    "high-five",
    "chair",
    "adventure",
    "stacking",
    "relay",
    "spiral-relay",
];

/// The scenes built from real capture that the project ships (`assets/mocap`, CMU clips): the high
/// five and the relay of [`high_five_from_mocap`] and [`relay_from_mocap`].
pub const MOCAP_SCENES: [&str; 2] = ["mocap-high-five", "mocap-relay"];

/// The real-capture scenes of [`MOCAP_SCENES`] built from the captures in `mocap` (the scenes name them
/// as `../mocap/NAME.bvh`).
pub fn build_mocap(mocap: &Path) -> Result<Vec<(String, Scene)>, MotionError> {
    type Make = fn(&Path, &str) -> Result<Scene, MotionError>;
    let makers: [Make; 2] = [high_five_from_mocap_as, relay_from_mocap_as];
    MOCAP_SCENES
        .into_iter()
        .zip(makers)
        .map(|(n, f)| {
            f(mocap, "../mocap")
                .map(|s| (n.to_owned(), s))
                .map_err(|e| err(format!("scene {n}: {e}")))
        })
        .collect()
}

/// Every demo scene with its file name (`NAME.json`), built from the clips in `clips` (the scenes name
/// them as `../clips/NAME.bvh`).
pub fn build_all(clips: &Path) -> Result<Vec<(String, Scene)>, MotionError> {
    type Make = fn(&Path) -> Result<Scene, MotionError>;
    let makers: [Make; 6] = [high_five, chair, adventure, stacking, relay, spiral_relay];
    SCENES
        .into_iter()
        .zip(makers)
        .map(|(n, f)| {
            f(clips)
                .map(|s| (n.to_owned(), s))
                .map_err(|e| err(format!("scene {n}: {e}")))
        })
        .collect()
}
