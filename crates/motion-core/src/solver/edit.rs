//! The interactive path editor: constraints in, edited paths and time warps out, cheap drags.
//!
//! ```
//! use glam::DVec2;
//! use motion_core::solver::constraints::{Constraint, Frames, Strength, Target};
//! use motion_core::solver::edit::PathEditor;
//! use motion_core::solver::laplacian::{Options, PathSpec};
//!
//! // A straight walk along +Z, 1.2 m/s at 30 fps, pinned at both ends.
//! let points: Vec<DVec2> = (0..90).map(|i| DVec2::new(0.0, i as f64 * 0.04)).collect();
//! let path = PathSpec::new(points, 1.0 / 30.0);
//! let pin = |frame, target| Constraint::PinPosition {
//!     character: 0, frames: Frames::Instant { frame }, target, strength: Strength::hard(),
//! };
//! let constraints = vec![pin(0, DVec2::ZERO), pin(89, DVec2::new(0.0, 3.56))];
//! let mut editor = PathEditor::new(vec![path], constraints, Options::default()).unwrap();
//! // Drag the end pin sideways: only right-hand sides change, factors are reused.
//! editor.begin_drag(1).unwrap();
//! for step in 1..=10 {
//!     let result = editor.drag_to(Target::Point(DVec2::new(0.1 * step as f64, 3.56))).unwrap();
//!     assert!((result.paths[0].points[89] - DVec2::new(0.1 * step as f64, 3.56)).length() < 1e-9);
//! }
//! editor.end_drag();
//! ```

use crate::clock::Stopwatch;

use glam::DVec2;

use crate::body::clip::Clip;
use crate::body::path::RootPath;
use crate::solver::constraints::{Constraint, Target};
use crate::solver::laplacian::{EditError, Options, PathSpec, SpatialStats, SpatialSystem};
use crate::solver::timewarp::{self, TimeResult};

/// One edited path.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EditedPath {
    /// Final ground points.
    pub points: Vec<DVec2>,
    /// Time of every frame on the reference clock.
    pub times: Vec<f64>,
    /// Frames treated as rigid (stationary).
    pub rigid: Vec<bool>,
    /// Rotation (radians) of each rigid frame's run.
    pub rigid_rotation: Vec<Option<f64>>,
    /// Frames flagged for tangent flipping (their headings are interpolated).
    pub flipped: Vec<bool>,
}

impl EditedPath {
    /// `clip` (the motion `root_path` was extracted from, at its own frames) along this edited path:
    /// the root follows the new points, turned by the path's bend, by the solver's rigid rotation on
    /// stationary runs and with interpolated headings where the tangent flipped
    /// ([`RootPath::recompose_with`]); the rest of the body rides along. The retiming is separate
    /// (`times`; [`crate::scene::reconstruct::sample_on_clock`] plays it).
    #[must_use]
    pub fn apply_to(&self, root_path: &RootPath, clip: &Clip) -> Clip {
        let roots = root_path.recompose_with(&self.points, &self.flipped, &self.rigid_rotation);
        crate::scene::reconstruct::with_roots(clip, &roots)
    }
}

/// Wall-clock cost of the last update, milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Timings {
    /// Building structure (rows, patterns, symbolic analysis) when it changed.
    pub structure_ms: f64,
    /// Spatial phases (assembly, factorisation when needed, solves).
    pub spatial_ms: f64,
    /// Time warp.
    pub time_ms: f64,
    /// Everything.
    pub total_ms: f64,
}

/// Everything an update produced.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EditResult {
    /// Per path.
    pub paths: Vec<EditedPath>,
    /// Spatial energies and residuals.
    pub spatial: SpatialStats,
    /// Time-warp energies and residuals (times themselves are in `paths`).
    pub time_energy: f64,
    /// Per path, its share of `time_energy`.
    pub time_path_energy: Vec<f64>,
    /// Largest hard temporal residual (s).
    pub time_hard_max: f64,
    /// RMS of soft temporal residuals (s).
    pub time_soft_rms: f64,
    /// Rounds of the inequality active set.
    pub inequality_iterations: usize,
    /// Steps held at `h_min` or `h_max`.
    pub active_steps: usize,
    /// Paths whose points or times changed in this update.
    pub changed: Vec<usize>,
    /// Timings.
    pub timings: Timings,
}

/// Holds paths, constraints, cached factorisations and the latest result.
#[derive(Debug)]
pub struct PathEditor {
    paths: Vec<PathSpec>,
    constraints: Vec<Constraint>,
    options: Options,
    spatial: SpatialSystem,
    result: EditResult,
    dragging: Option<usize>,
    time_cache: timewarp::TimeCache,
}

impl PathEditor {
    /// Builds the systems and solves once.
    pub fn new(
        paths: Vec<PathSpec>,
        constraints: Vec<Constraint>,
        options: Options,
    ) -> Result<Self, EditError> {
        let start = Stopwatch::start();
        let spatial = SpatialSystem::build(&paths, &constraints, &options)?;
        let structure_ms = ms(start);
        let mut editor = Self {
            paths,
            constraints,
            options,
            spatial,
            result: EditResult::default(),
            dragging: None,
            time_cache: timewarp::TimeCache::default(),
        };
        editor.update(true, true)?;
        editor.result.timings.structure_ms = structure_ms;
        editor.result.timings.total_ms += structure_ms;
        Ok(editor)
    }

    /// The latest result.
    #[must_use]
    pub fn result(&self) -> &EditResult {
        &self.result
    }

    /// The constraints.
    #[must_use]
    pub fn constraints(&self) -> &[Constraint] {
        &self.constraints
    }

    /// The input paths.
    #[must_use]
    pub fn paths(&self) -> &[PathSpec] {
        &self.paths
    }

    /// The options.
    #[must_use]
    pub fn options(&self) -> &Options {
        &self.options
    }

    /// Replaces every constraint (rebuilds the structure) and solves. On error the previous result stays.
    pub fn set_constraints(
        &mut self,
        constraints: Vec<Constraint>,
    ) -> Result<&EditResult, EditError> {
        let start = Stopwatch::start();
        let spatial = SpatialSystem::build(&self.paths, &constraints, &self.options)?;
        let old_constraints = std::mem::replace(&mut self.constraints, constraints);
        let old_spatial = std::mem::replace(&mut self.spatial, spatial);
        let structure_ms = ms(start);
        if let Err(e) = self.update(true, true) {
            self.constraints = old_constraints;
            self.spatial = old_spatial;
            return Err(e);
        }
        self.result.timings.structure_ms = structure_ms;
        self.result.timings.total_ms += structure_ms;
        Ok(&self.result)
    }

    /// Re-assembles every row from the paths and constraints, refactors numerically (the symbolic
    /// analyses of unchanged patterns are kept) and solves: the full update after, say, new weights.
    pub fn refresh(&mut self) -> Result<&EditResult, EditError> {
        let start = Stopwatch::start();
        let spatial = SpatialSystem::build(&self.paths, &self.constraints, &self.options)?;
        let old = std::mem::replace(&mut self.spatial, spatial);
        self.spatial.adopt_factors(old);
        self.time_cache.invalidate();
        let structure_ms = ms(start);
        self.update(true, true)?;
        self.result.timings.structure_ms = structure_ms;
        self.result.timings.total_ms += structure_ms;
        Ok(&self.result)
    }

    /// Moves the target of constraint `index` and solves. Pins, directions and temporal targets change
    /// right-hand sides only; a relative constraint's offset or angle changes coefficients (a numeric
    /// refactorisation with the cached symbolic analysis).
    pub fn set_target(&mut self, index: usize, target: Target) -> Result<&EditResult, EditError> {
        let Some(old) = self.constraints.get(index).cloned() else {
            return Err(EditError::Invalid {
                index,
                kind: "constraint",
                message: format!("no constraint {index}"),
            });
        };
        let updated = retargeted(&old, target).ok_or_else(|| EditError::Invalid {
            index,
            kind: old.kind(),
            message: "this target kind does not fit the constraint".into(),
        })?;
        // The new target is checked as the constraint would be in a fresh problem.
        crate::solver::laplacian::validate_constraints(&self.paths, std::slice::from_ref(&updated))
            .map_err(|e| match e {
                EditError::Invalid { kind, message, .. } => EditError::Invalid {
                    index,
                    kind,
                    message,
                },
                other => other,
            })?;
        self.constraints[index] = updated.clone();
        let temporal = updated.is_temporal();
        let result = if temporal {
            self.update(false, true)
        } else {
            match self
                .spatial
                .retarget(index, &updated, &self.paths, &self.options)
            {
                Ok(true) => self.update(true, false),
                Ok(false) => {
                    match SpatialSystem::build(&self.paths, &self.constraints, &self.options) {
                        Ok(s) => {
                            // Keep the old factorisations when the pattern did not change.
                            let old = std::mem::replace(&mut self.spatial, s);
                            self.spatial.adopt_factors(old);
                            self.update(true, false)
                        }
                        Err(e) => Err(e),
                    }
                }
                Err(e) => Err(e),
            }
        };
        if let Err(e) = result {
            self.constraints[index] = old;
            let _ =
                self.spatial
                    .retarget(index, &self.constraints[index], &self.paths, &self.options);
            return Err(e);
        }
        Ok(&self.result)
    }

    /// Starts dragging constraint `index`.
    pub fn begin_drag(&mut self, index: usize) -> Result<(), EditError> {
        if index >= self.constraints.len() {
            return Err(EditError::Invalid {
                index,
                kind: "constraint",
                message: format!("no constraint {index}"),
            });
        }
        self.dragging = Some(index);
        Ok(())
    }

    /// Moves the dragged constraint's target.
    pub fn drag_to(&mut self, target: Target) -> Result<&EditResult, EditError> {
        let Some(index) = self.dragging else {
            return Err(EditError::NoDrag);
        };
        self.set_target(index, target)
    }

    /// Ends the drag.
    pub fn end_drag(&mut self) {
        self.dragging = None;
    }

    fn update(&mut self, spatial: bool, temporal: bool) -> Result<(), EditError> {
        let start = Stopwatch::start();
        if self.result.paths.len() != self.paths.len() {
            self.result.paths = self
                .paths
                .iter()
                .map(|p| EditedPath {
                    points: p.points.clone(),
                    times: p.original_times(),
                    rigid: vec![false; p.points.len()],
                    rigid_rotation: vec![None; p.points.len()],
                    flipped: vec![false; p.points.len()],
                })
                .collect();
        }
        let mut timings = Timings::default();
        // Solve everything first; the previous result stays untouched on error.
        let spatial_out = if spatial {
            let t = Stopwatch::start();
            let out = self.spatial.solve(&self.paths, &self.options)?;
            timings.spatial_ms = ms(t);
            Some(out)
        } else {
            None
        };
        let time_out = if temporal {
            let t = Stopwatch::start();
            let out = timewarp::solve_cached(
                &self.paths,
                &self.constraints,
                &self.options,
                &mut self.time_cache,
            )?;
            timings.time_ms = ms(t);
            Some(out)
        } else {
            None
        };
        check_solution(spatial_out.as_ref(), time_out.as_ref())?;
        let mut changed = vec![false; self.paths.len()];
        if let Some((paths, stats)) = spatial_out {
            for ((out, sp), ch) in self
                .result
                .paths
                .iter_mut()
                .zip(paths)
                .zip(changed.iter_mut())
            {
                *ch |= out.points != sp.points;
                out.points = sp.points;
                out.rigid = sp.rigid;
                out.rigid_rotation = sp.rigid_rotation;
                out.flipped = sp.flipped;
            }
            self.result.spatial = stats;
        }
        if let Some(TimeResult {
            times,
            energy,
            path_energy,
            hard_max,
            soft_rms,
            iterations,
            active_steps,
        }) = time_out
        {
            for ((out, t), ch) in self
                .result
                .paths
                .iter_mut()
                .zip(times)
                .zip(changed.iter_mut())
            {
                *ch |= out.times != t;
                out.times = t;
            }
            self.result.time_energy = energy;
            self.result.time_path_energy = path_energy;
            self.result.time_hard_max = hard_max;
            self.result.time_soft_rms = soft_rms;
            self.result.inequality_iterations = iterations;
            self.result.active_steps = active_steps;
        }
        self.result.changed = changed
            .iter()
            .enumerate()
            .filter(|(_, c)| **c)
            .map(|(k, _)| k)
            .collect();
        timings.total_ms = ms(start);
        self.result.timings = timings;
        Ok(())
    }
}

fn ms(start: Stopwatch) -> f64 {
    start.ms()
}

/// A copy of `c` with its target replaced, if the kinds fit.
#[must_use]
pub fn retargeted(c: &Constraint, target: Target) -> Option<Constraint> {
    let mut c = c.clone();
    match (&mut c, target) {
        (Constraint::PinPosition { target: t, .. }, Target::Point(p)) => *t = p,
        (Constraint::PinDirection { direction, .. }, Target::Point(p)) => *direction = p,
        (Constraint::RelativePosition { offset, .. }, Target::Point(p)) => *offset = Some(p),
        (Constraint::RelativeDirection { angle, .. }, Target::Scalar(a)) => *angle = Some(a),
        (Constraint::AbsoluteTime { time, .. }, Target::Scalar(s)) => *time = s,
        (Constraint::Duration { duration, .. }, Target::Scalar(s)) => *duration = s,
        (Constraint::Sync { offset, .. }, Target::Scalar(s)) => *offset = s,
        _ => return None,
    }
    Some(c)
}

/// Refuses an answer the solver knows is wrong ([`EditError::Unsolved`]): hard residuals above
/// [`crate::solver::laplacian::HARD_TOLERANCE`], non-finite points or energies, times that are not finite or do
/// not increase.
fn check_solution(
    spatial: Option<&(Vec<crate::solver::laplacian::SpatialPath>, SpatialStats)>,
    time: Option<&TimeResult>,
) -> Result<(), EditError> {
    use crate::solver::laplacian::HARD_TOLERANCE;
    let unsolved = |detail: String| Err(EditError::Unsolved { detail });
    if let Some((paths, stats)) = spatial {
        if !(stats.hard_max.is_finite() && stats.hard_max <= HARD_TOLERANCE) {
            return unsolved(format!(
                "the hard path constraints are missed by {:.3e} m (tolerance {HARD_TOLERANCE:e} m)",
                stats.hard_max
            ));
        }
        if !(stats.shape.is_finite() && stats.scale.is_finite() && stats.soft_rms.is_finite()) {
            return unsolved("a path energy is not finite".into());
        }
        if let Some(k) = paths
            .iter()
            .position(|p| !p.points.iter().all(|q| q.is_finite()))
        {
            return unsolved(format!("path {k} has a point that is not finite"));
        }
    }
    if let Some(t) = time {
        if !(t.hard_max.is_finite() && t.hard_max <= HARD_TOLERANCE) {
            return unsolved(format!(
                "the hard time constraints are missed by {:.3e} s (tolerance {HARD_TOLERANCE:e} s)",
                t.hard_max
            ));
        }
        if !(t.energy.is_finite() && t.soft_rms.is_finite()) {
            return unsolved("the time-warp energy is not finite".into());
        }
        if let Some(k) = t.times.iter().position(|times| {
            !times.iter().all(|x| x.is_finite())
                || times
                    .windows(2)
                    .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
        }) {
            return unsolved(format!(
                "the times of path {k} are not finite or do not increase"
            ));
        }
    }
    Ok(())
}
