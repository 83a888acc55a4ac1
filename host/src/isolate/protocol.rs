//! The request/response protocol between an isolated instance and its worker process.
//!
//! A frame is a `u32` length (little-endian, the bytes after it) and that many bytes: a tag,
//! then the message's fields. Numbers are little-endian; an `f64` travels as its IEEE bits
//! (`to_bits`), so values cross bit for bit, NaN payloads and signed zeros included. A list
//! of values is a `u32` count, then per value a `u32` length and its numbers; a byte string is
//! a `u32` length and its bytes.
//!
//! The parent writes one request and reads one response; the worker answers every request
//! once, in order. Writers append to a caller's buffer and readers borrow from one, so a step
//! allocates nothing once the buffers have grown to its size.
//!
//! | request | fields | answer when `OK` |
//! | --- | --- | --- |
//! | `INIT` | version, library path, name, period, params, state?, replayed changes | input and output shapes |
//! | `STEP`, `SET_MODE` | time, period, tick, mode, save?, inputs, outputs | outputs, state? |
//! | `SET_PARAM` | port, shape, value, save? | state? |
//! | `SAVE_STATE` | | state |
//! | `LOAD_STATE` | state | |
//!
//! `ERR` answers any request with a kind ([`ErrorKind`]) and the reason. "state?" in an answer
//! is a byte: 0 none asked, 1 the state follows, 2 saving failed and the reason follows.

use crate::ffi::plugin::Tick;
use multicon_sdk::{Mode, Shape};
use std::path::PathBuf;

/// Bumped whenever a message changes: a worker of another version refuses `INIT`.
pub const VERSION: u32 = 1;

/// The longest frame either side accepts: a state may be as large as `Instance::save_state`
/// allows (1 GiB), with room for the rest of the message.
pub const MAX_FRAME: usize = (1 << 30) + (1 << 20);

pub const INIT: u8 = 1;
pub const STEP: u8 = 2;
pub const SET_MODE: u8 = 3;
pub const SET_PARAM: u8 = 4;
pub const SAVE_STATE: u8 = 5;
pub const LOAD_STATE: u8 = 6;
pub const OK: u8 = 0x80;
pub const ERR: u8 = 0x81;

const STATE_NONE: u8 = 0;
const STATE_BYTES: u8 = 1;
const STATE_FAILED: u8 = 2;

/// Why a request was refused, as `CreateError` distinguishes them at `INIT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The plugin refused (create, step, set_param, ...): its message.
    Refused = 0,
    /// The host's bounds refused what the instance asks for.
    TooLarge = 1,
    /// The worker could not do what was asked (the library did not load, another version).
    Worker = 2,
}

/// A frame that does not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("malformed message: {0}")]
pub struct Malformed(pub &'static str);

/// Start a frame in `buf` (cleared): its length is filled in by [`finish`].
pub fn begin(buf: &mut Vec<u8>, tag: u8) {
    buf.clear();
    buf.extend_from_slice(&[0; 4]);
    buf.push(tag);
}

/// Fill in the length of the frame `buf` holds.
pub fn finish(buf: &mut [u8]) {
    let len = (buf.len() - 4) as u32;
    buf[..4].copy_from_slice(&len.to_le_bytes());
}

pub fn put_u8(buf: &mut Vec<u8>, v: u8) {
    buf.push(v);
}

pub fn put_u32(buf: &mut Vec<u8>, v: u32) {
    buf.extend_from_slice(&v.to_le_bytes());
}

pub fn put_u64(buf: &mut Vec<u8>, v: u64) {
    buf.extend_from_slice(&v.to_le_bytes());
}

pub fn put_f64(buf: &mut Vec<u8>, v: f64) {
    buf.extend_from_slice(&v.to_bits().to_le_bytes());
}

pub fn put_bytes(buf: &mut Vec<u8>, bytes: &[u8]) {
    put_u32(buf, bytes.len() as u32);
    buf.extend_from_slice(bytes);
}

pub fn put_values(buf: &mut Vec<u8>, values: &[f64]) {
    put_u32(buf, values.len() as u32);
    for &v in values {
        put_f64(buf, v);
    }
}

pub fn put_shape(buf: &mut Vec<u8>, shape: Shape) {
    let raw = shape.to_raw();
    put_u32(buf, raw.kind);
    put_u32(buf, raw.dim0);
    put_u32(buf, raw.dim1);
}

pub fn put_shapes(buf: &mut Vec<u8>, shapes: &[Shape]) {
    put_u32(buf, shapes.len() as u32);
    shapes.iter().for_each(|&s| put_shape(buf, s));
}

pub fn put_tick(buf: &mut Vec<u8>, tick: Tick) {
    put_f64(buf, tick.time);
    put_f64(buf, tick.period);
    put_u64(buf, tick.tick);
    put_u32(buf, tick.mode.to_raw());
}

/// The state part of an answer: none asked, the bytes, or why saving failed.
pub fn put_state(buf: &mut Vec<u8>, state: Option<Result<&[u8], &str>>) {
    match state {
        None => put_u8(buf, STATE_NONE),
        Some(Ok(bytes)) => {
            put_u8(buf, STATE_BYTES);
            put_bytes(buf, bytes);
        }
        Some(Err(reason)) => {
            put_u8(buf, STATE_FAILED);
            put_bytes(buf, reason.as_bytes());
        }
    }
}

/// An `ERR` answer.
pub fn encode_err(buf: &mut Vec<u8>, kind: ErrorKind, reason: &str) {
    begin(buf, ERR);
    put_u8(buf, kind as u8);
    put_bytes(buf, reason.as_bytes());
    finish(buf);
}

/// Reads a frame's fields in order.
pub struct Reader<'a> {
    data: &'a [u8],
}

impl<'a> Reader<'a> {
    pub fn new(data: &'a [u8]) -> Reader<'a> {
        Reader { data }
    }

    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], Malformed> {
        if self.data.len() < n {
            return Err(Malformed(what));
        }
        let (head, rest) = self.data.split_at(n);
        self.data = rest;
        Ok(head)
    }

    pub fn u8(&mut self) -> Result<u8, Malformed> {
        Ok(self.take(1, "cut short")?[0])
    }

    pub fn u32(&mut self) -> Result<u32, Malformed> {
        Ok(u32::from_le_bytes(self.take(4, "cut short")?.try_into().expect("4 bytes")))
    }

    pub fn u64(&mut self) -> Result<u64, Malformed> {
        Ok(u64::from_le_bytes(self.take(8, "cut short")?.try_into().expect("8 bytes")))
    }

    pub fn f64(&mut self) -> Result<f64, Malformed> {
        Ok(f64::from_bits(self.u64()?))
    }

    pub fn bytes(&mut self) -> Result<&'a [u8], Malformed> {
        let n = self.u32()? as usize;
        self.take(n, "a byte string longer than its message")
    }

    pub fn text(&mut self) -> Result<String, Malformed> {
        Ok(String::from_utf8_lossy(self.bytes()?).into_owned())
    }

    /// One value's numbers, still encoded: [`Encoded::copy_to`] decodes them.
    pub fn values(&mut self) -> Result<Encoded<'a>, Malformed> {
        let n = self.u32()? as usize;
        let bytes = n.checked_mul(8).ok_or(Malformed("a value too long"))?;
        Ok(Encoded(self.take(bytes, "a value longer than its message")?))
    }

    pub fn shape(&mut self) -> Result<Shape, Malformed> {
        let raw = multicon_sdk::abi::McShape { kind: self.u32()?, dim0: self.u32()?, dim1: self.u32()? };
        Shape::from_raw(raw).ok_or(Malformed("an unknown kind of value"))
    }

    pub fn shapes(&mut self) -> Result<Vec<Shape>, Malformed> {
        let n = self.u32()?;
        (0..n).map(|_| self.shape()).collect()
    }

    pub fn tick(&mut self) -> Result<Tick, Malformed> {
        let (time, period, tick) = (self.f64()?, self.f64()?, self.u64()?);
        let mode = Mode::from_raw(self.u32()?);
        Ok(Tick { time, period, tick, mode })
    }

    /// The state part of an answer (see [`put_state`]).
    pub fn state(&mut self) -> Result<Option<Result<&'a [u8], String>>, Malformed> {
        match self.u8()? {
            STATE_NONE => Ok(None),
            STATE_BYTES => Ok(Some(Ok(self.bytes()?))),
            STATE_FAILED => Ok(Some(Err(self.text()?))),
            _ => Err(Malformed("an unknown state marker")),
        }
    }

    /// The frame must end here.
    pub fn end(&self) -> Result<(), Malformed> {
        if self.data.is_empty() { Ok(()) } else { Err(Malformed("bytes after the message")) }
    }
}

/// A value's numbers as they crossed the pipe.
#[derive(Debug, Clone, Copy)]
pub struct Encoded<'a>(&'a [u8]);

impl Encoded<'_> {
    pub fn len(&self) -> usize {
        self.0.len() / 8
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Decode into `out`, which must hold exactly as many numbers.
    pub fn copy_to(&self, out: &mut [f64]) -> Result<(), Malformed> {
        if out.len() != self.len() {
            return Err(Malformed("a value of another length than its port's"));
        }
        for (v, b) in out.iter_mut().zip(self.0.chunks_exact(8)) {
            *v = f64::from_bits(u64::from_le_bytes(b.try_into().expect("8 bytes")));
        }
        Ok(())
    }

    /// Decode into `out`, resized to the value's length.
    pub fn read_into(&self, out: &mut Vec<f64>) {
        out.resize(self.len(), 0.0);
        self.copy_to(out).expect("sized above");
    }

    pub fn to_vec(&self) -> Vec<f64> {
        let mut v = Vec::new();
        self.read_into(&mut v);
        v
    }
}

/// What a worker needs to create its instance: the library, the parameters and period it was
/// created with, and, after a restart, the checkpointed state and the changes made since.
#[derive(Debug, Clone, PartialEq)]
pub struct Init {
    pub library: PathBuf,
    pub name: String,
    pub period: f64,
    pub params: Vec<(Shape, Vec<f64>)>,
    pub state: Option<Vec<u8>>,
    pub replay: Vec<ParamChange>,
}

/// A parameter change applied on line, kept to replay it on a new instance.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamChange {
    pub port: usize,
    pub shape: Shape,
    pub data: Vec<f64>,
}

/// Write `INIT` into `buf`, from borrowed parts (the parent keeps them for the next restart).
pub fn encode_init(
    buf: &mut Vec<u8>,
    init: (&std::path::Path, &str, f64),
    params: &[(Shape, Vec<f64>)],
    state: Option<&[u8]>,
    replay: &[ParamChange],
) {
    use std::os::unix::ffi::OsStrExt;
    let (library, name, period) = init;
    begin(buf, INIT);
    put_u32(buf, VERSION);
    put_bytes(buf, library.as_os_str().as_bytes());
    put_bytes(buf, name.as_bytes());
    put_f64(buf, period);
    put_u32(buf, params.len() as u32);
    for (shape, data) in params {
        put_shape(buf, *shape);
        put_values(buf, data);
    }
    match state {
        Some(bytes) => {
            put_u8(buf, 1);
            put_bytes(buf, bytes);
        }
        None => put_u8(buf, 0),
    }
    put_u32(buf, replay.len() as u32);
    for change in replay {
        put_u32(buf, change.port as u32);
        put_shape(buf, change.shape);
        put_values(buf, &change.data);
    }
    finish(buf);
}

/// Read `INIT`'s fields (after its tag). A version other than this one is refused with both.
pub fn decode_init(r: &mut Reader<'_>) -> Result<Result<Init, String>, Malformed> {
    use std::os::unix::ffi::OsStrExt;
    let version = r.u32()?;
    if version != VERSION {
        return Ok(Err(format!(
            "the worker speaks isolation protocol {VERSION}, its parent {version} (the worker executable is of \
             another build of multicon)"
        )));
    }
    let library = PathBuf::from(std::ffi::OsStr::from_bytes(r.bytes()?));
    let name = String::from_utf8_lossy(r.bytes()?).into_owned();
    let period = r.f64()?;
    let n = r.u32()?;
    let mut params = Vec::new();
    for _ in 0..n {
        params.push((r.shape()?, r.values()?.to_vec()));
    }
    let state = match r.u8()? {
        0 => None,
        1 => Some(r.bytes()?.to_vec()),
        _ => return Err(Malformed("an unknown state marker")),
    };
    let n = r.u32()?;
    let mut replay = Vec::new();
    for _ in 0..n {
        replay.push(ParamChange { port: r.u32()? as usize, shape: r.shape()?, data: r.values()?.to_vec() });
    }
    r.end()?;
    Ok(Ok(Init { library, name, period, params, state, replay }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(frame: &[u8]) -> Reader<'_> {
        let len = u32::from_le_bytes(frame[..4].try_into().unwrap()) as usize;
        assert_eq!(len, frame.len() - 4, "the length covers the rest of the frame");
        Reader::new(&frame[4..])
    }

    #[test]
    fn numbers_cross_bit_for_bit() {
        let odd = [f64::NAN, f64::from_bits(0x7ff8_dead_beef_0001), -0.0, f64::INFINITY, 5e-324, 1.0 / 3.0];
        let mut buf = Vec::new();
        begin(&mut buf, STEP);
        put_values(&mut buf, &odd);
        finish(&mut buf);
        let mut r = body(&buf);
        assert_eq!(r.u8().unwrap(), STEP);
        let mut back = [0.0; 6];
        r.values().unwrap().copy_to(&mut back).unwrap();
        r.end().unwrap();
        assert_eq!(back.map(f64::to_bits), odd.map(f64::to_bits));
    }

    #[test]
    fn init_round_trips() {
        let params = vec![(Shape::scalar(), vec![2.5]), (Shape::vector(3), vec![1.0, -2.0, 3.0])];
        let replay = vec![ParamChange { port: 4, shape: Shape::scalar(), data: vec![7.0] }];
        let mut buf = Vec::new();
        let path = std::path::Path::new("/x/libmulticon_act_a.so");
        encode_init(&mut buf, (path, "a1", 0.01), &params, Some(&[1, 2, 3]), &replay);
        let mut r = body(&buf);
        assert_eq!(r.u8().unwrap(), INIT);
        let init = decode_init(&mut r).unwrap().unwrap();
        let want = Init {
            library: path.to_path_buf(),
            name: "a1".into(),
            period: 0.01,
            params,
            state: Some(vec![1, 2, 3]),
            replay,
        };
        assert_eq!(init, want);
    }

    #[test]
    fn another_version_is_refused_with_both_numbers() {
        let mut buf = Vec::new();
        begin(&mut buf, INIT);
        put_u32(&mut buf, VERSION + 1);
        finish(&mut buf);
        let mut r = body(&buf);
        r.u8().unwrap();
        let refusal = decode_init(&mut r).unwrap().unwrap_err();
        assert!(refusal.contains(&format!("protocol {VERSION}, its parent {}", VERSION + 1)), "{refusal}");
    }

    #[test]
    fn a_message_cut_short_or_too_long_is_malformed() {
        let mut buf = Vec::new();
        begin(&mut buf, SET_PARAM);
        put_u32(&mut buf, 3);
        put_shape(&mut buf, Shape::scalar());
        put_u32(&mut buf, 2); // says two numbers, carries one
        put_f64(&mut buf, 1.0);
        finish(&mut buf);
        let mut r = body(&buf);
        r.u8().unwrap();
        r.u32().unwrap();
        r.shape().unwrap();
        assert_eq!(r.values().unwrap_err(), Malformed("a value longer than its message"));
        let mut r = Reader::new(&[1, 2]);
        r.u8().unwrap();
        assert!(r.end().is_err());
    }

    #[test]
    fn the_state_part_says_none_bytes_or_why() {
        let mut buf = Vec::new();
        for state in [None, Some(Ok(&[9u8, 8][..])), Some(Err("no room"))] {
            buf.clear();
            put_state(&mut buf, state);
            let got = Reader::new(&buf).state().unwrap();
            assert_eq!(got, state.map(|s| s.map_err(str::to_owned)));
        }
    }

    #[test]
    fn a_tick_round_trips() {
        let tick = Tick { time: 0.1 + 0.2, period: 0.01, tick: u64::MAX - 1, mode: Mode::Manual };
        let mut buf = Vec::new();
        put_tick(&mut buf, tick);
        let got = Reader::new(&buf).tick().unwrap();
        assert_eq!(
            (got.time.to_bits(), got.period.to_bits(), got.tick, got.mode),
            (tick.time.to_bits(), tick.period.to_bits(), tick.tick, tick.mode)
        );
    }
}
