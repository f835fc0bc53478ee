//! The large factors (m >= 2^14): running terms along blocks of positions, in lanes started
//! from exact terms, the blocks in cache-friendly chains ([`super::TaskOrder`]).

use super::*;

/// Two Allan levels in one pass, in place: from `b = S_m`, the squared terms
/// `S_m(q+m) - S_m(q)` for `q < c1` and `S_2m(q+2m) - S_2m(q)` for `q < c2`, and
/// `S_4m(q) = S_2m(q) + S_2m(q+2m)` for `q < upto`, with `S_2m(q) = S_m(q) + S_m(q+m)`: the same
/// additions, in the same order, as two passes of [`level`]. The range is cut where `c1`, `c2`
/// and `upto` fall, so each piece runs one fixed kernel.
#[inline(always)]
pub(super) fn allan_pair(b: &mut [f64], m: usize, c1: usize, c2: usize, upto: usize) -> (f64, f64) {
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
pub(super) const W: usize = 16;

/// The values `b[at .. at + W]` (one block of the level loops).
#[inline(always)]
pub(super) fn block(b: &[f64], at: usize) -> [f64; W] {
    b[at..at + W].try_into().expect("W values")
}

#[inline(always)]
pub(super) fn pair_run<const T1: bool, const T2: bool, const U: bool>(b: &mut [f64], m: usize, lo: usize, hi: usize, acc: &mut ([f64; W], [f64; W])) {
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

/// One level in place, for `q` ascending: the squared terms at factor `m` for
/// `q < cnt` and the next level for `q < upto`, from the same loads. `KIND` 0: Allan, term
/// `b[q+m] - b[q]`, next `b[q] + b[q+m]`; 1: Hadamard, term `b[q+2m] - 2 b[q+m] + b[q]`, next as
/// Allan; 2: modified (triangle sums), term `b[q+m] - b[q]`, next `b[q] + 2 b[q+m] + b[q+2m]`.
/// Every value is read before the block of 16 that contains it is written, and later blocks
/// only read ahead, so the in-place update is exact for any `m >= 1`.
#[inline(always)]
pub(super) fn level<const KIND: u8>(b: &mut [f64], m: usize, cnt: usize, upto: usize) -> f64 {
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
pub(super) fn large_block_body(z: &[f64], k: Kind, m: usize, a: usize, cnt: usize, d0: Dd, v0: Dd, w: &mut [f64]) -> f64 {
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
pub(super) fn allan_increments(z: &[f64], m: usize, a: usize, count: usize) -> Three<'_, false, false, false> {
    Three::new(&z[a + 2 * m..a + 2 * m + count], &z[a + m..a + m + count], &z[a..a + count])
}

wide_fn!(pub(super) large_block = large_block_body(z: &[f64], k: Kind, m: usize, a: usize, cnt: usize, d0: Dd, v0: Dd, w: &mut [f64]) -> f64);

/// Numerators at the large factors `ms` (multiples of BLOCK) from the prefix sums `fp` of the
/// fine blocks and `pf` of the blocks' first moments: each block of term positions runs along
/// the record from exact terms ([`running_sum_sq_streams`] for the Allan terms of a whole
/// block, every lane started from its exact term; else [`running_sum_sq`] from the block's first
/// term), the blocks in the task order `order`.
pub(super) fn large_levels(y: &[f64], k: Kind, ms: &[usize], fp: &[Dd], pf: &[Dd], order: TaskOrder, ctl: &Control) -> Vec<f64> {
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
    let values = run_jobs(tasks.len(), &jobs, BLOCK, ctl, |t, w| {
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

