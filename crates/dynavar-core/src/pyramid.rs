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
use rayon::prelude::*;

const SMALL_LOG: u32 = 13;
const TILE: usize = 1 << 17;
const HALO: usize = 1 << 15;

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

/// Per-tile results: one numerator per requested small level, the tile's fine block sums and
/// block first moments.
struct TileOut {
    sums: Vec<f64>,
    /// sums of the tile's fine blocks ([`FINES`] of them)
    fine: Vec<Dd>,
    /// first moments (about each block's start) of the tile's blocks, for the modified kind
    moments: [Dd; BLOCKS],
    /// sums of the first `head` samples of each fine block (see [`sums_ends`])
    heads: Vec<Dd>,
    /// whether the tile's own samples are all finite
    finite: bool,
}

/// Block of a tile (2^14 samples): the task size of the running terms of the large factors and
/// of the mirror-image terms.
const BLOCKS: usize = 8;
const BLOCK: usize = TILE / BLOCKS;
/// Fine block (2^10 samples): the granularity of the exact block sums, so that every lane of a
/// block's segmented running sum ([`crate::running`]) starts on it, from an exact term.
const FINE: usize = BLOCK / LANES;
const FINES: usize = TILE / FINE;

/// Sum and first moment `sum_q q z_q` of a block, error-free up to the final double-double
/// rounding: eight interleaved TwoSum chains; each product `q z_q` is split exactly (Dekker: `z`
/// into two 26-bit halves, `q < 2^27`), so no product is rounded.
#[inline(always)]
fn block_stats(z: &[f64], want_moment: bool) -> (Dd, Dd) {
    if want_moment {
        block_stats_lanes::<true>(z)
    } else {
        block_stats_lanes::<false>(z)
    }
}

#[inline(always)]
fn block_stats_lanes<const MOMENT: bool>(z: &[f64]) -> (Dd, Dd) {
    const L: usize = 8;
    let (mut sh, mut sl, mut mh, mut ml) = ([0.0f64; L], [0.0f64; L], [0.0f64; L], [0.0f64; L]);
    // the lanes' sample indices, as floats (exact: far below 2^53)
    let mut qv: [f64; L] = std::array::from_fn(|l| l as f64);
    let chunks = z.chunks_exact(L);
    let rest = chunks.remainder();
    // straight-line lanes over whole chunks, so that the compiler keeps them in vector registers
    for chunk in chunks {
        for l in 0..L {
            let v = chunk[l];
            let (s, e) = two_sum(sh[l], v);
            sh[l] = s;
            sl[l] += e;
            if MOMENT {
                let (vh, vl) = split(v);
                let (s, e) = two_sum(mh[l], qv[l] * vh);
                mh[l] = s;
                ml[l] += e + qv[l] * vl;
                qv[l] += L as f64;
            }
        }
    }
    for (i, &v) in rest.iter().enumerate() {
        let (s, e) = two_sum(sh[0], v);
        sh[0] = s;
        sl[0] += e;
        if MOMENT {
            let q = (z.len() - rest.len() + i) as f64;
            let (vh, vl) = split(v);
            let (s, e) = two_sum(mh[0], q * vh);
            mh[0] = s;
            ml[0] += e + q * vl;
        }
    }
    let (mut block, mut moment) = (Dd::ZERO, Dd::ZERO);
    for l in 0..L {
        block.add(sh[l]);
        block.add(sl[l]);
        moment.add(mh[l]);
        moment.add(ml[l]);
    }
    (block, moment)
}

wide_fn!(tile = tile_body(y: &[f64], mean: f64, a: usize, k: Kind, small: &[(u32, usize)], top: u32, want_moment: bool, head: usize, s: &mut Vec<f64>, t: &mut Vec<f64>) -> TileOut);

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn tile_body(y: &[f64], mean: f64, a: usize, k: Kind, small: &[(u32, usize)], top: u32, want_moment: bool, head: usize, s: &mut Vec<f64>, t: &mut Vec<f64>) -> TileOut {
    let m_samples = y.len();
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
    // what the lowest level needs (its reach and the values its terms and update read)
    let len = (reach(0) + 2).min(TILE + HALO).min(m_samples - a);
    s.clear();
    s.extend(y[a..a + len].iter().map(|v| v - mean));
    let own = TILE.min(m_samples - a);
    let mut fine = vec![Dd::ZERO; FINES];
    let mut moments = [Dd::ZERO; BLOCKS];
    let mut heads = vec![Dd::ZERO; if head > 0 { FINES } else { 0 }];
    for qi in 0..FINES {
        let lo = (qi * FINE).min(own);
        let hi = ((qi + 1) * FINE).min(own);
        if head > 0 {
            let mid = (lo + head).min(hi);
            let first = block_stats(&s[lo..mid], false).0;
            let mut b = block_stats(&s[mid..hi], false).0;
            b.add_dd(first);
            heads[qi] = first;
            fine[qi] = b;
        } else {
            let (b, mo) = block_stats(&s[lo..hi], want_moment);
            fine[qi] = b;
            if want_moment {
                // the block's moment about its start: each fine block's moment and its sum
                // times its offset in the block (an integer below 2^14)
                let block = &mut moments[qi / LANES];
                block.add_dd(mo);
                block.add_scaled(b, ((qi % LANES) * FINE) as f64);
            }
        }
    }
    // NaN and inf propagate through the subtraction and into the sum of every fine block that
    // holds one (so does a sum that overflows): the caller then takes the checked path
    let finite = fine.iter().all(|d| d.hi.is_finite() && d.lo.is_finite());
    let mut sums = vec![0.0; small.len()];
    if k == Kind::Modified {
        t.clear();
        t.extend_from_slice(s);
    }
    let mut valid_s = len;
    let mut valid_t = len;
    let mut next = 0;
    let cnt_at = |j: u32| {
        let n_pos = positions(k, m_samples, 1usize << j);
        if n_pos > a { (n_pos - a).min(TILE) } else { 0 }
    };
    let mut j = 0;
    while j <= top {
        let m = 1usize << j;
        let wanted = |j: u32| next < small.len() && small[next].0 == j;
        if k == Kind::Allan && j < top {
            // two levels per pass: the terms at m and 2m and the level 4m from S_m alone
            let (w1, c1) = if wanted(j) { (true, cnt_at(j)) } else { (false, 0) };
            let after = next + usize::from(w1);
            let w2 = after < small.len() && small[after].0 == j + 1;
            let c2 = if w2 { cnt_at(j + 1) } else { 0 };
            let u = if j + 1 < top { valid_s.saturating_sub(3 * m).min(reach(j + 1)) } else { 0 };
            let (s1, s2) = allan_pair(s, m, c1, c2, u);
            valid_s = u;
            if w1 {
                sums[next] = s1;
                next += 1;
            }
            if w2 {
                sums[next] = s2;
                next += 1;
            }
            j += 2;
            continue;
        }
        let cnt = if wanted(j) { cnt_at(j) } else { 0 };
        // the next level is only needed below the top; it is built in place while the terms
        // read the same values
        let upto = |valid: usize, reads: usize| if j < top { valid.saturating_sub(reads * m).min(reach(j)) } else { 0 };
        let sum = match k {
            Kind::Allan => {
                let u = upto(valid_s, 1);
                valid_s = u;
                level::<0>(s, m, cnt, u)
            }
            Kind::Hadamard => {
                let u = upto(valid_s, 1);
                let r = level::<1>(s, m, cnt, u);
                valid_s = u;
                r
            }
            Kind::Modified => {
                let u = upto(valid_t, 2);
                valid_t = u;
                level::<2>(t, m, cnt, u)
            }
        };
        if wanted(j) {
            sums[next] = sum;
            next += 1;
        }
        j += 1;
    }
    TileOut { sums, fine, moments, heads, finite }
}

/// Two Allan levels in one pass, in place: from `b = S_m`, the squared terms
/// `S_m(q+m) - S_m(q)` for `q < c1` and `S_2m(q+2m) - S_2m(q)` for `q < c2`, and
/// `S_4m(q) = S_2m(q) + S_2m(q+2m)` for `q < upto`, with `S_2m(q) = S_m(q) + S_m(q+m)`: the same
/// additions, in the same order, as two passes of [`level`]. The range is cut where `c1`, `c2`
/// and `upto` fall, so each piece runs one fixed kernel.
#[inline(always)]
fn allan_pair(b: &mut [f64], m: usize, c1: usize, c2: usize, upto: usize) -> (f64, f64) {
    let mut cuts = [c1, c2, upto];
    cuts.sort_unstable();
    let mut acc = ([0.0f64; 16], [0.0f64; 16]);
    let mut q = 0;
    for end in cuts {
        if end > q {
            match (q < c1, q < c2, q < upto) {
                (true, true, true) => pair_run::<true, true, true>(b, m, q, end, &mut acc),
                (true, true, false) => pair_run::<true, true, false>(b, m, q, end, &mut acc),
                (true, false, true) => pair_run::<true, false, true>(b, m, q, end, &mut acc),
                (true, false, false) => pair_run::<true, false, false>(b, m, q, end, &mut acc),
                (false, true, true) => pair_run::<false, true, true>(b, m, q, end, &mut acc),
                (false, true, false) => pair_run::<false, true, false>(b, m, q, end, &mut acc),
                (false, false, true) => pair_run::<false, false, true>(b, m, q, end, &mut acc),
                (false, false, false) => {}
            }
            q = end;
        }
    }
    let total = |a: &[f64; W]| a.chunks(4).fold(0.0, |s, v| s + ((v[0] + v[1]) + (v[2] + v[3])));
    (total(&acc.0), total(&acc.1))
}

/// Width of the blocks of the level loops.
const W: usize = 16;

/// The values `b[at .. at + W]` (one block of the level loops).
#[inline(always)]
fn block(b: &[f64], at: usize) -> [f64; W] {
    b[at..at + W].try_into().expect("W values")
}

#[inline(always)]
fn pair_run<const T1: bool, const T2: bool, const U: bool>(b: &mut [f64], m: usize, lo: usize, hi: usize, acc: &mut ([f64; W], [f64; W])) {
    let far = T2 || U;
    let mut q = lo;
    while q + W <= hi {
        let x0: [f64; W] = block(b, q);
        let x1: [f64; W] = block(b, q + m);
        let (x2, x3): ([f64; W], [f64; W]) = if far {
            (block(b, q + 2 * m), block(b, q + 3 * m))
        } else {
            (x0, x0)
        };
        let mut o = [0.0f64; W];
        for l in 0..W {
            if T1 {
                let d = x1[l] - x0[l];
                acc.0[l] += d * d;
            }
            let s0 = x0[l] + x1[l];
            let s2 = x2[l] + x3[l];
            if T2 {
                let d = s2 - s0;
                acc.1[l] += d * d;
            }
            o[l] = s0 + s2;
        }
        if U {
            b[q..q + W].copy_from_slice(&o);
        }
        q += W;
    }
    for q in q..hi {
        if T1 {
            let d = b[q + m] - b[q];
            acc.0[0] += d * d;
        }
        if far {
            let s0 = b[q] + b[q + m];
            let s2 = b[q + 2 * m] + b[q + 3 * m];
            if T2 {
                let d = s2 - s0;
                acc.1[0] += d * d;
            }
            if U {
                b[q] = s0 + s2;
            }
        }
    }
}

/// One pyramid level in place, for `q` ascending: the squared terms at factor `m` for
/// `q < cnt` and the next level for `q < upto`, from the same loads. `KIND` 0: Allan, term
/// `b[q+m] - b[q]`, next `b[q] + b[q+m]`; 1: Hadamard, term `b[q+2m] - 2 b[q+m] + b[q]`, next as
/// Allan; 2: modified (triangle sums), term `b[q+m] - b[q]`, next `b[q] + 2 b[q+m] + b[q+2m]`.
/// Every value is read before the block of 16 that contains it is written, and later blocks
/// only read ahead, so the in-place update is exact for any `m >= 1`.
#[inline(always)]
fn level<const KIND: u8>(b: &mut [f64], m: usize, cnt: usize, upto: usize) -> f64 {
    let term = |x0: f64, x1: f64, x2: f64| if KIND == 1 { (x2 - 2.0 * x1) + x0 } else { x1 - x0 };
    let next = |x0: f64, x1: f64, x2: f64| if KIND == 2 { (x0 + 2.0 * x1) + x2 } else { x0 + x1 };
    let reads = if KIND == 0 { 1 } else { 2 };
    let both = cnt.min(upto);
    let mut acc = [0.0f64; W];
    let mut q = 0;
    while q + W <= both {
        let x0: [f64; W] = block(b, q);
        let x1: [f64; W] = block(b, q + m);
        let x2: [f64; W] = if reads == 2 { block(b, q + 2 * m) } else { x1 };
        let mut o = [0.0f64; W];
        for l in 0..W {
            let d = term(x0[l], x1[l], x2[l]);
            acc[l] += d * d;
            o[l] = next(x0[l], x1[l], x2[l]);
        }
        b[q..q + W].copy_from_slice(&o);
        q += W;
    }
    // the term reads b[q + 2m] only for Hadamard, the update only for the triangle sums
    let term_at = |b: &[f64], q: usize| term(b[q], b[q + m], if KIND == 1 { b[q + 2 * m] } else { 0.0 });
    let next_at = |b: &[f64], q: usize| next(b[q], b[q + m], if KIND == 2 { b[q + 2 * m] } else { 0.0 });
    let mut tail = 0.0;
    while q < both {
        let d = term_at(b, q);
        tail += d * d;
        b[q] = next_at(b, q);
        q += 1;
    }
    // terms only (past the last update: the top level has none)
    while q + W <= cnt {
        let x0: [f64; W] = block(b, q);
        let x1: [f64; W] = block(b, q + m);
        let x2: [f64; W] = if KIND == 1 { block(b, q + 2 * m) } else { x1 };
        for l in 0..W {
            let d = term(x0[l], x1[l], x2[l]);
            acc[l] += d * d;
        }
        q += W;
    }
    while q < cnt {
        let d = term_at(b, q);
        tail += d * d;
        q += 1;
    }
    // updates only (past the last term); here q = max(cnt, both) = cnt
    while q + W <= upto {
        let x0: [f64; W] = block(b, q);
        let x1: [f64; W] = block(b, q + m);
        let x2: [f64; W] = if KIND == 2 { block(b, q + 2 * m) } else { x1 };
        let mut o = [0.0f64; W];
        for l in 0..W {
            o[l] = next(x0[l], x1[l], x2[l]);
        }
        b[q..q + W].copy_from_slice(&o);
        q += W;
    }
    for q in q..upto {
        b[q] = next_at(b, q);
    }
    let mut s = 0.0;
    for v in acc.chunks(4) {
        s += (v[0] + v[1]) + (v[2] + v[3]);
    }
    s + tail
}

/// One block of a large level: `cnt` term positions from `a`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn large_block_body(z: &[f64], k: Kind, m: usize, a: usize, cnt: usize, d0: Dd, v0: Dd, w: &mut [f64]) -> f64 {
    let w = &mut w[..cnt];
    let n = z.len();
    // increments of the running term; the last one is never used (and may read past the end)
    let last = cnt - 1;
    match k {
        Kind::Allan => write_increments(&allan_increments(z, m, a, last), &mut w[..last]),
        Kind::Hadamard | Kind::Modified => {
            // z_{i+3m} - 3 z_{i+2m} + 3 z_{i+m} - z_i, zero where i + 3m runs past the record
            let have = if a + 3 * m < n { (n - a - 3 * m).min(last) } else { 0 };
            // (the modified terms' last block can start its fourth stream past the record)
            let s3 = (a + 3 * m).min(n);
            let (z0, z1, z2, z3) = (&z[a..a + have], &z[a + m..a + m + have], &z[a + 2 * m..a + 2 * m + have], &z[s3..s3 + have]);
            for q in 0..have {
                w[q] = (z3[q] - z0[q]) + 3.0 * (z1[q] - z2[q]);
            }
            w[have..last].fill(0.0);
        }
    }
    w[last] = 0.0;
    if k == Kind::Modified {
        // u (the Hadamard-like term) runs along; v, the modified term, runs on u
        running2_sum_sq(d0, v0, w)
    } else {
        running_sum_sq(d0, w)
    }
}

/// The increments `z_{i+2m} - 2 z_{i+m} + z_i` of the Allan term at factor `m`, for the `count`
/// positions from `a`, as two differences of neighbouring-level rates ([`Three`]: each exact
/// under a bias, so no offset is needed).
fn allan_increments(z: &[f64], m: usize, a: usize, count: usize) -> Three<'_, false, false, false> {
    Three::new(&z[a + 2 * m..a + 2 * m + count], &z[a + m..a + m + count], &z[a..a + count])
}

wide_fn!(large_block = large_block_body(z: &[f64], k: Kind, m: usize, a: usize, cnt: usize, d0: Dd, v0: Dd, w: &mut [f64]) -> f64);

/// Numerators at the large factors `ms` (multiples of BLOCK) from the prefix sums `fp` of the
/// fine blocks and `pf` of the blocks' first moments: each block of term positions runs along
/// the record from exact terms ([`running_sum_sq_streams`] for the Allan terms of a whole
/// block, every lane started from its exact term; else [`running_sum_sq`] from the block's first
/// term), the blocks in the task order `order`.
fn large_levels(y: &[f64], k: Kind, ms: &[usize], fp: &[Dd], pf: &[Dd], order: TaskOrder, ctl: &Control) -> Vec<f64> {
    let m_samples = y.len();
    let pd = |b: usize| fp[b * LANES]; // prefix sum at block b
    let s_at = |a: usize, m: usize| fp[(a + m) / FINE].sub(fp[a / FINE]); // S_m(a), a a multiple of FINE
    // triangle sum T_m(a) from block sums D_b and first moments F_b (weights affine per block)
    let t_at = |a: usize, m: usize| -> Dd {
        let blocks = m / BLOCK;
        let b0 = a / BLOCK;
        let mut acc = Dd::ZERO;
        for q in 0..2 * blocks {
            let o = (q * BLOCK) as f64;
            let d = pd(b0 + q + 1).sub(pd(b0 + q));
            let f = pf[b0 + q + 1].sub(pf[b0 + q]);
            let (c, sign) = if q < blocks { (o + 1.0, 1.0) } else { (2.0 * m as f64 - 1.0 - o, -1.0) };
            acc.add_scaled(d, c); // c is an integer below 2^27
            acc.add(sign * f.hi);
            acc.add(sign * f.lo);
        }
        acc
    };
    let d3_at = |a: usize, m: usize| -> Dd {
        let mut d = s_at(a + 2 * m, m);
        d.add_dd(s_at(a, m));
        let s1 = s_at(a + m, m);
        d.sub(Dd { hi: 2.0 * s1.hi, lo: 2.0 * s1.lo })
    };
    // one task per (factor, block), factor by factor, so that each factor's values are summed
    // in block order; the jobs (see `TaskOrder`) only choose where and when each runs
    let blocks: Vec<usize> = ms.iter().map(|&m| positions(k, m_samples, m).div_ceil(BLOCK)).collect();
    let tasks: Vec<(usize, usize)> = blocks.iter().enumerate().flat_map(|(fi, &nb)| (0..nb).map(move |bi| (fi, bi))).collect();
    let first: Vec<usize> = blocks.iter().scan(0, |at, &nb| Some(std::mem::replace(at, *at + nb))).collect();
    let TaskOrder { group, piece } = order;
    let mut jobs: Vec<Vec<usize>> = Vec::new();
    for g0 in (0..ms.len()).step_by(group) {
        let g1 = (g0 + group).min(ms.len());
        let stride = (ms[g0] / BLOCK).max(1);
        for r in 0..stride.min(blocks[g0]) {
            let chain: Vec<usize> = (r..blocks[g0]).step_by(stride).collect();
            for part in chain.chunks(piece) {
                let mut job = Vec::with_capacity(part.len() * (g1 - g0));
                for &bi in part {
                    job.extend((g0..g1).filter(|&fi| bi < blocks[fi]).map(|fi| first[fi] + bi));
                }
                jobs.push(job);
            }
        }
    }
    let values = run_jobs(tasks.len(), &jobs, ctl, |t, w| {
        let (fi, bi) = tasks[t];
        let (m, a) = (ms[fi], bi * BLOCK);
        let cnt = (positions(k, m_samples, m) - a).min(BLOCK);
        if k == Kind::Allan && cnt == BLOCK {
            // term d(i) = S_m(i + m) - S_m(i)
            let inc = allan_increments(y, m, a, cnt - 1);
            let starts = lane_starts(|i| s_at(a + i + m, m).sub(s_at(a + i, m)), &inc);
            return running_sum_sq_streams(starts, &inc, cnt);
        }
        let (d0, v0) = match k {
            Kind::Allan => (s_at(a + m, m).sub(s_at(a, m)), Dd::ZERO),
            Kind::Hadamard => (d3_at(a, m), Dd::ZERO),
            Kind::Modified => (d3_at(a, m), t_at(a + m, m).sub(t_at(a, m))),
        };
        large_block(y, k, m, a, cnt, d0, v0, w)
    });
    let mut acc = vec![Dd::ZERO; ms.len()];
    for (&(fi, _), v) in tasks.iter().zip(values) {
        acc[fi].add(v);
    }
    acc.iter().map(|a| a.value()).collect()
}

/// Runs `f(task, buf)` for the task indices of every job (the jobs in parallel; a job's tasks
/// in its order on one thread, with one scratch block `buf`) and returns the values by task
/// index. The jobs choose an order for the caches; what the caller sums afterwards, and in
/// what order, does not depend on them. Once `ctl` is cancelled the remaining tasks are
/// skipped (their values are 0: the caller checks `ctl` before it uses them).
fn run_jobs(n_tasks: usize, jobs: &[Vec<usize>], ctl: &Control, f: impl Fn(usize, &mut [f64]) -> f64 + Sync) -> Vec<f64> {
    let done: Vec<Vec<(usize, f64)>> = jobs
        .par_iter()
        .map_init(|| vec![0.0f64; BLOCK], |w, job| job.iter().map(|&t| (t, if ctl.is_cancelled() { 0.0 } else { f(t, w) })).collect())
        .collect();
    let mut values = vec![0.0f64; n_tasks];
    for (t, v) in done.into_iter().flatten() {
        values[t] = v;
    }
    values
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

/// The reflected part of TOTVAR at factor m (both ends), and its term count `2(m-1)`.
pub fn total_edges(y: &[f64], mean: f64, m: usize) -> SumN {
    total_edges_all(y, mean, &[m], None, Control::none())[0]
}

/// Fine block prefix sums `P[b] = C(b FINE)` of one end of the record (`C` counted from that
/// end), far enough for factors up to `max_m` (terms reach `C(2m - 1)`).
fn end_prefix(y: &[f64], mean: f64, left: bool, max_m: usize) -> Vec<Dd> {
    let n = y.len();
    let span = (2 * max_m).min(n);
    let nb = span / FINE;
    let sums: Vec<Dd> = (0..nb)
        .into_par_iter()
        .with_min_len(64)
        .map_init(
            || vec![0.0f64; FINE],
            |buf, b| {
                let src = if left { &y[b * FINE..(b + 1) * FINE] } else { &y[n - (b + 1) * FINE..n - b * FINE] };
                for (d, v) in buf.iter_mut().zip(src) {
                    *d = v - mean;
                }
                block_stats(buf, false).0
            },
        )
        .collect();
    let mut p = Vec::with_capacity(nb + 1);
    let mut acc = Dd::ZERO;
    p.push(acc);
    for d in sums {
        acc.add_dd(d);
        p.push(acc);
    }
    p
}

/// The three streams of the reflected increments `z_{i+m} - 2 z_i + z_{m-1-i}` at one end
/// (ALGORITHMS.md section 2 in rate form; `z` counted from the end in question) for the `r`
/// positions from `i0`, as slices of `y`: at the left end the third runs backwards through `y`
/// ([`Three`]`<false, false, true>`), at the right end (`z_q = y[n-1-q]`) the first two
/// (`<true, true, false>`).
fn edge_streams(y: &[f64], left: bool, m: usize, i0: usize, r: usize) -> [&[f64]; 3] {
    let n = y.len();
    if left {
        [&y[i0 + m..i0 + m + r], &y[i0..i0 + r], &y[m - i0 - r..m - i0]]
    } else {
        [&y[n - i0 - m - r..n - i0 - m], &y[n - i0 - r..n - i0], &y[n - m + i0..n - m + i0 + r]]
    }
}

/// One block of reflected terms at one end: positions `i0 .. i0 + len` (1 <= i0, i0 + len <= m),
/// the first term `d0` exact, the rest by the running increments of [`edge_streams`], written
/// to `w` first.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn edge_block_body(y: &[f64], left: bool, m: usize, i0: usize, len: usize, d0: Dd, w: &mut [f64]) -> f64 {
    let w = &mut w[..len];
    let r = len - 1; // the last increment is never used
    let [a, b, c] = edge_streams(y, left, m, i0, r);
    if left {
        write_increments(&Three::<false, false, true>::new(a, b, c), &mut w[..r]);
    } else {
        write_increments(&Three::<true, true, false>::new(a, b, c), &mut w[..r]);
    }
    w[r] = 0.0;
    running_sum_sq(d0, w)
}

wide_fn!(edge_block = edge_block_body(y: &[f64], left: bool, m: usize, i0: usize, len: usize, d0: Dd, w: &mut [f64]) -> f64);

/// A whole block of reflected terms at one end, positions `i0 .. i0 + BLOCK` (`i0` a multiple of
/// BLOCK, `i0 + BLOCK <= m`), the lanes started from the exact terms `term(i)` on the fine grid
/// ([`lane_starts`]), the increments of [`edge_streams`] formed where the lanes read them.
fn edge_lanes(y: &[f64], left: bool, m: usize, i0: usize, term: impl Fn(usize) -> Dd) -> f64 {
    let [a, b, c] = edge_streams(y, left, m, i0, BLOCK - 1);
    if left {
        let inc = Three::<false, false, true>::new(a, b, c);
        running_sum_sq_streams(lane_starts(|i| term(i0 + i), &inc), &inc, BLOCK)
    } else {
        let inc = Three::<true, true, false>::new(a, b, c);
        running_sum_sq_streams(lane_starts(|i| term(i0 + i), &inc), &inc, BLOCK)
    }
}

/// The lanes' start values for a whole block of terms (BLOCK of them, increments `inc`):
/// lane `l` starts at `l lane_stride(BLOCK)`, just before the fine grid point `l FINE` where
/// `on_grid(l FINE)` gives the exact term; the `l (FINE - lane_stride(BLOCK))` increments
/// between (at most 120) are summed in plain f64 ([`back_sums`], as the running lanes
/// themselves add increments) and taken off in double-double.
fn lane_starts<I: Increments + ?Sized>(on_grid: impl Fn(usize) -> Dd, inc: &I) -> [f64; LANES] {
    let back = back_sums(inc, lane_stride(BLOCK), FINE);
    std::array::from_fn(|l| {
        let mut d = on_grid(l * FINE);
        d.add(-back[l]);
        d.value()
    })
}

/// The reflected parts of TOTVAR at the factors `ms` (both ends, ALGORITHMS.md section 2), with
/// their term counts `2(m-1)`. With `C(k) = z_0 + ... + z_{k-1}` counted from one end, the term
/// centred on point i (1 <= i <= m-1) is `C(i+m) - 2 C(i) - C(m-i)`. The terms run in blocks of
/// BLOCK positions, in parallel; each block starts from exact fine block sums (or, for
/// m < BLOCK, from direct double-double sums). When m is a multiple of FINE (and at least BLOCK)
/// the blocks start at 0 (the term at 0 is exactly zero) and every lane of a whole block starts
/// from its exact term ([`edge_lanes`]).
pub fn total_edges_all(y: &[f64], mean: f64, ms: &[usize], ends: Option<Ends>, ctl: &Control) -> Vec<SumN> {
    let n = y.len();
    let ok = |m: usize| m >= 2 && 2 * m <= n;
    let max_m = ms.iter().copied().filter(|&m| ok(m)).max().unwrap_or(0);
    let prefix = match ends {
        Some(e) => [e.left, e.right],
        None => [end_prefix(y, mean, true, max_m), end_prefix(y, mean, false, max_m)],
    };
    let z = |left: bool, r: usize| if left { y[r] - mean } else { y[n - 1 - r] - mean };
    // C(k) exactly: from the fine prefix when k is a multiple of FINE, from a running prefix of
    // the first 2 BLOCK samples of each end (the small factors), else from the fine prefix and
    // the samples since
    let head_len = (2 * BLOCK).min(n);
    let heads: [Vec<Dd>; 2] = [true, false].map(|left| {
        let mut p = Vec::with_capacity(head_len + 1);
        let mut acc = Dd::ZERO;
        p.push(acc);
        for r in 0..head_len {
            acc.add(z(left, r));
            p.push(acc);
        }
        p
    });
    let c_at = |left: bool, k: usize| -> Dd {
        if k % FINE == 0 {
            return prefix[usize::from(!left)][k / FINE];
        }
        if k <= head_len {
            return heads[usize::from(!left)][k];
        }
        let mut acc = prefix[usize::from(!left)][k / FINE];
        for r in (k / FINE) * FINE..k {
            acc.add(z(left, r));
        }
        acc
    };
    let mut tasks = Vec::new();
    // (start, count) of each (factor, end)'s blocks in `tasks`
    let mut spans: [Vec<(usize, usize)>; 2] = [Vec::new(), Vec::new()];
    for (mi, &m) in ms.iter().enumerate() {
        if !ok(m) {
            continue;
        }
        for left in [true, false] {
            let start = tasks.len();
            let mut i0 = if m % FINE == 0 && m >= BLOCK { 0 } else { 1 };
            while i0 < m {
                let i1 = ((i0 / BLOCK + 1) * BLOCK).min(m);
                tasks.push((mi, left, i0, i1 - i0));
                i0 = i1;
            }
            spans[usize::from(!left)].push((start, tasks.len() - start));
        }
    }
    // Task order: block j of a factor reads the input chunks j, j + m/BLOCK and m/BLOCK - 1 - j
    // (counted from its end), block m/BLOCK - 1 - j the same two and one more, and every factor
    // reads chunk j; so one job takes, at one end, the pair (j, m/BLOCK - 1 - j) of every factor,
    // and the chunks it shares stay in the core's cache. The sums below keep the task order.
    let mut jobs: Vec<Vec<usize>> = Vec::new();
    for end in &spans {
        let most = end.iter().map(|&(_, c)| c).max().unwrap_or(0);
        for j in 0..most.div_ceil(2) {
            let mut job = Vec::new();
            for &(start, count) in end.iter().filter(|&&(_, c)| j < c.div_ceil(2)) {
                job.push(start + j);
                if count - 1 - j != j {
                    job.push(start + count - 1 - j);
                }
            }
            jobs.push(job);
        }
    }
    let parts = run_jobs(tasks.len(), &jobs, ctl, |t, w| {
        let (mi, left, i0, len) = tasks[t];
        let m = ms[mi];
        let term = |i: usize| {
            let c = c_at(left, i);
            c_at(left, i + m).sub(Dd { hi: 2.0 * c.hi, lo: 2.0 * c.lo }).sub(c_at(left, m - i))
        };
        if len == BLOCK && m % FINE == 0 {
            return edge_lanes(y, left, m, i0, term);
        }
        edge_block(y, left, m, i0, len, term(i0), w)
    });
    let mut acc = vec![Dd::ZERO; ms.len()];
    for (&(mi, ..), p) in tasks.iter().zip(parts) {
        acc[mi].add(p);
    }
    ms.iter()
        .zip(acc)
        .map(|(&m, a)| if ok(m) { SumN { sum: a.value(), n: 2 * (m as u64 - 1) } } else { SumN::default() })
        .collect()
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
    fn pyramid_equals_exact_kernels() {
        // 2^17 - 1 samples: the Allan terms at 2^15 fill exactly four blocks (the last block is
        // whole and its streams end at the record's last sample)
        for &n in &[1000usize, 70_001, 131_071, 300_000] {
            let mut y = crate::testutil::biased_drifting(n, n as u64, 1e3, 1e-4);
            if n > 1000 {
                y[n / 3] = 1e8; // an outlier: block sums keep it local
            }
            let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
            let prep = Prepared::new(&s, true);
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
