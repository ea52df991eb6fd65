//! Equality-constrained sparse least squares through the KKT systems of Eqs. (6), (7) and (9).
//!
//! Given soft rows `M x ≈ m` (already multiplied by their weights) and hard rows `H x = h`, `Kkt`
//! minimises `‖M x − m‖²` subject to `H x = h` without the failure modes of plain normal equations
//! (see `docs/architecture.md`, "The numerical core"):
//!
//! - the hard rows' numerical rank is found first (`hard_rank`): a dependent row is dropped from the
//!   factored matrix and its certificate `Σ c_j h_j` checked at each solve, so consistent redundancy is
//!   met exactly and a conflict is reported with exactly the rows that contradict each other;
//! - hard rows are equilibrated and enter a quasi-definite block `−δ I` ([`QUASI_DEFINITE`]), factored
//!   stably by an `LDLᵀ` with dynamic regularisation told the expected pivot signs: an envelope
//!   factorisation in frame order where the system is small and banded (one path; the private
//!   `solver::envelope` module), faer's sparse `LDLᵀ` (AMD ordering, supernodal when it pays)
//!   otherwise;
//! - heavy soft rows ([`HEAVY_ROW`]) stay out of `MᵀM`, in the augmented block;
//! - freedoms no row fixes are resolved by a small gauge term ([`GAUGE_WEIGHT`]; least deformation
//!   with the caller's rows), not by a Tikhonov term on `x`;
//! - every solve is refined against the exact, unregularised system, with residuals formed from `M`
//!   and `H` (never from the assembled `MᵀM`, whose condition number is squared) — a fixed number of
//!   steps ([`Refine::Fixed`]) where a drag step must equal a fresh solve bit for bit.
//!
//! Callers solve for *displacements* from the original data, so `x = 0` answers an unchanged problem
//! and rounding scales with the edit. The pattern and its symbolic analysis are built once per
//! sparsity structure, a numeric factorisation once per set of coefficients; every new right-hand side
//! costs one forward and back substitution per refinement step. After each factorisation the 1-norm
//! condition number is estimated (the first step of Hager's method).
//!
//! About 1 200 lines on purpose: the rank-revealing analysis, equilibration, the quasi-definite
//! factorisation with its probe, refinement against the exact system and the condition estimate are
//! one solver whose invariants (`docs/architecture.md`, "The numerical core") span all of them.
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side, Spec};

use crate::solver::envelope::Envelope;

/// Rows of a sparse matrix, stored row by row (CSR).
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct RowMatrix {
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
}

/// Why a KKT system could not be solved.
#[non_exhaustive]
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum KktError {
    /// The hard rows contradict each other: a combination of them has zero left-hand side but a
    /// non-zero right-hand side. `rows` are the (scalar) hard rows of that combination.
    #[error(
        "hard rows {rows:?} contradict each other (their combination misses by {residual:.1e})"
    )]
    Conflict {
        /// Hard rows (indices into the caller's hard matrix) whose combination is `0 = residual`.
        rows: Vec<usize>,
        /// Right-hand side of the combination, in the rows' units.
        residual: f64,
    },
    /// The hard rows are consistent but the factorisation could not meet them to tolerance, or a
    /// value is not finite.
    #[error(
        "the solve did not converge (hard residual {residual:.1e}, condition estimate {condition:.1e})"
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

/// Factorisations with a condition estimate at least this large are probed for refinement that
/// contracts before they are used (see `Kkt::refactor`); below it the probe is skipped as a matter of
/// cost (the discrete evaluations factor thousands of small, well-conditioned systems).
pub const PROBE_CONDITION: f64 = 1e9;

/// Steps of iterative refinement of a [`Refine::Fixed`] solve (the same in a drag step and a fresh
/// solve, so that both are the same linear map of the targets). The factorisation is chosen so that a step cuts the residual at least
/// fourfold (about a hundredfold on the shipped scenes): four steps take the quasi-definite
/// regularisation's error below rounding.
pub const REFINE_STEPS: usize = 4;

/// A [`Refine::Converged`] solve stops once a step changes the solution by less than this fraction of
/// its size (the next step would change it by about a hundredth of that on the shipped scenes).
pub const CONVERGED: f64 = 1e-8;

/// How a solve refines against the exact system.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refine {
    /// Exactly this many steps: the solve is one fixed linear map of the targets, the same in a drag
    /// step and in a fresh solve of the state it reaches.
    Fixed(usize),
    /// At most this many steps, stopping at [`CONVERGED`]: cheaper, not a linear map of the targets.
    Converged(usize),
}

/// Steps of refinement a `Kkt::solve_with` that checks its hard rows adds before it gives up on a
/// solve whose hard residual is still above [`HARD_TOLERANCE`].
pub const EXTRA_REFINE_STEPS: usize = 8;

/// Largest hard-row residual accepted, relative to `max(1, |h|∞)`, of a well-conditioned system (see
/// [`ROUNDING_PER_CONDITION`] for the others).
pub const HARD_TOLERANCE: f64 = 1e-9;

/// The hard-row residual that rounding alone leaves, relative, per unit of condition number (about
/// 4.5 machine epsilons): a system whose condition estimate is `κ` is accepted with a residual up to
/// `max(HARD_TOLERANCE, ROUNDING_PER_CONDITION · κ)`. Below that no refinement can go in double
/// precision; the small evaluation systems of discrete editing on the relay (κ ≈ 2e8) stopped at
/// 1e-8–1e-7 m and were called unsolved, so their characters were never scored. The path solver's own
/// limit on what a hard constraint may miss ([`crate::solver::laplacian::HARD_TOLERANCE`], 0.1 mm)
/// still applies on top.
pub const ROUNDING_PER_CONDITION: f64 = 1e-15;

/// A hard row whose left-hand side, after elimination against the rows before it, is below this
/// fraction of its own largest entry counts as a combination of them (numerical rank threshold).
pub const RANK_TOLERANCE: f64 = 1e-9;

/// Gauge regularisation `ε_g = GAUGE_WEIGHT · mean(diag MᵀM)` on the caller's gauge rows (or on the
/// identity when there are none). It only selects among exact solutions: refinement runs against the
/// unregularised system. Large enough that a gauge pivot (rotation of a path about its only pin, about
/// `ε_g · 5·10⁻⁵ · mean` for 2 cm steps on a 5 m path) stays above faer's dynamic-regularisation
/// threshold (`10⁻¹³ · mean`), small enough that refinement removes its bias in a few steps
/// (contraction about `ε_g (n/π)²` on the slowest bending mode of an `n`-frame path).
pub const GAUGE_WEIGHT: f64 = 1e-8;

/// A soft row with `‖w a‖² > HEAVY_ROW · median` (median over the soft rows) is kept out of the normal
/// equations: it enters the multiplier block as `[w a, −1]` (scaled), which is exactly the same
/// least-squares term without squaring its weight into `MᵀM` (a soft pin of weight 10⁸, or Eq. (7)'s
/// second differences at a large `scale_smoothing`).
pub const HEAVY_ROW: f64 = 1e4;

/// The independent hard rows' block of the factored matrix is `−δ I` with
/// `δ = QUASI_DEFINITE · mean(diag MᵀM)` (rows scaled to norm `mean`), which makes the matrix
/// quasi-definite: its `LDLᵀ` exists for every symmetric order and is stable (Vanderbei 1995), where the
/// exact zero block met tiny pivots in AMD's order. Refinement against the exact system removes the
/// perturbation at a rate of about `QUASI_DEFINITE / σ²` per step for a hard row whose Schur complement
/// is `σ² · mean`; `Kkt::refactor` escalates `δ` when a probe says refinement does not contract.
pub const QUASI_DEFINITE: f64 = 1e-8;

/// The hard rows' numerical rank: which rows are combinations of earlier ones, and how.
#[derive(Clone, Debug, Default)]
struct HardRank {
    /// For every dependent row: the combination `Σ c_j H_j = 0` (itself with coefficient 1), as
    /// `(row, c_j)` pairs.
    dependent: Vec<(usize, Vec<(usize, f64)>)>,
    /// Per hard row: whether it is dependent.
    is_dependent: Vec<bool>,
}

/// Sparse Gaussian elimination of the hard rows in order, with the pivot taken at each row's largest
/// entry (so multipliers are at most 1), tracking for every reduced row the combination of original
/// rows it is. A row that reduces to (numerically) nothing is dependent: that combination is its
/// certificate, and at solve time `Σ c_j h_j` says whether the targets agree.
fn hard_rank(n: usize, hard: &RowMatrix) -> HardRank {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    struct Basis {
        pivot: usize,
        pivot_value: f64,
        row: Vec<(usize, f64)>,
        combo: Vec<(usize, f64)>,
    }
    let m = hard.rows();
    let mut pivot_of = vec![u32::MAX; n];
    let mut basis: Vec<Basis> = Vec::new();
    let mut rank = HardRank {
        dependent: Vec::new(),
        is_dependent: vec![false; m],
    };
    // Dense scratch for the row being reduced (values and which columns are set), reused.
    let mut value = vec![0.0f64; n];
    let mut set = vec![false; n];
    let mut touched: Vec<usize> = Vec::new();
    let mut combo_value = vec![0.0f64; m];
    let mut combo_set = vec![false; m];
    let mut combo_touched: Vec<usize> = Vec::new();
    let mut queue: BinaryHeap<Reverse<u32>> = BinaryHeap::new();
    let mut queued = Vec::<bool>::new();
    for r in 0..m {
        let (cols, vals) = hard.row(r);
        touched.clear();
        for (&c, &x) in cols.iter().zip(vals) {
            if !set[c] {
                set[c] = true;
                touched.push(c);
            }
            value[c] += x;
        }
        let norm = touched.iter().fold(0.0f64, |a, &c| a.max(value[c].abs()));
        combo_touched.clear();
        combo_set[r] = true;
        combo_value[r] = 1.0;
        combo_touched.push(r);
        queued.resize(basis.len(), false);
        for &c in &touched {
            let p = pivot_of[c];
            if p != u32::MAX && !queued[p as usize] {
                queued[p as usize] = true;
                queue.push(Reverse(p));
            }
        }
        // Eliminate against the basis in the order it was built: a basis row has zeros at every
        // earlier pivot, so eliminating pivot k never brings back an earlier one.
        while let Some(Reverse(k)) = queue.pop() {
            queued[k as usize] = false;
            let b = &basis[k as usize];
            let vp = value[b.pivot];
            if vp == 0.0 {
                continue;
            }
            let f = vp / b.pivot_value;
            for &(c, x) in &b.row {
                if c == b.pivot {
                    continue;
                }
                if !set[c] {
                    set[c] = true;
                    touched.push(c);
                }
                value[c] -= f * x;
                let p = pivot_of[c];
                if p != u32::MAX && p > k && !queued[p as usize] {
                    queued[p as usize] = true;
                    queue.push(Reverse(p));
                }
            }
            value[b.pivot] = 0.0;
            for &(j, x) in &b.combo {
                if !combo_set[j] {
                    combo_set[j] = true;
                    combo_touched.push(j);
                }
                combo_value[j] -= f * x;
            }
        }
        // Entries at rounding level of the row's own scale are cancellations, not structure.
        let mut best = (usize::MAX, 0.0f64);
        let mut row = Vec::new();
        touched.sort_unstable();
        for &c in &touched {
            let x = value[c];
            if x.abs() > 1e-14 * norm && x.is_finite() {
                row.push((c, x));
                if x.abs() > best.1 {
                    best = (c, x.abs());
                }
            }
            value[c] = 0.0;
            set[c] = false;
        }
        combo_touched.sort_unstable();
        let mut combo = Vec::with_capacity(combo_touched.len());
        for &j in &combo_touched {
            if combo_value[j] != 0.0 {
                combo.push((j, combo_value[j]));
            }
            combo_value[j] = 0.0;
            combo_set[j] = false;
        }
        if norm == 0.0 || !norm.is_finite() || best.1 <= RANK_TOLERANCE * norm {
            rank.is_dependent[r] = true;
            rank.dependent.push((r, combo));
        } else {
            pivot_of[best.0] = u32::try_from(basis.len()).unwrap_or(u32::MAX - 1);
            let pivot_value = row.iter().find(|(c, _)| *c == best.0).map_or(1.0, |e| e.1);
            basis.push(Basis {
                pivot: best.0,
                pivot_value,
                row,
                combo,
            });
        }
    }
    rank
}

/// Where a scalar row of the factored matrix sits and how it is scaled.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Slot {
    /// Light soft row: in the normal equations.
    Light,
    /// Heavy soft row: multiplier block row `n + m + index`.
    Heavy(usize),
}

/// A factored least-squares system with equality constraints (Eqs. (5)–(6), (7), (9)), reusable for new
/// right-hand sides and, with the same pattern, new values.
///
/// For soft rows `M x ≈ m` (already weighted) and hard rows `H x = h`, the factored matrix is
///
/// ```text
///     ⎡ M_lᵀ M_l + ε_g GᵀG   (S_h H)ᵀ   (S_q Q)ᵀ ⎤
/// K = ⎢ S_h H                 −δ I       0        ⎥
///     ⎣ S_q Q                 0          −S_q²    ⎦
/// ```
///
/// where `M_ℓ` are the light soft rows, `Q` the heavy ones ([`HEAVY_ROW`]), `G` the gauge rows,
/// `S_h`, `S_q` diagonal row scalings that bring every row of the multiplier block to the scale of the
/// normal equations (equilibration: weights and units do not set the conditioning), and dependent hard
/// rows replaced by an identity row (their consistency is checked from the certificate of
/// `hard_rank` before solving). Eliminating the heavy rows' multipliers gives back exactly
/// `M_ℓᵀM_ℓ + QᵀQ`: the heavy rows are the augmented system of Björck, which keeps their weight out of
/// the squared condition number. `ε_g` ([`GAUGE_WEIGHT`]) only picks which exact solution is returned
/// where the rows leave freedom (the smallest `‖G x‖`, least change): every solve is refined against
/// the system without it.
pub(crate) struct Kkt {
    n: usize,
    m: usize,
    heavy: usize,
    col_ptr: Vec<usize>,
    /// Per soft row: light, or heavy with its multiplier index.
    slots: Vec<Slot>,
    /// For every pair `(a ≤ b)` of every light soft row: the slot of `(a, b)` and the positions of the
    /// two factors in the soft matrix's value array.
    scatter_soft: Vec<(u32, u32, u32)>,
    /// For every gauge pair: slot and value (unscaled).
    scatter_gauge: Vec<(u32, f64)>,
    /// For every hard entry, the slot of `(c, n + i)`.
    scatter_hard: Vec<usize>,
    /// For every heavy entry (in the soft matrix's storage order of heavy rows), its slot and the
    /// position of its value in the soft matrix.
    scatter_heavy: Vec<(usize, usize, usize)>,
    /// Slots of the diagonal of the `x` block.
    diag: Vec<usize>,
    /// Slots of the diagonal of the multiplier block (hard, then heavy).
    multiplier_diag: Vec<usize>,
    /// Row scale of every multiplier-block row (0 for a dependent hard row).
    row_scale: Vec<f64>,
    /// Diagonal value of every multiplier-block row as factored (`−δ` for an independent hard row,
    /// `−mean` for a dependent one, `−s²` for a heavy soft row).
    row_diag: Vec<f64>,
    rank: HardRank,
    /// The `δ` of the hard rows' block `−δ I` in the last factorisation.
    static_delta: f64,
    soft_pattern: RowMatrix,
    hard_pattern: RowMatrix,
    /// `M_ℓᵀ` stored by rows, so that `M_ℓᵀ r` gathers instead of scattering: row pointers, soft-row
    /// index of each entry, and where each entry's value sits in `M`.
    mt_ptr: Vec<usize>,
    mt_row: Vec<u32>,
    mt_src: Vec<u32>,
    mt_val: Vec<f64>,
    pattern: SymbolicSparseColMat<usize>,
    backend: Backend,
    signs: Vec<i8>,
    values: Vec<f64>,
    gauge_eps: f64,
    mean: f64,
    condition: f64,
    norm1: f64,
}

impl std::fmt::Debug for Kkt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Kkt")
            .field("n", &self.n)
            .field("m", &self.m)
            .field("heavy", &self.heavy)
            .field("dependent", &self.rank.dependent.len())
            .field("nnz", &self.values.len())
            .field("factor_nnz", &self.backend.len())
            .field("condition", &self.condition)
            .finish_non_exhaustive()
    }
}

/// How a [`Kkt`] factors: the envelope `LDLᵀ` where the system is small and banded in its natural
/// order (one path, [`crate::solver::envelope`]), faer's sparse `LDLᵀ` with AMD ordering otherwise.
enum Backend {
    Envelope(Envelope),
    General {
        symbolic: Box<SymbolicCholesky<usize>>,
        factor: Vec<f64>,
        scratch: std::sync::Mutex<MemBuffer>,
    },
}

impl Backend {
    /// faer's symbolic analysis of the upper-triangle pattern.
    fn general(pattern: &SymbolicSparseColMat<usize>) -> Result<Self, KktError> {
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
        Ok(Self::General {
            symbolic: Box::new(symbolic),
            factor,
            scratch: std::sync::Mutex::new(scratch),
        })
    }

    /// Stored factor entries.
    fn len(&self) -> usize {
        match self {
            Self::Envelope(e) => e.len(),
            Self::General { factor, .. } => factor.len(),
        }
    }
}

/// Pattern builder: upper-triangle entries `(row ≤ col)` column by column. Every [`PatternBuilder::add`]
/// gets the position its entry takes in the finished pattern (duplicates share one), so the scatter
/// maps need no search.
struct PatternBuilder {
    count: Vec<usize>,
    pairs: Vec<(u32, u32)>,
}

impl PatternBuilder {
    fn new(size: usize, capacity: usize) -> Self {
        Self {
            count: vec![0; size + 1],
            pairs: Vec::with_capacity(capacity),
        }
    }
    #[allow(clippy::cast_possible_truncation)] // sizes are checked against u32 by the caller
    fn add(&mut self, r: usize, c: usize) {
        let (r, c) = if r <= c { (r, c) } else { (c, r) };
        self.count[c + 1] += 1;
        self.pairs.push((c as u32, r as u32));
    }
    /// Column pointers, sorted and deduplicated row indices, and per added entry (in the order of the
    /// `add` calls) its position in the row indices.
    #[allow(clippy::cast_possible_truncation)] // entry counts are checked against u32 by the caller
    fn finish(self) -> (Vec<usize>, Vec<usize>, Vec<u32>) {
        let size = self.count.len() - 1;
        let mut start = self.count;
        for c in 0..size {
            start[c + 1] += start[c];
        }
        // Bucket the entries by column, each with the index of its `add` call.
        let mut raw = vec![(0u32, 0u32); start[size]];
        let mut fill = start.clone();
        for (id, &(c, r)) in self.pairs.iter().enumerate() {
            let c = c as usize;
            raw[fill[c]] = (r, id as u32);
            fill[c] += 1;
        }
        let mut col_ptr = vec![0usize; size + 1];
        let mut row_idx = Vec::with_capacity(raw.len());
        let mut slot_of_pair = vec![0u32; self.pairs.len()];
        // Per row: the column it was last seen in, and its position there.
        let mut seen = vec![u32::MAX; size];
        let mut position = vec![0u32; size];
        for c in 0..size {
            let column = &raw[start[c]..start[c + 1]];
            let begin = row_idx.len();
            for &(r, _) in column {
                if seen[r as usize] != c as u32 {
                    seen[r as usize] = c as u32;
                    row_idx.push(r as usize);
                }
            }
            row_idx[begin..].sort_unstable();
            for (k, &r) in row_idx[begin..].iter().enumerate() {
                position[r] = (begin + k) as u32;
            }
            for &(r, id) in column {
                slot_of_pair[id as usize] = position[r as usize];
            }
            col_ptr[c + 1] = row_idx.len();
        }
        (col_ptr, row_idx, slot_of_pair)
    }
}

/// Soft rows whose squared norm exceeds [`HEAVY_ROW`] times the median.
fn heavy_rows(soft: &RowMatrix) -> Vec<bool> {
    let norms: Vec<f64> = (0..soft.rows())
        .map(|r| soft.row(r).1.iter().map(|v| v * v).sum())
        .collect();
    let mut sorted: Vec<f64> = norms.iter().copied().filter(|v| *v > 0.0).collect();
    if sorted.is_empty() {
        return vec![false; norms.len()];
    }
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    norms.iter().map(|v| *v > HEAVY_ROW * median).collect()
}

impl Kkt {
    /// Analyses the pattern of `soft` (n columns) and `hard`, then factors their values; gauge
    /// freedoms are resolved towards the smallest displacement (`G = I`).
    pub fn new(n: usize, soft: &RowMatrix, hard: &RowMatrix) -> Result<Self, KktError> {
        Self::with_gauge(n, soft, hard, None)
    }

    /// [`Kkt::new`] with gauge rows `G`: where the soft and hard rows leave the solution free, the one
    /// with the smallest `‖G x‖` is returned (first differences along a path: least deformation, so a
    /// path held by one pin translates exactly). `G`'s pattern should lie inside `MᵀM`'s.
    pub fn with_gauge(
        n: usize,
        soft: &RowMatrix,
        hard: &RowMatrix,
        gauge: Option<&RowMatrix>,
    ) -> Result<Self, KktError> {
        let m = hard.rows();
        let heavy_flags = heavy_rows(soft);
        let mut slots = Vec::with_capacity(soft.rows());
        let mut heavy = 0usize;
        for &h in &heavy_flags {
            if h {
                slots.push(Slot::Heavy(heavy));
                heavy += 1;
            } else {
                slots.push(Slot::Light);
            }
        }
        let size = n + m + heavy;
        if u32::try_from(size).is_err() || u32::try_from(soft.col.len() + hard.col.len()).is_err() {
            return Err(KktError::Factorisation(format!(
                "{size} unknowns and multipliers are more than this solver indexes"
            )));
        }
        let light_pairs: usize = (0..soft.rows())
            .map(|r| {
                let k = soft.row(r).0.len();
                k * (k + 1) / 2
            })
            .sum();
        let mut pb = PatternBuilder::new(size, light_pairs + hard.col.len() + 4 * size);
        for (r, slot) in slots.iter().enumerate() {
            let (c, _) = soft.row(r);
            match slot {
                Slot::Light => {
                    for &a in c {
                        for &b in c {
                            if a <= b {
                                pb.add(a, b);
                            }
                        }
                    }
                }
                Slot::Heavy(q) => {
                    for &a in c {
                        pb.add(a, n + m + q);
                    }
                }
            }
        }
        let mut gauge_pairs: Vec<(usize, usize, f64)> = Vec::new();
        match gauge {
            Some(g) => {
                for r in 0..g.rows() {
                    let (c, v) = g.row(r);
                    for (ia, &a) in c.iter().enumerate() {
                        for (ib, &b) in c.iter().enumerate() {
                            if a <= b {
                                gauge_pairs.push((a, b, v[ia] * v[ib]));
                            }
                        }
                    }
                }
            }
            None => gauge_pairs.extend((0..n).map(|j| (j, j, 1.0))),
        }
        for &(a, b, _) in &gauge_pairs {
            pb.add(a, b);
        }
        for i in 0..m {
            for &col in hard.row(i).0 {
                pb.add(col, n + i);
            }
        }
        for j in 0..size {
            pb.add(j, j);
        }
        if u32::try_from(pb.pairs.len()).is_err() {
            return Err(KktError::Factorisation(format!(
                "{} matrix entries are more than this solver indexes",
                pb.pairs.len()
            )));
        }
        let (col_ptr, row_idx, slot_of_pair) = pb.finish();
        // The entries in the order they were added above.
        let mut next_slot = slot_of_pair.into_iter();
        let mut slot = || {
            next_slot
                .next()
                .unwrap_or_else(|| unreachable!("one slot per added entry"))
        };
        let mut scatter_soft = Vec::with_capacity(light_pairs);
        let mut scatter_heavy = Vec::new();
        for (r, kind) in slots.iter().enumerate() {
            let start = soft.ptr[r];
            let (c, _) = soft.row(r);
            match kind {
                Slot::Light => {
                    for (ia, &a) in c.iter().enumerate() {
                        for (ib, &b) in c.iter().enumerate() {
                            if a <= b {
                                scatter_soft.push((
                                    slot(),
                                    (start + ia) as u32,
                                    (start + ib) as u32,
                                ));
                            }
                        }
                    }
                }
                Slot::Heavy(q) => {
                    for ia in 0..c.len() {
                        scatter_heavy.push((slot() as usize, start + ia, *q));
                    }
                }
            }
        }
        let scatter_gauge = gauge_pairs.iter().map(|&(_, _, v)| (slot(), v)).collect();
        let scatter_hard: Vec<usize> = (0..hard.col.len()).map(|_| slot() as usize).collect();
        let diag = (0..n).map(|_| slot() as usize).collect();
        let multiplier_diag = (n..size).map(|_| slot() as usize).collect();
        let nnz = row_idx.len();
        // Transpose of the light soft rows.
        let mut mt_ptr = vec![0usize; n + 1];
        for (r, slot) in slots.iter().enumerate() {
            if *slot == Slot::Light {
                for &c in soft.row(r).0 {
                    mt_ptr[c + 1] += 1;
                }
            }
        }
        for c in 0..n {
            mt_ptr[c + 1] += mt_ptr[c];
        }
        let mut fill = mt_ptr.clone();
        let mut mt_row = vec![0u32; mt_ptr[n]];
        let mut mt_src = vec![0u32; mt_ptr[n]];
        for (r, slot) in slots.iter().enumerate() {
            if *slot != Slot::Light {
                continue;
            }
            for k in soft.ptr[r]..soft.ptr[r + 1] {
                let c = soft.col[k];
                mt_row[fill[c]] = r as u32;
                mt_src[fill[c]] = k as u32;
                fill[c] += 1;
            }
        }
        let mt_val = vec![0.0; mt_ptr[n]];
        let envelope = Envelope::analyse(size, n, &col_ptr, &row_idx);
        let pattern = SymbolicSparseColMat::new_checked(size, size, col_ptr.clone(), None, row_idx);
        let backend = match envelope {
            Some(envelope) => Backend::Envelope(envelope),
            None => Backend::general(&pattern)?,
        };
        let mut signs = vec![1i8; size];
        signs[n..].iter_mut().for_each(|s| *s = -1);
        let mut kkt = Self {
            n,
            m,
            heavy,
            col_ptr,
            slots,
            scatter_soft,
            scatter_gauge,
            scatter_hard,
            scatter_heavy,
            diag,
            multiplier_diag,
            row_scale: vec![0.0; m + heavy],
            row_diag: vec![0.0; m + heavy],
            rank: HardRank::default(),
            static_delta: 0.0,
            soft_pattern: soft.clone(),
            hard_pattern: hard.clone(),
            mt_ptr,
            mt_row,
            mt_src,
            mt_val,
            pattern,
            backend,
            signs,
            values: vec![0.0; nnz],
            gauge_eps: 0.0,
            mean: 1.0,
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

    /// Whether `soft` and `hard` hold the values last factored.
    #[must_use]
    pub fn same_values(&self, soft: &RowMatrix, hard: &RowMatrix) -> bool {
        self.soft_pattern.val == soft.val && self.hard_pattern.val == hard.val
    }

    /// Number of hard rows found to be combinations of others (met through them).
    #[must_use]
    pub fn dependent_rows(&self) -> usize {
        self.rank.dependent.len()
    }

    /// Number of soft rows solved in the augmented block ([`HEAVY_ROW`]).
    #[must_use]
    pub fn heavy_rows(&self) -> usize {
        self.heavy
    }

    /// The gauge regularisation of the last factorisation relative to `mean(diag MᵀM)` (removed by
    /// refinement).
    #[must_use]
    pub fn gauge_regularisation(&self) -> f64 {
        self.gauge_eps / self.mean
    }

    /// The quasi-definite regularisation `δ` of the hard rows' block in the last factorisation,
    /// relative to `mean(diag MᵀM)` (removed by refinement).
    #[must_use]
    pub fn quasi_definite(&self) -> f64 {
        if self.m == 0 {
            0.0
        } else {
            self.static_delta / self.mean
        }
    }

    /// Factors new values with the same pattern (symbolic analysis reused).
    pub fn refactor(&mut self, soft: &RowMatrix, hard: &RowMatrix) -> Result<(), KktError> {
        let (n, m) = (self.n, self.m);
        self.values.iter_mut().for_each(|v| *v = 0.0);
        let sv = &soft.val;
        for &(slot, a, b) in &self.scatter_soft {
            self.values[slot as usize] += sv[a as usize] * sv[b as usize];
        }
        let trace: f64 = self.diag.iter().map(|&d| self.values[d]).sum();
        let mean = (trace / n.max(1) as f64).max(1e-6);
        self.mean = mean;
        // Hard rows: numerical rank, then each independent row scaled to 2-norm `mean`, so that the
        // multipliers' Schur complement `B A⁻¹ Bᵀ` has the scale of `A`.
        self.rank = hard_rank(n, hard);
        for i in 0..m {
            let (_, v) = hard.row(i);
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            self.row_scale[i] = if self.rank.is_dependent[i] || norm == 0.0 {
                0.0
            } else {
                mean / norm
            };
        }
        let mut k = 0;
        for i in 0..m {
            let s = self.row_scale[i];
            for &val in hard.row(i).1 {
                self.values[self.scatter_hard[k]] += s * val;
                k += 1;
            }
        }
        // Heavy soft rows: scaled to 2-norm `mean`, diagonal −s².
        let mut heavy_norm = vec![0.0f64; self.heavy];
        for &(_, pos, q) in &self.scatter_heavy {
            heavy_norm[q] += sv[pos] * sv[pos];
        }
        for (q, nq) in heavy_norm.iter().enumerate() {
            let s = if *nq > 0.0 { mean / nq.sqrt() } else { 1.0 };
            self.row_scale[m + q] = s;
            self.row_diag[m + q] = -s * s;
        }
        for &(slot, pos, q) in &self.scatter_heavy {
            self.values[slot] += self.row_scale[m + q] * sv[pos];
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
        let base = self.values.clone();
        // Regularisation levels, weakest first: the first whose factorisation refinement contracts
        // on a probe is kept (a long chain of hard rows through rigid stretches needs more).
        let mut result = Err(KktError::Factorisation("not factored".into()));
        for (level, (delta, gauge)) in [(1.0, 1.0), (1e2, 1e2), (1e4, 1e3)].into_iter().enumerate()
        {
            self.values.clone_from(&base);
            self.static_delta = delta * QUASI_DEFINITE * mean;
            self.gauge_eps = gauge * GAUGE_WEIGHT * mean;
            for &(slot, v) in &self.scatter_gauge {
                self.values[slot as usize] += self.gauge_eps * v;
            }
            for i in 0..m {
                self.row_diag[i] = if self.rank.is_dependent[i] {
                    -mean
                } else {
                    -self.static_delta
                };
            }
            for (i, &d) in self.multiplier_diag.iter().enumerate() {
                self.values[d] = self.row_diag[i];
            }
            self.norm1 = self.norm1_of_values();
            result = self.factor_numeric(mean);
            if result.is_err() {
                continue;
            }
            self.condition = self.estimate_condition();
            // A well-conditioned factorisation refines quickly for certain; only a poorly conditioned
            // one is probed.
            if self.condition.is_finite()
                && (level == 2 || self.condition < PROBE_CONDITION || self.probe(soft, hard))
            {
                break;
            }
        }
        result
    }

    /// Column 1-norm of the full symmetric matrix being factored, for the condition estimate.
    fn norm1_of_values(&self) -> f64 {
        let size = self.values_size();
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
        colsum.into_iter().fold(0.0, f64::max)
    }

    /// Whether refinement against the exact system contracts with this factorisation: on a right-hand
    /// side `b = K₀ v` (a fixed, deterministic `v`), one refinement step must cut the residual to a
    /// quarter (or the first solve already be at rounding level).
    fn probe(&self, soft: &RowMatrix, hard: &RowMatrix) -> bool {
        let size = self.values_size();
        let norm = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let v: Vec<f64> = (0..size)
            .map(|j| 1.0 + ((j * 7919) % 13) as f64 / 13.0)
            .collect();
        let zero = vec![0.0; size];
        let mut b = vec![0.0; size];
        self.residual(soft, hard, &zero, &v, &mut b);
        for x in &mut b {
            *x = -*x;
        }
        let mut z = b.clone();
        self.solve_raw(&mut z);
        let mut r = vec![0.0; size];
        self.residual(soft, hard, &b, &z, &mut r);
        let r0 = norm(&r);
        if !r0.is_finite() {
            return false;
        }
        if r0 <= 1e-13 * norm(&b) {
            return true;
        }
        self.solve_raw(&mut r);
        for (s, d) in z.iter_mut().zip(&r) {
            *s += d;
        }
        self.residual(soft, hard, &b, &z, &mut r);
        let r1 = norm(&r);
        r1.is_finite() && r1 <= 0.25 * r0
    }

    fn values_size(&self) -> usize {
        self.n + self.m + self.heavy
    }

    fn factor_numeric(&mut self, mean: f64) -> Result<(), KktError> {
        let (delta, epsilon) = (1e-8 * mean, 1e-13 * mean);
        match &mut self.backend {
            Backend::Envelope(envelope) => envelope
                .factor(&self.values, &self.signs, delta, epsilon)
                .map_err(KktError::Factorisation),
            Backend::General {
                symbolic,
                factor,
                scratch,
            } => {
                let mat = SparseColMatRef::new(self.pattern.as_ref(), &self.values);
                let regularization = LdltRegularization {
                    dynamic_regularization_signs: Some(&self.signs),
                    dynamic_regularization_delta: delta,
                    dynamic_regularization_epsilon: epsilon,
                };
                let scratch = scratch
                    .get_mut()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                symbolic
                    .factorize_numeric_ldlt(
                        factor,
                        mat,
                        Side::Upper,
                        regularization,
                        Par::Seq,
                        MemStack::new(scratch),
                        Spec::default(),
                    )
                    .map(|_| ())
                    .map_err(|e| KktError::Factorisation(format!("{e:?}")))
            }
        }
    }

    /// 1-norm condition estimate of the last factorisation (of the equilibrated, gauge-regularised
    /// matrix that was factored).
    #[must_use]
    pub fn condition(&self) -> f64 {
        self.condition
    }

    pub(crate) fn solve_raw(&self, rhs: &mut [f64]) {
        match &self.backend {
            Backend::Envelope(envelope) => envelope.solve_in_place(rhs),
            Backend::General {
                symbolic,
                factor,
                scratch,
            } => {
                let n = rhs.len();
                let mat = MatMut::from_column_major_slice_mut(rhs, n, 1);
                let mut scratch = scratch
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                LdltRef::new(symbolic, factor).solve_in_place_with_conj(
                    Conj::No,
                    mat,
                    Par::Seq,
                    MemStack::new(&mut scratch),
                );
            }
        }
    }

    /// Estimate of `‖A‖₁ ‖A⁻¹‖₁`: the first step of Hager's method, `‖A⁻¹ x‖₁` for `x = 1/size` (one
    /// solve), a lower bound of `‖A⁻¹‖₁` that is usually within a small factor of it.
    fn estimate_condition(&self) -> f64 {
        let size = self.values_size();
        if size == 0 {
            return 1.0;
        }
        let x = vec![1.0 / size as f64; size];
        let mut y = x.clone();
        self.solve_raw(&mut y);
        if !y.iter().all(|v| v.is_finite()) {
            return f64::INFINITY;
        }
        let estimate: f64 = y.iter().map(|v| v.abs()).sum();
        estimate * self.norm1
    }

    /// `y += M_ℓᵀ r` for the light soft rows (`r` indexed by soft row).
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

    /// The factored system's right-hand side for soft targets `m` and hard targets `h`.
    fn rhs(&self, soft_rhs: &[f64], hard_rhs: &[f64]) -> Vec<f64> {
        let (n, m) = (self.n, self.m);
        let mut b = vec![0.0; self.values_size()];
        self.soft_t_add(soft_rhs, &mut b[..n]);
        for i in 0..m {
            b[n + i] = self.row_scale[i] * hard_rhs[i];
        }
        for (r, slot) in self.slots.iter().enumerate() {
            if let Slot::Heavy(q) = slot {
                b[n + m + q] = self.row_scale[m + q] * soft_rhs[r];
            }
        }
        b
    }

    /// Residual `b − K₀ z` of the exact (unregularised) system `K₀`, applied through `M`, `H`.
    fn residual(&self, soft: &RowMatrix, hard: &RowMatrix, b: &[f64], z: &[f64], r: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        let x = &z[..n];
        r.copy_from_slice(b);
        let mx = soft.mul(x);
        // Light rows: −M_ℓᵀ M_ℓ x; heavy rows: their multiplier rows.
        let mut light = mx.clone();
        for (r_i, slot) in self.slots.iter().enumerate() {
            if *slot != Slot::Light {
                light[r_i] = 0.0;
            }
        }
        let neg: Vec<f64> = light.iter().map(|v| -v).collect();
        self.soft_t_add(&neg, &mut r[..n]);
        // −Bᵀ μ for the hard rows.
        let mu_h: Vec<f64> = (0..m).map(|i| -self.row_scale[i] * z[n + i]).collect();
        hard.mul_transpose_add(&mu_h, &mut r[..n]);
        let hx = hard.mul(x);
        for i in 0..m {
            // The exact system has no diagonal for an independent hard row (the factored one has −δ).
            let exact_diag = if self.rank.is_dependent[i] {
                self.row_diag[i]
            } else {
                0.0
            };
            r[n + i] -= self.row_scale[i] * hx[i] + exact_diag * z[n + i];
        }
        for (row, slot) in self.slots.iter().enumerate() {
            if let Slot::Heavy(q) = *slot {
                let s = self.row_scale[m + q];
                let mu = z[n + m + q];
                let (c, v) = soft.row(row);
                for (c, v) in c.iter().zip(v) {
                    r[*c] -= s * v * mu;
                }
                r[n + m + q] -= s * mx[row] + self.row_diag[m + q] * mu;
            }
        }
    }

    /// The dependent hard rows' certificates evaluated at `hard_rhs`: the first whose combination
    /// misses by more than the tolerance, as a conflict.
    fn check_consistency(&self, hard_rhs: &[f64]) -> Result<(), KktError> {
        for (_, combo) in &self.rank.dependent {
            let mut sum = 0.0;
            let mut size = 0.0f64;
            for &(j, c) in combo {
                sum += c * hard_rhs[j];
                size = size.max((c * hard_rhs[j]).abs());
            }
            let tolerance = HARD_TOLERANCE * size.max(1.0);
            if sum.is_nan() || sum.abs() > tolerance {
                let mut rows: Vec<usize> = combo
                    .iter()
                    .filter(|(_, c)| c.abs() > 1e-12)
                    .map(|(j, _)| *j)
                    .collect();
                rows.sort_unstable();
                return Err(KktError::Conflict {
                    rows,
                    residual: sum.abs(),
                });
            }
        }
        Ok(())
    }

    /// Solves `K₀ z = b` with the factorisation and iterative refinement against the exact system `K₀`.
    ///
    /// [`Refine::Fixed`] takes its steps whatever the residual does on the way: the solve is then one
    /// fixed linear map of `b`, computed the same way in a drag step and in a fresh solve. Only a diverging refinement (which the factorisation's
    /// probe rules out) stops early, undoing its last step.
    fn refined(&self, soft: &RowMatrix, hard: &RowMatrix, b: &[f64], refine: Refine) -> Vec<f64> {
        let mut z = b.to_vec();
        self.solve_raw(&mut z);
        self.refine_from(soft, hard, b, z, refine)
    }

    /// The refinement steps of [`Kkt::refined`], from the solution `z`.
    fn refine_from(
        &self,
        soft: &RowMatrix,
        hard: &RowMatrix,
        b: &[f64],
        mut z: Vec<f64>,
        refine: Refine,
    ) -> Vec<f64> {
        let (steps, until) = match refine {
            Refine::Fixed(k) => (k, None),
            Refine::Converged(k) => (k, Some(CONVERGED)),
        };
        if steps == 0 {
            return z;
        }
        let norm = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let mut d = vec![0.0; z.len()];
        self.residual(soft, hard, b, &z, &mut d);
        let mut best = norm(&d);
        let mut r = vec![0.0; z.len()];
        for _ in 0..steps {
            self.solve_raw(&mut d);
            let change = norm(&d[..self.n]);
            for (s, x) in z.iter_mut().zip(&d) {
                *s += x;
            }
            if until.is_some_and(|u| change <= u * norm(&z[..self.n])) {
                break;
            }
            self.residual(soft, hard, b, &z, &mut r);
            let res = norm(&r);
            if !res.is_finite() || res > 1e3 * best {
                for (s, x) in z.iter_mut().zip(&d) {
                    *s -= x;
                }
                break;
            }
            best = best.min(res);
            std::mem::swap(&mut d, &mut r);
        }
        z
    }

    /// Solves for `x` (length n) and the hard rows' multipliers (length m), refined against the exact
    /// system ([`REFINE_STEPS`] steps), then checks every hard row. `soft_rhs` are the weighted targets
    /// of the soft rows.
    pub fn solve(
        &self,
        soft: &RowMatrix,
        soft_rhs: &[f64],
        hard: &RowMatrix,
        hard_rhs: &[f64],
    ) -> Result<(Vec<f64>, Vec<f64>), KktError> {
        self.solve_with(
            soft,
            soft_rhs,
            hard,
            hard_rhs,
            Refine::Fixed(REFINE_STEPS),
            true,
        )
    }

    /// [`Kkt::solve`] with the given refinement, checking the hard rows (and the consistency of
    /// dependent ones, before solving) if `check`.
    pub fn solve_with(
        &self,
        soft: &RowMatrix,
        soft_rhs: &[f64],
        hard: &RowMatrix,
        hard_rhs: &[f64],
        refine: Refine,
        check: bool,
    ) -> Result<(Vec<f64>, Vec<f64>), KktError> {
        let (n, m) = (self.n, self.m);
        if check {
            self.check_consistency(hard_rhs)?;
        }
        let b = self.rhs(soft_rhs, hard_rhs);
        let mut z = self.refined(soft, hard, &b, refine);
        if !z.iter().all(|v| v.is_finite()) {
            return Err(KktError::Singular {
                residual: f64::INFINITY,
                condition: self.condition,
            });
        }
        if check {
            let scale = hard_rhs.iter().fold(1.0f64, |a, v| a.max(v.abs()));
            let worst_of = |z: &[f64]| {
                hard.mul(&z[..n])
                    .iter()
                    .zip(hard_rhs)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            };
            let mut worst = worst_of(&z);
            // A system near the end of the quasi-definite factorisation's reach (the 78-character
            // spiral, condition ~1e11, a few nanometres over at some drag steps on one thread) gets
            // up to [`EXTRA_REFINE_STEPS`] more steps before it is called unsolved. Only solves that
            // would fail take them, so every solve that passed is as before, and a drag step and a
            // fresh solve still take the same steps from the same state.
            if worst.is_finite() && worst > HARD_TOLERANCE * scale {
                z = self.refine_from(soft, hard, &b, z, Refine::Fixed(EXTRA_REFINE_STEPS));
                worst = worst_of(&z);
            }
            let accept = if self.condition.is_finite() {
                HARD_TOLERANCE.max(ROUNDING_PER_CONDITION * self.condition)
            } else {
                HARD_TOLERANCE
            };
            if worst.is_nan() || worst > accept * scale {
                return Err(KktError::Singular {
                    residual: worst,
                    condition: self.condition,
                });
            }
        }
        let x = z[..n].to_vec();
        let lambda = (0..m).map(|i| self.row_scale[i] * z[n + i]).collect();
        Ok((x, lambda))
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
        assert_eq!(
            kkt.solve(&soft, &[0.0, 1.0], &hard, &[2.0, 3.0]),
            Err(KktError::Conflict {
                rows: vec![0, 1],
                residual: 1.0
            })
        );
    }
}
