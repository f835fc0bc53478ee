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
use crate::estimator::Estimator;
use crate::series::DataType;
use crate::taus::TauSpec;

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

/// The Gram polynomials of `n` equally spaced points: with `u = i - (n - 1)/2`, `1`, `u` and
/// `u^2 - (n^2 - 1)/12`, orthogonal over `i = 0..n`, with sums of squares `n`, `n (n^2 - 1)/12`
/// and `n (n^2 - 1)(n^2 - 4)/180`.
#[derive(Clone, Copy)]
struct Gram {
    c: f64,
    k2: f64,
    norms: [f64; 3],
}

impl Gram {
    fn new(n: usize) -> Self {
        let nf = n as f64;
        let k2 = (nf * nf - 1.0) / 12.0;
        Gram { c: (nf - 1.0) / 2.0, k2, norms: [nf, nf * k2, nf * (nf * nf - 1.0) * (nf * nf - 4.0) / 180.0] }
    }

    #[inline(always)]
    fn at(&self, i: usize) -> [f64; 3] {
        let u = i as f64 - self.c;
        [1.0, u, u * u - self.k2]
    }
}

/// Subtracts the least-squares polynomial of degree `deg` (at most 2) in the sample index, in
/// place, by projecting on the Gram polynomials one after the other (modified Gram-Schmidt
/// order, which keeps the residual orthogonal in floating point as well).
#[cfg(test)]
fn detrend(z: &mut [f64], deg: usize) {
    let n = z.len();
    if n <= deg {
        return;
    }
    let g = Gram::new(n);
    for k in 0..=deg.min(2) {
        if g.norms[k] <= 0.0 {
            continue;
        }
        let dot: f64 = z.iter().enumerate().map(|(i, v)| v * g.at(i)[k]).sum();
        let coef = dot / g.norms[k];
        z.iter_mut().enumerate().for_each(|(i, v)| *v -= coef * g.at(i)[k]);
    }
}

/// First differences in place: `z[i] = z[i + 1] - z[i]`, one element shorter.
#[cfg(test)]
fn difference(z: &mut Vec<f64>) {
    for i in 1..z.len() {
        z[i - 1] = z[i] - z[i - 1];
    }
    z.pop();
}

/// Lag-1 autocorrelation about the mean.
#[cfg(test)]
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

/// Series shorter than this many points are kept in memory; longer ones are recomputed from the
/// record on every pass instead (a 1e8-sample record at m = 1 would be another 800 MB).
const STORE_MAX: usize = 1 << 22;

/// The series the identification works on at factor m: decimated angle points (angle input) or
/// m-sample rate sums about the record's mean (rate input); NaN marks a point touching a
/// missing sample (left out of every statistic, the rest closing ranks).
enum Reduced<'a> {
    /// Recomputed from the record at each pass.
    Stream { x: &'a [f64], m: usize, angle: bool, offset: f64 },
    Stored(Vec<f64>),
}

impl Reduced<'_> {
    fn len(&self) -> usize {
        match self {
            Reduced::Stream { x, m, angle, .. } => reduced_len(x.len(), *m, *angle),
            Reduced::Stored(v) => v.len(),
        }
    }

    /// Calls `f` with every point in order (NaN included).
    #[inline(always)]
    fn each(&self, mut f: impl FnMut(f64)) {
        match self {
            Reduced::Stored(v) => v.iter().for_each(|&z| f(z)),
            Reduced::Stream { x, m, angle, offset } => {
                if *angle {
                    x.iter().step_by(*m).for_each(|&z| f(z - offset));
                } else {
                    x.chunks_exact(*m).for_each(|b| f(b.iter().map(|v| v - offset).sum::<f64>()));
                }
            }
        }
    }
}

fn reduced_len(n: usize, m: usize, angle: bool) -> usize {
    if angle {
        (n - 1) / m + 1
    } else {
        n / m
    }
}

/// The series at factor m, from the stored series of a factor dividing m when there is one
/// (rate sums add up, angle points are decimated further), else from the record.
fn reduce<'a>(x: &'a [f64], m: usize, angle: bool, offset: f64, from: Option<(usize, &[f64])>) -> crate::Result<Reduced<'a>> {
    let len = reduced_len(x.len(), m, angle);
    if len > STORE_MAX {
        return Ok(Reduced::Stream { x, m, angle, offset });
    }
    let mut out = crate::alloc::with_capacity::<f64>(len, &|| format!("the series at factor {m} for the noise identification"))?;
    match from {
        Some((q, z)) if m % q == 0 => {
            let k = m / q;
            if angle {
                out.extend(z.iter().step_by(k).take(len).copied());
            } else {
                out.extend(z.chunks_exact(k).take(len).map(|b| b.iter().sum::<f64>()));
            }
        }
        _ => Reduced::Stream { x, m, angle, offset }.each(|v| out.push(v)),
    }
    Ok(Reduced::Stored(out))
}

/// The lag-1 method on the finite points of `z` (`n` of them): detrending (linear for rate,
/// quadratic for angle) and up to `dmax` differences, from sums gathered in two passes with no
/// copy of the series: the projections on the Gram polynomials first, then, for every
/// difference order at once, the sums behind the lag-1 autocorrelation of the residual's
/// differences (`sum w`, `sum w^2`, `sum w_i w_(i+1)`, first and last value).
fn acf_id(z: &Reduced<'_>, n: usize, angle: bool, dmax: u32) -> NoiseId {
    let deg = if angle { 2 } else { 1 };
    let g = Gram::new(n);
    let mut dots = [0.0f64; 3];
    let mut i = 0usize;
    z.each(|v| {
        if v.is_finite() {
            let p = g.at(i);
            for k in 0..=deg {
                dots[k] += v * p[k];
            }
            i += 1;
        }
    });
    let mut coef = [0.0f64; 3];
    for k in 0..=deg {
        if g.norms[k] > 0.0 {
            coef[k] = dots[k] / g.norms[k];
        }
    }
    // differences of order 0..=3 of the residual, each with its running sums
    const D: usize = 4;
    let dmax = (dmax as usize).min(D - 1);
    let mut last = [0.0f64; D]; // the latest value of each order
    let mut s1 = [0.0f64; D];
    let mut s2 = [0.0f64; D];
    let mut sp = [0.0f64; D];
    let mut first = [0.0f64; D];
    let mut count = [0usize; D];
    let mut i = 0usize;
    z.each(|v| {
        if !v.is_finite() {
            return;
        }
        let p = g.at(i);
        let mut w = v - (0..=deg).map(|k| coef[k] * p[k]).sum::<f64>();
        i += 1;
        for d in 0..=dmax {
            if count[d] > 0 {
                sp[d] += last[d] * w;
            } else {
                first[d] = w;
            }
            s1[d] += w;
            s2[d] += w * w;
            count[d] += 1;
            let prev = last[d];
            last[d] = w;
            if count[d] < 2 {
                break; // the next order starts with the next point
            }
            w -= prev;
        }
    });
    let add = if angle { 2.0 } else { 0.0 };
    let mut d = 0usize;
    loop {
        let nd = count[d] as f64;
        let r1 = if count[d] >= 2 {
            let mu = s1[d] / nd;
            let den = s2[d] - nd * mu * mu;
            let num = sp[d] - mu * (2.0 * s1[d] - first[d] - last[d]) + (nd - 1.0) * mu * mu;
            if den > 0.0 {
                num / den
            } else {
                0.0
            }
        } else {
            0.0
        };
        let rho = r1 / (1.0 + r1);
        if rho < 0.25 || d >= dmax || count[d] < 3 {
            let p = -2.0 * (rho + d as f64);
            let alpha = (-(2.0 * rho).round() - 2.0 * d as f64 + add) as i32;
            return NoiseId { alpha: alpha.clamp(-2, 2), alpha_est: p + add, method: IdMethod::Acf };
        }
        d += 1;
    }
}

/// The B1 rule on the few finite points `z`; R(n) = MVAR/AVAR at factor m from the record
/// (`data`, the block-sum engine) tells white from flicker PM.
fn b1_id(data: &[f64], rate: f64, dt: DataType, z: &[f64], angle: bool, m: usize) -> crate::Result<Option<NoiseId>> {
    // m-averages of the rate (scale is irrelevant to the ratio)
    let y: Vec<f64> = if angle { z.windows(2).map(|w| w[1] - w[0]).collect() } else { z.to_vec() };
    if y.len() < 4 {
        return Ok(None);
    }
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let var = y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    let avar = 0.5 * y.windows(2).map(|w| (w[1] - w[0]) * (w[1] - w[0])).sum::<f64>() / (n - 1.0);
    if avar <= 0.0 {
        return Ok(None);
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
            let at = |est| -> crate::Result<f64> {
                let out = crate::plan::compute_data(data, rate, dt, est, &TauSpec::Seconds(vec![m as f64 / rate]), Control::none())?;
                Ok(out.m.iter().position(|&k| k == m).map(|i| out.devs[i] * out.devs[i]).unwrap_or(f64::NAN))
            };
            let rn = at(Estimator::Mdev)? / at(Estimator::Oadev)?;
            if rn.is_finite() && rn < (r_wpm * r_fpm).sqrt() {
                2
            } else {
                1
            }
        }
    };
    Ok(Some(NoiseId { alpha, alpha_est: alpha as f64, method: IdMethod::B1 }))
}

/// Identifies the noise class at each factor of `ms` (ascending) of the record `data` sampled
/// at `rate` Hz. `dmax` is 2 for the Allan and total variances, 3 for the Hadamard variances.
/// Memory stays small whatever the record's length: the series at a factor is kept only when
/// it is short (at most [`STORE_MAX`] points) and is otherwise recomputed on each of its two
/// passes; a stored series gives the next factors that it divides. Counts one unit of `ctl`'s
/// progress per factor and stops with [`crate::CoreError::Cancelled`] once `ctl` is cancelled.
pub fn identify_data(data: &[f64], rate: f64, dt: DataType, ms: &[usize], dmax: u32, ctl: &Control) -> crate::Result<Vec<NoiseId>> {
    let angle = dt == DataType::Angle;
    let scan = crate::series::scan_mean(data)?;
    let offset = if scan.mean.is_finite() { scan.mean } else { 0.0 };
    ctl.add_total(ms.len() as u64);
    let one = |z: &Reduced<'_>, m: usize| -> crate::Result<Option<NoiseId>> {
        let finite = if scan.nan == 0 {
            z.len()
        } else {
            let mut k = 0usize;
            z.each(|v| k += v.is_finite() as usize);
            k
        };
        if finite >= 30 {
            return Ok(Some(acf_id(z, finite, angle, dmax)));
        }
        let mut few = Vec::with_capacity(finite);
        z.each(|v| {
            if v.is_finite() {
                few.push(v)
            }
        });
        b1_id(data, rate, dt, &few, angle, m)
    };
    // the long series are recomputed from the record pass by pass: in parallel, one factor per
    // thread; the short ones follow in order, each built from the last one stored
    use rayon::prelude::*;
    let long: Vec<usize> = ms.iter().copied().filter(|&m| reduced_len(data.len(), m, angle) > STORE_MAX).collect();
    let streamed: Vec<Option<NoiseId>> = long
        .par_iter()
        .map(|&m| {
            ctl.check()?;
            let r = one(&Reduced::Stream { x: data, m, angle, offset }, m)?;
            ctl.advance(1);
            Ok(r)
        })
        .collect::<crate::Result<_>>()?;
    let mut out: Vec<Option<NoiseId>> = Vec::with_capacity(ms.len());
    let mut stored: Option<(usize, Vec<f64>)> = None;
    let mut next_long = streamed.into_iter();
    for &m in ms {
        if reduced_len(data.len(), m, angle) > STORE_MAX {
            out.push(next_long.next().expect("one result per long series"));
            continue;
        }
        ctl.check()?;
        let z = reduce(data, m, angle, offset, stored.as_ref().map(|(q, v)| (*q, v.as_slice())))?;
        out.push(one(&z, m)?);
        if let Reduced::Stored(v) = z {
            stored = Some((m, v));
        }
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
    use crate::testutil::lcg_normal;

    fn ids(y: &[f64], dt: DataType, ms: &[usize]) -> Vec<i32> {
        identify_data(y, 1.0, dt, ms, 2, Control::none()).unwrap().iter().map(|n| n.alpha).collect()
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

    /// The lag-1 method as written out: copy, detrend, difference, lag-1 autocorrelation.
    fn acf_reference(mut z: Vec<f64>, angle: bool, dmax: u32) -> NoiseId {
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

    #[test]
    fn streamed_and_stored_series_match_the_written_out_method() {
        // white, random-walk and twice-integrated noise, with and without gaps, rate and
        // angle: the two-pass sums give the class and the estimate of the direct method
        let w = lcg_normal(6000, 21);
        let mut rw = w.clone();
        for i in 1..rw.len() {
            rw[i] += rw[i - 1];
        }
        let mut rrw = rw.clone();
        for i in 1..rrw.len() {
            rrw[i] += rrw[i - 1];
        }
        for base in [&w, &rw, &rrw] {
            for gaps in [false, true] {
                let mut x: Vec<f64> = base.iter().map(|v| v + 1e3).collect();
                if gaps {
                    for i in (17..x.len()).step_by(211) {
                        x[i] = f64::NAN;
                    }
                }
                let offset = 1e3;
                for angle in [false, true] {
                    for m in [1usize, 3, 8] {
                        let stream = Reduced::Stream { x: &x, m, angle, offset };
                        let mut all = Vec::new();
                        stream.each(|v| all.push(v));
                        let finite: Vec<f64> = all.iter().copied().filter(|v| v.is_finite()).collect();
                        let want = acf_reference(finite.clone(), angle, 3);
                        for z in [stream, Reduced::Stored(all.clone())] {
                            let got = acf_id(&z, finite.len(), angle, 3);
                            assert_eq!(got.alpha, want.alpha, "m={m} angle={angle} gaps={gaps}");
                            assert!((got.alpha_est - want.alpha_est).abs() < 1e-9, "{} vs {}", got.alpha_est, want.alpha_est);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_series_from_a_stored_divisor_equals_one_from_the_record() {
        let mut x = lcg_normal(10_000, 3);
        x[4321] = f64::NAN;
        for angle in [false, true] {
            let Reduced::Stored(z4) = reduce(&x, 4, angle, 0.5, None).unwrap() else { panic!("stored") };
            let Reduced::Stored(from) = reduce(&x, 12, angle, 0.5, Some((4, &z4))).unwrap() else { panic!("stored") };
            let Reduced::Stored(direct) = reduce(&x, 12, angle, 0.5, None).unwrap() else { panic!("stored") };
            assert_eq!(from.len(), direct.len());
            for (a, b) in from.iter().zip(&direct) {
                assert!(a.is_nan() && b.is_nan() || (a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} {b}");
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
