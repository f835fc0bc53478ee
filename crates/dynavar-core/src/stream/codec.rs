//! Checkpoints of a [`DynamicStream`]: everything it needs to continue exactly, as bytes.
//!
//! Layout (little endian): the magic `DYNAVAR\x01`, a format version (u32), the fields in a fixed
//! order (see [`DynamicStream::state`]), and a 64-bit FNV-1a checksum of all bytes before it. A
//! state with another magic, another version, a wrong checksum or a field outside its domain is
//! refused with [`CoreError::InvalidArgument`] naming what is wrong; nothing is guessed.

use super::{DynamicStream, Rule};
use crate::error::{CoreError, Result};
use crate::moments::MomentState;
use crate::schedule::{Adaptive, AdaptiveCursor};
use crate::series::DataType;
use crate::Estimator;

const MAGIC: &[u8; 8] = b"DYNAVAR\x01";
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

impl DynamicStream {
    /// The stream's state as bytes (versioned, checksummed), to [`restore`](Self::restore) from.
    pub fn state(&self) -> Vec<u8> {
        let mut w = Writer(Vec::with_capacity(256 + 8 * self.buf.len()));
        w.0.extend_from_slice(MAGIC);
        w.0.extend_from_slice(&VERSION.to_le_bytes());
        w.u8(u8::from(self.dt == DataType::Angle));
        let name = self.est.name().as_bytes();
        w.u8(name.len() as u8);
        w.0.extend_from_slice(name);
        w.f64(self.rate);
        w.u64(self.ms.len());
        self.ms.iter().for_each(|&m| w.u64(m));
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
        let sum = fnv1a(&w.0);
        w.0.extend_from_slice(&sum.to_le_bytes());
        w.0
    }

    /// A stream continued from [`state`](Self::state)'s bytes; the same numbers as if it had
    /// never stopped.
    pub fn restore(bytes: &[u8]) -> Result<Self> {
        if bytes.len() < MAGIC.len() + 4 + 8 || &bytes[..MAGIC.len()] != MAGIC {
            return Err(bad("is not a dynavar stream state"));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        if fnv1a(body) != u64::from_le_bytes(tail.try_into().expect("8 bytes")) {
            return Err(bad("is corrupted (checksum mismatch)"));
        }
        let version = u32::from_le_bytes(body[8..12].try_into().expect("4 bytes"));
        if version != VERSION {
            return Err(bad(format!("has format version {version}; this dynavar reads version {VERSION}")));
        }
        let mut r = Reader { b: body, at: 12 };
        let dt = if r.u8()? == 1 { DataType::Angle } else { DataType::Rate };
        let len = r.u8()? as usize;
        let name = std::str::from_utf8(r.take(len)?).map_err(|_| bad("names no estimator"))?;
        let est = Estimator::parse(name)?;
        let rate = r.f64()?;
        crate::series::check_rate(rate)?;
        let nm = r.u64()?;
        let ms = (0..nm.min(1 << 20)).map(|_| r.u64()).collect::<Result<Vec<_>>>()?;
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
        if nb > (body.len() - r.at) / 8 {
            return Err(bad("is truncated"));
        }
        let buf = (0..nb).map(|_| r.f64()).collect::<Result<Vec<_>>>()?;
        if r.at != body.len() {
            return Err(bad("has trailing bytes"));
        }
        let ok = match rule {
            Rule::Fixed { window, hop } => window >= 4 && hop >= 1,
            Rule::Adaptive { p, auto } => p.check(usize::MAX).is_ok() || (auto && !calibrated),
        };
        if !ok || ms.len() != nm || ms.is_empty() || lo > hi {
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
