//! Power-law noise identification per averaging factor.
//!
//! The noise of a record at averaging time tau is classified by the exponent alpha of its
//! fractional-frequency (rate) spectrum `S_y(f) ~ f^alpha`: 2 white PM (white angle noise),
//! 1 flicker PM, 0 white FM (angle random walk), -1 flicker FM (bias instability),
//! -2 random-walk FM (rate random walk).
//!
//! **Lag-1 autocorrelation** (Riley and Greenhall, "Power law noise identification using the lag 1
//! autocorrelation", 18th EFTF, 2004): the series at factor m (angle decimated by m, or rates
//! averaged over m) is detrended (quadratic for angle, linear for rate), and differenced `d` times
//! until `delta = r1/(1 + r1) < 0.25` (or `d = dmax`), where `r1` is its lag-1 autocorrelation.
//! Then `p = -2 (delta + d)` estimates the spectral exponent of the input series and
//! `alpha = p + 2` for angle data, `alpha = p` for rate data; the integer class is
//! `-round(2 delta) - 2d (+2 for angle)`. It needs at least 30 points.
//!
//! **B1 ratio** (Barnes 1969; Howe, Beard, Greenhall and Riley 2000), used where the series is
//! shorter: `B1 = s^2 / AVAR` of the m-averages, compared with its expectation for each
//! `mu` (AVAR ~ tau^mu): `B1(N, mu) = N (1 - N^mu) / (2 (N-1) (1 - 2^mu))`
//! (`N ln N / (2 (N-1) ln 2)` at mu = 0); the boundaries are the geometric means of neighbouring
//! expectations. mu = -2 covers both PM noises, told apart by `R(n) = MVAR/AVAR` (white PM:
//! `1/m`; flicker PM: `3 ln(256/27) / (8 pi^2)` over `(1.038 + 3 ln(pi m)) / (4 pi^2)`, with
//! the usual `f_h = 1/(2 tau0)`).
//!
//! Where even B1 has too few points (fewer than 4 averages) the nearest identified factor's class
//! is used.

use crate::control::Control;
use crate::estimator::{Estimator, Prepared};
use crate::series::DataType;

/// How a class was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IdMethod {
    Acf,
    B1,
    Nearest,
}

impl IdMethod {
    pub fn name(self) -> &'static str {
        match self {
            IdMethod::Acf => "acf",
            IdMethod::B1 => "b1",
            IdMethod::Nearest => "nearest",
        }
    }
}

/// The noise class at one averaging factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseId {
    /// Integer class, clipped to -2..=2.
    pub alpha: i32,
    /// Unrounded estimate (for the ACF method; the class itself otherwise).
    pub alpha_est: f64,
    pub method: IdMethod,
}

/// Subtracts the least-squares polynomial of degree `deg` (at most 2) in the sample index, in
/// place and without a basis in memory: with `u = i - (n - 1)/2` the discrete orthogonal
/// (Gram) polynomials of equally spaced points are `1`, `u` and `u^2 - (n^2 - 1)/12`, with sums
/// of squares `n`, `n (n^2 - 1)/12` and `n (n^2 - 1)(n^2 - 4)/180`; the fit is the sum of the
/// projections on each.
fn detrend(z: &mut [f64], deg: usize) {
    let n = z.len();
    if n <= deg {
        return;
    }
    let nf = n as f64;
    let c = (nf - 1.0) / 2.0;
    let k2 = (nf * nf - 1.0) / 12.0;
    let basis = |k: usize, i: usize| -> f64 {
        let u = i as f64 - c;
        match k {
            0 => 1.0,
            1 => u,
            _ => u * u - k2,
        }
    };
    let norms = [nf, nf * k2, nf * (nf * nf - 1.0) * (nf * nf - 4.0) / 180.0];
    // the projections are taken one after the other from the updated residual (modified
    // Gram-Schmidt order), which keeps them orthogonal in floating point as well
    for k in 0..=deg.min(2) {
        if norms[k] <= 0.0 {
            continue;
        }
        let dot: f64 = z.iter().enumerate().map(|(i, v)| v * basis(k, i)).sum();
        let coef = dot / norms[k];
        z.iter_mut().enumerate().for_each(|(i, v)| *v -= coef * basis(k, i));
    }
}

/// First differences in place: `z[i] = z[i + 1] - z[i]`, one element shorter.
fn difference(z: &mut Vec<f64>) {
    for i in 1..z.len() {
        z[i - 1] = z[i] - z[i - 1];
    }
    z.pop();
}

/// Lag-1 autocorrelation about the mean.
fn lag1(z: &[f64]) -> f64 {
    let n = z.len() as f64;
    let mu = z.iter().sum::<f64>() / n;
    let den: f64 = z.iter().map(|v| (v - mu) * (v - mu)).sum();
    let num: f64 = z.windows(2).map(|w| (w[0] - mu) * (w[1] - mu)).sum();
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}

/// Expected B1 ratio for N averages and AVAR exponent mu.
pub fn b1_theory(n: f64, mu: i32) -> f64 {
    if mu == 0 {
        n * n.ln() / (2.0 * (n - 1.0) * std::f64::consts::LN_2)
    } else {
        let mu = mu as f64;
        n * (1.0 - n.powf(mu)) / (2.0 * (n - 1.0) * (1.0 - 2f64.powf(mu)))
    }
}

/// The series the identification works on at factor m: decimated angle points (angle input) or
/// m-sample rate sums (rate input), with the samples touching a gap left out.
fn reduced(prep: &Prepared<'_>, m: usize) -> Vec<f64> {
    let s = prep.series;
    let n = s.len();
    match s.data_type {
        DataType::Angle => (0..=(n - 1) / m)
            .filter(|&k| s.gaps.points_ok(&[k * m]))
            .map(|k| s.point(k * m).value())
            .collect(),
        DataType::Rate => (0..(n - 1) / m)
            .filter(|&k| s.gaps.span_ok(k * m, (k + 1) * m))
            .map(|k| s.point((k + 1) * m).sub(s.point(k * m)).value())
            .collect(),
    }
}

fn acf_id(mut z: Vec<f64>, angle: bool, dmax: u32) -> NoiseId {
    detrend(&mut z, if angle { 2 } else { 1 });
    let add = if angle { 2.0 } else { 0.0 };
    let mut d = 0u32;
    loop {
        let r1 = lag1(&z);
        let rho = r1 / (1.0 + r1);
        if rho < 0.25 || d >= dmax || z.len() < 3 {
            let p = -2.0 * (rho + d as f64);
            let alpha = (-(2.0 * rho).round() - 2.0 * d as f64 + add) as i32;
            return NoiseId { alpha: alpha.clamp(-2, 2), alpha_est: p + add, method: IdMethod::Acf };
        }
        difference(&mut z);
        d += 1;
    }
}

fn b1_id(prep: &Prepared<'_>, z: &[f64], angle: bool, m: usize) -> Option<NoiseId> {
    // m-averages of the rate (scale is irrelevant to the ratio)
    let y: Vec<f64> = if angle { z.windows(2).map(|w| w[1] - w[0]).collect() } else { z.to_vec() };
    if y.len() < 4 {
        return None;
    }
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let var = y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    let avar = 0.5 * y.windows(2).map(|w| (w[1] - w[0]) * (w[1] - w[0])).sum::<f64>() / (n - 1.0);
    if avar <= 0.0 {
        return None;
    }
    let b1 = var / avar;
    // mu = 1 (RW FM), 0 (flicker FM), -1 (white FM), -2 (PM)
    let mus = [1, 0, -1, -2];
    let mut mu = -2;
    for w in mus.windows(2) {
        let bound = (b1_theory(n, w[0]) * b1_theory(n, w[1])).sqrt();
        if b1 > bound {
            mu = w[0];
            break;
        }
    }
    let alpha = match mu {
        1 => -2,
        0 => -1,
        -1 => 0,
        _ => {
            // R(n) = MVAR / AVAR tells white from flicker PM
            let mf = m as f64;
            let pi2 = std::f64::consts::PI.powi(2);
            let r_wpm = 1.0 / mf;
            let r_fpm = (3.0 * (256.0f64 / 27.0).ln() / (8.0 * pi2)) / ((1.038 + 3.0 * (std::f64::consts::PI * mf).ln()) / (4.0 * pi2));
            let mvar = prep.variance(Estimator::Mdev, m, prep.sum(Estimator::Mdev, m));
            let avar = prep.variance(Estimator::Oadev, m, prep.sum(Estimator::Oadev, m));
            let rn = mvar / avar;
            if rn.is_finite() && rn < (r_wpm * r_fpm).sqrt() {
                2
            } else {
                1
            }
        }
    };
    Some(NoiseId { alpha, alpha_est: alpha as f64, method: IdMethod::B1 })
}

/// Identifies the noise class at each factor of `ms` (ascending). `dmax` is 2 for the Allan and
/// total variances, 3 for the Hadamard variances. The prefix sums the B1 rule needs (for the
/// modified variance at the longest factors) are made from `prep`'s series when `prep` has none,
/// once and only when a factor needs them.
pub fn identify(prep: &Prepared<'_>, ms: &[usize], dmax: u32) -> Vec<NoiseId> {
    identify_ctl(prep, ms, dmax, Control::none()).expect("a control nobody cancels")
}

/// [`identify`] that counts one unit of `ctl`'s progress per factor and stops with
/// [`crate::CoreError::Cancelled`] once `ctl` is cancelled (checked before every factor).
pub fn identify_ctl(prep: &Prepared<'_>, ms: &[usize], dmax: u32, ctl: &Control) -> crate::Result<Vec<NoiseId>> {
    let angle = prep.series.data_type == DataType::Angle;
    ctl.add_total(ms.len() as u64);
    let mut out: Vec<Option<NoiseId>> = Vec::with_capacity(ms.len());
    let mut with_prefix: Option<Prepared<'_>> = None;
    for &m in ms {
        ctl.check()?;
        let z = reduced(prep, m);
        out.push(if z.len() >= 30 {
            Some(acf_id(z, angle, dmax))
        } else {
            let p = if prep.prefix.is_some() { prep } else { with_prefix.get_or_insert_with(|| Prepared::new(prep.series, true)) };
            b1_id(p, &z, angle, m)
        });
        ctl.advance(1);
    }
    // fill the factors nothing could identify from the nearest identified one
    for i in 0..out.len() {
        if out[i].is_none() {
            let near = (0..out.len())
                .filter_map(|j| out[j].filter(|o| o.method != IdMethod::Nearest).map(|o| (i.abs_diff(j), o)))
                .min_by_key(|(d, _)| *d)
                .map(|(_, o)| o);
            let alpha = near.map(|o| o.alpha).unwrap_or(0);
            out[i] = Some(NoiseId { alpha, alpha_est: alpha as f64, method: IdMethod::Nearest });
        }
    }
    Ok(out.into_iter().map(|o| o.expect("filled")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::series::Series;
    use crate::testutil::lcg_normal;

    fn ids(y: &[f64], dt: DataType, ms: &[usize]) -> Vec<i32> {
        let s = Series::new(y, 1.0, dt).unwrap();
        let p = Prepared::new(&s, true);
        identify(&p, ms, 2).iter().map(|n| n.alpha).collect()
    }

    #[test]
    fn classifies_white_and_random_walk() {
        let w = lcg_normal(20_000, 5);
        assert!(ids(&w, DataType::Rate, &[1, 4, 16, 64]).iter().all(|&a| a == 0));
        // white rate seen as angle data is white PM
        assert!(ids(&w, DataType::Angle, &[1, 4, 16]).iter().all(|&a| a == 2));
        let mut rw = w.clone();
        for i in 1..rw.len() {
            rw[i] += rw[i - 1];
        }
        assert!(ids(&rw, DataType::Rate, &[1, 4, 16]).iter().all(|&a| a == -2));
    }

    #[test]
    fn detrend_leaves_a_residual_orthogonal_to_every_power_up_to_its_degree() {
        // a quadratic plus noise: the residual of the fit must be orthogonal to 1, i and i^2
        // (the normal equations), and a pure polynomial must vanish
        for &n in &[3usize, 4, 10, 1001, 40_000] {
            let noise = lcg_normal(n, 11);
            for deg in 0..=2usize {
                let mut z: Vec<f64> = (0..n).map(|i| 3.0 - 0.5 * i as f64 + 1e-3 * (i * i) as f64 + noise[i]).collect();
                detrend(&mut z, deg);
                let scale = z.iter().map(|v| v.abs()).fold(0.0, f64::max).max(1.0);
                for k in 0..=deg {
                    let c = (n as f64 - 1.0) / 2.0;
                    let dot: f64 = z.iter().enumerate().map(|(i, v)| v * ((i as f64 - c) / c.max(1.0)).powi(k as i32)).sum();
                    assert!(dot.abs() <= 1e-9 * scale * n as f64, "n={n} deg={deg} k={k}: {dot}");
                }
                let mut p: Vec<f64> = (0..n).map(|i| 2.0 + 0.25 * i as f64 - 1e-4 * ((i * i) as f64) * (deg == 2) as u8 as f64).collect();
                if deg >= 1 {
                    detrend(&mut p, deg);
                    let big = 2.0 + 0.25 * n as f64 + 1e-4 * (n * n) as f64;
                    assert!(p.iter().all(|v| v.abs() <= 1e-12 * big), "n={n} deg={deg}");
                }
            }
        }
    }

    #[test]
    fn difference_in_place() {
        let mut z = vec![1.0, 4.0, 9.0, 16.0];
        difference(&mut z);
        assert_eq!(z, vec![3.0, 5.0, 7.0]);
    }

    #[test]
    fn b1_expectations() {
        // white FM: B1 = 1; RW FM: N/2
        assert!((b1_theory(10.0, -1) - 1.0).abs() < 1e-12);
        assert!((b1_theory(10.0, 1) - 5.0).abs() < 1e-12);
    }
}
