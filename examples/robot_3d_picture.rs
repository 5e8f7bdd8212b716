//! README's picture of the robot in 3D, from a log: writes
//! docs/robot-3d.svg (`tests/robot_picture.rs` checks it against a fresh
//! run). `cargo run --release --example robot_3d_picture`

#[path = "../tests/support/robot_picture.rs"]
mod robot_picture;

fn main() -> anyhow::Result<()> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let log = std::env::temp_dir().join(format!("bbr-robot-3d-{}.mcap", std::process::id()));
    let svg = root.join("docs/robot-3d.svg");
    robot_picture::make(&log, &svg)?;
    std::fs::remove_file(&log).ok();
    println!("wrote {}", svg.display());
    Ok(())
}
