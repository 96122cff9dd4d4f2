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
