//! Error-free transformations and a small double-double accumulator.
//!
//! `two_sum(a, b)` returns `(s, e)` with `s = fl(a + b)` and `a + b = s + e` exactly
//! (Knuth's branch-free form). A value stored as `hi + lo` with `|lo| <= ulp(hi)/2` carries
//! about 106 bits, which is what keeps second differences of a long, drifting angle record exact.

/// Knuth's TwoSum: `a + b = s + e` exactly.
#[inline(always)]
pub fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    let e = (a - (s - bb)) + (b - bb);
    (s, e)
}

/// Dekker's split: `x = h + l` with `h` holding the high 26 bits, so that `c * h` and `c * l`
/// are exact for any integer `|c| < 2^27`.
#[inline(always)]
pub fn split(x: f64) -> (f64, f64) {
    let s = 134217729.0 * x;
    let h = s - (s - x);
    (h, x - h)
}

/// A compensated (Neumaier-style, double-double) running sum.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Dd {
    pub hi: f64,
    pub lo: f64,
}

impl Dd {
    pub const ZERO: Dd = Dd { hi: 0.0, lo: 0.0 };

    #[inline(always)]
    pub fn new(hi: f64, lo: f64) -> Self {
        let (h, l) = two_sum(hi, lo);
        Dd { hi: h, lo: l }
    }

    /// Adds an f64 exactly (up to the final renormalisation).
    #[inline(always)]
    pub fn add(&mut self, x: f64) {
        let (s, e) = two_sum(self.hi, x);
        let lo = self.lo + e;
        let (h, l) = two_sum(s, lo);
        self.hi = h;
        self.lo = l;
    }

    /// Adds another double-double.
    #[inline(always)]
    pub fn add_dd(&mut self, x: Dd) {
        let (s, e) = two_sum(self.hi, x.hi);
        let lo = self.lo + x.lo + e;
        let (h, l) = two_sum(s, lo);
        self.hi = h;
        self.lo = l;
    }

    /// Adds `c * x` for an integer `|c| < 2^27`, exactly up to the double-double rounding
    /// (`x.hi` split by [`split`]).
    #[inline(always)]
    pub fn add_scaled(&mut self, x: Dd, c: f64) {
        let (h, l) = split(x.hi);
        self.add(c * h);
        self.add(c * l);
        self.add(c * x.lo);
    }

    /// Difference `self - other` in double-double.
    #[inline(always)]
    pub fn sub(self, other: Dd) -> Dd {
        let (s, e) = two_sum(self.hi, -other.hi);
        let lo = e + (self.lo - other.lo);
        let (h, l) = two_sum(s, lo);
        Dd { hi: h, lo: l }
    }

    #[inline(always)]
    pub fn value(self) -> f64 {
        self.hi + self.lo
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_sum_is_exact() {
        let (s, e) = two_sum(1e16, 1.0);
        assert_eq!(s, 1e16);
        assert_eq!(e, 1.0);
        let (s, e) = two_sum(0.1, 0.2);
        // 0.1 + 0.2 = 0.30000000000000004 with error -2.7755575615628914e-17
        assert_eq!(s, 0.30000000000000004);
        assert_eq!(e, -2.7755575615628914e-17);
    }

    #[test]
    fn dd_sum_keeps_small_terms_next_to_huge_ones() {
        let mut acc = Dd::ZERO;
        acc.add(1e20);
        for _ in 0..1000 {
            acc.add(1.0);
        }
        acc.add(-1e20);
        assert_eq!(acc.value(), 1000.0);
    }
}
