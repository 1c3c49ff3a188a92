//! A first pass over a URDF's XML (quick-xml), before `urdf-rs` reads it: where each link and
//! joint is (its line), and what urdfdom and Pinocchio refuse but `urdf-rs` lets through or
//! reports without a place: no `<robot>`, duplicate names, undeclared or self-referencing
//! links, a link with two parents, several roots, an unknown joint type, vectors of the wrong
//! length, numbers that are not numbers.

use crate::model::ModelError;
use quick_xml::events::{BytesStart, Event};
use quick_xml::XmlVersion;

/// A `<joint>` as written.
#[derive(Debug, Clone, Default)]
pub(crate) struct ScannedJoint {
    pub name: String,
    /// 1-based line of its `<joint` tag.
    pub line: usize,
    pub parent: Option<String>,
    pub child: Option<String>,
    /// The joint it mimics, and the line of `<mimic`.
    pub mimic: Option<(String, usize)>,
    /// Which `<limit>` attributes are given.
    pub has_lower: bool,
    pub has_upper: bool,
    pub has_acceleration: bool,
}

/// What the scan found.
#[derive(Debug, Default)]
pub(crate) struct Scan {
    pub joints: Vec<ScannedJoint>,
    /// (name, line) of each top-level `<link>`.
    pub links: Vec<(String, usize)>,
    /// `<robot version=…>` (URDF 1.2 brings the limits' acceleration).
    pub version: Option<String>,
    /// Byte ranges of the elements regler does not read (a link's `<visual>`, `<collision>`
    /// and `<inertial>`; top-level `<material>`, `<gazebo>`, `<transmission>`), which urdfdom
    /// reads leniently (a `<texture/>` without a file) and `urdf-rs` may refuse.
    pub unread: Vec<(usize, usize)>,
}

impl Scan {
    /// `urdf` with the [`Scan::unread`] elements blanked (spaces; line breaks kept, so lines
    /// stay where they are), for `urdf-rs`.
    pub fn kinematics_only(&self, urdf: &str) -> String {
        let mut bytes = urdf.as_bytes().to_vec();
        for &(a, b) in &self.unread {
            for c in &mut bytes[a..b.min(urdf.len())] {
                if *c != b'\n' {
                    *c = b' ';
                }
            }
        }
        // Whole elements of ASCII markup replaced byte by byte: still UTF-8.
        String::from_utf8(bytes).expect("blanking keeps UTF-8")
    }

    /// The joint named `name`.
    pub fn joint(&self, name: &str) -> Option<&ScannedJoint> {
        self.joints.iter().find(|j| j.name == name)
    }
}

const JOINT_TYPES: [&str; 6] = ["revolute", "continuous", "prismatic", "fixed", "floating", "planar"];

fn line_at(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// The attributes of a tag as (name, value).
fn attributes(e: &BytesStart<'_>) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    for a in e.attributes() {
        let a = a.map_err(|e| e.to_string())?;
        let v = a.normalized_value(XmlVersion::Implicit1_0).map_err(|e| e.to_string())?;
        out.push((a.key.into_inner().to_string(), v.into_owned()));
    }
    Ok(out)
}

fn get<'a>(attrs: &'a [(String, String)], key: &str) -> Option<&'a str> {
    attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
}

/// Scan `urdf` (`file` names it in errors).
pub(crate) fn scan(urdf: &str, file: &str) -> Result<Scan, ModelError> {
    let invalid = |line: usize, field: String, message: String| ModelError::Invalid { file: file.to_string(), line, field, message };
    let mut r = quick_xml::Reader::from_str(urdf);
    let mut scan = Scan::default();
    // Element names from the root down to the current one.
    let mut path: Vec<String> = Vec::new();
    let mut seen_robot = false;
    // An unread element open: its depth in `path` and where it starts.
    let mut unread: Option<(usize, usize)> = None;
    loop {
        let before = r.buffer_position() as usize;
        let ev = r.read_event().map_err(|e| {
            let at = r.error_position() as usize;
            invalid(line_at(urdf, at), "xml".into(), format!("not well-formed XML: {e}"))
        })?;
        // The element's own `<`, past the whitespace before it.
        let at = before + urdf[before.min(urdf.len())..].find('<').unwrap_or(0);
        let line = line_at(urdf, at);
        let (e, empty) = match &ev {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(_) => {
                path.pop();
                if let Some((_, start)) = unread.filter(|(d, _)| *d == path.len()) {
                    scan.unread.push((start, r.buffer_position() as usize));
                    unread = None;
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let tag = e.name().into_inner().to_string();
        if unread.is_some() {
            if !empty {
                path.push(tag);
            }
            continue;
        }
        let not_read = match (path.len(), tag.as_str()) {
            (2, "visual" | "collision" | "inertial") => path.last().is_some_and(|p| p == "link"),
            (1, "material" | "gazebo" | "transmission") => true,
            _ => false,
        };
        if not_read {
            if empty {
                scan.unread.push((at, r.buffer_position() as usize));
            } else {
                unread = Some((path.len(), at));
                path.push(tag);
            }
            continue;
        }
        let attrs = attributes(e).map_err(|m| invalid(line, tag.clone(), m))?;
        let name_of = |what: &str| match get(&attrs, "name") {
            Some(n) if !n.is_empty() => Ok(n.to_string()),
            _ => Err(invalid(line, what.to_string(), format!("a <{what}> needs a name"))),
        };
        let parent = path.last().map(String::as_str);
        match (path.len(), tag.as_str()) {
            (0, "robot") => {
                seen_robot = true;
                scan.version = get(&attrs, "version").map(str::to_string);
            }
            (0, other) => return Err(invalid(line, other.to_string(), format!("the root element is <{other}>, not <robot>: not a URDF"))),
            (1, "link") => {
                let name = name_of("link")?;
                if let Some((_, first)) = scan.links.iter().find(|(n, _)| *n == name) {
                    return Err(invalid(line, format!("link `{name}`"), format!("a second link of this name (the first on line {first})")));
                }
                scan.links.push((name, line));
            }
            (1, "joint") => {
                let name = name_of("joint")?;
                if let Some(first) = scan.joint(&name) {
                    return Err(invalid(
                        line,
                        format!("joint `{name}`"),
                        format!("a second joint of this name (the first on line {})", first.line),
                    ));
                }
                match get(&attrs, "type") {
                    Some(t) if JOINT_TYPES.contains(&t) => {}
                    Some(t) => {
                        return Err(invalid(
                            line,
                            format!("joint `{name}`: type"),
                            format!("`{t}` is not a URDF joint type ({})", JOINT_TYPES.join(", ")),
                        ))
                    }
                    None => return Err(invalid(line, format!("joint `{name}`: type"), "missing".into())),
                }
                scan.joints.push(ScannedJoint { name, line, ..ScannedJoint::default() });
            }
            (2, sub) if parent == Some("joint") => {
                let j = scan.joints.last_mut().expect("a joint is open");
                let field = |f: &str| format!("joint `{}`: {f}", j.name);
                let numbers = |key: &str, n: usize| -> Result<(), ModelError> {
                    let Some(v) = get(&attrs, key) else { return Ok(()) };
                    let parts: Vec<&str> = v.split_whitespace().collect();
                    if parts.len() != n || parts.iter().any(|p| p.parse::<f64>().is_err()) {
                        return Err(invalid(line, field(&format!("{sub} {key}")), format!("expected {n} numbers, got `{v}`")));
                    }
                    Ok(())
                };
                match sub {
                    "parent" | "child" => {
                        let Some(link) = get(&attrs, "link") else {
                            return Err(invalid(line, field(sub), format!("<{sub}> needs a link")));
                        };
                        let slot = if sub == "parent" { &mut j.parent } else { &mut j.child };
                        *slot = Some(link.to_string());
                    }
                    "origin" => {
                        numbers("xyz", 3)?;
                        numbers("rpy", 3)?;
                    }
                    "axis" => numbers("xyz", 3)?,
                    "limit" => {
                        for k in ["lower", "upper", "effort", "velocity", "acceleration", "deceleration", "jerk"] {
                            numbers(k, 1)?;
                        }
                        for k in ["effort", "velocity", "acceleration", "deceleration", "jerk"] {
                            if let Some(v) = get(&attrs, k).and_then(|v| v.trim().parse::<f64>().ok()).filter(|v| *v < 0.0) {
                                return Err(invalid(line, field(&format!("limit {k}")), format!("must not be negative, got {v}")));
                            }
                        }
                        j.has_lower = get(&attrs, "lower").is_some();
                        j.has_upper = get(&attrs, "upper").is_some();
                        j.has_acceleration = get(&attrs, "acceleration").is_some();
                    }
                    "mimic" => {
                        let Some(of) = get(&attrs, "joint") else {
                            return Err(invalid(line, field("mimic"), "<mimic> needs a joint".into()));
                        };
                        j.mimic = Some((of.to_string(), line));
                    }
                    _ => {}
                }
            }
            _ => {}
        }
        if !empty {
            path.push(tag);
        }
    }
    if !seen_robot {
        return Err(invalid(0, "robot".into(), "no <robot> element: not a URDF".into()));
    }
    // The tree: each joint between two declared, different links; each link one parent; one root.
    for j in &scan.joints {
        let field = |f: &str| format!("joint `{}`: {f}", j.name);
        let (Some(p), Some(c)) = (&j.parent, &j.child) else {
            let missing = if j.parent.is_none() { "parent" } else { "child" };
            return Err(invalid(j.line, field(missing), format!("a joint needs a <{missing} link=…>")));
        };
        for (what, l) in [("parent", p), ("child", c)] {
            if !scan.links.iter().any(|(n, _)| n == l) {
                return Err(invalid(j.line, field(what), format!("link `{l}` is not declared (no <link name=\"{l}\">)")));
            }
        }
        if p == c {
            return Err(invalid(j.line, field("child"), format!("joins link `{p}` to itself")));
        }
        if let Some(first) = scan.joints.iter().find(|o| o.child.as_deref() == Some(c.as_str()) && o.line < j.line) {
            return Err(invalid(
                j.line,
                field("child"),
                format!(
                    "link `{c}` already has a parent, through joint `{}` (line {}): a second parent closes a loop",
                    first.name, first.line
                ),
            ));
        }
    }
    let roots: Vec<&(String, usize)> =
        scan.links.iter().filter(|(n, _)| !scan.joints.iter().any(|j| j.child.as_deref() == Some(n.as_str()))).collect();
    if roots.len() > 1 {
        let list: Vec<String> = roots.iter().map(|(n, l)| format!("`{n}` (line {l})")).collect();
        return Err(invalid(
            roots[1].1,
            format!("link `{}`", roots[1].0),
            format!("{} links have no parent joint: {}; a URDF is one tree with one root", roots.len(), list.join(", ")),
        ));
    }
    if roots.is_empty() && !scan.links.is_empty() {
        return Err(invalid(0, "joint".into(), "every link has a parent joint: the joints form a loop".into()));
    }
    Ok(scan)
}
