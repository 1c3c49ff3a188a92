//! URDF models: the shipped KR 500 URDF equals the TOML model, rotated link frames match an
//! independent chain product and the Jacobian matches finite differences, and bad files get
//! messages that name the file, the joint and the field.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};
use regler::kinematics::{forward, geometric_jacobian, Joints};
use regler::model::ModelError;
use regler::rng::XorShift;
use regler::Model;
use std::path::Path;

fn models_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn random_q(rng: &mut XorShift, m: &Model) -> Joints {
    Joints::from_fn(|i, _| {
        let (lo, hi) = m.joints[i].range.unwrap_or((-3.0, 3.0));
        lo + (hi - lo) * rng.next_f64()
    })
}

#[test]
fn the_kr500_urdf_is_the_toml_model() {
    let toml = Model::kr500();
    let urdf = Model::from_file(&models_dir().join("kr500.urdf")).unwrap();
    for (a, b) in toml.joints.iter().zip(&urdf.joints) {
        assert_eq!(a.name, b.name);
        assert!((a.axis - b.axis).norm() < 1e-15 && (a.origin - b.origin).norm() < 1e-15, "{}", a.name);
        assert_eq!(b.rotation, UnitQuaternion::identity());
        let (ra, rb) = (a.range.unwrap(), b.range.unwrap());
        assert!((ra.0 - rb.0).abs() < 1e-12 && (ra.1 - rb.1).abs() < 1e-12, "{}", a.name);
        assert!((a.centre - b.centre).abs() < 1e-12, "{}", a.name);
        assert!((a.max_velocity - b.max_velocity).abs() < 1e-12 && (a.max_acceleration - b.max_acceleration).abs() < 1e-12);
        assert_eq!(a.in_objectives, b.in_objectives);
        assert_eq!(a.barrier.is_some(), b.barrier.is_some());
    }
    assert_eq!(toml.cabin, urdf.cabin);
    let mut rng = XorShift::new(3);
    for _ in 0..1000 {
        let q = random_q(&mut rng, &toml);
        let (fa, fb) = (forward(&toml, &q), forward(&urdf, &q));
        assert!((fa.tool_pos - fb.tool_pos).norm() < 1e-12);
        assert!((fa.tool_rot - fb.tool_rot).norm() < 1e-12);
    }
}

/// A random URDF: its text, per movable joint (origin, axis), the flange and the tool frame.
type RandomArm = (String, Vec<(Isometry3<f64>, Vector3<f64>)>, Isometry3<f64>, Isometry3<f64>);

/// A random 6R URDF with rotated frames (rpy on every joint), a fixed joint in the middle and
/// a fixed flange joint.
fn random_urdf(rng: &mut XorShift) -> RandomArm {
    let mut r = || 2.0 * rng.next_f64() - 1.0;
    let mut s = String::from("<robot name=\"random\">\n<link name=\"l0\"/>\n");
    let mut joints = Vec::new();
    let mut parent = "l0".to_string();
    let mut mid = Isometry3::identity();
    for i in 1..=7 {
        let xyz = [r() * 0.8, r() * 0.8, r() * 0.8];
        let rpy = [r() * 3.0, r() * 1.5, r() * 3.0];
        let pose =
            Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]));
        let child = format!("l{i}");
        s.push_str(&format!("<link name=\"{child}\"/>\n"));
        if i == 4 {
            // A fixed joint between A3 and A4.
            s.push_str(&format!(
                "<joint name=\"fixed_mid\" type=\"fixed\"><origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/><parent link=\"{parent}\"/><child link=\"{child}\"/></joint>\n",
                xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2]
            ));
            mid = pose;
        } else {
            let axis = Vector3::new(r(), r(), r()).normalize();
            let kind = if i == 7 { "continuous" } else { "revolute" };
            s.push_str(&format!(
                "<joint name=\"j{i}\" type=\"{kind}\"><origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/><parent link=\"{parent}\"/><child link=\"{child}\"/>\
<axis xyz=\"{} {} {}\"/><limit lower=\"-3\" upper=\"3\" effort=\"0\" velocity=\"1.5\"/></joint>\n",
                xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2], axis.x, axis.y, axis.z
            ));
            // The fixed joint's transform belongs in front of the next movable joint.
            let pose = if i == 5 { mid * pose } else { pose };
            joints.push((pose, axis));
        }
        parent = child;
    }
    let fl = Isometry3::from_parts(Translation3::new(0.1, -0.2, 0.3), UnitQuaternion::from_euler_angles(0.4, -0.5, 0.6));
    s.push_str("<link name=\"flange\"/>\n<joint name=\"to_flange\" type=\"fixed\"><origin xyz=\"0.1 -0.2 0.3\" rpy=\"0.4 -0.5 0.6\"/><parent link=\"l7\"/><child link=\"flange\"/></joint>\n</robot>\n");
    let tool = Isometry3::from_parts(Translation3::new(0.0, 0.05, 0.9), UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3));
    (s, joints, fl, tool)
}

const SIDE: &str = "flange_link = \"flange\"\n\
[[joint]]\nname = \"j1\"\nmax_acceleration_deg_s2 = 100\n[[joint]]\nname = \"j2\"\nmax_acceleration_deg_s2 = 100\n\
[[joint]]\nname = \"j3\"\nmax_acceleration_deg_s2 = 100\n[[joint]]\nname = \"j5\"\nmax_acceleration_deg_s2 = 100\n\
[[joint]]\nname = \"j6\"\nmax_acceleration_deg_s2 = 100\n[[joint]]\nname = \"j7\"\nmax_acceleration_deg_s2 = 100\n\
[tool]\norigin = [0, 0.05, 0.9]\nrpy_deg = [5.729577951308232, 11.459155902616464, 17.188733853924695]\n";

#[test]
fn rotated_frames_match_an_independent_chain_product_and_finite_differences() {
    let mut rng = XorShift::new(11);
    for _ in 0..20 {
        let (text, joints, flange, tool) = random_urdf(&mut rng);
        let m = regler::urdf::from_urdf_str(&text, "random.urdf", SIDE, "random.regler.toml").unwrap();
        assert!(m.joints[5].range.is_none(), "continuous joint: no range");
        for _ in 0..50 {
            let q = Joints::from_fn(|_, _| 3.0 * (2.0 * rng.next_f64() - 1.0));
            // Reference: T = Π origin_i · Rot(axis_i, q_i) · flange · tool.
            let mut t = Isometry3::identity();
            for (i, (origin, axis)) in joints.iter().enumerate() {
                t = t * origin * UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(*axis), q[i]);
            }
            let t = t * flange * tool;
            let f = forward(&m, &q);
            assert!((f.tool_pos - t.translation.vector).norm() < 1e-12, "{} vs {}", f.tool_pos, t.translation.vector);
            assert!((f.tool_rot - t.rotation.to_rotation_matrix().into_inner()).norm() < 1e-12);
            // Geometric Jacobian against central differences of the tool position and rotation.
            let j = geometric_jacobian(&f);
            let h = 1e-6;
            for c in 0..6 {
                let mut dq = Joints::zeros();
                dq[c] = h;
                let (fp, fm) = (forward(&m, &(q + dq)), forward(&m, &(q - dq)));
                let dp = (fp.tool_pos - fm.tool_pos) / (2.0 * h);
                let dr = fp.tool_rot * fm.tool_rot.transpose();
                let w = Vector3::new(dr[(2, 1)] - dr[(1, 2)], dr[(0, 2)] - dr[(2, 0)], dr[(1, 0)] - dr[(0, 1)]) / (4.0 * h);
                let col: Vector6<f64> = j.column(c).into_owned();
                assert!((col.fixed_rows::<3>(0) - dp).norm() < 1e-6, "J_v column {c}");
                assert!((col.fixed_rows::<3>(3) - w).norm() < 1e-6, "J_w column {c}");
            }
        }
    }
}

fn err(urdf: &str, side: &str) -> String {
    match regler::urdf::from_urdf_str(urdf, "arm.urdf", side, "arm.regler.toml") {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_urdf_and_side_files_name_the_file_the_joint_and_the_field() {
    let good = std::fs::read_to_string(models_dir().join("kr500.urdf")).unwrap();
    let side = std::fs::read_to_string(models_dir().join("kr500.regler.toml")).unwrap();
    assert!(regler::urdf::from_urdf_str(&good, "kr500.urdf", &side, "kr500.regler.toml").is_ok());
    // A prismatic joint's limits are in m: the side file's degrees do not apply, and the
    // message says which field it needs.
    let e = err(&good.replacen("name=\"A2\" type=\"revolute\"", "name=\"A2\" type=\"prismatic\"", 1), &side);
    assert!(
        e.starts_with(&format!("arm.regler.toml:{}:", line(&side, "name = \"A2\"") + 1))
            && e.contains("joint.A2.max_acceleration_deg_s2")
            && e.contains("use max_acceleration_m_s2"),
        "{e}"
    );
    // An unsupported joint type names the file, line and joint.
    let e = err(&good.replacen("name=\"A2\" type=\"revolute\"", "name=\"A2\" type=\"planar\"", 1), &side);
    assert!(e.starts_with("arm.urdf:") && e.contains("joint `A2`") && e.contains("Planar"), "{e}");
    assert!(e.contains(&format!(":{}:", good.lines().position(|l| l.contains("name=\"A2\"")).unwrap() + 1)), "line number: {e}");
    // A zero velocity.
    let e = err(&good.replacen("velocity=\"0.8726646259971648\"", "velocity=\"0\"", 1), &side);
    assert!(e.contains("joint `A2`: limit velocity") && e.contains("must be positive"), "{e}");
    // No acceleration for A5.
    let no_acc = side.replacen("name = \"A5\"\nmax_acceleration_deg_s2 = 150", "name = \"A5\"", 1);
    assert_ne!(no_acc, side);
    let e = err(&good, &no_acc);
    assert!(e.starts_with("arm.regler.toml") && e.contains("`A5` (line 43 of arm.urdf) has no acceleration limit"), "{e}");
    // A step weight that is not positive.
    let e = err(&good, &side.replacen("name = \"A2\"\n", "name = \"A2\"\nstep_weight = -0.5\n", 1));
    assert!(e.starts_with("arm.regler.toml") && e.contains("A2") && e.contains("step_weight") && e.contains("positive"), "{e}");
    // An unknown flange link, a side entry for no joint, a broken file, a bad cabin value.
    assert!(err(&good, &side.replace("flange_link = \"flange\"", "flange_link = \"hand\"")).contains("no link `hand`"));
    assert!(
        err(&good, &format!("{side}\n[[joint]]\nname = \"A7\"\nmax_acceleration_deg_s2 = 1\n")).contains("`A7` is no joint of the URDF")
    );
    let e = err(&good[..good.len() / 2], &side);
    assert!(e.starts_with("arm.urdf:"), "{e}");
    let e = err(&good, &side.replace("max_roll_deg = 40", "max_roll_deg = -4"));
    assert!(e.starts_with("arm.regler.toml:") && e.contains("cabin.max_roll_deg") && e.contains("must be positive"), "{e}");
    // Five movable joints.
    let five = good.replacen("name=\"A6\" type=\"revolute\"", "name=\"A6\" type=\"fixed\"", 1);
    let e = err(&five, &side.replace("[[joint]]\nname = \"A6\"\nmax_acceleration_deg_s2 = 200\nin_objectives = false", ""));
    assert!(e.contains("5 movable joints"), "{e}");
    // The side file is missing.
    let dir = std::env::temp_dir().join(format!("regler-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("lonely.urdf"), &good).unwrap();
    let e = Model::from_file(&dir.join("lonely.urdf")).unwrap_err();
    assert!(matches!(e, ModelError::Io { .. }) && e.to_string().contains("lonely.regler.toml (the side file of"), "{e}");
}

/// 1-based line of the first line of `text` containing `needle`.
fn line(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap_or_else(|| panic!("no `{needle}`")) + 1
}

#[test]
fn broken_urdfs_are_refused_with_their_line_and_name() {
    let good = std::fs::read_to_string(models_dir().join("kr500.urdf")).unwrap();
    let side = std::fs::read_to_string(models_dir().join("kr500.regler.toml")).unwrap();
    let a3 = line(&good, "<joint name=\"A3\"");
    let a4 = line(&good, "<joint name=\"A4\"");
    let after_a6 = "    <child link=\"link_6\"/>";
    let extra_joint = |xml: &str| good.replacen("  <joint name=\"A1\"", &format!("{xml}\n  <joint name=\"A1\""), 1);
    // (broken file, expected "file:line:" prefix, words the message must contain)
    let cases: Vec<(String, usize, Vec<&str>)> = vec![
        // A mimic joint on the chain: refused by name (the line of <mimic>).
        (good.replacen("<child link=\"link_3\"/>", "<child link=\"link_3\"/>\n    <mimic joint=\"A2\"/>", 1), a3 + 4, vec!["joint `A3`: mimic", "mimics joint `A2`"]),
        // An undeclared link.
        (good.replacen("<child link=\"link_3\"/>", "<child link=\"link_99\"/>", 1), a3, vec!["joint `A3`: child", "link `link_99` is not declared"]),
        // A second parent for link_3, closing a loop (the new joint comes after A3).
        (
            good.replacen(after_a6, &format!("{after_a6}\n  </joint>\n  <joint name=\"loop\" type=\"fixed\">\n    <parent link=\"link_5\"/>\n    <child link=\"link_3\"/>"), 1),
            line(&good, after_a6) + 2,
            vec!["joint `loop`: child", "link `link_3` already has a parent, through joint `A3`"],
        ),
        // A joint from a link to itself.
        (extra_joint("  <joint name=\"self\" type=\"fixed\"><parent link=\"link_5\"/><child link=\"link_5\"/></joint>"), line(&good, "<joint name=\"A1\""), vec!["joint `self`", "joins link `link_5` to itself"]),
        // Duplicate joint names.
        (good.replacen("<joint name=\"A4\"", "<joint name=\"A3\"", 1), a4, vec!["joint `A3`", &*Box::leak(format!("a second joint of this name (the first on line {a3})").into_boxed_str())]),
        // Two roots.
        (good.replacen("<link name=\"link_1\"/>", "<link name=\"link_1\"/>\n  <link name=\"floating\"/>", 1), line(&good, "<link name=\"link_1\"/>") + 1, vec!["2 links have no parent joint", "`base_link`", "`floating`"]),
        // Duplicate link names.
        (good.replacen("<link name=\"link_2\"/>", "<link name=\"link_2\"/>\n  <link name=\"link_2\"/>", 1), line(&good, "<link name=\"link_2\"/>") + 1, vec!["link `link_2`", "a second link of this name"]),
        // Not a URDF joint type, a vector of two numbers, no <robot>.
        (good.replacen("name=\"A3\" type=\"revolute\"", "name=\"A3\" type=\"hinge\"", 1), a3, vec!["joint `A3`: type", "`hinge` is not a URDF joint type"]),
        (good.replacen("<origin xyz=\"1.3 0 0\"", "<origin xyz=\"1.3 0\"", 1), a3 + 1, vec!["joint `A3`: origin xyz", "expected 3 numbers, got `1.3 0`"]),
        ("<?xml version=\"1.0\"?>\n<model name=\"x\"/>".to_string(), 2, vec!["the root element is <model>, not <robot>"]),
    ];
    for (urdf, at, words) in cases {
        let e = err(&urdf, &side);
        assert!(e.starts_with(&format!("arm.urdf:{at}:")), "line {at}: {e}");
        for w in words {
            assert!(e.contains(w), "`{w}` missing: {e}");
        }
    }
    // A comment mentioning A3 before the joint does not move the line.
    let commented = good.replacen("<robot ", "<!-- name=\"A3\" is the elbow -->\n<robot ", 1);
    let e = err(
        &commented.replacen(
            "velocity=\"0.8726646259971648\"/>\n  </joint>\n  <joint name=\"A4\"",
            "velocity=\"0\"/>\n  </joint>\n  <joint name=\"A4\"",
            1,
        ),
        &side,
    );
    assert!(e.starts_with(&format!("arm.urdf:{}:", a3 + 1)) && e.contains("joint `A3`: limit velocity"), "{e}");
}

#[test]
fn side_file_errors_cite_their_own_entry_and_refuse_fields_of_the_wrong_kind() {
    let good = std::fs::read_to_string(models_dir().join("kr500.urdf")).unwrap();
    let side = std::fs::read_to_string(models_dir().join("kr500.regler.toml")).unwrap();
    let entry = |name: &str| line(&side, &format!("name = \"{name}\""));
    // A revolute joint's range in metres: refused, not ignored (the URDF's wider limits stayed).
    let e = err(&good, &side.replacen("name = \"A3\"\n", "name = \"A3\"\nrange_m = [0, 1]\n", 1));
    assert!(
        e.starts_with(&format!("arm.regler.toml:{}:", entry("A3") + 1)) && e.contains("joint.A3.range_m") && e.contains("use range_deg"),
        "{e}"
    );
    let e = err(&good, &side.replacen("name = \"A5\"\n", "name = \"A5\"\nmax_velocity_m_s = 0.5\n", 1));
    assert!(e.contains("joint.A5.max_velocity_m_s") && e.contains("use max_velocity_deg_s"), "{e}");
    // A5's missing acceleration cites A5's entry, not A1's acceleration line.
    let e = err(&good, &side.replacen("name = \"A5\"\nmax_acceleration_deg_s2 = 150", "name = \"A5\"", 1));
    assert!(e.starts_with(&format!("arm.regler.toml:{}:", entry("A5") - 1)) && e.contains("URDF 1.2's <limit acceleration=…>"), "{e}");
    // A negative one is not "no limit": it says what it got, on its own line.
    let e = err(&good, &side.replacen("name = \"A5\"\nmax_acceleration_deg_s2 = 150", "name = \"A5\"\nmax_acceleration_deg_s2 = -150", 1));
    assert!(
        e.starts_with(&format!("arm.regler.toml:{}:", entry("A5") + 1)) && e.contains("must be a positive number (deg/s²), got -150"),
        "{e}"
    );
    // And in the URDF: the joint's line; before URDF 1.2 the attribute is not read, and the
    // message says so.
    let a2 = line(&good, "<joint name=\"A2\"");
    let no_side_acc = side.replacen("name = \"A2\"\nmax_acceleration_deg_s2 = 100", "name = \"A2\"", 1);
    let pre12 = good.replacen("velocity=\"0.8726646259971648\"/>", "velocity=\"0.8726646259971648\" acceleration=\"2\"/>", 1);
    let e = err(&pre12, &no_side_acc);
    assert!(e.starts_with(&format!("arm.urdf:{a2}:")) && e.contains("limit acceleration") && e.contains("version=\"1.2\""), "{e}");
    let v12 = pre12.replacen("<robot name=", "<robot version=\"1.2\" name=", 1).replacen("acceleration=\"2\"", "acceleration=\"-1\"", 1);
    let e = err(&v12, &no_side_acc);
    let at = line(&v12, "acceleration=\"-1\"");
    assert!(e.starts_with(&format!("arm.urdf:{at}:")) && e.contains("joint `A2`: limit acceleration") && e.contains("got -1"), "{e}");
    let ok = v12.replacen("acceleration=\"-1\"", "acceleration=\"2\"", 1);
    let m = regler::urdf::from_urdf_str(&ok, "arm.urdf", &no_side_acc, "arm.regler.toml").unwrap();
    assert_eq!(m.joints[1].max_acceleration, 2.0);
    // A second entry for the same joint.
    let e = err(&good, &format!("{side}\n[[joint]]\nname = \"A2\"\nmax_acceleration_deg_s2 = 1\n"));
    assert!(e.contains(&format!("a second [[joint]] entry for `A2` (the first on line {})", entry("A2") - 1)), "{e}");
}

#[test]
fn a_revolute_joint_without_lower_and_upper_is_unlimited() {
    let good = std::fs::read_to_string(models_dir().join("kr500.urdf")).unwrap();
    let side = std::fs::read_to_string(models_dir().join("kr500.regler.toml")).unwrap();
    let a4 = "<limit lower=\"-6.1086523819801535\" upper=\"6.1086523819801535\" effort=\"0\"";
    assert!(good.contains(a4));
    let m = regler::urdf::from_urdf_str(&good.replacen(a4, "<limit effort=\"0\"", 1), "arm.urdf", &side, "arm.regler.toml").unwrap();
    assert_eq!(m.joints[3].range, None);
    assert!(m.joints[2].range.is_some());
    // One bound alone: the other is 0, as URDF defines (and urdfdom reads it).
    let m = regler::urdf::from_urdf_str(&good.replacen(a4, "<limit lower=\"-1\" effort=\"0\"", 1), "arm.urdf", &side, "arm.regler.toml")
        .unwrap();
    assert_eq!(m.joints[3].range, Some((-1.0, 0.0)));
}

#[test]
fn a_rail_in_urdf_is_a_prismatic_joint_in_metres() {
    // The KR 500 with A1 replaced by a 10 m rail along y (limits in m, m/s; m/s² from the side file).
    let good = std::fs::read_to_string(models_dir().join("kr500.urdf")).unwrap();
    let side = std::fs::read_to_string(models_dir().join("kr500.regler.toml")).unwrap();
    let a1 = good.find("<joint name=\"A1\"").unwrap();
    let end = a1 + good[a1..].find("</joint>").unwrap() + "</joint>".len();
    let rail = r#"<joint name="A1" type="prismatic">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-5" upper="5" velocity="1.5" effort="1000"/>
  </joint>"#;
    let urdf = format!("{}{rail}{}", &good[..a1], &good[end..]);
    let side = side.replacen("name = \"A1\"\nmax_acceleration_deg_s2 = 100", "name = \"A1\"\nmax_acceleration_m_s2 = 1.2", 1);
    let m = regler::urdf::from_urdf_str(&urdf, "rail.urdf", &side, "rail.regler.toml").unwrap();
    let j = &m.joints[0];
    assert_eq!(j.kind, regler::model::JointKind::Prismatic);
    assert_eq!((j.range, j.max_velocity, j.max_acceleration), (Some((-5.0, 5.0)), 1.5, 1.2));
    // Moving the rail by 2 m moves the cabin by 2 m along y.
    let q = regler::kinematics::Joints::new(0.0, -1.2, 1.0, 0.1, 0.5, 0.2);
    let mut q2 = q;
    q2[0] = 2.0;
    let (a, b) = (regler::kinematics::forward(&m, &q), regler::kinematics::forward(&m, &q2));
    assert!((b.tool_pos - a.tool_pos - nalgebra::Vector3::new(0.0, 2.0, 0.0)).norm() < 1e-12);
}

#[test]
fn a_rail_in_toml_takes_metres_and_refuses_degrees() {
    let text = std::fs::read_to_string(models_dir().join("kr500.toml")).unwrap();
    let a1 = "name = \"A1\"\naxis = [0, 0, -1]\norigin = [0, 0, 0]\nrange_deg = [-133, 133]\ncentre_deg = 0\nmax_velocity_deg_s = 60\nmax_acceleration_deg_s2 = 100\n";
    assert!(text.contains(a1), "models/kr500.toml's A1 changed; update this test");
    let rail = "name = \"rail\"\nkind = \"prismatic\"\naxis = [0, 1, 0]\norigin = [0, 0, 0]\nrange_m = [-5, 5]\nmax_velocity_m_s = 1.5\nmax_acceleration_m_s2 = 1.2\n";
    let m = regler::Model::from_toml_str(&text.replacen(a1, rail, 1), "rail.toml").unwrap();
    assert_eq!(m.joints[0].kind, regler::model::JointKind::Prismatic);
    assert_eq!((m.joints[0].range, m.joints[0].max_velocity, m.joints[0].max_acceleration), (Some((-5.0, 5.0)), 1.5, 1.2));
    let degrees = rail.replace("range_m = [-5, 5]", "range_deg = [-5, 5]");
    let e = regler::Model::from_toml_str(&text.replacen(a1, &degrees, 1), "rail.toml").unwrap_err().to_string();
    assert!(e.contains("rail.toml:") && e.contains("joint[1].range_deg") && e.contains("use range_m"), "{e}");
}

#[test]
fn the_home_pose_is_model_data() {
    let kr = regler::Model::kr500();
    let want = regler::kinematics::Joints::new(0.0, -90f64.to_radians(), 90f64.to_radians(), 0.0, 0.0, 0.0);
    assert_eq!(kr.home, Some(want));
    let urdf = regler::Model::from_file(&models_dir().join("kr500.urdf")).unwrap();
    assert_eq!(urdf.home, Some(want));
    let text = std::fs::read_to_string(models_dir().join("kr500.toml")).unwrap();
    let none = regler::Model::from_toml_str(&text.replace("home_deg = [0, -90, 90, 0, 0, 0]\n", ""), "a.toml").unwrap();
    assert_eq!(none.home, None);
    let e = regler::Model::from_toml_str(&text.replace("home_deg = [0, -90, 90, 0, 0, 0]", "home_deg = [0, -90]"), "a.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("a.toml:") && e.contains("home_deg") && e.contains("expected 6"), "{e}");
}

#[test]
fn what_regler_does_not_read_is_not_parsed_and_lines_stay_true() {
    // A link's visual with a texture without a file, a top-level material and a <gazebo>
    // block: urdfdom (and Pinocchio) load such files; regler reads only the kinematics.
    let good = std::fs::read_to_string(models_dir().join("kr500.urdf")).unwrap();
    let side = std::fs::read_to_string(models_dir().join("kr500.regler.toml")).unwrap();
    let link = "<link name=\"link_3\"/>";
    assert!(good.contains(link), "the KR 500 URDF's third link");
    let decorated = good.replacen(
        link,
        "<link name=\"link_3\">\n  <visual>\n    <geometry><box size=\"1 1 1\"/></geometry>\n    <material name=\"grey\"><texture /></material>\n  </visual>\n  <inertial><mass value=\"x\"/></inertial>\n</link>\n<material name=\"blue\"><texture/></material>\n<gazebo reference=\"link_3\"><anything/></gazebo>",
        1,
    );
    let plain = regler::urdf::from_urdf_str(&good, "arm.urdf", &side, "arm.regler.toml").unwrap();
    let m = regler::urdf::from_urdf_str(&decorated, "arm.urdf", &side, "arm.regler.toml").unwrap();
    for (a, b) in plain.joints.iter().zip(&m.joints) {
        assert_eq!((a.origin, a.axis, a.range), (b.origin, b.axis, b.range), "{}", a.name);
    }
    // An error after the blanked elements still names its own line.
    let a4 = "<joint name=\"A4\"";
    let broken = decorated.replacen("<joint name=\"A4\" type=\"revolute\"", "<joint name=\"A4\" type=\"hinge\"", 1);
    let e = err(&broken, &side);
    assert!(e.contains(&format!("arm.urdf:{}:", line(&broken, a4))) && e.contains("`hinge`"), "{e}");
}
