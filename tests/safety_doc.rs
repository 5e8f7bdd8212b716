//! `docs/safety.md` is the table the fault-injection tests walk: every row
//! names the test that injects its bad input, and that test must exist.

use std::path::Path;

/// The rows of the matrix: each row's cells.
fn rows(doc: &str) -> Vec<Vec<String>> {
    let start = doc
        .find("## The matrix")
        .expect("docs/safety.md has a section `## The matrix`");
    doc[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2) // the header and its rule
        .map(|l| {
            l.trim()
                .trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

/// Whether `source` has `fn name(` under a `#[test]` attribute (other
/// attributes, such as `#[ignore]`, may sit between them).
fn has_test(source: &str, name: &str) -> bool {
    let lines: Vec<&str> = source.lines().collect();
    lines.iter().enumerate().any(|(i, l)| {
        let t = l.trim_start();
        (t.starts_with(&format!("fn {name}(")) || t.starts_with(&format!("async fn {name}(")))
            && lines[..i]
                .iter()
                .rev()
                .take_while(|p| p.trim_start().starts_with("#["))
                .any(|p| p.trim() == "#[test]")
    })
}

#[test]
fn every_row_of_the_safety_table_names_a_test_that_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("docs/safety.md")).expect("docs/safety.md");
    let rows = rows(&doc);
    assert!(rows.len() >= 8, "only {} rows", rows.len());
    let mut missing = Vec::new();
    for row in &rows {
        assert_eq!(row.len(), 7, "a row with {} cells: {row:?}", row.len());
        let cell = row[6].trim_matches('`');
        let Some((file, name)) = cell.split_once("::") else {
            missing.push(format!("{row:?}: no `path::function` in the test column"));
            continue;
        };
        match std::fs::read_to_string(root.join(file)) {
            Ok(source) if has_test(&source, name) => {}
            Ok(_) => missing.push(format!("{file} has no #[test] fn {name}")),
            Err(e) => missing.push(format!("{file}: {e}")),
        }
    }
    assert!(
        missing.is_empty(),
        "rows without a test:\n{}",
        missing.join("\n")
    );
}

#[test]
fn the_row_check_finds_a_missing_test() {
    let doc = "## The matrix\n\n| a | b | c | d | e | f | test |\n| - | - | - | - | - | - | - |\n\
               | x | y | z | w | v | u | `tests/safety_doc.rs::no_such_test` |\n";
    let rows = rows(doc);
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0][6], "`tests/safety_doc.rs::no_such_test`");
    let this = include_str!("safety_doc.rs");
    assert!(!has_test(this, "no_such_test"));
    assert!(has_test(this, "the_row_check_finds_a_missing_test"));
    assert!(!has_test(this, "rows"), "a helper is not a test");
}
