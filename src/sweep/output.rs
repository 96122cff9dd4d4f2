//! `runs.csv` (appended and flushed as runs finish, resumable), merging shard directories, and
//! the derived reports.

use std::collections::{BTreeMap, HashSet};
use std::io::Write;
use std::path::Path;

mod read;
pub use read::{Row, read_runs};
use read::{Runs, complete_rows, read_runs_from};

use super::RunResult;
use super::stats::{Summary, factors, summary};

/// Outcome columns of `runs.csv`, after `index`, `seed` and the varied parameters.
pub const OUTCOME_COLUMNS: [&str; 32] = [
    "error",
    "survived",
    "reached_goal",
    "collided",
    "impact_speed_mps",
    "impact_normal_speed_mps",
    "detected",
    "latency_s",
    "false_positives",
    "flight_time_s",
    "poc_error_m",
    "poc_direction_error_deg",
    "recovered",
    "time_to_stable_s",
    "altitude_lost_m",
    "repeat_collisions",
    "crash_reason",
    "crash_acc_x",
    "crash_acc_y",
    "crash_acc_z",
    "crash_rate_x",
    "crash_rate_y",
    "crash_rate_z",
    "response_rate_x",
    "response_rate_y",
    "response_rate_z",
    "crash_angle_x",
    "crash_angle_y",
    "crash_angle_z",
    "response_angle_x",
    "response_angle_y",
    "response_angle_z",
];

/// Columns a sweep with propeller damage or a motor failure adds at the end: the broken rotors,
/// the first break's time and normal speed (strikes), the rotor the fault detector named,
/// whether it is one that broke, its latency from the first break, and the normal speed of the
/// first ground touch after that break, and the declarations withdrawn that had named a rotor
/// not broken then; the height and vertical velocity of the center of mass at the first break
/// and when the fault response began, with the tilt and yaw rate then; and how many of the
/// broken rotors broke on the ground (a landing or a crash after the impact: the others are the
/// impact's, or the scenario's failure); how long the vehicle stayed on obstacles after the first
/// break, and how many other propellers touched one within 0.1 s of it. Sweeps without either
/// keep the columns they had.
pub const DAMAGE_COLUMNS: [&str; 21] = [
    "rotors_broken",
    "break_s",
    "break_normal_speed_mps",
    "fault_rotor",
    "fault_correct",
    "fault_latency_s",
    "landing_speed_mps",
    "false_faults_withdrawn",
    "break_height_m",
    "break_vz_mps",
    "response_height_m",
    "response_vz_mps",
    "response_tilt_deg",
    "response_yaw_rate_radps",
    "rotors_broken_on_ground",
    "break_contact_s",
    "others_struck",
    "free_height_m",
    "free_vz_mps",
    "free_tilt_deg",
    "free_tilt_rate_radps",
];

/// Whether runs of `sc` carry [`DAMAGE_COLUMNS`].
pub fn damage_columns(sc: &crate::config::Scenario) -> bool {
    sc.vehicle.params.damage.enabled || sc.motor_failure.is_some()
}

/// The `runs.csv` header of a sweep with these parameter columns (and the damage columns).
pub fn header(params: &[String], damage: bool) -> Vec<String> {
    let mut h = vec!["index".to_string(), "seed".to_string()];
    h.extend(params.iter().cloned());
    h.extend(OUTCOME_COLUMNS.iter().map(|s| s.to_string()));
    if damage {
        h.extend(DAMAGE_COLUMNS.iter().map(|s| s.to_string()));
    }
    h
}

/// A number cell: empty where the number is not finite (no run writes one; the reader refuses
/// one, so a sweep never writes a row its `--resume` would refuse).
pub(crate) fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        String::new()
    }
}

fn opt(x: Option<f64>) -> String {
    x.map_or(String::new(), num)
}

/// The CSV fields of a run (with the damage columns).
pub fn fields(r: &RunResult, damage: bool) -> Vec<String> {
    let mut f = vec![r.index.to_string(), r.seed.to_string()];
    f.extend(r.params.iter().map(|&p| num(p)));
    match &r.outcome {
        Err(e) => {
            f.push(e.replace('\n', " ").replace(',', ";"));
            f.extend(std::iter::repeat_n(
                String::new(),
                OUTCOME_COLUMNS.len() - 1 + if damage { DAMAGE_COLUMNS.len() } else { 0 },
            ));
        }
        Ok(o) => {
            let first = o.collisions.first();
            // Detected: a detection within the window after the *first* collision's touch
            // (not a later one), with its latency from that touch.
            let hit = first.and_then(|c| {
                o.detections
                    .iter()
                    .find(|d| d.t >= c.t - 1e-9 && d.t - c.t <= crate::outcome::DETECTION_WINDOW_S)
            });
            let latency = match (first, hit) {
                (Some(c), Some(d)) => Some(crate::outcome::r6(d.t - c.t)),
                _ => None,
            };
            let t1 = o.table_i.unwrap_or_default();
            f.push(String::new());
            f.push(o.survived.to_string());
            f.push(o.reached_goal.to_string());
            f.push(first.is_some().to_string());
            f.push(opt(first.map(|c| c.speed)));
            f.push(opt(first.map(|c| c.normal_speed)));
            f.push(first.map_or(String::new(), |_| hit.is_some().to_string()));
            f.push(opt(latency));
            f.push(o.false_positives.to_string());
            f.push(num(o.flight_time_s));
            f.push(opt(o.poc_error_m));
            f.push(opt(hit.and_then(|d| d.poc_direction_error_deg)));
            f.push(o.recovered.map_or(String::new(), |b| b.to_string()));
            f.push(opt(o.time_to_stable_s));
            f.push(opt(o.altitude_lost_m));
            f.push(o.repeat_collisions.to_string());
            f.push(o.crash_reason.clone().unwrap_or_default().replace(',', ";"));
            let table = o.table_i.is_some();
            for v in [
                t1.crash_linear_acc,
                t1.crash_angular_rate,
                t1.response_angular_rate,
                t1.crash_max_angle,
                t1.response_max_angle,
            ] {
                for x in v {
                    f.push(if table { num(x) } else { String::new() });
                }
            }
            if damage {
                let first = o.rotors_broken.first();
                f.push(o.rotors_broken.len().to_string());
                f.push(opt(first.map(|b| b.t_s)));
                f.push(opt(first.and_then(|b| b.normal_speed_mps)));
                f.push(
                    o.fault
                        .as_ref()
                        .map_or(String::new(), |x| x.rotor.to_string()),
                );
                f.push(
                    o.fault
                        .as_ref()
                        .map_or(String::new(), |x| x.correct.to_string()),
                );
                f.push(opt(o.fault.as_ref().and_then(|x| x.latency_s)));
                f.push(opt(o.landing_speed_mps));
                f.push(o.false_faults_withdrawn.to_string());
                f.push(opt(first.map(|b| b.height_m)));
                f.push(opt(first.map(|b| b.vz_mps)));
                f.push(opt(o.fault.as_ref().and_then(|x| x.response_height_m)));
                f.push(opt(o.fault.as_ref().and_then(|x| x.response_vz_mps)));
                f.push(opt(o.fault.as_ref().and_then(|x| x.response_tilt_deg)));
                f.push(opt(o
                    .fault
                    .as_ref()
                    .and_then(|x| x.response_yaw_rate_radps)));
                f.push(
                    o.rotors_broken
                        .iter()
                        .filter(|b| b.on_ground)
                        .count()
                        .to_string(),
                );
                f.push(opt(first.map(|b| b.contact_after_s)));
                f.push(first.map_or(String::new(), |b| b.others_struck.to_string()));
                let free = first.and_then(|b| b.free);
                f.push(opt(free.map(|s| s.height_m)));
                f.push(opt(free.map(|s| s.vz_mps)));
                f.push(opt(free.map(|s| s.tilt_deg)));
                f.push(opt(free.map(|s| s.tilt_rate_radps)));
            }
        }
    }
    f
}

/// An open `runs.csv`: the indices it holds, and a writer that appends and flushes each row.
pub struct RunsFile {
    out: std::fs::File,
    damage: bool,
    /// Indices in the file when it was opened (a resumed sweep's).
    pub done: HashSet<u64>,
}

impl RunsFile {
    /// Open `path` for a sweep with these parameter columns. A new file gets the header; an
    /// existing one needs `resume`, must have the same header, and loses a partly written last
    /// row (a sweep killed mid-write). Its rows must be this sweep's: each run once, with the
    /// seed `seed_of` its index.
    pub fn open(
        path: &Path,
        params: &[String],
        damage: bool,
        resume: bool,
        seed_of: impl Fn(u64) -> u64,
    ) -> Result<Self, String> {
        let want = header(params, damage).join(",");
        let mut done = HashSet::new();
        if path.exists() {
            if !resume {
                return Err(format!(
                    "{} exists: pass --resume to continue that sweep, or choose another --out",
                    path.display()
                ));
            }
            let bytes =
                std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            let (kept, _) = complete_rows(&bytes);
            let complete = kept.len();
            let text = String::from_utf8_lossy(kept).into_owned();
            let mut lines = text.lines();
            match lines.next() {
                Some(h) if h == want => {}
                Some(_) => {
                    return Err(format!(
                        "{}: its columns differ from this sweep's (another scenario or [monte_carlo] table?)",
                        path.display()
                    ));
                }
                None => {}
            }
            // Every row kept must be one the summary can read and one this sweep wrote (each
            // run once, with its index's seed), before the file is touched.
            let mend = "the rows of a sweep to resume must be as this tool wrote them: mend or remove that row";
            if complete > 0 {
                read_runs_from(path, kept).map_err(|e| format!("{e}; {mend}"))?;
            }
            for (k, l) in lines.enumerate() {
                let mut cells = l.split(',');
                let Some(i) = cells.next().and_then(|s| s.parse::<u64>().ok()) else {
                    continue;
                };
                let seed = cells.next().unwrap_or("");
                let seed_want = seed_of(i);
                let foreign = if !done.insert(i) {
                    "appears a second time".to_string()
                } else if seed.parse::<u64>().ok() != Some(seed_want) {
                    format!("holds seed `{seed}`, not this sweep's {seed_want}")
                } else {
                    continue;
                };
                return Err(format!(
                    "{}:{}: run {i} {foreign}; {mend}",
                    path.display(),
                    k + 2
                ));
            }
            // A row cut short (a sweep killed while it wrote) is dropped and flown again.
            let f = std::fs::OpenOptions::new()
                .write(true)
                .open(path)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            f.set_len(complete as u64)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            if complete == 0 {
                drop(f);
                std::fs::write(path, format!("{want}\n"))
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
        } else {
            std::fs::write(path, format!("{want}\n"))
                .map_err(|e| format!("cannot create {}: {e}", path.display()))?;
        }
        let out = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| format!("cannot append to {}: {e}", path.display()))?;
        Ok(Self { out, damage, done })
    }

    /// Append one run and flush it to the file.
    pub fn append(&mut self, r: &RunResult) -> Result<(), String> {
        let line = fields(r, self.damage).join(",");
        self.out
            .write_all(format!("{line}\n").as_bytes())
            .and_then(|_| self.out.flush())
            .map_err(|e| format!("writing runs.csv: {e}"))?;
        Ok(())
    }
}

/// Merge the `runs.csv` of several directories into `out`, sorted by index.
pub fn merge(dirs: &[&Path], out: &Path) -> Result<Summary, String> {
    if dirs.is_empty() {
        return Err("nothing to merge".into());
    }
    super::dir::not_a_file(out, "the merged sweep")?;
    super::dir::check_merge_paths(dirs, out)?;
    let created = !out.exists();
    // Held until the merge is written: a sweep that writes `out` refuses to start meanwhile,
    // and the merge refuses a directory a sweep is writing.
    let mut held = false;
    let merged = super::dir::take_out_dir(out, "the merged sweep").and_then(|lock| {
        held = true;
        let merged =
            super::dir::check_merge(dirs, out).and_then(|origins| merge_rows(dirs, &origins, out));
        drop(lock);
        merged
    });
    // Only what this merge held is its to remove: a directory another writer locked is not.
    if merged.is_err() && created && held {
        // A directory made for a merge that failed or was refused: not left behind (with a
        // fingerprint alone, a later sweep there would take it for another sweep's).
        let _ = std::fs::remove_dir_all(out);
    }
    merged
}

/// [`merge`]'s work once `out` is held: read every directory's rows and write them, merged.
/// `origins`: what each directory's fingerprint says of its rows ([`super::dir::check_merge`]).
fn merge_rows(
    dirs: &[&Path],
    origins: &[super::dir::RowOrigin],
    out: &Path,
) -> Result<Summary, String> {
    let mut names: Option<Vec<String>> = None;
    let mut damage: Option<bool> = None;
    let mut all: BTreeMap<u64, Row> = BTreeMap::new();
    // Which directory each run was first read from.
    let mut from: BTreeMap<u64, usize> = BTreeMap::new();
    for (k, d) in dirs.iter().enumerate() {
        let path = d.join("runs.csv");
        let bytes =
            std::fs::read(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        if let Ok(held) = std::fs::read_to_string(d.join(super::dir::LOCK)) {
            eprintln!(
                "warning: {} is being written ({}): the rows it holds now are merged; merge again once its sweep ends",
                d.display(),
                held.trim().replace('\n', ", ")
            );
        }
        let (kept, torn) = complete_rows(&bytes);
        if torn {
            eprintln!(
                "warning: {}: its last row is cut short (its sweep is writing it, or was killed): left out; resume that sweep, then merge again",
                path.display()
            );
        }
        let Runs {
            params: n,
            rows,
            damage: has,
        } = read_runs_from(&path, kept)?;
        match damage {
            None => damage = Some(has),
            Some(first) if first != has => {
                return Err(format!(
                    "{}: {} the damage columns and the first directory's {}",
                    path.display(),
                    if has { "has" } else { "lacks" },
                    if first { "has them" } else { "does not" }
                ));
            }
            _ => {}
        }
        match &names {
            None => names = Some(n),
            Some(m) if *m != n => {
                return Err(format!(
                    "{}: its parameter columns differ from the first directory's",
                    d.display()
                ));
            }
            _ => {}
        }
        // Each row as its sweep wrote it: its index's seed, and an index of its shard.
        let super::dir::RowOrigin {
            base_seed: base,
            shard,
        } = origins[k];
        let mend = "the rows to merge must be as their sweep wrote them: mend or remove that row";
        for r in rows {
            let i: u64 = r["index"].parse().expect("checked by read_runs");
            if let Some(b) = base
                && r["seed"] != super::run_seed(b, i).to_string()
            {
                return Err(format!(
                    "{}: run {i} holds seed `{}`, not its sweep's {} (base seed {b}); {mend}",
                    path.display(),
                    &r["seed"],
                    super::run_seed(b, i)
                ));
            }
            if let Some((k, n)) = shard
                && i % n != k - 1
            {
                return Err(format!(
                    "{}: run {i} is not one of shard {k}/{n}'s (the indices i with i mod {n} = {}); {mend}",
                    path.display(),
                    k - 1
                ));
            }
            if let Some(old) = all.get(&i)
                && old != &r
            {
                let column = old.first_difference(&r).unwrap_or("index");
                return Err(format!(
                    "run {i} differs between {} and {}: column {column} is {:?} in one, {:?} in the other",
                    dirs[from[&i]].display(),
                    d.display(),
                    old.get(column).unwrap_or(""),
                    r.get(column).unwrap_or("")
                ));
            }
            from.insert(i, k);
            all.insert(i, r);
        }
    }
    let names = names.ok_or("nothing to merge")?;
    // Shards of one sweep fill 0..runs: a gap is an unfinished shard, or shards of sweeps
    // with different --runs.
    if let Some(&max) = all.keys().next_back()
        && (all.len() as u64) <= max
    {
        let first = (0..=max).find(|i| !all.contains_key(i)).unwrap_or(max);
        eprintln!(
            "warning: the merged runs leave {} of the indices 0-{max} out (the first: {first}): an unfinished shard, or shards of sweeps with different --runs; the summary covers only the runs present",
            max + 1 - all.len() as u64
        );
    }
    let h = header(&names, damage.unwrap_or(false));
    let mut text = h.join(",") + "\n";
    for r in all.values() {
        text.push_str(&h.iter().map(|c| &r[c]).collect::<Vec<_>>().join(","));
        text.push('\n');
    }
    std::fs::write(out.join("runs.csv"), text)
        .map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    let rows: Vec<Row> = all.into_values().collect();
    write_reports(out, &names, &rows)
}

/// Write `summary.json`, `factors.md` and `factors.csv` for these rows.
pub fn write_reports(dir: &Path, params: &[String], rows: &[Row]) -> Result<Summary, String> {
    let s = summary(rows, params);
    let json = serde_json::to_string_pretty(&s).expect("summary serializes");
    std::fs::write(dir.join("summary.json"), json + "\n")
        .map_err(|e| format!("cannot write summary.json: {e}"))?;
    let (md, csv) = factors(rows);
    std::fs::write(dir.join("factors.md"), md)
        .map_err(|e| format!("cannot write factors.md: {e}"))?;
    std::fs::write(dir.join("factors.csv"), csv)
        .map_err(|e| format!("cannot write factors.csv: {e}"))?;
    super::plots::write_plots(dir, params, rows).map_err(|e| format!("plots: {e}"))?;
    Ok(s)
}
