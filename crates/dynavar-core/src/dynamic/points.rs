//! Where the engine takes its angle points: the record's double-double series, or rates
//! integrated locally from exact points every [`STEP`] samples.

use super::*;


/// Samples between the exact points kept by [`PointSource::Rates`].
pub(super) const STEP: usize = 1024;

/// Where the gap-free path takes a tile's points from.
pub(crate) enum PointSource<'a> {
    /// A prepared series (TOTVAR's mirror terms read it as well).
    Series(Points<'a>),
    /// Gap-free rates: each tile's points are made from `y - offset`, starting from the exact
    /// point (double-double) kept at every [`STEP`]-th position, and put on the tile's own grid.
    Rates { y: &'a [f64], offset: f64, starts: Vec<Dd> },
    /// Gap-free angles: each tile's points copied and put on the tile's own grid.
    Angles(&'a [f64]),
}

impl<'a> PointSource<'a> {
    /// The rate form: the exact points `x_{k STEP}` of `x_0 = 0, x_{j+1} = x_j + (y_j - offset)`,
    /// from per-step double-double sums (four lanes each) accumulated in double-double.
    pub(crate) fn rates(y: &'a [f64], offset: f64) -> Self {
        let sums: Vec<Dd> = y
            .par_chunks(STEP)
            .map(|c| {
                let (mut h, mut l) = ([0.0f64; 4], [0.0f64; 4]);
                let full = c.len() - c.len() % 4;
                for q in c[..full].chunks_exact(4) {
                    for j in 0..4 {
                        let (dh, dl) = two_sum(q[j], -offset);
                        let (s, e) = two_sum(h[j], dh);
                        h[j] = s;
                        l[j] += e + dl;
                    }
                }
                let mut t = Dd::ZERO;
                for j in 0..4 {
                    t.add_dd(Dd::new(h[j], l[j]));
                }
                for &v in &c[full..] {
                    t.add(v);
                    t.add(-offset);
                }
                t
            })
            .collect();
        let mut starts = Vec::with_capacity(sums.len() + 1);
        let mut run = Dd::ZERO;
        starts.push(run);
        for s in sums {
            run.add_dd(s);
            starts.push(run);
        }
        PointSource::Rates { y, offset, starts }
    }

    /// Points `from .. to` into `buf` (index 0 = point `from`), split on their own grid.
    pub(super) fn fill(&self, from: usize, to: usize, buf: &mut LocalPoints) {
        let n = to - from;
        buf.hi.resize(n, 0.0);
        buf.lo.resize(n, 0.0);
        match self {
            PointSource::Series(_) => unreachable!("a series is read in place"),
            PointSource::Angles(x) => {
                buf.hi.copy_from_slice(&x[from..to]);
                buf.lo.fill(0.0);
            }
            PointSource::Rates { y, offset, starts } => {
                // from the exact point at or before `from`, then point by point
                let x = chunk_run(starts[from / STEP], &y[from / STEP * STEP..from], *offset, |_, _, _| {});
                (buf.hi[0], buf.lo[0]) = (x.hi, x.lo);
                let (h, l) = (&mut buf.hi[1..], &mut buf.lo[1..]);
                chunk_run(x, &y[from..to - 1], *offset, |k, ah, al| {
                    h[k] = ah;
                    l[k] = al;
                });
            }
        }
        crate::series::split_local(&mut buf.hi, &mut buf.lo);
    }
}

/// A tile's points (see [`PointSource`]).
#[derive(Default)]
pub(super) struct LocalPoints {
    pub(super) hi: Vec<f64>,
    pub(super) lo: Vec<f64>,
}

/// The per-thread buffers of the tile pass.
#[derive(Default)]
pub(super) struct TileWork {
    pub(super) tau: TauTile,
    pub(super) points: LocalPoints,
}

/// TOTVAR's view of a prepared series: its points, the rates (if kept: the input rates or the
/// differences of the points; any constant offset cancels in the increments) and its gaps.
pub(crate) type Mirror<'a> = (Points<'a>, Option<&'a [f64]>, &'a Gaps);

/// What the gap-free path needs of the record besides its points.
pub(crate) struct Record<'a> {
    /// number of angle points
    pub npts: usize,
    pub data_type: DataType,
    pub tau0: f64,
    pub unit2: f64,
    /// for TOTVAR
    pub mirror: Option<Mirror<'a>>,
}

