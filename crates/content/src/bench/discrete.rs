//! Benchmark scenes for discrete editing, shaped like the paper's Table 1.
//!
//! [`discrete_scene`] lays `characters` windows of `frames` frames of the source clips side by side
//! (1.5 m apart), each a character playing one piece of the motion graph, and constrains them with
//! [`crate::bench::table1_constraints`] (per path 30 hard spatial, 13 hard temporal and 10 soft
//! constraints, chaining each character to the previous one). Sources shorter than a window are tiled
//! (the clip appended to itself) before the graph is built; sources that stop are skipped as in
//! [`crate::bench::laplacian_scene`]. The scripted drag pulls the last character's end 1.5 m
//! sideways, which stretches its path.

use glam::{DAffine3, DVec3};
use motion_core::body::splice::append_segment;
use motion_core::solver::constraints::Target;
use motion_core::solver::laplacian::{EditError, Options};

use motion_graph::discrete::{Character, DiscreteEditor, Settings};
use motion_graph::graph::{GraphOptions, MotionGraph, Source};
use motion_graph::timeline::{Piece, Timeline};

/// A benchmark scene with its scripted drag.
#[derive(Debug)]
pub struct DiscreteScene {
    /// The editor.
    pub editor: DiscreteEditor,
    /// Constraint moved by the drag.
    pub drag_constraint: usize,
    /// Targets of the drag, in order.
    pub drag_targets: Vec<Target>,
}

fn moving(s: &Source) -> bool {
    let p = &s.path.points;
    let h = s.clip.frame_time();
    let slow = p
        .windows(11)
        .filter(|w| (w[10] - w[0]).length() / (10.0 * h) < 0.4)
        .count();
    p.len() >= 11 && slow * 20 <= p.len()
}

/// Builds the scene (see the module documentation).
pub fn discrete_scene(
    sources: Vec<Source>,
    characters: usize,
    frames: usize,
    settings: Settings,
) -> Result<DiscreteScene, EditError> {
    let bad = |m: String| EditError::Path {
        path: 0,
        message: m,
    };
    let mut usable: Vec<Source> = sources.iter().filter(|s| moving(s)).cloned().collect();
    if usable.is_empty() {
        usable = sources;
    }
    if usable.is_empty() || characters == 0 || frames < 16 {
        return Err(bad("need sources, characters and at least 16 frames".into()));
    }
    let tiled: Vec<Source> = usable
        .into_iter()
        .map(|s| {
            let mut long = s.clip.clone();
            let n = s.clip.frame_count();
            while long.frame_count() < frames {
                append_segment(&s.skeleton, &mut long, &s.clip, 0, n)
                    .map_err(|e| bad(e.to_string()))?;
            }
            Ok(Source::new(s.name, s.skeleton, long))
        })
        .collect::<Result<_, EditError>>()?;
    let graph = MotionGraph::build(tiled, &GraphOptions::default());
    let mut chars = Vec::with_capacity(characters);
    for c in 0..characters {
        let s = c % graph.sources.len();
        let src = &graph.sources[s];
        let slack = src.clip.frame_count() - frames;
        let offset = if slack == 0 {
            0
        } else {
            (c * 37) % (slack + 1)
        };
        let origin = src.path.points[offset];
        let lateral = glam::DVec2::new(1.5 * c as f64, 0.0);
        let shift = lateral - origin;
        let placement = DAffine3::from_translation(DVec3::new(shift.x, 0.0, shift.y));
        let timeline = Timeline::new([Piece {
            source: s,
            from: offset,
            to: offset + frames,
        }]);
        chars.push(
            Character::new(&graph, format!("C{c}"), timeline, placement, 0.0)
                .map_err(|e| bad(e.to_string()))?,
        );
    }
    let specs: Vec<_> = chars.iter().map(|c| c.spec.clone()).collect();
    let (constraints, drag_constraint, drag_targets) = crate::bench::table1_constraints(&specs);
    let editor = DiscreteEditor::new(graph, chars, constraints, Options::default(), settings)?;
    Ok(DiscreteScene {
        editor,
        drag_constraint,
        drag_targets,
    })
}
