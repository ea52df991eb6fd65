//! Procedural biped motion: a standard skeleton and a small, deterministic library of gait clips.
//!
//! The product ships these clips as BVH files in `assets/clips/` so that it runs without external motion
//! capture ([`write_library`] regenerates them). Every clip is sampled at [`FPS`] frames per second from
//! the same gait model, with no randomness:
//!
//! 1. **Footprints.** Steps are planned along a ground path of straight runs and circular arcs (walk,
//!    jog, turns) or listed explicitly (start and stop, side steps). A step is a stance interval
//!    `[land, lift]` of one foot at a fixed ground position and yaw; walking stances overlap (double
//!    support), jogging stances leave gaps (flight).
//! 2. **Feet.** In stance the ball of the foot (the `LeftToe` / `RightToe` joint) stays where it was
//!    planted. From the heel-off time to the lift the heel rises: the foot pitches about the ball while the
//!    toe segment stays flat on the ground, so the toes flex. In swing the foot lifts, arcs to the next
//!    footprint (horizontal travel ends before the foot comes down, so it lands vertically) and pitches
//!    back to flat.
//! 3. **Pelvis.** Its ground position and heading interpolate (monotone cubic) key poses placed in the
//!    middle of each single-support phase over the support foot, pulled part of the way towards the
//!    swing foot's path; so the pelvis progresses, sways towards the stance leg and follows the path.
//!    Its height is a nominal bob (high at mid-stance when walking, low at mid-stance when jogging),
//!    capped smoothly so that both legs reach their ankle targets with the knees never fully straight.
//! 4. **Legs.** Analytic two-bone IK (hip, knee, ankle) with the knee bending towards the walking
//!    direction puts each ankle exactly on its target; planted feet therefore do not slide.
//! 5. **Upper body.** The pelvis turns and lists with the legs, the spine counter-rotates, the head
//!    stays level and looks along the heading, the arms swing opposite to the legs (or wave).
//!
//! Conventions: metres, seconds, Y up, the ground is the XZ plane, the character faces +Z at rest (its
//! left is +X). [`foot_skating`] measures how much a planted foot slides.
//!
//! About 1 400 lines of code: the gait model (footstep planning, swing and stance, pelvis and arm
//! motion) is one model whose parts are tuned together; the annotated actions over it are in
//! `actions`.

use std::f64::consts::{FRAC_PI_2, TAU};
use std::path::{Path, PathBuf};

use glam::{DMat3, DQuat, DVec3};

use motion_core::body::clip::Clip;
use motion_core::body::skeleton::Skeleton;
use motion_core::error::MotionError;
use motion_core::io::bvh::{self, BvhWriteOptions};

mod actions;

pub use actions::{BOX_SIZE, CHAIR_SIZE, SEAT_HEIGHT, action_library, annotate};

/// Frames per second of every generated clip.
pub const FPS: f64 = 30.0;

/// Height of the `Hips` joint (the pelvis, joint 0) above the ground in the rest pose, metres.
pub const PELVIS_HEIGHT: f64 = 1.01;

/// Height of the ankle joints (`LeftFoot`, `RightFoot`) above the ground when the foot is flat, metres.
pub const ANKLE_HEIGHT: f64 = 0.08;

/// Height of the ball-of-foot joints (`LeftToe`, `RightToe`) above the ground when planted, metres.
pub const BALL_HEIGHT: f64 = 0.02;

/// A point of a foot touches the ground when it is less than this far (metres) above its own lowest
/// height in the clip (see [`foot_skating`]).
pub const CONTACT_HEIGHT: f64 = 0.02;

/// A touching point counts as planted only while its horizontal speed is below this (m/s, see
/// [`foot_skating`]). A swinging foot moves at 1–5 m/s, so this only keeps a swing that skims the ground
/// from counting as contact; the generated clips pass without it.
pub const CONTACT_SPEED: f64 = 0.5;

const THIGH: f64 = 0.45;
const SHIN: f64 = 0.43;
const HIP_OFFSET: DVec3 = DVec3::new(0.09, -0.05, 0.0);
/// Ankle to ball of the foot, in the foot's frame.
const TOE_OFFSET: DVec3 = DVec3::new(0.0, -0.06, 0.13);
/// Ball of the foot to the tip of the toes.
const TOE_TIP: DVec3 = DVec3::new(0.0, -0.02, 0.05);
/// Longest hip-to-ankle distance the IK is asked for: 99.9 % of the leg length (knee flexed ≥ 5°).
const MAX_REACH: f64 = 0.999 * (THIGH + SHIN);
/// Pelvis height when standing still (knees flexed about 10°).
const IDLE_HEIGHT: f64 = 1.0073;

// Joint indices of [`biped_skeleton`].
const HIPS: usize = 0;
const SPINE: usize = 1;
const CHEST: usize = 2;
const NECK: usize = 3;
const HEAD: usize = 4;
/// `[LeftShoulder, LeftArm, LeftForeArm, LeftHand]` and the same on the right.
const ARM_JOINTS: [[usize; 4]; 2] = [[5, 6, 7, 8], [9, 10, 11, 12]];
/// `[LeftUpLeg, LeftLeg, LeftFoot, LeftToe]` and the same on the right.
const LEG_JOINTS: [[usize; 4]; 2] = [[13, 14, 15, 16], [17, 18, 19, 20]];

/// The standard Troupe biped: 21 joints, 1.75 m tall, in metres.
///
/// Joints (parents first): `Hips` (root, the pelvis), `Spine`, `Chest`, `Neck`, `Head` (end site at the
/// top of the head); `LeftShoulder` (clavicle), `LeftArm`, `LeftForeArm`, `LeftHand` (end site at the
/// fingertips) and the same on the right; `LeftUpLeg` (hip joint), `LeftLeg` (knee), `LeftFoot`
/// (ankle), `LeftToe` (ball of the foot, end site at the toe tip) and the same on the right.
///
/// The rest pose (all rotations identity) stands upright facing +Z with the legs straight, the feet
/// flat and the arms hanging straight down at the sides — not a T-pose, so the BVH reader's T-pose
/// detector never fires on it. The root offset is the rest pelvis height ([`PELVIS_HEIGHT`]), so a rest
/// clip stands on the ground; the toe tips touch the ground and the top of the head is at 1.75 m.
#[must_use]
pub fn biped_skeleton() -> Skeleton {
    let v = DVec3::new;
    // (name, parent, offset, end site)
    let mut joints: Vec<(String, Option<usize>, DVec3, Option<DVec3>)> = vec![
        ("Hips".into(), None, v(0.0, PELVIS_HEIGHT, 0.0), None),
        ("Spine".into(), Some(HIPS), v(0.0, 0.10, 0.0), None),
        ("Chest".into(), Some(SPINE), v(0.0, 0.15, 0.0), None),
        ("Neck".into(), Some(CHEST), v(0.0, 0.24, 0.0), None),
        (
            "Head".into(),
            Some(NECK),
            v(0.0, 0.10, 0.0),
            Some(v(0.0, 0.15, 0.0)),
        ),
    ];
    for (side, x) in [("Left", 1.0), ("Right", -1.0)] {
        let base = joints.len();
        let arm = [
            ("Shoulder", Some(CHEST), v(0.03 * x, 0.19, 0.0), None),
            ("Arm", Some(base), v(0.15 * x, 0.0, 0.0), None),
            ("ForeArm", Some(base + 1), v(0.0, -0.30, 0.0), None),
            (
                "Hand",
                Some(base + 2),
                v(0.0, -0.26, 0.0),
                Some(v(0.0, -0.17, 0.0)),
            ),
        ];
        for (name, parent, offset, end) in arm {
            joints.push((format!("{side}{name}"), parent, offset, end));
        }
    }
    for (side, x) in [("Left", 1.0), ("Right", -1.0)] {
        let base = joints.len();
        let leg = [
            (
                "UpLeg",
                Some(HIPS),
                v(HIP_OFFSET.x * x, HIP_OFFSET.y, 0.0),
                None,
            ),
            ("Leg", Some(base), v(0.0, -THIGH, 0.0), None),
            ("Foot", Some(base + 1), v(0.0, -SHIN, 0.0), None),
            ("Toe", Some(base + 2), TOE_OFFSET, Some(TOE_TIP)),
        ];
        for (name, parent, offset, end) in leg {
            joints.push((format!("{side}{name}"), parent, offset, end));
        }
    }
    let parents = joints.iter().map(|j| j.1).collect();
    let offsets = joints.iter().map(|j| j.2).collect();
    let end_sites = joints.iter().map(|j| j.3).collect();
    let names = joints.into_iter().map(|j| j.0).collect();
    Skeleton::new(names, parents, offsets, end_sites)
        .expect("the biped skeleton is a valid hierarchy (checked by a unit test)")
}

// ---------------------------------------------------------------------------------------------------
// Small maths helpers.

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

fn smootherstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (x * (6.0 * x - 15.0) + 10.0)
}

/// `sin²` bump: 0 outside `[a, b]`, 1 in the middle, zero slope at both ends.
fn bump(x: f64, a: f64, b: f64) -> f64 {
    if x <= a || x >= b {
        0.0
    } else {
        (std::f64::consts::PI * (x - a) / (b - a)).sin().powi(2)
    }
}

fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

/// Forward (facing) direction for a heading `yaw` about +Y (0 faces +Z, positive turns left).
fn forward(yaw: f64) -> DVec3 {
    DVec3::new(yaw.sin(), 0.0, yaw.cos())
}

/// The character's left for a heading `yaw`.
fn leftward(yaw: f64) -> DVec3 {
    DVec3::new(yaw.cos(), 0.0, -yaw.sin())
}

/// Horizontal (XZ) part of a vector.
fn flat(v: DVec3) -> DVec3 {
    DVec3::new(v.x, 0.0, v.z)
}

/// World orientation of a foot with yaw `yaw` and pitch `pitch` (positive lifts the heel).
fn foot_rotation(yaw: f64, pitch: f64) -> DQuat {
    DQuat::from_rotation_y(yaw) * DQuat::from_rotation_x(pitch)
}

/// Rotation of a bone whose rest direction is −Y so that it points along `dir`, its rest +Z axis turned
/// as close as possible to `front`.
fn bone_frame(dir: DVec3, front: DVec3) -> DQuat {
    let y = -dir.normalize();
    let mut z = front - y * front.dot(y);
    if z.length_squared() < 1e-12 {
        z = y.any_orthonormal_vector();
    }
    let z = z.normalize();
    let x = y.cross(z);
    DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize()
}

/// Rotates unit vector `a` towards unit vector `b` by the fraction `s` of the angle between them.
fn slerp_dir(a: DVec3, b: DVec3, s: f64) -> DVec3 {
    DQuat::IDENTITY.slerp(DQuat::from_rotation_arc(a, b), s) * a
}

/// Monotone piecewise-cubic (Fritsch–Carlson, as `scipy.interpolate.PchipInterpolator`) interpolation
/// through `(t, value)` keys; constant outside the keys.
#[derive(Clone, Debug)]
struct Pchip {
    t: Vec<f64>,
    v: Vec<f64>,
    d: Vec<f64>,
}

impl Pchip {
    fn new(mut keys: Vec<(f64, f64)>) -> Self {
        keys.sort_by(|a, b| a.0.total_cmp(&b.0));
        keys.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-9);
        let t: Vec<f64> = keys.iter().map(|k| k.0).collect();
        let v: Vec<f64> = keys.iter().map(|k| k.1).collect();
        let n = t.len();
        let mut d = vec![0.0; n];
        if n == 2 {
            let slope = (v[1] - v[0]) / (t[1] - t[0]);
            d = vec![slope; 2];
        } else if n > 2 {
            let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            let delta: Vec<f64> = (0..n - 1).map(|i| (v[i + 1] - v[i]) / h[i]).collect();
            for i in 1..n - 1 {
                if delta[i - 1] * delta[i] > 0.0 {
                    let w1 = 2.0 * h[i] + h[i - 1];
                    let w2 = h[i] + 2.0 * h[i - 1];
                    d[i] = (w1 + w2) / (w1 / delta[i - 1] + w2 / delta[i]);
                }
            }
            d[0] = Self::end_slope(h[0], h[1], delta[0], delta[1]);
            d[n - 1] = Self::end_slope(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
        }
        Self { t, v, d }
    }

    fn end_slope(h0: f64, h1: f64, d0: f64, d1: f64) -> f64 {
        let d = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
        if d0 == 0.0 || d * d0 <= 0.0 {
            0.0
        } else if d0 * d1 < 0.0 && d.abs() > 3.0 * d0.abs() {
            3.0 * d0
        } else {
            d
        }
    }

    /// Value and derivative at `x`.
    fn sample(&self, x: f64) -> (f64, f64) {
        let n = self.t.len();
        if n == 0 {
            return (0.0, 0.0);
        }
        if n == 1 || x <= self.t[0] {
            return (self.v[0], 0.0);
        }
        if x >= self.t[n - 1] {
            return (self.v[n - 1], 0.0);
        }
        let i = self.t.partition_point(|&k| k <= x) - 1;
        let h = self.t[i + 1] - self.t[i];
        let s = (x - self.t[i]) / h;
        let (s2, s3) = (s * s, s * s * s);
        let (v0, v1, d0, d1) = (self.v[i], self.v[i + 1], self.d[i], self.d[i + 1]);
        let value = (2.0 * s3 - 3.0 * s2 + 1.0) * v0
            + (s3 - 2.0 * s2 + s) * h * d0
            + (3.0 * s2 - 2.0 * s3) * v1
            + (s3 - s2) * h * d1;
        let slope = (6.0 * s2 - 6.0 * s) / h * v0
            + (3.0 * s2 - 4.0 * s + 1.0) * d0
            + (6.0 * s - 6.0 * s2) / h * v1
            + (3.0 * s2 - 2.0 * s) * d1;
        (value, slope)
    }

    fn eval(&self, x: f64) -> f64 {
        self.sample(x).0
    }
}

// ---------------------------------------------------------------------------------------------------
// Gait plans.

/// One foot's stance: planted flat at `ankle` with `yaw` from `land` to `lift`.
#[derive(Clone, Copy, Debug)]
struct Stance {
    /// Ankle position with the foot flat (`y == ANKLE_HEIGHT`).
    ankle: DVec3,
    /// Foot yaw (heading plus toe-out).
    yaw: f64,
    /// Body heading while this foot supports.
    heading: f64,
    /// Touch-down time (`-inf`: planted before the clip).
    land: f64,
    /// Lift-off time (`inf`: never lifts).
    lift: f64,
    /// Time the heel starts to rise (`lift` or later: no heel-off).
    heel_off: f64,
    /// Foot pitch at lift-off, radians (heel up).
    push: f64,
}

impl Stance {
    fn ball(&self) -> DVec3 {
        self.ankle + DQuat::from_rotation_y(self.yaw) * TOE_OFFSET
    }

    fn contains(&self, t: f64) -> bool {
        self.land <= t && t <= self.lift
    }
}

/// Appearance and timing parameters of a gait.
#[derive(Clone, Copy, Debug)]
struct Style {
    /// Extra ankle lift in mid-swing, metres.
    clearance: f64,
    /// Fraction of the swing at which horizontal travel ends (the foot then comes straight down).
    swing_end: f64,
    /// Toe-up pitch of the foot in late swing, radians.
    toe_up: f64,
    /// Nominal pelvis height at mid-stance when moving at `ref_speed`.
    height: f64,
    /// Pelvis bob: height change from mid-stance to halfway between steps (negative for walks).
    bob: f64,
    /// Pelvis keys: fraction of the way from the support ankle towards the swing foot's mean position.
    lambda: f64,
    /// Pelvis keys: forward offset of the pelvis from the support ankle in single support.
    key_forward: f64,
    /// Trunk forward lean at `ref_speed`, radians.
    lean: f64,
    /// Pelvis forward tilt at `ref_speed`, radians.
    tilt: f64,
    /// Pelvis yaw towards the forward leg, radians per unit of leg forwardness.
    pelvis_turn: f64,
    /// Pelvis list (swing side drops), radians.
    list: f64,
    /// Arm swing amplitude, radians.
    arm_swing: f64,
    /// Elbow flexion at rest, radians.
    elbow: f64,
    /// Extra elbow flexion per radian of forward arm swing.
    elbow_swing: f64,
    /// Arm abduction, radians.
    abduction: f64,
    /// Speed at which the style applies fully, m/s.
    ref_speed: f64,
    /// Half a step length, metres: normalises leg forwardness.
    half_step: f64,
}

const WALK_STYLE: Style = Style {
    clearance: 0.07,
    swing_end: 0.92,
    toe_up: 0.12,
    height: 0.995,
    bob: -0.03,
    lambda: 0.25,
    key_forward: 0.085,
    lean: 0.05,
    tilt: 0.04,
    pelvis_turn: 0.08,
    list: 0.05,
    arm_swing: 0.26,
    elbow: 0.25,
    elbow_swing: 0.35,
    abduction: 0.07,
    ref_speed: 1.3,
    half_step: 0.325,
};

const JOG_STYLE: Style = Style {
    clearance: 0.16,
    swing_end: 0.97,
    toe_up: 0.10,
    height: 0.92,
    bob: 0.05,
    lambda: 0.25,
    key_forward: 0.10,
    lean: 0.12,
    tilt: 0.08,
    pelvis_turn: 0.12,
    list: 0.04,
    arm_swing: 0.5,
    elbow: 1.35,
    elbow_swing: 0.3,
    abduction: 0.12,
    ref_speed: 2.7,
    half_step: 0.475,
};

const SIDE_STYLE: Style = Style {
    clearance: 0.06,
    swing_end: 0.9,
    toe_up: 0.0,
    height: 0.99,
    bob: -0.01,
    lambda: 0.45,
    key_forward: 0.03,
    lean: 0.02,
    tilt: 0.02,
    pelvis_turn: 0.0,
    list: 0.04,
    arm_swing: 0.0,
    elbow: 0.25,
    elbow_swing: 0.0,
    abduction: 0.1,
    ref_speed: 0.6,
    half_step: 0.3,
};

/// Forward offset of the pelvis over the feet midpoint when standing.
const IDLE_FORWARD: f64 = 0.03;

/// A right-arm wave between `start` and `end` (arm raised at `start + 0.8`, lowered from `end - 0.8`).
#[derive(Clone, Copy, Debug)]
struct Wave {
    start: f64,
    end: f64,
}

/// Everything a clip is synthesised from.
#[derive(Clone, Debug)]
struct Plan {
    /// Stances of the left (0) and right (1) foot, in time order.
    feet: [Vec<Stance>; 2],
    style: Style,
    /// Seconds; the clip has `duration * FPS + 1` frames.
    duration: f64,
    /// Breathing and weight-shift sway while standing.
    idle_sway: bool,
    wave: Option<Wave>,
    /// Actions layered over the gait (crouch, lean, reaching hands, jumps); empty for plain gaits.
    actions: actions::Actions,
}

/// A ground path from the origin heading +Z: straight runs and circular arcs, extended straight beyond
/// both ends.
#[derive(Clone, Debug)]
struct GroundPath {
    /// `(length, curvature)` per segment; curvature is 1/radius, positive turning left.
    segments: Vec<(f64, f64)>,
}

impl GroundPath {
    /// Point and heading at arc length `s`.
    fn at(&self, s: f64) -> (DVec3, f64) {
        if s <= 0.0 {
            return (forward(0.0) * s, 0.0);
        }
        let (mut p, mut heading, mut rest) = (DVec3::ZERO, 0.0, s);
        for &(length, curvature) in &self.segments {
            let l = rest.min(length);
            if curvature.abs() < 1e-12 {
                p += forward(heading) * l;
            } else {
                let r = 1.0 / curvature;
                let centre = p + leftward(heading) * r;
                heading += l * curvature;
                p = centre - leftward(heading) * r;
            }
            rest -= l;
            if rest <= 0.0 {
                return (p, heading);
            }
        }
        (p + forward(heading) * rest, heading)
    }
}

/// Step timing and geometry of a periodic gait.
#[derive(Clone, Copy, Debug)]
struct GaitSpec {
    /// Step length along the path, metres.
    step: f64,
    /// Time from one foot's mid-stance to the other's, seconds.
    period: f64,
    /// Stance duration, seconds (more than `period`: double support; less: flight).
    stance: f64,
    /// Lateral offset of each footprint from the path, metres.
    width: f64,
    /// Toe-out yaw of each foot, radians.
    toe_out: f64,
    /// Heel-off duration before lift-off, seconds.
    heel_off: f64,
    /// Foot pitch at lift-off, radians.
    push: f64,
}

const WALK_SPEC: GaitSpec = GaitSpec {
    step: 0.65,
    period: 0.5,
    stance: 0.6,
    width: 0.055,
    toe_out: 0.08,
    heel_off: 0.28,
    push: 0.7,
};

const JOG_SPEC: GaitSpec = GaitSpec {
    step: 0.95,
    period: 0.35,
    stance: 0.24,
    width: 0.035,
    toe_out: 0.06,
    heel_off: 0.14,
    push: 0.75,
};

/// Sign of a side's lateral offsets: +1 for the left foot (+X), −1 for the right.
fn side_sign(side: usize) -> f64 {
    if side == 0 { 1.0 } else { -1.0 }
}

/// Marks each foot's first stance as planted since forever and its last as never lifting.
fn open_ends(feet: &mut [Vec<Stance>; 2]) {
    for stances in feet.iter_mut() {
        if let Some(first) = stances.first_mut() {
            first.land = f64::NEG_INFINITY;
        }
        if let Some(last) = stances.last_mut() {
            last.lift = f64::INFINITY;
            last.heel_off = f64::INFINITY;
            last.push = 0.0;
        }
    }
}

/// Footprints of a periodic gait along `path`: step `k` (for `k` in `steps`) has its mid-stance at
/// `k * period` and lies at arc length `k * step`; even steps are taken by foot `first` (0 left, 1
/// right).
fn path_footsteps(
    path: &GroundPath,
    spec: &GaitSpec,
    steps: std::ops::RangeInclusive<i32>,
    first: usize,
) -> [Vec<Stance>; 2] {
    let mut feet: [Vec<Stance>; 2] = [Vec::new(), Vec::new()];
    for k in steps {
        let side = usize::from((k.rem_euclid(2) == 1) != (first == 1));
        let sign = side_sign(side);
        let (p, heading) = path.at(f64::from(k) * spec.step);
        let mid = f64::from(k) * spec.period;
        let lift = mid + spec.stance / 2.0;
        feet[side].push(Stance {
            ankle: p + leftward(heading) * (spec.width * sign) + DVec3::Y * ANKLE_HEIGHT,
            yaw: heading + spec.toe_out * sign,
            heading,
            land: mid - spec.stance / 2.0,
            lift,
            heel_off: lift - spec.heel_off,
            push: spec.push,
        });
    }
    open_ends(&mut feet);
    feet
}

// ---------------------------------------------------------------------------------------------------
// Synthesis.

/// World pose of one foot at a time.
#[derive(Clone, Copy, Debug)]
struct FootState {
    ankle: DVec3,
    /// World rotation of the foot (ankle joint).
    foot: DQuat,
    /// World rotation of the toe segment.
    toe: DQuat,
    yaw: f64,
}

fn stance_state(s: &Stance, t: f64) -> FootState {
    let pitch = if t > s.heel_off && s.lift - s.heel_off > 1e-9 {
        s.push * smoothstep((t - s.heel_off) / (s.lift - s.heel_off))
    } else {
        0.0
    };
    let foot = foot_rotation(s.yaw, pitch);
    FootState {
        ankle: s.ball() - foot * TOE_OFFSET,
        foot,
        toe: foot_rotation(s.yaw, 0.0),
        yaw: s.yaw,
    }
}

/// Swing from stance `a` (lifting) to stance `b` (landing) at time `t`.
fn swing_state(a: &Stance, b: &Stance, style: &Style, t: f64) -> FootState {
    let u = ((t - a.lift) / (b.land - a.lift)).clamp(0.0, 1.0);
    // The foot turns only once the ball is off the ground, and is straight before it comes down.
    let yaw = lerp(a.yaw, b.yaw, smoothstep((u - 0.1) / 0.75));
    // The pitch holds for a moment so that the ball rises before it moves, then returns to flat with a
    // little toe-up before touch-down; the toes straighten early in swing.
    let pitch = a.push * (1.0 - smoothstep((u - 0.08) / 0.5)) - style.toe_up * bump(u, 0.3, 0.82);
    let toe_flex = -a.push * (1.0 - smoothstep(u / 0.35));
    let start = a.ball() - foot_rotation(a.yaw, a.push) * TOE_OFFSET;
    let end = b.ankle;
    // Horizontal travel ends at `swing_end` while the ankle is still just above the contact band (2 cm):
    // the foot then comes straight down, easing into the footprint.
    let end_u = style.swing_end;
    let along = smoothstep((u - 0.03) / (end_u - 0.03));
    let h = style.clearance;
    let clearance = Pchip::new(vec![
        (0.0, 0.0),
        (0.12, 0.55 * h),
        (0.35, h),
        (0.65, 0.7 * h),
        (end_u - 0.1, (0.4 * h).max(0.04)),
        (end_u, 0.022),
        (1.0, 0.0),
    ]);
    let y = lerp(start.y, end.y, smoothstep(u)) + clearance.eval(u);
    let xz = start.lerp(end, along);
    FootState {
        ankle: DVec3::new(xz.x, y, xz.z),
        foot: foot_rotation(yaw, pitch),
        toe: foot_rotation(yaw, pitch + toe_flex),
        yaw,
    }
}

fn foot_state(stances: &[Stance], style: &Style, t: f64) -> FootState {
    if let Some(s) = stances.iter().find(|s| s.contains(t)) {
        return stance_state(s, t);
    }
    for w in stances.windows(2) {
        if w[0].lift < t && t < w[1].land {
            return swing_state(&w[0], &w[1], style, t);
        }
    }
    // Before the first stance or after the last (the planners never leave such gaps): hold it.
    let held = if stances.first().is_some_and(|s| t < s.land) {
        stances.first()
    } else {
        stances.last()
    };
    held.map_or(
        FootState {
            ankle: DVec3::new(0.0, ANKLE_HEIGHT, 0.0),
            foot: DQuat::IDENTITY,
            toe: DQuat::IDENTITY,
            yaw: 0.0,
        },
        |s| stance_state(s, t),
    )
}

/// How far before the clip and after it the pelvis keys look, seconds.
const KEY_PAD: f64 = 2.0;

/// Ground position and heading of the pelvis over time, and the single-support times (one per step).
#[derive(Clone, Debug)]
struct PelvisPlan {
    x: Pchip,
    z: Pchip,
    yaw: Pchip,
    steps: Vec<f64>,
}

impl PelvisPlan {
    fn new(plan: &Plan) -> Self {
        let feet = &plan.feet;
        let style = &plan.style;
        let mut events: Vec<f64> = feet
            .iter()
            .flatten()
            .flat_map(|s| [s.land, s.lift])
            .filter(|t| t.is_finite())
            .collect();
        events.sort_by(f64::total_cmp);
        events.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        let mut bounds = vec![f64::NEG_INFINITY];
        bounds.extend(events);
        bounds.push(f64::INFINITY);
        let (mut xs, mut zs, mut yaws, mut steps) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut key = |t: f64, p: DVec3, yaw: f64| {
            xs.push((t, p.x));
            zs.push((t, p.z));
            yaws.push((t, yaw));
        };
        for w in bounds.windows(2) {
            let (a, b) = (w[0], w[1]);
            let mid = match (a.is_finite(), b.is_finite()) {
                (true, true) => 0.5 * (a + b),
                (false, true) => b - 1.0,
                (true, false) => a + 1.0,
                (false, false) => 0.0,
            };
            let stance = |side: usize| feet[side].iter().find(|s| s.contains(mid));
            match (stance(0), stance(1)) {
                (Some(l), Some(r)) => {
                    let (a, b) = (a.max(-KEY_PAD), b.min(plan.duration + KEY_PAD));
                    if b - a >= 0.6 {
                        let heading = 0.5 * (l.heading + r.heading);
                        let p = 0.5 * (l.ankle + r.ankle) + forward(heading) * IDLE_FORWARD;
                        key(a + 0.25, p, heading);
                        key(b - 0.3, p, heading);
                    }
                }
                (Some(support), None) | (None, Some(support)) => {
                    let swing_side = usize::from(stance(0).is_some());
                    let swing = feet[swing_side]
                        .windows(2)
                        .find(|w| w[0].lift <= mid && mid <= w[1].land);
                    let mean = swing.map_or(support.ankle, |w| 0.5 * (w[0].ankle + w[1].ankle));
                    let p = support.ankle
                        + flat(mean - support.ankle) * style.lambda
                        + forward(support.heading) * style.key_forward;
                    key(mid, p, support.heading);
                    steps.push(mid);
                }
                (None, None) => {}
            }
        }
        Self {
            x: Pchip::new(xs),
            z: Pchip::new(zs),
            yaw: Pchip::new(yaws),
            steps,
        }
    }

    /// 0 at mid-stance, 1 halfway between two steps (0 outside a run of steps).
    fn bob(&self, t: f64) -> f64 {
        let i = self.steps.partition_point(|&m| m <= t);
        if i == 0 || i == self.steps.len() {
            return 0.0;
        }
        let (m0, m1) = (self.steps[i - 1], self.steps[i]);
        if m1 - m0 > 1.2 {
            return 0.0;
        }
        0.5 * (1.0 - (TAU * (t - m0) / (m1 - m0)).cos())
    }
}

/// Leg IK result: world rotations of the thigh and shin.
#[derive(Clone, Copy, Debug)]
struct LegPose {
    thigh: DQuat,
    shin: DQuat,
}

/// Analytic two-bone IK: thigh and shin rotations putting the ankle at `ankle` from the hip at `hip`, the
/// knee bending towards `pole` (roughly forward). The ankle is reached exactly when
/// `|ankle - hip| <= THIGH + SHIN`.
fn solve_leg(hip: DVec3, ankle: DVec3, pole: DVec3) -> LegPose {
    let (knee, end, n) = solve_chain(hip, ankle, pole, THIGH, SHIN);
    LegPose {
        thigh: bone_frame(knee - hip, n),
        shin: bone_frame((end - knee).normalize(), n),
    }
}

/// Two-bone chain from `root` towards `target` with bone lengths `a` and `b`, the middle joint pushed
/// towards `pole`: returns the middle joint, the reached end point and the unit bend direction (the part
/// of `pole` perpendicular to the root-target line).
fn solve_chain(root: DVec3, target: DVec3, pole: DVec3, a: f64, b: f64) -> (DVec3, DVec3, DVec3) {
    let d = target - root;
    let len = d.length();
    let dir = if len > 1e-12 { d / len } else { -DVec3::Y };
    let c = len.clamp((a - b).abs() + 1e-6, (a + b) * (1.0 - 1e-12));
    let mut n = pole - dir * pole.dot(dir);
    if n.length_squared() < 1e-12 {
        n = dir.any_orthonormal_vector();
    }
    let n = n.normalize();
    let cos_root = ((a * a + c * c - b * b) / (2.0 * a * c)).clamp(-1.0, 1.0);
    let sin_root = (1.0 - cos_root * cos_root).max(0.0).sqrt();
    let middle = root + (dir * cos_root + n * sin_root) * a;
    (middle, root + dir * c, n)
}

/// Highest pelvis height at which a hip at `hip_rel` from the pelvis (ground position `pelvis_xz`)
/// still reaches `ankle` with [`MAX_REACH`].
fn reach_limit(pelvis_xz: DVec3, hip_rel: DVec3, ankle: DVec3) -> f64 {
    let dh = flat(ankle - (pelvis_xz + hip_rel)).length();
    let vertical = (MAX_REACH * MAX_REACH - dh * dh).max(0.0).sqrt();
    ankle.y + vertical - hip_rel.y
}

/// `x` capped smoothly at `cap`: unchanged up to `cap - k`, then approaching `cap` exponentially (C¹,
/// never above `cap` nor above `x`).
fn soft_cap(x: f64, cap: f64, k: f64) -> f64 {
    let knee = cap - k;
    if x <= knee {
        x
    } else {
        cap - k * (-(x - knee) / k).exp()
    }
}

/// The local rotations of one arm: `[shoulder, arm, forearm, hand]`.
fn swing_arm(side: usize, style: &Style, swing: f64, elevation: f64) -> [DQuat; 4] {
    let sign = side_sign(side);
    let elbow = (style.elbow + style.elbow_swing * swing).max(0.05);
    [
        DQuat::from_rotation_z(elevation * sign),
        DQuat::from_rotation_z(style.abduction * sign) * DQuat::from_rotation_x(-swing),
        DQuat::from_rotation_x(-elbow),
        DQuat::from_rotation_x(-0.1),
    ]
}

/// Right-arm wave: blends the arm from `rest` (its hanging rotations) to a raised, waving pose.
fn wave_arm(wave: &Wave, t: f64, rest: [DQuat; 4]) -> [DQuat; 4] {
    let raise =
        smootherstep((t - wave.start) / 0.8) * (1.0 - smootherstep((t - (wave.end - 0.8)) / 0.8));
    if raise <= 0.0 {
        return rest;
    }
    let down = -DVec3::Y;
    let upper0 = rest[1] * down;
    let fore0 = rest[1] * (rest[2] * down);
    let envelope =
        smoothstep((t - wave.start - 0.5) / 0.4) * (1.0 - smoothstep((t - wave.end + 1.0) / 0.4));
    let swing = 0.38 * envelope * (TAU * 2.0 * (t - wave.start)).sin();
    let upper1 = DVec3::new(-0.85, 0.05, 0.45).normalize();
    let fore1 = DQuat::from_rotation_z(swing) * DVec3::new(-0.15, 1.0, 0.2).normalize();
    let upper = slerp_dir(upper0, upper1, raise);
    let fore = slerp_dir(fore0, fore1, raise);
    // The elbow bends in the plane of the two bones, towards the forearm.
    let front = fore - upper * fore.dot(upper);
    let arm = bone_frame(upper, front);
    let forearm = DQuat::from_rotation_arc(down, (arm.inverse() * fore).normalize());
    let hand = DQuat::IDENTITY.slerp(DQuat::from_rotation_x(0.25), raise) * rest[3];
    [rest[0], arm, forearm, hand]
}

/// Upper-arm and forearm lengths of [`biped_skeleton`] (shoulder ball to elbow, elbow to wrist).
const UPPER_ARM: f64 = 0.30;
const FOREARM: f64 = 0.26;

/// Local rotations `[arm, forearm, hand]` of arm `side` putting the wrist (the `*Hand` joint) at
/// `target`, the elbow pushed towards `pole`, given the rest of the pose in `rot` and the pelvis at `p`
/// (analytic two-bone IK through [`solve_chain`]; the elbow is a hinge about the forearm's local X axis,
/// as in [`swing_arm`]).
/// With `soft`, a target beyond `soft` metres of the arm's full length is brought in along the line from
/// the shoulder with [`soft_cap`], so that the elbow straightens and bends again smoothly as a target
/// leaves and re-enters the arm's reach (without it, the elbow snaps straight at the edge of reach).
fn reach_arm(
    side: usize,
    rot: &[DQuat; 21],
    p: DVec3,
    target: DVec3,
    pole: DVec3,
    soft: Option<f64>,
) -> [DQuat; 3] {
    let sign = side_sign(side);
    let [shoulder, _, _, hand] = ARM_JOINTS[side];
    let spine = rot[HIPS] * rot[SPINE];
    let chest = spine * rot[CHEST];
    let chest_pos = p + rot[HIPS] * DVec3::new(0.0, 0.10, 0.0) + spine * DVec3::new(0.0, 0.15, 0.0);
    let clavicle = chest * rot[shoulder];
    let ball = chest_pos
        + chest * DVec3::new(0.03 * sign, 0.19, 0.0)
        + clavicle * DVec3::new(0.15 * sign, 0.0, 0.0);
    let target = match soft {
        Some(k) => {
            let d = target - ball;
            let len = d.length();
            let reach = soft_cap(len, UPPER_ARM + FOREARM - 1e-3, k);
            if len > 1e-9 {
                ball + d * (reach / len)
            } else {
                target
            }
        }
        None => target,
    };
    let (elbow, wrist, n) = solve_chain(ball, target, pole, UPPER_ARM, FOREARM);
    let upper = (elbow - ball).normalize();
    let fore = (wrist - elbow).normalize();
    let mut front = fore - upper * fore.dot(upper);
    if front.length_squared() < 1e-10 {
        front = -n;
    }
    let arm_world = bone_frame(upper, front);
    let forearm = DQuat::from_rotation_arc(-DVec3::Y, (arm_world.inverse() * fore).normalize());
    [clavicle.inverse() * arm_world, forearm, rot[hand]]
}

/// Samples `plan` into a clip of [`biped_skeleton`] at [`FPS`].
fn synthesize(plan: &Plan) -> Clip {
    let skeleton = biped_skeleton();
    let pelvis = PelvisPlan::new(plan);
    let style = &plan.style;
    let frames = (plan.duration * FPS).round() as usize + 1;
    let mut clip = Clip::rest(&skeleton, frames, 1.0 / FPS);
    for f in 0..frames {
        let t = f as f64 / FPS;
        let (px, vx) = pelvis.x.sample(t);
        let (pz, vz) = pelvis.z.sample(t);
        let speed = (vx * vx + vz * vz).sqrt();
        let sf = (speed / style.ref_speed).clamp(0.0, 1.0);
        let heading = pelvis.yaw.eval(t);
        let idle = if plan.idle_sway { 1.0 - sf } else { 0.0 };
        // Standing: a slow weight shift (6 s) and breathing (3 s); both loop over 6 s.
        let shift = (TAU * t / 6.0).sin();
        let breath = (TAU * t / 3.0).sin();
        let acts = &plan.actions;
        let ground = DVec3::new(px, 0.0, pz);
        let mut p = ground
            + leftward(heading) * (0.012 * shift * idle)
            + forward(heading) * (0.004 * (TAU * t / 3.0 + 0.7).sin() * idle);
        if acts.is_active() {
            p += forward(heading) * acts.shift(t);
        }
        let flight = acts.flight(t);

        let mut feet = [
            foot_state(&plan.feet[0], style, t),
            foot_state(&plan.feet[1], style, t),
        ];
        if flight.0 > 0.0 {
            for state in &mut feet {
                state.ankle.y += flight.0 + flight.1;
            }
        }
        let extra_lean = acts.lean(t);
        let side_lean = acts.side_lean(t);
        let fwd = forward(heading);
        let forwardness =
            feet.map(|s| (flat(s.ankle - p).dot(fwd) / style.half_step).clamp(-1.5, 1.5));
        let turn = -style.pelvis_turn * 0.5 * (forwardness[0] - forwardness[1]);
        let lifted = feet.map(|s| s.ankle.y - ANKLE_HEIGHT);
        let roll =
            style.list * ((lifted[1] - lifted[0]) / 0.08).clamp(-1.0, 1.0) + 0.02 * shift * idle;
        let pelvis_rot = DQuat::from_rotation_y(heading + turn)
            * DQuat::from_rotation_x(style.tilt * sf + 0.35 * extra_lean)
            * DQuat::from_rotation_z(roll + 0.3 * side_lean);

        // Height: nominal bob, capped so that both legs reach.
        let nominal = lerp(IDLE_HEIGHT, style.height, sf) + style.bob * sf * pelvis.bob(t)
            - 0.002 * idle * (1.0 - breath)
            + acts.crouch(t)
            + flight.0;
        // The cap is sharper when standing so that the knees can be nearly straight.
        let softness = lerp(0.002, 0.012, sf);
        p.y = nominal;
        for (side, state) in feet.iter().enumerate() {
            let hip_rel = pelvis_rot * (HIP_OFFSET * DVec3::new(side_sign(side), 1.0, 1.0));
            p.y = soft_cap(p.y, reach_limit(p, hip_rel, state.ankle), softness);
        }

        let mut rot = [DQuat::IDENTITY; 21];
        rot[HIPS] = pelvis_rot;
        for (side, state) in feet.iter().enumerate() {
            let [upleg, leg, foot, toe] = LEG_JOINTS[side];
            let hip = p + pelvis_rot * (HIP_OFFSET * DVec3::new(side_sign(side), 1.0, 1.0));
            let pole = (forward(heading + turn) + forward(state.yaw)).normalize();
            let pose = solve_leg(hip, state.ankle, pole);
            rot[upleg] = pelvis_rot.inverse() * pose.thigh;
            rot[leg] = pose.thigh.inverse() * pose.shin;
            rot[foot] = pose.shin.inverse() * state.foot;
            rot[toe] = state.foot.inverse() * state.toe;
        }

        // Spine counter-rotation, lean and breathing; the head looks level along the heading.
        let lean = style.lean * sf + 0.65 * extra_lean;
        rot[SPINE] = DQuat::from_rotation_y(-0.8 * turn)
            * DQuat::from_rotation_x(0.5 * lean)
            * DQuat::from_rotation_z(-0.6 * roll + 0.35 * side_lean);
        rot[CHEST] = DQuat::from_rotation_y(-0.8 * turn)
            * DQuat::from_rotation_x(0.5 * lean - 0.012 * breath * idle)
            * DQuat::from_rotation_z(-0.3 * roll + 0.35 * side_lean);
        let chest_world = pelvis_rot * rot[SPINE] * rot[CHEST];
        let gaze = DQuat::from_rotation_y(heading) * DQuat::from_rotation_x(0.05);
        let needed = chest_world.inverse() * gaze;
        rot[NECK] = DQuat::IDENTITY.slerp(needed, 0.4);
        rot[HEAD] = rot[NECK].inverse() * needed;

        // Arms swing opposite to the legs.
        let elevation = 0.015 * breath * idle;
        for side in 0..2 {
            let other = 1 - side;
            let swing =
                style.arm_swing * (0.5 * (forwardness[other] - forwardness[side])).clamp(-1.2, 1.2);
            let mut q = swing_arm(side, style, swing, elevation);
            if side == 1
                && let Some(wave) = &plan.wave
            {
                q = wave_arm(wave, t, q);
            }
            for (j, r) in ARM_JOINTS[side].iter().zip(q) {
                rot[*j] = r;
            }
            if let Some(reach) = acts.reach(side, t) {
                let frame = DQuat::from_rotation_y(heading);
                let target = ground + frame * reach.target;
                let pole = frame * reach.pole;
                let ik = reach_arm(side, &rot, p, target, pole, acts.soft_reach());
                for (k, j) in ARM_JOINTS[side].iter().enumerate().skip(1) {
                    rot[*j] = rot[*j].slerp(ik[k - 1], reach.weight);
                }
            }
        }

        clip.translations_mut(f)[HIPS] = p;
        for (dst, src) in clip.rotations_mut(f).iter_mut().zip(rot) {
            *dst = src.normalize();
        }
    }
    clip.make_rotations_continuous();
    clip
}

// ---------------------------------------------------------------------------------------------------
// The motions.

/// Standing still for 6 s: a slow weight shift from foot to foot and breathing. Loops (the last frame
/// equals the first).
#[must_use]
pub fn idle() -> Clip {
    synthesize(&standing_plan(6.0, None))
}

/// A standing right-hand wave, 5.2 s: stand, raise the arm (1.0–1.8 s), wave about four times, lower it
/// (3.6–4.4 s), stand.
#[must_use]
pub fn wave() -> Clip {
    synthesize(&standing_plan(
        5.2,
        Some(Wave {
            start: 1.0,
            end: 4.4,
        }),
    ))
}

fn standing_plan(duration: f64, wave: Option<Wave>) -> Plan {
    let foot = |side: usize| Stance {
        ankle: DVec3::new(0.1 * side_sign(side), ANKLE_HEIGHT, 0.0),
        yaw: 0.12 * side_sign(side),
        heading: 0.0,
        land: f64::NEG_INFINITY,
        lift: f64::INFINITY,
        heel_off: f64::INFINITY,
        push: 0.0,
    };
    Plan {
        feet: [vec![foot(0)], vec![foot(1)]],
        style: WALK_STYLE,
        duration,
        idle_sway: true,
        wave,
        actions: actions::Actions::default(),
    }
}

/// A straight walk at 1.3 m/s (0.65 m steps, 120 steps a minute) along +Z, 4 s: eight steps, starting
/// and ending in the same phase, so the clip loops with a 5.2 m shift.
#[must_use]
pub fn walk() -> Clip {
    let path = GroundPath {
        segments: Vec::new(),
    };
    synthesize(&Plan {
        feet: path_footsteps(&path, &WALK_SPEC, -10..=20, 0),
        style: WALK_STYLE,
        duration: 4.0,
        idle_sway: false,
        wave: None,
        actions: actions::Actions::default(),
    })
}

/// A straight jog at 2.7 m/s (0.95 m steps, about 171 steps a minute, flight between stances) along +Z,
/// 3.5 s: ten steps, looping with a 9.5 m shift.
#[must_use]
pub fn jog() -> Clip {
    let path = GroundPath {
        segments: Vec::new(),
    };
    synthesize(&Plan {
        feet: path_footsteps(&path, &JOG_SPEC, -14..=24, 0),
        style: JOG_STYLE,
        duration: 3.5,
        idle_sway: false,
        wave: None,
        actions: actions::Actions::default(),
    })
}

/// Walking at 1.2 m/s: 1.8 m straight, a 90° turn on a 1.3 m radius (about three steps), then straight;
/// 4.5 s. `left` turns towards +X (the character's left), otherwise towards −X; the two are mirror
/// images (the inside foot leads).
fn turn(left: bool) -> Clip {
    let sign = if left { 1.0 } else { -1.0 };
    let path = GroundPath {
        segments: vec![(1.8, 0.0), (1.3 * FRAC_PI_2, sign / 1.3), (10.0, 0.0)],
    };
    let spec = GaitSpec {
        step: 0.6,
        ..WALK_SPEC
    };
    synthesize(&Plan {
        feet: path_footsteps(&path, &spec, -10..=22, usize::from(!left)),
        style: Style {
            ref_speed: 1.2,
            half_step: 0.3,
            ..WALK_STYLE
        },
        duration: 4.5,
        idle_sway: false,
        wave: None,
        actions: actions::Actions::default(),
    })
}

/// Walking at 1.2 m/s and turning 90° left (towards +X) over about three steps, 4.5 s.
#[must_use]
pub fn turn_left() -> Clip {
    turn(true)
}

/// Walking at 1.2 m/s and turning 90° right (towards −X) over about three steps, 4.5 s.
#[must_use]
pub fn turn_right() -> Clip {
    turn(false)
}

/// From standing to walking and back, 7.9 s: stand 1 s, start with the right foot, build up over three
/// steps (0.30, 0.50, 0.62 m) to 1.3 m/s, four steps of 0.65 m, slow down over three steps (0.60, 0.45,
/// 0.30 m), bring the right foot beside the left and stand (about 1.2 s). 5.4 m along +Z.
#[must_use]
pub fn walk_start_stop() -> Clip {
    let lengths = [0.30, 0.50, 0.62, 0.65, 0.65, 0.65, 0.65, 0.60, 0.45, 0.30];
    let spec = WALK_SPEC;
    let swing = 2.0 * spec.period - spec.stance;
    let first_lift = 1.0;
    let m1 = first_lift + swing + spec.stance / 2.0;
    let stance_at = |side: usize, s: f64, mid: f64, next: f64| {
        let sign = side_sign(side);
        let lift = mid + spec.stance / 2.0;
        // Push-off grows with the length of this foot's next step.
        let ratio = (next / (2.0 * spec.step)).clamp(0.0, 1.0);
        Stance {
            ankle: DVec3::new(spec.width * sign, ANKLE_HEIGHT, s),
            yaw: spec.toe_out * sign,
            heading: 0.0,
            land: mid - spec.stance / 2.0,
            lift,
            heel_off: lift - spec.heel_off * (0.4 + 0.6 * ratio),
            push: spec.push * ratio,
        }
    };
    // Arc length of each step: 0 for the standing feet (index 0 = left, the right foot's start is the
    // same), then the walking steps, then the closing step beside the last one.
    let mut s = vec![0.0];
    for l in lengths {
        s.push(s[s.len() - 1] + l);
    }
    let n = lengths.len();
    s.push(s[n]);
    let mut feet: [Vec<Stance>; 2] = [Vec::new(), Vec::new()];
    // The right foot stands at s = 0 until its first step; its "step" index is -1.
    let mid = |k: usize| m1 + (k as f64 - 1.0) * spec.period;
    let right_start = stance_at(1, 0.0, m1 - 2.0 * spec.period, s[1]);
    feet[1].push(Stance {
        heel_off: right_start.lift - 0.15,
        push: 0.2,
        ..right_start
    });
    for k in 0..=n + 1 {
        let side = usize::from(k % 2 == 1);
        let next = if k + 2 <= n + 1 { s[k + 2] - s[k] } else { 0.0 };
        feet[side].push(stance_at(side, s[k], mid(k), next));
    }
    open_ends(&mut feet);
    synthesize(&Plan {
        feet,
        style: WALK_STYLE,
        duration: mid(n + 1) + 1.2,
        idle_sway: true,
        wave: None,
        actions: actions::Actions::default(),
    })
}

/// Side steps: three times lead foot out 0.4 m, trailing foot after it 0.4 m; `left` steps towards +X.
fn side_step(left: bool) -> Clip {
    let dir = if left { 1.0 } else { -1.0 };
    let (lead, trail) = if left { (0, 1) } else { (1, 0) };
    let (half_width, stride, swing, double) = (0.12, 0.4, 0.4, 0.2);
    let toe_out = 0.1;
    let stance = |side: usize, x: f64, land: f64, lift: f64| Stance {
        ankle: DVec3::new(x, ANKLE_HEIGHT, 0.0),
        yaw: toe_out * side_sign(side),
        heading: 0.0,
        land,
        lift,
        heel_off: lift - 0.12,
        push: 0.12,
    };
    let mut feet: [Vec<Stance>; 2] = [Vec::new(), Vec::new()];
    let mut x_lead = half_width * side_sign(lead);
    let mut x_trail = half_width * side_sign(trail);
    let mut t = 0.8;
    let mut lead_land = f64::NEG_INFINITY;
    let mut trail_land = f64::NEG_INFINITY;
    for _ in 0..3 {
        feet[lead].push(stance(lead, x_lead, lead_land, t));
        lead_land = t + swing;
        x_lead += stride * dir;
        feet[trail].push(stance(trail, x_trail, trail_land, lead_land + double));
        trail_land = lead_land + double + swing;
        x_trail += stride * dir;
        t = trail_land + double;
    }
    feet[lead].push(stance(lead, x_lead, lead_land, f64::INFINITY));
    feet[trail].push(stance(trail, x_trail, trail_land, f64::INFINITY));
    open_ends(&mut feet);
    synthesize(&Plan {
        feet,
        style: SIDE_STYLE,
        duration: trail_land + 1.0,
        idle_sway: true,
        wave: None,
        actions: actions::Actions::default(),
    })
}

/// Stepping sideways to the left (+X) while facing +Z: three 0.4 m side steps, 5.2 s.
#[must_use]
pub fn side_step_left() -> Clip {
    side_step(true)
}

/// Stepping sideways to the right (−X) while facing +Z: three 0.4 m side steps, 5.2 s.
#[must_use]
pub fn side_step_right() -> Clip {
    side_step(false)
}

/// Every generated clip with its file-friendly name, in a fixed order. All animate [`biped_skeleton`].
///
/// Names: `idle`, `walk`, `walk_start_stop`, `turn_left`, `turn_right`, `side_step_left`,
/// `side_step_right`, `jog`, `wave`.
#[must_use]
pub fn library() -> Vec<(String, Clip)> {
    type Make = fn() -> Clip;
    let clips: [(&str, Make); 9] = [
        ("idle", idle),
        ("walk", walk),
        ("walk_start_stop", walk_start_stop),
        ("turn_left", turn_left),
        ("turn_right", turn_right),
        ("side_step_left", side_step_left),
        ("side_step_right", side_step_right),
        ("jog", jog),
        ("wave", wave),
    ];
    clips
        .into_iter()
        .map(|(name, make)| (name.to_owned(), make()))
        .collect()
}

/// Writes every clip of [`library`] and of [`action_library`] to `dir` as `NAME.bvh` (metres, default
/// writer options), and each action clip's annotations as `NAME.events.json`, creating `dir` if needed.
/// Returns the paths written: the gait clips, then each action clip followed by its annotations.
pub fn write_library(dir: &Path) -> Result<Vec<PathBuf>, MotionError> {
    std::fs::create_dir_all(dir).map_err(|e| MotionError::io(dir, e))?;
    let skeleton = biped_skeleton();
    let options = BvhWriteOptions::default();
    let mut paths = Vec::new();
    for (name, clip) in library() {
        let path = dir.join(format!("{name}.bvh"));
        bvh::write_file(&path, &skeleton, &clip, &options)?;
        paths.push(path);
    }
    for (name, clip, notes) in action_library() {
        let path = dir.join(format!("{name}.bvh"));
        bvh::write_file(&path, &skeleton, &clip, &options)?;
        paths.push(path);
        let path = dir.join(format!("{name}.events.json"));
        notes.save(&path)?;
        paths.push(path);
    }
    Ok(paths)
}

// ---------------------------------------------------------------------------------------------------
// Measurement.

/// How much a foot slides while planted (see [`foot_skating`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FootSkating {
    /// Mean horizontal speed of the planted point over the contact frames, m/s (0 without contacts).
    pub mean_speed: f64,
    /// Largest horizontal speed of the planted point over the contact frames, m/s.
    pub max_speed: f64,
    /// Frames in which the foot is planted.
    pub contact_frames: usize,
    /// Frames in the clip.
    pub frames: usize,
}

/// Measures foot skating of the foot whose top joint is `foot_joint` (an ankle such as `LeftFoot`).
///
/// The foot is `foot_joint` with every joint below it and their end sites (for [`biped_skeleton`]: ankle,
/// ball of the foot and toe tip). A point *touches* at a frame when it is less than [`CONTACT_HEIGHT`]
/// above its own lowest height in the clip and its horizontal speed (central difference, one-sided at
/// the ends) is below [`CONTACT_SPEED`]; the foot is planted when some point touches, and its planted
/// speed is the smallest horizontal speed of the touching points. So a foot rolling over a fixed point
/// (heel-off about the ball, the ankle rising and moving forward) counts as planted and not sliding,
/// while a foot sliding as a whole counts its full speed. The result is the mean and maximum planted
/// speed over the contact frames.
///
/// This is a simple threshold detector: a foot sliding faster than [`CONTACT_SPEED`] shows up as missing
/// contacts rather than as speed, so check `contact_frames` too. A joint index out of range, a clip of
/// another skeleton or a clip of fewer than two frames gives no contacts.
#[must_use]
pub fn foot_skating(skeleton: &Skeleton, clip: &Clip, foot_joint: usize) -> FootSkating {
    let frames = clip.frame_count();
    let mut out = FootSkating {
        frames,
        ..FootSkating::default()
    };
    if foot_joint >= skeleton.joint_count() || clip.check_skeleton(skeleton).is_err() || frames < 2
    {
        return out;
    }
    // The foot's joints: `foot_joint` and its descendants (parents precede children).
    let mut in_foot = vec![false; skeleton.joint_count()];
    in_foot[foot_joint] = true;
    for j in foot_joint + 1..skeleton.joint_count() {
        if let Some(p) = skeleton.parents()[j] {
            in_foot[j] = in_foot[p];
        }
    }
    let mut world = Vec::new();
    // tracks[point][frame]
    let mut tracks: Vec<Vec<DVec3>> = Vec::new();
    for f in 0..frames {
        clip.world_transforms(skeleton, f, &mut world);
        let mut k = 0;
        for (j, w) in world.iter().enumerate() {
            if !in_foot[j] {
                continue;
            }
            let mut points = vec![w.translation];
            if let Some(e) = skeleton.end_sites()[j] {
                points.push(w.transform_point3(e));
            }
            for p in points {
                if tracks.len() <= k {
                    tracks.push(Vec::with_capacity(frames));
                }
                tracks[k].push(p);
                k += 1;
            }
        }
    }
    let lowest: Vec<f64> = tracks
        .iter()
        .map(|tr| tr.iter().map(|p| p.y).fold(f64::INFINITY, f64::min))
        .collect();
    let touches = |k: usize, f: usize| tracks[k][f].y - lowest[k] < CONTACT_HEIGHT;
    let dt = clip.frame_time();
    let (mut total, mut intervals) = (0.0, 0usize);
    for f in 0..frames {
        if (0..tracks.len()).any(|k| touches(k, f)) {
            out.contact_frames += 1;
        }
        if f + 1 == frames {
            break;
        }
        let planted = (0..tracks.len())
            .filter(|&k| touches(k, f) && touches(k, f + 1))
            .map(|k| flat(tracks[k][f + 1] - tracks[k][f]).length() / dt)
            .filter(|v| *v < CONTACT_SPEED)
            .fold(f64::INFINITY, f64::min);
        if planted.is_finite() {
            intervals += 1;
            total += planted;
            out.max_speed = out.max_speed.max(planted);
        }
    }
    if intervals > 0 {
        out.mean_speed = total / intervals as f64;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skeleton_is_valid_and_stands_175_tall() {
        let skel = biped_skeleton();
        assert_eq!(skel.joint_count(), 21);
        assert_eq!(skel.pelvis(), 0);
        assert_eq!(skel.names()[0], "Hips");
        for name in [
            "Spine",
            "Chest",
            "Neck",
            "Head",
            "LeftShoulder",
            "LeftArm",
            "LeftForeArm",
            "LeftHand",
            "RightShoulder",
            "RightArm",
            "RightForeArm",
            "RightHand",
            "LeftUpLeg",
            "LeftLeg",
            "LeftFoot",
            "LeftToe",
            "RightUpLeg",
            "RightLeg",
            "RightFoot",
            "RightToe",
        ] {
            assert!(skel.find(name).is_some(), "{name}");
        }
        let (l, r) = skel.hip_pair().unwrap();
        assert_eq!(skel.names()[l], "LeftUpLeg");
        assert_eq!(skel.names()[r], "RightUpLeg");
        let rest = Clip::rest(&skel, 1, 1.0 / FPS);
        let points = rest.world_points_with_end_sites(&skel, 0);
        let lo = points.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
        let hi = points.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
        assert!(lo.abs() < 1e-12 && (hi - 1.75).abs() < 1e-12, "{lo} {hi}");
        assert!(!bvh::is_tpose(&skel, &rest, 0));
        let mut world = Vec::new();
        rest.world_positions(&skel, 0, &mut world);
        assert!((world[LEG_JOINTS[0][2]].y - ANKLE_HEIGHT).abs() < 1e-12);
        assert!((world[LEG_JOINTS[0][3]].y - BALL_HEIGHT).abs() < 1e-12);
    }

    #[test]
    fn leg_ik_reaches_exactly_and_bends_the_knee_forward() {
        let hip = DVec3::new(0.09, 0.93, 0.0);
        for k in 0..200 {
            let a = k as f64 * 0.37;
            let dir = DVec3::new(0.1 * a.sin(), -1.0, 0.4 * (1.3 * a).sin()).normalize();
            let ankle = hip + dir * (0.5 + 0.379 * (0.5 * a).cos().abs());
            let pose = solve_leg(hip, ankle, DVec3::Z);
            let knee = hip + pose.thigh * DVec3::new(0.0, -THIGH, 0.0);
            let reached = knee + pose.shin * DVec3::new(0.0, -SHIN, 0.0);
            assert!(
                (reached - ankle).length() < 1e-9,
                "{k}: {reached} vs {ankle}"
            );
            let local = pose.thigh.inverse() * pose.shin;
            let (axis, angle) = local.to_axis_angle();
            assert!(
                angle < 1e-9 || (axis - DVec3::X).length() < 1e-6,
                "{k}: {axis}"
            );
            // The knee is in front of the hip-ankle line.
            let mid = 0.5 * (hip + ankle);
            assert!((knee - mid).z > -1e-9, "{k}");
        }
    }

    #[test]
    fn pchip_is_monotone_and_passes_through_keys() {
        let p = Pchip::new(vec![
            (0.0, 0.0),
            (1.0, 0.0),
            (2.0, 1.0),
            (3.0, 1.1),
            (4.0, 3.0),
        ]);
        let mut prev = f64::NEG_INFINITY;
        for k in 0..=400 {
            let v = p.eval(k as f64 * 0.01);
            assert!(v >= prev - 1e-12);
            prev = v;
        }
        assert!((p.eval(2.0) - 1.0).abs() < 1e-12);
        assert!(p.eval(0.5).abs() < 1e-12);
    }

    #[test]
    fn ground_path_arcs_turn_and_stay_continuous() {
        let path = GroundPath {
            segments: vec![(1.0, 0.0), (FRAC_PI_2, 1.0), (1.0, 0.0)],
        };
        let (p, h) = path.at(1.0 + FRAC_PI_2);
        assert!((h - FRAC_PI_2).abs() < 1e-12);
        assert!((p - DVec3::new(1.0, 0.0, 2.0)).length() < 1e-12, "{p}");
        let (q, _) = path.at(2.0 + FRAC_PI_2);
        assert!((q - DVec3::new(2.0, 0.0, 2.0)).length() < 1e-12, "{q}");
    }

    #[test]
    fn foot_skating_sees_a_sliding_foot() {
        let skel = biped_skeleton();
        let mut clip = idle();
        // Drag the whole standing figure sideways at 5 cm/s: both planted feet slide with it.
        for f in 0..clip.frame_count() {
            clip.translations_mut(f)[HIPS].x += 0.05 * f as f64 / FPS;
        }
        let s = foot_skating(&skel, &clip, LEG_JOINTS[0][2]);
        assert_eq!(s.contact_frames, clip.frame_count());
        assert!((s.mean_speed - 0.05).abs() < 1e-9, "{s:?}");
        assert_eq!(
            foot_skating(&skel, &clip, 99),
            FootSkating {
                frames: s.frames,
                ..Default::default()
            }
        );
    }

    #[test]
    fn looping_clips_end_where_they_start() {
        for (clip, shift) in [(idle(), 0.0), (walk(), 5.2), (jog(), 9.5)] {
            let last = clip.frame_count() - 1;
            let moved = clip.root_translation(last) - clip.root_translation(0);
            assert!((moved - DVec3::Z * shift).length() < 1e-9, "{moved}");
            for (a, b) in clip.rotations(0).iter().zip(clip.rotations(last)) {
                assert!(a.angle_between(*b) < 1e-9);
            }
        }
    }

    #[test]
    fn turns_mirror_each_other() {
        let (l, r) = (turn_left(), turn_right());
        assert_eq!(l.frame_count(), r.frame_count());
        for f in 0..l.frame_count() {
            let (a, b) = (l.root_translation(f), r.root_translation(f));
            assert!(
                (a - DVec3::new(-b.x, b.y, b.z)).length() < 1e-9,
                "frame {f}: {a} {b}"
            );
        }
    }

    #[test]
    fn generated_feet_do_not_slide() {
        let skel = biped_skeleton();
        for (name, clip) in library() {
            for leg in &LEG_JOINTS {
                for j in [leg[2], leg[3]] {
                    let s = foot_skating(&skel, &clip, j);
                    assert!(s.mean_speed < 0.01, "{name} {}: {s:?}", skel.names()[j]);
                }
            }
        }
    }
}
