//! Every quantitative claim of README and the docs is mapped to what holds
//! it (issue 21, must-show 1).
//!
//! The documents are cut into passages: a paragraph, a list item, a table
//! row or a heading (code blocks and inline code are not prose and are left
//! out). A passage is quantitative when it states a figure: a number with a
//! decimal point or an exponent, a percentage, or a number with a unit
//! (`3.75 N m`, `200 Hz`, `20°`, `10 µm`, …); a plain count ("16 cases",
//! "2000 samples") and references ("Sec. 4.2.1", "Eq. 4.12", "E16") are not.
//!
//! The ledgers, `docs/claims/*.toml` (each names its document; a document
//! may have several), have entries that name
//! a passage by a piece of its text, the files that hold it (a test, a
//! benchmark, or for a specified figure the source that defines it) and the
//! strings that must stand in those files (the asserted bound, the test's
//! name): a figure is held where a test asserts it, and the ledger says
//! where. The test fails
//! - on a quantitative passage that no entry's text falls in, naming it;
//! - on an entry whose text is in no passage (the text moved on, the entry
//!   did not);
//! - on a file that does not exist, or a `holds` string that is in none of
//!   the entry's files.
//!
//! `kind = "measured"` marks a passage that reports a measurement of this
//! machine (timings): its files must include the benchmark (`benches/`) or
//! the ignored run (`#[ignore]`) that makes it, and the text must say when
//! or where it was measured.

use std::path::Path;

/// The documents whose claims are mapped.
const DOCUMENTS: &[&str] = &[
    "README.md",
    "docs/safety.md",
    "docs/protocol.md",
    "docs/thesis-errata.md",
    "crates/frame/README.md",
    "crates/io/README.md",
];

/// Where the ledgers are.
const LEDGERS: &str = "docs/claims";

/// Units a figure may carry, longest first so that `ms` is not read as `m`.
const UNITS: &[&str] = &[
    "rad/s²", "rad/s", "m/s²", "m/s", "°/s²", "°/s", "N m", "kg m²", "kg", "µs", "ms", "ns", "µm",
    "mm", "cm", "km", "MHz", "kHz", "Hz", "dB", "MiB", "GiB", "KiB", "kB", "MB", "bytes", "byte",
    "baud", "Bd", "mA", "A", "V", "W", "%", "°", "×", "x", "s", "m", "g", "K", "N",
];

/// Words after which a number is a reference, not a figure.
const REFERENCE_WORDS: &[&str] = &[
    "Sec.",
    "Sec",
    "Section",
    "Sections",
    "Eq.",
    "Eqs.",
    "Fig.",
    "Figs.",
    "Figure",
    "Table",
    "Tables",
    "chapter",
    "chapters",
    "Chapter",
    "issue",
    "issues",
    "Ex.",
    "Example",
    "step",
    "steps",
    "stop",
    "session",
    "version",
    "v",
    "A.",
    "p.",
    "page",
    "pages",
    "Appendix",
    "rust-version",
    "Rust",
    "iceoryx2",
    "mcap",
    "foxglove",
    "nalgebra",
    "criterion",
    "clarabel",
    "Rev.",
    "rev",
    "row",
    "rows",
    "E",
];

#[derive(Debug, serde::Deserialize)]
struct Ledger {
    doc: String,
    #[serde(default)]
    claim: Vec<Entry>,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    /// A piece of the passage's text, as it stands in the document.
    text: String,
    /// The files (paths from the repository's root) that hold it.
    held_by: Vec<String>,
    /// Strings each of which stands in at least one of `held_by`.
    holds: Vec<String>,
    /// `test` (the default) or `measured`.
    #[serde(default)]
    kind: Option<String>,
}

/// A document cut into passages (line number, text joined by spaces).
fn passages(text: &str) -> Vec<(usize, String)> {
    let mut out: Vec<(usize, String)> = Vec::new();
    let mut current: Option<(usize, String)> = None;
    let mut fenced = false;
    let mut indented_code = false;
    let mut previous_blank = true;
    let flush = |current: &mut Option<(usize, String)>, out: &mut Vec<(usize, String)>| {
        if let Some(p) = current.take() {
            out.push(p);
        }
    };
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        let trimmed = line.trim_start();
        if trimmed.starts_with("```") {
            flush(&mut current, &mut out);
            fenced = !fenced;
            previous_blank = false;
            continue;
        }
        if fenced {
            continue;
        }
        if line.trim().is_empty() {
            flush(&mut current, &mut out);
            indented_code = false;
            previous_blank = true;
            continue;
        }
        // An indented code block: four spaces after a blank line, outside
        // a list item's continuation.
        if (previous_blank && line.starts_with("    ") && current.is_none()) || indented_code {
            indented_code = true;
            previous_blank = false;
            continue;
        }
        previous_blank = false;
        let starts_item = trimmed.starts_with("- ")
            || trimmed.starts_with("* ")
            || trimmed.starts_with('#')
            || trimmed.starts_with('|')
            || trimmed.starts_with('>')
            || trimmed
                .split_once(". ")
                .is_some_and(|(k, _)| !k.is_empty() && k.chars().all(|c| c.is_ascii_digit()));
        if starts_item {
            flush(&mut current, &mut out);
            if trimmed.starts_with('|') {
                // A table row is a passage of its own (the separator is none).
                if !trimmed.chars().all(|c| "|-: ".contains(c)) {
                    out.push((n, trimmed.to_string()));
                }
                continue;
            }
            current = Some((n, trimmed.to_string()));
            if trimmed.starts_with('#') {
                flush(&mut current, &mut out);
            }
            continue;
        }
        match &mut current {
            Some((_, p)) => {
                p.push(' ');
                p.push_str(trimmed);
            }
            None => current = Some((n, trimmed.to_string())),
        }
    }
    flush(&mut current, &mut out);
    out
}

/// The passage without its inline code spans and link targets.
fn prose(passage: &str) -> String {
    let mut out = String::new();
    let mut in_code = false;
    let mut chars = passage.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '`' {
            in_code = !in_code;
            out.push(' ');
            continue;
        }
        if in_code {
            continue;
        }
        // A link's target: `](...)`.
        if c == ']' && chars.peek() == Some(&'(') {
            for d in chars.by_ref() {
                if d == ')' {
                    break;
                }
            }
            out.push(' ');
            continue;
        }
        out.push(c);
    }
    out
}

/// The figures a passage states (empty: not quantitative).
fn figures(passage: &str) -> Vec<String> {
    let text = prose(passage);
    let chars: Vec<char> = text.chars().collect();
    let mut found = Vec::new();
    // Where the last reference ended: a number that follows it after only
    // a list separator ("Fig. 4.2, 4.8, 4.30-4.33", "Eq. 4.34 and 4.36") is
    // a reference too.
    let mut reference_end: Option<usize> = None;
    let mut i = 0;
    while i < chars.len() {
        let starts = chars[i].is_ascii_digit()
            && (i == 0 || !(chars[i - 1].is_alphanumeric() || chars[i - 1] == '_'));
        if !starts {
            i += 1;
            continue;
        }
        let start = i;
        while i < chars.len() && chars[i].is_ascii_digit() {
            i += 1;
        }
        let mut decimal = false;
        if i + 1 < chars.len() && chars[i] == '.' && chars[i + 1].is_ascii_digit() {
            decimal = true;
            i += 1;
            while i < chars.len() && chars[i].is_ascii_digit() {
                i += 1;
            }
        }
        // A dotted section number (4.2.1) or a dotted version is a reference.
        if i + 1 < chars.len() && chars[i] == '.' && chars[i + 1].is_ascii_digit() {
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            reference_end = Some(i);
            continue;
        }
        if i + 1 < chars.len()
            && chars[i] == 'e'
            && (chars[i + 1].is_ascii_digit() || chars[i + 1] == '-')
        {
            decimal = true;
            i += 1;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '-') {
                i += 1;
            }
        }
        let number: String = chars[start..i].iter().collect();
        // The word before: a reference word makes the number a reference.
        let before: String = chars[..start].iter().collect();
        let word = before
            .trim_end()
            .rsplit(|c: char| c.is_whitespace() || c == '(')
            .next()
            .unwrap_or("");
        let continues_a_list = reference_end.is_some_and(|end| {
            let between: String = chars[end..start].iter().collect();
            ["-", "–", ", ", " and ", " or ", " to "].contains(&between.as_str())
        });
        if REFERENCE_WORDS.contains(&word)
            || word.ends_with('E') && word.len() == 1
            || continues_a_list
        {
            reference_end = Some(i);
            continue;
        }
        let rest: String = chars[i..].iter().take(8).collect();
        let after_space = rest.strip_prefix(' ').unwrap_or(&rest);
        let unit = UNITS.iter().find(|u| {
            after_space.starts_with(*u)
                && after_space[u.len()..]
                    .chars()
                    .next()
                    .is_none_or(|c| !c.is_alphanumeric())
        });
        if decimal || unit.is_some() {
            found.push(format!("{number}{}", unit.map_or("", |u| u)));
        }
    }
    found
}

fn read(root: &Path, path: &str) -> String {
    std::fs::read_to_string(root.join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

#[test]
fn the_passage_splitter_and_the_figure_finder_read_markdown_as_meant() {
    let doc = "# Title 2\n\nA paragraph with 3.75 N m\nand 200 Hz.\n\n- an item, 16 cases\n- Sec. 4.2.1 and Eq. 4.12, E16, Fig. 4.2, 4.8, 4.30-4.33 and 6.10\n\n    cargo run -- --duration 10.5\n\n| a | 0.29° |\n| --- | --- |\n\n```\n1.5 s\n```\nText `code 2.5 s` [link](docs/a1.5.md) 10 µm, 5%, 12×\n";
    let p = passages(doc);
    let texts: Vec<&str> = p.iter().map(|(_, t)| t.as_str()).collect();
    assert_eq!(
        texts,
        [
            "# Title 2",
            "A paragraph with 3.75 N m and 200 Hz.",
            "- an item, 16 cases",
            "- Sec. 4.2.1 and Eq. 4.12, E16, Fig. 4.2, 4.8, 4.30-4.33 and 6.10",
            "| a | 0.29° |",
            "Text `code 2.5 s` [link](docs/a1.5.md) 10 µm, 5%, 12×",
        ]
    );
    assert_eq!(figures(texts[1]), ["3.75N m", "200Hz"]);
    assert!(figures(texts[2]).is_empty());
    assert!(figures(texts[3]).is_empty());
    assert_eq!(figures(texts[4]), ["0.29°"]);
    assert_eq!(figures(texts[5]), ["10µm", "5%", "12×"]);
}

#[test]
fn every_quantitative_claim_of_readme_and_the_docs_has_a_ledger_entry() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut problems = Vec::new();
    let mut mapped = 0;
    let mut ledgers: Vec<(String, Ledger)> = Vec::new();
    let mut files: Vec<_> = std::fs::read_dir(root.join(LEDGERS))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    for f in files {
        let name = format!("{LEDGERS}/{}", f.file_name().unwrap().to_string_lossy());
        let ledger: Ledger =
            toml::from_str(&read(root, &name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            DOCUMENTS.contains(&ledger.doc.as_str()),
            "{name}: doc {} is not one of {DOCUMENTS:?}",
            ledger.doc
        );
        ledgers.push((name, ledger));
    }
    for doc in DOCUMENTS {
        let text = read(root, doc);
        let passages = passages(&text);
        let entries: Vec<(&str, &Entry)> = ledgers
            .iter()
            .filter(|(_, l)| l.doc == *doc)
            .flat_map(|(n, l)| l.claim.iter().map(move |e| (n.as_str(), e)))
            .collect();
        // Every entry names a passage, its files exist and hold its strings.
        for (ledger_path, e) in &entries {
            if !passages.iter().any(|(_, p)| p.contains(&e.text)) {
                problems.push(format!(
                    "{ledger_path}: the entry \"{}\" is in no passage of {doc}",
                    e.text
                ));
            }
            let kind = e.kind.as_deref().unwrap_or("test");
            if !["test", "measured"].contains(&kind) {
                problems.push(format!("{ledger_path}: \"{}\": kind {kind}", e.text));
            }
            if e.held_by.is_empty() || e.holds.is_empty() {
                problems.push(format!(
                    "{ledger_path}: \"{}\" names no file or nothing it holds",
                    e.text
                ));
            }
            let mut contents = Vec::new();
            for f in &e.held_by {
                match std::fs::read_to_string(root.join(f)) {
                    Ok(c) => contents.push(c),
                    Err(_) => {
                        problems.push(format!("{ledger_path}: \"{}\": {f} does not exist", e.text))
                    }
                }
            }
            for h in &e.holds {
                if !contents.iter().any(|c| c.contains(h.as_str())) {
                    problems.push(format!(
                        "{ledger_path}: \"{}\": \"{h}\" is in none of {:?}",
                        e.text, e.held_by
                    ));
                }
            }
            if kind == "measured"
                && !e
                    .held_by
                    .iter()
                    .zip(&contents)
                    .any(|(f, c)| f.contains("benches/") || c.contains("#[ignore"))
            {
                problems.push(format!(
                    "{ledger_path}: \"{}\" is a measurement but names no benchmark or ignored run",
                    e.text
                ));
            }
        }
        // Every quantitative passage is named by an entry.
        for (line, p) in &passages {
            let figs = figures(p);
            if figs.is_empty() {
                continue;
            }
            if entries.iter().any(|(_, e)| p.contains(&e.text)) {
                mapped += 1;
            } else {
                let head: String = p.chars().take(90).collect();
                problems.push(format!(
                    "{doc}:{line}: no ledger entry for \"{head}\" (figures {figs:?})"
                ));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "{} problems:\n{}",
        problems.len(),
        problems.join("\n")
    );
    assert!(mapped > 100, "only {mapped} quantitative passages found");
}
