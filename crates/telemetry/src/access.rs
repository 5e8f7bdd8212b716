//! Who may reach the daemon's shared memory (issue 19: the command path
//! restricted to the daemon's user).
//!
//! What iceoryx2 0.10 allows: it creates every service and node file 0400
//! or 0600, every shared-memory object 0600 and its directories 0750, and
//! sets the modes itself (the umask does not widen them); it has no setting
//! for the owner, the group or the modes (only the `dev_permissions` build
//! feature, which opens all to everyone and which bbr does not enable). So
//! another user cannot open a service the daemon created. What it does not
//! guard is *where*: its default root, `/tmp/iceoryx2`, is made by whoever
//! comes first, and a directory another user owns lets that user delete or
//! plant service files; its one fixed-name segment (`<prefix>…global_mgmt`,
//! 0666) can be squatted to stop node creation.
//!
//! What bbr chose: a root of its own per user, `/tmp/bbr-iceoryx2-<uid>`,
//! created 0700, and a prefix per user (`bbr<uid>_`) for the names in
//! `/dev/shm`. Before any node is created the root is checked: a real
//! directory (not a symbolic link), owned by this user, writable by no one
//! else; otherwise the port is refused with the path and the reason. A
//! group cannot be let in while others are kept out (iceoryx2's modes are
//! fixed): the daemon and its tools run as one user. The configuration is
//! built here, never read from an `iceoryx2.toml` in the working directory.

use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// Why the root directory is not private.
#[derive(Debug, thiserror::Error)]
pub enum AccessError {
    /// It could not be created or read.
    #[error("the shared-memory directory {path}: {source}")]
    Io {
        /// The directory.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// It is not a directory of this user's, or others may write to it.
    #[error(
        "the shared-memory directory {path} {reason}: another user could plant or delete the daemon's services; remove it or fix it (chown {uid}, chmod 700)"
    )]
    NotPrivate {
        /// The directory.
        path: PathBuf,
        /// What is wrong.
        reason: String,
        /// This user's id.
        uid: u32,
    },
}

/// This process's effective user id.
pub fn effective_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// The per-user root directory of bbr's iceoryx2 files.
pub fn private_root() -> PathBuf {
    PathBuf::from(format!("/tmp/bbr-iceoryx2-{}", effective_uid()))
}

/// The per-user prefix of bbr's iceoryx2 names.
pub fn private_prefix() -> String {
    format!("bbr{}_", effective_uid())
}

/// Creates `dir` 0700 if it does not exist, then checks that it is a
/// directory (not a link) of this user's that no one else may write to.
pub fn ensure_private(dir: &Path) -> Result<(), AccessError> {
    let io = |source| AccessError::Io {
        path: dir.to_path_buf(),
        source,
    };
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {
            // The umask may have narrowed it; never widened. Set it exactly.
            std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700)).map_err(io)?;
        }
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(io(e)),
    }
    check_private(dir)
}

/// Checks that `dir` is a directory (not a link) owned by this user that neither its group nor others may write to.
pub fn check_private(dir: &Path) -> Result<(), AccessError> {
    let uid = effective_uid();
    let md = std::fs::symlink_metadata(dir).map_err(|source| AccessError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let refuse = |reason: String| AccessError::NotPrivate {
        path: dir.to_path_buf(),
        reason,
        uid,
    };
    if md.file_type().is_symlink() {
        return Err(refuse("is a symbolic link".into()));
    }
    if !md.is_dir() {
        return Err(refuse("is not a directory".into()));
    }
    if md.uid() != uid {
        return Err(refuse(format!(
            "belongs to user {}, not to {uid}",
            md.uid()
        )));
    }
    if md.mode() & 0o022 != 0 {
        return Err(refuse(format!(
            "has mode {:o}: its group or others may write to it",
            md.mode() & 0o7777
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("bbr-access-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let _ = std::fs::remove_file(&d);
        d
    }

    #[test]
    fn a_new_root_is_made_private_and_a_shared_one_is_refused_with_the_reason() {
        let d = scratch("new");
        ensure_private(&d).unwrap();
        let mode = std::fs::metadata(&d).unwrap().mode() & 0o777;
        assert_eq!(mode, 0o700);
        // Writable by the group or by everyone: refused, the path named.
        for bad in [0o770, 0o777, 0o1777] {
            std::fs::set_permissions(&d, std::fs::Permissions::from_mode(bad)).unwrap();
            let e = ensure_private(&d).unwrap_err().to_string();
            assert!(e.contains(&d.display().to_string()), "{e}");
            assert!(e.contains("its group or others may write to it"), "{e}");
        }
        // Readable by the group is fine (iceoryx2's files are 0600 anyway).
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o750)).unwrap();
        ensure_private(&d).unwrap();
        std::fs::remove_dir_all(&d).unwrap();
        // A symbolic link (to a directory someone else could own) is refused.
        let target = scratch("target");
        ensure_private(&target).unwrap();
        let link = scratch("link");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let e = ensure_private(&link).unwrap_err().to_string();
        assert!(e.contains("is a symbolic link"), "{e}");
        std::fs::remove_file(&link).unwrap();
        std::fs::remove_dir_all(&target).unwrap();
        // A file in its place.
        let f = scratch("file");
        std::fs::write(&f, b"x").unwrap();
        assert!(
            ensure_private(&f)
                .unwrap_err()
                .to_string()
                .contains("is not a directory")
        );
        std::fs::remove_file(&f).unwrap();
    }

    #[test]
    fn a_root_of_another_user_is_refused() {
        // /tmp itself belongs to root and is 1777: both reasons apply; as
        // root, only the mode does.
        let e = check_private(Path::new("/tmp")).unwrap_err().to_string();
        assert!(
            e.contains("belongs to user 0") || e.contains("its group or others may write to it"),
            "{e}"
        );
    }
}
