//! Equality-constrained sparse least squares through the KKT system of Eq. (6) and Eq. (9).
//!
//! Given soft rows `M x ≈ m` (already multiplied by their weights) and hard rows `H x = h`, we solve
//!
//! $$\begin{pmatrix} M^\top M + \varepsilon I & H^\top \\ H & 0 \end{pmatrix}
//!   \begin{pmatrix} x \\ \lambda \end{pmatrix} = \begin{pmatrix} M^\top m \\ h \end{pmatrix}$$
//!
//! with faer's sparse LU. The small Tikhonov term `ε = 10^{-10} · mean(diag MᵀM)` makes the system
//! definite in the directions no row determines (a path held by a single pin may translate, and the
//! regularisation picks the smallest such move), without changing a well-determined answer measurably.
//! Callers solve for *displacements* from the original data, so `x = 0` is the answer of an unchanged
//! problem and rounding errors scale with the edit, not with the coordinates.
//!
//! The pattern (and faer's symbolic analysis) is built once per sparsity structure; a numeric
//! factorisation is made once per set of coefficients; every right-hand side afterwards costs one
//! back-substitution plus one step of iterative refinement whose residual is formed from `M` and `H`
//! (never from the assembled `MᵀM`, whose condition number is squared). After each factorisation we
//! estimate the 1-norm condition number (Hager's method, a few extra solves) so that a singular system
//! — contradictory or duplicated hard rows — is an error, never an answer.

use faer::Par;
use faer::linalg::solvers::SolveCore;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut};

/// Rows of a sparse matrix, stored row by row (CSR).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RowMatrix {
    ptr: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
}

impl RowMatrix {
    /// An empty matrix.
    #[must_use]
    pub fn new() -> Self {
        Self { ptr: vec![0], col: Vec::new(), val: Vec::new() }
    }

    /// Appends a row of `(column, value)` entries (columns may repeat; they add up).
    pub fn push(&mut self, entries: &[(usize, f64)]) {
        for &(c, v) in entries {
            self.col.push(c);
            self.val.push(v);
        }
        self.ptr.push(self.col.len());
    }

    /// Number of rows.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.ptr.len() - 1
    }

    /// Columns and values of row `r`.
    #[must_use]
    pub fn row(&self, r: usize) -> (&[usize], &[f64]) {
        let (a, b) = (self.ptr[r], self.ptr[r + 1]);
        (&self.col[a..b], &self.val[a..b])
    }

    /// `y = A x`.
    #[must_use]
    pub fn mul(&self, x: &[f64]) -> Vec<f64> {
        (0..self.rows())
            .map(|r| {
                let (c, v) = self.row(r);
                c.iter().zip(v).map(|(c, v)| v * x[*c]).sum()
            })
            .collect()
    }

    /// `y += Aᵀ r`.
    pub fn mul_transpose_add(&self, r: &[f64], y: &mut [f64]) {
        for (row, rv) in r.iter().enumerate() {
            let (c, v) = self.row(row);
            for (c, v) in c.iter().zip(v) {
                y[*c] += v * rv;
            }
        }
    }

    /// Same columns in every row as `other` (values may differ).
    #[must_use]
    pub fn same_pattern(&self, other: &Self) -> bool {
        self.ptr == other.ptr && self.col == other.col
    }

    /// Row values, in storage order.
    #[must_use]
    pub fn values(&self) -> &[f64] {
        &self.val
    }
}

/// Why a KKT system could not be solved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum KktError {
    /// The matrix is singular or too badly conditioned to trust.
    #[error("singular system (condition estimate {condition:.1e})")]
    Singular {
        /// 1-norm condition estimate (infinite when the factorisation itself failed).
        condition: f64,
    },
    /// faer reported an error.
    #[error("sparse factorisation failed: {0}")]
    Factorisation(String),
}

/// Condition numbers above this are treated as singular.
pub const MAX_CONDITION: f64 = 1e14;

/// A factored KKT system, reusable for new right-hand sides and, with the same pattern, new values.
#[derive(Debug, Clone)]
pub struct Kkt {
    n: usize,
    m: usize,
    col_ptr: Vec<usize>,
    /// For every pair `(a, b)` of every soft row, in row order, the value slot of `(a, b)`.
    scatter_soft: Vec<usize>,
    /// For every hard entry, the slots of `(n + i, c)` and `(c, n + i)`.
    scatter_hard: Vec<(usize, usize)>,
    /// Slots of the diagonal of the `x` block.
    diag: Vec<usize>,
    soft_pattern: RowMatrix,
    hard_pattern: RowMatrix,
    pattern: SymbolicSparseColMat<usize>,
    symbolic: SymbolicLu<usize>,
    lu: Option<Lu<usize, f64>>,
    values: Vec<f64>,
    epsilon: f64,
    condition: f64,
    norm1: f64,
}

impl Kkt {
    /// Analyses the pattern of `soft` (n columns) and `hard`, then factors their values.
    pub fn new(n: usize, soft: &RowMatrix, hard: &RowMatrix) -> Result<Self, KktError> {
        let m = hard.rows();
        let size = n + m;
        // Collect (col, row) pairs of the full matrix.
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        for r in 0..soft.rows() {
            let (c, _) = soft.row(r);
            for &a in c {
                for &b in c {
                    pairs.push((b, a));
                }
            }
        }
        for i in 0..m {
            let (c, _) = hard.row(i);
            for &col in c {
                pairs.push((col, n + i));
                pairs.push((n + i, col));
            }
        }
        for j in 0..n {
            pairs.push((j, j));
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut col_ptr = vec![0usize; size + 1];
        let mut row_idx = Vec::with_capacity(pairs.len());
        for &(c, r) in &pairs {
            col_ptr[c + 1] += 1;
            row_idx.push(r);
        }
        for c in 0..size {
            col_ptr[c + 1] += col_ptr[c];
        }
        let slot = |c: usize, r: usize| -> usize {
            let a = col_ptr[c];
            let b = col_ptr[c + 1];
            a + row_idx[a..b].binary_search(&r).unwrap_or_else(|_| unreachable!("pattern holds every entry"))
        };
        let mut scatter_soft = Vec::new();
        for r in 0..soft.rows() {
            let (c, _) = soft.row(r);
            for &a in c {
                for &b in c {
                    scatter_soft.push(slot(b, a));
                }
            }
        }
        let mut scatter_hard = Vec::new();
        for i in 0..m {
            let (c, _) = hard.row(i);
            for &col in c {
                scatter_hard.push((slot(col, n + i), slot(n + i, col)));
            }
        }
        let diag = (0..n).map(|j| slot(j, j)).collect();
        let pattern = SymbolicSparseColMat::new_checked(size, size, col_ptr.clone(), None, row_idx);
        let symbolic = SymbolicLu::try_new(pattern.as_ref()).map_err(|e| KktError::Factorisation(format!("{e:?}")))?;
        let values = vec![0.0; pattern.row_idx().len()];
        let mut kkt = Self {
            n,
            m,
            col_ptr,
            scatter_soft,
            scatter_hard,
            diag,
            soft_pattern: soft.clone(),
            hard_pattern: hard.clone(),
            pattern,
            symbolic,
            lu: None,
            values,
            epsilon: 0.0,
            condition: f64::INFINITY,
            norm1: 0.0,
        };
        kkt.refactor(soft, hard)?;
        Ok(kkt)
    }

    /// Whether `soft` and `hard` have the pattern this system was analysed for.
    #[must_use]
    pub fn matches(&self, n: usize, soft: &RowMatrix, hard: &RowMatrix) -> bool {
        self.n == n && self.soft_pattern.same_pattern(soft) && self.hard_pattern.same_pattern(hard)
    }

    /// Factors new values with the same pattern (symbolic analysis reused).
    pub fn refactor(&mut self, soft: &RowMatrix, hard: &RowMatrix) -> Result<(), KktError> {
        self.values.iter_mut().for_each(|v| *v = 0.0);
        let mut k = 0;
        for r in 0..soft.rows() {
            let (c, v) = soft.row(r);
            debug_assert_eq!(c.len(), v.len());
            for va in v {
                for vb in v {
                    self.values[self.scatter_soft[k]] += va * vb;
                    k += 1;
                }
            }
        }
        let mut k = 0;
        for i in 0..self.m {
            let (_, v) = hard.row(i);
            for val in v {
                let (s1, s2) = self.scatter_hard[k];
                self.values[s1] += val;
                self.values[s2] += val;
                k += 1;
            }
        }
        let trace: f64 = self.diag.iter().map(|&d| self.values[d]).sum();
        self.epsilon = 1e-10 * (trace / self.n.max(1) as f64).max(1e-6);
        for &d in &self.diag {
            self.values[d] += self.epsilon;
        }
        self.soft_pattern = soft.clone();
        self.hard_pattern = hard.clone();
        let size = self.n + self.m;
        // Column 1-norm of the assembled matrix, for the condition estimate.
        self.norm1 = (0..size)
            .map(|c| self.values[self.col_ptr[c]..self.col_ptr[c + 1]].iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        let mat = SparseColMatRef::new(self.pattern.as_ref(), &self.values);
        let lu = Lu::try_new_with_symbolic(self.symbolic.clone(), mat).map_err(|_| {
            self.lu = None;
            KktError::Singular { condition: f64::INFINITY }
        })?;
        self.lu = Some(lu);
        self.condition = self.estimate_condition();
        if !(self.condition.is_finite() && self.condition < MAX_CONDITION) {
            let condition = self.condition;
            self.lu = None;
            return Err(KktError::Singular { condition });
        }
        Ok(())
    }

    /// 1-norm condition estimate of the last factorisation.
    #[must_use]
    pub fn condition(&self) -> f64 {
        self.condition
    }

    /// Number of unknowns `n` (without multipliers).
    #[must_use]
    pub fn unknowns(&self) -> usize {
        self.n
    }

    fn solve_raw(&self, rhs: &mut [f64], transpose: bool) {
        let Some(lu) = &self.lu else { return };
        let n = rhs.len();
        let mat = MatMut::from_column_major_slice_mut(rhs, n, 1);
        if transpose {
            lu.solve_transpose_in_place_with_conj(Conj::No, mat);
        } else {
            lu.solve_in_place_with_conj(Conj::No, mat);
        }
    }

    /// Hager's estimate of `‖A‖₁ ‖A⁻¹‖₁`.
    fn estimate_condition(&self) -> f64 {
        let size = self.n + self.m;
        if size == 0 {
            return 1.0;
        }
        let mut x = vec![1.0 / size as f64; size];
        let mut estimate = 0.0f64;
        for _ in 0..5 {
            let mut y = x.clone();
            self.solve_raw(&mut y, false);
            if !y.iter().all(|v| v.is_finite()) {
                return f64::INFINITY;
            }
            let norm: f64 = y.iter().map(|v| v.abs()).sum();
            if norm <= estimate {
                break;
            }
            estimate = norm;
            let mut z: Vec<f64> = y.iter().map(|v| if *v >= 0.0 { 1.0 } else { -1.0 }).collect();
            self.solve_raw(&mut z, true);
            let (j, zmax) = z.iter().enumerate().fold((0, 0.0f64), |(bj, bv), (j, v)| if v.abs() > bv { (j, v.abs()) } else { (bj, bv) });
            let ztx: f64 = z.iter().zip(&x).map(|(a, b)| a * b).sum();
            if zmax <= ztx {
                break;
            }
            x.iter_mut().for_each(|v| *v = 0.0);
            x[j] = 1.0;
        }
        estimate * self.norm1
    }

    /// Solves for `x` (length n) and the multipliers (length m), with one step of iterative refinement.
    ///
    /// `soft_rhs` are the weighted targets of the soft rows, `hard_rhs` the hard targets; the matrices must
    /// be the ones last factored.
    pub fn solve(&self, soft: &RowMatrix, soft_rhs: &[f64], hard: &RowMatrix, hard_rhs: &[f64]) -> Result<(Vec<f64>, Vec<f64>), KktError> {
        if self.lu.is_none() {
            return Err(KktError::Singular { condition: self.condition });
        }
        let (n, m) = (self.n, self.m);
        let mut b = vec![0.0; n + m];
        soft.mul_transpose_add(soft_rhs, &mut b[..n]);
        b[n..].copy_from_slice(hard_rhs);
        let mut sol = b.clone();
        self.solve_raw(&mut sol, false);
        // One refinement step: r = b − A·sol, with A applied through M and H.
        let x = &sol[..n];
        let lambda = &sol[n..];
        let mut r = vec![0.0; n + m];
        let mx = soft.mul(x);
        let resid: Vec<f64> = soft_rhs.iter().zip(&mx).map(|(t, v)| t - v).collect();
        soft.mul_transpose_add(&resid, &mut r[..n]);
        for j in 0..n {
            r[j] -= self.epsilon * x[j];
        }
        let neg_lambda: Vec<f64> = lambda.iter().map(|l| -l).collect();
        hard.mul_transpose_add(&neg_lambda, &mut r[..n]);
        let hx = hard.mul(x);
        for i in 0..m {
            r[n + i] = hard_rhs[i] - hx[i];
        }
        self.solve_raw(&mut r, false);
        for (s, d) in sol.iter_mut().zip(&r) {
            *s += d;
        }
        if !sol.iter().all(|v| v.is_finite()) {
            return Err(KktError::Singular { condition: self.condition });
        }
        let lambda = sol.split_off(n);
        Ok((sol, lambda))
    }
}

/// Runs faer single-threaded: our targets are per core, and systems are independent per component.
pub fn use_one_thread() {
    faer::set_global_parallelism(Par::Seq);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn least_squares_with_exact_constraint() {
        // Minimise (x0 - 1)^2 + (x1 - 3)^2 subject to x0 + x1 = 2  →  x = (0, 2).
        let mut soft = RowMatrix::new();
        soft.push(&[(0, 1.0)]);
        soft.push(&[(1, 1.0)]);
        let mut hard = RowMatrix::new();
        hard.push(&[(0, 1.0), (1, 1.0)]);
        let kkt = Kkt::new(2, &soft, &hard).unwrap();
        let (x, _) = kkt.solve(&soft, &[1.0, 3.0], &hard, &[2.0]).unwrap();
        assert!((x[0] - 0.0).abs() < 1e-9 && (x[1] - 2.0).abs() < 1e-9, "{x:?}");
    }

    #[test]
    fn duplicated_hard_rows_are_singular() {
        let mut soft = RowMatrix::new();
        soft.push(&[(0, 1.0)]);
        let mut hard = RowMatrix::new();
        hard.push(&[(0, 1.0)]);
        hard.push(&[(0, 1.0)]);
        assert!(matches!(Kkt::new(1, &soft, &hard), Err(KktError::Singular { .. })));
    }
}
