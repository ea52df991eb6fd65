//! Envelope (profile) `LDLᵀ` for the KKT systems of a single path or a few short ones.
//!
//! A path's Laplacian rows (Eqs. (4)–(7)) couple a frame with its stencil neighbours, and its time-warp
//! rows (Eq. (9)) couple neighbouring steps, so in frame order the normal equations are banded. A
//! constraint's multiplier placed right after the last unknown it touches keeps that band. In such an
//! order the factor's fill stays inside each row's *envelope* (from its first nonzero column to the
//! diagonal), so the factorisation needs no symbolic analysis beyond the envelope itself: `O(nnz)` to
//! set up where a general sparse `LDLᵀ` orders (AMD), builds an elimination tree and counts columns —
//! which dominated the cost of the thousands of small systems discrete editing solves per update
//! (one subsampled single-path system per candidate, Section 5.2).
//!
//! The factorisation is the same quasi-definite `LDLᵀ` as the general one (no pivoting; pivots whose
//! sign disagrees with the expected one are regularised exactly as faer's dynamic regularisation does),
//! and the caller ([`crate::solver::sparse`]) refines every solve against the exact system either way.
//! [`Envelope::analyse`] declines systems whose envelope is wide (several paths linked by relative
//! constraints far apart in frame order) and large ones (a scene's, factored once per drag): those keep
//! the general solver.

/// Average envelope width (entries per row, diagonal included) up to which the envelope factorisation
/// is used. A single path's shape rows give widths of 3–12 (interleaved `x, y`, widened stencils over
/// stationary stretches); a row linking two paths far apart in the ordering makes it hundreds.
pub(crate) const MAX_MEAN_WIDTH: usize = 24;

/// Largest system (unknowns and multipliers) factored by envelope. Above it the one-off cost of AMD and
/// the symbolic analysis is small against the solves a factorisation serves (a scene's drag reuses one
/// for every update), and rows linking paths far apart in frame order can keep the mean width under
/// [`MAX_MEAN_WIDTH`] while costing more than AMD's fill in every solve: without this limit the
/// whole-scene drags of `troupe bench table1` ran 1.3–1.8× slower (relay 1.9–2.6 → 3.4–3.5 ms, stacking
/// 2.9–4.5 → 5.6–6.1 ms per update); with it they use AMD as before. The discrete evaluation's
/// subsampled single-path systems have about a hundred (80–180 on the stacking scene).
pub(crate) const MAX_SIZE: usize = 400;

/// An envelope factorisation of a symmetric matrix given by its upper triangle (CSC), in the order
/// chosen by [`Envelope::analyse`].
#[derive(Clone, Debug)]
pub(crate) struct Envelope {
    /// New position → original index.
    perm: Vec<usize>,
    /// Per row (new numbering): its first column in the envelope.
    first: Vec<usize>,
    /// Per row: where its entries start in `l` (row `i` holds columns `first[i] ..= i`).
    start: Vec<usize>,
    /// Per entry of the caller's value array: its position in `l`.
    slot: Vec<usize>,
    /// The factor: strictly lower entries `L_ij` of every row and its pivot `D_ii` last.
    l: Vec<f64>,
}

impl Envelope {
    /// The envelope of the matrix with upper-triangle pattern `col_ptr`, `row_idx` (`size` columns,
    /// rows sorted within a column) in the order "unknowns `0..n` as they are, every other index (a
    /// multiplier) right after the last unknown it touches"; `None` when the system is larger than
    /// [`MAX_SIZE`] or its mean row width exceeds [`MAX_MEAN_WIDTH`].
    pub(crate) fn analyse(
        size: usize,
        n: usize,
        col_ptr: &[usize],
        row_idx: &[usize],
    ) -> Option<Self> {
        if size > MAX_SIZE {
            return None;
        }
        // Position key of every index: an unknown at its own column, a multiplier after the last
        // unknown it touches (ties broken by index, so the order is deterministic).
        let mut last_unknown = vec![0usize; size];
        for c in n..size {
            let rows = &row_idx[col_ptr[c]..col_ptr[c + 1]];
            last_unknown[c] = rows.iter().copied().filter(|&r| r < n).max().unwrap_or(n);
        }
        let mut perm: Vec<usize> = (0..size).collect();
        perm.sort_by_key(|&j| {
            if j < n {
                (j, 0usize, j)
            } else {
                (last_unknown[j], 1, j)
            }
        });
        let mut inverse = vec![0usize; size];
        for (new, &old) in perm.iter().enumerate() {
            inverse[old] = new;
        }
        let mut first: Vec<usize> = (0..size).collect();
        for c in 0..size {
            for &r in &row_idx[col_ptr[c]..col_ptr[c + 1]] {
                let (a, b) = (inverse[r], inverse[c]);
                let (row, col) = if a >= b { (a, b) } else { (b, a) };
                first[row] = first[row].min(col);
            }
        }
        let mut start = Vec::with_capacity(size + 1);
        let mut total = 0usize;
        for (i, &f) in first.iter().enumerate() {
            start.push(total);
            total += i - f + 1;
        }
        start.push(total);
        if total > MAX_MEAN_WIDTH * size.max(1) {
            return None;
        }
        let mut slot = Vec::with_capacity(row_idx.len());
        for c in 0..size {
            for &r in &row_idx[col_ptr[c]..col_ptr[c + 1]] {
                let (a, b) = (inverse[r], inverse[c]);
                let (row, col) = if a >= b { (a, b) } else { (b, a) };
                slot.push(start[row] + col - first[row]);
            }
        }
        Some(Self {
            perm,
            first,
            start,
            slot,
            l: vec![0.0; total],
        })
    }

    /// Number of stored factor entries.
    pub(crate) fn len(&self) -> usize {
        self.l.len()
    }

    /// Factors the matrix whose upper-triangle values (in the analysed pattern's order) are `values`.
    /// `signs[j]` is the expected sign of original index `j`'s pivot; a pivot on the wrong side of
    /// `±epsilon` becomes `±delta` (faer's dynamic regularisation). Fails on a zero or non-finite
    /// pivot.
    pub(crate) fn factor(
        &mut self,
        values: &[f64],
        signs: &[i8],
        delta: f64,
        epsilon: f64,
    ) -> Result<(), String> {
        self.l.iter_mut().for_each(|v| *v = 0.0);
        for (&s, &v) in self.slot.iter().zip(values) {
            self.l[s] += v;
        }
        let size = self.first.len();
        for i in 0..size {
            let (fi, si) = (self.first[i], self.start[i]);
            // Row i, left to right: g_ij = a_ij − Σ_k g_ik L_jk (g_ik = L_ik D_k, not yet divided).
            for j in fi..i {
                let (fj, sj) = (self.first[j], self.start[j]);
                let lo = fi.max(fj);
                let (head, tail) = self.l.split_at_mut(si);
                let row_j = &head[sj + lo - fj..sj + j - fj];
                let row_i = &tail[lo - fi..j - fi];
                let dot: f64 = row_i.iter().zip(row_j).map(|(a, b)| a * b).sum();
                tail[j - fi] -= dot;
            }
            let mut d = self.l[si + i - fi];
            for j in fi..i {
                let dj = self.l[self.start[j] + j - self.first[j]];
                let g = self.l[si + j - fi];
                let lij = g / dj;
                d -= g * lij;
                self.l[si + j - fi] = lij;
            }
            let sign = signs[self.perm[i]];
            if sign > 0 && d <= epsilon {
                d = delta;
            } else if sign < 0 && d >= -epsilon {
                d = -delta;
            }
            if d == 0.0 || !d.is_finite() {
                return Err(format!("pivot {i} of {size} is {d}"));
            }
            self.l[si + i - fi] = d;
        }
        Ok(())
    }

    /// Solves `K z = rhs` in place with the last factorisation.
    pub(crate) fn solve_in_place(&self, rhs: &mut [f64]) {
        let size = self.first.len();
        let mut y: Vec<f64> = self.perm.iter().map(|&p| rhs[p]).collect();
        for i in 0..size {
            let (fi, si) = (self.first[i], self.start[i]);
            let row = &self.l[si..si + i - fi];
            let dot: f64 = row.iter().zip(&y[fi..i]).map(|(a, b)| a * b).sum();
            y[i] -= dot;
        }
        for (i, yi) in y.iter_mut().enumerate() {
            *yi /= self.l[self.start[i] + i - self.first[i]];
        }
        for i in (0..size).rev() {
            let (fi, si) = (self.first[i], self.start[i]);
            let yi = y[i];
            let row = &self.l[si..si + i - fi];
            for (yk, l) in y[fi..i].iter_mut().zip(row) {
                *yk -= l * yi;
            }
        }
        for (i, &p) in self.perm.iter().enumerate() {
            rhs[p] = y[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Upper-triangle CSC of a dense symmetric matrix's nonzeros.
    fn upper(a: &[Vec<f64>]) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let size = a.len();
        let mut col_ptr = vec![0];
        let (mut rows, mut vals) = (Vec::new(), Vec::new());
        for c in 0..size {
            for (r, row) in a.iter().enumerate().take(c + 1) {
                if row[c] != 0.0 || r == c {
                    rows.push(r);
                    vals.push(row[c]);
                }
            }
            col_ptr.push(rows.len());
        }
        (col_ptr, rows, vals)
    }

    #[test]
    fn solves_a_banded_kkt_system_with_a_multiplier() {
        // Four unknowns with second-difference rows plus identity, one hard row x1 + x2 = 1 as
        // multiplier index 4 (quasi-definite block −1e-8).
        let mut a = vec![vec![0.0; 5]; 5];
        for i in 0..4 {
            a[i][i] = 3.0;
            if i + 1 < 4 {
                a[i][i + 1] = -1.0;
                a[i + 1][i] = -1.0;
            }
        }
        a[1][4] = 1.0;
        a[4][1] = 1.0;
        a[2][4] = 1.0;
        a[4][2] = 1.0;
        a[4][4] = -1e-8;
        let (cp, ri, v) = upper(&a);
        let mut env = Envelope::analyse(5, 4, &cp, &ri).expect("narrow");
        env.factor(&v, &[1, 1, 1, 1, -1], 1e-12, 1e-20)
            .expect("factors");
        let x_true = [0.3, -0.2, 0.9, 0.4, -1.5];
        let mut b: Vec<f64> = (0..5)
            .map(|r| (0..5).map(|c| a[r][c] * x_true[c]).sum())
            .collect();
        env.solve_in_place(&mut b);
        for (x, t) in b.iter().zip(x_true) {
            assert!((x - t).abs() < 1e-9, "{x} vs {t}");
        }
    }

    #[test]
    fn declines_a_wide_envelope() {
        // An arrow matrix whose last unknown couples to every other: the envelope is the whole
        // lower triangle once the size exceeds twice the width limit.
        let size = 4 * MAX_MEAN_WIDTH;
        let mut a = vec![vec![0.0; size]; size];
        for (i, row) in a.iter_mut().enumerate() {
            row[i] = 2.0;
        }
        for i in 0..size - 1 {
            a[0][i + 1] = 0.1;
            a[i + 1][0] = 0.1;
        }
        let (cp, ri, _) = upper(&a);
        assert!(Envelope::analyse(size, size, &cp, &ri).is_none());
    }

    #[test]
    fn declines_a_large_system() {
        // A tridiagonal matrix: width 2 everywhere, accepted up to the size limit and not beyond.
        let tridiagonal = |size: usize| {
            let mut col_ptr = vec![0];
            let mut rows = Vec::new();
            for c in 0..size {
                if c > 0 {
                    rows.push(c - 1);
                }
                rows.push(c);
                col_ptr.push(rows.len());
            }
            (col_ptr, rows)
        };
        let (cp, ri) = tridiagonal(MAX_SIZE);
        assert!(Envelope::analyse(MAX_SIZE, MAX_SIZE, &cp, &ri).is_some());
        let (cp, ri) = tridiagonal(MAX_SIZE + 1);
        assert!(Envelope::analyse(MAX_SIZE + 1, MAX_SIZE + 1, &cp, &ri).is_none());
    }
}
