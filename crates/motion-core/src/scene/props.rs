//! Props over time: a box or a chair rests where it was placed until characters pick it up, moves with
//! them while they carry it, and rests again where they put it down (or passes to the next carriers at a
//! hand-over, when one attachment ends as the next begins).
//!
//! While attached, a prop keeps the pose it had relative to each carrier's *hold frame* at the pick-up —
//! the point between the hands that take it (the hand nearest the prop's centre, and the other hand too
//! when it is about as near: both for a box, the inner one for a chair carried by two), turned with the
//! carrier's facing only, so the box rises when the hands lift it and does not wobble with the pelvis's
//! tilt. Without hands (a skeleton with no arms found, or no hand within 27 cm of the prop's centre at the
//! pick-up: a clip whose arms do not hold it) the root stands in for them. With two carriers
//! the two predictions are averaged (positions, and rotations by slerp). End effectors then put the
//! hands exactly on it ([`crate::body::refine`]), which is what the paper's Section 4.3 pairs with a root
//! constraint near the prop.

use glam::{DAffine3, DQuat, DVec3};

use crate::body::clip::slerp_short;
use crate::body::ik::rotation_of;
use crate::scene::{LoadedScene, PropSpec};

/// A transform's ground frame: its translation and its turn about +Y (heading of its +Z axis).
#[must_use]
pub fn ground_frame(t: &DAffine3) -> DAffine3 {
    let f = t.transform_vector3(DVec3::Z);
    let yaw = f.x.atan2(f.z);
    DAffine3::from_rotation_translation(DQuat::from_rotation_y(yaw), t.translation)
}

/// World positions of a character's left and right hand (wrist joints) at a scene time, when it has
/// arms.
pub type HandsAt<'a> = &'a dyn Fn(usize, f64) -> Option<[DVec3; 2]>;

/// Which hands hold: both, or only the left (0) or right (1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Grip {
    Root,
    Both,
    One(usize),
}

/// The hold frame of a carrier: its root's ground frame moved to the holding hands.
fn hold_frame(root: &DAffine3, hands: Option<[DVec3; 2]>, grip: Grip) -> DAffine3 {
    let g = ground_frame(root);
    let point = match (grip, hands) {
        (Grip::Both, Some([l, r])) => 0.5 * (l + r),
        (Grip::One(side), Some(h)) => h[side],
        _ => return g,
    };
    DAffine3::from_rotation_translation(rotation_of(&g), point)
}

/// The hands that take a prop whose centre is at `centre`: the nearest, and the other when it is within
/// 15 cm as near; none (the root carries it) when no hand is within 27 cm of the centre — a clip whose
/// arms do not hold the prop, which end effectors then bring to it.
fn grip_for(hands: Option<[DVec3; 2]>, centre: DVec3) -> Grip {
    let Some([l, r]) = hands else {
        return Grip::Root;
    };
    let (dl, dr) = (l.distance(centre), r.distance(centre));
    if dl.min(dr) > 0.27 {
        Grip::Root
    } else if (dl - dr).abs() <= 0.15 {
        Grip::Both
    } else if dl < dr {
        Grip::One(0)
    } else {
        Grip::One(1)
    }
}

#[derive(Clone, Debug, PartialEq)]
struct Carried {
    carriers: Vec<usize>,
    grips: Vec<Grip>,
    pick_up: f64,
    put_down: f64,
    /// Prop pose in each carrier's hold frame at the pick-up.
    relative: Vec<DAffine3>,
    /// Pose at the put-down.
    end: DAffine3,
}

/// A prop's motion on the scene clock.
#[derive(Clone, Debug, PartialEq)]
pub struct PropMotion {
    /// Name of the prop.
    pub name: String,
    rest: DAffine3,
    carried: Vec<Carried>,
}

/// The rest pose of a prop as placed in the scene: on the ground (or at its `height`), facing its heading.
#[must_use]
pub fn rest_pose(spec: &PropSpec) -> DAffine3 {
    DAffine3::from_rotation_translation(
        DQuat::from_rotation_y(spec.placement.heading_deg.to_radians()),
        DVec3::new(
            spec.placement.position[0],
            spec.height,
            spec.placement.position[1],
        ),
    )
}

fn average(poses: &[DAffine3]) -> DAffine3 {
    match poses {
        [] => DAffine3::IDENTITY,
        [one] => *one,
        [a, b, ..] => DAffine3::from_rotation_translation(
            slerp_short(rotation_of(a), rotation_of(b), 0.5),
            (a.translation + b.translation) * 0.5,
        ),
    }
}

impl PropMotion {
    /// Builds the motion of `spec`; `root_at(character, t)` is that character's root (joint 0) world
    /// transform at scene time `t`, `hands_at` its hands' world positions.
    pub fn new(
        spec: &PropSpec,
        scene: &LoadedScene,
        root_at: &dyn Fn(usize, f64) -> DAffine3,
        hands_at: HandsAt<'_>,
    ) -> Self {
        let rest = rest_pose(spec);
        let half = DVec3::new(0.0, 0.5 * spec.size[1], 0.0);
        let mut carried: Vec<Carried> = Vec::new();
        let mut pose = rest;
        for a in &spec.attachments {
            let carriers: Vec<usize> = a
                .characters
                .iter()
                .filter_map(|c| scene.character_index(c))
                .collect();
            let centre = pose.transform_point3(half);
            let grips: Vec<Grip> = carriers
                .iter()
                .map(|&c| match a.hold {
                    crate::scene::Hold::Hands => grip_for(hands_at(c, a.pick_up), centre),
                    crate::scene::Hold::Root => Grip::Root,
                })
                .collect();
            let frame = |c: usize, g: Grip, t: f64| hold_frame(&root_at(c, t), hands_at(c, t), g);
            let relative: Vec<DAffine3> = carriers
                .iter()
                .zip(&grips)
                .map(|(&c, &g)| frame(c, g, a.pick_up).inverse() * pose)
                .collect();
            let end = average(
                &carriers
                    .iter()
                    .zip(&grips)
                    .zip(&relative)
                    .map(|((&c, &g), r)| frame(c, g, a.put_down) * *r)
                    .collect::<Vec<_>>(),
            );
            carried.push(Carried {
                carriers,
                grips,
                pick_up: a.pick_up,
                put_down: a.put_down,
                relative,
                end,
            });
            pose = end;
        }
        Self {
            name: spec.name.clone(),
            rest,
            carried,
        }
    }

    /// Pose at scene time `t` (`root_at` and `hands_at` as for [`PropMotion::new`]).
    #[must_use]
    pub fn pose(
        &self,
        t: f64,
        root_at: &dyn Fn(usize, f64) -> DAffine3,
        hands_at: HandsAt<'_>,
    ) -> DAffine3 {
        let mut pose = self.rest;
        for c in &self.carried {
            if t < c.pick_up {
                return pose;
            }
            if t <= c.put_down {
                let predictions: Vec<DAffine3> = c
                    .carriers
                    .iter()
                    .zip(&c.grips)
                    .zip(&c.relative)
                    .map(|((&k, &g), r)| hold_frame(&root_at(k, t), hands_at(k, t), g) * *r)
                    .collect();
                return average(&predictions);
            }
            pose = c.end;
        }
        pose
    }

    /// Whether characters carry it at time `t`.
    #[must_use]
    pub fn carried_at(&self, t: f64) -> bool {
        self.carried
            .iter()
            .any(|c| c.pick_up <= t && t <= c.put_down)
    }
}

/// The boxes a prop is drawn with, as `(centre, size)` in its frame (origin at the centre of its base):
/// a box is one; a chair is a seat at half its height, four legs under it and a backrest behind (−Z,
/// the sitter facing +Z).
#[must_use]
pub fn prop_parts(spec: &crate::scene::PropSpec) -> Vec<(DVec3, DVec3)> {
    let [w, h, d] = spec.size;
    match spec.kind {
        crate::scene::PropKind::Box => {
            vec![(DVec3::new(0.0, 0.5 * h, 0.0), DVec3::new(w, h, d))]
        }
        crate::scene::PropKind::Chair => {
            let (seat, t) = (0.5 * h, 0.04_f64.min(0.2 * w));
            let mut parts = vec![
                (DVec3::new(0.0, seat - 0.5 * t, 0.0), DVec3::new(w, t, d)),
                (
                    DVec3::new(0.0, 0.5 * (seat + h), -0.5 * (d - t)),
                    DVec3::new(w, h - seat, t),
                ),
            ];
            for (sx, sz) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                parts.push((
                    DVec3::new(sx * 0.5 * (w - t), 0.5 * (seat - t), sz * 0.5 * (d - t)),
                    DVec3::new(t, seat - t, t),
                ));
            }
            parts
        }
    }
}

/// Scene time `t` of a character whose frames played at times `old` moved to where the same fractional
/// frame plays at `new` (both increasing, one per frame); before the first frame or after the last, the
/// offset of that end carries over. With frame counts that differ (a discrete change, which
/// renumbers frames itself) or fewer than two frames, `t` is returned as it is.
#[must_use]
pub fn retime(t: f64, old: &[f64], new: &[f64]) -> f64 {
    let n = old.len();
    if n != new.len() || n < 2 || !t.is_finite() {
        return t;
    }
    if t <= old[0] {
        return t - old[0] + new[0];
    }
    if t >= old[n - 1] {
        return t - old[n - 1] + new[n - 1];
    }
    let u = crate::scene::reconstruct::frame_at_time(old, t);
    let i = (u.floor() as usize).min(n - 2);
    new[i] + (u - i as f64) * (new[i + 1] - new[i])
}

/// Seconds within which an attachment time counts as unmoved, or as on the edge of a constrained frame:
/// re-solving after discrete changes elsewhere moves pick-ups and put-downs by a few 1e-8 s, and clips
/// store a rounded frame time (0.033333333 s), both far below a frame.
pub const TIME_ROUND_OFF: f64 = 1e-6;

/// Whether a put-down at `a` and a pick-up at `b` are one hand-over (the same moment, to round-off).
#[must_use]
pub fn is_hand_over(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(1.0)
}

/// Prop attachment times follow their carriers through a change of timing: each pick-up and put-down
/// moves with the frame of its first carrier that played at it ([`retime`]; `old[k]` and `new[k]` are
/// character `k`'s frame times before and after, `index` a carrier's character index), and a hand-over
/// (a put-down at the next pick-up's time) stays one moment. So a box is put down on the frame the
/// carrier lowered it on however the carrier was retimed, and hands never reach for a box left behind.
pub fn follow_carriers(
    props: &mut [PropSpec],
    index: &dyn Fn(&str) -> Option<usize>,
    old: &[Vec<f64>],
    new: &[Vec<f64>],
) {
    for prop in props {
        let before: Vec<[f64; 2]> = prop
            .attachments
            .iter()
            .map(|a| [a.pick_up, a.put_down])
            .collect();
        let mut previous_put_down = None;
        for (j, a) in prop.attachments.iter_mut().enumerate() {
            let clock = a
                .characters
                .first()
                .and_then(|c| index(c))
                .and_then(|k| Some((old.get(k)?, new.get(k)?)));
            let map = |t: f64| clock.map_or(t, |(o, n)| retime(t, o, n));
            a.pick_up = match previous_put_down {
                Some(t) if j > 0 && is_hand_over(before[j - 1][1], before[j][0]) => t,
                _ => map(a.pick_up),
            };
            a.put_down = map(a.put_down).max(a.pick_up);
            previous_put_down = Some(a.put_down);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ground_frame_keeps_heading_and_drops_tilt() {
        let t = DAffine3::from_rotation_translation(
            DQuat::from_rotation_y(0.7) * DQuat::from_rotation_x(0.2),
            DVec3::new(1.0, 0.9, -2.0),
        );
        let g = ground_frame(&t);
        let f = g.transform_vector3(DVec3::Z);
        assert!(f.y.abs() < 1e-12);
        assert!((f.x.atan2(f.z) - 0.7).abs() < 1e-12);
        assert_eq!(g.translation, t.translation);
    }

    #[test]
    fn attachment_times_follow_their_carriers_frames() {
        use crate::scene::{Attachment, Hold, Placement, PropKind};
        let old: Vec<f64> = (0..11).map(|i| f64::from(i) * 0.1).collect();
        // Carrier 0 slowed to half speed after a 2 s delay; carrier 1 unchanged.
        let slow: Vec<f64> = old.iter().map(|t| 2.0 + 2.0 * t).collect();
        let mut props = vec![PropSpec {
            name: "box".into(),
            kind: PropKind::Box,
            size: [0.4, 0.3, 0.3],
            placement: Placement {
                position: [0.0, 0.0],
                heading_deg: 0.0,
            },
            height: 0.0,
            attachments: vec![
                Attachment {
                    characters: vec!["A".into()],
                    pick_up: 0.25,
                    put_down: 0.5,
                    hold: Hold::Hands,
                },
                Attachment {
                    characters: vec!["B".into()],
                    pick_up: 0.5,
                    put_down: 4.0,
                    hold: Hold::Hands,
                },
            ],
        }];
        let index = |c: &str| ["A", "B"].iter().position(|n| *n == c);
        follow_carriers(
            &mut props,
            &index,
            &[old.clone(), old.clone()],
            &[slow, old.clone()],
        );
        let a = &props[0].attachments;
        assert!((a[0].pick_up - 2.5).abs() < 1e-12, "{}", a[0].pick_up);
        assert!((a[0].put_down - 3.0).abs() < 1e-12, "{}", a[0].put_down);
        // The hand-over stays one moment; B's put-down past its last frame keeps its offset.
        assert!(a[1].pick_up.to_bits() == a[0].put_down.to_bits());
        assert!((a[1].put_down - 4.0).abs() < 1e-12);
        assert!(retime(0.37, &old, &old[..5]).to_bits() == 0.37_f64.to_bits());
    }
}
