//! Segmented running sums: `sum_k d(k)^2` where `d` runs along a block by increments,
//! `d(k) = d0 + w[0] + ... + w[k-1]` (and the doubly running form of the modified variance).
//!
//! Every sliding estimator term here has this shape: an Allan term at a large factor moves by a
//! third difference of the rates per position, a TOTVAR mirror term by a difference of three
//! rates. The block is cut into 16 segments whose start values come either from `d0` and the
//! segment sums in double-double ([`running_sum_sq`]) or, exactly, from the caller
//! ([`running_sum_sq_streams`], which can also form the increments from the samples where the
//! lanes read them, [`Three`], so no buffer of increments is written and read back); the
//! segments then run side by side (16 independent chains, AVX2 with a 4x4 in-register
//! transpose where the CPU has it). Inside a segment the running value is a plain f64, so its
//! rounding (near 1e-13 relative for blocks of 2^14) ends with the segment and never crosses a
//! block: callers start each block (or each lane) from exact sums.

use crate::dd::Dd;

/// Lanes of the segmented running sums.
pub(crate) const LANES: usize = 16;

/// `sum_{k < w.len()} d(k)^2` with `d(k) = d0 + w[0] + ... + w[k-1]` (the last increment is not
/// used). The block is cut into [`LANES`] segments whose start values come from `d0` and the
/// segment sums by double-double additions; inside a segment the running value is a plain
/// f64 (at most `w.len() / LANES` additions, so its rounding stays near 1e-13 relative and ends
/// with the segment). The lanes run side by side, so no dependency chain limits the loop.
#[inline(always)]
pub fn running_sum_sq(d0: Dd, w: &[f64]) -> f64 {
    segmented::<false>(Dd::ZERO, d0, w, true)
}

/// `sum_k v(k)^2` for the doubly running `v(k) = v0 + u(0) + ... + u(k-1)`,
/// `u(k) = u0 + w[0] + ... + w[k-1]`, segmented as in [`running_sum_sq`]: the segment start
/// values follow from each segment's sum `W` and first moment `M = sum_r r w[r]` (about the
/// segment start) as `U' = U + W`, `V' = V + L U + (L - 1) W - M`, in double-double.
#[inline(always)]
pub(crate) fn running2_sum_sq(u0: Dd, v0: Dd, w: &[f64]) -> f64 {
    segmented::<true>(u0, v0, w, true)
}

/// Both forms: `DOUBLE = false` runs `v` on `w` directly (`u0` unused, `V' = V + W`), `DOUBLE =
/// true` runs `u` on `w` and `v` on `u`; `fast` selects the AVX2 lane loop where the CPU has it.
#[inline(always)]
fn segmented<const DOUBLE: bool>(u0: Dd, v0: Dd, w: &[f64], fast: bool) -> f64 {
    let seg = w.len() / LANES;
    let (mut u, mut v) = ([0.0f64; LANES], [0.0f64; LANES]);
    let (mut uu, mut vv) = (u0, v0);
    for l in 0..LANES {
        u[l] = uu.value();
        v[l] = vv.value();
        // the segment's sum (eight lanes, then the rest) and, for the double form, first moment
        let part = &w[l * seg..(l + 1) * seg];
        let (mut sw, mut sm) = ([0.0f64; 8], [0.0f64; 8]);
        let full = seg - seg % 8;
        for (c, chunk) in part[..full].chunks_exact(8).enumerate() {
            for j in 0..8 {
                sw[j] += chunk[j];
                if DOUBLE {
                    sm[j] += (c * 8 + j) as f64 * chunk[j];
                }
            }
        }
        let (mut tw, mut tm) = (0.0, 0.0);
        for (r, &x) in part.iter().enumerate().skip(full) {
            tw += x;
            if DOUBLE {
                tm += r as f64 * x;
            }
        }
        for j in 0..8 {
            tw += sw[j];
            tm += sm[j];
        }
        if DOUBLE {
            let mut lu = Dd::ZERO;
            lu.add_scaled(uu, seg as f64);
            vv.add_dd(lu);
            vv.add((seg as f64 - 1.0) * tw);
            vv.add(-tm);
            uu.add(tw);
        } else {
            vv.add(tw);
        }
    }
    run_lanes::<DOUBLE, [f64]>(w, w.len(), seg, v, u, fast)
}

/// `sum_{k < terms} d(k)^2` with `d(k) = d(0) + w[0] + ... + w[k-1]`, given the exact values
/// at the segment starts, `starts[l] = d(l * lane_stride(terms))` (the caller forms them directly,
/// so no pass over the increments for segment sums is needed and no rounding carries from one
/// segment to the next). The increments come from `inc`, a slice or values formed where the
/// lanes read them ([`Three`]: no buffer of increments is written and read back); `inc.len()` is
/// at least `terms - 1` (the increment after the last term is never read). The lanes and the
/// remainder run as in [`running_sum_sq`]; a formed source gives the same bits as the slice of
/// the same increments. Needs `terms >= LANES`.
#[inline(always)]
pub(crate) fn running_sum_sq_streams<I: Increments + ?Sized>(starts: [f64; LANES], inc: &I, terms: usize) -> f64 {
    run_lanes::<false, I>(inc, terms, lane_stride(terms), starts, [0.0; LANES], true)
}

/// Segment length of [`running_sum_sq_streams`] for `terms` terms: about `terms / LANES`, but
/// from 128 on a multiple of 8 whose eighth is odd (1016 for 2^14 terms, not 1024), so that the
/// lanes' reads at one step fall in 16 different cache sets. With a stride of a multiple of 4 KiB
/// (the sums of 2^14 terms, split evenly) all 16 lanes and the streams they read map to one set
/// of the 12-way L1 and evict each other: the lanes run at half speed. The terms past the last
/// whole segment (fewer than 16 x 16) continue from the last lane.
pub(crate) fn lane_stride(terms: usize) -> usize {
    let even = terms / LANES;
    if even < 128 {
        return even;
    }
    let q = even / 8;
    8 * if q % 2 == 1 { q } else { q - 1 }
}

/// Where the lane loops read the increments `w[j]`, `j < len()`: a slice, or values formed on
/// the fly from the samples ([`Three`]).
pub(crate) trait Increments {
    /// How many increments can be read.
    fn len(&self) -> usize;
    /// `w[j]`, `j < len()`.
    fn at(&self, j: usize) -> f64;
    /// `w[j .. j + 4]` as one vector.
    ///
    /// # Safety
    /// The CPU has AVX2 and `j + 4 <= len()`.
    #[cfg(target_arch = "x86_64")]
    unsafe fn at4(&self, j: usize) -> std::arch::x86_64::__m256d;
}

impl Increments for [f64] {
    #[inline(always)]
    fn len(&self) -> usize {
        <[f64]>::len(self)
    }
    #[inline(always)]
    fn at(&self, j: usize) -> f64 {
        self[j]
    }
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn at4(&self, j: usize) -> std::arch::x86_64::__m256d {
        // SAFETY: j + 4 <= len() (the caller's contract)
        unsafe { std::arch::x86_64::_mm256_loadu_pd(self.as_ptr().add(j)) }
    }
}

/// The increments `w_j = (a_j - b_j) + (c_j - b_j)` of the Allan term at a large factor
/// (`a`, `b`, `c` the rates at `i + 2m`, `i + m`, `i`) and of the mirror-image TOTVAR terms
/// (docs/algorithms.md section 2 in rate form), from three equally long streams, each read forwards
/// or, with its flag set, backwards (`a_j = a[len - 1 - j]`). Each difference is of two rates
/// that are within a factor of two of each other under a bias, hence exact (Sterbenz), so no
/// offset needs removing.
pub(crate) struct Three<'a, const RA: bool, const RB: bool, const RC: bool> {
    a: &'a [f64],
    b: &'a [f64],
    c: &'a [f64],
}

impl<'a, const RA: bool, const RB: bool, const RC: bool> Three<'a, RA, RB, RC> {
    /// The three streams (of equal length).
    pub(crate) fn new(a: &'a [f64], b: &'a [f64], c: &'a [f64]) -> Self {
        assert!(a.len() == b.len() && b.len() == c.len(), "streams of {}, {} and {} values", a.len(), b.len(), c.len());
        Three { a, b, c }
    }
}

/// Element `j` of a stream read forwards or backwards.
#[inline(always)]
fn stream_at<const REV: bool>(s: &[f64], j: usize) -> f64 {
    if REV {
        s[s.len() - 1 - j]
    } else {
        s[j]
    }
}

/// Elements `j .. j + 4` of a stream read forwards or backwards.
///
/// # Safety
/// AVX2 and `j + 4 <= s.len()`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn stream_at4<const REV: bool>(s: &[f64], j: usize) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    // SAFETY: both loads stay inside `s` (j + 4 <= s.len()), and AVX2 is present
    unsafe {
        if REV {
            _mm256_permute4x64_pd(_mm256_loadu_pd(s.as_ptr().add(s.len() - 4 - j)), 0x1B)
        } else {
            _mm256_loadu_pd(s.as_ptr().add(j))
        }
    }
}

impl<const RA: bool, const RB: bool, const RC: bool> Increments for Three<'_, RA, RB, RC> {
    #[inline(always)]
    fn len(&self) -> usize {
        self.a.len()
    }
    #[inline(always)]
    fn at(&self, j: usize) -> f64 {
        let b = stream_at::<RB>(self.b, j);
        (stream_at::<RA>(self.a, j) - b) + (stream_at::<RC>(self.c, j) - b)
    }
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn at4(&self, j: usize) -> std::arch::x86_64::__m256d {
        use std::arch::x86_64::*;
        // SAFETY: j + 4 <= len() (the caller's contract), the streams are equally long
        unsafe {
            let b = stream_at4::<RB>(self.b, j);
            _mm256_add_pd(_mm256_sub_pd(stream_at4::<RA>(self.a, j), b), _mm256_sub_pd(stream_at4::<RC>(self.c, j), b))
        }
    }
}

/// Writes the increments `inc[0 .. w.len()]` to `w` (for the paths that start their lanes from
/// segment sums, which need the increments twice).
#[inline(always)]
pub(crate) fn write_increments<I: Increments + ?Sized>(inc: &I, w: &mut [f64]) {
    for (j, v) in w.iter_mut().enumerate() {
        *v = inc.at(j);
    }
}

/// For each lane `l`, the sum of the increments `inc[l seg .. l step]` (`step - seg` a multiple
/// of 4: a lane that starts `l (step - seg)` terms before the grid point `l step`), in four
/// plain accumulators (increment `j` into accumulator `(j - l seg) mod 4`), AVX2 where the CPU
/// has it (the same additions in the same order either way).
pub(crate) fn back_sums<I: Increments + ?Sized>(inc: &I, seg: usize, step: usize) -> [f64; LANES] {
    assert!(step >= seg && (step - seg) % 4 == 0 && (LANES - 1) * step <= inc.len(), "back sums of {seg}/{step} over {} increments", inc.len());
    #[cfg(target_arch = "x86_64")]
    {
        if crate::avx2() {
            // SAFETY: AVX2 is present, and every read lies below (LANES - 1) step <= inc.len()
            return unsafe { back_sums_avx2(inc, seg, step) };
        }
    }
    std::array::from_fn(|l| {
        let mut acc = [0.0f64; 4];
        for j in (l * seg..l * step).step_by(4) {
            for (q, a) in acc.iter_mut().enumerate() {
                *a += inc.at(j + q);
            }
        }
        (acc[0] + acc[1]) + (acc[2] + acc[3])
    })
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn back_sums_avx2<I: Increments + ?Sized>(inc: &I, seg: usize, step: usize) -> [f64; LANES] {
    use std::arch::x86_64::*;
    std::array::from_fn(|l| {
        // SAFETY: AVX2 is present and j + 4 <= l step <= inc.len() (checked by the caller)
        unsafe {
            let mut acc = _mm256_setzero_pd();
            for j in (l * seg..l * step).step_by(4) {
                acc = _mm256_add_pd(acc, inc.at4(j));
            }
            let mut a = [0.0f64; 4];
            _mm256_storeu_pd(a.as_mut_ptr(), acc);
            (a[0] + a[1]) + (a[2] + a[3])
        }
    })
}

/// The lane loops of the segmented forms over `terms` terms, lane `l` from term `l seg` and its
/// start values `v` (and `u`), then the remainder past the last whole segment; the sum of
/// squares (`LANES seg <= terms`). Only the increments that enter a squared value are read
/// (`terms - 1` of them).
#[inline(always)]
fn run_lanes<const DOUBLE: bool, I: Increments + ?Sized>(w: &I, terms: usize, seg: usize, mut v: [f64; LANES], mut u: [f64; LANES], fast: bool) -> f64 {
    let readable = w.len().min(terms.saturating_sub(1));
    let mut sq = [0.0f64; LANES];
    let done = if fast { lanes_fast::<DOUBLE, I>(w, seg, readable, &mut v, &mut u, &mut sq) } else { 0 };
    let get = |j: usize| if j < readable { w.at(j) } else { 0.0 };
    for k in done..seg {
        for l in 0..LANES {
            let x = v[l];
            sq[l] += x * x;
            if DOUBLE {
                v[l] = x + u[l];
                u[l] += get(l * seg + k);
            } else {
                v[l] = x + get(l * seg + k);
            }
        }
    }
    // the remainder continues from the end of the last lane
    let (mut x, mut y) = (v[LANES - 1], u[LANES - 1]);
    let mut tail = 0.0;
    for j in LANES * seg..terms {
        tail += x * x;
        let d = get(j);
        if DOUBLE {
            x += y;
            y += d;
        } else {
            x += d;
        }
    }
    let mut s = 0.0;
    for q in sq.chunks(4) {
        s += (q[0] + q[1]) + (q[2] + q[3]);
    }
    s + tail
}

/// The lane loops of [`running_sum_sq`] (`DOUBLE = false`: `sq += d^2; d += w`) and
/// [`running2_sum_sq`] (`DOUBLE = true`: `sq += d^2; d += u; u += w`) over the first steps of
/// every lane (a multiple of four, as many as read only the first `readable` increments), with
/// AVX2 when the CPU has it: each lane reads its own segment, so four contiguous increments of
/// four segments are loaded (or formed) and transposed in registers. The same additions and
/// multiplications as the scalar loop, in the same order (no FMA), so both give identical
/// results. Returns the number of steps done (0 without AVX2).
#[inline(always)]
fn lanes_fast<const DOUBLE: bool, I: Increments + ?Sized>(w: &I, seg: usize, readable: usize, d: &mut [f64; LANES], u: &mut [f64; LANES], sq: &mut [f64; LANES]) -> usize {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::avx2() && seg > 0 {
            // the last lane's step k reads up to (LANES - 1) seg + k + 3
            let room = readable.saturating_sub((LANES - 1) * seg).min(seg);
            let steps = room - room % 4;
            // SAFETY: AVX2 is present (checked above) and every read stays inside the readable
            // increments: lane l reads l * seg + k .. l * seg + k + 4 with k + 4 <= steps <= room.
            unsafe { lanes_avx2::<DOUBLE, I>(w, seg, steps, d, u, sq) };
            return steps;
        }
    }
    let _ = (w, seg, readable, d, u, sq);
    0
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lanes_avx2<const DOUBLE: bool, I: Increments + ?Sized>(w: &I, seg: usize, steps: usize, d: &mut [f64; LANES], u: &mut [f64; LANES], sq: &mut [f64; LANES]) {
    use std::arch::x86_64::*;
    // SAFETY (all of the body): the pointers address the lanes' arrays, and the increments read
    // are inside `w` (see `lanes_fast`)
    unsafe {
        let load = |a: &[f64; LANES], g: usize| _mm256_loadu_pd(a.as_ptr().add(4 * g));
        // the four groups of four lanes in named variables (an array indexed in a loop the
        // compiler does not unroll would keep them on the stack)
        let (mut d0, mut d1, mut d2, mut d3) = (load(d, 0), load(d, 1), load(d, 2), load(d, 3));
        let (mut u0, mut u1, mut u2, mut u3) = (load(u, 0), load(u, 1), load(u, 2), load(u, 3));
        let (mut s0, mut s1, mut s2, mut s3) = (load(sq, 0), load(sq, 1), load(sq, 2), load(sq, 3));
        let mut k = 0;
        while k < steps {
            group::<DOUBLE, I>(w, 0, seg, k, &mut d0, &mut u0, &mut s0);
            group::<DOUBLE, I>(w, 1, seg, k, &mut d1, &mut u1, &mut s1);
            group::<DOUBLE, I>(w, 2, seg, k, &mut d2, &mut u2, &mut s2);
            group::<DOUBLE, I>(w, 3, seg, k, &mut d3, &mut u3, &mut s3);
            k += 4;
        }
        for (g, (dv, (uv, sv))) in [d0, d1, d2, d3].into_iter().zip([u0, u1, u2, u3].into_iter().zip([s0, s1, s2, s3])).enumerate() {
            _mm256_storeu_pd(d.as_mut_ptr().add(4 * g), dv);
            _mm256_storeu_pd(u.as_mut_ptr().add(4 * g), uv);
            _mm256_storeu_pd(sq.as_mut_ptr().add(4 * g), sv);
        }
    }
}

/// Four steps (`k .. k + 4`) of the lanes `4 g .. 4 g + 4`: their increments loaded (or
/// formed) as four rows of four, transposed into four columns, one per step.
///
/// # Safety
/// AVX2, and the increments `l seg + k .. l seg + k + 4` of the four lanes are readable.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn group<const DOUBLE: bool, I: Increments + ?Sized>(w: &I, g: usize, seg: usize, k: usize, dv: &mut std::arch::x86_64::__m256d, uv: &mut std::arch::x86_64::__m256d, sv: &mut std::arch::x86_64::__m256d) {
    use std::arch::x86_64::*;
    // SAFETY: the caller's contract
    unsafe {
        let r0 = w.at4((4 * g) * seg + k);
        let r1 = w.at4((4 * g + 1) * seg + k);
        let r2 = w.at4((4 * g + 2) * seg + k);
        let r3 = w.at4((4 * g + 3) * seg + k);
        let t0 = _mm256_unpacklo_pd(r0, r1);
        let t1 = _mm256_unpackhi_pd(r0, r1);
        let t2 = _mm256_unpacklo_pd(r2, r3);
        let t3 = _mm256_unpackhi_pd(r2, r3);
        let cols = [
            _mm256_permute2f128_pd(t0, t2, 0x20),
            _mm256_permute2f128_pd(t1, t3, 0x20),
            _mm256_permute2f128_pd(t0, t2, 0x31),
            _mm256_permute2f128_pd(t1, t3, 0x31),
        ];
        for c in cols {
            *sv = _mm256_add_pd(*sv, _mm256_mul_pd(*dv, *dv));
            if DOUBLE {
                *dv = _mm256_add_pd(*dv, *uv);
                *uv = _mm256_add_pd(*uv, c);
            } else {
                *dv = _mm256_add_pd(*dv, c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::lcg_normal;

    /// Direct double-double reference of both running forms.
    fn reference(u0: f64, v0: f64, w: &[f64]) -> (f64, f64) {
        let (mut d, mut u, mut v) = (Dd { hi: u0, lo: 0.0 }, Dd { hi: u0, lo: 0.0 }, Dd { hi: v0, lo: 0.0 });
        let (mut s1, mut s2) = (Dd::ZERO, Dd::ZERO);
        for &x in w {
            s1.add(d.value() * d.value());
            d.add(x);
            s2.add(v.value() * v.value());
            v.add_dd(u);
            u.add(x);
        }
        (s1.value(), s2.value())
    }

    /// The running values at the segment starts of `terms` terms, exactly (double-double
    /// prefix of the increments from `d0`).
    fn exact_starts(d0: f64, w: &[f64], terms: usize) -> [f64; LANES] {
        let seg = lane_stride(terms);
        let mut starts = [0.0; LANES];
        let mut d = Dd { hi: d0, lo: 0.0 };
        for k in 0..terms {
            if k % seg == 0 && k / seg < LANES {
                starts[k / seg] = d.value();
            }
            if k < w.len() {
                d.add(w[k]);
            }
        }
        starts
    }

    #[test]
    fn exact_segment_starts_give_the_reference() {
        for len in [16usize, 17, 100, 1000, 4099, 8191] {
            let mut w = lcg_normal(len, 3 * len as u64);
            w[len / 2] = -1e5; // a jump that stays
            let d0 = 12.5;
            let got = running_sum_sq_streams(exact_starts(d0, &w, len), &w[..], len);
            let (want, _) = reference(d0, 0.0, &w);
            assert!((got - want).abs() <= 1e-12 * want, "len {len}: {got} vs {want}");
        }
    }

    /// The increments of [`Three`] built into a buffer, element by element.
    fn three_built(a: &[f64], b: &[f64], c: &[f64], rev: [bool; 3]) -> Vec<f64> {
        let n = a.len();
        let at = |s: &[f64], r: bool, j: usize| if r { s[n - 1 - j] } else { s[j] };
        (0..n).map(|j| (at(a, rev[0], j) - at(b, rev[1], j)) + (at(c, rev[2], j) - at(b, rev[1], j))).collect()
    }

    /// The running sum over increments formed by [`Three`] with the directions `rev`, through
    /// the AVX2 lanes (`fast`) or the scalar loop.
    fn three_sum(starts: [f64; LANES], s: [&[f64]; 3], rev: [bool; 3], terms: usize, fast: bool) -> f64 {
        fn go<const RA: bool, const RB: bool, const RC: bool>(starts: [f64; LANES], s: [&[f64]; 3], terms: usize, fast: bool) -> f64 {
            run_lanes::<false, _>(&Three::<RA, RB, RC>::new(s[0], s[1], s[2]), terms, lane_stride(terms), starts, [0.0; LANES], fast)
        }
        match rev {
            [false, false, false] => go::<false, false, false>(starts, s, terms, fast),
            [false, false, true] => go::<false, false, true>(starts, s, terms, fast),
            [true, false, false] => go::<true, false, false>(starts, s, terms, fast),
            [true, true, false] => go::<true, true, false>(starts, s, terms, fast),
            _ => unreachable!("not a pattern the callers use"),
        }
    }

    #[test]
    fn formed_increments_equal_the_built_ones() {
        // streams around a bias of 1e4 with a jump; every direction pattern the callers use;
        // lengths with and without a remainder past the last whole segment (16 seg exactly is
        // where the last lane's final increment would lie past the streams)
        for terms in [16usize, 17, 64, 65, 100, 1024, 1031, 4096, 16384] {
            let streams: Vec<Vec<f64>> = (0..3u64)
                .map(|k| {
                    let mut v = lcg_normal(terms - 1, 7 * terms as u64 + k);
                    v.iter_mut().for_each(|x| *x += 1e4);
                    if terms > 100 {
                        v[terms / 3] += 1e6;
                    }
                    v
                })
                .collect();
            let s = [&streams[0][..], &streams[1][..], &streams[2][..]];
            for rev in [[false, false, false], [false, false, true], [true, false, false], [true, true, false]] {
                let w = three_built(s[0], s[1], s[2], rev);
                let starts = exact_starts(-3.25, &w, terms);
                let built = running_sum_sq_streams(starts, &w[..], terms);
                let formed = three_sum(starts, s, rev, terms, true);
                let scalar = three_sum(starts, s, rev, terms, false);
                assert_eq!(formed.to_bits(), built.to_bits(), "terms {terms}, {rev:?}: formed {formed} vs built {built}");
                assert_eq!(scalar.to_bits(), built.to_bits(), "terms {terms}, {rev:?}: scalar {scalar} vs built {built}");
                let mut full = w.clone();
                full.push(0.0);
                let (want, _) = reference(-3.25, 0.0, &full);
                assert!((formed - want).abs() <= 1e-12 * want, "terms {terms}, {rev:?}: {formed} vs {want}");
            }
        }
    }

    #[test]
    fn back_sums_equal_their_definition() {
        let z: Vec<f64> = lcg_normal(3 * 16384, 5).iter().map(|v| v + 1e4).collect();
        let (a, b, c) = (&z[2 * 16384..3 * 16384 - 1], &z[16384..2 * 16384 - 1], &z[..16384 - 1]);
        let inc = Three::<false, false, true>::new(a, b, c);
        let got = back_sums(&inc, 1016, 1024);
        for (l, &g) in got.iter().enumerate() {
            // the definition, in the same four accumulators
            let mut acc = [0.0f64; 4];
            for (k, j) in (l * 1016..l * 1024).enumerate() {
                acc[k % 4] += inc.at(j);
            }
            let want = (acc[0] + acc[1]) + (acc[2] + acc[3]);
            assert_eq!(g.to_bits(), want.to_bits(), "lane {l}: {g} vs {want}");
        }
        assert_eq!(got[0], 0.0);
    }

    #[test]
    fn lane_strides_spread_over_cache_sets() {
        // at one step the 16 lanes read 16 different lines of 64 bytes modulo 4 KiB (the L1 set
        // index), and the terms past the lanes stay few
        for terms in [2048usize, 4095, 8191, 16383, 16384, 65536, 100_000] {
            let seg = lane_stride(terms);
            assert!(LANES * seg <= terms && terms - LANES * seg < LANES * 16, "terms {terms}: stride {seg}");
            let mut sets: Vec<usize> = (0..LANES).map(|l| (l * seg * 8 / 64) % 64).collect();
            sets.sort_unstable();
            sets.dedup();
            assert_eq!(sets.len(), LANES, "terms {terms}: stride {seg} puts lanes in the same set");
        }
        assert_eq!(lane_stride(100), 100 / LANES);
    }

    #[test]
    fn lanes_equal_scalar_and_reference() {
        for len in [1usize, 15, 16, 17, 63, 64, 100, 1000, 4099, 16384] {
            let mut w = lcg_normal(len, len as u64);
            if len > 100 {
                w[len / 3] = 1e6; // a jump that stays
            }
            let (u0, v0) = (3.5, -1e3);
            let a = segmented::<false>(Dd::ZERO, Dd { hi: u0, lo: 0.0 }, &w, true);
            let b = segmented::<false>(Dd::ZERO, Dd { hi: u0, lo: 0.0 }, &w, false);
            assert_eq!(a.to_bits(), b.to_bits(), "len {len}: the AVX2 lanes and the scalar loop differ");
            let c = segmented::<true>(Dd { hi: u0, lo: 0.0 }, Dd { hi: v0, lo: 0.0 }, &w, true);
            let d = segmented::<true>(Dd { hi: u0, lo: 0.0 }, Dd { hi: v0, lo: 0.0 }, &w, false);
            assert_eq!(c.to_bits(), d.to_bits(), "len {len}: double form differs");
            let (r1, r2) = reference(u0, v0, &w);
            assert!((a - r1).abs() <= 1e-12 * r1, "len {len}: {a} vs {r1}");
            assert!((c - r2).abs() <= 1e-12 * r2, "len {len}: {c} vs {r2}");
        }
    }
}
