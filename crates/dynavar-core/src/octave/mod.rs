//! Power-of-two (octave) factors on gap-free rate data, from block sums.
//!
//! For rate samples `z_r = y_r - mean(y)` and `m = 2^j`, write `S_m(i) = z_i + ... + z_{i+m-1}`
//! (in rate x samples, the units of [`crate::series`]). Then
//!
//! * the Allan term is `d2(i, m) = S_m(i + m) - S_m(i)`, the Hadamard term
//!   `d3(i, m) = S_m(i + 2m) - 2 S_m(i + m) + S_m(i)`;
//! * the modified variance's inner sum is `v(i) = T_m(i + m) - T_m(i)` with the triangle sums
//!   `T_m(i) = S_m(i) + ... + S_m(i + m - 1)`;
//! * and the levels double: `S_2m(i) = S_m(i) + S_m(i + m)`,
//!   `T_2m(i) = T_m(i) + 2 T_m(i + m) + T_m(i + 2m)`.
//!
//! **Small factors** (m <= 2^13) are computed level by level inside tiles of 2^17 output
//! positions (with a halo of up to 2^15 samples), so all of them come from one pass over the
//! input, out of the L2 cache; each level is built in place while its terms read the same
//! values, and the Allan levels go two at a time (`S_4m` straight from `S_m`). **Large
//! factors** (m >= 2^14: from there on a running term costs less than the tile pass's level
//! and the halo it needs) run a term along each block of 2^14 positions,
//! `d2(i+1) = d2(i) + z_{i+2m} - 2 z_{i+m} + z_i` (the MVAR inner sum with one more running
//! level), carried as segmented running sums ([`crate::running`]) whose 16 lanes each start
//! from an exact term (the Allan terms: from the prefix sums of fine blocks of 2^10 samples,
//! so the lanes form their increments from the samples as they go; the Hadamard and modified
//! terms: from the block's first term, exact block sums and first moments, and the lanes'
//! segment sums), so no rounding crosses a lane; the blocks run in chains that keep the input
//! chunks several of them read in the core's cache (`TaskOrder`). TOTVAR's mirror-image terms
//! at both ends run the same way ([`total_edges_all`]), their fine block sums taken from the
//! same tile pass.
//!
//! Block sums are local: a large value (an outlier, a step) only enters the terms that contain
//! it, and the bias is removed before anything is summed. The results agree with the exact
//! angle-based kernels to about 1e-13 relative (see the tests, with a bias, a drift and an
//! outlier); the dynamic engine keeps the exact kernels for its interior terms.

use crate::control::Control;
use crate::dd::{split, two_sum, Dd};
use crate::estimator::Estimator;
use crate::kernels::SumN;
use crate::running::{back_sums, lane_stride, running2_sum_sq, running_sum_sq, running_sum_sq_streams, write_increments, Increments, Three, LANES};
use crate::par::run_jobs;
use rayon::prelude::*;

mod edges;
mod large;
mod tiles;

pub use edges::{total_edges, total_edges_all};
use edges::*;
use large::*;
use tiles::*;

const SMALL_LOG: u32 = 13;
const TILE: usize = 1 << 17;
const HALO: usize = 1 << 15;

/// Whether the block-sum engine can evaluate `est` at `ms` on data without gaps.
pub fn applicable(est: Estimator, ms: &[usize]) -> bool {
    est.family().overlapping // the strided estimators take the exact kernels
        && !ms.is_empty()
        && ms.iter().all(|m| m.is_power_of_two())
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Allan,
    Hadamard,
    Modified,
}

fn kind(est: Estimator) -> Kind {
    let f = est.family();
    if f.modified {
        Kind::Modified
    } else if f.order == 3 {
        Kind::Hadamard
    } else {
        Kind::Allan // OADEV, and TOTDEV's interior
    }
}

/// Number of term positions at factor m for M rate samples (N = M + 1 points).
fn positions(k: Kind, m_samples: usize, m: usize) -> usize {
    let n = m_samples + 1;
    match k {
        Kind::Allan => n.saturating_sub(2 * m),
        Kind::Hadamard => n.saturating_sub(3 * m),
        Kind::Modified => (n + 1).saturating_sub(3 * m),
    }
}


/// The task order of [`large_levels`]. The factors go in groups of `group` consecutive ones
/// (they double, so a group spans a ratio of `2^(group-1)`); inside a group the blocks run in
/// chains of stride `k = m0 / BLOCK` (`m0` the group's smallest factor): block `b` at factor
/// `2^t m0` reads the input chunks `b`, `b + 2^t k`, `b + 2^(t+1) k` (and `b + 3 2^t k`), all on
/// `b`'s chain, so a chain step fetches one new chunk from memory and finds the others in the
/// core's cache (a chain's window is `2^group + 1` chunks of 128 KiB). Chains are cut into pieces
/// of at most `piece` blocks, which the threads share. The order changes nothing in the results:
/// each (block, factor) value is computed alone, and they are summed in block order.
#[derive(Clone, Copy)]
struct TaskOrder {
    group: usize,
    piece: usize,
}

impl TaskOrder {
    /// The measured best on the project machine (2 MiB of L2 per core): three factors per group
    /// (a window of 9 chunks for the Allan terms, 13 for the wider Hadamard and modified terms).
    const BEST: TaskOrder = TaskOrder { group: 3, piece: 64 };
}

/// Numerators and term counts of `est` at the power-of-two factors `ms` (ascending) on rate data
/// `y` without gaps. TOTVAR's result is its interior (Allan) part; the caller adds the
/// reflected terms.
pub fn sums(y: &[f64], mean: f64, est: Estimator, ms: &[usize]) -> Option<Vec<SumN>> {
    sums_ends(y, mean, est, ms, false, Control::none()).map(|r| r.0)
}

/// Fine block prefix sums from each end of the record: `left[b] = C(b FINE)` with `C(k)` the sum
/// of the first k samples (mean removed), `right[b]` the same for the last samples.
pub struct Ends {
    left: Vec<Dd>,
    right: Vec<Dd>,
}

/// [`sums`], and with `want_ends` the fine block prefix sums from both ends (for TOTVAR's
/// reflected terms), taken from the same pass: each fine block also sums its first `M mod FINE`
/// samples, which puts fine block boundaries counted from the right end on the same grid.
/// `mean` is the constant removed from every sample (any value near the data will do: the
/// statistics do not see it).
/// `None` when the record holds a NaN or an infinity (the tile pass notices; nothing else runs).
pub fn sums_ends(y: &[f64], mean: f64, est: Estimator, ms: &[usize], want_ends: bool, ctl: &Control) -> Option<(Vec<SumN>, Option<Ends>)> {
    sums_ends_in(y, mean, est, ms, want_ends, TaskOrder::BEST, ctl)
}

/// [`sums_ends`] with the large factors' tasks in the order `order`.
fn sums_ends_in(y: &[f64], mean: f64, est: Estimator, ms: &[usize], want_ends: bool, order: TaskOrder, ctl: &Control) -> Option<(Vec<SumN>, Option<Ends>)> {
    let k = kind(est);
    let m_samples = y.len();
    let small: Vec<(u32, usize)> = ms
        .iter()
        .enumerate()
        .filter(|(_, m)| **m <= 1 << SMALL_LOG)
        .map(|(i, m)| (m.trailing_zeros(), i))
        .collect();
    let top = small.last().map(|s| s.0).unwrap_or(0);
    let n_tiles = m_samples.div_ceil(TILE);
    let want_moment = k == Kind::Modified && ms.iter().any(|&m| m > 1 << SMALL_LOG);
    let head = if want_ends && !want_moment { m_samples % FINE } else { 0 };
    // once a tile has met a NaN or an inf the remaining tiles are skipped
    let bad = std::sync::atomic::AtomicBool::new(false);
    let outs: Vec<Option<TileOut>> = (0..n_tiles)
        .into_par_iter()
        .map_init(
            || (Vec::with_capacity(TILE + HALO), Vec::with_capacity(TILE + HALO)),
            |(s, t), ti| {
                if bad.load(std::sync::atomic::Ordering::Relaxed) || ctl.is_cancelled() {
                    return None;
                }
                let o = tile(y, mean, ti * TILE, k, &small, top, want_moment, head, s, t);
                if !o.finite {
                    bad.store(true, std::sync::atomic::Ordering::Relaxed);
                }
                Some(o)
            },
        )
        .collect();
    let outs: Vec<TileOut> = outs.into_iter().collect::<Option<Vec<_>>>()?;
    if !outs.iter().all(|o| o.finite) {
        return None;
    }
    let mut result = vec![SumN::default(); ms.len()];
    for (si, &(_, idx)) in small.iter().enumerate() {
        let mut acc = Dd::ZERO;
        for o in &outs {
            acc.add(o.sums[si]);
        }
        let m = ms[idx];
        result[idx] = SumN { sum: acc.value(), n: positions(k, m_samples, m) as u64 };
    }
    // prefix sums of the tiles' fine block sums and block first moments for the large factors
    let mut fp = Vec::with_capacity(outs.len() * FINES + 1);
    fp.push(Dd::ZERO);
    let mut pf = vec![Dd::ZERO];
    for o in &outs {
        for &b in &o.fine {
            let mut d = *fp.last().expect("non-empty");
            d.add_dd(b);
            fp.push(d);
        }
        for &mo in &o.moments {
            let mut f = *pf.last().expect("non-empty");
            f.add_dd(mo);
            pf.push(f);
        }
    }
    let large: Vec<(usize, usize)> = ms.iter().copied().enumerate().filter(|&(_, m)| m > 1 << SMALL_LOG).collect();
    let large_ms: Vec<usize> = large.iter().map(|&(_, m)| m).collect();
    for (&(idx, m), s) in large.iter().zip(large_levels(y, k, &large_ms, &fp, &pf, order, ctl)) {
        result[idx] = SumN { sum: s, n: positions(k, m_samples, m) as u64 };
    }
    let ends = (want_ends && !want_moment).then(|| {
        // C from the right at k FINE is C(M) - C(M - k FINE), and M - k FINE = (J - k) FINE + (M mod FINE)
        let heads: Vec<Dd> = outs.iter().flat_map(|o| o.heads.iter().copied()).collect();
        let j = m_samples / FINE;
        let at = |b: usize| {
            let mut c = fp[b];
            if m_samples % FINE > 0 {
                c.add_dd(heads[b]);
            }
            c
        };
        let total = at(j);
        let right = (0..=j).map(|b| total.sub(at(j - b))).collect();
        fp.truncate(j + 1);
        Ends { left: fp, right }
    });
    Some((result, ends))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::Prepared;
    use crate::series::{finite_mean, DataType, Series};
    use crate::testutil::lcg_normal;

    #[test]
    fn total_edges_equal_exact_reflections() {
        let y = crate::testutil::biased_drifting(5001, 3, 50.0, 1e-3);
        let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
        let x = crate::kernels::Points { hi: &s.hi, lo: &s.lo };
        let mean = finite_mean(&y);
        for m in [1usize, 2, 3, 64, 1000, 2500] {
            let want = crate::kernels::total_reflected(x, &s.gaps, 0, s.len(), m);
            let got = total_edges(&y, mean, m);
            assert_eq!(got.n, want.n, "m={m}");
            assert!((got.sum - want.sum).abs() <= 1e-11 * want.sum.max(1e-300), "m={m}: {} vs {}", got.sum, want.sum);
        }
    }

    #[test]
    fn block_started_edges_equal_exact_reflections() {
        // factors that are multiples of the block (block-started runs, both ends misaligned
        // with the record length) and one that is not; a drift, a bias and an outlier
        let n = 200_003;
        let mut y = crate::testutil::biased_drifting(n, 11, 1e4, 2e-3);
        y[n - 5000] = 1e8;
        let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
        let x = crate::kernels::Points { hi: &s.hi, lo: &s.lo };
        let mean = finite_mean(&y);
        let ms = [BLOCK, 2 * BLOCK, 3 * BLOCK, BLOCK + 7, 65_536, 99_000];
        let got = total_edges_all(&y, mean, &ms, None, Control::none());
        // the block prefix sums from the interior pass give the same sums
        let (_, ends) = sums_ends(&y, mean, Estimator::Totdev, &[1, 2], true, Control::none()).unwrap();
        let via = total_edges_all(&y, mean, &ms, ends, Control::none());
        for (a, b) in got.iter().zip(&via) {
            assert!((a.sum - b.sum).abs() <= 1e-13 * a.sum, "{} vs {}", a.sum, b.sum);
        }
        for (g, &m) in got.iter().zip(&ms) {
            let want = crate::kernels::total_reflected(x, &s.gaps, 0, s.len(), m);
            assert_eq!(g.n, want.n, "m={m}");
            assert!((g.sum - want.sum).abs() <= 1e-11 * want.sum, "m={m}: {} vs {}", g.sum, want.sum);
        }
    }

    #[test]
    fn allan_pair_equals_two_single_levels() {
        let base: Vec<f64> = lcg_normal(5000, 4).iter().map(|v| v + 1e3).collect();
        for m in [1usize, 2, 8, 64] {
            for (c1, c2, upto) in [(1000, 900, 1200), (1200, 1300, 700), (0, 1000, 1000), (1000, 0, 0), (37, 1001, 555)] {
                let mut a = base.clone();
                let (s1, s2) = allan_pair(&mut a, m, c1, c2, upto);
                let mut b = base.clone();
                let r1 = level::<0>(&mut b, m, c1, upto.max(c2) + 2 * m);
                let r2 = level::<0>(&mut b, 2 * m, c2, upto);
                assert_eq!(&a[..upto], &b[..upto], "m={m}: the level 4m differs");
                assert!((s1 - r1).abs() <= 1e-13 * r1.max(1e-300), "m={m}: {s1} vs {r1}");
                assert!((s2 - r2).abs() <= 1e-13 * r2.max(1e-300), "m={m}: {s2} vs {r2}");
            }
        }
    }

    #[test]
    fn large_factor_task_order_changes_nothing() {
        // five large factors (2^14 .. 2^18) in one or more groups, chains cut into pieces or not
        let n = 600_001;
        let y = crate::testutil::biased_drifting(n, 7, 1e4, 1e-3);
        let mean = finite_mean(&y);
        let ms: Vec<usize> = (0..20).map(|j| 1usize << j).collect();
        for est in [Estimator::Oadev, Estimator::Ohdev, Estimator::Mdev, Estimator::Totdev] {
            let ms: Vec<usize> = ms.iter().copied().filter(|&m| m <= est.max_m(n + 1)).collect();
            assert!(ms.iter().filter(|&&m| m > BLOCK).count() >= 3, "{est:?}: too few large factors");
            let want = sums_ends_in(&y, mean, est, &ms, false, TaskOrder { group: 1, piece: usize::MAX }, Control::none()).unwrap().0;
            for order in [TaskOrder::BEST, TaskOrder { group: 2, piece: 3 }, TaskOrder { group: 4, piece: 1 }] {
                let got = sums_ends_in(&y, mean, est, &ms, false, order, Control::none()).unwrap().0;
                for (g, w) in got.iter().zip(&want) {
                    assert_eq!((g.sum.to_bits(), g.n), (w.sum.to_bits(), w.n), "{est:?} group {} piece {}", order.group, order.piece);
                }
            }
        }
    }

    #[test]
    fn block_sums_equal_exact_kernels() {
        // 2^17 - 1 samples: the Allan terms at 2^15 fill exactly four blocks (the last block is
        // whole and its streams end at the record's last sample)
        for &n in &[1000usize, 70_001, 131_071, 300_000] {
            let mut y = crate::testutil::biased_drifting(n, n as u64, 1e3, 1e-4);
            if n > 1000 {
                y[n / 3] = 1e8; // an outlier: block sums keep it local
            }
            let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
            let prep = Prepared::new(&s, true).unwrap();
            let mean = finite_mean(&y);
            for est in [Estimator::Oadev, Estimator::Ohdev, Estimator::Mdev] {
                let max = est.max_m(s.len());
                let ms: Vec<usize> = (0..30).map(|j| 1usize << j).filter(|&m| m <= max).collect();
                let got = sums(&y, mean, est, &ms).unwrap();
                for (g, &m) in got.iter().zip(&ms) {
                    let want = prep.sum(est, m);
                    assert_eq!(g.n, want.n, "{est:?} n={n} m={m}");
                    assert!((g.sum - want.sum).abs() <= 1e-10 * want.sum, "{est:?} n={n} m={m}: {} vs {}", g.sum, want.sum);
                }
            }
        }
    }
}
