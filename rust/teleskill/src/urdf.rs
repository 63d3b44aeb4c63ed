//! URDF loader for serial chains.
//!
//! A URDF describes a tree of links joined by joints (ROS `urdfdom` conventions: joint origin
//! `x_parent = R(rpy)·x_child + xyz`, inertia given in the `<inertial><origin>` frame). The
//! loader reduces the tree to the chain from the root link to a tip link:
//! - every joint on the root→tip path that is `revolute`, `continuous` or `prismatic` and not
//!   locked becomes a moving joint of the chain;
//! - every other joint (fixed ones, joints off the path, joints named in `locks`) is frozen at
//!   its lock value (default 0, or the mimic relation when it mimics a frozen joint), and the
//!   links behind it are merged into the body they hang from;
//! - a `mimic` joint on the path follows its leader's coordinate with multiplier and offset.
//!
//! Every link becomes a named [`Frame`], so FK of any link is available.

use crate::error::{Error, Result};
use crate::model::{joint_motion, Coordinate, Frame, Joint, JointKind, JointLimits, RobotModel, STANDARD_GRAVITY};
use crate::spatial::{rotation_from_rpy, Inertia, Pose};
use nalgebra::{Matrix3, Vector3};
use std::collections::HashMap;

/// How to reduce a URDF tree to a chain.
#[derive(Debug, Clone, Default)]
pub struct ChainOptions {
    /// Tip link (its frame becomes the model's tip frame).
    pub tip: String,
    /// Joints frozen at a value [rad or m]; joints off the chain that are not listed are frozen at 0.
    pub locks: Vec<(String, f64)>,
    /// Gravity in the base frame; `None` = (0, 0, −9.81) m/s².
    pub gravity: Option<Vector3<f64>>,
}

#[derive(Debug, Clone)]
struct UrdfLink {
    name: String,
    inertia: Inertia,
    /// Why the inertia is not physically valid, if it is not: an error when the link's mass
    /// reaches a moving body of the chain, a warning when it only adds to the fixed base.
    invalid_inertia: Option<Error>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum UrdfJointType {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
}

#[derive(Debug, Clone)]
struct UrdfJoint {
    name: String,
    kind: UrdfJointType,
    parent: String,
    child: String,
    origin: Pose,
    axis: Vector3<f64>,
    limits: JointLimits,
    mimic: Option<(String, f64, f64)>,
    /// A problem that matters only if the joint moves in the chain (unsupported type, missing
    /// or inverted limits): an error then, a warning when the joint is frozen.
    deferred: Option<Error>,
    /// The type is not one a serial chain can move (floating, planar, …): frozen off the path,
    /// an error on it.
    unsupported: bool,
}

fn urdf_err(element: impl Into<String>, reason: impl Into<String>) -> Error {
    Error::Urdf { element: element.into(), reason: reason.into() }
}

fn parse_numbers<const N: usize>(text: &str, element: &str, attr: &str) -> Result<[f64; N]> {
    let mut out = [0.0; N];
    let mut count = 0;
    for token in text.split_whitespace() {
        if count == N {
            return Err(urdf_err(element, format!("attribute {attr}=\"{text}\" has more than {N} numbers")));
        }
        let v: f64 = token
            .parse()
            .map_err(|_| urdf_err(element, format!("attribute {attr}=\"{text}\" is not numeric")))?;
        if !v.is_finite() {
            return Err(urdf_err(element, format!("attribute {attr}=\"{text}\" is not finite")));
        }
        out[count] = v;
        count += 1;
    }
    if count != N {
        return Err(urdf_err(element, format!("attribute {attr}=\"{text}\" needs {N} numbers")));
    }
    Ok(out)
}

fn number_attr(node: roxmltree::Node, attr: &str, element: &str, default: Option<f64>) -> Result<f64> {
    match node.attribute(attr) {
        Some(text) => Ok(parse_numbers::<1>(text, element, attr)?[0]),
        None => default.ok_or_else(|| urdf_err(element, format!("missing attribute {attr}"))),
    }
}

fn parse_origin(node: Option<roxmltree::Node>, element: &str) -> Result<Pose> {
    let Some(node) = node else { return Ok(Pose::identity()) };
    let xyz = match node.attribute("xyz") {
        Some(t) => parse_numbers::<3>(t, element, "xyz")?,
        None => [0.0; 3],
    };
    let rpy = match node.attribute("rpy") {
        Some(t) => parse_numbers::<3>(t, element, "rpy")?,
        None => [0.0; 3],
    };
    Ok(Pose::new(rotation_from_rpy(rpy[0], rpy[1], rpy[2]), Vector3::new(xyz[0], xyz[1], xyz[2])))
}

fn child<'a, 'i>(node: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    node.children().find(|c| c.is_element() && c.has_tag_name(tag))
}

fn parse_link(node: roxmltree::Node) -> Result<UrdfLink> {
    let name = node.attribute("name").ok_or_else(|| urdf_err("<link>", "missing attribute name"))?.to_string();
    let element = format!("link '{name}'");
    let inertia = match child(node, "inertial") {
        None => Inertia::zero(),
        Some(inertial) => {
            let origin = parse_origin(child(inertial, "origin"), &format!("{element} <inertial><origin>"))?;
            let mass_node =
                child(inertial, "mass").ok_or_else(|| urdf_err(&element, "<inertial> has no <mass>"))?;
            let mass = number_attr(mass_node, "value", &format!("{element} <mass>"), None)?;
            let el = format!("{element} <inertia>");
            let inode = child(inertial, "inertia").ok_or_else(|| urdf_err(&element, "<inertial> has no <inertia>"))?;
            let get = |a: &str| number_attr(inode, a, &el, Some(0.0));
            let (ixx, ixy, ixz, iyy, iyz, izz) = (get("ixx")?, get("ixy")?, get("ixz")?, get("iyy")?, get("iyz")?, get("izz")?);
            let local = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
            Inertia::new(mass, origin.p, origin.r * local * origin.r.transpose())
        }
    };
    let invalid_inertia = inertia.validate().err().map(|why| urdf_err(format!("{element} <inertial>"), why));
    Ok(UrdfLink { name, inertia, invalid_inertia })
}

fn parse_joint(node: roxmltree::Node) -> Result<UrdfJoint> {
    let name = node.attribute("name").ok_or_else(|| urdf_err("<joint>", "missing attribute name"))?.to_string();
    let element = format!("joint '{name}'");
    let kind = match node.attribute("type") {
        Some("revolute") => UrdfJointType::Revolute,
        Some("continuous") => UrdfJointType::Continuous,
        Some("prismatic") => UrdfJointType::Prismatic,
        Some("fixed") => UrdfJointType::Fixed,
        // frozen at its zero configuration unless the chain needs it to move (then an error)
        Some(_) => UrdfJointType::Fixed,
        None => return Err(urdf_err(&element, "missing attribute type")),
    };
    let mut deferred = match node.attribute("type") {
        Some(t @ ("revolute" | "continuous" | "prismatic" | "fixed")) => { let _ = t; None }
        Some(other) => Some(urdf_err(&element, format!("unsupported joint type '{other}' (serial chains take revolute, continuous, prismatic, fixed)"))),
        None => None,
    };
    let link_ref = |tag: &str| -> Result<String> {
        child(node, tag)
            .and_then(|n| n.attribute("link"))
            .map(str::to_string)
            .ok_or_else(|| urdf_err(&element, format!("missing <{tag} link=…>")))
    };
    let parent = link_ref("parent")?;
    let child_link = link_ref("child")?;
    let origin = parse_origin(child(node, "origin"), &format!("{element} <origin>"))?;
    let axis = match child(node, "axis").and_then(|a| a.attribute("xyz")) {
        Some(t) => {
            let a = parse_numbers::<3>(t, &format!("{element} <axis>"), "xyz")?;
            Vector3::new(a[0], a[1], a[2])
        }
        None => Vector3::new(1.0, 0.0, 0.0),
    };
    let moving = kind != UrdfJointType::Fixed;
    let axis = if moving {
        let n = axis.norm();
        if n < 1e-9 {
            return Err(urdf_err(format!("{element} <axis>"), "axis has zero length"));
        }
        axis / n
    } else {
        axis
    };
    let limits = match (kind, child(node, "limit")) {
        (UrdfJointType::Fixed, _) => JointLimits::UNLIMITED,
        (UrdfJointType::Continuous, limit) => {
            let el = format!("{element} <limit>");
            let (velocity, effort) = match limit {
                Some(l) => (number_attr(l, "velocity", &el, Some(f64::INFINITY))?, number_attr(l, "effort", &el, Some(f64::INFINITY))?),
                None => (f64::INFINITY, f64::INFINITY),
            };
            JointLimits { lower: f64::NEG_INFINITY, upper: f64::INFINITY, velocity, effort }
        }
        (_, None) => {
            deferred = deferred.or(Some(urdf_err(&element, "revolute and prismatic joints need a <limit>")));
            JointLimits::UNLIMITED
        }
        (_, Some(l)) => {
            let el = format!("{element} <limit>");
            let lim = JointLimits {
                lower: number_attr(l, "lower", &el, Some(0.0))?,
                upper: number_attr(l, "upper", &el, Some(0.0))?,
                velocity: number_attr(l, "velocity", &el, None)?,
                effort: number_attr(l, "effort", &el, None)?,
            };
            if lim.lower > lim.upper {
                deferred = deferred.or(Some(urdf_err(el, "lower limit is above upper limit")));
            }
            lim
        }
    };
    let mimic = match child(node, "mimic") {
        None => None,
        Some(m) => {
            let el = format!("{element} <mimic>");
            let leader = m.attribute("joint").ok_or_else(|| urdf_err(&el, "missing attribute joint"))?.to_string();
            Some((leader, number_attr(m, "multiplier", &el, Some(1.0))?, number_attr(m, "offset", &el, Some(0.0))?))
        }
    };
    let unsupported = !matches!(node.attribute("type"), Some("revolute" | "continuous" | "prismatic" | "fixed"));
    Ok(UrdfJoint { name, kind, parent, child: child_link, origin, axis, limits, mimic, deferred, unsupported })
}

/// Parses URDF text and reduces it to the chain described by `options`.
///
/// Errors name the offending element: malformed XML, a joint naming a missing link, a link
/// with two parents or a cycle, non-numeric or non-finite numbers, an inertia that is not
/// physically valid (negative mass, not symmetric positive semi-definite, triangle
/// inequality), an unknown tip or lock, or mimic relations that cannot be honoured.
pub fn load_chain(urdf: &str, options: &ChainOptions) -> Result<RobotModel> {
    load_chain_with_warnings(urdf, options).map(|(model, _)| model)
}

/// As [`load_chain`], also returning warnings about parts of the description that cannot affect
/// the reduced chain and were therefore ignored rather than refused: a link whose inertia is
/// not physically valid but hangs (through fixed or frozen joints) from the fixed base — e.g. a
/// 1 µg antenna with a rounded, slightly non-PSD tensor — and joints off the chain with an
/// unsupported type or missing limits (frozen at their zero or lock value). What the chain uses
/// is validated strictly: the same defects on a moving body or a moving joint are errors.
pub fn load_chain_with_warnings(urdf: &str, options: &ChainOptions) -> Result<(RobotModel, Vec<String>)> {
    let mut warnings = Vec::new();
    let doc = roxmltree::Document::parse(urdf).map_err(|e| urdf_err("document", format!("not well-formed XML: {e}")))?;
    let robot = doc.root_element();
    if !robot.has_tag_name("robot") {
        return Err(urdf_err("document", format!("root element is <{}>, expected <robot>", robot.tag_name().name())));
    }
    let robot_name = robot.attribute("name").unwrap_or("robot").to_string();

    let mut links: Vec<UrdfLink> = Vec::new();
    let mut link_index: HashMap<String, usize> = HashMap::new();
    let mut joints: Vec<UrdfJoint> = Vec::new();
    let mut joint_index: HashMap<String, usize> = HashMap::new();
    for node in robot.children().filter(|n| n.is_element()) {
        if node.has_tag_name("link") {
            let link = parse_link(node)?;
            if link_index.insert(link.name.clone(), links.len()).is_some() {
                return Err(urdf_err(format!("link '{}'", link.name), "defined twice"));
            }
            links.push(link);
        } else if node.has_tag_name("joint") {
            let joint = parse_joint(node)?;
            if joint_index.insert(joint.name.clone(), joints.len()).is_some() {
                return Err(urdf_err(format!("joint '{}'", joint.name), "defined twice"));
            }
            joints.push(joint);
        }
    }
    if links.is_empty() {
        return Err(urdf_err("<robot>", "no <link> elements"));
    }

    // Tree structure: each link has at most one parent joint.
    let mut parent_joint: Vec<Option<usize>> = vec![None; links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
    for (ji, j) in joints.iter().enumerate() {
        let p = *link_index
            .get(&j.parent)
            .ok_or_else(|| urdf_err(format!("joint '{}'", j.name), format!("parent link '{}' does not exist", j.parent)))?;
        let c = *link_index
            .get(&j.child)
            .ok_or_else(|| urdf_err(format!("joint '{}'", j.name), format!("child link '{}' does not exist", j.child)))?;
        if let Some(other) = parent_joint[c] {
            return Err(urdf_err(
                format!("joint '{}'", j.name),
                format!("link '{}' already has parent joint '{}' (a link may have only one parent)", j.child, joints[other].name),
            ));
        }
        parent_joint[c] = Some(ji);
        children[p].push(ji);
    }
    let roots: Vec<usize> = (0..links.len()).filter(|&l| parent_joint[l].is_none()).collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => return Err(urdf_err("<robot>", "no root link: the joints form a cycle")),
        many => {
            let names: Vec<&str> = many.iter().map(|&l| links[l].name.as_str()).collect();
            return Err(urdf_err("<robot>", format!("more than one root link ({}); the tree must be connected", names.join(", "))));
        }
    };

    // Path root → tip (walk up from the tip); a cycle shows up as a walk longer than the link count.
    let tip = *link_index
        .get(&options.tip)
        .ok_or_else(|| urdf_err(format!("tip '{}'", options.tip), "no link of that name"))?;
    let mut on_path = vec![false; joints.len()];
    let mut cursor = tip;
    let mut steps = 0;
    while let Some(j) = parent_joint[cursor] {
        on_path[j] = true;
        cursor = link_index[&joints[j].parent];
        steps += 1;
        if steps > links.len() {
            return Err(urdf_err(format!("link '{}'", links[tip].name), "the joints above it form a cycle"));
        }
    }
    if cursor != root {
        return Err(urdf_err(format!("tip '{}'", options.tip), "not connected to the root"));
    }

    let mut locked: HashMap<&str, f64> = HashMap::new();
    for (name, value) in &options.locks {
        let ji = *joint_index.get(name.as_str()).ok_or_else(|| urdf_err(format!("lock '{name}'"), "no joint of that name"))?;
        if !value.is_finite() {
            return Err(urdf_err(format!("lock '{name}'"), "lock value is not finite"));
        }
        if joints[ji].kind == UrdfJointType::Fixed {
            return Err(urdf_err(format!("lock '{name}'"), "joint is fixed; nothing to lock"));
        }
        locked.insert(name.as_str(), *value);
    }

    // Which joints move: on the path, not fixed, not locked, and (for mimic joints) following a moving leader.
    let is_free = |ji: usize| on_path[ji] && joints[ji].kind != UrdfJointType::Fixed && !locked.contains_key(joints[ji].name.as_str());
    // Resolve mimic chains: returns Ok(Some((leader, mult, off))) when the leader moves, Ok(None) if not a mimic.
    let resolve_mimic = |ji: usize| -> Result<Option<(usize, f64, f64)>> {
        let mut mult = 1.0;
        let mut off = 0.0;
        let mut cur = ji;
        let mut hops = 0;
        while let Some((leader, m, o)) = &joints[cur].mimic {
            let li = *joint_index
                .get(leader.as_str())
                .ok_or_else(|| urdf_err(format!("joint '{}' <mimic>", joints[cur].name), format!("leader joint '{leader}' does not exist")))?;
            // value(cur) = m·value(li) + o, so value(ji) = mult·(m·value(li) + o) + off
            off += mult * o;
            mult *= m;
            cur = li;
            hops += 1;
            if hops > joints.len() {
                return Err(urdf_err(format!("joint '{}' <mimic>", joints[ji].name), "mimic relations form a cycle"));
            }
        }
        Ok(if cur == ji { None } else { Some((cur, mult, off)) })
    };
    // Value of a frozen joint: its lock, else its mimic relation to a frozen leader, else 0.
    let frozen_value = |ji: usize| -> Result<f64> {
        if let Some(v) = locked.get(joints[ji].name.as_str()) {
            return Ok(*v);
        }
        match resolve_mimic(ji)? {
            Some((leader, m, o)) => {
                if is_free(leader) {
                    return Err(urdf_err(
                        format!("joint '{}' <mimic>", joints[ji].name),
                        format!("follows moving joint '{}' but is not on the chain; lock one of them", joints[leader].name),
                    ));
                }
                let lv = locked.get(joints[leader].name.as_str()).copied().unwrap_or(0.0);
                Ok(m * lv + o)
            }
            None => Ok(0.0),
        }
    };

    // Coordinates: free, non-mimic path joints in path order.
    let mut path_joints: Vec<usize> = Vec::new();
    let mut cursor = tip;
    while let Some(j) = parent_joint[cursor] {
        path_joints.push(j);
        cursor = link_index[&joints[j].parent];
    }
    path_joints.reverse();
    let mut coordinate_of: HashMap<usize, usize> = HashMap::new();
    let mut coordinates: Vec<Coordinate> = Vec::new();
    for &ji in &path_joints {
        if is_free(ji) && joints[ji].mimic.is_none() {
            coordinate_of.insert(ji, coordinates.len());
            coordinates.push(Coordinate { name: joints[ji].name.clone(), limits: joints[ji].limits });
        }
    }

    // Walk the tree from the root, assigning every link to a body and a placement in it.
    let mut chain: Vec<Joint> = Vec::new();
    let mut frames: Vec<Frame> = Vec::new();
    // (link, body, placement of the link in the body frame)
    let mut stack: Vec<(usize, Option<usize>, Pose)> = vec![(root, None, Pose::identity())];
    let mut body_inertia: Vec<Inertia> = Vec::new();
    let mut visited = vec![false; links.len()];
    while let Some((link, body, placement)) = stack.pop() {
        if visited[link] {
            return Err(urdf_err(format!("link '{}'", links[link].name), "reached twice: the joints form a cycle"));
        }
        visited[link] = true;
        frames.push(Frame { name: links[link].name.clone(), body, placement });
        match (body, &links[link].invalid_inertia) {
            (Some(_), Some(problem)) => return Err(problem.clone()),
            (None, Some(problem)) => warnings.push(format!("{problem} (ignored: the link is fixed to the base and cannot affect the chain)")),
            _ => {}
        }
        if let Some(b) = body {
            body_inertia[b] = body_inertia[b].combined(&links[link].inertia.transformed(&placement));
        }
        for &ji in &children[link] {
            let j = &joints[ji];
            let child_link = link_index[&j.child];
            let at_zero = placement.compose(&j.origin);
            let kind = match j.kind {
                UrdfJointType::Prismatic => JointKind::Prismatic,
                _ => JointKind::Revolute,
            };
            if let Some(problem) = &j.deferred {
                if is_free(ji) || (on_path[ji] && j.unsupported) {
                    return Err(problem.clone());
                }
                warnings.push(format!("{problem} (ignored: the joint is not a moving joint of the chain)"));
            }
            if is_free(ji) {
                let (coordinate, multiplier, offset) = match resolve_mimic(ji)? {
                    None => (coordinate_of[&ji], 1.0, 0.0),
                    Some((leader, m, o)) => {
                        if !is_free(leader) {
                            // Follows a frozen leader: it is frozen too.
                            let value = frozen_value(ji)?;
                            let moved = at_zero.compose(&joint_motion(kind, &j.axis, value));
                            stack.push((child_link, body, moved));
                            continue;
                        }
                        let c = *coordinate_of.get(&leader).ok_or_else(|| {
                            urdf_err(format!("joint '{}' <mimic>", j.name), format!("leader '{}' is itself a mimic joint", joints[leader].name))
                        })?;
                        (c, m, o)
                    }
                };
                let expected_parent = body.map_or(-1, |b| b as isize);
                if chain.len() as isize - 1 != expected_parent {
                    return Err(urdf_err(format!("joint '{}'", j.name), "chain bodies out of order"));
                }
                chain.push(Joint {
                    name: j.name.clone(),
                    kind,
                    placement: at_zero,
                    axis: j.axis,
                    coordinate,
                    multiplier,
                    offset,
                    inertia: Inertia::zero(),
                });
                body_inertia.push(Inertia::zero());
                stack.push((child_link, Some(chain.len() - 1), Pose::identity()));
            } else {
                let value = if j.kind == UrdfJointType::Fixed { 0.0 } else { frozen_value(ji)? };
                let moved = at_zero.compose(&joint_motion(kind, &j.axis, value));
                stack.push((child_link, body, moved));
            }
        }
    }
    for (joint, inertia) in chain.iter_mut().zip(body_inertia) {
        joint.inertia = inertia;
    }
    let gravity = options.gravity.unwrap_or(Vector3::new(0.0, 0.0, -STANDARD_GRAVITY));
    let model = RobotModel::new(robot_name, chain, coordinates, frames, &options.tip, gravity).map_err(|e| match e {
        Error::Model { reason } => urdf_err("<robot>", reason),
        other => other,
    })?;
    Ok((model, warnings))
}

/// Largest URDF file read (robot descriptions are kilobytes; a device or a wrong path such as
/// /dev/zero must give an error, not exhaust memory).
pub const MAX_URDF_BYTES: u64 = 64 << 20;

/// Reads a UTF-8 text file of at most `limit` bytes; a longer one is an error (InvalidData).
pub fn read_text_limited(path: &std::path::Path, limit: u64) -> std::io::Result<String> {
    use std::io::Read;
    let mut text = String::new();
    std::fs::File::open(path)?.take(limit + 1).read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(std::io::Error::new(std::io::ErrorKind::InvalidData, format!("larger than {limit} bytes")));
    }
    Ok(text)
}

/// Reads a URDF file and reduces it to a chain; I/O errors are reported as URDF errors on the document.
pub fn load_chain_file(path: &std::path::Path, options: &ChainOptions) -> Result<RobotModel> {
    load_chain_file_with_warnings(path, options).map(|(model, _)| model)
}

/// As [`load_chain_file`], with the warnings of [`load_chain_with_warnings`].
pub fn load_chain_file_with_warnings(path: &std::path::Path, options: &ChainOptions) -> Result<(RobotModel, Vec<String>)> {
    let text = read_text_limited(path, MAX_URDF_BYTES)
        .map_err(|e| urdf_err("document", format!("cannot read {}: {e}", path.display())))?;
    load_chain_with_warnings(&text, options)
}
