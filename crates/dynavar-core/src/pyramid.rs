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
//! **Small factors** (m <= 2^14) are computed level by level inside tiles of 2^15 output
//! positions (with a halo of 2^16 samples), so all of them come from one pass over the input,
//! out of the L2 cache. **Large factors** slide a running term along each tile,
//! `d2(i+1) = d2(i) + z_{i+2m} - 2 z_{i+m} + z_i` (the MVAR inner sum with one more running
//! level), started at each tile from exact block sums (and first moments, for the triangle sums)
//! and carried with error-free additions, so no rounding crosses a tile.
//!
//! Block sums are local: a large value (an outlier, a step) only enters the terms that contain
//! it, and the bias is removed before anything is summed. The results agree with the exact
//! angle-based kernels to about 1e-13 relative on white noise (see the tests); the dynamic engine
//! keeps the exact kernels.

use crate::dd::{two_sum, Dd};
use crate::estimator::Estimator;
use crate::kernels::{lanes_sum_sq, SumN};
use rayon::prelude::*;

const SMALL_LOG: u32 = 14;
const TILE: usize = 1 << 15;
const HALO: usize = 1 << 16;

/// Whether the pyramid can evaluate `est` at `ms` on data without gaps.
pub fn applicable(est: Estimator, ms: &[usize]) -> bool {
    matches!(est, Estimator::Oadev | Estimator::Mdev | Estimator::Tdev | Estimator::Ohdev | Estimator::Totdev)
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
    match est {
        Estimator::Oadev | Estimator::Totdev => Kind::Allan,
        Estimator::Ohdev => Kind::Hadamard,
        _ => Kind::Modified,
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

/// Per-tile results: one numerator per requested small level, the tile's block sum and first
/// moment.
struct TileOut {
    sums: Vec<f64>,
    /// sums and first moments (about each quarter's start) of the tile's four quarters
    blocks: [Dd; 4],
    moments: [Dd; 4],
}

/// Quarter of a tile: the granularity of the block sums that start the sliding loops.
const QB: usize = TILE / 4;

/// Sum and first moment `sum_q q z_q` of a block, error-free: the moment as
/// `sum_{k=1}^{B-1} (D - C(k))` with the running prefix C, so no product is rounded.
fn block_stats(z: &[f64], want_moment: bool) -> (Dd, Dd) {
    let (mut bh, mut bl) = (0.0f64, 0.0f64);
    for &v in z {
        run_add(&mut bh, &mut bl, v, 0.0);
    }
    let block = Dd::new(bh, bl);
    if !want_moment || z.is_empty() {
        return (block, Dd::ZERO);
    }
    let (mut ch, mut cl) = (0.0f64, 0.0f64);
    let (mut sh, mut sl) = (0.0f64, 0.0f64);
    for &v in &z[..z.len() - 1] {
        run_add(&mut ch, &mut cl, v, 0.0);
        run_add(&mut sh, &mut sl, ch, cl);
    }
    let k = (z.len() - 1) as f64; // a small integer: k * (26-bit half) is exact
    let split = 134217729.0 * block.hi;
    let b_hi = split - (split - block.hi);
    let b_lo = block.hi - b_hi;
    let mut m = Dd::ZERO;
    m.add(k * b_hi);
    m.add(k * b_lo);
    m.add(k * block.lo);
    m.add(-sh);
    m.add(-sl);
    (block, m)
}

#[allow(clippy::too_many_arguments)]
fn tile(y: &[f64], mean: f64, a: usize, k: Kind, small: &[(u32, usize)], top: u32, want_moment: bool, s: &mut Vec<f64>, t: &mut Vec<f64>) -> TileOut {
    let m_samples = y.len();
    let len = (TILE + HALO).min(m_samples - a);
    s.clear();
    s.extend(y[a..a + len].iter().map(|v| v - mean));
    let own = TILE.min(m_samples - a);
    let mut blocks = [Dd::ZERO; 4];
    let mut moments = [Dd::ZERO; 4];
    for qi in 0..4 {
        let lo = (qi * QB).min(own);
        let hi = ((qi + 1) * QB).min(own);
        let (b, mo) = block_stats(&s[lo..hi], want_moment);
        blocks[qi] = b;
        moments[qi] = mo;
    }
    let mut sums = vec![0.0; small.len()];
    if k == Kind::Modified {
        t.clear();
        t.extend_from_slice(s);
    }
    let mut valid_s = len;
    let mut valid_t = len;
    let mut next = 0;
    // samples each level must still provide for the levels above it: TILE + (reach of the top
    // level's terms) + the doublings in between
    let reach = |j: u32| -> usize {
        let top_m = 1usize << top;
        let term = match k {
            Kind::Allan => top_m,
            Kind::Hadamard => 2 * top_m,
            Kind::Modified => top_m,
        };
        let mut need = TILE + term;
        for l in (j + 1..=top).rev() {
            need += if k == Kind::Modified { 2 << (l - 1) } else { 1 << (l - 1) };
        }
        need
    };
    for j in 0..=top {
        let m = 1usize << j;
        let wanted = next < small.len() && small[next].0 == j;
        let cnt = if wanted {
            let n_pos = positions(k, m_samples, m);
            if n_pos > a { (n_pos - a).min(TILE) } else { 0 }
        } else {
            0
        };
        if k == Kind::Allan && j < top && m >= 8 {
            // fused: the term S(q+m) - S(q) and the next level S(q) + S(q+m) read the same values
            let upto = valid_s.saturating_sub(m).min(reach(j));
            let mut acc = 0.0;
            let mut c = 0;
            while c < upto.max(cnt) {
                let w = m.min(upto.max(cnt) - c);
                let (head, tail) = s.split_at_mut(c + m);
                let dst = &mut head[c..c + w];
                let r1 = &tail[..w];
                let both = cnt.saturating_sub(c).min(upto.saturating_sub(c)).min(w);
                let mut lanes = [0.0f64; 8];
                let full = both - both % 8;
                let mut q = 0;
                while q < full {
                    for (l, lane) in lanes.iter_mut().enumerate() {
                        let (x, y) = (dst[q + l], r1[q + l]);
                        let d = y - x;
                        *lane += d * d;
                        dst[q + l] = x + y;
                    }
                    q += 8;
                }
                for q in full..both {
                    let (x, y) = (dst[q], r1[q]);
                    lanes[0] += (y - x) * (y - x);
                    dst[q] = x + y;
                }
                // what is left of the block: terms only, or updates only
                for q in both..cnt.saturating_sub(c).min(w) {
                    lanes[1] += (r1[q] - dst[q]) * (r1[q] - dst[q]);
                }
                for q in both..upto.saturating_sub(c).min(w) {
                    dst[q] += r1[q];
                }
                acc += ((lanes[0] + lanes[4]) + (lanes[1] + lanes[5])) + ((lanes[2] + lanes[6]) + (lanes[3] + lanes[7]));
                c += w;
            }
            if wanted {
                sums[next] = acc;
                next += 1;
            }
            valid_s = upto;
            continue;
        }
        if wanted {
            sums[next] = if cnt == 0 { 0.0 } else { match k {
                Kind::Allan => {
                    let (s0, s1) = (&s[..cnt], &s[m..m + cnt]);
                    lanes_sum_sq(cnt, |q| s1[q] - s0[q])
                }
                Kind::Hadamard => {
                    let (s0, s1, s2) = (&s[..cnt], &s[m..m + cnt], &s[2 * m..2 * m + cnt]);
                    lanes_sum_sq(cnt, |q| (s2[q] - 2.0 * s1[q]) + s0[q])
                }
                Kind::Modified => {
                    let (t0, t1) = (&t[..cnt], &t[m..m + cnt]);
                    lanes_sum_sq(cnt, |q| t1[q] - t0[q])
                }
            } };
            next += 1;
        }
        if j == top {
            break;
        }
        // next level in place (reads ahead, so ascending order is safe)
        let need = reach(j);
        if k == Kind::Modified {
            let upto = valid_t.saturating_sub(2 * m).min(need);
            // blocks of m: the values read (q + m, q + 2m) are not yet overwritten
            let mut c = 0;
            while c < upto {
                let w = m.min(upto - c);
                let (head, tail) = t.split_at_mut(c + m);
                let dst = &mut head[c..c + w];
                let (r1, r2) = (&tail[..w], &tail[m..m + w]);
                for q in 0..w {
                    dst[q] = (dst[q] + 2.0 * r1[q]) + r2[q];
                }
                c += w;
            }
            valid_t = upto;
        } else {
            let upto = valid_s.saturating_sub(m).min(need);
            let mut c = 0;
            while c < upto {
                let w = m.min(upto - c);
                let (head, tail) = s.split_at_mut(c + m);
                for (d, r) in head[c..c + w].iter_mut().zip(&tail[..w]) {
                    *d += *r;
                }
                c += w;
            }
            valid_s = upto;
        }
    }
    TileOut { sums, blocks, moments }
}

/// Exact-ish running addition of `x` (double-double, lo not renormalised).
#[inline(always)]
fn run_add(h: &mut f64, l: &mut f64, x: f64, xe: f64) {
    let (s, e) = two_sum(*h, x);
    *h = s;
    *l += e + xe;
}

/// `z_{i+3m} - 3 z_{i+2m} + 3 z_{i+m} - z_i` exactly, as (value, error).
#[inline(always)]
fn inc3(z0: f64, z1: f64, z2: f64, z3: f64) -> (f64, f64) {
    let (a, ea) = two_sum(z3, -z0);
    let (b, eb) = two_sum(z1, -z2);
    let (b3, eb3) = two_sum(2.0 * b, b);
    let (s, es) = two_sum(a, b3);
    (s, ea + 3.0 * eb + eb3 + es)
}

/// One running term per quarter of a tile: started from block sums by `start_at`, advanced by
/// the exact increment `inc(i)`; returns the four sums of squares.
#[inline(always)]
fn single(start: &[usize; 4], cnt: &[usize; 4], start_at: impl Fn(usize) -> Dd, inc: impl Fn(usize) -> (f64, f64)) -> [f64; 4] {
    let mut acc = [0.0f64; 4];
    let mut h = [0.0f64; 4];
    let mut l = [0.0f64; 4];
    for c in 0..4 {
        if cnt[c] > 0 {
            let d0 = start_at(start[c]);
            h[c] = d0.hi;
            l[c] = d0.lo;
        }
    }
    for q in 0..QB {
        for c in 0..4 {
            if q < cnt[c] {
                let d = h[c] + l[c];
                acc[c] += d * d;
                if q + 1 < cnt[c] {
                    let (x, xe) = inc(start[c] + q);
                    run_add(&mut h[c], &mut l[c], x, xe);
                }
            }
        }
    }
    acc
}

/// Numerator at a large factor `m` (a multiple of the quarter block QB) by sliding a running
/// term along each tile: four quarters at once, each started from the exact block sums, so four
/// independent dependency chains share the loop.
fn large_level(y: &[f64], mean: f64, k: Kind, m: usize, pd: &[Dd], pf: &[Dd]) -> f64 {
    let m_samples = y.len();
    let n_pos = positions(k, m_samples, m);
    let tiles = n_pos.div_ceil(TILE);
    let blocks = m / QB;
    let s_at = |a: usize| pd[(a + m) / QB].sub(pd[a / QB]); // S_m(a), a a multiple of QB
    // triangle sum T_m(a) from block sums D_b and first moments F_b (weights affine per block)
    let t_at = |a: usize| -> Dd {
        let b0 = a / QB;
        let mut acc = Dd::ZERO;
        for q in 0..2 * blocks {
            let o = (q * QB) as f64;
            let d = pd[b0 + q + 1].sub(pd[b0 + q]);
            let f = pf[b0 + q + 1].sub(pf[b0 + q]);
            let (c, sign) = if q < blocks { (o + 1.0, 1.0) } else { (2.0 * m as f64 - 1.0 - o, -1.0) };
            // c * d exactly: c is an integer below 2^27, split d.hi into 26-bit halves
            let split = 134217729.0 * d.hi;
            let dh = split - (split - d.hi);
            let dl = d.hi - dh;
            acc.add(c * dh);
            acc.add(c * dl);
            acc.add(c * d.lo);
            acc.add(sign * f.hi);
            acc.add(sign * f.lo);
        }
        acc
    };
    let d3_at = |a: usize| -> Dd {
        let mut d = s_at(a + 2 * m);
        d.add_dd(s_at(a));
        let s1 = s_at(a + m);
        d.sub(Dd { hi: 2.0 * s1.hi, lo: 2.0 * s1.lo })
    };
    let parts: Vec<f64> = (0..tiles)
        .into_par_iter()
        .map(|ti| {
            let a = ti * TILE;
            let start = [a, a + QB, a + 2 * QB, a + 3 * QB];
            let cnt = start.map(|st| if st < n_pos { (n_pos - st).min(QB) } else { 0 });
            let z = |i: usize| y[i] - mean;
            let mut acc = [0.0f64; 4];
            match k {
                Kind::Allan => {
                    acc = single(&start, &cnt, |a0| s_at(a0 + m).sub(s_at(a0)), |i| ((z(i + 2 * m) - 2.0 * z(i + m)) + z(i), 0.0));
                }
                Kind::Hadamard => {
                    acc = single(&start, &cnt, d3_at, |i| inc3(z(i), z(i + m), z(i + 2 * m), z(i + 3 * m)));
                }
                Kind::Modified => {
                    let (mut vh, mut vl, mut uh, mut ul) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
                    for c in 0..4 {
                        if cnt[c] > 0 {
                            let v0 = t_at(start[c] + m).sub(t_at(start[c]));
                            let u0 = d3_at(start[c]);
                            (vh[c], vl[c], uh[c], ul[c]) = (v0.hi, v0.lo, u0.hi, u0.lo);
                        }
                    }
                    for q in 0..QB {
                        for c in 0..4 {
                            if q < cnt[c] {
                                let i = start[c] + q;
                                let v = vh[c] + vl[c];
                                acc[c] += v * v;
                                if q + 1 < cnt[c] {
                                    run_add(&mut vh[c], &mut vl[c], uh[c], ul[c]);
                                    if i + 3 * m < m_samples {
                                        let (x, xe) = inc3(z(i), z(i + m), z(i + 2 * m), z(i + 3 * m));
                                        run_add(&mut uh[c], &mut ul[c], x, xe);
                                    }
                                }
                            }
                        }
                    }
                }
            }
            (acc[0] + acc[1]) + (acc[2] + acc[3])
        })
        .collect();
    let mut s = Dd::ZERO;
    for p in parts {
        s.add(p);
    }
    s.value()
}

/// Numerators and term counts of `est` at the power-of-two factors `ms` (ascending) on rate data
/// `y` without gaps. TOTVAR's result is its interior (Allan) part; the caller adds the
/// reflected terms.
pub fn sums(y: &[f64], mean: f64, est: Estimator, ms: &[usize]) -> Vec<SumN> {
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
    let outs: Vec<TileOut> = (0..n_tiles)
        .into_par_iter()
        .map_init(
            || (Vec::with_capacity(TILE + HALO), Vec::with_capacity(TILE + HALO)),
            |(s, t), ti| tile(y, mean, ti * TILE, k, &small, top, want_moment, s, t),
        )
        .collect();
    let mut result = vec![SumN::default(); ms.len()];
    for (si, &(_, idx)) in small.iter().enumerate() {
        let mut acc = Dd::ZERO;
        for o in &outs {
            acc.add(o.sums[si]);
        }
        let m = ms[idx];
        result[idx] = SumN { sum: acc.value(), n: positions(k, m_samples, m) as u64 };
    }
    // prefix sums of the tiles' block sums and first moments for the large factors
    let mut pd = vec![Dd::ZERO];
    let mut pf = vec![Dd::ZERO];
    for o in &outs {
        for qi in 0..4 {
            let mut d = *pd.last().expect("non-empty");
            d.add_dd(o.blocks[qi]);
            pd.push(d);
            let mut f = *pf.last().expect("non-empty");
            f.add_dd(o.moments[qi]);
            pf.push(f);
        }
    }
    for (idx, &m) in ms.iter().enumerate() {
        if m > 1 << SMALL_LOG {
            let n = positions(k, m_samples, m);
            let s = if n > 0 { large_level(y, mean, k, m, &pd, &pf) } else { 0.0 };
            result[idx] = SumN { sum: s, n: n as u64 };
        }
    }
    result
}

/// Sum over one end of the record of the squared TOTVAR terms that touch the mirror image, for
/// factor m: with `C(k) = z_0 + ... + z_{k-1}` counted from that end, the left-end term centred on
/// point i (1 <= i <= m-1) is `C(i+m) - 2 C(i) - C(m-i)` (ALGORITHMS.md section 2, in rate
/// form); the right end is the same with the record reversed. Three running double-double sums,
/// O(m).
fn edge_sum(z: impl Fn(usize) -> f64, m: usize) -> f64 {
    if m < 2 {
        return 0.0;
    }
    let mut hi_sum = Dd::ZERO; // C(m+1)
    for r in 0..=m {
        hi_sum.add(z(r));
    }
    let (mut ah, mut al) = (z(0), 0.0); // C(i), i = 1
    let (mut bh, mut bl) = (hi_sum.hi, hi_sum.lo); // C(i+m)
    let mut cm = hi_sum;
    cm.add(-z(m));
    cm.add(-z(m - 1));
    let (mut ch, mut cl) = (cm.hi, cm.lo); // C(m-i)
    let mut acc = [0.0f64; 4];
    for i in 1..m {
        let (t1, e1) = two_sum(bh, -2.0 * ah);
        let (t2, e2) = two_sum(t1, -ch);
        let t = t2 + ((e1 + e2) + (bl - 2.0 * al - cl));
        acc[i & 3] += t * t;
        if i + 1 < m {
            run_add(&mut ah, &mut al, z(i), 0.0);
            run_add(&mut bh, &mut bl, z(i + m), 0.0);
            run_add(&mut ch, &mut cl, -z(m - i - 1), 0.0);
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// The reflected part of TOTVAR at factor m (both ends), and its term count `2(m-1)`.
pub fn total_edges(y: &[f64], mean: f64, m: usize) -> SumN {
    let n = y.len();
    if m < 2 || 2 * m > n {
        return SumN::default();
    }
    let left = edge_sum(|r| y[r] - mean, m);
    let right = edge_sum(|r| y[n - 1 - r] - mean, m);
    SumN { sum: left + right, n: 2 * (m as u64 - 1) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::Prepared;
    use crate::series::{finite_mean, DataType, Series};
    use crate::testutil::lcg_normal;

    #[test]
    fn total_edges_equal_exact_reflections() {
        let mut y = lcg_normal(5001, 3);
        for (i, v) in y.iter_mut().enumerate() {
            *v += 50.0 + 1e-3 * i as f64;
        }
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
    fn pyramid_equals_exact_kernels() {
        for &n in &[1000usize, 70_001, 300_000] {
            let mut y = lcg_normal(n, n as u64);
            for (i, v) in y.iter_mut().enumerate() {
                *v += 1e3 + 1e-4 * i as f64;
            }
            if n > 1000 {
                y[n / 3] = 1e8; // an outlier: block sums keep it local
            }
            let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
            let prep = Prepared::new(&s, true);
            let mean = finite_mean(&y);
            for est in [Estimator::Oadev, Estimator::Ohdev, Estimator::Mdev] {
                let max = est.max_m(s.len());
                let ms: Vec<usize> = (0..30).map(|j| 1usize << j).filter(|&m| m <= max).collect();
                let got = sums(&y, mean, est, &ms);
                for (g, &m) in got.iter().zip(&ms) {
                    let want = prep.sum(est, m);
                    assert_eq!(g.n, want.n, "{est:?} n={n} m={m}");
                    assert!((g.sum - want.sum).abs() <= 1e-10 * want.sum, "{est:?} n={n} m={m}: {} vs {}", g.sum, want.sum);
                }
            }
        }
    }
}
