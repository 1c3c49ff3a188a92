//! What the `regler` command's test files share: running it, a fresh folder, its stderr.

use std::path::PathBuf;
use std::process::{Command, Output};

pub fn regler(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_regler")).args(args).output().expect("runs")
}

/// A folder of this name under the temporary directory, not yet there.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regler-cli-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}
