//! README's picture of the robot in 3D (docs/robot-3d.svg) is what a fresh
//! run draws: a change to the scene, the transforms or the run fails here
//! until `cargo run --release --example robot_3d_picture` draws it again.

#[path = "support/robot_picture.rs"]
mod robot_picture;

#[test]
fn readmes_robot_picture_is_what_a_fresh_run_draws() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("robot_picture");
    std::fs::create_dir_all(&dir).unwrap();
    let (log, svg) = (dir.join("move.mcap"), dir.join("robot-3d.svg"));
    robot_picture::make(&log, &svg).unwrap();
    let fresh = std::fs::read_to_string(&svg).unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let committed = std::fs::read_to_string(root.join("docs/robot-3d.svg")).unwrap();
    // The picture has the body's two cuboids (12 faces), the wheels and the
    // ball: hundreds of shapes.
    assert!(fresh.matches("<polygon").count() > 50, "{}", fresh.len());
    assert!(fresh.contains("t = 2.00 s"));
    assert!(
        committed == fresh,
        "docs/robot-3d.svg differs from a fresh run: cargo run --release --example robot_3d_picture"
    );
}
