//! A small binary format for what the host saves and reads back (snapshots): numbers little
//! endian, `f64` as its bits (a value read back is the value written, NaN payloads included),
//! strings and byte blocks length-prefixed. Reading never panics: a short or malformed input is
//! an error saying what was being read.

/// Appends values to a byte buffer.
#[derive(Default)]
pub struct ByteWriter {
    pub bytes: Vec<u8>,
}

impl ByteWriter {
    pub fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }
    pub fn bool(&mut self, v: bool) {
        self.u8(u8::from(v));
    }
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u128(&mut self, v: u128) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    pub fn usize(&mut self, v: usize) {
        self.u64(v as u64);
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.usize(v.len());
        v.iter().for_each(|&x| self.f64(x));
    }
    pub fn block(&mut self, v: &[u8]) {
        self.usize(v.len());
        self.bytes.extend_from_slice(v);
    }
    pub fn str(&mut self, v: &str) {
        self.block(v.as_bytes());
    }
    pub fn opt_str(&mut self, v: Option<&str>) {
        self.bool(v.is_some());
        if let Some(s) = v {
            self.str(s);
        }
    }
}

/// Reads values back in the order a [`ByteWriter`] wrote them.
pub struct ByteReader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> ByteReader<'a> {
    pub fn new(bytes: &'a [u8]) -> ByteReader<'a> {
        ByteReader { bytes, at: 0 }
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.at
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        if n > self.remaining() {
            return Err(format!("cut short reading {what} ({n} bytes wanted, {} left)", self.remaining()));
        }
        let out = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(out)
    }

    pub fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.take(1, what)?[0])
    }
    pub fn bool(&mut self, what: &str) -> Result<bool, String> {
        match self.u8(what)? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!("{what}: {b} is not a yes/no byte")),
        }
    }
    pub fn u64(&mut self, what: &str) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8, what)?.try_into().expect("8 bytes")))
    }
    pub fn u128(&mut self, what: &str) -> Result<u128, String> {
        Ok(u128::from_le_bytes(self.take(16, what)?.try_into().expect("16 bytes")))
    }
    pub fn f64(&mut self, what: &str) -> Result<f64, String> {
        self.u64(what).map(f64::from_bits)
    }
    /// A count or length, refused when it cannot fit in what is left (each item at least
    /// `item_bytes` long): a damaged length must not ask for a huge allocation.
    pub fn len(&mut self, what: &str, item_bytes: usize) -> Result<usize, String> {
        let n = self.u64(what)?;
        if n > (self.remaining() / item_bytes.max(1)) as u64 {
            return Err(format!("{what}: {n} items cannot fit in the {} bytes left", self.remaining()));
        }
        Ok(n as usize)
    }
    pub fn f64s(&mut self, what: &str) -> Result<Vec<f64>, String> {
        let n = self.len(what, 8)?;
        (0..n).map(|_| self.f64(what)).collect()
    }
    pub fn block(&mut self, what: &str) -> Result<&'a [u8], String> {
        let n = self.len(what, 1)?;
        self.take(n, what)
    }
    pub fn str(&mut self, what: &str) -> Result<String, String> {
        let b = self.block(what)?;
        String::from_utf8(b.to_vec()).map_err(|_| format!("{what}: not UTF-8"))
    }
    pub fn opt_str(&mut self, what: &str) -> Result<Option<String>, String> {
        if self.bool(what)? { self.str(what).map(Some) } else { Ok(None) }
    }
}

/// FNV-1a, 64 bits: a checksum that finds a damaged file (not a defence against tampering).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_read_back_as_written() {
        let mut w = ByteWriter::default();
        w.u8(7);
        w.bool(true);
        w.u128(u128::MAX - 3);
        w.f64s(&[f64::NAN, -0.0, 1e-310, f64::INFINITY]);
        w.str("σ = 1");
        w.opt_str(None);
        w.opt_str(Some("x"));
        w.block(&[1, 2, 3]);
        let mut r = ByteReader::new(&w.bytes);
        assert_eq!(r.u8("a").unwrap(), 7);
        assert!(r.bool("b").unwrap());
        assert_eq!(r.u128("c").unwrap(), u128::MAX - 3);
        let v = r.f64s("d").unwrap();
        let bits: Vec<u64> = v.iter().map(|x| x.to_bits()).collect();
        assert_eq!(bits, [f64::NAN, -0.0, 1e-310, f64::INFINITY].map(f64::to_bits));
        assert_eq!(r.str("e").unwrap(), "σ = 1");
        assert_eq!(r.opt_str("f").unwrap(), None);
        assert_eq!(r.opt_str("g").unwrap().as_deref(), Some("x"));
        assert_eq!(r.block("h").unwrap(), &[1, 2, 3]);
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn short_or_damaged_input_is_an_error_not_a_panic() {
        let mut w = ByteWriter::default();
        w.f64s(&[1.0, 2.0]);
        let cut = &w.bytes[..w.bytes.len() - 1];
        assert!(ByteReader::new(cut).f64s("values").unwrap_err().contains("values"));
        // A length of 2^60 in a 9-byte input: refused before any allocation.
        let mut w = ByteWriter::default();
        w.u64(1 << 60);
        w.u8(0);
        assert!(ByteReader::new(&w.bytes).block("state").unwrap_err().contains("cannot fit"));
        assert!(ByteReader::new(&[2]).bool("flag").unwrap_err().contains("flag"));
    }
}
