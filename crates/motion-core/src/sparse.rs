//! Equality-constrained sparse least squares through the KKT system of Eq. (6) and Eq. (9).
//!
//! Given soft rows `M x ≈ m` (already multiplied by their weights) and hard rows `H x = h`, we solve
//!
//! $$\begin{pmatrix} M^\top M + \varepsilon I & H^\top \\ H & 0 \end{pmatrix}
//!   \begin{pmatrix} x \\ \lambda \end{pmatrix} = \begin{pmatrix} M^\top m \\ h \end{pmatrix}$$
//!
//! The matrix is symmetric and quasi-definite: positive definite in the `x` block, negative in the
//! multipliers' Schur complement. We factor it as `L D Lᵀ` with faer's sparse Cholesky (AMD ordering,
//! supernodal when it pays), with faer's dynamic regularisation told the expected sign of every pivot:
//! a pivot that comes out tiny or of the wrong sign — a hard row that repeats others, such as two pins
//! inside one rigid segment — is replaced by `±δ` instead of breaking the factorisation. Two steps of
//! iterative refinement against the *exact* system, with residuals formed from `M` and `H` (never from the
//! assembled `MᵀM`, whose condition number is squared), then remove the regularisation's error. A hard
//! row that is redundant but consistent is thus met exactly, and one that contradicts the others is
//! caught by its residual: [`Kkt::solve`] checks every hard row and reports a singular system.
//!
//! The small Tikhonov term `ε = 10^{-10} · mean(diag MᵀM)` makes the `x` block definite in directions
//! no row determines (a path held by a single pin translates, and the regularisation picks the smallest
//! such move), without changing a determined answer measurably. Callers solve for *displacements* from
//! the original data, so `x = 0` answers an unchanged problem and rounding scales with the edit.
//!
//! The pattern and its symbolic analysis are built once per sparsity structure; a numeric factorisation
//! once per set of coefficients; every new right-hand side costs one forward and back substitution per
//! refinement step. After each factorisation we estimate the 1-norm condition number (Hager's method).
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side, Spec};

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
        Self {
            ptr: vec![0],
            col: Vec::new(),
            val: Vec::new(),
        }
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
    /// Hard rows contradict each other (their residual stays after refinement), or a value is not finite.
    #[error(
        "singular system: hard rows contradict each other (residual {residual:.1e}, condition estimate {condition:.1e})"
    )]
    Singular {
        /// Largest hard-row residual after refinement.
        residual: f64,
        /// 1-norm condition estimate of the (regularised) factorisation.
        condition: f64,
    },
    /// faer reported an error.
    #[error("sparse factorisation failed: {0}")]
    Factorisation(String),
}

/// Largest hard-row residual accepted, relative to `max(1, |h|∞)`.
pub const HARD_TOLERANCE: f64 = 1e-9;

/// A factored KKT system, reusable for new right-hand sides and, with the same pattern, new values.
pub struct Kkt {
    n: usize,
    m: usize,
    col_ptr: Vec<usize>,
    /// For every pair `(a ≤ b)` of every soft row: the slot of `(a, b)` in the upper triangle and the
    /// positions of the two factors in the soft matrix's value array.
    scatter_soft: Vec<(u32, u32, u32)>,
    /// For every hard entry, the slot of `(c, n + i)`.
    scatter_hard: Vec<usize>,
    /// Slots of the diagonal of the `x` block.
    diag: Vec<usize>,
    /// Slots of the diagonal of the multiplier block (structural zeros).
    multiplier_diag: Vec<usize>,
    /// `δ > 0` when the last factorisation needed the multiplier block set to `−δ I` (see
    /// [`Kkt::refactor`]); 0 otherwise.
    static_delta: f64,
    soft_pattern: RowMatrix,
    hard_pattern: RowMatrix,
    /// `Mᵀ` stored by rows (the soft matrix by columns), so that `Mᵀ r` gathers instead of scattering:
    /// row pointers, soft-row index of each entry, and where each entry's value sits in `M`.
    mt_ptr: Vec<usize>,
    mt_row: Vec<u32>,
    mt_src: Vec<u32>,
    mt_val: Vec<f64>,
    pattern: SymbolicSparseColMat<usize>,
    symbolic: SymbolicCholesky<usize>,
    signs: Vec<i8>,
    factor: Vec<f64>,
    values: Vec<f64>,
    scratch: std::cell::RefCell<MemBuffer>,
    epsilon: f64,
    condition: f64,
    norm1: f64,
    regularized: usize,
}

impl std::fmt::Debug for Kkt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Kkt")
            .field("n", &self.n)
            .field("m", &self.m)
            .field("nnz", &self.values.len())
            .field("factor_nnz", &self.factor.len())
            .field("condition", &self.condition)
            .field("regularized", &self.regularized)
            .finish_non_exhaustive()
    }
}

impl Kkt {
    /// Analyses the pattern of `soft` (n columns) and `hard`, then factors their values.
    pub fn new(n: usize, soft: &RowMatrix, hard: &RowMatrix) -> Result<Self, KktError> {
        let m = hard.rows();
        let size = n + m;
        // Upper-triangle (row ≤ col) pattern, column by column: count, fill, then sort and dedup each
        // (short) column — cheaper than sorting all pairs, which dominated building small systems.
        let mut count = vec![0usize; size + 1];
        for r in 0..soft.rows() {
            let (c, _) = soft.row(r);
            for &a in c {
                for &b in c {
                    if a <= b {
                        count[b + 1] += 1;
                    }
                }
            }
        }
        for i in 0..m {
            count[n + i + 1] += hard.row(i).0.len();
        }
        // Every diagonal entry, the multipliers' too (zero unless a retry regularises them).
        for j in 0..size {
            count[j + 1] += 1;
        }
        for c in 0..size {
            count[c + 1] += count[c];
        }
        let mut raw = vec![0usize; count[size]];
        let mut fill = count.clone();
        let mut put = |c: usize, r: usize| {
            raw[fill[c]] = r;
            fill[c] += 1;
        };
        for r in 0..soft.rows() {
            let (c, _) = soft.row(r);
            for &a in c {
                for &b in c {
                    if a <= b {
                        put(b, a);
                    }
                }
            }
        }
        for i in 0..m {
            for &col in hard.row(i).0 {
                put(n + i, col);
            }
        }
        for j in 0..size {
            put(j, j);
        }
        let mut col_ptr = vec![0usize; size + 1];
        let mut row_idx = Vec::with_capacity(raw.len());
        for c in 0..size {
            let column = &mut raw[count[c]..count[c + 1]];
            column.sort_unstable();
            let mut last = usize::MAX;
            for &r in column.iter() {
                if r != last {
                    row_idx.push(r);
                    last = r;
                }
            }
            col_ptr[c + 1] = row_idx.len();
        }
        let slot = |c: usize, r: usize| -> usize {
            let (a, b) = (col_ptr[c], col_ptr[c + 1]);
            a + row_idx[a..b]
                .binary_search(&r)
                .unwrap_or_else(|_| unreachable!("pattern holds every entry"))
        };
        let mut scatter_soft = Vec::new();
        for r in 0..soft.rows() {
            let start = soft.ptr[r];
            let (c, _) = soft.row(r);
            for (ia, &a) in c.iter().enumerate() {
                for (ib, &b) in c.iter().enumerate() {
                    if a <= b {
                        scatter_soft.push((
                            slot(b, a) as u32,
                            (start + ia) as u32,
                            (start + ib) as u32,
                        ));
                    }
                }
            }
        }
        let mut scatter_hard = Vec::with_capacity(hard.col.len());
        for i in 0..m {
            let (c, _) = hard.row(i);
            for &col in c {
                scatter_hard.push(slot(n + i, col));
            }
        }
        let diag = (0..n).map(|j| slot(j, j)).collect();
        let multiplier_diag = (n..size).map(|j| slot(j, j)).collect();
        let nnz = row_idx.len();
        // Transpose of the soft matrix.
        let mut mt_ptr = vec![0usize; n + 1];
        for &c in &soft.col {
            mt_ptr[c + 1] += 1;
        }
        for c in 0..n {
            mt_ptr[c + 1] += mt_ptr[c];
        }
        let mut fill = mt_ptr.clone();
        let mut mt_row = vec![0u32; soft.col.len()];
        let mut mt_src = vec![0u32; soft.col.len()];
        for r in 0..soft.rows() {
            for k in soft.ptr[r]..soft.ptr[r + 1] {
                let c = soft.col[k];
                mt_row[fill[c]] = r as u32;
                mt_src[fill[c]] = k as u32;
                fill[c] += 1;
            }
        }
        let mt_val = vec![0.0; soft.col.len()];
        let pattern = SymbolicSparseColMat::new_checked(size, size, col_ptr.clone(), None, row_idx);
        let symbolic = factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Upper,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| KktError::Factorisation(format!("{e:?}")))?;
        let factor = vec![0.0; symbolic.len_val()];
        let scratch = MemBuffer::try_new(StackReq::any_of(&[
            symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Spec::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]))
        .map_err(|e| KktError::Factorisation(format!("{e:?}")))?;
        let mut signs = vec![1i8; size];
        signs[n..].iter_mut().for_each(|s| *s = -1);
        let mut kkt = Self {
            n,
            m,
            col_ptr,
            scatter_soft,
            scatter_hard,
            diag,
            multiplier_diag,
            static_delta: 0.0,
            soft_pattern: soft.clone(),
            hard_pattern: hard.clone(),
            mt_ptr,
            mt_row,
            mt_src,
            mt_val,
            pattern,
            symbolic,
            signs,
            factor,
            values: vec![0.0; nnz],
            scratch: std::cell::RefCell::new(scratch),
            epsilon: 0.0,
            condition: f64::INFINITY,
            norm1: 0.0,
            regularized: 0,
        };
        kkt.refactor(soft, hard)?;
        Ok(kkt)
    }

    /// Whether `soft` and `hard` have the pattern this system was analysed for.
    #[must_use]
    pub fn matches(&self, n: usize, soft: &RowMatrix, hard: &RowMatrix) -> bool {
        self.n == n && self.soft_pattern.same_pattern(soft) && self.hard_pattern.same_pattern(hard)
    }

    /// Whether `soft` and `hard` hold the values last factored.
    #[must_use]
    pub fn same_values(&self, soft: &RowMatrix, hard: &RowMatrix) -> bool {
        self.soft_pattern.val == soft.val && self.hard_pattern.val == hard.val
    }

    /// Factors new values with the same pattern (symbolic analysis reused).
    pub fn refactor(&mut self, soft: &RowMatrix, hard: &RowMatrix) -> Result<(), KktError> {
        self.values.iter_mut().for_each(|v| *v = 0.0);
        let sv = &soft.val;
        for &(slot, a, b) in &self.scatter_soft {
            self.values[slot as usize] += sv[a as usize] * sv[b as usize];
        }
        for (slot, val) in self.scatter_hard.iter().zip(&hard.val) {
            self.values[*slot] += val;
        }
        let trace: f64 = self.diag.iter().map(|&d| self.values[d]).sum();
        let mean = (trace / self.n.max(1) as f64).max(1e-6);
        self.epsilon = 1e-10 * mean;
        for &d in &self.diag {
            self.values[d] += self.epsilon;
        }
        if !self.values.iter().all(|v| v.is_finite()) {
            return Err(KktError::Singular {
                residual: f64::INFINITY,
                condition: f64::INFINITY,
            });
        }
        self.soft_pattern.val.clone_from(&soft.val);
        for (v, &k) in self.mt_val.iter_mut().zip(&self.mt_src) {
            *v = soft.val[k as usize];
        }
        self.hard_pattern.val.clone_from(&hard.val);
        let size = self.n + self.m;
        // Column 1-norm of the full symmetric matrix, for the condition estimate.
        let mut colsum = vec![0.0f64; size];
        for c in 0..size {
            for idx in self.col_ptr[c]..self.col_ptr[c + 1] {
                let r = self.pattern.row_idx()[idx];
                let v = self.values[idx].abs();
                colsum[c] += v;
                if r != c {
                    colsum[r] += v;
                }
            }
        }
        self.norm1 = colsum.into_iter().fold(0.0, f64::max);
        self.static_delta = 0.0;
        let first = self.factor_numeric(mean);
        self.condition = if first.is_ok() {
            self.estimate_condition()
        } else {
            f64::INFINITY
        };
        if first.is_err() || !self.condition.is_finite() || self.condition >= 1e13 {
            // The zero multiplier block with AMD's order can meet a pivot that the dynamic
            // regularisation replaces by ±δ only for the elimination to overflow later, or to leave a
            // factorisation whose condition estimate is beyond any double's precision (long chains of
            // hard rows through rigid segments do both). Setting that block to `−δ I` makes the matrix
            // quasi-definite, which factors stably in any symmetric order (Vanderbei 1995); iterative
            // refinement against the exact system then removes the perturbation (see `solve_with`).
            // If even that overflows, factor a more strongly regularised matrix (the `x` block too);
            // the refinement still works against the exact system.
            let mut result = Err(KktError::Factorisation("not factored".into()));
            for (delta, extra) in [(1e-8 / mean, 0.0), (1e-6 / mean, 1e-8 * mean)] {
                for &d in &self.multiplier_diag {
                    self.values[d] = -delta;
                }
                for &d in &self.diag {
                    self.values[d] += extra;
                }
                self.static_delta = delta;
                result = self.factor_numeric(mean);
                for &d in &self.multiplier_diag {
                    self.values[d] = 0.0;
                }
                for &d in &self.diag {
                    self.values[d] -= extra;
                }
                if result.is_ok() {
                    self.condition = self.estimate_condition();
                    if self.condition.is_finite() {
                        break;
                    }
                }
            }
            result?;
        }
        self.regularized = 0;
        Ok(())
    }

    fn factor_numeric(&mut self, mean: f64) -> Result<(), KktError> {
        let mat = SparseColMatRef::new(self.pattern.as_ref(), &self.values);
        let regularization = LdltRegularization {
            dynamic_regularization_signs: Some(&self.signs),
            dynamic_regularization_delta: 1e-8 * mean,
            dynamic_regularization_epsilon: 1e-13 * mean,
        };
        let mut scratch = self.scratch.borrow_mut();
        let info = self
            .symbolic
            .factorize_numeric_ldlt(
                &mut self.factor,
                mat,
                Side::Upper,
                regularization,
                Par::Seq,
                MemStack::new(&mut scratch),
                Spec::default(),
            )
            .map(|_| ())
            .map_err(|e| KktError::Factorisation(format!("{e:?}")));
        drop(scratch);
        info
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

    pub(crate) fn solve_raw(&self, rhs: &mut [f64]) {
        let n = rhs.len();
        let mat = MatMut::from_column_major_slice_mut(rhs, n, 1);
        let mut scratch = self.scratch.borrow_mut();
        LdltRef::new(&self.symbolic, &self.factor).solve_in_place_with_conj(
            Conj::No,
            mat,
            Par::Seq,
            MemStack::new(&mut scratch),
        );
    }

    /// Hager's estimate of `‖A‖₁ ‖A⁻¹‖₁` (A is symmetric, so `A⁻ᵀ = A⁻¹`): one round (two solves), a
    /// lower bound that is usually within a small factor of the true value.
    fn estimate_condition(&self) -> f64 {
        let size = self.n + self.m;
        if size == 0 {
            return 1.0;
        }
        let mut x = vec![1.0 / size as f64; size];
        let mut estimate = 0.0f64;
        for _ in 0..1 {
            let mut y = x.clone();
            self.solve_raw(&mut y);
            if !y.iter().all(|v| v.is_finite()) {
                return f64::INFINITY;
            }
            let norm: f64 = y.iter().map(|v| v.abs()).sum();
            if norm <= estimate {
                break;
            }
            estimate = norm;
            let mut z: Vec<f64> = y
                .iter()
                .map(|v| if *v >= 0.0 { 1.0 } else { -1.0 })
                .collect();
            self.solve_raw(&mut z);
            let (j, zmax) = z.iter().enumerate().fold((0, 0.0f64), |(bj, bv), (j, v)| {
                if v.abs() > bv { (j, v.abs()) } else { (bj, bv) }
            });
            let ztx: f64 = z.iter().zip(&x).map(|(a, b)| a * b).sum();
            if zmax <= ztx {
                break;
            }
            x.fill(0.0);
            x[j] = 1.0;
        }
        estimate * self.norm1
    }

    /// `y += Mᵀ r` for the factored soft matrix `M`, by rows of `Mᵀ`.
    fn soft_t_add(&self, r: &[f64], y: &mut [f64]) {
        for (c, yc) in y.iter_mut().enumerate().take(self.n) {
            let (a, b) = (self.mt_ptr[c], self.mt_ptr[c + 1]);
            let mut acc = 0.0;
            for (row, val) in self.mt_row[a..b].iter().zip(&self.mt_val[a..b]) {
                acc += val * r[*row as usize];
            }
            *yc += acc;
        }
    }

    /// `A⁻¹ [Mᵀ_r; 0]` for soft row `r` (`hard == false`) or `A⁻¹ e_{n+r}` for hard row `r`: how the
    /// solution responds to a unit change of that row's target.
    pub fn response(&self, soft: &RowMatrix, hard: bool, r: usize) -> Vec<f64> {
        let mut v = vec![0.0; self.n + self.m];
        if hard {
            v[self.n + r] = 1.0;
        } else {
            let (c, val) = soft.row(r);
            for (c, val) in c.iter().zip(val) {
                v[*c] += val;
            }
        }
        self.solve_raw(&mut v);
        v.truncate(self.n);
        v
    }

    /// Residual `b − A·[x; λ]` of the exact system, with `A` applied through `M` and `H`.
    fn residual(
        &self,
        soft: &RowMatrix,
        soft_rhs: &[f64],
        hard: &RowMatrix,
        hard_rhs: &[f64],
        sol: &[f64],
        r: &mut [f64],
    ) {
        let n = self.n;
        let (x, lambda) = sol.split_at(n);
        r.fill(0.0);
        let mx = soft.mul(x);
        let resid: Vec<f64> = soft_rhs.iter().zip(&mx).map(|(t, v)| t - v).collect();
        self.soft_t_add(&resid, &mut r[..n]);
        for j in 0..n {
            r[j] -= self.epsilon * x[j];
        }
        let neg: Vec<f64> = lambda.iter().map(|l| -l).collect();
        hard.mul_transpose_add(&neg, &mut r[..n]);
        let hx = hard.mul(x);
        for i in 0..self.m {
            r[n + i] = hard_rhs[i] - hx[i];
        }
    }

    /// Solves for `x` (length n) and the multipliers (length m) with two steps of iterative refinement,
    /// then checks every hard row. `soft_rhs` are the weighted targets of the soft rows.
    pub fn solve(
        &self,
        soft: &RowMatrix,
        soft_rhs: &[f64],
        hard: &RowMatrix,
        hard_rhs: &[f64],
    ) -> Result<(Vec<f64>, Vec<f64>), KktError> {
        self.solve_with(soft, soft_rhs, hard, hard_rhs, 2, true)
    }

    /// [`Kkt::solve`] with `refine` steps of iterative refinement, checking the hard rows if `check`.
    pub fn solve_with(
        &self,
        soft: &RowMatrix,
        soft_rhs: &[f64],
        hard: &RowMatrix,
        hard_rhs: &[f64],
        refine: usize,
        check: bool,
    ) -> Result<(Vec<f64>, Vec<f64>), KktError> {
        let (n, m) = (self.n, self.m);
        let mut sol = vec![0.0; n + m];
        self.soft_t_add(soft_rhs, &mut sol[..n]);
        sol[n..].copy_from_slice(hard_rhs);
        self.solve_raw(&mut sol);
        let mut r = vec![0.0; n + m];
        let scale = hard_rhs.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        // A factorisation of the regularised (quasi-definite) system needs a few more steps.
        let refine = if self.static_delta > 0.0 {
            refine.max(20)
        } else {
            refine
        };
        for _ in 0..refine {
            // Stop as soon as the hard rows hold far inside the tolerance (checked on `H` alone, which is
            // small, before forming the full residual); the first solve often does already.
            if check {
                let hx = hard.mul(&sol[..n]);
                let worst = hx
                    .iter()
                    .zip(hard_rhs)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                if worst < 1e-3 * HARD_TOLERANCE * scale {
                    break;
                }
            }
            self.residual(soft, soft_rhs, hard, hard_rhs, &sol, &mut r);
            self.solve_raw(&mut r);
            for (s, d) in sol.iter_mut().zip(&r) {
                *s += d;
            }
        }
        if !sol.iter().all(|v| v.is_finite()) {
            return Err(KktError::Singular {
                residual: f64::INFINITY,
                condition: self.condition,
            });
        }
        if !check {
            let lambda = sol.split_off(n);
            return Ok((sol, lambda));
        }
        let worst_of = |sol: &[f64]| {
            hard.mul(&sol[..n])
                .iter()
                .zip(hard_rhs)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        let mut worst = worst_of(&sol);
        // An ill-conditioned but consistent system (a condition estimate near 1e13) can need more
        // refinement than the usual two steps; a contradiction does not converge however long we go.
        let mut extra = 0;
        while worst > HARD_TOLERANCE * scale && extra < 20 && worst.is_finite() {
            self.residual(soft, soft_rhs, hard, hard_rhs, &sol, &mut r);
            self.solve_raw(&mut r);
            for (s, d) in sol.iter_mut().zip(&r) {
                *s += d;
            }
            let next = worst_of(&sol);
            extra += 1;
            if next.is_nan() || next >= 0.5 * worst {
                worst = next;
                break;
            }
            worst = next;
        }
        if worst.is_nan() || worst > HARD_TOLERANCE * scale {
            return Err(KktError::Singular {
                residual: worst,
                condition: self.condition,
            });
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
        assert!(
            (x[0] - 0.0).abs() < 1e-9 && (x[1] - 2.0).abs() < 1e-9,
            "{x:?}"
        );
    }

    #[test]
    fn duplicated_hard_rows_are_met_and_contradictions_caught() {
        let mut soft = RowMatrix::new();
        soft.push(&[(0, 1.0)]);
        soft.push(&[(1, 1.0)]);
        let mut hard = RowMatrix::new();
        hard.push(&[(0, 1.0)]);
        hard.push(&[(0, 1.0)]);
        let kkt = Kkt::new(2, &soft, &hard).unwrap();
        let (x, _) = kkt.solve(&soft, &[0.0, 1.0], &hard, &[2.0, 2.0]).unwrap();
        assert!(
            (x[0] - 2.0).abs() < 1e-12 && (x[1] - 1.0).abs() < 1e-9,
            "{x:?}"
        );
        assert!(matches!(
            kkt.solve(&soft, &[0.0, 1.0], &hard, &[2.0, 3.0]),
            Err(KktError::Singular { .. })
        ));
    }
}
