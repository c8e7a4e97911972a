//! The server's layout as a contract: its top-level modules depend on each
//! other without a cycle (so each can be read, and tested, from the bottom
//! up), and a station hands the database only to tasks and its recorder.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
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

/// Each library module (a folder or a file under `src/`) and the other
/// library modules its code names as `crate::…`.
fn dependencies() -> BTreeMap<String, BTreeSet<String>> {
    let mut graph = BTreeMap::new();
    for e in std::fs::read_dir(src()).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_stem().unwrap().to_string_lossy().to_string();
        // The binary's modules and the two roots are not library modules.
        if ["lib", "main", "cli"].contains(&name.as_str()) {
            continue;
        }
        let mut files = Vec::new();
        if p.is_dir() {
            rust_files(&p, &mut files);
        } else {
            files.push(p.clone());
        }
        let mut deps = BTreeSet::new();
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            for (i, _) in text.match_indices("crate::") {
                let rest = &text[i + "crate::".len()..];
                let dep: String = rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                if !dep.is_empty() && dep != name {
                    deps.insert(dep);
                }
            }
        }
        graph.insert(name, deps);
    }
    graph
}

#[test]
fn the_modules_depend_on_each_other_without_a_cycle() {
    let graph = dependencies();
    for m in ["station", "records", "analysis", "api", "auth", "device", "pipeline", "sim"] {
        assert!(graph.contains_key(m), "src/{m} is where the README says it is: {graph:?}");
    }
    for (m, deps) in &graph {
        for d in deps {
            assert!(graph.contains_key(d), "{m} names crate::{d}, which is not a module");
        }
    }
    // Kahn's algorithm: what is left once every module whose dependencies
    // are all placed has been placed is a cycle.
    let mut placed: Vec<String> = Vec::new();
    while placed.len() < graph.len() {
        let next: Vec<String> = graph
            .iter()
            .filter(|(m, deps)| !placed.contains(m) && deps.iter().all(|d| placed.contains(d)))
            .map(|(m, _)| m.clone())
            .collect();
        let left: BTreeMap<_, _> = graph.iter().filter(|(m, _)| !placed.contains(m)).collect();
        assert!(!next.is_empty(), "a cycle among {left:?}");
        placed.extend(next);
    }
    println!("from the bottom up: {}", placed.join(" → "));
    // The layers the layout means: nothing below the station knows it, the
    // records know nothing of what is computed from them.
    for low in ["pipeline", "records", "device", "clock", "json"] {
        for high in ["station", "api", "analysis", "sim"] {
            assert!(!graph[low].contains(high), "{low} must not depend on {high}");
        }
    }
}

#[test]
fn a_station_never_awaits_the_database_itself() {
    let mut files = Vec::new();
    rust_files(&src().join("station"), &mut files);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for (n, line) in text.lines().enumerate() {
            if let Some(i) = line.find("self.store.") {
                assert!(
                    line[i..].starts_with("self.store.clone()"),
                    "{}:{}: the hub uses its store only to hand it to a task or a recorder: {line}",
                    f.display(),
                    n + 1
                );
            }
        }
    }
}
