//! Every erratum a comment names (`// E16`, "erratum E14") exists in
//! `docs/thesis-errata.md` (issue 21: a pinned value that differs from the
//! thesis names its erratum, and that name must lead somewhere).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if p.is_dir() && name != "target" && !name.starts_with('.') {
            rust_files(&p, out);
        } else if name.ends_with(".rs") {
            out.push(p);
        }
    }
}

/// The numbers n of the `E<n>` words (1-3 digits) in the comments of `source`.
fn references(source: &str) -> Vec<u32> {
    let mut found = Vec::new();
    for line in source.lines() {
        let Some(at) = line.find("//") else {
            continue;
        };
        let comment = &line[at..];
        let bytes = comment.as_bytes();
        for (i, _) in comment.match_indices('E') {
            let before_ok = i == 0 || !bytes[i - 1].is_ascii_alphanumeric();
            let digits: String = comment[i + 1..]
                .chars()
                .take_while(|c| c.is_ascii_digit())
                .collect();
            let after = comment[i + 1 + digits.len()..].chars().next();
            let after_ok = after.is_none_or(|c| !c.is_ascii_alphanumeric());
            // E0 is no erratum (the errata start at E1; "E0" is an energy).
            if before_ok && after_ok && (1..=3).contains(&digits.len()) && !digits.starts_with('0')
            {
                found.push(digits.parse().unwrap());
            }
        }
    }
    found
}

#[test]
fn every_erratum_named_in_a_comment_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let errata = std::fs::read_to_string(root.join("docs/thesis-errata.md")).unwrap();
    let defined: BTreeSet<u32> = errata
        .lines()
        .filter_map(|l| l.strip_prefix("### E"))
        .filter_map(|l| l.split('.').next()?.parse().ok())
        .collect();
    assert!(defined.len() >= 27, "{defined:?}");
    let mut files = Vec::new();
    rust_files(&root.join("crates"), &mut files);
    rust_files(&root.join("tests"), &mut files);
    let mut named = 0;
    let mut missing = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for n in references(&text) {
            named += 1;
            if !defined.contains(&n) {
                missing.push(format!("{}: E{n}", f.strip_prefix(root).unwrap().display()));
            }
        }
    }
    assert!(named >= 10, "only {named} references found");
    assert!(
        missing.is_empty(),
        "errata named but not in docs/thesis-errata.md: {missing:?}"
    );
}

#[test]
fn the_reference_finder_finds_names_and_skips_other_words() {
    assert_eq!(references("x // E16: the PD loop"), vec![16]);
    assert_eq!(
        references("// (erratum E1) and E21, not E0433x or 1E5 or DE12"),
        vec![1, 21]
    );
    assert_eq!(references("let e = E16; no comment"), Vec::<u32>::new());
    assert_eq!(
        references("// a rise of 1e-15 of E0 per step"),
        Vec::<u32>::new()
    );
}
