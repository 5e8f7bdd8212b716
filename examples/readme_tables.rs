//! Writes README's generated tables (the simulator's and the MPC move's)
//! from fresh runs: `cargo run --release --example readme_tables`
//! (`-- --check` only compares, exit 1 when README differs).
//! `tests/readme_tables.rs` fails until README holds what this writes.

#[path = "../tests/support/readme_tables.rs"]
mod readme_tables;

use anyhow::{Context, bail};

fn main() -> anyhow::Result<()> {
    let check = match std::env::args().nth(1).as_deref() {
        None => false,
        Some("--check") => true,
        Some(other) => bail!("unknown argument {other}: the only one is --check"),
    };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let readme =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let tables = readme_tables::tables().map_err(anyhow::Error::msg)?;
    let fresh = readme_tables::splice(&readme, &tables).map_err(anyhow::Error::msg)?;
    for t in &tables {
        println!("{}:\n{}\n", t.name, t.markdown);
    }
    if fresh == readme {
        println!("README's tables are what the runs give");
    } else if check {
        bail!("README's tables differ from the runs: run without --check to write them");
    } else {
        std::fs::write(&path, fresh).with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
