//! The annotation workflow: moments of contact marked on a clip (`NAME.events.json` beside it), found
//! again in a character's frames, and turned into constraints that put partners where the clip says.

#![allow(clippy::wildcard_imports)]

use super::*;

impl EditorState {
    /// The clip file of the segment `character` plays at `frame`, and that frame in the segment's clip
    /// (at the scene rate).
    pub(super) fn clip_frame(
        &self,
        character: usize,
        frame: usize,
    ) -> Result<(PathBuf, usize), CommandError> {
        self.check_frame(character, frame)?;
        let spec = &self.scene.scene.characters[character];
        let h = 1.0 / self.scene.scene.frame_rate;
        let mut start = 0;
        for seg in &spec.segments {
            let (_, clip) = scene::load_segment_source(&self.scene.base_dir, seg, h)
                .map_err(CommandError::from)?;
            let len = seg
                .to
                .unwrap_or(clip.frame_count())
                .saturating_sub(seg.from);
            if frame < start + len {
                return Ok((
                    self.scene.base_dir.join(&seg.clip),
                    seg.from + frame - start,
                ));
            }
            start += len;
        }
        Err(CommandError::Invalid(format!(
            "frame {frame} is past the last segment"
        )))
    }

    /// The annotation file beside a clip file.
    #[must_use]
    pub fn annotation_path(clip: &Path) -> PathBuf {
        let stem = clip
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        clip.with_file_name(format!("{stem}.events.json"))
    }

    /// The annotations of the clip `character` plays at `frame`, if it has a file.
    pub fn annotations_of(
        &self,
        character: usize,
        frame: usize,
    ) -> Result<Option<motion_core::scene::annotation::ClipAnnotations>, CommandError> {
        let (clip, _) = self.clip_frame(character, frame)?;
        let path = Self::annotation_path(&clip);
        if !path.exists() {
            return Ok(None);
        }
        motion_core::scene::annotation::ClipAnnotations::load(&path)
            .map(Some)
            .map_err(CommandError::from)
    }

    /// Root ground frame of character `k` at its frame `f` in the current result.
    pub(super) fn ground_frame_at(&self, k: usize, f: usize) -> (glam::DVec3, f64) {
        let c = &self.scene.characters[k];
        let frames = motion_core::scene::annotation::root_frames(&c.skeleton, &self.clips[k]);
        frames[f.min(frames.len().saturating_sub(1))]
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn annotate(
        &mut self,
        character: usize,
        frame: usize,
        name: &str,
        kind: motion_core::scene::annotation::EventKind,
        joints: &[String],
        prop: Option<usize>,
        partner: Option<usize>,
    ) -> Result<(), CommandError> {
        use motion_core::scene::annotation::{self as ann, ClipAnnotations};
        if name.trim().is_empty() {
            return Err("an event needs a name".into());
        }
        let (clip_path, clip_frame) = self.clip_frame(character, frame)?;
        let c = &self.scene.characters[character];
        let root = self.ground_frame_at(character, frame);
        let mut world = Vec::new();
        self.clips[character].world_positions(&c.skeleton, frame, &mut world);
        let joints: Vec<String> = if joints.is_empty() {
            motion_core::body::ik::arm_chains(&c.skeleton)
                .map(|arms| {
                    arms.iter()
                        .map(|a| c.skeleton.names()[a.end].clone())
                        .collect()
                })
                .unwrap_or_default()
        } else {
            joints.to_vec()
        };
        let mut event_joints = std::collections::BTreeMap::new();
        for j in &joints {
            let i = c
                .skeleton
                .find(j)
                .ok_or_else(|| format!("character \"{}\" has no joint \"{j}\"", c.name))?;
            event_joints.insert(
                j.clone(),
                ann::round_mm(ann::to_ground_frame(root, world[i])),
            );
        }
        let t = self.times(character)[frame];
        let (mut prop_at, mut prop_size) = (None, None);
        if let Some(p) = prop {
            let spec = self
                .scene
                .scene
                .props
                .get(p)
                .ok_or_else(|| format!("no prop {p}"))?;
            let root_at = |k: usize, time: f64| self.root_at(k, time);
            let hands_at = |k: usize, time: f64| self.hands_at(k, time);
            let motion =
                motion_core::scene::props::PropMotion::new(spec, &self.scene, &root_at, &hands_at);
            let pose = motion.pose(t, &root_at, &hands_at);
            prop_at = Some(ann::round_mm(ann::to_ground_frame(root, pose.translation)));
            prop_size = Some(spec.size);
        }
        let mut partner_at = None;
        if let Some(o) = partner {
            self.check_frame(o, 0)?;
            let fo = (self.frame_at(o, t).round() as usize).min(self.clips[o].frame_count() - 1);
            let other = self.ground_frame_at(o, fo);
            let local = ann::to_ground_frame(root, other.0);
            partner_at = Some(ann::Partner {
                offset: [local.z, local.x],
                heading_deg: (other.1 - root.1).to_degrees(),
            });
        }
        let event = ann::ClipEvent {
            name: name.trim().to_owned(),
            kind,
            frame: clip_frame,
            joints: event_joints,
            prop: prop_at,
            prop_size,
            partner: partner_at,
        };
        let path = Self::annotation_path(&clip_path);
        let mut notes = if path.exists() {
            ClipAnnotations::load(&path).map_err(CommandError::from)?
        } else {
            ClipAnnotations {
                version: ann::ANNOTATION_VERSION,
                clip: clip_path
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                frame_rate: self.scene.scene.frame_rate,
                events: Vec::new(),
            }
        };
        if (notes.frame_rate - self.scene.scene.frame_rate).abs() > 1e-9 {
            return Err(CommandError::Invalid(format!(
                "{}: annotated at {} fps, the scene plays at {} fps",
                path.display(),
                notes.frame_rate,
                self.scene.scene.frame_rate
            )));
        }
        notes.events.retain(|e| e.name != event.name);
        notes.events.push(event);
        notes.events.sort_by_key(|e| e.frame);
        notes.save(&path).map_err(CommandError::from)?;
        self.status.message = Some(format!(
            "annotated \"{}\" in {}",
            name.trim(),
            path.display()
        ));
        Ok(())
    }

    /// The character frame at which clip frame `clip_frame` of `clip` plays (first segment of that
    /// clip containing it).
    pub(super) fn character_frame(
        &self,
        character: usize,
        clip: &Path,
        clip_frame: usize,
    ) -> Option<usize> {
        let spec = &self.scene.scene.characters[character];
        let h = 1.0 / self.scene.scene.frame_rate;
        let mut start = 0;
        for seg in &spec.segments {
            let (_, c) = scene::load_segment_source(&self.scene.base_dir, seg, h).ok()?;
            let to = seg.to.unwrap_or(c.frame_count());
            if self.scene.base_dir.join(&seg.clip) == clip && (seg.from..to).contains(&clip_frame) {
                return Some(start + clip_frame - seg.from);
            }
            start += to.saturating_sub(seg.from);
        }
        None
    }

    /// Finds the event `name` in the annotations of any clip `character` plays: its character frame
    /// and the event.
    pub(super) fn find_event(
        &self,
        character: usize,
        name: &str,
    ) -> Result<(usize, motion_core::scene::annotation::ClipEvent), CommandError> {
        let spec = &self.scene.scene.characters[character];
        for seg in &spec.segments {
            let clip = self.scene.base_dir.join(&seg.clip);
            let path = Self::annotation_path(&clip);
            if !path.exists() {
                continue;
            }
            let notes = motion_core::scene::annotation::ClipAnnotations::load(&path)
                .map_err(CommandError::from)?;
            if let Some(e) = notes.event(name)
                && let Some(f) = self.character_frame(character, &clip, e.frame)
            {
                return Ok((f, e.clone()));
            }
        }
        Err(CommandError::Invalid(format!(
            "no clip of \"{}\" has an event \"{name}\" in the frames it plays",
            spec.name
        )))
    }

    pub(super) fn use_annotation(
        &mut self,
        character: usize,
        event: &str,
        partner: Option<(usize, String)>,
        prop: Option<usize>,
    ) -> Result<(), CommandError> {
        self.check_frame(character, 0)?;
        let (fk, e) = self.find_event(character, event)?;
        let me = self.scene.characters[character].name.clone();
        let mut added = Vec::new();
        if let Some((o, other_event)) = partner {
            self.check_frame(o, 0)?;
            let (fo, oe) = self.find_event(o, &other_event)?;
            let other = self.scene.characters[o].name.clone();
            let rel = e
                .partner
                .ok_or_else(|| format!("event \"{event}\" records no partner"))?;
            // The annotation says where the partner stands in my frame; Eq. (1) wants me in the
            // partner's frame: the inverse relation.
            let h = rel.heading_deg.to_radians();
            let mine = glam::DQuat::from_rotation_y(-h)
                * -glam::DVec3::new(rel.offset[1], 0.0, rel.offset[0]);
            added.push(scene::Constraint::RelativePosition {
                character: me.clone(),
                frames: Frames::Instant { frame: fk },
                other: other.clone(),
                other_frame: fo,
                offset: Some(DVec2::new(mine.z, mine.x)),
                strength: Strength::hard(),
            });
            added.push(scene::Constraint::RelativeDirection {
                character: me.clone(),
                frames: Frames::Instant { frame: fk },
                other: other.clone(),
                other_frame: fo,
                angle: Some(-h),
                strength: Strength::hard(),
            });
            added.push(scene::Constraint::Sync {
                character: me.clone(),
                frame: fk,
                other: other.clone(),
                other_frame: fo,
                offset: 0.0,
                strength: Strength::hard(),
            });
            for j in e.joints.keys().filter(|j| oe.joints.contains_key(*j)) {
                added.push(scene::Constraint::EndEffector {
                    character: me.clone(),
                    joint: j.clone(),
                    frames: Frames::Instant { frame: fk },
                    target: scene::EffectorTarget::Joint {
                        character: other.clone(),
                        joint: j.clone(),
                        offset: [0.0; 3],
                        frame: Some(fo),
                    },
                    orientation: None,
                    strength: Strength::hard(),
                });
            }
        }
        if let Some(p) = prop {
            let spec = self
                .scene
                .scene
                .props
                .get(p)
                .ok_or_else(|| format!("no prop {p}"))?;
            let at = e
                .prop
                .ok_or_else(|| format!("event \"{event}\" records no prop"))?;
            for (j, local) in &e.joints {
                let off = glam::DVec3::from_array(*local) - glam::DVec3::from_array(at);
                added.push(scene::Constraint::EndEffector {
                    character: me.clone(),
                    joint: j.clone(),
                    frames: Frames::Instant { frame: fk },
                    target: scene::EffectorTarget::Prop {
                        prop: spec.name.clone(),
                        offset: [off.x, off.y, off.z],
                    },
                    orientation: None,
                    strength: Strength::hard(),
                });
            }
        }
        if added.is_empty() {
            return Err("give a partner or a prop to turn the event into constraints".into());
        }
        self.change(|cs| cs.extend(added))
    }
}
