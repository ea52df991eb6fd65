//! Tests of the spatial system's internals: its two phases, which the editor does not expose.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use glam::{DMat2, DVec2};

use super::{Options, PathSpec, SpatialSystem};
use crate::solver::constraints::{Constraint, Frames, Strength};

const H: f64 = 1.0 / 30.0;

fn pin(path: usize, frame: usize, target: DVec2, hard: bool) -> Constraint {
    Constraint::PinPosition {
        character: path,
        frames: Frames::Instant { frame },
        target,
        strength: if hard {
            Strength::hard()
        } else {
            Strength::soft(1.0)
        },
    }
}

/// A gently curving walk: 1.3 m/s along an arc of radius 6 m.
fn arc(n: usize) -> Vec<DVec2> {
    (0..n)
        .map(|i| {
            let s = i as f64 * 1.3 * H;
            let a = s / 6.0;
            DVec2::new(6.0 * (1.0 - a.cos()), 6.0 * a.sin())
        })
        .collect()
}

fn length(p: &[DVec2]) -> f64 {
    p.windows(2).map(|w| (w[1] - w[0]).length()).sum()
}

#[test]
fn curved_path_length_error_falls_in_phase_two() {
    let pts = arc(150);
    let len = length(&pts);
    // Pull frame 50 30% further from the start and turn it by 20°: phase 1 (similarity-invariant) scales
    // the whole path, free tail included; phase 2 gives the segments their lengths back.
    let start = pts[0];
    let handle = start + DMat2::from_angle(0.35) * (pts[50] - start) * 1.3;
    let cons = vec![pin(0, 0, start, true), pin(0, 50, handle, true)];
    // Phase-1 points are not exposed by the editor; use the spatial system directly.
    let paths = vec![PathSpec::new(pts, H)];
    let mut sys = SpatialSystem::build(&paths, &cons, &Options::default()).unwrap();
    let (out, _) = sys.solve(&paths, &Options::default()).unwrap();
    let e1 = (length(&out[0].phase1) - len).abs();
    let e2 = (length(&out[0].points) - len).abs();
    // The free tail (frames 50..149) has nothing forcing a stretch: phase 2 must give it its length back.
    let tail0 = length(&arc(150)[50..]);
    let t1 = (length(&out[0].phase1[50..]) - tail0).abs() / tail0;
    let t2 = (length(&out[0].points[50..]) - tail0).abs() / tail0;
    println!(
        "length error phase 1 {e1:.4} m, phase 2 {e2:.4} m; free tail {:.1}% → {:.2}%",
        100.0 * t1,
        100.0 * t2
    );
    assert!(e2 < 0.4 * e1, "phase 2 {e2} vs phase 1 {e1}");
    assert!(t1 > 0.25 && t2 < 0.02, "tail length error {t1} → {t2}");
}
