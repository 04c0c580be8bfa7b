//! The shipped library, `data/materials.toml`: parsing, names and aliases, suggestions.

use super::Material;

/// One entry of the shipped library: the material and the other names it answers to.
#[derive(Debug, Clone, PartialEq)]
pub struct LibraryEntry {
    pub material: Material,
    /// Other accepted names (`data/materials.toml`'s `aliases`).
    pub aliases: Vec<String>,
}

const LIBRARY_TOML: &str = include_str!("../../data/materials.toml");

fn parse_library(text: &str) -> std::result::Result<Vec<LibraryEntry>, String> {
    let mut doc: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    let entries = match doc.remove("material") {
        Some(toml::Value::Array(a)) => a,
        _ => return Err("no [[material]] entries".into()),
    };
    if let Some(k) = doc.keys().next() {
        return Err(format!("unknown top-level key {k:?}"));
    }
    entries
        .into_iter()
        .map(|v| {
            let mut t = match v {
                toml::Value::Table(t) => t,
                other => return Err(format!("a [[material]] entry is {other}")),
            };
            let aliases = match t.remove("aliases") {
                None => Vec::new(),
                Some(a) => a.try_into().map_err(|e: toml::de::Error| e.to_string())?,
            };
            let material: Material = toml::Value::Table(t)
                .try_into()
                .map_err(|e: toml::de::Error| e.to_string())?;
            Ok(LibraryEntry { material, aliases })
        })
        .collect()
}

/// The shipped library, parsed once.
pub fn library_entries() -> &'static [LibraryEntry] {
    static LIB: std::sync::OnceLock<Vec<LibraryEntry>> = std::sync::OnceLock::new();
    // The library is compiled in and covered by tests, so parsing cannot fail at run time.
    LIB.get_or_init(|| parse_library(LIBRARY_TOML).expect("shipped materials.toml is valid"))
}

/// Every material in the shipped library, in file order.
pub fn library() -> Vec<Material> {
    library_entries()
        .iter()
        .map(|e| e.material.clone())
        .collect()
}

/// Names of the shipped materials.
pub fn names() -> Vec<String> {
    library_entries()
        .iter()
        .map(|e| e.material.name.clone())
        .collect()
}

/// A name in the library's form: lower case, `_` and spaces read as `-`, "aluminum" as
/// "aluminium", a leading "al-" as "aluminium-" (`data/materials.toml`, naming rule).
pub fn normalise_name(name: &str) -> String {
    let mut s: String = name
        .trim()
        .chars()
        .map(|c| match c {
            '_' | ' ' => '-',
            c => c.to_ascii_lowercase(),
        })
        .collect();
    s = s.replace("aluminum", "aluminium");
    if let Some(rest) = s.strip_prefix("al-") {
        s = format!("aluminium-{rest}");
    }
    s
}

/// The library entry a name or alias refers to ([`normalise_name`]).
pub fn resolve(name: &str) -> Option<&'static LibraryEntry> {
    let lib = library_entries();
    if let Some(e) = lib.iter().find(|e| e.material.name == name) {
        return Some(e);
    }
    let n = normalise_name(name);
    lib.iter().find(|e| {
        normalise_name(&e.material.name) == n || e.aliases.iter().any(|a| normalise_name(a) == n)
    })
}

/// Levenshtein distance, for the suggestions of an unknown name.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// Up to three library names nearest to `name` (by edit distance to the name or an alias,
/// or beginning with it, or sharing its first word), nearest first.
pub fn nearest_names(name: &str) -> Vec<String> {
    let n = normalise_name(name);
    let first = n.split('-').next().unwrap_or("").to_string();
    // Score: the edit distance, capped at 1 for a name the entry's name or alias begins
    // with and at 2 for one sharing its first word; ties go to the smaller true distance.
    let mut scored: Vec<((usize, usize), &str)> = library_entries()
        .iter()
        .map(|e| {
            let d = std::iter::once(&e.material.name)
                .chain(&e.aliases)
                .map(|a| {
                    let a = normalise_name(a);
                    let raw = edit_distance(&n, &a);
                    let cap = if !n.is_empty() && a.starts_with(&n) {
                        1
                    } else if !first.is_empty() && a.split('-').next() == Some(first.as_str()) {
                        2
                    } else {
                        usize::MAX
                    };
                    (raw.min(cap), raw)
                })
                .min()
                .unwrap_or((usize::MAX, usize::MAX));
            (d, e.material.name.as_str())
        })
        .collect();
    scored.sort();
    let limit = (n.chars().count() / 2).max(3);
    scored
        .into_iter()
        .filter(|((d, _), _)| *d <= limit)
        .take(3)
        .map(|(_, s)| s.to_string())
        .collect()
}
