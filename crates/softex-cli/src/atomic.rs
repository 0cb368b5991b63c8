//! Atomic file output: write to a temporary file beside the destination, then rename it over.
//!
//! [`AtomicFile::create`] makes `.NAME.XXXXXX.tmp` in the destination's directory (so the final
//! rename stays on one file system), [`AtomicFile::commit`] flushes it to disk (`fsync`), renames
//! it to the destination and syncs the directory. Until then the destination is untouched: an
//! old file of that name stays as it was, and no partial output ever appears under its name.
//!
//! The temporary file is removed when the [`AtomicFile`] is dropped without a commit (any error
//! path, a cancelled animation), and by [`abandon_pending`], which a front end's interrupt
//! handler calls (the `softex` binary's, on SIGINT, SIGTERM and SIGHUP): it deletes every
//! pending temporary file and holds the lock that a commit takes, so an interrupt either
//! removes the temporary file before the rename or finds the rename done and the output
//! complete. This module installs no handler itself: a host such as Python has its own.
//! (SIGKILL cannot be caught: a killed process may leave a `*.tmp` file, never a partial output.)
//!
//! A child process that writes a temporary file itself (ffmpeg, for `softex animate`) is
//! registered with [`register_child`]: [`abandon_pending`] kills it first, so it cannot create
//! or finish the file after the file is removed.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus};
use std::sync::{Mutex, MutexGuard};

use crate::error::CliError;

/// Temporary files not yet committed or removed: [`abandon_pending`] deletes these.
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Child processes writing pending temporary files; killed by [`abandon_pending`].
static CHILDREN: Mutex<Vec<u32>> = Mutex::new(Vec::new());

fn pending() -> MutexGuard<'static, Vec<PathBuf>> {
    // A panic while holding the lock leaves the list itself consistent.
    PENDING.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Proof that every pending output was abandoned: while it lives, no [`AtomicFile::commit`] can
/// move a file into place (an interrupt handler keeps it until the process exits).
#[must_use = "dropping it lets commits go on"]
pub struct Abandoned {
    _lock: MutexGuard<'static, Vec<PathBuf>>,
}

/// Kill the registered children, then delete every pending temporary file; hold the returned
/// guard to keep any commit from renaming a file into place afterwards.
///
/// For interrupt handlers: `let _held = abandon_pending();`, say so, exit.
pub fn abandon_pending() -> Abandoned {
    let files = pending();
    kill_children();
    for f in files.iter() {
        let _ = std::fs::remove_file(f);
    }
    Abandoned { _lock: files }
}

/// Kill (and reap) the registered children, so none writes a file after this returns.
fn kill_children() {
    let children = CHILDREN.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    for &pid in children.iter() {
        #[cfg(unix)]
        // SAFETY: plain system calls on a child of this process. It has not been reaped (so the
        // pid cannot have been reused): `wait_child` unregisters it before reaping it.
        unsafe {
            if let Ok(pid) = libc::pid_t::try_from(pid) {
                libc::kill(pid, libc::SIGKILL);
                libc::waitpid(pid, std::ptr::null_mut(), 0);
            }
        }
        #[cfg(not(unix))]
        let _ = pid;
    }
}

/// Have the interrupt handler kill `child` (which writes a pending temporary file) before it
/// removes the temporary files. Wait for it with [`wait_child`] only.
pub fn register_child(child: &Child) {
    CHILDREN.lock().unwrap_or_else(std::sync::PoisonError::into_inner).push(child.id());
}

/// Wait for a child registered with [`register_child`] to exit, unregister it, then reap it.
///
/// Waiting without reaping first keeps its pid from being reused while the interrupt handler
/// may still kill it.
pub fn wait_child(child: &mut Child) -> io::Result<ExitStatus> {
    #[cfg(unix)]
    // SAFETY: `waitid` fills the zeroed `siginfo_t` it is given; WNOWAIT leaves the child
    // waitable, so `Child::wait` below still gets its status.
    unsafe {
        let mut info: libc::siginfo_t = std::mem::zeroed();
        while libc::waitid(libc::P_PID, child.id(), &mut info, libc::WEXITED | libc::WNOWAIT) == -1
            && io::Error::last_os_error().kind() == io::ErrorKind::Interrupted
        {}
    }
    let pid = child.id();
    CHILDREN.lock().unwrap_or_else(std::sync::PoisonError::into_inner).retain(|&p| p != pid);
    child.wait()
}

/// Check that `dest` can be an output file: its directory exists and it is not a directory.
pub fn check_destination(dest: &Path) -> Result<(), CliError> {
    let name = dest.display();
    let dir = parent_dir(dest);
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(CliError::new(name, format!("`{}` is not a directory", dir.display()))),
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(CliError::new(
                name,
                format!("the directory `{}` does not exist (create it first)", dir.display()),
            ))
        }
        Err(e) => {
            return Err(CliError::new(name, format!("cannot use the directory `{}`: {e}", dir.display())))
        }
    }
    if dest.is_dir() {
        return Err(CliError::new(name, "is a directory, expected an output file name"));
    }
    Ok(())
}

/// The directory a path's file lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// An output file being written; the destination only appears, complete, on [`commit`].
///
/// [`commit`]: AtomicFile::commit
pub struct AtomicFile {
    temp: Option<tempfile::NamedTempFile>,
    dest: PathBuf,
}

impl AtomicFile {
    /// Create the temporary file for `dest` (checking `dest` with [`check_destination`] first).
    pub fn create(dest: &Path) -> Result<AtomicFile, CliError> {
        check_destination(dest)?;
        let dir = parent_dir(dest);
        let stem = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let prefix = format!(".{stem}.");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(".tmp");
        #[cfg(unix)]
        {
            // Like any new file: 0666 less the umask (tempfile's own default is 0600).
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        // Register under the lock so an interrupt in between cannot miss the new file.
        let mut list = pending();
        let temp = builder.tempfile_in(dir).map_err(|e| {
            CliError::new(dest.display(), format!("cannot create a file in `{}`: {e}", dir.display()))
        })?;
        list.push(temp.path().to_path_buf());
        drop(list);
        Ok(AtomicFile { temp: Some(temp), dest: dest.to_path_buf() })
    }

    /// The temporary file, to write the content to.
    pub fn file(&mut self) -> &mut File {
        self.temp.as_mut().expect("not committed yet").as_file_mut()
    }

    /// The temporary file's path (for a child process to write, and for tests).
    pub fn temp_path(&self) -> &Path {
        self.temp.as_ref().expect("not committed yet").path()
    }

    /// The destination.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Flush the content to disk and rename it to the destination.
    pub fn commit(mut self) -> Result<(), CliError> {
        let temp = self.temp.take().expect("not committed yet");
        let dest = self.dest.display().to_string();
        temp.as_file().sync_all().map_err(|e| CliError::new(&dest, format!("cannot write the file: {e}")))?;
        let temp_path = temp.path().to_path_buf();
        let mut list = pending();
        let result = temp.persist(&self.dest);
        list.retain(|p| p != &temp_path);
        drop(list);
        // On failure the returned NamedTempFile is dropped here, which removes the file.
        result.map_err(|e| {
            CliError::new(&dest, format!("cannot rename the finished file into place: {}", e.error))
        })?;
        // Make the rename itself durable; not every file system can sync a directory.
        if let Ok(d) = File::open(parent_dir(&self.dest)) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if let Some(temp) = self.temp.take() {
            let path = temp.path().to_path_buf();
            let mut list = pending();
            drop(temp); // removes the file
            list.retain(|p| p != &path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn commit_replaces_the_destination() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("out.ply");
        std::fs::write(&dest, "old").unwrap();
        let mut f = AtomicFile::create(&dest).unwrap();
        let temp = f.temp_path().to_path_buf();
        assert!(temp.file_name().unwrap().to_string_lossy().starts_with(".out.ply."));
        assert!(temp.extension().unwrap() == "tmp");
        assert!(pending().contains(&temp));
        f.file().write_all(b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&dest).unwrap(), "old", "untouched until the commit");
        f.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&dest).unwrap(), "new");
        assert_eq!(entries(dir.path()), ["out.ply"]);
        assert!(!pending().contains(&temp));
    }

    #[test]
    fn dropping_removes_the_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("out.glb");
        let mut f = AtomicFile::create(&dest).unwrap();
        let temp = f.temp_path().to_path_buf();
        f.file().write_all(b"partial").unwrap();
        assert_eq!(entries(dir.path()).len(), 1);
        drop(f);
        assert!(entries(dir.path()).is_empty());
        assert!(!pending().contains(&temp));
    }

    #[test]
    fn destination_checks() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("no/such/dir/out.ply");
        let e = AtomicFile::create(&missing).err().unwrap().to_string();
        assert!(e.contains("does not exist"), "{e}");
        let e = check_destination(dir.path()).unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
        let file = dir.path().join("f");
        std::fs::write(&file, "").unwrap();
        let e = check_destination(&file.join("out.ply")).unwrap_err().to_string();
        assert!(e.contains("is not a directory"), "{e}");
        check_destination(Path::new("bare-name.ply")).unwrap();
    }
}
