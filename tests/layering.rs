//! The library's layers only depend downwards: a module of `src/` may name `crate::X`
//! only for a layer `X` at its own level or below (`error` and `linalg` are allowed
//! everywhere). The order, top to bottom:
//!
//! `workflow` → (`report`, `plot`, `output`, `config`) → `placement` → `sim` → `control`
//! → `dynamics` → `fe` → `model`.
//!
//! The four layers in parentheses form one level: they may use each other. The binary
//! (`src/main.rs`, `src/cli/`) names the library as `sfm_place::`, never `crate::`, and
//! sits above everything.

use std::fs;
use std::path::{Path, PathBuf};

/// Level of each layer (larger is higher).
const LEVELS: &[(&str, usize)] = &[
    ("model", 0),
    ("fe", 1),
    ("dynamics", 2),
    ("control", 3),
    ("sim", 4),
    ("placement", 5),
    ("report", 6),
    ("plot", 6),
    ("output", 6),
    ("config", 6),
    ("workflow", 7),
];

/// Layers every module may use.
const EVERYWHERE: &[&str] = &["error", "linalg"];

/// Known upward uses, as (file under `src/`, layer it names), to be removed as the code
/// moves:
///
/// - `placement/criteria/mod.rs` → `workflow`: the closed-loop criteria run the study →
///   plant → controller factory (`workflow::evaluate`); the factory (or the criteria's
///   use of it) has to move below placement.
/// - `report/narrative.rs` → `workflow`: the report reads the study summary types, which
///   are built in `workflow/study/`; they belong in a lower layer (with the sensitivity
///   rows).
/// - `plot/report.rs` → `workflow`: the Pareto figure reads the summary's `ParetoFront`
///   and `find_row` (same cause).
/// - `plot/simulate.rs` → `workflow`: the time-history figure reads `SimulationReport`.
const EXCEPTIONS: &[(&str, &str)] = &[
    ("placement/criteria/mod.rs", "workflow"),
    ("report/narrative.rs", "workflow"),
    ("plot/report.rs", "workflow"),
    ("plot/simulate.rs", "workflow"),
];

fn level(layer: &str) -> Option<usize> {
    LEVELS.iter().find(|(n, _)| *n == layer).map(|(_, l)| *l)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The layers named as `crate::X` in `text` (in `use` lines, paths and doc links alike),
/// without duplicates.
fn named_layers(text: &str) -> Vec<String> {
    let mut found = Vec::new();
    for (i, _) in text.match_indices("crate::") {
        // `sfm_crate::` and the like are not the crate root.
        let before = text[..i].chars().next_back();
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let rest = &text[i + "crate::".len()..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        if !name.is_empty() && !found.contains(&name) {
            found.push(name);
        }
    }
    found
}

/// The layer a file of `src/` belongs to (`None`: the crate root, the binary).
fn own_layer(rel: &Path) -> Option<String> {
    let first = rel.components().next()?.as_os_str().to_str()?;
    let name = first.strip_suffix(".rs").unwrap_or(first);
    level(name).map(|_| name.to_string())
}

/// Every use of a layer above the file's own is an explicit exception.
#[test]
fn layers_only_depend_downwards() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    assert!(files.len() > 50, "found only {} files", files.len());
    let mut violations = Vec::new();
    let mut used_exceptions = Vec::new();
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let rel_text = rel.to_string_lossy().replace('\\', "/");
        let Some(own) = own_layer(rel) else { continue };
        let own_level = level(&own).unwrap();
        let text = fs::read_to_string(file).unwrap();
        for layer in named_layers(&text) {
            if EVERYWHERE.contains(&layer.as_str()) || layer == own {
                continue;
            }
            let Some(l) = level(&layer) else {
                // `crate::Error`, `crate::Result` and other root items.
                continue;
            };
            if l <= own_level {
                continue;
            }
            if EXCEPTIONS.contains(&(rel_text.as_str(), layer.as_str())) {
                used_exceptions.push((rel_text.clone(), layer.clone()));
            } else {
                violations.push(format!("{rel_text} ({own}) uses crate::{layer}"));
            }
        }
    }
    assert!(
        violations.is_empty(),
        "upward uses:\n{}",
        violations.join("\n")
    );
    // An exception that no longer happens is to be removed from the list.
    for (file, layer) in EXCEPTIONS {
        assert!(
            used_exceptions.iter().any(|(f, l)| f == file && l == layer),
            "exception {file} -> {layer} is no longer needed"
        );
    }
}

/// The scanner itself: it finds `crate::` paths in uses, paths and doc links, and skips
/// identifiers that merely end in `crate`.
#[test]
fn named_layers_works() {
    let text = "use crate::fe::{Mesh};\nlet x = crate::sim::evaluate();\n/// [`crate::fe::X`]\n\
                let y = my_crate::workflow::z; use crate::Error;";
    assert_eq!(named_layers(text), vec!["fe", "sim", "Error"]);
    assert_eq!(own_layer(Path::new("fe/mesh.rs")).as_deref(), Some("fe"));
    assert_eq!(own_layer(Path::new("linalg.rs")), None);
    assert_eq!(own_layer(Path::new("lib.rs")), None);
}
