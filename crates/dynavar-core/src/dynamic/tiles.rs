//! The gap-free engine: windows in tiles of epochs, each tau's terms over a tile and its halo
//! summed in sub-blocks, so a window's sum at a tau is a few block sums plus its two edges.

use super::*;

/// Terms per block of the gap-free path (block sums accumulated in double-double).
pub(super) const G: usize = 128;
/// Terms per sub-block (partial blocks are made of whole sub-blocks and at most three terms).
pub(super) const S: usize = 4;
/// Term positions per tile of the gap-free path (a multiple of [`G`]).
pub(super) const TILE: usize = 1 << 14;

/// One tau's terms over a tile and its halo, with the partial sums of each block's sub-blocks.
#[derive(Default)]
pub(super) struct TauTile {
    /// first term position held (a multiple of [`G`])
    pub(super) lo: usize,
    /// terms `lo .. lo + terms.len()`
    pub(super) terms: Vec<f64>,
    /// per sub-block k: the sum of the sub-blocks of its block before it and including it
    pub(super) upto: Vec<f64>,
    /// per sub-block k: the sum of the sub-blocks of its block from it to the block's end
    pub(super) from: Vec<f64>,
    /// sums of the whole blocks
    pub(super) blocks: Vec<f64>,
}

impl TauTile {
    /// Sum of the terms `[a, next multiple of G)`, from `a`'s sub-block terms and the suffix of
    /// whole sub-blocks (only terms of that range go into it).
    #[inline(always)]
    pub(super) fn head(&self, a: usize) -> f64 {
        let u = a.next_multiple_of(S);
        let r = a - self.lo;
        let mut s = 0.0;
        for k in r..u - self.lo {
            s += self.terms[k];
        }
        if u % G != 0 {
            s += self.from[(u - self.lo) / S];
        }
        s
    }

    /// Sum of the terms `[a, b)` (a short window's whole range).
    #[inline(always)]
    pub(super) fn sum(&self, a: usize, b: usize) -> f64 {
        self.terms[a - self.lo..b - self.lo].iter().sum()
    }

    /// Sum of the terms `[previous multiple of G, b)`.
    #[inline(always)]
    pub(super) fn tail(&self, b: usize) -> f64 {
        let v = b - b % S;
        let mut s = if v % G != 0 { self.upto[(v - self.lo) / S - 1] } else { 0.0 };
        for k in v - self.lo..b - self.lo {
            s += self.terms[k];
        }
        s
    }
}

/// Sub-block sums of `t` and, per block, their running sums both ways (`upto`: inclusive
/// prefix, one per whole sub-block of `t`; `from`: inclusive suffix, whole blocks only, where
/// heads can lie); each whole block's sum goes to `blocks`. A trailing partial block (the end of
/// the terms) holds only tails, so it gets `upto` alone.
#[inline(always)]
pub(super) fn sub_blocks_body(t: &[f64], upto: &mut [f64], from: &mut [f64], blocks: &mut [f64]) {
    const K: usize = G / S;
    let sub = |q: &[f64]| (q[0] + q[1]) + (q[2] + q[3]);
    for (((blk, up), fr), bs) in t.chunks_exact(G).zip(upto.chunks_exact_mut(K)).zip(from.chunks_exact_mut(K)).zip(blocks.iter_mut()) {
        let mut q = [0.0f64; K];
        for (k, qv) in q.iter_mut().enumerate() {
            *qv = sub(&blk[k * S..k * S + S]);
        }
        let mut run = 0.0;
        for k in 0..K {
            run += q[k];
            up[k] = run;
        }
        run = 0.0;
        for k in (0..K).rev() {
            run += q[k];
            fr[k] = run;
        }
        *bs = pairwise(&q);
    }
    let whole = t.len() / G;
    let mut run = 0.0;
    for (q, up) in t[whole * G..].chunks_exact(S).zip(&mut upto[whole * K..]) {
        run += sub(q);
        *up = run;
    }
}

/// Sum of a multiple of eight values: eight at a time as a balanced tree, those sums in order.
#[inline(always)]
pub(super) fn pairwise(v: &[f64]) -> f64 {
    v.chunks_exact(8).fold(0.0, |s, c| s + (((c[0] + c[1]) + (c[2] + c[3])) + ((c[4] + c[5]) + (c[6] + c[7]))))
}

wide_fn!(pub(super) sub_blocks = sub_blocks_body(t: &[f64], upto: &mut [f64], from: &mut [f64], blocks: &mut [f64]) -> ());

/// How many points before the end of the window its last interior term starts:
/// `interior(n, m) = n - interior_shift(m)` for every window long enough for `m`.
pub(super) fn interior_shift(est: Estimator, m: usize) -> usize {
    let f = est.family();
    assert!(f.overlapping, "strided estimators take the prefix path");
    if f.modified {
        3 * m - 1
    } else {
        f.order as usize * m
    }
}


/// The gap-free stride-1 path (every estimator but ADEV and HDEV): every tau's interior sums of
/// every window, without a prefix array over every position.
///
/// 1. In parallel tiles of [`TILE`] term positions, every tau's terms are made from the tile's
///    points (plus a halo of two blocks before the tile, where the short windows that end in it
///    begin) and summed in plain f64 per sub-block of [`S`] and block of [`G`].
///    Each window that starts in the tile gets its partial first block ("head": from its first
///    term to the block's end) at every tau, each window whose last term at that tau lies in
///    the tile its partial last block ("tail"), both from sub-block sums and at most three
///    terms; a window too short to hold a whole block gets its whole sum there. Heads and
///    tails are parked in the output rows (`devs`, and `ns` as bits), which step 3 overwrites.
/// 2. Per tau, the block sums are accumulated in double-double (hi the rounded running sum,
///    lo its exact rounding errors).
/// 3. Per window row: its interior sum at each tau is head + (difference of two accumulated
///    values: its whole blocks) + tail, so it contains exactly its own terms (a huge term outside
///    the window leaves no trace). TOTVAR adds its mirror terms; the deviations are written in
///    place.
#[allow(clippy::too_many_arguments)]
pub(super) fn surface_gap_free(
    rec: &Record<'_>,
    src: &PointSource<'_>,
    est: Estimator,
    ms: &[usize],
    windows: &[Window],
    ctl: &Control,
    devs: &mut [f64],
    ns: &mut [u64],
) -> Result<()> {
    let third = est.family().order == 3 || est.family().modified;
    let (t, dt, ne) = (ms.len(), rec.data_type, windows.len());
    let n_terms: Vec<usize> = ms.iter().map(|&m| interior_terms(est, rec.npts, m)).collect();
    let shift: Vec<usize> = ms.iter().map(|&m| interior_shift(est, m)).collect();
    // points a term reaches beyond its first
    let reach: Vec<usize> = ms.iter().map(|&m| if third { 3 * m } else { 2 * m }).collect();
    // per window: first point, end of its points (first + count), largest factor it holds
    let span = |e: usize| -> (usize, usize, usize) {
        let (p0, nw) = window_points(windows[e], dt);
        (p0, p0 + nw, est.max_m(nw))
    };
    // a window's interior term range at tau ti, and whether it holds a whole block (heads and
    // tails then lie in blocks holding no other part of it)
    let range = |(p0, end, max_m): (usize, usize, usize), ti: usize| -> Option<(usize, usize, bool)> {
        if ms[ti] > max_m {
            return None;
        }
        let b = end - shift[ti];
        Some((p0, b, p0.div_ceil(G) < b / G))
    };
    let start_key = |e: usize| window_points(windows[e], dt).0;
    let end_key = |e: usize| {
        let (p0, nw) = window_points(windows[e], dt);
        p0 + nw
    };
    let (by_start, by_end) = (Order::new(ne, start_key), Order::new(ne, end_key));
    let tiles = (rec.npts + 1).div_ceil(TILE);
    // every tau's block sums in one allocation (tau ti's at base[ti]..base[ti + 1]), their
    // double-double accumulation's low parts in another
    let base: Vec<usize> = std::iter::once(0)
        .chain(n_terms.iter().scan(0, |s, &n| {
            *s += n / G + 1;
            Some(*s)
        }))
        .collect();
    let sums_what = || format!("the block sums of {t} taus over {} points", rec.npts);
    let mut acc_hi: Vec<f64> = crate::alloc::zeroed(base[t], &sums_what)?;
    let mut acc_lo: Vec<f64> = crate::alloc::zeroed(base[t], &sums_what)?;
    // progress: one unit per tile, one per window row
    ctl.add_total((tiles + ne) as u64);
    let (dp, np) = (Shared::new(devs), Shared::new(ns));
    {
        let block_out = Shared::new(&mut acc_hi);
        let pool = PerThread::new(TileWork::default);
        let max_reach = reach.iter().copied().max().unwrap_or(0);
        let tile = |c: usize| {
            let (c0, c1) = (c * TILE, (c + 1) * TILE);
            let mut guard = pool.get();
            let TileWork { tau: tt, points } = &mut *guard;
            // the tile's points: from the first term any tau needs here to the last point the
            // tile's terms reach
            let (x, pbase) = match src {
                PointSource::Series(x) => (*x, 0),
                _ => {
                    let from = c0.saturating_sub(2 * G) / G * G;
                    let to = rec.npts.min(c1 + max_reach);
                    if from >= to {
                        return;
                    }
                    src.fill(from, to, points);
                    (Points { hi: &points.hi, lo: &points.lo }, from)
                }
            };
            for (ti, &m) in ms.iter().enumerate() {
                // a tile of many taus is long work: a stop request is looked at every tau
                if ctl.is_cancelled() {
                    return;
                }
                let hi = c1.min(n_terms[ti]);
                // two blocks before the tile: a short window's whole range
                tt.lo = c0.saturating_sub(2 * G) / G * G;
                if tt.lo >= hi {
                    continue;
                }
                // every entry is written by the squares below
                tt.terms.resize(hi - tt.lo, 0.0);
                if third {
                    d3_squares(x.hi, x.lo, tt.lo - pbase, m, &mut tt.terms);
                } else {
                    d2_squares(x.hi, x.lo, tt.lo - pbase, m, &mut tt.terms);
                }
                let len = tt.terms.len();
                tt.upto.resize(len / S, 0.0);
                tt.from.resize(len / G * (G / S), 0.0);
                tt.blocks.resize(len / G, 0.0);
                sub_blocks(&tt.terms, &mut tt.upto, &mut tt.from, &mut tt.blocks);
                // the halo's blocks belong to earlier tiles; this tile's own are stored
                let own = (c0 - tt.lo) / G;
                for (j, &v) in tt.blocks.iter().enumerate().skip(own) {
                    // SAFETY: block lo/G + j lies in this tile, which alone writes it; it is a
                    // whole block of terms, so lo/G + j + 1 <= n/G
                    unsafe { block_out.write(base[ti] + tt.lo / G + j + 1, v) };
                }
                // heads of the windows whose first term lies in the tile
                by_start.each(ne, start_key, c0, c1, |e| {
                    if let Some((a, _, true)) = range(span(e), ti) {
                        if a % G != 0 {
                            // SAFETY: entry (e, ti) is written by the one tile holding a
                            unsafe { dp.write(e * t + ti, tt.head(a)) };
                        }
                    }
                });
                // tails (or whole sums of short windows) of the windows whose last term at this
                // tau lies in the tile: points end = last term + shift
                by_end.each(ne, end_key, c0 + shift[ti], c1 + shift[ti], |e| {
                    if let Some((a, b, blocked)) = range(span(e), ti) {
                        let v = if !blocked {
                            tt.sum(a, b)
                        } else if b % G != 0 {
                            tt.tail(b)
                        } else {
                            return;
                        };
                        // SAFETY: entry (e, ti) is written by the one tile holding the end
                        unsafe { np.write(e * t + ti, v.to_bits()) };
                    }
                });
            }
        };
        each_counted(tiles, 1, ctl, tile)?;
    }
    // double-double accumulation of each tau's block sums
    let mut parts: Vec<(&mut [f64], &mut [f64])> = Vec::with_capacity(t);
    let (mut rest_hi, mut rest_lo) = (&mut acc_hi[..], &mut acc_lo[..]);
    for ti in 0..t {
        let len = base[ti + 1] - base[ti];
        let (h, rh) = rest_hi.split_at_mut(len);
        let (l, rl) = rest_lo.split_at_mut(len);
        parts.push((h, l));
        (rest_hi, rest_lo) = (rh, rl);
    }
    parts.into_par_iter().for_each(|(bh, bl)| {
        let (mut h, mut l) = (0.0f64, 0.0f64);
        for (hv, lv) in bh.iter_mut().zip(bl.iter_mut()) {
            let (s, e) = two_sum(h, *hv);
            h = s;
            l += e;
            *hv = h;
            *lv = l;
        }
    });
    // variance = scale * sum / n
    let scale: Vec<f64> = ms.iter().map(|&m| variance_from(est, m, rec.tau0, rec.unit2, SumN { sum: 1.0, n: 1 })).collect();
    let mirror = if est.family().total { rec.mirror } else { None };
    let row = |e: usize| {
        let s = span(e);
        let (p0, nw) = (s.0, s.1 - s.0);
        for ti in 0..t {
            if ctl.is_cancelled() {
                return;
            }
            let i = e * t + ti;
            let (mut value, mut count) = (f64::NAN, 0u64);
            if let Some((a, b, blocked)) = range(s, ti) {
                let m = ms[ti];
                // SAFETY: row e is this task's alone; its entries hold head and tail (or the
                // whole sum of a short window)
                let (head, tail) = unsafe { (dp.read(i), f64::from_bits(np.read(i))) };
                let mut sum = if !blocked {
                    tail
                } else {
                    let (bh, bl) = (&acc_hi[base[ti]..base[ti + 1]], &acc_lo[base[ti]..base[ti + 1]]);
                    let (ca, cb) = (a.div_ceil(G), b / G);
                    let (d, r) = two_sum(bh[cb], -bh[ca]);
                    (d + ((r + (bl[cb] - bl[ca])) + (head + tail))).max(0.0)
                };
                let mut n = (b - a) as u64;
                if let Some((x, rates, gaps)) = mirror {
                    let r = total_reflected_fast(x, rates, gaps, p0, nw, m);
                    sum += r.sum;
                    n += r.n;
                }
                if n >= 2 {
                    value = (scale[ti] * sum / n as f64).sqrt();
                    count = n;
                }
            }
            // SAFETY: row e is this task's alone
            unsafe {
                dp.write(i, value);
                np.write(i, count);
            }
        }
    };
    each_counted(ne, 64, ctl, row)
}

