//! The JSON problem and result of `troupe solve`: the path solver on its own, for tools in any language.
//!
//! The format is documented, with a JSON Schema, in `docs/solve-format.md`. Errors name the JSON path of
//! the value at fault (`constraints[3].frame`), and conflicts list the constraints involved.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::error::MotionError;
use crate::solver::constraints::Constraint;
use crate::solver::edit::{EditResult, PathEditor, Timings};
use crate::solver::laplacian::{EditError, Options, PathSpec};

/// Format version written in every result.
pub const SOLVE_FORMAT_VERSION: u32 = 1;

/// One input path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemPath {
    /// Ground points `[x, z]`, metres.
    pub points: Vec<[f64; 2]>,
    /// Seconds between frames.
    pub frame_time: f64,
    /// Time of frame 0, seconds.
    #[serde(default)]
    pub t0: f64,
    /// Frame ranges `[a, b]` (both included) to keep rigid, besides automatic detection.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rigid: Vec<[usize; 2]>,
    /// Facing headings per frame (radians; 0 faces +z, π/2 faces +x), for offsets in a partner's frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub facings: Option<Vec<f64>>,
    /// Frames with both feet planted (counted as stationary).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planted: Option<Vec<bool>>,
}

/// A whole problem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Problem {
    /// The paths.
    pub paths: Vec<ProblemPath>,
    /// Constraints (see [`Constraint`]).
    #[serde(default)]
    pub constraints: Vec<Constraint>,
    /// Solver options.
    #[serde(default)]
    pub options: Options,
}

/// One output path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResultPath {
    /// Edited points `[x, z]`.
    pub points: Vec<[f64; 2]>,
    /// Time of every frame.
    pub times: Vec<f64>,
    /// Rigid (stationary) frame ranges `[a, b]`.
    pub rigid: Vec<[usize; 2]>,
    /// Frames flagged for tangent flipping.
    pub flipped: Vec<usize>,
}

/// Energies of the three systems.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Energies {
    /// Shape-preserving phase, Eq. (5), m².
    pub shape: f64,
    /// Scale compensation, m².
    pub scale: f64,
    /// Time warp, Eq. (8), s².
    pub time: f64,
}

/// Constraint residuals.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Residuals {
    /// Largest hard residual, spatial (m) or temporal (s).
    pub hard_max: f64,
    /// RMS of soft spatial residuals (m).
    pub soft_rms: f64,
    /// Largest hard temporal residual (s).
    pub time_hard_max: f64,
    /// RMS of soft temporal residuals (s).
    pub time_soft_rms: f64,
}

/// The result of `troupe solve`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// [`SOLVE_FORMAT_VERSION`].
    pub version: u32,
    /// Per input path.
    pub paths: Vec<ResultPath>,
    /// Energies.
    pub energy: Energies,
    /// Residuals.
    pub residuals: Residuals,
    /// Rounds of the time-warp active set.
    pub inequality_iterations: usize,
    /// Largest condition estimate of the spatial factorisations.
    pub condition_estimate: f64,
    /// What the spatial solve regularised and restructured (see `docs/architecture.md`).
    #[serde(default)]
    pub numerics: Numerics,
    /// Wall-clock times, milliseconds.
    pub timing_ms: Timings,
}

/// The spatial solve's numerics: rows it restructured and the regularisation it factored (both removed
/// from the answer by refinement against the exact system).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Numerics {
    /// Hard rows that are combinations of others (consistent: met through those).
    pub dependent_hard_rows: usize,
    /// Heavy soft rows solved in the augmented block.
    pub heavy_soft_rows: usize,
    /// Quasi-definite regularisation of the hard rows' block, relative to the mean diagonal.
    pub quasi_definite: f64,
    /// Gauge (least-deformation) weight, relative to the mean diagonal.
    pub gauge: f64,
    /// Refinement steps of a solve.
    pub refinement_steps: usize,
}

fn ranges(flags: &[bool]) -> Vec<[usize; 2]> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < flags.len() {
        if flags[i] {
            let a = i;
            while i + 1 < flags.len() && flags[i + 1] {
                i += 1;
            }
            out.push([a, i]);
        }
        i += 1;
    }
    out
}

impl Problem {
    #[cfg(feature = "json")]
    /// Parses a problem; `file` names it in errors.
    pub fn from_json(text: &str, file: &str) -> Result<Self, MotionError> {
        let err = |path: String, message: String| MotionError::Json {
            file: file.to_owned(),
            path,
            message,
        };
        if let Ok(value) = serde_json::from_str::<serde_json::Value>(text) {
            crate::solver::constraints::check_json_keys(&value)
                .map_err(|(path, message)| err(path, message))?;
        }
        let mut de = serde_json::Deserializer::from_str(text);
        let problem = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let path = path.trim_end_matches('?').trim_end_matches('.');
            let path = if path.is_empty() {
                "(document)".to_owned()
            } else {
                path.to_owned()
            };
            err(path, e.into_inner().to_string())
        })?;
        // Nothing but white space may follow the document.
        de.end().map_err(|e| {
            err(
                "(document)".to_owned(),
                format!("text after the end of the JSON document ({e})"),
            )
        })?;
        Ok(problem)
    }

    /// Solver inputs.
    #[must_use]
    pub fn specs(&self) -> Vec<PathSpec> {
        self.paths
            .iter()
            .map(|p| PathSpec {
                points: p.points.iter().map(|q| DVec2::from(*q)).collect(),
                frame_time: p.frame_time,
                t0: p.t0,
                facings: p.facings.clone(),
                planted: p.planted.clone(),
                rigid: p.rigid.clone(),
                steps: None,
            })
            .collect()
    }

    /// Solves, naming the JSON location of any problem.
    pub fn solve(&self, file: &str) -> Result<Solution, MotionError> {
        for (k, p) in self.paths.iter().enumerate() {
            let at = |f: &str| format!("paths[{k}].{f}");
            let n = p.points.len();
            if p.facings.as_ref().is_some_and(|f| f.len() != n) {
                return Err(MotionError::Json {
                    file: file.into(),
                    path: at("facings"),
                    message: format!("needs {n} values, one per point"),
                });
            }
            if p.planted.as_ref().is_some_and(|f| f.len() != n) {
                return Err(MotionError::Json {
                    file: file.into(),
                    path: at("planted"),
                    message: format!("needs {n} values, one per point"),
                });
            }
            if let Some((i, r)) = p
                .rigid
                .iter()
                .enumerate()
                .find(|(_, r)| r[0] > r[1] || r[1] >= n)
            {
                return Err(MotionError::Json {
                    file: file.into(),
                    path: format!("paths[{k}].rigid[{i}]"),
                    message: format!("range {r:?} is not inside 0..{n}"),
                });
            }
        }
        let editor = PathEditor::new(self.specs(), self.constraints.clone(), self.options.clone())
            .map_err(|e| {
                edit_error(
                    &e,
                    file,
                    |i| format!("constraints[{i}]"),
                    |k| format!("paths[{k}]"),
                    |i| {
                        self.constraints
                            .get(i)
                            .map_or_else(String::new, describe_constraint)
                    },
                )
            })?;
        Ok(Solution::from_result(editor.result()))
    }
}

impl Solution {
    /// Packs an editor result.
    #[must_use]
    pub fn from_result(r: &EditResult) -> Self {
        Self {
            version: SOLVE_FORMAT_VERSION,
            paths: r
                .paths
                .iter()
                .map(|p| ResultPath {
                    points: p.points.iter().map(glam::DVec2::to_array).collect(),
                    times: p.times.clone(),
                    rigid: ranges(&p.rigid),
                    flipped: p
                        .flipped
                        .iter()
                        .enumerate()
                        .filter(|(_, f)| **f)
                        .map(|(i, _)| i)
                        .collect(),
                })
                .collect(),
            energy: Energies {
                shape: r.spatial.shape,
                scale: r.spatial.scale,
                time: r.time_energy,
            },
            residuals: Residuals {
                hard_max: r.spatial.hard_max.max(r.time_hard_max),
                soft_rms: r.spatial.soft_rms,
                time_hard_max: r.time_hard_max,
                time_soft_rms: r.time_soft_rms,
            },
            inequality_iterations: r.inequality_iterations,
            condition_estimate: r.spatial.condition,
            numerics: Numerics {
                dependent_hard_rows: r.spatial.dependent_rows,
                heavy_soft_rows: r.spatial.heavy_rows,
                quasi_definite: r.spatial.quasi_definite,
                gauge: r.spatial.gauge,
                refinement_steps: crate::solver::sparse::REFINE_STEPS,
            },
            timing_ms: r.timings,
        }
    }
}

/// A short description of a constraint for messages: its type, whose frame, and the partner's
/// (`relative_position B @237 ↔ A @236`), read from its JSON form so both constraint formats share it.
#[cfg(not(feature = "json"))]
pub fn describe_constraint<T: serde::Serialize>(_c: &T) -> String {
    // Read from the JSON form, which this build (feature `json` off) cannot write: errors name the
    // constraint by its index alone.
    String::new()
}

/// A short description of a constraint for messages (see above); with the `json` feature.
#[cfg(feature = "json")]
pub fn describe_constraint<T: serde::Serialize>(c: &T) -> String {
    let Ok(v) = serde_json::to_value(c) else {
        return String::new();
    };
    let text = |k: &str| -> Option<String> {
        let x = v.get(k)?;
        Some(x.as_str().map_or_else(|| x.to_string(), str::to_owned))
    };
    let mut out = text("type").unwrap_or_default();
    // Solver constraints number their characters (paths), scene constraints name them.
    let who = text("character").map(|c| {
        if v.get("character").is_some_and(serde_json::Value::is_number) {
            format!("path {c}")
        } else {
            c
        }
    });
    if let Some(who) = who {
        out.push(' ');
        out.push_str(&who);
    }
    if let Some(f) = text("frame")
        .or_else(|| text("frames"))
        .or_else(|| text("from"))
    {
        out.push_str(" @");
        out.push_str(&f);
    }
    if let Some(o) = text("other") {
        let o = if v.get("other").is_some_and(serde_json::Value::is_number) {
            format!("path {o}")
        } else {
            o
        };
        out.push_str(" \u{2194} ");
        out.push_str(&o);
        if let Some(f) = text("other_frame") {
            out.push_str(" @");
            out.push_str(&f);
        }
    }
    out
}

/// Turns an [`EditError`] into a file error; `path_of` maps a constraint index to its JSON path,
/// `path_name` a path index (`paths[k]` in a problem, `characters[k]` in a scene), and `describe` a
/// constraint index to a short description ([`describe_constraint`]).
pub fn edit_error(
    e: &EditError,
    file: &str,
    path_of: impl Fn(usize) -> String,
    path_name: impl Fn(usize) -> String,
    describe: impl Fn(usize) -> String,
) -> MotionError {
    let (path, message) = match e {
        EditError::Invalid {
            index,
            kind,
            message,
        } => (path_of(*index), format!("{kind}: {message}")),
        EditError::Options { message } => ("options".to_owned(), message.clone()),
        EditError::NoDrag => ("(drag)".to_owned(), e.to_string()),
        EditError::Path { path, message } => (path_name(*path), message.clone()),
        EditError::Unsolved { detail } => (
            "(solution)".to_owned(),
            format!("the solution is not usable: {detail}"),
        ),
        EditError::Conflict {
            constraints,
            rigid,
            detail,
        } => {
            let mut names: Vec<String> = constraints
                .iter()
                .map(|i| format!("{} ({})", path_of(*i), describe(*i)))
                .collect();
            names.extend(rigid.iter().map(|(k, f)| {
                format!(
                    "the stationary stretch of {} around frame {f}",
                    path_name(*k)
                )
            }));
            (
                "constraints".to_owned(),
                format!("hard constraints conflict: {} ({detail})", names.join(", ")),
            )
        }
        EditError::TimeBounds {
            constraints,
            detail,
        } => {
            let names: Vec<String> = constraints
                .iter()
                .map(|i| format!("{} ({})", path_of(*i), describe(*i)))
                .collect();
            (
                "constraints".to_owned(),
                format!(
                    "time constraints cannot be met within h_min..h_max: {} ({detail})",
                    if names.is_empty() {
                        "the step bounds alone".to_owned()
                    } else {
                        names.join(", ")
                    }
                ),
            )
        }
    };
    MotionError::Json {
        file: file.to_owned(),
        path,
        message,
    }
}
