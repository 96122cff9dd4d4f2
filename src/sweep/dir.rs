//! What a sweep directory records of what produced it, and who writes it.
//!
//! - `fingerprint.json`: the scenario and vehicle files (their names and a hash of their text),
//!   the varied parameters with their distributions, the base seed, the detector and its data
//!   path, recovery, the shard and the program version. `--resume` and `fcr merge` refuse a
//!   directory whose fingerprint differs, naming what differs (the shard may differ in a merge:
//!   that is what shards are for).
//! - `.lock`: held while a sweep writes the directory (host, process id, start time). A second
//!   writer is refused at once, naming the first; a lock whose process is gone (on this host)
//!   is taken over with a warning.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::config::Scenario;

/// Name of the fingerprint file.
pub const FINGERPRINT: &str = "fingerprint.json";
/// Name of the lock file.
pub const LOCK: &str = ".lock";

/// 64-bit FNV-1a of a text: a stable hash (the same across builds and machines).
fn fnv1a(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The fingerprint of a sweep of `sc` (shard `k/n`), as ordered (key, value) pairs.
pub fn fingerprint(sc: &Scenario, shard: (u64, u64)) -> BTreeMap<String, String> {
    let mut f = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        f.insert(k.to_string(), v);
    };
    // The files by name and content: the same sweep resumes from any directory and after the
    // project moved; another file of the same name differs in its text.
    let name = |p: &Path| {
        p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    put("scenario_file", name(&sc.path));
    put("scenario_text_fnv1a", fnv1a(&sc.text));
    put("vehicle_file", name(&sc.vehicle.path));
    put("vehicle_text_fnv1a", fnv1a(&sc.vehicle.text));
    if let Some(mc) = &sc.monte_carlo {
        put("base_seed", mc.base_seed.to_string());
        put(
            "varied",
            mc.vary
                .iter()
                .map(|(p, d)| format!("{p} = {d:?}"))
                .collect::<Vec<_>>()
                .join("; "),
        );
    }
    put("detector", sc.detector.clone());
    put(
        "detector_data",
        if sc.detector_onboard {
            "onboard"
        } else {
            "telemetry"
        }
        .into(),
    );
    put("recovery", sc.recovery.to_string());
    // Only where set: the fingerprints of sweeps without it stay as they were.
    if sc.fault_oracle {
        put("fault_oracle", "true".into());
    }
    if sc.fault_oracle_delay_s != 0.0 {
        put("fault_oracle_delay_s", sc.fault_oracle_delay_s.to_string());
    }
    put("shard", format!("{}/{}", shard.0, shard.1));
    put("program_version", env!("CARGO_PKG_VERSION").into());
    f
}

fn read_fingerprint(dir: &Path) -> Result<Option<BTreeMap<String, String>>, String> {
    let path = dir.join(FINGERPRINT);
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| format!("{}: not a sweep fingerprint: {e}", path.display()))
}

/// What differs between two fingerprints (keys in `ignore` aside), as `key: a vs b` lines.
fn differences(
    a: &BTreeMap<String, String>,
    b: &BTreeMap<String, String>,
    ignore: &[&str],
) -> Vec<String> {
    let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    keys.into_iter()
        .filter(|k| !ignore.contains(&k.as_str()))
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| {
            format!(
                "{k}: {} vs {}",
                a.get(k).map_or("(absent)", String::as_str),
                b.get(k).map_or("(absent)", String::as_str)
            )
        })
        .collect()
}

/// Record the fingerprint of this sweep in `dir`, or, when the directory has one (a resume),
/// check that it is this sweep's. Rows without a fingerprint (`has_rows`) are refused: nothing
/// says what sweep wrote them.
pub fn check_or_write_fingerprint(
    dir: &Path,
    want: &BTreeMap<String, String>,
    has_rows: bool,
) -> Result<(), String> {
    match read_fingerprint(dir)? {
        None if has_rows => Err(format!(
            "{} has runs but no {FINGERPRINT}: nothing says what sweep wrote them; choose another --out, or remove runs.csv to start over",
            dir.display()
        )),
        Some(have) => {
            let d = differences(&have, want, &[]);
            if d.is_empty() {
                Ok(())
            } else {
                Err(format!(
                    "{} holds another sweep; it differs in\n  {}\nresume it with what produced it, or choose another --out",
                    dir.display(),
                    d.join("\n  ")
                ))
            }
        }
        None => write_fingerprint(dir, want),
    }
}

fn write_fingerprint(dir: &Path, f: &BTreeMap<String, String>) -> Result<(), String> {
    let path = dir.join(FINGERPRINT);
    let text = serde_json::to_string_pretty(f).expect("a map of strings serializes") + "\n";
    std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Check the directories to merge by their paths alone: each a directory, named once, and
/// `out` none of them (that would replace its rows with the merge).
pub fn check_merge_paths(dirs: &[&Path], out: &Path) -> Result<(), String> {
    let mut seen: Vec<(PathBuf, &Path)> = Vec::new();
    for d in dirs {
        if !d.is_dir() {
            return Err(format!(
                "{}: {}; expected a sweep directory to merge",
                d.display(),
                if d.exists() {
                    "is not a directory"
                } else {
                    "not found"
                }
            ));
        }
        let c = d
            .canonicalize()
            .map_err(|e| format!("{}: {e}", d.display()))?;
        if let Some((_, first)) = seen.iter().find(|(s, _)| *s == c) {
            return Err(format!(
                "{} and {} are the same directory: name each shard once",
                first.display(),
                d.display()
            ));
        }
        seen.push((c, d));
    }
    if let Ok(o) = out.canonicalize()
        && let Some((_, d)) = seen.iter().find(|(c, _)| *c == o)
    {
        return Err(format!(
            "--out {} is one of the directories to merge: choose another",
            d.display()
        ));
    }
    Ok(())
}

/// What a directory's fingerprint says of the rows it holds: its sweep's base seed, and the
/// shard `(k, n)` (none for a whole sweep or a merge).
#[derive(Debug, Clone, Copy)]
pub struct RowOrigin {
    /// The sweep's base seed (`None`: not a number).
    pub base_seed: Option<u64>,
    /// The shard, k of n.
    pub shard: Option<(u64, u64)>,
}

/// Check that the directories to merge hold shards of one sweep (their fingerprints agree but
/// for the shard) and write the common fingerprint to `out`; what each directory's says of its
/// rows, in the order of `dirs`. A directory with no fingerprint is
/// refused (nothing says which sweep wrote its rows, as on `--resume`). `out` may hold the
/// output of an earlier merge of the same sweep (merging again as shards finish replaces it);
/// a sweep's own rows, or another sweep's merge, it must not.
pub fn check_merge(dirs: &[&Path], out: &Path) -> Result<Vec<RowOrigin>, String> {
    let mut first: Option<(PathBuf, BTreeMap<String, String>)> = None;
    let mut origins = Vec::with_capacity(dirs.len());
    // Shards seen, and the split they come from (k of n).
    let mut split: Option<(PathBuf, u64)> = None;
    let mut shards = std::collections::BTreeSet::new();
    // An earlier merge holds shards of its own, which its fingerprint does not list.
    let mut merged = false;
    for d in dirs {
        let Some(f) = read_fingerprint(d)? else {
            return Err(format!(
                "{}: has no {FINGERPRINT}: nothing says which sweep wrote its rows, so they cannot be merged with others (fly that shard again into a new directory)",
                d.display()
            ));
        };
        // A merged directory's fingerprint says `merged`: no shard of a split.
        merged |= f.get("shard").is_some_and(|s| s == "merged");
        let shard = match f.get("shard").map(String::as_str) {
            None | Some("merged") => None,
            Some(s) => Some(super::parse_shard(s).map_err(|e| {
                format!(
                    "{}: shard: {e} (or `merged`): the file is not as a sweep wrote it",
                    d.join(FINGERPRINT).display()
                )
            })?),
        };
        origins.push(RowOrigin {
            base_seed: f.get("base_seed").and_then(|s| s.parse().ok()),
            shard,
        });
        if let Some((k, n)) = shard {
            match &split {
                Some((d0, n0)) if *n0 != n => {
                    return Err(format!(
                        "{} holds a shard of {n0} and {} one of {n}: shards of different splits of a sweep do not merge",
                        d0.display(),
                        d.display()
                    ));
                }
                _ => split = Some((d.to_path_buf(), n)),
            }
            shards.insert(k);
        }
        match &first {
            None => first = Some((d.to_path_buf(), f)),
            Some((d0, f0)) => {
                let diff = differences(f0, &f, &["shard"]);
                if !diff.is_empty() {
                    return Err(format!(
                        "{} and {} hold different sweeps; they differ in\n  {}",
                        d0.display(),
                        d.display(),
                        diff.join("\n  ")
                    ));
                }
            }
        }
    }
    // With an earlier merge among them the rows tell what is missing (the merge warns of a gap
    // in the indices).
    if let Some((_, n)) = split.filter(|_| !merged) {
        let missing: Vec<String> = (1..=n)
            .filter(|k| !shards.contains(k))
            .map(|k| format!("{k}/{n}"))
            .collect();
        if !missing.is_empty() {
            eprintln!(
                "warning: merging {} of {n} shards; missing {}: the summary covers only the runs present",
                n as usize - missing.len(),
                missing.join(", ")
            );
        }
    }
    let Some((_, mut f)) = first else {
        return Err("nothing to merge".into());
    };
    f.insert("shard".into(), "merged".into());
    if out.join("runs.csv").exists() {
        let earlier = read_fingerprint(out)?;
        let same_merge = earlier.as_ref().is_some_and(|e| {
            e.get("shard").map(String::as_str) == Some("merged")
                && differences(e, &f, &[]).is_empty()
        });
        if !same_merge {
            let what = match &earlier {
                None => "rows with no fingerprint".to_string(),
                Some(e) if e.get("shard").map(String::as_str) == Some("merged") => {
                    format!(
                        "the merge of another sweep (it differs in {})",
                        differences(e, &f, &[]).join("; ")
                    )
                }
                Some(e) => format!(
                    "a sweep's own rows (shard {})",
                    e.get("shard").map_or("?", String::as_str)
                ),
            };
            return Err(format!(
                "--out {} holds {what}: a merge would replace them; choose a new directory (an earlier merge of the same shards is replaced)",
                out.display()
            ));
        }
    }
    write_fingerprint(out, &f)?;
    Ok(origins)
}

/// An error where `out` is a file: it must be a directory (for `what`) or not exist yet.
pub fn not_a_file(out: &Path, what: &str) -> Result<(), String> {
    if out.exists() && !out.is_dir() {
        return Err(format!(
            "--out {}: is a file; expected a directory for {what}",
            out.display()
        ));
    }
    Ok(())
}

/// The first file in `dir` that a sweep's reports would overwrite (`summary.json`,
/// `factors.*`, `*.svg`), where `dir` is no sweep's (no [`FINGERPRINT`]): a user's own files.
pub fn reports_of_no_sweep(dir: &Path) -> Option<String> {
    if dir.join(FINGERPRINT).exists() {
        return None;
    }
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| {
            matches!(n.as_str(), "summary.json" | "factors.csv" | "factors.md")
                || n.ends_with(".svg")
        })
        .collect();
    names.sort();
    names.into_iter().next()
}

/// An `--out` directory, made where it is missing, with its lock (one writer at a time);
/// `what` is what it is for, in the error that `out` is a file.
pub fn take_out_dir(out: &Path, what: &str) -> Result<DirLock, String> {
    not_a_file(out, what)?;
    std::fs::create_dir_all(out)
        .map_err(|e| format!("--out: cannot create {}: {e}", out.display()))?;
    DirLock::take(out)
}

/// The lock of a sweep directory, released when dropped.
pub struct DirLock {
    path: PathBuf,
}

fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname writes at most that many bytes.
    let r = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if r != 0 {
        return "unknown-host".into();
    }
    let n = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..n]).into_owned()
}

fn alive(pid: i32) -> bool {
    // SAFETY: signal 0 only checks that the process exists.
    pid > 0
        && (unsafe { libc::kill(pid, 0) } == 0
            || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM))
}

/// Bytes of a lock file shown in a message: as text (bytes that are not UTF-8 as U+FFFD), and
/// no more than the first [`HELD_SHOWN`] of them (a lock is three short lines; anything much
/// longer is not one).
fn held_text(bytes: &[u8]) -> String {
    let shown = &bytes[..bytes.len().min(HELD_SHOWN)];
    let mut text = String::from_utf8_lossy(shown).into_owned();
    if bytes.len() > HELD_SHOWN {
        text.push_str(&format!("... ({} bytes in all)", bytes.len()));
    }
    text
}

/// Bytes of a lock file a message quotes at most.
const HELD_SHOWN: usize = 200;

impl DirLock {
    /// Take the lock of `dir` for this process.
    pub fn take(dir: &Path) -> Result<Self, String> {
        let path = dir.join(LOCK);
        let me = format!(
            "host {}\npid {}\nsince unix time {}\n",
            hostname(),
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs())
        );
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    if let Err(e) = f.write_all(me.as_bytes()).and_then(|()| f.sync_all()) {
                        // A lock that names no one would hold the directory for good.
                        drop(f);
                        let _ = std::fs::remove_file(&path);
                        return Err(format!("cannot write {}: {e}", path.display()));
                    }
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let held = match std::fs::read(&path) {
                        Ok(bytes) => held_text(&bytes),
                        Err(e) => {
                            return Err(format!(
                                "{}: its lock {} cannot be read ({e}); if none is writing the directory, delete the lock",
                                dir.display(),
                                path.display()
                            ));
                        }
                    };
                    let field = |k: &str| {
                        held.lines()
                            .find_map(|l| l.strip_prefix(k).map(|v| v.trim().to_string()))
                    };
                    let host = field("host ").unwrap_or_default();
                    let pid: i32 = field("pid ").and_then(|p| p.parse().ok()).unwrap_or(0);
                    if host.is_empty() || pid == 0 {
                        return Err(format!(
                            "{}: its lock {} names no sweep or merge (it reads {:?}); if none is writing the directory, delete the lock",
                            dir.display(),
                            path.display(),
                            held.trim()
                        ));
                    }
                    if host == hostname() && !alive(pid) {
                        eprintln!(
                            "warning: {}: taking over the lock of process {pid}, which has ended",
                            dir.display()
                        );
                        let _ = std::fs::remove_file(&path);
                        continue;
                    }
                    return Err(format!(
                        "{} is being written by another sweep or merge ({}); wait for it, or choose another --out (if it was killed on another host, delete {})",
                        dir.display(),
                        held.trim().replace('\n', ", "),
                        path.display()
                    ));
                }
                Err(e) => return Err(format!("cannot create {}: {e}", path.display())),
            }
        }
        Err(format!("{}: cannot take the lock", path.display()))
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_writer_is_refused_and_a_dead_ones_lock_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let a = DirLock::take(dir.path()).unwrap();
        let e = DirLock::take(dir.path()).err().unwrap();
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        drop(a);
        assert!(!dir.path().join(LOCK).exists());
        // A lock left by a process that has ended (pid far above any live one).
        std::fs::write(
            dir.path().join(LOCK),
            format!("host {}\npid 2000000000\n", hostname()),
        )
        .unwrap();
        let b = DirLock::take(dir.path()).unwrap();
        drop(b);
        // A lock that names no one (empty, or garbage) is said so, with what to do.
        for held in ["", "garbage"] {
            std::fs::write(dir.path().join(LOCK), held).unwrap();
            let e = DirLock::take(dir.path()).err().unwrap();
            assert!(
                e.contains("names no sweep or merge") && e.contains("delete the lock"),
                "{e}"
            );
        }
        // Bytes that are not text are quoted as far as they go, not as an empty lock; a long
        // file is cut short with its length.
        std::fs::write(dir.path().join(LOCK), b"x\xff\xfe\x00y").unwrap();
        let e = DirLock::take(dir.path()).err().unwrap();
        assert!(
            e.contains("names no sweep or merge") && e.contains("x\u{fffd}\u{fffd}"),
            "{e}"
        );
        std::fs::write(dir.path().join(LOCK), vec![b'z'; 5000]).unwrap();
        let e = DirLock::take(dir.path()).err().unwrap();
        assert!(e.contains("(5000 bytes in all)") && e.len() < 600, "{e}");
    }

    #[test]
    fn fingerprints_name_what_differs() {
        let a: BTreeMap<String, String> = [("x", "1"), ("shard", "1/2")]
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        let mut b = a.clone();
        b.insert("shard".into(), "2/2".into());
        assert!(differences(&a, &b, &["shard"]).is_empty());
        b.insert("x".into(), "2".into());
        assert_eq!(
            differences(&a, &b, &["shard"]),
            vec!["x: 1 vs 2".to_string()]
        );
    }
}
