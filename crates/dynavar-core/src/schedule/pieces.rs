//! Long records evaluated in pieces of window starts (see [`super::Schedule::evaluate`]).

use super::Window;
use crate::control::Control;
use crate::dynamic::{evaluate_data, DynamicOutput};
use crate::error::{CoreError, Result};
use crate::series::DataType;
use crate::Estimator;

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
    let tau0 = crate::series::check_rate(rate)?;
    let mut taus: Vec<f64> = ms.iter().map(|&m| m as f64 * tau0).collect();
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
        let out = evaluate_span(&data[lo..hi], rate, dt, est, ms, &local, ctl)?;
        taus = out.taus;
        for (k, &e) in run.iter().enumerate() {
            devs[e * t..(e + 1) * t].copy_from_slice(&out.devs[k * t..(k + 1) * t]);
            ns[e * t..(e + 1) * t].copy_from_slice(&out.ns[k * t..(k + 1) * t]);
        }
        a = b;
    }
    Ok(DynamicOutput { m: ms.to_vec(), taus, devs, ns })
}

/// [`evaluate_data`] on a span of a record (a piece, or a stream's buffer): a span whose every
/// sample is missing gives its windows no value (NaN, 0 terms), as the whole record would, instead
/// of refusing.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_span(span: &[f64], rate: f64, dt: DataType, est: Estimator, ms: &[usize], windows: &[Window], ctl: &Control) -> Result<DynamicOutput> {
    match evaluate_data(span, rate, dt, est, ms, windows, ctl) {
        Err(CoreError::NoFiniteData { .. }) => {
            let tau0 = crate::series::check_rate(rate)?;
            let cells = windows.len() * ms.len();
            Ok(DynamicOutput { m: ms.to_vec(), taus: ms.iter().map(|&m| m as f64 * tau0).collect(), devs: vec![f64::NAN; cells], ns: vec![0; cells] })
        }
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schedule::{adaptive, Adaptive};
    use crate::testutil::lcg_normal;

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

}
