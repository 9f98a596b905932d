//! Bounded reads of input files. Every file a command reads (scenes, meshes, partials,
//! reference images) goes through [`read_bounded`]: it must be a regular file (a device, FIFO or
//! directory is refused before it is opened, so `/dev/zero` or a FIFO cannot grow memory or
//! hang) and no bigger than a stated limit. Errors leave the file's name to the caller, whose
//! error type already carries it.

use std::io::Read;
use std::path::Path;

/// Largest scene file (TOML or peers JSON) read.
pub const MAX_SCENE_BYTES: u64 = 16 << 20;
/// Largest OBJ mesh read.
pub const MAX_MESH_BYTES: u64 = 1 << 30;
/// Largest EXR (partial or reference image) read: more than a partial at the largest
/// resolution (`settings::MAX_PIXELS`, 25 four-byte channels: 3.4 GB) stored uncompressed.
pub const MAX_EXR_BYTES: u64 = 4 << 30;

/// Why an input file was not read; its `Display` does not repeat the file's name.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The operating system refused (missing file, no permission, ...). Not a `source()`: the
    /// message already says it, and an error chain would print it twice.
    #[error("{0}")]
    Io(std::io::Error),
    /// A directory, device, FIFO or socket.
    #[error("not a regular file ({0})")]
    NotRegular(&'static str),
    /// Bigger than the limit for its kind.
    #[error("{size} bytes is more than the {limit} bytes allowed for {what}")]
    TooBig {
        /// Size found.
        size: u64,
        /// The limit.
        limit: u64,
        /// What kind of file (scene, mesh, EXR).
        what: &'static str,
    },
    /// Text that is not UTF-8.
    #[error("not UTF-8 text (invalid byte at offset {0})")]
    NotUtf8(usize),
}

/// What kind of file system object `t` is, in words, if it is not a regular file.
fn irregular(t: std::fs::FileType) -> Option<&'static str> {
    if t.is_file() {
        return None;
    }
    if t.is_dir() {
        return Some("a directory");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return Some("a FIFO");
        }
        if t.is_char_device() {
            return Some("a character device");
        }
        if t.is_block_device() {
            return Some("a block device");
        }
        if t.is_socket() {
            return Some("a socket");
        }
    }
    Some("not a file")
}

/// Checks that `path` is a regular file (following symlinks) of at most `limit` bytes.
pub fn check_input(path: &Path, limit: u64, what: &'static str) -> Result<u64, ReadError> {
    let meta = std::fs::metadata(path).map_err(ReadError::Io)?;
    if let Some(kind) = irregular(meta.file_type()) {
        return Err(ReadError::NotRegular(kind));
    }
    if meta.len() > limit {
        return Err(ReadError::TooBig { size: meta.len(), limit, what });
    }
    Ok(meta.len())
}

/// Reads a regular file of at most `limit` bytes. The type is checked before opening (opening
/// a FIFO would block); the read itself stops at `limit + 1` bytes in case the file grows.
pub fn read_bounded(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, ReadError> {
    let len = check_input(path, limit, what)?;
    let f = std::fs::File::open(path).map_err(ReadError::Io)?;
    let mut bytes = Vec::with_capacity(usize::try_from(len).unwrap_or(0));
    f.take(limit + 1).read_to_end(&mut bytes).map_err(ReadError::Io)?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooBig { size: bytes.len() as u64, limit, what });
    }
    Ok(bytes)
}

/// [`read_bounded`] for UTF-8 text.
pub fn read_text_bounded(path: &Path, limit: u64, what: &'static str) -> Result<String, ReadError> {
    String::from_utf8(read_bounded(path, limit, what)?).map_err(|e| ReadError::NotUtf8(e.utf8_error().valid_up_to()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_directories_and_big_files_are_refused() {
        let dir = std::env::temp_dir().join(format!("penumbra-fsio-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let f = dir.join("a.txt");
        std::fs::write(&f, "hello").expect("write");
        assert_eq!(read_text_bounded(&f, 5, "test").expect("read"), "hello");
        assert!(matches!(read_bounded(&f, 4, "test"), Err(ReadError::TooBig { size: 5, limit: 4, .. })));
        assert!(matches!(read_bounded(&dir, 100, "test"), Err(ReadError::NotRegular("a directory"))));
        #[cfg(unix)]
        assert!(matches!(
            read_bounded(Path::new("/dev/zero"), 100, "test"),
            Err(ReadError::NotRegular("a character device"))
        ));
        std::fs::write(&f, [b'a', 0xff]).expect("write");
        assert!(matches!(read_text_bounded(&f, 5, "test"), Err(ReadError::NotUtf8(1))));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
