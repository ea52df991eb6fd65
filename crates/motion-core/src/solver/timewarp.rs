//! Interactive time warping of many tracks (Section 4.4).
//!
//! Each track's frames are originally uniform, `t_{i+1} − t_i = h`. The warp keeps that as well as it
//! can, rows `T^k t^k = h` of Eq. (8), stacked with the weighted soft temporal constraints `B_t t = b_t`
//! into `M_t`, subject to the hard ones `H_t t = h_t`: the KKT system of Eq. (9), solved for the
//! displacement from the uniform times. Only the first (shape) phase is used: scale compensation is
//! harmful in one dimension (the paper's remark).
//!
//! Monotonicity and bounded slow-down: `h_min ≤ t_{i+1} − t_i ≤ h_max`. As the paper does, we solve
//! without them, then add the equality `t_{i+1} − t_i = h_min` (or `h_max`) for every violated step as a
//! hard row and solve again, until no step is out of bounds (an active set that only grows, so it ends).
//! Tracks that no synchronisation links are separate systems.

use crate::solver::constraints::Constraint;
use crate::solver::laplacian::{EditError, Options, PathSpec};
use crate::solver::sparse::{Kkt, RowMatrix};

#[derive(Clone, Debug)]
struct Row1 {
    terms: Vec<(usize, usize, f64)>,
    target: f64,
    /// Index of the user constraint, if any.
    constraint: Option<usize>,
}

impl Row1 {
    fn eval(&self, t: &[Vec<f64>]) -> f64 {
        self.terms.iter().map(|(k, i, c)| c * t[*k][*i]).sum()
    }
}

/// Result of the time warp.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TimeResult {
    /// Per track, the time of every frame.
    pub times: Vec<Vec<f64>>,
    /// Energy `‖M_t t − m_t‖²` of the uniformity rows (s²).
    pub energy: f64,
    /// Per track, its share of `energy`.
    pub path_energy: Vec<f64>,
    /// Largest hard residual (s).
    pub hard_max: f64,
    /// RMS of the soft constraint residuals (s).
    pub soft_rms: f64,
    /// Rounds of the active set (1 when no bound was hit).
    pub iterations: usize,
    /// Steps held at a bound.
    pub active_steps: usize,
}

fn weight(c: &Constraint, h: f64) -> f64 {
    c.strength().weight * h
}

/// Factorisations of the unbounded time systems (first active-set round), per component, kept between
/// updates: a new target is a new right-hand side, new coefficients a numeric refactorisation.
#[derive(Debug, Default)]
pub struct TimeCache {
    base: std::collections::BTreeMap<Vec<usize>, Kkt>,
    /// Values must be refactored even if unchanged (after [`TimeCache::invalidate`]).
    stale: bool,
}

impl TimeCache {
    /// Forces numeric refactorisation on the next solve (symbolic analyses are kept).
    pub fn invalidate(&mut self) {
        self.stale = true;
    }
}

/// Time-warps `paths` under the temporal constraints among `constraints` (without a cache).
pub fn solve(
    paths: &[PathSpec],
    constraints: &[Constraint],
    options: &Options,
) -> Result<TimeResult, EditError> {
    solve_cached(paths, constraints, options, &mut TimeCache::default())
}

/// Time-warps `paths`, reusing and updating `cache`.
#[allow(clippy::too_many_lines)]
pub fn solve_cached(
    paths: &[PathSpec],
    constraints: &[Constraint],
    options: &Options,
    cache: &mut TimeCache,
) -> Result<TimeResult, EditError> {
    let np = paths.len();
    let uniform: Vec<Vec<f64>> = paths.iter().map(PathSpec::original_times).collect();
    let mut result = TimeResult {
        path_energy: vec![0.0; np],
        times: uniform.clone(),
        iterations: 0,
        ..Default::default()
    };
    if !(options.h_min_ratio.is_finite()
        && options.h_max_ratio.is_finite()
        && 0.0 < options.h_min_ratio
        && options.h_min_ratio <= 1.0
        && options.h_max_ratio >= 1.0)
    {
        return Err(EditError::Options {
            message: "need 0 < h_min_ratio ≤ 1 ≤ h_max_ratio".into(),
        });
    }
    // Components linked by sync.
    let mut parent: Vec<usize> = (0..np).collect();
    let mut constrained = vec![false; np];
    let mut rows_of: Vec<(usize, Row1, bool, f64)> = Vec::new(); // (constraint index, row, hard, weight)
    for (index, c) in constraints.iter().enumerate() {
        if !c.is_temporal() {
            continue;
        }
        let bad = |m: String| EditError::Invalid {
            index,
            kind: c.kind(),
            message: m,
        };
        let k = c.path();
        if k >= np {
            return Err(bad(format!("path {k} does not exist ({np} paths)")));
        }
        let n = paths[k].points.len();
        let h = paths[k].frame_time;
        let frame_ok = |k: usize, f: usize| -> Result<(), EditError> {
            let n = paths[k].points.len();
            if f < n {
                Ok(())
            } else {
                Err(bad(format!("frame {f} out of range 0..{n} for path {k}")))
            }
        };
        constrained[k] = true;
        let row = match c {
            Constraint::AbsoluteTime { frame, time, .. } => {
                frame_ok(k, *frame)?;
                if !time.is_finite() {
                    return Err(bad("time must be finite".into()));
                }
                Row1 {
                    terms: vec![(k, *frame, 1.0)],
                    target: *time,
                    constraint: Some(index),
                }
            }
            Constraint::Duration {
                from, to, duration, ..
            } => {
                frame_ok(k, *to)?;
                if from >= to {
                    return Err(bad(format!("frame {to} is not after frame {from}")));
                }
                if !(duration.is_finite() && *duration > 0.0) {
                    return Err(bad("duration must be a positive number".into()));
                }
                let _ = n;
                Row1 {
                    terms: vec![(k, *to, 1.0), (k, *from, -1.0)],
                    target: *duration,
                    constraint: Some(index),
                }
            }
            Constraint::Sync {
                frame,
                other,
                other_frame,
                offset,
                ..
            } => {
                if *other >= np {
                    return Err(bad(format!("path {other} does not exist ({np} paths)")));
                }
                if *other == k {
                    return Err(bad("a synchronisation needs two different paths".into()));
                }
                frame_ok(k, *frame)?;
                frame_ok(*other, *other_frame)?;
                if !offset.is_finite() {
                    return Err(bad("offset must be finite".into()));
                }
                constrained[*other] = true;
                let (ra, rb) = (
                    crate::solver::laplacian::union_find_root(&mut parent, k),
                    crate::solver::laplacian::union_find_root(&mut parent, *other),
                );
                parent[ra.max(rb)] = ra.min(rb);
                Row1 {
                    terms: vec![(k, *frame, 1.0), (*other, *other_frame, -1.0)],
                    target: *offset,
                    constraint: Some(index),
                }
            }
            _ => continue,
        };
        rows_of.push((index, row, c.strength().hard, weight(c, h)));
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> =
        std::collections::BTreeMap::new();
    for (k, &linked) in constrained.iter().enumerate() {
        if linked {
            let r = crate::solver::laplacian::union_find_root(&mut parent, k);
            groups.entry(r).or_default().push(k);
        }
    }
    let mut soft_sq = 0.0;
    let mut soft_n = 0usize;
    result.iterations = usize::from(!groups.is_empty());
    for (_, members) in groups {
        let mut base = vec![usize::MAX; np];
        let mut n = 0;
        for &k in &members {
            base[k] = n;
            n += paths[k].points.len();
        }
        let col = |k: usize, i: usize| base[k] + i;
        let mut soft: Vec<(Row1, f64)> = Vec::new();
        for &k in &members {
            let h = paths[k].frame_time;
            for i in 0..paths[k].points.len() - 1 {
                // A step standing for m frames weighs 1/√m: m equal frame steps stretched by δ in all
                // cost m·(δ/m)² = δ²/m, so subsampled paths approximate the full energy.
                let step = paths[k].step(i);
                soft.push((
                    Row1 {
                        terms: vec![(k, i + 1, 1.0), (k, i, -1.0)],
                        target: step,
                        constraint: None,
                    },
                    (h / step).sqrt(),
                ));
            }
        }
        let mut hard: Vec<Row1> = Vec::new();
        for (_, row, is_hard, w) in &rows_of {
            if base[row.terms[0].0] == usize::MAX {
                continue;
            }
            if *is_hard {
                hard.push(row.clone());
            } else {
                soft.push((row.clone(), *w));
            }
        }
        let user_hard = hard.len();
        let build =
            |soft: &[(Row1, f64)], hard: &[Row1]| -> (RowMatrix, Vec<f64>, RowMatrix, Vec<f64>) {
                let mut sm = RowMatrix::new();
                let mut sr = Vec::with_capacity(soft.len());
                for (r, w) in soft {
                    let e: Vec<(usize, f64)> = r
                        .terms
                        .iter()
                        .map(|(k, i, c)| (col(*k, *i), c * w))
                        .collect();
                    sm.push(&e);
                    sr.push(w * (r.target - r.eval(&uniform)));
                }
                let mut hm = RowMatrix::new();
                let mut hr = Vec::with_capacity(hard.len());
                for r in hard {
                    let e: Vec<(usize, f64)> =
                        r.terms.iter().map(|(k, i, c)| (col(*k, *i), *c)).collect();
                    hm.push(&e);
                    hr.push(r.target - r.eval(&uniform));
                }
                (sm, sr, hm, hr)
            };
        let user_ids: Vec<usize> = hard.iter().filter_map(|r| r.constraint).collect();
        let mut active: std::collections::BTreeSet<(usize, usize)> =
            std::collections::BTreeSet::new();
        let mut times = uniform.clone();
        let mut rounds = 0usize;
        loop {
            rounds += 1;
            if rounds > options.max_inequality_iterations {
                return Err(EditError::TimeBounds {
                    constraints: user_ids,
                    detail: format!("no feasible warp after {} rounds", rounds - 1),
                });
            }
            let (sm, sr, hm, hr) = build(&soft, &hard);
            let map_err = |e: crate::solver::sparse::KktError| {
                if let crate::solver::sparse::KktError::Conflict { rows, residual } = &e {
                    let mut named: Vec<usize> = rows
                        .iter()
                        .filter_map(|&r| hard.get(r)?.constraint)
                        .collect();
                    named.sort_unstable();
                    named.dedup();
                    let bounds = rows
                        .iter()
                        .any(|&r| hard.get(r).is_some_and(|h| h.constraint.is_none()));
                    if bounds {
                        return EditError::TimeBounds {
                            constraints: named,
                            detail: format!(
                                "{} steps held at a bound; the rows combine to 0 = {residual:.3e} s",
                                active.len()
                            ),
                        };
                    }
                    return EditError::Conflict {
                        constraints: named,
                        rigid: Vec::new(),
                        detail: format!(
                            "time warp: their hard rows combine to 0 = {residual:.3e} s"
                        ),
                    };
                }
                if rounds == 1 {
                    EditError::Unsolved {
                        detail: format!("time warp: {e}"),
                    }
                } else {
                    EditError::TimeBounds {
                        constraints: user_ids.clone(),
                        detail: format!("{} steps held at a bound: {e}", active.len()),
                    }
                }
            };
            let fresh;
            let kkt: &Kkt = if rounds == 1 {
                let entry = cache.base.remove(&members);
                let k = match entry {
                    Some(mut k) if k.matches(n, &sm, &hm) => {
                        if cache.stale || !k.same_values(&sm, &hm) {
                            k.refactor(&sm, &hm).map_err(map_err)?;
                        }
                        k
                    }
                    _ => Kkt::new(n, &sm, &hm).map_err(map_err)?,
                };
                cache.base.insert(members.clone(), k);
                &cache.base[&members]
            } else {
                fresh = Kkt::new(n, &sm, &hm).map_err(map_err)?;
                &fresh
            };
            let (x, _) = kkt.solve(&sm, &sr, &hm, &hr).map_err(map_err)?;
            for &k in &members {
                for (i, t) in times[k].iter_mut().enumerate() {
                    *t = uniform[k][i] + x[col(k, i)];
                }
            }
            let mut added = false;
            for &k in &members {
                let tol = 1e-12 * paths[k].frame_time.max(1.0);
                for i in 0..times[k].len() - 1 {
                    let h = paths[k].step(i);
                    let (lo, hi) = (options.h_min_ratio * h, options.h_max_ratio * h);
                    let step = times[k][i + 1] - times[k][i];
                    let bound = if step < lo - tol {
                        Some(lo)
                    } else if step > hi + tol {
                        Some(hi)
                    } else {
                        None
                    };
                    if let Some(b) = bound
                        && active.insert((k, i))
                    {
                        hard.push(Row1 {
                            terms: vec![(k, i + 1, 1.0), (k, i, -1.0)],
                            target: b,
                            constraint: None,
                        });
                        added = true;
                    }
                }
            }
            if !added {
                break;
            }
        }
        result.iterations = result.iterations.max(rounds);
        result.active_steps += active.len();
        for (r, w) in &soft {
            let e = r.eval(&times) - r.target;
            if r.constraint.is_some() {
                soft_sq += e * e;
                soft_n += 1;
            } else {
                result.energy += w * w * e * e;
                result.path_energy[r.terms[0].0] += w * w * e * e;
            }
        }
        for r in &hard[..user_hard] {
            result.hard_max = result.hard_max.max((r.eval(&times) - r.target).abs());
        }
        for &k in &members {
            result.times[k].clone_from(&times[k]);
        }
    }
    result.soft_rms = if soft_n > 0 {
        (soft_sq / soft_n as f64).sqrt()
    } else {
        0.0
    };
    cache.stale = false;
    Ok(result)
}
