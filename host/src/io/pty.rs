//! A pseudo-terminal pair whose far end is reachable at a fixed path (a symbolic link to
//! `/dev/pts/N`), so an emulated device and the host run on one machine without hardware or
//! `socat`. The emulator keeps the near end (the master) and also holds the far end open, so
//! the master reads no hang-up while no host is connected.

use serialport::{SerialPort, TTYPort};
use std::path::{Path, PathBuf};

pub struct PtyLink {
    pub master: TTYPort,
    /// Held open, never read: see the module's doc.
    _far_end: TTYPort,
    pub device: PathBuf,
    link: PathBuf,
}

impl PtyLink {
    /// Make a pair and point `link` at its far end (replacing an older link there).
    pub fn create(link: &Path) -> std::io::Result<PtyLink> {
        let (master, far_end) = TTYPort::pair().map_err(std::io::Error::from)?;
        let device = PathBuf::from(far_end.name().ok_or(std::io::ErrorKind::NotFound)?);
        if link.symlink_metadata().is_ok_and(|m| m.file_type().is_symlink()) {
            std::fs::remove_file(link)?;
        }
        std::os::unix::fs::symlink(&device, link)?;
        Ok(PtyLink { master, _far_end: far_end, device, link: link.to_path_buf() })
    }

    pub fn link(&self) -> &Path {
        &self.link
    }
}

impl Drop for PtyLink {
    /// Closing the master hangs up the far end; the link goes too, so an opener finds nothing
    /// until the next pair (unless the link already points elsewhere).
    fn drop(&mut self) {
        if std::fs::read_link(&self.link).is_ok_and(|target| target == self.device) {
            let _ = std::fs::remove_file(&self.link);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};

    #[test]
    fn bytes_cross_the_pair_through_the_link_and_the_link_goes_with_it() {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("dev.tty");
        let mut pty = PtyLink::create(&link).unwrap();
        assert_eq!(std::fs::read_link(&link).unwrap(), pty.device);
        let mut far = serialport::new(link.to_str().unwrap(), 115_200).open_native().unwrap();
        far.write_all(b"ping").unwrap();
        let mut got = [0u8; 4];
        pty.master.set_timeout(std::time::Duration::from_secs(2)).unwrap();
        pty.master.read_exact(&mut got).unwrap();
        assert_eq!(&got, b"ping");
        drop(pty);
        assert!(link.symlink_metadata().is_err(), "the link is removed with the pair");
    }
}
