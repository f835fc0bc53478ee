//! Window kurtosis `K = m4 / m2^2` (biased central moments) over a moving window.
//!
//! The window's power sums of `z = y - r` (with a reference `r` near the window's mean) are
//! updated as samples enter and leave, so a window costs O(samples moved), not O(length). The
//! sums are computed afresh from the window's own samples whenever four times more samples have
//! moved through them than the window holds (so rounding cannot pile up: after M moves it is
//! near sqrt(M) eps of the sums, 1e-14 relative for 1e4-sample windows), when the window's mean
//! has drifted more than one standard deviation from `r` (central moments from power sums would
//! cancel), and when a sample whose `z^4` dwarfs what stays has left (an outlier would leave its
//! rounding behind). Amortised, that is a quarter more than the sliding updates cost.
//!
//! For a Gaussian window of n samples `E[K] = 3(n-1)/(n+1)` and `sd(K) ~ sqrt(24/n)`.


/// Kurtosis of the finite values of `y` (NaN when fewer than 2 or zero variance).
pub fn kurtosis(y: &[f64]) -> f64 {
    let (mut n, mut s) = (0usize, 0.0f64);
    for &v in y {
        if !v.is_nan() {
            n += 1;
            s += v;
        }
    }
    if n < 2 {
        return f64::NAN;
    }
    let mu = s / n as f64;
    let (mut m2, mut m4) = (0.0f64, 0.0f64);
    for &v in y {
        if !v.is_nan() {
            let d = v - mu;
            let d2 = d * d;
            m2 += d2;
            m4 += d2 * d2;
        }
    }
    let (m2, m4) = (m2 / n as f64, m4 / n as f64);
    if m2 > 0.0 {
        m4 / (m2 * m2)
    } else {
        f64::NAN
    }
}

/// The state of [`SlidingMoments`] between calls: the window `lo..hi` (absolute sample indices),
/// its reference, count and power sums. Kept apart from the samples so that a stream can carry
/// it from one chunk of samples to the next and continue with the same arithmetic.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MomentState {
    pub lo: usize,
    pub hi: usize,
    pub r: f64,
    pub n: usize,
    pub s: [f64; 4],
    /// samples pushed or popped since the last fresh computation
    pub moved: usize,
    /// largest z^4 seen since the last fresh computation
    pub peak4: f64,
}

/// Sliding power sums of one window over samples `y`, whose first element is sample `base`.
#[derive(Debug, Clone)]
pub struct SlidingMoments<'a> {
    y: &'a [f64],
    base: usize,
    lo: usize,
    hi: usize,
    r: f64,
    n: usize,
    s: [f64; 4],
    moved: usize,
    peak4: f64,
}

impl<'a> SlidingMoments<'a> {
    pub fn new(y: &'a [f64]) -> Self {
        Self::resume(y, 0, MomentState::default())
    }

    /// Continues from `state` over samples `y` starting at sample `base`; `y` must hold every
    /// sample of the state's window and of the windows asked for next.
    pub fn resume(y: &'a [f64], base: usize, st: MomentState) -> Self {
        SlidingMoments { y, base, lo: st.lo, hi: st.hi, r: st.r, n: st.n, s: st.s, moved: st.moved, peak4: st.peak4 }
    }

    /// The state to [`resume`](Self::resume) from.
    pub fn state(&self) -> MomentState {
        MomentState { lo: self.lo, hi: self.hi, r: self.r, n: self.n, s: self.s, moved: self.moved, peak4: self.peak4 }
    }

    fn fresh(&mut self, lo: usize, hi: usize) {
        let w = &self.y[lo - self.base..hi - self.base];
        let (mut n, mut sum) = (0usize, 0.0f64);
        for &v in w {
            if !v.is_nan() {
                n += 1;
                sum += v;
            }
        }
        self.r = if n > 0 { sum / n as f64 } else { 0.0 };
        // fresh sums over the window
        let (sums, _, peak) = self.range(lo, hi);
        self.s = sums;
        self.n = n;
        self.peak4 = peak;
        self.moved = 0;
        self.lo = lo;
        self.hi = hi;
    }

    /// Power sums of `z = y - r` over `y[lo..hi]` (NaN skipped): (sums, count, largest z^4), in
    /// four lanes so the loop is not one long dependency chain.
    #[inline]
    fn range(&self, lo: usize, hi: usize) -> ([f64; 4], usize, f64) {
        let w = &self.y[lo - self.base..hi - self.base];
        if w.len() < 32 {
            // a hop's worth of samples: one plain pass (the lanes' set-up would dominate)
            let (mut s, mut n, mut peak) = ([0.0f64; 4], 0usize, 0.0f64);
            for &v in w {
                if !v.is_nan() {
                    let z = v - self.r;
                    let z2 = z * z;
                    s[0] += z;
                    s[1] += z2;
                    s[2] += z2 * z;
                    s[3] += z2 * z2;
                    n += 1;
                    peak = peak.max(z2 * z2);
                }
            }
            return (s, n, peak);
        }
        let mut acc = [[0.0f64; 4]; 4];
        let mut cnt = [0usize; 4];
        let mut peak = [0.0f64; 4];
        let full = w.len() - w.len() % 4;
        let mut one = |j: usize, v: f64, acc: &mut [[f64; 4]; 4]| {
            let ok = !v.is_nan();
            let z = if ok { v - self.r } else { 0.0 };
            let z2 = z * z;
            acc[0][j] += z;
            acc[1][j] += z2;
            acc[2][j] += z2 * z;
            acc[3][j] += z2 * z2;
            cnt[j] += ok as usize;
            peak[j] = peak[j].max(z2 * z2);
        };
        for c in w[..full].chunks_exact(4) {
            for j in 0..4 {
                one(j, c[j], &mut acc);
            }
        }
        for &v in &w[full..] {
            one(0, v, &mut acc);
        }
        let lane = |a: [f64; 4]| (a[0] + a[1]) + (a[2] + a[3]);
        let pk = peak[0].max(peak[1]).max(peak[2].max(peak[3]));
        ([lane(acc[0]), lane(acc[1]), lane(acc[2]), lane(acc[3])], cnt.iter().sum(), pk)
    }

    /// Adds (`sign = 1`) or removes (`sign = -1`) the samples `lo..hi`.
    #[inline]
    fn shift(&mut self, lo: usize, hi: usize, sign: f64) {
        if lo >= hi {
            return;
        }
        let (d, n, peak) = self.range(lo, hi);
        for k in 0..4 {
            self.s[k] += sign * d[k];
        }
        if sign > 0.0 {
            self.n += n;
            self.peak4 = self.peak4.max(peak);
        } else {
            self.n -= n;
        }
        self.moved += n;
    }

    /// Moves the window to `lo..hi` and returns its kurtosis.
    pub fn kurtosis(&mut self, lo: usize, hi: usize) -> f64 {
        let len = hi - lo;
        let overlap = self.hi.min(hi).saturating_sub(self.lo.max(lo));
        let moving = (self.lo.abs_diff(lo) + self.hi.abs_diff(hi)) + self.moved;
        if overlap * 2 < len || self.n == 0 || moving > 4 * len {
            self.fresh(lo, hi);
        } else {
            self.shift(self.lo, lo.min(self.hi), -1.0);
            self.shift(lo, self.lo.min(hi), 1.0);
            self.shift(hi.max(self.lo), self.hi, -1.0);
            self.shift(self.hi.max(lo), hi, 1.0);
            self.lo = lo;
            self.hi = hi;
        }
        let k = self.value();
        match k {
            Some((k, m2, mu)) => {
                // recompute when the sums have lost their footing: the mean moved far from the
                // reference, or an outlier far above what remains has passed through
                if mu * mu > m2 || self.peak4 > 1e12 * m2 * m2 * self.n as f64 {
                    self.fresh(lo, hi);
                    return self.value().map_or(f64::NAN, |v| v.0);
                }
                k
            }
            None => f64::NAN,
        }
    }

    /// (kurtosis, m2, mean offset) from the power sums.
    fn value(&self) -> Option<(f64, f64, f64)> {
        if self.n < 2 {
            return None;
        }
        let n = self.n as f64;
        let mu = self.s[0] / n;
        let e2 = self.s[1] / n;
        let e3 = self.s[2] / n;
        let e4 = self.s[3] / n;
        let m2 = e2 - mu * mu;
        let m4 = e4 - 4.0 * mu * e3 + 6.0 * mu * mu * e2 - 3.0 * mu.powi(4);
        if m2 > 0.0 {
            Some((m4 / (m2 * m2), m2, mu))
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::lcg_normal;

    #[test]
    fn gaussian_and_two_level_mixture() {
        let y = lcg_normal(200_000, 1);
        let k = kurtosis(&y);
        assert!((k - 3.0).abs() < 4.0 * (24.0f64 / 2e5).sqrt(), "{k}");
        // sigma 1 and 2 in equal parts: E[z^4]/E[z^2]^2 = (3 + 48)/2 / (2.5^2) = 4.08
        let mix: Vec<f64> = y.iter().enumerate().map(|(i, v)| if i % 2 == 0 { *v } else { 2.0 * v }).collect();
        assert!((kurtosis(&mix) - 4.08).abs() < 0.05);
    }

    #[test]
    fn sliding_equals_direct_through_outlier_and_drift() {
        let mut y = crate::testutil::biased_drifting(20_000, 2, 1e4, 1e-2);
        y[5000] = 1e8;
        y[7000] = f64::NAN;
        let mut s = SlidingMoments::new(&y);
        let mut start = 0;
        let mut len = 900;
        while start + len <= y.len() {
            let got = s.kurtosis(start, start + len);
            let want = kurtosis(&y[start..start + len]);
            assert!((got - want).abs() <= 1e-9 * want, "start {start}: {got} vs {want}");
            start += 37;
            len = 700 + (start * 7) % 500;
        }
    }
}
