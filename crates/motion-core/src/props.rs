//! Props over time: a box or a chair rests where it was placed until characters pick it up, moves with
//! them while they carry it, and rests again where they put it down (or passes to the next carriers at a
//! hand-over, when one attachment ends as the next begins).
//!
//! While attached, a prop keeps the pose it had relative to each carrier's *ground frame* at the pick-up —
//! the carrier's root position with its facing turn only, so the box does not wobble with the pelvis's
//! tilt — and with two carriers the two predictions are averaged (positions, and rotations by slerp). End
//! effectors then put the hands on it ([`crate::refine`]), which is what the paper's Section 4.3 pairs
//! with a root constraint near the prop.

use glam::{DAffine3, DQuat, DVec3};

use crate::clip::slerp_short;
use crate::ik::rotation_of;
use crate::scene::{LoadedScene, PropSpec};

/// A transform's ground frame: its translation and its turn about +Y (heading of its +Z axis).
#[must_use]
pub fn ground_frame(t: &DAffine3) -> DAffine3 {
    let f = t.transform_vector3(DVec3::Z);
    let yaw = f.x.atan2(f.z);
    DAffine3::from_rotation_translation(DQuat::from_rotation_y(yaw), t.translation)
}

#[derive(Clone, Debug, PartialEq)]
struct Carried {
    carriers: Vec<usize>,
    pick_up: f64,
    put_down: f64,
    /// Prop pose in each carrier's ground frame at the pick-up.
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
    /// transform at scene time `t`.
    pub fn new(
        spec: &PropSpec,
        scene: &LoadedScene,
        root_at: &dyn Fn(usize, f64) -> DAffine3,
    ) -> Self {
        let rest = rest_pose(spec);
        let mut carried: Vec<Carried> = Vec::new();
        let mut pose = rest;
        for a in &spec.attachments {
            let carriers: Vec<usize> = a
                .characters
                .iter()
                .filter_map(|c| scene.character_index(c))
                .collect();
            let relative: Vec<DAffine3> = carriers
                .iter()
                .map(|&c| ground_frame(&root_at(c, a.pick_up)).inverse() * pose)
                .collect();
            let end = average(
                &carriers
                    .iter()
                    .zip(&relative)
                    .map(|(&c, r)| ground_frame(&root_at(c, a.put_down)) * *r)
                    .collect::<Vec<_>>(),
            );
            carried.push(Carried {
                carriers,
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

    /// Pose at scene time `t`.
    #[must_use]
    pub fn pose(&self, t: f64, root_at: &dyn Fn(usize, f64) -> DAffine3) -> DAffine3 {
        let mut pose = self.rest;
        for c in &self.carried {
            if t < c.pick_up {
                return pose;
            }
            if t <= c.put_down {
                let predictions: Vec<DAffine3> = c
                    .carriers
                    .iter()
                    .zip(&c.relative)
                    .map(|(&k, r)| ground_frame(&root_at(k, t)) * *r)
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
}
