//! README's tables that come from runs of `bbr sim` are what a fresh run
//! gives (issue 21): a change that moves a figure fails here until
//! `cargo run --release --example readme_tables` writes the table again.

#[path = "support/readme_tables.rs"]
mod readme_tables;

#[test]
fn readmes_generated_tables_are_what_the_runs_give() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let tables = readme_tables::tables().unwrap();
    assert_eq!(tables.len(), 2);
    for t in &tables {
        let committed = readme_tables::current(&readme, t.name).unwrap();
        assert_eq!(
            committed, t.markdown,
            "README's table {} differs from a fresh run's: \
             cargo run --release --example readme_tables",
            t.name
        );
    }
}

#[test]
fn splice_replaces_only_between_the_markers() {
    let readme = "a\n<!-- table x: made by cargo run --example readme_tables -->\n| old |\n<!-- end table x -->\nb\n";
    let t = readme_tables::Table {
        name: "x",
        markdown: "| new |".into(),
    };
    let out = readme_tables::splice(readme, &[t]).unwrap();
    assert_eq!(
        out,
        "a\n<!-- table x: made by cargo run --example readme_tables -->\n| new |\n<!-- end table x -->\nb\n"
    );
    assert!(readme_tables::current("no markers", "x").is_err());
}
