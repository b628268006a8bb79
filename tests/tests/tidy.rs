//! Architecture invariants that fail the build when they break
//! (rust-analyzer's tidy tests): the pure cores stay pure, and product
//! files stay small enough to read.

use std::fs;
use std::path::{Path, PathBuf};

/// The repository root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the tests crate sits in the workspace")
        .to_path_buf()
}

/// Every `.rs` file under `dir` (recursively), sorted.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries = fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display()));
        for entry in entries {
            let path = entry.expect("a directory entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// The code of a line, without its `//` comment.
fn code(line: &str) -> &str {
    line.split("//").next().unwrap_or("")
}

/// The modules that decide and must not do IO: they name neither Zenoh
/// nor Tokio (nor the Zenoh session helpers), so they run the same under
/// the pure runner, the lockstep mesh and a robot, and are tested without
/// a network.
const PURE: &[&str] = &[
    "agent/src/law",
    "agent/src/runtime",
    "agent/src/safety",
    "agent/src/step.rs",
    "agent/src/coupling.rs",
    "agent/src/kinematics.rs",
    "coordinator/src/acl.rs",
    "coordinator/src/clustering",
    "coordinator/src/election.rs",
    "coordinator/src/exposure.rs",
    "coordinator/src/mission",
    "coordinator/src/service.rs",
    "schemas/src",
    "simbridge/src/model",
    "simbridge/src/metrics",
    "simbridge/src/runner/sim",
    "simbridge/src/mesh/roster.rs",
    "simbridge/src/run_folder",
    "station/src/live/fleet.rs",
];

#[test]
fn the_pure_cores_import_neither_zenoh_nor_tokio() {
    let root = root();
    let mut offences = Vec::new();
    for entry in PURE {
        let path = root.join(entry);
        assert!(
            path.exists(),
            "{entry} is listed as pure but does not exist"
        );
        let files = if path.is_dir() {
            rust_files(&path)
        } else {
            vec![path]
        };
        for file in files {
            let text = fs::read_to_string(&file).expect("a readable source file");
            for (n, line) in text.lines().enumerate() {
                let c = code(line);
                let io = [
                    "zenoh::",
                    "tokio::",
                    "use zenoh",
                    "use tokio",
                    "coordinator::net",
                ]
                .iter()
                .any(|needle| c.contains(needle));
                if io {
                    let rel = file.strip_prefix(&root).unwrap_or(&file);
                    offences.push(format!("{}:{}: {}", rel.display(), n + 1, line.trim()));
                }
            }
        }
    }
    assert!(
        offences.is_empty(),
        "pure modules must do no IO; move this into a shell:\n{}",
        offences.join("\n")
    );
}

/// A file's product lines: everything before its `#[cfg(test)] mod
/// tests {` block (a `mod tests;` declaration does not count as one).
fn product_lines(text: &str) -> usize {
    let lines: Vec<&str> = text.lines().collect();
    for (i, pair) in lines.windows(2).enumerate() {
        if pair[0].trim() == "#[cfg(test)]" && pair[1].trim_start().starts_with("mod tests {") {
            return i;
        }
    }
    lines.len()
}

/// The workspace's crates (their folders), whose `src` the limits cover.
const CRATES: &[&str] = &[
    "agent",
    "coordinator",
    "schemas",
    "simbridge",
    "station",
    "tests",
];

#[test]
fn every_workspace_crate_is_checked() {
    // A new member of the workspace falls under the limits below too.
    let manifest = fs::read_to_string(root().join("Cargo.toml")).expect("the workspace manifest");
    let members = manifest
        .lines()
        .find_map(|l| l.trim().strip_prefix("members = ["))
        .expect("a one-line `members = [...]` in Cargo.toml");
    let mut members: Vec<&str> = members
        .trim_end_matches(']')
        .split(',')
        .map(|m| m.trim().trim_matches('"'))
        .filter(|m| !m.is_empty())
        .collect();
    members.sort_unstable();
    assert_eq!(
        members, CRATES,
        "tidy's CRATES must list every workspace member"
    );
}

/// The most product lines a file may have.
const MAX_LINES: usize = 600;

#[test]
fn no_product_file_grows_past_its_limit() {
    let root = root();
    let mut offences = Vec::new();
    for crate_dir in CRATES {
        let src = root.join(crate_dir).join("src");
        for file in rust_files(&src) {
            let rel = file
                .strip_prefix(&root)
                .expect("under the root")
                .to_string_lossy()
                .replace('\\', "/");
            let text = fs::read_to_string(&file).expect("a readable source file");
            let n = product_lines(&text);
            if n > MAX_LINES {
                offences.push(format!(
                    "{rel}: {n} product lines (limit {MAX_LINES}): split it by concern"
                ));
            }
        }
    }
    assert!(offences.is_empty(), "{}", offences.join("\n"));
}

#[test]
fn the_agents_mesh_shell_stays_thin() {
    // The shell declares, selects, executes outputs and tears down; the
    // decisions are the node's (agent/src/runtime/node).
    let dir = root().join("agent/src/mesh");
    let total: usize = rust_files(&dir)
        .iter()
        .map(|f| fs::read_to_string(f).expect("readable").lines().count())
        .sum();
    assert!(
        total <= 1200,
        "agent/src/mesh has {total} lines (at most 1,200)"
    );
}

/// The top-level module a file of `src` belongs to (`wire` for
/// `src/wire.rs`, `runner` for `src/runner/sim.rs`); `None` for the crate
/// root files.
fn top_module(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?;
    let first = rel
        .components()
        .next()?
        .as_os_str()
        .to_string_lossy()
        .into_owned();
    let name = first.trim_end_matches(".rs").to_owned();
    (!matches!(name.as_str(), "lib" | "main")).then_some(name)
}

/// The top-level modules `text` names through `crate::` (comments aside).
fn crate_refs(text: &str) -> std::collections::BTreeSet<String> {
    let mut out = std::collections::BTreeSet::new();
    for line in text.lines() {
        let mut rest = code(line);
        while let Some(i) = rest.find("crate::") {
            let tail = &rest[i + "crate::".len()..];
            let name: String = tail
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.insert(name);
            }
            rest = tail;
        }
    }
    out
}

#[test]
fn no_two_modules_of_a_crate_import_each_other() {
    use std::collections::{BTreeMap, BTreeSet};
    let root = root();
    let mut cycles = Vec::new();
    for crate_dir in CRATES {
        let src = root.join(crate_dir).join("src");
        let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for file in rust_files(&src) {
            let Some(from) = top_module(&src, &file) else {
                continue;
            };
            let text = fs::read_to_string(&file).expect("readable");
            let entry = edges.entry(from.clone()).or_default();
            for to in crate_refs(&text) {
                if to != from {
                    entry.insert(to);
                }
            }
        }
        // A cycle: a module that reaches itself again.
        for start in edges.keys() {
            let mut stack: Vec<(String, Vec<String>)> = vec![(start.clone(), vec![start.clone()])];
            let mut seen = BTreeSet::new();
            while let Some((at, path)) = stack.pop() {
                for next in edges.get(&at).into_iter().flatten() {
                    if next == start {
                        let mut cycle = path.clone();
                        cycle.push(start.clone());
                        cycles.push(format!("{crate_dir}: {}", cycle.join(" -> ")));
                    } else if edges.contains_key(next) && seen.insert(next.clone()) {
                        let mut p = path.clone();
                        p.push(next.clone());
                        stack.push((next.clone(), p));
                    }
                }
            }
        }
    }
    cycles.sort();
    cycles.dedup();
    assert!(
        cycles.is_empty(),
        "module import cycles (move the shared part into a module both use):\n{}",
        cycles.join("\n")
    );
}
