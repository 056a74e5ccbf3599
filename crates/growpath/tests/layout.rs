//! The crate's layout (ARCHITECTURE.md): one folder per layer, arrows only downwards.
//!
//! Reads the sources under `src/`, collects every module's references to other modules
//! (`crate::a::b`, `super::x`, and a `mod.rs`'s `child::` paths; comments and the unit-test module
//! that closes a file are left out), and checks that the module graph has no cycle and that a layer
//! uses only the layers below it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layers from the bottom up; a layer may use only those of lower rank (equal ranks are
/// independent of each other).
const LAYERS: [(&str, usize); 8] = [
    ("geometry", 0),
    ("robot", 1),
    ("path", 1),
    ("problem", 2),
    ("timing", 2),
    ("objective", 3),
    ("optimize", 4),
    ("search", 5),
];

type Module = Vec<String>;

fn source_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            source_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// `src/geometry/growth/mod.rs` -> `[geometry, growth]`; `src/lib.rs` -> `[]`.
fn module_of(src: &Path, file: &Path) -> Module {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Module = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib")) {
        parts.pop();
    }
    parts
}

/// The source without comments (line and block comments; string literals are kept as they are,
/// which is harmless here: no source string contains `crate::`).
fn without_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let bytes = text.as_bytes();
    let (mut i, mut depth) = (0, 0usize);
    while i < bytes.len() {
        if depth == 0 && bytes[i..].starts_with(b"//") {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
        } else if bytes[i..].starts_with(b"/*") {
            depth += 1;
            i += 2;
        } else if depth > 0 && bytes[i..].starts_with(b"*/") {
            depth -= 1;
            i += 2;
        } else {
            if depth == 0 {
                out.push(bytes[i] as char);
            }
            i += 1;
        }
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The paths `start::a::b::...` in `code` (the segments after `start`), `start` standing alone.
fn paths_after(code: &str, start: &str) -> Vec<Vec<String>> {
    let pattern = format!("{start}::");
    let mut found = Vec::new();
    for (at, _) in code.match_indices(&pattern) {
        let before = code[..at].chars().last();
        if before.is_some_and(|c| is_ident(c) || c == ':') {
            continue;
        }
        let mut segments = Vec::new();
        let mut rest = &code[at + pattern.len()..];
        loop {
            let len = rest.find(|c: char| !is_ident(c)).unwrap_or(rest.len());
            if len == 0 {
                break;
            }
            segments.push(rest[..len].to_string());
            rest = &rest[len..];
            match rest.strip_prefix("::") {
                Some(r) => rest = r,
                None => break,
            }
        }
        found.push(segments);
    }
    found
}

/// The longest prefix of `path` that is a module.
fn resolve(modules: &BTreeSet<Module>, path: &[String]) -> Option<Module> {
    (1..=path.len()).rev().map(|n| path[..n].to_vec()).find(|m| modules.contains(m))
}

fn dependency_graph() -> BTreeMap<Module, BTreeSet<Module>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    source_files(&src, &mut files);
    let modules: BTreeSet<Module> = files.iter().map(|f| module_of(&src, f)).collect();
    let mut graph = BTreeMap::new();
    for file in &files {
        let module = module_of(&src, file);
        if module.is_empty() {
            continue;
        }
        let code = without_comments(&std::fs::read_to_string(file).unwrap());
        let code = code.split("#[cfg(test)]").next().unwrap();
        let mut uses = BTreeSet::new();
        for path in paths_after(code, "crate") {
            uses.extend(resolve(&modules, &path));
        }
        let parent = &module[..module.len() - 1];
        for path in paths_after(code, "super") {
            let full: Module = parent.iter().cloned().chain(path).collect();
            uses.insert(resolve(&modules, &full).unwrap_or_else(|| parent.to_vec()));
        }
        // A folder module's children named by relative paths (`raycast::ray_cast`, `use closed_form::..`).
        for child in modules.iter().filter(|m| m.len() == module.len() + 1 && m.starts_with(&module)) {
            if !paths_after(code, child.last().unwrap()).is_empty() {
                uses.insert(child.clone());
            }
        }
        uses.retain(|m| *m != module && !m.is_empty());
        graph.insert(module, uses);
    }
    graph
}

fn rank(module: &Module) -> usize {
    LAYERS.iter().find(|(name, _)| *name == module[0]).unwrap_or_else(|| panic!("module {module:?} is in no layer of LAYERS")).1
}

#[test]
fn layers_use_only_the_layers_below_them() {
    let mut upward = Vec::new();
    for (module, uses) in dependency_graph() {
        for used in uses {
            if used[0] != module[0] && rank(&used) >= rank(&module) {
                upward.push(format!("{} -> {}", module.join("::"), used.join("::")));
            }
        }
    }
    assert!(upward.is_empty(), "arrows that do not go downwards: {upward:#?}");
}

#[test]
fn no_module_imports_form_a_cycle() {
    let graph = dependency_graph();
    // Depth-first search with colours; a grey node met again closes a cycle.
    fn visit<'a>(m: &'a Module, graph: &'a BTreeMap<Module, BTreeSet<Module>>, state: &mut BTreeMap<&'a Module, u8>, stack: &mut Vec<&'a Module>) -> Option<String> {
        match state.get(m) {
            Some(1) => {
                let from = stack.iter().position(|s| *s == m).unwrap();
                let cycle: Vec<String> = stack[from..].iter().chain([&m]).map(|s| s.join("::")).collect();
                return Some(cycle.join(" -> "));
            }
            Some(_) => return None,
            None => {}
        }
        state.insert(m, 1);
        stack.push(m);
        for next in graph.get(m).into_iter().flatten() {
            if let Some(cycle) = visit(next, graph, state, stack) {
                return Some(cycle);
            }
        }
        stack.pop();
        state.insert(m, 2);
        None
    }
    let mut state = BTreeMap::new();
    for m in graph.keys() {
        if let Some(cycle) = visit(m, &graph, &mut state, &mut Vec::new()) {
            panic!("import cycle: {cycle}");
        }
    }
}
