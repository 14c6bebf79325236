//! The documentation holds together: README.md stays a front door (at most
//! 150 lines, the two set-up commands), every relative link in README.md,
//! ARCHITECTURE.md, CODE_STYLE.md, TESTING.md and docs/ points at a file that
//! exists, and docs/cli.md shows each subcommand's help as the binary prints it.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn markdown_files(root: &Path) -> Vec<PathBuf> {
    let mut out = [
        "README.md",
        "ARCHITECTURE.md",
        "CODE_STYLE.md",
        "TESTING.md",
    ]
    .map(|f| root.join(f))
    .to_vec();
    let mut todo = vec![root.join("docs")];
    while let Some(dir) = todo.pop() {
        for entry in std::fs::read_dir(&dir).expect("docs folder") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                todo.push(path);
            } else if path.extension().is_some_and(|x| x == "md") {
                out.push(path);
            }
        }
    }
    out
}

/// The targets of `[text](target)` links in `text`.
fn links(text: &str) -> Vec<String> {
    text.split("](")
        .skip(1)
        .filter_map(|rest| rest.split(')').next())
        .map(|t| t.split('#').next().unwrap_or("").trim().to_string())
        .filter(|t| !t.is_empty())
        .collect()
}

#[test]
fn every_relative_link_in_the_docs_resolves() {
    let root = root();
    let mut checked = 0;
    for file in markdown_files(&root) {
        let text = std::fs::read_to_string(&file).expect("markdown");
        for target in links(&text) {
            if target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            let resolved = file.parent().expect("folder").join(&target);
            assert!(
                resolved.exists(),
                "{}: link to {target} does not resolve",
                file.display()
            );
            checked += 1;
        }
    }
    assert!(checked >= 20, "only {checked} links found");
}

#[test]
fn the_readme_is_a_front_door() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    let lines = readme.lines().count();
    assert!(lines <= 150, "README.md has {lines} lines");
    for command in ["cargo run --release -- demo", "cargo test --workspace"] {
        assert!(readme.contains(command), "README.md lacks `{command}`");
    }
}

#[test]
fn cli_md_is_the_binary_help() {
    let page = std::fs::read_to_string(root().join("docs/cli.md")).expect("docs/cli.md");
    let mut checked = 0;
    for section in page.split("\n## `").skip(1) {
        let Some((command, rest)) = section.split_once("`\n\n```text\n") else {
            continue;
        };
        let shown = rest.split("\n```").next().unwrap_or("");
        let mut args: Vec<&str> = command.split_whitespace().collect();
        args.push("--help");
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_frenetshift"))
            .args(&args)
            .output()
            .expect("run frenetshift");
        let help = String::from_utf8_lossy(&out.stdout);
        assert_eq!(
            shown.trim_end(),
            help.trim_end(),
            "docs/cli.md: `{command}` is not the binary's help; rewrite it with `python3 .ci/cli_md.py`"
        );
        checked += 1;
    }
    assert!(checked >= 15, "only {checked} help blocks found");
}
