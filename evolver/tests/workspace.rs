//! The workspace's own rules about its manifests.

use std::fs;
use std::path::Path;

/// Every dependency of every member comes from `[workspace.dependencies]` (pinned once): each
/// entry of a member's dependency tables says `workspace = true`.
#[test]
fn every_dependency_is_pinned_once_in_the_workspace() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let workspace = fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let list = workspace.split_once("members = [").and_then(|(_, rest)| rest.split_once(']')).map(|(list, _)| list).unwrap();
    let members: Vec<String> = list.split('"').skip(1).step_by(2).map(str::to_string).collect();
    assert!(members.len() >= 5, "members found: {members:?}");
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
