//! Paths of the files a command reads and writes.

use std::path::Path;

/// The input among `inputs` that `out` names (the same file, by any path), if any: a command
/// that wrote `out` would lose that input.
pub fn same_file<'a>(out: &Path, inputs: &[&'a Path]) -> Option<&'a Path> {
    let out = std::fs::canonicalize(out).ok()?;
    inputs
        .iter()
        .copied()
        .find(|i| std::fs::canonicalize(i).is_ok_and(|c| c == out))
}

/// Why `path` cannot name a file to write: one of the command's `inputs` (writing it would lose
/// it), a directory, or in a directory that does not exist. That is the user's to mend (exit
/// 2); a write that fails later is the machine's (exit 1).
pub fn unwritable(path: &Path, inputs: &[&Path]) -> Option<String> {
    if let Some(input) = same_file(path, inputs) {
        return Some(format!(
            "{}: is the input {}",
            path.display(),
            input.display()
        ));
    }
    if path.is_dir() {
        return Some(format!("{}: is a directory", path.display()));
    }
    path.parent()
        .filter(|p| !p.as_os_str().is_empty() && !p.is_dir())
        .map(|p| {
            format!(
                "{}: its directory {} does not exist",
                path.display(),
                p.display()
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_file_by_another_path_is_found_and_a_new_one_is_not() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.toml");
        std::fs::write(&a, "x").unwrap();
        let other = dir.path().join(".").join("a.toml");
        assert_eq!(
            same_file(&other, &[Path::new("/nonexistent"), &a]),
            Some(a.as_path())
        );
        assert_eq!(same_file(&dir.path().join("b.csv"), &[&a]), None);
    }
}
