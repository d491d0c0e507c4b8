//! The LDraw starter library in `assets/ldraw/` is whole: every file matches its line in
//! `MANIFEST.sha256` and nothing else is there, every reference of every file resolves
//! inside the folder, and every listed part and every part of the test models in
//! `tests/data/ldraw/` is present. Needs nothing outside the repository; rebuild the
//! folder with `scripts/ldraw-starter.py` (see `assets/ldraw/README.md`).

mod common;

use common::root;
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Files written by hand in the folder: neither copied from the library nor in the manifest.
const OWN_FILES: [&str; 4] = [
    "README.md",
    "parts.txt",
    "MANIFEST.sha256",
    ".gitattributes",
];
/// The library's top-level files a program or a licence needs.
const TOP_FILES: [&str; 4] = [
    "LDConfig.ldr",
    "CAreadme.txt",
    "CAlicense.txt",
    "CAlicense4.txt",
];
/// Where a type-1 reference is looked up, in order.
const SEARCH: [&str; 2] = ["parts/", "p/"];
/// Where a `!TEXMAP` picture is looked up, in order.
const TEXTURE_SEARCH: [&str; 2] = ["parts/textures/", "textures/"];
/// The size the folder must stay under.
const MAX_BYTES: u64 = 10_000_000;

fn library() -> PathBuf {
    root().join("assets/ldraw")
}

/// Every file under `dir`, as `/`-separated paths relative to it.
fn files_under(dir: &Path) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(folder) = stack.pop() {
        let entries =
            std::fs::read_dir(&folder).unwrap_or_else(|err| panic!("{}: {err}", folder.display()));
        for entry in entries {
            let path = entry.expect("folder entry").path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path.strip_prefix(dir).expect("under the folder");
                let parts: Vec<_> = rel.iter().map(|p| p.to_string_lossy()).collect();
                found.insert(parts.join("/"));
            }
        }
    }
    found
}

/// The manifest's `(path, sha256)` pairs, checked to be well-formed and sorted.
fn manifest() -> Vec<(String, String)> {
    let path = library().join("MANIFEST.sha256");
    let text =
        std::fs::read_to_string(&path).unwrap_or_else(|err| panic!("{}: {err}", path.display()));
    let mut entries: Vec<(String, String)> = Vec::new();
    for (number, line) in text.lines().enumerate() {
        let (hash, rel) = line
            .split_once("  ")
            .unwrap_or_else(|| panic!("MANIFEST.sha256:{}: not `sha256  path`", number + 1));
        assert!(
            hash.len() == 64
                && hash
                    .bytes()
                    .all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase()),
            "MANIFEST.sha256:{}: {hash:?} is not a lower-case sha256",
            number + 1
        );
        if let Some((last, _)) = entries.last() {
            assert!(
                last.as_str() < rel,
                "MANIFEST.sha256:{}: {rel} is out of order or repeated",
                number + 1
            );
        }
        entries.push((rel.to_string(), hash.to_string()));
    }
    entries
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The lines of a file, whatever its encoding and line ends.
fn lines_of(path: &Path) -> Vec<String> {
    let bytes = std::fs::read(path).unwrap_or_else(|err| panic!("{}: {err}", path.display()));
    String::from_utf8_lossy(&bytes)
        .lines()
        .map(str::to_string)
        .collect()
}

/// A reference as the lookup compares it: lower case, `/` separators.
fn normal(name: &str) -> String {
    name.replace('\\', "/").to_lowercase()
}

/// The file a type-1 line places: everything after its fourteenth field.
fn placed_file(line: &str) -> Option<&str> {
    let mut rest = line.trim_start();
    for field in 0..14 {
        let end = rest.find(char::is_whitespace)?;
        if field == 0 && &rest[..end] != "1" {
            return None;
        }
        rest = rest[end..].trim_start();
    }
    let name = rest.trim_end();
    (!name.is_empty()).then_some(name)
}

/// The picture a `0 !TEXMAP START|NEXT` line names, if the line is one.
fn texture(line: &str) -> Option<String> {
    let fields: Vec<&str> = line.split_whitespace().collect();
    if fields.len() < 4 || fields[0] != "0" || fields[1] != "!TEXMAP" {
        return None;
    }
    if fields[2] != "START" && fields[2] != "NEXT" {
        return None;
    }
    let numbers = match fields[3] {
        "PLANAR" => 9,
        "CYLINDRICAL" => 10,
        "SPHERICAL" => 11,
        _ => return None,
    };
    let rest = fields.get(4 + numbers..)?.join(" ");
    match rest.strip_prefix('"') {
        Some(quoted) => quoted.split('"').next().map(str::to_string),
        None => rest.split_whitespace().next().map(str::to_string),
    }
}

/// A file of the folder, looked up case-insensitively like a program reading the library.
struct Index(BTreeMap<String, String>);

impl Index {
    fn new(files: &BTreeSet<String>) -> Index {
        let mut by_lower = BTreeMap::new();
        for rel in files {
            if let Some(other) = by_lower.insert(rel.to_lowercase(), rel.clone()) {
                panic!("assets/ldraw: {other} and {rel} differ only in case");
            }
        }
        Index(by_lower)
    }

    fn find(&self, folders: &[&str], name: &str) -> Option<&String> {
        folders
            .iter()
            .find_map(|folder| self.0.get(&format!("{folder}{}", normal(name))))
    }
}

/// Every `file:line: name` reference in the library files that the folder does not hold.
fn unresolved(index: &Index, files: &[String]) -> Vec<String> {
    let mut missing = Vec::new();
    for rel in files {
        for (number, raw) in lines_of(&library().join(rel)).iter().enumerate() {
            let line = raw.trim();
            // The texture extension's `0 !:` lines are geometry like any other line.
            let line = line.strip_prefix("0 !:").map_or(line, str::trim_start);
            let found = if let Some(name) = placed_file(line) {
                index
                    .find(&SEARCH, name)
                    .map(|_| ())
                    .ok_or(name.to_string())
            } else if let Some(name) = texture(line) {
                index.find(&TEXTURE_SEARCH, &name).map(|_| ()).ok_or(name)
            } else {
                Ok(())
            };
            if let Err(name) = found {
                missing.push(format!("{rel}:{}: {name}", number + 1));
            }
        }
    }
    missing
}

#[test]
fn every_file_matches_the_manifest_and_nothing_else_is_there() {
    let dir = library();
    let on_disk = files_under(&dir);
    let listed = manifest();
    let in_manifest: BTreeSet<String> = listed.iter().map(|(rel, _)| rel.clone()).collect();
    let own: BTreeSet<String> = OWN_FILES.iter().map(|s| s.to_string()).collect();

    let unlisted: Vec<_> = on_disk
        .difference(&in_manifest)
        .filter(|f| !own.contains(*f))
        .collect();
    assert!(
        unlisted.is_empty(),
        "in assets/ldraw but not in MANIFEST.sha256: {unlisted:?}"
    );
    let absent: Vec<_> = in_manifest.difference(&on_disk).collect();
    assert!(
        absent.is_empty(),
        "in MANIFEST.sha256 but not in assets/ldraw: {absent:?}"
    );
    for name in OWN_FILES {
        assert!(
            !in_manifest.contains(name),
            "MANIFEST.sha256 lists its own file {name}"
        );
    }

    let mut total = 0u64;
    for (rel, hash) in &listed {
        let bytes = std::fs::read(dir.join(rel)).unwrap_or_else(|err| panic!("{rel}: {err}"));
        total += bytes.len() as u64;
        assert_eq!(
            &sha256_hex(&bytes),
            hash,
            "assets/ldraw/{rel} differs from MANIFEST.sha256"
        );
    }
    assert!(
        total < MAX_BYTES,
        "assets/ldraw holds {total} bytes, more than {MAX_BYTES}"
    );

    for name in TOP_FILES {
        assert!(in_manifest.contains(name), "assets/ldraw has no {name}");
    }
    let outside: Vec<_> = in_manifest
        .iter()
        .filter(|rel| !TOP_FILES.contains(&rel.as_str()))
        .filter(|rel| !rel.starts_with("parts/") && !rel.starts_with("p/"))
        .collect();
    assert!(
        outside.is_empty(),
        "library files outside parts/ and p/: {outside:?}"
    );
}

#[test]
fn every_reference_resolves_inside_the_folder() {
    let files: Vec<String> = manifest()
        .into_iter()
        .map(|(rel, _)| rel)
        .filter(|rel| rel.starts_with("parts/") || rel.starts_with("p/"))
        .filter(|rel| rel.to_lowercase().ends_with(".dat"))
        .collect();
    assert!(
        files.len() > 100,
        "only {} library files in assets/ldraw",
        files.len()
    );
    let index = Index::new(&files_under(&library()));
    let missing = unresolved(&index, &files);
    assert!(
        missing.is_empty(),
        "references not in assets/ldraw: {missing:#?}"
    );
}

#[test]
fn every_listed_part_is_present() {
    let index = Index::new(&files_under(&library()));
    let mut seen = BTreeSet::new();
    let mut count = 0;
    for (number, line) in lines_of(&library().join("parts.txt")).iter().enumerate() {
        let name = line.split('#').next().unwrap_or("").trim();
        if name.is_empty() {
            continue;
        }
        let at = format!("assets/ldraw/parts.txt:{}", number + 1);
        assert!(
            !name.contains(['/', '\\']),
            "{at}: {name} is not a file of parts/"
        );
        assert!(seen.insert(normal(name)), "{at}: {name} is listed twice");
        assert!(
            index.find(&["parts/"], name).is_some(),
            "{at}: {name} is not in assets/ldraw/parts"
        );
        count += 1;
    }
    assert!(count >= 100, "parts.txt lists only {count} parts");
}

#[test]
fn every_part_of_the_test_models_is_present() {
    let index = Index::new(&files_under(&library()));
    let models = root().join("tests/data/ldraw");
    let mut names: Vec<_> = std::fs::read_dir(&models)
        .expect("tests/data/ldraw")
        .map(|entry| entry.expect("folder entry").path())
        .filter(|path| {
            let ext = path.extension().map(|e| e.to_ascii_lowercase());
            ext.is_some_and(|e| e == "mpd" || e == "ldr")
        })
        .collect();
    names.sort();
    assert_eq!(names.len(), 6, "the six test models in tests/data/ldraw");

    for model in names {
        let lines = lines_of(&model);
        // A model's own `0 FILE` sections are not library files.
        let sections: BTreeSet<String> = lines
            .iter()
            .filter_map(|line| line.trim().strip_prefix("0 FILE "))
            .map(|name| normal(name.trim()))
            .collect();
        let mut library_refs = 0;
        for (number, line) in lines.iter().enumerate() {
            let Some(name) = placed_file(line) else {
                continue;
            };
            if sections.contains(&normal(name)) {
                continue;
            }
            library_refs += 1;
            assert!(
                index.find(&SEARCH, name).is_some(),
                "{}:{}: {name} is not in assets/ldraw",
                model.display(),
                number + 1
            );
        }
        assert!(
            library_refs > 0,
            "{}: no library references",
            model.display()
        );
    }
}

#[test]
fn placed_file_takes_everything_after_the_fourteenth_field() {
    let line = "1 16 0 -24 0 1 0 0 0 1 0 0 0 1 6080 - Front Wall.ldr ";
    assert_eq!(placed_file(line), Some("6080 - Front Wall.ldr"));
    assert_eq!(
        placed_file("1 16 0 0 0 1 0 0 0 1 0 0 0 1 s\\3001s01.dat"),
        Some("s\\3001s01.dat")
    );
    assert_eq!(placed_file("1 16 0 0 0 1 0 0 0 1 0 0 0 1"), None);
    assert_eq!(placed_file("3 16 0 0 0 1 0 0 0 1 0 0 0 1 x.dat"), None);
    assert_eq!(
        placed_file("0 FILE 1 2 3 4 5 6 7 8 9 10 11 12 13 x.dat"),
        None
    );
}

#[test]
fn texture_reads_the_picture_after_the_projection_numbers() {
    let planar = "0 !TEXMAP START PLANAR 1 2 3 4 5 6 7 8 9 3626bp01.png";
    assert_eq!(texture(planar).as_deref(), Some("3626bp01.png"));
    let quoted = "0 !TEXMAP NEXT CYLINDRICAL 1 2 3 4 5 6 7 8 9 10 \"my face.png\" GLOSSMAP g.png";
    assert_eq!(texture(quoted).as_deref(), Some("my face.png"));
    assert_eq!(texture("0 !TEXMAP FALLBACK"), None);
    assert_eq!(texture("0 !TEXMAP END"), None);
}
