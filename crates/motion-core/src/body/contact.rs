//! Foot–ground contacts, found automatically: a foot is planted when it is close to the ground and slow.
//!
//! Each foot has two points where the skeleton gives them: the *heel* (the ankle joint, `LeftFoot`,
//! `lFoot`, `CC_Base_L_Foot`…) and the *toe* (its lowest descendant: the toe joint or the End Site below
//! it). Every point has its own contact state with hysteresis: it enters contact when it is within
//! `height_on` of its own ground level and slower than `speed_on`, and leaves only when it rises above
//! `height_off` or moves faster than `speed_off`. Contacts shorter than `min_frames` are dropped. The foot
//! is planted when its heel or its toe is in contact.
//!
//! Thresholds scale with the figure: heights and speeds are multiples of the leg length `L` (pelvis height
//! above the ground, the median over the clip), so a child and an adult, centimetres or metres, get the
//! same behaviour. Defaults, for `L ≈ 0.9 m`: on below 0.035 L ≈ 3 cm and 0.45 L/s ≈ 0.4 m/s, off above
//! 0.06 L ≈ 5 cm or 0.7 L/s ≈ 0.6 m/s. Each point's ground level is local: its lowest height within 0.6 s,
//! kept between its own 2nd-percentile height over the clip and 0.12 L above it — so a clip that never
//! stands on y = 0, a heel that rests higher than the toe, or one stance a few centimetres above the
//! others (a raised spot, drift over a long take) still works.

use glam::DVec3;

use crate::body::clip::Clip;
use crate::body::skeleton::{Skeleton, side_of};

/// Thresholds of the contact detector, as fractions of the leg length (see the module docs).
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactOptions {
    /// Height above the point's ground level under which contact may begin, × leg length.
    pub height_on: f64,
    /// Height above which contact ends, × leg length.
    pub height_off: f64,
    /// Horizontal speed under which contact may begin, × leg length per second.
    pub speed_on: f64,
    /// Horizontal speed above which contact ends, × leg length per second.
    pub speed_off: f64,
    /// Shortest contact kept, frames.
    pub min_frames: usize,
}

impl ContactOptions {
    /// These options with [`ContactOptions::height_on`] set to `value`.
    #[must_use]
    pub fn with_height_on(mut self, value: f64) -> Self {
        self.height_on = value;
        self
    }

    /// These options with [`ContactOptions::height_off`] set to `value`.
    #[must_use]
    pub fn with_height_off(mut self, value: f64) -> Self {
        self.height_off = value;
        self
    }

    /// These options with [`ContactOptions::speed_on`] set to `value`.
    #[must_use]
    pub fn with_speed_on(mut self, value: f64) -> Self {
        self.speed_on = value;
        self
    }

    /// These options with [`ContactOptions::speed_off`] set to `value`.
    #[must_use]
    pub fn with_speed_off(mut self, value: f64) -> Self {
        self.speed_off = value;
        self
    }

    /// These options with [`ContactOptions::min_frames`] set to `value`.
    #[must_use]
    pub fn with_min_frames(mut self, value: usize) -> Self {
        self.min_frames = value;
        self
    }
}

impl Default for ContactOptions {
    fn default() -> Self {
        Self {
            height_on: 0.035,
            height_off: 0.06,
            speed_on: 0.45,
            speed_off: 0.7,
            min_frames: 3,
        }
    }
}

/// Contacts of a clip.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Contacts {
    /// `planted[side][frame]` (side 0 left, 1 right): heel or toe in contact.
    pub planted: [Vec<bool>; 2],
    /// Heel contacts per side.
    pub heel: [Vec<bool>; 2],
    /// Toe contacts per side (equal to the heel's when the foot has no toe point).
    pub toe: [Vec<bool>; 2],
    /// Whether the skeleton had recognisable feet on both sides.
    pub found_feet: bool,
    /// Leg length used to scale the thresholds, metres.
    pub leg_length: f64,
}

impl Contacts {
    /// Frames where both feet are planted.
    #[must_use]
    pub fn both(&self) -> Vec<bool> {
        self.planted[0]
            .iter()
            .zip(&self.planted[1])
            .map(|(a, b)| *a && *b)
            .collect()
    }
}

/// The ankle joint of each side (`[left, right]`): the first joint whose name says foot or ankle.
#[must_use]
pub fn ankles(skeleton: &Skeleton) -> Option<[usize; 2]> {
    let mut out = [None, None];
    for (j, name) in skeleton.names().iter().enumerate() {
        let lower = name.to_ascii_lowercase();
        if (lower.contains("foot") || lower.contains("ankle"))
            && !lower.contains("toe")
            && let Some(left) = side_of(&lower)
        {
            out[usize::from(!left)].get_or_insert(j);
        }
    }
    Some([out[0]?, out[1]?])
}

/// A point of the foot: a joint, or an end site under a joint.
#[derive(Clone, Copy, Debug)]
enum Point {
    Joint(usize),
    EndSite(usize),
}

/// The lowest descendant point of `ankle` in the clip's first frame (toe tip), if it has descendants.
fn toe_point(skeleton: &Skeleton, clip: &Clip, ankle: usize) -> Option<Point> {
    let mut below = vec![false; skeleton.joint_count()];
    below[ankle] = true;
    let mut world = Vec::new();
    clip.world_transforms(skeleton, 0, &mut world);
    let mut best: Option<(f64, Point)> = None;
    let mut consider = |y: f64, p: Point| {
        if best.is_none_or(|(b, _)| y < b) {
            best = Some((y, p));
        }
    };
    if let Some(e) = skeleton.end_sites()[ankle] {
        consider(world[ankle].transform_point3(e).y, Point::EndSite(ankle));
    }
    for j in ankle + 1..skeleton.joint_count() {
        if let Some(p) = skeleton.parents()[j] {
            below[j] = below[p];
        }
        if below[j] {
            consider(world[j].translation.y, Point::Joint(j));
            if let Some(e) = skeleton.end_sites()[j] {
                consider(world[j].transform_point3(e).y, Point::EndSite(j));
            }
        }
    }
    best.map(|(_, p)| p)
}

/// Half-width (seconds) of the window in which a point's local ground is its lowest height: a gait
/// cycle and a half, so every window holds a stance of that foot.
pub const LOCAL_GROUND_S: f64 = 0.6;

/// Highest a local ground may lie above the clip's (× leg length, about 11 cm): a raised stance, a
/// step up, capture drift — not a foot held up in the air for seconds.
pub const LOCAL_GROUND_RISE: f64 = 0.12;

/// The ground level of a point at every frame: its lowest height within [`LOCAL_GROUND_S`], kept
/// between the clip-wide `ground` and [`LOCAL_GROUND_RISE`] above it. A stance that stands a few
/// centimetres above the clip's usual floor (one foot on a higher spot, drift over a long take) is
/// then found like any other; a single clip-wide level missed it, and the foot skated there.
fn local_ground(track: &[DVec3], ground: f64, h: f64, leg: f64) -> Vec<f64> {
    let n = track.len();
    let half = ((LOCAL_GROUND_S / h).round() as usize).max(1);
    let top = ground + LOCAL_GROUND_RISE * leg;
    // Sliding-window minimum with a monotone deque: O(n).
    let mut out = vec![ground; n];
    let mut window: std::collections::VecDeque<usize> = std::collections::VecDeque::new();
    let mut next = 0;
    for (f, slot) in out.iter_mut().enumerate() {
        let hi = (f + half).min(n - 1);
        while next <= hi {
            while window.back().is_some_and(|&b| track[b].y >= track[next].y) {
                window.pop_back();
            }
            window.push_back(next);
            next += 1;
        }
        while window.front().is_some_and(|&a| a + half < f) {
            window.pop_front();
        }
        let low = window.front().map_or(ground, |&a| track[a].y);
        *slot = low.clamp(ground, top);
    }
    out
}

/// Contact flags of one point track with hysteresis and a minimum duration.
fn track_contacts(track: &[DVec3], h: f64, leg: f64, o: &ContactOptions) -> Vec<bool> {
    let n = track.len();
    let mut lows: Vec<f64> = track.iter().map(|p| p.y).collect();
    lows.sort_by(f64::total_cmp);
    let ground = lows[(n / 50).min(n - 1)];
    let local = local_ground(track, ground, h, leg);
    let speed = |f: usize| -> f64 {
        let (a, b) = (f.saturating_sub(1), (f + 1).min(n - 1));
        if a == b {
            return 0.0;
        }
        let d = track[b] - track[a];
        d.x.hypot(d.z) / ((b - a) as f64 * h)
    };
    // Hysteresis in both directions of time: a contact holds until the point rises above the off
    // height or moves faster than the off speed, and it begins as early as it would end played
    // backwards — a heel settling onto the ground is planted from the frame it stops moving, not only
    // once it is below the on height (a frame later, and the stretched walk's first stance frame skated).
    let mut flags = vec![false; n];
    for backwards in [false, true] {
        let mut on = false;
        for k in 0..n {
            let f = if backwards { n - 1 - k } else { k };
            let height = track[f].y - local[f];
            let v = speed(f);
            on = if on {
                height <= o.height_off * leg && v <= o.speed_off * leg
            } else {
                height < o.height_on * leg && v < o.speed_on * leg
            };
            flags[f] |= on;
        }
    }
    let mut f = 0;
    while f < n {
        if flags[f] {
            let a = f;
            while f < n && flags[f] {
                f += 1;
            }
            if f - a < o.min_frames {
                flags[a..f].iter_mut().for_each(|x| *x = false);
            }
        } else {
            f += 1;
        }
    }
    flags
}

/// Detects foot contacts.
#[must_use]
pub fn detect(skeleton: &Skeleton, clip: &Clip, options: &ContactOptions) -> Contacts {
    let n = clip.frame_count();
    let empty = || [vec![false; n], vec![false; n]];
    let Some(ankle) = ankles(skeleton) else {
        return Contacts {
            planted: empty(),
            heel: empty(),
            toe: empty(),
            found_feet: false,
            leg_length: 0.0,
        };
    };
    if n < 2 {
        return Contacts {
            planted: empty(),
            heel: empty(),
            toe: empty(),
            found_feet: true,
            leg_length: 0.0,
        };
    }
    let toes = [
        toe_point(skeleton, clip, ankle[0]),
        toe_point(skeleton, clip, ankle[1]),
    ];
    let pelvis = skeleton.pelvis();
    let point_joint = |p: Option<Point>| {
        p.map(|p| match p {
            Point::Joint(j) | Point::EndSite(j) => j,
        })
    };
    let mut wanted = vec![pelvis, ankle[0], ankle[1]];
    wanted.extend(toes.iter().filter_map(|t| point_joint(*t)));
    let set = skeleton.ancestors_closure(&wanted);
    let mut world = Vec::new();
    let mut heel_tracks: [Vec<DVec3>; 2] = [Vec::with_capacity(n), Vec::with_capacity(n)];
    let mut toe_tracks: [Vec<DVec3>; 2] = [Vec::with_capacity(n), Vec::with_capacity(n)];
    let mut hips = Vec::with_capacity(n);
    for f in 0..n {
        clip.world_transforms_of(skeleton, f, &set, &mut world);
        hips.push(world[pelvis].translation.y);
        for s in 0..2 {
            heel_tracks[s].push(world[ankle[s]].translation);
            if let Some(t) = toes[s] {
                toe_tracks[s].push(match t {
                    Point::Joint(j) => world[j].translation,
                    Point::EndSite(j) => {
                        world[j].transform_point3(skeleton.end_sites()[j].unwrap_or(DVec3::ZERO))
                    }
                });
            }
        }
    }
    let mut lows: Vec<f64> = heel_tracks
        .iter()
        .chain(&toe_tracks)
        .flat_map(|t| t.iter().map(|p| p.y))
        .collect();
    lows.sort_by(f64::total_cmp);
    let ground = lows[lows.len() / 50];
    hips.sort_by(f64::total_cmp);
    let leg = (hips[n / 2] - ground).max(0.2);
    let h = clip.frame_time();
    let mut out = Contacts {
        planted: empty(),
        heel: empty(),
        toe: empty(),
        found_feet: true,
        leg_length: leg,
    };
    for s in 0..2 {
        out.heel[s] = track_contacts(&heel_tracks[s], h, leg, options);
        out.toe[s] = if toe_tracks[s].is_empty() {
            out.heel[s].clone()
        } else {
            track_contacts(&toe_tracks[s], h, leg, options)
        };
        out.planted[s] = out.heel[s]
            .iter()
            .zip(&out.toe[s])
            .map(|(a, b)| *a || *b)
            .collect();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hysteresis_holds_contact_through_small_wobbles() {
        let o = ContactOptions::default();
        // Leg 1 m: on below 3.5 cm, off above 6 cm. A point resting at 0, wobbling to 4.5 cm, then lifting.
        let mut track: Vec<DVec3> = (0..20).map(|_| DVec3::ZERO).collect();
        track[8].y = 0.045;
        track.extend((0..10).map(|k| DVec3::new(0.0, 0.02 + 0.05 * k as f64, 0.0)));
        let c = track_contacts(&track, 1.0 / 30.0, 1.0, &o);
        assert!(c[..20].iter().all(|x| *x), "{c:?}");
        assert!(!c[25]);
    }

    #[test]
    fn a_heel_settling_onto_the_ground_is_planted_from_when_it_stops() {
        let o = ContactOptions::default();
        // Leg 1 m: a point swings in at 8 cm, stops 4.5 cm up (between the on and off heights), then
        // settles to the ground. Forward hysteresis alone plants it only once it is below 3.5 cm.
        let mut track: Vec<DVec3> = (0..6)
            .map(|k| DVec3::new(0.3 * k as f64, 0.08, 0.0))
            .collect();
        track.extend((0..4).map(|_| DVec3::new(1.5, 0.045, 0.0)));
        track.extend((0..10).map(|_| DVec3::new(1.5, 0.0, 0.0)));
        let c = track_contacts(&track, 1.0 / 30.0, 1.0, &o);
        assert!(c[7..].iter().all(|x| *x), "{c:?}");
        assert!(!c[3], "{c:?}");
    }

    #[test]
    fn short_touches_are_dropped() {
        let o = ContactOptions::default();
        let track: Vec<DVec3> = (0..30)
            .map(|f| DVec3::new(0.0, if (10..12).contains(&f) { 0.0 } else { 0.3 }, 0.0))
            .collect();
        let c = track_contacts(&track, 1.0 / 30.0, 1.0, &o);
        assert!(c.iter().all(|x| !*x));
    }
}
