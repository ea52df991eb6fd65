//! Changing a constraint's kind (a pin into a link, a position into a direction, …): the counterpart
//! of a scene constraint that keeps what the user meant.

#![allow(clippy::wildcard_imports)]

use super::*;

impl EditorState {
    /// The other kind of constraint `c` (see [`Command::ToggleType`]).
    pub(super) fn counterpart(
        &self,
        c: &scene::Constraint,
    ) -> Result<scene::Constraint, CommandError> {
        use scene::Constraint as C;
        let k = self
            .scene
            .character_index(c.character())
            .ok_or("the constraint's character is gone")?;
        let points = self.edited_points(k);
        // Unit tangent of character `c`'s edited path at frame `f`; where it stands still, its facing.
        let tangent = |c: usize, f: usize| {
            let p = self.edited_points(c);
            let f = f.min(p.len() - 1);
            let d = p[(f + 1).min(p.len() - 1)] - p[f.saturating_sub(1)];
            if d.length() > 1e-6 {
                return Some(d.normalize());
            }
            let facing = self
                .root_at(c, self.times(c)[f])
                .transform_vector3(glam::DVec3::Z);
            let g = DVec2::new(facing.x, facing.z);
            (g.length() > 1e-6).then(|| g.normalize())
        };
        let partner = |name: &str| self.scene.character_index(name);
        Ok(match c.clone() {
            C::PinPosition {
                character,
                frames,
                strength,
                ..
            } => {
                let f = frames.bounds().0.min(points.len() - 1);
                let (a, b) = (f.saturating_sub(1), (f + 1).min(points.len() - 1));
                let d = points[b] - points[a];
                if d.length() < 1e-9 {
                    return Err("the path does not move there: no direction to pin".into());
                }
                C::PinDirection {
                    character,
                    frames,
                    direction: d,
                    strength,
                }
            }
            C::PinDirection {
                character,
                frames,
                strength,
                ..
            } => {
                let p = points[frames.bounds().0.min(points.len() - 1)];
                C::PinPosition {
                    character,
                    frames,
                    target: p,
                    strength,
                }
            }
            C::RelativePosition {
                character,
                frames,
                other,
                other_frame,
                strength,
                ..
            } => {
                // The current angle between the two paths' directions (Eq. 2's relation as it is).
                let f = frames.bounds().0;
                let angle = partner(&other).and_then(|o| {
                    let (a, b) = (tangent(k, f)?, tangent(o, other_frame)?);
                    let d =
                        motion_core::body::path::heading(a) - motion_core::body::path::heading(b);
                    Some(d.sin().atan2(d.cos()))
                });
                C::RelativeDirection {
                    character,
                    frames,
                    other,
                    other_frame,
                    angle,
                    strength,
                }
            }
            C::RelativeDirection {
                character,
                frames,
                other,
                other_frame,
                strength,
                ..
            } => {
                // Where the character stands now in the partner's frame (Eq. 1's relation as it is).
                let f = frames.bounds().0.min(points.len() - 1);
                let offset = partner(&other).and_then(|o| {
                    let t = tangent(o, other_frame)?;
                    let q = self.edited_points(o);
                    let d = points[f] - q[other_frame.min(q.len() - 1)];
                    Some(DVec2::new(d.dot(t), d.dot(DVec2::new(t.y, -t.x))))
                });
                C::RelativePosition {
                    character,
                    frames,
                    other,
                    other_frame,
                    offset,
                    strength,
                }
            }
            C::Sync {
                character,
                frame,
                strength,
                ..
            } => C::AbsoluteTime {
                time: self.times(k)[frame.min(points.len() - 1)],
                character,
                frame,
                strength,
            },
            C::AbsoluteTime {
                character,
                frame,
                strength,
                ..
            } => {
                let t = self.times(k)[frame.min(points.len() - 1)];
                let o = (0..self.scene.characters.len())
                    .find(|&o| o != k)
                    .ok_or("a synchronisation needs another character")?;
                let fo =
                    (self.frame_at(o, t).round() as usize).min(self.edited_points(o).len() - 1);
                C::Sync {
                    character,
                    frame,
                    other: self.scene.characters[o].name.clone(),
                    other_frame: fo,
                    offset: t - self.times(o)[fo],
                    strength,
                }
            }
            C::Duration { .. } | C::PropRelative { .. } | C::EndEffector { .. } => {
                return Err(CommandError::Invalid(format!(
                    "a {} has no counterpart to change to",
                    c.kind()
                )));
            }
        })
    }
}
