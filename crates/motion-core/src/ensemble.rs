//! The embedding API: a synchronized multi-character edit held in memory, for a game tool or any
//! program that is not the Troupe editor.
//!
//! An [`Ensemble`] takes characters as clips in memory ([`Ensemble::add_character`]) or files
//! ([`Ensemble::add_character_file`]), relates them with constraints that come back as named
//! [`Handle`]s (pins, relative positions and synchronisations of Section 3, or any
//! [`scene::Constraint`](crate::scene::Constraint) through [`Ensemble::add_constraint`]), moves a handle
//! with [`Ensemble::drag`] (the interactive Laplacian update of Sections 3.1–3.2: the factorisation is
//! kept while one handle is dragged), and gives poses at a scene time ([`Ensemble::pose_at`]), the
//! refined clips on the shared clock ([`Ensemble::clips`], Section 4) and BVH files
//! ([`Ensemble::write_bvh`]). It is the scene pipeline of `troupe edit` underneath ([`crate::scene`],
//! [`crate::scene::reconstruct`]), so a scene built here saves as a scene file ([`Ensemble::scene`]) with every
//! drag in it.
//!
//! Errors are [`MotionError`]s naming the character or the constraint (`constraints[2]`, described) at
//! fault. An `Ensemble` is `Send + Sync` and calls no clock.
//!
//! ```no_run
//! # fn main() -> Result<(), motion_core::MotionError> {
//! use motion_core::ensemble::Ensemble;
//! let mut e = Ensemble::new(30.0);
//! e.add_character_file("A", "a.bvh".as_ref())?;
//! let start = e.pin("A", 0)?;
//! e.drag(start, [0.5, 0.0])?;
//! let pose = e.pose_at("A", 1.0)?; // world transform of every joint
//! # let _ = pose; Ok(()) }
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{DAffine3, DVec2};

use crate::error::MotionError;
use crate::scene::reconstruct::SceneEdit;
use crate::scene::{
    CharacterSpec, Constraint, LoadedScene, Placement, SCENE_VERSION, Scene, Segment,
};
use crate::solver::constraints::{Frames, Strength, Target};
use crate::{Clip, Skeleton};

/// A constraint of an [`Ensemble`]: its index in the scene's constraint list (`constraints[i]` in
/// errors and in the saved scene).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Handle(pub usize);

/// The name under which an in-memory clip stands in the scene (a segment's `clip`).
const MEMORY_PREFIX: &str = "memory:";

/// A synchronized multi-character edit: characters, constraints and the solved paths and timings.
#[derive(Debug)]
pub struct Ensemble {
    scene: Scene,
    /// The source motion of each character, by the name its segment uses.
    sources: BTreeMap<String, (Skeleton, Clip)>,
    /// The loaded scene and its solve; rebuilt after a character or constraint is added.
    built: Option<Built>,
}

#[derive(Debug)]
struct Built {
    loaded: LoadedScene,
    edit: SceneEdit,
    /// The handle being dragged (its factorisation kept between [`Ensemble::drag`] calls).
    dragging: Option<Handle>,
    /// Each character's motion along its edited path, recomposed once per solve for
    /// [`Ensemble::pose_at`] (cleared by every drag).
    edited: Vec<Option<Clip>>,
}

/// What errors call the ensemble's scene.
const FILE: &str = "ensemble";

impl Ensemble {
    /// An empty ensemble editing at `frame_rate` frames per second (clips are resampled to it).
    #[must_use]
    pub fn new(frame_rate: f64) -> Self {
        Self {
            scene: Scene {
                version: SCENE_VERSION,
                name: String::new(),
                frame_rate,
                characters: Vec::new(),
                props: Vec::new(),
                constraints: Vec::new(),
                discrete: crate::scene::DiscreteSettings::default(),
                script: Vec::new(),
            },
            sources: BTreeMap::new(),
            built: None,
        }
    }

    /// Adds a character `name` playing `clip` on `skeleton`, in the clip's own coordinates (captured
    /// pairs keep their relation) and starting at scene time 0.
    pub fn add_character(
        &mut self,
        name: &str,
        skeleton: Skeleton,
        clip: Clip,
    ) -> Result<(), MotionError> {
        if name.is_empty() || self.character(name).is_ok() {
            return Err(MotionError::invalid(format!(
                "character \"{}\": a character needs a name no other character has",
                crate::error::escape_control(name)
            )));
        }
        if clip.joint_count() != skeleton.joint_count() {
            return Err(MotionError::invalid(format!(
                "character \"{}\": the clip animates {} joints, the skeleton has {}",
                crate::error::escape_control(name),
                clip.joint_count(),
                skeleton.joint_count()
            )));
        }
        let key = format!("{MEMORY_PREFIX}{name}");
        self.sources.insert(key.clone(), (skeleton, clip));
        self.scene.characters.push(CharacterSpec {
            name: name.to_owned(),
            segments: vec![Segment {
                clip: key,
                animation: None,
                from: 0,
                to: None,
                import: crate::scene::ImportSettings::default(),
            }],
            placement: None,
            time_offset: 0.0,
            color: None,
        });
        self.built = None;
        Ok(())
    }

    /// Adds a character `name` playing the motion of a BVH, GLB or glTF file (units and T-pose
    /// detected as `troupe` does).
    pub fn add_character_file(&mut self, name: &str, path: &Path) -> Result<(), MotionError> {
        let (skeleton, clip) = crate::io::load_clip_file(path)?;
        self.add_character(name, skeleton, clip)
    }

    /// Moves character `name` on the ground so that its first frame stands at `position` `(x, z)`
    /// facing `heading_deg` (0 faces +Z, 90 faces +X). Constraints added before keep their targets.
    pub fn place(
        &mut self,
        name: &str,
        position: [f64; 2],
        heading_deg: f64,
    ) -> Result<(), MotionError> {
        let k = self.character(name)?;
        self.scene.characters[k].placement = Some(Placement {
            position,
            heading_deg,
        });
        self.built = None;
        Ok(())
    }

    /// Adds any scene constraint (names refer to this ensemble's characters; frames are frames of the
    /// character's clip at the ensemble's frame rate). It is checked, with every other constraint, when
    /// the ensemble is next solved.
    pub fn add_constraint(&mut self, constraint: Constraint) -> Result<Handle, MotionError> {
        self.character(constraint.character())?;
        self.scene.constraints.push(constraint);
        self.built = None;
        Ok(Handle(self.scene.constraints.len() - 1))
    }

    /// Pins character `name`'s root at `frame` where it is now (hard), the handle an animator drags.
    pub fn pin(&mut self, name: &str, frame: usize) -> Result<Handle, MotionError> {
        let k = self.character(name)?;
        let built = self.built()?;
        let points = &built.edit.editor.result().paths[k].points;
        let Some(&p) = points.get(frame) else {
            return Err(MotionError::invalid(format!(
                "character \"{name}\": frame {frame} is outside 0..{}",
                points.len()
            )));
        };
        self.add_constraint(Constraint::PinPosition {
            character: name.to_owned(),
            frames: Frames::Instant { frame },
            target: p,
            strength: Strength::hard(),
        })
    }

    /// Holds character `name` at `frame` where it stands now relative to `other` at `other_frame`
    /// (Eq. (1), hard): partners keep their relation however either is moved.
    pub fn relate(
        &mut self,
        name: &str,
        frame: usize,
        other: &str,
        other_frame: usize,
    ) -> Result<Handle, MotionError> {
        self.character(other)?;
        self.add_constraint(Constraint::RelativePosition {
            character: name.to_owned(),
            frames: Frames::Instant { frame },
            other: other.to_owned(),
            other_frame,
            offset: None,
            strength: Strength::hard(),
        })
    }

    /// Makes `frame` of `name` and `other_frame` of `other` happen at the same time (Section 3.2, hard).
    pub fn sync(
        &mut self,
        name: &str,
        frame: usize,
        other: &str,
        other_frame: usize,
    ) -> Result<Handle, MotionError> {
        self.character(other)?;
        self.add_constraint(Constraint::Sync {
            character: name.to_owned(),
            frame,
            other: other.to_owned(),
            other_frame,
            offset: 0.0,
            strength: Strength::hard(),
        })
    }

    /// Moves the pin `handle` to the ground point `target` `(x, z)` and solves again. Successive drags
    /// of one handle reuse its factorisation (the interactive update); the scene keeps the new target.
    pub fn drag(&mut self, handle: Handle, target: [f64; 2]) -> Result<(), MotionError> {
        let at = format!("constraints[{}]", handle.0);
        match self.scene.constraints.get(handle.0) {
            Some(Constraint::PinPosition { .. }) => {}
            Some(c) => {
                return Err(MotionError::invalid(format!(
                    "{at}: a {} constraint has no ground target to drag (pin_position has)",
                    c.kind()
                )));
            }
            None => return Err(MotionError::invalid(format!("{at}: no such constraint"))),
        }
        if !(target[0].is_finite() && target[1].is_finite()) {
            return Err(MotionError::invalid(format!(
                "{at}: the target is not finite"
            )));
        }
        self.built()?;
        let built = self.built.as_mut().expect("built above");
        let Some(index) = built.edit.paths.solver_index(handle.0) else {
            return Err(MotionError::invalid(format!("{at}: not a path constraint")));
        };
        if built.dragging != Some(handle) {
            built.edit.editor.end_drag();
            built
                .edit
                .editor
                .begin_drag(index)
                .map_err(|e| built.edit.paths.error(&built.loaded, &e, FILE))?;
            built.dragging = Some(handle);
        }
        built
            .edit
            .editor
            .drag_to(Target::Point(DVec2::from_array(target)))
            .map_err(|e| built.edit.paths.error(&built.loaded, &e, FILE))?;
        built.edited.iter_mut().for_each(|c| *c = None);
        for scene in [&mut self.scene, &mut built.loaded.scene] {
            if let Some(Constraint::PinPosition { target: t, .. }) =
                scene.constraints.get_mut(handle.0)
            {
                *t = DVec2::from_array(target);
            }
        }
        Ok(())
    }

    /// The world transform of every joint of character `name` at scene time `time` seconds (its first
    /// or last pose outside its span), along its edited path and timing, before full-body refinement:
    /// what an interactive view draws while dragging.
    pub fn pose_at(&mut self, name: &str, time: f64) -> Result<Vec<DAffine3>, MotionError> {
        let k = self.character(name)?;
        self.built()?;
        let built = self.built.as_mut().expect("built above");
        let clip =
            built.edited[k].get_or_insert_with(|| built.edit.path_edited_clip(&built.loaded, k));
        let c = &built.loaded.characters[k];
        let times = &built.edit.editor.result().paths[k].times;
        let u = crate::scene::reconstruct::frame_at_time(times, time);
        Ok(crate::body::clip::pose_at(&c.skeleton, clip, u))
    }

    /// Every character, fully refined (feet planted, end effectors met: Section 4), on the shared
    /// output clock at the ensemble's frame rate, in the order they were added.
    pub fn clips(&mut self) -> Result<Vec<Clip>, MotionError> {
        let built = self.built()?;
        Ok(built.edit.outputs(&built.loaded)?.0)
    }

    /// Writes one BVH per character (named after it) into the directory `dir`, each written
    /// atomically, from [`Ensemble::clips`]; returns the files.
    pub fn write_bvh(&mut self, dir: &Path) -> Result<Vec<PathBuf>, MotionError> {
        let clips = self.clips()?;
        let built = self.built.as_ref().expect("built by clips");
        crate::io::export::write_bvhs(&built.loaded, &clips, dir)
    }

    /// The ground target `(x, z)` of the pin `handle`.
    pub fn target(&self, handle: Handle) -> Result<[f64; 2], MotionError> {
        match self.scene.constraints.get(handle.0) {
            Some(Constraint::PinPosition { target, .. }) => Ok(target.to_array()),
            _ => Err(MotionError::invalid(format!(
                "constraints[{}]: not a pin_position constraint",
                handle.0
            ))),
        }
    }

    /// The scene time, seconds, at which `frame` of character `name` plays after the edit.
    pub fn time_of(&mut self, name: &str, frame: usize) -> Result<f64, MotionError> {
        let k = self.character(name)?;
        let built = self.built()?;
        let times = &built.edit.editor.result().paths[k].times;
        times.get(frame).copied().ok_or_else(|| {
            MotionError::invalid(format!(
                "character \"{name}\": frame {frame} is outside 0..{}",
                times.len()
            ))
        })
    }

    /// The index of joint `joint` of character `name` (into [`Ensemble::pose_at`]'s transforms).
    pub fn joint(&self, name: &str, joint: &str) -> Result<usize, MotionError> {
        self.skeleton(name)?.find(joint).ok_or_else(|| {
            MotionError::invalid(format!(
                "character \"{name}\" has no joint \"{}\"",
                crate::error::escape_control(joint)
            ))
        })
    }

    /// The scene as it stands: characters (in-memory clips named `memory:NAME`), constraints with
    /// every drag's target.
    #[must_use]
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The skeleton of character `name`.
    pub fn skeleton(&self, name: &str) -> Result<&Skeleton, MotionError> {
        let k = self.character(name)?;
        let key = &self.scene.characters[k].segments[0].clip;
        Ok(&self.sources[key].0)
    }

    fn character(&self, name: &str) -> Result<usize, MotionError> {
        self.scene
            .characters
            .iter()
            .position(|c| c.name == name)
            .ok_or_else(|| {
                MotionError::invalid(format!(
                    "no character \"{}\" in the ensemble",
                    crate::error::escape_control(name)
                ))
            })
    }

    /// The loaded scene and its solve, built (checked, resampled, placed, solved) when stale.
    fn built(&mut self) -> Result<&Built, MotionError> {
        if self.built.is_none() {
            self.scene.check_structure(FILE)?;
            let sources = &self.sources;
            let loaded =
                self.scene
                    .clone()
                    .resolve_with(Path::new(""), FILE, &mut |_, seg: &Segment| {
                        sources.get(&seg.clip).cloned().ok_or_else(|| {
                            MotionError::invalid(format!("no clip \"{}\" in memory", seg.clip))
                        })
                    })?;
            let edit = SceneEdit::new(&loaded, crate::solver::laplacian::Options::default(), FILE)?;
            let edited = vec![None; loaded.characters.len()];
            self.built = Some(Built {
                loaded,
                edit,
                dragging: None,
                edited,
            });
        }
        Ok(self.built.as_ref().expect("built above"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walk() -> (Skeleton, Clip) {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/clips/walk.bvh");
        let imp = crate::io::bvh::read_file(&file, &crate::io::bvh::BvhOptions::default())
            .expect("assets/clips/walk.bvh");
        (imp.skeleton, imp.clip)
    }

    #[test]
    fn an_ensemble_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Ensemble>();
    }

    #[test]
    fn a_dragged_pin_moves_the_walker_and_its_partner_and_the_scene_keeps_it() {
        let (s, c) = walk();
        let mut e = Ensemble::new(30.0);
        e.add_character("A", s.clone(), c.clone()).unwrap();
        e.add_character("B", s, c).unwrap();
        e.place("B", [1.0, 0.0], 0.0).unwrap();
        let last = e.built().unwrap().edit.editor.result().paths[0]
            .points
            .len()
            - 1;
        e.pin("A", 0).unwrap();
        let end = e.pin("A", last).unwrap();
        e.relate("B", last, "A", last).unwrap();
        let before = e.pose_at("B", 100.0).unwrap()[0].translation;
        let target = {
            let Constraint::PinPosition { target, .. } = &e.scene().constraints[end.0] else {
                unreachable!()
            };
            [target[0] + 0.5, target[1]]
        };
        for step in 1..=5 {
            let t = [target[0] - 0.5 + 0.1 * f64::from(step), target[1]];
            e.drag(end, t).unwrap();
        }
        // A's last frame is at the target, B (held 1 m to its side) moved with it.
        let a_end = e.pose_at("A", 100.0).unwrap()[0].translation;
        let b_end = e.pose_at("B", 100.0).unwrap()[0].translation;
        assert!((a_end.x - target[0]).abs() < 0.05, "{a_end} vs {target:?}");
        assert!(
            (b_end.x - before.x - 0.5).abs() < 0.05,
            "{before} -> {b_end}"
        );
        let Constraint::PinPosition { target: kept, .. } = &e.scene().constraints[end.0] else {
            unreachable!()
        };
        assert_eq!(kept.to_array().map(f64::to_bits), target.map(f64::to_bits));
        assert_eq!(e.clips().unwrap().len(), 2);
    }

    #[test]
    fn bad_names_handles_and_targets_are_errors() {
        let (s, c) = walk();
        let mut e = Ensemble::new(30.0);
        e.add_character("A", s.clone(), c.clone()).unwrap();
        assert!(e.add_character("A", s, c).is_err());
        assert!(
            e.pin("nobody", 0)
                .unwrap_err()
                .to_string()
                .contains("nobody")
        );
        assert!(e.pin("A", 1_000_000).is_err());
        let sync = e.add_constraint(Constraint::AbsoluteTime {
            character: "A".into(),
            frame: 0,
            time: 0.0,
            strength: Strength::hard(),
        });
        let h = e.pin("A", 0).unwrap();
        assert!(e.drag(h, [f64::NAN, 0.0]).is_err());
        assert!(
            e.drag(sync.unwrap(), [0.0, 0.0])
                .unwrap_err()
                .to_string()
                .contains("constraints[0]")
        );
        assert!(e.drag(Handle(99), [0.0, 0.0]).is_err());
        e.drag(h, [0.2, 0.0]).unwrap();
    }
}
