//! Actions layered over the gait model: crouching, leaning, reaching hands (two-bone arm IK towards
//! targets in the character's ground frame), jumps — and the clips of the paper's scenes built from them
//! (pick up, put down, carry, relay, high five, push and pushed, jump, duck walk, vault, dodge, shrink
//! back, sit down, carrying a chair with a partner), each annotated with its moments of contact
//! ([`motion_core::scene::annotation`]).
//!
//! Every action is a set of keyed curves ([`Eased`]: each key a pose, eased in and out between keys with
//! a quintic smoothstep, so every action starts and stops with zero velocity and acceleration) on the
//! clip's clock:
//! pelvis height change, pelvis forward shift, trunk forward and side lean, per-hand reach weight and
//! target, and flight phases. The targets are in the *nominal* ground frame of the pelvis plan (its
//! ground position and heading without the idle sway), so a box held in both hands keeps its place while
//! the pelvis bobs and sways under it.
//!
//! About 1 350 lines: one builder per annotated clip of the library (pick up, put down on the ground or
//! on a stack, carry, side carry, push, relay, high five, jump, duck walk, vault, …) over the shared action
//! channels above; each is short, and they are read together when a clip's timing is tuned.

use std::collections::BTreeMap;

use glam::DVec3;

use super::{
    ANKLE_HEIGHT, FPS, Plan, SIDE_STYLE, Stance, Style, WALK_STYLE, bump, forward, leftward,
    side_sign, smootherstep, synthesize,
};
use motion_core::body::clip::Clip;
use motion_core::scene::annotation::{
    ClipAnnotations, ClipEvent, EventKind, Partner, measure, root_frames, round_mm,
};

/// Keyed values eased between keys: constant before the first and after the last key, and between two
/// keys `v_i + (v_{i+1} − v_i)·s(u)` with the quintic smoothstep `s(u) = 10u³ − 15u⁴ + 6u⁵`.
#[derive(Clone, Debug)]
pub(super) struct Eased {
    keys: Vec<(f64, f64)>,
}

impl Eased {
    fn new(mut keys: Vec<(f64, f64)>) -> Self {
        keys.sort_by(|a, b| a.0.total_cmp(&b.0));
        Self { keys }
    }

    fn eval(&self, t: f64) -> f64 {
        let k = &self.keys;
        match k.len() {
            0 => 0.0,
            _ if t <= k[0].0 => k[0].1,
            n if t >= k[n - 1].0 => k[n - 1].1,
            _ => {
                let i = k.partition_point(|p| p.0 <= t) - 1;
                let (a, b) = (k[i], k[i + 1]);
                a.1 + (b.1 - a.1) * smootherstep((t - a.0) / (b.0 - a.0))
            }
        }
    }
}

/// A hand's reach at one time: blend weight (0 = the gait's own arm swing, 1 = the IK pose), wrist target
/// and elbow pole in the ground frame.
#[derive(Clone, Copy, Debug)]
pub(super) struct Reach {
    pub weight: f64,
    pub target: DVec3,
    pub pole: DVec3,
}

/// Keyed reach of one hand.
#[derive(Clone, Debug)]
struct ReachTrack {
    weight: Eased,
    target: [Eased; 3],
    pole: [Eased; 3],
}

/// A reach key: `(time, weight, target, pole)`, target and pole in the ground frame (+X left, +Z ahead).
type ReachKey = (f64, f64, [f64; 3], [f64; 3]);

impl ReachTrack {
    fn new(keys: &[ReachKey]) -> Self {
        let curve =
            |f: &dyn Fn(&ReachKey) -> f64| Eased::new(keys.iter().map(|k| (k.0, f(k))).collect());
        Self {
            weight: curve(&|k| k.1),
            target: [curve(&|k| k.2[0]), curve(&|k| k.2[1]), curve(&|k| k.2[2])],
            pole: [curve(&|k| k.3[0]), curve(&|k| k.3[1]), curve(&|k| k.3[2])],
        }
    }

    fn at(&self, t: f64) -> Option<Reach> {
        let weight = self.weight.eval(t).clamp(0.0, 1.0);
        (weight > 0.0).then(|| Reach {
            weight,
            target: DVec3::new(
                self.target[0].eval(t),
                self.target[1].eval(t),
                self.target[2].eval(t),
            ),
            pole: DVec3::new(
                self.pole[0].eval(t),
                self.pole[1].eval(t),
                self.pole[2].eval(t),
            ),
        })
    }
}

/// A flight phase: both feet off the ground from `takeoff` to `land`, the body rising `height` at the top.
#[derive(Clone, Copy, Debug)]
struct Flight {
    takeoff: f64,
    land: f64,
    height: f64,
    /// Extra lift of the feet at mid-flight (the legs tuck).
    tuck: f64,
    /// Fraction of the flight by which the tuck is undone (1: at landing; its peak is at half this).
    tuck_end: f64,
}

/// Actions layered over a gait plan; all empty by default (plain gaits).
#[derive(Clone, Debug, Default)]
pub(super) struct Actions {
    crouch: Option<Eased>,
    shift: Option<Eased>,
    lean: Option<Eased>,
    side_lean: Option<Eased>,
    reach: [Option<ReachTrack>; 2],
    flights: Vec<Flight>,
    /// Softness of the arms' reach near full length, metres (see `reach_arm`); `None` keeps the plain
    /// two-bone solution.
    soft_reach: Option<f64>,
}

#[allow(clippy::unnecessary_wraps)] // it fills the optional curves of `Actions`
fn curve(keys: &[(f64, f64)]) -> Option<Eased> {
    Some(Eased::new(keys.to_vec()))
}

impl Actions {
    /// Whether any action is set.
    pub fn is_active(&self) -> bool {
        self.crouch.is_some()
            || self.shift.is_some()
            || self.lean.is_some()
            || self.side_lean.is_some()
            || self.reach.iter().any(Option::is_some)
            || !self.flights.is_empty()
    }

    /// Pelvis height change, metres (negative lowers).
    pub fn crouch(&self, t: f64) -> f64 {
        self.crouch.as_ref().map_or(0.0, |c| c.eval(t))
    }

    /// Pelvis forward shift in the heading frame, metres.
    pub fn shift(&self, t: f64) -> f64 {
        self.shift.as_ref().map_or(0.0, |c| c.eval(t))
    }

    /// Extra trunk forward lean, radians (negative leans back).
    pub fn lean(&self, t: f64) -> f64 {
        self.lean.as_ref().map_or(0.0, |c| c.eval(t))
    }

    /// Trunk side lean, radians (positive towards the character's left).
    pub fn side_lean(&self, t: f64) -> f64 {
        self.side_lean.as_ref().map_or(0.0, |c| c.eval(t))
    }

    /// `(body rise, extra foot lift)` of a flight phase at `t`, metres (zero on the ground).
    pub fn flight(&self, t: f64) -> (f64, f64) {
        for f in &self.flights {
            if f.takeoff < t && t < f.land {
                let u = (t - f.takeoff) / (f.land - f.takeoff);
                return (
                    4.0 * f.height * u * (1.0 - u),
                    f.tuck * bump(u, 0.0, f.tuck_end),
                );
            }
        }
        (0.0, 0.0)
    }

    /// Softness of the arms' reach near full length, metres, if set.
    pub fn soft_reach(&self) -> Option<f64> {
        self.soft_reach
    }

    /// The reach of hand `side` (0 left, 1 right) at `t`, if it reaches.
    pub fn reach(&self, side: usize, t: f64) -> Option<Reach> {
        self.reach[side].as_ref().and_then(|r| r.at(t))
    }
}

// ---------------------------------------------------------------------------------------------------
// Footstep planning for the action clips.

/// Half the distance between the feet when standing, metres.
const STAND_HALF_WIDTH: f64 = 0.1;
/// Toe-out of a standing foot, radians.
const STAND_TOE_OUT: f64 = 0.12;

/// Plans footsteps one at a time: each step lifts a foot at the current time, swings it and lands it;
/// the next step starts after a double-support pause.
#[derive(Clone, Debug)]
struct Planner {
    feet: [Vec<Stance>; 2],
    time: f64,
}

impl Planner {
    /// Standing with both feet planted around the ground point `center`, facing `heading`; the first
    /// step may start at `start`.
    fn stand(center: DVec3, heading: f64, start: f64) -> Self {
        let foot = |side: usize| Stance {
            ankle: Self::foot_at(center, heading, STAND_HALF_WIDTH, side),
            yaw: heading + STAND_TOE_OUT * side_sign(side),
            heading,
            land: f64::NEG_INFINITY,
            lift: f64::INFINITY,
            heel_off: f64::INFINITY,
            push: 0.0,
        };
        Self {
            feet: [vec![foot(0)], vec![foot(1)]],
            time: start,
        }
    }

    fn foot_at(center: DVec3, heading: f64, half_width: f64, side: usize) -> DVec3 {
        let p = center + leftward(heading) * (half_width * side_sign(side));
        DVec3::new(p.x, ANKLE_HEIGHT, p.z)
    }

    fn last(&self, side: usize) -> &Stance {
        &self.feet[side][self.feet[side].len() - 1]
    }

    /// Midpoint of the two planted feet (on the ground).
    fn center(&self) -> DVec3 {
        let m = 0.5 * (self.last(0).ankle + self.last(1).ankle);
        DVec3::new(m.x, 0.0, m.z)
    }

    /// Moves foot `side` to the ground point `ankle` with `yaw`; the body heads `heading` while it
    /// supports. The foot lifts now and lands after `swing`; the next step may start `double` later.
    #[allow(clippy::too_many_arguments)]
    fn step(&mut self, side: usize, ankle: DVec3, yaw: f64, heading: f64, swing: f64, double: f64) {
        let lift = self.time;
        let prev = self.feet[side]
            .last_mut()
            .expect("a planner foot always has a stance");
        // Push-off grows with how far forward the foot goes.
        let ratio = ((ankle - prev.ankle).dot(forward(heading)) / 1.3).clamp(0.0, 1.0);
        prev.lift = lift;
        prev.heel_off = (lift - 0.28 * (0.4 + 0.6 * ratio)).max(prev.land + 0.05);
        prev.push = 0.7 * ratio;
        let land = lift + swing;
        self.feet[side].push(Stance {
            ankle: DVec3::new(ankle.x, ANKLE_HEIGHT, ankle.z),
            yaw,
            heading,
            land,
            lift: f64::INFINITY,
            heel_off: f64::INFINITY,
            push: 0.0,
        });
        self.time = land + double;
    }

    /// Walks straight along `heading` with the given step lengths (negative walks backwards), foot
    /// `first` first, then brings the trailing foot beside the leading one. Swing 0.4 s, double support
    /// 0.1 s (two steps a second).
    fn walk(&mut self, lengths: &[f64], first: usize, heading: f64) {
        self.walk_timed(lengths, first, heading, 0.4, 0.1);
    }

    fn walk_timed(&mut self, lengths: &[f64], first: usize, heading: f64, swing: f64, double: f64) {
        let start = self.center();
        let mut s = 0.0;
        let mut side = first;
        for &l in lengths {
            s += l;
            let c = start + forward(heading) * s;
            let yaw = heading + 0.08 * side_sign(side);
            self.step(
                side,
                Self::foot_at(c, heading, 0.055, side),
                yaw,
                heading,
                swing,
                double,
            );
            side = 1 - side;
        }
        // Close: the trailing foot beside the leading one, standing width.
        let c = start + forward(heading) * s;
        let (lead, trail) = (1 - side, side);
        let yaw = heading + STAND_TOE_OUT * side_sign(trail);
        self.step(
            trail,
            Self::foot_at(c, heading, STAND_HALF_WIDTH, trail),
            yaw,
            heading,
            swing,
            double,
        );
        // The leading foot keeps its walking footprint; a small adjustment to standing width.
        let yaw = heading + STAND_TOE_OUT * side_sign(lead);
        self.step(
            lead,
            Self::foot_at(c, heading, STAND_HALF_WIDTH, lead),
            yaw,
            heading,
            0.3,
            double,
        );
    }

    /// Turns on the spot by `angle` radians (positive turns left) in `steps` steps, the foot on the inside
    /// of the turn first. Returns the new heading.
    fn pivot(&mut self, from_heading: f64, angle: f64, steps: usize) -> f64 {
        let center = self.center();
        let mut side = usize::from(angle < 0.0);
        let mut heading = from_heading;
        for k in 0..steps {
            heading = from_heading + angle * (k + 1) as f64 / steps as f64;
            let yaw = heading + STAND_TOE_OUT * side_sign(side);
            self.step(
                side,
                Self::foot_at(center, heading, STAND_HALF_WIDTH, side),
                yaw,
                heading,
                0.35,
                0.12,
            );
            side = 1 - side;
        }
        // Both feet end at the final heading.
        let last = steps % 2 == 1;
        if last || steps == 0 {
            let yaw = heading + STAND_TOE_OUT * side_sign(side);
            self.step(
                side,
                Self::foot_at(center, heading, STAND_HALF_WIDTH, side),
                yaw,
                heading,
                0.35,
                0.12,
            );
        }
        heading
    }

    fn finish(self) -> [Vec<Stance>; 2] {
        self.feet
    }
}

// ---------------------------------------------------------------------------------------------------
// Poses shared by the clips (ground frame: +X left, +Y up, +Z ahead; side sign +1 left, −1 right).

/// Wrist targets holding a box in both hands in front of the body (the box's sides between the hands).
const CARRY: [f64; 3] = [0.21, 1.04, 0.32];
/// Reaching both hands forward to give or take a box.
const OFFER: [f64; 3] = [0.21, 1.02, 0.46];
/// Size of the boxes of the scenes: width between the hands, height, depth.
pub const BOX_SIZE: [f64; 3] = [0.36, 0.44, 0.32];
/// Height of the grip above the box's base (the upper part of its sides).
const GRIP: f64 = 0.28;
/// Size of the chair: width, height of the backrest top, depth; its seat is at [`SEAT_HEIGHT`].
pub const CHAIR_SIZE: [f64; 3] = [0.46, 0.9, 0.46];
/// Seat height of the chair, metres.
pub const SEAT_HEIGHT: f64 = 0.46;
/// Lateral distance from a chair carrier's root to the chair's centre.
const CHAIR_SIDE: f64 = 0.5;

fn side_target(side: usize, t: [f64; 3]) -> [f64; 3] {
    [t[0] * side_sign(side), t[1], t[2]]
}

/// Elbow pole for holding something in front: out, down and back.
fn hold_pole(side: usize) -> [f64; 3] {
    [0.6 * side_sign(side), -0.6, -0.5]
}

/// Both hands through the same keyed targets `(time, weight, target)` (target given for the left hand,
/// mirrored for the right).
fn both_hands(keys: &[(f64, f64, [f64; 3])]) -> [Option<ReachTrack>; 2] {
    [0, 1].map(|side| {
        let k: Vec<ReachKey> = keys
            .iter()
            .map(|&(t, w, target)| (t, w, side_target(side, target), hold_pole(side)))
            .collect();
        Some(ReachTrack::new(&k))
    })
}

/// Near the body, where a hand starts and ends a reach (the weight is 0 there, so this only shapes the
/// path of the target while the weight rises).
const LOW: [f64; 3] = [0.2, 0.62, 0.12];

fn plan(feet: [Vec<Stance>; 2], style: Style, duration: f64, actions: Actions) -> Plan {
    Plan {
        feet,
        style,
        duration,
        idle_sway: true,
        wave: None,
        actions,
    }
}

// ---------------------------------------------------------------------------------------------------
// Annotations.

/// How an event locates its prop.
#[derive(Clone, Copy, Debug)]
enum PropAt {
    /// A box held between the two hands: its base centre is below their midpoint by the grip height.
    BetweenHands,
    /// A prop offset from one hand: `offset` is the hand's position in the prop's frame (the prop facing
    /// the character's way).
    FromHand(&'static str, [f64; 3], [f64; 3]),
    /// On the ground under a joint, offset `(x, z)` from it in the ground frame.
    UnderJoint(&'static str, [f64; 2], [f64; 3]),
    /// A box pushed by both hands on its back edge: its base centre on the ground, `ahead` metres in
    /// front of the hands' midpoint.
    AheadOfHands(f64),
}

#[derive(Clone, Debug)]
struct EventSpec {
    name: &'static str,
    kind: EventKind,
    time: f64,
    joints: &'static [&'static str],
    prop: Option<PropAt>,
    partner: Option<Partner>,
}

const HANDS: &[&str] = &["LeftHand", "RightHand"];

fn event(
    name: &'static str,
    kind: EventKind,
    time: f64,
    joints: &'static [&'static str],
) -> EventSpec {
    EventSpec {
        name,
        kind,
        time,
        joints,
        prop: None,
        partner: None,
    }
}

fn with_prop(mut e: EventSpec, prop: PropAt) -> EventSpec {
    e.prop = Some(prop);
    e
}

fn with_partner(mut e: EventSpec, offset: [f64; 2], heading_deg: f64) -> EventSpec {
    e.partner = Some(Partner {
        offset,
        heading_deg,
    });
    e
}

/// Measures the events on the synthesised clip (positions from forward kinematics of the clip itself).
fn annotate_events(name: &str, clip: &Clip, specs: &[EventSpec]) -> ClipAnnotations {
    let skeleton = super::biped_skeleton();
    let frames = root_frames(&skeleton, clip);
    let events = specs
        .iter()
        .map(|s| {
            let frame = (s.time * FPS).round() as usize;
            let mut joints: Vec<&str> = s.joints.to_vec();
            if matches!(s.prop, Some(PropAt::BetweenHands)) {
                joints.extend(HANDS.iter().filter(|h| !s.joints.contains(h)));
            }
            let mut e: ClipEvent =
                measure(&skeleton, clip, &frames, s.name, s.kind, frame, &joints);
            let at = |j: &str| e.joints.get(j).map(|p| DVec3::from_array(*p));
            let (prop, size) = match s.prop {
                Some(PropAt::BetweenHands) => match (at("LeftHand"), at("RightHand")) {
                    (Some(l), Some(r)) => (Some(0.5 * (l + r) - DVec3::Y * GRIP), Some(BOX_SIZE)),
                    _ => (None, None),
                },
                Some(PropAt::FromHand(hand, offset, size)) => {
                    (at(hand).map(|h| h - DVec3::from_array(offset)), Some(size))
                }
                Some(PropAt::AheadOfHands(ahead)) => match (at("LeftHand"), at("RightHand")) {
                    (Some(l), Some(r)) => {
                        let m = 0.5 * (l + r);
                        (Some(DVec3::new(m.x, 0.0, m.z + ahead)), Some(BOX_SIZE))
                    }
                    _ => (None, None),
                },
                Some(PropAt::UnderJoint(joint, d, size)) => (
                    at(joint).map(|j| DVec3::new(j.x + d[0], 0.0, j.z + d[1])),
                    Some(size),
                ),
                None => (None, None),
            };
            e.prop = prop.map(round_mm);
            e.prop_size = size;
            e.partner = s.partner;
            e.joints = e
                .joints
                .into_iter()
                .filter(|(k, _)| s.joints.contains(&k.as_str()))
                .collect::<BTreeMap<_, _>>();
            e
        })
        .collect();
    ClipAnnotations {
        version: motion_core::scene::annotation::ANNOTATION_VERSION,
        clip: format!("{name}.bvh"),
        frame_rate: FPS,
        events,
    }
}

// ---------------------------------------------------------------------------------------------------
// The clips.

/// A squat to a box on the ground 0.5 m ahead and back up, standing still: down over 0.8–1.8 s, held
/// to 2.3 s, up by 3.4 s, the trunk ending at `end_lean`; the hands through `reach` (left-hand targets),
/// and the moment of contact `event` at 2.1 s.
fn squat_to_the_ground(
    end_lean: f64,
    reach: &[(f64, f64, [f64; 3])],
    event: EventSpec,
) -> (Plan, Vec<EventSpec>) {
    let feet = Planner::stand(DVec3::ZERO, 0.0, f64::INFINITY).finish();
    let actions = Actions {
        crouch: curve(&[(0.8, 0.0), (1.8, -0.54), (2.3, -0.54), (3.4, 0.0)]),
        shift: curve(&[(0.8, 0.0), (1.8, -0.16), (2.3, -0.16), (3.4, 0.0)]),
        lean: curve(&[(0.8, 0.0), (1.8, 1.2), (2.3, 1.2), (3.4, end_lean)]),
        reach: both_hands(reach),
        ..Actions::default()
    };
    (
        plan(feet, WALK_STYLE, 4.5, actions),
        vec![with_prop(event, PropAt::BetweenHands)],
    )
}

/// Where the hands take a box on the ground: its sides, at the grip height.
const GROUND_GRIP: [f64; 3] = [0.21, GRIP, 0.45];

/// Standing, crouching to a box on the ground 0.5 m ahead, grasping it (2.1 s) and standing up with it
/// held in front; 4.5 s.
fn pick_up() -> (Plan, Vec<EventSpec>) {
    squat_to_the_ground(
        0.04,
        &[
            (0.9, 0.0, LOW),
            (1.8, 1.0, GROUND_GRIP),
            (2.3, 1.0, GROUND_GRIP),
            (3.4, 1.0, CARRY),
        ],
        event("grasp", EventKind::Grasp, 2.1, HANDS),
    )
}

/// The reverse of [`pick_up`]: holding a box, crouching, setting it down 0.5 m ahead (release at 2.1 s),
/// standing up; 4.5 s.
fn put_down() -> (Plan, Vec<EventSpec>) {
    squat_to_the_ground(
        0.0,
        &[
            (0.8, 1.0, CARRY),
            (1.8, 1.0, GROUND_GRIP),
            (2.2, 1.0, GROUND_GRIP),
            (3.3, 0.0, LOW),
        ],
        event("release", EventKind::Release, 2.1, HANDS),
    )
}

/// Setting a held box down on top of a stack whose top is `height` metres up, 0.5 m ahead (release at
/// 2.1 s), and standing up; 4.5 s. The crouch and lean are [`put_down`]'s scaled by how far below the
/// carrying height the box goes (none at all for a stack two boxes high); the trunk leans a little
/// more for the forward reach.
fn put_down_on(height: f64) -> (Plan, Vec<EventSpec>) {
    let k = (1.0 - height / (CARRY[1] - GRIP)).clamp(0.0, 1.0);
    let grip = [GROUND_GRIP[0], GRIP + height, GROUND_GRIP[2]];
    let feet = Planner::stand(DVec3::ZERO, 0.0, f64::INFINITY).finish();
    let (crouch, shift, lean) = (-0.54 * k, -0.16 * k, 1.2 * k + 0.15 * (1.0 - k));
    let actions = Actions {
        crouch: curve(&[(0.8, 0.0), (1.8, crouch), (2.3, crouch), (3.4, 0.0)]),
        shift: curve(&[(0.8, 0.0), (1.8, shift), (2.3, shift), (3.4, 0.0)]),
        lean: curve(&[(0.8, 0.0), (1.8, lean), (2.3, lean), (3.4, 0.0)]),
        reach: both_hands(&[
            (0.8, 1.0, CARRY),
            (1.8, 1.0, grip),
            (2.2, 1.0, grip),
            (3.3, 0.0, LOW),
        ]),
        ..Actions::default()
    };
    (
        plan(feet, WALK_STYLE, 4.5, actions),
        vec![with_prop(
            event("release", EventKind::Release, 2.1, HANDS),
            PropAt::BetweenHands,
        )],
    )
}

/// Where the hands push a box: on its back edge, at its top.
const PUSH_HANDS: [f64; 3] = [0.14, 0.42, 0.52];

/// Pushing a box along the ground: standing behind it, bending to put both hands on its back edge
/// (`contact` at 1.2 s), walking it 1.6 m ahead bent over in short slow steps, letting go (`release`)
/// and stepping back upright; about 7 s. The box rides with the pusher's root (its attachment holds by
/// the root), so it slides on the ground instead of bobbing with the hands.
fn push_box() -> (Plan, Vec<EventSpec>) {
    let contact = 1.2;
    let mut planner = Planner::stand(DVec3::ZERO, 0.0, contact + 0.3);
    planner.walk_timed(&[0.25, 0.35, 0.35, 0.35, 0.3], 0, 0.0, 0.45, 0.2);
    let stop = planner.time;
    let release = stop + 0.3;
    planner.time = release + 0.4;
    planner.walk(&[-0.3, -0.25], 1, 0.0);
    let end = planner.time;
    let (crouch, lean) = (-0.38, 1.05);
    let actions = Actions {
        reach: both_hands(&[
            (0.3, 0.0, LOW),
            (contact, 1.0, PUSH_HANDS),
            (release, 1.0, PUSH_HANDS),
            (release + 0.7, 0.0, LOW),
        ]),
        crouch: curve(&[
            (0.3, 0.0),
            (contact, crouch),
            (release, crouch),
            (release + 0.9, 0.0),
        ]),
        lean: curve(&[
            (0.3, 0.0),
            (contact, lean),
            (release, lean),
            (release + 0.9, 0.0),
        ]),
        ..Actions::default()
    };
    let ahead = 0.5 * BOX_SIZE[2] + 0.01;
    let events = vec![
        with_prop(
            event("contact", EventKind::Push, contact, HANDS),
            PropAt::AheadOfHands(ahead),
        ),
        with_prop(
            event("release", EventKind::Release, release, HANDS),
            PropAt::AheadOfHands(ahead),
        ),
    ];
    (
        plan(planner.finish(), WALK_STYLE, end + 1.0, actions),
        events,
    )
}

/// Walking at 1.1 m/s with a box held in both hands, 4 s, looping (eight 0.55 m steps).
fn carry() -> (Plan, Vec<EventSpec>) {
    let path = super::GroundPath {
        segments: Vec::new(),
    };
    let spec = super::GaitSpec {
        step: 0.55,
        ..super::WALK_SPEC
    };
    let actions = Actions {
        reach: both_hands(&[(0.0, 1.0, CARRY), (4.0, 1.0, CARRY)]),
        ..Actions::default()
    };
    let style = Style {
        ref_speed: 1.1,
        half_step: 0.275,
        ..WALK_STYLE
    };
    let mut p = plan(
        super::path_footsteps(&path, &spec, -10..=20, 0),
        style,
        4.0,
        actions,
    );
    p.idle_sway = false;
    (
        p,
        vec![with_prop(
            event("hold", EventKind::Contact, 0.0, HANDS),
            PropAt::BetweenHands,
        )],
    )
}

/// One member of a box relay: standing facing +Z with the hands out, taking a box at 1.2 s, turning
/// round on the spot, walking 3.4 m towards −Z with it, stopping and holding it out; another takes it
/// at the `give` event; the arms come down.
fn relay() -> (Plan, Vec<EventSpec>) {
    let receive = 1.2;
    let mut planner = Planner::stand(DVec3::ZERO, 0.0, 1.7);
    let heading = planner.pivot(0.0, std::f64::consts::PI, 4);
    let turned = planner.time;
    planner.time += 0.1;
    planner.walk(&[0.3, 0.5, 0.6, 0.6, 0.6, 0.5, 0.3], 0, heading);
    let stop = planner.time;
    let give = stop + 0.9;
    let actions = Actions {
        reach: both_hands(&[
            (0.2, 0.0, LOW),
            (0.9, 1.0, OFFER),
            (receive, 1.0, OFFER),
            (receive + 0.5, 1.0, CARRY),
            (stop - 0.2, 1.0, CARRY),
            (give - 0.1, 1.0, OFFER),
            (give, 1.0, OFFER),
            (give + 0.9, 0.0, LOW),
        ]),
        lean: curve(&[
            (0.6, 0.0),
            (receive, 0.12),
            (receive + 0.6, 0.0),
            (stop, 0.0),
            (give, 0.12),
            (give + 0.8, 0.0),
        ]),
        // Knees a little bent while turning on the spot, so the first lift of each foot is gentle.
        crouch: curve(&[
            (1.3, 0.0),
            (1.7, -0.04),
            (turned - 0.1, -0.04),
            (turned + 0.3, 0.0),
        ]),
        ..Actions::default()
    };
    let events = vec![
        with_partner(
            with_prop(
                event("receive", EventKind::Grasp, receive, HANDS),
                PropAt::BetweenHands,
            ),
            [0.9, 0.0],
            180.0,
        ),
        with_partner(
            with_prop(
                event("give", EventKind::Release, give, HANDS),
                PropAt::BetweenHands,
            ),
            [0.9, 0.0],
            180.0,
        ),
    ];
    (
        plan(planner.finish(), WALK_STYLE, give + 2.0, actions),
        events,
    )
}

/// Walking at 1.2 m/s, raising the right hand and slapping a passer-by's (right shoulder to right
/// shoulder) at 2.5 s, walking on; 5 s.
fn high_five() -> (Plan, Vec<EventSpec>) {
    let path = super::GroundPath {
        segments: Vec::new(),
    };
    let spec = super::GaitSpec {
        step: 0.6,
        ..super::WALK_SPEC
    };
    let slap = 2.5;
    let hand = [-0.3, 1.62, 0.3];
    let pole = [-0.9, -0.3, -0.3];
    let rest = [-0.22, 0.9, 0.1];
    let right = ReachTrack::new(&[
        (1.5, 0.0, rest, pole),
        (2.25, 1.0, hand, pole),
        (2.65, 1.0, hand, pole),
        (3.5, 0.0, rest, pole),
    ]);
    let actions = Actions {
        reach: [None, Some(right)],
        side_lean: curve(&[(1.6, 0.0), (slap, -0.06), (3.4, 0.0)]),
        ..Actions::default()
    };
    let style = Style {
        ref_speed: 1.2,
        half_step: 0.3,
        ..WALK_STYLE
    };
    let mut p = plan(
        super::path_footsteps(&path, &spec, -10..=24, 0),
        style,
        5.0,
        actions,
    );
    p.idle_sway = false;
    // The partner walks the other way, 0.6 m to the right: both right hands meet at [-0.3, 1.62, 0.3].
    let events = vec![with_partner(
        event("slap", EventKind::Slap, slap, &["RightHand"]),
        [0.6, -0.6],
        180.0,
    )];
    (p, events)
}

/// Walking up (four steps), stopping and shoving someone standing 0.7 m ahead with both hands at 2.9 s,
/// drawing back; 5 s.
fn push() -> (Plan, Vec<EventSpec>) {
    let mut planner = Planner::stand(DVec3::ZERO, 0.0, 0.5);
    planner.walk(&[0.3, 0.5, 0.5, 0.3], 1, 0.0);
    let hit = planner.time + 0.4;
    let chest = [0.17, 1.3, 0.6];
    let actions = Actions {
        reach: both_hands(&[
            (hit - 0.9, 0.0, LOW),
            (hit - 0.45, 1.0, [0.17, 1.25, 0.3]),
            (hit, 1.0, chest),
            (hit + 0.15, 1.0, chest),
            (hit + 1.0, 0.0, LOW),
        ]),
        lean: curve(&[
            (hit - 0.6, 0.0),
            (hit - 0.3, -0.05),
            (hit, 0.22),
            (hit + 0.9, 0.0),
        ]),
        shift: curve(&[(hit - 0.4, 0.0), (hit, 0.06), (hit + 0.9, 0.0)]),
        ..Actions::default()
    };
    let events = vec![with_partner(
        event("push", EventKind::Push, hit, HANDS),
        [0.85, 0.0],
        180.0,
    )];
    (
        plan(planner.finish(), WALK_STYLE, hit + 2.0, actions),
        events,
    )
}

/// Standing, shoved in the chest at 1.5 s: the trunk snaps back, the arms fly up, two quick steps
/// backwards, regaining balance; 4.5 s.
fn pushed() -> (Plan, Vec<EventSpec>) {
    let hit = 1.5;
    let mut planner = Planner::stand(DVec3::ZERO, 0.0, hit + 0.08);
    planner.walk_timed(&[-0.4, -0.35], 1, 0.0, 0.3, 0.05);
    let flail = [0.34, 1.15, 0.05];
    let actions = Actions {
        lean: curve(&[
            (hit - 0.1, 0.0),
            (hit + 0.15, -0.32),
            (hit + 0.6, -0.2),
            (hit + 1.6, 0.0),
        ]),
        crouch: curve(&[(hit, 0.0), (hit + 0.3, -0.05), (hit + 1.2, 0.0)]),
        reach: [0, 1].map(|side| {
            let pole = [0.2 * side_sign(side), -0.2, -1.0];
            Some(ReachTrack::new(&[
                (hit, 0.0, side_target(side, LOW), pole),
                (hit + 0.45, 0.75, side_target(side, flail), pole),
                (hit + 0.8, 0.55, side_target(side, flail), pole),
                (hit + 1.6, 0.0, side_target(side, LOW), pole),
            ]))
        }),
        ..Actions::default()
    };
    let events = vec![with_partner(
        event("hit", EventKind::Hit, hit, &["Chest"]),
        [0.85, 0.0],
        180.0,
    )];
    (plan(planner.finish(), WALK_STYLE, 4.5, actions), events)
}

/// Standing at the origin facing +Z, both feet leave the ground together at `takeoff` (heels up `heel`
/// seconds before, pushing off by `push`) and land side by side `ahead` metres forward at `land`: the
/// footsteps of a standing jump or vault.
fn two_footed_leap(ahead: f64, takeoff: f64, land: f64, heel: f64, push: f64) -> [Vec<Stance>; 2] {
    let mut planner = Planner::stand(DVec3::ZERO, 0.0, takeoff);
    let at = DVec3::new(0.0, 0.0, ahead);
    for side in [0, 1] {
        let p = Planner::foot_at(at, 0.0, STAND_HALF_WIDTH, side);
        planner.time = takeoff;
        planner.step(
            side,
            p,
            STAND_TOE_OUT * side_sign(side),
            0.0,
            land - takeoff,
            0.0,
        );
    }
    let mut feet = planner.finish();
    for f in &mut feet {
        f[0].heel_off = takeoff - heel;
        f[0].push = push;
    }
    feet
}

/// A standing jump 0.8 m forward: crouch, swing the arms, take off at 1.5 s, 0.25 m up, land at 2.0 s,
/// absorb and stand; 4 s.
fn jump() -> (Plan, Vec<EventSpec>) {
    let (takeoff, land) = (1.5, 2.0);
    let feet = two_footed_leap(0.8, takeoff, land, 0.18, 0.75);
    let arms = [0.24, 1.45, 0.4];
    let actions = Actions {
        crouch: curve(&[
            (0.6, 0.0),
            (1.2, -0.22),
            (takeoff, 0.0),
            (land, 0.0),
            (land + 0.22, -0.2),
            (3.0, 0.0),
        ]),
        lean: curve(&[
            (0.6, 0.0),
            (1.2, 0.4),
            (takeoff, 0.12),
            (land, 0.08),
            (land + 0.22, 0.35),
            (3.0, 0.0),
        ]),
        reach: both_hands(&[
            (1.0, 0.0, LOW),
            (takeoff, 0.85, arms),
            (land - 0.1, 0.85, arms),
            (land + 0.6, 0.0, LOW),
        ]),
        flights: vec![Flight {
            takeoff,
            land,
            height: 0.25,
            tuck: 0.12,
            tuck_end: 1.0,
        }],
        ..Actions::default()
    };
    let events = vec![
        event(
            "takeoff",
            EventKind::Takeoff,
            takeoff,
            &["LeftToe", "RightToe"],
        ),
        event("land", EventKind::Land, land, &["LeftFoot", "RightFoot"]),
    ];
    (plan(feet, WALK_STYLE, 4.0, actions), events)
}

/// Where the vault's hands go down: on a crouching back `VAULT_AHEAD` metres in front of the standing
/// vaulter.
const VAULT_AHEAD: f64 = 0.85;
/// Height of the vault's wrists on the back they push off, metres.
const VAULT_PLANT: f64 = 0.8;
/// Speed of the back under the vault's hands, to the vaulter's left (a duck-walker walking by), m/s.
const VAULT_DRIFT: f64 = 0.8;

/// A squat vault over a crouching person's back from a standstill (the paper's adventure: "jumps over
/// the green character"): crouch and bend forward, both hands down at 1.38 s on a back 0.85 m ahead
/// that walks by to the vaulter's left at 0.8 m/s (wrists 0.2 m apart, the left 0.87 m up and the right
/// 0.76 m, where the back rises towards the walker's head; the hands move with it), take off at 1.45 s
/// pushing on them, the body rising 0.55 m and held back early in the flight, the knees pulled up to the
/// chest over the back (the toes reach 1.1 m), the hands off at 1.5 s and up for balance, land 1.5 m
/// ahead at 2.1 s, absorb and stand; 4 s.
fn vault() -> (Plan, Vec<EventSpec>) {
    let (plant, takeoff, release, land) = (1.38, 1.45, 1.5, 2.1);
    let feet = two_footed_leap(1.5, takeoff, land, 0.15, 0.8);
    let mut plan = plan(feet, WALK_STYLE, 4.0, Actions::default());
    // The hands stay where they were put on the back while the pelvis moves on: their targets (in the
    // pelvis's moving ground frame) go back as it goes forward.
    let pelvis = super::PelvisPlan::new(&plan);
    // They go down on a back that walks on to the vaulter's left at `VAULT_DRIFT` and move with it.
    // The back rises to the vaulter's left (towards the duck-walker's head): the left hand goes down
    // higher than the right.
    let on_back = |t: f64, side: usize| {
        let z = VAULT_AHEAD - pelvis.z.sample(t).0;
        let y = VAULT_PLANT + [0.06, -0.12][side];
        let [x, y, z] = side_target(side, [0.1, y, z]);
        [x + VAULT_DRIFT * (t - plant), y, z]
    };
    let balance = [0.26, 1.5, 0.45];
    plan.actions = Actions {
        // The push on the hands turns the run of the body upwards: the pelvis keeps back early in the
        // flight and catches up by the landing.
        shift: curve(&[(takeoff, 0.0), (takeoff + 0.18, -0.2), (land - 0.05, 0.0)]),
        crouch: curve(&[
            (0.7, 0.0),
            (1.3, -0.24),
            (takeoff, -0.1),
            (land, 0.0),
            (land + 0.22, -0.24),
            (3.3, 0.0),
        ]),
        lean: curve(&[
            (0.7, 0.0),
            (1.3, 0.8),
            (takeoff, 0.55),
            (release + 0.15, 0.45),
            (land, 0.15),
            (land + 0.22, 0.4),
            (3.3, 0.0),
        ]),
        reach: [0, 1].map(|side| {
            let pole = [0.7 * side_sign(side), 0.2, -0.7];
            Some(ReachTrack::new(&[
                (0.8, 0.0, side_target(side, LOW), pole),
                (plant, 1.0, on_back(plant, side), pole),
                (release, 1.0, on_back(release, side), pole),
                (
                    release + 0.15,
                    1.0,
                    side_target(side, [0.22, 1.0, 0.75]),
                    pole,
                ),
                (release + 0.5, 0.8, side_target(side, balance), pole),
                (land + 0.1, 0.7, side_target(side, balance), pole),
                (land + 0.8, 0.0, side_target(side, LOW), pole),
            ]))
        }),
        flights: vec![Flight {
            takeoff,
            land,
            height: 0.55,
            tuck: 0.45,
            tuck_end: 0.85,
        }],
        // The arms straighten pushing off and bend again in the air: softly, never snapping.
        soft_reach: Some(0.08),
        ..Actions::default()
    };
    let events = vec![
        event("plant", EventKind::Contact, plant, HANDS),
        event(
            "takeoff",
            EventKind::Takeoff,
            takeoff,
            &["LeftToe", "RightToe"],
        ),
        event("release", EventKind::Release, release, HANDS),
        event("land", EventKind::Land, land, &["LeftFoot", "RightFoot"]),
    ];
    (plan, events)
}

/// Walking crouched low (pelvis 0.42 m down, the trunk bent well forward, the back about 0.9 m up) in
/// short 0.44 m steps at 0.8 m/s, as under a low beam; 4.4 s, looping.
fn duck_walk() -> (Plan, Vec<EventSpec>) {
    let path = super::GroundPath {
        segments: Vec::new(),
    };
    let spec = super::GaitSpec {
        step: 0.44,
        period: 0.55,
        stance: 0.7,
        width: 0.08,
        heel_off: 0.2,
        push: 0.4,
        ..super::WALK_SPEC
    };
    let actions = Actions {
        crouch: curve(&[(0.0, -0.4)]),
        lean: curve(&[(0.0, 1.15)]),
        // The arms held forward over the knees, out of the way of anyone vaulting its back.
        reach: [0, 1].map(|side| {
            let (at, pole) = (side_target(side, [0.2, 0.62, 0.5]), hold_pole(side));
            Some(ReachTrack::new(&[(0.0, 1.0, at, pole)]))
        }),
        ..Actions::default()
    };
    let style = Style {
        ref_speed: 0.8,
        half_step: 0.22,
        clearance: 0.06,
        arm_swing: 0.15,
        elbow: 0.6,
        ..WALK_STYLE
    };
    let mut p = plan(
        super::path_footsteps(&path, &spec, -10..=20, 0),
        style,
        4.4,
        actions,
    );
    p.idle_sway = false;
    (p, Vec::new())
}

/// Standing, then a quick dodge: a long side step to the left (0.5 m) ducking and leaning into it at
/// 1.2 s, the other foot following, recovering; 3.5 s.
fn dodge() -> (Plan, Vec<EventSpec>) {
    let mut planner = Planner::stand(DVec3::ZERO, 0.0, 1.0);
    let left = |x: f64, side: usize| Planner::foot_at(DVec3::new(x, 0.0, 0.0), 0.0, 0.12, side);
    planner.step(0, left(0.5, 0), STAND_TOE_OUT, 0.0, 0.28, 0.06);
    planner.step(1, left(0.36, 1), -STAND_TOE_OUT, 0.0, 0.32, 0.1);
    let at = 1.2;
    let actions = Actions {
        crouch: curve(&[(0.9, 0.0), (at, -0.18), (at + 0.4, -0.12), (at + 1.3, 0.0)]),
        side_lean: curve(&[(0.9, 0.0), (at, 0.3), (at + 0.5, 0.15), (at + 1.3, 0.0)]),
        lean: curve(&[(0.9, 0.0), (at, 0.25), (at + 1.3, 0.0)]),
        reach: both_hands(&[
            (0.9, 0.0, LOW),
            (at + 0.2, 0.6, [0.25, 1.2, 0.3]),
            (at + 1.2, 0.0, LOW),
        ]),
        ..Actions::default()
    };
    let style = Style { ..SIDE_STYLE };
    let events = vec![event("dodge", EventKind::Contact, at, &["Head"])];
    (plan(planner.finish(), style, 3.5, actions), events)
}

/// Standing, startled at 1.0 s: a step back with the right foot, the trunk drawing back and the hands
/// coming up to guard the face, holding, recovering; 3.5 s.
fn shrink_back() -> (Plan, Vec<EventSpec>) {
    let at = 1.0;
    let mut planner = Planner::stand(DVec3::ZERO, 0.0, at);
    let back = Planner::foot_at(DVec3::new(0.0, 0.0, -0.32), 0.0, STAND_HALF_WIDTH, 1);
    planner.step(1, back, -STAND_TOE_OUT, 0.0, 0.3, 0.1);
    let guard = [0.14, 1.38, 0.24];
    let actions = Actions {
        lean: curve(&[
            (at - 0.1, 0.0),
            (at + 0.3, -0.2),
            (at + 1.4, -0.15),
            (at + 2.2, 0.0),
        ]),
        crouch: curve(&[
            (at, 0.0),
            (at + 0.3, -0.1),
            (at + 1.4, -0.08),
            (at + 2.2, -0.02),
        ]),
        shift: curve(&[(at, 0.0), (at + 0.35, -0.1), (at + 2.2, -0.14)]),
        reach: [0, 1].map(|side| {
            let pole = [0.4 * side_sign(side), -1.0, 0.1];
            Some(ReachTrack::new(&[
                (at - 0.1, 0.0, side_target(side, LOW), pole),
                (at + 0.5, 1.0, side_target(side, guard), pole),
                (at + 1.4, 1.0, side_target(side, guard), pole),
                (at + 2.2, 0.0, side_target(side, LOW), pole),
            ]))
        }),
        ..Actions::default()
    };
    let events = vec![event("flinch", EventKind::Contact, at + 0.3, HANDS)];
    (plan(planner.finish(), WALK_STYLE, 3.5, actions), events)
}

/// Standing with a chair behind, sitting down on it (seated from 2.6 s, hands on the thighs), staying
/// seated; 5 s.
fn sit_down() -> (Plan, Vec<EventSpec>) {
    let feet = Planner::stand(DVec3::ZERO, 0.0, f64::INFINITY).finish();
    let seated = 2.6;
    let drop = -(super::PELVIS_HEIGHT - SEAT_HEIGHT - 0.09);
    let thighs = [0.13, 0.63, 0.06];
    let actions = Actions {
        crouch: curve(&[(1.0, 0.0), (seated, drop)]),
        shift: curve(&[(1.0, 0.0), (seated, -0.3)]),
        lean: curve(&[(1.0, 0.0), (1.9, 0.55), (seated, 0.12), (5.0, 0.1)]),
        reach: [0, 1].map(|side| {
            let pole = [0.7 * side_sign(side), -0.2, -0.6];
            Some(ReachTrack::new(&[
                (1.3, 0.0, side_target(side, LOW), pole),
                (seated, 1.0, side_target(side, thighs), pole),
            ]))
        }),
        ..Actions::default()
    };
    let events = vec![with_prop(
        event("sit", EventKind::Sit, seated, &["Hips"]),
        PropAt::UnderJoint("Hips", [0.0, -0.03], CHAIR_SIZE),
    )];
    (plan(feet, WALK_STYLE, 5.0, actions), events)
}

/// Carrying a chair with a partner: standing at the chair's side (`chair_on_right`: the chair is to the
/// right), bending to take it by the seat with the inner hand (1.3 s), lifting it, walking 4 m along +Z
/// side by side with the partner, setting it down (release) and straightening; about 9 s.
fn carry_chair(chair_on_right: bool) -> (Plan, Vec<EventSpec>) {
    carry_beside(chair_on_right, Beside::Chair)
}

/// What two carriers carry between them, each by one hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Beside {
    /// The chair, by the seat's outer edge.
    Chair,
    /// A box ([`BOX_SIZE`]), by the top of its side face.
    Box,
}

/// Carrying a box with a partner, side by side as [`carry_chair`] carries the chair: the box between
/// the two, each holding the top of one side face with the inner hand; about 9 s.
fn carry_box_side(box_on_right: bool) -> (Plan, Vec<EventSpec>) {
    carry_beside(box_on_right, Beside::Box)
}

/// The clip of [`carry_chair`] and [`carry_box_side`]: the prop's centre `CHAIR_SIDE` to the carrier's
/// side (`on_right`: to its right).
fn carry_beside(chair_on_right: bool, what: Beside) -> (Plan, Vec<EventSpec>) {
    let hand_side = usize::from(chair_on_right);
    let sign = side_sign(hand_side);
    let grasp = 1.3;
    let mut planner = Planner::stand(DVec3::ZERO, 0.0, 2.2);
    planner.walk(
        &[0.3, 0.5, 0.55, 0.55, 0.55, 0.55, 0.55, 0.5, 0.3],
        1 - hand_side,
        0.0,
    );
    let stop = planner.time;
    let release = stop + 0.9;
    // The hand holds the seat's outer edge (or the box's side face, just outside it); the prop's
    // centre is `CHAIR_SIDE` to that side.
    let (size, inset, grip_height, dip, tilt) = match what {
        Beside::Chair => (CHAIR_SIZE, 0.03, SEAT_HEIGHT + 0.02, -0.16, 0.12),
        Beside::Box => (BOX_SIZE, -0.02, BOX_SIZE[1] + 0.02, -0.52, 0.42),
    };
    let edge = CHAIR_SIDE - 0.5 * size[0] + inset;
    let low = [edge * sign, grip_height, 0.0];
    let lifted = [edge * sign, grip_height + 0.30, 0.0];
    let pole = [0.8 * sign, -0.2, -0.5];
    let rest = [0.2 * sign, 0.62, 0.1];
    let hand = ReachTrack::new(&[
        (0.4, 0.0, rest, pole),
        (grasp, 1.0, low, pole),
        (grasp + 0.2, 1.0, low, pole),
        (2.1, 1.0, lifted, pole),
        (stop - 0.1, 1.0, lifted, pole),
        (release - 0.1, 1.0, low, pole),
        (release, 1.0, low, pole),
        (release + 0.8, 0.0, rest, pole),
    ]);
    let mut reach = [None, None];
    reach[hand_side] = Some(hand);
    let actions = Actions {
        crouch: curve(&[
            (0.4, 0.0),
            (grasp, dip),
            (grasp + 0.2, dip),
            (2.1, 0.0),
            (stop, 0.0),
            (release, dip),
            (release + 0.8, 0.0),
        ]),
        side_lean: curve(&[
            (0.4, 0.0),
            (grasp, tilt * sign),
            (2.1, 0.05 * sign),
            (stop, 0.05 * sign),
            (release, tilt * sign),
            (release + 0.8, 0.0),
        ]),
        reach,
        ..Actions::default()
    };
    let joint = if chair_on_right {
        "RightHand"
    } else {
        "LeftHand"
    };
    let joints: &'static [&'static str] = if chair_on_right {
        &["RightHand"]
    } else {
        &["LeftHand"]
    };
    // The hand in the prop's frame (facing the carriers' way): at its edge on the carrier's side.
    let in_prop = [-(0.5 * size[0] - inset) * sign, grip_height, 0.0];
    let prop = PropAt::FromHand(joint, in_prop, size);
    let partner = [0.0, 2.0 * CHAIR_SIDE * sign];
    let events = vec![
        with_partner(
            with_prop(event("grasp", EventKind::Grasp, grasp, joints), prop),
            partner,
            0.0,
        ),
        with_partner(
            with_prop(event("release", EventKind::Release, release, joints), prop),
            partner,
            0.0,
        ),
    ];
    (
        plan(planner.finish(), WALK_STYLE, release + 1.6, actions),
        events,
    )
}

/// The action clips with their annotations, in a fixed order; all animate [`super::biped_skeleton`].
///
/// Names: `pick_up`, `put_down`, `carry`, `relay`, `high_five`, `push`, `pushed`, `jump`, `duck_walk`,
/// `vault` (a squat vault over a crouching back), `dodge`, `shrink_back`, `sit_down`,
/// `carry_chair_left` (the carrier on the chair's left: the chair is to its right), `carry_chair_right`, `put_down_on_one` and `put_down_on_two` (setting a box down on a
/// stack one or two boxes high), `push_box`, `carry_box_side_left` (the carrier on the box's left) and
/// `carry_box_side_right`.
#[must_use]
pub fn action_library() -> Vec<(String, Clip, ClipAnnotations)> {
    type Make = fn() -> (Plan, Vec<EventSpec>);
    let clips: [(&str, Make); 20] = [
        ("pick_up", pick_up),
        ("put_down", put_down),
        ("carry", carry),
        ("relay", relay),
        ("high_five", high_five),
        ("push", push),
        ("pushed", pushed),
        ("jump", jump),
        ("duck_walk", duck_walk),
        ("vault", vault),
        ("dodge", dodge),
        ("shrink_back", shrink_back),
        ("sit_down", sit_down),
        ("carry_chair_left", || carry_chair(true)),
        ("carry_chair_right", || carry_chair(false)),
        ("put_down_on_one", || put_down_on(BOX_SIZE[1])),
        ("put_down_on_two", || put_down_on(2.0 * BOX_SIZE[1])),
        ("push_box", push_box),
        ("carry_box_side_left", || carry_box_side(true)),
        ("carry_box_side_right", || carry_box_side(false)),
    ];
    clips
        .into_iter()
        .map(|(name, make)| {
            let (plan, events) = make();
            let clip = synthesize(&plan);
            let notes = annotate_events(name, &clip, &events);
            (name.to_owned(), clip, notes)
        })
        .collect()
}

/// The annotations of the action clip `name`, if it is one.
#[must_use]
pub fn annotate(name: &str) -> Option<ClipAnnotations> {
    action_library()
        .into_iter()
        .find(|(n, ..)| n == name)
        .map(|(.., a)| a)
}
