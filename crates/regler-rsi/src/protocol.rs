//! KUKA RSI XML messages (SPEC §7): the robot's `<Rob>` packet and the PC's `<Sen>` reply.
//!
//! Robot → PC (values are attributes; Cartesian in mm and deg, axes in deg):
//! ```xml
//! <Rob TYPE="KUKA"><RIst X=".." Y=".." Z=".." A=".." B=".." C=".."/><RSol …/>
//!   <AIPos A1=".." … A6=".."/><ASPos …/><Delay D="0"/><IPOC>4208836</IPOC></Rob>
//! ```
//! PC → robot: `<Sen Type="ImFree"><AK A1=".." … A6=".."/><IPOC>4208836</IPOC></Sen>`, the
//! IPOC echoed. The root and tag names and the `Type` string are configured on the robot
//! controller, so they are [`ProtocolConfig`] here. Parsing and building allocate nothing.

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

/// Largest packet accepted (bytes); RSI packets are a few hundred bytes.
pub const MAX_PACKET: usize = 4096;

/// Frames shorter than this are the empty keep-alive frames of older RSI versions: ignored.
pub const SHORT_FRAME: usize = 16;

/// How the correction is expressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CorrectionMode {
    /// AK = set-point − set-point at RSI start (RSI object AXISCORR in absolute mode).
    Absolute,
    /// AK = set-point − previous set-point (relative, per cycle).
    Relative,
}

/// Names configured on the robot controller.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProtocolConfig {
    /// Root tag of the robot's packet.
    pub robot_root: String,
    /// Root tag of the reply.
    pub reply_root: String,
    /// `Type` attribute of the reply (SENTYPE on the robot).
    pub sen_type: String,
    /// Tag of the measured axes.
    pub measured_tag: String,
    /// Tag of the axis correction in the reply.
    pub correction_tag: String,
    /// Correction mode.
    pub mode: CorrectionMode,
    /// Tag of the stop flag added to every reply (`<Stop>0</Stop>`, 1 once the daemon tells
    /// the robot to stop); None: no flag.
    pub stop_tag: Option<String>,
    /// Further reply elements, written verbatim after the correction (e.g. digital outputs
    /// the robot-side configuration reads); checked to be well-formed XML elements.
    pub extra_reply: String,
    /// Tag of a session number in the robot's packet (`<Tag>7</Tag>`, an integer the robot
    /// program changes before each RSI start): a new value starts a new session. None: not
    /// read.
    pub session_tag: Option<String>,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        ProtocolConfig {
            robot_root: "Rob".into(),
            reply_root: "Sen".into(),
            sen_type: "ImFree".into(),
            measured_tag: "AIPos".into(),
            correction_tag: "AK".into(),
            mode: CorrectionMode::Absolute,
            stop_tag: Some("Stop".into()),
            extra_reply: String::new(),
            session_tag: None,
        }
    }
}

impl ProtocolConfig {
    /// Check the configured names and the extra reply elements: tag names must be XML names,
    /// `extra_reply` a sequence of complete elements.
    pub fn validate(&self) -> Result<(), String> {
        let name_ok = |n: &str| {
            !n.is_empty()
                && n.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                && n.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
        };
        for (what, n) in [
            ("robot root", Some(&self.robot_root)),
            ("reply root", Some(&self.reply_root)),
            ("measured tag", Some(&self.measured_tag)),
            ("correction tag", Some(&self.correction_tag)),
            ("stop tag", self.stop_tag.as_ref()),
            ("session tag", self.session_tag.as_ref()),
        ] {
            if let Some(n) = n {
                if !name_ok(n) {
                    return Err(format!("{what} {n:?} is not an XML tag name"));
                }
            }
        }
        if self.sen_type.contains(['"', '<', '>', '&']) {
            return Err(format!("SENTYPE {:?} may not contain \", <, > or &", self.sen_type));
        }
        if !self.extra_reply.trim().is_empty() {
            let wrapped = format!("<x>{}</x>", self.extra_reply);
            let mut r = Reader::from_str(&wrapped);
            let mut depth = 0i32;
            loop {
                match r.read_event() {
                    Ok(Event::Start(_)) => depth += 1,
                    Ok(Event::End(_)) => depth -= 1,
                    Ok(Event::Eof) => break,
                    Ok(_) => {}
                    Err(e) => return Err(format!("extra reply elements {:?} are not well-formed XML: {e}", self.extra_reply)),
                }
            }
            if depth != 0 {
                return Err(format!("extra reply elements {:?} are not well-formed XML", self.extra_reply));
            }
        }
        Ok(())
    }
}

/// A parsed robot packet.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RobotPacket {
    /// Interpolation cycle counter to echo.
    pub ipoc: u64,
    /// Actual Cartesian pose X, Y, Z (mm), A, B, C (deg).
    pub rist: Option<[f64; 6]>,
    /// Cartesian set-point.
    pub rsol: Option<[f64; 6]>,
    /// Actual axis angles A1..A6 (deg).
    pub aipos: Option<[f64; 6]>,
    /// Axis set-points (deg).
    pub aspos: Option<[f64; 6]>,
    /// Late packets counted by the robot.
    pub delay: Option<u64>,
    /// The configured session number, if the packet carries it.
    pub session: Option<i64>,
}

/// What a received datagram was.
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)] // boxing the packet would allocate in the cycle
pub enum Parsed {
    /// A robot packet.
    Packet(RobotPacket),
    /// A short or empty frame (older RSI versions): ignore without a reply.
    Ignored,
}

/// Why a datagram was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ParseError {
    /// Larger than [`MAX_PACKET`].
    #[error("packet of {0} bytes is larger than {MAX_PACKET}")]
    Oversized(usize),
    /// Not UTF-8.
    #[error("packet is not UTF-8")]
    NotUtf8,
    /// The XML is malformed.
    #[error("malformed XML")]
    Malformed,
    /// The packet ended before its root closed.
    #[error("truncated packet (root not closed)")]
    Truncated,
    /// Another root tag than the configured one.
    #[error("unexpected root tag")]
    WrongRoot,
    /// No `<IPOC>`.
    #[error("missing <IPOC>")]
    MissingIpoc,
    /// `<IPOC>` is not a non-negative integer.
    #[error("<IPOC> is not a non-negative integer")]
    BadIpoc,
    /// No measured axes tag.
    #[error("missing measured axes tag")]
    MissingAxes,
    /// A value is not a number.
    #[error("attribute value is not a number")]
    BadNumber,
    /// A value is NaN or infinite.
    #[error("attribute value is NaN or infinite")]
    NotFinite,
    /// A six-value tag lacks one of its attributes.
    #[error("a six-value tag lacks an attribute")]
    MissingAttribute,
    /// The root tag appears again inside the root.
    #[error("root tag nested inside itself")]
    NestedRoot,
    /// A flag's or the session number's text is not an integer.
    #[error("flag or session number is not an integer")]
    BadFlag,
}

impl ParseError {
    /// Stable index for counters.
    pub fn index(&self) -> usize {
        match self {
            ParseError::Oversized(_) => 0,
            ParseError::NotUtf8 => 1,
            ParseError::Malformed => 2,
            ParseError::Truncated => 3,
            ParseError::WrongRoot => 4,
            ParseError::MissingIpoc => 5,
            ParseError::BadIpoc => 6,
            ParseError::MissingAxes => 7,
            ParseError::BadNumber => 8,
            ParseError::NotFinite => 9,
            ParseError::MissingAttribute => 10,
            ParseError::NestedRoot => 11,
            ParseError::BadFlag => 12,
        }
    }
    /// Number of variants.
    pub const COUNT: usize = 13;
    /// Short names by [`ParseError::index`], for counters.
    pub const NAMES: [&'static str; ParseError::COUNT] = [
        "oversized",
        "not_utf8",
        "malformed",
        "truncated",
        "wrong_root",
        "missing_ipoc",
        "bad_ipoc",
        "missing_axes",
        "bad_number",
        "not_finite",
        "missing_attribute",
        "nested_root",
        "bad_flag",
    ];
}

const CART: [&str; 6] = ["X", "Y", "Z", "A", "B", "C"];
const AXES: [&str; 6] = ["A1", "A2", "A3", "A4", "A5", "A6"];

fn number(v: &str) -> Result<f64, ParseError> {
    let x: f64 = v.trim().parse().map_err(|_| ParseError::BadNumber)?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(ParseError::NotFinite)
    }
}

fn six(e: &BytesStart, names: &[&str; 6]) -> Result<[f64; 6], ParseError> {
    let mut out = [0.0; 6];
    let mut seen = 0u8;
    for a in e.attributes() {
        let a = a.map_err(|_| ParseError::Malformed)?;
        if let Some(i) = names.iter().position(|n| *n == a.key.as_ref()) {
            out[i] = number(&a.value)?;
            seen |= 1 << i;
        }
    }
    if seen == 0b11_1111 {
        Ok(out)
    } else {
        Err(ParseError::MissingAttribute)
    }
}

/// Walk one XML message: check size, UTF-8, the root tag `root` (one root only, not nested in
/// itself), that the root closes, and read `<IPOC>`; every other start or empty tag goes to
/// `on_tag`, and the text of the tag named `text_tag` to `on_text`.
fn walk<'a>(
    bytes: &'a [u8],
    root: &str,
    text_tag: Option<&str>,
    mut on_tag: impl FnMut(&str, &BytesStart<'a>) -> Result<(), ParseError>,
    mut on_text: impl FnMut(&str) -> Result<(), ParseError>,
) -> Result<Option<u64>, ParseError> {
    let text = std::str::from_utf8(bytes).map_err(|_| ParseError::NotUtf8)?;
    let mut r = Reader::from_str(text);
    r.config_mut().trim_text(true);
    let (mut depth, mut closed, mut in_ipoc, mut in_text, mut ipoc) = (0usize, false, false, false, None);
    loop {
        let ev = r.read_event().map_err(|_| ParseError::Malformed)?;
        match ev {
            Event::Start(ref e) | Event::Empty(ref e) => {
                let empty = matches!(ev, Event::Empty(_));
                let name = e.name();
                let name = name.as_ref();
                if depth == 0 {
                    if closed || name != root {
                        return Err(ParseError::WrongRoot);
                    }
                } else if name == root {
                    return Err(ParseError::NestedRoot);
                } else if name == "IPOC" {
                    in_ipoc = !empty;
                } else {
                    in_text = !empty && text_tag == Some(name);
                    on_tag(name, e)?;
                }
                if !empty {
                    depth += 1;
                } else if depth == 0 {
                    closed = true;
                }
            }
            Event::Text(t) if in_ipoc => {
                ipoc = Some(t.trim().parse::<u64>().map_err(|_| ParseError::BadIpoc)?);
            }
            Event::Text(t) if in_text => on_text(t.trim())?,
            Event::End(_) => {
                in_ipoc = false;
                in_text = false;
                depth = depth.checked_sub(1).ok_or(ParseError::Malformed)?;
                closed |= depth == 0;
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if !closed || depth != 0 {
        return Err(ParseError::Truncated);
    }
    Ok(ipoc)
}

/// Parse one datagram from the robot.
pub fn parse(bytes: &[u8], cfg: &ProtocolConfig) -> Result<Parsed, ParseError> {
    if bytes.len() > MAX_PACKET {
        return Err(ParseError::Oversized(bytes.len()));
    }
    if bytes.len() < SHORT_FRAME || bytes.iter().all(|b| b.is_ascii_whitespace() || *b == 0) {
        return Ok(Parsed::Ignored);
    }
    let mut p = RobotPacket::default();
    let mut session = None;
    let ipoc = walk(
        bytes,
        &cfg.robot_root,
        cfg.session_tag.as_deref(),
        |name, e| {
            if name == cfg.measured_tag {
                p.aipos = Some(six(e, &AXES)?);
                return Ok(());
            }
            match name {
                "RIst" => p.rist = Some(six(e, &CART)?),
                "RSol" => p.rsol = Some(six(e, &CART)?),
                "ASPos" => p.aspos = Some(six(e, &AXES)?),
                "Delay" => {
                    for a in e.attributes() {
                        let a = a.map_err(|_| ParseError::Malformed)?;
                        if a.key.as_ref() == "D" {
                            p.delay = Some(a.value.trim().parse().map_err(|_| ParseError::BadNumber)?);
                        }
                    }
                }
                _ => {} // other tags (digital I/O, tech values, messages) are ignored
            }
            Ok(())
        },
        |text| {
            session = Some(text.parse::<i64>().map_err(|_| ParseError::BadFlag)?);
            Ok(())
        },
    )?;
    p.session = session;
    p.ipoc = ipoc.ok_or(ParseError::MissingIpoc)?;
    if p.aipos.is_none() {
        return Err(ParseError::MissingAxes);
    }
    Ok(Parsed::Packet(p))
}

/// A fixed-capacity byte buffer that `write!` can fill without allocating.
pub struct ReplyBuffer {
    buf: [u8; 512],
    len: usize,
}

impl Default for ReplyBuffer {
    fn default() -> Self {
        ReplyBuffer { buf: [0; 512], len: 0 }
    }
}

impl ReplyBuffer {
    /// The bytes written.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}

impl std::fmt::Write for ReplyBuffer {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let b = s.as_bytes();
        if self.len + b.len() > self.buf.len() {
            return Err(std::fmt::Error);
        }
        self.buf[self.len..self.len + b.len()].copy_from_slice(b);
        self.len += b.len();
        Ok(())
    }
}

/// Build the reply with axis corrections `ak` (deg, 6 decimals: with 4, rounding alone moves
/// a set-point step by up to 10⁻⁴°, and the acceleration by 2·10⁻⁴°/Ts² = 12.5 °/s² at 4 ms)
/// echoing `ipoc` into `out`,
/// with the stop flag (if configured) and the extra elements. Non-finite corrections are
/// written as 0 (the daemon never produces them).
pub fn build_reply(out: &mut ReplyBuffer, cfg: &ProtocolConfig, ak: &[f64; 6], ipoc: u64, stop: bool) -> Result<(), std::fmt::Error> {
    use std::fmt::Write;
    out.len = 0;
    write!(out, "<{} Type=\"{}\"><{}", cfg.reply_root, cfg.sen_type, cfg.correction_tag)?;
    for (i, v) in ak.iter().enumerate() {
        let v = if v.is_finite() { *v } else { 0.0 };
        // Avoid "-0.0000".
        let v = if v.abs() < 5e-7 { 0.0 } else { v };
        write!(out, " A{}=\"{:.6}\"", i + 1, v)?;
    }
    write!(out, "/>")?;
    if let Some(tag) = &cfg.stop_tag {
        write!(out, "<{tag}>{}</{tag}>", stop as u8)?;
    }
    write!(out, "{}<IPOC>{ipoc}</IPOC></{}>", cfg.extra_reply, cfg.reply_root)
}

/// Build a robot packet (used by the emulator and tests), values with 4 decimals.
pub fn build_robot_packet(out: &mut ReplyBuffer, cfg: &ProtocolConfig, p: &RobotPacket) -> Result<(), std::fmt::Error> {
    use std::fmt::Write;
    out.len = 0;
    write!(out, "<{} TYPE=\"KUKA\">", cfg.robot_root)?;
    let tag = |out: &mut ReplyBuffer, name: &str, names: &[&str; 6], v: &Option<[f64; 6]>| -> std::fmt::Result {
        if let Some(v) = v {
            write!(out, "<{name}")?;
            for (n, x) in names.iter().zip(v) {
                write!(out, " {n}=\"{x:.4}\"")?;
            }
            write!(out, "/>")?;
        }
        Ok(())
    };
    tag(out, "RIst", &CART, &p.rist)?;
    tag(out, "RSol", &CART, &p.rsol)?;
    tag(out, &cfg.measured_tag, &AXES, &p.aipos)?;
    tag(out, "ASPos", &AXES, &p.aspos)?;
    if let Some(d) = p.delay {
        write!(out, "<Delay D=\"{d}\"/>")?;
    }
    if let (Some(tag), Some(s)) = (&cfg.session_tag, p.session) {
        write!(out, "<{tag}>{s}</{tag}>")?;
    }
    write!(out, "<IPOC>{}</IPOC></{}>", p.ipoc, cfg.robot_root)
}

/// A parsed reply (used by the emulator and tests).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reply {
    /// Axis corrections (deg).
    pub ak: [f64; 6],
    /// Echoed IPOC.
    pub ipoc: u64,
    /// The stop flag (false if absent).
    pub stop: bool,
}

/// Parse a reply: corrections (deg), echoed IPOC and the stop flag.
pub fn parse_reply(bytes: &[u8], cfg: &ProtocolConfig) -> Result<Reply, ParseError> {
    if bytes.len() > MAX_PACKET {
        return Err(ParseError::Oversized(bytes.len()));
    }
    let mut ak = None;
    let mut stop = false;
    let ipoc = walk(
        bytes,
        &cfg.reply_root,
        cfg.stop_tag.as_deref(),
        |name, e| {
            if name == cfg.correction_tag {
                ak = Some(six(e, &AXES)?);
            }
            Ok(())
        },
        |text| {
            stop = text.parse::<i64>().map_err(|_| ParseError::BadFlag)? != 0;
            Ok(())
        },
    )?;
    Ok(Reply { ak: ak.ok_or(ParseError::MissingAttribute)?, ipoc: ipoc.ok_or(ParseError::MissingIpoc)?, stop })
}

#[cfg(test)]
mod tests {
    use super::*;

    const KNOWN: &str = "<Rob TYPE=\"KUKA\"><RIst X=\"1815.0000\" Y=\"0.0000\" Z=\"3384.0000\" A=\"0.0000\" B=\"0.0000\" C=\"0.0000\"/>\
<RSol X=\"1815.0\" Y=\"0.0\" Z=\"3384.0\" A=\"0.0\" B=\"0.0\" C=\"0.0\"/>\
<AIPos A1=\"0.0\" A2=\"-90.0\" A3=\"90.0\" A4=\"0.0\" A5=\"0.0\" A6=\"0.0\"/>\
<ASPos A1=\"0.0\" A2=\"-90.0\" A3=\"90.0\" A4=\"0.0\" A5=\"0.0\" A6=\"0.0\"/>\
<EStr>RSI Monitor: Msg A</EStr><Delay D=\"2\"/><Digout o1=\"0\"/><IPOC>4208836</IPOC></Rob>";

    #[test]
    fn parses_a_known_packet() {
        let Parsed::Packet(p) = parse(KNOWN.as_bytes(), &ProtocolConfig::default()).unwrap() else { panic!() };
        assert_eq!(p.ipoc, 4208836);
        assert_eq!(p.aipos, Some([0.0, -90.0, 90.0, 0.0, 0.0, 0.0]));
        assert_eq!(p.rist.unwrap()[2], 3384.0);
        assert_eq!(p.delay, Some(2));
        assert!(p.aspos.is_some() && p.rsol.is_some());
    }

    #[test]
    fn builds_a_known_reply_byte_for_byte() {
        let mut b = ReplyBuffer::default();
        build_reply(&mut b, &ProtocolConfig::default(), &[0.0, -1.25, 0.00001, 12.3456789, -0.0000004, 100.0], 4208836, false).unwrap();
        // Six decimals; a value that rounds to zero is written without a sign.
        assert_eq!(
            std::str::from_utf8(b.as_bytes()).unwrap(),
            "<Sen Type=\"ImFree\"><AK A1=\"0.000000\" A2=\"-1.250000\" A3=\"0.000010\" A4=\"12.345679\" A5=\"0.000000\" A6=\"100.000000\"/><Stop>0</Stop><IPOC>4208836</IPOC></Sen>"
        );
        let cfg = ProtocolConfig {
            reply_root: "Sensor".into(),
            sen_type: "MotionSim".into(),
            correction_tag: "AKorr".into(),
            stop_tag: Some("Halt".into()),
            extra_reply: "<DiO>5</DiO><Tech T21=\"1.5\"/>".into(),
            ..Default::default()
        };
        cfg.validate().unwrap();
        build_reply(&mut b, &cfg, &[1.0; 6], 7, true).unwrap();
        let text = std::str::from_utf8(b.as_bytes()).unwrap();
        assert!(text.starts_with("<Sensor Type=\"MotionSim\"><AKorr A1=\"1.000000\""));
        assert!(text.ends_with("<Halt>1</Halt><DiO>5</DiO><Tech T21=\"1.5\"/><IPOC>7</IPOC></Sensor>"), "{text}");
        assert_eq!(parse_reply(b.as_bytes(), &cfg).unwrap(), Reply { ak: [1.0; 6], ipoc: 7, stop: true });
        let no_flag = ProtocolConfig { stop_tag: None, ..ProtocolConfig::default() };
        build_reply(&mut b, &no_flag, &[0.0; 6], 8, true).unwrap();
        assert!(!std::str::from_utf8(b.as_bytes()).unwrap().contains("Stop"));
    }

    #[test]
    fn bad_configured_names_and_extra_elements_are_refused() {
        let bad = |c: ProtocolConfig| c.validate().unwrap_err();
        assert!(bad(ProtocolConfig { correction_tag: "A K".into(), ..Default::default() }).contains("correction tag"));
        assert!(bad(ProtocolConfig { stop_tag: Some("1x".into()), ..Default::default() }).contains("stop tag"));
        assert!(bad(ProtocolConfig { sen_type: "a\"b".into(), ..Default::default() }).contains("SENTYPE"));
        assert!(bad(ProtocolConfig { extra_reply: "<DiO>1".into(), ..Default::default() }).contains("well-formed"));
        assert!(bad(ProtocolConfig { extra_reply: "<DiO>1</DiX>".into(), ..Default::default() }).contains("well-formed"));
        assert!(ProtocolConfig::default().validate().is_ok());
    }

    #[test]
    fn session_number_is_read_when_configured() {
        let cfg = ProtocolConfig { session_tag: Some("Session".into()), ..Default::default() };
        let with = KNOWN.replace("<IPOC>", "<Session>17</Session><IPOC>");
        let Parsed::Packet(p) = parse(with.as_bytes(), &cfg).unwrap() else { panic!() };
        assert_eq!(p.session, Some(17));
        let spaced = KNOWN.replace("<IPOC>", "<Session> 0 </Session><IPOC>");
        let Parsed::Packet(p) = parse(spaced.as_bytes(), &cfg).unwrap() else { panic!() };
        assert_eq!(p.session, Some(0));
        let Parsed::Packet(p) = parse(KNOWN.as_bytes(), &cfg).unwrap() else { panic!() };
        assert_eq!(p.session, None);
        let bad = KNOWN.replace("<IPOC>", "<Session>yes</Session><IPOC>");
        assert_eq!(parse(bad.as_bytes(), &cfg), Err(ParseError::BadFlag));
        // Not configured: ignored.
        let Parsed::Packet(p) = parse(with.as_bytes(), &ProtocolConfig::default()).unwrap() else { panic!() };
        assert_eq!(p.session, None);
    }

    #[test]
    fn round_trip_robot_packet() {
        let cfg = ProtocolConfig::default();
        let p = RobotPacket {
            ipoc: 99,
            rist: Some([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
            rsol: None,
            aipos: Some([10.5, -20.25, 30.0, 0.0, -5.0, 1.0]),
            aspos: Some([0.0; 6]),
            delay: Some(0),
            session: None,
        };
        let mut b = ReplyBuffer::default();
        build_robot_packet(&mut b, &cfg, &p).unwrap();
        assert_eq!(parse(b.as_bytes(), &cfg).unwrap(), Parsed::Packet(p));
    }

    #[test]
    fn rejects_bad_packets_with_reasons() {
        let cfg = ProtocolConfig::default();
        let cut = &KNOWN[..KNOWN.len() - 20];
        assert_eq!(parse(cut.as_bytes(), &cfg), Err(ParseError::Truncated));
        assert_eq!(parse(b"", &cfg), Ok(Parsed::Ignored));
        assert_eq!(parse(b"<Rob/>", &cfg), Ok(Parsed::Ignored));
        assert_eq!(parse(&[0xff; 40], &cfg), Err(ParseError::NotUtf8));
        assert_eq!(parse(&vec![b'a'; MAX_PACKET + 1], &cfg), Err(ParseError::Oversized(MAX_PACKET + 1)));
        let nan = KNOWN.replace(
            "A2=\"-90.0\" A3=\"90.0\" A4=\"0.0\" A5=\"0.0\" A6=\"0.0\"/>\n<ASPos",
            "A2=\"NaN\" A3=\"90.0\" A4=\"0.0\" A5=\"0.0\" A6=\"0.0\"/>\n<ASPos",
        );
        let nan = nan.replacen("A2=\"-90.0\"", "A2=\"NaN\"", 1);
        assert_eq!(parse(nan.as_bytes(), &cfg), Err(ParseError::NotFinite));
        let word = KNOWN.replacen("A2=\"-90.0\"", "A2=\"ninety\"", 1);
        assert_eq!(parse(word.as_bytes(), &cfg), Err(ParseError::BadNumber));
        let no_ipoc = KNOWN.replace("<IPOC>4208836</IPOC>", "");
        assert_eq!(parse(no_ipoc.as_bytes(), &cfg), Err(ParseError::MissingIpoc));
        let bad_ipoc = KNOWN.replace("4208836", "-3");
        assert_eq!(parse(bad_ipoc.as_bytes(), &cfg), Err(ParseError::BadIpoc));
        let no_axes = KNOWN.replacen("AIPos", "XIPos", 1);
        assert_eq!(parse(no_axes.as_bytes(), &cfg), Err(ParseError::MissingAxes));
        let missing = KNOWN.replacen(" A6=\"0.0\"", "", 1);
        assert_eq!(parse(missing.as_bytes(), &cfg), Err(ParseError::MissingAttribute));
        assert_eq!(parse(b"<Sen Type=\"ImFree\"><IPOC>1</IPOC></Sen>", &cfg), Err(ParseError::WrongRoot));
        assert_eq!(parse(b"<Rob><IPOC>1</IPOC></Rob><Rob></Rob>", &cfg), Err(ParseError::WrongRoot));
        let nested = KNOWN.replacen("<RIst", "<Rob><IPOC>5</IPOC></Rob><RIst", 1);
        assert_eq!(parse(nested.as_bytes(), &cfg), Err(ParseError::NestedRoot));
        assert_eq!(parse(b"<Rob><IPOC>1</IPC></Rob>", &cfg), Err(ParseError::Malformed));
    }
}
