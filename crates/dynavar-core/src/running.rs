//! Segmented running sums: `sum_k d(k)^2` where `d` runs along a block by increments,
//! `d(k) = d0 + w[0] + ... + w[k-1]` (and the doubly running form of the modified variance).
//!
//! Every sliding estimator term here has this shape: an Allan term at a large factor moves by a
//! third difference of the rates per position, a TOTVAR mirror term by a difference of three
//! rates. The block is cut into 16 segments whose start values come from `d0` and the segment
//! sums in double-double; the segments then run side by side (16 independent chains, AVX2 with
//! a 4x4 in-register transpose where the CPU has it). Inside a segment the running value is a
//! plain f64, so its rounding (near 1e-13 relative for blocks of 2^14) ends with the segment and
//! never crosses a block: callers start each block from exact sums.

use crate::dd::Dd;

/// Lanes of the segmented running sums.
const LANES: usize = 16;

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
    run_lanes::<DOUBLE>(w, seg, v, u, fast)
}

/// `sum_k d(k)^2` with `d(k) = d(0) + w[0] + ... + w[k-1]`, given the exact values at the
/// segment starts, `starts[l] = d(l * (w.len() / LANES))` (the caller forms them directly, so
/// no pass over `w` for segment sums is needed and no rounding carries from one segment to the
/// next). The lanes and the remainder run as in [`running_sum_sq`]. Needs `w.len() >= LANES`.
#[inline(always)]
pub(crate) fn running_sum_sq_from_starts(starts: [f64; LANES], w: &[f64]) -> f64 {
    run_lanes::<false>(w, segment_len(w.len()), starts, [0.0; LANES], true)
}

/// Segment length of [`running_sum_sq_from_starts`] for `len` increments.
pub(crate) fn segment_len(len: usize) -> usize {
    len / LANES
}

/// The lane loops of the segmented forms from the lanes' start values `v` (and `u`), then the
/// remainder past the last whole segment; the sum of squares.
#[inline(always)]
fn run_lanes<const DOUBLE: bool>(w: &[f64], seg: usize, mut v: [f64; LANES], mut u: [f64; LANES], fast: bool) -> f64 {
    let mut sq = [0.0f64; LANES];
    let done = if fast { lanes_fast::<DOUBLE>(w, seg, &mut v, &mut u, &mut sq) } else { 0 };
    for k in done..seg {
        for l in 0..LANES {
            let x = v[l];
            sq[l] += x * x;
            if DOUBLE {
                v[l] = x + u[l];
                u[l] += w[l * seg + k];
            } else {
                v[l] = x + w[l * seg + k];
            }
        }
    }
    // the remainder continues from the end of the last lane
    let (mut x, mut y) = (v[LANES - 1], u[LANES - 1]);
    let mut tail = 0.0;
    for &d in &w[LANES * seg..] {
        tail += x * x;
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
/// [`running2_sum_sq`] (`DOUBLE = true`: `sq += d^2; d += u; u += w`) over the first
/// `4 * (seg / 4)` steps, with AVX2 when the CPU has it: each lane reads its own segment, so
/// four contiguous values of four segments are loaded and transposed in registers. The same
/// additions and multiplications as the scalar loop, in the same order (no FMA), so both give
/// identical results. Returns the number of steps done (0 without AVX2).
#[inline(always)]
fn lanes_fast<const DOUBLE: bool>(w: &[f64], seg: usize, d: &mut [f64; LANES], u: &mut [f64; LANES], sq: &mut [f64; LANES]) -> usize {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            assert!(w.len() >= LANES * seg);
            // SAFETY: AVX2 is present (checked above) and every load stays inside `w`: lane l
            // reads w[l * seg + k .. l * seg + k + 4] with k + 4 <= seg.
            return unsafe { lanes_avx2::<DOUBLE>(w, seg, d, u, sq) };
        }
    }
    let _ = (w, seg, d, u, sq);
    0
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lanes_avx2<const DOUBLE: bool>(w: &[f64], seg: usize, d: &mut [f64; LANES], u: &mut [f64; LANES], sq: &mut [f64; LANES]) -> usize {
    use std::arch::x86_64::*;
    const G: usize = LANES / 4;
    let p = w.as_ptr();
    let mut dv = [_mm256_setzero_pd(); G];
    let mut uv = [_mm256_setzero_pd(); G];
    let mut sv = [_mm256_setzero_pd(); G];
    for g in 0..G {
        dv[g] = _mm256_loadu_pd(d.as_ptr().add(4 * g));
        uv[g] = _mm256_loadu_pd(u.as_ptr().add(4 * g));
        sv[g] = _mm256_loadu_pd(sq.as_ptr().add(4 * g));
    }
    let steps = seg - seg % 4;
    let mut k = 0;
    while k < steps {
        for g in 0..G {
            let r0 = _mm256_loadu_pd(p.add((4 * g) * seg + k));
            let r1 = _mm256_loadu_pd(p.add((4 * g + 1) * seg + k));
            let r2 = _mm256_loadu_pd(p.add((4 * g + 2) * seg + k));
            let r3 = _mm256_loadu_pd(p.add((4 * g + 3) * seg + k));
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
                sv[g] = _mm256_add_pd(sv[g], _mm256_mul_pd(dv[g], dv[g]));
                if DOUBLE {
                    dv[g] = _mm256_add_pd(dv[g], uv[g]);
                    uv[g] = _mm256_add_pd(uv[g], c);
                } else {
                    dv[g] = _mm256_add_pd(dv[g], c);
                }
            }
        }
        k += 4;
    }
    for g in 0..G {
        _mm256_storeu_pd(d.as_mut_ptr().add(4 * g), dv[g]);
        _mm256_storeu_pd(u.as_mut_ptr().add(4 * g), uv[g]);
        _mm256_storeu_pd(sq.as_mut_ptr().add(4 * g), sv[g]);
    }
    steps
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

    #[test]
    fn exact_segment_starts_give_the_reference() {
        for len in [16usize, 17, 100, 1000, 4099, 8191] {
            let mut w = lcg_normal(len, 3 * len as u64);
            w[len / 2] = -1e5; // a jump that stays
            let d0 = 12.5;
            // the running values at the segment starts, exactly (double-double prefix)
            let seg = segment_len(len);
            let mut starts = [0.0; LANES];
            let mut d = Dd { hi: d0, lo: 0.0 };
            for (k, &x) in w.iter().enumerate() {
                if k % seg == 0 && k / seg < LANES {
                    starts[k / seg] = d.value();
                }
                d.add(x);
            }
            let got = running_sum_sq_from_starts(starts, &w);
            let (want, _) = reference(d0, 0.0, &w);
            assert!((got - want).abs() <= 1e-12 * want, "len {len}: {got} vs {want}");
        }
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
