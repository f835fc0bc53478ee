//! Window schedules: where each analysis window (epoch) of a dynamic estimator lies.
//!
//! An epoch e is a window of `len_e` samples from `start_e`; its centre time is
//! `(start_e + len_e / 2) tau0`.
//!
//! * **Fixed** (DAVAR, Galleani and Tavella 2009): `len = window`, `start_e = e hop`.
//! * **Kurtosis-adaptive** (K-DTVAR, Wang, Zhu and Li 2016, eq. 3):
//!   `L_{e+1} = clip(round(L_e - dL (K_e - k)), lambda1, lambda2)`, `L_0 = initial_window`,
//!   with `K_e` the kurtosis of window e; centres `c_e = floor(L_0/2) + e hop`,
//!   `start_e = c_e - floor(L_e/2)` clamped at 0; the schedule stops at the first epoch whose
//!   window would pass the end of the record.

use crate::error::{CoreError, Result};
use rayon::prelude::*;
use crate::moments::{kurtosis, SlidingMoments};

/// One analysis window, in input samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub start: usize,
    pub len: usize,
}

/// Windows and the kurtosis of each.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    pub windows: Vec<Window>,
    pub kurtosis: Vec<f64>,
}

/// The rate samples of window `w` for kurtosis: `rates` has one value per input sample for rate
/// data (`lag = 0`) and one fewer for angle data (`lag = 1`, first differences).
fn rate_span(w: Window, lag: usize) -> (usize, usize) {
    (w.start, w.start + w.len - lag)
}

/// A fixed window of `window` samples every `hop` samples over `n` input samples.
pub fn fixed(rates: &[f64], lag: usize, window: usize, hop: usize) -> Result<Schedule> {
    let windows = fixed_windows(rates.len() + lag, window, hop)?;
    let kurtosis = window_kurtosis(rates, lag, &windows)?;
    Ok(Schedule { windows, kurtosis })
}

/// The windows of [`fixed`] alone (no kurtosis): `window` samples every `hop` over `n` input
/// samples.
pub fn fixed_windows(n: usize, window: usize, hop: usize) -> Result<Vec<Window>> {
    if window < 4 {
        return Err(CoreError::invalid("window", window, "must be >= 4 samples"));
    }
    if window > n {
        return Err(CoreError::invalid("window", window, format!("must not exceed the record ({n} samples)")));
    }
    if hop == 0 {
        return Err(CoreError::invalid("hop", hop, "must be >= 1"));
    }
    let count = (n - window) / hop + 1;
    let mut windows = crate::alloc::with_capacity(count, &|| format!("{count} windows of {window} samples every {hop} (hop={hop})"))?;
    windows.extend((0..count).map(|e| Window { start: e * hop, len: window }));
    Ok(windows)
}

/// The kurtosis `m4/m2^2` of the rate samples of each window (`rates` and `lag` as in
/// [`kurtosis_input`]), by sliding sums over runs of windows, the runs in parallel (each starts
/// from fresh sums). Each window must lie inside the record and hold at least two rate samples.
pub fn window_kurtosis(rates: &[f64], lag: usize, windows: &[Window]) -> Result<Vec<f64>> {
    let n = rates.len() + lag;
    if let Some(w) = windows.iter().find(|w| w.len < lag + 2 || w.start + w.len > n) {
        return Err(CoreError::invalid("window", format!("{}..{}", w.start, w.start + w.len), format!("must lie inside the record ({n} samples) and hold at least {} samples", lag + 2)));
    }
    Ok(windows
        .par_chunks(4096)
        .flat_map_iter(|run| {
            let mut mom = SlidingMoments::new(rates);
            run.iter()
                .map(|&w| {
                    let (a, b) = rate_span(w, lag);
                    mom.kurtosis(a, b)
                })
                .collect::<Vec<f64>>()
        })
        .collect())
}

/// Parameters of the kurtosis-adaptive schedule (window sizes and hop in samples).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adaptive {
    pub min_window: usize,
    pub max_window: usize,
    /// dL: samples of window change per unit of kurtosis excess
    pub window_step: f64,
    /// k
    pub threshold: f64,
    pub initial_window: usize,
    pub hop: usize,
}

impl Adaptive {
    /// Default window step: moves the window across `[min, max]` within `min/2` samples when
    /// `K - k = 1`, i.e. `2 hop (max - min) / min` (docs/algorithms.md section 3).
    pub fn default_step(min_window: usize, max_window: usize, hop: usize) -> f64 {
        2.0 * hop as f64 * (max_window - min_window) as f64 / min_window as f64
    }

    /// Default hop: `max(1, min_window / 20)`.
    pub fn default_hop(min_window: usize) -> usize {
        (min_window / 20).max(1)
    }

    fn check(&self, n: usize) -> Result<()> {
        if self.min_window < 4 {
            return Err(CoreError::invalid("min_window", self.min_window, "must be >= 4 samples"));
        }
        if self.max_window < self.min_window {
            return Err(CoreError::invalid(
                "max_window",
                self.max_window,
                format!("must be >= min_window={}", self.min_window),
            ));
        }
        if self.max_window > n {
            return Err(CoreError::invalid("max_window", self.max_window, format!("must not exceed the record ({n} samples)")));
        }
        if self.hop == 0 {
            return Err(CoreError::invalid("hop", self.hop, "must be >= 1"));
        }
        if !self.window_step.is_finite() || self.window_step < 0.0 {
            return Err(CoreError::invalid("window_step", self.window_step, "must be a finite number >= 0"));
        }
        if !self.threshold.is_finite() {
            return Err(CoreError::invalid("threshold", self.threshold, "must be finite"));
        }
        if self.initial_window < self.min_window || self.initial_window > self.max_window {
            return Err(CoreError::invalid(
                "initial_window",
                self.initial_window,
                format!("must lie in [min_window, max_window] = [{}, {}]", self.min_window, self.max_window),
            ));
        }
        Ok(())
    }
}

/// The paper's eq. (3): the next window length from the current one and its kurtosis.
pub fn next_length(len: usize, k: f64, p: &Adaptive) -> usize {
    if !k.is_finite() {
        return len;
    }
    let l = (len as f64 - p.window_step * (k - p.threshold)).round();
    l.clamp(p.min_window as f64, p.max_window as f64) as usize
}

/// The kurtosis-adaptive schedule over `rates.len() + lag` input samples.
pub fn adaptive(rates: &[f64], lag: usize, p: &Adaptive) -> Result<Schedule> {
    let n = rates.len() + lag;
    p.check(n)?;
    let c0 = p.initial_window / 2;
    let mut len = p.initial_window;
    let mut mom = SlidingMoments::new(rates);
    // at most one window per hop: sized (and refused when too large) before the run
    let most = n / p.hop + 1;
    let what = || format!("up to {most} windows (hop={})", p.hop);
    crate::alloc::check(&what, most as u128, std::mem::size_of::<Window>() + 8)?;
    let mut windows = Vec::new();
    let mut kurt = Vec::new();
    for e in 0.. {
        let c = c0 + e * p.hop;
        let start = c.saturating_sub(len / 2);
        if start + len > n {
            break;
        }
        let w = Window { start, len };
        let (a, b) = rate_span(w, lag);
        let k = mom.kurtosis(a, b);
        windows.push(w);
        kurt.push(k);
        len = next_length(len, k, p);
    }
    Ok(Schedule { windows, kurtosis: kurt })
}

/// Gaussian theory of the kurtosis of n samples: mean `3(n-1)/(n+1)` and standard deviation
/// `sqrt(24 n (n-2)(n-3) / ((n+1)^2 (n+3)(n+5)))`.
pub fn gaussian_kurtosis(n: usize) -> (f64, f64) {
    let n = n as f64;
    let mean = 3.0 * (n - 1.0) / (n + 1.0);
    let var = 24.0 * n * (n - 2.0) * (n - 3.0) / ((n + 1.0).powi(2) * (n + 3.0) * (n + 5.0));
    (mean, var.sqrt())
}

/// The `"auto"` threshold: mean + 2 sd of the kurtosis of non-overlapping `max_window` windows of
/// the rates in `span` (default: the last third); with fewer than 4 such windows, the Gaussian
/// theory value for `n = max_window`.
pub fn auto_threshold(rates: &[f64], max_window: usize, span: Option<(usize, usize)>) -> Result<f64> {
    let n = rates.len();
    let (a, b) = span.unwrap_or((n - n / 3, n));
    if a >= b || b > n {
        return Err(CoreError::invalid("reference_span", format!("({a}, {b})"), format!("must satisfy 0 <= start < stop <= {n}")));
    }
    let ks: Vec<f64> = rates[a..b].chunks_exact(max_window.max(1)).map(kurtosis).filter(|k| k.is_finite()).collect();
    if ks.len() < 4 {
        let (m, s) = gaussian_kurtosis(max_window);
        return Ok(m + 2.0 * s);
    }
    let mean = ks.iter().sum::<f64>() / ks.len() as f64;
    let sd = (ks.iter().map(|k| (k - mean) * (k - mean)).sum::<f64>() / (ks.len() - 1) as f64).sqrt();
    Ok(mean + 2.0 * sd)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::lcg_normal;

    #[test]
    fn fixed_windows_tile_the_record() {
        let y = lcg_normal(1000, 1);
        let s = fixed(&y, 0, 100, 30).unwrap();
        assert_eq!(s.windows.first(), Some(&Window { start: 0, len: 100 }));
        let last = s.windows.last().unwrap();
        assert!(last.start + 100 <= 1000 && last.start + 30 + 100 > 1000);
        for (w, k) in s.windows.iter().zip(&s.kurtosis) {
            let want = kurtosis(&y[w.start..w.start + w.len]);
            assert!((k - want).abs() < 1e-10 * want);
        }
        assert!(fixed(&y, 0, 2000, 1).is_err());
        assert!(fixed(&y, 0, 100, 0).is_err());
    }

    #[test]
    fn rule_follows_equation_3() {
        let p = Adaptive { min_window: 50, max_window: 200, window_step: 40.0, threshold: 3.0, initial_window: 200, hop: 5 };
        assert_eq!(next_length(200, 4.0, &p), 160);
        assert_eq!(next_length(160, 2.5, &p), 180);
        assert_eq!(next_length(60, 10.0, &p), 50);
        assert_eq!(next_length(190, 1.0, &p), 200);
        assert_eq!(next_length(101, 3.0125, &p), 101); // 100.5 rounds half away from zero
    }

    #[test]
    fn adaptive_lengths_obey_the_rule_on_their_own_kurtosis() {
        let mut y = lcg_normal(6000, 3);
        for v in &mut y[1000..3000] {
            *v *= 2.0;
        }
        let p = Adaptive { min_window: 401, max_window: 801, window_step: 40.0, threshold: 3.3, initial_window: 801, hop: 20 };
        let s = adaptive(&y, 0, &p).unwrap();
        for e in 1..s.windows.len() {
            assert_eq!(s.windows[e].len, next_length(s.windows[e - 1].len, s.kurtosis[e - 1], &p));
            let w = s.windows[e];
            assert_eq!(w.start, (400 + e * 20).saturating_sub(w.len / 2));
        }
        // shrinks around the changes, full length in the calm tail
        let near = |c: usize| s.windows.iter().filter(|w| (w.start + w.len / 2).abs_diff(c) < 300).map(|w| w.len).min().unwrap();
        assert!(near(1000) < 801 && near(3000) < 801);
        assert!(s.windows.iter().rev().take(20).all(|w| w.len == 801));
    }

    #[test]
    fn auto_threshold_falls_back_to_theory() {
        let y = lcg_normal(1000, 4);
        let (m, s) = gaussian_kurtosis(801);
        assert_eq!(auto_threshold(&y, 801, None).unwrap(), m + 2.0 * s);
        let y = lcg_normal(100_000, 4);
        let k = auto_threshold(&y, 801, None).unwrap();
        assert!((k - (m + 2.0 * s)).abs() < 0.15, "{k}");
    }
}

/// The samples whose kurtosis drives the window rule: the rates themselves for rate data, the
/// first differences for angle data (`lag = 1`: a window of L angle points holds L - 1 of them),
/// scaled by a power of two into the safe range when their magnitude lies outside it (the
/// kurtosis is blind to the scale; its fourth moments are not: see
/// [`crate::series::normalised`]). Fails on empty, all-NaN or infinite data.
pub fn kurtosis_input(data: &[f64], dt: crate::series::DataType) -> Result<(std::borrow::Cow<'_, [f64]>, usize)> {
    use crate::series::{normalised, scan_mean};
    use std::borrow::Cow;
    let (x, _) = normalised(data, scan_mean(data)?);
    Ok(match dt {
        crate::series::DataType::Rate => (x, 0),
        crate::series::DataType::Angle => {
            let d: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
            // differences of in-range angles may still be far smaller than the angles
            let (dn, _) = match scan_mean(&d) {
                Ok(sc) => normalised(&d, sc),
                Err(_) => (Cow::Borrowed(&d[..]), 0),
            };
            (Cow::Owned(dn.into_owned()), 1)
        }
    })
}
