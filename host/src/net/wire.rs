//! The wire encoding of a value (version 1), the payload of every variable's key. Specified in
//! docs/zenoh.md so other languages can read and write it; tests/python/multicon_wire.py is a
//! second implementation.
//!
//! Little-endian, a 32-byte header then the numbers:
//!
//! | offset | size | field                                                               |
//! |--------|------|---------------------------------------------------------------------|
//! | 0      | 2    | magic `b"MC"`                                                       |
//! | 2      | 1    | version, 1                                                          |
//! | 3      | 1    | kind: 0 scalar, 1 flag, 2 vector, 3 matrix, 4 transfer function     |
//! | 4      | 1    | quality: 0 good, 1 stale, 2 bad                                     |
//! | 5      | 3    | reserved: written 0, ignored when read                              |
//! | 8      | 4    | dim0 (u32): vector length, matrix rows, numerator length; 1 else    |
//! | 12     | 4    | dim1 (u32): matrix columns, denominator length; 1 else              |
//! | 16     | 8    | time (i64): when the value was written, ns since the Unix epoch     |
//! | 24     | 8    | period (f64): seconds between the writer's updates; 0 = held value  |
//! | 32     | 8·n  | the numbers (f64), in the pool's layout                             |
//!
//! n is 1 for a scalar or flag, dim0 for a vector, dim0·dim1 for a matrix (row-major), and
//! dim0 + dim1 + 1 for a transfer function (num, den, then the sample time).

use crate::pool::Quality;
use multicon_sdk::{Kind, Shape};

pub const MAGIC: [u8; 2] = *b"MC";
pub const VERSION: u8 = 1;
pub const HEADER_LEN: usize = 32;
/// Most numbers one value may hold (guards against absurd dimensions in a header).
pub const MAX_NUMBERS: usize = 1 << 24;

/// A value as it travels.
#[derive(Debug, Clone, PartialEq)]
pub struct WireValue {
    pub shape: Shape,
    pub quality: Quality,
    /// Nanoseconds since the Unix epoch, on the writer's clock.
    pub time_ns: i64,
    /// Seconds between the writer's updates; 0 for a value that is written once and holds.
    pub period: f64,
    pub data: Vec<f64>,
}

/// Encode into `out` (cleared first, so one buffer serves every publication).
pub fn encode(shape: Shape, data: &[f64], quality: Quality, time_ns: i64, period: f64, out: &mut Vec<u8>) {
    out.clear();
    append(shape, data, quality, time_ns, period, out);
}

/// Bytes a value of `len` numbers takes on the wire.
pub const fn encoded_len(len: usize) -> usize {
    HEADER_LEN + 8 * len
}

/// Encode at the end of `out`, after what it holds (several values in one buffer).
pub fn append(shape: Shape, data: &[f64], quality: Quality, time_ns: i64, period: f64, out: &mut Vec<u8>) {
    debug_assert_eq!(data.len(), shape.len());
    let (dim0, dim1) = match shape.kind {
        Kind::Scalar | Kind::Flag => (1, 1),
        Kind::Vector => (shape.dim0, 1),
        Kind::Matrix | Kind::TransferFunction => (shape.dim0, shape.dim1),
    };
    out.extend_from_slice(&MAGIC);
    out.push(VERSION);
    out.push(kind_code(shape.kind));
    out.push(quality.code());
    out.extend_from_slice(&[0; 3]);
    out.extend_from_slice(&dim0.to_le_bytes());
    out.extend_from_slice(&dim1.to_le_bytes());
    out.extend_from_slice(&time_ns.to_le_bytes());
    out.extend_from_slice(&period.to_le_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Decode and check a payload: every malformation is an error that says what is wrong.
pub fn decode(bytes: &[u8]) -> Result<WireValue, String> {
    if bytes.len() < HEADER_LEN {
        return Err(format!("{} bytes is shorter than the {HEADER_LEN}-byte header", bytes.len()));
    }
    if bytes[..2] != MAGIC {
        return Err(format!(
            "does not start with \"MC\" (got {:02x} {:02x}): not a Multicon value",
            bytes[0], bytes[1]
        ));
    }
    if bytes[2] != VERSION {
        return Err(format!("wire version {} is not understood (this host reads version {VERSION})", bytes[2]));
    }
    let kind = kind_from_code(bytes[3]).ok_or_else(|| format!("unknown kind {}", bytes[3]))?;
    let quality = Quality::from_code(bytes[4]).ok_or_else(|| format!("unknown quality {}", bytes[4]))?;
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"));
    let (dim0, dim1) = (u32_at(8), u32_at(12));
    let time_ns = i64::from_le_bytes(bytes[16..24].try_into().expect("8 bytes"));
    let period = f64::from_le_bytes(bytes[24..32].try_into().expect("8 bytes"));
    if !(period.is_finite() && period >= 0.0) {
        return Err(format!("period {period} is not a non-negative number of seconds"));
    }
    let shape = match kind {
        Kind::Scalar | Kind::Flag if (dim0, dim1) != (1, 1) => {
            return Err(format!("a {} has dimensions 1x1, got {dim0}x{dim1}", kind.name()));
        }
        Kind::Scalar => Shape::scalar(),
        Kind::Flag => Shape::flag(),
        Kind::Vector if dim1 != 1 => return Err(format!("a vector has dim1 = 1, got {dim1}")),
        Kind::Vector => Shape::vector(dim0),
        Kind::Matrix => Shape::matrix(dim0, dim1),
        Kind::TransferFunction if dim0 == 0 || dim1 == 0 => {
            return Err(format!("a transfer function needs num and den coefficients, got {dim0}/{dim1}"));
        }
        Kind::TransferFunction => Shape::transfer_function(dim0, dim1),
    };
    let count = number_count(shape)
        .filter(|&n| n <= MAX_NUMBERS)
        .ok_or_else(|| format!("a {shape} with dimensions {dim0}x{dim1} is larger than {MAX_NUMBERS} numbers"))?;
    let body = &bytes[HEADER_LEN..];
    if body.len() != count * 8 {
        return Err(format!("a {shape} holds {count} numbers ({} bytes), got {} bytes", count * 8, body.len()));
    }
    let data: Vec<f64> = body.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect();
    if let Some(i) = data.iter().position(|v| v.is_nan()) {
        return Err(format!("number {i} is NaN"));
    }
    if kind == Kind::Flag && data[0] != 0.0 && data[0] != 1.0 {
        return Err(format!("a flag is 0 or 1, got {}", data[0]));
    }
    Ok(WireValue { shape, quality, time_ns, period, data })
}

/// Numbers in a value of `shape`, without overflow.
fn number_count(shape: Shape) -> Option<usize> {
    let (a, b) = (shape.dim0 as usize, shape.dim1 as usize);
    match shape.kind {
        Kind::Scalar | Kind::Flag => Some(1),
        Kind::Vector => Some(a),
        Kind::Matrix => a.checked_mul(b),
        Kind::TransferFunction => a.checked_add(b)?.checked_add(1),
    }
}

const fn kind_code(kind: Kind) -> u8 {
    match kind {
        Kind::Scalar => 0,
        Kind::Flag => 1,
        Kind::Vector => 2,
        Kind::Matrix => 3,
        Kind::TransferFunction => 4,
    }
}

const fn kind_from_code(code: u8) -> Option<Kind> {
    match code {
        0 => Some(Kind::Scalar),
        1 => Some(Kind::Flag),
        2 => Some(Kind::Vector),
        3 => Some(Kind::Matrix),
        4 => Some(Kind::TransferFunction),
        _ => None,
    }
}

/// A value as text, in the config's TOML syntax so it can be given back to `multicon set`.
pub fn format_value(shape: Shape, data: &[f64]) -> String {
    let list = |v: &[f64]| format!("[{}]", v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(", "));
    match shape.kind {
        Kind::Scalar => data[0].to_string(),
        Kind::Flag => (data[0] != 0.0).to_string(),
        Kind::Vector => list(data),
        Kind::Matrix => {
            let cols = (shape.dim1 as usize).max(1);
            format!("[{}]", data.chunks(cols).map(list).collect::<Vec<_>>().join(", "))
        }
        Kind::TransferFunction => {
            let (n, d) = (shape.dim0 as usize, shape.dim1 as usize);
            format!("{{ num = {}, den = {}, ts = {} }}", list(&data[..n]), list(&data[n..n + d]), data[n + d])
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(shape: Shape, data: &[f64], quality: Quality) {
        let mut buf = vec![0xAA; 3];
        encode(shape, data, quality, 1_700_000_000_123_456_789, 0.05, &mut buf);
        assert_eq!(buf.len(), HEADER_LEN + 8 * data.len());
        let v = decode(&buf).unwrap_or_else(|e| panic!("{shape}: {e}"));
        assert_eq!(
            v,
            WireValue { shape, quality, time_ns: 1_700_000_000_123_456_789, period: 0.05, data: data.to_vec() }
        );
    }

    #[test]
    fn every_kind_round_trips() {
        round_trip(Shape::scalar(), &[-1.5], Quality::Good);
        round_trip(Shape::flag(), &[1.0], Quality::Stale);
        round_trip(Shape::vector(3), &[1.0, f64::INFINITY, -0.0], Quality::Bad);
        round_trip(Shape::vector(0), &[], Quality::Good);
        round_trip(Shape::matrix(2, 3), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], Quality::Good);
        round_trip(Shape::transfer_function(2, 3), &[0.0, 0.5, 1.0, -0.8, 0.1, 8.0], Quality::Good);
    }

    #[test]
    fn the_header_is_laid_out_as_documented() {
        let mut buf = Vec::new();
        encode(Shape::matrix(2, 1), &[3.0, 4.0], Quality::Stale, 7, 0.5, &mut buf);
        assert_eq!(&buf[..8], &[b'M', b'C', 1, 3, 1, 0, 0, 0]);
        assert_eq!(&buf[8..16], &[2, 0, 0, 0, 1, 0, 0, 0]);
        assert_eq!(&buf[16..24], &7i64.to_le_bytes());
        assert_eq!(&buf[24..32], &0.5f64.to_le_bytes());
        assert_eq!(&buf[32..40], &3.0f64.to_le_bytes());
    }

    fn scalar_bytes(v: f64) -> Vec<u8> {
        let mut buf = Vec::new();
        encode(Shape::scalar(), &[v], Quality::Good, 0, 1.0, &mut buf);
        buf
    }

    #[test]
    fn malformed_payloads_are_refused_with_the_reason() {
        let good = scalar_bytes(2.0);
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (b"2.0".to_vec(), "shorter than the 32-byte header"),
            (
                {
                    let mut b = good.clone();
                    b[0] = b'X';
                    b
                },
                "not a Multicon value",
            ),
            (
                {
                    let mut b = good.clone();
                    b[2] = 2;
                    b
                },
                "wire version 2 is not understood",
            ),
            (
                {
                    let mut b = good.clone();
                    b[3] = 9;
                    b
                },
                "unknown kind 9",
            ),
            (
                {
                    let mut b = good.clone();
                    b[4] = 7;
                    b
                },
                "unknown quality 7",
            ),
            (
                {
                    let mut b = good.clone();
                    b[8] = 2;
                    b
                },
                "a scalar has dimensions 1x1",
            ),
            (
                {
                    let mut b = good.clone();
                    b.pop();
                    b
                },
                "holds 1 numbers (8 bytes), got 7 bytes",
            ),
            (
                {
                    let mut b = good.clone();
                    b.extend_from_slice(&[0; 8]);
                    b
                },
                "got 16 bytes",
            ),
            (scalar_bytes(f64::NAN), "number 0 is NaN"),
            (
                {
                    let mut b = good.clone();
                    b[24..32].copy_from_slice(&(-1.0f64).to_le_bytes());
                    b
                },
                "period -1",
            ),
            (
                {
                    let mut b = good.clone();
                    b[3] = 1;
                    b
                },
                "a flag is 0 or 1, got 2",
            ),
            (
                {
                    let mut b = good.clone();
                    b[3] = 3;
                    b[8..16].copy_from_slice(&[255; 8]);
                    b
                },
                "larger than",
            ),
            (
                {
                    let mut b = good.clone();
                    b[3] = 4;
                    b[8..12].copy_from_slice(&0u32.to_le_bytes());
                    b
                },
                "needs num and den",
            ),
        ];
        for (bytes, expected) in cases {
            let err = decode(&bytes).expect_err(expected);
            assert!(err.contains(expected), "expected {expected:?}, got {err:?}");
        }
        assert!(decode(&good).is_ok());
    }

    #[test]
    fn values_print_as_config_text() {
        assert_eq!(format_value(Shape::scalar(), &[1.5]), "1.5");
        assert_eq!(format_value(Shape::flag(), &[0.0]), "false");
        assert_eq!(format_value(Shape::matrix(2, 2), &[1.0, 2.0, 3.0, 4.0]), "[[1, 2], [3, 4]]");
        assert_eq!(
            format_value(Shape::transfer_function(1, 2), &[0.5, 1.0, -0.8, 8.0]),
            "{ num = [0.5], den = [1, -0.8], ts = 8 }"
        );
    }

    /// xorshift64*: a fixed, seedable byte source for the byte-soup test.
    struct Noise(u64);

    impl Noise {
        fn byte(&mut self) -> u8 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 56) as u8
        }
    }

    /// What `decode` accepts must be what `encode` writes (bytes 5-7 are reserved, not read).
    fn assert_canonical(bytes: &[u8]) {
        if let Ok(v) = decode(bytes) {
            let mut again = Vec::new();
            encode(v.shape, &v.data, v.quality, v.time_ns, v.period, &mut again);
            let strip = |b: &[u8]| [&b[..5], &b[8..]].concat();
            assert_eq!(strip(&again), strip(bytes), "accepted {bytes:02x?} as {v:?}");
        }
    }

    #[test]
    fn random_and_damaged_payloads_are_refused_or_exact_never_a_panic() {
        let mut noise = Noise(0x9E37_79B9_7F4A_7C15);
        for len in 0..200 {
            for _ in 0..20 {
                let bytes: Vec<u8> = (0..len).map(|_| noise.byte()).collect();
                assert_canonical(&bytes);
            }
        }
        // Noise behind a valid header start, so the checks past the magic are reached too.
        for _ in 0..5000 {
            let len = HEADER_LEN + 8 * usize::from(noise.byte() % 8);
            let mut bytes: Vec<u8> = (0..len).map(|_| noise.byte()).collect();
            bytes[..3].copy_from_slice(&[b'M', b'C', VERSION]);
            (bytes[3], bytes[4]) = (bytes[3] % 6, bytes[4] % 4);
            assert_canonical(&bytes);
        }
        // A good value with each byte damaged, and cut short at every length.
        let mut good = Vec::new();
        encode(Shape::transfer_function(2, 3), &[0.0, 0.5, 1.0, -0.8, 0.1, 8.0], Quality::Good, 5, 0.1, &mut good);
        for i in 0..good.len() {
            for flip in [0x01, 0x10, 0x80, 0xff] {
                let mut bytes = good.clone();
                bytes[i] ^= flip;
                assert_canonical(&bytes);
            }
        }
        for cut in 0..good.len() {
            assert!(decode(&good[..cut]).is_err(), "{cut} bytes accepted");
        }
    }
}
