//! Benchmark scenes for the continuous core, shaped like the paper's Table 1.
//!
//! [`laplacian_scene`] lays `characters` copies of real clips' root paths side by side (1.5 m apart, each
//! a window of `frames` frames taken at a different offset of the source clips) and constrains them as the
//! paper's scenes are constrained: per path about 30 hard and 10 soft constraints, with relative position
//! and synchronisation constraints chaining each character to its neighbour. Every target is the
//! original value, so the unedited scene is a solution. Sources that stop (more than 5% of frames
//! slower than 0.4 m/s) are skipped, since hard pins inside a stop are redundant with its rigid run; the scripted drag then pulls the last character's
//! end sideways, and the chain carries the others along.
//!
//! Per path: hard pins at the first and last frame, 3 hard direction pins, 12 hard relative positions to
//! the previous character at evenly spread interior frames (the first character has 12 hard position pins
//! instead), 1 hard absolute time at frame 0 and 12 hard synchronisations with the previous character
//! (30 hard spatial + 13 hard temporal), and 10 soft position pins.
//!
//! [`discrete`] builds the discrete-editing counterpart over a motion graph.

pub mod discrete;

use glam::DVec2;

use motion_core::solver::constraints::{Constraint, Frames, Strength, Target};
use motion_core::solver::laplacian::PathSpec;

/// A benchmark scene: paths, constraints, and the scripted drag (constraint index and targets).
#[derive(Clone, Debug)]
pub struct BenchScene {
    /// Paths.
    pub paths: Vec<PathSpec>,
    /// Constraints.
    pub constraints: Vec<Constraint>,
    /// Constraint moved by the scripted drag.
    pub drag_constraint: usize,
    /// Targets of the scripted drag, in order.
    pub drag_targets: Vec<Target>,
}

impl BenchScene {
    /// Total frames over all paths.
    #[must_use]
    pub fn frames(&self) -> usize {
        self.paths.iter().map(|p| p.points.len()).sum()
    }

    /// Counts of (soft, hard) spatial and (soft, hard) temporal constraints.
    #[must_use]
    pub fn counts(&self) -> [usize; 4] {
        let mut c = [0; 4];
        for k in &self.constraints {
            let i = usize::from(k.is_temporal()) * 2 + usize::from(k.strength().hard);
            c[i] += 1;
        }
        c
    }
}

/// A path at least `frames` long: `path` followed by copies of itself, each translated to continue one
/// step after the previous copy's end.
#[must_use]
pub fn tiled(path: &[DVec2], frames: usize) -> Vec<DVec2> {
    let mut out = path.to_vec();
    if path.len() < 2 {
        return out;
    }
    let step = path[path.len() - 1] - path[path.len() - 2];
    while out.len() < frames {
        let shift = out[out.len() - 1] + step - path[0];
        out.extend(path.iter().map(|p| *p + shift));
    }
    out
}

/// Builds a scene of `characters` paths of `frames` frames each from `sources` (ground paths at the
/// scene's frame time `frame_time`; shorter ones are tiled, see [`tiled`]).
#[must_use]
pub fn laplacian_scene(
    sources: &[Vec<DVec2>],
    characters: usize,
    frames: usize,
    frame_time: f64,
) -> BenchScene {
    // Keep sources that keep moving (hard pins inside a stop would be redundant with its rigid run).
    let moving = |s: &Vec<DVec2>| -> bool {
        let slow = s
            .windows(11)
            .filter(|w| (w[10] - w[0]).length() / (10.0 * frame_time) < 0.4)
            .count();
        s.len() >= 11 && slow * 20 <= s.len()
    };
    let mut tiles: Vec<Vec<DVec2>> = sources
        .iter()
        .filter(|s| moving(s))
        .map(|s| tiled(s, frames))
        .collect();
    if tiles.is_empty() {
        tiles = sources
            .iter()
            .filter(|s| s.len() >= 2)
            .map(|s| tiled(s, frames))
            .collect();
    }
    let usable: Vec<&Vec<DVec2>> = tiles.iter().collect();
    let mut paths = Vec::with_capacity(characters);
    for c in 0..characters {
        let src = usable[c % usable.len().max(1)];
        let slack = src.len() - frames;
        let offset = if slack == 0 {
            0
        } else {
            (c * 37) % (slack + 1)
        };
        let window = &src[offset..offset + frames];
        let origin = window[0];
        let lateral = DVec2::new(1.5 * c as f64, 0.0);
        let points: Vec<DVec2> = window.iter().map(|p| *p - origin + lateral).collect();
        let mut spec = PathSpec::new(points, frame_time);
        spec.t0 = 0.0;
        paths.push(spec);
    }
    let (constraints, drag_constraint, drag_targets) = table1_constraints(&paths);
    BenchScene {
        paths,
        constraints,
        drag_constraint,
        drag_targets,
    }
}

/// The constraints of [`laplacian_scene`] for any paths of at least 16 frames each (targets at their
/// current values), with the scripted drag: the constraints, the index of the dragged one (the last
/// path's end pin) and its 30 targets (1.5 m sideways).
#[must_use]
pub fn table1_constraints(paths: &[PathSpec]) -> (Vec<Constraint>, usize, Vec<Target>) {
    let hard = Strength::hard;
    let mut constraints = Vec::new();
    let spread = |frames: usize, count: usize| -> Vec<usize> {
        (1..=count)
            .map(|k| k * (frames - 1) / (count + 1))
            .collect()
    };
    let mut drag_constraint = 0;
    for (c, path) in paths.iter().enumerate() {
        let pts = &path.points;
        let frames = pts.len();
        let last = frames - 1;
        constraints.push(Constraint::PinPosition {
            character: c,
            frames: Frames::Instant { frame: 0 },
            target: pts[0],
            strength: hard(),
        });
        drag_constraint = constraints.len();
        constraints.push(Constraint::PinPosition {
            character: c,
            frames: Frames::Instant { frame: last },
            target: pts[last],
            strength: hard(),
        });
        for f in spread(frames, 3) {
            // The tangent at the pinned frame f + 2, so that the unedited path meets it.
            let d = pts[f + 3] - pts[f + 1];
            constraints.push(Constraint::PinDirection {
                character: c,
                frames: Frames::Instant { frame: f + 2 },
                direction: d,
                strength: hard(),
            });
        }
        for f in spread(frames, 12) {
            if c == 0 {
                constraints.push(Constraint::PinPosition {
                    character: c,
                    frames: Frames::Instant { frame: f + 1 },
                    target: pts[f + 1],
                    strength: hard(),
                });
            } else {
                constraints.push(Constraint::RelativePosition {
                    character: c,
                    frames: Frames::Instant { frame: f + 1 },
                    other: c - 1,
                    other_frame: f + 1,
                    offset: None,
                    strength: hard(),
                });
            }
        }
        constraints.push(Constraint::AbsoluteTime {
            character: c,
            frame: 0,
            time: 0.0,
            strength: hard(),
        });
        if c > 0 {
            for f in spread(frames, 12) {
                constraints.push(Constraint::Sync {
                    character: c,
                    frame: f,
                    other: c - 1,
                    other_frame: f,
                    offset: 0.0,
                    strength: hard(),
                });
            }
        }
        for f in spread(frames, 10) {
            constraints.push(Constraint::PinPosition {
                character: c,
                frames: Frames::Instant { frame: f + 3 },
                target: pts[f + 3],
                strength: Strength::soft(1.0),
            });
        }
    }
    // Drag the last character's end 1.5 m sideways in 30 steps.
    let Some(last_path) = paths.last() else {
        return (constraints, 0, Vec::new());
    };
    let end = last_path.points[last_path.points.len() - 1];
    let drag_targets = (1..=30)
        .map(|k| Target::Point(end + DVec2::new(0.05 * k as f64, 0.0)))
        .collect();
    (constraints, drag_constraint, drag_targets)
}
