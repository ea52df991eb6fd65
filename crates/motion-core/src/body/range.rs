//! What a source motion supports: the range of its pelvis speed, pelvis height and heading rate, and
//! warnings when an edit leaves it.
//!
//! Path editing bends, stretches and retimes a clip; refinement then drops the pelvis so the legs reach.
//! Pushed far enough, a walk becomes a 3 m/s crouch-run that no capture of a walk contains, yet every
//! constraint is met and nothing fails. [`MotionRange::of`] measures a motion the way a viewer sees it
//! (forward kinematics of the body, at the times its frames play), and [`MotionRange::warnings`] names
//! each figure of an edited motion that goes beyond the source's own by more than a margin:
//!
//! | figure | measured | warned when the edit's exceeds |
//! | --- | --- | --- |
//! | pelvis speed | ground speed of the pelvis over ±[`WINDOW`] frames | `SPEED_RATIO` × the source's maximum + `SPEED_MARGIN` |
//! | pelvis height | lowest and highest pelvis height | the source's range by `HEIGHT_MARGIN` either way |
//! | heading rate | turn of the body (hip line × up) over ±[`WINDOW`] frames | `TURN_RATIO` × the source's maximum + `TURN_MARGIN` |
//!
//! The window smooths capture noise (a 30 fps finite difference of a marker-based pelvis jitters), so a
//! figure is a sustained one, not a one-frame spike.

use glam::DVec3;

use crate::body::clip::Clip;
use crate::body::skeleton::Skeleton;

/// Half-width (frames) of the differences that speeds and turn rates are measured over.
pub const WINDOW: usize = 2;
/// An edit's pelvis speed is out of range above this multiple of the source's maximum …
pub const SPEED_RATIO: f64 = 1.25;
/// … plus this (m/s).
pub const SPEED_MARGIN: f64 = 0.1;
/// An edit's pelvis is out of range this far (m) below the source's lowest or above its highest.
pub const HEIGHT_MARGIN: f64 = 0.1;
/// An edit's heading rate is out of range above this multiple of the source's maximum …
pub const TURN_RATIO: f64 = 1.5;
/// … plus this (degrees per second).
pub const TURN_MARGIN: f64 = 60.0;

/// A figure at its extreme: the value and the time (seconds) it happens.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Extreme {
    /// The value.
    pub value: f64,
    /// When, seconds on the motion's own clock.
    pub time_s: f64,
}

/// The range of a motion.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MotionRange {
    /// Largest pelvis ground speed, m/s.
    pub speed_max: Extreme,
    /// Lowest pelvis height, m.
    pub pelvis_min: Extreme,
    /// Highest pelvis height, m.
    pub pelvis_max: Extreme,
    /// Largest heading rate, degrees per second (`None` without a hip pair to measure it by).
    pub turn_max: Option<Extreme>,
}

fn largest(values: impl Iterator<Item = (f64, f64)>) -> Extreme {
    values.fold(
        Extreme {
            value: f64::NEG_INFINITY,
            time_s: 0.0,
        },
        |best, (v, t)| {
            if v > best.value {
                Extreme {
                    value: v,
                    time_s: t,
                }
            } else {
                best
            }
        },
    )
}

impl MotionRange {
    /// The range of `clip` whose frames play at `times` (seconds, increasing; the clip's own uniform
    /// frame times when `None`). `None` for a motion of fewer than `2·WINDOW + 1` frames or with
    /// times that do not match its frames.
    #[must_use]
    pub fn of(skel: &Skeleton, clip: &Clip, times: Option<&[f64]>) -> Option<Self> {
        let n = clip.frame_count();
        if n < 2 * WINDOW + 1 || times.is_some_and(|t| t.len() != n) {
            return None;
        }
        let uniform: Vec<f64>;
        let times = if let Some(t) = times {
            t
        } else {
            uniform = (0..n).map(|f| f as f64 * clip.frame_time()).collect();
            &uniform
        };
        let pelvis = skel.pelvis();
        let hips = skel.hip_pair();
        let mut world = Vec::new();
        let mut root = Vec::with_capacity(n);
        let mut yaw: Vec<f64> = Vec::with_capacity(n);
        for f in 0..n {
            clip.world_positions(skel, f, &mut world);
            root.push(world[pelvis]);
            if let Some((l, r)) = hips {
                let fwd = (world[l] - world[r]).cross(DVec3::Y);
                let mut a = fwd.x.atan2(fwd.z).to_degrees();
                if let Some(prev) = yaw.last() {
                    a = prev + (a - prev + 180.0).rem_euclid(360.0) - 180.0;
                }
                yaw.push(a);
            }
        }
        let span = |f: usize| (f - WINDOW, f + WINDOW);
        let inner = WINDOW..n - WINDOW;
        let speed_max = largest(inner.clone().filter_map(|f| {
            let (a, b) = span(f);
            let dt = times[b] - times[a];
            let d = root[b] - root[a];
            (dt > 0.0).then(|| (d.x.hypot(d.z) / dt, times[f]))
        }));
        let pelvis_min = largest(root.iter().zip(times).map(|(p, t)| (-p.y, *t)));
        let pelvis_max = largest(root.iter().zip(times).map(|(p, t)| (p.y, *t)));
        let turn_max = (yaw.len() == n).then(|| {
            largest(inner.filter_map(|f| {
                let (a, b) = span(f);
                let dt = times[b] - times[a];
                (dt > 0.0).then(|| ((yaw[b] - yaw[a]).abs() / dt, times[f]))
            }))
        });
        Some(Self {
            speed_max,
            pelvis_min: Extreme {
                value: -pelvis_min.value,
                time_s: pelvis_min.time_s,
            },
            pelvis_max,
            turn_max,
        })
    }

    /// What `edited` (the range of an edit of a motion whose range is `self`) does beyond it, one
    /// sentence per figure, naming `who`.
    #[must_use]
    pub fn warnings(&self, edited: &Self, who: &str) -> Vec<String> {
        let mut out = Vec::new();
        let speed_limit = SPEED_RATIO * self.speed_max.value + SPEED_MARGIN;
        if edited.speed_max.value > speed_limit {
            out.push(format!(
                "{who}: the pelvis moves at {:.2} m/s at {:.2} s, beyond the source's {:.2} m/s \
                 (x{:.2}): the edit asks for more speed than the motion has",
                edited.speed_max.value,
                edited.speed_max.time_s,
                self.speed_max.value,
                edited.speed_max.value / self.speed_max.value.max(1e-9)
            ));
        }
        if edited.pelvis_min.value < self.pelvis_min.value - HEIGHT_MARGIN {
            out.push(format!(
                "{who}: the pelvis drops to {:.2} m at {:.2} s, below the source's lowest {:.2} m: \
                 the legs cannot reach the path without crouching",
                edited.pelvis_min.value, edited.pelvis_min.time_s, self.pelvis_min.value
            ));
        }
        if edited.pelvis_max.value > self.pelvis_max.value + HEIGHT_MARGIN {
            out.push(format!(
                "{who}: the pelvis rises to {:.2} m at {:.2} s, above the source's highest {:.2} m",
                edited.pelvis_max.value, edited.pelvis_max.time_s, self.pelvis_max.value
            ));
        }
        if let (Some(src), Some(ed)) = (self.turn_max, edited.turn_max)
            && ed.value > TURN_RATIO * src.value + TURN_MARGIN
        {
            out.push(format!(
                "{who}: the body turns at {:.0}°/s at {:.2} s, beyond the source's {:.0}°/s",
                ed.value, ed.time_s, src.value
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::bvh::{BvhOptions, read_file};

    #[test]
    fn a_motion_is_in_its_own_range_and_a_faster_one_is_not() {
        // The project's own procedural walk, as shipped in `assets/clips`.
        let file =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/clips/walk.bvh");
        let walk = read_file(&file, &BvhOptions::default()).expect("assets/clips/walk.bvh");
        let (skel, clip) = (walk.skeleton, walk.clip);
        let src = MotionRange::of(&skel, &clip, None).expect("a range");
        assert!(src.speed_max.value > 0.5, "{src:?}");
        assert!(src.warnings(&src, "walker").is_empty());
        // The same frames played in half the time: twice the speed and turn rate.
        let fast: Vec<f64> = (0..clip.frame_count())
            .map(|f| f as f64 * clip.frame_time() / 2.0)
            .collect();
        let ed = MotionRange::of(&skel, &clip, Some(&fast)).expect("a range");
        assert!((ed.speed_max.value / src.speed_max.value - 2.0).abs() < 1e-9);
        let w = src.warnings(&ed, "walker");
        assert!(w.iter().any(|s| s.contains("m/s")), "{w:?}");
        // Times that do not match the frames give no range.
        assert!(MotionRange::of(&skel, &clip, Some(&fast[1..])).is_none());
    }
}
