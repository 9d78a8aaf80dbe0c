//! Least-squares fit of the angle-time curve to Eq. (7) of the paper,
//! `Θ(t) = b0 + b1 t + b2 t² + b3 e^(−αt)`, and of its 3-term form (b2 = 0).
//!
//! # Method
//!
//! The model is linear in b0..b3 and nonlinear in α only (a separable, or
//! *variable projection*, problem). rlg-sfc
//!
//! 1. scales the variables: `u = (t − t₁)/h − 1 ∈ [−1, 1]` with `h` half
//!    the time span, Θ divided by max|Θ|, and `e^(−αt)` written as
//!    `e^(−a(u+1))` with `a = α h`, so every column is O(1);
//! 2. evaluates the projected residual `RSS(α) = min_b ‖Θ − A(α) b‖²` on a
//!    logarithmic grid of time constants `1/α` from a few revolutions to many
//!    times the run length (no initial guess from the user), on an evenly
//!    strided subsample of at most [`SEARCH_POINTS`] points;
//! 3. refines the best grid point by Brent's method on `ln α` (same subsample);
//! 4. refines all parameters jointly by Levenberg–Marquardt in `(c, ln a)`
//!    on the subsample, then by Newton steps on every point (the Hessian
//!    JᵀJ less the residual-weighted curvature, solved through R: a few
//!    passes even where the residuals are large), with Levenberg–Marquardt
//!    on every point where that does not converge; a best α at the edge of
//!    the searched range is kept, and b0..b3 are then the least-squares
//!    values at that α on every point.
//!
//! In the search, the polynomial columns do not depend on α: they are
//! orthonormalised once ([`ProjectedSearch`]) and each trial α costs one
//! exponential per point and one or two fused passes over the subsample
//! (its projection by classical Gram–Schmidt). Every other linear
//! least-squares problem is solved by Householder QR of the augmented matrix
//! `[J | r]`, accumulated block by block ([`StreamingQr`]): O(n) time, O(1)
//! memory, and normal equations are never formed.
//!
//! # References
//!
//! Qin, Huang, Wang, Chin. Opt. Lett. 5(2), 2007: Eq. (7) model, Eq. (8) fit.
//! Golub & Pereyra, "The differentiation of pseudo-inverses and nonlinear
//! least squares problems whose variables separate", SIAM J. Numer. Anal.
//! 10 (1973).

use crate::exp::exp;
use crate::optimize::{brent_minimize, Tolerance};
use crate::series::AngleTimeCurve;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Points used for the α search (grid and Brent); the joint refinement uses all.
pub const SEARCH_POINTS: usize = 20_000;
/// Grid points per decade of time constant.
const GRID_PER_DECADE: f64 = 8.0;
const MAX_ITERATIONS: usize = 100;

/// Which form of Eq. (7) to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Terms {
    /// `b0 + b1 t + b2 t² + b3 e^(−αt)` (Fig. 3a).
    Four,
    /// `b0 + b1 t + b3 e^(−αt)`, b2 = 0 (Fig. 3b).
    Three,
    /// `b0 + b3 e^(−αt)`: a first-order response settling to b0 (the
    /// temperature of [`crate::thermal`]).
    Constant,
}

impl Terms {
    /// Number of polynomial columns (1, t[, t²]).
    fn poly_columns(self) -> usize {
        match self {
            Terms::Four => 3,
            Terms::Three => 2,
            Terms::Constant => 1,
        }
    }
    /// Number of fitted parameters including α.
    pub fn parameters(self) -> usize {
        self.poly_columns() + 2
    }
}

/// How the fit ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FitStatus {
    /// Converged to an interior minimum.
    Converged,
    /// The best time constant is the shortest searched: α is not identifiable.
    AlphaAtShortestTimeConstant,
    /// The best time constant is the longest searched: the exponential is
    /// indistinguishable from the polynomial; α is not identifiable.
    AlphaAtLongestTimeConstant,
    /// The iteration limit was reached (the result is the best point found).
    IterationLimit,
}

/// Search range for the time constant 1/α (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimeConstantRange {
    pub shortest_s: f64,
    pub longest_s: f64,
}

impl TimeConstantRange {
    /// From three revolutions to a hundred times the run length.
    pub fn for_run(median_period_s: f64, duration_s: f64) -> Self {
        TimeConstantRange {
            shortest_s: 3.0 * median_period_s,
            longest_s: 100.0 * duration_s,
        }
    }
}

/// The scaled form in which the model is fitted and evaluated:
/// `Θ(t)/y_scale = c0 + c1 u + c2 u² + c3 e^(−a(u+1))`, `u = (t − t_origin)/h − 1`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScaledModel {
    pub t_origin_s: f64,
    pub half_span_s: f64,
    pub y_scale_arcsec: f64,
    pub c: [f64; 4],
    /// `a = α h` (dimensionless).
    pub a: f64,
}

impl ScaledModel {
    /// Scaled time u ∈ [−1, 1] of t (s).
    pub fn u(&self, t_s: f64) -> f64 {
        (t_s - self.t_origin_s) / self.half_span_s - 1.0
    }

    /// The fitted parameters `(c…, ln a)` in the order of [`jacobian_row`].
    pub fn parameters(&self, terms: Terms) -> Vec<f64> {
        let [c0, c1, c2, c3] = self.c;
        match terms {
            Terms::Four => vec![c0, c1, c2, c3, self.a.ln()],
            Terms::Three => vec![c0, c1, c3, self.a.ln()],
            Terms::Constant => vec![c0, c3, self.a.ln()],
        }
    }

    /// The same scaling with other parameters `(c…, ln a)`.
    pub fn with_parameters(&self, terms: Terms, p: &[f64]) -> ScaledModel {
        let c = match terms {
            Terms::Four => [p[0], p[1], p[2], p[3]],
            Terms::Three => [p[0], p[1], 0.0, p[2]],
            Terms::Constant => [p[0], 0.0, 0.0, p[1]],
        };
        let a = p[p.len() - 1].exp();
        ScaledModel { c, a, ..*self }
    }

    /// Θ(t) in arcsec.
    pub fn value_arcsec(&self, t_s: f64) -> f64 {
        let u = self.u(t_s);
        let [c0, c1, c2, c3] = self.c;
        self.y_scale_arcsec * (c0 + u * (c1 + u * c2) + c3 * exp(-self.a * (u + 1.0)))
    }

    /// dΘ/dt in arcsec/s (Eq. 9): `b1 + 2 b2 t − α b3 e^(−αt)`.
    pub fn slope_arcsec_per_s(&self, t_s: f64) -> f64 {
        let u = self.u(t_s);
        let [_, c1, c2, c3] = self.c;
        self.y_scale_arcsec / self.half_span_s
            * (c1 + 2.0 * c2 * u - self.a * c3 * exp(-self.a * (u + 1.0)))
    }

    /// The paper's coefficients (b0, b1, b2, b3, α) in arcsec, arcsec/s,
    /// arcsec/s², arcsec, 1/s.
    pub fn paper_coefficients(&self) -> [f64; 5] {
        let h = self.half_span_s;
        let s = self.y_scale_arcsec;
        let tc = self.t_origin_s + h; // u = (t − tc)/h
        let [c0, c1, c2, c3] = self.c;
        let alpha = self.a / h;
        let b2 = s * c2 / (h * h);
        let b1 = s * (c1 / h - 2.0 * c2 * tc / (h * h));
        let b0 = s * (c0 - c1 * tc / h + c2 * tc * tc / (h * h));
        let b3 = s * c3 * (alpha * self.t_origin_s).exp();
        [b0, b1, b2, b3, alpha]
    }
}

/// Result of fitting one model. A doubtful fit is still a result: `status`
/// says why it is doubtful.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExpPolyFit {
    pub terms: Terms,
    pub b0_arcsec: f64,
    pub b1_arcsec_per_s: f64,
    pub b2_arcsec_per_s2: f64,
    pub b3_arcsec: f64,
    pub alpha_per_s: f64,
    /// Residual sum of squares (arcsec²).
    pub rss_arcsec2: f64,
    /// √(RSS/n) (arcsec).
    pub rms_arcsec: f64,
    pub status: FitStatus,
    /// Levenberg–Marquardt iterations of the joint refinement.
    pub iterations: usize,
    #[serde(skip)]
    pub model: ScaledModel,
}

/// Why a fit could not be attempted at all.
#[derive(Debug, Clone, PartialEq)]
pub enum FitError {
    TooFewPoints {
        points: usize,
        needed: usize,
    },
    NoVariation,
    NotFinite,
    /// The searched time constants are not a range (both finite, 0 <
    /// shortest < longest).
    InvalidRange,
}

/// Minimum points for a fit: parameters + 5 degrees of freedom.
pub fn minimum_points(terms: Terms) -> usize {
    terms.parameters() + 5
}

/// Householder QR of a tall matrix accumulated block by block.
///
/// Rows `[j₁ … j_p | r]` are pushed one at a time; `finish` returns the
/// (p+1)×(p+1) upper-triangular `R` of the whole matrix. Its last diagonal
/// entry has |R[p,p]| = min_x ‖J x − r‖, and `R[..p, p]` = (Qᵀr)[..p].
pub struct StreamingQr {
    width: usize,
    /// Rows the block holds: R's `width` rows and [`BLOCK_ROWS`] new ones.
    capacity: usize,
    /// Column-major `capacity × width`; rows `0..width` hold R.
    block: Vec<f64>,
    rows_in_block: usize,
}

const BLOCK_ROWS: usize = 1024;

impl StreamingQr {
    pub fn new(width: usize) -> Self {
        let capacity = BLOCK_ROWS + width;
        StreamingQr {
            width,
            capacity,
            block: vec![0.0; capacity * width],
            rows_in_block: width, // the first `width` rows hold R (zeros at start)
        }
    }

    pub fn push_row(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.width);
        let i = self.rows_in_block;
        for (j, &v) in row.iter().enumerate() {
            self.block[j * self.capacity + i] = v;
        }
        self.rows_in_block += 1;
        if self.rows_in_block == self.capacity {
            self.compress();
        }
    }

    /// Replaces the block by its R factor (kept in the first `width` rows):
    /// Householder reflections in place, one per column, on contiguous
    /// columns; nothing is allocated. (nalgebra's `qr()` of a copy of the
    /// block did the same at ≈ 3× the time, bench/README.md.)
    fn compress(&mut self) {
        let (w, cap, rows) = (self.width, self.capacity, self.rows_in_block);
        for j in 0..w.min(rows) {
            let (done, rest) = self.block.split_at_mut((j + 1) * cap);
            let v = &mut done[j * cap + j..j * cap + rows];
            let x0 = v[0];
            let norm = dot(v, v).sqrt();
            if norm == 0.0 {
                continue;
            }
            // v = x − αe₁ with α = −sign(x₀)‖x‖ (no cancellation); H = I − 2vvᵀ/vᵀv.
            let alpha = if x0 >= 0.0 { -norm } else { norm };
            v[0] = x0 - alpha;
            // vᵀv = 2‖x‖(‖x‖ + |x₀|) = 2‖x‖|v₀|, without cancellation.
            let vtv = 2.0 * norm * v[0].abs();
            for k in 0..w - j - 1 {
                let col = &mut rest[k * cap + j..k * cap + rows];
                let f = 2.0 * dot(v, col) / vtv;
                for (c, a) in col.iter_mut().zip(v.iter()) {
                    *c -= f * a;
                }
            }
            v[0] = alpha;
            v[1..].fill(0.0);
        }
        // Every row below R is zero now, ready for the next block.
        self.rows_in_block = w;
    }

    /// The `width × width` upper-triangular R of every row pushed.
    pub fn finish(mut self) -> DMatrix<f64> {
        self.compress();
        let (w, cap) = (self.width, self.capacity);
        DMatrix::from_fn(
            w,
            w,
            |i, j| if i <= j { self.block[j * cap + i] } else { 0.0 },
        )
    }
}

/// Σ aᵢbᵢ over the shorter slice, in four interleaved partial sums: the
/// additions do not wait on each other, so the loop runs at the speed of
/// the loads (and vectorises) instead of one add latency per element.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (a4.remainder(), b4.remainder());
    for (x, y) in a4.zip(b4) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// Columns of the scaled model for one point, in order
/// `[1, u, (u²), g]` with `g = e^(−a(u+1))`.
fn basis(terms: Terms, u: f64, a: f64, out: &mut [f64]) {
    out[0] = 1.0;
    out[1] = u;
    let g = exp(-a * (u + 1.0));
    match terms {
        Terms::Four => {
            out[2] = u * u;
            out[3] = g;
        }
        Terms::Three => out[2] = g,
        Terms::Constant => out[1] = g,
    }
}

/// Jacobian row of the scaled model with respect to `(c…, ln a)`:
/// `[1, u, (u²), g, −c₃ a (u+1) g]`. Returns the model value.
pub fn jacobian_row(terms: Terms, u: f64, c: &[f64], ln_a: f64, out: &mut [f64]) -> f64 {
    jacobian_row_at(terms, u, c, ln_a.exp(), out)
}

/// [`jacobian_row`] with `a = e^(ln a)` given, for passes over many rows
/// (one exponential per row instead of two).
pub fn jacobian_row_at(terms: Terms, u: f64, c: &[f64], a: f64, out: &mut [f64]) -> f64 {
    let p = terms.poly_columns();
    basis(terms, u, a, out);
    let g = out[p];
    let c3 = c[p];
    out[p + 1] = -c3 * a * (u + 1.0) * g;
    (0..=p).map(|j| c[j] * out[j]).sum()
}

/// The ordinates Θ_i (arcsec) of a fit: an array, or the run's curve
/// computed as it is visited.
#[derive(Clone, Copy)]
pub enum Ordinates<'a> {
    Values(&'a [f64]),
    Curve(&'a AngleTimeCurve<'a>),
}

impl<'a> Ordinates<'a> {
    fn len(&self) -> usize {
        match self {
            Ordinates::Values(v) => v.len(),
            Ordinates::Curve(c) => c.len(),
        }
    }

    /// Θ_i in order.
    fn values(
        &self,
    ) -> Either<std::iter::Copied<std::slice::Iter<'a, f64>>, impl Iterator<Item = f64> + 'a> {
        match *self {
            Ordinates::Values(v) => Either::Left(v.iter().copied()),
            Ordinates::Curve(c) => Either::Right(c.values()),
        }
    }
}

/// One of two iterators of the same items.
enum Either<A, B> {
    Left(A),
    Right(B),
}

impl<T, A: Iterator<Item = T>, B: Iterator<Item = T>> Iterator for Either<A, B> {
    type Item = T;

    #[inline]
    fn next(&mut self) -> Option<T> {
        match self {
            Either::Left(a) => a.next(),
            Either::Right(b) => b.next(),
        }
    }
}

/// The scaled data of one fit, u = (t − t₀)/h − 1 ∈ [−1, 1] and y = Θ/max|Θ|,
/// computed as the points are visited (no scaled copy of a long run), at
/// every `stride`-th point (the search's subsample).
#[derive(Clone, Copy)]
struct Scaled<'a> {
    t_s: &'a [f64],
    theta: Ordinates<'a>,
    stride: usize,
    t_origin_s: f64,
    half_span_s: f64,
    y_scale_arcsec: f64,
}

impl<'a> Scaled<'a> {
    /// The points (u, y).
    fn points(&self) -> impl Iterator<Item = (f64, f64)> + 'a {
        let Scaled {
            t_origin_s,
            half_span_s,
            y_scale_arcsec,
            ..
        } = *self;
        self.t_s
            .iter()
            .zip(self.theta.values())
            .step_by(self.stride)
            .map(move |(&t, y)| ((t - t_origin_s) / half_span_s - 1.0, y / y_scale_arcsec))
    }

    /// Every `stride`-th of these points.
    fn every(self, stride: usize) -> Scaled<'a> {
        Scaled {
            stride: self.stride * stride,
            ..self
        }
    }

    /// The times and ordinates of every `stride`-th point, stored: a
    /// subsample visited many times is read from its own arrays, not from
    /// a curve computed over every point at each visit.
    fn subsample(&self, stride: usize) -> (Vec<f64>, Vec<f64>) {
        self.t_s
            .iter()
            .zip(self.theta.values())
            .step_by(self.stride * stride)
            .map(|(&t, y)| (t, y))
            .unzip()
    }

    /// [`Scaled`] of the stored `subsample` of these points (its own
    /// scaling kept).
    fn of_subsample<'b>(&self, subsample: &'b (Vec<f64>, Vec<f64>)) -> Scaled<'b>
    where
        'a: 'b,
    {
        Scaled {
            t_s: &subsample.0,
            theta: Ordinates::Values(&subsample.1),
            stride: 1,
            ..*self
        }
    }
}

/// `RSS(a) = min_c ‖y − A(a) c‖²` of the search's subsample, by variable
/// projection with the α-free columns eliminated once (Golub & Pereyra):
/// with Q an orthonormal basis of the polynomial columns and
/// `r_y = (I − QQᵀ) y`, `r_g = (I − QQᵀ) g` for `g = e^(−a(u+1))`,
/// `RSS = ‖r_y‖² − (r_gᵀ r_y)² / ‖r_g‖²`. The projections are classical
/// Gram–Schmidt with a second round (accurate to rounding in `g` even
/// where `g` is nearly a quadratic, at long time constants); for `g` only
/// the sums they need are formed, in one or two passes ([`Self::rss`]).
struct ProjectedSearch {
    u: Vec<f64>,
    /// Orthonormal columns spanning 1, u(, u²) on the subsample.
    q: Vec<Vec<f64>>,
    r_y: Vec<f64>,
    r_y_sq: f64,
    /// Scratch for g, reused by every trial.
    g: std::cell::RefCell<Vec<f64>>,
    /// Zeros in place of the columns the 3-term model does not have.
    zeros: Vec<f64>,
}

impl ProjectedSearch {
    fn new(terms: Terms, data: &Scaled) -> Self {
        let (u, y): (Vec<f64>, Vec<f64>) = data.points().unzip();
        let mut q: Vec<Vec<f64>> = Vec::with_capacity(terms.poly_columns());
        for power in 0..terms.poly_columns() {
            let mut col: Vec<f64> = u.iter().map(|&x| x.powi(power as i32)).collect();
            project_out(&q, &mut col);
            let norm = dot(&col, &col).sqrt();
            if norm > 0.0 {
                col.iter_mut().for_each(|v| *v /= norm);
                q.push(col);
            }
        }
        let mut r_y = y;
        project_out(&q, &mut r_y);
        let r_y_sq = dot(&r_y, &r_y);
        let g = std::cell::RefCell::new(vec![0.0; u.len()]);
        let zeros = vec![0.0; u.len()];
        ProjectedSearch {
            u,
            q,
            r_y,
            r_y_sq,
            g,
            zeros,
        }
    }

    fn rss(&self, a: f64) -> f64 {
        let mut g = self.g.borrow_mut();
        let column = |j: usize| self.q.get(j).unwrap_or(&self.zeros);
        let columns = || column(0).iter().zip(column(1)).zip(column(2));
        // Pass 1: g with ‖g‖², gᵀr_y and c = Qᵀg.
        let (mut g_sq, mut g_y, mut c) = (0.0, 0.0, [0.0; 3]);
        let points = g.iter_mut().zip(&self.u).zip(&self.r_y);
        for (((gi, &u), &ry), ((&q0, &q1), &q2)) in points.zip(columns()) {
            let v = exp(-a * (u + 1.0));
            *gi = v;
            g_sq += v * v;
            g_y += v * ry;
            c[0] += v * q0;
            c[1] += v * q1;
            c[2] += v * q2;
        }
        if !(g_sq > 0.0) {
            return self.r_y_sq;
        }
        let in_span: f64 = c.iter().map(|c| c * c).sum();
        // As r_y ⊥ Q, r_gᵀr_y = gᵀr_y and ‖r_g‖² = ‖g‖² − ‖c‖². Where the
        // difference keeps at least half of ‖g‖² (it loses at most one bit;
        // short time constants, a third or more of the trials on the
        // benchmark's runs) that is the answer. Otherwise much of g lies in
        // the polynomials' span (long time constants) and pass 2 takes
        // x = g − Qc (classical Gram–Schmidt) with ‖x‖², xᵀr_y and Qᵀx:
        // x is orthogonal to Q but for rounding, so ‖r_g‖² = ‖x‖² − ‖Qᵀx‖²
        // (the second Gram–Schmidt round, without its pass) loses nothing,
        // and r_g is as accurate as the rounding in g allows, as with an
        // explicit second round (tested against the QR).
        let (r_g_sq, r_g_y) = if in_span <= 0.5 * g_sq {
            (g_sq - in_span, g_y)
        } else {
            let (mut x_sq, mut x_y, mut q_x) = (0.0, 0.0, [0.0; 3]);
            for ((&gi, &ry), ((&q0, &q1), &q2)) in g.iter().zip(&self.r_y).zip(columns()) {
                let x = gi - (c[0] * q0 + c[1] * q1 + c[2] * q2);
                x_sq += x * x;
                x_y += x * ry;
                q_x[0] += x * q0;
                q_x[1] += x * q1;
                q_x[2] += x * q2;
            }
            (x_sq - q_x.iter().map(|c| c * c).sum::<f64>(), x_y)
        };
        if !(r_g_sq > 0.0) {
            return self.r_y_sq;
        }
        (self.r_y_sq - r_g_y * r_g_y / r_g_sq).max(0.0)
    }
}

/// `x ← (I − QQᵀ)² x` for orthonormal columns Q (two Gram–Schmidt passes).
fn project_out(q: &[Vec<f64>], x: &mut [f64]) {
    for _ in 0..2 {
        for col in q {
            let c = dot(col, x);
            x.iter_mut().zip(col).for_each(|(v, &w)| *v -= c * w);
        }
    }
}

/// Linear least squares at fixed `a` on the points `idx` (stride): returns
/// (c, RSS) with RSS in scaled units.
fn solve_linear(terms: Terms, data: &Scaled, a: f64, stride: usize) -> (Vec<f64>, f64) {
    let p = terms.poly_columns() + 1;
    let mut qr = StreamingQr::new(p + 1);
    let mut row = vec![0.0; p + 1];
    for (u, y) in data.every(stride).points() {
        basis(terms, u, a, &mut row[..p]);
        row[p] = y;
        qr.push_row(&row);
    }
    let r = qr.finish();
    let rss = r[(p, p)] * r[(p, p)];
    let c = solve_upper(
        &r.view((0, 0), (p, p)).into_owned(),
        &r.view((0, p), (p, 1)).column(0).into_owned(),
    );
    (c, rss)
}

/// Back substitution that tolerates an exactly singular R (zero pivots give 0).
pub(crate) fn solve_upper(r: &DMatrix<f64>, z: &DVector<f64>) -> Vec<f64> {
    let p = r.nrows();
    let scale = (0..p).map(|i| r[(i, i)].abs()).fold(0.0, f64::max);
    let mut x = vec![0.0; p];
    for i in (0..p).rev() {
        let mut s = z[i];
        for j in i + 1..p {
            s -= r[(i, j)] * x[j];
        }
        let d = r[(i, i)];
        x[i] = if d.abs() > scale * 1e-14 { s / d } else { 0.0 };
    }
    x
}

/// Fits `terms` to the angle-time curve (t_s, theta_arcsec).
pub fn fit_exp_poly(
    t_s: &[f64],
    theta_arcsec: &[f64],
    terms: Terms,
    range: TimeConstantRange,
) -> Result<ExpPolyFit, FitError> {
    fit_exp_poly_of(t_s, Ordinates::Values(theta_arcsec), terms, range)
}

/// [`fit_exp_poly`] of any [`Ordinates`]: the run's curve is fitted without
/// an array of it.
pub fn fit_exp_poly_of(
    t_s: &[f64],
    theta: Ordinates,
    terms: Terms,
    range: TimeConstantRange,
) -> Result<ExpPolyFit, FitError> {
    let n = t_s.len();
    let needed = minimum_points(terms);
    if n < needed || theta.len() != n {
        return Err(FitError::TooFewPoints { points: n, needed });
    }
    let TimeConstantRange {
        shortest_s,
        longest_s,
    } = range;
    if !(shortest_s.is_finite()
        && longest_s.is_finite()
        && shortest_s > 0.0
        && longest_s > shortest_s)
    {
        return Err(FitError::InvalidRange);
    }
    let (mut finite, mut y_scale_arcsec) = (true, 0.0f64);
    let mut points = t_s.iter().zip(theta.values());
    // In calls of a block each (see crate::passes).
    crate::passes::for_each_block(0..n, |b| {
        for (&t, y) in points.by_ref().take(b.len()) {
            finite &= t.is_finite() && y.is_finite();
            // A comparison, not f64::max (a call in wasm); NaN is refused below.
            y_scale_arcsec = if y.abs() > y_scale_arcsec {
                y.abs()
            } else {
                y_scale_arcsec
            };
        }
    });
    if !finite {
        return Err(FitError::NotFinite);
    }
    let t_origin_s = t_s[0];
    let half_span_s = 0.5 * (t_s[n - 1] - t_s[0]);
    if !(half_span_s > 0.0) || !(y_scale_arcsec > 0.0) {
        return Err(FitError::NoVariation);
    }
    let data = Scaled {
        t_s,
        theta,
        stride: 1,
        t_origin_s,
        half_span_s,
        y_scale_arcsec,
    };
    let stride = n.div_ceil(SEARCH_POINTS).max(1);

    // 2. Grid over ln a, a = h/τ.
    let ln_a_max = (half_span_s / range.shortest_s).ln();
    let ln_a_min = (half_span_s / range.longest_s).ln();
    let steps =
        (((ln_a_max - ln_a_min) / std::f64::consts::LN_10) * GRID_PER_DECADE).ceil() as usize;
    let steps = steps.max(2);
    let grid: Vec<f64> = (0..=steps)
        .map(|k| ln_a_min + (ln_a_max - ln_a_min) * k as f64 / steps as f64)
        .collect();
    // The search's subsample, visited at every trial α: stored once.
    let subsample = data.subsample(stride);
    let sub = data.of_subsample(&subsample);
    let search = ProjectedSearch::new(terms, &sub);
    let rss_at = |ln_a: f64| search.rss(ln_a.exp());
    let grid_rss: Vec<f64> = grid.iter().map(|&s| rss_at(s)).collect();
    let best = grid_rss
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(k, _)| k)
        .unwrap_or(0);

    // 3. Brent on ln a between the neighbours of the best grid point.
    let status_edge = if best == 0 {
        Some(FitStatus::AlphaAtLongestTimeConstant)
    } else if best == steps {
        Some(FitStatus::AlphaAtShortestTimeConstant)
    } else {
        None
    };
    let ln_a_start = match status_edge {
        Some(_) => grid[best],
        None => {
            brent_minimize(
                &mut |x| rss_at(x),
                grid[best - 1],
                grid[best + 1],
                grid[best],
                Tolerance::relative(1e-10),
                200,
            )
            .0
        }
    };

    // 4. Joint refinement of all parameters: Levenberg–Marquardt on the
    //    subsample (cheap), then Newton on every point from there (a
    //    few passes: the subsample's optimum is close); Levenberg–Marquardt
    //    on every point only if that does not converge.
    let bounds = (ln_a_min, ln_a_max);
    // At an edge α nothing is refined: its coefficients come from every point.
    let linear_stride = if status_edge.is_some() { 1 } else { stride };
    let (c_start, _) = match linear_stride {
        1 => solve_linear(terms, &data, ln_a_start.exp(), 1),
        _ => solve_linear(terms, &sub, ln_a_start.exp(), 1),
    };
    let mut params = c_start;
    params.push(ln_a_start);
    let (params, iterations, hit_limit, left_range) = match status_edge {
        Some(_) => (params, 0, false, None),
        None => {
            let (start, sub_iterations, _, sub_left) = if stride > 1 {
                levenberg_marquardt(terms, &sub, params.clone(), bounds)
            } else {
                (params.clone(), 0, false, Some(FitStatus::IterationLimit))
            };
            let polished = match sub_left {
                None => newton_polish(terms, &data, start, bounds),
                Some(_) => None,
            };
            match polished {
                Some(p) => (p, sub_iterations, false, None),
                None => {
                    let (p, iterations, hit_limit, left_range) =
                        levenberg_marquardt(terms, &data, params, bounds);
                    let p = match left_range {
                        None => newton_polish(terms, &data, p.clone(), bounds).unwrap_or(p),
                        Some(_) => p,
                    };
                    (p, iterations, hit_limit, left_range)
                }
            }
        }
    };
    let status = match (status_edge, left_range) {
        (Some(s), _) => s,
        (None, Some(s)) => s,
        (None, None) if hit_limit => FitStatus::IterationLimit,
        (None, None) => FitStatus::Converged,
    };
    let p = terms.poly_columns();
    let mut c = [0.0; 4];
    match terms {
        Terms::Four => c.copy_from_slice(&params[..4]),
        Terms::Three => {
            c[0] = params[0];
            c[1] = params[1];
            c[3] = params[2];
        }
        Terms::Constant => {
            c[0] = params[0];
            c[3] = params[1];
        }
    }
    let model = ScaledModel {
        t_origin_s,
        half_span_s,
        y_scale_arcsec,
        c,
        a: params[p + 1].exp(),
    };
    let rss_arcsec2: f64 = t_s
        .iter()
        .zip(theta.values())
        .map(|(&t, y)| (y - model.value_arcsec(t)).powi(2))
        .sum();
    let [b0, b1, b2, b3, alpha] = model.paper_coefficients();
    Ok(ExpPolyFit {
        terms,
        b0_arcsec: b0,
        b1_arcsec_per_s: b1,
        b2_arcsec_per_s2: b2,
        b3_arcsec: b3,
        alpha_per_s: alpha,
        rss_arcsec2,
        rms_arcsec: (rss_arcsec2 / n as f64).sqrt(),
        status,
        iterations,
        model,
    })
}

/// One pass: the QR of `[J | r]` at `params`; returns R.
fn jacobian_qr(terms: Terms, data: &Scaled, params: &[f64]) -> DMatrix<f64> {
    jacobian_qr_and_curvature(terms, data, params).0
}

/// The residual-weighted second derivatives of the model, Σ rᵢ ∂²fᵢ/∂θ∂θ:
/// only those in c₃ and ln a are not zero (the model is linear in the
/// rest), `[∂²/∂c₃∂ln a, ∂²/∂ln a²]`.
type Curvature = [f64; 2];

/// [`jacobian_qr`], and in the same pass the [`Curvature`] at `params`.
fn jacobian_qr_and_curvature(
    terms: Terms,
    data: &Scaled,
    params: &[f64],
) -> (DMatrix<f64>, Curvature) {
    let k = terms.parameters();
    let p = terms.poly_columns();
    let mut qr = StreamingQr::new(k + 1);
    let mut row = vec![0.0; k + 1];
    // jacobian_row, with e^(ln a) taken once per pass instead of per row.
    let a = params[p + 1].exp();
    let c3 = params[p];
    let mut curvature = [0.0; 2];
    for (u, y) in data.points() {
        let g = exp(-a * (u + 1.0));
        row[0] = 1.0;
        row[1] = u;
        let f = match terms {
            Terms::Four => {
                row[2] = u * u;
                params[0] + u * (params[1] + u * params[2])
            }
            Terms::Three => params[0] + u * params[1],
            Terms::Constant => params[0],
        } + c3 * g;
        row[p] = g;
        row[p + 1] = -c3 * a * (u + 1.0) * g;
        let at = a * (u + 1.0);
        let r = y - f;
        row[k] = r;
        qr.push_row(&row);
        // ∂²f/∂c₃∂ln a = −a(u+1)g, ∂²f/∂ln a² = c₃ a(u+1) g (a(u+1) − 1).
        curvature[0] -= r * at * g;
        curvature[1] += r * c3 * at * g * (at - 1.0);
    }
    (qr.finish(), curvature)
}

/// The Newton step of the least squares from one [`jacobian_qr_and_curvature`]
/// pass, as the right-hand side `w = Rδ` for the back substitution: the
/// Hessian is JᵀJ − S (S the [`Curvature`]) and the gradient Jᵀr = Rᵀz, so
/// (I − R⁻ᵀSR⁻¹) w = z, solved by Cholesky (k × k, no normal equations
/// of J). Gauss–Newton drops S and converges only linearly when the
/// residuals are not small (the 3-term fit to a curve with a t² term);
/// this converges quadratically. `None`
/// when I − R⁻ᵀSR⁻¹ is not positive definite (far from a minimum).
fn newton_rhs(terms: Terms, r: &DMatrix<f64>, curvature: Curvature) -> Option<DVector<f64>> {
    let k = terms.parameters();
    let p = terms.poly_columns();
    let rk = r.view((0, 0), (k, k)).into_owned();
    let z = r.view((0, k), (k, 1)).column(0).into_owned();
    let mut s = DMatrix::zeros(k, k);
    s[(p, p + 1)] = curvature[0];
    s[(p + 1, p)] = curvature[0];
    s[(p + 1, p + 1)] = curvature[1];
    // M = R⁻ᵀ S R⁻¹ by two triangular solves: Rᵀ Y = S, then Rᵀ M = Yᵀ.
    let y = rk.tr_solve_upper_triangular(&s)?;
    let m = rk.tr_solve_upper_triangular(&y.transpose())?;
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    let hessian = DMatrix::identity(k, k) - (&m + m.transpose()) * 0.5;
    Some(nalgebra::Cholesky::new(hessian)?.solve(&z))
}

/// Σ (y − f)² at `params` (scaled units): one cheap pass, no QR.
fn residual_sum_of_squares(terms: Terms, data: &Scaled, params: &[f64]) -> f64 {
    let p = terms.poly_columns();
    let a = params[p + 1].exp();
    let c3 = params[p];
    data.points()
        .map(|(u, y)| {
            let poly = match terms {
                Terms::Four => params[0] + u * (params[1] + u * params[2]),
                Terms::Three => params[0] + u * params[1],
                Terms::Constant => params[0],
            };
            let r = y - poly - c3 * exp(-a * (u + 1.0));
            r * r
        })
        .sum()
}

/// Newton steps (Gauss–Newton where Newton's is the wilder one) from an LM
/// solution until the step stops shrinking.
///
/// LM stops once the RSS no longer drops in its 8th digit ([`LM_FTOL`]);
/// near a minimum the RSS is flat to second order, so that can be ~1e-4
/// (relative) from the stationary point. The steps are linear in the
/// distance, so
/// iterating them until |δ| stops decreasing reaches the stationary point
/// to rounding (cond(J) < 1e3 in the scaled variables); Newton's
/// ([`newton_rhs`]) in a few passes even where the residuals are large.
/// On the stretched 1M-revolution run: 6 → 3 passes for the 4-term fit,
/// 18 → 4 for the 3-term fit.
///
/// Returns `None` when the steps do not shrink to rounding (the start was
/// too far for the polish alone).
fn newton_polish(
    terms: Terms,
    data: &Scaled,
    mut params: Vec<f64>,
    ln_a_bounds: (f64, f64),
) -> Option<Vec<f64>> {
    let k = terms.parameters();
    let mut last = f64::INFINITY;
    for _ in 0..20 {
        let (r, curvature) = jacobian_qr_and_curvature(terms, data, &params);
        let rk = r.view((0, 0), (k, k)).into_owned();
        let size_of = |delta: &[f64]| {
            delta
                .iter()
                .zip(&params)
                .map(|(d, p)| (d / p.abs().max(1e-3)).abs())
                .fold(0.0, f64::max)
        };
        // The Newton step where it is no wilder than the Gauss–Newton one
        // (near the minimum the two agree but for Newton's faster
        // convergence; farther off Gauss–Newton is the safer guide).
        let gauss_newton = solve_upper(&rk, &r.view((0, k), (k, 1)).column(0).into_owned());
        let newton = newton_rhs(terms, &r, curvature).map(|w| solve_upper(&rk, &w));
        let delta = match newton {
            Some(n) if size_of(&n) <= 2.0 * size_of(&gauss_newton) => n,
            _ => gauss_newton,
        };
        let size = size_of(&delta);
        // A step of half a parameter is no polish: the start is not near
        // the minimum, Levenberg–Marquardt has to get there.
        if !(size <= 0.5) {
            return None;
        }
        if !(size < last) {
            // The step stopped shrinking: at the rounding floor, or diverging.
            break;
        }
        let trial: Vec<f64> = params.iter().zip(&delta).map(|(p, d)| p + d).collect();
        if !(ln_a_bounds.0 < trial[k - 1] && trial[k - 1] < ln_a_bounds.1) {
            return None;
        }
        // Within 1e-13 (relative) of the stationary point the steps are
        // rounding (their floor is 1e-16 to 1e-14, by the conditioning):
        // another pass would only confirm it. The next step is about this
        // one times the last ratio of steps, or less (the ratio shrinks where
        // Newton converges, stays where Gauss–Newton does): where that is
        // below 1e-13 too, the next step would be no more than rounding and
        // is not taken (one pass of a million rows fewer per fit on the
        // stretched benchmark run, bench/README.md).
        let next_step_about = if last.is_finite() {
            size * (size / last)
        } else {
            f64::INFINITY
        };
        params = trial;
        last = size;
        if size < 1e-13 || next_step_about < 1e-13 {
            break;
        }
    }
    // Quadratic convergence ends far below 1e-9; a larger last step means
    // Gauss–Newton alone did not get there.
    (last < 1e-9).then_some(params)
}

/// Relative decrease of the RSS below which Levenberg–Marquardt stops
/// (MINPACK's `ftol` default is √ε ≈ 1.5e-8).
const LM_FTOL: f64 = 1e-8;

/// Levenberg–Marquardt (Moré's scaling by the column norms of R) from
/// `params`, keeping ln a inside `ln_a_bounds`.
///
/// Returns (params, iterations, iteration limit hit, left the search range).
fn levenberg_marquardt(
    terms: Terms,
    data: &Scaled,
    mut params: Vec<f64>,
    ln_a_bounds: (f64, f64),
) -> (Vec<f64>, usize, bool, Option<FitStatus>) {
    let k = terms.parameters();
    let mut r = jacobian_qr(terms, data, &params);
    // The RSS at `params`: the squared norm of the residual column of
    // [J | r] after the QR (R[k,k]² alone would be the linearised minimum,
    // which a damped step cannot reach: comparing trials with it refused
    // every step where the linear model overstates the gain).
    let mut rss = (0..=k).map(|i| r[(i, k)].powi(2)).sum::<f64>();
    let mut lambda: f64 = 1e-3;
    for iteration in 1..=MAX_ITERATIONS {
        // Column scaling D = diag of the column norms of J (= of R).
        let d: Vec<f64> = (0..k)
            .map(|j| {
                (0..=j)
                    .map(|i| r[(i, j)].powi(2))
                    .sum::<f64>()
                    .sqrt()
                    .max(1e-300)
            })
            .collect();
        let size: f64 = params
            .iter()
            .zip(&d)
            .map(|(x, s)| (x * s).powi(2))
            .sum::<f64>()
            .sqrt();
        let mut improved = false;
        for _ in 0..30 {
            // min ‖R δ − z‖² + λ ‖D δ‖², as one small QR.
            let mut m = DMatrix::zeros(2 * k, k + 1);
            m.view_mut((0, 0), (k, k))
                .copy_from(&r.view((0, 0), (k, k)));
            m.view_mut((0, k), (k, 1))
                .copy_from(&r.view((0, k), (k, 1)));
            for j in 0..k {
                m[(k + j, j)] = lambda.sqrt() * d[j];
            }
            let rr = m.qr().r();
            let delta = solve_upper(
                &rr.view((0, 0), (k, k)).into_owned(),
                &rr.view((0, k), (k, 1)).column(0).into_owned(),
            );
            let step: f64 = delta
                .iter()
                .zip(&d)
                .map(|(x, s)| (x * s).powi(2))
                .sum::<f64>()
                .sqrt();
            // A step below rounding changes nothing: stop without another pass
            // over the data (the Newton polish finishes the job).
            if step <= 1e-13 * (size + 1e-13) {
                return (params, iteration, false, None);
            }
            // Nor does one whose predicted decrease of the RSS, ‖z‖² − ‖z − Rδ‖²,
            // is below what the sum of a long run's squares resolves (its
            // rounding is ~1e-13 of it): converged, as MINPACK's ftol test
            // (which allows 1e-8), without the ~20 trial passes that raising
            // λ to 1e16 would take.
            let r_delta = r.view((0, 0), (k, k)) * DVector::from_column_slice(&delta);
            let predicted: f64 = (0..k)
                .map(|i| r_delta[i] * (2.0 * r[(i, k)] - r_delta[i]))
                .sum();
            if !(predicted > 1e-12 * rss) {
                return (params, iteration, false, None);
            }
            let mut trial: Vec<f64> = params.iter().zip(&delta).map(|(p, d)| p + d).collect();
            let ln_a = &mut trial[k - 1];
            *ln_a = ln_a.clamp(ln_a_bounds.0, ln_a_bounds.1);
            // A trial costs a residual pass; the QR only once it is accepted.
            let rss_trial = residual_sum_of_squares(terms, data, &trial);
            // MINPACK's test: the actual and the predicted relative decrease
            // both below LM_FTOL. Where the minimum is well determined the
            // Newton polish then goes on to rounding; where it is not (a
            // flat valley along α), LM would creep along it for dozens of
            // passes while the RSS changes in its 9th digit.
            let actual = (rss - rss_trial) / rss.max(1e-300);
            if actual.abs() <= LM_FTOL && predicted <= LM_FTOL * rss {
                if rss_trial <= rss {
                    params = trial;
                }
                return (params, iteration, false, None);
            }
            if rss_trial <= rss {
                let r_trial = jacobian_qr(terms, data, &trial);
                let reduction = (rss - rss_trial) / rss.max(1e-300);
                params = trial;
                r = r_trial;
                rss = rss_trial;
                lambda = (lambda * 0.1).max(1e-12);
                improved = true;
                let ln_a = params[k - 1];
                if ln_a <= ln_a_bounds.0 {
                    return (
                        params,
                        iteration,
                        false,
                        Some(FitStatus::AlphaAtLongestTimeConstant),
                    );
                }
                if ln_a >= ln_a_bounds.1 {
                    return (
                        params,
                        iteration,
                        false,
                        Some(FitStatus::AlphaAtShortestTimeConstant),
                    );
                }
                if step <= 1e-13 * (size + 1e-13) || reduction <= 1e-16 {
                    return (params, iteration, false, None);
                }
                break;
            }
            lambda *= 10.0;
            if lambda > 1e16 {
                break;
            }
        }
        if !improved {
            // No step reduces the RSS: at a minimum to machine precision.
            return (params, iteration, false, None);
        }
    }
    (params, MAX_ITERATIONS, true, None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_matches_finite_differences() {
        for terms in [Terms::Four, Terms::Three, Terms::Constant] {
            let k = terms.parameters();
            let params: Vec<f64> = match terms {
                Terms::Four => vec![0.3, -0.7, 0.2, 1.1, 0.9f64.ln()],
                Terms::Three => vec![0.3, -0.7, 1.1, 2.5f64.ln()],
                Terms::Constant => vec![0.3, 1.1, 1.7f64.ln()],
            };
            let p = terms.poly_columns();
            for &u in &[-1.0, -0.3, 0.4, 1.0] {
                let mut row = vec![0.0; k];
                jacobian_row(terms, u, &params[..=p], params[p + 1], &mut row);
                for j in 0..k {
                    let h = 1e-6;
                    let mut plus = params.clone();
                    let mut minus = params.clone();
                    plus[j] += h;
                    minus[j] -= h;
                    let mut scratch = vec![0.0; k];
                    let fp = jacobian_row(terms, u, &plus[..=p], plus[p + 1], &mut scratch);
                    let fm = jacobian_row(terms, u, &minus[..=p], minus[p + 1], &mut scratch);
                    let fd = (fp - fm) / (2.0 * h);
                    assert!(
                        (fd - row[j]).abs() < 1e-8,
                        "{terms:?} u={u} j={j}: {fd} vs {}",
                        row[j]
                    );
                }
            }
        }
    }

    /// A run whose best time constant is the longest searched: a cubic
    /// trend (which e^(−αt) approaches only as α → 0) plus a deterministic
    /// wiggle.
    fn quadratic_run(n: usize) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..n).map(|i| 1.5 * i as f64).collect();
        let y: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(i, &t)| {
                3.0 + 2e-3 * t - 4e-9 * t * t + 5e-14 * t * t * t + 0.7 * ((i as f64) * 0.37).sin()
            })
            .collect();
        (t, y)
    }

    #[test]
    fn projected_search_rss_matches_the_qr() {
        let (t, y) = quadratic_run(5000);
        let data = Scaled {
            t_s: &t,
            theta: Ordinates::Values(&y),
            stride: 1,
            t_origin_s: t[0],
            half_span_s: 0.5 * (t[t.len() - 1] - t[0]),
            y_scale_arcsec: y.iter().fold(0.0f64, |m, v| m.max(v.abs())),
        };
        for terms in [Terms::Four, Terms::Three] {
            let search = ProjectedSearch::new(terms, &data.every(3));
            for a in [1e-3, 0.05, 0.7, 3.0, 40.0, 2000.0] {
                let by_qr = solve_linear(terms, &data, a, 3).1;
                let projected = search.rss(a);
                assert!(
                    (projected - by_qr).abs() <= 1e-9 * by_qr,
                    "{terms:?} a={a}: projected {projected} vs QR {by_qr}"
                );
            }
        }
    }

    /// With α at the edge of the range nothing is refined, so b0..b3 must be
    /// the least-squares values at that α on every point, not on the search's
    /// subsample. Checked by what defines them: no other coefficients give a
    /// smaller sum of squares over every point — neither a dense Householder
    /// QR (nalgebra) nor an SVD solve of the full design, while the
    /// subsample's solution gives a larger one.
    #[test]
    fn coefficients_at_an_edge_alpha_use_every_point() {
        let n = 3 * SEARCH_POINTS + 17;
        let (t, y) = quadratic_run(n);
        let range = TimeConstantRange::for_run(1.5, t[n - 1] - t[0]);
        let fit = fit_exp_poly(&t, &y, Terms::Four, range).expect("fit");
        assert_eq!(fit.status, FitStatus::AlphaAtLongestTimeConstant);
        let m = fit.model;
        let columns = |i: usize| {
            let u = m.u(t[i]);
            [1.0, u, u * u, (-m.a * (u + 1.0)).exp()]
        };
        let rss_of = |c: &[f64]| -> f64 {
            (0..n)
                .map(|i| {
                    let col = columns(i);
                    let f: f64 = (0..4).map(|j| c[j] * col[j]).sum();
                    (y[i] - m.y_scale_arcsec * f).powi(2)
                })
                .sum()
        };
        let ours = rss_of(&m.c);
        let design = DMatrix::from_fn(n, 4, |i, j| columns(i)[j]);
        let rhs = DVector::from_iterator(n, y.iter().map(|v| v / m.y_scale_arcsec));
        let qr = design.clone().qr();
        let c_qr = qr
            .r()
            .solve_upper_triangular(&(qr.q().transpose() * &rhs))
            .expect("qr");
        let c_svd = design.svd(true, true).solve(&rhs, 0.0).expect("svd");
        let data = Scaled {
            t_s: &t,
            theta: Ordinates::Values(&y),
            stride: 1,
            t_origin_s: m.t_origin_s,
            half_span_s: m.half_span_s,
            y_scale_arcsec: m.y_scale_arcsec,
        };
        let (c_sub, _) = solve_linear(Terms::Four, &data, m.a, n.div_ceil(SEARCH_POINTS));
        let (dense, svd, sub) = (
            rss_of(c_qr.as_slice()),
            rss_of(c_svd.as_slice()),
            rss_of(&c_sub),
        );
        assert!(
            ours <= dense * (1.0 + 1e-12),
            "RSS {ours} vs dense QR {dense}"
        );
        assert!(ours <= svd * (1.0 + 1e-12), "RSS {ours} vs SVD {svd}");
        assert!(
            sub > ours * (1.0 + 1e-9),
            "subsample RSS {sub} vs every point {ours}"
        );
        assert!(
            (fit.rss_arcsec2 - ours).abs() <= 1e-9 * ours,
            "{} vs {ours}",
            fit.rss_arcsec2
        );
    }

    #[test]
    fn streaming_qr_matches_direct_least_squares() {
        let n = 3000;
        let mut qr = StreamingQr::new(3);
        let mut a = DMatrix::zeros(n, 2);
        let mut y = DVector::zeros(n);
        for i in 0..n {
            let x = i as f64 / n as f64;
            let yi = 1.0 + 2.0 * x + (i as f64 * 0.37).sin() * 0.01;
            qr.push_row(&[1.0, x, yi]);
            a[(i, 0)] = 1.0;
            a[(i, 1)] = x;
            y[i] = yi;
        }
        let r = qr.finish();
        let coef = solve_upper(
            &r.view((0, 0), (2, 2)).into_owned(),
            &r.view((0, 2), (2, 1)).column(0).into_owned(),
        );
        let svd = a.clone().svd(true, true);
        let direct = svd.solve(&y, 1e-14).unwrap();
        assert!((coef[0] - direct[0]).abs() < 1e-12 && (coef[1] - direct[1]).abs() < 1e-12);
        let rss: f64 = (&a * &direct - &y).norm_squared();
        assert!((r[(2, 2)].powi(2) - rss).abs() < 1e-12 * rss.max(1.0));
    }

    #[test]
    fn exact_model_is_recovered_without_a_guess() {
        let t: Vec<f64> = (1..=5000).map(|i| i as f64 * 1.48).collect();
        let truth = [-156.133, -0.01275, 6.3e-7, 152.324, 4.8e-4];
        let y: Vec<f64> = t
            .iter()
            .map(|&t| truth[0] + truth[1] * t + truth[2] * t * t + truth[3] * (-truth[4] * t).exp())
            .collect();
        let fit = fit_exp_poly(
            &t,
            &y,
            Terms::Four,
            TimeConstantRange::for_run(1.48, 7400.0),
        )
        .unwrap();
        assert_eq!(fit.status, FitStatus::Converged);
        let got = [
            fit.b0_arcsec,
            fit.b1_arcsec_per_s,
            fit.b2_arcsec_per_s2,
            fit.b3_arcsec,
            fit.alpha_per_s,
        ];
        for (g, w) in got.iter().zip(truth) {
            assert!(((g - w) / w).abs() < 1e-7, "{g} vs {w}");
        }
    }

    /// The Newton step from the pass's R and curvature is −H⁻¹∇ of the
    /// sum of squares, H and ∇ by central differences of the sum itself
    /// (the 3-term model on a curve with a t² term: residuals far from
    /// small, where Gauss–Newton's step is not Newton's).
    #[test]
    fn newton_step_is_the_finite_difference_newton_step() {
        let n = 4000;
        let t: Vec<f64> = (0..n).map(|i| 1.5 * i as f64).collect();
        let y: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(i, &t)| {
                5.0 - 3e-3 * t + 2e-7 * t * t - 4.0 * (-t / 900.0).exp()
                    + 0.05 * ((i as f64) * 0.37).sin()
            })
            .collect();
        let data = Scaled {
            t_s: &t,
            theta: Ordinates::Values(&y),
            stride: 1,
            t_origin_s: t[0],
            half_span_s: 0.5 * (t[n - 1] - t[0]),
            y_scale_arcsec: y.iter().fold(0.0f64, |m, v| m.max(v.abs())),
        };
        let terms = Terms::Three;
        let k = terms.parameters();
        // Near the minimum (where the polish runs), not at it.
        let range = TimeConstantRange::for_run(1.5, t[n - 1] - t[0]);
        let best = fit_exp_poly(&t, &y, terms, range)
            .expect("fit")
            .model
            .parameters(terms);
        let params: Vec<f64> = best
            .iter()
            .enumerate()
            .map(|(i, p)| p * (1.0 + 0.01 * (i as f64 + 1.0)))
            .collect();
        let (r, curvature) = jacobian_qr_and_curvature(terms, &data, &params);
        let rk = r.view((0, 0), (k, k)).into_owned();
        let newton = solve_upper(
            &rk,
            &newton_rhs(terms, &r, curvature).expect("positive definite"),
        );
        let gauss_newton = solve_upper(&rk, &r.view((0, k), (k, 1)).column(0).into_owned());

        let f = |p: &[f64]| 0.5 * residual_sum_of_squares(terms, &data, p);
        let h = 1e-4;
        let shifted = |i: usize, di: f64, j: usize, dj: f64| {
            let mut p = params.clone();
            p[i] += di;
            p[j] += dj;
            f(&p)
        };
        let gradient = DVector::from_fn(k, |i, _| {
            (shifted(i, h, i, 0.0) - shifted(i, -h, i, 0.0)) / (2.0 * h)
        });
        let hessian = DMatrix::from_fn(k, k, |i, j| {
            (shifted(i, h, j, h) - shifted(i, h, j, -h) - shifted(i, -h, j, h)
                + shifted(i, -h, j, -h))
                / (4.0 * h * h)
        });
        let expected = -hessian.lu().solve(&gradient).expect("invertible");
        let scale = expected.amax();
        for i in 0..k {
            assert!(
                (newton[i] - expected[i]).abs() <= 1e-5 * scale,
                "{i}: {newton:?} vs {expected}"
            );
        }
        // Gauss–Newton's step is another one here (else the test would not tell).
        assert!((0..k).any(|i| (gauss_newton[i] - expected[i]).abs() > 1e-2 * scale));
    }

    /// From a start well off the minimum, where the linear model overstates
    /// what a step gains, Levenberg–Marquardt still goes downhill (it had
    /// compared each trial with the linearised minimum, refused them all
    /// and reported the start as converged).
    #[test]
    fn levenberg_marquardt_goes_downhill_where_the_linear_model_overstates() {
        let n = 2000;
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let half = 0.5 * (n - 1) as f64;
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                let u = t / half - 1.0;
                1.0 + 0.5 * u + 2.0 * (-3.0 * (u + 1.0)).exp()
            })
            .collect();
        let data = Scaled {
            t_s: &t,
            theta: Ordinates::Values(&y),
            stride: 1,
            t_origin_s: 0.0,
            half_span_s: half,
            y_scale_arcsec: 1.0,
        };
        let terms = Terms::Three;
        let ln_a_start = 3.0f64.ln() + 1.5;
        let (mut start, _) = solve_linear(terms, &data, ln_a_start.exp(), 1);
        start.push(ln_a_start);
        let rss_start = residual_sum_of_squares(terms, &data, &start);
        let (end, _, _, left) = levenberg_marquardt(terms, &data, start, (-5.0, 8.0));
        assert!(left.is_none());
        let rss_end = residual_sum_of_squares(terms, &data, &end);
        assert!(rss_end < 1e-6 * rss_start, "RSS {rss_start} → {rss_end}");
        assert!(
            (end[3].exp() / 3.0 - 1.0).abs() < 1e-3,
            "a = {}",
            end[3].exp()
        );
    }
}
