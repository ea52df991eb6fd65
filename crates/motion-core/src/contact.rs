//! Foot–ground contacts, found automatically: a foot is planted when it is close to the ground and slow.
//!
//! This is the simple detector the continuous core needs to find stationary sub-paths (both feet
//! planted, Section 4.2). For each side we take the foot joints (names with "foot", "ankle", "toe" or
//! "ball" and a left/right marker, see [`crate::skeleton::side_of`]) and their end sites. A point touches
//! at a frame when it is within [`ContactOptions::height`] of the ground (the clip's 2nd-percentile
//! lowest foot height, so a clip that never stands on y = 0 still works) and its horizontal speed is
//! under [`ContactOptions::speed`]. A side is planted when one of its points touches; runs shorter than
//! [`ContactOptions::min_frames`] are dropped, and gaps of one frame are closed (hysteresis).

use glam::DVec3;

use crate::clip::Clip;
use crate::skeleton::{Skeleton, side_of};

/// Thresholds of the contact detector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactOptions {
    /// Height above the ground under which a foot point may touch, as a fraction of the figure's
    /// leg length (hip height): 0.06 of a 0.9 m leg is 5.4 cm.
    pub height: f64,
    /// Horizontal speed under which a touching point is planted, m/s.
    pub speed: f64,
    /// Shortest contact kept, frames.
    pub min_frames: usize,
}

impl Default for ContactOptions {
    fn default() -> Self {
        Self {
            height: 0.06,
            speed: 0.3,
            min_frames: 3,
        }
    }
}

/// Contacts of a clip: per side (0 left, 1 right) and frame, whether that foot is planted.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Contacts {
    /// `planted[side][frame]`.
    pub planted: [Vec<bool>; 2],
    /// Whether the skeleton had recognisable feet on both sides.
    pub found_feet: bool,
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

fn is_foot_name(lower: &str) -> bool {
    ["foot", "ankle", "toe", "ball"]
        .iter()
        .any(|k| lower.contains(k))
}

/// Detects foot contacts.
#[must_use]
pub fn detect(skeleton: &Skeleton, clip: &Clip, options: &ContactOptions) -> Contacts {
    let n = clip.frame_count();
    let mut sides: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
    for (j, name) in skeleton.names().iter().enumerate() {
        let lower = name.to_ascii_lowercase();
        if is_foot_name(&lower)
            && let Some(left) = side_of(&lower)
        {
            sides[usize::from(!left)].push(j);
        }
    }
    if sides[0].is_empty() || sides[1].is_empty() || n < 2 {
        return Contacts {
            planted: [vec![false; n], vec![false; n]],
            found_feet: false,
        };
    }
    // Track points: foot joints and their end sites.
    let mut world = Vec::new();
    let mut tracks: [Vec<Vec<DVec3>>; 2] = [Vec::new(), Vec::new()];
    let mut hip_height = Vec::with_capacity(n);
    let pelvis = skeleton.pelvis();
    for f in 0..n {
        clip.world_transforms(skeleton, f, &mut world);
        hip_height.push(world[pelvis].translation.y);
        for s in 0..2 {
            let mut points = Vec::new();
            for &j in &sides[s] {
                points.push(world[j].translation);
                if let Some(e) = skeleton.end_sites()[j] {
                    points.push(world[j].transform_point3(e));
                }
            }
            tracks[s].push(points);
        }
    }
    let mut lows: Vec<f64> = tracks
        .iter()
        .flat_map(|t| {
            t.iter()
                .map(|pts| pts.iter().map(|p| p.y).fold(f64::INFINITY, f64::min))
        })
        .collect();
    lows.sort_by(f64::total_cmp);
    let ground = lows[lows.len() / 50];
    hip_height.sort_by(f64::total_cmp);
    let leg = (hip_height[n / 2] - ground).max(0.3);
    let max_h = ground + options.height * leg;
    let h = clip.frame_time();
    let mut planted = [vec![false; n], vec![false; n]];
    for s in 0..2 {
        for f in 0..n {
            let (a, b) = (f.saturating_sub(1), (f + 1).min(n - 1));
            let dt = (b - a) as f64 * h;
            planted[s][f] = (0..tracks[s][f].len()).any(|k| {
                let p = tracks[s][f][k];
                let v = tracks[s][b][k] - tracks[s][a][k];
                p.y < max_h && v.x.hypot(v.z) / dt < options.speed
            });
        }
        // Hysteresis: close one-frame gaps, then drop short runs.
        for f in 1..n.saturating_sub(1) {
            if !planted[s][f] && planted[s][f - 1] && planted[s][f + 1] {
                planted[s][f] = true;
            }
        }
        let mut f = 0;
        while f < n {
            if planted[s][f] {
                let a = f;
                while f < n && planted[s][f] {
                    f += 1;
                }
                if f - a < options.min_frames {
                    planted[s][a..f].iter_mut().for_each(|p| *p = false);
                }
            } else {
                f += 1;
            }
        }
    }
    Contacts {
        planted,
        found_feet: true,
    }
}
