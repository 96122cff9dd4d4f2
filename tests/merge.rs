//! Merging sweep (shard) directories: the merged sweep equals the unsharded one, and a merge
//! refuses what its fingerprints or columns do not vouch for.

mod common;

use std::path::Path;

use common::fcr;
use common::sweeps::{SCENARIO, hostname, sorted_rows, sweep, sweep_runs};

#[test]
fn merged_shards_equal_the_unsharded_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    let (all, s1, s2, merged) = (
        tmp.path().join("all"),
        tmp.path().join("s1"),
        tmp.path().join("s2"),
        tmp.path().join("m"),
    );
    sweep(&all, &[]);
    sweep(&s1, &["--shard", "1/2"]);
    sweep(&s2, &["--shard", "2/2"]);
    assert_eq!(sorted_rows(&s1).len() + sorted_rows(&s2).len(), 26);
    let o = fcr(&[
        "merge",
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(sorted_rows(&merged), sorted_rows(&all));
    assert_eq!(
        std::fs::read_to_string(merged.join("summary.json")).unwrap(),
        {
            // The unsharded directory's summary, from the same sorted rows.
            let o = fcr(&[
                "merge",
                all.to_str().unwrap(),
                "--out",
                tmp.path().join("all2").to_str().unwrap(),
            ]);
            assert!(o.status.success());
            std::fs::read_to_string(tmp.path().join("all2/summary.json")).unwrap()
        }
    );
    let merge = |dirs: &[&Path], out: &Path| {
        let mut a = vec!["merge".to_string()];
        a.extend(dirs.iter().map(|d| d.to_str().unwrap().to_string()));
        a.extend(["--out".to_string(), out.to_str().unwrap().to_string()]);
        fcr(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    // One shard alone merges, and says what is missing.
    let half = tmp.path().join("half");
    let o = merge(&[&s1], &half);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("missing 2/2"), "{err}");
    // That merge and the other shard: every run present, and no shard said missing (the
    // earlier merge holds shard 1).
    let o = merge(&[&half, &s2], &tmp.path().join("whole"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && !err.contains("warning"), "{err}");
    assert_eq!(sorted_rows(&tmp.path().join("whole")), sorted_rows(&all));
    // The output is not one of the inputs: that would replace its rows.
    let o = merge(&[&s1, &s2], &s2);
    assert!(!o.status.success());
    assert_eq!(sorted_rows(&s1).len() + sorted_rows(&s2).len(), 26);
    // Shards of different splits do not merge.
    let s3 = tmp.path().join("s3");
    sweep(&s3, &["--shard", "1/3"]);
    let o = merge(&[&s1, &s3], &tmp.path().join("mixed"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("different splits"),
        "{err}"
    );
}

#[test]
fn damage_sweeps_carry_the_damage_columns_and_merge() {
    let tmp = tempfile::tempdir().unwrap();
    let (all, s1, s2, merged) = (
        tmp.path().join("all"),
        tmp.path().join("s1"),
        tmp.path().join("s2"),
        tmp.path().join("merged"),
    );
    let run = |dir: &Path, extra: &[&str]| {
        let mut args = vec![
            "sweep",
            "scenarios/cf_motor_failure.toml",
            "--runs",
            "6",
            "--out",
            dir.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = fcr(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&all, &[]);
    run(&s1, &["--shard", "1/2"]);
    run(&s2, &["--shard", "2/2"]);
    let rows = sorted_rows(&all);
    let header: Vec<&str> = rows[0].split(',').collect();
    assert_eq!(
        &header[header.len() - fcr::sweep::output::DAMAGE_COLUMNS.len()..],
        &fcr::sweep::output::DAMAGE_COLUMNS[..],
        "{header:?}"
    );
    assert_eq!(
        header[2], "start.yaw_deg",
        "the parameter column is read as one"
    );
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for r in &rows[1..] {
        let f: Vec<&str> = r.split(',').collect();
        assert_eq!(f.len(), header.len());
        assert_eq!(f[col("rotors_broken")], "1", "{r}");
        assert_eq!(f[col("fault_rotor")], "1", "{r}");
        assert_eq!(f[col("fault_correct")], "true", "{r}");
        assert!(f[col("landing_speed_mps")].parse::<f64>().unwrap() > 0.0);
        // A motor failure in hover: nothing else names a rotor.
        assert_eq!(f[col("false_faults_withdrawn")], "0", "{r}");
        // It fails in hover at 1 m; a quarter of the thrust gone, the airframe sinks at g/4
        // until the answer, which comes within tens of milliseconds, near level.
        let num = |c: &str| f[col(c)].parse::<f64>().unwrap();
        assert!((num("break_height_m") - 1.0).abs() < 0.01, "{r}");
        assert!(num("break_vz_mps").abs() < 0.01, "{r}");
        let latency = num("fault_latency_s");
        let sink = fcr_sim::GRAVITY / 4.0 * latency;
        assert!(
            (num("response_vz_mps") + sink).abs() < 0.3 * sink,
            "sank {} m/s, g/4 over {latency} s is {sink}: {r}",
            -num("response_vz_mps")
        );
        assert!((0.98..1.01).contains(&num("response_height_m")), "{r}");
        assert!(num("response_tilt_deg") < 10.0, "{r}");
        assert!(num("response_yaw_rate_radps").is_finite(), "{r}");
    }
    let (params, read) = fcr::sweep::read_runs(&all.join("runs.csv")).unwrap();
    assert_eq!(params, vec!["start.yaw_deg".to_string()]);
    assert_eq!(read.len(), 6);
    let o = fcr(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(sorted_rows(&merged), rows);
    // A shard whose damage columns were cut off by hand (its fingerprint says the same sweep)
    // does not merge with one that has them.
    let p = s2.join("runs.csv");
    let cut = fcr::sweep::output::DAMAGE_COLUMNS.len();
    let text: String = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            f[..f.len() - cut].join(",") + "\n"
        })
        .collect();
    std::fs::write(&p, text).unwrap();
    let o = fcr(&[
        "merge",
        "--out",
        tmp.path().join("mixed").to_str().unwrap(),
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2)
            && err.contains("lacks the damage columns and the first directory's has them"),
        "{err}"
    );
    // A shard with an outcome column renamed by hand is refused by name, and the directory
    // made for the merge is not left behind.
    let p = s1.join("runs.csv");
    let text = std::fs::read_to_string(&p).unwrap();
    std::fs::write(&p, text.replacen(",survived,", ",survive,", 1)).unwrap();
    let renamed = tmp.path().join("renamed");
    let o = fcr(&[
        "merge",
        "--out",
        renamed.to_str().unwrap(),
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2)
            && err.contains("column `survive` where a runs.csv of this tool has `survived`"),
        "{err}"
    );
    assert!(!renamed.exists());
    // A sweep without damage keeps the columns it had.
    let plain = tmp.path().join("plain");
    sweep(&plain, &[]);
    let h = sorted_rows(&plain)[0].clone();
    assert!(
        !h.contains("rotors_broken") && h.ends_with("response_angle_z"),
        "{h}"
    );
}

/// Replace `column` of the first row of `dir`'s runs.csv by `edit` of it; the row's run index.
fn edit_first_row(dir: &Path, column: &str, edit: impl Fn(&str) -> String) -> String {
    let p = dir.join("runs.csv");
    let text = std::fs::read_to_string(&p).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let col = lines[0].split(',').position(|c| c == column).unwrap();
    let mut f: Vec<String> = lines[1].split(',').map(str::to_string).collect();
    f[col] = edit(&f[col]);
    lines[1] = f.join(",");
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    f[0].clone()
}

#[test]
fn two_directories_that_disagree_on_a_run_are_named_with_the_column() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    sweep(&a, &[]);
    sweep(&b, &[]);
    // The same run in both, one flag flipped in b.
    let run = edit_first_row(&b, "survived", |v| {
        if v == "true" { "false" } else { "true" }.into()
    });
    let o = fcr(&[
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        tmp.path().join("m").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains(&format!("run {run} differs between"))
            && err.contains(a.to_str().unwrap())
            && err.contains(b.to_str().unwrap())
            && err.contains("column survived"),
        "{err}"
    );
}

#[test]
fn a_hand_edited_flag_in_runs_csv_is_refused_on_merge() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    sweep(&a, &[]);
    edit_first_row(&a, "survived", |_| "maybe".into());
    let o = fcr(&[
        "merge",
        a.to_str().unwrap(),
        "--out",
        tmp.path().join("m").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2) && err.contains("`survived`") && err.contains("maybe"),
        "{err}"
    );
}

#[test]
fn a_row_its_sweep_did_not_write_and_a_garbled_shard_are_refused_on_merge() {
    let tmp = tempfile::tempdir().unwrap();
    let (s1, s2) = (tmp.path().join("s1"), tmp.path().join("s2"));
    sweep(&s1, &["--shard", "1/2"]);
    sweep(&s2, &["--shard", "2/2"]);
    let merge = || {
        let o = fcr(&[
            "merge",
            s1.to_str().unwrap(),
            s2.to_str().unwrap(),
            "--out",
            tmp.path().join("m").to_str().unwrap(),
        ]);
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    // A seed that is not its index's.
    let original = std::fs::read_to_string(s2.join("runs.csv")).unwrap();
    let run = edit_first_row(&s2, "seed", |v| {
        format!("{}", v.parse::<u64>().unwrap() ^ 1)
    });
    let (code, err) = merge();
    assert!(
        code == Some(2) && err.contains(&format!("run {run} holds seed")) && err.contains("s2"),
        "{err}"
    );
    // An index of the other shard (shard 2/2 flies the odd ones), with that index's own seed.
    std::fs::write(s2.join("runs.csv"), &original).unwrap();
    let first: Vec<String> = original
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(String::from)
        .collect();
    let seed_of = |i: &str| {
        let rows = std::fs::read_to_string(s1.join("runs.csv")).unwrap();
        rows.lines()
            .find(|l| l.split(',').next() == Some(i))
            .map(|l| l.split(',').nth(1).unwrap().to_string())
            .unwrap()
    };
    edit_first_row(&s2, "seed", |_| seed_of("0"));
    edit_first_row(&s2, "index", |_| "0".into());
    assert_ne!(first[0], "0");
    let (code, err) = merge();
    assert!(
        code == Some(2) && err.contains("run 0 is not one of shard 2/2's"),
        "{err}"
    );
    // A fingerprint whose shard is no K/N.
    std::fs::write(s2.join("runs.csv"), &original).unwrap();
    let fp = s1.join("fingerprint.json");
    let text = std::fs::read_to_string(&fp).unwrap();
    std::fs::write(&fp, text.replace("\"1/2\"", "\"0/2\"")).unwrap();
    let (code, err) = merge();
    assert!(
        code == Some(2) && err.contains("fingerprint.json: shard") && err.contains("0/2"),
        "{err}"
    );
}

#[test]
fn a_merge_never_replaces_a_sweep_and_takes_only_rows_a_fingerprint_names() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |n: &str| tmp.path().join(n);
    let (s1, s2, whole) = (p("s1"), p("s2"), p("whole"));
    sweep_runs(&s1, "6", &["--shard", "1/2"]);
    sweep_runs(&s2, "6", &["--shard", "2/2"]);
    sweep_runs(&whole, "4", &[]);
    let merge = |dirs: &[&Path], out: &Path| {
        let mut a = vec!["merge".to_string()];
        a.extend(dirs.iter().map(|d| d.to_str().unwrap().to_string()));
        a.extend(["--out".to_string(), out.to_str().unwrap().to_string()]);
        let o = fcr(&a.iter().map(String::as_str).collect::<Vec<_>>());
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    // Into a sweep's own directory: refused, its rows kept.
    let before = sorted_rows(&whole);
    let (code, err) = merge(&[&s1, &s2], &whole);
    assert!(
        code == Some(2) && err.contains("a sweep's own rows"),
        "{err}"
    );
    assert_eq!(sorted_rows(&whole), before);
    // Into a new directory, then again as if more shards had finished: the earlier merge of
    // the same sweep is replaced.
    let m = p("m");
    for _ in 0..2 {
        let (code, err) = merge(&[&s1, &s2], &m);
        assert_eq!(code, Some(0), "{err}");
        assert_eq!(sorted_rows(&m).len(), 7);
    }
    // The merge of another sweep (its scenario's speed range edited) is not replaced.
    let edited = p("edited.toml");
    let vehicle = std::fs::canonicalize("vehicles/crazyflie2.toml").unwrap();
    std::fs::write(
        &edited,
        std::fs::read_to_string(SCENARIO)
            .unwrap()
            .replace("max = 2.5", "max = 1.0")
            .replace(
                "\"../vehicles/crazyflie2.toml\"",
                &format!("{:?}", vehicle.display().to_string()),
            ),
    )
    .unwrap();
    let other = p("other");
    let o = fcr(&[
        "sweep",
        edited.to_str().unwrap(),
        "--runs",
        "2",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (code, err) = merge(&[&other], &m);
    assert!(
        code == Some(2) && err.contains("the merge of another sweep") && err.contains("max: 1.0"),
        "{err}"
    );
    assert_eq!(sorted_rows(&m).len(), 7);
    // A shard's last row cut short (its sweep still writing, or killed) is left out, with a
    // warning, not read as a row.
    let torn = p("torn");
    sweep_runs(&torn, "6", &["--shard", "2/2"]);
    let csv = torn.join("runs.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::write(&csv, &text[..text.len() - 4]).unwrap();
    let (code, err) = merge(&[&s1, &torn], &p("m_torn"));
    assert!(code == Some(0) && err.contains("cut short"), "{err}");
    assert_eq!(sorted_rows(&p("m_torn")).len(), 6);
    // A nonexistent input is named as one.
    let (code, err) = merge(&[&s1, &p("s9")], &p("m9"));
    assert!(code == Some(2) && err.contains("s9: not found"), "{err}");
    // A directory named twice, and rows no fingerprint names: refused.
    let (code, err) = merge(&[&s1, &s1], &p("twice"));
    assert!(
        code == Some(2) && err.contains("the same directory"),
        "{err}"
    );
    std::fs::remove_file(s2.join("fingerprint.json")).unwrap();
    let (code, err) = merge(&[&s1, &s2], &p("unknown"));
    assert!(
        code == Some(2) && err.contains("has no fingerprint.json"),
        "{err}"
    );
    assert!(
        !p("unknown").exists(),
        "a refused merge leaves no directory behind"
    );
    // A directory a live sweep writes (this test's process holds the lock): refused at once.
    std::fs::write(
        m.join(".lock"),
        format!("host {}\npid {}\n", hostname(), std::process::id()),
    )
    .unwrap();
    let (code, err) = merge(&[&s1], &m);
    assert!(
        code == Some(2) && err.contains(&format!("pid {}", std::process::id())),
        "{err}"
    );
    assert_eq!(sorted_rows(&m).len(), 7);
    // An --out that is a file.
    std::fs::write(p("a-file"), "x").unwrap();
    let (code, err) = merge(&[&s1], &p("a-file"));
    assert!(
        code == Some(2) && err.contains("--out") && err.contains("is a file"),
        "{err}"
    );
}
