//! Reading one data file, defensively: only regular files are opened, and never more than a
//! fixed number of bytes is read.
//!
//! - The path's metadata is checked before it is opened, following symbolic links: a link to a
//!   regular file is read like the file (datasets are often assembled from links); a FIFO, a
//!   socket, a device or a folder (or a link to one) is an [`IoError::NotRegular`] naming it,
//!   so a FIFO can never block a run. (A file swapped for a FIFO between the check and the
//!   open is not guarded against; the check is there for hostile or broken folders, not races.)
//! - A file larger than the cap for its kind is an [`IoError::TooLarge`]; the read itself is
//!   bounded too, so a file that grows after the check cannot make it unbounded.

use std::fs;
use std::io::Read;
use std::path::Path;

use crate::IoError;

/// The largest point-cloud frame read: 256 MiB (a real frame is about 0.5 MiB).
pub const MAX_CLOUD_BYTES: u64 = 256 << 20;

/// The largest image frame file read: 64 MiB (a real 2560×960 PNG is about 3–5 MiB, and even
/// stored without compression it is 7.4 MiB).
pub const MAX_IMAGE_BYTES: u64 = 64 << 20;

/// The largest label file (a position or a class) read: 1 MiB (a real one is 152 bytes).
pub const MAX_LABEL_BYTES: u64 = 1 << 20;

/// What kind of non-regular file a path is, for the error message.
pub(crate) fn kind_name(t: &fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_socket() {
            return "a socket";
        }
        if t.is_block_device() || t.is_char_device() {
            return "a device";
        }
    }
    if t.is_dir() {
        "a folder"
    } else if t.is_symlink() {
        "a link"
    } else if t.is_file() {
        "a regular file"
    } else {
        "a special file"
    }
}

/// The metadata of `path`, which must be a regular file or a link to one.
fn regular_meta(path: &Path) -> Result<fs::Metadata, IoError> {
    let meta = fs::metadata(path).map_err(|e| IoError::io(path, e))?;
    if meta.is_file() {
        Ok(meta)
    } else {
        Err(IoError::NotRegular {
            path: path.to_path_buf(),
            kind: kind_name(&meta.file_type()),
        })
    }
}

/// Opens a regular file (or a link to one) for reading, for streamed text like the CSVs.
pub fn open_regular(path: &Path) -> Result<fs::File, IoError> {
    regular_meta(path)?;
    fs::File::open(path).map_err(|e| IoError::io(path, e))
}

/// Reads the whole regular file at `path` into `buf` (cleared first), at most `cap` bytes.
pub fn read_capped(path: &Path, cap: u64, buf: &mut Vec<u8>) -> Result<(), IoError> {
    buf.clear();
    let meta = regular_meta(path)?;
    let too_large = |size: u64| IoError::TooLarge {
        path: path.to_path_buf(),
        size,
        cap,
    };
    if meta.len() > cap {
        return Err(too_large(meta.len()));
    }
    // The size is at most `cap`, which fits in memory by construction.
    buf.reserve(usize::try_from(meta.len()).unwrap_or(0));
    let f = fs::File::open(path).map_err(|e| IoError::io(path, e))?;
    f.take(cap.saturating_add(1))
        .read_to_end(buf)
        .map_err(|e| IoError::io(path, e))?;
    if buf.len() as u64 > cap {
        return Err(too_large(buf.len() as u64));
    }
    Ok(())
}
