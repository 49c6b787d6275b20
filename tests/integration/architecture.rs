//! The shape of the library, checked from its source: no physics module imports the scene
//! configuration (`crate::config`), and the top-level modules of `src/` import each other
//! without a circle. Configuration sits on top and gathers the physics modules' own serde types
//! (`config/mod.rs` re-exports them); `setup` turns a scene into a world; the physics below
//! knows nothing of scene files.

use std::path::{Path, PathBuf};

/// The physics modules: files, or directories whose every file is part of the module.
const PHYSICS: [&str; 17] = [
    "boundary",
    "domain.rs",
    "kernel.rs",
    "lattice.rs",
    "neighbours.rs",
    "particles.rs",
    "parallel.rs",
    "operators.rs",
    "free_surface",
    "incompressibility.rs",
    "stabilisation.rs",
    "schemes",
    "stages.rs",
    "checkpoint.rs",
    "ppe",
    "world.rs",
    "error.rs",
];

fn rust_files(path: &Path) -> Vec<PathBuf> {
    if path.is_dir() {
        let mut files: Vec<PathBuf> =
            std::fs::read_dir(path).unwrap().flat_map(|e| rust_files(&e.unwrap().path())).collect();
        files.sort();
        files
    } else if path.extension().is_some_and(|e| e == "rs") {
        vec![path.to_path_buf()]
    } else {
        Vec::new()
    }
}

/// The lines of `source` that are code: comments dropped, the unit tests (`#[cfg(test)]` to
/// the end) left out.
fn code_lines(source: &str) -> Vec<(usize, String)> {
    let body = source.split("\n#[cfg(test)]").next().unwrap_or("");
    body.lines().enumerate().map(|(k, line)| (k + 1, line.split("//").next().unwrap_or("").to_string())).collect()
}

#[test]
fn no_physics_module_imports_the_scene_configuration() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut offending = Vec::new();
    let mut scanned = 0;
    for module in PHYSICS {
        let path = src.join(module);
        assert!(path.exists(), "{} is listed but does not exist", path.display());
        for file in rust_files(&path) {
            scanned += 1;
            let source = std::fs::read_to_string(&file).unwrap();
            for (line, code) in code_lines(&source) {
                if code.contains("crate::config") || code.contains("exisph::config") {
                    offending.push(format!("{}:{line}: {}", file.display(), code.trim()));
                }
            }
        }
    }
    assert!(scanned >= PHYSICS.len(), "scanned {scanned} files");
    assert!(offending.is_empty(), "physics modules import the configuration:\n{}", offending.join("\n"));
}

/// The top-level module a file of `src/` belongs to (`schemes/wcsph.rs` → `schemes`).
fn module_of(src: &Path, file: &Path) -> String {
    let relative = file.strip_prefix(src).unwrap();
    let first = relative.components().next().unwrap().as_os_str().to_string_lossy().to_string();
    first.trim_end_matches(".rs").to_string()
}

/// The modules `code` names as `crate::<module>`.
fn named_modules(code: &str) -> Vec<String> {
    code.match_indices("crate::")
        .filter(|(at, _)| !code[..*at].ends_with(|c: char| c.is_alphanumeric() || c == '_'))
        .map(|(at, _)| code[at + 7..].chars().take_while(|c| c.is_ascii_lowercase() || *c == '_').collect())
        .filter(|name: &String| !name.is_empty())
        .collect()
}

/// A circle in `graph` (module → the modules it imports), if there is one, as the path that
/// closes it: depth-first search with the modules on the current path marked.
fn find_circle(graph: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut std::collections::BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(k) = path.iter().position(|n| n == node) {
            let mut circle = path[k..].to_vec();
            circle.push(node.to_string());
            return Some(circle);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(circle) = visit(next, graph, path, done) {
                return Some(circle);
            }
        }
        path.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = std::collections::BTreeSet::new();
    graph.keys().find_map(|node| visit(node, graph, &mut Vec::new(), &mut done))
}

#[test]
fn the_modules_of_src_import_each_other_without_a_circle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut graph = std::collections::BTreeMap::<String, std::collections::BTreeSet<String>>::new();
    for file in rust_files(&src) {
        let module = module_of(&src, &file);
        if module == "lib" {
            continue;
        }
        let source = std::fs::read_to_string(&file).unwrap();
        let imports = graph.entry(module.clone()).or_default();
        for (_, code) in code_lines(&source) {
            imports.extend(named_modules(&code).into_iter().filter(|m| *m != module));
        }
    }
    assert!(graph.len() > 20, "found only {} modules", graph.len());
    assert!(graph["schemes"].contains("world"), "the scan misses imports: {:?}", graph["schemes"]);
    if let Some(circle) = find_circle(&graph) {
        panic!("an import circle in src/: {}", circle.join(" → "));
    }
}

#[test]
fn the_circle_check_finds_a_circle() {
    let edges = [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")];
    let mut graph = std::collections::BTreeMap::<String, std::collections::BTreeSet<String>>::new();
    for (from, to) in edges {
        graph.entry(from.to_string()).or_default().insert(to.to_string());
    }
    assert_eq!(find_circle(&graph), Some(vec!["a", "b", "c", "a"].into_iter().map(String::from).collect()));
    graph.get_mut("c").unwrap().remove("a");
    assert_eq!(find_circle(&graph), None);
    assert_eq!(named_modules("use crate::world::{World}; x = crate::ppe::Info;"), ["world", "ppe"]);
}

/// A scheme a scene file can choose is its own file under `src/schemes/` (state, plan and a
/// configuration implementing `SchemeConfig`) plus one line of the registry in
/// `src/schemes/mod.rs`: every configuration has its line, and the registry names no other.
#[test]
fn every_scheme_configuration_has_one_registry_line() {
    let schemes = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/schemes");
    let registry_source = std::fs::read_to_string(schemes.join("mod.rs")).unwrap();
    let start = registry_source.find("registry! {").expect("src/schemes/mod.rs invokes registry!");
    let end = start + registry_source[start..].find('}').unwrap();
    let registry: Vec<String> = registry_source[start..end]
        .lines()
        .filter_map(|line| line.trim().split_once('(').map(|(_, rest)| rest.trim_end_matches("),").to_string()))
        .collect();
    let mut configurations = Vec::new();
    for file in rust_files(&schemes) {
        let source = std::fs::read_to_string(&file).unwrap();
        let module = file.file_stem().unwrap().to_string_lossy().to_string();
        for (_, code) in code_lines(&source) {
            if let Some(rest) = code.trim().strip_prefix("impl SchemeConfig for ") {
                configurations.push(format!("{module}::{}", rest.trim_end_matches(" {")));
            }
        }
    }
    configurations.sort();
    let mut listed = registry.clone();
    listed.sort();
    assert!(configurations.len() >= 3, "found only {configurations:?}");
    assert_eq!(configurations, listed, "the registry is {registry:?}");
}
