//! Window kurtosis `K = m4 / m2^2` (biased central moments) over a moving window.
//!
//! The window's power sums of `z = y - r` (with a reference `r` near the window's mean) are
//! updated as samples enter and leave, so a window costs O(samples moved), not O(length). The
//! sums are computed afresh from the window's own samples whenever more samples have moved
//! through them than the window holds (so rounding cannot pile up), when the window's mean has
//! drifted more than one standard deviation from `r` (central moments from power sums would
//! cancel), and when a sample whose `z^4` dwarfs what stays has left (an outlier would leave its
//! rounding behind). Amortised, that is at most twice the cost of the sliding updates.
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

/// Sliding power sums of one window.
#[derive(Debug, Clone)]
pub struct SlidingMoments<'a> {
    y: &'a [f64],
    lo: usize,
    hi: usize,
    r: f64,
    n: usize,
    s: [f64; 4],
    /// samples pushed or popped since the last fresh computation
    moved: usize,
    /// largest z^4 seen since the last fresh computation
    peak4: f64,
}

impl<'a> SlidingMoments<'a> {
    pub fn new(y: &'a [f64]) -> Self {
        SlidingMoments { y, lo: 0, hi: 0, r: 0.0, n: 0, s: [0.0; 4], moved: 0, peak4: 0.0 }
    }

    fn fresh(&mut self, lo: usize, hi: usize) {
        let w = &self.y[lo..hi];
        let (mut n, mut sum) = (0usize, 0.0f64);
        for &v in w {
            if !v.is_nan() {
                n += 1;
                sum += v;
            }
        }
        self.r = if n > 0 { sum / n as f64 } else { 0.0 };
        // fresh sums over the window, four lanes per power
        let mut acc = [[0.0f64; 4]; 4];
        let mut peak = 0.0f64;
        for (i, &v) in w.iter().enumerate() {
            let z = if v.is_nan() { 0.0 } else { v - self.r };
            let z2 = z * z;
            let j = i % 4;
            acc[0][j] += z;
            acc[1][j] += z2;
            acc[2][j] += z2 * z;
            acc[3][j] += z2 * z2;
            peak = peak.max(z2 * z2);
        }
        let lane = |a: [f64; 4]| (a[0] + a[1]) + (a[2] + a[3]);
        self.s = [lane(acc[0]), lane(acc[1]), lane(acc[2]), lane(acc[3])];
        self.n = n;
        self.peak4 = peak;
        self.moved = 0;
        self.lo = lo;
        self.hi = hi;
    }

    #[inline]
    fn push(&mut self, i: usize) {
        let v = self.y[i];
        if v.is_nan() {
            return;
        }
        let z = v - self.r;
        let z2 = z * z;
        self.s[0] += z;
        self.s[1] += z2;
        self.s[2] += z2 * z;
        self.s[3] += z2 * z2;
        self.peak4 = self.peak4.max(z2 * z2);
        self.n += 1;
        self.moved += 1;
    }

    #[inline]
    fn pop(&mut self, i: usize) {
        let v = self.y[i];
        if v.is_nan() {
            return;
        }
        let z = v - self.r;
        let z2 = z * z;
        self.s[0] -= z;
        self.s[1] -= z2;
        self.s[2] -= z2 * z;
        self.s[3] -= z2 * z2;
        self.n -= 1;
        self.moved += 1;
    }

    /// Moves the window to `lo..hi` and returns its kurtosis.
    pub fn kurtosis(&mut self, lo: usize, hi: usize) -> f64 {
        let len = hi - lo;
        let overlap = self.hi.min(hi).saturating_sub(self.lo.max(lo));
        let moving = (self.lo.abs_diff(lo) + self.hi.abs_diff(hi)) + self.moved;
        if overlap * 2 < len || self.n == 0 || moving > len {
            self.fresh(lo, hi);
        } else {
            for i in self.lo..lo.min(self.hi) {
                self.pop(i);
            }
            for i in lo..self.lo.min(hi) {
                self.push(i);
            }
            for i in hi.max(self.lo)..self.hi {
                self.pop(i);
            }
            for i in self.hi.max(lo)..hi {
                self.push(i);
            }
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
        let mut y = lcg_normal(20_000, 2);
        for (i, v) in y.iter_mut().enumerate() {
            *v += 1e4 + 1e-2 * i as f64;
        }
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
