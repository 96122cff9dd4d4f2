//! The README's sharded sweeps as written, on a one-node Slurm cluster started by the test and
//! with GNU parallel (`tests/cluster.sh`): the merged sweep equals the unsharded one. Where the
//! machine cannot run them the test says why and skips; under CI (`CI` set) a skip fails.

use std::io::Write as _;
use std::path::Path;
use std::process::Command;

fn cluster(what: &str) {
    let bin = Path::new(env!("CARGO_BIN_EXE_fcr")).parent().unwrap();
    let work = tempfile::tempdir().unwrap();
    let out = Command::new("bash")
        .arg("tests/cluster.sh")
        .args([what, bin.to_str().unwrap(), work.path().to_str().unwrap()])
        .output()
        .expect("bash runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(77) {
        let why = stdout
            .lines()
            .find(|l| l.starts_with("SKIP"))
            .unwrap_or("SKIP");
        assert!(
            std::env::var_os("CI").is_none(),
            "{what}: must run in CI: {why}"
        );
        let _ = writeln!(std::io::stderr(), "SKIPPED {what} sharded sweep: {why}");
        return;
    }
    assert!(
        out.status.success() && stdout.contains("IDENTICAL: 1000 rows"),
        "{what}: {stdout}\n{stderr}"
    );
}

#[test]
fn a_slurm_job_array_of_shards_merges_into_the_unsharded_sweep() {
    cluster("slurm");
}

#[test]
fn gnu_parallel_shards_merge_into_the_unsharded_sweep() {
    cluster("parallel");
}
