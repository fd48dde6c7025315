//! The library's layers point one way: every `crate::<module>` path in
//! `src/<module>/` (outside comments, strings and `#[cfg(test)]` modules)
//! names a module of a lower layer than its own, so there is no import
//! cycle between the top-level modules. The layers are the crate docs'
//! diagram (`src/lib.rs`); a new module must be placed in one here.
//!
//! On failure the test prints every offending import with its file, and
//! the whole import graph.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Bottom first; a module may use the modules of the layers below its own.
const LAYERS: &[&[&str]] = &[
    &["fem", "math"],
    &["geometry", "mesher", "skeleton", "solver"],
    &["model"],
    &["body", "fibers", "posespace"],
    &["runtime"],
    &["record"],
    &["procedural"],
    &["groundtruth"],
    &["fit"],
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// `text` with comments, string and char literals blanked out (newlines kept).
fn strip(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        let rest = &text[i..];
        if rest.starts_with("//") {
            let end = rest.find('\n').map_or(b.len(), |n| i + n);
            i = end;
        } else if rest.starts_with("/*") {
            let end = rest.find("*/").map_or(b.len(), |n| i + n + 2);
            out.extend(text[i..end].chars().filter(|&c| c == '\n'));
            i = end;
        } else if let Some(hashes) = raw_string_start(rest) {
            let close = format!("\"{}", "#".repeat(hashes));
            let body = i + 2 + hashes;
            let end = text[body..].find(&close).map_or(b.len(), |n| body + n + close.len());
            out.extend(text[i..end].chars().filter(|&c| c == '\n'));
            out.push_str("\"\"");
            i = end;
        } else if b[i] == b'"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != b'"' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            out.extend(text[i..j.min(b.len())].chars().filter(|&c| c == '\n'));
            out.push_str("\"\"");
            i = (j + 1).min(b.len());
        } else if let Some(n) = (b[i] == b'\'').then(|| char_literal_len(rest)).flatten() {
            i += n;
            out.push_str("' '");
        } else {
            let c = rest.chars().next().unwrap_or(' ');
            out.push(c);
            i += c.len_utf8();
        }
    }
    out
}

/// `r"`, `r#"`, `br##"`…: the number of hashes.
fn raw_string_start(s: &str) -> Option<usize> {
    let s = s.strip_prefix('b').unwrap_or(s);
    let s = s.strip_prefix('r')?;
    let hashes = s.bytes().take_while(|&c| c == b'#').count();
    s[hashes..].starts_with('"').then_some(hashes)
}

/// Length of a char literal at the start of `s` (`'a'`, `'\n'`, `'\''`), or
/// `None` for a lifetime (`'a`).
fn char_literal_len(s: &str) -> Option<usize> {
    let mut chars = s.char_indices().skip(1);
    let (_, c) = chars.next()?;
    if c == '\\' {
        return s[2..].find('\'').map(|n| n + 3);
    }
    let (k, close) = chars.next()?;
    (close == '\'').then_some(k + 1)
}

/// `text` (stripped) without its `#[cfg(test)]` items (a module or a function).
fn without_tests(text: &str) -> String {
    let mut out = text.to_string();
    while let Some(at) = out.find("#[cfg(test)]") {
        let Some(open) = out[at..].find('{').map(|n| at + n) else {
            break;
        };
        let mut depth = 0;
        let mut end = out.len();
        for (k, c) in out[open..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = open + k + 1;
                        break;
                    }
                }
                _ => {}
            }
        }
        out.replace_range(at..end, "");
    }
    out
}

/// The top-level modules that `text` (stripped) names with `crate::`.
fn crate_paths(text: &str) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    let ident = |s: &str| -> String { s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect() };
    let mut rest = text;
    while let Some(at) = rest.find("crate::") {
        let before = rest[..at].chars().next_back();
        let after = &rest[at + "crate::".len()..];
        if before.is_none_or(|c| !(c.is_alphanumeric() || c == '_' || c == '$')) {
            if let Some(group) = after.strip_prefix('{') {
                // `crate::{a::x, b, c::{..}}`: the first name of every top-level item
                let mut depth = 0;
                let mut start = true;
                for (k, c) in group.char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' if depth == 0 => break,
                        '}' => depth -= 1,
                        ',' if depth == 0 => start = true,
                        c if start && (c.is_alphanumeric() || c == '_') => {
                            names.insert(ident(&group[k..]));
                            start = false;
                        }
                        _ => {}
                    }
                }
            } else {
                let name = ident(after);
                if !name.is_empty() {
                    names.insert(name);
                }
            }
        }
        rest = after;
    }
    names
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// (module, module it uses) -> the files that use it.
fn import_graph(src: &Path) -> BTreeMap<(String, String), BTreeSet<String>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut graph: BTreeMap<(String, String), BTreeSet<String>> = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(src).unwrap_or(&f).to_string_lossy().replace('\\', "/");
        let top = rel.split('/').next().unwrap_or("").trim_end_matches(".rs").to_string();
        if top == "lib" || top == "main" || top == "fit_command" {
            continue; // the crate root and the binary sit above every layer
        }
        let text = std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        for used in crate_paths(&without_tests(&strip(&text))) {
            if used != top {
                graph.entry((top.clone(), used)).or_default().insert(rel.clone());
            }
        }
    }
    graph
}

#[test]
fn every_import_points_down_the_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let graph = import_graph(&src);
    assert!(!graph.is_empty(), "no imports found under {}", src.display());
    let mut problems = Vec::new();
    let modules: BTreeSet<&String> = graph.keys().flat_map(|(a, b)| [a, b]).collect();
    for m in &modules {
        if layer_of(m).is_none() {
            problems.push(format!(
                "module '{m}' is in no layer (add it to LAYERS and to the crate docs)"
            ));
        }
    }
    for ((from, to), files) in &graph {
        if let (Some(a), Some(b)) = (layer_of(from), layer_of(to))
            && b >= a
        {
            let files: Vec<&str> = files.iter().map(String::as_str).collect();
            problems.push(format!(
                "{from} (layer {a}) uses {to} (layer {b}) in {}",
                files.join(", ")
            ));
        }
    }
    let dump: Vec<String> = graph
        .iter()
        .map(|((a, b), files)| format!("  {a} -> {b} ({} files)", files.len()))
        .collect();
    // shown with `cargo test --test layers -- --nocapture`
    println!("the import graph:\n{}", dump.join("\n"));
    assert!(
        problems.is_empty(),
        "{}\n\nthe import graph:\n{}",
        problems.join("\n"),
        dump.join("\n")
    );
}

#[test]
fn the_checker_sees_imports_and_skips_comments_strings_and_tests() {
    let text = r##"
use crate::fem::Tet4Mesh;
use crate::{solver::NewtonSolver, model};
// use crate::fit::nothing;
/* crate::groundtruth */
let s = "crate::record";
let r = r#"crate::runtime"#;
let c = '"';
fn f<'a>(x: &'a str) -> &'a str { crate::geometry::id(x) }
#[cfg(test)]
mod tests {
    use crate::procedural::box_grid;
}
"##;
    let found = crate_paths(&without_tests(&strip(text)));
    let expected: BTreeSet<String> = ["fem", "solver", "model", "geometry"].map(String::from).into();
    assert_eq!(found, expected);
}

#[test]
fn the_layers_list_every_top_level_module_once() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).expect("src/lib.rs");
    let declared: BTreeSet<String> = lib
        .lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod "))
        .map(|m| m.trim_end_matches(';').to_string())
        .collect();
    let layered: Vec<&str> = LAYERS.iter().flat_map(|l| l.iter().copied()).collect();
    let unique: BTreeSet<String> = layered.iter().map(|s| s.to_string()).collect();
    assert_eq!(layered.len(), unique.len(), "a module is in two layers");
    assert_eq!(
        declared, unique,
        "src/lib.rs declares these modules; LAYERS lists those"
    );
}
