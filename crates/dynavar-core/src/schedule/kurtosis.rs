//! The kurtosis of the windows and the `"auto"` threshold (docs/algorithms.md section 3).

use super::{rate_span, Window};
use crate::error::{CoreError, Result};
use crate::moments::{kurtosis, SlidingMoments};
use rayon::prelude::*;

/// Windows per run of [`window_kurtosis`]: each run starts from fresh sums (a stream restarts
/// its sums at the same epochs to give the same numbers).
pub const KURTOSIS_RUN: usize = 4096;

/// The kurtosis `m4/m2^2` of the rate samples of each window (`rates` and `lag` as in
/// [`kurtosis_input`]), by sliding sums over runs of [`KURTOSIS_RUN`] windows, the runs in
/// parallel. Each window must lie inside the record and hold at least two rate samples.
pub fn window_kurtosis(rates: &[f64], lag: usize, windows: &[Window]) -> Result<Vec<f64>> {
    let n = rates.len() + lag;
    if let Some(w) = windows.iter().find(|w| w.len < lag + 2 || w.start + w.len > n) {
        return Err(CoreError::invalid("window", format!("{}..{}", w.start, w.start + w.len), format!("must lie inside the record ({n} samples) and hold at least {} samples", lag + 2)));
    }
    Ok(windows
        .par_chunks(KURTOSIS_RUN)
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

/// The samples whose kurtosis drives the window rule: the rates themselves for rate data, the
/// first differences for angle data (`lag = 1`: a window of L angle points holds L - 1 of them),
/// scaled by a power of two into the safe range when their magnitude lies outside it (the
/// kurtosis is blind to the scale; its fourth moments are not: see
/// [`crate::series::normalised`]). Fails on empty, all-NaN or infinite data.
pub fn kurtosis_input(data: &[f64], dt: crate::series::DataType) -> Result<(KurtosisInput<'_>, usize)> {
    use crate::series::{normalised, scan_mean};
    use std::borrow::Cow;
    let (x, _) = normalised(data, scan_mean(data)?);
    Ok(match dt {
        crate::series::DataType::Rate => (KurtosisInput::Data(x), 0),
        crate::series::DataType::Angle => {
            // the differences, in a mapped file when they are large (crate::buf)
            let n = x.len().saturating_sub(1);
            let mut d: crate::buf::Buf<f64> = crate::buf::Buf::zeroed(n, &|| format!("the {n} first differences of the angles"))?;
            for (o, w) in d.iter_mut().zip(x.windows(2)) {
                *o = w[1] - w[0];
            }
            // differences of in-range angles may still be far smaller than the angles
            if let Ok(sc) = scan_mean(&d) {
                if let (Cow::Owned(v), _) = normalised(&d, sc) {
                    d.copy_from_slice(&v);
                }
            }
            (KurtosisInput::Buffer(d), 1)
        }
    })
}

/// The samples of [`kurtosis_input`]: the data themselves (or their scaled copy), or the
/// first differences of angle data.
pub enum KurtosisInput<'a> {
    Data(std::borrow::Cow<'a, [f64]>),
    Buffer(crate::buf::Buf<f64>),
}

impl std::ops::Deref for KurtosisInput<'_> {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        match self {
            KurtosisInput::Data(c) => c,
            KurtosisInput::Buffer(b) => b,
        }
    }
}
