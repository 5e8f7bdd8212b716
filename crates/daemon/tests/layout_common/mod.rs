//! The shipped Foxglove layout (`config/foxglove/bbr.json`): its panels
//! and the topics they read.

use serde_json::Value;
use std::collections::BTreeSet;

/// The layout, parsed.
pub fn layout() -> Value {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/foxglove/bbr.json");
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// The panels the layout's tree places, each of which has its config.
pub fn panels(layout: &Value) -> Vec<String> {
    fn walk(node: &Value, out: &mut Vec<String>) {
        match node {
            Value::String(id) => out.push(id.clone()),
            Value::Object(m) => {
                for k in ["first", "second"] {
                    if let Some(n) = m.get(k) {
                        walk(n, out);
                    }
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(&layout["layout"], &mut out);
    for id in &out {
        assert!(layout["configById"].get(id).is_some(), "{id} has no config");
    }
    out
}

/// Every topic a panel of the layout reads.
pub fn topics(layout: &Value) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let topic_of = |path: &str| path.split('.').next().unwrap_or("").to_string();
    for id in panels(layout) {
        let c = &layout["configById"][&id];
        if let Some(t) = c["topics"].as_object() {
            out.extend(t.keys().cloned());
        }
        for p in c["paths"].as_array().into_iter().flatten() {
            out.insert(topic_of(p["value"].as_str().unwrap()));
        }
        if let Some(x) = c["xAxisPath"]["value"].as_str() {
            out.insert(topic_of(x));
        }
        if let Some(t) = c["topicToRender"].as_str() {
            out.insert(t.to_string());
        }
    }
    out
}
