//! Property tests of the input readers: thousands of seeded mutations of the bundled scenario
//! and vehicle files and of a flight log (numbers replaced by hostile values, lines dropped or
//! doubled, text cut or garbled). Whatever the input, the reader returns a value or an error
//! that names the file and says where (line and column, or the field); it never panics, and a
//! scenario it accepts flies.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use fcr::config::{parse_scenario, parse_vehicle};
use fcr::{InputError, NoObserver, run};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mutations per file are multiplied by `FCR_FUZZ_SCALE` (default 1) for longer hunts.
fn scale() -> usize {
    std::env::var("FCR_FUZZ_SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
}

const HOSTILE: [&str; 16] = [
    "-1.0",
    "0",
    "0.0",
    "-0.0",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "1e-300",
    "3",
    "\"x\"",
    "true",
    "[]",
    "99999999999999999999",
    "2.5",
];

/// One random mutation of `text`.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let lines: Vec<&str> = text.lines().collect();
    match rng.random_range(0..6) {
        // Replace one number with a hostile value (the common case).
        0..=2 => {
            let spans: Vec<(usize, usize)> = number_spans(text);
            if spans.is_empty() {
                return text.to_string();
            }
            let (a, b) = spans[rng.random_range(0..spans.len())];
            let v = HOSTILE[rng.random_range(0..HOSTILE.len())];
            format!("{}{}{}", &text[..a], v, &text[b..])
        }
        3 => {
            let k = rng.random_range(0..lines.len().max(1));
            lines
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != k)
                .map(|(_, l)| *l)
                .collect::<Vec<_>>()
                .join("\n")
        }
        4 => {
            let k = rng.random_range(0..lines.len().max(1));
            let mut v = lines.clone();
            if let Some(l) = lines.get(k) {
                v.insert(k, l);
            }
            v.join("\n")
        }
        _ => {
            let mut bytes = text.as_bytes().to_vec();
            let cut = rng.random_range(0..bytes.len().max(1));
            bytes.truncate(cut);
            let junk = b"=[]{}\",.#\n\x00\xff9-";
            for _ in 0..rng.random_range(0..4) {
                bytes.push(junk[rng.random_range(0..junk.len())]);
            }
            String::from_utf8_lossy(&bytes).into_owned()
        }
    }
}

/// Byte spans of the numbers outside comments.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let code = line.split('#').next().unwrap_or("");
        let b = code.as_bytes();
        let mut i = 0;
        while i < b.len() {
            let start_ok = i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
            if start_ok
                && (b[i].is_ascii_digit()
                    || (b[i] == b'-' && i + 1 < b.len() && b[i + 1].is_ascii_digit()))
            {
                let s = i;
                i += 1;
                while i < b.len() && (b[i].is_ascii_digit() || b"._eE-+".contains(&b[i])) {
                    i += 1;
                }
                out.push((offset + s, offset + i));
            } else {
                i += 1;
            }
        }
        offset += line.len();
    }
    out
}

/// The first line where `m` differs from `orig`, for failure messages.
fn diff(orig: &str, m: &str) -> String {
    let (a, b): (Vec<&str>, Vec<&str>) = (orig.lines().collect(), m.lines().collect());
    for i in 0..a.len().max(b.len()) {
        if a.get(i) != b.get(i) {
            return format!(
                "line {}: `{}` became `{}`",
                i + 1,
                a.get(i).unwrap_or(&""),
                b.get(i).unwrap_or(&"")
            );
        }
    }
    "no difference".into()
}

fn check_error(e: &InputError, file: &Path, what: &str) {
    let shown = e.to_string();
    assert!(
        shown.starts_with(&file.display().to_string()),
        "{what}: the error does not name the file: {shown}"
    );
    assert!(
        e.location.is_some() || e.field.is_some(),
        "{what}: the error says neither where nor which field: {shown}"
    );
    assert!(!e.message.trim().is_empty(), "{what}: empty message");
}

fn scenario_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir("scenarios")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn mutated_scenarios_never_panic_and_accepted_ones_fly() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (mut accepted, mut refused) = (0, 0);
    for path in scenario_files() {
        let text = std::fs::read_to_string(&path).unwrap();
        for k in 0..120 * scale() {
            let m = mutate(&text, &mut rng);
            let what = format!("{} mutation {k}", path.display());
            let r = catch_unwind(AssertUnwindSafe(|| parse_scenario(&path, &m)));
            match r.unwrap_or_else(|_| panic!("{what}: the parser panicked: {}", diff(&text, &m))) {
                Err(e) => {
                    refused += 1;
                    check_error(&e, &path, &what);
                }
                Ok(mut sc) => {
                    accepted += 1;
                    // It flies (briefly) without a panic.
                    sc.duration_s = sc.duration_s.min(0.3);
                    let seed = sc.seed;
                    catch_unwind(AssertUnwindSafe(|| run(&sc, seed, &mut NoObserver)))
                        .unwrap_or_else(|_| {
                            panic!("{what}: the run panicked: {}", diff(&text, &m))
                        });
                }
            }
        }
    }
    assert!(
        accepted > 100 && refused > 500,
        "{accepted} accepted, {refused} refused"
    );
}

#[test]
fn mutated_vehicles_never_panic_and_accepted_ones_fly() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (mut accepted, mut refused) = (0, 0);
    for (name, scenario) in [
        ("crazyflie2", "scenarios/cf_hover.toml"),
        ("tello", "scenarios/tello_waypoints.toml"),
    ] {
        let path = PathBuf::from(format!("vehicles/{name}.toml"));
        let text = std::fs::read_to_string(&path).unwrap();
        let base = fcr::load_scenario(Path::new(scenario)).unwrap();
        for k in 0..400 * scale() {
            let m = mutate(&text, &mut rng);
            let what = format!("{} mutation {k}", path.display());
            let r = catch_unwind(AssertUnwindSafe(|| parse_vehicle(&path, m.clone())));
            match r.unwrap_or_else(|_| panic!("{what}: the parser panicked: {}", diff(&text, &m))) {
                Err(e) => {
                    refused += 1;
                    check_error(&e, &path, &what);
                }
                Ok(v) => {
                    accepted += 1;
                    let mut sc = base.clone();
                    sc.vehicle = v;
                    sc.duration_s = 0.3;
                    catch_unwind(AssertUnwindSafe(|| run(&sc, 1, &mut NoObserver))).unwrap_or_else(
                        |_| panic!("{what}: the run panicked: {}", diff(&text, &m)),
                    );
                }
            }
        }
    }
    assert!(
        accepted > 50 && refused > 200,
        "{accepted} accepted, {refused} refused"
    );
}

/// The flight log of the bundled hover, written into `dir`.
fn hover_log(dir: &Path) -> PathBuf {
    let log = dir.join("log.csv");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_fcr"))
        .args(["run", "scenarios/cf_hover.toml", "--flight-log"])
        .arg(&log)
        .output()
        .unwrap();
    assert!(o.status.success());
    log
}

#[test]
fn mutated_flight_logs_never_panic() {
    // A log of a short real run, then mutations of it.
    let tmp = tempfile::tempdir().unwrap();
    let log = hover_log(tmp.path());
    let full = std::fs::read_to_string(&log).unwrap();
    let text: String = full.lines().take(200).collect::<Vec<_>>().join("\n");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut refused = 0;
    for k in 0..600 * scale() {
        let m = mutate(&text, &mut rng);
        let what = format!("log mutation {k}");
        let r = catch_unwind(AssertUnwindSafe(|| {
            fcr::flight_log::read_from(&log, m.as_bytes())
        }));
        if let Err(e) =
            r.unwrap_or_else(|_| panic!("{what}: the reader panicked: {}", diff(&text, &m)))
        {
            refused += 1;
            check_error(&e, &log, &what);
        }
    }
    assert!(refused > 100, "{refused} refused");
}

#[test]
fn a_nan_in_a_log_is_refused_with_its_line_column_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let log = hover_log(tmp.path());
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[5].split(',').map(String::from).collect();
    f[2] = "NaN".into();
    lines[5] = f.join(",");
    let e = fcr::flight_log::read_from(&log, lines.join("\n").as_bytes()).unwrap_err();
    assert_eq!(e.location.map(|l| l.0), Some(6), "{e}");
    assert_eq!(e.field.as_deref(), Some("ay"), "{e}");
    assert!(e.message.contains("finite"), "{e}");
}
