//! Reading and parsing study text; TOML errors located at their key.

use std::collections::BTreeSet;
use std::path::Path;

use super::{Needs, Overrides, StudyFile, EMBEDDED_STUDY, EMBEDDED_STUDY_NAME};
use crate::error::{Error, Param, Result};
use crate::model::Study;

/// Parses study text. `file` names the source in error messages.
///
/// Syntax errors, wrong types and unknown keys become [`Error::Study`] with the TOML path
/// of the offending key and its line.
pub fn parse_study(text: &str, file: &str) -> Result<StudyFile> {
    let mut raw = toml::from_str::<StudyFile>(text).map_err(|e| toml_error(&e, text, file))?;
    // The text parsed as a study, so it is a valid TOML table.
    if let Ok(table) = toml::from_str::<toml::Table>(text) {
        collect_keys("", &table, &mut raw.set_keys);
    }
    Ok(raw)
}

/// The TOML paths of the leaf keys of `table` (tables recursed, arrays are leaves).
fn collect_keys(prefix: &str, table: &toml::Table, out: &mut BTreeSet<String>) {
    for (k, v) in table {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => collect_keys(&path, t, out),
            _ => {
                out.insert(path);
            }
        }
    }
}

/// Reads and parses a study: the file at `path`, or the embedded reference study when
/// `path` is `None`; applies `overrides` and validates. Returns the study and the name of
/// its source (for messages).
///
/// A study file that cannot be read is bad input (`Error::Study` with key `--study`).
pub fn load_study(path: Option<&Path>, overrides: &Overrides) -> Result<Study> {
    load_study_for(path, overrides, Needs::ALL)
}

/// [`load_study`] validating only what a command uses ([`Needs`]).
pub fn load_study_for(path: Option<&Path>, overrides: &Overrides, needs: Needs) -> Result<Study> {
    let (raw, file) = load_raw_study(path, overrides)?;
    raw.resolve(&file, needs)
}

/// The first half of [`load_study`]: reads and parses the study and applies `overrides`,
/// but does not validate, so that a caller can set further keys before
/// [`StudyFile::into_study`]. Returns the raw study and the name of its source.
pub fn load_raw_study(path: Option<&Path>, overrides: &Overrides) -> Result<(StudyFile, String)> {
    let (text, file) = match path {
        None => (EMBEDDED_STUDY.to_string(), EMBEDDED_STUDY_NAME.to_string()),
        Some(p) => {
            let file = p.display().to_string();
            let text = std::fs::read_to_string(p).map_err(|e| Error::Study {
                file: file.clone(),
                key: crate::config::params::flag(Param::StudyFile).into(),
                reason: format!("cannot read the study file: {e}"),
            })?;
            (text, file)
        }
    };
    let mut raw = parse_study(&text, &file)?;
    raw.apply(overrides);
    Ok((raw, file))
}

/// Maps a toml/serde error to [`Error::Study`], locating the key from the error's span.
pub(super) fn toml_error(e: &toml::de::Error, text: &str, file: &str) -> Error {
    let message = e.message().trim().to_string();
    let Some(span) = e.span() else {
        return Error::Study {
            file: file.into(),
            key: "(file)".into(),
            reason: message,
        };
    };
    let start = span.start.min(text.len());
    let line_no = text[..start].matches('\n').count() + 1;
    let key = key_at(text, start);
    Error::Study {
        file: file.into(),
        key,
        reason: format!("{message} (line {line_no})"),
    }
}

/// The TOML path of the key on the line containing byte offset `pos`: the table header in
/// effect there plus the key before `=` (or the header itself for a header line).
fn key_at(text: &str, pos: usize) -> String {
    let line_start = text[..pos].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[pos..].find('\n').map_or(text.len(), |i| pos + i);
    let line = strip_comment(&text[line_start..line_end]).trim();
    let header_of = |l: &str| -> Option<String> {
        let l = strip_comment(l).trim();
        let inner = l.strip_prefix('[')?.trim_start_matches('[');
        let end = inner.find(']')?;
        Some(clean_key(&inner[..end]))
    };
    if let Some(h) = header_of(line) {
        return h;
    }
    // An unclosed header `[beam`: name what follows the bracket.
    if let Some(inner) = line.strip_prefix('[') {
        return clean_key(inner.trim_start_matches('['));
    }
    let table = text[..line_start]
        .lines()
        .rev()
        .find_map(header_of)
        .unwrap_or_default();
    let key = match line.find('=') {
        Some(i) => clean_key(&line[..i]),
        // A continuation line of a multi-line array: find the key above it.
        None => text[..line_start]
            .lines()
            .rev()
            .map(|l| strip_comment(l).trim().to_string())
            .find(|l| l.contains('=') || l.starts_with('['))
            .and_then(|l| l.find('=').map(|i| clean_key(&l[..i])))
            .unwrap_or_default(),
    };
    match (table.is_empty(), key.is_empty()) {
        (true, _) => key,
        (false, true) => table,
        (false, false) => format!("{table}.{key}"),
    }
}

fn strip_comment(l: &str) -> &str {
    // Good enough for key lookup: study values never contain '#' inside strings.
    l.split('#').next().unwrap_or("")
}

fn clean_key(k: &str) -> String {
    k.split('.')
        .map(|p| p.trim().trim_matches('"').trim_matches('\''))
        .collect::<Vec<_>>()
        .join(".")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_at_works() {
        let text = "name = \"x\"\n[beam]\nlength = 1\n# c\n[control.lqr]\nq = [1.0,\n  2.0]\n";
        assert_eq!(key_at(text, text.find("length").unwrap()), "beam.length");
        assert_eq!(key_at(text, 2), "name");
        assert_eq!(key_at(text, text.find("lqr").unwrap()), "control.lqr");
        assert_eq!(key_at(text, text.find("2.0").unwrap()), "control.lqr.q");
        assert_eq!(key_at("[beam\nlength = 1\n", 1), "beam");
    }
}
