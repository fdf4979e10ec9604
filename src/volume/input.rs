//! Bounded input for the readers: only regular files are opened (a FIFO, a device or a
//! directory would hang or never end), a declared size is checked against the host-memory limit
//! before anything is allocated, and quoted input is capped so that a giant line never reaches
//! the terminal whole. Pure CPU.

use super::ScalarType;
use crate::units::format_bytes;
use std::fs::File;
use std::io::Read;
use std::path::Path;

/// Limits on what a reader may take from the host.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HostLimits {
    /// The most bytes a volume may occupy while it is read (its file's bytes and its decoded
    /// voxels together).
    pub max_bytes: u64,
}

impl Default for HostLimits {
    /// 75 % of the memory this process may use: the machine's, or less where an address-space
    /// limit (`ulimit -v`) or the cgroup (a container's memory limit) allows less; 8 GiB where
    /// none can be read.
    fn default() -> Self {
        let allowed = [total_memory(), address_space_limit(), cgroup_limit()]
            .into_iter()
            .flatten()
            .min();
        HostLimits {
            max_bytes: allowed.map_or(8 << 30, |bytes| bytes / 4 * 3),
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

/// The soft address-space limit (RLIMIT_AS) from /proc/self/limits, where one is set.
fn address_space_limit() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = text.lines().find(|l| l.starts_with("Max address space"))?;
    line.split_whitespace().nth(3)?.parse().ok()
}

/// The cgroup v2 memory limit (memory.max) of this process's cgroup, where one is set.
fn cgroup_limit() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let path = text.lines().find_map(|l| l.strip_prefix("0::"))?;
    let max = format!("/sys/fs/cgroup{}/memory.max", path.trim_end_matches('/'));
    std::fs::read_to_string(max).ok()?.trim().parse().ok()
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

pub use crate::untrusted::{quote, quote_bytes, QUOTE_LIMIT};

/// Why `read_growing` stopped.
#[derive(Debug)]
pub enum Grown {
    /// The stream failed (corrupt or truncated compressed data, an I/O error).
    Stream(std::io::Error),
    /// The host would not give the buffer the bytes that had arrived.
    Memory(usize),
}

impl std::fmt::Display for Grown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Grown::Stream(e) => write!(f, "{e}"),
            Grown::Memory(bytes) => write!(
                f,
                "the host refused the {} the decoded data had reached (memory exhausted)",
                format_bytes(*bytes as u64)
            ),
        }
    }
}

/// At most `expected + 1` bytes of `stream` (a decoder), in a buffer that grows only as bytes
/// arrive: a file that declares more than it holds ends before it costs the memory it declared,
/// and an allocation the host refuses is an error, never an abort. The caller compares the
/// length with `expected` (one byte more says the stream holds more than declared).
pub fn read_growing(stream: impl Read, expected: usize) -> Result<Vec<u8>, Grown> {
    let mut limited = stream.take(expected as u64 + 1);
    let mut out: Vec<u8> = Vec::new();
    let mut chunk = vec![0u8; 64 << 10];
    loop {
        let n = match limited.read(&mut chunk) {
            Ok(0) => return Ok(out),
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(Grown::Stream(e)),
        };
        // Amortised doubling, but never past what has arrived.
        out.try_reserve(n)
            .map_err(|_| Grown::Memory(out.len() + n))?;
        out.extend_from_slice(&chunk[..n]);
    }
}

/// A vector of `count` elements, reserved whole where the host allows it: the error says how
/// much was asked for instead of aborting the process.
pub fn try_vec_with_capacity<T>(count: usize) -> Result<Vec<T>, String> {
    let mut v = Vec::new();
    v.try_reserve_exact(count).map_err(|_| {
        format!(
            "the host refused the {} the voxels need (memory exhausted; --max-host-memory sets the limit volslice checks)",
            format_bytes((count as u64).saturating_mul(std::mem::size_of::<T>() as u64))
        )
    })?;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_growing_read_stops_at_what_arrives() {
        let data = vec![7u8; 100_000];
        assert_eq!(read_growing(&data[..], 1 << 40).unwrap().len(), 100_000);
        assert_eq!(read_growing(&data[..], 10).unwrap().len(), 11);
        let refused = try_vec_with_capacity::<u64>(usize::MAX / 2).unwrap_err();
        assert!(refused.contains("memory exhausted"), "{refused}");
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
