//! The historian (thesis section 6.2, recommendation 4): one CSV row per tick of its loop.
//!
//! Header `t` then one column per recorded variable (vectors as `name[i]`, see
//! [`column_names`]). Every row is flushed as it is written, so a run stopped by Ctrl-C or
//! SIGTERM, or one that dies, leaves a complete file up to its last tick. Numbers are written
//! in Rust's shortest round-trip form: reading them back gives the same bits.
//!
//! A variable read from a process I/O device (`[[serial]]`) is followed by `<name>.quality`:
//! 0 good, 1 stale, 2 bad, as it was when the row was written. Other variables have no quality
//! column, so files of runs without devices keep their columns.

use crate::pool::{Pool, VarId, Writer, column_names};
use std::fs::File;
use std::io::{BufWriter, Read, Seek, Write};
use std::path::{Path, PathBuf};

pub struct Historian {
    pub path: PathBuf,
    pub loop_index: usize,
    variables: Vec<VarId>,
    /// Per variable: whether a quality column follows its values.
    with_quality: Vec<bool>,
    out: Option<BufWriter<File>>,
    /// The header line, newline included.
    header: String,
    line: String,
    pub rows: u64,
    /// Bytes in the file: the header and every row written (where a resumed run continues).
    pub bytes: u64,
}

/// The longest path the system opens (`PATH_MAX` on Linux, less its NUL).
const MAX_PATH_BYTES: usize = 4095;
/// The longest name of one file or directory (`NAME_MAX`).
const MAX_NAME_BYTES: usize = 255;
/// The kernel's virtual file systems: a file there is no file a historian can create.
const VIRTUAL_FILE_SYSTEMS: [&str; 2] = ["/proc", "/sys"];

/// Check, before anything runs, that `file` (relative to the working directory) can be a
/// historian's file: not empty, no NUL, within the system's limits on names and paths, not a
/// directory, not in `/proc` or `/sys`, and every existing part of its directory a directory.
pub fn check_file(file: &str) -> Result<(), String> {
    if file.is_empty() {
        return Err("the historian's file name is empty".into());
    }
    if file.contains('\0') {
        return Err("the historian's file name contains a NUL character".into());
    }
    if file.len() > MAX_PATH_BYTES {
        return Err(format!(
            "the historian's file name is {} bytes, longer than a path may be ({MAX_PATH_BYTES})",
            file.len()
        ));
    }
    let path = Path::new(file);
    if let Some(long) = path.iter().find(|c| c.len() > MAX_NAME_BYTES) {
        return Err(format!(
            "'{}…' is {} bytes, longer than a file or directory name may be ({MAX_NAME_BYTES})",
            long.to_string_lossy().chars().take(20).collect::<String>(),
            long.len()
        ));
    }
    if file.ends_with('/') || path.file_name().is_none() || path.is_dir() {
        return Err(format!(
            "'{file}' is a directory: give the historian a file name, e.g. '{}'",
            path.join("run.csv").display()
        ));
    }
    // The deepest part of the path that exists must be a directory the file can go in.
    let existing = path.ancestors().skip(1).find(|a| a.as_os_str().is_empty() || a.exists());
    let dir = match existing {
        Some(a) if a.as_os_str().is_empty() => Path::new("."),
        Some(a) => a,
        None => Path::new("/"),
    };
    if !dir.is_dir() {
        return Err(format!("'{}' is not a directory, so '{file}' cannot be created", dir.display()));
    }
    let real = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    if let Some(fs) = VIRTUAL_FILE_SYSTEMS.iter().find(|fs| real.starts_with(fs)) {
        return Err(format!(
            "'{file}' is in {fs}, the kernel's virtual file system: no historian file can be written there"
        ));
    }
    Ok(())
}

impl Historian {
    /// Create the file (and its directory) and write the header.
    pub fn create(path: &Path, loop_index: usize, variables: Vec<VarId>, pool: &Pool) -> std::io::Result<Historian> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let mut out = BufWriter::new(File::create(path)?);
        let mut h = Historian::unopened(path, loop_index, variables, pool);
        out.write_all(h.header.as_bytes())?;
        out.flush()?;
        h.bytes = h.header.len() as u64;
        h.out = Some(out);
        Ok(h)
    }

    /// The historian with its header made and no file open.
    fn unopened(path: &Path, loop_index: usize, variables: Vec<VarId>, pool: &Pool) -> Historian {
        let mut fields = vec!["t".to_string()];
        let with_quality: Vec<bool> =
            variables.iter().map(|&id| matches!(pool.get(id).writer, Writer::Driver { .. })).collect();
        for (&id, &quality) in variables.iter().zip(&with_quality) {
            let var = pool.get(id);
            fields.extend(column_names(&var.name, var.shape));
            if quality {
                fields.push(format!("{}.quality", var.name));
            }
        }
        let header = fields.iter().map(|h| csv_field(h)).collect::<Vec<_>>().join(",") + "\n";
        // The longest row: every field a comma and the longest `{:?}` of an f64 (24 characters,
        // e.g. -2.2250738585072014e-308); sized here so that no row grows it on the control thread.
        let line = String::with_capacity(fields.len() * 25 + 1);
        Historian {
            path: path.to_path_buf(),
            loop_index,
            variables,
            with_quality,
            out: None,
            header,
            line,
            rows: 0,
            bytes: 0,
        }
    }

    /// Continue the file a snapshot left (a resumed run): it must start with this historian's
    /// header and hold at least the `bytes` it had at the snapshot, after `rows` rows; what the
    /// interrupted run wrote after the snapshot is cut, so the file reads as one run. A file
    /// that is not there is created with its header (its rows start at the snapshot).
    pub fn resume(
        path: &Path,
        loop_index: usize,
        variables: Vec<VarId>,
        pool: &Pool,
        (rows, bytes): (u64, u64),
    ) -> Result<Historian, String> {
        if !path.exists() {
            tracing::warn!("historian {}: not there; its rows start at the snapshot", path.display());
            return Historian::create(path, loop_index, variables, pool).map_err(|e| e.to_string());
        }
        let mut h = Historian::unopened(path, loop_index, variables, pool);
        // Only the header and the byte before the snapshot's place are read: the file may be
        // long.
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| format!("cannot open it: {e}"))?;
        let len = file.metadata().map_err(|e| format!("cannot read it: {e}"))?.len();
        let mut header = vec![0; h.header.len().min(len as usize)];
        file.read_exact(&mut header).map_err(|e| format!("cannot read it: {e}"))?;
        if header != h.header.as_bytes() {
            return Err("its header is not this config's: another run wrote it".into());
        }
        let mut last = [0u8];
        let row_end = bytes >= h.header.len() as u64
            && len >= bytes
            && file.seek(std::io::SeekFrom::Start(bytes - 1)).and_then(|_| file.read_exact(&mut last)).is_ok()
            && last[0] == b'\n';
        if !row_end {
            return Err(format!(
                "it holds {len} bytes, and the snapshot's place in it ({bytes} bytes, after {rows} rows) is not a \
                 row's end: it was changed since"
            ));
        }
        file.set_len(bytes).map_err(|e| format!("cannot cut it at the snapshot: {e}"))?;
        let mut out = BufWriter::new(file);
        out.seek(std::io::SeekFrom::End(0)).map_err(|e| e.to_string())?;
        (h.out, h.rows, h.bytes) = (Some(out), rows, bytes);
        Ok(h)
    }

    /// Append the row for time `t`. A write error is logged once and the historian stops; the
    /// rows written so far stay on disk.
    pub fn record(&mut self, t: f64, pool: &Pool) {
        let Some(out) = &mut self.out else { return };
        use std::fmt::Write as _;
        self.line.clear();
        let _ = write!(self.line, "{t:?}");
        for (&id, &quality) in self.variables.iter().zip(&self.with_quality) {
            for v in pool.data(id) {
                let _ = write!(self.line, ",{v:?}");
            }
            if quality {
                let _ = write!(self.line, ",{}", pool.quality(id).code());
            }
        }
        self.line.push('\n');
        let result = out.write_all(self.line.as_bytes()).and_then(|_| out.flush());
        match result {
            Ok(()) => {
                self.rows += 1;
                self.bytes += self.line.len() as u64;
            }
            Err(e) => {
                tracing::error!(
                    "historian {}: write failed after {} rows, recording stops: {e}",
                    self.path.display(),
                    self.rows
                );
                self.out = None;
            }
        }
    }
}

/// Quote a header field if it holds a comma or a quote.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

/// A historian file read back: its header and its rows as numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    /// Read the file at `path` (see [`Table::parse`]).
    pub fn read(path: &Path) -> Result<Table, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Table::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parse the historian's format: a header line (fields quoted as [`csv_field`] writes them),
    /// then one line of numbers per row, as many as the header has fields.
    pub fn parse(text: &str) -> Result<Table, String> {
        let mut lines = text.lines();
        let header = split_header(lines.next().ok_or("empty file: no header")?)?;
        let rows = lines
            .enumerate()
            .map(|(i, line)| {
                let row: Vec<f64> = line
                    .split(',')
                    .map(|f| f.parse::<f64>().map_err(|_| format!("line {}: not a number: {f:?}", i + 2)))
                    .collect::<Result<_, _>>()?;
                if row.len() != header.len() {
                    return Err(format!("line {}: {} fields, the header has {}", i + 2, row.len(), header.len()));
                }
                Ok(row)
            })
            .collect::<Result<_, String>>()?;
        Ok(Table { header, rows })
    }

    /// The table in the historian's format, which [`Table::parse`] reads back exactly (numbers
    /// in Rust's shortest round-trip form).
    pub fn to_csv(&self) -> String {
        let mut out = self.header.iter().map(|h| csv_field(h)).collect::<Vec<_>>().join(",");
        out.push('\n');
        for row in &self.rows {
            out += &row.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
            out.push('\n');
        }
        out
    }

    /// The values of column `name`, one per row.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.header.iter().position(|h| h == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }
}

/// Header fields: plain, or quoted with `""` for a quote inside.
fn split_header(line: &str) -> Result<Vec<String>, String> {
    let mut fields = Vec::new();
    let mut chars = line.chars().peekable();
    loop {
        let mut field = String::new();
        if chars.peek() == Some(&'"') {
            chars.next();
            loop {
                match chars.next() {
                    Some('"') if chars.peek() == Some(&'"') => {
                        chars.next();
                        field.push('"');
                    }
                    Some('"') => break,
                    Some(c) => field.push(c),
                    None => return Err("header: a quoted field is not closed".into()),
                }
            }
        }
        while let Some(&c) = chars.peek() {
            if c == ',' {
                break;
            }
            field.push(c);
            chars.next();
        }
        fields.push(field);
        if chars.next().is_none() {
            return Ok(fields);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pool::Variable;

    fn pool_of(name: &str) -> Pool {
        let mut pool = Pool::default();
        let var = Variable {
            name: name.into(),
            shape: multicon_sdk::Shape::scalar(),
            unit: String::new(),
            description: String::new(),
            writer: Writer::Declared,
        };
        pool.add(var, &[0.0]).unwrap();
        pool
    }

    #[test]
    fn a_resumed_historian_cuts_its_file_at_the_snapshot_and_refuses_a_changed_one() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.csv");
        let mut pool = pool_of("y");
        let mut h = Historian::create(&path, 0, vec![0], &pool).unwrap();
        for k in 0..3 {
            pool.set(0, &[k as f64]);
            h.record(k as f64, &pool);
        }
        let place = (h.rows, h.bytes);
        pool.set(0, &[9.0]);
        h.record(3.0, &pool);
        drop(h);
        // What the interrupted run wrote after the snapshot goes; the rows continue.
        let mut h = Historian::resume(&path, 0, vec![0], &pool, place).unwrap();
        h.record(3.0, &pool);
        drop(h);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "t,y\n0.0,0.0\n1.0,1.0\n2.0,2.0\n3.0,9.0\n");
        // Cut short, or in the middle of a row, or another run's file: refused.
        std::fs::write(&path, "t,y\n0.0,0.0\n").unwrap();
        let e = Historian::resume(&path, 0, vec![0], &pool, place).err().unwrap();
        assert!(e.contains("changed since"), "{e}");
        std::fs::write(&path, "t,y\n0.0,0.0\n1.0,1.0\n2.0,2.0,5\n").unwrap();
        let e = Historian::resume(&path, 0, vec![0], &pool, (place.0, place.1 + 1)).err().unwrap();
        assert!(e.contains("not a row's end"), "{e}");
        std::fs::write(&path, "t,u\n0.0,0.0\n1.0,1.0\n2.0,2.0\n").unwrap();
        let e = Historian::resume(&path, 0, vec![0], &pool_of("y"), place).err().unwrap();
        assert!(e.contains("another run"), "{e}");
    }

    #[test]
    fn a_table_reads_back_what_the_historian_writes() {
        let names = ["t", "y", "odd,name", "say \"hi\""];
        let header: Vec<String> = names.iter().map(|n| csv_field(n)).collect();
        let text = format!("{}\n0.0,1.5,-2,3e-3\n8.0,0.1,0.2,0.30000000000000004\n", header.join(","));
        let table = Table::parse(&text).unwrap();
        assert_eq!(table.header, names);
        assert_eq!(table.column("say \"hi\"").unwrap(), [3e-3, 0.30000000000000004]);
        assert_eq!(table.column("missing"), None);
        assert!(Table::parse("t,y\n0,1,2\n").unwrap_err().contains("line 2: 3 fields, the header has 2"));
        assert!(Table::parse("t,y\n0,x\n").unwrap_err().contains("not a number: \"x\""));
    }
}
