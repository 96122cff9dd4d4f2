//! Errors about user input: every one names the file, the line and column, the field, and what
//! was expected.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// A bad input file or value.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    /// The file at fault.
    pub file: PathBuf,
    /// 1-based line and column of the offending text, when known.
    pub location: Option<(usize, usize)>,
    /// Dotted path of the field, e.g. `obstacles[1].radius_m`, when known.
    pub field: Option<String>,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some((line, col)) = self.location {
            write!(f, ":{line}:{col}")?;
        }
        write!(f, ": ")?;
        if let Some(field) = &self.field {
            write!(f, "field `{field}`: ")?;
        }
        write!(f, "{}", compact_numbers(&self.message))
    }
}

/// `message` with every number written out in more than 20 digits (a float such as 1e300 that
/// `{}` prints in full, 301 digits) in scientific notation. Whole numbers up to 20 digits (a
/// seed, a `u64`) stay as they are.
pub fn compact_numbers(message: &str) -> std::borrow::Cow<'_, str> {
    let is_num = |c: char| c.is_ascii_digit() || c == '.';
    let long = |t: &str| t.chars().filter(char::is_ascii_digit).count() > 20;
    if !message.split(|c: char| !is_num(c)).any(long) {
        return message.into();
    }
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(start) = rest.find(|c: char| c.is_ascii_digit()) {
        out.push_str(&rest[..start]);
        let tail = &rest[start..];
        let end = tail.find(|c: char| !is_num(c)).unwrap_or(tail.len());
        let token = &tail[..end];
        match token.parse::<f64>() {
            Ok(v) if long(token) => out.push_str(&format!("{v:e}")),
            _ => out.push_str(token),
        }
        rest = &tail[end..];
    }
    out.push_str(rest);
    out.into()
}

impl std::error::Error for InputError {}

impl InputError {
    /// An error about a whole file (cannot be read, ...).
    pub fn file(file: &Path, message: impl Into<String>) -> Self {
        Self {
            file: file.to_path_buf(),
            location: None,
            field: None,
            message: message.into(),
        }
    }

    /// An error about `field` of a TOML file whose text is `text`; the location is looked up.
    pub fn field(file: &Path, text: &str, field: &str, message: impl Into<String>) -> Self {
        let span = locate(text, field);
        Self {
            file: file.to_path_buf(),
            location: span.map(|s| line_col(text, s.start)),
            field: Some(field.to_string()),
            message: message.into(),
        }
    }

    /// An error from the TOML parser or deserializer.
    pub fn from_toml(file: &Path, text: &str, e: &toml::de::Error) -> Self {
        let span = e.span();
        let mut field = span.as_ref().and_then(|s| path_at(text, s.start));
        let mut message = e.message().trim().to_string();
        // The parser says "duplicate key" at the key's second place: name the key.
        if message == "duplicate key"
            && let Some(s) = &span
            && let Some(key) = text.get(s.clone()).map(str::trim).filter(|k| !k.is_empty())
        {
            message = format!("the key `{key}` is given twice: expected each key once in a table");
        }
        if message.contains("value was too large") {
            message = format!(
                "{message}: expected an integer of at most {} (TOML's integers are 64-bit)",
                i64::MAX
            );
        }
        // A required key left out: the deserializer points at the table that lacks it (the
        // whole file for a top-level one); name the key itself.
        if let Some(key) = message
            .strip_prefix("missing field `")
            .and_then(|m| m.strip_suffix('`'))
            .map(str::to_string)
        {
            let table = span
                .as_ref()
                .filter(|s| s.start > 0)
                .and_then(|_| field.clone());
            field = Some(table.map_or_else(|| key.clone(), |t| format!("{t}.{key}")));
            message = "is required and missing".into();
        }
        Self {
            file: file.to_path_buf(),
            location: span.map(|s| line_col(text, s.start)),
            field,
            message,
        }
    }
}

/// 1-based line and column (in characters) of byte `offset` in `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

/// The segments of a dotted path with `[i]` indices. A malformed path (`a[`, `a[x]`, `a[[1]]`,
/// an empty key) gives a key no table holds, so every lookup of it fails.
fn segments(path: &str) -> Vec<Seg<'_>> {
    const NOWHERE: Seg<'static> = Seg::Key("\u{0}malformed path");
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() && (out.is_empty() || rest.is_empty()) {
            return vec![NOWHERE];
        }
        if !key.is_empty() {
            out.push(Seg::Key(key));
        }
        while !rest.is_empty() {
            let index = rest
                .strip_prefix('[')
                .and_then(|r| r.split_once(']'))
                .and_then(|(i, after)| Some((i.parse::<usize>().ok()?, after)));
            match index {
                Some((i, after)) => {
                    out.push(Seg::Index(i));
                    rest = after;
                }
                None => return vec![NOWHERE],
            }
        }
    }
    out
}

/// Byte span of the value at dotted `path` (e.g. `obstacles[1].radius_m`) in a TOML text. When
/// the full path is absent, the span of its longest present prefix.
pub fn locate(text: &str, path: &str) -> Option<Range<usize>> {
    let root = DeTable::parse(text).ok()?;
    let mut best = None;
    let mut table: Option<&DeTable<'_>> = Some(root.get_ref());
    let mut array: Option<&[Spanned<DeValue<'_>>]> = None;
    for seg in segments(path) {
        let value: &Spanned<DeValue<'_>> = match seg {
            Seg::Key(k) => {
                let t = table?;
                let (_, v) = t.iter().find(|(key, _)| key.get_ref().as_ref() == k)?;
                v
            }
            Seg::Index(i) => array?.get(i)?,
        };
        best = Some(value.span());
        table = None;
        array = None;
        match value.get_ref() {
            DeValue::Table(t) => table = Some(t),
            DeValue::Array(a) => array = Some(&a[..]),
            _ => {}
        }
    }
    best
}

/// The value at dotted `path` in a parsed TOML table.
pub fn value_at<'a>(table: &'a toml::Table, path: &str) -> Option<&'a toml::Value> {
    let mut cur: Option<&toml::Value> = None;
    for seg in segments(path) {
        cur = match (seg, cur) {
            (Seg::Key(k), None) => table.get(k),
            (Seg::Key(k), Some(toml::Value::Table(t))) => t.get(k),
            (Seg::Index(i), Some(toml::Value::Array(a))) => a.get(i),
            _ => None,
        };
        cur?;
    }
    cur
}

/// Set the value at dotted `path` to `v`, adding the key (and any table on the way) where it is
/// absent; an array element must exist. A number takes the kind of the one it replaces (an
/// integer field gets `v` rounded). The error says which part of the path is not there.
pub fn set_value(table: &mut toml::Table, path: &str, v: toml::Value) -> Result<(), String> {
    let segs = segments(path);
    if segs
        .iter()
        .any(|s| matches!(s, Seg::Key(k) if k.starts_with('\u{0}')))
    {
        return Err(format!(
            "`{path}`: not a field path: expected keys joined by dots, each with any [i] indices after it (e.g. `obstacles[0].radius_m`)"
        ));
    }
    let mut root = toml::Value::Table(std::mem::take(table));
    let r = set_in(&mut root, &segs, v, path);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    r
}

fn set_in(
    cur: &mut toml::Value,
    segs: &[Seg<'_>],
    v: toml::Value,
    path: &str,
) -> Result<(), String> {
    let Some((seg, rest)) = segs.split_first() else {
        *cur = same_kind(cur, v);
        return Ok(());
    };
    let next = match (seg, cur) {
        (Seg::Key(k), toml::Value::Table(t)) => {
            if rest.is_empty() && !t.contains_key(*k) {
                t.insert(k.to_string(), v);
                return Ok(());
            }
            t.entry(*k)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        }
        (Seg::Index(i), toml::Value::Array(a)) => {
            let n = a.len();
            a.get_mut(*i)
                .ok_or_else(|| format!("`{path}`: index [{i}] past the {n} elements there"))?
        }
        (Seg::Key(k), _) => return Err(format!("`{path}`: `{k}` is under a value, not a table")),
        (Seg::Index(i), _) => return Err(format!("`{path}`: [{i}] indexes what is not an array")),
    };
    set_in(next, rest, v, path)
}

fn same_kind(old: &toml::Value, v: toml::Value) -> toml::Value {
    match (old, &v) {
        (toml::Value::Integer(_), toml::Value::Float(f)) if f.fract() == 0.0 => {
            toml::Value::Integer(*f as i64)
        }
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
        _ => v,
    }
}

/// Set the number at dotted `path` (which must exist) to `v`; an integer field gets `v` rounded.
pub fn set_number(table: &mut toml::Table, path: &str, v: f64) -> bool {
    let segs = segments(path);
    let mut cur: Option<&mut toml::Value> = None;
    for seg in segs {
        cur = match (seg, cur) {
            (Seg::Key(k), None) => table.get_mut(k),
            (Seg::Key(k), Some(toml::Value::Table(t))) => t.get_mut(k),
            (Seg::Index(i), Some(toml::Value::Array(a))) => a.get_mut(i),
            _ => None,
        };
        if cur.is_none() {
            return false;
        }
    }
    match cur {
        Some(x @ toml::Value::Float(_)) => {
            *x = toml::Value::Float(v);
            true
        }
        // A number written without a decimal point takes the value as drawn: a whole value
        // stays an integer, any other becomes a float (a real quantity such as a speed may be
        // written `1`; an integer field such as a rotor is varied over whole values only).
        Some(x @ toml::Value::Integer(_)) => {
            *x = if v.fract() == 0.0 && v.abs() < 9.0e15 {
                toml::Value::Integer(v as i64)
            } else {
                toml::Value::Float(v)
            };
            true
        }
        _ => false,
    }
}

/// Dotted path of the innermost key or value whose span contains byte `offset`.
pub fn path_at(text: &str, offset: usize) -> Option<String> {
    let root = DeTable::parse(text).ok()?;
    let mut path = String::new();
    walk_table(root.get_ref(), offset, &mut path).then_some(path)
}

fn walk_table(t: &DeTable<'_>, offset: usize, path: &mut String) -> bool {
    for (key, value) in t.iter() {
        let in_key = key.span().contains(&offset);
        let in_value = value.span().contains(&offset) || value_contains(value.get_ref(), offset);
        if in_key || in_value {
            if !path.is_empty() {
                path.push('.');
            }
            path.push_str(key.get_ref());
            if in_value {
                walk_value(value.get_ref(), offset, path);
            }
            return true;
        }
    }
    false
}

fn value_contains(v: &DeValue<'_>, offset: usize) -> bool {
    match v {
        DeValue::Table(t) => t.iter().any(|(k, v)| {
            k.span().contains(&offset)
                || v.span().contains(&offset)
                || value_contains(v.get_ref(), offset)
        }),
        DeValue::Array(a) => a
            .iter()
            .any(|v| v.span().contains(&offset) || value_contains(v.get_ref(), offset)),
        _ => false,
    }
}

fn walk_value(v: &DeValue<'_>, offset: usize, path: &mut String) {
    match v {
        DeValue::Table(t) => {
            walk_table(t, offset, path);
        }
        DeValue::Array(a) => {
            for (i, item) in a.iter().enumerate() {
                if item.span().contains(&offset) || value_contains(item.get_ref(), offset) {
                    path.push_str(&format!("[{i}]"));
                    walk_value(item.get_ref(), offset, path);
                    return;
                }
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "name = \"x\"\n[body]\nmass_kg = -1.0\ninertia = [1, 2, 3]\n\n[[obstacles]]\nradius_m = 0.1\n\n[[obstacles]]\nradius_m = 0.0\n";

    #[test]
    fn a_duplicate_key_is_named() {
        let text = "seed = 1\nduration_s = 2.0\nseed = 2\n";
        let e = toml::from_str::<toml::Table>(text).unwrap_err();
        let e = InputError::from_toml(Path::new("a.toml"), text, &e);
        assert_eq!(e.location, Some((3, 1)), "{e}");
        assert!(e.message.contains("the key `seed` is given twice"), "{e}");
    }

    #[test]
    fn a_missing_key_is_named_with_its_table() {
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct Imu {
            rate_hz: f64,
            latency_s: f64,
        }
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct File {
            name: String,
            imu: Imu,
        }
        for (text, line, field) in [
            ("name = \"x\"\n", 1, "imu"),
            ("name = \"x\"\n[imu]\nlatency_s = 0.0\n", 2, "imu.rate_hz"),
        ] {
            let e = toml::from_str::<File>(text).unwrap_err();
            let e = InputError::from_toml(Path::new("v.toml"), text, &e);
            assert_eq!(e.field.as_deref(), Some(field), "{e}");
            assert_eq!(e.location.map(|l| l.0), Some(line), "{e}");
            assert_eq!(e.message, "is required and missing", "{e}");
        }
    }

    #[test]
    fn a_number_of_hundreds_of_digits_is_written_short_and_a_seed_is_kept() {
        let huge = format!("expected a finite number within ±1000 m, got {}", 1e300);
        assert!(huge.len() > 300);
        assert_eq!(
            compact_numbers(&huge),
            "expected a finite number within ±1000 m, got 1e300"
        );
        let seed = "run 3 holds seed 18446744073709551615, at 0.25 s";
        assert_eq!(compact_numbers(seed), seed);
        let e = InputError::file(Path::new("a.toml"), format!("got -{}", 2.5e40));
        assert_eq!(e.to_string(), "a.toml: got -2.5e40");
    }

    #[test]
    fn locates_dotted_paths() {
        let s = locate(TEXT, "body.mass_kg").unwrap();
        assert_eq!(&TEXT[s.clone()], "-1.0");
        assert_eq!(line_col(TEXT, s.start), (3, 11));
        let s = locate(TEXT, "obstacles[1].radius_m").unwrap();
        assert_eq!(line_col(TEXT, s.start), (10, 12));
        let s = locate(TEXT, "body.inertia[2]").unwrap();
        assert_eq!(&TEXT[s], "3");
    }

    #[test]
    fn finds_the_path_at_an_offset() {
        let off = TEXT.find("0.0").unwrap();
        assert_eq!(path_at(TEXT, off).as_deref(), Some("obstacles[1].radius_m"));
        let off = TEXT.find("mass_kg").unwrap();
        assert_eq!(path_at(TEXT, off).as_deref(), Some("body.mass_kg"));
    }
}
