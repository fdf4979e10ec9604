//! Outputs written whole or not at all: every PNG, JSON, CSV and plot goes to a temporary file
//! beside its target, is flushed and synced, and is renamed over the target only once complete,
//! so a full disk, a failing device or an interrupted run never leaves a truncated file, and
//! every write error is reported. Pure CPU.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The name of standard output as a target (`-o -`).
pub const STDOUT: &str = "-";

/// Whether `path` names standard output.
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == STDOUT
}

/// Checks, before any work, that `path` can receive a PNG: a `.png` name, not a directory or a
/// special file, in a folder that exists; or `-`, standard output, when it is not a terminal.
pub fn check_png_target(path: &Path) -> Result<(), OutputError> {
    if is_stdout(path) {
        return check_target(path);
    }
    let is_png = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !is_png {
        return Err(failure(
            path,
            "volslice writes PNG images: name the file *.png",
        ));
    }
    check_target(path)
}

/// Checks that `path` may be written: an existing target must be a regular file (writing over a
/// device or a directory is refused), and its folder must exist.
pub fn check_target(path: &Path) -> Result<(), OutputError> {
    if is_stdout(path) {
        use std::io::IsTerminal;
        return match std::io::stdout().is_terminal() {
            true => Err(failure(
                path,
                "standard output is a terminal: redirect it to a file or a pipe",
            )),
            false => Ok(()),
        };
    }
    if let Ok(meta) = std::fs::metadata(path) {
        if meta.is_dir() {
            return Err(failure(path, "is a directory: name a file"));
        }
        if !meta.is_file() {
            return Err(failure(path, "is not a regular file (a device or a FIFO?)"));
        }
    }
    let folder = folder_of(path);
    if !folder.is_dir() {
        return Err(failure(
            path,
            &format!("its folder {} does not exist", folder.display()),
        ));
    }
    Ok(())
}

/// Writes `image` as a PNG to `path`, atomically.
pub fn write_png(image: &image::RgbImage, path: &Path) -> Result<(), OutputError> {
    check_png_target(path)?;
    let mut bytes = Vec::new();
    image
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|e| failure(path, &e.to_string()))?;
    write_bytes(path, &bytes)
}

/// Writes `text` to `path`, atomically.
pub fn write_text(path: &Path, text: &str) -> Result<(), OutputError> {
    write_bytes(path, text.as_bytes())
}

/// Writes `bytes` to a temporary file beside `path`, syncs it and renames it over `path`; on any
/// error the temporary file is removed and the target is left as it was.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    check_target(path)?;
    if is_stdout(path) {
        let mut out = std::io::stdout().lock();
        return out
            .write_all(bytes)
            .and_then(|_| out.flush())
            .map_err(|e| failure(path, &e.to_string()));
    }
    let temporary = temporary_beside(path);
    let written = (|| -> std::io::Result<()> {
        let mut file = std::fs::File::create(&temporary)?;
        file.write_all(bytes)?;
        file.flush()?;
        file.sync_all()?;
        std::fs::rename(&temporary, path)
    })();
    written.map_err(|e| {
        let _ = std::fs::remove_file(&temporary);
        failure(path, &e.to_string())
    })
}

/// A file written in pieces (an animation, frame by frame) to a temporary file beside its
/// target, renamed over it by `commit`; dropped uncommitted (an error, a panic), it is removed
/// and the target is left as it was.
pub struct PartialFile {
    target: PathBuf,
    temporary: PathBuf,
    file: Option<std::io::BufWriter<std::fs::File>>,
}

impl PartialFile {
    pub fn create(target: &Path) -> Result<PartialFile, OutputError> {
        check_target(target)?;
        if is_stdout(target) {
            return Err(failure(target, "is written in pieces: name a file"));
        }
        let temporary = temporary_beside(target);
        let file =
            std::fs::File::create(&temporary).map_err(|e| failure(target, &e.to_string()))?;
        Ok(PartialFile {
            target: target.to_path_buf(),
            temporary,
            file: Some(std::io::BufWriter::new(file)),
        })
    }

    pub fn writer(&mut self) -> &mut std::io::BufWriter<std::fs::File> {
        self.file
            .as_mut()
            .expect("a partial file is open until committed")
    }

    /// Flushes, syncs and renames the file over its target.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let file = self.file.take().expect("committed once");
        let done = (|| -> std::io::Result<()> {
            let file = file.into_inner().map_err(|e| e.into_error())?;
            file.sync_all()?;
            std::fs::rename(&self.temporary, &self.target)
        })();
        done.map_err(|e| failure(&self.target, &e.to_string()))
    }
}

impl Drop for PartialFile {
    fn drop(&mut self) {
        // Committed, the temporary file is the target now; otherwise it goes.
        if self.file.take().is_some() {
            let _ = std::fs::remove_file(&self.temporary);
        }
    }
}

fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn temporary_beside(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    folder_of(path).join(format!(".{name}.{}.partial", std::process::id()))
}

fn failure(path: &Path, reason: &str) -> OutputError {
    OutputError {
        path: path.display().to_string(),
        reason: reason.to_string(),
    }
}

/// A file that cannot be written: its path and why.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct OutputError {
    pub path: String,
    pub reason: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_are_whole_or_absent() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("a.json");
        write_text(&target, "{\"ok\": 1}").unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "{\"ok\": 1}");
        // No partial file is left beside it.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        let e = write_png(&image::RgbImage::new(2, 2), &dir.path().join("a.jpg")).unwrap_err();
        assert!(e.to_string().contains("*.png"), "{e}");
        let e = write_text(dir.path(), "x").unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        let e = write_text(Path::new("/dev/full"), "x").unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let e = write_text(&dir.path().join("missing/a.csv"), "x").unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
    }
}
