//! Checkpoints of a [`DynamicStream`]: everything it needs to continue exactly, as bytes.
//!
//! Layout (little endian): the magic `DYNAVAR\x01`, a format version (u32), the fields in a fixed
//! order (see [`DynamicStream::state`]), and a 64-bit FNV-1a checksum of all bytes before it. A
//! state with another magic, another version, a wrong checksum or a field outside its domain is
//! refused with [`CoreError::InvalidArgument`] naming what is wrong; nothing is guessed.

use super::curve::StaticStream;
use super::{DynamicStream, Rule};
use crate::dd::Dd;
use crate::error::{CoreError, Result};
use crate::moments::MomentState;
use crate::schedule::{Adaptive, AdaptiveCursor};
use crate::series::DataType;
use crate::Estimator;

const MAGIC: &[u8; 8] = b"DYNAVAR\x01";
const MAGIC_CURVE: &[u8; 8] = b"DYNAVAR\x02";
/// The format version this build writes and reads.
pub const VERSION: u32 = 1;

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

struct Writer(Vec<u8>);

impl Writer {
    fn u64(&mut self, v: usize) {
        self.0.extend_from_slice(&(v as u64).to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

fn bad(reason: impl Into<String>) -> CoreError {
    CoreError::InvalidArgument { name: "state", value: "<bytes>".into(), reason: reason.into() }
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len()).ok_or_else(|| bad("is truncated"))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u64(&mut self) -> Result<usize> {
        let v = u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes"));
        usize::try_from(v).map_err(|_| bad("holds a count this machine cannot address"))
    }
    fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
}

/// The body of a state after its magic, version and checksum are checked.
fn open<'a>(bytes: &'a [u8], magic: &[u8; 8], what: &str) -> Result<Reader<'a>> {
    if bytes.len() < magic.len() + 4 + 8 || &bytes[..magic.len()] != magic {
        return Err(bad(format!("is not a dynavar {what} state")));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    if fnv1a(body) != u64::from_le_bytes(tail.try_into().expect("8 bytes")) {
        return Err(bad("is corrupted (checksum mismatch)"));
    }
    let version = u32::from_le_bytes(body[8..12].try_into().expect("4 bytes"));
    if version != VERSION {
        return Err(bad(format!("has format version {version}; this dynavar reads version {VERSION}")));
    }
    Ok(Reader { b: body, at: 12 })
}

fn header(magic: &[u8; 8], size: usize) -> Writer {
    let mut w = Writer(Vec::with_capacity(256 + size));
    w.0.extend_from_slice(magic);
    w.0.extend_from_slice(&VERSION.to_le_bytes());
    w
}

fn seal(mut w: Writer) -> Vec<u8> {
    let sum = fnv1a(&w.0);
    w.0.extend_from_slice(&sum.to_le_bytes());
    w.0
}

impl Writer {
    fn est(&mut self, dt: DataType, est: Estimator, rate: f64, ms: &[usize]) {
        self.u8(u8::from(dt == DataType::Angle));
        let name = est.name().as_bytes();
        self.u8(name.len() as u8);
        self.0.extend_from_slice(name);
        self.f64(rate);
        self.u64(ms.len());
        ms.iter().for_each(|&m| self.u64(m));
    }
}

impl Reader<'_> {
    fn est(&mut self) -> Result<(DataType, Estimator, f64, Vec<usize>)> {
        let dt = if self.u8()? == 1 { DataType::Angle } else { DataType::Rate };
        let len = self.u8()? as usize;
        let name = std::str::from_utf8(self.take(len)?).map_err(|_| bad("names no estimator"))?;
        let est = Estimator::parse(name)?;
        let rate = self.f64()?;
        crate::series::check_rate(rate)?;
        let nm = self.u64()?;
        if nm == 0 || nm > (self.b.len() - self.at) / 8 {
            return Err(bad("holds parameters outside their domain"));
        }
        let ms = (0..nm).map(|_| self.u64()).collect::<Result<Vec<_>>>()?;
        Ok((dt, est, rate, ms))
    }

    fn dd(&mut self) -> Result<Dd> {
        Ok(Dd { hi: self.f64()?, lo: self.f64()? })
    }

    fn done(&self) -> Result<()> {
        if self.at != self.b.len() {
            return Err(bad("has trailing bytes"));
        }
        Ok(())
    }
}

impl StaticStream {
    /// The curve's state as bytes (versioned, checksummed): the sums, and the ring of points
    /// the factors still read.
    pub fn state(&self) -> Vec<u8> {
        let kept = self.points.min(self.x.len());
        let mut w = header(MAGIC_CURVE, 40 * kept);
        w.est(self.dt, self.est, 1.0 / self.tau0, &self.ms);
        w.u8(u8::from(self.bounded));
        for v in [self.samples, self.points, self.missing as usize, self.x.len()] {
            w.u64(v);
        }
        w.u8(u8::from(self.offset.is_some()));
        w.f64(self.offset.unwrap_or(0.0));
        for d in [self.acc, self.prefix] {
            w.f64(d.hi);
            w.f64(d.lo);
        }
        for (s, &n) in self.sums.iter().zip(&self.counts) {
            w.f64(s.hi);
            w.f64(s.lo);
            w.u64(n as usize);
        }
        for p in self.points - kept..self.points {
            let k = p & self.mask;
            for v in [self.x[k].hi, self.x[k].lo, self.pre[k].hi, self.pre[k].lo] {
                w.f64(v);
            }
            w.u64(self.gaps[k] as usize);
        }
        seal(w)
    }

    /// A curve continued from [`state`](Self::state)'s bytes.
    pub fn restore(bytes: &[u8]) -> Result<Self> {
        let mut r = open(bytes, MAGIC_CURVE, "curve stream")?;
        let (dt, est, rate, ms) = r.est()?;
        let bounded = r.u8()? == 1;
        let (samples, points, missing, cap) = (r.u64()?, r.u64()?, r.u64()?, r.u64()?);
        // the ring's entries must be in the state, and the ring as the stream sizes it
        let kept = points.min(cap);
        let ring = if bounded { (3 * ms.last().copied().unwrap_or(1) + 2).next_power_of_two() } else { (2 * points).max(1 << 10) };
        let sized = if bounded { cap == ring } else { cap.is_power_of_two() && cap <= ring };
        if !sized || points < samples || kept > (r.b.len() - r.at) / 40 {
            return Err(bad("holds parameters outside their domain"));
        }
        let has_offset = r.u8()? == 1;
        let off = r.f64()?;
        let (acc, prefix) = (r.dd()?, r.dd()?);
        let mut sums = Vec::with_capacity(ms.len());
        let mut counts = Vec::with_capacity(ms.len());
        for _ in 0..ms.len() {
            sums.push(r.dd()?);
            counts.push(r.u64()? as u64);
        }
        let (mut x, mut pre, mut gaps) = (vec![Dd::ZERO; cap], vec![Dd::ZERO; cap], vec![0u64; cap]);
        let mask = cap - 1;
        for p in points - points.min(cap)..points {
            let k = p & mask;
            x[k] = r.dd()?;
            pre[k] = r.dd()?;
            gaps[k] = r.u64()? as u64;
        }
        r.done()?;
        Ok(StaticStream {
            est,
            dt,
            tau0: 1.0 / rate,
            ms,
            samples,
            points,
            bounded,
            offset: has_offset.then_some(off),
            acc,
            prefix,
            missing: missing as u64,
            x,
            pre,
            gaps,
            mask,
            sums,
            counts,
        })
    }
}

impl DynamicStream {
    /// The stream's state as bytes (versioned, checksummed), to [`restore`](Self::restore) from.
    pub fn state(&self) -> Vec<u8> {
        let mut w = header(MAGIC, 8 * self.buf.len());
        w.est(self.dt, self.est, self.rate, &self.ms);
        match self.rule {
            Rule::Fixed { window, hop } => {
                w.u8(0);
                w.u64(window);
                w.u64(hop);
            }
            Rule::Adaptive { p, auto } => {
                w.u8(1 + u8::from(auto));
                for v in [p.min_window, p.max_window, p.initial_window, p.hop] {
                    w.u64(v);
                }
                w.f64(p.window_step);
                w.f64(p.threshold);
            }
        }
        w.u64(self.span);
        w.u8(u8::from(self.calibrated));
        for v in [self.base, self.epoch, self.cursor.epoch, self.cursor.len] {
            w.u64(v);
        }
        let m = &self.mom;
        for v in [m.lo, m.hi, m.n, m.moved] {
            w.u64(v);
        }
        for v in [m.r, m.s[0], m.s[1], m.s[2], m.s[3], m.peak4] {
            w.f64(v);
        }
        w.u64(self.buf.len());
        self.buf.iter().for_each(|&v| w.f64(v));
        seal(w)
    }

    /// A stream continued from [`state`](Self::state)'s bytes; the same numbers as if it had
    /// never stopped.
    pub fn restore(bytes: &[u8]) -> Result<Self> {
        let mut r = open(bytes, MAGIC, "stream")?;
        let (dt, est, rate, ms) = r.est()?;
        let rule = match r.u8()? {
            0 => Rule::Fixed { window: r.u64()?, hop: r.u64()? },
            k @ (1 | 2) => {
                let (min_window, max_window, initial_window, hop) = (r.u64()?, r.u64()?, r.u64()?, r.u64()?);
                let (window_step, threshold) = (r.f64()?, r.f64()?);
                let p = Adaptive { min_window, max_window, window_step, threshold, initial_window, hop };
                Rule::Adaptive { p, auto: k == 2 }
            }
            _ => return Err(bad("holds an unknown schedule rule")),
        };
        let span = r.u64()?;
        let calibrated = r.u8()? == 1;
        let (base, epoch, ce, cl) = (r.u64()?, r.u64()?, r.u64()?, r.u64()?);
        let (lo, hi, n, moved) = (r.u64()?, r.u64()?, r.u64()?, r.u64()?);
        let (rr, s0, s1, s2, s3, peak4) = (r.f64()?, r.f64()?, r.f64()?, r.f64()?, r.f64()?, r.f64()?);
        let nb = r.u64()?;
        if nb > (r.b.len() - r.at) / 8 {
            return Err(bad("is truncated"));
        }
        let buf = (0..nb).map(|_| r.f64()).collect::<Result<Vec<_>>>()?;
        r.done()?;
        let ok = match rule {
            Rule::Fixed { window, hop } => window >= 4 && hop >= 1,
            Rule::Adaptive { p, auto } => p.check(usize::MAX).is_ok() || (auto && !calibrated),
        };
        if !ok || lo > hi {
            return Err(bad("holds parameters outside their domain"));
        }
        let rates = if dt == DataType::Angle { buf.windows(2).map(|w| w[1] - w[0]).collect() } else { Vec::new() };
        Ok(DynamicStream {
            dt,
            rate,
            est,
            ms,
            rule,
            span,
            calibrated,
            buf,
            base,
            rates,
            mom: MomentState { lo, hi, r: rr, n, s: [s0, s1, s2, s3], moved, peak4 },
            epoch,
            cursor: AdaptiveCursor { epoch: ce, len: cl },
        })
    }
}
