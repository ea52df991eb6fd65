//! Per-frame features for frame similarity, in the style of Lee and Lee (2006).
//!
//! The distance between frames `i` and `j` is the Euclidean distance between their feature vectors,
//! `D(i, j) = ‖f_i − f_j‖`, so that the whole distance matrix is one Gram product (see
//! [`crate::graph`]). The features and their weights (a weight scales the feature so that one unit of it
//! counts as much as one radian of a joint):
//!
//! | feature | how | weight |
//! | --- | --- | --- |
//! | joint angles | local rotation matrix of every non-root joint, `‖R_i − R_j‖_F / √2 ≈ θ` | [`FeatureWeights::joint_angles`] = 1 per rad |
//! | root height | pelvis height above the ground | [`FeatureWeights::root_height`] = 3 per m (3 cm ≈ 0.1 rad: a crouch is a big change, a bob is not) |
//! | root orientation | root rotation without its facing turn (tilt and roll) | [`FeatureWeights::root_orientation`] = 1 per rad |
//! | joint velocities | central difference of the rotation matrices, per second | [`FeatureWeights::joint_velocities`] = 0.1 per rad/s (a swing at 1 rad/s against a still limb ≈ 0.1 rad) |
//! | root translation velocity | ground velocity in the facing frame and vertical velocity | [`FeatureWeights::root_velocity`] = 0.5 per m/s (walking at 1.3 m/s vs standing ≈ 0.65 rad) |
//! | root rotation velocity | turning rate of the facing | [`FeatureWeights::root_turn`] = 0.3 per rad/s |
//!
//! Everything is expressed in the character's own facing frame, so frames compare regardless of where and
//! which way the character walks: a transition may join any two similar frames, and the splice aligns the
//! ground frames ([`motion_core::body::splice`]). Joint angles dominate as in Lee and Lee; the velocity terms
//! tell a foot going down from the same foot going up, which pose alone cannot.

use glam::{DMat3, DVec2};
use motion_core::Clip;
use motion_core::body::path::RootPath;

/// Weights of the feature groups (see the module table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeatureWeights {
    /// Per radian of joint rotation.
    pub joint_angles: f64,
    /// Per metre of root height.
    pub root_height: f64,
    /// Per radian of root tilt.
    pub root_orientation: f64,
    /// Per rad/s of joint angular velocity.
    pub joint_velocities: f64,
    /// Per m/s of root velocity.
    pub root_velocity: f64,
    /// Per rad/s of turning.
    pub root_turn: f64,
}

impl Default for FeatureWeights {
    fn default() -> Self {
        Self {
            joint_angles: 1.0,
            root_height: 3.0,
            root_orientation: 1.0,
            joint_velocities: 0.1,
            root_velocity: 0.5,
            root_turn: 0.3,
        }
    }
}

/// Number of features of a skeleton with `joints` joints.
#[must_use]
pub fn feature_len(joints: usize) -> usize {
    let non_root = joints.saturating_sub(1);
    non_root * 9 * 2 + 9 + 1 + 3 + 1
}

fn push_mat(out: &mut Vec<f64>, m: &DMat3, w: f64) {
    for c in [m.x_axis, m.y_axis, m.z_axis] {
        out.extend_from_slice(&[c.x * w, c.y * w, c.z * w]);
    }
}

/// Features of every frame of `clip`, row-major (`frame_count × feature_len`), with the clip's root path.
#[must_use]
pub fn clip_features(clip: &Clip, path: &RootPath, w: &FeatureWeights) -> Vec<f64> {
    let n = clip.frame_count();
    let joints = clip.joint_count();
    let d = feature_len(joints);
    let h = clip.frame_time();
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let mats: Vec<DMat3> = (0..n)
        .flat_map(|f| {
            clip.rotations(f)
                .iter()
                .skip(1)
                .map(|q| DMat3::from_quat(*q))
                .collect::<Vec<_>>()
        })
        .collect();
    let nj = joints.saturating_sub(1);
    let mut out = Vec::with_capacity(n * d);
    for f in 0..n {
        let (a, b) = (f.saturating_sub(1), (f + 1).min(n - 1));
        let dt = ((b - a).max(1)) as f64 * h;
        for j in 0..nj {
            push_mat(&mut out, &mats[f * nj + j], w.joint_angles * s);
        }
        for j in 0..nj {
            let v = (mats[b * nj + j] - mats[a * nj + j]) * (1.0 / dt);
            push_mat(&mut out, &v, w.joint_velocities * s);
        }
        let e = &path.residuals[f];
        push_mat(&mut out, &e.matrix3, w.root_orientation * s);
        out.push(e.translation.y * w.root_height);
        // Root velocity in the facing frame of frame f.
        let v = (path.points[b] - path.points[a]) / dt;
        let psi = path.facings[f];
        let fwd = DVec2::new(psi.sin(), psi.cos());
        let left = motion_core::solver::laplacian::rot_left(fwd);
        let vy = (path.residuals[b].translation.y - path.residuals[a].translation.y) / dt;
        out.extend_from_slice(&[
            v.dot(fwd) * w.root_velocity,
            v.dot(left) * w.root_velocity,
            vy * w.root_velocity,
        ]);
        out.push((path.facings[b] - path.facings[a]) / dt * w.root_turn);
    }
    debug_assert_eq!(out.len(), n * d);
    out
}
