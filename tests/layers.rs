//! The modules of a crate are layers: each may use only the layers before it, so no module imports
//! one that imports it back. The order of each crate's layers is written here, once; this test
//! reads the `crate::` and `super::` paths of every module and fails on a module missing from the
//! order, on any path into a later layer, and on a module's use of an item through the crate root
//! (which would hide the layer it comes from). docs/architecture.md shows the same order.

use std::path::{Path, PathBuf};

/// Each crate's source folder and its layers, lowest first.
const LAYERS: &[(&str, &[&str])] = &[("convert/src", &["wire", "messages", "topics", "record", "export"])];

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// The code of a file without its comments (`//` to the end of a line; our sources have no `/* */`
/// and no `//` inside strings on a path line).
fn code(text: &str) -> String {
    text.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n")
}

/// The first segments of every `crate::` path in `code`, grouped imports (`crate::{a::X, b}`) included.
fn crate_paths(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().next_back();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // `mavteam_crate::`, not ours
        }
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            out.extend(group[..end].split(',').map(|p| p.trim().split("::").next().unwrap_or("").trim().to_string()).filter(|s| !s.is_empty()));
        } else {
            out.push(rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect());
        }
    }
    out
}

/// What the layer rules find wrong in a crate: its source folder and its layers, lowest first.
fn violations(dir: &Path, layers: &[&str]) -> Vec<String> {
    let mut found = Vec::new();
    let mut modules: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "rs") && p.file_stem().is_some_and(|s| s != "lib"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    modules.sort();
    for m in &modules {
        if !layers.contains(&m.as_str()) {
            found.push(format!("{}: module {m} is in no layer (add it to LAYERS in tests/layers.rs)", dir.display()));
        }
    }
    for (rank, m) in layers.iter().enumerate() {
        let file = dir.join(format!("{m}.rs"));
        let Ok(text) = std::fs::read_to_string(&file) else {
            found.push(format!("{}: layer {m} has no file", dir.display()));
            continue;
        };
        let code = code(&text);
        // In a flat crate a module's `super::` is the crate root; only its tests may use it.
        if code.split("#[cfg(test)]").next().unwrap_or("").contains("super::") {
            found.push(format!("{}: uses super:: (the crate root) outside its tests", file.display()));
        }
        for target in crate_paths(&code) {
            match layers.iter().position(|l| *l == target) {
                Some(r) if r > rank => found.push(format!("{}: uses {target}, a later layer", file.display())),
                Some(_) => {}
                None => found.push(format!("{}: uses crate::{target} through the crate root; name its layer", file.display())),
            }
        }
    }
    found
}

#[test]
fn every_module_uses_only_the_layers_before_it() {
    let mut found = Vec::new();
    for (dir, layers) in LAYERS {
        found.extend(violations(&repo().join(dir), layers));
    }
    assert!(found.is_empty(), "layer rules broken:\n{}", found.join("\n"));
}

/// docs/architecture.md shows each crate's layers in the order above.
#[test]
fn the_architecture_doc_shows_the_layer_order() {
    let doc = std::fs::read_to_string(repo().join("docs/architecture.md")).unwrap();
    for (dir, layers) in LAYERS {
        let line = format!("{dir}: {}", layers.join(" < "));
        assert!(doc.contains(&line), "docs/architecture.md shows `{line}`");
    }
}

/// The checker itself: it finds an upward path, a module in no layer and a path through the root.
#[test]
fn the_layer_check_finds_what_it_forbids() {
    let dir = std::env::temp_dir().join(format!("mavteam-layers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("low.rs"), "use crate::high::X; // crate::nothing\n").unwrap();
    std::fs::write(dir.join("high.rs"), "use crate::{low::Y, low};\nfn f() { crate::helper(); }\n").unwrap();
    std::fs::write(dir.join("stray.rs"), "").unwrap();
    let found = violations(&dir, &["low", "high"]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(found.len(), 3, "{found:#?}");
    assert!(found[0].contains("stray is in no layer"), "{found:#?}");
    assert!(found[1].contains("low.rs: uses high, a later layer"), "{found:#?}");
    assert!(found[2].contains("high.rs: uses crate::helper through the crate root"), "{found:#?}");
}
