//! Reading `runs.csv`: its rows by column name, every cell checked (yes/no, finite numbers,
//! the header's columns in the order this tool writes them).

use std::collections::BTreeMap;
use std::path::Path;

use super::{DAMAGE_COLUMNS, OUTCOME_COLUMNS};

/// A row of `runs.csv`, by column name. The header is shared by all rows of a file and a row
/// keeps its line whole (no field holds a comma), so memory stays small for large sweeps.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    columns: std::sync::Arc<Vec<String>>,
    line: String,
    /// The value of each column, as a byte range of `line`.
    spans: Vec<(u32, u32)>,
}

impl Row {
    /// A row from (column, value) pairs.
    pub fn from_pairs(pairs: &[(&str, String)]) -> Self {
        let columns = std::sync::Arc::new(pairs.iter().map(|p| p.0.to_string()).collect());
        Self::new(columns, pairs.iter().map(|p| p.1.as_str()))
    }

    fn new<'a>(
        columns: std::sync::Arc<Vec<String>>,
        values: impl Iterator<Item = &'a str>,
    ) -> Self {
        let mut line = String::new();
        let mut spans = Vec::new();
        for (k, v) in values.enumerate() {
            if k > 0 {
                line.push(',');
            }
            let a = line.len() as u32;
            line.push_str(v);
            spans.push((a, line.len() as u32));
        }
        Self {
            columns,
            line,
            spans,
        }
    }

    /// The value of column `c`.
    pub fn get(&self, c: &str) -> Option<&str> {
        let i = self.columns.iter().position(|h| h == c)?;
        let (a, b) = *self.spans.get(i)?;
        Some(&self.line[a as usize..b as usize])
    }

    /// The value of column `c` as a number (`None` when empty or absent).
    pub fn num(&self, c: &str) -> Option<f64> {
        self.get(c).and_then(|v| v.parse().ok())
    }

    /// Whether column `c` holds `true`.
    pub fn flag(&self, c: &str) -> bool {
        self.get(c) == Some("true")
    }

    /// The row as a CSV line.
    pub fn line(&self) -> &str {
        &self.line
    }

    /// The first column whose value differs from `other`'s (rows of one header).
    pub fn first_difference(&self, other: &Row) -> Option<&str> {
        self.columns
            .iter()
            .find(|c| self.get(c) != other.get(c))
            .map(String::as_str)
    }
}

impl std::ops::Index<&str> for Row {
    type Output = str;

    fn index(&self, c: &str) -> &str {
        self.get(c)
            .unwrap_or_else(|| panic!("runs.csv has no column `{c}`"))
    }
}

/// Whether a `runs.csv` header ends with the damage columns.
pub(super) fn has_damage_columns(h: &[String]) -> bool {
    h.len() >= DAMAGE_COLUMNS.len()
        && h[h.len() - DAMAGE_COLUMNS.len()..]
            .iter()
            .zip(DAMAGE_COLUMNS)
            .all(|(a, b)| a == b)
}

/// Columns that hold words, not numbers: the run's index and seed (checked as whole numbers),
/// the error and the crash's reason.
const WORD_COLUMNS: [&str; 4] = ["index", "seed", "error", "crash_reason"];

/// Columns of `runs.csv` that hold true or false (or nothing: a run that could not fly, or no
/// rotor named).
const YES_NO_COLUMNS: [&str; 6] = [
    "survived",
    "reached_goal",
    "collided",
    "detected",
    "recovered",
    "fault_correct",
];

/// Outcome columns that are counts, durations, a speed's size or a distance: never below zero.
/// (A normal speed is signed: a touch can begin moving apart.)
const NON_NEGATIVE_COLUMNS: [&str; 13] = [
    "impact_speed_mps",
    "latency_s",
    "false_positives",
    "flight_time_s",
    "poc_error_m",
    "time_to_stable_s",
    "repeat_collisions",
    "rotors_broken",
    "break_s",
    "fault_latency_s",
    "false_faults_withdrawn",
    "rotors_broken_on_ground",
    "others_struck",
];

/// What is wrong with a row's number cells (a drawn parameter, an outcome figure), if anything:
/// no finite number, or a negative one where none can be.
fn bad_number(row: &Row) -> Option<String> {
    for (col, &(a, b)) in row.columns.iter().zip(&row.spans) {
        let col = col.as_str();
        let v = &row.line[a as usize..b as usize];
        if v.is_empty() || WORD_COLUMNS.contains(&col) || YES_NO_COLUMNS.contains(&col) {
            continue;
        }
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() && (x >= 0.0 || !NON_NEGATIVE_COLUMNS.contains(&col)) => {}
            Ok(x) if x.is_finite() => {
                return Some(format!(
                    "column `{col}` holds `{v}`: expected a number of zero or more, or nothing"
                ));
            }
            _ => {
                return Some(format!(
                    "column `{col}` holds `{v}`: expected a finite number or nothing"
                ));
            }
        }
    }
    None
}

/// Read `runs.csv`: its parameter columns and its rows sorted by index (duplicates are errors
/// unless identical).
pub fn read_runs(path: &Path) -> Result<(Vec<String>, Vec<Row>), String> {
    let file =
        std::fs::File::open(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    read_runs_from(path, std::io::BufReader::new(file)).map(|r| (r.params, r.rows))
}

/// What [`read_runs_from`] reads of a `runs.csv`.
pub(super) struct Runs {
    /// Its parameter columns.
    pub(super) params: Vec<String>,
    /// Its rows, sorted by index.
    pub(super) rows: Vec<Row>,
    /// Whether it has the damage columns.
    pub(super) damage: bool,
}

/// The bytes of `runs.csv` up to its last line end, and whether a row after it was cut short
/// (a sweep writing it, or killed while it wrote).
pub(super) fn complete_rows(bytes: &[u8]) -> (&[u8], bool) {
    let end = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    (&bytes[..end], end < bytes.len())
}

/// [`read_runs`] of the text of `runs.csv` read from `input`, and whether it has the damage
/// columns; `path` names it in errors.
pub(super) fn read_runs_from(path: &Path, input: impl std::io::Read) -> Result<Runs, String> {
    let mut rdr = csv::Reader::from_reader(input);
    let h: Vec<String> = rdr
        .headers()
        .map_err(|e| format!("{}: {e}", path.display()))?
        .iter()
        .map(String::from)
        .collect();
    let damage = has_damage_columns(&h);
    let tail = OUTCOME_COLUMNS.len() + if damage { DAMAGE_COLUMNS.len() } else { 0 };
    if h.len() < 2 + tail || h[0] != "index" || h[1] != "seed" {
        return Err(format!("{}: not a runs.csv of this tool", path.display()));
    }
    // The outcome (and damage) columns, by name and in order: the rows are read by name.
    let expected = OUTCOME_COLUMNS
        .iter()
        .chain(if damage { &DAMAGE_COLUMNS[..] } else { &[] });
    if let Some((got, want)) = h[h.len() - tail..]
        .iter()
        .zip(expected)
        .find(|(got, want)| got != *want)
    {
        return Err(format!(
            "{}: header: column `{got}` where a runs.csv of this tool has `{want}`",
            path.display()
        ));
    }
    let params = h[2..h.len() - tail].to_vec();
    let mut rows: BTreeMap<u64, Row> = BTreeMap::new();
    let columns = std::sync::Arc::new(h.clone());
    for rec in rdr.records() {
        let rec = rec.map_err(|e| format!("{}: {e}", path.display()))?;
        let row = Row::new(columns.clone(), rec.iter());
        let i: u64 = row["index"]
            .parse()
            .map_err(|_| format!("{}: bad index `{}`", path.display(), &row["index"]))?;
        if row["seed"].parse::<u64>().is_err() {
            return Err(format!(
                "{}: run {i}: bad seed `{}`: expected a whole number from 0 to {}",
                path.display(),
                &row["seed"],
                u64::MAX
            ));
        }
        // The yes/no columns: anything else is not this tool's row.
        for col in YES_NO_COLUMNS {
            if let Some(v) = row.get(col)
                && !matches!(v, "" | "true" | "false")
            {
                return Err(format!(
                    "{}: run {i}: column `{col}` holds `{v}`: expected true, false or nothing",
                    path.display()
                ));
            }
        }
        if let Some(e) = bad_number(&row) {
            return Err(format!("{}: run {i}: {e}", path.display()));
        }
        if let Some(old) = rows.get(&i)
            && old != &row
        {
            return Err(format!(
                "{}: run {i} appears twice with different results",
                path.display()
            ));
        }
        rows.insert(i, row);
    }
    Ok(Runs {
        params,
        rows: rows.into_values().collect(),
        damage,
    })
}
