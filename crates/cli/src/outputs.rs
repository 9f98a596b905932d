//! Output paths, checked before any work starts (`render`, `merge`, `import-peers`, `bench`):
//! a command never writes over one of its own inputs, never writes two outputs to one path, and
//! never replaces a device, FIFO, directory, symbolic link or read-only file. The folder of
//! every output must exist and take a new file, so a render does not run for an hour to fail
//! at its last step. The writes themselves stay atomic (`image_io::write_atomic`).

use anyhow::{Result, bail};
use penumbra_core::image_io::{remove_stale_temps, temp_path};
use std::path::{Path, PathBuf};

/// One output of a command: the option that names it and its path.
pub struct Output<'a> {
    /// The option, e.g. `--out`.
    pub option: &'a str,
    /// The path given.
    pub path: &'a Path,
}

/// A file's identity: device and inode where it exists (so hard links and other spellings of
/// a path compare equal), else its canonical folder and name.
#[derive(PartialEq, Eq, Debug)]
enum Identity {
    Inode(u64, u64),
    Path(PathBuf),
}

/// The identity of an existing file `path` with metadata `meta`.
fn existing(path: &Path, meta: &std::fs::Metadata) -> Identity {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let _ = path;
        Identity::Inode(meta.dev(), meta.ino())
    }
    #[cfg(not(unix))]
    {
        let _ = meta;
        Identity::Path(std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf()))
    }
}

/// The identity of an input (following symlinks: the file that will be read), if it exists.
fn input_identity(path: &Path) -> Option<Identity> {
    std::fs::metadata(path).ok().map(|m| existing(path, &m))
}

fn folder_of(path: &Path) -> &Path {
    path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// Checks one output path and returns its identity (see the module docs for the rules).
fn check_one(o: &Output<'_>) -> Result<Identity> {
    let shown = o.path.display();
    let opt = o.option;
    if o.path.file_name().is_none() {
        bail!("{opt} {shown}: not a file name");
    }
    let folder = folder_of(o.path);
    match std::fs::metadata(folder) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => bail!("{opt} {shown}: {} is not a folder", folder.display()),
        Err(e) => bail!("{opt} {shown}: the folder {} cannot be used: {e}", folder.display()),
    }
    let identity = match std::fs::symlink_metadata(o.path) {
        Ok(m) => {
            let t = m.file_type();
            if t.is_symlink() {
                bail!("{opt} {shown}: is a symbolic link; give the path of the file itself (it would be replaced)");
            }
            if t.is_dir() {
                bail!("{opt} {shown}: is a directory");
            }
            if !t.is_file() {
                bail!("{opt} {shown}: is not a regular file (a device, FIFO or socket); refusing to replace it");
            }
            if is_read_only(&m) {
                bail!("{opt} {shown}: is read-only; refusing to replace it");
            }
            existing(o.path, &m)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let dir = std::fs::canonicalize(folder)
                .map_err(|e| anyhow::anyhow!("{opt} {shown}: the folder {} cannot be used: {e}", folder.display()))?;
            Identity::Path(dir.join(o.path.file_name().unwrap_or_default()))
        }
        Err(e) => bail!("{opt} {shown}: {e}"),
    };
    // The folder must take the temporary file of the atomic write: tried now, not after the
    // render.
    remove_stale_temps(o.path);
    let probe = temp_path(o.path, std::process::id()).unwrap_or_default();
    let _ = std::fs::remove_file(&probe);
    match std::fs::OpenOptions::new().write(true).create_new(true).open(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
        }
        Err(e) => bail!("{opt} {shown}: cannot write in {}: {e}", folder.display()),
    }
    Ok(identity)
}

fn is_read_only(m: &std::fs::Metadata) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // No write bit at all: root could still write it, but its owner meant it to stay.
        m.permissions().mode() & 0o222 == 0
    }
    #[cfg(not(unix))]
    {
        m.permissions().readonly()
    }
}

/// Checks every output of a command against the rules of the module docs and against its
/// `inputs` (scene, meshes, partials, references); errors name the option and the path.
pub fn check_outputs(outputs: &[Output<'_>], inputs: &[PathBuf]) -> Result<()> {
    let mut seen: Vec<(Identity, &Output<'_>)> = Vec::new();
    for o in outputs {
        let id = check_one(o)?;
        if let Some((_, first)) = seen.iter().find(|(other, _)| *other == id) {
            bail!("{} and {} are both {}: every output needs its own file", first.option, o.option, o.path.display());
        }
        for input in inputs {
            // A new output (a path identity) is never an existing input (an inode identity).
            if input_identity(input).as_ref() == Some(&id) {
                bail!(
                    "{} {} is also an input of this command ({}); refusing to overwrite it",
                    o.option,
                    o.path.display(),
                    input.display()
                );
            }
        }
        seen.push((id, o));
    }
    Ok(())
}
