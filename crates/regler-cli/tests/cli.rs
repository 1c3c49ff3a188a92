//! The `regler` command as a user runs it (the tests whose verdict depends on the wall clock
//! are in `realtime.rs`).

mod common;

use common::{regler, stderr, tmp};
use std::path::Path;
use std::process::Command;

#[test]
fn pose_at_home_matches_hand_derivation() {
    let o = regler(&["pose", "0", "-90", "90", "0", "0", "0"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    // Home: flange at (1.815, 0, 2.4), cabin point 0.984 m above it.
    assert!(out.contains("x 1.8150  y 0.0000  z 3.3840 m"), "{out}");
    assert!(out.contains("A2    -90.000°  range [-128.0, -42.0]°  to min   38.000°  to max   48.000°"), "{out}");
}

#[test]
fn pose_takes_the_model_s_joint_count_and_a_prismatic_joint_in_metres() {
    let rail = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/kr500_rail.urdf");
    let rail = rail.to_str().unwrap();
    let y = |rail_m: &str| {
        let o = regler(&["pose", "--model", rail, rail_m, "0", "-90", "60", "0", "0", "0", "0"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        let at = out.find(" y ").unwrap();
        (out[at + 3..].split_whitespace().next().unwrap().parse::<f64>().unwrap(), out)
    };
    // The rail runs along y: 1.5 m on the rail moves the cabin 1.5 m, not 1.5° (26 mm).
    let (y0, _) = y("0");
    let (y1, out) = y("1.5");
    assert!((y1 - y0 - 1.5).abs() < 1e-4, "{y0} → {y1}");
    assert!(out.contains("rail     1.500 m  range [-5.000, 5.000] m"), "{out}");
    let o = regler(&["pose", "--model", rail, "0", "-90", "90", "0", "0", "0"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("has 8 joints (rail, A1, A2, A3, A4, A5, A6, C): give 8 values"), "{}", stderr(&o));
}

#[test]
fn a_urdf_under_another_name_is_read_as_urdf() {
    let d = tmp("xml-model");
    std::fs::create_dir_all(&d).unwrap();
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    std::fs::copy(models.join("kr500.urdf"), d.join("arm.xml")).unwrap();
    std::fs::copy(models.join("kr500.regler.toml"), d.join("arm.regler.toml")).unwrap();
    let args = ["0", "-90", "60", "0", "30", "0"];
    let run = |m: &Path| {
        let o = regler(&[&["pose", "--model", m.to_str().unwrap()][..], &args[..]].concat());
        assert!(o.status.success(), "{}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).lines().skip(1).collect::<Vec<_>>().join("\n")
    };
    assert_eq!(run(&d.join("arm.xml")), run(&models.join("kr500.urdf")));
}

#[test]
fn wrong_arguments_fail_with_a_clear_message() {
    let cases: [(&[&str], &str); 5] = [
        (&["simulate", "--trajectory", "nowhere.csv"], "not eq10, eq12"),
        (&["simulate", "--k", "600"], "K·Ts"),
        (&["simulate", "--trajectory", "sin:w:1:1"], "expected sin:AXIS"),
        (&["pose", "1", "2", "3"], "A4"),
        (&["simulate", "--task", "x,q"], "--task"),
    ];
    for (args, want) in cases {
        let o = regler(args);
        assert!(!o.status.success(), "{args:?} should fail");
        assert!(stderr(&o).contains(want), "{args:?}: {}", stderr(&o));
    }
}

#[test]
fn bad_model_file_names_file_line_and_field() {
    let d = tmp("model");
    std::fs::create_dir_all(&d).unwrap();
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/kr500.toml")).unwrap();
    let bad = text.replacen("range_deg = [-30, 78]", "range_deg = [78, -30]", 1);
    let line = bad.lines().position(|l| l.contains("[78, -30]")).unwrap() + 1;
    let f = d.join("bad.toml");
    std::fs::write(&f, bad).unwrap();
    let o = regler(&["pose", "0", "-90", "90", "0", "0", "0", "--model", f.to_str().unwrap()]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains(&format!("bad.toml:{line}: field `joint[3].range_deg`")), "{e}");
}

#[test]
fn simulate_writes_data_summary_and_pictures() {
    let d = tmp("sim");
    let o = regler(&["simulate", "--trajectory", "eq12", "--duration", "2", "--out", d.to_str().unwrap(), "--name", "run"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(d.join("run.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "t_s");
    assert!(header.contains(&"omega_prime") && header.contains(&"limit6"));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 500, "2 s at 4 ms");
    assert!(rows.iter().all(|r| r.split(',').count() == header.len()));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("run.json")).unwrap()).unwrap();
    assert_eq!(json["summary"]["cycles"], 500);
    assert!(json["max_pos_error_after_1s_mm"].as_f64().unwrap() < 1.0);
    for kind in ["path3d", "tracking", "objectives", "joints"] {
        let png = std::fs::read(d.join(format!("run_{kind}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{kind}.png");
        assert!(png.len() > 10_000, "{kind}.png is {} bytes", png.len());
        let svg = std::fs::read_to_string(d.join(format!("run_{kind}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("<text"), "{kind}.svg");
    }
}

#[test]
fn paper_writes_index_with_every_picture() {
    let d = tmp("paper");
    let o = regler(&["paper", "--duration", "3", "--out", d.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(d.join("index.html")).unwrap();
    let imgs: Vec<&str> = html.split("<img src=\"").skip(1).map(|s| s.split('"').next().unwrap()).collect();
    assert_eq!(imgs.len(), 2 * 6 * 4, "2 solvers × 2 trajectories × 3 objectives × 4 pictures");
    assert!(html.contains("eq10_omega_prime_paper_solver") && html.contains("<td>sns</td>"), "both solvers side by side");
    for i in imgs {
        assert!(d.join(i).is_file(), "{i} missing");
    }
    assert!(d.join("index.md").is_file());
}

#[test]
fn startpose_writes_result_files() {
    let d = tmp("startpose");
    let o = regler(&["startpose", "--from", "elbow", "--global", "2", "--out", d.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("startpose.json")).unwrap()).unwrap();
    let q: Vec<f64> = json["final_deg"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!((q[1] + q[2] + q[4]).abs() < 0.1, "cabin level: {q:?}");
    assert_eq!(json["global"].as_array().unwrap().len(), 4);
    let csv = std::fs::read_to_string(d.join("startpose.csv")).unwrap();
    assert!(csv.starts_with("iteration,objective\n") && csv.lines().count() > 10);
    assert!(d.join("startpose_objective.png").is_file() && d.join("startpose_objective.svg").is_file());
    let o = regler(&["startpose", "--from", "angles", "--angles", "1,2,3"]);
    assert!(!o.status.success() && stderr(&o).contains("six comma-separated"), "{}", stderr(&o));
}

#[test]
fn sweep_writes_table_and_heat_maps() {
    let d = tmp("sweep");
    let o = regler(&[
        "sweep",
        "--trajectory",
        "eq12",
        "--duration",
        "2",
        "--grid",
        "k1=5000,20000",
        "--grid",
        "kg=0.05,0.1,0.2",
        "--out",
        d.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(d.join("sweep.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("k1,kg,max_pos_error_after_1s_mm"));
    assert_eq!(lines.len(), 1 + 6);
    for m in ["max_error", "contacts", "min_omega_prime"] {
        assert!(d.join(format!("sweep_{m}.png")).is_file(), "{m}");
    }
    let o = regler(&["sweep", "--grid", "speed=1,2"]);
    assert!(!o.status.success() && stderr(&o).contains("unknown parameter `speed`"), "{}", stderr(&o));
    let o = regler(&["sweep", "--grid", "k=10,600"]);
    assert!(!o.status.success() && stderr(&o).contains("K·Ts"), "{}", stderr(&o));
}

#[test]
fn report_is_one_self_contained_page() {
    let d = tmp("report");
    // Two iterations of the cueing bound: its column, not its convergence, is tested here.
    let o = regler(&["report", "--duration", "3", "--bound-iterations", "2", "--out", d.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(d.join("report.html")).unwrap();
    // 48 paper pictures (both solvers), 1 start pose, 1 amplitude chart, 3 loops pictures and,
    // for the 5 cueing scenarios by washout, by the linear MPC and by the joint-space MPC, the
    // main perceived channel and the workspace and envelope use, all embedded.
    assert_eq!(html.matches("src=\"data:image/png;base64,").count(), 83);
    assert_eq!(html.matches("<img").count(), 83);
    // The cueing table: still, washout, linear MPC, joint-space MPC and the bound side by side;
    // the bound no worse than the joint-space MPC it starts from.
    assert!(html.contains("<th>bound (all of the future)</th>"), "no bound column");
    let row = html.split("<tr><td><a href=\"#cue-slalom\">slalom</a></td>").nth(1).unwrap().split("</tr>").next().unwrap();
    let cells: Vec<f64> = row.split("<td>").skip(1).map(|c| c.trim_end_matches("</td>").parse().unwrap()).collect();
    assert_eq!(cells.len(), 5, "{row}");
    assert!((cells[0] - 1.0).abs() < 1e-9 && cells[4] <= cells[3] + 1e-9 && cells[4] < 1.0, "{row}");
    assert!(
        html.contains("Motion cueing (classical washout, linear MPC, joint-space MPC)")
            && html.contains("id=\"cue-slalom-mpc\"")
            && html.contains("id=\"cue-slalom-joint-mpc\"")
            && html.contains("id=\"cue-slalom\"")
    );
    assert!(html.contains(concat!("regler ", env!("CARGO_PKG_VERSION"))));
    assert!(html.contains("Reachable amplitude") && html.contains("Closed vs open loop") && html.contains("Best start pose"));
    // Parameters as a table, a table of contents whose links all have targets.
    assert!(html.contains("<tr><td>k_g</td><td>0.1</td></tr>"), "parameters table");
    let links: Vec<&str> = html.split("href=\"#").skip(1).map(|r| r.split('"').next().unwrap()).collect();
    assert!(links.len() >= 17, "{} links", links.len());
    for l in &links {
        assert!(html.contains(&format!("id=\"{l}\"")), "link #{l} has no target");
    }
    assert!(links.contains(&"eq10_omega_prime_paper_solver"));
}

#[test]
fn serve_reports_a_busy_port() {
    let busy = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().port().to_string();
    let o = regler(&["serve", "--bind", "127.0.0.1", "--port", &port]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains(&format!("cannot bind the RSI port 127.0.0.1:{port}")), "{}", stderr(&o));
}

#[test]
fn reach_judges_a_run_against_the_bound() {
    let d = tmp("reach");
    let ds = d.to_str().unwrap();
    let o = regler(&["simulate", "--trajectory", "eq10", "--objective", "none", "--duration", "6", "--out", ds, "--name", "run"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let run = d.join("run.csv");
    let o = regler(&["reach", "--trajectory", "eq10", "--duration", "6", "--compare", run.to_str().unwrap(), "--out", ds]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("bound after 1 s: position") && out.contains("× the bound"), "{out}");
    let csv = std::fs::read_to_string(d.join("reach.csv")).unwrap();
    assert!(csv.starts_with("t_s,bound_pos_error_m,bound_ang_error_deg,run_pos_error_m,run_ang_error_deg\n"));
    // 6 s at 20 ms: 301 samples; near t = 2.5 s the bound is well above zero (the path leaves
    // the reachable set) and the run is no closer than the bound.
    let rows: Vec<Vec<f64>> = csv.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 301);
    let at = rows.iter().find(|r| (r[0] - 2.5).abs() < 1e-9).unwrap();
    assert!(at[1] > 0.01, "bound {} m at 2.5 s", at[1]);
    assert!(at[3] >= at[1] - 1e-4, "run {} m beats the bound {} m", at[3], at[1]);
    // The kinodynamic bound: eq. 10 is slow, so driving it costs (nearly) nothing over the
    // geometric bound, and the run is no closer than it in RMS.
    let o = regler(&[
        "reach",
        "--trajectory",
        "eq10",
        "--duration",
        "3",
        "--dynamic",
        "--compare",
        run.to_str().unwrap(),
        "--out",
        ds,
        "--force",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("kinodynamic bound after 1 s") && out.contains("against the kinodynamic bound's"), "{out}");
    let dyn_csv = std::fs::read_to_string(d.join("reach_dynamic.csv")).unwrap();
    assert!(dyn_csv.starts_with("t_s,kinodynamic_pos_error_m,kinodynamic_ang_error_deg\n") && dyn_csv.lines().count() == 152);
    // A broken run file is named with its line.
    std::fs::write(d.join("bad.csv"), "t_s,pos_error_m,ang_error_deg\n0.0,0.1,0\n0.004,abc,0\n").unwrap();
    let o = regler(&[
        "reach",
        "--trajectory",
        "eq10",
        "--duration",
        "1",
        "--compare",
        d.join("bad.csv").to_str().unwrap(),
        "--out",
        ds,
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.csv:3: column `pos_error_m`: `abc` is not a number"), "{}", stderr(&o));
}

#[test]
fn robot_config_writes_the_robot_side_files_and_never_overwrites_silently() {
    let d = tmp("robot-config");
    let out = d.join("c4");
    let o =
        regler(&["robot-config", "--controller", "kr-c4", "--pc-address", "10.1.2.3", "--port", "6000", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let eth = std::fs::read_to_string(out.join("regler_rsi_ethernet.xml")).unwrap();
    assert!(eth.contains("<IP_NUMBER>10.1.2.3</IP_NUMBER>") && eth.contains("<PORT>6000</PORT>"), "{eth}");
    assert!(std::fs::read_to_string(out.join("regler_rsi.src")).unwrap().contains("RSI_ON(#ABSOLUTE, #IPO_FAST)"));
    assert!(out.join("regler_rsi.rsix").exists(), "KSS 8.5 and later: an RSI 4.x context");
    // A second run refuses, naming the file; --force overwrites.
    let again = regler(&["robot-config", "--out", out.to_str().unwrap()]);
    assert!(!again.status.success());
    assert!(stderr(&again).contains("regler_rsi_ethernet.xml exists (an earlier run); pass --force"), "{}", stderr(&again));
    assert!(std::fs::read_to_string(out.join("regler_rsi_ethernet.xml")).unwrap().contains("10.1.2.3"), "nothing overwritten");
    assert!(regler(&["robot-config", "--out", out.to_str().unwrap(), "--force"]).status.success());
    let c2 = d.join("c2");
    assert!(regler(&["robot-config", "--controller", "kr-c2", "--out", c2.to_str().unwrap()]).status.success());
    assert!(std::fs::read_to_string(c2.join("regler_rsi.src")).unwrap().contains("ST_ETHERNET"));
    // RSI 3.x, the 12 ms interpolation and the late-packet limit as flags.
    let r3 = d.join("rsi3");
    let o = regler(&["robot-config", "--controller", "kr-c4-rsi3", "--cycle", "kr-c2", "--max-late", "50", "--out", r3.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(r3.join("regler_rsi.src")).unwrap().contains("RSI_ON(#ABSOLUTE, #IPO)"));
    assert!(std::fs::read_to_string(r3.join("regler_rsi.rsi.xml")).unwrap().contains("Name=\"Timeout\" ParamID=\"1\" ParamValue=\"50\""));
    let o = regler(&["robot-config", "--max-late", "125", "--out", d.join("bad").to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("--max-late 125: between 1 and 124"), "{}", stderr(&o));
    let o = regler(&["robot-config", "--controller", "kr-c2", "--cycle", "kr-c4", "--out", d.join("bad").to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("a KR C2 runs RSI at 12 ms only"), "{}", stderr(&o));
}

#[test]
fn serve_help_states_its_default_gain_and_the_session_options() {
    let o = regler(&["serve", "--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(help.contains("20 for `serve`"), "{help}");
    for opt in
        ["--session-gap-ms", "--lock", "--range-margin-deg", "--max-implausible", "--stop-tag", "--session-tag", "--no-status", "--spin-us"]
    {
        assert!(help.contains(opt), "{opt} missing");
    }
    // A malformed extra reply element is refused before binding.
    let bad = regler(&["serve", "--bind", "127.0.0.1", "--port", "0", "--extra-reply", "<DiO>1"]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("not well-formed"), "{}", stderr(&bad));
    // A spin window as long as the cycle is refused before binding.
    let bad = regler(&["serve", "--bind", "127.0.0.1", "--port", "0", "--spin-us", "4000"]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("--spin-us 4000: must be shorter than the cycle (4000 µs)"), "{}", stderr(&bad));
}

#[test]
fn a_urdf_model_works_like_the_toml_one() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let urdf = root.join("models/kr500.urdf");
    let toml = root.join("models/kr500.toml");
    let run = |model: &Path, args: &[&str]| {
        let mut a = vec![args[0], "--model", model.to_str().unwrap()];
        a.extend_from_slice(&args[1..]);
        let o = regler(&a);
        assert!(o.status.success(), "{}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).lines().filter(|l| !l.starts_with("model")).collect::<Vec<_>>().join("\n")
    };
    let pose = ["pose", "10", "-80", "40", "5", "20", "-3"];
    assert_eq!(run(&urdf, &pose), run(&toml, &pose));
    let (d1, d2) = (tmp("urdf-sim"), tmp("toml-sim"));
    let a = run(&urdf, &["simulate", "--trajectory", "eq12", "--duration", "2", "--out", d1.to_str().unwrap()]);
    let b = run(&toml, &["simulate", "--trajectory", "eq12", "--duration", "2", "--out", d2.to_str().unwrap()]);
    // Same summary figures (the lines name the output files and the run time, which differ).
    let figures = |s: &str| {
        s.lines()
            .find(|l| l.contains("max err"))
            .map(|l| l.split("max err").nth(1).unwrap_or("").split(", sim ").next().unwrap_or("").to_string())
    };
    assert!(figures(&a).is_some(), "{a}");
    assert_eq!(figures(&a), figures(&b));
}

#[test]
fn pose_without_angles_and_a_run_too_long_for_memory_are_clear_errors() {
    let o = regler(&["pose"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("required arguments were not provided") && stderr(&o).contains("<A1>"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"));
    let o = regler(&["pose", "1", "2", "3"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!stderr(&o).contains("panicked"));
    let d = tmp("too-long");
    let o = regler(&["simulate", "--trajectory", "eq12", "--duration", "1e12", "--out", d.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("2.500e14 cycles") && stderr(&o).contains("at most 10000000 cycles"), "{}", stderr(&o));
}

#[test]
fn pose_outside_the_ranges_prints_outside_range_not_a_number() {
    let o = regler(&["pose", "0", "-90", "90", "0", "0", "0"]);
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    for name in ["ω  (eq. 11)", "ω′ (eq. 9)", "P   "] {
        let line = out.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("{name} missing: {out}"));
        assert!(line.contains("outside range (A3 = 90.0° beyond [-30.0, 78.0]°)"), "{line}");
    }
    assert!(out.contains("OUTSIDE RANGE"));
    // Inside the ranges the values are numbers.
    let o = regler(&["pose", "0", "-90", "60", "0", "30", "0"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.lines().any(|l| l.starts_with("ω′ (eq. 9)     1.000000")), "{out}");
}

#[test]
fn output_into_a_closed_pipe_ends_quietly() {
    // `head -1` leaves after the first line; `paper` prints a line per run for a second more.
    let d = tmp("pipe");
    let cmd = format!("'{}' paper --out '{}' | head -1", env!("CARGO_BIN_EXE_regler"), d.display());
    let out = Command::new("sh").args(["-c", &cmd]).output().unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 1);
    assert!(!stderr(&out).contains("panicked"), "{}", stderr(&out));
}

#[test]
fn no_command_writes_over_an_earlier_run_without_force() {
    let d = tmp("overwrite");
    let out = d.to_str().unwrap();
    let sim = ["simulate", "--trajectory", "eq12", "--duration", "1", "--out", out];
    assert!(regler(&sim).status.success());
    let csv = std::fs::read_to_string(d.join("eq12_omega_prime.csv")).unwrap();
    // The same run again: refused, nothing changed.
    let again = regler(&["simulate", "--trajectory", "eq12", "--duration", "2", "--out", out]);
    assert_eq!(again.status.code(), Some(2));
    assert!(stderr(&again).contains("eq12_omega_prime.csv exists (an earlier run); pass --force"), "{}", stderr(&again));
    assert_eq!(std::fs::read_to_string(d.join("eq12_omega_prime.csv")).unwrap(), csv);
    // Another name in the same folder is fine; --force overwrites.
    assert!(regler(&["simulate", "--trajectory", "eq12", "--duration", "1", "--out", out, "--name", "other"]).status.success());
    assert!(regler(&["simulate", "--trajectory", "eq12", "--duration", "2", "--out", out, "--force"]).status.success());
    assert_ne!(std::fs::read_to_string(d.join("eq12_omega_prime.csv")).unwrap(), csv);
    // A folder command into a folder that holds files.
    let o = regler(&["paper", "--duration", "1", "--out", out]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("the folder already holds an earlier run"), "{}", stderr(&o));
    // An existing daemon log.
    let log = d.join("eq12_omega_prime.json");
    let o = regler(&["serve", "--bind", "127.0.0.1", "--port", "0", "--log", log.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("exists (an earlier run)"), "{}", stderr(&o));
}

#[test]
fn a_reduced_task_also_reports_the_full_pose_error() {
    let d = tmp("level");
    let o = regler(&["simulate", "--trajectory", "eq12", "--task", "level", "--duration", "3", "--out", d.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out.lines().find(|l| l.contains("full pose after 1 s")).unwrap_or_else(|| panic!("{out}"));
    assert!(line.contains("follows r,p only"), "{line}");
    // The cabin point is free: it does not follow eq. 12's motion (0.25 m and more).
    let mm: f64 = line.split("position ").nth(1).and_then(|r| r.split(' ').next()).and_then(|v| v.parse().ok()).unwrap();
    assert!(mm > 100.0, "{line}");
    // The full 5-D task prints no such line.
    let o = regler(&["simulate", "--trajectory", "eq12", "--duration", "2", "--out", d.to_str().unwrap(), "--name", "full"]);
    assert!(!String::from_utf8_lossy(&o.stdout).contains("full pose"));
}

#[test]
fn view_writes_a_self_contained_page_and_names_a_bad_csv() {
    let dir = tmp("view");
    let d = dir.to_str().unwrap();
    assert!(regler(&["simulate", "--trajectory", "eq10", "--duration", "2", "--out", d, "--name", "r"]).status.success());
    let out = regler(&["view", &format!("{d}/r.csv")]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let page = std::fs::read_to_string(dir.join("r_view.html")).unwrap();
    // three.js inside, no network address to load anything from.
    assert!(page.contains("WebGLRenderer") && !page.contains("<script src="), "the page must carry its script");
    assert!(!page.contains("https://cdn") && !page.contains("unpkg.com"));
    // 2 s at 4 ms = 500 samples, shown at 50 frames/s: 100 frames and the last sample.
    let json = &page[page.find("id=\"regler-data\" type=\"application/json\">").unwrap()..];
    let json = &json[json.find('>').unwrap() + 1..json.find("</script>").unwrap()];
    let v: serde_json::Value = serde_json::from_str(json).unwrap();
    assert_eq!(v["t"].as_array().unwrap().len(), 101);
    assert_eq!(v["points"].as_array().unwrap().len(), 101 * 8 * 3);
    // The same page again is refused without --force.
    let again = regler(&["view", &format!("{d}/r.csv")]);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("--force"));
    // A CSV that is not a run: the file, line and column are named.
    std::fs::write(dir.join("bad.csv"), "t_s,x\n0,1\n").unwrap();
    let bad = regler(&["view", &format!("{d}/bad.csv")]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("bad.csv:1: no column `omega_prime`"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn config_files_set_options_and_a_run_summary_replays_the_run() {
    let d = tmp("config");
    let p = |s: &str| d.join(s).to_str().unwrap().to_string();
    let o = regler(&["simulate", "--trajectory", "eq10", "--kg", "0.2", "--objective", "omega-nk", "--duration", "2", "--out", &p("a")]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The JSON summary replays the run: the same numbers.
    let o = regler(&["simulate", "--config", &p("a/eq10_omega_nk.json"), "--out", &p("b")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = |f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(csv("a/eq10_omega_nk.csv"), csv("b/eq10_omega_nk.csv"));
    // A TOML file does the same; a flag after it wins.
    std::fs::write(d.join("run.toml"), "trajectory = \"eq10\"\nkg = 0.2\nduration = 2\nobjective = \"omega-nk\"\n").unwrap();
    let o = regler(&["simulate", "--config", &p("run.toml"), "--out", &p("c")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(csv("a/eq10_omega_nk.csv"), csv("c/eq10_omega_nk.csv"));
    let o = regler(&["simulate", "--config", &p("run.toml"), "--kg", "0.5", "--out", &p("e")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let json: serde_json::Value = serde_json::from_str(&csv("e/eq10_omega_nk.json")).unwrap();
    assert_eq!(json["options"]["kg"], 0.5);
    assert_eq!(json["options"]["objective"], "omega-nk");
    // An option the command does not have is named, with the file.
    std::fs::write(d.join("bad.toml"), "speed = 3\n").unwrap();
    let o = regler(&["simulate", "--config", &p("bad.toml")]);
    assert!(!o.status.success() && stderr(&o).contains("bad.toml: `speed` is not an option of `regler simulate`"), "{}", stderr(&o));
}

#[test]
fn commands_refuse_options_they_ignore_and_angles_imply_the_start() {
    for (cmd, flag, value) in [("paper", "--objective", "omega"), ("report", "--solver", "paper"), ("amplitude", "--objective", "omega")] {
        let o = regler(&[cmd, flag, value, "--out", tmp(cmd).to_str().unwrap()]);
        let e = stderr(&o);
        assert!(!o.status.success() && e.contains(&format!("{flag} has no effect on `regler {cmd}`")), "{cmd}: {e}");
    }
    let d = tmp("startpose-angles");
    let o = regler(&["startpose", "--angles", "0,-60,60,0,10,0", "--global", "0", "--out", d.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("from \"angles\" = [0.0, -60.0, 60.0, 0.0, 10.0, 0.0]"));
    let o = regler(&["startpose", "--from", "elbow", "--angles", "0,-60,60,0,10,0", "--out", tmp("sp2").to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("give one of them"));
}

#[test]
fn simulate_warns_before_a_run_that_asks_beyond_the_limits() {
    let o = regler(&["simulate", "--trajectory", "eq10", "--duration", "5", "--out", tmp("feas10").to_str().unwrap()]);
    assert!(o.status.success());
    let e = stderr(&o);
    assert!(e.contains("warning: no configuration inside the joint ranges reaches the trajectory's pose from t = 1.62 s to 3.40 s"), "{e}");
    let o = regler(&["simulate", "--trajectory", "sin:p:50:0.1", "--duration", "5", "--out", tmp("feasp").to_str().unwrap()]);
    assert!(stderr(&o).contains("tilts the cabin to p = 50.0°"), "{}", stderr(&o));
    let o = regler(&["simulate", "--trajectory", "eq12", "--duration", "5", "--out", tmp("feas12").to_str().unwrap()]);
    assert!(o.status.success() && !stderr(&o).contains("warning"), "{}", stderr(&o));
}

#[test]
fn cue_runs_a_scenario_through_washout_and_the_controller_and_scores_it() {
    let d = tmp("cue");
    let o = regler(&["cue", "--scenario", "take-off", "--algorithm", "washout", "--out", d.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("cue.json")).unwrap()).unwrap();
    // No limit contact; the sustained 2.5 m/s² is felt through tilt: f_x correlates.
    assert_eq!(json["limit_contact_cycles"], 0);
    let fx = &json["score"]["channels"][0];
    assert_eq!(fx["name"], "f_x");
    assert!(fx["correlation"].as_f64().unwrap() > 0.5, "{fx}");
    for f in ["cue.md", "cabin.csv", "perceived_f_x.png", "perceived_w_z.png"] {
        assert!(d.join(f).exists(), "{f}");
    }
    // Unknown scenario and the pending MPC are clear errors.
    let o = regler(&["cue", "--scenario", "drift", "--out", tmp("cue2").to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("scenario `drift` is not one of braking"));
    // A parameter file of the algorithm not run is refused, not ignored.
    let o = regler(&["cue", "--mpc", "m.toml", "--out", tmp("cue2b").to_str().unwrap()]);
    assert!(
        !o.status.success() && stderr(&o).contains("--mpc m.toml: the mpc algorithm's parameters, but --algorithm is joint-mpc"),
        "{}",
        stderr(&o)
    );
    let o = regler(&["cue", "--algorithm", "mpc", "--washout", "w.toml", "--out", tmp("cue2c").to_str().unwrap()]);
    assert!(
        !o.status.success() && stderr(&o).contains("--washout w.toml: the washout algorithm's parameters, but --algorithm is mpc"),
        "{}",
        stderr(&o)
    );
    // The default, the joint-space MPC, with the bound beside it: no contact, the bound not
    // beaten, braking felt (a still cabin scores 1).
    let dj = tmp("cue_joint");
    let o = regler(&["cue", "--scenario", "braking", "--bound", "--bound-iterations", "6", "--out", dj.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("joint-space MPC, horizon 2.02 s in 13 nodes") && out.contains("0 failed"), "{out}");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dj.join("cue.json")).unwrap()).unwrap();
    assert_eq!(json["limit_contact_cycles"], 0);
    let (mpc, bound) = (json["score"]["combined"].as_f64().unwrap(), json["bound"]["combined"].as_f64().unwrap());
    assert!(bound <= mpc && mpc < 0.4 && json["still_cabin"]["combined"].as_f64().unwrap() == 1.0, "MPC {mpc}, bound {bound}");
    assert!(json["joint_mpc"]["horizon"].as_f64().unwrap() >= 2.0);
    let bound_csv = std::fs::read_to_string(dj.join("bound_joints.csv")).unwrap();
    assert!(bound_csv.starts_with("t_s,A1_deg,A2_deg,A3_deg,A4_deg,A5_deg,A6_deg\n") && bound_csv.lines().count() > 2000);
    // Tuning the joint-space MPC scores each point on the plant's path (the joints straight to
    // it) and never does worse than the defaults.
    let dt = tmp("cue_joint_tune");
    let o = regler(&["cue", "--scenario", "braking", "--tune", "--tune-points", "2", "--max-travel", "3", "--out", dt.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let header = std::fs::read_to_string(dt.join("joint_mpc_tuned.toml")).unwrap();
    let nums: Vec<f64> =
        header.lines().next().unwrap().split(|c: char| !(c.is_ascii_digit() || c == '.')).filter_map(|x| x.parse().ok()).collect();
    assert!(nums.len() >= 2 && nums[0] <= nums[1] && nums[1] < 0.4, "{header}");
    // Live cueing runs the joint-space MPC or the washout: the linear MPC and a perfect
    // preview are refused by name there.
    let o = regler(&["cue", "--input", "udp:0", "--algorithm", "mpc"]);
    assert!(!o.status.success() && stderr(&o).contains("live cueing runs the joint-space MPC or the washout"), "{}", stderr(&o));
    let o = regler(&["cue", "--input", "udp:0", "--preview", "perfect"]);
    assert!(!o.status.success() && stderr(&o).contains("--preview perfect: live, the future is not known"), "{}", stderr(&o));
    let o = regler(&["cue", "--input", "udp:0", "--deadline", "0.2"]);
    assert!(!o.status.success() && stderr(&o).contains("less than the MPC step"), "{}", stderr(&o));
    // MPC cueing: bounded, no limit contact, its solve times reported.
    let d3 = tmp("cue3");
    let o = regler(&["cue", "--algorithm", "mpc", "--scenario", "take-off", "--out", d3.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("linear MPC, horizon 30 × 0.05 s, "));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d3.join("cue.json")).unwrap()).unwrap();
    assert_eq!(json["limit_contact_cycles"], 0);
    assert_eq!(json["mpc"]["horizon"], 30);
    // Tuned MPC weights are written and run; they score at least as well as the defaults.
    let d4 = tmp("cue4");
    let o = regler(&["cue", "--algorithm", "mpc", "--tune", "--scenario", "braking", "--out", d4.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let tuned = std::fs::read_to_string(d4.join("mpc_tuned.toml")).unwrap();
    let tuned_json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d4.join("cue.json")).unwrap()).unwrap();
    let default_json: serde_json::Value = {
        let d5 = tmp("cue5");
        assert!(regler(&["cue", "--algorithm", "mpc", "--scenario", "braking", "--out", d5.to_str().unwrap()]).status.success());
        serde_json::from_str(&std::fs::read_to_string(d5.join("cue.json")).unwrap()).unwrap()
    };
    assert!(tuned_json["score"]["combined"].as_f64().unwrap() <= default_json["score"]["combined"].as_f64().unwrap() + 0.01, "{tuned}");
    // The tuned file runs again with --mpc; a wrong field names the file.
    let again = tmp("cue6");
    let f = d4.join("mpc_tuned.toml");
    assert!(regler(&[
        "cue",
        "--algorithm",
        "mpc",
        "--scenario",
        "braking",
        "--mpc",
        f.to_str().unwrap(),
        "--out",
        again.to_str().unwrap()
    ])
    .status
    .success());
    let bad = tmp("bad_mpc").with_extension("toml");
    std::fs::write(&bad, "w_force = 1.0\nweights = 2\n").unwrap();
    let o = regler(&["cue", "--algorithm", "mpc", "--mpc", bad.to_str().unwrap(), "--out", tmp("cue7").to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("bad_mpc.toml") && stderr(&o).contains("weights"), "{}", stderr(&o));
}

#[test]
fn the_eight_axis_rail_model_runs_in_simulate_reach_view_paper_amplitude_and_sweep_and_other_commands_say_they_do_not_yet() {
    let d = tmp("rail8");
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/kr500_rail.urdf");
    let o =
        regler(&["simulate", "--model", model, "--trajectory", "eq12", "--duration", "3", "--out", d.to_str().unwrap(), "--name", "rail"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(d.join("rail.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    // Eight joints: the rail in metres, the others in degrees; one limit flag per joint.
    assert!(header.contains(&"q1_m") && header.contains(&"q8_deg") && header.contains(&"limit8") && !header.contains(&"q9_deg"));
    let rows = csv.lines().count() - 1;
    assert_eq!(rows, 750);
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("rail.json")).unwrap()).unwrap();
    assert!(json["max_pos_error_after_1s_mm"].as_f64().unwrap() < 0.01, "{json}");
    assert_eq!(json["start_deg"].as_array().unwrap().len(), 8);
    assert!(d.join("rail_joints.png").exists());
    // The reach bound of the run, and the run judged against it.
    let r = tmp("rail8r");
    let rail_csv = d.join("rail.csv");
    let o = regler(&[
        "reach",
        "--model",
        model,
        "--trajectory",
        "eq12",
        "--duration",
        "3",
        "--compare",
        rail_csv.to_str().unwrap(),
        "--out",
        r.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("8 axes") && out.contains("bound after 1 s: position 0.0 mm"), "{out}");
    assert!(out.contains("the bound is 0: the path is reachable") && !out.contains("× the bound"), "{out}");
    // The 3-D page: with the run's model; without it, the message says what is wrong.
    let o = regler(&["view", rail_csv.to_str().unwrap(), "--model", model]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(d.join("rail_view.html")).unwrap();
    assert!(html.contains("\"n_joints\":8") && html.contains("\"joint_names\":[\"rail\",\"A1\""), "8-axis page");
    let o = regler(&["view", rail_csv.to_str().unwrap(), "--out", tmp("rail8v").join("v.html").to_str().unwrap()]);
    assert!(
        !o.status.success() && stderr(&o).contains("the run has 8 joints, the model 6") && stderr(&o).contains("--model"),
        "{}",
        stderr(&o)
    );
    // The paper set on the rail model: every run, its 3-D page with eight axes, the index.
    let p = tmp("rail8p");
    let o = regler(&["paper", "--model", model, "--duration", "2", "--out", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let index = std::fs::read_to_string(p.join("index.md")).unwrap();
    assert!(index.contains("on a rail") && index.contains("eq10_none_paper_solver"), "{index}");
    assert!(std::fs::read_to_string(p.join("eq12_omega_prime_view.html")).unwrap().contains("\"n_joints\":8"));
    // The reachable sideways amplitude at 0.1 Hz: the rail takes the 8-axis model beyond the
    // 6-axis one, up to the cabin envelope's 1 m/s (1 m/s / (2π · 0.1 Hz) = 1.59 m).
    let amplitude_y = |extra: &[&str], name: &str| -> f64 {
        let out = tmp(name);
        let mut args = vec!["amplitude", "--axes", "y", "--fixed-gains", "--max-position-m", "3", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = regler(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let csv = std::fs::read_to_string(out.join("amplitude.csv")).unwrap();
        let row = csv.lines().find(|l| l.starts_with("y,none,")).expect("y row");
        row.split(',').nth(3).unwrap().parse().unwrap()
    };
    let (six, eight) = (amplitude_y(&[], "amp6"), amplitude_y(&["--model", model], "amp8"));
    assert!(eight > six + 0.3, "8 axes {eight} m, 6 axes {six} m");
    assert!(eight < 1.0 / (2.0 * std::f64::consts::PI * 0.1) + 0.02, "8 axes {eight} m: beyond the envelope's speed");
    // A sweep of k1 on the rail model: one row per cell, no limit contact.
    let s = tmp("rail8sweep");
    let o = regler(&["sweep", "--model", model, "--grid", "k1=1000,20000", "--duration", "3", "--out", s.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sweep = std::fs::read_to_string(s.join("sweep.csv")).unwrap();
    assert_eq!(sweep.lines().count(), 3, "{sweep}");
    assert!(sweep.lines().skip(1).all(|l| l.ends_with(",0")), "{sweep}");
    // A command that runs six joints only says so.
    let o = regler(&["startpose", "--model", model, "--out", tmp("rail8s").to_str().unwrap()]);
    assert!(
        !o.status.success()
            && stderr(&o).contains("the model has 8 joints; this command runs 6-joint arms so far (`simulate`, `reach`, `view`, `paper`, `amplitude` and `sweep` run 7 and 8)"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn serve_says_when_its_task_leaves_the_streamed_heading_free() {
    let run = |extra: &[&str]| {
        let port = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port().to_string();
        let pose_port = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port().to_string();
        let mut args = vec!["serve", "--bind", "127.0.0.1", "--port", &port, "--pose-port", &pose_port, "--idle-exit", "0.3"];
        args.extend_from_slice(extra);
        let o = regler(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let note = "leaves the heading (h) of the streamed poses to the null space";
    assert!(run(&[]).contains(note));
    assert!(!run(&["--task", "6d"]).contains(note));
    assert!(!run(&["--playback", "eq12"]).contains(note), "a playback streams nothing");
}

#[test]
fn a_min_omega_printed_as_zero_says_which_factor_made_it_small() {
    // Eq. 10 without an objective runs A5 close to its range end: ω = P·√det(J·Jᵀ) prints as
    // 0.0000, and a second line gives its value, time and factors, which multiply to it, the
    // run's JSON agreeing.
    let d = tmp("min_omega");
    let o = regler(&[
        "simulate",
        "--trajectory",
        "eq10",
        "--objective",
        "none",
        "--duration",
        "4",
        "--out",
        d.to_str().unwrap(),
        "--name",
        "none",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out.lines().find(|l| l.trim_start().starts_with("min ω ")).unwrap_or_else(|| panic!("{out}"));
    let num = |after: &str| -> f64 {
        line.split(after).nth(1).unwrap().split_whitespace().next().unwrap().trim_end_matches(',').parse().unwrap()
    };
    let (omega, p, sqrt_det) = (num("min ω "), num("= P "), num("√det(J·Jᵀ) "));
    assert!((omega - p * sqrt_det).abs() <= 0.06 * omega, "{line}");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("none.json")).unwrap()).unwrap();
    let min_omega = json["summary"]["min_omega"].as_f64().unwrap();
    assert!(min_omega < 5e-5 && (omega - min_omega).abs() <= 0.05 * min_omega, "{line} vs {min_omega}");
    let degrees: f64 = line.split(" A5 ").nth(1).unwrap_or_else(|| panic!("{line}")).split('°').next().unwrap().parse().unwrap();
    assert!(degrees > 0.0 && degrees < 5.0, "{line}");
}
