//! From a scene to path-editing problems, and from edited paths and time warps back to full-body motion.
//!
//! [`ScenePaths::new`] extracts every character's motion path ([`crate::body::path`]), detects its planted
//! frames ([`crate::body::contact`]) and converts the scene's constraints (named characters) into solver
//! constraints (path indices). [`ScenePaths::edited_clip`] rebuilds a character's motion along its edited
//! path at its own frames; [`sample_on_clock`] then plays it through its time warp on the common
//! reference clock, which is what the editor shows and the exporters write.

use glam::{DAffine3, DVec2};

use crate::body::clip::{Clip, slerp_short};
use crate::body::contact::ContactOptions;
use crate::body::path::RootPath;
use crate::error::MotionError;
use crate::scene::props::TIME_ROUND_OFF;
use crate::scene::{self, LoadedScene};
use crate::solver::constraints::Constraint;
use crate::solver::edit::EditedPath;
use crate::solver::laplacian::PathSpec;

/// Every character's path, as the solver needs them.
#[derive(Clone, Debug)]
pub struct ScenePaths {
    /// Root-path decomposition per character.
    pub root_paths: Vec<RootPath>,
    /// Solver input per character.
    pub specs: Vec<PathSpec>,
    /// Solver constraints.
    pub constraints: Vec<Constraint>,
    /// For each solver constraint, the index of the scene constraint it came from.
    pub scene_index: Vec<usize>,
}

impl ScenePaths {
    /// A solver error `e` about these paths as an error of the scene file `file`: constraints by their
    /// JSON path (`constraints[3]`) and description, characters by theirs.
    #[must_use]
    pub fn error(
        &self,
        scene: &LoadedScene,
        e: &crate::solver::laplacian::EditError,
        file: &str,
    ) -> MotionError {
        crate::solver::solve_format::edit_error(
            e,
            file,
            |i| {
                format!(
                    "constraints[{}]",
                    self.scene_index.get(i).copied().unwrap_or(i)
                )
            },
            |k| format!("characters[{k}]"),
            |i| {
                self.scene_index
                    .get(i)
                    .and_then(|&s| scene.scene.constraints.get(s))
                    .map_or_else(
                        String::new,
                        crate::solver::solve_format::describe_constraint,
                    )
            },
        )
    }

    /// The solver constraint that scene constraint `scene` became (`None` when it is not a path or time
    /// constraint, e.g. an end effector, which full-body refinement handles).
    #[must_use]
    pub fn solver_index(&self, scene: usize) -> Option<usize> {
        self.scene_index.iter().position(|&s| s == scene)
    }

    /// Builds the paths and constraints of `scene` (end-effector constraints are left to full-body
    /// refinement and do not appear here).
    pub fn new(scene: &LoadedScene, file: &str) -> Result<Self, MotionError> {
        let mut root_paths = Vec::new();
        let mut specs = Vec::new();
        for (c, spec) in scene.characters.iter().zip(&scene.scene.characters) {
            let (path, rp) = PathSpec::from_clip(&c.skeleton, &c.clip, spec.time_offset);
            specs.push(path);
            root_paths.push(rp);
        }
        let index = |name: &str| {
            scene
                .character_index(name)
                .ok_or_else(|| MotionError::invalid(format!("unknown character \"{name}\"")))
        };
        let mut constraints = Vec::new();
        let mut scene_index = Vec::new();
        for (i, c) in scene.scene.constraints.iter().enumerate() {
            let converted = match c {
                scene::Constraint::PropRelative {
                    character,
                    frames,
                    prop,
                    offset,
                    strength,
                } => {
                    let k = index(character)?;
                    let Some(spec) = scene.scene.props.iter().find(|p| p.name == *prop) else {
                        return Err(MotionError::invalid(format!("unknown prop \"{prop}\"")));
                    };
                    let (f0, f1) = frames.bounds();
                    let t0 = scene.scene.characters[k].time_offset
                        + f0 as f64 * scene.characters[k].clip.frame_time();
                    let t1 = scene.scene.characters[k].time_offset
                        + f1 as f64 * scene.characters[k].clip.frame_time();
                    // Carried for more than a microsecond inside the constrained frames: a pick-up or
                    // put-down on the frame itself leaves the prop resting there (the times are solver
                    // output and the frame times a clip's rounded rate, both a few 1e-9 s off).
                    if let Some(a) = spec.attachments.iter().find(|a| {
                        a.pick_up + TIME_ROUND_OFF < t1 && t0 < a.put_down - TIME_ROUND_OFF
                    }) {
                        return Err(MotionError::Json {
                            file: file.to_owned(),
                            path: format!("constraints[{i}]"),
                            message: format!(
                                "prop \"{prop}\" is carried from {:.2} s to {:.2} s: constrain the character to its carrier instead",
                                a.pick_up, a.put_down
                            ),
                        });
                    }
                    let pose = crate::scene::props::rest_pose(spec);
                    let here = DVec2::new(pose.translation.x, pose.translation.z);
                    let f = pose.transform_vector3(glam::DVec3::Z);
                    let fwd = DVec2::new(f.x, f.z).normalize_or(DVec2::Y);
                    let left = crate::solver::laplacian::rot_left(fwd);
                    let target = match offset {
                        Some(o) => here + fwd * o.x + left * o.y,
                        // Keep the original relation: where the root was relative to where the prop was
                        // placed (a constant, since the prop rests).
                        None => root_paths[k].points[f0],
                    };
                    Constraint::PinPosition {
                        character: k,
                        frames: frames.clone(),
                        target,
                        strength: strength.clone(),
                    }
                }
                scene::Constraint::EndEffector { .. } => continue,
                other => other.map_characters(|name| index(name))?,
            };
            constraints.push(converted);
            scene_index.push(i);
        }
        Ok(Self {
            root_paths,
            specs,
            constraints,
            scene_index,
        })
    }

    /// Character `k`'s motion along its edited path, at its own (unwarped) frames.
    #[must_use]
    pub fn edited_clip(&self, k: usize, clip: &Clip, edited: &EditedPath) -> Clip {
        edited.apply_to(&self.root_paths[k], clip)
    }
}

/// A copy of `clip` whose root (joint 0) follows `roots`.
#[must_use]
pub fn with_roots(clip: &Clip, roots: &[DAffine3]) -> Clip {
    let mut out = clip.clone();
    for (f, w) in roots.iter().enumerate().take(out.frame_count()) {
        let (_, r, t) = w.to_scale_rotation_translation();
        out.translations_mut(f)[0] = t;
        out.rotations_mut(f)[0] = r.normalize();
    }
    out.make_rotations_continuous();
    out
}

/// Plays `clip`, whose frame `i` happens at `times[i]` (increasing), on a uniform clock: frames at
/// `start + m · frame_time` for every such instant within `[times[0], times[last]]`.
///
/// Between two frames, translations are interpolated linearly and rotations by slerp.
pub fn sample_on_clock(
    clip: &Clip,
    times: &[f64],
    start: f64,
    frame_time: f64,
) -> Result<Clip, MotionError> {
    let n = clip.frame_count();
    if times.is_empty() || !(frame_time.is_finite() && frame_time > 0.0) {
        return Err(MotionError::invalid(
            "no times, or a frame time that is not positive",
        ));
    }
    let first = ((times[0] - start) / frame_time - 1e-9).ceil() as i64;
    let last = ((times[times.len() - 1] - start) / frame_time + 1e-9).floor() as i64;
    if times.len() != n {
        return Err(MotionError::invalid(format!(
            "{} times for {n} frames",
            times.len()
        )));
    }
    sample_frames(clip, times, start, frame_time, first..last.max(first) + 1)
}

/// Clock frames `m` in `range` (at `start + m · frame_time`) of `clip` played through `times`; instants
/// before the first or after the last frame hold that frame's pose.
pub fn sample_frames(
    clip: &Clip,
    times: &[f64],
    start: f64,
    frame_time: f64,
    range: std::ops::Range<i64>,
) -> Result<Clip, MotionError> {
    let n = clip.frame_count();
    if times.len() != n || n == 0 {
        return Err(MotionError::invalid(format!(
            "{} times for {n} frames",
            times.len()
        )));
    }
    if !(frame_time.is_finite() && frame_time > 0.0)
        || times
            .windows(2)
            .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(MotionError::invalid(
            "times must increase and the frame time must be positive",
        ));
    }
    let (first, last) = (range.start, range.end - 1);
    let j = clip.joint_count();
    let count = (last - first + 1).max(1) as usize;
    let mut translations = Vec::with_capacity(count * j);
    let mut rotations = Vec::with_capacity(count * j);
    let mut k = 0usize;
    for m in first..=last.max(first) {
        let tau = (start + m as f64 * frame_time).clamp(times[0], times[n - 1]);
        while k + 2 < n && times[k + 1] < tau {
            k += 1;
        }
        let (a, b) = if n == 1 { (0, 0) } else { (k, k + 1) };
        let s = if a == b {
            0.0
        } else {
            ((tau - times[a]) / (times[b] - times[a])).clamp(0.0, 1.0)
        };
        let (ta, tb) = (clip.translations(a), clip.translations(b));
        let (ra, rb) = (clip.rotations(a), clip.rotations(b));
        for i in 0..j {
            translations.push(ta[i].lerp(tb[i], s));
            rotations.push(slerp_short(ra[i], rb[i], s));
        }
    }
    Clip::new(frame_time, j, translations, rotations, None)
}

/// A scene with its continuous edit solved: paths, editor (for further drags) and results.
#[derive(Debug)]
pub struct SceneEdit {
    /// Paths and converted constraints.
    pub paths: ScenePaths,
    /// The editor holding factorisations, for drags.
    pub editor: crate::solver::edit::PathEditor,
}

/// Per-character figures of an edit, as `troupe edit` reports them.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CharacterReport {
    /// Name.
    pub name: String,
    /// Frames written for the character: every file of the edit holds this many, on the output clock
    /// ([`EditReport::clock`]).
    pub frames: usize,
    /// Frames of the character's own (edited) motion, before it is played on the output clock.
    pub motion_frames: usize,
    /// Path length before and after, metres.
    pub path_length_m: [f64; 2],
    /// Time of the first and last frame after the warp, seconds.
    pub time_span_s: [f64; 2],
    /// Smallest and largest time step after the warp, as multiples of the original step.
    pub time_step_ratio: [f64; 2],
    /// Frames treated as rigid (stationary).
    pub rigid_frames: usize,
    /// Frames flagged for tangent flipping.
    pub flipped_frames: usize,
    /// Full-body refinement: foot sliding before and after, contact errors, smoothness.
    pub refinement: crate::body::refine::RefineReport,
    /// End-effector constraints on this character and how well they were met.
    pub effectors: Vec<crate::body::refine::EffectorReport>,
}

/// The common clock every written file of an edit plays on: frame `m` of a file is at scene time
/// `start_s + m · frame_time_s`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct OutputClock {
    /// Scene time of frame 0: 0, or earlier (a whole number of frames) when a character starts before 0
    /// (a negative time offset), so that no character loses frames.
    pub start_s: f64,
    /// Seconds per frame (the scene's frame rate).
    pub frame_time_s: f64,
    /// Frames in every file: enough to reach the last warped frame of any character.
    pub frames: usize,
}

/// The frames end-effector goals are set on.
#[derive(Clone, Copy)]
enum GoalFrames<'a> {
    /// Each character's own frames, at the times the warp gives them.
    Own,
    /// The output clock's frames, at these scene times (every character's file).
    Clock(&'a [f64]),
}

/// The whole report of `troupe edit`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct EditReport {
    /// The clock the written files play on.
    pub clock: OutputClock,
    /// Per character.
    pub characters: Vec<CharacterReport>,
    /// Spatial and temporal residuals and energies.
    pub solution: crate::solver::solve_format::Solution,
    /// Scene constraints that the continuous core does not handle (end effectors go to full-body
    /// refinement), by index.
    pub deferred_constraints: Vec<usize>,
    /// Things that look wrong but do not stop the edit (a prop carried with no hand on it, say).
    pub warnings: Vec<String>,
}

impl SceneEdit {
    /// Converts and solves `scene`'s path and time constraints. Errors name the scene constraint.
    pub fn new(
        scene: &LoadedScene,
        options: crate::solver::laplacian::Options,
        file: &str,
    ) -> Result<Self, MotionError> {
        let paths = ScenePaths::new(scene, file)?;
        let editor = crate::solver::edit::PathEditor::new(
            paths.specs.clone(),
            paths.constraints.clone(),
            options,
        )
        .map_err(|e| paths.error(scene, &e, file))?;
        Ok(Self { paths, editor })
    }

    /// Character `k` along its edited path, at its own frames, fully refined. This refines every
    /// character (end-effector targets may be other characters' joints); for all characters at once use
    /// [`SceneEdit::full_clips`] or [`SceneEdit::outputs`], which do that work once.
    #[must_use]
    pub fn character_clip(&self, scene: &LoadedScene, k: usize) -> Clip {
        let (mut clips, _, _) = self.full_clips(scene);
        clips.swap_remove(k)
    }

    /// Character `k` along its edited path at its own frames, before full-body refinement.
    #[must_use]
    pub fn path_edited_clip(&self, scene: &LoadedScene, k: usize) -> Clip {
        self.paths
            .edited_clip(k, &scene.characters[k].clip, &self.editor.result().paths[k])
    }

    /// Character `k` along its edited path with its feet kept planted ([`crate::body::refine`]), and what the
    /// refinement measured.
    #[must_use]
    pub fn refined_clip(
        &self,
        scene: &LoadedScene,
        k: usize,
    ) -> (Clip, crate::body::refine::RefineReport) {
        let c = &scene.characters[k];
        let edited = self.path_edited_clip(scene, k);
        let timing = crate::body::refine::FrameTiming {
            times: self
                .editor
                .result()
                .paths
                .get(k)
                .map(|p| p.times.as_slice()),
            joins: &c.joins,
        };
        crate::body::refine::refine_feet_timed(
            &c.skeleton,
            &c.clip,
            &edited,
            &ContactOptions::default(),
            timing,
        )
    }

    /// End of the scene on the reference clock: the latest warped frame of any character.
    #[must_use]
    pub fn end_time(&self) -> f64 {
        self.editor
            .result()
            .paths
            .iter()
            .filter_map(|p| p.times.last().copied())
            .fold(0.0, f64::max)
    }

    /// Character `k` on the output clock ([`SceneEdit::output_clock`]) at the scene rate, holding its
    /// first pose before it starts and its last pose after it ends.
    pub fn character_on_clock(&self, scene: &LoadedScene, k: usize) -> Result<Clip, MotionError> {
        self.on_clock(scene, k, &self.character_clip(scene, k))
    }

    /// Every character on the reference clock (refined), and the report, each refinement done once.
    /// End effectors are met again on the clock's frames and reported as the written frames have them
    /// (`effectors_on_clock`).
    pub fn outputs(&self, scene: &LoadedScene) -> Result<(Vec<Clip>, EditReport), MotionError> {
        let (refined, feet, _) = self.full_clips(scene);
        let mut clips = Vec::with_capacity(refined.len());
        for (k, clip) in refined.iter().enumerate() {
            clips.push(self.on_clock(scene, k, clip)?);
        }
        let clock = self.output_clock(scene);
        let effectors = self.effectors_on_clock(scene, &mut clips, &clock);
        Ok((clips, self.report_with(scene, &refined, feet, effectors)))
    }

    /// Every character fully refined at its own frames: feet first (all characters), then end effectors
    /// (whose targets may be other characters' joints, taken from their foot-refined motion at the same
    /// scene time). Returns the clips and the reports.
    #[must_use]
    pub fn full_clips(
        &self,
        scene: &LoadedScene,
    ) -> (
        Vec<Clip>,
        Vec<crate::body::refine::RefineReport>,
        Vec<Vec<crate::body::refine::EffectorReport>>,
    ) {
        let (feet_clips, feet): (Vec<Clip>, Vec<crate::body::refine::RefineReport>) =
            (0..scene.characters.len())
                .map(|k| self.refined_clip(scene, k))
                .unzip();
        let mut clips = Vec::with_capacity(feet_clips.len());
        let mut effectors = Vec::with_capacity(feet_clips.len());
        for k in 0..feet_clips.len() {
            let goals = self.effector_goals(scene, k, &feet_clips, GoalFrames::Own);
            let (clip, reports) = crate::body::refine::refine_effectors(
                &scene.characters[k].skeleton,
                &feet_clips[k],
                &goals,
            );
            clips.push(clip);
            effectors.push(reports);
        }
        (clips, feet, effectors)
    }

    /// Where the refined motions `clips` (each character's own frames, as [`SceneEdit::full_clips`]
    /// returns them) go beyond what their source motions support: pelvis speed, pelvis height and
    /// heading rate, measured at the times the frames play ([`crate::body::range`]).
    #[must_use]
    pub fn range_warnings(&self, scene: &LoadedScene, clips: &[Clip]) -> Vec<String> {
        let paths = &self.editor.result().paths;
        let mut out = Vec::new();
        for (k, (c, clip)) in scene.characters.iter().zip(clips).enumerate() {
            let times = paths.get(k).map(|p| p.times.as_slice());
            let (Some(src), Some(ed)) = (
                crate::body::range::MotionRange::of(&c.skeleton, &c.clip, None),
                crate::body::range::MotionRange::of(&c.skeleton, clip, times),
            ) else {
                continue;
            };
            let who = format!(
                "characters[{k}] \"{}\"",
                crate::error::escape_control(&c.name)
            );
            out.extend(src.warnings(&ed, &who));
        }
        out
    }

    /// Props carried by characters that have no end-effector constraint on that prop during the carry.
    fn warnings(&self, scene: &LoadedScene) -> Vec<String> {
        let times = &self.editor.result().paths;
        let mut out = Vec::new();
        for (i, p) in scene.scene.props.iter().enumerate() {
            for (k, a) in p.attachments.iter().enumerate() {
                for name in &a.characters {
                    let Some(ci) = scene.character_index(name) else {
                        continue;
                    };
                    let touches = scene.scene.constraints.iter().any(|c| match c {
                        scene::Constraint::EndEffector {
                            character,
                            frames,
                            target: scene::EffectorTarget::Prop { prop, .. },
                            ..
                        } => {
                            let (f0, f1) = frames.bounds();
                            let t = &times[ci].times;
                            character == name
                                && *prop == p.name
                                && t.get(f0)
                                    .zip(t.get(f1))
                                    .is_some_and(|(t0, t1)| *t0 <= a.put_down && *t1 >= a.pick_up)
                        }
                        _ => false,
                    });
                    if !touches {
                        out.push(format!(
                            "props[{i}].attachments[{k}]: \"{name}\" carries \"{}\" from {:.2} s to {:.2} s but no end-effector constraint puts its hands on it",
                            p.name, a.pick_up, a.put_down
                        ));
                    }
                }
            }
        }
        out
    }

    /// The end-effector goals of character `k`, with targets in the world, on the frames of `clips`
    /// (each character's own frames, or the output clock's: [`GoalFrames`]).
    fn effector_goals(
        &self,
        scene: &LoadedScene,
        k: usize,
        clips: &[Clip],
        on: GoalFrames<'_>,
    ) -> Vec<crate::body::refine::EffectorGoal> {
        let me = &scene.characters[k];
        let times = &self.editor.result().paths;
        // The scene time of every frame of character `c`'s clip in `clips`.
        let frame_times = |c: usize| -> &[f64] {
            match on {
                GoalFrames::Own => &times[c].times,
                GoalFrames::Clock(t) => t,
            }
        };
        // Root of character `c` at scene time `t`, from its (foot-refined) motion.
        let root_at = |c: usize, t: f64| -> DAffine3 {
            joint_world_at(
                &scene.characters[c].skeleton,
                &clips[c],
                0,
                frame_at_time(frame_times(c), t),
            )
        };
        // Arms of the characters whose hands are asked for (found once each, on demand: a crowd's
        // character needs its own carriers', not everyone's).
        let arms: Vec<std::cell::OnceCell<Option<[crate::body::ik::Chain; 2]>>> =
            vec![std::cell::OnceCell::new(); scene.characters.len()];
        let hands_at = |c: usize, t: f64| -> Option<[glam::DVec3; 2]> {
            let sk = &scene.characters[c].skeleton;
            let [l, r] = (*arms[c].get_or_init(|| crate::body::ik::arm_chains(sk)))?;
            let u = frame_at_time(frame_times(c), t);
            Some([l.end, r.end].map(|j| joint_world_at(sk, &clips[c], j, u).translation))
        };
        // The motion of the props this character's effectors target, and no other: building every
        // prop's motion for every character made a crowd's refinement quadratic.
        let targeted: std::collections::BTreeSet<&str> = scene
            .scene
            .constraints
            .iter()
            .filter_map(|c| match c {
                scene::Constraint::EndEffector {
                    character,
                    target: scene::EffectorTarget::Prop { prop, .. },
                    ..
                } if *character == me.name => Some(prop.as_str()),
                _ => None,
            })
            .collect();
        let props: Vec<crate::scene::props::PropMotion> = scene
            .scene
            .props
            .iter()
            .filter(|p| targeted.contains(p.name.as_str()))
            .map(|p| crate::scene::props::PropMotion::new(p, scene, &root_at, &hands_at))
            .collect();
        let own_last = me.clip.frame_count().saturating_sub(1);
        let mut goals = Vec::new();
        for (ci, c) in scene.scene.constraints.iter().enumerate() {
            let scene::Constraint::EndEffector {
                character,
                joint,
                frames,
                target,
                orientation,
                strength,
            } = c
            else {
                continue;
            };
            if *character != me.name {
                continue;
            }
            let Some(j) = me.skeleton.find(joint) else {
                continue;
            };
            let (a, b) = frames.bounds();
            let frame_list: Vec<usize> = match on {
                GoalFrames::Own => (a..=b.min(own_last)).collect(),
                GoalFrames::Clock(clock) => {
                    // Every written frame from the one at or before the first constrained instant
                    // to the one at or after the last.
                    let (Some(&ta), Some(&tb)) =
                        (times[k].times.get(a), times[k].times.get(b.min(own_last)))
                    else {
                        continue;
                    };
                    let snap = |u: f64, up: bool| {
                        if (u - u.round()).abs() < 1e-6 {
                            u.round()
                        } else if up {
                            u.ceil()
                        } else {
                            u.floor()
                        }
                    };
                    let lo = snap(frame_at_time(clock, ta), false) as usize;
                    let hi = snap(frame_at_time(clock, tb), true) as usize;
                    (lo..=hi.min(clock.len().saturating_sub(1))).collect()
                }
            };
            let q = orientation.map(|o| glam::DQuat::from_array(o).normalize());
            let mut targets = Vec::with_capacity(frame_list.len());
            let mut orients = Vec::with_capacity(frame_list.len());
            for &f in &frame_list {
                let Some(&t) = frame_times(k).get(f) else {
                    continue;
                };
                let frame_of_target: Option<DAffine3> = match target {
                    scene::EffectorTarget::World(p) => {
                        Some(DAffine3::from_translation(glam::DVec3::from(*p)))
                    }
                    scene::EffectorTarget::Prop { prop, offset } => {
                        let motion = props.iter().find(|m| m.name == *prop);
                        motion.map(|m| {
                            m.pose(t, &root_at, &hands_at)
                                * DAffine3::from_translation(glam::DVec3::from(*offset))
                        })
                    }
                    scene::EffectorTarget::Joint {
                        character: other,
                        joint: oj,
                        offset,
                        frame,
                    } => scene.character_index(other).and_then(|o| {
                        let oc = &scene.characters[o];
                        let ojoint = oc.skeleton.find(oj)?;
                        let fo = match (frame, on) {
                            (Some(fr), GoalFrames::Own) => *fr as f64,
                            (Some(fr), GoalFrames::Clock(clock)) => {
                                frame_at_time(clock, *times[o].times.get(*fr)?)
                            }
                            (None, _) => frame_at_time(frame_times(o), t),
                        };
                        let w = joint_world_at(&oc.skeleton, &clips[o], ojoint, fo);
                        Some(w * DAffine3::from_translation(glam::DVec3::from(*offset)))
                    }),
                };
                let Some(t) = frame_of_target else { continue };
                targets.push(t.translation);
                orients.push(q.map(|q| (crate::body::ik::rotation_of(&t) * q).normalize()));
            }
            if targets.len() != frame_list.len() {
                continue;
            }
            let orientations = if q.is_some() {
                Some(orients.into_iter().flatten().collect())
            } else {
                None
            };
            goals.push(crate::body::refine::EffectorGoal {
                constraint: ci,
                joint: j,
                frames: frame_list,
                targets,
                orientations,
                pull: if strength.hard {
                    1.0
                } else {
                    crate::body::refine::soft_pull(strength.weight, me.clip.frame_time())
                },
            });
        }
        goals
    }

    /// End effectors on the written frames: every character on the output clock (`clips`) is put on
    /// its end-effector targets once more, at the output frames around each constrained instant, with
    /// targets taken from the other characters' and the props' written frames; the reports are the
    /// distances of the written joints from those targets (forward kinematics, after every goal of
    /// the character). The characters' own frames met the targets already; between two of them the
    /// written frames interpolate, which is what this pass corrects.
    fn effectors_on_clock(
        &self,
        scene: &LoadedScene,
        clips: &mut [Clip],
        clock: &OutputClock,
    ) -> Vec<Vec<crate::body::refine::EffectorReport>> {
        let clock_times: Vec<f64> = (0..clock.frames)
            .map(|m| clock.start_s + m as f64 * clock.frame_time_s)
            .collect();
        let mut all = Vec::with_capacity(clips.len());
        for k in 0..clips.len() {
            let goals = self.effector_goals(scene, k, clips, GoalFrames::Clock(&clock_times));
            if goals.is_empty() {
                all.push(Vec::new());
                continue;
            }
            let skel = &scene.characters[k].skeleton;
            // Only hard goals are met again here: a soft one pulled the character's own frames part of
            // the way, which the written frames interpolate; pulling it again would pull it twice.
            let hard: Vec<_> = goals.iter().filter(|g| g.pull >= 1.0).cloned().collect();
            let (clip, hard_reports) =
                crate::body::refine::refine_effectors(skel, &clips[k], &hard);
            let mut hard_reports = hard_reports.into_iter();
            let mut reports: Vec<crate::body::refine::EffectorReport> = goals
                .iter()
                .map(|g| {
                    if g.pull >= 1.0 {
                        hard_reports.next().unwrap_or_default()
                    } else {
                        crate::body::refine::EffectorReport {
                            constraint: g.constraint,
                            ..Default::default()
                        }
                    }
                })
                .collect();
            let mut world = Vec::new();
            for (goal, report) in goals.iter().zip(&mut reports) {
                let mut worst = 0.0f64;
                for (&m, target) in goal.frames.iter().zip(&goal.targets) {
                    clip.world_positions(skel, m, &mut world);
                    worst = worst.max(world[goal.joint].distance(*target));
                }
                if report.max_distance_m.is_finite() {
                    report.max_distance_m = worst;
                }
            }
            clips[k] = clip;
            all.push(reports);
        }
        all
    }

    /// The clock the outputs play on: from 0 (or the frame at or before the earliest character's first
    /// warped frame, when that is before 0) to the first frame at or after [`SceneEdit::end_time`], so
    /// that every instant of every solved time span is covered.
    #[must_use]
    pub fn output_clock(&self, scene: &LoadedScene) -> OutputClock {
        // A warped time within a millionth of a frame of a frame instant is on it.
        const SLACK: f64 = 1e-6;
        let frame_time = 1.0 / scene.scene.frame_rate;
        let earliest = self
            .editor
            .result()
            .paths
            .iter()
            .filter_map(|p| p.times.first().copied())
            .fold(0.0, f64::min);
        let first = (earliest / frame_time + SLACK).floor().min(0.0);
        let start_s = first * frame_time;
        let span = (self.end_time() - start_s) / frame_time;
        let frames = if span.is_finite() {
            (span - SLACK).ceil().max(0.0) as usize + 1
        } else {
            1
        };
        OutputClock {
            start_s,
            frame_time_s: frame_time,
            frames,
        }
    }

    /// `clip` (character `k` at its own frames) played through its time warp on the output clock
    /// ([`SceneEdit::output_clock`]).
    fn on_clock(&self, scene: &LoadedScene, k: usize, edited: &Clip) -> Result<Clip, MotionError> {
        let clock = self.output_clock(scene);
        // Every character is written over the whole clock: its memory is bounded like a clip's.
        let joints: usize = scene
            .characters
            .iter()
            .map(|c| c.skeleton.joint_count())
            .sum();
        let limit = crate::body::clip::max_transforms();
        if clock.frames.saturating_mul(joints) > limit {
            return Err(MotionError::invalid(format!(
                "the output clock of {:.1} s holds {} frames of {joints} joints (all characters), more \
                 than the {limit} joint transforms allowed (TROUPE_MAX_TRANSFORMS raises the limit)",
                clock.frames as f64 * clock.frame_time_s,
                clock.frames
            )));
        }
        sample_frames(
            edited,
            &self.editor.result().paths[k].times,
            clock.start_s,
            clock.frame_time_s,
            0..clock.frames as i64,
        )
        .map_err(|e| {
            let name = scene.characters.get(k).map_or("?", |c| c.name.as_str());
            MotionError::invalid(format!(
                "character \"{}\" on the output clock: {e}",
                crate::error::escape_control(name)
            ))
        })
    }

    /// The figures of this edit.
    #[must_use]
    pub fn report(&self, scene: &LoadedScene) -> EditReport {
        let (clips, feet, effectors) = self.full_clips(scene);
        self.report_with(scene, &clips, feet, effectors)
    }

    fn report_with(
        &self,
        scene: &LoadedScene,
        refined: &[Clip],
        refinements: Vec<crate::body::refine::RefineReport>,
        effectors: Vec<Vec<crate::body::refine::EffectorReport>>,
    ) -> EditReport {
        let mut refinements = refinements.into_iter();
        let mut effectors = effectors.into_iter();
        let r = self.editor.result();
        let clock = self.output_clock(scene);
        let characters = scene
            .characters
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let p = &r.paths[k];
                let len =
                    |pts: &[DVec2]| pts.windows(2).map(|w| (w[1] - w[0]).length()).sum::<f64>();
                let h = c.clip.frame_time();
                let (lo, hi) = p
                    .times
                    .windows(2)
                    .map(|w| (w[1] - w[0]) / h)
                    .fold((f64::INFINITY, 0.0f64), |(a, b), s| (a.min(s), b.max(s)));
                CharacterReport {
                    name: c.name.clone(),
                    frames: clock.frames,
                    motion_frames: p.points.len(),
                    path_length_m: [len(&self.paths.specs[k].points), len(&p.points)],
                    time_span_s: [
                        p.times.first().copied().unwrap_or(0.0),
                        p.times.last().copied().unwrap_or(0.0),
                    ],
                    time_step_ratio: if lo.is_finite() { [lo, hi] } else { [1.0, 1.0] },
                    rigid_frames: p.rigid.iter().filter(|x| **x).count(),
                    flipped_frames: p.flipped.iter().filter(|x| **x).count(),
                    refinement: refinements.next().unwrap_or_default(),
                    effectors: effectors.next().unwrap_or_default(),
                }
            })
            .collect();
        let deferred = scene
            .scene
            .constraints
            .iter()
            .enumerate()
            .filter(|(_, c)| matches!(c, scene::Constraint::EndEffector { .. }))
            .map(|(i, _)| i)
            .collect();
        EditReport {
            clock,
            characters,
            solution: crate::solver::solve_format::Solution::from_result(r),
            deferred_constraints: deferred,
            warnings: self
                .warnings(scene)
                .into_iter()
                .chain(self.range_warnings(scene, refined))
                .collect(),
        }
    }
}

/// Fractional frame index at which a track whose frames happen at `times` (increasing) reaches time `t`
/// (clamped to the track).
#[must_use]
pub fn frame_at_time(times: &[f64], t: f64) -> f64 {
    let n = times.len();
    if n < 2 || t <= times[0] {
        return 0.0;
    }
    if t >= times[n - 1] {
        return (n - 1) as f64;
    }
    let i = times
        .partition_point(|x| *x <= t)
        .saturating_sub(1)
        .min(n - 2);
    i as f64 + (t - times[i]) / (times[i + 1] - times[i])
}

/// World transform of `joint` at fractional frame `u` of `clip` (positions interpolated linearly,
/// rotations by slerp between the two frames around `u`).
#[must_use]
pub fn joint_world_at(
    skeleton: &crate::body::skeleton::Skeleton,
    clip: &Clip,
    joint: usize,
    u: f64,
) -> DAffine3 {
    let n = clip.frame_count();
    let u = u.clamp(0.0, (n.saturating_sub(1)) as f64);
    let f0 = (u.floor() as usize).min(n.saturating_sub(1));
    let f1 = (f0 + 1).min(n.saturating_sub(1));
    let s = u - f0 as f64;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    clip.world_transforms(skeleton, f0, &mut a);
    clip.world_transforms(skeleton, f1, &mut b);
    let (ra, rb) = (
        crate::body::ik::rotation_of(&a[joint]),
        crate::body::ik::rotation_of(&b[joint]),
    );
    DAffine3::from_rotation_translation(
        slerp_short(ra, rb, s),
        a[joint].translation.lerp(b[joint].translation, s),
    )
}
