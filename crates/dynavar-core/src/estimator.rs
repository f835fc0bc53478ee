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

use crate::control::Control;
use crate::error::{CoreError, Result};
use crate::kernels::{allan_sum, hadamard_sum, total_reflected_sum, Points, SumN};
use crate::series::{DataType, Series};
use crate::taus::TauSpec;
use rayon::prelude::*;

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
    pub prefix: Option<(Vec<f64>, Vec<f64>)>,
}

impl<'a> Prepared<'a> {
    pub fn new(series: &'a Series, with_prefix: bool) -> Self {
        Prepared { series, prefix: if with_prefix { Some(series.prefix()) } else { None } }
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
        match est {
            Estimator::Oadev => allan_sum(x, g, m, 1),
            Estimator::Adev => allan_sum(x, g, m, m),
            Estimator::Ohdev => hadamard_sum(x, g, m, 1, false),
            Estimator::Hdev => hadamard_sum(x, g, m, m, false),
            Estimator::Mdev | Estimator::Tdev => hadamard_sum(self.prefix_points(), g, m, 1, true),
            Estimator::Totdev => {
                let inner = allan_sum(x, g, m, 1);
                let refl = total_reflected_sum(x, g, m);
                SumN { sum: inner.sum + refl.sum, n: inner.n + refl.n }
            }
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
    match est {
        Estimator::Oadev | Estimator::Adev | Estimator::Totdev => unit2 * s.sum / (2.0 * mf * mf * n),
        Estimator::Ohdev | Estimator::Hdev => unit2 * s.sum / (6.0 * mf * mf * n),
        Estimator::Mdev => unit2 * s.sum / (2.0 * mf.powi(4) * n),
        Estimator::Tdev => {
            let tau = mf * tau0;
            tau * tau * unit2 * s.sum / (2.0 * mf.powi(4) * n) / 3.0
        }
    }
}

/// Evaluates `est` on a prepared record at the factors `ms`; results with fewer than 2 terms are
/// dropped (and listed in `dropped`).
pub fn evaluate(prep: &Prepared<'_>, est: Estimator, ms: &[usize]) -> StaticOutput {
    evaluate_ctl(prep, est, ms, Control::none()).expect("a control nobody cancels")
}

/// [`evaluate`] that counts one unit of `ctl`'s progress per factor and stops once `ctl` is
/// cancelled (each factor is one pass over the record: a check at most that much work apart).
pub fn evaluate_ctl(prep: &Prepared<'_>, est: Estimator, ms: &[usize], ctl: &Control) -> Result<StaticOutput> {
    ctl.add_total(ms.len() as u64);
    let sums: Vec<SumN> = ms
        .par_iter()
        .map(|&m| {
            if ctl.is_cancelled() {
                return SumN::default();
            }
            let s = prep.sum(est, m);
            ctl.advance(1);
            s
        })
        .collect();
    ctl.check()?;
    Ok(StaticOutput::from_sums(est, ms, prep.series.tau0, prep.series.unit2, &sums))
}

/// Output of a static estimator.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StaticOutput {
    /// Averaging factors.
    pub m: Vec<usize>,
    /// Averaging times in seconds.
    pub taus: Vec<f64>,
    /// Deviations (square roots of the variances).
    pub devs: Vec<f64>,
    /// Terms behind each value.
    pub ns: Vec<u64>,
    /// Factors asked for whose values were dropped: fewer than 2 terms free of missing samples.
    pub dropped: Vec<usize>,
}

impl StaticOutput {
    /// Deviations from numerators: one entry per factor with at least 2 terms, the others in
    /// `dropped`.
    pub fn from_sums(est: Estimator, ms: &[usize], tau0: f64, unit2: f64, sums: &[SumN]) -> Self {
        let mut out = StaticOutput::default();
        for (&m, &s) in ms.iter().zip(sums) {
            if s.n < 2 {
                out.dropped.push(m);
                continue;
            }
            out.m.push(m);
            out.taus.push(m as f64 * tau0);
            out.devs.push(variance_from(est, m, tau0, unit2, s).sqrt());
            out.ns.push(s.n);
        }
        out
    }

    /// Multiplies every deviation by `2^e` (undoing [`crate::series::normalised`]).
    fn rescaled(mut self, e: i32) -> Self {
        if e != 0 {
            for d in &mut self.devs {
                *d = crate::series::times_pow2(*d, e);
            }
        }
        self
    }
}

/// Whether a numerator of the block-sum path is trustworthy as computed: finite (an overflow
/// anywhere becomes inf or NaN and propagates) and far from the subnormal range (where squares
/// of tiny differences lose digits or vanish). Otherwise the checked path, which scales the data
/// by a power of two first, computes it again.
fn in_range(s: &SumN) -> bool {
    const LO: f64 = 1.0 / 4.149515568880993e180; // 2^-600
    const HI: f64 = 4.149515568880993e180; // 2^600
    s.n < 2 || (s.sum.is_finite() && (LO..=HI).contains(&s.sum))
}

/// The static estimator `est` on `data` (rate or angle samples at `rate` Hz) at the taus `spec`
/// names. Gap-free rate data at power-of-two factors (the octave grid) take the block-sum path
/// of [`crate::octave`], which needs no angle series; everything else (and any result of that
/// path that over- or underflowed) prepares the exact angle series, from the data scaled into a
/// safe range by a power of two ([`crate::series::normalised`]: exact), and runs the kernels.
/// The work stops with [`CoreError::Cancelled`] once `ctl` is cancelled.
pub fn compute_data(data: &[f64], rate: f64, dt: DataType, est: Estimator, spec: &TauSpec, ctl: &Control) -> Result<StaticOutput> {
    let tau0 = crate::series::check_rate(rate)?;
    if dt == DataType::Rate {
        let n = data.len() + 1;
        let max_m = est.max_m(n);
        let ms = spec.factors(tau0, max_m);
        // the block-sum path removes a constant near the data (the statistics do not see it: the
        // mean of a sparse subsample, so that no single sample, an outlier say, sets it) and
        // notices NaN and inf itself; records with either take the checked path below
        let stride = (data.len() / 4096).max(1);
        let picks = data.len().div_ceil(stride);
        let offset = data.iter().step_by(stride).sum::<f64>() / picks.max(1) as f64;
        let total = est == Estimator::Totdev;
        let fast = if max_m > 0 && offset.is_finite() && crate::octave::applicable(est, &ms) {
            crate::octave::sums_ends(data, offset, est, &ms, total, ctl)
        } else {
            None
        };
        ctl.check()?;
        if let Some((sums, ends)) = fast {
            let sums: Vec<SumN> = if total {
                let edges = crate::octave::total_edges_all(data, offset, &ms, ends, ctl);
                sums.into_iter().zip(edges).map(|(s, r)| SumN { sum: s.sum + r.sum, n: s.n + r.n }).collect()
            } else {
                sums
            };
            ctl.check()?;
            if sums.iter().all(in_range) {
                return Ok(StaticOutput::from_sums(est, &ms, tau0, 1.0, &sums));
            }
        }
    }
    let scan = crate::series::scan_mean(data)?;
    let (x, e) = crate::series::normalised(data, scan);
    let scan = if e == 0 { scan } else { crate::series::scan_mean(&x)? };
    let series = Series::from_scan(&x, tau0, dt, scan);
    Ok(compute_ctl(&series, est, spec, ctl)?.rescaled(e))
}

/// The static estimator `est` on `series` at the taus `spec` names.
pub fn compute(series: &Series, est: Estimator, spec: &TauSpec) -> Result<StaticOutput> {
    compute_ctl(series, est, spec, Control::none())
}

/// [`compute`] under a [`Control`].
pub fn compute_ctl(series: &Series, est: Estimator, spec: &TauSpec, ctl: &Control) -> Result<StaticOutput> {
    let n = series.len();
    let max_m = est.max_m(n);
    if max_m == 0 {
        return Err(CoreError::TooShort {
            what: format!("{} needs more data", est.name()),
            have: series.n_input,
            need: est.min_points() - usize::from(series.data_type == crate::series::DataType::Rate),
        });
    }
    let ms = spec.factors(series.tau0, max_m);
    let prep = Prepared::new(series, est.needs_prefix());
    evaluate_ctl(&prep, est, &ms, ctl)
}

#[cfg(test)]
mod tests {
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
    }

    use super::*;
    use crate::series::DataType;
    use crate::testutil::{lcg_normal, naive_d2, naive_mod, naive_tot};

    #[test]
    fn deviations_scale_exactly_with_the_data_over_the_whole_range() {
        // integer (quantised) samples times any power of two are exact, down to subnormals; the
        // deviation of the scaled record must be the scaled deviation (block-sum path, exact
        // path with a gap, angle data)
        let y: Vec<f64> = lcg_normal(70_001, 5).iter().map(|v| (v * 500.0).round() + 3000.0).collect();
        let mut gappy = y.clone();
        gappy[1234] = f64::NAN;
        for (data, dt) in [(&y, DataType::Rate), (&gappy, DataType::Rate), (&y, DataType::Angle)] {
            for est in Estimator::ALL {
                for spec in [TauSpec::Octave, TauSpec::Seconds(vec![3.0, 50.0, 700.0])] {
                    let base = compute_data(data, 1.0, dt, est, &spec, Control::none()).unwrap();
                    for k in [-1060, -900, -200, 300, 900, 1000] {
                        let yc: Vec<f64> = data.iter().map(|v| crate::series::times_pow2(*v, k)).collect();
                        let got = compute_data(&yc, 1.0, dt, est, &spec, Control::none()).unwrap();
                        assert_eq!(got.ns, base.ns, "{est:?} {dt:?} 2^{k}");
                        for (g, b) in got.devs.iter().zip(&base.devs) {
                            let want = crate::series::times_pow2(*b, k);
                            assert!((g - want).abs() <= 1e-12 * want, "{est:?} {dt:?} 2^{k}: {g} vs {want}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_cancelled_control_stops_every_path() {
        let y = lcg_normal(300_000, 2);
        let ctl = Control::new();
        ctl.cancel();
        for est in Estimator::ALL {
            for spec in [TauSpec::Octave, TauSpec::All] {
                assert_eq!(compute_data(&y, 1.0, DataType::Rate, est, &spec, &ctl), Err(CoreError::Cancelled), "{est:?}");
            }
        }
    }

    #[test]
    fn block_sum_path_equals_exact_path_with_outliers_and_gaps() {
        // an outlier as the very first sample, a bias and a drift: the block-sum path (octave,
        // rate data) agrees with the exact angle path; with a NaN or an inf the checked path runs
        let mut y = crate::testutil::biased_drifting(100_003, 8, 1e4, 1e-3);
        y[0] = 1e9;
        y[77_777] = -1e7;
        let series = Series::new(&y, 4.0, DataType::Rate).unwrap();
        for est in [Estimator::Oadev, Estimator::Mdev, Estimator::Totdev, Estimator::Ohdev] {
            let fast = compute_data(&y, 4.0, DataType::Rate, est, &TauSpec::Octave, Control::none()).unwrap();
            let exact = compute(&series, est, &TauSpec::Octave).unwrap();
            assert_eq!(fast.m, exact.m);
            assert_eq!(fast.ns, exact.ns);
            for (a, b) in fast.devs.iter().zip(&exact.devs) {
                assert!((a - b).abs() <= 1e-10 * b, "{est:?}: {a} vs {b}");
            }
        }
        let mut gappy = y.clone();
        gappy[5000] = f64::NAN;
        let g = compute_data(&gappy, 4.0, DataType::Rate, Estimator::Oadev, &TauSpec::Octave, Control::none()).unwrap();
        let want = compute(&Series::new(&gappy, 4.0, DataType::Rate).unwrap(), Estimator::Oadev, &TauSpec::Octave).unwrap();
        assert_eq!(g, want);
        let mut bad = y;
        bad[90_000] = f64::INFINITY;
        assert_eq!(compute_data(&bad, 4.0, DataType::Rate, Estimator::Oadev, &TauSpec::Octave, Control::none()), Err(CoreError::NonFinite { index: 90_000, value: f64::INFINITY }));
    }

    fn pts(s: &Series) -> Vec<f64> {
        (0..s.len()).map(|p| s.point(p).value()).collect()
    }

    #[test]
    fn term_counts_match_definitions() {
        let n = 1001;
        assert_eq!(Estimator::Oadev.terms(n, 10), 981);
        assert_eq!(Estimator::Adev.terms(n, 10), 99);
        assert_eq!(Estimator::Mdev.terms(n, 10), 972);
        assert_eq!(Estimator::Ohdev.terms(n, 10), 971);
        assert_eq!(Estimator::Hdev.terms(n, 10), 98);
        assert_eq!(Estimator::Totdev.terms(n, 10), 999);
        assert_eq!(Estimator::Oadev.max_m(n), 499);
        assert_eq!(Estimator::Mdev.max_m(n), 333);
        assert_eq!(Estimator::Totdev.max_m(n), 500);
        // the closed forms are the last m with at least two terms
        for n in 3..300 {
            for est in Estimator::ALL {
                if est == Estimator::Totdev {
                    continue;
                }
                let mm = est.max_m(n);
                assert!(mm == 0 || est.terms(n, mm) >= 2, "{est:?} {n}");
                assert!(est.terms(n, mm + 1) < 2, "{est:?} {n}");
            }
        }
    }

    #[test]
    fn modified_and_total_match_naive() {
        for &n in &[9usize, 100, 1001, 40_000] {
            let y = lcg_normal(n, n as u64);
            let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
            let x = pts(&s);
            let prep = Prepared::new(&s, true);
            for &m in &[1usize, 2, 3, 7, 33, 100, 400] {
                let got = prep.sum(Estimator::Mdev, m);
                let (want, wn) = if 3 * m <= x.len() { naive_mod(&x, m) } else { (0.0, 0) };
                assert_eq!(got.n, wn, "mdev n={n} m={m}");
                if wn > 0 {
                    assert!((got.sum - want).abs() <= 1e-11 * want, "mdev n={n} m={m} {} {}", got.sum, want);
                }
                if m <= x.len() - 1 {
                    let got = prep.sum(Estimator::Totdev, m);
                    let (want, wn) = naive_tot(&x, m);
                    assert_eq!(got.n, wn);
                    assert!((got.sum - want).abs() <= 1e-11 * want, "totdev n={n} m={m}");
                }
            }
        }
    }

    #[test]
    fn oadev_at_m1_equals_adev_and_scaling_and_offset() {
        let y = lcg_normal(5000, 3);
        let s = Series::new(&y, 2.0, DataType::Rate).unwrap();
        let a = compute(&s, Estimator::Adev, &TauSpec::Octave).unwrap();
        let o = compute(&s, Estimator::Oadev, &TauSpec::Octave).unwrap();
        assert_eq!(a.devs[0], o.devs[0]);
        let y2: Vec<f64> = y.iter().map(|v| 3.5 * v + 1e6).collect();
        let s2 = Series::new(&y2, 2.0, DataType::Rate).unwrap();
        for est in Estimator::ALL {
            let r1 = compute(&s, est, &TauSpec::Octave).unwrap();
            let r2 = compute(&s2, est, &TauSpec::Octave).unwrap();
            assert_eq!(r1.ns, r2.ns);
            for (d1, d2) in r1.devs.iter().zip(&r2.devs) {
                assert!((d2 / d1 - 3.5).abs() < 1e-9, "{est:?}");
            }
        }
    }

    #[test]
    fn gaps_skip_touching_terms() {
        let mut y = lcg_normal(300, 11);
        y[50] = f64::NAN;
        y[51] = f64::NAN;
        y[200] = f64::NAN;
        let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
        // naive: rate-domain OAVAR with explicit skipping
        for m in [1usize, 4, 9] {
            let mut sum = 0.0;
            let mut cnt = 0u64;
            for i in 0..=(y.len() - 2 * m) {
                let w = &y[i..i + 2 * m];
                if w.iter().any(|v| v.is_nan()) {
                    continue;
                }
                let a: f64 = w[..m].iter().sum::<f64>();
                let b: f64 = w[m..].iter().sum::<f64>();
                sum += (b - a) * (b - a);
                cnt += 1;
            }
            let got = Prepared::new(&s, false).sum(Estimator::Oadev, m);
            assert_eq!(got.n, cnt);
            assert!((got.sum - sum).abs() < 1e-10 * sum);
        }
        let _ = naive_d2;
    }
}
