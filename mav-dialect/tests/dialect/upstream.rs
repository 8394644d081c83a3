//! Where the mavlink crate's own copy of the MAVLink XML lives (its package ships
//! message_definitions/v1.0), and a minimal reader of message ids and includes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The mavlink crate's message_definitions/v1.0 in cargo's registry (the crate is a
/// dev-dependency, so cargo has unpacked it). MAVLINK_DEFINITIONS_DIR overrides the search.
pub fn mavlink_crate_definitions() -> PathBuf {
    if let Some(dir) = std::env::var_os("MAVLINK_DEFINITIONS_DIR") {
        return PathBuf::from(dir);
    }
    let cargo_home = std::env::var_os("CARGO_HOME").map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(std::env::var_os("HOME").expect("HOME or CARGO_HOME must be set"))
            .join(".cargo")
    });
    let registry = cargo_home.join("registry").join("src");
    let mut found: Vec<PathBuf> = std::fs::read_dir(&registry)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", registry.display()))
        .filter_map(Result::ok)
        .flat_map(|index| {
            std::fs::read_dir(index.path()).into_iter().flatten().filter_map(Result::ok)
        })
        .map(|entry| entry.path())
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("mavlink-0.21."))
        })
        .map(|p| p.join("mavlink").join("message_definitions").join("v1.0"))
        .filter(|p| p.join("common.xml").is_file())
        .collect();
    found.sort();
    found.pop().unwrap_or_else(|| {
        panic!("the mavlink 0.21 crate's message_definitions are not in {}", registry.display())
    })
}

/// This crate's message_definitions directory.
pub fn our_definitions() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("message_definitions")
}

/// Message id -> (name, file) for `file` and everything it includes, recursively.
pub fn message_ids(dir: &Path, file: &str) -> BTreeMap<u32, Vec<(String, String)>> {
    let mut ids = BTreeMap::new();
    let mut seen = Vec::new();
    collect(dir, file, &mut ids, &mut seen);
    ids
}

fn collect(
    dir: &Path,
    file: &str,
    ids: &mut BTreeMap<u32, Vec<(String, String)>>,
    seen: &mut Vec<String>,
) {
    if seen.iter().any(|f| f == file) {
        return;
    }
    seen.push(file.to_owned());
    let path = dir.join(file);
    let xml = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    for include in between_all(&xml, "<include>", "</include>") {
        collect(dir, include.trim(), ids, seen);
    }
    for tag in between_all(&xml, "<message ", ">") {
        let id = attribute(tag, "id").and_then(|v| v.parse::<u32>().ok());
        let name = attribute(tag, "name");
        if let (Some(id), Some(name)) = (id, name) {
            ids.entry(id).or_default().push((name.to_owned(), file.to_owned()));
        }
    }
}

fn between_all<'a>(text: &'a str, open: &str, close: &str) -> Vec<&'a str> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(start) = rest.find(open) {
        let after = &rest[start + open.len()..];
        let Some(end) = after.find(close) else { break };
        out.push(&after[..end]);
        rest = &after[end + close.len()..];
    }
    out
}

fn attribute<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!("{name}=\"");
    let start = tag.find(&key)? + key.len();
    let len = tag[start..].find('"')?;
    Some(&tag[start..start + len])
}
