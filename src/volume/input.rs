//! Bounded input for the readers: only regular files are opened (a FIFO, a device or a
//! directory would hang or never end), a declared size is checked against the host-memory limit
//! before anything is allocated, and quoted input is capped so that a giant line never reaches
//! the terminal whole. Pure CPU.

use super::ScalarType;
use crate::units::format_bytes;
use std::fs::File;
use std::path::Path;

/// Limits on what a reader may take from the host.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HostLimits {
    /// The most bytes a volume may occupy while it is read (its file's bytes and its decoded
    /// voxels together).
    pub max_bytes: u64,
}

impl Default for HostLimits {
    /// 75 % of the machine's memory (8 GiB where it cannot be read).
    fn default() -> Self {
        HostLimits {
            max_bytes: total_memory().map_or(8 << 30, |total| total / 4 * 3),
        }
    }
}

/// MemTotal from /proc/meminfo, in bytes.
fn total_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

impl HostLimits {
    /// Checks that `count` voxels of `ty`, read and then decoded, fit the limit.
    pub fn check(&self, count: usize, ty: ScalarType) -> Result<(), String> {
        let read = count as u128 * ty.size() as u128;
        let decoded = count as u128 * ty.decoded_size() as u128;
        let needed = read + decoded;
        if needed > self.max_bytes as u128 {
            let needed = u64::try_from(needed).unwrap_or(u64::MAX);
            return Err(format!(
                "declares {} of {ty} voxels, which need {} of host memory to read and decode, over the host-memory limit {} (--max-host-memory)",
                format_bytes(u64::try_from(read).unwrap_or(u64::MAX)),
                format_bytes(needed),
                format_bytes(self.max_bytes)
            ));
        }
        Ok(())
    }
}

/// Opens `path` if it is a regular file (symbolic links followed), with its length; anything
/// else is refused by name before it is read.
pub fn open_regular(path: &Path) -> Result<(File, u64), String> {
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err(format!("is {}, not a regular file", kind_of(&meta)));
    }
    let file = File::open(path).map_err(|e| e.to_string())?;
    Ok((file, meta.len()))
}

fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a file"
    }
}

/// The most characters of input an error quotes.
pub const QUOTE_LIMIT: usize = 200;

/// `text` as an error quotes it: at most `QUOTE_LIMIT` characters, with how many were left out.
pub fn quote(text: &str) -> String {
    let count = text.chars().count();
    if count <= QUOTE_LIMIT {
        return text.to_string();
    }
    let head: String = text.chars().take(QUOTE_LIMIT).collect();
    format!("{head}… ({} more characters)", count - QUOTE_LIMIT)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotes_are_capped() {
        assert_eq!(quote("short"), "short");
        let long = "x".repeat(10_000);
        let q = quote(&long);
        assert!(
            q.len() < 300 && q.ends_with("(9800 more characters)"),
            "{q}"
        );
    }

    #[test]
    fn the_limit_counts_the_read_and_the_decoded_bytes() {
        let limits = HostLimits { max_bytes: 1000 };
        assert!(
            limits.check(100, ScalarType::F64).is_err(),
            "800 read + 400 decoded"
        );
        assert!(limits.check(100, ScalarType::U16).is_ok(), "200 + 200");
        assert!(
            limits.check(250, ScalarType::U16).is_ok(),
            "exactly the limit"
        );
        assert!(
            limits.check(251, ScalarType::U16).is_err(),
            "one voxel over"
        );
        let e = limits.check(usize::MAX, ScalarType::F32).unwrap_err();
        assert!(e.contains("over the host-memory limit"), "{e}");
    }

    #[test]
    fn only_regular_files_open() {
        assert!(open_regular(Path::new("/dev/zero"))
            .unwrap_err()
            .contains("a character device"));
        assert!(open_regular(Path::new("/tmp"))
            .unwrap_err()
            .contains("a directory"));
    }
}
