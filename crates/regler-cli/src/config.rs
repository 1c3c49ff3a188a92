//! `--config FILE`: options of any command from a file, the command line overriding them.
//!
//! * `run.toml`: a flat table of option names and values, e.g. `trajectory = "eq10"`,
//!   `kg = 0.2`, `integrate_from = "measured"` (`_` or `-` in names); `true` for a switch.
//!   Every name must be an option of the command.
//! * `RUN.json`: a run's JSON summary (from `simulate` or `paper`): its `options` replay the
//!   run; those the command does not take are left out.
//!
//! The file's options go in front of the command line's, so a flag given there wins.

use clap::CommandFactory;
use std::ffi::OsString;
use std::path::Path;

/// The long option names of subcommand `sub`.
fn options_of(sub: &str) -> Vec<String> {
    crate::Cli::command()
        .find_subcommand(sub)
        .map(|c| c.get_arguments().filter_map(|a| a.get_long().map(String::from)).collect())
        .unwrap_or_default()
}

/// Options as `--name value` arguments from a file's (name, value) pairs.
fn as_args(file: &str, sub: &str, pairs: Vec<(String, serde_json::Value)>, strict: bool) -> Result<Vec<OsString>, String> {
    let known = options_of(sub);
    let ignored: &[&str] = IGNORED.iter().find(|(c, _, _)| *c == sub).map_or(&[], |(_, ids, _)| ids);
    let mut out = Vec::new();
    for (key, value) in pairs {
        let flag = key.replace('_', "-");
        // A run's summary holds every option; those this command ignores are left out.
        if !strict && ignored.contains(&key.as_str()) {
            continue;
        }
        if flag == "config" || !known.contains(&flag) {
            if strict {
                let mut k = known.iter().filter(|k| *k != "config" && *k != "help").cloned().collect::<Vec<_>>();
                k.sort();
                return Err(format!("{file}: `{key}` is not an option of `regler {sub}` (its options: {})", k.join(", ")));
            }
            continue;
        }
        match value {
            serde_json::Value::Null | serde_json::Value::Bool(false) => {}
            serde_json::Value::Bool(true) => out.push(format!("--{flag}").into()),
            serde_json::Value::String(s) => out.extend([format!("--{flag}").into(), s.into()]),
            serde_json::Value::Number(n) => out.extend([format!("--{flag}").into(), n.to_string().into()]),
            other => return Err(format!("{file}: `{key}` = {other}: expected a number, string or boolean")),
        }
    }
    Ok(out)
}

/// The (name, value) pairs of a config file.
fn read(path: &Path) -> Result<(Vec<(String, serde_json::Value)>, bool), String> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{file}: cannot read --config: {e}"))?;
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json")) {
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{file}: {e}"))?;
        let opts = v
            .get("options")
            .and_then(|o| o.as_object())
            .ok_or_else(|| format!("{file}: no `options` object (not the JSON summary of a run from regler 0.1 or later)"))?;
        return Ok((opts.iter().map(|(k, v)| (k.clone(), v.clone())).collect(), false));
    }
    let table: toml::Table = toml::from_str(&text).map_err(|e| format!("{file}: {}", e.to_string().trim_end()))?;
    let pairs = table
        .into_iter()
        .map(|(k, v)| {
            let j = serde_json::to_value(&v).map_err(|e| format!("{file}: `{k}`: {e}"))?;
            Ok((k, j))
        })
        .collect::<Result<_, String>>()?;
    Ok((pairs, true))
}

/// The command line with `--config FILE` replaced by the file's options, placed right after
/// the subcommand (before the command line's own options, which therefore win).
pub fn expand(args: Vec<OsString>) -> Result<Vec<OsString>, String> {
    let Some(at) = args.iter().position(|a| a == "--config" || a.to_string_lossy().starts_with("--config=")) else {
        return Ok(args);
    };
    let (path, len) = match args[at].to_string_lossy().strip_prefix("--config=") {
        Some(p) => (p.to_string(), 1),
        None => (args.get(at + 1).ok_or("--config needs a file (run.toml, or a run's JSON summary)")?.to_string_lossy().into_owned(), 2),
    };
    // The subcommand: the first argument after the program that is not an option.
    let sub_at =
        args.iter().skip(1).position(|a| !a.to_string_lossy().starts_with('-')).map(|i| i + 1).ok_or("--config needs a command")?;
    if sub_at > at {
        return Err("--config goes after the command, e.g. `regler simulate --config run.toml`".into());
    }
    let sub = args[sub_at].to_string_lossy().into_owned();
    let (pairs, strict) = read(Path::new(&path))?;
    let inserted = as_args(&path, &sub, pairs, strict)?;
    let mut out: Vec<OsString> = args[..=sub_at].to_vec();
    out.extend(inserted);
    out.extend(args[sub_at + 1..at].iter().cloned());
    out.extend(args[at + len..].iter().cloned());
    Ok(out)
}

/// Options a command takes for its flattened controller options but ignores: giving them is an
/// error, not a silent no-op.
const IGNORED: [(&str, &[&str], &str); 3] = [
    ("paper", &["objective", "solver"], "it runs ω′, ω and no objective, each with the sns and the paper solver"),
    ("report", &["objective", "solver"], "it runs ω′, ω and no objective, each with the sns and the paper solver"),
    ("amplitude", &["objective"], "it runs none, ω, ω_NK and ω′"),
];

/// An error for an option given on the command line (or in --config) that the command ignores.
pub fn reject_ignored(m: &clap::ArgMatches) -> Result<(), String> {
    let Some((sub, sm)) = m.subcommand() else { return Ok(()) };
    for (cmd, ids, why) in IGNORED {
        if cmd == sub {
            for id in ids {
                if sm.value_source(id) == Some(clap::parser::ValueSource::CommandLine) {
                    return Err(format!("--{} has no effect on `regler {sub}`: {why}", id.replace('_', "-")));
                }
            }
        }
    }
    Ok(())
}
