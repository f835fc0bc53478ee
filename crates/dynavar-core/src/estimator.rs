//! The static Allan-family estimators (NIST SP 1065 definitions, docs/algorithms.md section 2).
//!
//! With N angle points (in rate x samples, so `tau0` drops out; see [`crate::series`]):
//!
//! | estimator | variance | terms |
//! |---|---|---|
//! | OAVAR | `sum_i d2(i,m)^2 / (2 m^2 n)`, every i | N-2m |
//! | AVAR  | same, i = 0, m, 2m, ... | floor((N-1)/m) - 1 |
//! | MVAR  | `sum_j (sum_{i=j}^{j+m-1} d2(i,m))^2 / (2 m^4 n)` | N-3m+1 |
//! | TVAR  | `tau^2 MVAR / 3` | as MVAR |
//! | OHVAR | `sum_i d3(i,m)^2 / (6 m^2 n)` | N-3m |
//! | HVAR  | same, stride m | floor((N-1)/m) - 2 |
//! | TOTVAR | `sum_{i=1}^{N-2} (x*_{i-m} - 2x*_i + x*_{i+m})^2 / (2 m^2 n)` on the mirror-extended series | N-2 |
//!
//! `n` is the number of terms that touch no missing sample. Each family has one kernel
//! ([`crate::kernels`]); the estimators differ by stride, normalisation and, for TOTVAR, the
//! reflected terms at both ends.

use crate::error::{CoreError, Result};
use crate::kernels::{allan_sum, hadamard_sum, total_reflected_sum, Points, SumN};
use crate::series::Series;

/// A static estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Estimator {
    Adev,
    Oadev,
    Mdev,
    Tdev,
    Hdev,
    Ohdev,
    Totdev,
}

/// What an estimator is made of (NIST SP 1065, section 5): the order of its difference (2 for
/// the Allan variances, 3 for the Hadamard), whether it takes a term at every position
/// (overlapping) or every m-th, whether each term is an average of m differences first
/// (modified), and whether its series is mirror-extended at both ends (total). TDEV is MDEV
/// scaled by `tau / sqrt(3)` (`scaled_by_tau`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Family {
    pub order: u32,
    pub overlapping: bool,
    pub modified: bool,
    pub total: bool,
    pub scaled_by_tau: bool,
}

/// One row per estimator: everything the rest of dynavar (the Python package too, through the
/// binding's `estimators()`) needs to know about it besides its kernels.
pub struct Spec {
    pub estimator: Estimator,
    pub name: &'static str,
    pub long_name: &'static str,
    pub family: Family,
}

const fn fam(order: u32, overlapping: bool, modified: bool, total: bool, scaled_by_tau: bool) -> Family {
    Family { order, overlapping, modified, total, scaled_by_tau }
}

/// The estimators, in the order of [`Estimator::ALL`].
pub const SPECS: [Spec; 7] = [
    Spec { estimator: Estimator::Adev, name: "adev", long_name: "Allan deviation", family: fam(2, false, false, false, false) },
    Spec { estimator: Estimator::Oadev, name: "oadev", long_name: "overlapping Allan deviation", family: fam(2, true, false, false, false) },
    Spec { estimator: Estimator::Mdev, name: "mdev", long_name: "modified Allan deviation", family: fam(2, true, true, false, false) },
    Spec { estimator: Estimator::Tdev, name: "tdev", long_name: "time deviation", family: fam(2, true, true, false, true) },
    Spec { estimator: Estimator::Hdev, name: "hdev", long_name: "Hadamard deviation", family: fam(3, false, false, false, false) },
    Spec { estimator: Estimator::Ohdev, name: "ohdev", long_name: "overlapping Hadamard deviation", family: fam(3, true, false, false, false) },
    Spec { estimator: Estimator::Totdev, name: "totdev", long_name: "total deviation", family: fam(2, true, false, true, false) },
];

impl Estimator {
    pub const ALL: [Estimator; 7] = [
        Estimator::Adev,
        Estimator::Oadev,
        Estimator::Mdev,
        Estimator::Tdev,
        Estimator::Hdev,
        Estimator::Ohdev,
        Estimator::Totdev,
    ];

    /// This estimator's row of [`SPECS`].
    pub fn spec(self) -> &'static Spec {
        &SPECS[self as usize]
    }

    pub fn family(self) -> Family {
        self.spec().family
    }

    /// Parses the public names (`"adev"`, `"oadev"`, ...).
    pub fn parse(name: &str) -> Result<Self> {
        SPECS.iter().find(|s| s.name == name).map(|s| s.estimator).ok_or_else(|| {
            let names: Vec<String> = SPECS.iter().map(|s| format!("'{}'", s.name)).collect();
            CoreError::invalid("estimator", format!("{name:?}"), format!("is not one of {}", names.join(", ")))
        })
    }

    pub fn name(self) -> &'static str {
        self.spec().name
    }

    /// The overlapping estimator whose terms this one's interior sums: itself when overlapping
    /// and not total; OADEV for AVAR and TOTVAR, OHDEV for HVAR (same order, same modification).
    pub fn overlapping_interior(self) -> Estimator {
        let f = self.family();
        SPECS
            .iter()
            .find(|s| {
                let g = s.family;
                g.overlapping && !g.total && g.order == f.order && g.modified == f.modified && g.scaled_by_tau == f.scaled_by_tau
            })
            .map(|s| s.estimator)
            .expect("every family has an overlapping member")
    }

    /// Whether the estimator needs the prefix sums of the angle points (the modified ones).
    pub fn needs_prefix(self) -> bool {
        self.family().modified
    }

    /// Number of terms at factor `m` on N points without gaps (0 when m is out of range): with
    /// d the difference order, `N - d m` overlapping, `floor((N-1)/m) - (d-1)` every m-th,
    /// `N + 1 - 3m` modified, `N - 2` total (for m up to N-1).
    pub fn terms(self, n: usize, m: usize) -> usize {
        if m == 0 || n == 0 {
            return 0;
        }
        let f = self.family();
        let d = f.order as usize;
        if f.total {
            return if m <= n - 1 && n >= 3 { n - 2 } else { 0 };
        }
        if f.modified {
            return (n + 1).saturating_sub(3 * m);
        }
        if f.overlapping {
            n.saturating_sub(d * m)
        } else {
            ((n - 1) / m).saturating_sub(d - 1)
        }
    }

    /// The largest m reported by default on N points: the last m with at least 2 terms
    /// (TOTVAR: `m <= N/2`, where its bias is known).
    pub fn max_m(self, n: usize) -> usize {
        if n < 3 {
            return 0;
        }
        let f = self.family();
        let d = f.order as usize;
        if f.total {
            return if n >= 4 { n / 2 } else { 0 };
        }
        if f.modified {
            return (n - 1) / 3;
        }
        if f.overlapping {
            (n - 2) / d
        } else {
            (n - 1) / (d + 1)
        }
    }

    /// Fewest input samples (of the given kind) for any result at all.
    pub fn min_points(self) -> usize {
        (1..64).find(|&n| self.max_m(n) >= 1).unwrap_or(64)
    }
}

/// The prepared inputs of the kernels for one record: the points and, when needed, their prefix
/// sums.
pub struct Prepared<'a> {
    pub series: &'a Series,
    pub prefix: Option<(crate::buf::Buf<f64>, crate::buf::Buf<f64>)>,
}

impl<'a> Prepared<'a> {
    pub fn new(series: &'a Series, with_prefix: bool) -> crate::Result<Self> {
        Ok(Prepared { series, prefix: if with_prefix { Some(series.prefix()?) } else { None } })
    }

    pub fn points(&self) -> Points<'_> {
        Points { hi: &self.series.hi, lo: &self.series.lo }
    }

    pub fn prefix_points(&self) -> Points<'_> {
        let (h, l) = self.prefix.as_ref().expect("prefix sums prepared for the modified variance");
        Points { hi: h, lo: l }
    }

    /// Numerator and term count of estimator `est` at factor `m` over the whole record.
    pub fn sum(&self, est: Estimator, m: usize) -> SumN {
        let x = self.points();
        let g = &self.series.gaps;
        let f = est.family();
        let stride = if f.overlapping { 1 } else { m };
        let inner = if f.modified {
            hadamard_sum(self.prefix_points(), g, m, 1, true) // third differences of the prefix sums
        } else if f.order == 3 {
            hadamard_sum(x, g, m, stride, false)
        } else {
            allan_sum(x, g, m, stride)
        };
        if f.total {
            let refl = total_reflected_sum(x, g, m);
            SumN { sum: inner.sum + refl.sum, n: inner.n + refl.n }
        } else {
            inner
        }
    }

    /// Variance from a numerator at factor m.
    pub fn variance(&self, est: Estimator, m: usize, s: SumN) -> f64 {
        variance_from(est, m, self.series.tau0, self.series.unit2, s)
    }
}

/// Normalises a numerator into the estimator's variance (rate unit squared).
pub fn variance_from(est: Estimator, m: usize, tau0: f64, unit2: f64, s: SumN) -> f64 {
    if s.n == 0 {
        return f64::NAN;
    }
    let mf = m as f64;
    let n = s.n as f64;
    let f = est.family();
    // the denominators: 2 m^4 n (modified: m differences averaged, squared), else 2 m^2 n for
    // second differences and 6 m^2 n for third
    let den = if f.modified { 2.0 * mf.powi(4) * n } else { (if f.order == 3 { 6.0 } else { 2.0 }) * mf * mf * n };
    if f.scaled_by_tau {
        // TVAR = tau^2 MVAR / 3 (the time deviation)
        let tau = mf * tau0;
        return tau * tau * unit2 * s.sum / den / 3.0;
    }
    unit2 * s.sum / den
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The term counts and largest factors written out per estimator (NIST SP 1065), against
    /// which the family formulas are checked.
    fn written_out(e: Estimator, n: usize, m: usize) -> (usize, usize) {
        let terms = if m == 0 || n == 0 {
            0
        } else {
            match e {
                Estimator::Oadev => n.saturating_sub(2 * m),
                Estimator::Adev => ((n - 1) / m).saturating_sub(1),
                Estimator::Mdev | Estimator::Tdev => (n + 1).saturating_sub(3 * m),
                Estimator::Ohdev => n.saturating_sub(3 * m),
                Estimator::Hdev => ((n - 1) / m).saturating_sub(2),
                Estimator::Totdev => if m <= n - 1 && n >= 3 { n - 2 } else { 0 },
            }
        };
        let max = if n < 3 {
            0
        } else {
            match e {
                Estimator::Oadev => (n - 2) / 2,
                Estimator::Adev | Estimator::Mdev | Estimator::Tdev => (n - 1) / 3,
                Estimator::Ohdev => (n - 2) / 3,
                Estimator::Hdev => (n - 1) / 4,
                Estimator::Totdev => if n >= 4 { n / 2 } else { 0 },
            }
        };
        (terms, max)
    }

    #[test]
    fn the_family_table_gives_each_estimators_counts() {
        for (i, e) in Estimator::ALL.iter().enumerate() {
            assert_eq!(SPECS[i].estimator, *e);
            assert_eq!(Estimator::parse(e.name()).unwrap(), *e);
            for n in 0..160 {
                assert_eq!(e.max_m(n), written_out(*e, n, 0).1, "{} n={n}", e.name());
                for m in 0..=n + 1 {
                    assert_eq!(e.terms(n, m), written_out(*e, n, m).0, "{} n={n} m={m}", e.name());
                }
            }
        }
        assert!(Estimator::parse("allan").is_err());
        use Estimator::*;
        let interiors: Vec<Estimator> = Estimator::ALL.iter().map(|e| e.overlapping_interior()).collect();
        assert_eq!(interiors, vec![Oadev, Oadev, Mdev, Tdev, Ohdev, Ohdev, Oadev]);
    }

}
