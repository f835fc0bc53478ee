//! The dynamic engine: a static estimator evaluated on every window of a schedule.
//!
//! **Fast path** (ALGORITHMS.md section 3). For one averaging factor m, every estimator's
//! numerator is a sum of per-position terms `t_i` (`d2(i,m)^2`, `d3(i,m)^2`, or `d3` of the
//! prefix sums for MVAR), so with the prefix sums `Q[j] = sum_{i<j} t_i` the numerator of any
//! window is `Q[b] - Q[a]`: O(1) per epoch and tau whatever the window length and hop. The
//! non-overlapping estimators use the strided prefix `Q[j+m] = Q[j] + t_j`. TOTVAR adds the
//! ~2m terms that touch the window's own mirror images, computed directly, so an epoch costs
//! O(length), not O(length x taus).
//!
//! Numerics: the terms are exact squares of exact differences (see [`crate::series`]), and `Q`
//! is a double-double sum kept per chunk with double-double chunk offsets, so `Q[b] - Q[a]`
//! carries no trace of a huge term (an outlier, a step) outside `[a, b)`.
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
    let n_in = series.n_input;
    for w in windows {
        if w.start + w.len > n_in || w.len == 0 {
            return Err(CoreError::invalid("window", format!("{}..{}", w.start, w.start + w.len), format!("lies outside the record of {n_in} samples")));
        }
    }
    let prep = Prepared::new(series, est.needs_prefix());
    let (t, e) = (ms.len(), windows.len());
    let mut devs = vec![f64::NAN; e * t];
    let mut ns = vec![0u64; e * t];
    let (x, third, span) = term_source(est, &prep);
    let gaps = &series.gaps;
    let mut buf = (Vec::new(), Vec::new());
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
        let col: Vec<(f64, u64)> = if n_terms == 0 {
            vec![(f64::NAN, 0); e]
        } else {
            let pre = build_prefix(x, gaps, m, stride, third, span, n_terms, buf);
            let col = windows
                .par_iter()
                .map(|&w| {
                    let (p0, nw) = window_points(w, series.data_type);
                    if m > est.max_m(nw) {
                        return (f64::NAN, 0);
                    }
                    let k = est.terms(nw, m);
                    let mut s = if matches!(est, Estimator::Totdev) {
                        // interior terms are the Allan terms inside the window
                        pre.range(p0, nw.saturating_sub(2 * m))
                    } else {
                        pre.range(p0, k)
                    };
                    if matches!(est, Estimator::Totdev) {
                        let r = total_reflected_fast(prep.points(), gaps, p0, nw, m);
                        s = SumN { sum: s.sum + r.sum, n: s.n + r.n };
                    }
                    if s.n < 2 {
                        return (f64::NAN, 0);
                    }
                    (variance_from(est, m, series.tau0, series.unit2, s).sqrt(), s.n)
                })
                .collect();
            buf = (pre.hi, pre.lo);
            col
        };
        for (ei, (d, n)) in col.into_iter().enumerate() {
            devs[ei * t + ti] = d;
            ns[ei * t + ti] = n;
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
        let mut y = lcg_normal(5000, 9);
        y[1234] = f64::NAN;
        for dt in [DataType::Rate, DataType::Angle] {
            let s = Series::new(&y, 2.0, dt).unwrap();
            for hop in [1usize, 37] {
                let lag = usize::from(dt == DataType::Angle);
                let sched = fixed(&y[..y.len() - lag], lag, 600, hop).unwrap();
                let w = &sched.windows[..sched.windows.len().min(200)];
                for est in Estimator::ALL {
                    let ms = [1usize, 2, 4, 8, 16, 64, 150, 200, 300];
                    let fast = evaluate(&s, est, &ms, w, &|_, _| true).unwrap();
                    let direct = evaluate_direct(&y, 2.0, dt, est, &ms, w).unwrap();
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
    fn cancel_stops() {
        let y = lcg_normal(2000, 1);
        let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
        let sched = fixed(&y, 0, 500, 50).unwrap();
        let r = evaluate(&s, Estimator::Oadev, &[1, 2, 4], &sched.windows, &|d, _| d < 2);
        assert_eq!(r, Err(CoreError::Cancelled));
    }
}
