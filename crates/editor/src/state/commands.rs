//! Carrying out commands: [`EditorState::apply`]'s body, one arm per [`Command`], with moving
//! characters and the drag's bookkeeping.

#![allow(clippy::wildcard_imports)]

use super::*;

impl EditorState {
    pub(super) fn apply_inner(&mut self, command: Command) -> Result<(), CommandError> {
        match command {
            Command::SetPin {
                character,
                frame,
                target,
            } => {
                self.check_frame(character, frame)?;
                if !target.iter().all(|x| x.is_finite()) {
                    return Err("the target is not a finite point".into());
                }
                let name = self.scene.characters[character].name.clone();
                let existing = self.pin_index(character, frame);
                self.change(|cs| match existing {
                    Some(i) => {
                        if let scene::Constraint::PinPosition { target: t, .. } = &mut cs[i] {
                            *t = DVec2::from(target);
                        }
                    }
                    None => cs.push(scene::Constraint::PinPosition {
                        character: name,
                        frames: Frames::Instant { frame },
                        target: DVec2::from(target),
                        strength: Strength::hard(),
                    }),
                })
            }
            Command::BeginDrag { character, frame } => {
                let name = self.scene.characters.get(character).map(|c| c.name.clone());
                // A frame of a stationary stretch that already has a pin: the stretch is rigid, so a
                // second pin on it could only conflict with the first. The drag moves that pin.
                let pinned_at = |f: usize| {
                    self.scene.scene.constraints.iter().any(|c| {
                        matches!(c, scene::Constraint::PinPosition { character: ch, frames: Frames::Instant { frame: g }, .. }
                            if Some(ch) == name.as_ref() && *g == f)
                    })
                };
                let handle = self
                    .edit
                    .editor
                    .result()
                    .paths
                    .get(character)
                    .filter(|p| p.rigid.get(frame).copied().unwrap_or(false) && !pinned_at(frame))
                    .and_then(|p| {
                        let lo = (0..=frame).rev().take_while(|&f| p.rigid[f]).last()?;
                        let hi = (frame..p.rigid.len()).take_while(|&f| p.rigid[f]).last()?;
                        (lo..=hi).find(|&f| pinned_at(f))
                    });
                if let Some(g) = handle {
                    let r = self.begin_drag_of(
                        character,
                        g,
                        &|c: &scene::Constraint| {
                            matches!(c, scene::Constraint::PinPosition { character: ch, frames: Frames::Instant { frame: f }, .. }
                                if Some(ch) == name.as_ref() && *f == g)
                        },
                        |_: &Self| unreachable!("the stretch's pin exists"),
                    );
                    if r.is_ok() {
                        self.selection = Some(Selection { character, frame });
                    }
                    r
                } else {
                    self.begin_drag_of(
                    character,
                    frame,
                    &|c: &scene::Constraint| {
                        matches!(c, scene::Constraint::PinPosition { character: ch, frames: Frames::Instant { frame: f }, .. }
                            if Some(ch) == name.as_ref() && *f == frame)
                    },
                    |s: &Self| {
                        let p = s.edited_points(character)[frame];
                        scene::Constraint::PinPosition {
                            character: s.scene.characters[character].name.clone(),
                            frames: Frames::Instant { frame },
                            target: p,
                            strength: Strength::hard(),
                        }
                    },
                )
                }
            }
            Command::BeginTimeDrag { character, frame } => {
                let name = self.scene.characters.get(character).map(|c| c.name.clone());
                self.begin_drag_of(
                    character,
                    frame,
                    &|c: &scene::Constraint| {
                        matches!(c, scene::Constraint::AbsoluteTime { character: ch, frame: f, .. }
                            if Some(ch) == name.as_ref() && *f == frame)
                    },
                    |s: &Self| scene::Constraint::AbsoluteTime {
                        character: s.scene.characters[character].name.clone(),
                        frame,
                        time: s.times(character)[frame],
                        strength: Strength::hard(),
                    },
                )
            }
            Command::BeginDirectionDrag { character, frame } => {
                let name = self.scene.characters.get(character).map(|c| c.name.clone());
                self.begin_drag_of(
                    character,
                    frame,
                    &|c: &scene::Constraint| {
                        matches!(c, scene::Constraint::PinDirection { character: ch, frames: Frames::Instant { frame: f }, .. }
                            if Some(ch) == name.as_ref() && *f == frame)
                    },
                    |s: &Self| {
                        let p = s.edited_points(character);
                        let t = p[(frame + 1).min(p.len() - 1)] - p[frame.saturating_sub(1)];
                        let t = if t.length() > 1e-9 { t } else { DVec2::Y };
                        scene::Constraint::PinDirection {
                            character: s.scene.characters[character].name.clone(),
                            frames: Frames::Instant { frame },
                            direction: t,
                            strength: Strength::hard(),
                        }
                    },
                )
            }
            Command::DirectionTo { direction } => {
                let d = DVec2::from(direction);
                if !d.is_finite() || d.length() < 1e-9 {
                    return Err("a direction must be a finite, non-zero vector".into());
                }
                self.drag_target(Target::Point(d), |c| {
                    if let scene::Constraint::PinDirection { direction: t, .. } = c {
                        *t = d;
                    }
                })
            }
            Command::HandToHand {
                character,
                frames: [a, b],
                other,
                right,
            } => {
                if b < a {
                    return Err("a range needs its last frame after its first".into());
                }
                if character == other {
                    return Err("a hand-to-hand constraint needs two characters".into());
                }
                self.check_frame(character, b)?;
                self.check_frame(other, 0)?;
                let arms = |k: usize| {
                    let sk = &self.scene.characters[k].skeleton;
                    motion_core::body::ik::arm_chains(sk)
                        .map(|c| c.map(|x| sk.names()[x.end].clone()))
                };
                let (Some(mine), Some(theirs)) = (arms(character), arms(other)) else {
                    return Err("both characters need arms the solver can find".into());
                };
                // Left is index 0, right 1: a right hand meets the partner's right hand (facing).
                let side = usize::from(right);
                let (joint, partner_joint) = (mine[side].clone(), theirs[side].clone());
                let (who, partner) = (
                    self.scene.characters[character].name.clone(),
                    self.scene.characters[other].name.clone(),
                );
                self.change(|cs| {
                    cs.push(scene::Constraint::EndEffector {
                        character: who,
                        joint,
                        frames: Frames::Range {
                            frames: [a, b],
                            sample_every: 10,
                        },
                        target: scene::EffectorTarget::Joint {
                            character: partner,
                            joint: partner_joint,
                            offset: [0.0, 0.0, 0.0],
                            frame: None,
                        },
                        orientation: None,
                        strength: Strength::hard(),
                    });
                })
            }
            Command::TimeTo { time } => {
                if !time.is_finite() {
                    return Err("the time is not a number".into());
                }
                self.drag_target(Target::Scalar(time), |c| {
                    if let scene::Constraint::AbsoluteTime { time: t, .. } = c {
                        *t = time;
                    }
                })?;
                self.follow_attachments();
                Ok(())
            }
            Command::DragTo { target } => {
                if !target.iter().all(|x| x.is_finite()) {
                    return Err("the target is not a finite point".into());
                }
                self.drag_target(Target::Point(DVec2::from(target)), |c| {
                    if let scene::Constraint::PinPosition { target: t, .. } = c {
                        *t = DVec2::from(target);
                    }
                })
            }
            Command::EndDrag => {
                let Some(drag) = self.drag.take() else {
                    return Ok(());
                };
                self.edit.editor.end_drag();
                let mut result = Ok(());
                let background = self.discrete && self.background;
                if self.discrete && !background {
                    match self.discrete_edit() {
                        Ok(0) => {}
                        Ok(n) => {
                            self.status.message = Some(format!("discrete editing: {n} changes"));
                        }
                        Err(e) => result = Err(e),
                    }
                }
                if self.snapshot() != drag.before {
                    self.undo.push(drag.before);
                    self.redo.clear();
                }
                self.refine();
                if background {
                    // The continuous result shows now; the steps inserted or removed arrive from the
                    // worker (the latest request wins, any later command supersedes it).
                    self.discrete_in_background();
                }
                result
            }
            Command::SetHard { index, hard } => {
                self.constraint_exists(index)?;
                self.change(|cs| strength_mut(&mut cs[index]).hard = hard)
            }
            Command::ToggleType { index } => {
                self.constraint_exists(index)?;
                let c = self.scene.scene.constraints[index].clone();
                let other = self.counterpart(&c)?;
                self.change(|cs| cs[index] = other)
            }
            Command::SetWeight { index, weight } => {
                self.constraint_exists(index)?;
                if !(weight.is_finite() && weight > 0.0) {
                    return Err("a weight must be a positive number".into());
                }
                self.change(|cs| strength_mut(&mut cs[index]).weight = weight)
            }
            Command::SetFrame { index, frame } => {
                self.constraint_exists(index)?;
                let c = &self.scene.scene.constraints[index];
                let k = self
                    .scene
                    .character_index(c.character())
                    .ok_or("the constraint's character is missing")?;
                self.check_frame(k, frame)?;
                self.change(|cs| match &mut cs[index] {
                    scene::Constraint::PinPosition { frames, .. }
                    | scene::Constraint::PinDirection { frames, .. }
                    | scene::Constraint::RelativePosition { frames, .. }
                    | scene::Constraint::RelativeDirection { frames, .. }
                    | scene::Constraint::PropRelative { frames, .. }
                    | scene::Constraint::EndEffector { frames, .. } => {
                        if let Frames::Instant { frame: f } = frames {
                            *f = frame;
                        }
                    }
                    scene::Constraint::AbsoluteTime { frame: f, .. }
                    | scene::Constraint::Sync { frame: f, .. } => *f = frame,
                    scene::Constraint::Duration { .. } => {}
                })
            }
            Command::Annotate {
                character,
                frame,
                name,
                kind,
                joints,
                prop,
                partner,
            } => self.annotate(character, frame, &name, kind, &joints, prop, partner),
            Command::UseAnnotation {
                character,
                event,
                partner,
                prop,
            } => self.use_annotation(character, &event, partner, prop),
            Command::Move {
                characters,
                offset,
                turn_deg,
                about,
            } => self.move_characters(&characters, offset, turn_deg, about),
            Command::Duplicate { characters, offset } => {
                if !offset.iter().all(|x| x.is_finite()) {
                    return Err("the offset is not a finite vector".into());
                }
                let before = self.snapshot();
                let mut after = before.clone();
                let taken: Vec<String> = before.characters.iter().map(|c| c.name.clone()).collect();
                let mut renamed = std::collections::BTreeMap::new();
                for &k in &characters {
                    let spec = before
                        .characters
                        .get(k)
                        .ok_or_else(|| format!("no character {k}"))?;
                    let name = (2..=taken.len() + characters.len() + 2)
                        .map(|i| format!("{} {i}", spec.name))
                        .find(|n| !taken.contains(n) && !renamed.values().any(|v: &String| v == n))
                        .ok_or("no free name")?;
                    let mut copy = spec.clone();
                    copy.name.clone_from(&name);
                    // Where frame 0 stands now, moved by the offset.
                    let p0 = self.original_points(k)[0];
                    let heading = spec.placement.as_ref().map_or(0.0, |p| p.heading_deg);
                    copy.placement = Some(match &spec.placement {
                        Some(p) => scene::Placement {
                            position: [p.position[0] + offset[0], p.position[1] + offset[1]],
                            heading_deg: p.heading_deg,
                        },
                        None => scene::Placement {
                            position: [p0.x + offset[0], p0.y + offset[1]],
                            heading_deg: heading,
                        },
                    });
                    renamed.insert(spec.name.clone(), name);
                    after.characters.push(copy);
                }
                // Props carried only by characters of the group come along, moved by the offset.
                let prop_names: Vec<String> = before.props.iter().map(|p| p.name.clone()).collect();
                let mut props_renamed = std::collections::BTreeMap::new();
                for p in &before.props {
                    let carriers: Vec<&String> =
                        p.attachments.iter().flat_map(|a| &a.characters).collect();
                    if carriers.is_empty() || !carriers.iter().all(|c| renamed.contains_key(*c)) {
                        continue;
                    }
                    let name = (2..=prop_names.len() + before.props.len() + 2)
                        .map(|i| format!("{} {i}", p.name))
                        .find(|n| {
                            !prop_names.contains(n)
                                && !props_renamed.values().any(|v: &String| v == n)
                        })
                        .ok_or("no free prop name")?;
                    let mut copy = p.clone();
                    copy.name.clone_from(&name);
                    copy.placement.position[0] += offset[0];
                    copy.placement.position[1] += offset[1];
                    for a in &mut copy.attachments {
                        for c in &mut a.characters {
                            if let Some(n) = renamed.get(c.as_str()) {
                                c.clone_from(n);
                            }
                        }
                    }
                    props_renamed.insert(p.name.clone(), name);
                    after.props.push(copy);
                }
                for c in &before.constraints {
                    let mine = renamed.get(c.character());
                    let partner = match c {
                        scene::Constraint::RelativePosition { other, .. }
                        | scene::Constraint::RelativeDirection { other, .. }
                        | scene::Constraint::Sync { other, .. } => Some(renamed.get(other)),
                        scene::Constraint::PropRelative { prop, .. } => {
                            Some(props_renamed.get(prop))
                        }
                        scene::Constraint::EndEffector { target, .. } => match target {
                            scene::EffectorTarget::Prop { prop, .. } => {
                                Some(props_renamed.get(prop))
                            }
                            scene::EffectorTarget::Joint { character, .. } => {
                                Some(renamed.get(character))
                            }
                            // A world target (or a kind this editor does not know) refers to nobody
                            // it renames.
                            _ => None,
                        },
                        _ => None,
                    };
                    let (Some(new_name), true) = (mine, partner.is_none_or(|p| p.is_some())) else {
                        continue;
                    };
                    let mut copy = c.clone();
                    match &mut copy {
                        scene::Constraint::PinPosition {
                            character, target, ..
                        } => {
                            character.clone_from(new_name);
                            target[0] += offset[0];
                            target[1] += offset[1];
                        }
                        scene::Constraint::RelativePosition {
                            character, other, ..
                        }
                        | scene::Constraint::RelativeDirection {
                            character, other, ..
                        }
                        | scene::Constraint::Sync {
                            character, other, ..
                        } => {
                            character.clone_from(new_name);
                            if let Some(o) = renamed.get(other.as_str()) {
                                other.clone_from(o);
                            }
                        }
                        scene::Constraint::PinDirection { character, .. }
                        | scene::Constraint::AbsoluteTime { character, .. }
                        | scene::Constraint::Duration { character, .. } => {
                            character.clone_from(new_name);
                        }
                        scene::Constraint::PropRelative {
                            character, prop, ..
                        } => {
                            character.clone_from(new_name);
                            if let Some(p) = props_renamed.get(prop.as_str()) {
                                prop.clone_from(p);
                            }
                        }
                        scene::Constraint::EndEffector {
                            character, target, ..
                        } => {
                            character.clone_from(new_name);
                            match target {
                                scene::EffectorTarget::World(p) => {
                                    p[0] += offset[0];
                                    p[2] += offset[1];
                                }
                                scene::EffectorTarget::Prop { prop, .. } => {
                                    if let Some(p) = props_renamed.get(prop.as_str()) {
                                        prop.clone_from(p);
                                    }
                                }
                                scene::EffectorTarget::Joint { character, .. } => {
                                    if let Some(o) = renamed.get(character.as_str()) {
                                        character.clone_from(o);
                                    }
                                }
                                _ => {}
                            }
                        }
                    }
                    after.constraints.push(copy);
                }
                self.restore(after)?;
                self.undo.push(before);
                self.redo.clear();
                Ok(())
            }
            Command::Delete { index } => {
                self.constraint_exists(index)?;
                self.change(|cs| {
                    cs.remove(index);
                })
            }
            Command::Undo => {
                let Some(previous) = self.undo.pop() else {
                    return Ok(());
                };
                let now = self.snapshot();
                if let Err(e) = self.restore(previous.clone()) {
                    self.undo.push(previous);
                    return Err(e);
                }
                self.redo.push(now);
                Ok(())
            }
            Command::Redo => {
                let Some(next) = self.redo.pop() else {
                    return Ok(());
                };
                let now = self.snapshot();
                if let Err(e) = self.restore(next.clone()) {
                    self.redo.push(next);
                    return Err(e);
                }
                self.undo.push(now);
                Ok(())
            }
            Command::Import { path, position } => {
                if !position.iter().all(|x| x.is_finite()) {
                    return Err("the position is not a finite point".into());
                }
                let before = self.snapshot();
                let taken: Vec<&str> = self
                    .scene
                    .characters
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect();
                let stem = path.file_stem().map_or_else(
                    || "character".to_owned(),
                    |s| s.to_string_lossy().into_owned(),
                );
                let name = (1..=taken.len() + 1)
                    .map(|i| {
                        if i == 1 {
                            stem.clone()
                        } else {
                            format!("{stem} {i}")
                        }
                    })
                    .find(|n| !taken.contains(&n.as_str()))
                    .unwrap_or(stem);
                let clip = std::fs::canonicalize(&path)
                    .map_err(|e| format!("{}: {e}", path.display()))?
                    .to_string_lossy()
                    .into_owned();
                let mut after = before.clone();
                after.characters.push(scene::CharacterSpec {
                    name,
                    segments: vec![scene::Segment {
                        clip,
                        animation: None,
                        from: 0,
                        to: None,
                        import: scene::ImportSettings::default(),
                    }],
                    placement: Some(scene::Placement {
                        position,
                        heading_deg: 0.0,
                    }),
                    time_offset: 0.0,
                    color: None,
                });
                self.restore(after)?;
                self.undo.push(before);
                self.redo.clear();
                Ok(())
            }
            Command::LinkRange {
                character,
                frames: [a, b],
                other,
                other_frame,
                weight,
            } => {
                if b <= a {
                    return Err("a range needs its last frame after its first".into());
                }
                if !(weight.is_finite() && weight > 0.0) {
                    return Err("a weight must be a positive number".into());
                }
                self.check_frame(character, b)?;
                self.check_frame(other, other_frame + (b - a))?;
                if character == other {
                    return Err("a relative constraint needs two characters".into());
                }
                let (x, y) = (
                    self.scene.characters[character].name.clone(),
                    self.scene.characters[other].name.clone(),
                );
                self.change(|cs| {
                    cs.push(scene::Constraint::RelativePosition {
                        character: x.clone(),
                        frames: Frames::Range {
                            frames: [a, b],
                            sample_every: 10,
                        },
                        other: y.clone(),
                        other_frame,
                        offset: None,
                        strength: Strength { hard: true, weight },
                    });
                    cs.push(scene::Constraint::Sync {
                        character: x,
                        frame: a,
                        other: y,
                        other_frame,
                        offset: 0.0,
                        strength: Strength::hard(),
                    });
                })
            }
            Command::HandsOn {
                character,
                frames: [a, b],
                prop,
            } => {
                if b < a {
                    return Err("a range needs its last frame after its first".into());
                }
                self.check_frame(character, b)?;
                let spec = self
                    .scene
                    .scene
                    .props
                    .iter()
                    .find(|p| p.name == prop)
                    .ok_or_else(|| format!("no prop \"{prop}\""))?;
                let half = spec.size[0] * 0.5;
                let skeleton = &self.scene.characters[character].skeleton;
                let arms = motion_core::body::ik::arm_chains(skeleton)
                    .ok_or("the character has no arms the solver can find")?;
                let names = arms.map(|c| skeleton.names()[c.end].clone());
                let who = self.scene.characters[character].name.clone();
                self.change(|cs| {
                    for (joint, x) in names.into_iter().zip([half, -half]) {
                        cs.push(scene::Constraint::EndEffector {
                            character: who.clone(),
                            joint,
                            frames: Frames::Range {
                                frames: [a, b],
                                sample_every: 10,
                            },
                            target: scene::EffectorTarget::Prop {
                                prop: prop.clone(),
                                offset: [x, 0.0, 0.0],
                            },
                            orientation: None,
                            strength: Strength::hard(),
                        });
                    }
                })
            }
            Command::Link {
                character,
                frame,
                other,
                other_frame,
            } => {
                self.check_frame(character, frame)?;
                self.check_frame(other, other_frame)?;
                if character == other {
                    return Err("a relative constraint needs two characters".into());
                }
                let (a, b) = (
                    self.scene.characters[character].name.clone(),
                    self.scene.characters[other].name.clone(),
                );
                self.change(|cs| {
                    cs.push(scene::Constraint::RelativePosition {
                        character: a.clone(),
                        frames: Frames::Instant { frame },
                        other: b.clone(),
                        other_frame,
                        offset: None,
                        strength: Strength::hard(),
                    });
                    cs.push(scene::Constraint::Sync {
                        character: a,
                        frame,
                        other: b,
                        other_frame,
                        offset: 0.0,
                        strength: Strength::hard(),
                    });
                })
            }
            Command::Select(s) => {
                if let Some(s) = s {
                    self.check_frame(s.character, s.frame)?;
                }
                self.selection = s;
                Ok(())
            }
            Command::Seek(t) => {
                if t.is_finite() {
                    self.playhead = t.clamp(0.0, self.end_time());
                }
                Ok(())
            }
            Command::Play(p) => {
                self.playing = p;
                Ok(())
            }
        }
    }

    /// [`Command::Move`]: one undo step; the scene is resolved again (placements move the clips).
    pub(super) fn move_characters(
        &mut self,
        characters: &[usize],
        offset: [f64; 2],
        turn_deg: f64,
        about: [f64; 2],
    ) -> Result<(), CommandError> {
        if !(offset.iter().chain(&about).all(|x| x.is_finite()) && turn_deg.is_finite()) {
            return Err("the move is not finite".into());
        }
        let before = self.snapshot();
        let mut after = before.clone();
        let turn = turn_deg.to_radians();
        let (sin, cos) = turn.sin_cos();
        let centre = DVec2::from(about);
        // Headings turn +Z towards +X: a point turns the same way.
        let point = |p: [f64; 2]| -> [f64; 2] {
            let d = DVec2::from(p) - centre;
            let q = centre
                + DVec2::new(d.x * cos + d.y * sin, -d.x * sin + d.y * cos)
                + DVec2::from(offset);
            [q.x, q.y]
        };
        let vector =
            |v: [f64; 2]| -> [f64; 2] { [v[0] * cos + v[1] * sin, -v[0] * sin + v[1] * cos] };
        let mut names = Vec::new();
        for &k in characters {
            let spec = after
                .characters
                .get_mut(k)
                .ok_or_else(|| format!("no character {k}"))?;
            names.push(spec.name.clone());
            let placement = if let Some(p) = &spec.placement {
                p.clone()
            } else {
                // Where frame 0 stands and faces now.
                let c = &self.scene.characters[k];
                let path = motion_core::body::path::RootPath::extract(
                    &c.skeleton,
                    &c.clip,
                    &motion_core::body::path::PathOptions::default(),
                );
                let g = motion_core::body::splice::ground_frame(&path, 0);
                let f = g.transform_vector3(glam::DVec3::Z);
                scene::Placement {
                    position: [g.translation.x, g.translation.z],
                    heading_deg: f.x.atan2(f.z).to_degrees(),
                }
            };
            spec.placement = Some(scene::Placement {
                position: point(placement.position),
                heading_deg: placement.heading_deg + turn_deg,
            });
        }
        let ours = |c: &str| names.iter().any(|n| n == c);
        for p in &mut after.props {
            let carriers: Vec<&String> = p.attachments.iter().flat_map(|a| &a.characters).collect();
            if !carriers.is_empty() && carriers.iter().all(|c| ours(c)) {
                p.placement.position = point(p.placement.position);
                p.placement.heading_deg += turn_deg;
            }
        }
        for c in &mut after.constraints {
            if !ours(c.character()) {
                continue;
            }
            match c {
                scene::Constraint::PinPosition { target, .. } => {
                    *target = DVec2::from(point(target.to_array()));
                }
                scene::Constraint::PinDirection { direction, .. } => {
                    *direction = DVec2::from(vector(direction.to_array()));
                }
                scene::Constraint::EndEffector {
                    target: scene::EffectorTarget::World(p),
                    ..
                } => {
                    let q = point([p[0], p[2]]);
                    (p[0], p[2]) = (q[0], q[1]);
                }
                _ => {}
            }
        }
        if after == before {
            return Ok(());
        }
        self.restore(after)?;
        self.undo.push(before);
        self.redo.clear();
        Ok(())
    }

    /// Starts dragging the constraint of `character` that `find` recognises, first creating it with
    /// `make` if there is none (rebuilding the solver once); the drag is one undo step.
    pub(super) fn begin_drag_of(
        &mut self,
        character: usize,
        frame: usize,
        find: &dyn Fn(&scene::Constraint) -> bool,
        make: impl FnOnce(&Self) -> scene::Constraint,
    ) -> Result<(), CommandError> {
        self.check_frame(character, frame)?;
        let before = self.snapshot();
        if !self.scene.scene.constraints.iter().any(find) {
            let c = make(self);
            self.scene.scene.constraints.push(c);
            self.rebuild(before.constraints.clone())?;
        }
        let scene_index = self
            .scene
            .scene
            .constraints
            .iter()
            .position(find)
            .ok_or("the handle could not be made")?;
        let solver = self.solver_index(scene_index)?;
        if let Err(e) = self.edit.editor.begin_drag(solver) {
            return Err(self.edit.paths.error(&self.scene, &e, &self.file()).into());
        }
        self.drag = Some(Drag {
            scene_index,
            before,
        });
        self.selection = Some(Selection { character, frame });
        Ok(())
    }

    /// Moves the dragged constraint's target through the solver's cached factorisations and records it
    /// in the scene with `set`. The bodies follow lazily ([`EditorState::pose_at`] moves the roots of
    /// the frames it shows onto the edited path); the clips are rebuilt and refined at the release.
    pub(super) fn drag_target(
        &mut self,
        target: Target,
        set: impl FnOnce(&mut scene::Constraint),
    ) -> Result<(), CommandError> {
        let Some(drag) = &self.drag else {
            return Err("nothing is being dragged".into());
        };
        let i = drag.scene_index;
        let start = Instant::now();
        if let Err(e) = self.edit.editor.drag_to(target) {
            let e = e.clone();
            return Err(self.edit.paths.error(&self.scene, &e, &self.file()).into());
        }
        self.status.solve_ms = start.elapsed().as_secs_f64() * 1e3;
        if let Some(c) = self.scene.scene.constraints.get_mut(i) {
            set(c);
        }
        self.roots_stale = true;
        Ok(())
    }
}
