//! The daemon's shared-memory files live in a directory of its user's
//! alone: a root that others may write to (where another user could plant
//! or delete the command service) is refused before a node is created,
//! the directory named (issue 19: the command path restricted to the
//! daemon's user).

use bbr_telemetry::{CommandServer, CreateFailure, IpcConfig, TelemetryPublisher, global_config};
use iceoryx2::prelude::{FileName, Path as IoxPath, SemanticString};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{MetadataExt, PermissionsExt};

fn config_at(dir: &std::path::Path) -> IpcConfig {
    let mut c = IpcConfig::default();
    c.global
        .set_root_path(&IoxPath::new(dir.as_os_str().as_bytes()).unwrap());
    let prefix = format!("bbrroot{}_", std::process::id());
    c.global.prefix = FileName::new(prefix.as_bytes()).unwrap();
    c
}

#[test]
fn a_root_others_may_write_to_is_refused_before_any_node_and_a_private_one_works() {
    let dir = std::env::temp_dir().join(format!("bbr-root-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let c = config_at(&dir);
    for result in [
        TelemetryPublisher::create_with_config("root", &c).err(),
        CommandServer::create_with_config("root", &c).err(),
    ] {
        let e = result.expect("refused");
        assert!(matches!(e.source, CreateFailure::Access(_)), "{e:?}");
        let why = e.source.to_string();
        assert!(
            why.contains(&dir.display().to_string()) && why.contains("others may write"),
            "{why}"
        );
    }
    // Nothing was created in it.
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).unwrap();
    let publisher = TelemetryPublisher::create_with_config("root", &c).expect("private root");
    drop(publisher);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_default_root_is_the_users_own_and_private() {
    let c = global_config();
    let root =
        std::path::PathBuf::from(std::ffi::OsStr::from_bytes(c.global.root_path().as_bytes()));
    let uid = bbr_telemetry::access::effective_uid();
    assert_eq!(
        root,
        std::path::PathBuf::from(format!("/tmp/bbr-iceoryx2-{uid}"))
    );
    let _publisher = TelemetryPublisher::create_with_config("private-root-check", c).unwrap();
    let md = std::fs::symlink_metadata(&root).unwrap();
    assert!(md.is_dir());
    assert_eq!(md.uid(), uid);
    assert_eq!(md.mode() & 0o022, 0, "mode {:o}", md.mode());
}
