//! A character's motion as a sequence of clip pieces, and the discrete transformations of Section 5.1
//! on it.
//!
//! Positions `0 … n − 1` index the character's frames (its pieces played one after another), as the
//! frames of constraints do. For a similar pair of frames at positions `p < q` (or between a position and
//! a frame of another clip) the transformations are (paper, Fig. 7):
//!
//! - **deletion** (forward transition `p → q + 1`): positions `p + 1 … q` are removed;
//! - **duplication** (backward transition `q → p + 1`): positions `p + 1 … q` play twice;
//! - **insertion** (transitions `p → j + 1` and `k → p + 1`, with `j` and `k` similar to `p`): frames
//!   `j + 1 … k` of another clip play after position `p`;
//! - **replacement** (transitions `p → k + 1` and `l → q + 1`): positions `p + 1 … q` are replaced by frames
//!   `k + 1 … l` of another clip.
//!
//! Every result is again a sequence of pieces, so transformations compose and the scene file stores them
//! as segments. Position 0 is never affected, so the character keeps its placement. The splices are made
//! by [`motion_core::body::splice::append_segment`] (ground alignment of the similar frames, short pose blend);
//! [`spliced_path`] makes the same ground alignment on root paths alone, for evaluating candidates
//! without building poses.

use glam::{DAffine3, DVec2, DVec3};
use motion_core::Clip;
use motion_core::body::path::RootPath;
use motion_core::body::splice::{append_segment, ground_frame};
use motion_core::error::MotionError;
use motion_core::solver::constraints::Constraint;

use crate::graph::{FrameRef, MotionGraph};

/// Frames `from..to` (exclusive) of one source clip.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Piece {
    /// Source clip index in the graph.
    pub source: usize,
    /// First frame.
    pub from: usize,
    /// One past the last frame.
    pub to: usize,
}

impl Piece {
    /// Number of frames.
    #[must_use]
    pub fn len(&self) -> usize {
        self.to - self.from
    }

    /// Whether it has no frames.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.to <= self.from
    }
}

/// A character's motion: pieces played one after another.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Timeline {
    pieces: Vec<Piece>,
    /// Position of each piece's first frame.
    starts: Vec<usize>,
    len: usize,
}

impl Timeline {
    /// A timeline from pieces (empty ones dropped, contiguous neighbours merged).
    #[must_use]
    pub fn new(pieces: impl IntoIterator<Item = Piece>) -> Self {
        let mut merged: Vec<Piece> = Vec::new();
        for p in pieces {
            if p.is_empty() {
                continue;
            }
            match merged.last_mut() {
                Some(last) if last.source == p.source && last.to == p.from => last.to = p.to,
                _ => merged.push(p),
            }
        }
        let mut starts = Vec::with_capacity(merged.len());
        let mut len = 0;
        for p in &merged {
            starts.push(len);
            len += p.len();
        }
        Self {
            pieces: merged,
            starts,
            len,
        }
    }

    /// The pieces.
    #[must_use]
    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// Number of frames.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it has no frames.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The source frame played at position `pos`.
    #[must_use]
    pub fn source_at(&self, pos: usize) -> Option<FrameRef> {
        if pos >= self.len {
            return None;
        }
        let k = self.starts.partition_point(|&s| s <= pos) - 1;
        let p = &self.pieces[k];
        Some(FrameRef {
            source: p.source,
            frame: p.from + (pos - self.starts[k]),
        })
    }

    /// Positions where a new piece starts (splices), excluding 0.
    #[must_use]
    pub fn joins(&self) -> Vec<usize> {
        self.starts.iter().copied().skip(1).collect()
    }

    /// The pieces covering positions `range`.
    #[must_use]
    pub fn slice(&self, range: std::ops::Range<usize>) -> Vec<Piece> {
        let mut out = Vec::new();
        let (a, b) = (range.start, range.end.min(self.len));
        for (p, &s) in self.pieces.iter().zip(&self.starts) {
            let (lo, hi) = (a.max(s), b.min(s + p.len()));
            if lo < hi {
                out.push(Piece {
                    source: p.source,
                    from: p.from + (lo - s),
                    to: p.from + (hi - s),
                });
            }
        }
        out
    }
}

/// Kinds of discrete transformation.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Frames removed (a forward transition).
    Deletion,
    /// Frames of the motion itself played twice (a backward transition).
    Duplication,
    /// Frames of another clip (or another part of the same one) inserted.
    Insertion,
    /// Frames replaced by frames of another clip.
    Replacement,
}

/// A discrete transformation of one timeline (positions as in the module documentation).
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Transformation {
    /// Remove positions `after + 1 ..= last`.
    Deletion {
        /// `p`.
        after: usize,
        /// `q`.
        last: usize,
    },
    /// Play positions `after + 1 ..= last` twice.
    Duplication {
        /// `p`.
        after: usize,
        /// `q`.
        last: usize,
    },
    /// Play `piece` after position `after`.
    Insertion {
        /// `p`.
        after: usize,
        /// The inserted frames.
        piece: Piece,
    },
    /// Replace positions `after + 1 ..= last` by `piece`.
    Replacement {
        /// `p`.
        after: usize,
        /// `q`.
        last: usize,
        /// The new frames.
        piece: Piece,
    },
}

impl Transformation {
    /// Its kind.
    #[must_use]
    pub fn kind(&self) -> Kind {
        match self {
            Self::Deletion { .. } => Kind::Deletion,
            Self::Duplication { .. } => Kind::Duplication,
            Self::Insertion { .. } => Kind::Insertion,
            Self::Replacement { .. } => Kind::Replacement,
        }
    }

    /// The position after which the motion changes.
    #[must_use]
    pub fn after(&self) -> usize {
        match *self {
            Self::Deletion { after, .. }
            | Self::Duplication { after, .. }
            | Self::Insertion { after, .. }
            | Self::Replacement { after, .. } => after,
        }
    }

    /// Old positions removed (empty for duplication and insertion).
    #[must_use]
    pub fn removed(&self) -> std::ops::Range<usize> {
        match *self {
            Self::Deletion { after, last } | Self::Replacement { after, last, .. } => {
                after + 1..last + 1
            }
            Self::Duplication { last, .. } => last + 1..last + 1,
            Self::Insertion { after, .. } => after + 1..after + 1,
        }
    }

    /// Number of frames inserted.
    #[must_use]
    pub fn inserted(&self) -> usize {
        match *self {
            Self::Deletion { .. } => 0,
            Self::Duplication { after, last } => last - after,
            Self::Insertion { piece, .. } | Self::Replacement { piece, .. } => piece.len(),
        }
    }

    /// The old positions the transformation spans (for the enclosing rule): removed or copied frames, or
    /// the insertion point.
    #[must_use]
    pub fn span(&self) -> (usize, usize) {
        match *self {
            Self::Deletion { after, last }
            | Self::Duplication { after, last }
            | Self::Replacement { after, last, .. } => (after + 1, last),
            Self::Insertion { after, .. } => (after, after),
        }
    }

    /// Where the changed frames start in the new timeline, and how many there are.
    #[must_use]
    pub fn new_span(&self) -> (usize, usize) {
        match *self {
            Self::Deletion { after, .. } => (after + 1, 0),
            Self::Duplication { last, .. } => (last + 1, self.inserted()),
            Self::Insertion { after, .. } | Self::Replacement { after, .. } => {
                (after + 1, self.inserted())
            }
        }
    }

    /// New position of old position `old`, or `None` when the frame is removed.
    #[must_use]
    pub fn map(&self, old: usize) -> Option<usize> {
        let removed = self.removed();
        let at = removed.start;
        if old < at {
            Some(old)
        } else if old < removed.end {
            None
        } else {
            Some(old - removed.len() + self.inserted())
        }
    }

    /// The transformed timeline.
    #[must_use]
    pub fn apply(&self, t: &Timeline) -> Timeline {
        let n = t.len();
        let mut pieces = Vec::new();
        match *self {
            Self::Deletion { after, last } => {
                pieces.extend(t.slice(0..after + 1));
                pieces.extend(t.slice(last + 1..n));
            }
            Self::Duplication { after, last } => {
                pieces.extend(t.slice(0..last + 1));
                pieces.extend(t.slice(after + 1..last + 1));
                pieces.extend(t.slice(last + 1..n));
            }
            Self::Insertion { after, piece } => {
                pieces.extend(t.slice(0..after + 1));
                pieces.push(piece);
                pieces.extend(t.slice(after + 1..n));
            }
            Self::Replacement { after, last, piece } => {
                pieces.extend(t.slice(0..after + 1));
                pieces.push(piece);
                pieces.extend(t.slice(last + 1..n));
            }
        }
        Timeline::new(pieces)
    }
}

/// Why a constraint stops a transformation.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Blocked {
    /// Index of the constraint.
    pub constraint: usize,
}

/// The constraints after `t` is applied to path `path`, or the first constraint it would break: an
/// instant frame or the boundary of a range removed (the paper's constraint rule), or — for relative
/// constraints over a range, whose frames pair one to one with the partner's — a range whose length would
/// change.
pub fn remap_constraints(
    constraints: &[Constraint],
    path: usize,
    t: &Transformation,
) -> Result<Vec<Constraint>, Blocked> {
    let mut out = Vec::with_capacity(constraints.len());
    for (i, c) in constraints.iter().enumerate() {
        let mut c = c.clone();
        if (c.path() == path || c.other() == Some(path)) && !c.remap_frames(&path, &|f| t.map(f)) {
            return Err(Blocked { constraint: i });
        }
        out.push(c);
    }
    Ok(out)
}

/// Rigid ground transform taking `from`'s ground frame to `to`'s.
fn ground_map(to: DAffine3, from: DAffine3) -> DAffine3 {
    to * from.inverse()
}

fn yaw_of(t: &DAffine3) -> f64 {
    let f = t.transform_vector3(DVec3::Z);
    f.x.atan2(f.z)
}

fn frame2(p: DVec2, facing: f64) -> DAffine3 {
    DAffine3::from_rotation_translation(
        glam::DQuat::from_rotation_y(facing),
        DVec3::new(p.x, 0.0, p.y),
    )
}

/// Ground points and facings of a timeline's motion without building poses: each piece's root path
/// moved as [`motion_core::body::splice::append_segment`] moves its clip. `placement` maps the first piece's
/// source ground frames to the character's.
#[must_use]
pub fn spliced_path(
    graph: &MotionGraph,
    timeline: &Timeline,
    placement: &DAffine3,
) -> (Vec<DVec2>, Vec<f64>) {
    let mut points: Vec<DVec2> = Vec::with_capacity(timeline.len());
    let mut facings: Vec<f64> = Vec::with_capacity(timeline.len());
    for (k, piece) in timeline.pieces().iter().enumerate() {
        let src: &RootPath = &graph.sources[piece.source].path;
        let map = if k == 0 {
            *placement
        } else {
            let last = points.len() - 1;
            let mut target = frame2(points[last], facings[last]);
            if piece.from > 0 {
                ground_map(target, ground_frame(src, piece.from - 1))
            } else {
                let step = if last > 0 {
                    points[last] - points[last - 1]
                } else {
                    DVec2::ZERO
                };
                target.translation += DVec3::new(step.x, 0.0, step.y);
                ground_map(target, ground_frame(src, piece.from))
            }
        };
        let yaw = yaw_of(&map);
        for f in piece.from..piece.to {
            let p = src.points[f];
            let q = map.transform_point3(DVec3::new(p.x, 0.0, p.y));
            points.push(DVec2::new(q.x, q.z));
            let psi = src.facings[f] + yaw;
            // Keep facings continuous across pieces.
            let psi = match facings.last() {
                Some(&prev) => motion_core::body::path::unwrap_near(psi, prev),
                None => psi,
            };
            facings.push(psi);
        }
    }
    (points, facings)
}

/// The clip of a timeline: the first piece moved by `placement`, the others joined by
/// [`append_segment`].
pub fn build_clip(
    graph: &MotionGraph,
    timeline: &Timeline,
    placement: &DAffine3,
) -> Result<Clip, MotionError> {
    let mut pieces = timeline.pieces().iter();
    let Some(first) = pieces.next() else {
        return Err(MotionError::Invalid("an empty timeline has no clip".into()));
    };
    let src = &graph.sources[first.source];
    let mut clip = src.clip.trimmed(first.from..first.to)?;
    clip.transform_root(*placement);
    for p in pieces {
        let s = &graph.sources[p.source];
        append_segment(&src.skeleton, &mut clip, &s.clip, p.from, p.to)?;
    }
    Ok(clip)
}

/// The ground transform placing source frame `source_frame` where the character's frame 0 stands.
#[must_use]
pub fn placement_of(character_path: &RootPath, source: &RootPath, source_frame: usize) -> DAffine3 {
    ground_map(
        ground_frame(character_path, 0),
        ground_frame(source, source_frame),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use motion_core::solver::constraints::Frames;

    fn tl() -> Timeline {
        Timeline::new([
            Piece {
                source: 0,
                from: 0,
                to: 10,
            },
            Piece {
                source: 1,
                from: 5,
                to: 15,
            },
        ])
    }

    #[test]
    fn positions_map_to_source_frames() {
        let t = tl();
        assert_eq!(t.len(), 20);
        assert_eq!(
            t.source_at(9),
            Some(FrameRef {
                source: 0,
                frame: 9
            })
        );
        assert_eq!(
            t.source_at(10),
            Some(FrameRef {
                source: 1,
                frame: 5
            })
        );
        assert_eq!(t.source_at(20), None);
        assert_eq!(t.joins(), vec![10]);
        assert_eq!(t.slice(8..12).len(), 2);
    }

    #[test]
    fn transformations_compose_and_map_frames() {
        let t = tl();
        let del = Transformation::Deletion { after: 3, last: 7 };
        let d = del.apply(&t);
        assert_eq!(d.len(), 16);
        assert_eq!(del.map(3), Some(3));
        assert_eq!(del.map(5), None);
        assert_eq!(del.map(8), Some(4));
        assert_eq!(d.source_at(4), t.source_at(8));
        let dup = Transformation::Duplication { after: 2, last: 6 };
        let u = dup.apply(&t);
        assert_eq!(u.len(), 24);
        assert_eq!(u.source_at(7), t.source_at(3));
        assert_eq!(dup.map(7), Some(11));
        assert_eq!(u.source_at(11), t.source_at(7));
        // Deleting what was duplicated gives the original back (merged pieces).
        let back = Transformation::Deletion { after: 6, last: 10 }.apply(&u);
        assert_eq!(back, t);
        let rep = Transformation::Replacement {
            after: 4,
            last: 12,
            piece: Piece {
                source: 2,
                from: 0,
                to: 3,
            },
        };
        let r = rep.apply(&t);
        assert_eq!(r.len(), 20 - 8 + 3);
        assert_eq!(rep.map(13), Some(8));
        assert_eq!(r.source_at(8), t.source_at(13));
    }

    #[test]
    fn constraints_on_removed_frames_block_the_transformation() {
        let pin = |frame| Constraint::PinPosition {
            character: 0,
            frames: Frames::Instant { frame },
            target: DVec2::ZERO,
            strength: motion_core::solver::constraints::Strength::hard(),
        };
        let del = Transformation::Deletion { after: 3, last: 7 };
        assert_eq!(
            remap_constraints(&[pin(0), pin(5)], 0, &del),
            Err(Blocked { constraint: 1 })
        );
        let ok = remap_constraints(&[pin(0), pin(9)], 0, &del).unwrap();
        assert_eq!(ok[1], pin(5));
        // Another path's constraints are untouched.
        let mut other = pin(5);
        if let Constraint::PinPosition {
            character: path, ..
        } = &mut other
        {
            *path = 1;
        }
        assert_eq!(
            remap_constraints(&[other.clone()], 0, &del).unwrap()[0],
            other
        );
    }
}
