//! The libraries speak of their own fields, never of the command line's flags: a `"--flag"`
//! literal in a library's source (outside its tests and comments) fails this test. The flags
//! and their grammars live in this crate (`src/vocab.rs`, each command's module).

use std::path::{Path, PathBuf};

/// The `"--` literals a library may hold, as `(file under crates/, literal)`: a flag passed
/// to a child process, and the argument lists of tests that sit in a non-test file.
const ALLOWED: &[(&str, &str)] = &[
    // The EPICS gateway is a Python child process started with its own flag.
    ("smesc-connect/src/epics.rs", "\"--server\""),
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The `"--x` literals of a file's non-test, non-comment lines: `(line number, literal)`.
fn flag_literals(text: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let code = line.trim_start();
        // A file's test module comes last, from its `#[cfg(test)]` on.
        if code.starts_with("#[cfg(test)]")
            && lines
                .get(i + 1)
                .is_some_and(|next| next.trim_start().starts_with("mod "))
        {
            break;
        }
        if code.starts_with("//") {
            continue;
        }
        let mut rest = code;
        while let Some(at) = rest.find("\"--") {
            let tail = &rest[at + 3..];
            if tail.starts_with(|c: char| c.is_ascii_lowercase()) {
                let end = tail.find('"').map_or(tail.len(), |e| e + 1);
                found.push((i + 1, format!("\"--{}", &tail[..end])));
            }
            rest = tail;
        }
    }
    found
}

#[test]
fn the_scan_finds_flag_literals_outside_tests_and_comments() {
    let text = "fn f() -> E {\n    // \"--box\" in a comment\n    E::new(\"--box\", \"m\")\n}\n\
                #[cfg(test)]\nmod tests {\n    const A: &str = \"--grid\";\n}\n";
    assert_eq!(flag_literals(text), vec![(3, "\"--box\"".to_string())]);
    assert!(flag_literals("let x = \"--\"; let y = \"--3\";").is_empty());
}

#[test]
fn no_library_error_names_a_flag() {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut files = Vec::new();
    for entry in std::fs::read_dir(&crates).expect("crates/").flatten() {
        let name = entry.file_name();
        if name != "smesc-cli" {
            rust_files(&entry.path().join("src"), &mut files);
        }
    }
    files.sort();
    assert!(files.len() > 50, "{} source files", files.len());
    let mut offending = Vec::new();
    let mut allowed_seen = Vec::new();
    for file in &files {
        let rel = file
            .strip_prefix(&crates)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        // A module of tests only.
        if rel.ends_with("/tests.rs") || rel.contains("/tests/") {
            continue;
        }
        let text = std::fs::read_to_string(file).unwrap();
        for (line, literal) in flag_literals(&text) {
            if ALLOWED.contains(&(rel.as_str(), literal.as_str())) {
                allowed_seen.push((rel.clone(), literal));
            } else {
                offending.push(format!("crates/{rel}:{line}: {literal}"));
            }
        }
    }
    assert!(
        offending.is_empty(),
        "library source names command-line flags (name the request's field instead, and map \
         it to its flag in smesc-cli):\n{}",
        offending.join("\n")
    );
    // The allow-list holds only what is still there.
    for (file, literal) in ALLOWED {
        assert!(
            allowed_seen.iter().any(|(f, l)| f == file && l == literal),
            "{file}: {literal} is allowed but no longer there"
        );
    }
}
