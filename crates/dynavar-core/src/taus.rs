//! Tau grids: which averaging factors `m` (tau = m tau0) an estimator is evaluated at.

use crate::error::{CoreError, Result};

/// How the caller names the taus.
#[derive(Debug, Clone, PartialEq)]
pub enum TauSpec {
    /// m = 1, 2, 4, 8, ...
    Octave,
    /// m = 1, 2, 4, 10, 20, 40, 100, ...
    Decade,
    /// every m
    All,
    /// explicit averaging times in seconds, rounded to the nearest m
    Seconds(Vec<f64>),
}

impl TauSpec {
    /// Parses a keyword (`"octave"`, `"decade"`, `"all"`).
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "octave" => Ok(TauSpec::Octave),
            "decade" => Ok(TauSpec::Decade),
            "all" => Ok(TauSpec::All),
            other => Err(CoreError::invalid(
                "taus",
                format!("{other:?}"),
                "is not one of 'octave', 'decade', 'all' (or give averaging times in seconds)",
            )),
        }
    }

    /// Checks explicit taus (seconds): each must be finite and > 0.
    pub fn seconds(taus: Vec<f64>) -> Result<Self> {
        if taus.is_empty() {
            return Err(CoreError::invalid("taus", "[]", "is empty"));
        }
        for (i, &t) in taus.iter().enumerate() {
            if !t.is_finite() || t <= 0.0 {
                return Err(CoreError::InvalidArgument {
                    name: "taus",
                    value: format!("[{i}] = {t}"),
                    reason: "must be finite and > 0 (seconds)".into(),
                });
            }
        }
        Ok(TauSpec::Seconds(taus))
    }

    /// The sorted, distinct averaging factors `1 <= m <= max_m` this spec names.
    pub fn factors(&self, tau0: f64, max_m: usize) -> Vec<usize> {
        let mut ms: Vec<usize> = match self {
            TauSpec::Octave => {
                let mut v = Vec::new();
                let mut m = 1usize;
                while m <= max_m {
                    v.push(m);
                    m = match m.checked_mul(2) {
                        Some(x) => x,
                        None => break,
                    };
                }
                v
            }
            TauSpec::Decade => {
                let mut v = Vec::new();
                let mut dec = 1usize;
                'outer: loop {
                    for k in [1usize, 2, 4] {
                        match dec.checked_mul(k) {
                            Some(m) if m <= max_m => v.push(m),
                            _ => break 'outer,
                        }
                    }
                    dec = match dec.checked_mul(10) {
                        Some(x) => x,
                        None => break,
                    };
                }
                v
            }
            TauSpec::All => (1..=max_m).collect(),
            TauSpec::Seconds(t) => t
                .iter()
                .map(|&s| (s / tau0).round())
                .filter(|&m| m >= 1.0 && m <= max_m as f64)
                .map(|m| m as usize)
                .collect(),
        };
        ms.sort_unstable();
        ms.dedup();
        ms
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids() {
        assert_eq!(TauSpec::Octave.factors(1.0, 40), vec![1, 2, 4, 8, 16, 32]);
        assert_eq!(TauSpec::Decade.factors(1.0, 450), vec![1, 2, 4, 10, 20, 40, 100, 200, 400]);
        assert_eq!(TauSpec::All.factors(1.0, 4), vec![1, 2, 3, 4]);
        let s = TauSpec::seconds(vec![0.3, 1.0, 1.04, 0.1, 7.0]).unwrap();
        // rate 10 Hz: 3, 10, 10 (dup), 1, 70 (beyond 50: dropped)
        assert_eq!(s.factors(0.1, 50), vec![1, 3, 10]);
        assert!(TauSpec::seconds(vec![1.0, -2.0]).is_err());
        assert!(TauSpec::seconds(vec![f64::NAN]).is_err());
        assert!(TauSpec::parse("weekly").is_err());
    }
}
