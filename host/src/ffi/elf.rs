//! A look at a plugin file's ELF headers before `dlopen` maps it.
//!
//! The dynamic loader trusts the headers: a library cut short (a copy interrupted, a disk
//! full) still maps, and the first access past the end of the file kills the process with
//! `SIGBUS` inside `dlopen`. So the host reads the headers itself and refuses a file shorter
//! than the segments they describe. Anything else it cannot judge (not ELF, another class or
//! byte order) is left to `dlopen`, whose reason ("invalid ELF header", "wrong ELF class") is
//! the system's.

use std::io::Read;
use std::path::Path;

/// `Err` with the reason when `path` is a 64-bit little-endian ELF file shorter than its own
/// headers say; `Ok` otherwise (including files that are no ELF at all, which `dlopen` refuses).
pub fn check_complete(path: &Path) -> Result<(), String> {
    let Ok(mut file) = std::fs::File::open(path) else { return Ok(()) };
    let Ok(len) = file.metadata().map(|m| m.len()) else { return Ok(()) };
    let mut header = [0u8; 64];
    if file.read_exact(&mut header).is_err() || &header[..4] != b"\x7fELF" || header[4] != 2 || header[5] != 1 {
        return Ok(());
    }
    let u16_at = |b: &[u8], at: usize| u64::from(u16::from_le_bytes([b[at], b[at + 1]]));
    let u64_at = |b: &[u8], at: usize| u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"));
    let (ph_offset, sh_offset) = (u64_at(&header, 0x20), u64_at(&header, 0x28));
    let (ph_size, ph_count) = (u16_at(&header, 0x36), u16_at(&header, 0x38));
    let (sh_size, sh_count) = (u16_at(&header, 0x3a), u16_at(&header, 0x3c));
    let truncated = |needed: u64, what: &str| {
        Err(format!("the file is truncated: {len} bytes, but its {what} reach to byte {needed}"))
    };
    let program_headers_end = ph_offset.saturating_add(ph_size * ph_count);
    if program_headers_end > len {
        return truncated(program_headers_end, "program headers");
    }
    let sections_end = sh_offset.saturating_add(sh_size * sh_count);
    if sections_end > len {
        return truncated(sections_end, "section headers");
    }
    let mut table = vec![0u8; (ph_size * ph_count) as usize];
    if ph_size < 56 || std::io::Seek::seek(&mut file, std::io::SeekFrom::Start(ph_offset)).is_err() {
        return Ok(());
    }
    if file.read_exact(&mut table).is_err() {
        return truncated(program_headers_end, "program headers");
    }
    for entry in table.chunks_exact(ph_size as usize) {
        let (offset, size) = (u64_at(entry, 0x08), u64_at(entry, 0x20));
        if offset.saturating_add(size) > len {
            return truncated(offset.saturating_add(size), "segments");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_library_cut_short_is_found_and_a_whole_one_passes() {
        let dir = tempfile::tempdir().unwrap();
        let whole = std::env::current_exe().unwrap();
        assert_eq!(check_complete(&whole), Ok(()), "this test program is a complete ELF file");
        let bytes = std::fs::read(&whole).unwrap();
        for cut in [5000, bytes.len() / 2, bytes.len() - 1] {
            let part = dir.path().join(format!("cut{cut}"));
            std::fs::write(&part, &bytes[..cut]).unwrap();
            let e = check_complete(&part).unwrap_err();
            assert!(e.starts_with(&format!("the file is truncated: {cut} bytes")), "{e}");
        }
        // Not ELF: dlopen says why.
        let text = dir.path().join("text");
        std::fs::write(&text, "hello\n").unwrap();
        assert_eq!(check_complete(&text), Ok(()));
    }
}
