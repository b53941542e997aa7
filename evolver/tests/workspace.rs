//! The workspace's own rules about its manifests.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The workspace's root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The strings of the list `key = [...]` that starts a line of the workspace's Cargo.toml.
fn workspace_list(key: &str) -> Vec<String> {
    let workspace = fs::read_to_string(root().join("Cargo.toml")).unwrap();
    let list = workspace.split_once(&format!("\n{key} = [")).and_then(|(_, rest)| rest.split_once(']')).map(|(list, _)| list);
    list.unwrap_or_else(|| panic!("no `{key} = [...]` in the workspace's Cargo.toml")).split('"').skip(1).step_by(2).map(str::to_string).collect()
}

/// The workspace members' folders, relative to [`root`].
fn members() -> Vec<String> {
    let members = workspace_list("members");
    assert!(members.len() >= 5, "members found: {members:?}");
    members
}

/// A plain `cargo build` (the README's first command) builds every member but the Python package,
/// which maturin builds: `default-members` lists the others, so a member added later is not left
/// out of it.
#[test]
fn default_members_are_every_member_but_the_python_package() {
    let members = members();
    let expected: Vec<String> = members.iter().filter(|m| *m != "python").cloned().collect();
    assert!(members.iter().any(|m| m == "python"), "members: {members:?}");
    assert_eq!(workspace_list("default-members"), expected);
}

/// Every dependency of every member comes from `[workspace.dependencies]` (pinned once): each
/// entry of a member's dependency tables says `workspace = true`.
#[test]
fn every_dependency_is_pinned_once_in_the_workspace() {
    let (root, members) = (root(), members());
    let mut loose = Vec::new();
    for m in &members {
        let manifest = fs::read_to_string(root.join(m).join("Cargo.toml")).unwrap();
        let mut in_deps = false;
        for line in manifest.lines().map(str::trim) {
            if line.starts_with('[') {
                in_deps = line.ends_with("dependencies]");
            } else if in_deps && !line.is_empty() && !line.starts_with('#') && !line.contains("workspace = true") {
                loose.push(format!("{m}/Cargo.toml: {line}"));
            }
        }
    }
    assert!(loose.is_empty(), "dependencies not taken from [workspace.dependencies]: {loose:#?}");
}

/// The binaries are declared `test = false` (cargo test does not build them a second time as
/// tests): so none may hold a unit test, which would never run. Every binary source (src/main.rs,
/// src/bin/*.rs) is checked, and every binary a manifest declares says `test = false`.
#[test]
fn no_binary_holds_a_unit_test() {
    let (root, members) = (root(), members());
    let mut found = Vec::new();
    let mut sources = Vec::new();
    for m in &members {
        let src = root.join(m).join("src");
        sources.extend(fs::read_dir(src.join("bin")).into_iter().flatten().flatten().map(|e| e.path()));
        sources.push(src.join("main.rs"));
        let manifest = fs::read_to_string(root.join(m).join("Cargo.toml")).unwrap();
        for bin in manifest.split("[[bin]]").skip(1) {
            let table = bin.split("\n[").next().unwrap_or(bin);
            if !table.lines().any(|l| l.trim() == "test = false") {
                found.push(format!("{m}/Cargo.toml: a [[bin]] without `test = false`: {}", table.trim()));
            }
        }
    }
    let sources: Vec<_> = sources.into_iter().filter(|p| p.extension().is_some_and(|e| e == "rs") && p.exists()).collect();
    assert!(sources.len() >= 9, "binary sources found: {sources:?}");
    for path in sources {
        let text = fs::read_to_string(&path).unwrap();
        if text.contains("#[test]") || text.contains("#[cfg(test)]") {
            found.push(format!("{}: a unit test in a binary", path.display()));
        }
    }
    assert!(found.is_empty(), "{found:#?}");
}

/// The feature sets cargo builds each crate with (`name vX.Y.Z` to them: a crate built for the
/// build scripts and proc macros too can have two), by `cargo tree` over `edges`.
fn features(select: &[&str], edges: &str) -> BTreeMap<String, BTreeSet<Vec<String>>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .current_dir(root())
        .args(["tree", "--offline", "--locked", "--prefix", "none", "--format", "{p}|{f}", "-e", edges])
        .args(select)
        .output()
        .expect("cargo tree runs");
    assert!(out.status.success(), "cargo tree {select:?}: {}", String::from_utf8_lossy(&out.stderr));
    let mut found = BTreeMap::<String, BTreeSet<Vec<String>>>::new();
    for line in String::from_utf8(out.stdout).unwrap().lines() {
        let Some((package, list)) = line.trim_end_matches(" (*)").split_once('|') else { continue };
        // A path package prints its folder after the version, a proc macro says so.
        let package = package.split(" (").next().unwrap().to_string();
        found.entry(package).or_default().insert(list.split(',').filter(|f| !f.is_empty()).map(str::to_string).collect());
    }
    found
}

/// `pip install ./python` after scripts/test.sh's workspace build (its tests, benches and
/// examples, so with the dev-dependencies) reuses that build's crates only if cargo, building the
/// package alone, builds each crate they share with features the workspace build used
/// (python/Cargo.toml's "workspace-hack" dependencies). Else core and its dependencies, or the
/// evolver and its, compile a second time.
#[test]
fn the_python_package_builds_with_the_workspace_features() {
    let workspace = features(&["--workspace"], "normal,build,dev");
    let package = features(&["--package", "mavteam-py"], "normal,build");
    assert!(package.len() > 50 && package.contains_key("mavteam-core v0.1.0"), "the package's tree: {:?}", package.keys());
    let differ: Vec<String> = package
        .iter()
        .filter_map(|(name, own)| {
            let all = workspace.get(name)?;
            let new: Vec<_> = own.difference(all).collect();
            (!new.is_empty()).then(|| format!("{name}: built with {new:?}, the workspace build with {all:?}"))
        })
        .collect();
    assert!(differ.is_empty(), "make python/Cargo.toml's workspace-hack dependencies ask for the workspace's features: {differ:#?}");
}
