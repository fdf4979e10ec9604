//! Where `convert` writes a store before it is whole: a hidden sibling of the target
//! (`.NAME.volslice-partial`) holding a locked marker file while it is written, renamed onto the
//! target only when complete. An error, Ctrl-C or a kill therefore never leaves a partial store at
//! the target, and the marker's lock (released by the system when its process dies, however it
//! dies) tells a convert still running from one that was killed. Pure std.

use std::fs::{self, File, OpenOptions, TryLockError};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

pub use crate::volume::ome_zarr::{is_partial, CONVERT_MARKER as MARKER, PARTIAL_SUFFIX};

/// What an old store is moved to while `--force` puts the new one in its place.
const REPLACED_SUFFIX: &str = ".volslice-replaced";

/// A store being written: `dir` until `commit` renames it onto the target. Dropped without
/// `commit` (an error, an interruption), it removes what it wrote.
#[derive(Debug)]
pub struct Staged {
    target: PathBuf,
    dir: PathBuf,
    marker: Option<File>,
    replace: bool,
}

/// The staging folder for `target`: `.NAME.volslice-partial` beside it.
pub fn partial_path(target: &Path) -> Option<PathBuf> {
    sibling(target, PARTIAL_SUFFIX)
}

fn sibling(target: &Path, suffix: &str) -> Option<PathBuf> {
    let name = target.file_name()?.to_string_lossy();
    Some(target.with_file_name(format!(".{name}{suffix}")))
}

/// For a target that is not there: where an interrupted convert left its staging folder, and
/// what to do about it; `None` where there is none.
pub fn interrupted_hint(target: &Path) -> Option<String> {
    let partial = partial_path(target)?;
    partial.is_dir().then(|| {
        format!(
            "an interrupted `volslice convert` left a partial store at {}: convert again to \
             finish it (the partial store is replaced), or remove it (rm -r {})",
            partial.display(),
            partial.display()
        )
    })
}

/// Whether `dir` looks like a Zarr store (v3 or v2): the only thing `--force` replaces.
fn is_zarr_store(dir: &Path) -> bool {
    dir.is_dir()
        && ["zarr.json", ".zgroup", ".zattrs"]
            .iter()
            .any(|f| dir.join(f).is_file())
}

impl Staged {
    /// Starts writing a store for `target`. Refuses a target that exists, unless `replace` and it
    /// is a Zarr store; refuses while another convert is writing the same target; removes the
    /// staging folder of a convert that was killed, saying so through `warn`.
    pub fn begin(
        target: &Path,
        replace: bool,
        warn: &mut dyn FnMut(String),
    ) -> Result<Staged, String> {
        let dir = partial_path(target).ok_or("not a folder's name")?;
        if target.exists() || target.is_symlink() {
            if !replace {
                return Err("exists: give a new path, or --force to replace the store".into());
            }
            if !is_zarr_store(target) {
                return Err(
                    "exists and is not a Zarr store (no zarr.json, .zgroup or .zattrs): \
                     --force replaces only a store"
                        .into(),
                );
            }
        }
        if dir.exists() {
            clear_stale(&dir, warn)?;
        }
        if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent)
                .map_err(|e| format!("cannot make the folder {}: {e}", parent.display()))?;
        }
        fs::create_dir(&dir).map_err(|e| match e.kind() {
            std::io::ErrorKind::AlreadyExists => format!(
                "another `volslice convert` started writing {} just now",
                dir.display()
            ),
            _ => format!("cannot make {}: {e}", dir.display()),
        })?;
        let mut staged = Staged {
            target: target.to_path_buf(),
            dir,
            marker: None,
            replace,
        };
        staged.marker = Some(staged.lock_marker()?);
        Ok(staged)
    }

    /// Where the store is written until `commit`.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn lock_marker(&self) -> Result<File, String> {
        let path = self.dir.join(MARKER);
        let fail = |e: std::io::Error| format!("cannot write {}: {e}", path.display());
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(fail)?;
        file.lock().map_err(fail)?;
        writeln!(
            file,
            "pid {}\ntarget {}",
            std::process::id(),
            self.target.display()
        )
        .map_err(fail)?;
        Ok(file)
    }

    /// Puts the whole store at the target: the marker removed, the folder renamed (with
    /// `replace`, the old store moved aside first and removed after), and the statistics a
    /// reader computed for an earlier store there (`sidecar_path`) removed.
    pub fn commit(mut self) -> Result<(), String> {
        let marker = self.dir.join(MARKER);
        fs::remove_file(&marker).map_err(|e| format!("cannot remove {}: {e}", marker.display()))?;
        self.marker = None;
        let rename = |from: &Path, to: &Path| {
            fs::rename(from, to)
                .map_err(|e| format!("cannot rename {} to {}: {e}", from.display(), to.display()))
        };
        let old = match self.replace && (self.target.exists() || self.target.is_symlink()) {
            true => {
                let aside = sibling(&self.target, REPLACED_SUFFIX).ok_or("not a folder's name")?;
                if aside.exists() {
                    remove(&aside)?;
                }
                rename(&self.target, &aside)?;
                Some(aside)
            }
            false => None,
        };
        if let Err(e) = rename(&self.dir, &self.target) {
            if let Some(aside) = &old {
                // Put the old store back: the target is as it was before the convert.
                let _ = fs::rename(aside, &self.target);
            }
            return Err(e);
        }
        self.dir = PathBuf::new();
        if let Some(aside) = old {
            remove(&aside)?;
        }
        // Statistics computed for whatever was at the target before describe other voxels.
        let sidecar = sidecar_path(&self.target);
        if sidecar.is_dir() {
            remove(&sidecar)?;
        }
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        // Not committed (an error or an interruption): nothing of it stays. The marker is
        // closed first, since a folder with an open file cannot be removed everywhere.
        self.marker = None;
        if !self.dir.as_os_str().is_empty() {
            let _ = fs::remove_dir_all(&self.dir);
        }
    }
}

/// Removes the staging folder `dir` if the convert that made it is gone; refuses, naming its pid,
/// while that convert still holds the marker.
fn clear_stale(dir: &Path, warn: &mut dyn FnMut(String)) -> Result<(), String> {
    let marker = dir.join(MARKER);
    if let Ok(mut file) = File::open(&marker) {
        match file.try_lock() {
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                let pid = text
                    .lines()
                    .find_map(|l| l.strip_prefix("pid "))
                    .unwrap_or("unknown")
                    .to_string();
                return Err(format!(
                    "another `volslice convert` (pid {}) is writing this store in {}: wait for it \
                     to finish, or stop it",
                    crate::untrusted::quote(&pid),
                    dir.display()
                ));
            }
            Err(TryLockError::Error(e)) => {
                return Err(format!("cannot lock {}: {e}", marker.display()));
            }
            Ok(()) => {}
        }
    }
    remove(dir)?;
    warn(format!(
        "removed {}, a partial store left by an interrupted `volslice convert`",
        dir.display()
    ));
    Ok(())
}

fn remove(dir: &Path) -> Result<(), String> {
    fs::remove_dir_all(dir).map_err(|e| {
        format!(
            "cannot remove {} ({e}): remove it yourself (rm -r {})",
            dir.display(),
            dir.display()
        )
    })
}

/// Where the statistics computed for a local store without them are kept: `NAME.volslice`
/// beside it.
pub fn sidecar_path(store: &Path) -> PathBuf {
    let mut name = store.as_os_str().to_owned();
    name.push(".volslice");
    PathBuf::from(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("volslice-staging-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn an_uncommitted_store_leaves_nothing() {
        let root = scratch("drop");
        let target = root.join("a.ome.zarr");
        let staged = Staged::begin(&target, false, &mut |_| {}).unwrap();
        fs::write(staged.dir().join("zarr.json"), "{}").unwrap();
        assert!(is_partial(staged.dir()));
        drop(staged);
        assert_eq!(fs::read_dir(&root).unwrap().count(), 0);
    }

    #[test]
    fn a_commit_renames_and_drops_the_marker() {
        let root = scratch("commit");
        let target = root.join("a.ome.zarr");
        let staged = Staged::begin(&target, false, &mut |_| {}).unwrap();
        fs::write(staged.dir().join("zarr.json"), "{}").unwrap();
        staged.commit().unwrap();
        assert!(target.join("zarr.json").is_file());
        assert!(!target.join(MARKER).exists());
        assert!(!is_partial(&target));
        let names: Vec<_> = fs::read_dir(&root)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["a.ome.zarr"]);
        let e = Staged::begin(&target, false, &mut |_| {}).unwrap_err();
        assert!(e.contains("--force"), "{e}");
    }

    #[test]
    fn force_replaces_only_a_store() {
        let root = scratch("force");
        let target = root.join("a.ome.zarr");
        fs::create_dir(&target).unwrap();
        fs::write(target.join("notes.txt"), "mine").unwrap();
        let e = Staged::begin(&target, true, &mut |_| {}).unwrap_err();
        assert!(e.contains("not a Zarr store"), "{e}");
        fs::write(target.join("zarr.json"), "old").unwrap();
        let staged = Staged::begin(&target, true, &mut |_| {}).unwrap();
        fs::write(staged.dir().join("zarr.json"), "new").unwrap();
        staged.commit().unwrap();
        assert_eq!(fs::read_to_string(target.join("zarr.json")).unwrap(), "new");
        assert!(!target.join("notes.txt").exists());
        assert_eq!(fs::read_dir(&root).unwrap().count(), 1);
    }

    #[test]
    fn a_held_marker_refuses_and_a_released_one_is_cleared() {
        let root = scratch("stale");
        let target = root.join("a.ome.zarr");
        let first = Staged::begin(&target, false, &mut |_| {}).unwrap();
        let e = Staged::begin(&target, false, &mut |_| {}).unwrap_err();
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        // What a killed convert leaves: the folder and the marker, no lock.
        let dir = first.dir().to_path_buf();
        let mut first = first;
        first.marker = None;
        first.dir = PathBuf::new();
        assert!(interrupted_hint(&target).unwrap().contains("rm -r"));
        let mut warned = Vec::new();
        let second = Staged::begin(&target, false, &mut |w| warned.push(w)).unwrap();
        assert_eq!(second.dir(), dir);
        assert!(warned[0].contains("interrupted"), "{warned:?}");
    }
}
