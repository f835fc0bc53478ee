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
//!
//! [`Schedule`] is the front door: [`Schedule::fixed`] and [`Schedule::kurtosis_adaptive`]
//! resolve the defaults (docs/algorithms.md section 3) and check the parameters,
//! [`Schedule::factors`] resolves the taus every window is evaluated at and
//! [`Schedule::evaluate`] runs the dynamic engine on the windows. The pieces ([`fixed`],
//! [`adaptive`], [`AdaptiveCursor`], [`auto_threshold`]) are public for the stream, which walks
//! the same rule as samples arrive.

use crate::control::Control;
use crate::dynamic::{evaluate_data, DynamicOutput};
use crate::error::{CoreError, Result};
use crate::moments::{kurtosis, SlidingMoments};
use crate::series::DataType;
use crate::{Estimator, TauSpec};
use rayon::prelude::*;

pub use crate::dynamic::Window;

/// The parameters a schedule was made with (defaults resolved).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Params {
    /// DAVAR: `window` samples every `hop`
    Fixed { window: usize, hop: usize },
    /// K-DTVAR's rule
    Adaptive(Adaptive),
    /// windows given one by one
    Custom,
}

/// The windows of a dynamic estimator over a record of `n` input samples, the kurtosis of each
/// (computed by the kurtosis-adaptive rule; `None` for a fixed schedule until asked for, see
/// [`Schedule::window_kurtosis`]) and the parameters they were made with.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    pub n: usize,
    pub windows: Vec<Window>,
    pub kurtosis: Option<Vec<f64>>,
    pub params: Params,
}

/// The default window lengths for a record of `n` samples, `(min_window, max_window)`:
/// `max_window = n / 10` (at least 64, at most n), `min_window = max_window / 4` (at least 16).
pub fn default_windows(n: usize) -> (usize, usize) {
    let hi = (n / 10).max(64).min(n);
    ((hi / 4).max(16), hi)
}

/// How the kurtosis threshold k is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Threshold {
    Value(f64),
    /// [`auto_threshold`] over a span of the rate samples (default: the last third)
    Auto(Option<(usize, usize)>),
}

/// The kurtosis-adaptive schedule's parameters as given: `None` takes the default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveOptions {
    pub min_window: Option<usize>,
    pub max_window: Option<usize>,
    pub window_step: Option<f64>,
    pub threshold: Threshold,
    pub initial_window: Option<usize>,
    pub hop: Option<usize>,
}

impl Default for AdaptiveOptions {
    fn default() -> Self {
        AdaptiveOptions { min_window: None, max_window: None, window_step: None, threshold: Threshold::Auto(None), initial_window: None, hop: None }
    }
}

fn count(name: &'static str, v: usize, min: usize, n: usize) -> Result<usize> {
    if v < min {
        return Err(CoreError::invalid(name, v, format!("must be >= {min}")));
    }
    if v > n {
        return Err(CoreError::invalid(name, v, format!("must not exceed the record ({n} samples)")));
    }
    Ok(v)
}

impl AdaptiveOptions {
    /// The parameters for a record of `n` input samples, defaults resolved and checked; an
    /// `"auto"` threshold is asked of `auto(max_window, span)`.
    ///
    /// Defaults: `max_window` and `min_window` from [`default_windows`] (one given alone keeps
    /// the other's default within its bound), `hop = max(1, min_window / 20)`,
    /// `window_step` [`Adaptive::default_step`], `initial_window = max_window`.
    pub fn resolve(&self, n: usize, auto: impl FnOnce(usize, Option<(usize, usize)>) -> Result<f64>) -> Result<Adaptive> {
        let (dlo, dhi) = default_windows(n);
        let lo = self.min_window.map(|v| count("min_window", v, 4, n)).transpose()?;
        let mut hi = match self.max_window {
            Some(v) => count("max_window", v, 4, n)?,
            None => dhi,
        };
        let lo = lo.unwrap_or(dlo.min(hi));
        if self.max_window.is_none() {
            hi = hi.max(lo);
        }
        if lo > hi {
            return Err(CoreError::invalid("min_window", lo, format!("must be <= max_window={hi}")));
        }
        let hop = match self.hop {
            Some(h) => count("hop", h, 1, n)?,
            None => Adaptive::default_hop(lo),
        };
        let initial_window = match self.initial_window {
            Some(v) => count("initial_window", v, 4, n)?,
            None => hi,
        };
        let window_step = self.window_step.unwrap_or_else(|| Adaptive::default_step(lo, hi, hop));
        let threshold = match self.threshold {
            Threshold::Value(k) => k,
            Threshold::Auto(span) => auto(hi, span)?,
        };
        let p = Adaptive { min_window: lo, max_window: hi, window_step, threshold, initial_window, hop };
        p.check(n)?;
        Ok(p)
    }
}

impl Schedule {
    /// DAVAR's schedule over `n` input samples: `window` (default `max_window` of
    /// [`default_windows`]) every `hop` (default `max(1, window / 20)`) samples.
    pub fn fixed(n: usize, window: Option<usize>, hop: Option<usize>) -> Result<Schedule> {
        let window = match window {
            Some(w) => count("window", w, 4, n)?,
            None => default_windows(n).1,
        };
        let hop = match hop {
            Some(h) => count("hop", h, 1, n)?,
            None => (window / 20).max(1),
        };
        Ok(Schedule { n, windows: fixed_windows(n, window, hop)?, kurtosis: None, params: Params::Fixed { window, hop } })
    }

    /// K-DTVAR's schedule over `data` (rate or angle samples): the kurtosis input is prepared
    /// once, for the threshold and for the rule.
    pub fn kurtosis_adaptive(data: &[f64], dt: DataType, opts: &AdaptiveOptions) -> Result<Schedule> {
        let (r, lag) = kurtosis_input(data, dt)?;
        let p = opts.resolve(data.len(), |hi, span| auto_threshold(&r, hi, span))?;
        adaptive(&r, lag, &p)
    }

    /// Windows given one by one over `n` input samples; each must lie inside the record.
    pub fn custom(n: usize, windows: Vec<Window>) -> Result<Schedule> {
        if let Some(w) = windows.iter().find(|w| w.len == 0 || w.start + w.len > n) {
            return Err(CoreError::invalid("window", format!("{}..{}", w.start, w.start + w.len), format!("must lie inside the record ({n} samples) and hold a sample")));
        }
        Ok(Schedule { n, windows, kurtosis: None, params: Params::Custom })
    }

    /// The longest window the schedule may hold (its parameter, or the longest window given).
    pub fn max_window(&self) -> usize {
        match self.params {
            Params::Fixed { window, .. } => window,
            Params::Adaptive(p) => p.max_window,
            Params::Custom => self.windows.iter().map(|w| w.len).max().unwrap_or(0),
        }
    }

    /// The kurtosis of every window of `data` (the data the schedule was made over): the
    /// rule's own values for an adaptive schedule, else computed by sliding sums.
    pub fn window_kurtosis(&self, data: &[f64], dt: DataType) -> Result<Vec<f64>> {
        if let Some(k) = &self.kurtosis {
            return Ok(k.clone());
        }
        self.check_data(data)?;
        let (r, lag) = kurtosis_input(data, dt)?;
        window_kurtosis(&r, lag, &self.windows)
    }

    fn check_data(&self, data: &[f64]) -> Result<()> {
        if data.len() != self.n {
            return Err(CoreError::invalid("data", format!("<{} samples>", data.len()), format!("must be the record the schedule was made for ({} samples)", self.n)));
        }
        Ok(())
    }

    /// The averaging factors every window is evaluated at ([`dynamic_factors`] for the longest
    /// window).
    pub fn factors(&self, est: Estimator, dt: DataType, rate: f64, taus: Option<&TauSpec>) -> Result<Vec<usize>> {
        dynamic_factors(est, dt, rate, self.max_window(), taus)
    }

    /// `est` on every window of `data` at the taus of [`Schedule::factors`].
    ///
    /// A record longer than `2 PIECE` samples is evaluated in pieces: runs of windows whose
    /// starts lie within `PIECE` samples, each on its own span of the record, so the working set
    /// is that of one piece (the angle series, 16 to 32 bytes a sample, or the block sums of
    /// every tau, about 2 bytes a sample, of `PIECE` samples plus the longest window), not of
    /// the record. Each window's values are its own samples' either way; the pieces change only
    /// the offset the sums are taken from, so the values agree with the whole-record evaluation
    /// to rounding.
    pub fn evaluate(&self, data: &[f64], rate: f64, dt: DataType, est: Estimator, taus: Option<&TauSpec>, ctl: &Control) -> Result<DynamicOutput> {
        self.check_data(data)?;
        let ms = self.factors(est, dt, rate, taus)?;
        if data.len() > 2 * PIECE {
            return evaluate_pieces(data, rate, dt, est, &ms, &self.windows, PIECE, ctl);
        }
        evaluate_data(data, rate, dt, est, &ms, &self.windows, ctl)
    }
}

/// Window starts per piece of [`Schedule::evaluate`] on long records.
pub const PIECE: usize = 1 << 23;

/// [`evaluate_data`] over runs of windows whose starts lie within `piece` samples, each run on
/// the span of the record its windows cover; the rows put back in the windows' order.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_pieces(data: &[f64], rate: f64, dt: DataType, est: Estimator, ms: &[usize], windows: &[Window], piece: usize, ctl: &Control) -> Result<DynamicOutput> {
    let t = ms.len();
    let cells = windows.len().checked_mul(t).ok_or_else(|| CoreError::invalid("windows", windows.len(), "times the taus overflow"))?;
    let what = || format!("a surface of {} epochs x {t} taus (deviations and counts)", windows.len());
    let mut devs: Vec<f64> = crate::alloc::zeroed(cells, &what)?;
    let mut ns: Vec<u64> = crate::alloc::zeroed(cells, &what)?;
    let mut order: Vec<usize> = (0..windows.len()).collect();
    order.sort_by_key(|&e| windows[e].start);
    let mut taus = Vec::new();
    let mut a = 0;
    while a < order.len() {
        let lo = windows[order[a]].start;
        let mut b = a;
        while b < order.len() && windows[order[b]].start < lo + piece.max(1) {
            b += 1;
        }
        let run = &order[a..b];
        let hi = run.iter().map(|&e| windows[e].start + windows[e].len).max().unwrap_or(lo);
        let local: Vec<Window> = run.iter().map(|&e| Window { start: windows[e].start - lo, len: windows[e].len }).collect();
        let out = match evaluate_data(&data[lo..hi], rate, dt, est, ms, &local, ctl) {
            Err(CoreError::NoFiniteData { .. }) => DynamicOutput { m: ms.to_vec(), taus: vec![], devs: vec![f64::NAN; run.len() * t], ns: vec![0; run.len() * t] },
            other => other?,
        };
        if !out.taus.is_empty() {
            taus = out.taus;
        }
        for (k, &e) in run.iter().enumerate() {
            devs[e * t..(e + 1) * t].copy_from_slice(&out.devs[k * t..(k + 1) * t]);
            ns[e * t..(e + 1) * t].copy_from_slice(&out.ns[k * t..(k + 1) * t]);
        }
        a = b;
    }
    if taus.is_empty() {
        let tau0 = crate::series::check_rate(rate)?;
        taus = ms.iter().map(|&m| m as f64 * tau0).collect();
    }
    Ok(DynamicOutput { m: ms.to_vec(), taus, devs, ns })
}

/// The averaging factors of a dynamic estimator whose longest window holds `wmax` input
/// samples: `taus` (default octave up to `wmax / 4`, Stable32's rule for the dynamic plot)
/// within what `est` allows in that window. Refused when none remains.
pub fn dynamic_factors(est: Estimator, dt: DataType, rate: f64, wmax: usize, taus: Option<&TauSpec>) -> Result<Vec<usize>> {
    let tau0 = crate::series::check_rate(rate)?;
    let points = if dt == DataType::Rate { wmax + 1 } else { wmax };
    let mut limit = est.max_m(points);
    let ms = match taus {
        None => {
            limit = limit.min((wmax / 4).max(1));
            TauSpec::Octave.factors(tau0, limit)
        }
        Some(spec) => spec.factors(tau0, limit),
    };
    if ms.is_empty() {
        return Err(CoreError::invalid("taus", describe(taus), format!("leave no averaging time a window of {wmax} samples can hold")));
    }
    Ok(ms)
}

fn describe(taus: Option<&TauSpec>) -> String {
    match taus {
        None => "None".into(),
        Some(TauSpec::Octave) => "'octave'".into(),
        Some(TauSpec::Decade) => "'decade'".into(),
        Some(TauSpec::All) => "'all'".into(),
        Some(TauSpec::Seconds(s)) => format!("{s:?}"),
    }
}

/// The rate samples of window `w` for kurtosis: `rates` has one value per input sample for rate
/// data (`lag = 0`) and one fewer for angle data (`lag = 1`, first differences).
pub fn rate_span(w: Window, lag: usize) -> (usize, usize) {
    (w.start, w.start + w.len - lag)
}

/// A fixed window of `window` samples every `hop` samples over `rates.len() + lag` input
/// samples, with the kurtosis of each.
pub fn fixed(rates: &[f64], lag: usize, window: usize, hop: usize) -> Result<Schedule> {
    let n = rates.len() + lag;
    let windows = fixed_windows(n, window, hop)?;
    let kurtosis = window_kurtosis(rates, lag, &windows)?;
    Ok(Schedule { n, windows, kurtosis: Some(kurtosis), params: Params::Fixed { window, hop } })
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

    /// Checks the parameters for a record of `n` input samples.
    pub fn check(&self, n: usize) -> Result<()> {
        if self.min_window < 4 {
            return Err(CoreError::invalid("min_window", self.min_window, "must be >= 4 samples"));
        }
        if self.max_window < self.min_window {
            return Err(CoreError::invalid("min_window", self.min_window, format!("must be <= max_window={}", self.max_window)));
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

/// Where the kurtosis-adaptive rule stands: the next epoch and its window length. The batch
/// schedule and the stream walk the rule through the same cursor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AdaptiveCursor {
    pub epoch: usize,
    pub len: usize,
}

impl AdaptiveCursor {
    pub fn new(p: &Adaptive) -> Self {
        AdaptiveCursor { epoch: 0, len: p.initial_window }
    }

    /// The next epoch's window, `None` while it would pass the end of `n` input samples.
    pub fn window(&self, p: &Adaptive, n: usize) -> Option<Window> {
        let c = p.initial_window / 2 + self.epoch * p.hop;
        let start = c.saturating_sub(self.len / 2);
        (start + self.len <= n).then_some(Window { start, len: self.len })
    }

    /// Moves to the next epoch, given the kurtosis of this one's window (eq. 3).
    pub fn advance(&mut self, k: f64, p: &Adaptive) {
        self.len = next_length(self.len, k, p);
        self.epoch += 1;
    }
}

/// The kurtosis-adaptive schedule over `rates.len() + lag` input samples.
pub fn adaptive(rates: &[f64], lag: usize, p: &Adaptive) -> Result<Schedule> {
    let n = rates.len() + lag;
    p.check(n)?;
    let mut mom = SlidingMoments::new(rates);
    // at most one window per hop: sized (and refused when too large) before the run
    let most = n / p.hop + 1;
    let what = || format!("up to {most} windows (hop={})", p.hop);
    crate::alloc::check(&what, most as u128, std::mem::size_of::<Window>() + 8)?;
    let mut windows = Vec::new();
    let mut kurt = Vec::new();
    let mut cur = AdaptiveCursor::new(p);
    while let Some(w) = cur.window(p, n) {
        let (a, b) = rate_span(w, lag);
        let k = mom.kurtosis(a, b);
        windows.push(w);
        kurt.push(k);
        cur.advance(k, p);
    }
    Ok(Schedule { n, windows, kurtosis: Some(kurt), params: Params::Adaptive(*p) })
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
        for (w, k) in s.windows.iter().zip(s.kurtosis.as_ref().unwrap()) {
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
            assert_eq!(s.windows[e].len, next_length(s.windows[e - 1].len, s.kurtosis.as_ref().unwrap()[e - 1], &p));
            let w = s.windows[e];
            assert_eq!(w.start, (400 + e * 20).saturating_sub(w.len / 2));
        }
        // shrinks around the changes, full length in the calm tail
        let near = |c: usize| s.windows.iter().filter(|w| (w.start + w.len / 2).abs_diff(c) < 300).map(|w| w.len).min().unwrap();
        assert!(near(1000) < 801 && near(3000) < 801);
        assert!(s.windows.iter().rev().take(20).all(|w| w.len == 801));
    }

    #[test]
    fn pieces_equal_the_whole_record() {
        use crate::dynamic::evaluate_data;
        let mut y = lcg_normal(40_000, 12);
        y.iter_mut().for_each(|v| *v += 1e3);
        y[20_000] = f64::NAN;
        let p = Adaptive { min_window: 500, max_window: 3000, window_step: 80.0, threshold: 3.1, initial_window: 3000, hop: 37 };
        let s = adaptive(&y, 0, &p).unwrap();
        let ms = [1usize, 2, 8, 64, 700];
        for dt in [DataType::Rate, DataType::Angle] {
            for est in [Estimator::Totdev, Estimator::Mdev, Estimator::Oadev, Estimator::Adev] {
                let whole = evaluate_data(&y, 2.0, dt, est, &ms, &s.windows, Control::none()).unwrap();
                // pieces of 1, 999 and 7000 window starts: runs cut at awkward places
                for piece in [1usize, 999, 7000] {
                    let parts = evaluate_pieces(&y, 2.0, dt, est, &ms, &s.windows, piece, Control::none()).unwrap();
                    assert_eq!(parts.ns, whole.ns);
                    assert_eq!(parts.taus, whole.taus);
                    for (a, b) in parts.devs.iter().zip(&whole.devs) {
                        assert!((a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12 * b.abs(), "{} {dt:?} {piece}: {a} vs {b}", est.name());
                    }
                }
            }
        }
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
