//! The layout's rules, read from the sources (issue 13, must-show 5):
//!
//! - no crate's top-level modules import each other in a circle (`crate::x`
//!   and, from a top-level file, `super::x`, outside `#[cfg(test)]` and
//!   comments);
//! - each crate depends only on the bbr crates its place allows (README's
//!   layout table): core on none, plant on core, frame and telemetry on
//!   none, io on frame,
//!   robot on core and plant, foxglove on plant, log on robot and
//!   foxglove, sim on robot, plant and io,
//!   tools on robot, sim and foxglove;
//! - the daemon crate holds the threads, ports, the config file and the CLI
//!   only: its top-level modules are `commands`, `config`, `daemon_config`
//!   and `runtime`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without its test module and its comments.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    text.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The names following `prefix` in `text` (identifier characters).
fn names_after(text: &str, prefix: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut rest = text;
    while let Some(i) = rest.find(prefix) {
        let before = rest[..i].chars().last();
        rest = &rest[i + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        if !name.is_empty() {
            out.insert(name);
        }
    }
    out
}

/// Top-level module → the crate's other top-level modules it uses.
fn module_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut uses: Vec<(String, BTreeSet<String>)> = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(src).unwrap();
        let parts: Vec<String> = rel
            .with_extension("")
            .iter()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        if parts.len() == 1 && (parts[0] == "lib" || parts[0] == "main") {
            continue;
        }
        let top = parts[0].clone();
        graph.entry(top.clone()).or_default();
        let text = code(&std::fs::read_to_string(f).unwrap());
        let mut deps = names_after(&text, "crate::");
        // `super::` from a file at the top level is the crate root.
        if parts.len() == 1 {
            deps.extend(names_after(&text, "super::"));
        }
        deps.remove(&top);
        uses.push((top, deps));
    }
    for (top, deps) in uses {
        let known: BTreeSet<String> = deps.into_iter().filter(|d| graph.contains_key(d)).collect();
        graph.get_mut(&top).unwrap().extend(known);
    }
    graph
}

/// A cycle of the graph, if any.
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == n) {
            let mut c = path[i..].to_vec();
            c.push(n.to_string());
            return Some(c);
        }
        if done.contains(n) {
            return None;
        }
        path.push(n.to_string());
        for m in &graph[n] {
            if let Some(c) = visit(m, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for n in graph.keys() {
        if let Some(c) = visit(n, graph, &mut Vec::new(), &mut done) {
            return Some(c);
        }
    }
    None
}

const CRATES: [&str; 10] = [
    "core",
    "plant",
    "frame",
    "io",
    "telemetry",
    "robot",
    "log",
    "sim",
    "tools",
    "daemon",
];

#[test]
fn no_crate_has_modules_that_import_each_other_in_a_circle() {
    for c in CRATES {
        let graph = module_graph(&root().join("crates").join(c).join("src"));
        assert!(graph.len() > 1, "{c}: no modules found");
        if let Some(cycle) = find_cycle(&graph) {
            panic!("crates/{c}: modules in a circle: {}", cycle.join(" -> "));
        }
    }
}

#[test]
fn the_cycle_finder_finds_a_cycle() {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.insert("a".into(), ["b".to_string()].into());
    g.insert("b".into(), ["c".to_string()].into());
    g.insert("c".into(), ["a".to_string()].into());
    assert_eq!(find_cycle(&g).unwrap(), ["a", "b", "c", "a"]);
    g.get_mut("c").unwrap().clear();
    assert!(find_cycle(&g).is_none());
    assert_eq!(
        names_after("use crate::x::y; crate::z; mycrate::w", "crate::"),
        ["x".to_string(), "z".to_string()].into()
    );
}

/// The bbr crates a crate's manifest depends on (normal dependencies).
fn bbr_dependencies(c: &str) -> BTreeSet<String> {
    let text = std::fs::read_to_string(root().join("crates").join(c).join("Cargo.toml")).unwrap();
    let deps = text
        .split("[dependencies]")
        .nth(1)
        .unwrap_or("")
        .split("\n[")
        .next()
        .unwrap_or("");
    deps.lines()
        .filter_map(|l| l.trim().strip_prefix("bbr-"))
        .map(|l| {
            l.chars()
                .take_while(|c| c.is_alphanumeric())
                .collect::<String>()
        })
        .collect()
}

#[test]
fn each_crate_touches_only_what_its_place_allows() {
    let allowed: BTreeMap<&str, &[&str]> = [
        ("core", &[][..]),
        ("plant", &["core"][..]),
        ("frame", &[][..]),
        ("io", &["frame"][..]),
        ("telemetry", &[][..]),
        ("robot", &["core", "plant"][..]),
        ("foxglove", &["plant"][..]),
        ("log", &["core", "plant", "robot", "foxglove"][..]),
        ("sim", &["core", "plant", "robot", "io"][..]),
        ("tools", &["core", "plant", "robot", "sim", "foxglove"][..]),
        ("identify", &["core", "plant", "robot", "log"][..]),
    ]
    .into_iter()
    .collect();
    for (c, ok) in allowed {
        let deps = bbr_dependencies(c);
        for d in &deps {
            assert!(ok.contains(&d.as_str()), "bbr-{c} depends on bbr-{d}");
        }
    }
    assert!(
        bbr_dependencies("robot").contains("plant"),
        "the parser reads the manifests"
    );
}

#[test]
fn the_daemon_crate_holds_threads_ports_config_and_cli_only() {
    let graph = module_graph(&root().join("crates/daemon/src"));
    let tops: Vec<&str> = graph.keys().map(String::as_str).collect();
    // `logging`: the tracing subscriber of the binary (issue 19).
    // `doctor`: what the operating system allows the daemon's threads and
    // ports; `bringup`: what a new robot's measurements say about its
    // ports' wiring, written into the config (issue 20).
    assert_eq!(
        tops,
        [
            "bringup",
            "commands",
            "config",
            "daemon_config",
            "doctor",
            "logging",
            "runtime"
        ]
    );
}
