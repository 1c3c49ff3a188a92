//! Files a run writes: CSV time series, JSON summary, pictures.

use crate::plot::Figure;
use regler::limits::LimitFlags;
use regler::sim::{SimResult, SimSpec};
use regler::Model;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Where a file is written before it is renamed to `path`: `.partial-NAME` beside it (the
/// extension kept, for writers that choose a format by it).
pub fn partial_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".partial-{name}"))
}

/// Write `path` whole or not at all: `write` writes `partial_path(path)`, which is then
/// renamed to `path` (the file appears at once); on any failure the partial file is removed,
/// and an earlier `path` stays as it was. `io` turns a failed rename into `E`.
pub fn write_whole<E>(path: &Path, write: impl FnOnce(&Path) -> Result<(), E>, io: impl FnOnce(std::io::Error) -> E) -> Result<(), E> {
    let part = partial_path(path);
    let done = write(&part).and_then(|()| std::fs::rename(&part, path).map_err(io));
    if done.is_err() {
        let _ = std::fs::remove_file(&part);
    }
    done
}

/// Write `bytes` to `path` whole or not at all ([`write_whole`]), so that a stop, a kill or a
/// full disk never leaves a half-written file, nor spoils an earlier one.
pub fn write_file(path: &Path, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    write_whole(path, |part| std::fs::write(part, bytes), |e| e)
}

/// Column header of the time-series CSV (units in the names).
/// `prismatic[i]`: joint i slides (its columns in m and m/s instead of deg and deg/s).
pub fn csv_header(prismatic: &[bool]) -> String {
    let mut h = vec!["t_s".to_string()];
    for (p, names) in
        [("desired", ["x_m", "y_m", "z_m", "r_deg", "p_deg", "h_deg"]), ("actual", ["x_m", "y_m", "z_m", "r_deg", "p_deg", "h_deg"])]
    {
        h.extend(names.iter().map(|n| format!("{p}_{n}")));
    }
    let unit = |i: usize, rate: bool| match (prismatic[i - 1], rate) {
        (false, false) => "deg",
        (false, true) => "deg_s",
        (true, false) => "m",
        (true, true) => "m_s",
    };
    let joints = prismatic.len();
    h.extend((1..=joints).map(|i| format!("q{i}_{}", unit(i, false))));
    h.extend((1..=joints).map(|i| format!("qcmd{i}_{}", unit(i, false))));
    h.extend((1..=joints).map(|i| format!("vcmd{i}_{}", unit(i, true))));
    h.extend(["omega", "omega_prime", "det_jjt", "pos_error_m", "ang_error_deg"].map(String::from));
    h.extend((1..=joints).map(|i| format!("limit{i}")));
    h.push("fault".into());
    h.join(",")
}

fn flags(f: LimitFlags) -> &'static str {
    match (f.contains(LimitFlags::RANGE), f.contains(LimitFlags::VELOCITY), f.contains(LimitFlags::ACCELERATION)) {
        (false, false, false) => "-",
        (true, false, false) => "R",
        (false, true, false) => "V",
        (false, false, true) => "A",
        (true, true, false) => "RV",
        (true, false, true) => "RA",
        (false, true, true) => "VA",
        (true, true, true) => "RVA",
    }
}

/// How many digits the time-series CSV gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Digits {
    /// Enough for plots and reading (0.1 ms, 1 µm, 10⁻⁵ deg).
    Fixed,
    /// Every number in its shortest form that reads back as the same f64 (angles converted to
    /// degrees by `f64::to_degrees`), for comparing runs bit for bit.
    Exact,
}

/// How a run is written: the CSV's digits, and the options that made it (stored in the JSON
/// summary as `options`, replayable with `--config RUN.json`).
pub struct RunFiles {
    /// CSV digits.
    pub digits: Digits,
    /// The command's options by name (`ControlOptions` and `SimOptions` fields).
    pub options: serde_json::Value,
}

/// Write the time series (`limitN`: R range, V velocity, A acceleration bound active).
/// Joint columns in degrees, a prismatic joint's (a rail) in metres.
pub fn write_csv<const N: usize>(path: &Path, r: &SimResult<N>, model: &Model<N>, digits: Digits) -> std::io::Result<()> {
    let write = |part: &Path| -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(std::fs::File::create(part)?);
        let prismatic: [bool; N] = std::array::from_fn(|i| model.joints[i].kind == regler::model::JointKind::Prismatic);
        writeln!(w, "{}", csv_header(&prismatic))?;
        let exact = digits == Digits::Exact;
        // One number with `decimals` (or all digits) and an exponent form if `sci`.
        let num = |w: &mut std::io::BufWriter<std::fs::File>, v: f64, decimals: usize, sci: bool| -> std::io::Result<()> {
            match (exact, sci) {
                (true, _) => write!(w, ",{v:?}"),
                (false, true) => write!(w, ",{v:.decimals$e}"),
                (false, false) => write!(w, ",{v:.decimals$}"),
            }
        };
        for s in &r.samples {
            if exact {
                write!(w, "{:?}", s.t)?;
            } else {
                write!(w, "{:.4}", s.t)?;
            }
            for v in [&s.desired, &s.actual] {
                for i in 0..6 {
                    if i < 3 {
                        num(&mut w, v[i], 6, false)?;
                    } else {
                        num(&mut w, v[i].to_degrees(), 5, false)?;
                    }
                }
            }
            for v in [&s.q, &s.q_cmd, &s.v_cmd] {
                for i in 0..N {
                    num(&mut w, if prismatic[i] { v[i] } else { v[i].to_degrees() }, 5, false)?;
                }
            }
            for v in [s.omega, s.omega_prime, s.det, s.pos_error] {
                num(&mut w, v, 6, true)?;
            }
            num(&mut w, s.ang_error.to_degrees(), 5, false)?;
            for f in s.status.limits {
                write!(w, ",{}", flags(f))?;
            }
            match s.status.fault {
                Some(f) => writeln!(w, ",{f:?}")?,
                None => writeln!(w, ",-")?,
            }
        }
        w.flush()
    };
    write_whole(path, write, |e| e)
}

/// The columns `names` of a run's CSV (as `write_csv` writes it), one vector per line in the
/// order of `names`; errors name the file, line and column.
pub fn read_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, String> {
    let file = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{file}: cannot read run: {e}"))?;
    let mut lines = text.lines().enumerate();
    let (_, header) = lines.next().ok_or_else(|| format!("{file}: empty file"))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let at: Vec<usize> = names
        .iter()
        .map(|n| cols.iter().position(|c| c == n).ok_or_else(|| format!("{file}:1: no column `{n}` (not a regler run CSV)")))
        .collect::<Result<_, _>>()?;
    let mut out = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let row = at
            .iter()
            .zip(names)
            .map(|(&c, name)| {
                let v = f.get(c).ok_or_else(|| format!("{file}:{}: column `{name}` missing", i + 1))?;
                v.trim().parse::<f64>().map_err(|_| format!("{file}:{}: column `{name}`: `{v}` is not a number", i + 1))
            })
            .collect::<Result<Vec<f64>, String>>()?;
        out.push(row);
    }
    Ok(out)
}

/// JSON summary of a run.
pub fn summary_json<const N: usize>(
    name: &str,
    spec: &SimSpec<N>,
    r: &SimResult<N>,
    model: &Model<N>,
    wall_s: f64,
    options: &serde_json::Value,
) -> serde_json::Value {
    let s = &r.summary;
    serde_json::json!({
        "name": name,
        "model": model.name,
        "trajectory": spec.trajectory.describe(),
        "task": spec.controller.task.name(),
        "controller": spec.controller,
        "plant": spec.plant,
        "loop": spec.loop_kind,
        "duration_s": spec.duration,
        "start_deg": r.start.iter().map(|v| v.to_degrees()).collect::<Vec<_>>(),
        "summary": s,
        "max_pos_error_after_1s_mm": s.max_pos_error_after_1s * 1e3,
        "rms_pos_error_after_1s_mm": s.rms_pos_error_after_1s * 1e3,
        "max_ang_error_after_1s_deg": s.max_ang_error_after_1s.to_degrees(),
        "min_limit_distance_deg": s.min_limit_distance.to_degrees(),
        "limit_contact_cycles": s.contact_cycles,
        "wall_time_s": wall_s,
        "software": format!("regler {}", env!("CARGO_PKG_VERSION")),
        "options": options,
    })
}

/// Everything one run writes into `dir` with file prefix `name`. Data first, then pictures,
/// so a failing picture never costs the data.
pub fn write_run<const N: usize>(
    dir: &Path,
    name: &str,
    spec: &SimSpec<N>,
    r: &SimResult<N>,
    model: &Model<N>,
    wall_s: f64,
    files: &RunFiles,
) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create output folder: {e}", dir.display()))?;
    let csv = dir.join(format!("{name}.csv"));
    write_csv(&csv, r, model, files.digits).map_err(|e| format!("{}: {e}", csv.display()))?;
    let json = dir.join(format!("{name}.json"));
    let text = serde_json::to_string_pretty(&summary_json(name, spec, r, model, wall_s, &files.options)).expect("summary serialises");
    write_file(&json, text + "\n").map_err(|e| format!("{}: {e}", json.display()))?;
    let comps = spec.controller.task.components().to_vec();
    let titles = [
        format!("{name}: cabin path, desired vs actual (m)"),
        format!("{name}: tracking per axis"),
        format!("{name}: ω and ω′"),
        format!("{name}: joint set-points and ranges"),
    ];
    let figs = [
        ("path3d", Figure::Path3d(&titles[0], &r.samples), (1100, 900)),
        ("tracking", Figure::Tracking(&titles[1], &r.samples, &comps), (1100, 900)),
        ("objectives", Figure::Objectives(&titles[2], &r.samples), (1000, 700)),
        ("joints", Figure::Joints(&titles[3], &r.samples, model), (1100, 900)),
    ];
    let mut out = vec![csv, json];
    for (kind, fig, size) in figs {
        let base = dir.join(format!("{name}_{kind}"));
        fig.save(&base, size).map_err(|e| format!("{}: picture failed: {e}", base.display()))?;
        out.push(crate::plot::with_ext(&base, "png"));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_is_written_whole_or_not_at_all_and_an_earlier_one_survives_a_failed_write() {
        let dir = std::env::temp_dir().join(format!("regler-write-file-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("run.csv");
        write_file(&f, "first\n").unwrap();
        write_file(&f, "second\n").unwrap();
        assert_eq!(std::fs::read_to_string(&f).unwrap(), "second\n");
        // A write that cannot finish (its partial file's place is taken by a folder) fails,
        // leaves the earlier file as it was and no partial file.
        std::fs::create_dir(partial_path(&f)).unwrap();
        assert!(write_file(&f, "third\n").is_err());
        assert_eq!(std::fs::read_to_string(&f).unwrap(), "second\n");
        std::fs::remove_dir(partial_path(&f)).unwrap();
        let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, ["run.csv"]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
