//! The recording's file: a sequence of `.rrd` segments, each a complete RRD stream that ends in
//! its footer.
//!
//! An RRD file is a stream header, the messages, and at the end a footer: a manifest with a row
//! per chunk (where it is, its entity, its time ranges) that `rerun rrd verify` requires and
//! random access uses. A writer can only write the footer when the stream ends, so it keeps
//! every row in memory until then (Rerun's `FileSink` does, `FileSinkOptions::write_footer`,
//! rerun issue #12623): a long run's memory grows with its length, and a process that is
//! killed never writes it. Its messages are still there, each written whole as it came, and
//! Rerun's readers read them; only the footer is missing.
//!
//! So the recording is cut into segments: after [`RerunSettings::segment_chunks`] chunks the
//! segment is finished (footer written) and the next one begins, `run.rrd`, `run.001.rrd`,
//! `run.002.rrd`, ... The footer rows held in memory are bounded by one segment's, and a killed
//! run loses the footer of its last segment only. Each segment begins with the recording's
//! preamble, everything sent before the first tick (store info, blueprint, the entities'
//! descriptions, the config), so it opens by itself; opened together the segments are one
//! recording (one recording id).
//!
//! Messages are encoded and written here, on the Rerun SDK's sink thread, straight to the file:
//! nothing waits in a queue of its own, so the SDK's bounded in-flight bytes are the only
//! backlog (see [`super::MAX_BYTES_IN_FLIGHT`]), and what a killed process had sent is on disk.
//!
//! [`RerunSettings::segment_chunks`]: crate::settings::rerun::RerunSettings::segment_chunks

use re_sdk::external::re_log_encoding::{CrateVersion, EncodeError, Encoder, EncodingOptions};
use re_sdk::external::re_log_types::{LogMsg, StoreKind};
use re_sdk::sink::{LogSink, SinkFlushError};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

/// The file of segment `index`: the path given for the first, `<stem>.<index>.<ext>` after it
/// (at least three digits, so they sort).
pub fn segment_path(first: &Path, index: usize) -> PathBuf {
    if index == 0 {
        return first.to_path_buf();
    }
    let stem = first.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match first.extension() {
        Some(ext) => format!("{stem}.{index:03}.{}", ext.to_string_lossy()),
        None => format!("{stem}.{index:03}"),
    };
    first.with_file_name(name)
}

/// A shell pattern for the segments after the first: `run.*.rrd` beside `run.rrd`.
pub fn later_segments(first: &Path) -> PathBuf {
    let stem = first.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match first.extension() {
        Some(ext) => format!("{stem}.*.{}", ext.to_string_lossy()),
        None => format!("{stem}.*"),
    };
    first.with_file_name(name)
}

/// The sink the recording stream writes through; [`Segments`] is the recorder's handle on it.
pub struct SegmentedFileSink {
    shared: Arc<Mutex<State>>,
}

/// The recorder's handle: ends the preamble, finishes the last segment, says what was written.
#[derive(Clone)]
pub struct Segments {
    shared: Arc<Mutex<State>>,
}

struct State {
    first: PathBuf,
    chunks_per_segment: usize,
    /// The open segment: its number, its encoder, the recording chunks written to it.
    index: usize,
    encoder: Option<Encoder<File>>,
    chunks: usize,
    /// Messages sent before [`Segments::end_preamble`], written again at the start of every
    /// segment; `None` once the preamble has ended.
    preamble: Option<Vec<LogMsg>>,
    sealed: Vec<LogMsg>,
    /// The first failure, reported once; later messages are dropped.
    error: Option<String>,
}

impl SegmentedFileSink {
    /// Create the first segment (truncating it), after removing the numbered segments a
    /// previous recording to the same path left, so they are not taken for this run's.
    pub fn create(first: &Path, chunks_per_segment: usize) -> std::io::Result<(SegmentedFileSink, Segments)> {
        for index in 1.. {
            match std::fs::remove_file(segment_path(first, index)) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => break,
                Err(e) => return Err(e),
            }
        }
        let encoder = open(first).map_err(std::io::Error::other)?;
        let state = State {
            first: first.to_path_buf(),
            chunks_per_segment: chunks_per_segment.max(1),
            index: 0,
            encoder: Some(encoder),
            chunks: 0,
            preamble: Some(Vec::new()),
            sealed: Vec::new(),
            error: None,
        };
        let shared = Arc::new(Mutex::new(state));
        Ok((SegmentedFileSink { shared: shared.clone() }, Segments { shared }))
    }
}

fn open(path: &Path) -> Result<Encoder<File>, String> {
    let file = File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Encoder::new_eager(CrateVersion::LOCAL, EncodingOptions::PROTOBUF_COMPRESSED, file)
        .map_err(|e| format!("{}: {e}", path.display()))
}

fn lock(shared: &Mutex<State>) -> MutexGuard<'_, State> {
    // A panic while writing leaves a segment that is at worst short: keep going with it.
    shared.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl State {
    fn write(&mut self, msg: &LogMsg) {
        if self.error.is_some() {
            return;
        }
        let Some(encoder) = self.encoder.as_mut() else {
            return;
        };
        if let Err(e) = encoder.append(msg) {
            self.fail(format!("{}: {e}", segment_path(&self.first, self.index).display()));
        }
    }

    fn fail(&mut self, message: String) {
        tracing::error!("rerun: writing the recording failed: {message}; the rest of the run is not recorded");
        self.error = Some(message);
        self.encoder = None;
    }

    /// Finish the open segment with its footer.
    fn finish_segment(&mut self) -> Result<(), EncodeError> {
        match self.encoder.take() {
            Some(mut encoder) => encoder.finish(),
            None => Ok(()),
        }
    }

    /// Finish the open segment and start the next with the preamble.
    fn next_segment(&mut self) {
        let path = segment_path(&self.first, self.index);
        if let Err(e) = self.finish_segment() {
            return self.fail(format!("{}: {e}", path.display()));
        }
        self.index += 1;
        self.chunks = 0;
        match open(&segment_path(&self.first, self.index)) {
            Ok(encoder) => self.encoder = Some(encoder),
            Err(e) => return self.fail(e),
        }
        let preamble = std::mem::take(&mut self.sealed);
        for msg in &preamble {
            self.write(msg);
        }
        self.sealed = preamble;
    }
}

/// A chunk of the recording itself (not of the blueprint, not a store's description).
fn is_recording_chunk(msg: &LogMsg) -> bool {
    matches!(msg, LogMsg::ArrowMsg(store, _) if store.kind() == StoreKind::Recording)
}

impl LogSink for SegmentedFileSink {
    fn send(&self, msg: LogMsg) {
        let mut state = lock(&self.shared);
        if let Some(preamble) = state.preamble.as_mut() {
            preamble.push(msg.clone());
        } else if is_recording_chunk(&msg) {
            if state.chunks >= state.chunks_per_segment {
                state.next_segment();
            }
            state.chunks += 1;
        }
        state.write(&msg);
    }

    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        // Every message is written as it comes (an unbuffered file): nothing waits here.
        match &lock(&self.shared).error {
            Some(e) => Err(SinkFlushError::failed(e.clone())),
            None => Ok(()),
        }
    }

    fn defers_finalization_to_shutdown(&self) -> bool {
        // The footer rows of one segment, not of the whole run: bounded.
        false
    }
}

impl Segments {
    /// What has been sent so far is the preamble every later segment starts with. Call it
    /// once, after flushing the recording stream.
    pub fn end_preamble(&self) {
        let mut state = lock(&self.shared);
        if let Some(preamble) = state.preamble.take() {
            state.sealed = preamble;
        }
    }

    /// Finish the last segment (write its footer); the files written, in order. Messages sent
    /// after this are dropped.
    pub fn finish(&self) -> Result<Vec<PathBuf>, String> {
        let mut state = lock(&self.shared);
        let path = segment_path(&state.first, state.index);
        if let Err(e) = state.finish_segment() {
            state.fail(format!("{}: {e}", path.display()));
        }
        let files = (0..=state.index).map(|i| segment_path(&state.first, i)).collect();
        match &state.error {
            Some(e) => Err(e.clone()),
            None => Ok(files),
        }
    }
}

impl Drop for SegmentedFileSink {
    fn drop(&mut self) {
        // The recording stream is gone without `finish` (a panic on the recorder thread): the
        // footer still goes out.
        let _ = lock(&self.shared).finish_segment();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_are_numbered_beside_the_first() {
        let first = Path::new("/tmp/x/run.rrd");
        assert_eq!(segment_path(first, 0), first);
        assert_eq!(segment_path(first, 1), Path::new("/tmp/x/run.001.rrd"));
        assert_eq!(segment_path(first, 1234), Path::new("/tmp/x/run.1234.rrd"));
        assert_eq!(segment_path(Path::new("rec"), 2), Path::new("rec.002"));
        assert_eq!(later_segments(first), Path::new("/tmp/x/run.*.rrd"));
    }
}
