//! The core crate's modules import each other without a cycle: every module
//! (one source file) can be read knowing only the modules below it.
//!
//! Reads the sources, resolves every path through `crate::`, `super::`,
//! `self::` or a child module's name to the file of the longest module it
//! names (a re-export in `mod.rs` counts as an import of `mod.rs`), and looks
//! for a cycle in that graph. Test modules count too. A module's paths to its
//! own descendants are not counted: a folder's `mod.rs` declares, uses and
//! re-exports its children, that is its interface; the children's paths to
//! their parent and everything across folders are.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::Path;

/// Module path (`["geometry", "rotation"]`) → source text, for every file.
fn modules(root: &Path) -> BTreeMap<Vec<String>, String> {
    let mut found = BTreeMap::new();
    let mut pending = vec![root.to_path_buf()];
    while let Some(dir) = pending.pop() {
        for entry in fs::read_dir(&dir).expect("a source folder") {
            let path = entry.expect("a folder entry").path();
            if path.is_dir() {
                pending.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let relative = path.strip_prefix(root).expect("inside the source folder");
            let mut names: Vec<String> = relative
                .iter()
                .map(|part| part.to_string_lossy().trim_end_matches(".rs").to_string())
                .collect();
            if matches!(names.last().map(String::as_str), Some("mod" | "lib")) {
                names.pop();
            }
            found.insert(names, fs::read_to_string(&path).expect("a source file"));
        }
    }
    found
}

/// The text without comments and the insides of string and char literals.
fn code_only(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            i += 2;
            while i + 1 < chars.len() && !(chars[i] == '*' && chars[i + 1] == '/') {
                i += 1;
            }
            i += 2;
        } else if c == '"' {
            i += 1;
            while i < chars.len() && chars[i] != '"' {
                i += if chars[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if c == '\'' && chars.get(i + 2) == Some(&'\'') {
            i += 3;
        } else if c == '\'' && next == Some('\\') {
            i += 2;
            while i < chars.len() && chars[i] != '\'' {
                i += 1;
            }
            i += 1;
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn is_word(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Every path in `code` written from the crate root, from a parent or from
/// the current module, made absolute. `module` is the file's module path;
/// inline modules (`mod tests { … }`) nest inside it.
fn absolute_paths(code: &str, module: &[String], all: &BTreeSet<Vec<String>>) -> Vec<Vec<String>> {
    // Tokens: words, `::`, braces, commas and `;`; `use` trees are expanded.
    let mut tokens: Vec<String> = Vec::new();
    let chars: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if is_word(c) {
            let start = i;
            while i < chars.len() && is_word(chars[i]) {
                i += 1;
            }
            tokens.push(chars[start..i].iter().collect());
        } else if c == ':' && chars.get(i + 1) == Some(&':') {
            tokens.push("::".into());
            i += 2;
        } else {
            if "{},;".contains(c) {
                tokens.push(c.to_string());
            } else if !c.is_whitespace() {
                tokens.push(" ".into());
            }
            i += 1;
        }
    }
    let mut paths = Vec::new();
    // The module each open brace belongs to: an inline `mod name {` opens a
    // child module, any other brace keeps the current one.
    let mut scopes: Vec<Vec<String>> = vec![module.to_vec()];
    let mut k = 0;
    while k < tokens.len() {
        let current = scopes.last().expect("the file's scope").clone();
        match tokens[k].as_str() {
            "{" => {
                let inline = k >= 2 && tokens[k - 2] == "mod";
                let mut inner = current.clone();
                if inline {
                    inner.push(tokens[k - 1].clone());
                }
                scopes.push(inner);
                k += 1;
                continue;
            }
            "}" => {
                scopes.pop();
                k += 1;
                continue;
            }
            _ => {}
        }
        let after_separator = k > 0 && tokens[k - 1] == "::";
        if after_separator || tokens.get(k + 1).map(String::as_str) != Some("::") {
            k += 1;
            continue;
        }
        let mut child = current.clone();
        child.push(tokens[k].clone());
        let is_root =
            matches!(tokens[k].as_str(), "crate" | "self" | "super") || all.contains(&child);
        if !is_root {
            k += 1;
            continue;
        }
        let is_use = k > 0 && tokens[k - 1] == "use";
        let (end, expanded) = expand(&tokens, k, current);
        paths.extend(expanded);
        k = if is_use { end } else { k + 1 };
    }
    paths
}

/// Expands the path starting at `tokens[k]` (a `use` tree or a plain path)
/// into absolute paths, `base` being the module it is written in; returns
/// where it ends.
fn expand(tokens: &[String], mut k: usize, mut base: Vec<String>) -> (usize, Vec<Vec<String>>) {
    let mut paths = Vec::new();
    loop {
        match tokens.get(k).map(String::as_str) {
            Some("crate") => base.clear(),
            Some("super") => {
                base.pop();
            }
            Some("self") => {}
            Some("{") => {
                k += 1;
                while let Some(token) = tokens.get(k) {
                    match token.as_str() {
                        "}" => return (k + 1, paths),
                        "," => k += 1,
                        _ => {
                            let (end, inner) = expand(tokens, k, base.clone());
                            if inner.is_empty() {
                                paths.push(base.clone());
                            }
                            paths.extend(inner);
                            k = end;
                        }
                    }
                }
                return (k, paths);
            }
            Some(word) if word.chars().all(is_word) => base.push(word.to_string()),
            _ => {
                paths.push(base);
                return (k, paths);
            }
        }
        if tokens.get(k + 1).map(String::as_str) == Some("::") {
            k += 2;
        } else {
            paths.push(base);
            return (k + 1, paths);
        }
    }
}

/// The longest prefix of `path` that is a module with a file.
fn owning_module(path: &[String], all: &BTreeSet<Vec<String>>) -> Vec<String> {
    (0..=path.len())
        .rev()
        .map(|n| path[..n].to_vec())
        .find(|prefix| all.contains(prefix))
        .unwrap_or_default()
}

fn name(module: &[String]) -> String {
    if module.is_empty() {
        "crate".into()
    } else {
        module.join("::")
    }
}

/// The first cycle found by a depth-first walk, as a list of modules.
fn find_cycle(graph: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Option<Vec<String>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        Open,
        Done,
    }
    fn visit(
        node: &Vec<String>,
        graph: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        marks: &mut BTreeMap<Vec<String>, Mark>,
        stack: &mut Vec<Vec<String>>,
    ) -> Option<Vec<String>> {
        marks.insert(node.clone(), Mark::Open);
        stack.push(node.clone());
        for next in graph.get(node).into_iter().flatten() {
            match marks.get(next) {
                Some(Mark::Open) => {
                    let from = stack.iter().position(|m| m == next).expect("on the stack");
                    let mut cycle: Vec<String> = stack[from..].iter().map(|m| name(m)).collect();
                    cycle.push(name(next));
                    return Some(cycle);
                }
                Some(Mark::Done) => {}
                None => {
                    if let Some(cycle) = visit(next, graph, marks, stack) {
                        return Some(cycle);
                    }
                }
            }
        }
        stack.pop();
        marks.insert(node.clone(), Mark::Done);
        None
    }
    let mut marks = BTreeMap::new();
    for node in graph.keys() {
        if !marks.contains_key(node) {
            if let Some(cycle) = visit(node, graph, &mut marks, &mut Vec::new()) {
                return Some(cycle);
            }
        }
    }
    None
}

fn import_graph(
    sources: &BTreeMap<Vec<String>, String>,
) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let all: BTreeSet<Vec<String>> = sources.keys().cloned().collect();
    sources
        .iter()
        .map(|(module, text)| {
            let targets = absolute_paths(&code_only(text), module, &all)
                .iter()
                .map(|path| owning_module(path, &all))
                .filter(|target| !target.starts_with(module))
                .collect();
            (module.clone(), targets)
        })
        .collect()
}

#[test]
fn the_core_modules_import_each_other_without_a_cycle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let sources = modules(&root);
    assert!(sources.len() > 20, "found only {} modules", sources.len());
    let graph = import_graph(&sources);
    if let Some(cycle) = find_cycle(&graph) {
        panic!("module import cycle: {}", cycle.join(" → "));
    }
}

#[test]
fn the_check_finds_a_cycle_across_folders_and_only_there() {
    let module = |path: &str| -> Vec<String> {
        path.split("::")
            .filter(|p| !p.is_empty())
            .map(String::from)
            .collect()
    };
    let sources: BTreeMap<Vec<String>, String> = [
        ("", "pub mod shapes; pub mod solve;"),
        (
            "shapes",
            "mod cube; pub use cube::Cube; // crate::solve in a comment\n\
             pub fn f() -> crate::solve::lu::Lu { todo!() }",
        ),
        (
            "shapes::cube",
            "use crate::solve::{self, lu::Lu};\nmod tests { use super::*; }",
        ),
        ("solve", "fn f() { let s = \"crate::shapes\"; }"),
        (
            "solve::lu",
            "pub struct Lu; fn g() { super::super::shapes::Cube::new(); }",
        ),
    ]
    .into_iter()
    .map(|(path, text)| (module(path), text.to_string()))
    .collect();
    let graph = import_graph(&sources);
    let edges = |path: &str| graph[&module(path)].clone();
    // A folder's paths to its children do not count; a `use` tree counts
    // each of its leaves; comments, strings and a test module's `super` do
    // not lead anywhere else.
    assert_eq!(edges("shapes"), [module("solve::lu")].into());
    assert_eq!(
        edges("shapes::cube"),
        [module("solve"), module("solve::lu")].into()
    );
    assert_eq!(edges("solve"), BTreeSet::new());
    assert_eq!(edges("solve::lu"), [module("shapes")].into());
    let cycle = find_cycle(&graph).expect("shapes → solve::lu → shapes");
    assert!(cycle.contains(&"solve::lu".to_string()), "{cycle:?}");
    let mut acyclic = sources.clone();
    acyclic.insert(module("solve::lu"), "pub struct Lu;".to_string());
    assert_eq!(find_cycle(&import_graph(&acyclic)), None);
}
