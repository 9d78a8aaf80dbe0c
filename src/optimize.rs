//! One-dimensional minimisation by Brent's method: golden-section steps,
//! with a parabola through the last three points where its step is safe
//! (R. P. Brent, *Algorithms for Minimization without Derivatives*, 1973,
//! ch. 5). The fit's α search, the noise likelihood's ρ and the maximum
//! likelihood's profiles all use this one.

/// Where the search stops: once the bracket around the best point is
/// within `relative`·|x| + `absolute` of it on both sides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    pub relative: f64,
    pub absolute: f64,
}

impl Tolerance {
    /// A tolerance in x's own units.
    pub fn absolute(absolute: f64) -> Self {
        Tolerance {
            relative: 0.0,
            absolute,
        }
    }

    /// A tolerance relative to |x|, with a floor of 1e-12 near x = 0.
    pub fn relative(relative: f64) -> Self {
        Tolerance {
            relative,
            absolute: 1e-12,
        }
    }
}

/// The minimum of `f` on [lo, hi], starting at `x0` (clamped into the
/// range), in at most `max_iter` steps after the first evaluation.
/// Returns (x, f(x)). A NaN of `f` counts as no improvement.
pub fn brent_minimize(
    f: &mut dyn FnMut(f64) -> f64,
    lo: f64,
    hi: f64,
    x0: f64,
    tol: Tolerance,
    max_iter: usize,
) -> (f64, f64) {
    const GOLD: f64 = 0.381_966_011_250_105_1;
    let (mut a, mut b) = (lo.min(hi), lo.max(hi));
    let mut x = x0.clamp(a, b);
    let (mut w, mut v) = (x, x);
    let mut fx = f(x);
    let (mut fw, mut fv) = (fx, fx);
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..max_iter {
        let m = 0.5 * (a + b);
        let tol1 = tol.relative * x.abs() + tol.absolute;
        let tol2 = 2.0 * tol1;
        if (x - m).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            let r = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            if p.abs() < (0.5 * q * e).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = if x < m { tol1 } else { -tol1 };
                }
                golden = false;
            }
        }
        if golden {
            e = if x < m { b - x } else { a - x };
            d = GOLD * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let fu = f(u);
        if fu <= fx {
            if u < x {
                b = x
            } else {
                a = x
            }
            v = w;
            fv = fw;
            w = x;
            fw = fx;
            x = u;
            fx = fu;
        } else {
            if u < x {
                a = u
            } else {
                b = u
            }
            if fu <= fw || w == x {
                v = w;
                fv = fw;
                w = u;
                fw = fu;
            } else if fu <= fv || v == x || v == w {
                v = u;
                fv = fu;
            }
        }
    }
    (x, fx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_minimum_of_a_smooth_function_to_its_tolerance() {
        // (x − 2)² + cosh(x − 2) − 1: minimum 0 at 2, not a parabola.
        let mut f = |x: f64| (x - 2.0).powi(2) + (x - 2.0).cosh() - 1.0;
        let (x, fx) = brent_minimize(&mut f, -3.0, 10.0, 0.0, Tolerance::absolute(1e-9), 100);
        assert!((x - 2.0).abs() < 1e-8, "x = {x}");
        assert!(fx < 1e-15, "f = {fx}");
        let (x, _) = brent_minimize(&mut f, 10.0, -3.0, 99.0, Tolerance::relative(1e-10), 100);
        assert!(
            (x - 2.0).abs() < 1e-8,
            "reversed bounds, start outside: x = {x}"
        );
    }

    #[test]
    fn a_minimum_at_an_end_is_approached() {
        let mut f = |x: f64| x;
        let (x, _) = brent_minimize(&mut f, 1.0, 5.0, 3.0, Tolerance::absolute(1e-6), 200);
        assert!((x - 1.0).abs() < 1e-5, "x = {x}");
    }
}
