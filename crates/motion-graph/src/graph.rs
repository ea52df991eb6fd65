//! The motion graph (Section 5.1): frames of the loaded clips as nodes, transitions between similar
//! frames as edges.
//!
//! Clips are grouped by skeleton (same joint names and hierarchy); frames of different skeletons are
//! never compared. Within a group the distance of every pair of frames is `D(i, j) = ‖f_i − f_j‖` over the
//! features of [`crate::features`], computed as `‖f_i‖² + ‖f_j‖² − 2 f_i·f_j` with one dense Gram product
//! per block of rows (faer's matrix multiply), blocks in parallel (rayon). A pair becomes a **similar
//! pair** when `D(i, j)` is a local minimum of the matrix over a `(2r + 1)²` neighbourhood (`r =`
//! [`GraphOptions::neighbourhood`]) and below [`GraphOptions::max_distance`]; pairs of the same clip closer
//! than [`GraphOptions::min_gap_s`] are skipped (the diagonal band is trivially similar). The paper
//! speaks of local maxima of a *similarity* matrix; these are the same pairs.
//!
//! A similar pair `(i, j)`, `i` before `j`, gives two transitions: forward `i → j + 1` (play `j + 1` after
//! `i`, deleting `i + 1 … j`) and backward `j → i + 1` (duplicating `i + 1 … j`); transitions between two
//! clips join them the same way. [`crate::timeline`] turns them into edits of a character's motion.

use motion_core::clock::Stopwatch;

use faer::{Accum, MatMut, MatRef, Par};
use motion_core::Clip;
use motion_core::body::path::{PathOptions, RootPath};
use motion_core::body::skeleton::Skeleton;
use rayon::prelude::*;

use crate::features::{FeatureWeights, clip_features, feature_len};

/// A clip in the graph.
#[derive(Clone, Debug)]
pub struct Source {
    /// Name (file name or scene clip name).
    pub name: String,
    /// Its skeleton.
    pub skeleton: Skeleton,
    /// The motion, at the graph's frame time.
    pub clip: Clip,
    /// Its root path.
    pub path: RootPath,
    /// Skeleton group (clips of one group can be joined).
    pub group: usize,
    /// World positions of the two ankles at every frame (for aligning splices on the stance foot), when
    /// the skeleton has feet.
    pub ankles: Option<Vec<[glam::DVec3; 2]>>,
}

impl Source {
    /// A source from a clip (its root path is extracted).
    #[must_use]
    pub fn new(name: impl Into<String>, skeleton: Skeleton, clip: Clip) -> Self {
        let path = RootPath::extract(&skeleton, &clip, &PathOptions::default());
        let ankles = motion_core::body::contact::ankles(&skeleton).map(|[l, r]| {
            let mut w = Vec::new();
            (0..clip.frame_count())
                .map(|f| {
                    clip.world_positions(&skeleton, f, &mut w);
                    [w[l], w[r]]
                })
                .collect()
        });
        Self {
            name: name.into(),
            skeleton,
            clip,
            path,
            group: 0,
            ankles,
        }
    }
}

/// A frame of a source clip.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct FrameRef {
    /// Source index.
    pub source: usize,
    /// Frame of that source.
    pub frame: usize,
}

/// Two similar frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similar {
    /// The earlier frame (by source, then frame).
    pub a: FrameRef,
    /// The later one.
    pub b: FrameRef,
    /// Their feature distance.
    pub distance: f64,
}

/// Settings of graph construction.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraphOptions {
    /// Feature weights.
    pub weights: FeatureWeights,
    /// Largest feature distance of a transition (radian-equivalents, see [`crate::features`]).
    pub max_distance: f64,
    /// Local-minimum neighbourhood radius, frames.
    pub neighbourhood: usize,
    /// Same-clip pairs closer than this (seconds) are not transitions.
    pub min_gap_s: f64,
}

impl GraphOptions {
    /// These options with [`GraphOptions::weights`] set to `value`.
    #[must_use]
    pub fn with_weights(mut self, value: FeatureWeights) -> Self {
        self.weights = value;
        self
    }

    /// These options with [`GraphOptions::max_distance`] set to `value`.
    #[must_use]
    pub fn with_max_distance(mut self, value: f64) -> Self {
        self.max_distance = value;
        self
    }

    /// These options with [`GraphOptions::neighbourhood`] set to `value`.
    #[must_use]
    pub fn with_neighbourhood(mut self, value: usize) -> Self {
        self.neighbourhood = value;
        self
    }

    /// These options with [`GraphOptions::min_gap_s`] set to `value`.
    #[must_use]
    pub fn with_min_gap_s(mut self, value: f64) -> Self {
        self.min_gap_s = value;
        self
    }
}

impl Default for GraphOptions {
    fn default() -> Self {
        Self {
            weights: FeatureWeights::default(),
            max_distance: 1.0,
            neighbourhood: 3,
            min_gap_s: 0.25,
        }
    }
}

/// What building the graph found.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GraphStats {
    /// Source clips.
    pub sources: usize,
    /// Skeleton groups.
    pub groups: usize,
    /// Frames (nodes).
    pub frames: usize,
    /// Similar pairs (each gives a forward and a backward transition).
    pub pairs: usize,
    /// Wall-clock build time, milliseconds (features, distances, minima).
    pub build_ms: f64,
    /// Distance of each frame to its nearest frame outside its own neighbourhood: minimum.
    pub nearest_min: f64,
    /// … median.
    pub nearest_median: f64,
    /// … maximum.
    pub nearest_max: f64,
    /// Median distance of the kept pairs.
    pub pair_median: f64,
}

/// The motion graph of a set of clips.
#[derive(Clone, Debug)]
pub struct MotionGraph {
    /// The clips.
    pub sources: Vec<Source>,
    /// Similar pairs, sorted by `(a, b)`.
    pub pairs: Vec<Similar>,
    /// Per source and frame, indices into `pairs` of the pairs that frame belongs to.
    by_frame: Vec<Vec<Vec<u32>>>,
    /// Build statistics.
    pub stats: GraphStats,
    /// The options used.
    pub options: GraphOptions,
}

fn same_skeleton(a: &Skeleton, b: &Skeleton) -> bool {
    a.names() == b.names() && a.parents() == b.parents()
}

impl MotionGraph {
    /// Builds the graph of `sources` (all at the same frame time).
    #[must_use]
    pub fn build(mut sources: Vec<Source>, options: &GraphOptions) -> Self {
        let start = Stopwatch::start();
        // Skeleton groups.
        let mut reps: Vec<usize> = Vec::new();
        for i in 0..sources.len() {
            let g = reps
                .iter()
                .position(|&r| same_skeleton(&sources[r].skeleton, &sources[i].skeleton));
            sources[i].group = g.unwrap_or_else(|| {
                reps.push(i);
                reps.len() - 1
            });
        }
        let mut pairs = Vec::new();
        let mut nearest = Vec::new();
        for g in 0..reps.len() {
            let members: Vec<usize> = (0..sources.len())
                .filter(|&i| sources[i].group == g)
                .collect();
            let (p, near) = group_pairs(&sources, &members, options);
            pairs.extend(p);
            nearest.extend(near);
        }
        pairs.sort_by_key(|x: &Similar| (x.a, x.b));
        let mut by_frame: Vec<Vec<Vec<u32>>> = sources
            .iter()
            .map(|s| vec![Vec::new(); s.clip.frame_count()])
            .collect();
        for (k, p) in pairs.iter().enumerate() {
            by_frame[p.a.source][p.a.frame].push(k as u32);
            by_frame[p.b.source][p.b.frame].push(k as u32);
        }
        nearest.sort_by(f64::total_cmp);
        let mut ds: Vec<f64> = pairs.iter().map(|p| p.distance).collect();
        ds.sort_by(f64::total_cmp);
        let med = |v: &[f64]| if v.is_empty() { 0.0 } else { v[v.len() / 2] };
        let stats = GraphStats {
            sources: sources.len(),
            groups: reps.len(),
            frames: sources.iter().map(|s| s.clip.frame_count()).sum(),
            pairs: pairs.len(),
            build_ms: start.ms(),
            nearest_min: nearest.first().copied().unwrap_or(0.0),
            nearest_median: med(&nearest),
            nearest_max: nearest.last().copied().unwrap_or(0.0),
            pair_median: med(&ds),
        };
        Self {
            sources,
            pairs,
            by_frame,
            stats,
            options: *options,
        }
    }

    /// The frames similar to `r`, with their distances.
    pub fn similar_to(&self, r: FrameRef) -> impl Iterator<Item = (FrameRef, f64)> + '_ {
        self.by_frame
            .get(r.source)
            .and_then(|s| s.get(r.frame))
            .into_iter()
            .flatten()
            .map(move |&k| {
                let p = &self.pairs[k as usize];
                (if p.a == r { p.b } else { p.a }, p.distance)
            })
    }

    /// Whether two frames form a similar pair.
    #[must_use]
    pub fn are_similar(&self, x: FrameRef, y: FrameRef) -> bool {
        self.similar_to(x).any(|(r, _)| r == y)
    }
}

/// Rows of the distance matrix computed per Gram product.
const BLOCK: usize = 128;

/// Similar pairs within one skeleton group, and each frame's nearest distance (outside its neighbourhood).
fn group_pairs(
    sources: &[Source],
    members: &[usize],
    options: &GraphOptions,
) -> (Vec<Similar>, Vec<f64>) {
    let joints = sources[members[0]].clip.joint_count();
    let d = feature_len(joints);
    let mut feats: Vec<f64> = Vec::new();
    let mut owner: Vec<FrameRef> = Vec::new();
    let per: Vec<Vec<f64>> = members
        .par_iter()
        .map(|&s| clip_features(&sources[s].clip, &sources[s].path, &options.weights))
        .collect();
    for (&s, f) in members.iter().zip(&per) {
        feats.extend_from_slice(f);
        owner.extend((0..sources[s].clip.frame_count()).map(|frame| FrameRef { source: s, frame }));
    }
    let n = owner.len();
    if n == 0 {
        return (Vec::new(), Vec::new());
    }
    let norms: Vec<f64> = feats
        .chunks(d)
        .map(|r| r.iter().map(|x| x * x).sum())
        .collect();
    let all = MatRef::from_row_major_slice(&feats, n, d);
    // Distance matrix, row-major, f32 (n ≤ a few thousand per group).
    let mut dist = vec![0.0f32; n * n];
    dist.par_chunks_mut(BLOCK * n)
        .enumerate()
        .for_each(|(b, out)| {
            let r0 = b * BLOCK;
            let rows = out.len() / n;
            let mut g = vec![0.0f64; rows * n];
            {
                let gm = MatMut::from_row_major_slice_mut(&mut g, rows, n);
                faer::linalg::matmul::matmul(
                    gm,
                    Accum::Replace,
                    all.subrows(r0, rows),
                    all.transpose(),
                    1.0,
                    Par::Seq,
                );
            }
            for i in 0..rows {
                for j in 0..n {
                    let v = norms[r0 + i] + norms[j] - 2.0 * g[i * n + j];
                    out[i * n + j] = v.max(0.0).sqrt() as f32;
                }
            }
        });
    let h = sources[members[0]].clip.frame_time();
    let gap = ((options.min_gap_s / h).ceil() as usize).max(options.neighbourhood + 1);
    let r = options.neighbourhood as isize;
    let too_close =
        |x: FrameRef, y: FrameRef| x.source == y.source && x.frame.abs_diff(y.frame) < gap;
    let rows: Vec<(Vec<Similar>, f64)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut found = Vec::new();
            let mut nearest = f64::INFINITY;
            for j in 0..n {
                if too_close(owner[i], owner[j]) {
                    continue;
                }
                let v = dist[i * n + j];
                nearest = nearest.min(f64::from(v));
                if j <= i || f64::from(v) > options.max_distance {
                    continue;
                }
                // Local minimum over the neighbourhood (ties broken towards the lower index).
                let mut is_min = true;
                'outer: for di in -r..=r {
                    for dj in -r..=r {
                        if di == 0 && dj == 0 {
                            continue;
                        }
                        let (ii, jj) = (i as isize + di, j as isize + dj);
                        if ii < 0 || jj < 0 || ii >= n as isize || jj >= n as isize {
                            continue;
                        }
                        let (ii, jj) = (ii as usize, jj as usize);
                        // Stay within the same pair of clips.
                        if owner[ii].source != owner[i].source
                            || owner[jj].source != owner[j].source
                            || too_close(owner[ii], owner[jj])
                        {
                            continue;
                        }
                        let w = dist[ii * n + jj];
                        if w.total_cmp(&v).then((ii, jj).cmp(&(i, j))).is_lt() {
                            is_min = false;
                            break 'outer;
                        }
                    }
                }
                if is_min {
                    found.push(Similar {
                        a: owner[i],
                        b: owner[j],
                        distance: f64::from(v),
                    });
                }
            }
            (found, nearest)
        })
        .collect();
    let mut pairs = Vec::new();
    let mut nearest = Vec::with_capacity(n);
    for (p, m) in rows {
        pairs.extend(p);
        if m.is_finite() {
            nearest.push(m);
        }
    }
    (pairs, nearest)
}
