//! Snapshots of a controller's state as plain `u64` words, for checkpoints of a real-plant loop.
//!
//! A snapshot is `[tag, inputs, fingerprint, payload.., checksum]`:
//!
//! - `tag`: the format's magic `"SMESC"`, its version, and the controller kind;
//! - `inputs`: `n`;
//! - `fingerprint`: FNV-1a of every configuration field (each `f64` by its bits), so a snapshot
//!   is refused by a controller built with any other parameter;
//! - the payload: the controller's state, each `f64` by [`f64::to_bits`], so a restore is bit
//!   exact; the configuration is not stored (it is what the fingerprint checks);
//! - `checksum`: FNV-1a of every word before it, so a damaged checkpoint is refused.
//!
//! A std layer stores the words as it likes (e.g. little-endian bytes) without anything from the
//! core but the words.

use core::fmt;

/// Words of a snapshot around its payload: tag, inputs, fingerprint, checksum.
pub(crate) const FRAME_WORDS: usize = 4;

/// `"SMESC"` in the top five bytes of the tag.
const MAGIC: u64 = 0x534D_4553_4300_0000;
const MAGIC_MASK: u64 = 0xFFFF_FFFF_FF00_0000;
/// Version of the payload layouts; a change of any layout increments it.
pub(crate) const VERSION: u64 = 1;

/// Which controller a snapshot belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    Monitoring = 1,
    Switching = 2,
    Gradient = 3,
    Newton = 4,
    BoundedEs = 5,
    GradientUnitVector = 6,
    NewtonUnitVector = 7,
    MonitoringObserver = 8,
    Hybrid = 9,
}

impl Kind {
    fn name(code: u64) -> &'static str {
        match code {
            1 => "monitoring",
            2 => "periodic-switching",
            3 => "gradient",
            4 => "newton",
            5 => "bounded-es",
            6 => "gradient-unit-vector",
            7 => "newton-unit-vector",
            8 => "monitoring-observer",
            9 => "hybrid",
            _ => "unknown",
        }
    }

    fn tag(self) -> u64 {
        MAGIC | VERSION << 8 | self as u64
    }
}

/// Why a snapshot could not be written or restored. Nothing of the controller changes when a
/// restore is refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum StateError {
    /// The output buffer of `save_state` is shorter than the snapshot.
    BufferTooShort {
        /// Words the snapshot needs ([`Controller::state_len`](crate::Controller::state_len)).
        needed: usize,
        /// Words given.
        got: usize,
    },
    /// The words do not begin with the snapshot format's magic number.
    NotASnapshot,
    /// The snapshot was written by another version of the format.
    UnsupportedVersion {
        /// The version this build reads.
        expected: u64,
        /// The version found.
        found: u64,
    },
    /// The snapshot belongs to another kind of controller.
    WrongController {
        /// The controller restoring.
        expected: &'static str,
        /// The controller that wrote the snapshot (`"unknown"` if the code is not one).
        found: &'static str,
    },
    /// The snapshot was taken with another number of inputs.
    WrongInputs {
        /// `n` of the controller restoring.
        expected: usize,
        /// `n` in the snapshot.
        found: u64,
    },
    /// The number of words is not this controller's snapshot length.
    WrongLength {
        /// Words a snapshot of this controller has.
        expected: usize,
        /// Words given.
        got: usize,
    },
    /// The snapshot was taken with other parameters (its configuration fingerprint differs).
    WrongConfig {
        /// Fingerprint of the restoring controller's configuration.
        expected: u64,
        /// Fingerprint in the snapshot.
        found: u64,
    },
    /// The checksum does not match the words: the snapshot was damaged.
    ChecksumMismatch,
    /// A word of the payload holds a value the controller's state cannot take.
    InvalidField {
        /// The field's name.
        name: &'static str,
        /// The word's index in the snapshot.
        index: usize,
    },
    /// The controller does not implement snapshots (the default of the trait methods).
    Unsupported,
}

impl fmt::Display for StateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::BufferTooShort { needed, got } => write!(
                f,
                "the snapshot needs {needed} words, the buffer holds {got}"
            ),
            Self::NotASnapshot => write!(f, "not a controller snapshot (no SMESC tag)"),
            Self::UnsupportedVersion { expected, found } => write!(
                f,
                "snapshot format version {found}, this build reads version {expected}"
            ),
            Self::WrongController { expected, found } => write!(
                f,
                "a snapshot of the {found} controller cannot restore a {expected} controller"
            ),
            Self::WrongInputs { expected, found } => write!(
                f,
                "the snapshot has n = {found} inputs, the controller n = {expected}"
            ),
            Self::WrongLength { expected, got } => write!(
                f,
                "the snapshot has {got} words, this controller's has {expected}"
            ),
            Self::WrongConfig { expected, found } => write!(
                f,
                "the snapshot was taken with other parameters (configuration fingerprint \
                 {found:#018x}, the controller's is {expected:#018x})"
            ),
            Self::ChecksumMismatch => write!(f, "the snapshot's checksum does not match: damaged"),
            Self::InvalidField { name, index } => {
                write!(
                    f,
                    "snapshot word {index} (`{name}`) holds an impossible value"
                )
            }
            Self::Unsupported => write!(f, "this controller does not support snapshots"),
        }
    }
}

/// FNV-1a over 64-bit words, byte by byte (little-endian), so it is the same on every platform.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Fnv(u64);

impl Fnv {
    pub(crate) const fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    #[inline]
    pub(crate) fn word(&mut self, w: u64) -> &mut Self {
        let mut w = w;
        for _ in 0..8 {
            self.0 ^= w & 0xff;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
            w >>= 8;
        }
        self
    }

    #[inline]
    pub(crate) fn f64(&mut self, v: f64) -> &mut Self {
        self.word(v.to_bits())
    }

    /// `None` and `Some(v)` hash differently from each other and from a plain `v`.
    #[inline]
    pub(crate) fn opt(&mut self, v: Option<f64>) -> &mut Self {
        match v {
            None => self.word(0),
            Some(v) => self.word(1).f64(v),
        }
    }

    #[inline]
    pub(crate) fn finish(&self) -> u64 {
        self.0
    }
}

/// Writes a snapshot's words; the caller has checked the buffer's length, and a write past its
/// end is dropped rather than panicking.
pub(crate) struct Writer<'a> {
    out: &'a mut [u64],
    pos: usize,
}

impl<'a> Writer<'a> {
    /// Checks the buffer against `len` words and writes the header.
    pub(crate) fn begin(
        out: &'a mut [u64],
        len: usize,
        kind: Kind,
        inputs: usize,
        fingerprint: u64,
    ) -> Result<Self, StateError> {
        if out.len() < len {
            return Err(StateError::BufferTooShort {
                needed: len,
                got: out.len(),
            });
        }
        let mut w = Self { out, pos: 0 };
        w.u64(kind.tag());
        w.u64(inputs as u64);
        w.u64(fingerprint);
        Ok(w)
    }

    #[inline]
    pub(crate) fn u64(&mut self, v: u64) {
        if let Some(slot) = self.out.get_mut(self.pos) {
            *slot = v;
        }
        self.pos += 1;
    }

    #[inline]
    pub(crate) fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }

    #[inline]
    pub(crate) fn f64s(&mut self, v: &[f64]) {
        for &x in v {
            self.f64(x);
        }
    }

    #[inline]
    pub(crate) fn bool(&mut self, v: bool) {
        self.u64(u64::from(v));
    }

    /// Appends the checksum; returns the number of words written.
    pub(crate) fn finish(mut self) -> usize {
        let mut h = Fnv::new();
        for &w in self.out.iter().take(self.pos) {
            h.word(w);
        }
        self.u64(h.finish());
        self.pos
    }
}

/// Reads a snapshot's payload after [`Reader::begin`] has checked its frame; a read past the
/// end gives zero rather than panicking (it cannot happen once the length is checked).
pub(crate) struct Reader<'a> {
    words: &'a [u64],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// Checks the frame of a snapshot of `len` words: tag, kind, inputs, length, fingerprint and
    /// checksum, in that order, so the error names the first thing that differs.
    pub(crate) fn begin(
        words: &'a [u64],
        len: usize,
        kind: Kind,
        inputs: usize,
        fingerprint: u64,
    ) -> Result<Self, StateError> {
        let word = |i: usize| words.get(i).copied();
        let Some(tag) = word(0) else {
            return Err(StateError::WrongLength {
                expected: len,
                got: words.len(),
            });
        };
        if tag & MAGIC_MASK != MAGIC {
            return Err(StateError::NotASnapshot);
        }
        let version = tag >> 8 & 0xffff;
        if version != VERSION {
            return Err(StateError::UnsupportedVersion {
                expected: VERSION,
                found: version,
            });
        }
        let found = tag & 0xff;
        if found != kind as u64 {
            return Err(StateError::WrongController {
                expected: Kind::name(kind as u64),
                found: Kind::name(found),
            });
        }
        match word(1) {
            Some(n) if n == inputs as u64 => {}
            Some(n) => {
                return Err(StateError::WrongInputs {
                    expected: inputs,
                    found: n,
                })
            }
            None => {
                return Err(StateError::WrongLength {
                    expected: len,
                    got: words.len(),
                })
            }
        }
        if words.len() != len {
            return Err(StateError::WrongLength {
                expected: len,
                got: words.len(),
            });
        }
        let found = word(2).unwrap_or(0);
        if found != fingerprint {
            return Err(StateError::WrongConfig {
                expected: fingerprint,
                found,
            });
        }
        let mut h = Fnv::new();
        let (body, sum) = words.split_at(len.saturating_sub(1));
        for &w in body {
            h.word(w);
        }
        if sum.first().copied() != Some(h.finish()) {
            return Err(StateError::ChecksumMismatch);
        }
        Ok(Self { words, pos: 3 })
    }

    #[inline]
    pub(crate) fn u64(&mut self) -> u64 {
        let v = self.words.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        v
    }

    #[inline]
    pub(crate) fn f64(&mut self) -> f64 {
        f64::from_bits(self.u64())
    }

    #[inline]
    pub(crate) fn f64s(&mut self, v: &mut [f64]) {
        for x in v {
            *x = self.f64();
        }
    }

    /// A `0`/`1` word.
    #[inline]
    pub(crate) fn bool(&mut self, name: &'static str) -> Result<bool, StateError> {
        let index = self.pos;
        match self.u64() {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(StateError::InvalidField { name, index }),
        }
    }

    /// An index below `n`.
    #[inline]
    pub(crate) fn index(&mut self, name: &'static str, n: usize) -> Result<usize, StateError> {
        let index = self.pos;
        let v = self.u64();
        if v < n as u64 {
            Ok(v as usize)
        } else {
            Err(StateError::InvalidField { name, index })
        }
    }

    /// A sign: `+1` or `-1`, or with `zero` also `0`.
    #[inline]
    pub(crate) fn sign(&mut self, name: &'static str, zero: bool) -> Result<f64, StateError> {
        let index = self.pos;
        let v = self.f64();
        if v == 1.0 || v == -1.0 || (zero && v == 0.0 && v.is_sign_positive()) {
            Ok(v)
        } else {
            Err(StateError::InvalidField { name, index })
        }
    }

    /// The index of the next word, for error reports.
    #[inline]
    pub(crate) fn position(&self) -> usize {
        self.pos
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Controller, MonitoringConfig, MonitoringEsc, SwitchingConfig, SwitchingEsc};

    /// Replaces word `i` and re-seals the checksum, as a well-formed but impossible snapshot.
    fn forged(words: &[u64], i: usize, v: u64) -> [u64; 16] {
        let mut out = [0; 16];
        out[..words.len()].copy_from_slice(words);
        out[i] = v;
        let last = words.len() - 1;
        let mut h = Fnv::new();
        for &w in &out[..last] {
            h.word(w);
        }
        out[last] = h.finish();
        out
    }

    #[test]
    fn impossible_fields_are_refused_by_name() {
        let mut c = MonitoringEsc::new(MonitoringConfig::thesis_ch2_8(2)).unwrap();
        let (mut x, mut u) = ([-1.5, -1.5], [0.0; 2]);
        for _ in 0..12_345 {
            let y = -(x[0] * x[0] + x[1] * x[1]);
            c.step(y, &mut x, &mut u);
        }
        let len = MonitoringEsc::STATE_LEN;
        let mut words = [0; 16];
        c.save_state(&mut words).unwrap();
        let words = &words[..len];
        // Layout: 0 tag, 1 n, 2 fingerprint, 3 k, 4 boundary, 5 reference, 6 started, 7 sign,
        // 8 anchor, 9 negative, 10 sign slot, 11 checksum.
        assert_eq!(words[3], 12_345);
        // k = 12345 at dt = 1e-4 is t = 1.2345 s: boundaries every 0.5 s, so the third.
        assert_eq!(words[4], 3);
        for (i, v, name) in [
            (3, (1 << 53) + 1, "k"),
            (4, 0, "boundary"),
            (4, 2, "boundary"),
            (4, 5, "boundary"),
            (6, 2, "started"),
            (7, 0.5_f64.to_bits(), "sign"),
            (7, 0.0_f64.to_bits(), "sign"),
            (10, 2, "sign_slot"),
        ] {
            let bad = forged(words, i, v);
            assert_eq!(
                c.restore_state(&bad[..len]),
                Err(StateError::InvalidField { name, index: i }),
                "word {i} = {v:#x}"
            );
        }
        // The forging itself is sound: the unchanged words restore.
        assert_eq!(c.restore_state(&forged(words, 4, 3)[..len]), Ok(()));

        let s = SwitchingEsc::new(SwitchingConfig::thesis_ch3_4(2)).unwrap();
        let mut words = [0; 16];
        let len = s.save_state(&mut words).unwrap();
        let mut s = s;
        // 0 tag, 1 n, 2 fingerprint, 3 k, 4 boundary, 5 reference, 6 started, 7 integral,
        // 8 last sigma, 9 last sign, 10 checksum.
        assert_eq!(
            s.restore_state(&forged(&words[..len], 9, 2.0_f64.to_bits())[..len]),
            Err(StateError::InvalidField {
                name: "last_sign",
                index: 9
            })
        );
    }

    #[test]
    fn the_checksum_is_fnv_1a_over_little_endian_bytes() {
        // FNV-1a of the eight bytes of 0: the offset basis xor 0, times the prime, eight times.
        let mut want: u64 = 0xcbf2_9ce4_8422_2325;
        for _ in 0..8 {
            want = want.wrapping_mul(0x0000_0100_0000_01b3);
        }
        assert_eq!(Fnv::new().word(0).finish(), want);
        assert_eq!(Kind::Monitoring.tag(), 0x534D_4553_4300_0101);
    }
}
