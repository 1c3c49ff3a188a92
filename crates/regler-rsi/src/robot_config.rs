//! Robot-side RSI configuration matching the daemon's defaults: the files to copy to a KUKA
//! controller, generated from the robot model so that the correction limits follow its
//! ranges. Three controllers:
//! * KR C4 with KSS 8.5 or later, RSI 4.x: an RSI context `regler_rsi.rsix` (RsiContext
//!   schema, 0-based parameter ids), the Ethernet configuration and `regler_rsi.src`;
//! * KR C4 with KSS 8.2/8.3, RSI 3.x: `regler_rsi.rsi.xml` (RSIObjects, 1-based ids) in place
//!   of the context, with RSI Visual's model `regler_rsi.rsi` and drawing
//!   `regler_rsi.rsi.diagram` of it (the unit RSI Visual saves);
//! * KR C2 with RSI 2.x: the Ethernet configuration and a KRL program of `ST_…` calls.
//!
//! What they fix, and why (the daemon's side in parentheses):
//! * the PC's address and port 59152 (`serve --port`), SENTYPE `ImFree` (`--sen-type`);
//! * sent: RIst, RSol, AIPos, ASPos, Delay (the daemon reads AIPos, ASPos, Delay);
//! * received: `Stop` (BOOL, `--stop-tag`), which ends the sensor-guided motion (STOP object,
//!   Mode 4 = ExitMoveCorr), and `AK.A1`…`AK.A6` with HOLDON = 1 (a missing reply holds the
//!   last correction);
//! * absolute correction, relative to the pose at RSI start (`--correction absolute`),
//!   `RSI_ON(#ABSOLUTE, #IPO_FAST)` for 4 ms, `#IPO` for 12 ms (`serve --cycle`);
//! * correction limits: in the object file ± the width of each of the model's ranges; at run
//!   time the KRL program narrows them to the model's range minus the actual start pose (the
//!   robot's software limit switches for an unlimited joint), so that the robot itself refuses
//!   a correction that would leave the simulator's ranges;
//! * a late-packet limit of 100 cycles, below the daemon's session gap of 125 cycles: a
//!   robot program cannot still be running when the daemon takes a new reference.
//!
//! Sources, checked by the tests' reference table: kroshu/kuka-external-control-sdk
//! `krc_setup` (`kss/…/rsi_joint_pos.rsix`, `rsi_ethernet.xml`, `rsi_helper.src`,
//! `rsi_joint_pos_4ms.src`, `rsi_joint_pos_12ms.src`, `kss_under_8.5/…/rsi_joint_pos.rsi.xml`)
//! and ros-industrial/kuka_experimental `kuka_rsi_hw_interface/krl/KR_C4` (`ros_rsi.rsi.xml`,
//! `ros_rsi_ethernet.xml`).

// Index loops over the six axes read like the file formats they write.
#![allow(clippy::needless_range_loop)]

use regler::Model;

/// The robot's interpolation cycle, as `RSI_ON` takes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cycle {
    /// 4 ms: `#IPO_FAST` (the daemon's `--cycle kr-c4`).
    IpoFast,
    /// 12 ms: `#IPO` (the daemon's `--cycle kr-c2`, and its 12 ms cycle on a KR C4).
    Ipo,
}

/// Options of the generated files.
#[derive(Clone, Debug)]
pub struct RobotConfigOptions {
    /// The PC's address as the robot reaches it.
    pub pc_address: String,
    /// The daemon's RSI port.
    pub port: u16,
    /// SENTYPE.
    pub sen_type: String,
    /// Late packets before RSI stops.
    pub max_late: u32,
    /// The interpolation cycle (KR C4 only; a KR C2 runs 12 ms).
    pub cycle: Cycle,
}

impl Default for RobotConfigOptions {
    fn default() -> Self {
        RobotConfigOptions {
            pc_address: "192.168.1.100".into(),
            port: 59152,
            sen_type: "ImFree".into(),
            max_late: 100,
            cycle: Cycle::IpoFast,
        }
    }
}

/// Which controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Controller {
    /// KR C4, KSS 8.5 or later, RSI 4.x.
    KrC4,
    /// KR C4, KSS 8.2/8.3, RSI 3.x.
    KrC4Rsi3,
    /// KR C2, RSI 2.x, 12 ms.
    KrC2,
}

/// Correction limit per axis (deg): the width of the model's range, 360° for an unlimited
/// joint.
pub(crate) fn correction_limits(model: &Model) -> [f64; 6] {
    std::array::from_fn(|i| match model.joints[i].range {
        Some((lo, hi)) => (hi - lo).to_degrees(),
        None => 360.0,
    })
}

fn start_pose(model: &Model) -> String {
    let c = model.centres();
    let parts: Vec<String> = (0..6).map(|i| format!("A{} {}", i + 1, fmt_deg(c[i].to_degrees()))).collect();
    parts.join(", ")
}

fn fmt_deg(x: f64) -> String {
    let r = (x * 1e4).round() / 1e4;
    let r = if r == 0.0 { 0.0 } else { r };
    format!("{r}")
}

fn ethernet_xml(o: &RobotConfigOptions, c2: bool) -> String {
    let unit = if c2 { " UNIT=\"0\"" } else { "" };
    let protocol = if c2 { "      <PROTOCOL>UDP</PROTOCOL>\n" } else { "" };
    let mut s = String::new();
    s.push_str("<ROOT>\n   <CONFIG>\n");
    s.push_str(&format!("      <IP_NUMBER>{}</IP_NUMBER>   <!-- the PC running `regler serve` -->\n", o.pc_address));
    s.push_str(&format!("      <PORT>{}</PORT>   <!-- regler serve --port -->\n", o.port));
    s.push_str(protocol);
    s.push_str(&format!("      <SENTYPE>{}</SENTYPE>   <!-- regler serve --sen-type -->\n", o.sen_type));
    s.push_str("      <ONLYSEND>FALSE</ONLYSEND>\n   </CONFIG>\n   <SEND>\n      <ELEMENTS>\n");
    for tag in ["DEF_RIst", "DEF_RSol", "DEF_AIPos", "DEF_ASPos"] {
        s.push_str(&format!("         <ELEMENT TAG=\"{tag}\" TYPE=\"DOUBLE\" INDX=\"INTERNAL\"{unit} />\n"));
    }
    s.push_str(&format!("         <ELEMENT TAG=\"DEF_Delay\" TYPE=\"LONG\" INDX=\"INTERNAL\"{unit} />\n"));
    s.push_str("      </ELEMENTS>\n   </SEND>\n   <RECEIVE>\n      <ELEMENTS>\n");
    if c2 {
        // RSI 2.x: the stop flag is Ethernet output 7, mapped to $SEN_PINT[1] by the program.
        for i in 1..=6 {
            s.push_str(&format!("         <ELEMENT TAG=\"AK.A{i}\" TYPE=\"DOUBLE\" INDX=\"{i}\"{unit} HOLDON=\"1\" />\n"));
        }
        s.push_str(&format!(
            "         <ELEMENT TAG=\"Stop\" TYPE=\"LONG\" INDX=\"7\"{unit} HOLDON=\"1\" />   <!-- 1: regler serve tells the robot to stop -->\n"
        ));
    } else {
        // As KUKA's own files: Stop (BOOL) first, feeding the STOP object; the corrections after.
        s.push_str(
            "         <ELEMENT TAG=\"Stop\" TYPE=\"BOOL\" INDX=\"1\" HOLDON=\"0\" />   <!-- 1: regler serve tells the robot to stop -->\n",
        );
        for i in 1..=6 {
            s.push_str(&format!("         <ELEMENT TAG=\"AK.A{i}\" TYPE=\"DOUBLE\" INDX=\"{}\" HOLDON=\"1\" />\n", i + 1));
        }
    }
    s.push_str("      </ELEMENTS>\n   </RECEIVE>\n</ROOT>\n");
    s
}

/// One RSI object of the signal flow: type, type id, object id, inputs (input index, source
/// object, source output index) and parameters (name, id, value, public), in 1-based ids as
/// RSI 3.x writes them; [`rsix`] shifts them to RSI 4.x's 0-based ids.
struct RsiObject {
    /// The type's name in RSI 3.x and in RSI 4.x.
    kind: (&'static str, &'static str),
    type_id: u32,
    id: &'static str,
    inputs: Vec<(u32, &'static str, u32)>,
    params: Vec<(String, u32, String, bool)>,
}

/// The signal flow: Ethernet (Stop on output 1, AK.A1…A6 on 2…7) → Stop (Mode 4,
/// ExitMoveCorr) and AxisCorr (absolute, limited to ± each range's width), and AxisCorrMon
/// with the same bounds. Ids are RSI 3.x's (1-based; the upper limits of AxisCorr from 13).
fn signal_flow(
    model: &Model,
    o: &RobotConfigOptions,
    eth: &'static str,
    corr: &'static str,
    mon: &'static str,
    stop: &'static str,
) -> Vec<RsiObject> {
    let lim = correction_limits(model);
    let p = |n: String, id: u32, v: String, public: bool| (n, id, v, public);
    let mut corr_params = Vec::new();
    for i in 0..6 {
        corr_params.push(p(format!("LowerLimA{}", i + 1), i as u32 + 1, fmt_deg(-lim[i]), true));
    }
    for i in 0..6 {
        corr_params.push(p(format!("UpperLimA{}", i + 1), i as u32 + 13, fmt_deg(lim[i]), true));
    }
    vec![
        RsiObject {
            kind: ("ETHERNET", "Ethernet"),
            type_id: 64,
            id: eth,
            inputs: vec![],
            params: vec![
                p("ConfigFile".into(), 1, "regler_rsi_ethernet.xml".into(), false),
                p("Timeout".into(), 1, o.max_late.to_string(), false),
                p("Flag".into(), 4, "1".into(), false),
                p("Precision".into(), 8, "4".into(), false),
            ],
        },
        RsiObject {
            kind: ("STOP", "Stop"),
            type_id: 18,
            id: stop,
            inputs: vec![(1, eth, 1)],
            params: vec![p("Mode".into(), 1, "4".into(), false), p("Channel".into(), 2, "0".into(), false)],
        },
        RsiObject {
            kind: ("AXISCORR", "AxisCorr"),
            type_id: 33,
            id: corr,
            inputs: (1..=6).map(|i| (i, eth, i + 1)).collect(),
            params: corr_params,
        },
        RsiObject {
            kind: ("AXISCORRMON", "AxisCorrMon"),
            type_id: 82,
            id: mon,
            inputs: vec![],
            // Not public: KUKA's RSIVisual blueprint has CanBeSetAtRuntime="false" on every
            // AxisCorrMon bound, so the file's bounds (each range's width) stay in force. The
            // external axes' bounds at the blueprint's default, 6 (no external axis is corrected).
            params: (0..6)
                .map(|i| p(format!("MaxA{}", i + 1), i as u32 + 1, fmt_deg(lim[i]), false))
                .chain((0..6).map(|i| p(format!("MaxE{}", i + 1), i as u32 + 7, "6".into(), false)))
                .collect(),
        },
    ]
}

/// RSI 3.x object names (as KUKA's 3.x exports name them) and 4.x ones (as RSIVisual 4 names them).
const NAMES_3X: [&str; 4] = ["ETHERNET1", "AXISCORR1", "AXISCORRMON1", "STOP1"];
const NAMES_4X: [&str; 4] = ["Ethernet_1", "AxisCorr_1", "AxisCorrMon_1", "Stop_1"];

fn rsi_objects_xml(model: &Model, o: &RobotConfigOptions) -> String {
    let [eth, corr, mon, stop] = NAMES_3X;
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\" standalone=\"yes\"?>\n\
<!-- RSI 3.x signal flow for regler serve (KSS 8.2/8.3). ETHERNET1 output 1 (Stop) feeds STOP1\n\
     (Mode 4: leave RSI_MOVECORR() when it is not 0); outputs 2-7 (AK.A1..A6) feed AXISCORR1\n\
     (absolute axis correction, limited to the width of each axis range; regler_rsi.src narrows\n\
     the limits at run time). Open it in RSI Visual to check it against the installed RSI\n\
     version before use. -->\n\
<RSIObjects xsi:noNamespaceSchemaLocation=\"/Roboter/Config/System/Common/Schemes/RSIContext.xsd\" xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\">\n",
    );
    for ob in signal_flow(model, o, eth, corr, mon, stop) {
        s.push_str(&format!("  <RSIObject ObjType=\"{}\" ObjTypeID=\"{}\" ObjID=\"{}\">\n", ob.kind.0, ob.type_id, ob.id));
        if !ob.inputs.is_empty() {
            s.push_str("    <Inputs>\n");
            for (i, src, out) in &ob.inputs {
                s.push_str(&format!("      <Input InIdx=\"{i}\" OutObjID=\"{src}\" OutIdx=\"{out}\" />\n"));
            }
            s.push_str("    </Inputs>\n");
        }
        s.push_str("    <Parameters>\n");
        for (n, id, v, public) in &ob.params {
            let extra = match n.as_str() {
                "ConfigFile" => " IsRuntime=\"false\"",
                _ if *public => " IsPublic=\"true\"",
                _ => "",
            };
            s.push_str(&format!("      <Parameter Name=\"{n}\" ParamID=\"{id}\" ParamValue=\"{v}\"{extra} />\n"));
        }
        s.push_str("    </Parameters>\n  </RSIObject>\n");
    }
    s.push_str("</RSIObjects>\n");
    s
}

/// Ports of an RSI 3.x object in RSI Visual's model: (inputs, outputs), as KUKA's RSIVisual
/// blueprint names them (Ethernet In1/Out1…, Stop In1, AxisCorr CorrA1…6 and Stat, A1…6,
/// AxisCorrMon A1…6 and E1…6) and ros-industrial's `ros_rsi.rsi` lists them.
fn ports(type_id: u32) -> (Vec<String>, Vec<String>) {
    let n = |p: &str, k: std::ops::RangeInclusive<u32>| k.map(|i| format!("{p}{i}")).collect::<Vec<_>>();
    match type_id {
        64 => (vec!["In1".into()], n("Out", 1..=7)),
        18 => (vec!["In1".into()], vec![]),
        33 => (n("CorrA", 1..=6), std::iter::once("Stat".to_string()).chain(n("A", 1..=6)).collect()),
        _ => (vec![], n("A", 1..=6).into_iter().chain(n("E", 1..=6)).collect()),
    }
}

/// A parameter's type in RSI Visual's model: (paramType, minVal, maxVal, isEnum). Ranges from
/// KUKA's RSIVisual blueprint (Timeout ≥ 0, Flag −1…999, Precision 1…32, Channel ≥ 0, lower
/// limits ≤ 0, upper limits and monitor bounds ≥ 0; Stop's Mode an enumeration), unbounded
/// ends as ros-industrial's `ros_rsi.rsi` writes them.
fn param_type(name: &str) -> (&'static str, &'static str, &'static str, bool) {
    const MIN: &str = "-2147483648";
    const MAX: &str = "2147483647";
    match name {
        "ConfigFile" => ("System.FileName", MIN, MAX, false),
        "Timeout" | "Channel" => ("System.Int32", "0", MAX, false),
        "Flag" => ("System.Int32", "-1", "999", false),
        "Precision" => ("System.Int32", "1", "32", false),
        "Mode" => ("System.Int32", "0", "4", true),
        n if n.starts_with("LowerLim") => ("System.Double", MIN, "0", false),
        _ => ("System.Double", "0", MAX, false),
    }
}

/// A fixed GUID-shaped id for a diagram shape, from its name (RSI Visual keeps whatever ids
/// a diagram has; fixed ones keep the generated file reproducible).
fn shape_id(name: &str) -> String {
    // FNV-1a, 128 bits.
    let mut h: u128 = 0x6c62272e07bb014262b821756295c58d;
    for b in name.bytes() {
        h ^= b as u128;
        h = h.wrapping_mul(0x0000000001000000000000000000013B);
    }
    let x = format!("{h:032x}");
    format!("{}-{}-{}-{}-{}", &x[..8], &x[8..12], &x[12..16], &x[16..20], &x[20..])
}

/// RSI 3.x: RSI Visual's model of the signal flow (`regler_rsi.rsi`), the same objects,
/// parameters and links as `regler_rsi.rsi.xml`, in the RSIVisual DSL that
/// ros-industrial's `krl/KR_C4/ros_rsi.rsi` uses.
fn rsi_model(model: &Model, o: &RobotConfigOptions) -> String {
    let [eth, corr, mon, stop] = NAMES_3X;
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n\
<rSIModel dslVersion=\"1.0.0.0\" name=\"\" xmlns=\"http://schemas.microsoft.com/dsltools/RSIVisual\">\n  <rSIObjects>\n",
    );
    for ob in signal_flow(model, o, eth, corr, mon, stop) {
        let (ins, outs) = ports(ob.type_id);
        let max_ports = if ob.type_id == 64 { 64 } else { 0 };
        s.push_str(&format!(
            "    <rSIElement name=\"{}\" objType=\"{}\" objTypeID=\"{}\" maxInputs=\"{max_ports}\" maxOutputs=\"{max_ports}\">\n",
            ob.id, ob.kind.0, ob.type_id
        ));
        if !ins.is_empty() {
            s.push_str("      <rSIInPorts>\n");
            for (k, name) in ins.iter().enumerate() {
                match ob.inputs.iter().find(|(i, _, _)| *i as usize == k + 1) {
                    Some((_, src, out)) => s.push_str(&format!(
                        "        <rSIInPort name=\"{name}\" mandatory=\"false\">\n          <source>\n            <rSIOutPortMoniker name=\"//{src}/{}\" />\n          </source>\n        </rSIInPort>\n",
                        ports(64).1[*out as usize - 1]
                    )),
                    None => s.push_str(&format!("        <rSIInPort name=\"{name}\" mandatory=\"false\" />\n")),
                }
            }
            s.push_str("      </rSIInPorts>\n");
        }
        if !outs.is_empty() {
            s.push_str("      <rSIOutPorts>\n");
            for name in &outs {
                let int = if name == "Stat" { " signalType=\"Int\"" } else { "" };
                s.push_str(&format!("        <rSIOutPort name=\"{name}\"{int} />\n"));
            }
            s.push_str("      </rSIOutPorts>\n");
        }
        s.push_str("      <rSIParameters>\n");
        for (n, id, v, _) in &ob.params {
            let (ty, min, max, is_enum) = param_type(n);
            let runtime = if n == "ConfigFile" { " isRuntime=\"false\"" } else { "" };
            s.push_str(&format!(
                "        <rSIParameter name=\"{n}\" value=\"{v}\" paramType=\"{ty}\" minVal=\"{min}\" maxVal=\"{max}\" isEnum=\"{is_enum}\"{runtime} index=\"{id}\" />\n"
            ));
        }
        s.push_str("      </rSIParameters>\n    </rSIElement>\n");
    }
    s.push_str("  </rSIObjects>\n</rSIModel>\n");
    s
}

/// RSI 3.x: RSI Visual's drawing of the signal flow (`regler_rsi.rsi.diagram`): one shape per
/// object and port, one connector per link, laid out as ros-industrial's
/// `krl/KR_C4/ros_rsi.rsi.diagram` (Ethernet left, AxisCorr and Stop in the middle, the
/// monitor right; ports 0.4 apart).
fn rsi_diagram(model: &Model, o: &RobotConfigOptions) -> String {
    let [eth, corr, mon, stop] = NAMES_3X;
    let flow = signal_flow(model, o, eth, corr, mon, stop);
    // Top-left corner of each object's shape.
    let at = |type_id: u32| match type_id {
        64 => (7.125, 2.25),
        33 => (10.625, 2.25),
        82 => (13.75, 2.25),
        _ => (10.625, 6.0),
    };
    // Port shapes: inputs left of the shape, outputs right, from 0.25 below its top.
    let port = |type_id: u32, input: bool, k: usize| {
        let (x, y) = at(type_id);
        (if input { x - 0.4 } else { x + 1.5 }, y + 0.25 + 0.4 * k as f64)
    };
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n\
<rSIObjectDiagram dslVersion=\"1.0.0.0\" absoluteBounds=\"0, 0, 15.875, 8.5\" name=\"regler_rsi\">\n  <rSIModelMoniker name=\"/\" />\n  <nestedChildShapes>\n",
    );
    for ob in &flow {
        let (ins, outs) = ports(ob.type_id);
        let (x, y) = at(ob.type_id);
        let rows = ins.len().max(outs.len()).max(ob.params.len() / 2 + 1);
        s.push_str(&format!(
            "    <rSIElementShape Id=\"{}\" absoluteBounds=\"{x}, {y}, 1.5, {}\" fillColor=\"BlanchedAlmond\">\n      <rSIElementMoniker name=\"//{}\" />\n      <relativeChildShapes>\n",
            shape_id(ob.id),
            0.5 + 0.4 * rows as f64,
            ob.id
        ));
        for (input, names) in [(true, &ins), (false, &outs)] {
            let (tag, moniker) = if input { ("rSIInPortShape", "rSIInPortMoniker") } else { ("rSIOutPortShape", "rSIOutPortMoniker") };
            for (k, name) in names.iter().enumerate() {
                let (px, py) = port(ob.type_id, input, k);
                s.push_str(&format!(
                    "        <{tag} Id=\"{}\" absoluteBounds=\"{px}, {py}, 0.4, 0.075\" fillColor=\"White\">\n          <{moniker} name=\"//{}/{name}\" />\n          <relativeChildShapes />\n        </{tag}>\n",
                    shape_id(&format!("{}/{name}", ob.id)),
                    ob.id
                ));
            }
        }
        s.push_str(&format!(
            "      </relativeChildShapes>\n      <nestedChildShapes>\n        <elementListCompartment Id=\"{}\" absoluteBounds=\"{}, {}, 1.47, {}\" name=\"RSIParameters\" titleTextColor=\"Black\" itemTextColor=\"Black\" />\n      </nestedChildShapes>\n    </rSIElementShape>\n",
            shape_id(&format!("{}/RSIParameters", ob.id)),
            x + 0.015,
            y + 0.51,
            0.2 * ob.params.len() as f64
        ));
    }
    for ob in &flow {
        let (ins, _) = ports(ob.type_id);
        for (i, src, out) in &ob.inputs {
            let src_type = flow.iter().find(|f| f.id == *src).map_or(64, |f| f.type_id);
            let (x0, y0) = port(ob.type_id, true, *i as usize - 1);
            let (x1, y1) = port(src_type, false, *out as usize - 1);
            s.push_str(&format!(
                "    <rSISignalConnector edgePoints=\"[({x0} : {}); ({} : {})]\" fixedFrom=\"Caller\" fixedTo=\"Caller\" TargetRelationshipDomainClassId=\"e3f2b7da-330d-4daf-bd29-4d4ed734c0af\">\n      <nodes>\n        <rSIInPortShapeMoniker Id=\"{}\" />\n        <rSIOutPortShapeMoniker Id=\"{}\" />\n      </nodes>\n    </rSISignalConnector>\n",
                y0 + 0.0375,
                x1 + 0.4,
                y1 + 0.0375,
                shape_id(&format!("{}/{}", ob.id, ins[*i as usize - 1])),
                shape_id(&format!("{src}/{}", ports(src_type).1[*out as usize - 1]))
            ));
        }
    }
    s.push_str("  </nestedChildShapes>\n</rSIObjectDiagram>\n");
    s
}

/// RSI 4.x context (KSS 8.5 and later): the RsiContext schema with 0-based ids. Only the
/// runtime objects: RSIVisual adds its editor sections (blueprints, constructs) when the file
/// is opened and saved there.
fn rsix(model: &Model, o: &RobotConfigOptions) -> String {
    let [eth, corr, mon, stop] = NAMES_4X;
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n\
<!-- RSI 4.x context for regler serve (KSS 8.5 and later). Ethernet_1 output 0 (Stop) feeds\n\
     Stop_1 (Mode 4: leave RSI_MOVECORR() when it is not 0); outputs 1-6 (AK.A1..A6) feed\n\
     AxisCorr_1 (absolute axis correction, limited to the width of each axis range;\n\
     regler_rsi.src narrows the limits at run time). Open and save it in WorkVisual's\n\
     RSIVisual to check it against the installed RSI version before use. -->\n\
<RsiContext xsi:schemaLocation=\"RsiContext RsiContext.xsd\" SchemaVersion=\"2.0.0\" xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" xmlns=\"RsiContext\">\n",
    );
    s.push_str("   <RsiObjects xmlns=\"RsiDriver\">\n");
    for ob in signal_flow(model, o, eth, corr, mon, stop) {
        s.push_str(&format!("      <RsiObject ObjTypeId=\"{}\" ObjType=\"{}\" ObjId=\"{}\">\n", ob.type_id, ob.kind.1, ob.id));
        if !ob.inputs.is_empty() {
            s.push_str("         <Inputs>\n");
            for (i, src, out) in &ob.inputs {
                s.push_str(&format!("            <Input InIdx=\"{}\" OutObjId=\"{src}\" OutIdx=\"{}\" />\n", i - 1, out - 1));
            }
            s.push_str("         </Inputs>\n");
        }
        s.push_str("         <Parameters>\n");
        for (n, id, v, public) in &ob.params {
            // RSI 4.x numbers each object's parameters from 0, the upper limits right after
            // the lower ones.
            let id = if n.starts_with("UpperLim") { id - 7 } else { id - 1 };
            let extra = match n.as_str() {
                "ConfigFile" => "IsRuntime=\"false\" ",
                _ if *public => "IsPublic=\"true\" ",
                _ => "",
            };
            s.push_str(&format!("            <Parameter {extra}Name=\"{n}\" ParamId=\"{id}\" ParamValue=\"{v}\" />\n"));
        }
        s.push_str("         </Parameters>\n      </RsiObject>\n");
    }
    s.push_str("   </RsiObjects>\n</RsiContext>\n");
    s
}

/// The KRL program of a KR C4: PTP to the model's centre pose, the RSI context created, the
/// correction limits narrowed to the model's ranges minus the actual start (as KUKA's SDK
/// narrows them to the software limit switches in rsi_helper.src), RSI on (absolute, the
/// cycle's interpolation), sensor-guided motion, RSI off and deleted.
fn krl_c4(model: &Model, o: &RobotConfigOptions, rsi3: bool) -> String {
    let (context, [_, corr, _, _], version) =
        if rsi3 { ("regler_rsi.rsi", NAMES_3X, "RSI 3.x, KSS 8.2/8.3") } else { ("regler_rsi", NAMES_4X, "RSI 4.x, KSS 8.5 or later") };
    let (ipo, ms) = match o.cycle {
        Cycle::IpoFast => ("#IPO_FAST", 4),
        Cycle::Ipo => ("#IPO", 12),
    };
    let mut limits = String::new();
    for i in 0..6 {
        let a = i + 1;
        let (lo, hi, why) = match model.joints[i].range {
            Some((lo, hi)) => (fmt_deg(lo.to_degrees()), fmt_deg(hi.to_degrees()), "the simulator's range"),
            None => (format!("$SOFTN_END[{a}]"), format!("$SOFTP_END[{a}]"), "unlimited in the model: the software limit switches"),
        };
        limits.push_str(&format!(
            "; A{a}: {why}\nlo = {lo} - $AXIS_ACT_MEAS.A{a}\nhi = {hi} - $AXIS_ACT_MEAS.A{a}\n\
; A start outside the range would make the limits pull the axis in at once: refuse it.\n\
IF (lo > 0) OR (hi < 0) THEN\n  HALT\nENDIF\n\
ret = RSI_SETPUBLICPAR(CONTID, \"{corr}\", \"LowerLimA{a}\", lo)\nIF (ret <> RSIOK) THEN\n  HALT\nENDIF\n\
ret = RSI_SETPUBLICPAR(CONTID, \"{corr}\", \"UpperLimA{a}\", hi)\nIF (ret <> RSIOK) THEN\n  HALT\nENDIF\n\
\n"
        ));
    }
    format!(
        "&ACCESS RVP\n&REL 1\nDEF regler_rsi( )\n\
; regler serve: the cabin pose is corrected axis by axis over {version} ({ms} ms, absolute).\n\
; Start `regler serve` on the PC first. The program ends when the daemon sends Stop = 1\n\
; (the STOP object, Mode 4), when RSI stops on late packets, or at RSI_OFF.\n\
DECL INT ret\nDECL INT CONTID\nDECL REAL lo, hi\n\n\
;FOLD INI\n  GLOBAL INTERRUPT DECL 3 WHEN $STOPMESS==TRUE DO IR_STOPM ( )\n  INTERRUPT ON 3\n  BAS (#INITMOV,0 )\n;ENDFOLD (INI)\n\n\
; Start inside every range of the model (its centre pose), at rest.\n\
PTP {{{start}}}\n\n\
ret = RSI_CREATE(\"{context}\",CONTID,TRUE)\nIF (ret <> RSIOK) THEN\n  HALT\nENDIF\n\n\
; The robot itself refuses a correction that leaves the simulator's ranges: each axis's\n\
; correction limits become its range minus the actual start. The monitor's bounds (each\n\
; range's width) cannot be set at run time and stay those of the signal flow file.\n\
{limits}\
; Corrections relative to this pose, every {ms} ms.\nret = RSI_ON(#ABSOLUTE, {ipo})\nIF (ret <> RSIOK) THEN\n  HALT\nENDIF\n\n\
RSI_MOVECORR()\n\n\
ret = RSI_OFF()\nIF (ret <> RSIOK) THEN\n  HALT\nENDIF\n\n\
ret = RSI_DELETE(CONTID)\nIF (ret <> RSIOK) THEN\n  HALT\nENDIF\n\nEND\n",
        start = start_pose(model)
    )
}

fn krl_c2(model: &Model, o: &RobotConfigOptions) -> String {
    let lim = correction_limits(model);
    let mut bounds = String::new();
    for i in 0..6 {
        bounds.push_str(&format!(
            "  lowerBound[{n}] = {lo}\n  upperBound[{n}] = {hi}\n",
            n = i + 1,
            lo = fmt_deg(-lim[i]),
            hi = fmt_deg(lim[i])
        ));
    }
    format!(
        "&ACCESS RVP\n&REL 1\nDEF regler_rsi( )\n\
; regler serve over RSI 2.x (KR C2, 12 ms, absolute axis correction).\n\
; Start `regler serve --cycle kr-c2` on the PC first. Stop = 1 from the daemon (Ethernet output 7,\n\
; mapped to $SEN_PINT[1]) brakes the robot and halts the program (REGLER_STOP); check the function\n\
; names against the installed RSI 2.x manual before use.\n\
  CHAR configFileName[24]\n  DECL RSIERR err\n  REAL lowerBound[6], upperBound[6]\n  INT i, containerID, hEthernet, hAxis, hMap\n\n\
;FOLD INI\n  GLOBAL INTERRUPT DECL 3 WHEN $STOPMESS==TRUE DO IR_STOPM ( )\n  INTERRUPT ON 3\n  BAS (#INITMOV,0 )\n;ENDFOLD (INI)\n\n\
  configFileName[] = \"regler_rsi_ethernet.xml\"\n\
  ; Correction limits (deg): the width of each axis range of the model.\n{bounds}\n\
; Start inside every range of the model (its centre pose), at rest.\n\
PTP $AXIS_ACT\nPTP {{AXIS: {start}}}\n\n\
containerID = 0\nerr = ST_ETHERNET(hEthernet,containerID,configFileName[])\nIF (err <> #RSIOK) THEN\n  HALT\nENDIF\n\
; Late packets before RSI stops: below the daemon's session gap of 125 cycles.\n\
err = ST_SETPARAM(hEthernet,eERXmaxLatePackages,{max_late})\nIF (err <> #RSIOK) THEN\n  HALT\nENDIF\n\n\
err = ST_AXISCORR(hAxis,containerID)\nIF (err <> #RSIOK) THEN\n  HALT\nENDIF\n\
FOR i=1 TO 6\n  err = ST_NEWLINK(hEthernet,i,hAxis,i)\n  IF (err <> #RSIOK) THEN\n    HALT\n  ENDIF\nENDFOR\n\
; Absolute correction (0), relative to this pose.\nerr = ST_SETPARAM(hAxis,1,0)\nIF (err <> #RSIOK) THEN\n  HALT\nENDIF\n\
FOR i=2 TO 7\n  err = ST_SETPARAM(hAxis,i,lowerBound[i-1])\nENDFOR\n\
FOR i=14 TO 19\n  err = ST_SETPARAM(hAxis,i,upperBound[i-13])\nENDFOR\n\n\
; Stop flag: Ethernet output 7 -> $SEN_PINT[1].\n\
$SEN_PINT[1] = 0\nerr = ST_MAP2SEN_PINT(hMap,containerID,hEthernet,7,1)\nIF (err <> #RSIOK) THEN\n  HALT\nENDIF\n\n\
; The daemon's stop flag brakes the robot and halts the program.\n\
INTERRUPT DECL 10 WHEN $SEN_PINT[1] <> 0 DO REGLER_STOP( )\nINTERRUPT ON 10\n\n\
err = ST_ON()\nIF (err <> #RSIOK) THEN\n  HALT\nENDIF\n\n\
; Sensor-guided motion until an RSI break.\n\
ST_SKIPSENS()\n\n\
INTERRUPT OFF 10\n\
err = ST_OFF()\nIF (err <> #RSIOK) THEN\n  HALT\nENDIF\n\nEND\n\n\
DEF REGLER_STOP( )\n  INTERRUPT OFF 10\n  BRAKE\n  HALT\nEND\n",
        start = start_pose(model),
        max_late = o.max_late
    )
}

/// The files for `controller`: (file name, contents).
pub fn files(model: &Model, controller: Controller, o: &RobotConfigOptions) -> Vec<(&'static str, String)> {
    match controller {
        Controller::KrC4 => vec![
            ("regler_rsi_ethernet.xml", ethernet_xml(o, false)),
            ("regler_rsi.rsix", rsix(model, o)),
            ("regler_rsi.src", krl_c4(model, o, false)),
        ],
        Controller::KrC4Rsi3 => vec![
            ("regler_rsi_ethernet.xml", ethernet_xml(o, false)),
            ("regler_rsi.rsi", rsi_model(model, o)),
            ("regler_rsi.rsi.diagram", rsi_diagram(model, o)),
            ("regler_rsi.rsi.xml", rsi_objects_xml(model, o)),
            ("regler_rsi.src", krl_c4(model, o, true)),
        ],
        Controller::KrC2 => vec![("regler_rsi_ethernet.xml", ethernet_xml(o, true)), ("regler_rsi.src", krl_c2(model, o))],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::ProtocolConfig;
    use quick_xml::events::Event;

    /// One RSI object of KUKA's own files: type, type id, (parameter name, id).
    type RefObject = (&'static str, u32, &'static [(&'static str, u32)]);

    /// RSI 4.x (KSS 8.5+), 0-based ids. Source: kroshu/kuka-external-control-sdk,
    /// krc_setup/kss/Config/User/Common/SensorInterface/rsi_joint_pos.rsix.
    const REF_4X: [RefObject; 4] = [
        ("Ethernet", 64, &[("ConfigFile", 0), ("Timeout", 0), ("Flag", 3), ("Precision", 7)]),
        ("Stop", 18, &[("Mode", 0), ("Channel", 1)]),
        (
            "AxisCorr",
            33,
            &[
                ("LowerLimA1", 0),
                ("LowerLimA2", 1),
                ("LowerLimA3", 2),
                ("LowerLimA4", 3),
                ("LowerLimA5", 4),
                ("LowerLimA6", 5),
                ("UpperLimA1", 6),
                ("UpperLimA2", 7),
                ("UpperLimA3", 8),
                ("UpperLimA4", 9),
                ("UpperLimA5", 10),
                ("UpperLimA6", 11),
            ],
        ),
        (
            "AxisCorrMon",
            82,
            &[
                ("MaxA1", 0),
                ("MaxA2", 1),
                ("MaxA3", 2),
                ("MaxA4", 3),
                ("MaxA5", 4),
                ("MaxA6", 5),
                ("MaxE1", 6),
                ("MaxE2", 7),
                ("MaxE3", 8),
                ("MaxE4", 9),
                ("MaxE5", 10),
                ("MaxE6", 11),
            ],
        ),
    ];

    /// RSI 3.x (KSS < 8.5), 1-based ids. Sources: kroshu/kuka-external-control-sdk,
    /// krc_setup/kss_under_8.5/Config/User/Common/SensorInterface/rsi_joint_pos.rsi.xml (all
    /// four objects); ros-industrial/kuka_experimental,
    /// kuka_rsi_hw_interface/krl/KR_C4/ros_rsi.rsi.xml (ETHERNET, AXISCORR, AXISCORRMON: the
    /// same ids, Timeout ParamID 1).
    const REF_3X: [RefObject; 4] = [
        ("ETHERNET", 64, &[("ConfigFile", 1), ("Timeout", 1), ("Flag", 4), ("Precision", 8)]),
        ("STOP", 18, &[("Mode", 1), ("Channel", 2)]),
        (
            "AXISCORR",
            33,
            &[
                ("LowerLimA1", 1),
                ("LowerLimA2", 2),
                ("LowerLimA3", 3),
                ("LowerLimA4", 4),
                ("LowerLimA5", 5),
                ("LowerLimA6", 6),
                ("UpperLimA1", 13),
                ("UpperLimA2", 14),
                ("UpperLimA3", 15),
                ("UpperLimA4", 16),
                ("UpperLimA5", 17),
                ("UpperLimA6", 18),
            ],
        ),
        (
            "AXISCORRMON",
            82,
            &[
                ("MaxA1", 1),
                ("MaxA2", 2),
                ("MaxA3", 3),
                ("MaxA4", 4),
                ("MaxA5", 5),
                ("MaxA6", 6),
                ("MaxE1", 7),
                ("MaxE2", 8),
                ("MaxE3", 9),
                ("MaxE4", 10),
                ("MaxE5", 11),
                ("MaxE6", 12),
            ],
        ),
    ];

    /// Ethernet configuration element types. Sources: kroshu/kuka-external-control-sdk,
    /// krc_setup/kss/Config/User/Common/SensorInterface/rsi_ethernet.xml (Stop BOOL INDX 1,
    /// AK.A1…A6 DOUBLE INDX 2…7, DEF_AIPos DOUBLE, DEF_Delay LONG);
    /// ros-industrial/kuka_experimental, krl/KR_C4/ros_rsi_ethernet.xml (DEF_RIst, DEF_RSol,
    /// DEF_ASPos DOUBLE, HOLDON="1" on the corrections).
    const REF_ETHERNET: [(&str, &str, &str); 11] = [
        ("DEF_RIst", "DOUBLE", "INTERNAL"),
        ("DEF_RSol", "DOUBLE", "INTERNAL"),
        ("DEF_AIPos", "DOUBLE", "INTERNAL"),
        ("DEF_ASPos", "DOUBLE", "INTERNAL"),
        ("DEF_Delay", "LONG", "INTERNAL"),
        ("Stop", "BOOL", "1"),
        ("AK.A1", "DOUBLE", "2"),
        ("AK.A2", "DOUBLE", "3"),
        ("AK.A3", "DOUBLE", "4"),
        ("AK.A4", "DOUBLE", "5"),
        ("AK.A5", "DOUBLE", "6"),
    ];

    /// Every element of `xml` named `tag` (any namespace prefix-free name) with its attributes.
    #[allow(deprecated)] // unescape_value: the files have no entities, any reading is right
    fn elements(xml: &str, tag: &str) -> Vec<Vec<(String, String)>> {
        let mut r = quick_xml::Reader::from_str(xml);
        let mut out = Vec::new();
        loop {
            match r.read_event() {
                Ok(Event::Start(e)) | Ok(Event::Empty(e)) if e.name().into_inner() == tag => {
                    out.push(
                        e.attributes()
                            .map(|a| {
                                let a = a.unwrap();
                                (a.key.into_inner().to_string(), a.unescape_value().unwrap().to_string())
                            })
                            .collect(),
                    );
                }
                Ok(Event::Eof) => break,
                Ok(_) => {}
                Err(e) => panic!("not well-formed: {e}"),
            }
        }
        out
    }

    fn attr<'a>(a: &'a [(String, String)], k: &str) -> &'a str {
        a.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str()).unwrap_or_else(|| panic!("no {k} in {a:?}"))
    }

    /// The objects of an RSI object file: (type, type id, id, [(param name, param id, value)],
    /// [(input index, source, source output index)]).
    #[allow(clippy::type_complexity)]
    fn objects(xml: &str, rsi4: bool) -> Vec<(String, u32, String, Vec<(String, u32, String)>, Vec<(u32, String, u32)>)> {
        let (obj, type_id, id, param_id, out_obj) = if rsi4 {
            ("RsiObject", "ObjTypeId", "ObjId", "ParamId", "OutObjId")
        } else {
            ("RSIObject", "ObjTypeID", "ObjID", "ParamID", "OutObjID")
        };
        // Split the file per object, then read each one's parameters and inputs.
        let mut out = Vec::new();
        let open = format!("<{obj} ");
        for chunk in xml.split(&open).skip(1) {
            let text = format!("{open}{chunk}");
            let text = &text[..text.find(&format!("</{obj}>")).unwrap() + obj.len() + 3];
            let head = &elements(text, obj)[0];
            let params = elements(text, "Parameter")
                .iter()
                .map(|p| (attr(p, "Name").to_string(), attr(p, param_id).parse().unwrap(), attr(p, "ParamValue").to_string()))
                .collect();
            let inputs = elements(text, "Input")
                .iter()
                .map(|i| (attr(i, "InIdx").parse().unwrap(), attr(i, out_obj).to_string(), attr(i, "OutIdx").parse().unwrap()))
                .collect();
            out.push((attr(head, "ObjType").to_string(), attr(head, type_id).parse().unwrap(), attr(head, id).to_string(), params, inputs));
        }
        out
    }

    fn file(c: Controller, name: &str) -> String {
        files(&Model::kr500(), c, &RobotConfigOptions::default()).into_iter().find(|(n, _)| *n == name).unwrap().1
    }

    #[test]
    fn every_rsi_object_has_kuka_s_type_id_and_parameter_ids() {
        for (c, name, rsi4, reference, base) in
            [(Controller::KrC4, "regler_rsi.rsix", true, &REF_4X, 0u32), (Controller::KrC4Rsi3, "regler_rsi.rsi.xml", false, &REF_3X, 1u32)]
        {
            let obs = objects(&file(c, name), rsi4);
            assert_eq!(obs.len(), 4, "{name}");
            for (kind, type_id, params) in reference {
                let ob = obs.iter().find(|o| o.0 == *kind).unwrap_or_else(|| panic!("{name}: no {kind}"));
                assert_eq!(ob.1, *type_id, "{name}: {kind}'s ObjTypeID");
                let got: Vec<(&str, u32)> = ob.3.iter().map(|(n, i, _)| (n.as_str(), *i)).collect();
                assert_eq!(&got[..], *params, "{name}: {kind}'s parameter ids");
            }
            let ethernet = &obs.iter().find(|o| o.1 == 64).unwrap().2;
            // Stop: Mode 4 (ExitMoveCorr), fed by the Ethernet object's first output (Stop).
            let stop = obs.iter().find(|o| o.1 == 18).unwrap();
            assert!(stop.3.iter().any(|(n, _, v)| n == "Mode" && v == "4"), "{name}");
            assert_eq!(stop.4, vec![(base, ethernet.clone(), base)], "{name}: Stop's input");
            // AxisCorr: input k from the Ethernet output after Stop's.
            let corr = obs.iter().find(|o| o.1 == 33).unwrap();
            let want: Vec<(u32, String, u32)> = (0..6).map(|k| (base + k, ethernet.clone(), base + k + 1)).collect();
            assert_eq!(corr.4, want, "{name}: AxisCorr's inputs");
            // The late-packet limit, and the static correction limits: ± the width of each
            // range (A1 [-133°, 133°]: 266°; A3 [-30°, 78°]: 108°; A4 [-350°, 350°]: 700°).
            let eth = obs.iter().find(|o| o.1 == 64).unwrap();
            assert!(eth.3.iter().any(|(n, _, v)| n == "Timeout" && v == "100"), "{name}");
            assert!(eth.3.iter().any(|(n, _, v)| n == "ConfigFile" && v == "regler_rsi_ethernet.xml"));
            let value = |p: &str| corr.3.iter().find(|(n, _, _)| n == p).unwrap().2.clone();
            assert_eq!(
                (value("LowerLimA1"), value("UpperLimA1"), value("UpperLimA3"), value("UpperLimA4")),
                ("-266".into(), "266".into(), "108".into(), "700".into())
            );
        }
    }

    #[test]
    fn the_rsi_3_editor_files_hold_the_signal_flow_of_the_object_file() {
        // regler_rsi.rsi (RSI Visual's model) has the objects, parameters (value and id) and
        // links of regler_rsi.rsi.xml, with the ports KUKA's blueprint names; every connector
        // of regler_rsi.rsi.diagram joins two port shapes drawn there, one per link.
        let xml = objects(&file(Controller::KrC4Rsi3, "regler_rsi.rsi.xml"), false);
        let rsi = file(Controller::KrC4Rsi3, "regler_rsi.rsi");
        let diagram = file(Controller::KrC4Rsi3, "regler_rsi.rsi.diagram");
        let els = elements(&rsi, "rSIElement");
        assert_eq!(els.len(), xml.len());
        let mut links = 0;
        for (kind, type_id, id, params, inputs) in &xml {
            let e = els.iter().find(|e| attr(e, "name") == id).unwrap_or_else(|| panic!("no {id} in the .rsi"));
            assert_eq!((attr(e, "objType"), attr(e, "objTypeID")), (kind.as_str(), type_id.to_string().as_str()));
            let text = &rsi[rsi.find(&format!("name=\"{id}\"")).unwrap()..];
            let text = &text[..text.find("</rSIElement>").unwrap()];
            let ps = elements(text, "rSIParameter");
            assert_eq!(ps.len(), params.len(), "{id}");
            for (n, pid, v) in params {
                let q = ps.iter().find(|q| attr(q, "name") == n).unwrap_or_else(|| panic!("{id}: no {n}"));
                assert_eq!((attr(q, "value"), attr(q, "index")), (v.as_str(), pid.to_string().as_str()), "{id}.{n}");
            }
            let sources: Vec<String> = elements(text, "rSIOutPortMoniker").iter().map(|m| attr(m, "name").to_string()).collect();
            let want: Vec<String> = inputs.iter().map(|(_, src, out)| format!("//{src}/Out{out}")).collect();
            assert_eq!(sources, want, "{id}: links");
            links += inputs.len();
        }
        // Stop's one input, and AxisCorr's six.
        assert_eq!(links, 7);
        assert!(rsi.contains(
            "<rSIInPort name=\"In1\" mandatory=\"false\">\n          <source>\n            <rSIOutPortMoniker name=\"//ETHERNET1/Out1\" />"
        ));
        let shapes: Vec<String> =
            ["rSIInPortShape", "rSIOutPortShape"].iter().flat_map(|t| elements(&diagram, t)).map(|s| attr(&s, "Id").to_string()).collect();
        let connectors = elements(&diagram, "rSISignalConnector");
        assert_eq!(connectors.len(), links);
        let ends: Vec<String> = ["rSIInPortShapeMoniker", "rSIOutPortShapeMoniker"]
            .iter()
            .flat_map(|t| elements(&diagram, t))
            .map(|s| attr(&s, "Id").to_string())
            .collect();
        assert_eq!(ends.len(), 2 * links);
        for e in &ends {
            assert!(shapes.contains(e), "a connector end {e} with no port shape");
        }
        let mut unique = shapes.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), shapes.len(), "shape ids are unique");
        for ob in ["ETHERNET1", "STOP1", "AXISCORR1", "AXISCORRMON1"] {
            assert!(diagram.contains(&format!("<rSIElementMoniker name=\"//{ob}\" />")), "{ob}");
        }
    }

    #[test]
    fn the_ethernet_configuration_has_kuka_s_element_types() {
        let eth = file(Controller::KrC4, "regler_rsi_ethernet.xml");
        assert_eq!(eth, file(Controller::KrC4Rsi3, "regler_rsi_ethernet.xml"), "one Ethernet file for both RSI versions");
        let els = elements(&eth, "ELEMENT");
        for (tag, ty, indx) in REF_ETHERNET {
            let e = els.iter().find(|e| attr(e, "TAG") == tag).unwrap_or_else(|| panic!("no {tag}"));
            assert_eq!((attr(e, "TYPE"), attr(e, "INDX")), (ty, indx), "{tag}");
        }
        let ak6 = els.iter().find(|e| attr(e, "TAG") == "AK.A6").unwrap();
        assert_eq!((attr(ak6, "TYPE"), attr(ak6, "INDX")), ("DOUBLE", "7"));
        // Every correction holds its last value when a reply is missing.
        for i in 1..=6 {
            let e = els.iter().find(|e| attr(e, "TAG") == format!("AK.A{i}")).unwrap();
            assert_eq!(attr(e, "HOLDON"), "1");
        }
    }

    #[test]
    fn files_match_the_daemon_defaults_and_the_model() {
        let m = Model::kr500();
        let o = RobotConfigOptions::default();
        let p = ProtocolConfig::default();
        for c in [Controller::KrC4, Controller::KrC4Rsi3, Controller::KrC2] {
            let f = files(&m, c, &o);
            let eth = &f.iter().find(|(n, _)| *n == "regler_rsi_ethernet.xml").unwrap().1;
            assert!(eth.contains("<PORT>59152</PORT>"));
            assert!(eth.contains(&format!("<SENTYPE>{}</SENTYPE>", p.sen_type)));
            assert!(eth.contains(&format!("TAG=\"DEF_{}\"", p.measured_tag)));
            for i in 1..=6 {
                assert!(eth.contains(&format!("TAG=\"{}.A{i}\"", p.correction_tag)));
            }
            assert!(eth.contains(&format!("TAG=\"{}\"", p.stop_tag.as_deref().unwrap())));
            // Well-formed XML.
            for (name, text) in &f {
                if name.ends_with(".xml") || name.ends_with(".rsix") || name.ends_with(".rsi") || name.ends_with(".diagram") {
                    elements(text, "none");
                }
            }
            let krl = &f.iter().find(|(n, _)| *n == "regler_rsi.src").unwrap().1;
            // The start pose is the model's centre pose, inside every range.
            assert!(m.within_range(&m.centres()));
            assert!(krl.contains("A2 -85"), "{krl}");
        }
    }

    #[test]
    fn the_kr_c4_program_narrows_the_limits_at_run_time_and_states_the_cycle() {
        for (c, corr) in [(Controller::KrC4, "AxisCorr_1"), (Controller::KrC4Rsi3, "AXISCORR1")] {
            let krl = file(c, "regler_rsi.src");
            // The model's ranges minus the actual start.
            assert!(krl.contains("lo = -133 - $AXIS_ACT_MEAS.A1\nhi = 133 - $AXIS_ACT_MEAS.A1"), "{krl}");
            assert!(krl.contains("lo = -30 - $AXIS_ACT_MEAS.A3\nhi = 78 - $AXIS_ACT_MEAS.A3"));
            assert!(krl.contains("lo = -350 - $AXIS_ACT_MEAS.A4\nhi = 350 - $AXIS_ACT_MEAS.A4"));
            for a in 1..=6 {
                for (obj, par) in [(corr, format!("LowerLimA{a}")), (corr, format!("UpperLimA{a}"))] {
                    let call = format!("ret = RSI_SETPUBLICPAR(CONTID, \"{obj}\", \"{par}\", ");
                    let at = krl.find(&call).unwrap_or_else(|| panic!("{c:?}: no {call}"));
                    // A refused parameter halts the program before RSI is on.
                    assert!(krl[at..].find("IF (ret <> RSIOK) THEN\n  HALT").unwrap() < krl[at..].find("\n\n").unwrap() + 60);
                    assert!(at < krl.find("RSI_ON(").unwrap(), "{par} is set before RSI_ON");
                }
            }
            // The monitor's bounds are not settable at run time (KUKA's RSIVisual blueprint,
            // kroshu/kuka-external-control-sdk rsi_ext_axis_example.rsix: AxisCorrMon MaxA1…
            // CanBeSetAtRuntime="false"; its rsi_helper.src sets only AxisCorr's limits).
            assert!(!krl.contains("\"MaxA"), "{c:?} sets a monitor bound at run time");
            assert!(krl.contains("RSI_ON(#ABSOLUTE, #IPO_FAST)"));
            assert!(krl.find("RSI_DELETE(CONTID)").unwrap() > krl.find("RSI_OFF()").unwrap());
        }
        // The software limit switches where the model has no range.
        let mut m = Model::kr500();
        m.joints[5].range = None;
        let krl = &files(&m, Controller::KrC4, &RobotConfigOptions::default())[2].1;
        assert!(krl.contains("lo = $SOFTN_END[6] - $AXIS_ACT_MEAS.A6\nhi = $SOFTP_END[6] - $AXIS_ACT_MEAS.A6"), "{krl}");
        // The 12 ms interpolation.
        let o = RobotConfigOptions { cycle: Cycle::Ipo, ..Default::default() };
        let krl = &files(&Model::kr500(), Controller::KrC4, &o)[2].1;
        assert!(krl.contains("RSI_ON(#ABSOLUTE, #IPO)") && krl.contains("12 ms"));
        assert!(file(Controller::KrC4, "regler_rsi.src").contains("RSI_CREATE(\"regler_rsi\","));
        assert!(file(Controller::KrC4Rsi3, "regler_rsi.src").contains("RSI_CREATE(\"regler_rsi.rsi\","));
    }

    #[test]
    fn the_shipped_files_are_the_generated_ones() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robot");
        let m = Model::kr500();
        for (dir, c) in [("kr-c4", Controller::KrC4), ("kr-c4-rsi3", Controller::KrC4Rsi3), ("kr-c2", Controller::KrC2)] {
            for (name, text) in files(&m, c, &RobotConfigOptions::default()) {
                let p = root.join(dir).join(name);
                let shipped = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                assert!(shipped == text, "{} differs from `regler robot-config --controller {dir}`", p.display());
            }
        }
    }

    #[test]
    fn the_late_packet_limit_is_below_the_session_gap() {
        assert!((RobotConfigOptions::default().max_late as u64) < crate::session::DEFAULT_GAP_CYCLES);
    }
}
