//! A validated joint hierarchy: names, parents and rest offsets.
//!
//! Joints are stored so that every parent precedes its children, which lets forward kinematics run as one
//! pass over the joint array (no recursion, so a 100 000-joint chain costs no stack). Readers build a
//! skeleton through [`Skeleton::new`], which checks that order once; everything else trusts it.

use glam::DVec3;

use crate::error::MotionError;

/// Most joints a skeleton may have: 100 000 (bodies have 20–150; a 100 000-joint chain still loads,
/// writes and reads back). Past it a file is taken as corrupt: every joint costs a node in a GLB and a
/// transform per frame.
pub const MAX_JOINTS: usize = 100_000;

/// A joint hierarchy in its rest pose. Lengths are in metres.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    names: Vec<String>,
    parents: Vec<Option<usize>>,
    offsets: Vec<DVec3>,
    end_sites: Vec<Option<DVec3>>,
}

impl Skeleton {
    /// Builds a skeleton from parallel arrays.
    ///
    /// `parents[j]` must be `None` for joint 0 only and `Some(p)` with `p < j` for every other joint;
    /// `end_sites[j]` is the offset of a BVH `End Site` (a bone tip with no joint of its own) under `j`.
    pub fn new(
        names: Vec<String>,
        parents: Vec<Option<usize>>,
        offsets: Vec<DVec3>,
        end_sites: Vec<Option<DVec3>>,
    ) -> Result<Self, MotionError> {
        let n = names.len();
        if n == 0 {
            return Err(MotionError::invalid("a skeleton needs at least one joint"));
        }
        if n > MAX_JOINTS {
            return Err(MotionError::invalid(format!(
                "{n} joints is more than the {MAX_JOINTS} a skeleton may have"
            )));
        }
        if parents.len() != n || offsets.len() != n || end_sites.len() != n {
            return Err(MotionError::invalid(format!(
                "skeleton arrays disagree: {n} names, {} parents, {} offsets, {} end sites",
                parents.len(),
                offsets.len(),
                end_sites.len()
            )));
        }
        for (j, parent) in parents.iter().enumerate() {
            match (j, parent) {
                (0, None) => {}
                (0, Some(_)) => return Err(MotionError::invalid("joint 0 must be the root")),
                (_, None) => {
                    return Err(MotionError::invalid(format!(
                        "joint {j} (\"{}\") has no parent: only one root is allowed",
                        names[j]
                    )));
                }
                (_, Some(p)) if *p >= j => {
                    return Err(MotionError::invalid(format!(
                        "joint {j} (\"{}\") has parent {p}, which does not precede it",
                        names[j]
                    )));
                }
                _ => {}
            }
        }
        let finite = offsets
            .iter()
            .chain(end_sites.iter().flatten())
            .all(|v| v.is_finite());
        if !finite {
            return Err(MotionError::invalid("a joint offset is not finite"));
        }
        Ok(Self {
            names,
            parents,
            offsets,
            end_sites,
        })
    }

    /// Number of joints.
    #[must_use]
    pub fn joint_count(&self) -> usize {
        self.names.len()
    }

    /// Joint names, in joint order.
    #[must_use]
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Parent of each joint (`None` for the root, joint 0).
    #[must_use]
    pub fn parents(&self) -> &[Option<usize>] {
        &self.parents
    }

    /// Rest offset of each joint from its parent, in the parent's frame (metres).
    #[must_use]
    pub fn offsets(&self) -> &[DVec3] {
        &self.offsets
    }

    /// Offset of the end site (bone tip) under each joint, if it has one.
    #[must_use]
    pub fn end_sites(&self) -> &[Option<DVec3>] {
        &self.end_sites
    }

    /// Index of the joint called `name` (exact match first, then ASCII case-insensitive).
    #[must_use]
    pub fn find(&self, name: &str) -> Option<usize> {
        self.names
            .iter()
            .position(|n| n == name)
            .or_else(|| self.names.iter().position(|n| n.eq_ignore_ascii_case(name)))
    }

    /// Children of joint `j`, in joint order.
    pub fn children(&self, j: usize) -> impl Iterator<Item = usize> + '_ {
        self.parents
            .iter()
            .enumerate()
            .filter(move |(_, p)| **p == Some(j))
            .map(|(c, _)| c)
    }

    /// `joints` and all their ancestors, sorted (parents first): the joints forward kinematics must visit
    /// to place `joints`.
    #[must_use]
    pub fn ancestors_closure(&self, joints: &[usize]) -> Vec<usize> {
        let mut keep = vec![false; self.joint_count()];
        for &j in joints {
            let mut k = Some(j);
            while let Some(x) = k {
                if x >= keep.len() || keep[x] {
                    break;
                }
                keep[x] = true;
                k = self.parents[x];
            }
        }
        (0..keep.len()).filter(|j| keep[*j]).collect()
    }

    /// Depth of the deepest joint (the root has depth 0).
    #[must_use]
    pub fn max_depth(&self) -> usize {
        let mut depth = vec![0usize; self.joint_count()];
        for j in 1..self.joint_count() {
            if let Some(p) = self.parents[j] {
                depth[j] = depth[p] + 1;
            }
        }
        depth.into_iter().max().unwrap_or(0)
    }

    /// Returns a copy with every length multiplied by `scale`.
    #[must_use]
    pub fn scaled(&self, scale: f64) -> Self {
        Self {
            names: self.names.clone(),
            parents: self.parents.clone(),
            offsets: self.offsets.iter().map(|o| *o * scale).collect(),
            end_sites: self
                .end_sites
                .iter()
                .map(|e| e.map(|o| o * scale))
                .collect(),
        }
    }

    /// The pelvis: the first joint whose name says hips or pelvis, else the root.
    ///
    /// Its ground projection is what the paper calls the motion path (Section 3.1).
    #[must_use]
    pub fn pelvis(&self) -> usize {
        let lower: Vec<String> = self.names.iter().map(|n| n.to_ascii_lowercase()).collect();
        for key in ["hips", "hip", "pelvis"] {
            if let Some(j) = lower
                .iter()
                .position(|n| n == key || n.ends_with(&format!("_{key}")))
            {
                return j;
            }
        }
        0
    }

    /// Left and right upper-leg joints (thigh or hip joint of each leg), found by name.
    ///
    /// Used to measure facing: the body's forward direction is `(left - right) × up`.
    #[must_use]
    pub fn hip_pair(&self) -> Option<(usize, usize)> {
        let find_side = |left: bool| -> Option<usize> {
            let keys = ["upleg", "thigh", "uplegroot", "hip", "leg"];
            for key in keys {
                for (j, name) in self.names.iter().enumerate() {
                    let n = name.to_ascii_lowercase();
                    if n == "hips" || n == "hip" || n.ends_with("_hip") {
                        continue;
                    }
                    if side_of(&n) == Some(left) && n.contains(key) {
                        return Some(j);
                    }
                }
            }
            None
        };
        let (mut l, mut r) = (find_side(true)?, find_side(false)?);
        if l == r {
            return None;
        }
        // A hip "joint" at the pelvis itself (CMU's 3ds Max conversion: `LHipJoint` and `RHipJoint`
        // with zero offsets, `LeftHip` below) tells no direction: walk down each side to the first
        // joints that stand apart in the rest pose.
        for _ in 0..3 {
            if self.rest_position(l).distance(self.rest_position(r)) > 1e-3 {
                return Some((l, r));
            }
            let (Some(cl), Some(cr)) = (self.children(l).next(), self.children(r).next()) else {
                break;
            };
            (l, r) = (cl, cr);
        }
        (self.rest_position(l).distance(self.rest_position(r)) > 1e-3).then_some((l, r))
    }

    /// Position of joint `j` in the rest pose (offsets summed from the root; no rotations).
    #[must_use]
    pub fn rest_position(&self, j: usize) -> DVec3 {
        let mut p = DVec3::ZERO;
        let mut at = Some(j);
        while let Some(k) = at {
            p += self.offsets[k];
            at = self.parents[k];
        }
        p
    }
}

/// Whether a lower-case joint name names the left (`Some(true)`) or right (`Some(false)`) side.
#[must_use]
pub fn side_of(lower_name: &str) -> Option<bool> {
    let n = lower_name;
    let starts = |p: &str| n.starts_with(p);
    let has = |p: &str| n.contains(p);
    if starts("left")
        || has("_left")
        || has("left_")
        || has("_l_")
        || starts("l_")
        || n.ends_with("_l")
        || has(".l")
        || starts("lhip")
        || starts("lfem")
        || starts("lup")
        || starts("lthigh")
        || (starts("l") && n.chars().nth(1).is_some_and(|c| c.is_ascii_uppercase()))
    {
        return Some(true);
    }
    if starts("right")
        || has("_right")
        || has("right_")
        || has("_r_")
        || starts("r_")
        || n.ends_with("_r")
        || has(".r")
        || starts("rhip")
        || starts("rfem")
        || starts("rup")
        || starts("rthigh")
    {
        return Some(false);
    }
    // CMU / Daz short names: "lThigh", "LeftUpLeg", "LHipJoint" were caught above; "lshldr", "rshin" here.
    if n.len() > 1 && (starts("l") || starts("r")) {
        let rest = &n[1..];
        let limb = [
            "thigh", "shin", "foot", "shldr", "forearm", "hand", "collar", "hip", "knee", "ankle",
            "toe", "femur", "tibia", "humerus", "radius", "wrist", "clavicle", "upleg", "leg",
            "arm",
        ];
        if limb.iter().any(|k| rest.starts_with(k)) {
            return Some(starts("l"));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_parent_order() {
        let err = Skeleton::new(
            vec!["a".into(), "b".into()],
            vec![None, Some(1)],
            vec![DVec3::ZERO; 2],
            vec![None; 2],
        );
        assert!(err.is_err());
    }

    #[test]
    fn sides_of_common_names() {
        for (name, side) in [
            ("LeftUpLeg", Some(true)),
            ("RightUpLeg", Some(false)),
            ("lThigh", Some(true)),
            ("rThigh", Some(false)),
            ("CC_Base_L_Thigh", Some(true)),
            ("CC_Base_R_Thigh", Some(false)),
            ("LHipJoint", Some(true)),
            ("RHipJoint", Some(false)),
            ("Spine", None),
            ("lShldr", Some(true)),
        ] {
            assert_eq!(side_of(&name.to_ascii_lowercase()), side, "{name}");
        }
    }
}
