//! The tile pass of the small factors (m <= 2^13): every level of a tile of output positions
//! from one read of its samples, with the fine block sums and first moments the large factors
//! and TOTVAR's edges start from.

use super::*;

/// Per-tile results: one numerator per requested small level, the tile's fine block sums and
/// block first moments.
pub(super) struct TileOut {
    pub(super) sums: Vec<f64>,
    /// sums of the tile's fine blocks ([`FINES`] of them)
    pub(super) fine: Vec<Dd>,
    /// first moments (about each block's start) of the tile's blocks, for the modified kind
    pub(super) moments: [Dd; BLOCKS],
    /// sums of the first `head` samples of each fine block (see [`sums_ends`])
    pub(super) heads: Vec<Dd>,
    /// whether the tile's own samples are all finite
    pub(super) finite: bool,
}

/// Block of a tile (2^14 samples): the task size of the running terms of the large factors and
/// of the mirror-image terms.
pub(super) const BLOCKS: usize = 8;
pub(super) const BLOCK: usize = TILE / BLOCKS;
/// Fine block (2^10 samples): the granularity of the exact block sums, so that every lane of a
/// block's segmented running sum ([`crate::running`]) starts on it, from an exact term.
pub(super) const FINE: usize = BLOCK / LANES;
pub(super) const FINES: usize = TILE / FINE;

/// Sum and first moment `sum_q q z_q` of a block, error-free up to the final double-double
/// rounding: eight interleaved TwoSum chains; each product `q z_q` is split exactly (Dekker: `z`
/// into two 26-bit halves, `q < 2^27`), so no product is rounded.
#[inline(always)]
pub(super) fn block_stats(z: &[f64], want_moment: bool) -> (Dd, Dd) {
    if want_moment {
        block_stats_lanes::<true>(z)
    } else {
        block_stats_lanes::<false>(z)
    }
}

#[inline(always)]
pub(super) fn block_stats_lanes<const MOMENT: bool>(z: &[f64]) -> (Dd, Dd) {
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

wide_fn!(pub(super) tile = tile_body(y: &[f64], mean: f64, a: usize, k: Kind, small: &[(u32, usize)], top: u32, want_moment: bool, head: usize, s: &mut Vec<f64>, t: &mut Vec<f64>) -> TileOut);

#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn tile_body(y: &[f64], mean: f64, a: usize, k: Kind, small: &[(u32, usize)], top: u32, want_moment: bool, head: usize, s: &mut Vec<f64>, t: &mut Vec<f64>) -> TileOut {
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

