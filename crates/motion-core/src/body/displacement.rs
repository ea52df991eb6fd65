//! Hierarchical displacement mapping (Lee and Shin 1999) over the frames of a clip.
//!
//! Corrections known at some frames (the IK fixes at frames where a foot must stay planted) become a
//! smooth displacement for every frame: a sum of uniform cubic B-splines whose knot spacing halves from
//! level to level. Each level fits the residual the coarser ones left at the samples with the B-spline
//! approximation of Lee, Wolberg and Shin's multilevel B-splines (every sample spreads its value over the
//! four control points it touches, weighted by the squared basis values). The coarse levels give the
//! broad, smooth shape — corrections fade in before a contact and out after it — and the fine levels bring the map to the samples exactly enough that a last IK pass only has
//! rounding to fix.
//!
//! Levels: knot spacings 8, 4, 2 and 1 frames (at 30 fps: about a quarter of a second down to one frame).
//! A sample moves the four control points around it, and each control point's B-spline spans four knot
//! intervals, so a correction fades in and out within four coarse spans — 32 frames, about a second at
//! 30 fps — and frames farther than that from every sample are not changed at all.

// Loops over the `D` components of fixed-size values read best with an index.
#![allow(clippy::needless_range_loop)]

/// Knot spacings (frames) of the levels, coarse to fine.
pub const LEVELS: [usize; 4] = [8, 4, 2, 1];

/// Uniform cubic B-spline basis at parameter `t ∈ [0, 1)`.
fn basis(t: f64) -> [f64; 4] {
    let t2 = t * t;
    let t3 = t2 * t;
    [
        (1.0 - t).powi(3) / 6.0,
        (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
        (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0,
        t3 / 6.0,
    ]
}

/// One level: control points every `spacing` frames, starting one span before frame 0.
struct Level<const D: usize> {
    spacing: usize,
    control: Vec<[f64; D]>,
}

impl<const D: usize> Level<D> {
    fn locate(&self, frame: f64) -> (usize, [f64; 4]) {
        let u = frame / self.spacing as f64;
        let i = u.floor();
        (i as usize, basis(u - i))
    }

    fn fit(spacing: usize, frames: usize, samples: &[(usize, [f64; D])]) -> Self {
        let count = frames / spacing + 4;
        let mut num = vec![[0.0; D]; count];
        let mut den = vec![0.0; count];
        let mut level = Self {
            spacing,
            control: vec![[0.0; D]; count],
        };
        for (f, v) in samples {
            let (i, w) = level.locate(*f as f64);
            let sum2: f64 = w.iter().map(|x| x * x).sum();
            for (j, wj) in w.iter().enumerate() {
                let k = i + j;
                let phi = wj / sum2;
                for d in 0..D {
                    num[k][d] += wj * wj * phi * v[d];
                }
                den[k] += wj * wj;
            }
        }
        for k in 0..count {
            if den[k] > 0.0 {
                for d in 0..D {
                    level.control[k][d] = num[k][d] / den[k];
                }
            }
        }
        level
    }

    fn eval(&self, frame: usize) -> [f64; D] {
        let (i, w) = self.locate(frame as f64);
        let mut out = [0.0; D];
        for (j, wj) in w.iter().enumerate() {
            if let Some(c) = self.control.get(i + j) {
                for d in 0..D {
                    out[d] += wj * c[d];
                }
            }
        }
        out
    }
}

/// The displacement at every frame of a `frames`-long clip, fitted to `samples` `(frame, value)`.
///
/// Samples at frames outside the clip are ignored.
#[must_use]
pub fn fit<const D: usize>(frames: usize, samples: &[(usize, [f64; D])]) -> Vec<[f64; D]> {
    let mut out = vec![[0.0; D]; frames];
    let mut residual: Vec<(usize, [f64; D])> = samples
        .iter()
        .copied()
        .filter(|(f, _)| *f < frames)
        .collect();
    if residual.is_empty() || frames == 0 {
        return out;
    }
    for spacing in LEVELS {
        let level = Level::fit(spacing, frames, &residual);
        for (f, o) in out.iter_mut().enumerate() {
            let v = level.eval(f);
            for d in 0..D {
                o[d] += v[d];
            }
        }
        for (f, r) in &mut residual {
            let v = level.eval(*f);
            for d in 0..D {
                r[d] -= v[d];
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_samples_and_fades_out_smoothly() {
        // A plateau of corrections between frames 90 and 110 of a 200-frame clip (influence: ±32 frames).
        let samples: Vec<(usize, [f64; 1])> = (90..=110).map(|f| (f, [1.0])).collect();
        let d = fit(200, &samples);
        for f in 90..=110 {
            assert!((d[f][0] - 1.0).abs() < 0.02, "frame {f}: {}", d[f][0]);
        }
        // Far from the samples the map is zero.
        assert!(d[0][0].abs() < 1e-12 && d[199][0].abs() < 1e-12);
        // Smooth: no frame-to-frame step larger than a fraction of the plateau.
        for w in d.windows(2) {
            assert!(
                (w[1][0] - w[0][0]).abs() < 0.25,
                "{} -> {}",
                w[0][0],
                w[1][0]
            );
        }
    }

    #[test]
    fn no_samples_no_displacement() {
        let d: Vec<[f64; 3]> = fit(50, &[]);
        assert!(d.iter().all(|v| v.iter().all(|x| *x == 0.0)));
    }
}
