//! Append-only line files, plain or compressed (`run.compress_memory`).
//!
//! A plain file gets each line whole, flushed at once. A compressed file
//! (`memory.jsonl.zst`) is a sequence of complete zstd frames, which any zstd
//! decoder (`zstdcat`) reads as the concatenation of their lines: lines are
//! buffered and written as one frame when the writer says so (the end of a
//! rollout, each LLM step, each commit point) or when the buffer reaches
//! [`FRAME_BYTES`]. Either way the file's length at a commit point is a
//! boundary between whole lines or whole frames, so `--resume` can cut the
//! file back to it; a kill loses at most the lines not yet framed.

use std::fs::{File, OpenOptions};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use super::artifacts::{ArtifactError, io};
use super::failpoint;

/// Uncompressed bytes that make a frame at the latest (about one rollout of
/// the shipped tasks).
pub const FRAME_BYTES: usize = 1 << 20;

/// zstd's level: 3 (its default) compresses a rollout's lines 4-5x in about
/// a millisecond.
const LEVEL: i32 = 3;

/// How a line file is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    Plain,
    Zstd,
}

impl Form {
    /// The file name of `stem` (`memory.jsonl`) in this form.
    pub fn file_name(self, stem: &str) -> String {
        match self {
            Form::Plain => stem.to_owned(),
            Form::Zstd => format!("{stem}.zst"),
        }
    }

    /// The form of `stem` in `dir`: compressed when only the `.zst` exists.
    pub fn found(dir: &Path, stem: &str) -> Form {
        let zst = dir.join(Form::Zstd.file_name(stem));
        if zst.is_file() && !dir.join(stem).is_file() {
            Form::Zstd
        } else {
            Form::Plain
        }
    }
}

/// An append-only line file: each line (plain) or frame (zstd) is written
/// whole and flushed, and a write that fails (a full disk) is cut back off.
pub struct LineFile {
    file: File,
    path: PathBuf,
    /// The bytes of whole lines or frames in the file.
    len: u64,
    /// zstd: the lines not yet written as a frame.
    pending: Option<Vec<u8>>,
}

impl LineFile {
    pub fn open(path: PathBuf, form: Form) -> Result<LineFile, ArtifactError> {
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(io("open", &path))?;
        let len = file.metadata().map_err(io("read", &path))?.len();
        let pending = (form == Form::Zstd).then(Vec::new);
        Ok(LineFile {
            file,
            path,
            len,
            pending,
        })
    }

    /// The bytes on disk that hold whole lines or frames.
    pub fn bytes(&self) -> u64 {
        self.len
    }

    pub fn append(&mut self, line: &str) -> Result<(), ArtifactError> {
        debug_assert!(!line.contains('\n'));
        match &mut self.pending {
            None => {
                let mut buf = String::with_capacity(line.len() + 1);
                buf.push_str(line);
                buf.push('\n');
                self.write(buf.as_bytes())
            }
            Some(pending) => {
                pending.extend_from_slice(line.as_bytes());
                pending.push(b'\n');
                if pending.len() >= FRAME_BYTES {
                    self.flush()?;
                }
                Ok(())
            }
        }
    }

    /// Writes the buffered lines as one frame (nothing for a plain file).
    pub fn flush(&mut self) -> Result<(), ArtifactError> {
        let Some(pending) = self.pending.as_mut().filter(|p| !p.is_empty()) else {
            return Ok(());
        };
        let frame = zstd::bulk::compress(pending, LEVEL).map_err(io("compress", &self.path))?;
        pending.clear();
        self.write(&frame)
    }

    fn write(&mut self, bytes: &[u8]) -> Result<(), ArtifactError> {
        match failpoint::write_all(&mut self.file, bytes).and_then(|()| self.file.flush()) {
            Ok(()) => {
                self.len += bytes.len() as u64;
                Ok(())
            }
            Err(e) => {
                // Best effort: a device that takes no bytes takes no cut either.
                let _ = self.file.set_len(self.len);
                Err(io("append to", &self.path)(e))
            }
        }
    }
}

impl Drop for LineFile {
    /// The last lines of a run that ends (or fails) without a commit.
    fn drop(&mut self) {
        if let Err(e) = self.flush() {
            tracing::warn!("{e}");
        }
    }
}

/// The bytes of a line file in either form. A compressed file whose last
/// frame a kill cut short reads as the frames before it (and whatever of
/// the torn frame decodes), as a plain file's torn last line is only part
/// of a line.
pub fn read_all(path: &Path, form: Form) -> io::Result<Vec<u8>> {
    let file = File::open(path)?;
    let mut out = Vec::new();
    match form {
        Form::Plain => {
            let mut file = file;
            file.read_to_end(&mut out)?;
        }
        Form::Zstd => {
            let mut decoder = zstd::stream::read::Decoder::new(file)?;
            match decoder.read_to_end(&mut out) {
                Ok(_) => {}
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::UnexpectedEof | io::ErrorKind::Other
                    ) =>
                {
                    tracing::warn!(
                        "{}: it ends in a damaged or cut-short frame ({e}); read what decodes before it",
                        path.display()
                    );
                }
                Err(e) => return Err(e),
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(n: usize) -> Vec<String> {
        (0..n)
            .map(|i| format!("{{\"t\":{i},\"x\":[{},{}]}}", i as f64 * 0.1, -(i as f64)))
            .collect()
    }

    #[test]
    fn both_forms_read_back_the_same_lines() {
        let dir = tempfile::tempdir().unwrap();
        let mut texts = Vec::new();
        for form in [Form::Plain, Form::Zstd] {
            let path = dir.path().join(form.file_name("m.jsonl"));
            let mut file = LineFile::open(path.clone(), form).unwrap();
            for (i, line) in lines(500).iter().enumerate() {
                file.append(line).unwrap();
                if i % 97 == 0 {
                    file.flush().unwrap();
                }
            }
            drop(file);
            texts.push(read_all(&path, form).unwrap());
        }
        assert_eq!(texts[0], texts[1]);
        assert_eq!(texts[0], (lines(500).join("\n") + "\n").into_bytes());
        assert_eq!(Form::found(dir.path(), "m.jsonl"), Form::Plain);
    }

    #[test]
    fn a_compressed_file_holds_only_whole_frames_at_its_length() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.jsonl.zst");
        let mut file = LineFile::open(path.clone(), Form::Zstd).unwrap();
        for line in &lines(100) {
            file.append(line).unwrap();
        }
        assert_eq!(file.bytes(), 0, "nothing is written before a flush");
        file.flush().unwrap();
        let first = file.bytes();
        assert_eq!(first, std::fs::metadata(&path).unwrap().len());
        for line in &lines(50) {
            file.append(line).unwrap();
        }
        file.flush().unwrap();
        drop(file);
        assert_eq!(Form::found(dir.path(), "m.jsonl"), Form::Zstd);
        // Cut back to the first frame (what --resume does): its lines only.
        OpenOptions::new()
            .write(true)
            .open(&path)
            .unwrap()
            .set_len(first)
            .unwrap();
        let text = read_all(&path, Form::Zstd).unwrap();
        assert_eq!(text, (lines(100).join("\n") + "\n").into_bytes());
        // A torn second frame: the first frame's lines still read.
        let mut file = LineFile::open(path.clone(), Form::Zstd).unwrap();
        for line in &lines(50) {
            file.append(line).unwrap();
        }
        file.flush().unwrap();
        let whole = file.bytes();
        drop(file);
        OpenOptions::new()
            .write(true)
            .open(&path)
            .unwrap()
            .set_len(whole - 7)
            .unwrap();
        let torn = read_all(&path, Form::Zstd).unwrap();
        assert!(torn.starts_with(&text), "{} bytes", torn.len());
        // Compressed is smaller: these lines repeat their keys.
        assert!(first < (lines(100).join("\n").len() / 2) as u64);
    }
}
