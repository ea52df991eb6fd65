//! The editor's state and commands, apart from drawing (STYLE.md §9).
//!
//! [`EditorState`] is plain data over the libraries: the loaded scene, the continuous solver
//! ([`SceneEdit`]), the motion shown for every character, the playhead and the selection. The user
//! interface reads it and sends [`Command`]s; [`EditorState::apply`] is the one place that changes the
//! scene, and it records the scene's constraints before each change so that [`Command::Undo`] restores
//! them exactly. A drag is one undo step: [`Command::BeginDrag`] records, [`Command::DragTo`] moves the
//! target with the solver's cached factorisations (a few back-substitutions), [`Command::EndDrag`]
//! refines the bodies once. Errors never panic: a command that fails leaves the last good result and
//! says why in [`Status::message`].

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{DAffine3, DVec2};
use motion_core::scene::reconstruct::{SceneEdit, frame_at_time};
use motion_core::scene::{self, LoadedScene, Scene};
use motion_core::solver::constraints::{Frames, Strength, Target};
use motion_core::solver::laplacian::Options;
use motion_core::{Clip, MotionError};

mod annotate;
mod commands;
mod kinds;
mod persistence;
mod workers;

/// Why a command was refused or failed. The state is left as it was; the status bar shows the message.
#[derive(Debug)]
#[non_exhaustive]
pub enum CommandError {
    /// The command does not make sense here: a target that is not a finite point, a frame outside the
    /// clip, a constraint that does not exist, a kind with no counterpart, nothing being dragged.
    Invalid(String),
    /// The libraries refused it: the scene would not load or solve (the error names the constraint or
    /// character), or a file could not be read or written.
    Motion(MotionError),
}

impl std::fmt::Display for CommandError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Invalid(m) => f.write_str(m),
            Self::Motion(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for CommandError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Invalid(_) => None,
            Self::Motion(e) => Some(e),
        }
    }
}

impl From<MotionError> for CommandError {
    fn from(e: MotionError) -> Self {
        Self::Motion(e)
    }
}

impl From<String> for CommandError {
    fn from(m: String) -> Self {
        Self::Invalid(m)
    }
}

impl From<&str> for CommandError {
    fn from(m: &str) -> Self {
        Self::Invalid(m.to_owned())
    }
}

/// What the status bar shows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Status {
    /// Milliseconds of the last continuous solve.
    pub solve_ms: f64,
    /// Milliseconds of the last full-body refinement.
    pub refine_ms: f64,
    /// The last error, if the last command failed.
    pub message: Option<String>,
    /// Where the refined motion goes beyond what its source supports (speed, pelvis height, heading
    /// rate), from the last refinement ([`motion_core::body::range`]).
    pub warnings: Vec<String>,
}

/// One character's roots recomposed on its edited path (see `EditorState::stale_roots`).
#[derive(Clone, Debug, Default)]
struct StaleRoots {
    points: Vec<DVec2>,
    flipped: Vec<bool>,
    rotation: Vec<Option<f64>>,
    roots: Vec<DAffine3>,
}

/// A selected frame of a character.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Selection {
    /// Character index.
    pub character: usize,
    /// Frame of its motion.
    pub frame: usize,
}

/// Everything the user can do to the scene.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Pins `frame` of `character` at a ground point `(x, z)` (moves its pin, or creates a hard one).
    SetPin {
        /// Character.
        character: usize,
        /// Frame.
        frame: usize,
        /// Target `(x, z)`.
        target: [f64; 2],
    },
    /// Starts dragging the pin of `frame` of `character` (created where the frame is if missing).
    BeginDrag {
        /// Character.
        character: usize,
        /// Frame.
        frame: usize,
    },
    /// Moves the dragged pin.
    DragTo {
        /// Target `(x, z)`.
        target: [f64; 2],
    },
    /// Starts dragging the time handle of `frame` of `character` on its timeline (an absolute-time
    /// constraint, created at the frame's current time if missing).
    BeginTimeDrag {
        /// Character.
        character: usize,
        /// Frame.
        frame: usize,
    },
    /// Moves the dragged time handle to scene time `time` (seconds).
    TimeTo {
        /// Scene time.
        time: f64,
    },
    /// Starts turning the travel direction at `frame` of `character` (a direction pin, created along
    /// the current tangent if missing).
    BeginDirectionDrag {
        /// Character.
        character: usize,
        /// Frame.
        frame: usize,
    },
    /// Turns the dragged direction pin to ground direction `(x, z)` (any non-zero length).
    DirectionTo {
        /// Direction.
        direction: [f64; 2],
    },
    /// Puts `character`'s hand (`right` or left) on the opposite hand of `other` over `frames` (a
    /// handshake or a slap: an end-effector constraint to the partner's joint at the same scene time).
    HandToHand {
        /// Character.
        character: usize,
        /// First and last frame.
        frames: [usize; 2],
        /// The partner.
        other: usize,
        /// The right hand (else the left).
        right: bool,
    },
    /// Ends the drag (one undo step) and refines the bodies.
    EndDrag,
    /// Makes constraint `index` hard or soft.
    SetHard {
        /// Constraint index in the scene.
        index: usize,
        /// Hard?
        hard: bool,
    },
    /// Changes constraint `index` to its counterpart of the other kind, keeping character, frames,
    /// partner and strength: a position pin becomes a direction pin (the path's current direction
    /// there) and back (its current position); a relative position becomes a relative direction and back
    /// (both keeping the current relation); a synchronisation becomes an absolute time (the frame's current
    /// time) and back (synchronised with the character's first partner at the same scene time).
    ToggleType {
        /// Constraint index.
        index: usize,
    },
    /// Sets the weight of soft constraint `index`.
    SetWeight {
        /// Constraint index.
        index: usize,
        /// Weight (> 0).
        weight: f64,
    },
    /// Moves instant constraint `index` to another frame of its character.
    SetFrame {
        /// Constraint index.
        index: usize,
        /// The new frame.
        frame: usize,
    },
    /// Marks a moment of contact on the clip that `character` plays at `frame` (Section 6): the named
    /// joints' positions in its root's ground frame as they are now (after refinement, so end effectors
    /// pose the hands first), the prop's base if `prop` is given, where `partner`'s root stands if given;
    /// written to `CLIP.events.json` beside the clip file, replacing an event of the same name.
    Annotate {
        /// Character.
        character: usize,
        /// Its frame.
        frame: usize,
        /// Event name.
        name: String,
        /// What happens.
        kind: motion_core::scene::annotation::EventKind,
        /// Joints in contact (`LeftHand`, …); both hands when empty.
        joints: Vec<String>,
        /// Prop index, if a prop is involved.
        prop: Option<usize>,
        /// Partner character, if one is involved.
        partner: Option<usize>,
    },
    /// Turns the annotated event `event` of `character`'s clip into constraints: with `partner` and its
    /// clip's event `partner_event`, the annotated relation of the roots (hard relative position and
    /// direction) and a hard synchronisation, plus the joints both events name put together (end
    /// effectors); with `prop`, the annotated joints put on the prop (end effectors).
    UseAnnotation {
        /// Character.
        character: usize,
        /// Its clip's event.
        event: String,
        /// Partner character and its clip's event.
        partner: Option<(usize, String)>,
        /// Prop index.
        prop: Option<usize>,
    },
    /// Copies characters with the constraints among them (pins moved with them) and places the copy
    /// `offset` metres away on the ground; names get a suffix.
    Duplicate {
        /// The characters to copy.
        characters: Vec<usize>,
        /// Ground offset `(x, z)` of the copy.
        offset: [f64; 2],
    },
    /// Moves characters rigidly on the ground (the move gizmo): turned by `turn_deg` about `about`,
    /// then moved by `offset`, with their placements, the absolute targets of their constraints (pins,
    /// directions, world end-effector targets) and the props only they carry; constraints to
    /// characters outside the group stay, so partners follow or pull back as the solver decides.
    Move {
        /// The characters moved.
        characters: Vec<usize>,
        /// Ground offset `(x, z)`, metres.
        offset: [f64; 2],
        /// Turn about +Y, degrees (counter-clockwise seen from above, as placements' headings).
        turn_deg: f64,
        /// The ground point `(x, z)` turned about.
        about: [f64; 2],
    },
    /// Deletes constraint `index`.
    Delete {
        /// Constraint index.
        index: usize,
    },
    /// Holds `frame` of `character` where it now stands relative to frame `other_frame` of `other`
    /// (a hard relative-position constraint, Eq. 1), and at the same moment (a synchronisation).
    Link {
        /// The constrained character.
        character: usize,
        /// Its frame.
        frame: usize,
        /// The partner.
        other: usize,
        /// The partner's frame.
        other_frame: usize,
    },
    /// Adds a character playing a BVH or glTF/GLB clip file, its first frame placed at `position`
    /// facing +Z.
    Import {
        /// The clip file.
        path: PathBuf,
        /// Ground position `(x, z)`.
        position: [f64; 2],
    },
    /// Keeps frames `frames` of `character` where they stand relative to `other`'s frames from
    /// `other_frame` on (a variational relative-position constraint, soft, weight `weight`), and in step
    /// with them (a synchronisation at the first frame).
    LinkRange {
        /// The constrained character.
        character: usize,
        /// First and last frame.
        frames: [usize; 2],
        /// The partner.
        other: usize,
        /// The partner's first frame.
        other_frame: usize,
        /// Weight of the soft samples (the two ends are hard).
        weight: f64,
    },
    /// Puts `character`'s hands on prop `prop` over `frames` (two end-effector constraints, one per hand,
    /// on the prop's left and right faces).
    HandsOn {
        /// Character.
        character: usize,
        /// First and last frame.
        frames: [usize; 2],
        /// Prop name.
        prop: String,
    },
    /// Undoes the last change.
    Undo,
    /// Redoes the last undone change.
    Redo,
    /// Selects a frame (or nothing).
    Select(Option<Selection>),
    /// Moves the playhead (seconds on the scene clock).
    Seek(f64),
    /// Plays or pauses.
    Play(bool),
}

#[derive(Clone, Debug)]
struct Drag {
    scene_index: usize,
    before: Snapshot,
}

/// What an undo step restores: the constraints and the characters' segments (discrete editing changes
/// those).
#[derive(Clone, Debug, PartialEq)]
struct Snapshot {
    constraints: Vec<scene::Constraint>,
    characters: Vec<scene::CharacterSpec>,
    props: Vec<scene::PropSpec>,
}

/// What discrete editing on the worker hands back: the changed scene, its solver and refined clips.
struct DiscreteResult {
    scene: LoadedScene,
    edit: SceneEdit,
    clips: Vec<Clip>,
    changes: usize,
}

/// The editor's state (no egui types).
#[allow(clippy::struct_excessive_bools)] // independent switches: playing, looping, discrete editing
pub struct EditorState {
    /// The scene file, if the scene came from one.
    pub path: Option<PathBuf>,
    /// The text as opened: saved back unchanged when the constraints are as they were.
    original_text: Option<String>,
    original: Snapshot,
    original_discrete: scene::DiscreteSettings,
    /// The scene and its clips.
    pub scene: LoadedScene,
    edit: SceneEdit,
    /// Per character, the motion shown (along its edited path; refined after each change), own frames.
    pub clips: Vec<Clip>,
    /// Playhead, seconds on the scene clock.
    pub playhead: f64,
    /// Playing?
    pub playing: bool,
    /// Loop at the end?
    pub looping: bool,
    /// Playback speed.
    pub speed: f64,
    /// Selected frame.
    pub selection: Option<Selection>,
    /// The other end of a selected frame range on the selected character, if any.
    pub selection_end: Option<usize>,
    undo: Vec<Snapshot>,
    redo: Vec<Snapshot>,
    drag: Option<Drag>,
    /// Discrete editing (steps inserted and removed, [`motion_graph`]) after each drag; starts as the
    /// scene's `discrete.enabled`.
    pub discrete: bool,
    /// During a drag the shown clips' roots lag the edited paths (see [`EditorState::pose_at`]).
    roots_stale: bool,
    background: bool,
    generation: u64,
    #[allow(clippy::type_complexity)]
    pending: Option<std::sync::mpsc::Receiver<(u64, Result<Vec<Clip>, String>, f64)>>,
    /// Discrete editing running on a worker after a drag's release.
    #[allow(clippy::type_complexity)]
    pending_discrete:
        Option<std::sync::mpsc::Receiver<(u64, Result<Option<DiscreteResult>, String>, f64)>>,
    /// Timings and the last error.
    pub status: Status,
    /// Playback's range on the scene clock, seconds (`None`: the whole scene).
    pub play_range: Option<[f64; 2]>,
    /// While the shown clips' roots lag the edited paths (mid-drag, or until a refinement reports):
    /// each character's root transforms recomposed on its edited path, with the path output they
    /// came from, so that drawing, picking and props recompose a path once per change, not per call.
    stale_roots: Vec<StaleRoots>,
    /// Counts the commands that may have changed the constraints (see [`EditorState::revision`]).
    revision: u64,
    /// Every character's frame times when the props' attachment times were last set from them
    /// (`None`: set them from the next solve as they are, after a load, an undo or a discrete change,
    /// which bring their own).
    attachment_clock: Option<Vec<Vec<f64>>>,
}

impl std::fmt::Debug for EditorState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EditorState")
            .field("path", &self.path)
            .field("characters", &self.scene.characters.len())
            .field("constraints", &self.scene.scene.constraints.len())
            .field("playhead", &self.playhead)
            .finish_non_exhaustive()
    }
}

/// The folder recovery files go to: `TROUPE_RECOVERY_DIR` when set, else the user's cache folder
/// (`$XDG_CACHE_HOME/troupe/recovery`, `~/.cache/troupe/recovery`), or `troupe-recovery` in the
/// system's temporary folder.
#[must_use]
pub fn recovery_dir() -> PathBuf {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(d) = var("TROUPE_RECOVERY_DIR") {
        return d;
    }
    if let Some(d) = var("XDG_CACHE_HOME") {
        return d.join("troupe").join("recovery");
    }
    if let Some(h) = var("HOME") {
        return h.join(".cache").join("troupe").join("recovery");
    }
    std::env::temp_dir().join("troupe-recovery")
}

fn file_name(path: Option<&Path>) -> String {
    path.map_or_else(|| "scene".to_owned(), |p| p.display().to_string())
}

impl EditorState {
    /// Opens a scene file.
    pub fn open(path: &Path) -> Result<Self, MotionError> {
        let text = std::fs::read_to_string(path).map_err(|e| MotionError::io(path, e))?;
        let loaded = Scene::load(path)?;
        Self::new(loaded, Some(path.to_path_buf()), Some(text))
    }

    /// An editor over a loaded scene.
    pub fn new(
        scene: LoadedScene,
        path: Option<PathBuf>,
        original_text: Option<String>,
    ) -> Result<Self, MotionError> {
        let file = file_name(path.as_deref());
        let start = Instant::now();
        let edit = SceneEdit::new(&scene, Options::default(), &file)?;
        let solve_ms = start.elapsed().as_secs_f64() * 1e3;
        let mut state = Self {
            path,
            original_text,
            original: Snapshot {
                constraints: scene.scene.constraints.clone(),
                characters: scene.scene.characters.clone(),
                props: scene.scene.props.clone(),
            },
            original_discrete: scene.scene.discrete.clone(),
            discrete: scene.scene.discrete.enabled,
            roots_stale: false,
            background: false,
            generation: 0,
            pending: None,
            pending_discrete: None,
            clips: Vec::new(),
            scene,
            edit,
            playhead: 0.0,
            playing: false,
            looping: true,
            speed: 1.0,
            selection: None,
            selection_end: None,
            undo: Vec::new(),
            redo: Vec::new(),
            drag: None,
            status: Status {
                solve_ms,
                ..Status::default()
            },
            attachment_clock: None,
            play_range: None,
            stale_roots: Vec::new(),
            revision: 0,
        };
        state.refine();
        Ok(state)
    }

    fn file(&self) -> String {
        file_name(self.path.as_deref())
    }

    /// Applies a command; on error the scene is as before and the reason is in [`Status::message`].
    pub fn apply(&mut self, command: Command) -> Result<(), CommandError> {
        // What the outliner shows of the constraints changes with every command but these.
        if !matches!(
            command,
            Command::Seek(_)
                | Command::Select(_)
                | Command::Play(_)
                | Command::DragTo { .. }
                | Command::TimeTo { .. }
                | Command::DirectionTo { .. }
        ) {
            self.revision += 1;
        }
        let result = self.apply_inner(command);
        self.status.message = result.as_ref().err().map(ToString::to_string);
        self.refresh_stale_roots();
        result
    }

    /// A number that changes whenever the constraints may have (every command but seeking, selecting,
    /// playing and the steps of a drag; a discrete result arriving), for views that cache what they
    /// show of them.
    #[must_use]
    pub fn revision(&self) -> u64 {
        self.revision
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            constraints: self.scene.scene.constraints.clone(),
            characters: self.scene.scene.characters.clone(),
            props: self.scene.scene.props.clone(),
        }
    }

    /// Puts a snapshot back: a constraint change rebuilds the solver, a segment change reloads the scene.
    fn restore(&mut self, s: Snapshot) -> Result<(), CommandError> {
        // The snapshot's attachment times belong to its timing.
        self.attachment_clock = None;
        if s.characters == self.scene.scene.characters && s.props == self.scene.scene.props {
            let previous = std::mem::replace(&mut self.scene.scene.constraints, s.constraints);
            return self.rebuild(previous);
        }
        let mut spec = self.scene.scene.clone();
        spec.constraints = s.constraints;
        spec.characters = s.characters;
        spec.props = s.props;
        let loaded = spec
            .resolve(&self.scene.base_dir, &self.file())
            .map_err(CommandError::from)?;
        let edit = SceneEdit::new(&loaded, Options::default(), &self.file())
            .map_err(CommandError::from)?;
        self.scene = loaded;
        self.edit = edit;
        self.refine();
        Ok(())
    }

    fn change(&mut self, f: impl FnOnce(&mut Vec<scene::Constraint>)) -> Result<(), CommandError> {
        let before = self.snapshot();
        f(&mut self.scene.scene.constraints);
        if self.scene.scene.constraints == before.constraints {
            return Ok(());
        }
        self.rebuild(before.constraints.clone())?;
        self.undo.push(before);
        self.redo.clear();
        Ok(())
    }

    fn pin_index(&self, character: usize, frame: usize) -> Option<usize> {
        let name = &self.scene.characters[character].name;
        self.scene.scene.constraints.iter().position(|c| {
            matches!(c, scene::Constraint::PinPosition { character: ch, frames: Frames::Instant { frame: f }, .. }
                if ch == name && *f == frame)
        })
    }

    fn check_frame(&self, character: usize, frame: usize) -> Result<(), CommandError> {
        let n = self
            .scene
            .characters
            .get(character)
            .map(|c| c.clip.frame_count())
            .ok_or_else(|| format!("no character {character}"))?;
        if frame < n {
            Ok(())
        } else {
            Err(CommandError::Invalid(format!(
                "frame {frame} is outside 0..{n}"
            )))
        }
    }

    fn constraint_exists(&self, index: usize) -> Result<(), CommandError> {
        if index < self.scene.scene.constraints.len() {
            Ok(())
        } else {
            Err(CommandError::Invalid(format!("no constraint {index}")))
        }
    }

    fn solver_index(&self, scene_index: usize) -> Result<usize, CommandError> {
        self.edit
            .paths
            .solver_index(scene_index)
            .ok_or_else(|| format!("constraint {scene_index} is not a path constraint").into())
    }

    /// Whether there is something to undo / redo.
    #[must_use]
    pub fn can_undo(&self) -> (bool, bool) {
        (!self.undo.is_empty(), !self.redo.is_empty())
    }

    /// Advances the playhead by `dt` seconds of wall time when playing.
    pub fn tick(&mut self, dt: f64) {
        if !self.playing || !dt.is_finite() {
            return;
        }
        let [start, end] = self.play_span();
        if self.playhead < start || self.playhead > end {
            self.playhead = start;
        }
        self.playhead += dt * self.speed;
        if self.playhead > end {
            let length = end - start;
            if self.looping && length > 0.0 {
                self.playhead = start + (self.playhead - start) % length;
            } else {
                self.playhead = end;
                self.playing = false;
            }
        }
    }

    /// The span playback runs over: the play range when one is set (clamped to the scene), else the
    /// whole scene.
    #[must_use]
    pub fn play_span(&self) -> [f64; 2] {
        let end = self.end_time();
        match self.play_range {
            Some([a, b]) if a.is_finite() && b.is_finite() && b > a => {
                [a.clamp(0.0, end), b.clamp(0.0, end)]
            }
            _ => [0.0, end],
        }
    }

    /// The scene's end on its clock (the latest character's last frame), seconds.
    #[must_use]
    pub fn end_time(&self) -> f64 {
        self.edit.end_time()
    }

    /// Original ground path of character `k`.
    #[must_use]
    pub fn original_points(&self, k: usize) -> &[DVec2] {
        &self.edit.paths.specs[k].points
    }

    /// Edited ground path of character `k`.
    #[must_use]
    pub fn edited_points(&self, k: usize) -> &[DVec2] {
        &self.edit.editor.result().paths[k].points
    }

    /// Scene-clock times of character `k`'s frames.
    #[must_use]
    pub fn times(&self, k: usize) -> &[f64] {
        &self.edit.editor.result().paths[k].times
    }

    /// Fractional frame of character `k` at scene time `t`.
    #[must_use]
    pub fn frame_at(&self, k: usize, t: f64) -> f64 {
        frame_at_time(self.times(k), t)
    }

    /// World positions of character `k`'s hands (the wrist joints of its arm chains) at scene time `t`:
    /// the root from [`EditorState::root_at`] and the arm's forward kinematics below it, interpolated
    /// between frames. `None` when no arms are found.
    #[must_use]
    pub fn hands_at(&self, k: usize, t: f64) -> Option<[glam::DVec3; 2]> {
        let skeleton = &self.scene.characters.get(k)?.skeleton;
        let [l, r] = motion_core::body::ik::arm_chains(skeleton)?;
        let clip = self.clips.get(k)?;
        let n = clip.frame_count();
        if n == 0 {
            return None;
        }
        let u = self.frame_at(k, t).clamp(0.0, (n - 1) as f64);
        let f0 = (u.floor() as usize).min(n - 1);
        let f1 = (f0 + 1).min(n - 1);
        let s = u - f0 as f64;
        // Position of joint `j` in its root's frame: the locals below the root, composed.
        let in_root = |f: usize, j: usize| {
            let mut m = DAffine3::IDENTITY;
            let mut x = j;
            while let Some(p) = skeleton.parents()[x] {
                m = clip.local(f, x) * m;
                x = p;
            }
            m.translation
        };
        let root = self.root_at(k, t);
        Some([l.end, r.end].map(|j| root.transform_point3(in_root(f0, j).lerp(in_root(f1, j), s))))
    }

    /// World transform of character `k`'s root (joint 0) at scene time `t`: what props follow, without
    /// the forward kinematics of the other joints.
    #[must_use]
    pub fn root_at(&self, k: usize, t: f64) -> DAffine3 {
        let clip = &self.clips[k];
        let n = clip.frame_count();
        if n == 0 {
            return DAffine3::IDENTITY;
        }
        let u = self.frame_at(k, t).clamp(0.0, (n - 1) as f64);
        let f0 = (u.floor() as usize).min(n - 1);
        let f1 = (f0 + 1).min(n - 1);
        let s = u - f0 as f64;
        let (a, b) = if self.roots_stale {
            let roots = self.edited_roots(k);
            (roots[f0], roots[f1])
        } else {
            (clip.local(f0, 0), clip.local(f1, 0))
        };
        DAffine3::from_rotation_translation(
            motion_core::body::clip::slerp_short(
                motion_core::body::ik::rotation_of(&a),
                motion_core::body::ik::rotation_of(&b),
                s,
            ),
            a.translation.lerp(b.translation, s),
        )
    }

    /// World transform of every joint of character `k` at scene time `t` (between frames, rotations
    /// slerped and positions interpolated).
    #[must_use]
    pub fn pose_at(&self, k: usize, t: f64) -> Vec<DAffine3> {
        let skeleton = &self.scene.characters[k].skeleton;
        let u = self.frame_at(k, t);
        if !self.roots_stale {
            return pose_at(skeleton, &self.clips[k], u);
        }
        // Mid-drag: the two frames around `u` with their roots recomposed on the edited path.
        let clip = &self.clips[k];
        let n = clip.frame_count();
        let f0 = (u.max(0.0).floor() as usize).min(n.saturating_sub(1));
        let f1 = (f0 + 1).min(n.saturating_sub(1));
        let roots = self.edited_roots(k);
        let Ok(two) = clip.trimmed(f0..f1 + 1) else {
            return pose_at(skeleton, clip, u);
        };
        let two = motion_core::scene::reconstruct::with_roots(&two, &roots[f0..=f1]);
        pose_at(skeleton, &two, u - f0 as f64)
    }

    /// Whether the constraints or segments differ from the file as opened.
    #[must_use]
    pub fn is_modified(&self) -> bool {
        self.snapshot() != self.original || self.scene.scene.discrete != self.original_discrete
    }
}

fn strength_mut(c: &mut scene::Constraint) -> &mut Strength {
    match c {
        scene::Constraint::PinPosition { strength, .. }
        | scene::Constraint::PinDirection { strength, .. }
        | scene::Constraint::RelativePosition { strength, .. }
        | scene::Constraint::RelativeDirection { strength, .. }
        | scene::Constraint::PropRelative { strength, .. }
        | scene::Constraint::EndEffector { strength, .. }
        | scene::Constraint::AbsoluteTime { strength, .. }
        | scene::Constraint::Duration { strength, .. }
        | scene::Constraint::Sync { strength, .. } => strength,
    }
}

/// World transforms of every joint at fractional frame `u` of a clip (in `motion-core`).
pub use motion_core::body::clip::pose_at;

#[cfg(test)]
mod tests;
