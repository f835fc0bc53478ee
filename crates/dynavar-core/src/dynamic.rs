//! The dynamic engine: a static estimator evaluated on every window of a schedule.
//!
//! **Fast path** (ALGORITHMS.md section 3). For one averaging factor m, every estimator's
//! numerator is a sum of per-position terms `t_i` (`d2(i,m)^2`, `d3(i,m)^2`, or `d3` of the
//! prefix sums for MVAR), so with the prefix sums `Q[j] = sum_{i<j} t_i` the numerator of any
//! window is `Q[b] - Q[a]`: O(1) per epoch and tau whatever the window length and hop. On
//! gap-free records the stride-1 estimators keep `Q` only at every 32nd position (block sums of
//! the terms, [`range_sums`]) and add each window's partial first and last blocks from the terms
//! themselves; with gaps, and for the non-overlapping estimators (strided prefix
//! `Q[j+m] = Q[j] + t_j`), `Q` is kept at every position. TOTVAR adds the ~2m terms that touch
//! the window's own mirror images, run along the rates by increments
//! ([`crate::kernels::total_reflected_fast`]), so an epoch costs O(length), not O(length x taus).
//!
//! Numerics: the terms are exact squares of exact differences (see [`crate::series`]), and `Q`
//! is a double-double sum (per chunk with double-double chunk offsets, or over the blocks), so
//! a window's sum contains exactly its own terms: no trace of a huge term (an outlier, a step)
//! outside `[a, b)`.
//!
//! **Direct path** ([`evaluate_direct`]): each window's slice prepared and run through the static
//! estimator on its own; the reference the fast path is tested against.

use crate::dd::{two_sum, Dd};
use crate::error::{CoreError, Result};
use crate::estimator::{evaluate as evaluate_static, variance_from, Estimator, Prepared};
use crate::kernels::{d2_squares, d3_squares, total_reflected_fast, Points, SumN, CHUNK};
use crate::schedule::Window;
use crate::series::{DataType, Gaps, Series};
use rayon::prelude::*;

/// A surface: E epochs x T taus, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicOutput {
    pub m: Vec<usize>,
    pub taus: Vec<f64>,
    /// deviations, `devs[e * T + t]`; NaN where the window is too short for that tau
    pub devs: Vec<f64>,
    /// terms behind each value (0 where NaN)
    pub ns: Vec<u64>,
}

/// Prefix sums of one tau's terms.
struct TermPrefix {
    hi: Vec<f64>,
    lo: Vec<f64>,
    /// offsets per chunk (stride 1 only)
    off: Vec<Dd>,
    /// prefix counts of valid terms (gaps only)
    cnt: Option<Vec<u32>>,
    stride: usize,
}

impl TermPrefix {
    /// Sum and count of the terms `a, a + stride, ...` (k of them):
    /// `Q[b] - Q[a] = (off[b] - off[a]) + (hi[b] - hi[a]) + (lo[b] - lo[a])`, the high parts
    /// subtracted error-free, the chunk offsets only when the ends lie in different chunks.
    #[inline]
    fn range(&self, a: usize, k: usize) -> SumN {
        let b = a + k * self.stride;
        let (d, e) = two_sum(self.hi[b], -self.hi[a]);
        let mut s = d + (e + (self.lo[b] - self.lo[a]));
        if self.stride == 1 && a / CHUNK != b / CHUNK {
            let off = self.off[b / CHUNK].sub(self.off[a / CHUNK]);
            let mut v = off;
            v.add(d);
            v.add(e + (self.lo[b] - self.lo[a]));
            s = v.value();
        }
        let n = match &self.cnt {
            Some(c) => (c[b] - c[a]) as u64,
            None => k as u64,
        };
        SumN { sum: s.max(0.0), n }
    }
}

/// Which terms an estimator sums, for factor m: (points, stride, third difference?, span rule?).
fn term_source<'a>(est: Estimator, prep: &'a Prepared<'a>) -> (Points<'a>, bool, bool) {
    match est {
        Estimator::Oadev | Estimator::Adev | Estimator::Totdev => (prep.points(), false, false),
        Estimator::Ohdev | Estimator::Hdev => (prep.points(), true, false),
        Estimator::Mdev | Estimator::Tdev => (prep.prefix_points(), true, true),
    }
}

fn build_prefix(x: Points<'_>, gaps: &Gaps, m: usize, stride: usize, third: bool, span: bool, n_terms: usize, buf: (Vec<f64>, Vec<f64>)) -> TermPrefix {
    let term = |i: usize| -> Option<f64> {
        let ok = if span {
            gaps.span_ok(i, i + 3 * m - 1)
        } else if third {
            gaps.points_ok(&[i, i + m, i + 2 * m, i + 3 * m])
        } else {
            gaps.points_ok(&[i, i + m, i + 2 * m])
        };
        if !ok {
            return None;
        }
        let d = if third { x.d3(i, m) } else { x.d2(i, m) };
        Some(d * d)
    };
    let len = n_terms + stride;
    let (mut hi, mut lo) = buf;
    // reuse the previous tau's buffers without clearing: every entry is written below
    hi.resize(len, 0.0);
    lo.resize(len, 0.0);
    hi.truncate(len);
    lo.truncate(len);
    hi[n_terms..].fill(0.0);
    let mut off = vec![Dd::ZERO];
    if stride == 1 {
        // pass 1 (vectorised where gap-free): hi[i] = t_i
        hi[..n_terms].par_chunks_mut(CHUNK).enumerate().for_each(|(c, h)| {
            let a = c * CHUNK;
            if gaps.is_none() {
                if third {
                    d3_squares(x.hi, x.lo, a, m, h);
                } else {
                    d2_squares(x.hi, x.lo, a, m, h);
                }
            } else {
                for (k, hv) in h.iter_mut().enumerate() {
                    *hv = term(a + k).unwrap_or(0.0);
                }
            }
        });
        // pass 2: in-place exclusive prefix per chunk, double-double (hi the rounded running sum,
        // lo its exact rounding errors)
        let totals: Vec<Dd> = hi
            .par_chunks_mut(CHUNK)
            .zip(lo.par_chunks_mut(CHUNK))
            .map(|(h, l)| {
                let (mut ah, mut al) = (0.0f64, 0.0f64);
                for (hv, lv) in h.iter_mut().zip(l.iter_mut()) {
                    let t = *hv;
                    *hv = ah;
                    *lv = al;
                    let (s, e) = two_sum(ah, t);
                    ah = s;
                    al += e;
                }
                Dd { hi: ah, lo: al }
            })
            .collect();
        for t in totals {
            let mut next = *off.last().expect("non-empty");
            next.add_dd(t);
            off.push(next);
        }
    } else {
        hi[..stride].fill(0.0);
        lo[..stride].fill(0.0);
        for j in stride..len {
            let i = j - stride;
            let (mut h, mut l) = (hi[i], lo[i]);
            if i < n_terms {
                if let Some(t) = term(i) {
                    let (s, e) = two_sum(h, t);
                    h = s;
                    l += e;
                }
            }
            hi[j] = h;
            lo[j] = l;
        }
    }
    let cnt = if gaps.is_none() {
        None
    } else {
        let mut c = vec![0u32; len];
        for j in stride..len {
            let i = j - stride;
            c[j] = c[i] + u32::from(i < n_terms && term(i).is_some());
        }
        Some(c)
    };
    TermPrefix { hi, lo, off, cnt, stride }
}

/// Terms per block of [`range_sums`].
const G: usize = 32;

/// Buffers of [`range_sums`], kept across taus (fresh memory costs page faults).
#[derive(Default)]
struct RangeWork {
    terms: Vec<f64>,
    block_hi: Vec<f64>,
    block_lo: Vec<f64>,
}

/// Sums of one tau's `n_terms` terms over many index ranges `[a_e, b_e)`, without a
/// double-double prefix over every position: the terms are made once (`fill(a, out)` writes the
/// terms `a .. a + out.len()`), summed in plain f64 per block of [`G`], and the block sums
/// accumulated in double-double. A range's sum is its partial first block, its whole blocks
/// (a difference of two accumulated values) and its partial last block, so it contains exactly
/// its own terms: a huge term outside the range leaves no trace in it. Sums go to `out`.
fn range_sums(ranges: &[(usize, usize)], n_terms: usize, fill: &(dyn Fn(usize, &mut [f64]) + Sync), w: &mut RangeWork, out: &mut Vec<f64>) {
    out.clear();
    let nb = n_terms / G;
    w.terms.resize(n_terms, 0.0);
    w.block_hi.resize(nb + 1, 0.0);
    w.block_lo.resize(nb + 1, 0.0);
    // terms and block sums, in parallel chunks of whole blocks
    let per = CHUNK - CHUNK % G;
    w.terms.par_chunks_mut(per).zip(w.block_hi[1..].par_chunks_mut(per / G)).enumerate().for_each(|(c, (t, bs))| {
        fill(c * per, t);
        for (blk, v) in t.chunks_exact(G).zip(bs.iter_mut()) {
            let mut acc = [0.0f64; 8];
            for q in blk.chunks_exact(8) {
                for j in 0..8 {
                    acc[j] += q[j];
                }
            }
            *v = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
        }
    });
    // accumulated in double-double: hi the rounded running sum, lo its exact rounding errors
    let (mut h, mut l) = (0.0f64, 0.0f64);
    w.block_lo[0] = 0.0;
    for j in 1..=nb {
        let (s, e) = two_sum(h, w.block_hi[j]);
        h = s;
        l += e;
        w.block_hi[j] = h;
        w.block_lo[j] = l;
    }
    w.block_hi[0] = 0.0;
    let (t, bh, bl) = (&w.terms, &w.block_hi, &w.block_lo);
    out.par_extend(ranges.par_iter().with_min_len(1024).map(|&(a, b)| {
        if a >= b {
            return 0.0;
        }
        let (ca, cb) = (a.div_ceil(G), b / G);
        if ca >= cb {
            return t[a..b].iter().sum::<f64>();
        }
        let head: f64 = t[a..ca * G].iter().sum();
        let tail: f64 = t[cb * G..b].iter().sum();
        let (d, e) = two_sum(bh[cb], -bh[ca]);
        (d + ((e + (bl[cb] - bl[ca])) + (head + tail))).max(0.0)
    }));
}

/// Points of window `w`: (first point, number of points).
fn window_points(w: Window, dt: DataType) -> (usize, usize) {
    match dt {
        DataType::Rate => (w.start, w.len + 1),
        DataType::Angle => (w.start, w.len),
    }
}

/// The fast path. `progress(done, total)` is called from the calling thread after each tau;
/// returning false stops the run with [`CoreError::Cancelled`].
pub fn evaluate(series: &Series, est: Estimator, ms: &[usize], windows: &[Window], progress: &dyn Fn(usize, usize) -> bool) -> Result<DynamicOutput> {
    evaluate_with(series, None, est, ms, windows, progress)
}

/// [`evaluate`], given the rate samples the series was made from (`raw`, for rate data): the
/// TOTVAR mirror terms then run along them (less the series' offset) instead of a rate array
/// derived from the points, which saves an array of the record's length.
pub fn evaluate_with(series: &Series, raw: Option<&[f64]>, est: Estimator, ms: &[usize], windows: &[Window], progress: &dyn Fn(usize, usize) -> bool) -> Result<DynamicOutput> {
    if let Some(r) = raw {
        if series.data_type != DataType::Rate || r.len() != series.n_input {
            return Err(CoreError::invalid("raw", r.len(), "must be the rate samples the series was made from"));
        }
    }
    let n_in = series.n_input;
    for w in windows {
        if w.start + w.len > n_in || w.len == 0 {
            return Err(CoreError::invalid("window", format!("{}..{}", w.start, w.start + w.len), format!("lies outside the record of {n_in} samples")));
        }
    }
    let prep = Prepared::new(series, est.needs_prefix());
    let (t, e) = (ms.len(), windows.len());
    // zeroed allocations (pages first touched by the parallel writes); every entry of devs is
    // written below
    let mut devs = vec![0.0f64; e * t];
    let mut ns = vec![0u64; e * t];
    let mut ranges: Vec<(usize, usize)> = Vec::with_capacity(e);
    let (x, third, span) = term_source(est, &prep);
    let gaps = &series.gaps;
    let mut buf = (Vec::new(), Vec::new());
    let (mut work, mut sums) = (RangeWork::default(), Vec::new());
    // TOTVAR's mirror terms run along the rates (one array of the record's length)
    let want_rates = est == Estimator::Totdev && gaps.is_none() && ms.iter().any(|&m| m >= crate::kernels::RUNNING_MIN_M);
    let derived = (want_rates && raw.is_none()).then(|| crate::kernels::rates(prep.points()));
    let rates: Option<(&[f64], f64)> = if !want_rates {
        None
    } else if let Some(r) = raw {
        Some((r, series.offset))
    } else {
        derived.as_deref().map(|z| (z, 0.0))
    };
    for (ti, &m) in ms.iter().enumerate() {
        let stride = if matches!(est, Estimator::Adev | Estimator::Hdev) { m } else { 1 };
        // the prefix runs over every term position: TOTVAR's interior terms are the Allan terms,
        // and the strided estimators chain the positions of each residue class
        let prefix_est = match est {
            Estimator::Totdev | Estimator::Adev => Estimator::Oadev,
            Estimator::Hdev => Estimator::Ohdev,
            other => other,
        };
        let n_terms = prefix_est.terms(series.len(), m);
        let fast = gaps.is_none() && stride == 1;
        if n_terms == 0 {
            for row in devs.chunks_mut(t) {
                row[ti] = f64::NAN;
            }
        } else {
            // term ranges of the windows: first term and count (for the strided estimators the
            // terms are a, a + m, ...), empty where the window is too short for m
            ranges.clear();
            ranges.extend(windows.iter().map(|&w| {
                let (p0, nw) = window_points(w, series.data_type);
                if m > est.max_m(nw) {
                    return (p0, p0);
                }
                // TOTVAR's interior terms are the Allan terms inside the window
                let k = if matches!(est, Estimator::Totdev) { nw.saturating_sub(2 * m) } else { est.terms(nw, m) };
                (p0, p0 + k)
            }));
            // interior term sums per window: from block sums (gap-free, stride 1) or the prefix
            let pre = if fast {
                let fill = |a: usize, out: &mut [f64]| {
                    if third {
                        d3_squares(x.hi, x.lo, a, m, out);
                    } else {
                        d2_squares(x.hi, x.lo, a, m, out);
                    }
                };
                range_sums(&ranges, n_terms, &fill, &mut work, &mut sums);
                None
            } else {
                Some(build_prefix(x, gaps, m, stride, third, span, n_terms, std::mem::take(&mut buf)))
            };
            let inner = |ei: usize| -> SumN {
                let (a, b) = ranges[ei];
                match &pre {
                    None => SumN { sum: sums[ei], n: (b - a) as u64 },
                    Some(p) => p.range(a, b - a),
                }
            };
            devs.par_chunks_mut(t)
                .zip(ns.par_chunks_mut(t))
                .zip(windows.par_iter())
                .enumerate()
                .with_min_len(256)
                .for_each_init(Vec::new, |rbuf, (ei, ((drow, nrow), &w))| {
                    let (p0, nw) = window_points(w, series.data_type);
                    drow[ti] = f64::NAN;
                    if m > est.max_m(nw) {
                        return;
                    }
                    let mut s = inner(ei);
                    if matches!(est, Estimator::Totdev) {
                        let r = total_reflected_fast(prep.points(), rates, gaps, p0, nw, m, rbuf);
                        s = SumN { sum: s.sum + r.sum, n: s.n + r.n };
                    }
                    if s.n >= 2 {
                        drow[ti] = variance_from(est, m, series.tau0, series.unit2, s).sqrt();
                        nrow[ti] = s.n;
                    }
                });
            if let Some(pre) = pre {
                buf = (pre.hi, pre.lo);
            }
        }
        if !progress(ti + 1, t) {
            return Err(CoreError::Cancelled);
        }
    }
    Ok(DynamicOutput { m: ms.to_vec(), taus: ms.iter().map(|&m| m as f64 * series.tau0).collect(), devs, ns })
}

/// The direct path: every window's slice prepared and evaluated on its own.
pub fn evaluate_direct(data: &[f64], rate: f64, dt: DataType, est: Estimator, ms: &[usize], windows: &[Window]) -> Result<DynamicOutput> {
    let t = ms.len();
    let rows: Vec<Result<(Vec<f64>, Vec<u64>)>> = windows
        .par_iter()
        .map(|w| {
            let s = Series::new(&data[w.start..w.start + w.len], rate, dt)?;
            let prep = Prepared::new(&s, est.needs_prefix());
            let max_m = est.max_m(s.len());
            let ok: Vec<usize> = ms.iter().copied().filter(|&m| m <= max_m).collect();
            let out = evaluate_static(&prep, est, &ok);
            let mut d = vec![f64::NAN; t];
            let mut n = vec![0u64; t];
            for (j, &m) in ms.iter().enumerate() {
                if let Some(p) = out.m.iter().position(|&v| v == m) {
                    d[j] = out.devs[p];
                    n[j] = out.ns[p];
                }
            }
            Ok((d, n))
        })
        .collect();
    let mut devs = Vec::with_capacity(windows.len() * t);
    let mut ns = Vec::with_capacity(windows.len() * t);
    for r in rows {
        let (d, n) = r?;
        devs.extend(d);
        ns.extend(n);
    }
    let tau0 = 1.0 / rate;
    Ok(DynamicOutput { m: ms.to_vec(), taus: ms.iter().map(|&m| m as f64 * tau0).collect(), devs, ns })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::{adaptive, fixed, Adaptive};
    use crate::testutil::lcg_normal;

    fn close(a: &DynamicOutput, b: &DynamicOutput, tol: f64) {
        assert_eq!(a.ns, b.ns);
        for (i, (x, y)) in a.devs.iter().zip(&b.devs).enumerate() {
            if x.is_nan() || y.is_nan() {
                assert!(x.is_nan() && y.is_nan(), "NaN mismatch at {i}");
            } else {
                assert!((x - y).abs() <= tol * y.abs(), "at {i}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn fast_equals_direct_every_estimator() {
        // gap-free (range sums, running mirror terms) and with a gap (prefix path)
        let clean = lcg_normal(5000, 9);
        let mut gappy = clean.clone();
        gappy[1234] = f64::NAN;
        for (y, dt) in [(&clean, DataType::Rate), (&clean, DataType::Angle), (&gappy, DataType::Rate), (&gappy, DataType::Angle)] {
            let s = Series::new(&y, 2.0, dt).unwrap();
            for hop in [1usize, 37] {
                let lag = usize::from(dt == DataType::Angle);
                let sched = fixed(&y[..y.len() - lag], lag, 600, hop).unwrap();
                let w = &sched.windows[..sched.windows.len().min(200)];
                for est in Estimator::ALL {
                    let ms = [1usize, 2, 4, 8, 16, 31, 33, 64, 150, 200, 256, 300];
                    let fast = evaluate(&s, est, &ms, w, &|_, _| true).unwrap();
                    let direct = evaluate_direct(y, 2.0, dt, est, &ms, w).unwrap();
                    close(&fast, &direct, 1e-12);
                }
            }
        }
    }

    #[test]
    fn adaptive_windows_fast_equals_direct() {
        let mut y = lcg_normal(8000, 5);
        for v in &mut y[2000..4000] {
            *v *= 3.0;
        }
        let p = Adaptive { min_window: 300, max_window: 900, window_step: 60.0, threshold: 3.2, initial_window: 900, hop: 15 };
        let sched = adaptive(&y, 0, &p).unwrap();
        let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
        let ms = [1usize, 4, 16, 64, 225];
        for est in [Estimator::Totdev, Estimator::Oadev, Estimator::Mdev] {
            let fast = evaluate(&s, est, &ms, &sched.windows, &|_, _| true).unwrap();
            let direct = evaluate_direct(&y, 1.0, DataType::Rate, est, &ms, &sched.windows).unwrap();
            close(&fast, &direct, 1e-12);
        }
    }

    #[test]
    fn raw_rates_give_the_same_mirror_terms() {
        let mut y = lcg_normal(20_000, 7);
        for (i, v) in y.iter_mut().enumerate() {
            *v += 1e4 + 1e-3 * i as f64;
        }
        let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
        let sched = fixed(&y, 0, 4000, 250).unwrap();
        let ms = [1usize, 64, 128, 256, 1000];
        let a = evaluate(&s, Estimator::Totdev, &ms, &sched.windows, &|_, _| true).unwrap();
        let b = evaluate_with(&s, Some(&y), Estimator::Totdev, &ms, &sched.windows, &|_, _| true).unwrap();
        close(&a, &b, 1e-12);
        let direct = evaluate_direct(&y, 1.0, DataType::Rate, Estimator::Totdev, &ms, &sched.windows).unwrap();
        close(&b, &direct, 1e-12);
    }

    #[test]
    fn cancel_stops() {
        let y = lcg_normal(2000, 1);
        let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
        let sched = fixed(&y, 0, 500, 50).unwrap();
        let r = evaluate(&s, Estimator::Oadev, &[1, 2, 4], &sched.windows, &|d, _| d < 2);
        assert_eq!(r, Err(CoreError::Cancelled));
    }
}
