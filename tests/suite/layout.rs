//! The layout shows the data's way (issue 21): each top-level module of `src/` imports only
//! the modules before it in this order, as `use crate::…` paths show.

use std::path::Path;

/// Lowest first: formats and readers; the engines that know no physics; the model and its
/// moments; segment dynamics, the rapier engine and the one loop; identification; control;
/// recordings; applications; the Python package.
const ORDER: [&str; 12] = [
    "formats", "fuzzy", "optim", "model", "dynamics", "engine", "sim", "identify", "control",
    "record", "apps", "python",
];

fn sources(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn no_module_imports_one_after_it_in_the_datas_way() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    // Every folder of src/ is in the order, and src/ holds no other module than lib.rs.
    let mut folders: Vec<String> = std::fs::read_dir(&src)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .filter(|n| n != "bin")
        .collect();
    folders.sort();
    let mut expected: Vec<String> = ORDER.iter().map(|s| s.to_string()).collect();
    expected.sort();
    assert_eq!(folders, expected);
    let loose: Vec<_> = std::fs::read_dir(&src)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.file_name().unwrap() != "lib.rs")
        .collect();
    assert!(loose.is_empty(), "{loose:?}");
    let mut found = Vec::new();
    for (rank, module) in ORDER.iter().enumerate() {
        let mut files = Vec::new();
        sources(&src.join(module), &mut files);
        for file in files {
            let text = std::fs::read_to_string(&file).unwrap();
            for (line, l) in text.lines().enumerate() {
                for later in &ORDER[rank + 1..] {
                    if l.contains(&format!("crate::{later}::")) {
                        found.push(format!("{}:{}: {l}", file.display(), line + 1));
                    }
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "imports against the data's way:\n{}",
        found.join("\n")
    );
}
