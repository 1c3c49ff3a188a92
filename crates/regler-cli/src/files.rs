//! Files of earlier runs: a command refuses to write over them unless `--force`.

use std::path::Path;

/// `--force` was given.
pub(crate) static FORCE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Refuse to write into `dir` if it already holds files (an earlier run), unless `--force`.
pub(crate) fn fresh_dir(dir: &Path, what: &str) -> Result<(), String> {
    if FORCE.load(std::sync::atomic::Ordering::Relaxed) {
        return Ok(());
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(()) };
    let mut names: Vec<String> = entries.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    if names.is_empty() {
        return Ok(());
    }
    names.sort();
    Err(format!(
        "{}: the folder already holds an earlier run ({} entries, e.g. {}); pass --force to overwrite, or choose another {what}",
        dir.display(),
        names.len(),
        names[0]
    ))
}

/// Refuse to write `path` if it exists (an earlier run), unless `--force`.
pub(crate) fn fresh_file(path: &Path, what: &str) -> Result<(), String> {
    if path.exists() && !FORCE.load(std::sync::atomic::Ordering::Relaxed) {
        return Err(format!("{} exists (an earlier run); pass --force to overwrite, or choose another {what}", path.display()));
    }
    Ok(())
}
