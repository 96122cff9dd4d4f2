//! Flight-log CSV: the interchange format with real drones.
//!
//! Header row, columns by name, extra columns ignored:
//! `t` (s), `ax ay az` (m/s², body specific force, +9.81 on z at rest), `gx gy gz` (rad/s),
//! `thrust_acc` (commanded collective thrust per unit mass, m/s², at command time, not delayed;
//! `nan` when the vehicle takes no thrust command), optional `x y z qw qx qy qz vx vy vz`
//! (mocap pose and velocity, world frame; `nan` where no pose was available, and a zero
//! quaternion counts as none too).
//!
//! A simulated log has one row per IMU telemetry sample as the ground computer receives it:
//! `t` is the time of receipt, as in a log recorded on the ground.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::closed_loop::{Observer, TickView};
use crate::error::InputError;

mod lines;
use lines::CrlfAsLf;
#[cfg(test)]
use lines::MAX_LINE_BYTES;

/// Mocap pose and velocity of a row (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogPose {
    /// Position (m).
    pub pos: [f64; 3],
    /// Attitude quaternion, body to world, as w, x, y, z.
    pub q_wxyz: [f64; 4],
    /// Velocity (m/s).
    pub vel: [f64; 3],
}

/// One row of a flight log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogRow {
    /// Time (s).
    pub t: f64,
    /// Body specific force (m/s²).
    pub accel: [f64; 3],
    /// Body angular rate (rad/s).
    pub gyro: [f64; 3],
    /// Commanded collective thrust per unit mass at command time (m/s²); NaN if none.
    pub thrust_acc: f64,
    /// Mocap pose, if the row has one.
    pub pose: Option<LogPose>,
}

/// Longest log read (s, 11.6 days): beyond, the times are not seconds (nanosecond stamps, say).
const MAX_SPAN_S: f64 = 1e6;

const REQUIRED: [&str; 8] = ["t", "ax", "ay", "az", "gx", "gy", "gz", "thrust_acc"];
const POSE: [&str; 10] = ["x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz"];

/// The header of the logs this project writes.
pub fn header() -> String {
    REQUIRED
        .iter()
        .chain(POSE.iter())
        .copied()
        .collect::<Vec<_>>()
        .join(",")
}

fn fmt_row(r: &LogRow) -> String {
    let mut v: Vec<f64> = vec![r.t];
    v.extend(r.accel);
    v.extend(r.gyro);
    v.push(r.thrust_acc);
    match &r.pose {
        Some(p) => {
            v.extend(p.pos);
            v.extend(p.q_wxyz);
            v.extend(p.vel);
        }
        None => v.extend([f64::NAN; 10]),
    }
    // `{}` prints the shortest text that reads back to the same f64.
    v.iter()
        .map(|x| {
            if x.is_nan() {
                "nan".to_string()
            } else {
                format!("{x}")
            }
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// Write rows to a CSV file.
pub fn write(path: &Path, rows: &[LogRow]) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{}", header())?;
    for r in rows {
        writeln!(w, "{}", fmt_row(r))?;
    }
    w.flush()
}

/// Armed flight, where a detection is scored (a false positive or a hit): from this long after
/// take-off (s)...
pub const ARMED_AFTER_TAKEOFF_S: f64 = 2.0;
/// ...while above this height (m); take-off is the first sample above it.
pub const ARMED_MIN_HEIGHT_M: f64 = 0.3;

/// The time of the first sample above [`ARMED_MIN_HEIGHT_M`] (mocap height).
pub fn takeoff_time(rows: &[LogRow]) -> Option<f64> {
    rows.iter()
        .find(|r| r.pose.is_some_and(|p| p.pos[2] > ARMED_MIN_HEIGHT_M))
        .map(|r| r.t)
}

/// Whether `r` is in armed flight, given the take-off time.
pub fn armed(r: &LogRow, takeoff: Option<f64>) -> bool {
    match (takeoff, r.pose) {
        (Some(t0), Some(p)) => r.t > t0 + ARMED_AFTER_TAKEOFF_S && p.pos[2] > ARMED_MIN_HEIGHT_M,
        _ => false,
    }
}

/// How many samples carry the same time as the sample before them (kept, in file order).
pub fn repeated_times(rows: &[LogRow]) -> usize {
    rows.windows(2).filter(|w| w[1].t == w[0].t).count()
}

/// Median spacing of samples (s) beyond which a log is too sparse to show an impact: a touch
/// lasts tens of milliseconds (the Crazyflie's rotor contacts 74 ms at their 99th percentile)
/// and a detection is matched to an impact within the 0.3 s after it
/// ([`crate::outcome::DETECTION_WINDOW_S`]), which holds three samples at this spacing.
pub const SPARSE_INTERVAL_S: f64 = 0.1;

/// What to say of a log whose median sample spacing exceeds [`SPARSE_INTERVAL_S`] (`None`
/// otherwise): too sparse for a detector, or stamped in milliseconds, as the Crazyflie's own
/// log timestamps are, where the format's `t` is in seconds.
pub fn sparse_warning(rows: &[LogRow]) -> Option<String> {
    if rows.len() < 2 {
        return None;
    }
    let spacing = crate::sweep::stats::median(rows.windows(2).map(|w| w[1].t - w[0].t).collect());
    (spacing > SPARSE_INTERVAL_S).then(|| {
        // Four decimals, trailing zeros dropped: the spacing as a log's times give it.
        let shown = format!("{spacing:.4}");
        let shown = shown.trim_end_matches('0').trim_end_matches('.');
        format!(
            "field `t`: the median time between samples is {shown} s, more than the {SPARSE_INTERVAL_S} s a detector needs to see an impact; `t` is in seconds (a log stamped in milliseconds, as the Crazyflie's own logs are, reads 1000 times too slow: divide its times by 1000)"
        )
    })
}

/// Read a flight log. Errors name the line, the column and what was expected.
pub fn read(path: &Path) -> Result<Vec<LogRow>, InputError> {
    read_with_pose_columns(path).map(|(rows, _)| rows)
}

/// Read a flight log, and say whether its header has every mocap column (`x y z qw qx qy qz
/// vx vy vz`).
pub fn read_with_pose_columns(path: &Path) -> Result<(Vec<LogRow>, bool), InputError> {
    let file = std::fs::File::open(path)
        .map_err(|e| InputError::file(path, format!("cannot read the flight log: {e}")))?;
    read_columns(path, file)
}

/// The positions of the required columns and, when the header has all of them, of the pose
/// columns. A column this reader uses must be named once: named twice, which one holds the
/// samples?
fn columns(
    path: &Path,
    headers: &csv::StringRecord,
) -> Result<([usize; 8], Option<Vec<usize>>), InputError> {
    let at_header = |col: usize, field: &str, message: String| InputError {
        file: path.to_path_buf(),
        location: Some((1, col)),
        field: Some(field.to_string()),
        message,
    };
    let used = |h: &str| REQUIRED.contains(&h) || POSE.contains(&h);
    for (j, h) in headers.iter().enumerate() {
        if let Some(i) = headers.iter().take(j).position(|g| g == h)
            && used(h)
        {
            return Err(at_header(
                j + 1,
                h,
                format!(
                    "the header names `{h}` twice (columns {} and {}): expected each column once",
                    i + 1,
                    j + 1
                ),
            ));
        }
    }
    let find = |name: &str| headers.iter().position(|h| h == name);
    let mut req = [0usize; 8];
    for (i, name) in REQUIRED.iter().enumerate() {
        req[i] = find(name).ok_or_else(|| {
            at_header(
                1,
                name,
                format!(
                    "the header has no `{name}` column (required: {})",
                    REQUIRED.join(" ")
                ),
            )
        })?;
    }
    Ok((req, POSE.iter().map(|n| find(n)).collect()))
}

/// How far a logged quaternion's norm may be from 1: four decimals of each component (as the
/// real logs carry) leave it within 2e-4; 1 % is a rotation, more is not one.
const MAX_QUATERNION_NORM_ERROR: f64 = 0.01;

/// The largest magnitude a column may hold, its unit and why: far beyond any real log (an IMU
/// on a flying vehicle reads at most tens of g and a few thousand degrees per second), and far
/// enough inside f64's range that no sum of squares over a log overflows.
fn magnitude_bound(name: &str) -> Option<(f64, &'static str)> {
    match name {
        "ax" | "ay" | "az" | "thrust_acc" => {
            Some((1e4, "m/s^2 (1000 g: beyond any IMU of a flying vehicle)"))
        }
        "gx" | "gy" | "gz" => Some((1e3, "rad/s (57,000 deg/s: beyond any gyro)")),
        "x" | "y" | "z" => Some((1e5, "m (100 km)")),
        "vx" | "vy" | "vz" => Some((1e3, "m/s")),
        _ => None,
    }
}

/// The number in a row's cell (`None`: the row ended before it), or what is wrong with it. NaN
/// (any case) is a number where `allow_nan`; an infinity never is.
fn cell(text: Option<&str>, allow_nan: bool) -> Result<f64, String> {
    let text = text.ok_or("the row is shorter than the header")?;
    let v: f64 = if text.eq_ignore_ascii_case("nan") {
        f64::NAN
    } else {
        text.parse()
            .map_err(|_| format!("expected a number, got `{text}`"))?
    };
    if v.is_nan() && !allow_nan {
        return Err("expected a finite number, got NaN".into());
    }
    if v.is_infinite() {
        return Err(format!("expected a finite number, got {text}"));
    }
    Ok(v)
}

/// The pose of a row's mocap cells (x y z, qw qx qy qz, vx vy vz): none where a cell is NaN or
/// the quaternion is all zeros (some exporters write that for a lost pose); an error where the
/// quaternion is no rotation (its norm 1 but for the rounding of its digits).
fn pose_from(p: &[f64; 10]) -> Result<Option<LogPose>, String> {
    let q_norm = p[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
    if q_norm >= 1e-6 && (q_norm - 1.0).abs() > MAX_QUATERNION_NORM_ERROR {
        return Err(format!(
            "the quaternion (qw, qx, qy, qz) has norm {q_norm:.4}: expected a unit quaternion (norm 1 within {MAX_QUATERNION_NORM_ERROR}), or all zeros for a lost pose"
        ));
    }
    Ok(
        (!(p.iter().any(|x| x.is_nan()) || q_norm < 1e-6)).then(|| LogPose {
            pos: [p[0], p[1], p[2]],
            q_wxyz: [p[3], p[4], p[5], p[6]],
            vel: [p[7], p[8], p[9]],
        }),
    )
}

/// Read a flight log from any reader; `path` names it in errors.
pub fn read_from(path: &Path, input: impl std::io::Read) -> Result<Vec<LogRow>, InputError> {
    read_columns(path, input).map(|(rows, _)| rows)
}

fn read_columns(path: &Path, input: impl std::io::Read) -> Result<(Vec<LogRow>, bool), InputError> {
    let err = |line: u64, col: usize, field: &str, msg: String| InputError {
        file: path.to_path_buf(),
        location: Some((line as usize, col)),
        field: Some(field.to_string()),
        message: msg,
    };
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(CrlfAsLf::new(input));
    let headers = rdr
        .headers()
        .map_err(|e| InputError::file(path, format!("cannot read the header row: {e}")))?
        .clone();
    let (req, pose) = columns(path, &headers)?;
    let mut rows = Vec::new();
    let mut last_t = f64::NEG_INFINITY;
    let mut first_t: Option<f64> = None;
    for rec in rdr.records() {
        let rec = rec.map_err(|e| match e.position() {
            Some(p) => err(p.line(), 1, "row", format!("malformed CSV row: {e}")),
            // A read error (the line too long for a log) carries no position: its message
            // names the line.
            None => InputError::file(path, format!("cannot read the rows: {e}")),
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        let value = |col: usize, name: &str, allow_nan: bool| {
            let v = cell(rec.get(col), allow_nan).map_err(|m| err(line, col + 1, name, m))?;
            match magnitude_bound(name) {
                Some((most, unit)) if v.abs() > most => Err(err(
                    line,
                    col + 1,
                    name,
                    format!("expected |{name}| <= {most:e} {unit}, got {v:e}"),
                )),
                _ => Ok(v),
            }
        };
        let mut v = [0.0; 8];
        for (i, name) in REQUIRED.iter().enumerate() {
            v[i] = value(req[i], name, *name == "thrust_acc")?;
        }
        // A time equal to the previous one is kept, in file order: merged logs stamp two IMU
        // messages within the same 0.1 ms, and both are samples (merging them would invent
        // one, dropping one would lose it). A time that goes back is an error.
        if v[0] < last_t {
            return Err(err(
                line,
                req[0] + 1,
                "t",
                format!("time must not go back: {} after {last_t}", v[0]),
            ));
        }
        let first = *first_t.get_or_insert(v[0]);
        if v[0] - first > MAX_SPAN_S {
            return Err(err(
                line,
                req[0] + 1,
                "t",
                format!(
                    "time {:e} is {:.3e} s after the first sample's: expected a log of at most {MAX_SPAN_S:e} s (are the times in seconds?)",
                    v[0],
                    v[0] - first
                ),
            ));
        }
        last_t = v[0];
        let pose = match &pose {
            None => None,
            Some(cols) => {
                let mut p = [0.0; 10];
                for (k, (&c, name)) in cols.iter().zip(POSE).enumerate() {
                    p[k] = value(c, name, true)?;
                }
                pose_from(&p).map_err(|m| err(line, cols[3] + 1, "qw", m))?
            }
        };
        rows.push(LogRow {
            t: v[0],
            accel: [v[1], v[2], v[3]],
            gyro: [v[4], v[5], v[6]],
            thrust_acc: v[7],
            pose,
        });
    }
    if rows.is_empty() {
        return Err(InputError {
            file: path.to_path_buf(),
            location: Some((2, 1)),
            field: None,
            message: "the log has a header and no samples: expected at least one row".into(),
        });
    }
    Ok((rows, pose.is_some()))
}

/// An observer that writes the ground computer's view of a run as a flight log.
pub struct FlightLogWriter {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    rows: usize,
    error: Option<std::io::Error>,
}

impl FlightLogWriter {
    /// Create the file and write the header.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(out, "{}", header())?;
        Ok(Self {
            path: path.to_path_buf(),
            out,
            rows: 0,
            error: None,
        })
    }

    /// Flush and close; reports the first write error of the run.
    pub fn finish(mut self) -> Result<usize, String> {
        let flushed = self.out.flush();
        match (self.error.take(), flushed) {
            (Some(e), _) | (None, Err(e)) => Err(format!(
                "writing the flight log {}: {e}",
                self.path.display()
            )),
            (None, Ok(())) => Ok(self.rows),
        }
    }
}

/// The log rows of one tick: the telemetry samples the ground computer received, stamped with
/// the time of receipt, the latest thrust command and the latest mocap pose.
pub fn ground_rows<'a>(v: &'a TickView<'_>) -> impl Iterator<Item = LogRow> + 'a {
    let pose = v.mocap.map(|m| LogPose {
        pos: m.pos_world.into(),
        q_wxyz: [
            m.q_world_body.w,
            m.q_world_body.i,
            m.q_world_body.j,
            m.q_world_body.k,
        ],
        vel: m.vel_world.into(),
    });
    v.telemetry.iter().map(move |s| LogRow {
        t: v.received_at,
        accel: s.accel_body.into(),
        gyro: s.gyro_body.into(),
        thrust_acc: v.thrust_acc_command.unwrap_or(f64::NAN),
        pose,
    })
}

/// An observer that keeps the ground computer's log rows in memory.
#[derive(Default)]
pub struct LogCollector {
    /// The rows so far.
    pub rows: Vec<LogRow>,
}

impl Observer for LogCollector {
    fn on_tick(&mut self, v: &TickView<'_>) {
        self.rows.extend(ground_rows(v));
    }
}

impl Observer for FlightLogWriter {
    fn on_tick(&mut self, v: &TickView<'_>) {
        if self.error.is_some() {
            return;
        }
        for row in ground_rows(v) {
            if let Err(e) = writeln!(self.out, "{}", fmt_row(&row)) {
                self.error = Some(e);
                return;
            }
            self.rows += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows() -> Vec<LogRow> {
        (0..50)
            .map(|i| LogRow {
                t: 0.01 * i as f64 + 1e-7,
                accel: [0.1 * i as f64, -1.0 / 3.0, 9.81 + 1e-12 * i as f64],
                gyro: [1e-5, std::f64::consts::PI, -2.5],
                thrust_acc: if i == 3 {
                    f64::NAN
                } else {
                    9.7 + 0.001 * i as f64
                },
                pose: (i % 2 == 0).then_some(LogPose {
                    pos: [1.0, 2.0, 0.1 * i as f64],
                    q_wxyz: [0.5f64.sqrt(), 0.0, 0.0, 0.5f64.sqrt()],
                    vel: [0.3, 0.0, -0.1],
                }),
            })
            .collect()
    }

    fn same(a: &[LogRow], b: &[LogRow]) -> bool {
        a.len() == b.len()
            && a.iter().zip(b).all(|(x, y)| {
                x.t == y.t
                    && x.accel == y.accel
                    && x.gyro == y.gyro
                    && (x.thrust_acc == y.thrust_acc
                        || (x.thrust_acc.is_nan() && y.thrust_acc.is_nan()))
                    && x.pose == y.pose
            })
    }

    #[test]
    fn written_and_read_back_is_identical() {
        let dir = std::env::temp_dir().join(format!("fcr-log-test-{}", std::process::id()));
        let path = dir.with_extension("csv");
        let r = rows();
        write(&path, &r).unwrap();
        let back = read(&path).unwrap();
        std::fs::remove_file(&path).ok();
        assert!(same(&r, &back));
    }

    #[test]
    fn errors_name_line_column_and_field() {
        let text = "t,ax,ay,az,gx,gy,gz,thrust_acc,extra\n0.0,0,0,9.8,0,0,0,9.8,x\n0.01,0,abc,9.8,0,0,0,9.8,y\n";
        let e = read_from(Path::new("log.csv"), text.as_bytes()).unwrap_err();
        assert_eq!(e.location, Some((3, 3)));
        assert_eq!(e.field.as_deref(), Some("ay"));
        assert!(
            e.to_string().contains("log.csv:3:3") && e.to_string().contains("abc"),
            "{e}"
        );
        let text = "t,ax,ay,az,gx,gy,gz,thrust_acc\n0.0,0,0,nan,0,0,0,9.8\n";
        let e = read_from(Path::new("log.csv"), text.as_bytes()).unwrap_err();
        assert_eq!((e.location, e.field.as_deref()), (Some((2, 4)), Some("az")));
        let text = "t,ax,ay,az,gx,gy,gz\n0.0,0,0,9.8,0,0,0\n";
        let e = read_from(Path::new("log.csv"), text.as_bytes()).unwrap_err();
        assert!(e.to_string().contains("thrust_acc"), "{e}");
        let text = "t,ax,ay,az,gx,gy,gz,thrust_acc\n0.1,0,0,9.8,0,0,0,9.8\n0.2,0,0,9.8,0,0,0,9.8\n0.15,0,0,9.8,0,0,0,9.8\n";
        let e = read_from(Path::new("log.csv"), text.as_bytes()).unwrap_err();
        assert!(e.to_string().contains("time must not go back"), "{e}");
        assert_eq!((e.location, e.field.as_deref()), (Some((4, 1)), Some("t")));
        // A finite number beyond what any sensor reads (it would overflow the detector's and
        // the comparison's sums of squares): its cell and the bound.
        let text =
            "t,ax,ay,az,gx,gy,gz,thrust_acc\n0.0,0,0,9.8,0,0,0,9.8\n0.01,0,0,9.8,0,0,-1e308,9.8\n";
        let e = read_from(Path::new("log.csv"), text.as_bytes()).unwrap_err();
        assert_eq!((e.location, e.field.as_deref()), (Some((3, 7)), Some("gz")));
        assert!(e.to_string().contains("|gz| <= 1e3 rad/s"), "{e}");
        let ok = "t,ax,ay,az,gx,gy,gz,thrust_acc\n0.0,-9999,0,9.8,0,0,999,9.8\n";
        assert!(read_from(Path::new("log.csv"), ok.as_bytes()).is_ok());
    }

    #[test]
    fn reads_what_real_exports_carry() {
        // A byte-order mark, CRLF ends, a quoted number, a repeated time stamp and trailing
        // empty lines: the rows of the plain file, in order, the repeated one kept.
        let plain = "t,ax,ay,az,gx,gy,gz,thrust_acc\n0.1,0,1.5,9.8,0,0,0,9.8\n0.2,0,0,9.7,0,0,0,9.8\n0.2,0,0,9.6,0,0,0,9.8\n0.3,0,0,9.8,0,0,0,9.8\n";
        let export = format!(
            "\u{feff}{}\r\n\r\n\r\n",
            plain
                .trim_end()
                .replace("0.1,0,1.5,", "0.1,0,\"1.5\",")
                .replace('\n', "\r\n")
        );
        let a = read_from(Path::new("plain.csv"), plain.as_bytes()).unwrap();
        let b = read_from(Path::new("export.csv"), export.as_bytes()).unwrap();
        assert_eq!(a.len(), 4);
        assert!(same(&a, &b));
        assert_eq!(repeated_times(&b), 1);
        assert_eq!(b[2].accel[2], 9.6);
    }

    #[test]
    fn an_error_names_the_same_line_in_a_crlf_file_as_in_an_lf_one() {
        let plain = "t,ax,ay,az,gx,gy,gz,thrust_acc\n0.0,0,0,9.8,0,0,0,9.8\n0.01,0,0,9.8,0,0,0,9.8\n0.02,0,zz,9.8,0,0,0,9.8\n";
        for text in [plain.to_string(), plain.replace('\n', "\r\n")] {
            let e = read_from(Path::new("log.csv"), text.as_bytes()).unwrap_err();
            assert_eq!(
                (e.location, e.field.as_deref()),
                (Some((4, 3)), Some("ay")),
                "{e}"
            );
        }
        // Line ends split across reads, and lone CRs (old exporters' line ends) read as LF: the
        // same line named in a CR file too.
        let mut r = CrlfAsLf::new(std::io::Read::chain(&b"a\r"[..], &b"\nb\rc\r"[..]));
        let mut got = Vec::new();
        std::io::Read::read_to_end(&mut r, &mut got).unwrap();
        assert_eq!(got, b"a\nb\nc\n");
        let e = read_from(Path::new("log.csv"), plain.replace('\n', "\r").as_bytes()).unwrap_err();
        assert_eq!(
            (e.location, e.field.as_deref()),
            (Some((4, 3)), Some("ay")),
            "{e}"
        );
        // A file with no line end is refused, not read without end.
        let e = read_from(Path::new("zeros"), std::io::repeat(0)).unwrap_err();
        assert!(e.to_string().contains("line 1 is longer than"), "{e}");
        // An error on a line before the long one is the one named.
        let long = format!("{plain}{}\n", "1".repeat(MAX_LINE_BYTES + 1));
        let e = read_from(Path::new("log.csv"), long.as_bytes()).unwrap_err();
        assert_eq!(e.location, Some((4, 3)), "{e}");
        let long = format!(
            "t,ax,ay,az,gx,gy,gz,thrust_acc\n0.0,0,0,9.8,0,0,0,9.8\n{}\n",
            "1".repeat(MAX_LINE_BYTES + 1)
        );
        let e = read_from(Path::new("log.csv"), long.as_bytes()).unwrap_err();
        assert!(e.to_string().contains("line 3 is longer than"), "{e}");
    }
}
