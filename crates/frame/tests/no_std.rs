//! The crate is `no_std` and allocation-free: `src/lib.rs` declares
//! `#![no_std]` (so a `std::` path would not compile), and no source file
//! brings `std` or `alloc` back in, nor the crate any dependency.

use std::fs;
use std::path::Path;

fn sources() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut out = Vec::new();
    for entry in fs::read_dir(&dir).expect("src/ is readable") {
        let path = entry.expect("a directory entry").path();
        if path.extension().is_some_and(|e| e == "rs") {
            let text = fs::read_to_string(&path).expect("a source file is readable");
            out.push((path.display().to_string(), text));
        }
    }
    assert!(out.len() >= 8, "found only {} source files", out.len());
    out
}

#[test]
fn lib_declares_no_std() {
    let lib = fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs"))
        .expect("src/lib.rs is readable");
    assert!(
        lib.lines().any(|l| l.trim() == "#![no_std]"),
        "src/lib.rs lacks #![no_std]"
    );
}

#[test]
fn no_source_uses_std_or_alloc() {
    for (path, text) in sources() {
        // Unit tests run on the host and may use std; the crate itself not.
        let code = text.split("#[cfg(test)]").next().unwrap_or("");
        for word in ["extern crate std", "extern crate alloc", "std::", "alloc::"] {
            for (n, line) in code.lines().enumerate() {
                let is_comment = line.trim_start().starts_with("//");
                assert!(
                    is_comment || !line.contains(word),
                    "{path}:{}: `{word}` in a no_std crate: {line}",
                    n + 1
                );
            }
        }
    }
}

#[test]
fn no_dependencies() {
    let manifest = fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml"))
        .expect("Cargo.toml is readable");
    let deps = manifest
        .split("[dependencies]")
        .nth(1)
        .expect("a [dependencies] table")
        .split("\n[")
        .next()
        .unwrap_or("");
    let entries: Vec<&str> = deps
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .collect();
    assert!(entries.is_empty(), "dependencies: {entries:?}");
}
