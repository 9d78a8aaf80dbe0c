//! Planning a run: how long a gyro must turn for its scale-factor terms to
//! reach a target uncertainty.
//!
//! Under the noise model of the angle increments (white angle noise σ_φ at
//! each trigger, angle random walk q; `docs/METHODS.md`) the
//! maximum-likelihood estimate of Eq. (7)'s coefficients (b1, b2, b3, α)
//! reaches the Cramér–Rao bound `(JᵀΣ⁻¹J)⁻¹` (the analysis's own is
//! [`crate::ml::cramer_rao_bound`]; the plan accumulates it along the run,
//! every duration in one pass: [`bounds_along`]). The bound of a run of
//! duration D, sampled once a revolution, is evaluated at the basis (the noise, α and ΔSFC2 of a previous run or
//! given values) and carried through Eq. (10) to the six terms by the
//! delta method:
//!
//! | term | gradient in (b1, b2, b3, α) |
//! |---|---|
//! | α | (0, 0, 0, 1) |
//! | 1/α | (0, 0, 0, −1/α²) |
//! | ΔSFC0 = b1/Ω_r | (10⁶/Ω_r, 0, 0, 0) |
//! | ΔSFC1 = 2·b2/Ω_r (per h) | (0, 7.2·10⁹/Ω_r, 0, 0) |
//! | ΔSFC2 = −α·b3/Ω_r | (0, 0, −10⁶α/Ω_r, −10⁶b3/Ω_r) |
//! | dθ/dt = ΔSFC1/(−sin θ) | ΔSFC1's, × 10⁻⁶·206 265/sin θ |
//!
//! The bound depends on the basis only through σ_φ, q, α and b3 (the linear
//! coefficients enter J as constants), so ΔSFC0 and ΔSFC1 need no guess.
//! A basis from a run carries its own uncertainty: the prediction is the
//! largest bound over α at its estimate and at the ends of its 95%
//! interval, and over |ΔSFC2| at its estimate and at its interval's end
//! nearest zero (a smaller exponential identifies α less well).
//! Fisher information only grows with more revolutions, so every predicted
//! σ falls with the duration, and the shortest duration that meets a target
//! is the first of a grid of durations 0.1% apart that does.

use crate::terms::Term;
use crate::uncertainty::MAX_TIME_CONSTANT_SPREAD;
use crate::units::{ARCSEC_PER_RAD, ARCSEC_PER_REV};
use serde::Serialize;

/// Durations of the page's figure (h): 64 from half an hour to two days,
/// evenly on a log axis.
pub fn figure_durations_h() -> Vec<f64> {
    let (lo, hi) = PLAN_RANGE_H;
    (0..64)
        .map(|k| lo * (hi / lo).powf(k as f64 / 63.0))
        .collect()
}

/// Durations of the plan's table (h), from half an hour to two days.
pub const PLAN_DURATIONS_H: [f64; 12] = [
    0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 36.0, 48.0,
];

/// The shortest and longest duration a plan considers (h).
pub const PLAN_RANGE_H: (f64, f64) = (0.5, 48.0);

/// The largest relative standard deviation of α at which the bound is taken
/// to describe the estimate: beyond it α̂ is far from its asymptotic normal
/// form, b2 and the exponential trade off, and the spread of ΔSFC1 and
/// ΔSFC2 over simulated runs exceeds the bound (1.5× and 2.4× at 36%, 1.03–1.11×
/// at 17%: tests/plan.rs).
pub const BOUND_HOLDS_ALPHA_RELATIVE_SD: f64 = 0.2;

/// Two-sided 95% point of the standard normal.
const Z95: f64 = 1.959_963_984_540_054;

/// What a plan is computed from: the noise model, the turntable's period,
/// the exponential term and θ, checked once ([`PlanBasis::new`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanBasis {
    /// Where the values come from: `"given"` or the basis run's file name.
    pub source: String,
    /// Revolution period (s): 360°/rate.
    pub period_s: f64,
    /// White angle noise per trigger σ_φ (arcsec), the counter's
    /// quantisation included.
    pub white_angle_noise_arcsec: f64,
    /// Angle random walk (deg/√h); q = (60·ARW)² arcsec²/s.
    pub arw_deg_per_sqrt_h: f64,
    /// α (1/s).
    pub alpha_per_s: f64,
    /// ΔSFC2 (ppm).
    pub dsfc2_ppm: f64,
    /// Installation angle θ (deg), for dθ/dt.
    pub theta_deg: f64,
    /// 95% interval of α of a basis run (1/s); the prediction is the
    /// largest bound over its ends and the estimate.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha_ci95_per_s: Option<[f64; 2]>,
    /// 95% interval of ΔSFC2 of a basis run (ppm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dsfc2_ci95_ppm: Option<[f64; 2]>,
    /// The basis run's duration (h), marked on the page's figure.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub run_duration_h: Option<f64>,
}

/// The values a basis is made of, unchecked.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanInputs {
    pub source: String,
    pub rate_deg_s: f64,
    pub white_angle_noise_arcsec: f64,
    pub arw_deg_per_sqrt_h: f64,
    pub alpha_per_s: f64,
    pub dsfc2_ppm: f64,
    pub theta_deg: f64,
    pub alpha_ci95_per_s: Option<[f64; 2]>,
    pub dsfc2_ci95_ppm: Option<[f64; 2]>,
    pub run_duration_h: Option<f64>,
}

impl PlanInputs {
    /// The paper-like gyro: 243.2 deg/s (1.479 s a revolution), 0.4″ white
    /// angle noise, 0.002 deg/√h, 1/α = 2083 s, ΔSFC2 = −0.0835 ppm, θ = 1°.
    pub fn paper_like() -> PlanInputs {
        PlanInputs {
            source: "given".to_string(),
            rate_deg_s: 360.0 * 19615.0 / 29018.0,
            white_angle_noise_arcsec: 0.4,
            arw_deg_per_sqrt_h: 0.002,
            alpha_per_s: 4.8e-4,
            dsfc2_ppm: -4.8e-4 * 152.324 / (ARCSEC_PER_REV * 19615.0 / 29018.0) * 1e6,
            theta_deg: 1.0,
            alpha_ci95_per_s: None,
            dsfc2_ci95_ppm: None,
            run_duration_h: None,
        }
    }
}

/// A plan input that cannot be used: which, and its value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanProblem {
    pub input: PlanInput,
    pub value: f64,
}

/// The inputs of a plan, for [`PlanProblem`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanInput {
    Rate,
    WhiteAngleNoise,
    AngleRandomWalk,
    Alpha,
    Dsfc2,
    Theta,
}

impl PlanInput {
    /// The command line's option for this input.
    pub fn option(self) -> &'static str {
        match self {
            PlanInput::Rate => "--rate-deg-s",
            PlanInput::WhiteAngleNoise => "--white-angle-arcsec",
            PlanInput::AngleRandomWalk => "--arw-deg-per-sqrt-h",
            PlanInput::Alpha => "--alpha-per-s",
            PlanInput::Dsfc2 => "--dsfc2-ppm",
            PlanInput::Theta => "--theta-deg",
        }
    }

    fn expected(self) -> &'static str {
        match self {
            PlanInput::Rate => {
                "the turntable rate in deg/s, from 1 to 36 000 (the period is 360°/rate)"
            }
            PlanInput::WhiteAngleNoise => {
                "the white angle noise per revolution in arcsec, above 0 (e.g. 0.4)"
            }
            PlanInput::AngleRandomWalk => "the angle random walk in deg/√h, 0 or more (e.g. 0.002)",
            PlanInput::Alpha => "α in 1/s, above 0 (1/α is the thermal delay time, e.g. 0.00048)",
            PlanInput::Dsfc2 => {
                "ΔSFC2 in ppm, not zero (without an exponential there is no α to plan for)"
            }
            PlanInput::Theta => {
                "the installation angle θ in degrees, from 0.01 to 90 (either sign)"
            }
        }
    }
}

impl std::fmt::Display for PlanProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} {}: expected {}",
            self.input.option(),
            crate::format::sig(self.value, 6),
            self.input.expected()
        )
    }
}

impl std::error::Error for PlanProblem {}

impl PlanBasis {
    /// Checks the inputs once; every later step may rely on them.
    pub fn new(inputs: PlanInputs) -> std::result::Result<PlanBasis, PlanProblem> {
        let check = |ok: bool, input: PlanInput, value: f64| {
            if ok {
                Ok(())
            } else {
                Err(PlanProblem { input, value })
            }
        };
        let r = inputs.rate_deg_s;
        check(
            r.is_finite() && (1.0..=36_000.0).contains(&r.abs()),
            PlanInput::Rate,
            r,
        )?;
        let w = inputs.white_angle_noise_arcsec;
        check(
            w.is_finite() && w > 1e-6 && w < 1e6,
            PlanInput::WhiteAngleNoise,
            w,
        )?;
        let q = inputs.arw_deg_per_sqrt_h;
        check(
            q.is_finite() && (0.0..1e3).contains(&q),
            PlanInput::AngleRandomWalk,
            q,
        )?;
        let a = inputs.alpha_per_s;
        check(a.is_finite() && a > 1e-9 && a < 1e3, PlanInput::Alpha, a)?;
        let d = inputs.dsfc2_ppm;
        check(
            d.is_finite() && d != 0.0 && d.abs() < 1e6,
            PlanInput::Dsfc2,
            d,
        )?;
        let t = inputs.theta_deg;
        check(crate::settings::check_theta(t).is_ok(), PlanInput::Theta, t)?;
        Ok(PlanBasis {
            source: inputs.source,
            period_s: 360.0 / r.abs(),
            white_angle_noise_arcsec: w,
            arw_deg_per_sqrt_h: q,
            alpha_per_s: a,
            dsfc2_ppm: d,
            theta_deg: t,
            alpha_ci95_per_s: inputs
                .alpha_ci95_per_s
                .filter(|c| c.iter().all(|v| v.is_finite() && *v > 0.0)),
            dsfc2_ci95_ppm: inputs
                .dsfc2_ci95_ppm
                .filter(|c| c.iter().all(|v| v.is_finite())),
            run_duration_h: inputs.run_duration_h.filter(|h| h.is_finite() && *h > 0.0),
        })
    }

    /// Ω_r (arcsec/s).
    fn rotation_rate_arcsec_s(&self) -> f64 {
        ARCSEC_PER_REV / self.period_s
    }

    /// q (arcsec²/s).
    fn random_walk_arcsec2_per_s(&self) -> f64 {
        (self.arw_deg_per_sqrt_h * 60.0).powi(2)
    }

    /// The (α, ΔSFC2) points the prediction takes the largest bound over.
    fn corners(&self) -> Vec<(f64, f64)> {
        let mut alphas = vec![self.alpha_per_s];
        alphas.extend(self.alpha_ci95_per_s.into_iter().flatten());
        let mut amplitudes = vec![self.dsfc2_ppm];
        if let Some([lo, hi]) = self.dsfc2_ci95_ppm {
            let nearest_zero = if lo > 0.0 {
                lo
            } else if hi < 0.0 {
                hi
            } else {
                // The interval holds zero: α is not identifiable at any
                // duration by this basis; the estimate's own bound is the
                // nearest a finite prediction can be.
                self.dsfc2_ppm
            };
            amplitudes.push(nearest_zero);
        }
        alphas
            .iter()
            .flat_map(|&a| amplitudes.iter().map(move |&d| (a, d)))
            .collect()
    }
}

/// The predicted standard deviations of the six terms for one duration, in
/// [`Term::ALL`]'s order, and whether α is identifiable there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    pub sd: [f64; 6],
    pub alpha_identifiable: bool,
    /// σ(α)/α at most [`BOUND_HOLDS_ALPHA_RELATIVE_SD`]: the estimate's
    /// spread is the bound's.
    pub bound_holds: bool,
}

/// The bound of the six terms at one (α, ΔSFC2), for a run ending at each
/// of `checkpoints` (revolutions, ascending): one pass over the longest run.
///
/// The increments d_i = Θ_i − Θ_{i−1} of a run sampled at t_i = i·T have
/// the tridiagonal covariance of the noise model (2σ_φ² + qT on the
/// diagonal, −σ_φ² beside it). Its LDLᵀ factor is built row by row, and the
/// leading block of a banded Cholesky factor is the factor of the leading
/// block, so the whitened Jacobian rows of the first n increments are the
/// first n rows of the longest run's: they are folded into a 4×4 triangle R
/// by Givens rotations (never JᵀJ), and at each checkpoint the bound is
/// (RᵀR)⁻¹, each term's variance |R⁻ᵀg|² for its gradient g. Time is
/// scaled by the longest run (u = t/t_max; c1 = b1·t_max, c2 = b2·t_max²,
/// a = α·t_max) so the four columns are of one size.
#[cfg(test)]
fn bounds_along(
    basis: &PlanBasis,
    alpha: f64,
    dsfc2_ppm: f64,
    checkpoints: &[usize],
) -> Vec<[f64; 6]> {
    let Some(&n_max) = checkpoints.last() else {
        return Vec::new();
    };
    let mut stream = BoundStream::new(basis, alpha, dsfc2_ppm, n_max);
    checkpoints.iter().map(|&n| stream.bounds_at(n)).collect()
}

/// [`bounds_along`] one checkpoint at a time: the whitened rows of one
/// (α, ΔSFC2) folded into R up to the revolution asked for, so that a
/// search may stop at the first duration it needs.
struct BoundStream<'b> {
    basis: &'b PlanBasis,
    alpha: f64,
    b3: f64,
    /// Time of the longest run (s), which scales u = t/t_max.
    t_max: f64,
    du: f64,
    a: f64,
    step: f64,
    diagonal: f64,
    off_diagonal: f64,
    r: [[f64; 4]; 4],
    pivot: f64,
    z_prev: [f64; 4],
    u_prev: f64,
    e_prev: f64,
    /// Revolutions folded so far.
    folded: usize,
}

impl<'b> BoundStream<'b> {
    fn new(basis: &'b PlanBasis, alpha: f64, dsfc2_ppm: f64, n_max: usize) -> Self {
        let period = basis.period_s;
        let t_max = n_max as f64 * period;
        let sigma2 = basis.white_angle_noise_arcsec.powi(2);
        let du = period / t_max;
        let a = alpha * t_max;
        let diagonal = 2.0 * sigma2 + basis.random_walk_arcsec2_per_s() * period;
        BoundStream {
            basis,
            alpha,
            b3: -dsfc2_ppm * basis.rotation_rate_arcsec_s() / (alpha * 1e6),
            t_max,
            du,
            a,
            step: (-a * du).exp(),
            diagonal,
            off_diagonal: -sigma2,
            r: [[0.0; 4]; 4],
            pivot: diagonal,
            z_prev: [0.0; 4],
            u_prev: 0.0,
            e_prev: 1.0,
            folded: 0,
        }
    }

    /// The six terms' bounds of a run of `n` revolutions (at least those
    /// folded so far).
    fn bounds_at(&mut self, n: usize) -> [f64; 6] {
        while self.folded < n {
            self.fold_next();
        }
        term_bounds(&self.r, self.basis, self.alpha, self.b3, self.t_max)
    }

    fn fold_next(&mut self) {
        let i = self.folded + 1;
        let u = i as f64 * self.du;
        // e^(−a·u) by its recurrence, made exact again every 1024 steps.
        let e = if i.is_multiple_of(1024) {
            (-self.a * u).exp()
        } else {
            self.e_prev * self.step
        };
        let x = [
            self.du,
            u * u - self.u_prev * self.u_prev,
            e - self.e_prev,
            -self.b3 * (u * e - self.u_prev * self.e_prev),
        ];
        let mut z = x;
        if i > 1 {
            let l = self.off_diagonal / self.pivot;
            self.pivot = self.diagonal - l * self.off_diagonal;
            for (zk, previous) in z.iter_mut().zip(&self.z_prev) {
                *zk -= l * previous;
            }
        }
        self.z_prev = z;
        let w = 1.0 / self.pivot.sqrt();
        givens_fold(&mut self.r, z.map(|v| v * w));
        (self.u_prev, self.e_prev) = (u, e);
        self.folded = i;
    }
}

/// Folds one row into the upper triangle `r` (Givens rotations).
fn givens_fold(r: &mut [[f64; 4]; 4], mut row: [f64; 4]) {
    for k in 0..4 {
        let (a, b) = (r[k][k], row[k]);
        if b == 0.0 {
            continue;
        }
        let h = a.hypot(b);
        let (c, s) = (a / h, b / h);
        for j in k..4 {
            let (rk, xj) = (r[k][j], row[j]);
            r[k][j] = c * rk + s * xj;
            row[j] = -s * rk + c * xj;
        }
    }
}

/// √(gᵀ(RᵀR)⁻¹g) = |R⁻ᵀg| by forward substitution; ∞ for a singular R.
fn bound_sd(r: &[[f64; 4]; 4], g: [f64; 4]) -> f64 {
    let mut v = [0.0f64; 4];
    for i in 0..4 {
        let mut s = g[i];
        for k in 0..i {
            s -= r[k][i] * v[k];
        }
        if r[i][i] == 0.0 {
            return if s == 0.0 { 0.0 } else { f64::INFINITY };
        }
        v[i] = s / r[i][i];
    }
    let sd = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if sd.is_finite() {
        sd
    } else {
        f64::INFINITY
    }
}

/// The six terms' bounds from R of the scaled parameters (c1, c2, b3, a).
fn term_bounds(r: &[[f64; 4]; 4], basis: &PlanBasis, alpha: f64, b3: f64, t_max: f64) -> [f64; 6] {
    let omega = basis.rotation_rate_arcsec_s();
    let alpha_sd = bound_sd(r, [0.0, 0.0, 0.0, 1.0 / t_max]);
    let dsfc1 = bound_sd(
        r,
        [0.0, 2.0 * 3600.0 * 1e6 / (t_max * t_max * omega), 0.0, 0.0],
    );
    let sin_theta = basis.theta_deg.to_radians().sin().abs();
    let mut out = [0.0; 6];
    for (k, term) in Term::ALL.iter().enumerate() {
        out[k] = match term {
            Term::Alpha => alpha_sd,
            Term::ThermalDelay => alpha_sd / (alpha * alpha),
            Term::Dsfc0 => bound_sd(r, [1e6 / (t_max * omega), 0.0, 0.0, 0.0]),
            Term::Dsfc1 => dsfc1,
            Term::Dsfc2 => bound_sd(
                r,
                [0.0, 0.0, -alpha * 1e6 / omega, -b3 * 1e6 / (t_max * omega)],
            ),
            Term::Dtheta => dsfc1 * 1e-6 / sin_theta * ARCSEC_PER_RAD,
        };
    }
    out
}

/// Revolutions of a run of `duration_h` (at least 10, as a run must have).
fn revolutions_of(basis: &PlanBasis, duration_h: f64) -> usize {
    ((duration_h * 3600.0 / basis.period_s).floor() as usize).clamp(10, 50_000_000)
}

/// Whether α is identifiable with standard deviation `alpha_sd` at
/// `revolutions`, by the rule the ML verdict uses (1/α at least three
/// revolutions and within the run, its 95% interval spanning at most a
/// factor [`MAX_TIME_CONSTANT_SPREAD`]).
fn identifiable(basis: &PlanBasis, revolutions: usize, alpha: f64, alpha_sd: f64) -> bool {
    let tau = 1.0 / alpha;
    let duration_s = revolutions as f64 * basis.period_s;
    let lower = alpha - Z95 * alpha_sd;
    tau >= 3.0 * basis.period_s
        && tau <= duration_s
        && lower > 0.0
        && (alpha + Z95 * alpha_sd) <= MAX_TIME_CONSTANT_SPREAD * lower
}

/// The predictions at `revolutions` (ascending, unique): each σ the
/// largest over the basis's corners, α identifiable and the bound holding
/// only where they do at every corner (whichever of them is the truth).
fn predictions_at(basis: &PlanBasis, revolutions: &[usize]) -> Vec<Prediction> {
    let Some(&n_max) = revolutions.last() else {
        return Vec::new();
    };
    let mut predictor = Predictor::new(basis, n_max);
    revolutions.iter().map(|&n| predictor.at(n)).collect()
}

/// Predictions at ascending revolutions, every corner's [`BoundStream`]
/// advanced together.
struct Predictor<'b> {
    basis: &'b PlanBasis,
    corners: Vec<BoundStream<'b>>,
}

impl<'b> Predictor<'b> {
    /// Time is scaled by a run of `n_max` revolutions, the longest asked.
    fn new(basis: &'b PlanBasis, n_max: usize) -> Self {
        let corners = basis
            .corners()
            .into_iter()
            .map(|(alpha, dsfc2)| BoundStream::new(basis, alpha, dsfc2, n_max))
            .collect();
        Predictor { basis, corners }
    }

    fn at(&mut self, n: usize) -> Prediction {
        let mut p = Prediction {
            sd: [0.0; 6],
            alpha_identifiable: true,
            bound_holds: true,
        };
        for corner in &mut self.corners {
            let b = corner.bounds_at(n);
            for (max, v) in p.sd.iter_mut().zip(b) {
                *max = max.max(v);
            }
            let (alpha, alpha_sd) = (corner.alpha, b[Term::Alpha.index()]);
            p.alpha_identifiable &= identifiable(self.basis, n, alpha, alpha_sd);
            p.bound_holds &= alpha_sd <= BOUND_HOLDS_ALPHA_RELATIVE_SD * alpha;
        }
        p
    }
}

/// The prediction for a run of `duration_h`: the largest bound over the
/// basis's corners.
pub fn predict(basis: &PlanBasis, duration_h: f64) -> Prediction {
    predictions_at(basis, &[revolutions_of(basis, duration_h)])[0]
}

/// A target: a term's standard deviation at most `sd` (in the term's unit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    pub term: Term,
    pub sd: f64,
}

impl Target {
    /// Reads `KEY=VALUE` (`dsfc1_ppm_per_h=0.001`).
    pub fn parse(text: &str) -> std::result::Result<Target, String> {
        let (key, value) = text.split_once('=').ok_or_else(|| {
            format!("'{text}': a target is KEY=VALUE, e.g. dsfc1_ppm_per_h=0.001")
        })?;
        let term = Term::from_key(key.trim()).ok_or_else(|| {
            format!(
                "'{}' is not a term; one of {}",
                key.trim(),
                Term::ALL.map(|t| t.key()).join(", ")
            )
        })?;
        let sd: f64 = value
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v > 0.0)
            .ok_or_else(|| {
                format!(
                    "'{}' for {}: a standard deviation above 0 in {}",
                    value.trim(),
                    term.key(),
                    term.unit()
                )
            })?;
        Ok(Target { term, sd })
    }

    /// Whether a prediction meets this target: its σ at most the target
    /// where the bound holds (below that duration the estimates spread
    /// wider than the bound, whichever the term).
    fn met_by(&self, p: &Prediction) -> bool {
        p.sd[self.term.index()] <= self.sd && p.alpha_identifiable && p.bound_holds
    }
}

/// A grid of durations 0.1% apart over [`PLAN_RANGE_H`], in revolutions.
fn grid_revolutions(basis: &PlanBasis) -> Vec<usize> {
    let (lo, hi) = (
        revolutions_of(basis, PLAN_RANGE_H.0),
        revolutions_of(basis, PLAN_RANGE_H.1),
    );
    let mut revolutions = Vec::new();
    let mut n = lo as f64;
    while (n.ceil() as usize) < hi {
        let k = n.ceil() as usize;
        if revolutions.last() != Some(&k) {
            revolutions.push(k);
        }
        n *= 1.001;
    }
    revolutions.push(hi);
    revolutions
}

/// Predictions on a grid of durations 0.1% apart over [`PLAN_RANGE_H`]
/// (in revolutions), for the shortest duration that meets a condition.
struct Curve {
    revolutions: Vec<usize>,
    predictions: Vec<Prediction>,
}

impl Curve {
    /// The grid, with the predictions at `extra` revolutions besides it
    /// (the table's durations), all in one pass.
    fn new(basis: &PlanBasis, extra: &[usize]) -> (Curve, Vec<Prediction>) {
        let revolutions = grid_revolutions(basis);
        let mut all: Vec<usize> = revolutions.iter().chain(extra).copied().collect();
        all.sort_unstable();
        all.dedup();
        let at = predictions_at(basis, &all);
        let find = |n: usize| at[all.partition_point(|&m| m < n)];
        let predictions = revolutions.iter().map(|&n| find(n)).collect();
        let extra = extra.iter().map(|&n| find(n)).collect();
        (
            Curve {
                revolutions,
                predictions,
            },
            extra,
        )
    }

    /// The shortest duration (h) on the grid at which `met` holds (the
    /// prediction only improves with time, so the first is the shortest).
    fn shortest_h(&self, basis: &PlanBasis, met: impl Fn(&Prediction) -> bool) -> Option<f64> {
        let k = self.predictions.iter().position(met)?;
        Some(self.revolutions[k] as f64 * basis.period_s / 3600.0)
    }
}

/// The recommended duration: the shortest that meets every target.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recommendation {
    /// `None` when a target is not met within [`PLAN_RANGE_H`].
    pub duration_h: Option<f64>,
    /// The target that needs the longest run (or is not met at all).
    pub limited_by: Option<&'static str>,
    /// The targets, by term key.
    pub targets: std::collections::BTreeMap<&'static str, f64>,
    /// Each target's own shortest duration (h), `None` where not met.
    pub duration_per_target_h: std::collections::BTreeMap<&'static str, Option<f64>>,
}

/// A plan: predicted σ of each term against the run's duration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// `rlg-sfc-plan/1`.
    pub format: &'static str,
    pub basis: PlanBasis,
    pub durations_h: Vec<f64>,
    /// Predicted σ per term key, one per duration, in the term's unit.
    pub predicted_sd: std::collections::BTreeMap<&'static str, Vec<f64>>,
    /// α identifiable at each duration.
    pub identifiable: Vec<bool>,
    /// The bound describes the estimate's spread at each duration
    /// (σ(α)/α ≤ [`BOUND_HOLDS_ALPHA_RELATIVE_SD`]); where it does not, the
    /// predicted σ is a lower limit.
    pub bound_holds: Vec<bool>,
    /// The shortest duration (h) from which α is identifiable, if any
    /// within [`PLAN_RANGE_H`].
    pub identifiable_from_h: Option<f64>,
    pub recommended: Option<Recommendation>,
}

/// Makes the plan of `basis` at `durations_h`, and the recommended
/// duration when `targets` are given.
pub fn plan(basis: PlanBasis, durations_h: &[f64], targets: &[Target]) -> Plan {
    let revolutions: Vec<usize> = durations_h
        .iter()
        .map(|&d| revolutions_of(&basis, d))
        .collect();
    let (curve, predictions) = Curve::new(&basis, &revolutions);
    let predicted_sd = Term::ALL
        .iter()
        .map(|t| {
            (
                t.key(),
                predictions.iter().map(|p| p.sd[t.index()]).collect(),
            )
        })
        .collect();
    let identifiable_from_h = curve.shortest_h(&basis, |p| p.alpha_identifiable);
    let recommended = (!targets.is_empty()).then(|| recommend(&basis, &curve, targets));
    Plan {
        format: "rlg-sfc-plan/1",
        durations_h: durations_h.to_vec(),
        predicted_sd,
        identifiable: predictions.iter().map(|p| p.alpha_identifiable).collect(),
        bound_holds: predictions.iter().map(|p| p.bound_holds).collect(),
        identifiable_from_h,
        recommended,
        basis,
    }
}

fn recommend(basis: &PlanBasis, curve: &Curve, targets: &[Target]) -> Recommendation {
    let per_target = targets
        .iter()
        .map(|t| curve.shortest_h(basis, |p| t.met_by(p)))
        .collect();
    recommendation_of(targets, per_target)
}

/// The recommended duration alone ([`Plan::recommended`] without the rest
/// of the plan), the grid walked only as far as the last target needs:
/// what a watched run asks at every update. The same numbers, bit for bit,
/// as [`plan`]'s (time scaled by the grid's longest run as there).
pub fn recommendation(basis: &PlanBasis, targets: &[Target]) -> Recommendation {
    let grid = grid_revolutions(basis);
    let mut predictor = Predictor::new(basis, grid.last().copied().unwrap_or(10));
    let mut per_target: Vec<Option<f64>> = vec![None; targets.len()];
    for &n in &grid {
        if per_target.iter().all(Option::is_some) {
            break;
        }
        let p = predictor.at(n);
        for (t, first) in targets.iter().zip(&mut per_target) {
            if first.is_none() && t.met_by(&p) {
                *first = Some(n as f64 * basis.period_s / 3600.0);
            }
        }
    }
    recommendation_of(targets, per_target)
}

/// The recommendation from each target's shortest duration (h), `None`
/// where it is not met within [`PLAN_RANGE_H`].
fn recommendation_of(targets: &[Target], shortest_h: Vec<Option<f64>>) -> Recommendation {
    let per_target: Vec<(Target, Option<f64>)> = targets.iter().copied().zip(shortest_h).collect();
    let unmet = per_target.iter().find(|(_, d)| d.is_none());
    let longest = per_target
        .iter()
        .filter_map(|(t, d)| d.map(|d| (t, d)))
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let (duration_h, limited_by) = match (unmet, longest) {
        (Some((t, _)), _) => (None, Some(t.term.key())),
        (None, Some((t, d))) => (Some(d), Some(t.term.key())),
        (None, None) => (None, None),
    };
    Recommendation {
        duration_h,
        limited_by,
        targets: targets.iter().map(|t| (t.term.key(), t.sd)).collect(),
        duration_per_target_h: per_target.iter().map(|(t, d)| (t.term.key(), *d)).collect(),
    }
}

impl Plan {
    /// The plan as JSON (`rlg-sfc-plan/1`); infinite σ as `null`.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self)
            .unwrap_or_else(|e| format!("{{\"format\": \"rlg-sfc-plan/1\", \"error\": \"{e}\"}}"))
    }
}

/// Why a run cannot be a plan's basis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BasisRefusal {
    /// No maximum-likelihood estimate (too long for one, or its fit failed).
    NoMlEstimate,
    /// The maximum-likelihood information matrix is singular.
    NoUncertainty,
    /// The run does not identify α.
    AlphaNotIdentifiable,
}

impl std::fmt::Display for BasisRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BasisRefusal::NoMlEstimate => "the run has no maximum-likelihood estimate (too long for one, or its fit failed)",
            BasisRefusal::NoUncertainty => "the run's maximum-likelihood fit has no uncertainty (a singular information matrix)",
            BasisRefusal::AlphaNotIdentifiable => "the run does not identify α, so it cannot tell how long its exponential takes; give --alpha-per-s and --dsfc2-ppm instead",
        })
    }
}

/// The basis of a plan from an analysed run: its maximum-likelihood noise
/// (restricted likelihood), α and ΔSFC2 with their 95% intervals, its rate
/// and θ.
pub fn basis_of_run(
    a: &crate::analysis::RunAnalysis,
) -> std::result::Result<PlanInputs, BasisRefusal> {
    let ml = a.ml.as_ref().ok_or(BasisRefusal::NoMlEstimate)?;
    basis_of_estimate(&a.name, ml, a.revolutions(), a.duration_s(), a.theta_deg)
}

/// The basis of a maximum-likelihood estimate of a run of `revolutions`
/// lasting `duration_s` (what [`basis_of_run`] takes from an analysis).
pub fn basis_of_estimate(
    source: &str,
    ml: &crate::uncertainty::MlEstimate,
    revolutions: usize,
    duration_s: f64,
    theta_deg: f64,
) -> std::result::Result<PlanInputs, BasisRefusal> {
    let u = ml.uncertainty.as_ref().ok_or(BasisRefusal::NoUncertainty)?;
    if !ml.verdicts.alpha_identifiable {
        return Err(BasisRefusal::AlphaNotIdentifiable);
    }
    Ok(PlanInputs {
        source: source.to_string(),
        rate_deg_s: 360.0 * revolutions as f64 / duration_s,
        white_angle_noise_arcsec: ml.fit.sigma_phi_reml_arcsec,
        arw_deg_per_sqrt_h: ml.fit.q_reml_arcsec2_per_s.max(0.0).sqrt() / 60.0,
        alpha_per_s: ml.terms.alpha_per_s,
        dsfc2_ppm: ml.terms.dsfc2_ppm,
        theta_deg,
        alpha_ci95_per_s: Some(u.alpha_per_s.ci95),
        dsfc2_ci95_ppm: Some(u.dsfc2_ppm.ci95),
        run_duration_h: Some(duration_s / 3600.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_basis() -> PlanBasis {
        PlanBasis::new(PlanInputs::paper_like()).unwrap()
    }

    /// The bound accumulated along the run against the analysis's own
    /// (`ml::cramer_rao_bound`, a QR of the whole run's whitened Jacobian
    /// in its own scaling) on runs of 2, 8 and 30 h.
    #[test]
    fn the_streamed_bound_is_the_analysis_bound() {
        use crate::ml::{cramer_rao_bound, MlParameters};
        let b = paper_basis();
        for hours in [2.0, 8.0, 30.0] {
            let n = revolutions_of(&b, hours);
            let time_s: Vec<f64> = (1..=n).map(|i| i as f64 * b.period_s).collect();
            let period_s = vec![b.period_s; n];
            let omega = b.rotation_rate_arcsec_s();
            let b3 = -b.dsfc2_ppm * omega / (b.alpha_per_s * 1e6);
            let truth = MlParameters {
                b1_arcsec_per_s: 0.0,
                b2_arcsec_per_s2: 0.0,
                b3_arcsec: b3,
                alpha_per_s: b.alpha_per_s,
            };
            let c = cramer_rao_bound(
                &time_s,
                &period_s,
                &truth,
                b.white_angle_noise_arcsec,
                b.random_walk_arcsec2_per_s(),
            )
            .unwrap();
            let ours = bounds_along(&b, b.alpha_per_s, b.dsfc2_ppm, &[n])[0];
            let close = |x: f64, y: f64| (x / y - 1.0).abs() < 1e-6;
            assert!(
                close(ours[Term::Alpha.index()], c[3][3].sqrt()),
                "{hours} h: α {} vs {}",
                ours[0],
                c[3][3].sqrt()
            );
            let dsfc1 = c[1][1].sqrt() * 2.0 * 3600.0 * 1e6 / omega;
            assert!(
                close(ours[Term::Dsfc1.index()], dsfc1),
                "{hours} h: ΔSFC1 {} vs {dsfc1}",
                ours[Term::Dsfc1.index()]
            );
            let dsfc0 = c[0][0].sqrt() * 1e6 / omega;
            assert!(
                close(ours[Term::Dsfc0.index()], dsfc0),
                "{hours} h: ΔSFC0 {} vs {dsfc0}",
                ours[Term::Dsfc0.index()]
            );
        }
    }

    #[test]
    fn predicted_sd_falls_with_duration() {
        let b = paper_basis();
        let p = plan(b, &PLAN_DURATIONS_H, &[]);
        for key in Term::ALL.map(|t| t.key()) {
            let v = &p.predicted_sd[key];
            for w in v.windows(2) {
                assert!(w[1] <= w[0] * (1.0 + 1e-9), "{key}: {v:?}");
            }
        }
    }

    /// White noise only (q = 0) on a run of n revolutions at period T: the
    /// bound of ΔSFC0 with the other terms known is σ_φ/(Ω_r·√(Σ t_i²))…
    /// not separable; instead check dθ's relation to ΔSFC1 exactly and 1/α's
    /// to α: sd(1/α) = sd(α)/α², sd(dθ) = sd(ΔSFC1)·10⁻⁶·206 265/sin θ.
    #[test]
    fn derived_terms_follow_the_delta_method() {
        let b = paper_basis();
        let p = predict(&b, 8.0);
        let a = b.alpha_per_s;
        assert!(
            (p.sd[Term::ThermalDelay.index()] - p.sd[Term::Alpha.index()] / (a * a)).abs()
                <= 1e-12 * p.sd[Term::ThermalDelay.index()]
        );
        let expected =
            p.sd[Term::Dsfc1.index()] * 1e-6 / 1f64.to_radians().sin() * 206_264.806_247_096_36;
        assert!((p.sd[Term::Dtheta.index()] - expected).abs() <= 1e-9 * expected);
    }

    #[test]
    fn alpha_is_not_identifiable_on_a_run_shorter_than_its_time_constant() {
        let b = paper_basis();
        // 1/α = 2083 s: a half-hour run (1800 s) is shorter.
        assert!(!predict(&b, 0.5).alpha_identifiable);
        assert!(predict(&b, 8.0).alpha_identifiable);
        let from = plan(b, &PLAN_DURATIONS_H, &[]).identifiable_from_h.unwrap();
        assert!(from > 2083.0 / 3600.0, "{from}");
    }

    #[test]
    fn the_recommended_duration_is_the_shortest_that_meets_every_target() {
        let b = paper_basis();
        let at8 = predict(&b, 8.0);
        let target = Target {
            term: Term::Dsfc1,
            sd: at8.sd[Term::Dsfc1.index()],
        };
        let loose = Target {
            term: Term::Dsfc0,
            sd: predict(&b, 2.0).sd[Term::Dsfc0.index()],
        };
        let p = plan(b.clone(), &PLAN_DURATIONS_H, &[target, loose]);
        let r = p.recommended.unwrap();
        let d = r.duration_h.unwrap();
        assert!((d - 8.0).abs() < 0.02, "{d}");
        assert_eq!(r.limited_by, Some("dsfc1_ppm_per_h"));
        // A target no run of 48 h meets.
        let tiny = Target {
            term: Term::Dsfc1,
            sd: 1e-12,
        };
        let r = plan(b, &PLAN_DURATIONS_H, &[tiny]).recommended.unwrap();
        assert_eq!(r.duration_h, None);
        assert_eq!(r.limited_by, Some("dsfc1_ppm_per_h"));
    }

    #[test]
    fn the_recommendation_alone_is_the_plans_bit_for_bit() {
        // A basis with intervals: several corners advanced together.
        let mut inputs = PlanInputs::paper_like();
        inputs.alpha_ci95_per_s = Some([3.0e-4, 7.0e-4]);
        inputs.dsfc2_ci95_ppm = Some([-0.12, -0.05]);
        let b = PlanBasis::new(inputs).unwrap();
        let at = |h: f64, term: Term| Target {
            term,
            sd: predict(&b, h).sd[term.index()],
        };
        let sets = [
            vec![at(3.0, Term::Dsfc1)],
            vec![at(5.0, Term::Alpha), at(2.0, Term::Dsfc0)],
            vec![at(30.0, Term::Dsfc2), at(1.0, Term::Dtheta)],
            vec![Target {
                term: Term::Dsfc1,
                sd: 1e-12,
            }],
        ];
        for targets in sets {
            let whole = plan(b.clone(), &PLAN_DURATIONS_H, &targets)
                .recommended
                .unwrap();
            assert_eq!(recommendation(&b, &targets), whole, "{targets:?}");
        }
    }

    #[test]
    fn a_basis_with_uncertainty_predicts_no_less() {
        let plain = paper_basis();
        let mut inputs = PlanInputs::paper_like();
        inputs.alpha_ci95_per_s = Some([3.0e-4, 7.0e-4]);
        inputs.dsfc2_ci95_ppm = Some([-0.12, -0.05]);
        let wide = PlanBasis::new(inputs).unwrap();
        let (p, w) = (predict(&plain, 6.0), predict(&wide, 6.0));
        for k in 0..6 {
            assert!(w.sd[k] >= p.sd[k], "{k}: {} < {}", w.sd[k], p.sd[k]);
        }
        assert!(w.sd[Term::Alpha.index()] > 1.05 * p.sd[Term::Alpha.index()]);
    }

    #[test]
    fn bad_inputs_are_refused_at_their_name() {
        type Edit = fn(&mut PlanInputs);
        let cases: [(Edit, PlanInput); 6] = [
            (|i| i.rate_deg_s = 0.0, PlanInput::Rate),
            (
                |i| i.white_angle_noise_arcsec = f64::NAN,
                PlanInput::WhiteAngleNoise,
            ),
            (|i| i.arw_deg_per_sqrt_h = -1.0, PlanInput::AngleRandomWalk),
            (|i| i.alpha_per_s = 0.0, PlanInput::Alpha),
            (|i| i.dsfc2_ppm = 0.0, PlanInput::Dsfc2),
            (|i| i.theta_deg = 180.0, PlanInput::Theta),
        ];
        for (edit, input) in cases {
            let mut inputs = PlanInputs::paper_like();
            edit(&mut inputs);
            let e = PlanBasis::new(inputs).unwrap_err();
            assert_eq!(e.input, input, "{e}");
            assert!(e.to_string().starts_with(input.option()), "{e}");
        }
    }

    #[test]
    fn targets_parse_with_their_key_and_unit() {
        let t = Target::parse("dsfc1_ppm_per_h=0.001").unwrap();
        assert_eq!((t.term, t.sd), (Term::Dsfc1, 0.001));
        assert!(Target::parse("dsfc9=1").unwrap_err().contains("not a term"));
        assert!(Target::parse("alpha_per_s=-1")
            .unwrap_err()
            .contains("above 0"));
        assert!(Target::parse("alpha_per_s")
            .unwrap_err()
            .contains("KEY=VALUE"));
    }
}
