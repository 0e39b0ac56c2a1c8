//! Output formats, and every output set written as a transaction.
//!
//! An output set (the files of `simulate`, `campaign`, `host run`, `identify run` under
//! `--out DIR`, or `tune`'s `--out GAINS.toml`) is written like this:
//!
//! 1. before any run starts, `--out` is checked: it must be absent, an empty directory or a
//!    complete earlier pneubench output (one with a `manifest.json`); a lock file beside it
//!    (`.NAME.lock`, an advisory `flock` that the kernel drops when the process dies, so it
//!    never goes stale) is taken, and a second writer to the same `--out` gets an error naming
//!    the holder instead of corrupting its files;
//! 2. every file is written under a unique temporary name beside the target
//!    (`.NAME.pneubench-PID-NONCE.partial`), never inside it;
//! 3. when everything is written, `manifest.json` is written last (each file's path, size and
//!    SHA-256, the command, the exit status, the start and end times), and the whole set is
//!    moved into place by renames: `DIR` holds either the old complete set or the new complete
//!    set, never a mixture, and a directory without `manifest.json` is never a pneubench
//!    result;
//! 4. on SIGINT or SIGTERM the process removes its temporary files, says on stderr what was
//!    kept (the previous output, untouched, or nothing), and exits with status 130. A signal
//!    during the final renames waits for them to finish.
//!
//! A single-file output (`tune --out GAINS.toml`) is written the same way, and its manifest is
//! `GAINS.toml.manifest.json` beside it.

use anyhow::Context;
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// How results are printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// A human-readable summary.
    Text,
    /// The command's result object as JSON, and nothing else.
    Json,
}

/// The name of the manifest inside an output directory.
pub const MANIFEST: &str = "manifest.json";

/// Set when SIGINT or SIGTERM arrived; long loops stop early when they see it.
pub static CANCELLED: AtomicBool = AtomicBool::new(false);

/// The output sets of this process: those being written (their temporary paths and targets)
/// and those committed. The signal handler and the commit both hold this lock, so a signal
/// never cuts a commit in half.
static ACTIVE: Mutex<Vec<Registered>> = Mutex::new(Vec::new());

#[derive(Debug, Clone)]
struct Registered {
    id: u64,
    target: PathBuf,
    staging: PathBuf,
    /// The lock file, until the set's drop has removed and released it.
    lock_path: Option<PathBuf>,
    had_previous: bool,
    committed: bool,
}

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// What a command does first when a signal arrives, before the sets still being written are
/// removed (the view finishes its run in progress into a complete set here).
static BEFORE_CLEANUP: std::sync::OnceLock<Box<dyn Fn() + Send + Sync>> =
    std::sync::OnceLock::new();

/// Sets what the signal handler does first, before it removes the sets not yet committed; a
/// set the hook commits is kept. Only the first call counts.
pub fn on_interrupt(hook: impl Fn() + Send + Sync + 'static) {
    let _ = BEFORE_CLEANUP.set(Box::new(hook));
}

/// Makes a closed standard output (`pneubench ... | head -1`) end the process as a closed pipe
/// ends other tools: quietly, with status 141 (128 + SIGPIPE), after the sets not yet committed
/// are removed as on a signal. Without it, `println!` panics on the broken pipe and the process
/// ends with 101 and a panic message. Any other panic keeps the default report.
pub fn quiet_on_broken_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if payload.starts_with("failed printing to stdout") && payload.contains("Broken pipe") {
            abandon("standard output was closed", 141);
        }
        default(info);
    }));
}

/// Installs the SIGINT/SIGTERM handler of the output-writing commands.
pub fn install_signal_handler() -> anyhow::Result<()> {
    ctrlc::set_handler(on_signal).context("cannot install the SIGINT/SIGTERM handler")
}

fn on_signal() {
    // Before the output lock: the hook may still commit a set (the view's run in progress).
    if let Some(hook) = BEFORE_CLEANUP.get() {
        hook();
    }
    abandon("interrupted", 130);
}

/// Removes the sets not yet committed, says on stderr (each line starting with `why`) what was
/// kept, and exits with `code`, holding the output lock so that no commit can start.
fn abandon(why: &str, code: i32) -> ! {
    // The lock first, then the flag: whoever sees CANCELLED knows that the handler holds the
    // lock until the process exits, so no commit, drop or error path can end the process
    // before this handler says what was kept and exits with 130.
    let active = ACTIVE.lock().unwrap_or_else(|p| p.into_inner());
    CANCELLED.store(true, Ordering::SeqCst);
    // Never `eprintln!` here: a closed stderr would panic, and the exit below must happen.
    let mut stderr = std::io::stderr();
    let mut said = false;
    for set in active.iter() {
        said = true;
        if let Some(lock_path) = &set.lock_path {
            let _ = std::fs::remove_file(lock_path);
        }
        if set.committed {
            let _ = writeln!(
                stderr,
                "{why} after {} was complete: it is kept, with its {MANIFEST}",
                set.target.display()
            );
            continue;
        }
        if !remove_with_retries(&set.staging) {
            let _ = writeln!(
                stderr,
                "{why}: could not remove the partial files at {}; remove them by hand",
                set.staging.display()
            );
        }
        let _ = if set.had_previous {
            writeln!(
                stderr,
                "{why}: nothing new written; {} still holds its previous complete output",
                set.target.display()
            )
        } else {
            writeln!(
                stderr,
                "{why}: nothing written to {}; its partial files were removed",
                set.target.display()
            )
        };
    }
    if !said {
        let _ = writeln!(
            stderr,
            "{why} before any output was started: nothing written"
        );
    }
    // Exit while holding the lock: no commit can start now.
    std::process::exit(code);
}

/// Called on a command's error: when a signal caused it (the workers saw [`CANCELLED`]), the
/// handler owns the exit (status 130 and its message), so this thread waits for it instead
/// of ending the process with another status.
pub fn wait_for_signal_exit() {
    if CANCELLED.load(Ordering::SeqCst) {
        // The handler took the lock before it set the flag and holds it until it exits.
        let _held = ACTIVE.lock();
        loop {
            std::thread::park();
        }
    }
}

/// Removes a file or a directory tree that workers may still be writing into; false if it
/// is still there after about 5 s of retries.
fn remove_with_retries(path: &Path) -> bool {
    for _ in 0..500 {
        let result = if path.is_dir() {
            std::fs::remove_dir_all(path)
        } else {
            std::fs::remove_file(path)
        };
        match result {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                std::thread::sleep(std::time::Duration::from_millis(10))
            }
            _ => return true,
        }
    }
    false
}

/// Writes one file that is not part of an output set through a unique temporary name and a
/// rename, so a failure never leaves a half-written file in place of a good one.
#[allow(dead_code)] // for subcommands that write a single file outside a set
pub fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let (parent, name) = split(path)?;
    let temporary = parent.join(format!(".{name}.pneubench-{}.partial", nonce()));
    std::fs::write(&temporary, bytes)
        .with_context(|| format!("cannot write {}", temporary.display()))?;
    std::fs::rename(&temporary, path).with_context(|| {
        let _ = std::fs::remove_file(&temporary);
        format!("cannot move {} to {}", temporary.display(), path.display())
    })
}

/// Creates a directory and its parents.
pub fn create_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create directory {}", dir.display()))
}

/// Whether an output set is a directory of files or a single file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Dir,
    File,
}

/// An output set being written: check, lock, write under a temporary name, then
/// [`Transaction::commit`]. Dropped without a commit, it removes its temporary files and
/// leaves the target as it was.
#[derive(Debug)]
pub struct Transaction {
    id: u64,
    kind: Kind,
    target: PathBuf,
    staging: PathBuf,
    lock: Option<(File, PathBuf)>,
    started: String,
    committed: bool,
}

/// One file of a manifest.
#[derive(Debug, Clone, Serialize)]
struct FileEntry {
    path: String,
    bytes: u64,
    sha256: String,
}

/// `manifest.json`.
#[derive(Debug, Serialize)]
struct Manifest<'a> {
    pneubench_manifest: u32,
    pneubench_version: &'static str,
    complete: bool,
    exit_status: i32,
    command: Vec<String>,
    started_utc: &'a str,
    finished_utc: String,
    files: Vec<FileEntry>,
}

fn split(target: &Path) -> anyhow::Result<(PathBuf, String)> {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| n != "." && n != "..")
        .with_context(|| format!("--out {}: needs a file or directory name", target.display()))?;
    let parent = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Ok((parent, name))
}

/// Whether `dir` holds a complete pneubench output (a manifest this tool wrote).
fn is_pneubench_output(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join(MANIFEST))
        .ok()
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        .is_some_and(|v| v.get("pneubench_manifest").is_some())
}

fn take_lock(parent: &Path, name: &str, target: &Path) -> anyhow::Result<(File, PathBuf)> {
    let lock_path = parent.join(format!(".{name}.lock"));
    for _ in 0..5 {
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&lock_path)
            .with_context(|| format!("cannot create the lock file {}", lock_path.display()))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&lock_path).unwrap_or_default();
                anyhow::bail!(
                    "--out {}: another pneubench is writing it ({}; lock {}); wait for it to end \
                     or choose another --out",
                    target.display(),
                    holder.trim(),
                    lock_path.display()
                );
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("cannot lock {}", lock_path.display()));
            }
        }
        // The holder before us may have removed the file after we opened it: the lock we
        // hold must be on the file that the path names now.
        if same_file(&file, &lock_path) {
            file.set_len(0)?;
            writeln!(
                file,
                "pid {} since {}",
                std::process::id(),
                pneubench_lab::report::utc_now()
            )?;
            return Ok((file, lock_path));
        }
    }
    anyhow::bail!(
        "--out {}: the lock file {} keeps changing under us",
        target.display(),
        lock_path.display()
    )
}

#[cfg(unix)]
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_file: &File, path: &Path) -> bool {
    path.exists()
}

/// Whether `target` holds a previous output that the new one may replace; an error if it holds
/// anything else.
fn previous(target: &Path, kind: Kind) -> anyhow::Result<bool> {
    Ok(match (kind, std::fs::symlink_metadata(target)) {
        (_, Err(_)) => false,
        (Kind::Dir, Ok(meta)) if meta.is_dir() => {
            let empty = std::fs::read_dir(target)
                .with_context(|| format!("--out {}: cannot read it", target.display()))?
                .next()
                .is_none();
            if !empty && !is_pneubench_output(target) {
                anyhow::bail!(
                    "--out {}: the directory exists and holds files that are not a complete \
                         pneubench output (no {MANIFEST}); choose a new directory, or empty or \
                         remove it",
                    target.display()
                );
            }
            !empty
        }
        (Kind::Dir, Ok(_)) => {
            anyhow::bail!("--out {}: exists and is not a directory", target.display())
        }
        (Kind::File, Ok(meta)) if meta.is_file() => true,
        (Kind::File, Ok(_)) => {
            anyhow::bail!("--out {}: exists and is not a file", target.display())
        }
    })
}

fn nonce() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!(
        "{}-{nanos:08x}{:x}",
        std::process::id(),
        NEXT_ID.fetch_add(1, Ordering::Relaxed)
    )
}

impl Transaction {
    /// Starts an output directory: checks `target`, takes its lock and creates the temporary
    /// directory that [`Transaction::path`] names.
    pub fn dir(target: &Path) -> anyhow::Result<Self> {
        Self::start(target, Kind::Dir)
    }

    /// Starts a single output file (`tune --out GAINS.toml`).
    pub fn file(target: &Path) -> anyhow::Result<Self> {
        Self::start(target, Kind::File)
    }

    fn start(target: &Path, kind: Kind) -> anyhow::Result<Self> {
        let (parent, name) = split(target)?;
        std::fs::create_dir_all(&parent).with_context(|| {
            format!(
                "--out {}: cannot create {}",
                target.display(),
                parent.display()
            )
        })?;
        // Held from the lock to the registration, so a signal never misses a lock file.
        let mut active = ACTIVE.lock().unwrap_or_else(|p| p.into_inner());
        let lock = take_lock(&parent, &name, target)?;
        let had_previous = match previous(target, kind) {
            Ok(had) => had,
            Err(e) => {
                // Refused: take the lock file away again (we hold it, so no one else uses it).
                let _ = std::fs::remove_file(&lock.1);
                return Err(e);
            }
        };
        let staging = parent.join(format!(".{name}.pneubench-{}.partial", nonce()));
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
        if kind == Kind::Dir
            && let Err(e) = std::fs::create_dir(&staging)
        {
            let _ = std::fs::remove_file(&lock.1);
            return Err(e).with_context(|| {
                format!(
                    "--out {}: cannot create {}",
                    target.display(),
                    staging.display()
                )
            });
        }
        active.push(Registered {
            id,
            target: target.to_path_buf(),
            staging: staging.clone(),
            lock_path: Some(lock.1.clone()),
            had_previous,
            committed: false,
        });
        drop(active);
        Ok(Self {
            id,
            kind,
            target: target.to_path_buf(),
            staging,
            lock: Some(lock),
            started: pneubench_lab::report::utc_now(),
            committed: false,
        })
    }

    /// Where to write: the temporary directory (or, for a single file, the temporary file).
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Creates one directory of a directory set, `relative` to it. Not recursive on purpose: a
    /// signal's handler may have removed the temporary directory, and it must stay removed.
    pub fn create_subdir(&self, relative: &str) -> anyhow::Result<()> {
        let path = self.staging.join(relative);
        std::fs::create_dir(&path).with_context(|| {
            format!(
                "cannot create {} (for {})",
                path.display(),
                self.target.join(relative).display()
            )
        })
    }

    /// Writes the whole content of a single-file set (`tune --out GAINS.toml`). Under the lock
    /// the signal handler holds until it exits, so the temporary file is never created after
    /// the handler looked for it.
    pub fn write_file(&self, bytes: &[u8]) -> anyhow::Result<()> {
        let _active = ACTIVE.lock().unwrap_or_else(|p| p.into_inner());
        anyhow::ensure!(
            !CANCELLED.load(Ordering::SeqCst),
            "interrupted: nothing written to {}",
            self.target.display()
        );
        std::fs::write(&self.staging, bytes)
            .with_context(|| format!("cannot write {}", self.staging.display()))
    }

    /// Writes one file of a directory set, `relative` to it.
    pub fn write(&self, relative: &str, bytes: &[u8]) -> anyhow::Result<()> {
        let path = self.staging.join(relative);
        std::fs::write(&path, bytes).with_context(|| {
            format!(
                "cannot write {} (for {})",
                path.display(),
                self.target.join(relative).display()
            )
        })
    }

    /// Writes the manifest last and moves the set into place. `Ok` means the target now holds
    /// the complete new set.
    pub fn commit(mut self) -> anyhow::Result<()> {
        let (parent, name) = split(&self.target)?;
        let files = match self.kind {
            Kind::Dir => list_files(&self.staging)?,
            Kind::File => vec![entry(&self.staging, name.clone())?],
        };
        let manifest = Manifest {
            pneubench_manifest: 1,
            pneubench_version: env!("CARGO_PKG_VERSION"),
            complete: true,
            exit_status: 0,
            command: std::env::args().collect(),
            started_utc: &self.started,
            finished_utc: pneubench_lab::report::utc_now(),
            files,
        };
        let text = serde_json::to_string_pretty(&manifest)? + "\n";
        let mut active = ACTIVE.lock().unwrap_or_else(|p| p.into_inner());
        anyhow::ensure!(
            !CANCELLED.load(Ordering::SeqCst),
            "interrupted: nothing written to {}",
            self.target.display()
        );
        match self.kind {
            Kind::Dir => {
                std::fs::write(self.staging.join(MANIFEST), &text).with_context(|| {
                    format!("cannot write the manifest of {}", self.target.display())
                })?;
                let old = parent.join(format!(".{name}.pneubench-{}.old", nonce()));
                let had = self.target.exists();
                if had {
                    std::fs::rename(&self.target, &old).with_context(|| {
                        format!("cannot move the previous {} aside", self.target.display())
                    })?;
                }
                if let Err(e) = std::fs::rename(&self.staging, &self.target) {
                    if had {
                        let _ = std::fs::rename(&old, &self.target);
                    }
                    return Err(e).with_context(|| {
                        format!("cannot move the new output into {}", self.target.display())
                    });
                }
                if had {
                    let _ = std::fs::remove_dir_all(&old);
                }
            }
            Kind::File => {
                let manifest_path = parent.join(format!("{name}.manifest.json"));
                let _ = std::fs::remove_file(&manifest_path);
                std::fs::rename(&self.staging, &self.target).with_context(|| {
                    format!("cannot move the new output into {}", self.target.display())
                })?;
                let temporary = parent.join(format!(".{name}.manifest.{}.partial", nonce()));
                std::fs::write(&temporary, &text)
                    .and_then(|()| std::fs::rename(&temporary, &manifest_path))
                    .with_context(|| format!("cannot write {}", manifest_path.display()))?;
            }
        }
        self.committed = true;
        if let Some(set) = active.iter_mut().find(|s| s.id == self.id) {
            set.committed = true;
        }
        Ok(())
    }
}

impl Drop for Transaction {
    fn drop(&mut self) {
        let mut active = ACTIVE.lock().unwrap_or_else(|p| p.into_inner());
        if !self.committed {
            remove_with_retries(&self.staging);
            active.retain(|s| s.id != self.id);
        } else if let Some(set) = active.iter_mut().find(|s| s.id == self.id) {
            // Released below: the handler must not remove a lock file that a later writer
            // of the same target may have created by then.
            set.lock_path = None;
        }
        if let Some((file, path)) = self.lock.take() {
            // Remove while holding the lock; a waiter that opened the old file sees that the
            // path no longer names it and opens the new one.
            let _ = std::fs::remove_file(&path);
            drop(file);
        }
    }
}

fn entry(path: &Path, relative: String) -> anyhow::Result<FileEntry> {
    let mut file =
        File::open(path).with_context(|| format!("cannot read back {}", path.display()))?;
    let mut hasher = Sha256::new();
    let bytes = std::io::copy(&mut file, &mut hasher)
        .with_context(|| format!("cannot read back {}", path.display()))?;
    let sha256 = hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    Ok(FileEntry {
        path: relative,
        bytes,
        sha256,
    })
}

/// Every file under `root` (not its directories), as paths relative to it, sorted; anything
/// that is neither a plain file nor a folder (a symbolic link, a FIFO) is an error.
pub fn files_under(root: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut paths = Vec::new();
    let mut pending = vec![PathBuf::new()];
    while let Some(relative) = pending.pop() {
        let dir = root.join(&relative);
        for item in
            std::fs::read_dir(&dir).with_context(|| format!("cannot list {}", dir.display()))?
        {
            let item = item.with_context(|| format!("cannot list {}", dir.display()))?;
            let path = relative.join(item.file_name());
            let kind = item
                .file_type()
                .with_context(|| format!("cannot read {}", root.join(&path).display()))?;
            if kind.is_dir() {
                pending.push(path);
            } else if kind.is_file() {
                paths.push(path);
            } else {
                // pneubench writes plain files only; a link would be followed out of the tree
                // and a FIFO would block the reader.
                anyhow::bail!(
                    "{} is not a plain file (a symbolic link, FIFO, socket or device): an \
                     output holds plain files and folders only",
                    root.join(&path).display()
                );
            }
        }
    }
    paths.sort();
    Ok(paths)
}

/// A relative path as the manifest names it: its components joined by `/`.
pub fn manifest_name(path: &Path) -> String {
    path.components()
        .map(|c| c.as_os_str().to_string_lossy())
        .collect::<Vec<_>>()
        .join("/")
}

/// Every file under `root`, sorted by path, with its size and digest (digests in parallel).
fn list_files(root: &Path) -> anyhow::Result<Vec<FileEntry>> {
    use rayon::prelude::*;
    files_under(root)?
        .par_iter()
        .map(|p| entry(&root.join(p), manifest_name(p)))
        .collect()
}
