//! The three kernels every static and dynamic estimator is built from.
//!
//! With angle points `x_p` (stored exactly as `hi + lo`, see [`crate::series`]):
//!
//! * second difference `d2(i, m) = x_{i+2m} - 2 x_{i+m} + x_i` (Allan family, total variance),
//! * third difference  `d3(i, m) = x_{i+3m} - 3 x_{i+2m} + 3 x_{i+m} - x_i` (Hadamard family),
//! * the modified variance's inner sum `sum_{i=j}^{j+m-1} d2(i, m)`, which is `d3(j, m)` of the
//!   prefix sums `P` of the angle points (`P[k] = x_0 + ... + x_{k-1}`).
//!
//! The points are split on a common grid ([`crate::series::split_on_grid`]), so the high parts
//! combine exactly with plain additions and the low parts add the remainder: the result is the
//! exact difference of the stored values, rounded once, for a few additions per term.
//! The sums of squares run over fixed-size chunks in parallel (rayon); the chunk partials are
//! added in a fixed order, so results do not depend on thread scheduling.

use crate::dd::Dd;
use crate::running::{running_sum_sq_streams, Three};
use crate::series::Gaps;
use rayon::prelude::*;

/// Number of terms per parallel work item.
pub const CHUNK: usize = 1 << 15;

/// A sum of squared terms and how many terms went into it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SumN {
    pub sum: f64,
    pub n: u64,
}

/// `x_{i+2m} - 2 x_{i+m} + x_i` from grid-split points: the `hi` combination is exact.
#[inline(always)]
pub fn d2_parts(h0: f64, h1: f64, h2: f64, l0: f64, l1: f64, l2: f64) -> f64 {
    ((h2 - 2.0 * h1) + h0) + ((l2 - 2.0 * l1) + l0)
}

/// `x_{i+3m} - 3 x_{i+2m} + 3 x_{i+m} - x_i` from grid-split points: the `hi` combination is exact.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn d3_parts(h0: f64, h1: f64, h2: f64, h3: f64, l0: f64, l1: f64, l2: f64, l3: f64) -> f64 {
    ((h3 - h0) - 3.0 * (h2 - h1)) + ((l3 - l0) - 3.0 * (l2 - l1))
}

/// Second differences at lag `m` of the points `(hi, lo)`.
#[derive(Clone, Copy)]
pub struct Points<'a> {
    pub hi: &'a [f64],
    pub lo: &'a [f64],
}

impl<'a> Points<'a> {
    #[inline(always)]
    pub fn d2(&self, i: usize, m: usize) -> f64 {
        d2_parts(self.hi[i], self.hi[i + m], self.hi[i + 2 * m], self.lo[i], self.lo[i + m], self.lo[i + 2 * m])
    }

    #[inline(always)]
    pub fn d3(&self, i: usize, m: usize) -> f64 {
        d3_parts(
            self.hi[i],
            self.hi[i + m],
            self.hi[i + 2 * m],
            self.hi[i + 3 * m],
            self.lo[i],
            self.lo[i + m],
            self.lo[i + 2 * m],
            self.lo[i + 3 * m],
        )
    }

    pub fn len(&self) -> usize {
        self.hi.len()
    }

    pub fn is_empty(&self) -> bool {
        self.hi.is_empty()
    }
}

/// Sum of `f(k)^2` for `k in 0..len` with eight independent accumulators, so the compiler can
/// keep the loop in vector registers.
#[inline(always)]
pub(crate) fn lanes_sum_sq(len: usize, f: impl Fn(usize) -> f64) -> f64 {
    let mut acc = [0.0f64; 8];
    let full = len - len % 8;
    let mut k = 0;
    while k < full {
        for (j, a) in acc.iter_mut().enumerate() {
            let v = f(k + j);
            *a += v * v;
        }
        k += 8;
    }
    let mut tail = 0.0;
    for k in full..len {
        let v = f(k);
        tail += v * v;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

#[inline(always)]
fn d2_block_body(h: &[f64], l: &[f64], a: usize, len: usize, m: usize) -> f64 {
    let (h0, h1, h2) = (&h[a..a + len], &h[a + m..a + m + len], &h[a + 2 * m..a + 2 * m + len]);
    let (l0, l1, l2) = (&l[a..a + len], &l[a + m..a + m + len], &l[a + 2 * m..a + 2 * m + len]);
    lanes_sum_sq(len, |k| d2_parts(h0[k], h1[k], h2[k], l0[k], l1[k], l2[k]))
}

#[inline(always)]
fn d3_block_body(h: &[f64], l: &[f64], a: usize, len: usize, m: usize) -> f64 {
    let s = |o: usize| a + o..a + o + len;
    let (h0, h1, h2, h3) = (&h[s(0)], &h[s(m)], &h[s(2 * m)], &h[s(3 * m)]);
    let (l0, l1, l2, l3) = (&l[s(0)], &l[s(m)], &l[s(2 * m)], &l[s(3 * m)]);
    lanes_sum_sq(len, |k| d3_parts(h0[k], h1[k], h2[k], h3[k], l0[k], l1[k], l2[k], l3[k]))
}

#[inline(always)]
fn d2_squares_body(h: &[f64], l: &[f64], a: usize, m: usize, out: &mut [f64]) {
    let len = out.len();
    let (h0, h1, h2) = (&h[a..a + len], &h[a + m..a + m + len], &h[a + 2 * m..a + 2 * m + len]);
    let (l0, l1, l2) = (&l[a..a + len], &l[a + m..a + m + len], &l[a + 2 * m..a + 2 * m + len]);
    for k in 0..len {
        let d = d2_parts(h0[k], h1[k], h2[k], l0[k], l1[k], l2[k]);
        out[k] = d * d;
    }
}

#[inline(always)]
fn d3_squares_body(h: &[f64], l: &[f64], a: usize, m: usize, out: &mut [f64]) {
    let len = out.len();
    let s = |o: usize| a + o..a + o + len;
    let (h0, h1, h2, h3) = (&h[s(0)], &h[s(m)], &h[s(2 * m)], &h[s(3 * m)]);
    let (l0, l1, l2, l3) = (&l[s(0)], &l[s(m)], &l[s(2 * m)], &l[s(3 * m)]);
    for k in 0..len {
        let d = d3_parts(h0[k], h1[k], h2[k], h3[k], l0[k], l1[k], l2[k], l3[k]);
        out[k] = d * d;
    }
}

// The gap-free, stride-1 inner loops, compiled for the baseline target and for AVX2.
wide_fn!(
    /// `out[k] = d2(a + k, m)^2` for a gap-free record.
    pub d2_squares = d2_squares_body(h: &[f64], l: &[f64], a: usize, m: usize, out: &mut [f64]) -> ()
);
wide_fn!(
    /// `out[k] = d3(a + k, m)^2` for a gap-free record.
    pub d3_squares = d3_squares_body(h: &[f64], l: &[f64], a: usize, m: usize, out: &mut [f64]) -> ()
);

wide_fn!(pub(crate) d2_block = d2_block_body(h: &[f64], l: &[f64], a: usize, len: usize, m: usize) -> f64);
wide_fn!(pub(crate) d3_block = d3_block_body(h: &[f64], l: &[f64], a: usize, len: usize, m: usize) -> f64);

/// Runs `f(lo, hi)` over `0..n` in chunks (in parallel when there are several) and adds the
/// partials in chunk order.
pub fn chunked(n: usize, f: impl Fn(usize, usize) -> SumN + Sync) -> SumN {
    if n <= CHUNK {
        return f(0, n);
    }
    let parts: Vec<SumN> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| f(c * CHUNK, ((c + 1) * CHUNK).min(n)))
        .collect();
    let mut acc = Dd::ZERO;
    let mut cnt = 0;
    for p in parts {
        acc.add(p.sum);
        cnt += p.n;
    }
    SumN { sum: acc.value(), n: cnt }
}

/// Sum of `d2(i, m)^2` over `i = 0, stride, 2 stride, ...` while `i + 2m <= N-1`, skipping the
/// terms that touch a missing sample. `stride = 1`: overlapping (OAVAR); `stride = m`: AVAR.
pub fn allan_sum(x: Points<'_>, gaps: &Gaps, m: usize, stride: usize) -> SumN {
    let n = x.len();
    if m == 0 || n < 2 * m + 1 {
        return SumN::default();
    }
    let terms = (n - 1 - 2 * m) / stride + 1;
    allan_range(x, gaps, m, stride, 0, terms)
}

/// Like [`allan_sum`] but over the term indices `t0..t1` (term t starts at point `t * stride`).
pub fn allan_range(x: Points<'_>, gaps: &Gaps, m: usize, stride: usize, t0: usize, t1: usize) -> SumN {
    chunked(t1 - t0, |a, b| {
        let (a, b) = (a + t0, b + t0);
        if gaps.is_none() && stride == 1 {
            let len = b - a;
            SumN { sum: d2_block(x.hi, x.lo, a, len, m), n: len as u64 }
        } else {
            let mut s = 0.0;
            let mut cnt = 0;
            for t in a..b {
                let i = t * stride;
                if gaps.points_ok(&[i, i + m, i + 2 * m]) {
                    let d = x.d2(i, m);
                    s += d * d;
                    cnt += 1;
                }
            }
            SumN { sum: s, n: cnt }
        }
    })
}

/// Sum of `d3(i, m)^2` over `i = 0, stride, ...` while `i + 3m <= N-1` (OHVAR with stride 1, HVAR
/// with stride m). With `span = true` a term counts as touching every point of `i..=i+3m` (the
/// modified variance on prefix sums); otherwise only its four points.
pub fn hadamard_sum(x: Points<'_>, gaps: &Gaps, m: usize, stride: usize, span: bool) -> SumN {
    let n = x.len();
    if m == 0 || n < 3 * m + 1 {
        return SumN::default();
    }
    let terms = (n - 1 - 3 * m) / stride + 1;
    hadamard_range(x, gaps, m, stride, span, 0, terms)
}

/// Like [`hadamard_sum`] over term indices `t0..t1`.
pub fn hadamard_range(x: Points<'_>, gaps: &Gaps, m: usize, stride: usize, span: bool, t0: usize, t1: usize) -> SumN {
    chunked(t1 - t0, |a, b| {
        let (a, b) = (a + t0, b + t0);
        if gaps.is_none() && stride == 1 {
            let len = b - a;
            SumN { sum: d3_block(x.hi, x.lo, a, len, m), n: len as u64 }
        } else {
            let mut s = 0.0;
            let mut cnt = 0;
            for t in a..b {
                let i = t * stride;
                let ok = if span {
                    // modified variance: P[i..=i+3m] covers angle points i..=i+3m-1
                    gaps.span_ok(i, i + 3 * m - 1)
                } else {
                    gaps.points_ok(&[i, i + m, i + 2 * m, i + 3 * m])
                };
                if ok {
                    let d = x.d3(i, m);
                    s += d * d;
                    cnt += 1;
                }
            }
            SumN { sum: s, n: cnt }
        }
    })
}

/// A point of the total variance's extended series (docs/algorithms.md section 2), 0-based in a record
/// of `n` points: `x*_{-j} = 2 x_0 - x_j`, `x*_{n-1+j} = 2 x_{n-1} - x_{n-1-j}`, as a list of
/// `(coefficient, original point)`.
#[inline]
fn ext_point(p: isize, n: usize) -> [(f64, usize); 2] {
    let last = (n - 1) as isize;
    if p < 0 {
        [(2.0, 0), (-1.0, (-p) as usize)]
    } else if p > last {
        [(2.0, n - 1), (-1.0, (2 * last - p) as usize)]
    } else {
        [(1.0, p as usize), (0.0, p as usize)]
    }
}

/// One total-variance term `x*_{i-m} - 2 x*_i + x*_{i+m}` centred on point `i` (`1 <= i <= n-2`)
/// of the record made of the `n` points starting at `off` (the reflection is about that record's
/// own ends), evaluated exactly, or `None` when it touches a missing sample.
pub fn total_term(x: Points<'_>, gaps: &Gaps, off: usize, n: usize, i: usize, m: usize) -> Option<f64> {
    let i = i as isize;
    let m_ = m as isize;
    let parts = [(1.0, ext_point(i - m_, n)), (-2.0, ext_point(i, n)), (1.0, ext_point(i + m_, n))];
    let mut pts = [0usize; 6];
    let mut k = 0;
    for (_, pp) in &parts {
        for &(c, p) in pp {
            if c != 0.0 {
                pts[k] = p + off;
                k += 1;
            }
        }
    }
    if !gaps.points_ok(&pts[..k]) {
        return None;
    }
    // grid-split points: the hi combination (coefficients summing to at most 8 in magnitude)
    // is exact in plain arithmetic
    let (mut h, mut l) = (0.0, 0.0);
    for (w, pp) in &parts {
        for &(c, p) in pp {
            let coef = w * c;
            if coef != 0.0 {
                h += coef * x.hi[p + off];
                l += coef * x.lo[p + off];
            }
        }
    }
    Some(h + l)
}

/// Sum of the squared reflected total-variance terms of the record of `n` points from `off`,
/// i.e. those with `i - m < 0` or `i + m > n - 1`, over `i` in `1..=n-2`. Together with the
/// Allan terms that stay inside the record this is the whole total-variance numerator.
pub fn total_reflected(x: Points<'_>, gaps: &Gaps, off: usize, n: usize, m: usize) -> SumN {
    if n < 3 {
        return SumN::default();
    }
    let mut s = Dd::ZERO;
    let mut cnt = 0;
    let mut add = |i: usize| {
        if let Some(t) = total_term(x, gaps, off, n, i, m) {
            s.add(t * t);
            cnt += 1;
        }
    };
    if 2 * m > n - 1 {
        // every term reflects
        for i in 1..=n - 2 {
            add(i);
        }
    } else {
        for i in 1..m.min(n - 1) {
            add(i);
        }
        for i in (n - m).max(1)..=n - 2 {
            add(i);
        }
    }
    SumN { sum: s.value(), n: cnt }
}

/// Sum of the squared reflected terms of a gap-free record of `n` points from `off` with
/// `2m <= n - 1`: at the left end `i = 1..m-1` the term is `2x_0 - x_{m-i} - 2x_i + x_{i+m}`, at
/// the right end `i = n-m..n-2` it is `x_{i-m} - 2x_i + 2x_{n-1} - x_{2(n-1)-i-m}`. The mirrored
/// points run backwards over the same slice as `x_i`, so both ends are straight loops.
#[inline(always)]
fn reflected_body(h: &[f64], l: &[f64], off: usize, n: usize, m: usize) -> f64 {
    if m < 2 {
        return 0.0;
    }
    let k = m - 1;
    let one_end = |x0h: f64, x0l: f64, a0: usize, b0: usize| -> f64 {
        // a: x_i (k points), b: the plain partner (x_{i+m} on the left, x_{i-m} on the right);
        // the mirrored point x_r, r = k-1-j, is read as reversed chunks from the end of a
        let (ah, al) = (&h[a0..a0 + k], &l[a0..a0 + k]);
        let (bh, bl) = (&h[b0..b0 + k], &l[b0..b0 + k]);
        let (x2h, x2l) = (2.0 * x0h, 2.0 * x0l);
        let full = k - k % 8;
        let mut acc = [0.0f64; 8];
        let term = |rh: f64, rl: f64, jh: f64, jl: f64, ph: f64, pl: f64| (((x2h - rh) - 2.0 * jh) + ph) + (((x2l - rl) - 2.0 * jl) + pl);
        for (((((rc, rlc), jc), jlc), pc), plc) in ah
            .rchunks_exact(8)
            .zip(al.rchunks_exact(8))
            .zip(ah[..full].chunks_exact(8))
            .zip(al[..full].chunks_exact(8))
            .zip(bh[..full].chunks_exact(8))
            .zip(bl[..full].chunks_exact(8))
        {
            for q in 0..8 {
                let t = term(rc[7 - q], rlc[7 - q], jc[q], jlc[q], pc[q], plc[q]);
                acc[q] += t * t;
            }
        }
        let mut tail = 0.0;
        for j in full..k {
            let r = k - 1 - j;
            let t = term(ah[r], al[r], ah[j], al[j], bh[j], bl[j]);
            tail += t * t;
        }
        ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
    };
    let left = one_end(h[off], l[off], off + 1, off + m + 1);
    let right = one_end(h[off + n - 1], l[off + n - 1], off + n - m, off + n - 2 * m);
    left + right
}

wide_fn!(reflected_block = reflected_body(h: &[f64], l: &[f64], off: usize, n: usize, m: usize) -> f64);

/// Factors from which the mirror-image terms run by increments ([`reflected_running`]).
pub const RUNNING_MIN_M: usize = 128;

/// The mirror-image terms of [`reflected_body`] by running increments: with the rates
/// `z_k = x_{k+1} - x_k` (exact differences of the split points, [`rates`]), the left-end term
/// `t_i = 2 x_0 - x_{m-i} - 2 x_i + x_{m+i}` (offsets from `off`) moves by
/// `z_{m+i} - 2 z_i + z_{m-i-1}`, the right-end one likewise with the record reversed; the first
/// term of each lane of the segmented sums is formed exactly and the rest run by the
/// increments, formed where the lanes read them ([`running_sum_sq_streams`]).
#[inline(always)]
fn reflected_running_body(h: &[f64], l: &[f64], z: &[f64], off: usize, n: usize, m: usize) -> f64 {
    let k = m - 1;
    let first = |x0: usize, r: usize, j: usize, p: usize| -> f64 {
        let (x2h, x2l) = (2.0 * h[x0], 2.0 * l[x0]);
        (((x2h - h[r]) - 2.0 * h[j]) + h[p]) + (((x2l - l[r]) - 2.0 * l[j]) + l[p])
    };
    let last = k - 1;
    let seg = crate::running::lane_stride(k);
    // left end: w_j = z[off+m+1+j] - 2 z[off+1+j] + z[off+m-2-j], j < k - 1, formed as
    // (a - b) + (c - b) where the lanes read them (`Three`); each lane starts from its exact
    // term (left term i = j + 1: 2 x_0 - x_{m-i} - 2 x_i + x_{m+i})
    let inc = Three::<false, false, true>::new(&z[off + m + 1..off + m + 1 + last], &z[off + 1..off + 1 + last], &z[off + m - 1 - last..off + m - 1]);
    let starts = std::array::from_fn(|l| {
        let i = 1 + l * seg;
        first(off, off + m - i, off + i, off + m + i)
    });
    let left = running_sum_sq_streams(starts, &inc, k);
    // right end: w_j = z[off+n-3-j] - 2 z[off+n-m+j] + z[off+n-2m+j]; right term j:
    // 2 x_{n-1} - x_{n-2-j} - 2 x_{n-m+j} + x_{n-2m+j}
    let inc = Three::<true, false, false>::new(&z[off + n - 2 - last..off + n - 2], &z[off + n - m..off + n - m + last], &z[off + n - 2 * m..off + n - 2 * m + last]);
    let starts = std::array::from_fn(|l| {
        let j = l * seg;
        first(off + n - 1, off + n - 2 - j, off + n - m + j, off + n - 2 * m + j)
    });
    let right = running_sum_sq_streams(starts, &inc, k);
    left + right
}

wide_fn!(reflected_running = reflected_running_body(h: &[f64], l: &[f64], z: &[f64], off: usize, n: usize, m: usize) -> f64);

/// The rates between consecutive points, `z_k = x_{k+1} - x_k` (the high parts lie on one grid,
/// so their difference is exact; one rounding in all).
pub fn rates(x: Points<'_>) -> Vec<f64> {
    x.hi.windows(2).zip(x.lo.windows(2)).map(|(h, l)| (h[1] - h[0]) + (l[1] - l[0])).collect()
}

/// [`total_reflected`] with the gap-free fast paths where they apply: given the rates `z`
/// between the points up to a constant offset (as from [`rates`], or the raw rate samples: the
/// increments cancel any offset) and from `RUNNING_MIN_M` on, by running increments, else term
/// by term.
pub fn total_reflected_fast(x: Points<'_>, rates: Option<&[f64]>, gaps: &Gaps, off: usize, n: usize, m: usize) -> SumN {
    if gaps.is_none() && n >= 3 && 2 * m <= n - 1 {
        let cnt = 2 * (m - 1);
        if let (Some(z), true) = (rates, m >= RUNNING_MIN_M) {
            return SumN { sum: reflected_running(x.hi, x.lo, z, off, n, m), n: cnt as u64 };
        }
        return SumN { sum: reflected_block(x.hi, x.lo, off, n, m), n: cnt as u64 };
    }
    total_reflected(x, gaps, off, n, m)
}

/// [`total_reflected`] over a whole record.
pub fn total_reflected_sum(x: Points<'_>, gaps: &Gaps, m: usize) -> SumN {
    total_reflected_fast(x, None, gaps, 0, x.len(), m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::series::{DataType, Series};
    use crate::testutil::{lcg_normal, naive_d2, naive_d3};

    #[test]
    fn d2_and_d3_are_exact_on_huge_offsets() {
        // angle points 2^50 + k/4 and small ones mixed: every d2/d3 has an exact integer value
        // (in quarters) that naive f64 arithmetic on the raw points would lose
        let mut seed = 99u64;
        let q: Vec<i64> = (0..400)
            .map(|i| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let small = (seed >> 40) as i64 % 1000 - 500;
                if i % 97 == 0 { small } else { (1i64 << 52) + small }
            })
            .collect();
        let x: Vec<f64> = q.iter().map(|&v| v as f64 / 4.0).collect();
        let s = Series::new(&x, 1.0, DataType::Angle).unwrap();
        let p = Points { hi: &s.hi, lo: &s.lo };
        for m in [1usize, 3, 50] {
            for i in 0..x.len() - 3 * m {
                let d2 = q[i + 2 * m] - 2 * q[i + m] + q[i];
                let d3 = q[i + 3 * m] - 3 * q[i + 2 * m] + 3 * q[i + m] - q[i];
                assert_eq!(p.d2(i, m), d2 as f64 / 4.0);
                assert_eq!(p.d3(i, m), d3 as f64 / 4.0);
            }
        }
    }

    #[test]
    fn reflected_fast_path_equals_generic() {
        let y = lcg_normal(3001, 17);
        let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
        let x = Points { hi: &s.hi, lo: &s.lo };
        for (off, n) in [(0usize, 3002usize), (17, 1000), (500, 2001)] {
            for m in [1usize, 2, 3, 10, 63, 64, 65, 100, 499, 1000] {
                if 2 * m > n - 1 {
                    continue;
                }
                let z = rates(x);
                let a = total_reflected_fast(x, Some(&z), &s.gaps, off, n, m);
                let b = total_reflected(x, &s.gaps, off, n, m);
                assert_eq!(a.n, b.n);
                assert!((a.sum - b.sum).abs() <= 1e-12 * b.sum.max(1e-300), "off={off} n={n} m={m}");
            }
        }
    }

    #[test]
    fn kernels_match_naive_definitions() {
        for &n in &[7usize, 64, 1001, 70_001] {
            let y = lcg_normal(n, 7 + n as u64);
            let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
            let xs: Vec<f64> = (0..s.len()).map(|p| s.point(p).value()).collect();
            let x = Points { hi: &s.hi, lo: &s.lo };
            for &m in &[1usize, 2, 3, 5, 16, 100] {
                for stride in [1, m] {
                    let got = allan_sum(x, &s.gaps, m, stride);
                    let (want, wn) = naive_d2(&xs, m, stride);
                    assert_eq!(got.n, wn);
                    if wn > 0 {
                        assert!((got.sum - want).abs() <= 1e-12 * want, "n={n} m={m} stride={stride}");
                    }
                    let got = hadamard_sum(x, &s.gaps, m, stride, false);
                    let (want, wn) = naive_d3(&xs, m, stride);
                    assert_eq!(got.n, wn);
                    if wn > 0 {
                        assert!((got.sum - want).abs() <= 1e-12 * want);
                    }
                }
            }
        }
    }
}
