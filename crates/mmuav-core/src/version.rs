//! File format versions: every model file records the version of its layout (`"format"`),
//! and a reader refuses any other than the one it reads, saying which is which.

/// A file of another format version than this build reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{what} format version {found}, but this build reads version {reads}: {}", hint(*.found, *.reads))]
pub struct FormatMismatch {
    /// What kind of file it is (`"classifier model"`).
    pub what: &'static str,
    /// The version the file records.
    pub found: u64,
    /// The version this build reads.
    pub reads: u64,
}

fn hint(found: u64, reads: u64) -> &'static str {
    if found < reads {
        "the file is older than this build; write it again with this build (`mmuav train`)"
    } else {
        "the file was written by a newer mmuav; read it with that version, or write it again with this one"
    }
}

/// `Ok` when `found` is `reads`, else the mismatch.
pub fn check(what: &'static str, found: u64, reads: u64) -> Result<(), FormatMismatch> {
    if found == reads {
        Ok(())
    } else {
        Err(FormatMismatch { what, found, reads })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn says_which_version_and_which_way() {
        assert_eq!(check("bias model", 3, 3), Ok(()));
        let older = check("bias model", 1, 3).unwrap_err().to_string();
        assert!(
            older.starts_with("bias model format version 1, but this build reads version 3"),
            "{older}"
        );
        assert!(older.contains("older"), "{older}");
        let newer = check("bias model", 9, 3).unwrap_err().to_string();
        assert!(
            newer.contains("version 9") && newer.contains("newer"),
            "{newer}"
        );
    }
}
