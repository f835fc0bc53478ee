//! Prefix sums of each tau's squared terms over the record: any window's sum at that tau is a
//! difference of two of them, whatever the window's length.

use super::*;


/// Prefix sums of one tau's terms.
pub(super) struct TermPrefix {
    pub(super) hi: Vec<f64>,
    pub(super) lo: Vec<f64>,
    /// offsets per chunk (stride 1 only)
    pub(super) off: Vec<Dd>,
    /// prefix counts of valid terms (gaps only)
    pub(super) cnt: Option<Vec<u32>>,
    pub(super) stride: usize,
}

impl TermPrefix {
    /// Sum and count of the terms `a, a + stride, ...` (k of them):
    /// `Q[b] - Q[a] = (off[b] - off[a]) + (hi[b] - hi[a]) + (lo[b] - lo[a])`, the high parts
    /// subtracted error-free, the chunk offsets only when the ends lie in different chunks.
    #[inline]
    pub(super) fn range(&self, a: usize, k: usize) -> SumN {
        let b = a + k * self.stride;
        let (d, e) = two_sum(self.hi[b], -self.hi[a]);
        let mut s = d + (e + (self.lo[b] - self.lo[a]));
        if self.stride == 1 && a / CHUNK != b / CHUNK {
            let off = self.off[b / CHUNK].sub(self.off[a / CHUNK]);
            let mut v = off;
            v.add(d);
            v.add(e + (self.lo[b] - self.lo[a]));
            s = v.value();
        }
        let n = match &self.cnt {
            Some(c) => (c[b] - c[a]) as u64,
            None => k as u64,
        };
        SumN { sum: s.max(0.0), n }
    }
}

/// Which terms an estimator sums, for factor m: (points, stride, third difference?, span rule?).
pub(super) fn term_source<'a>(est: Estimator, prep: &'a Prepared<'a>) -> (Points<'a>, bool, bool) {
    let f = est.family();
    if f.modified {
        (prep.prefix_points(), true, true) // third differences of the prefix sums
    } else {
        (prep.points(), f.order == 3, false)
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) fn build_prefix(x: Points<'_>, gaps: &Gaps, m: usize, stride: usize, third: bool, span: bool, n_terms: usize, buf: (Vec<f64>, Vec<f64>)) -> TermPrefix {
    let term = |i: usize| -> Option<f64> {
        let ok = if span {
            gaps.span_ok(i, i + 3 * m - 1)
        } else if third {
            gaps.points_ok(&[i, i + m, i + 2 * m, i + 3 * m])
        } else {
            gaps.points_ok(&[i, i + m, i + 2 * m])
        };
        if !ok {
            return None;
        }
        let d = if third { x.d3(i, m) } else { x.d2(i, m) };
        Some(d * d)
    };
    let len = n_terms + stride;
    let (mut hi, mut lo) = buf;
    // reuse the previous tau's buffers without clearing: every entry is written below
    hi.resize(len, 0.0);
    lo.resize(len, 0.0);
    hi.truncate(len);
    lo.truncate(len);
    hi[n_terms..].fill(0.0);
    let mut off = vec![Dd::ZERO];
    if stride == 1 {
        // pass 1 (vectorised where gap-free): hi[i] = t_i
        hi[..n_terms].par_chunks_mut(CHUNK).enumerate().for_each(|(c, h)| {
            let a = c * CHUNK;
            if gaps.is_none() {
                if third {
                    d3_squares(x.hi, x.lo, a, m, h);
                } else {
                    d2_squares(x.hi, x.lo, a, m, h);
                }
            } else {
                for (k, hv) in h.iter_mut().enumerate() {
                    *hv = term(a + k).unwrap_or(0.0);
                }
            }
        });
        // pass 2: in-place exclusive prefix per chunk, double-double (hi the rounded running sum,
        // lo its exact rounding errors)
        let totals: Vec<Dd> = hi
            .par_chunks_mut(CHUNK)
            .zip(lo.par_chunks_mut(CHUNK))
            .map(|(h, l)| {
                let (mut ah, mut al) = (0.0f64, 0.0f64);
                for (hv, lv) in h.iter_mut().zip(l.iter_mut()) {
                    let t = *hv;
                    *hv = ah;
                    *lv = al;
                    let (s, e) = two_sum(ah, t);
                    ah = s;
                    al += e;
                }
                Dd { hi: ah, lo: al }
            })
            .collect();
        for t in totals {
            let mut next = *off.last().expect("non-empty");
            next.add_dd(t);
            off.push(next);
        }
    } else {
        hi[..stride].fill(0.0);
        lo[..stride].fill(0.0);
        for j in stride..len {
            let i = j - stride;
            let (mut h, mut l) = (hi[i], lo[i]);
            if i < n_terms {
                if let Some(t) = term(i) {
                    let (s, e) = two_sum(h, t);
                    h = s;
                    l += e;
                }
            }
            hi[j] = h;
            lo[j] = l;
        }
    }
    let cnt = if gaps.is_none() {
        None
    } else {
        let mut c = vec![0u32; len];
        for j in stride..len {
            let i = j - stride;
            c[j] = c[i] + u32::from(i < n_terms && term(i).is_some());
        }
        Some(c)
    };
    TermPrefix { hi, lo, off, cnt, stride }
}

