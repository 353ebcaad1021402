//! A small URDF reader: links with their visual and collision shapes, joints with origin, axis,
//! limits and mimic tags.
//!
//! XML is parsed by `roxmltree` (no_std + alloc). Everything else (`<inertial>`, `<material>`,
//! `<gazebo>`, `<transmission>`, ...) is skipped. Bad input gives an [`Error`] of kind
//! [`ErrorKind::Format`] (or [`ErrorKind::NonFinite`], [`ErrorKind::InvalidParameter`],
//! [`ErrorKind::Unsupported`]) whose message names the line, the element and the attribute.
//!
//! Conventions follow the URDF specification: a missing `<origin>` is the identity, `rpy` is
//! roll-pitch-yaw about fixed axes (`R = Rz(yaw) Ry(pitch) Rx(roll)`), a missing `<axis>` is
//! `(1, 0, 0)`, `revolute` and `prismatic` joints need a `<limit>` with `lower <= upper`.

use crate::error::{Error, ErrorKind, Result};
use crate::geometry::Pose;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use glam::{DQuat, DVec3, EulerRot};
use roxmltree::{Document, Node};
use serde::{Deserialize, Serialize};

/// A parsed robot description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Urdf {
    /// The `<robot name>`.
    pub name: String,
    /// Links in file order.
    pub links: Vec<Link>,
    /// Joints in file order.
    pub joints: Vec<Joint>,
}

/// A rigid body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Link {
    /// Link name.
    pub name: String,
    /// `<visual>` shapes, placed in the link frame.
    pub visuals: Vec<Shape>,
    /// `<collision>` shapes, placed in the link frame.
    pub collisions: Vec<Shape>,
}

/// A geometric primitive or mesh placed in a link frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Shape {
    /// Placement of the geometry in the link frame.
    pub origin: Pose,
    /// The geometry.
    pub geometry: Geometry,
}

/// URDF `<geometry>` contents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Geometry {
    /// A box centred on the origin with the given side lengths.
    Box {
        /// Side lengths along x, y, z.
        size: DVec3,
    },
    /// A cylinder along z centred on the origin.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Length along z.
        length: f64,
    },
    /// A sphere centred on the origin.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// A mesh file (`package://...` URI as written), scaled per axis.
    Mesh {
        /// File name or URI as written in the URDF.
        filename: String,
        /// Per-axis scale (1, 1, 1 when absent).
        scale: DVec3,
    },
}

/// Joint types.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointType {
    /// Rotation about the axis within limits.
    Revolute,
    /// Rotation about the axis without limits.
    Continuous,
    /// Translation along the axis within limits.
    Prismatic,
    /// No motion.
    Fixed,
    /// Six degrees of freedom (parsed, not supported by the kinematics).
    Floating,
    /// Planar motion (parsed, not supported by the kinematics).
    Planar,
}

impl JointType {
    /// The URDF spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            JointType::Revolute => "revolute",
            JointType::Continuous => "continuous",
            JointType::Prismatic => "prismatic",
            JointType::Fixed => "fixed",
            JointType::Floating => "floating",
            JointType::Planar => "planar",
        }
    }

    /// Whether the joint has one degree of freedom that the kinematics model.
    pub fn is_movable(self) -> bool {
        matches!(
            self,
            JointType::Revolute | JointType::Continuous | JointType::Prismatic
        )
    }
}

/// `<limit>`: position range (radians or metres), speed and effort bounds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limit {
    /// Lowest position.
    pub lower: f64,
    /// Highest position.
    pub upper: f64,
    /// Largest speed (rad/s or m/s).
    pub velocity: f64,
    /// Largest effort (N m or N).
    pub effort: f64,
}

/// `<mimic>`: this joint's position is `multiplier * q(joint) + offset`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mimic {
    /// The joint followed.
    pub joint: String,
    /// Gain.
    pub multiplier: f64,
    /// Offset (radians or metres).
    pub offset: f64,
}

/// A joint between a parent and a child link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// Joint name.
    pub name: String,
    /// Motion type.
    pub joint_type: JointType,
    /// Parent link name.
    pub parent: String,
    /// Child link name.
    pub child: String,
    /// Child frame in the parent frame at position 0.
    pub origin: Pose,
    /// Unit axis in the joint (child) frame.
    pub axis: DVec3,
    /// Limits (present for revolute and prismatic joints, optional otherwise).
    pub limit: Option<Limit>,
    /// Mimic relation, if any.
    pub mimic: Option<Mimic>,
}

impl Joint {
    /// The child-in-parent transform at joint position `q` (ignored by fixed joints).
    pub fn transform(&self, q: f64) -> Pose {
        motion(self.joint_type, self.origin, self.axis, q)
    }
}

/// `origin * motion(q)` for a joint of type `ty` about or along `axis`.
pub(crate) fn motion(ty: JointType, origin: Pose, axis: DVec3, q: f64) -> Pose {
    match ty {
        JointType::Revolute | JointType::Continuous => Pose {
            r: (origin.r * DQuat::from_axis_angle(axis, q)).normalize(),
            t: origin.t,
        },
        JointType::Prismatic => Pose {
            r: origin.r,
            t: origin.t + origin.r * (axis * q),
        },
        _ => origin,
    }
}

impl Urdf {
    /// Parse a URDF document.
    pub fn parse(xml: &str) -> Result<Urdf> {
        let doc = Document::parse(xml)
            .map_err(|e| Error::format(format!("URDF is not well-formed XML: {e}")))?;
        let robot = doc.root_element();
        if robot.tag_name().name() != "robot" {
            return Err(err_at(
                robot,
                format!(
                    "root element is <{}>, expected <robot>",
                    robot.tag_name().name()
                ),
            ));
        }
        let name = robot.attribute("name").unwrap_or("").to_string();
        let mut links: Vec<Link> = Vec::new();
        let mut joints: Vec<Joint> = Vec::new();
        for el in robot.children().filter(Node::is_element) {
            match el.tag_name().name() {
                "link" => {
                    let l = parse_link(el)?;
                    if links.iter().any(|o| o.name == l.name) {
                        return Err(err_at(el, format!("duplicate link '{}'", l.name)));
                    }
                    links.push(l);
                }
                "joint" => {
                    let j = parse_joint(el)?;
                    if joints.iter().any(|o| o.name == j.name) {
                        return Err(err_at(el, format!("duplicate joint '{}'", j.name)));
                    }
                    joints.push(j);
                }
                _ => {}
            }
        }
        let u = Urdf {
            name,
            links,
            joints,
        };
        u.check_structure(&doc)?;
        Ok(u)
    }

    /// Every joint's links exist, no link has two parents, mimic targets exist, and there is
    /// exactly one root (so the links form a tree).
    fn check_structure(&self, doc: &Document) -> Result<()> {
        let joint_nodes: Vec<Node> = doc
            .root_element()
            .children()
            .filter(|n| n.has_tag_name("joint"))
            .collect();
        for (i, j) in self.joints.iter().enumerate() {
            let node = joint_nodes.get(i).copied().unwrap_or(doc.root_element());
            for (what, l) in [("parent", &j.parent), ("child", &j.child)] {
                if self.link(l).is_none() {
                    return Err(err_at(
                        node,
                        format!("joint '{}': {what} link '{l}' is not defined", j.name),
                    ));
                }
            }
            if j.parent == j.child {
                return Err(err_at(
                    node,
                    format!("joint '{}': link '{}' is its own parent", j.name, j.child),
                ));
            }
            if let Some(o) = self.joints[..i].iter().find(|o| o.child == j.child) {
                return Err(err_at(
                    node,
                    format!(
                        "joint '{}': link '{}' already has parent joint '{}'",
                        j.name, j.child, o.name
                    ),
                ));
            }
            if let Some(m) = &j.mimic {
                match self.joint(&m.joint) {
                    None => {
                        return Err(err_at(
                            node,
                            format!(
                                "joint '{}': <mimic> joint '{}' is not defined",
                                j.name, m.joint
                            ),
                        ))
                    }
                    Some(t) if t.mimic.is_some() || !t.joint_type.is_movable() => {
                        return Err(Error::new(
                            ErrorKind::Unsupported,
                            format!(
                                "joint '{}': mimics '{}', which is itself a mimic or not movable",
                                j.name, m.joint
                            ),
                        ))
                    }
                    _ => {}
                }
            }
        }
        if self.links.is_empty() {
            return Err(Error::new(ErrorKind::Empty, "URDF has no <link>"));
        }
        self.root_link()?;
        // Cycle check: walking up from every link must reach the root within |links| steps.
        for l in &self.links {
            let mut cur = l.name.as_str();
            let mut steps = 0;
            while let Some(j) = self.parent_joint(cur) {
                cur = &j.parent;
                steps += 1;
                if steps > self.links.len() {
                    return Err(Error::format(format!(
                        "URDF joints form a cycle through link '{}'",
                        l.name
                    )));
                }
            }
        }
        Ok(())
    }

    /// The link named `name`.
    pub fn link(&self, name: &str) -> Option<&Link> {
        self.links.iter().find(|l| l.name == name)
    }

    /// The joint named `name`.
    pub fn joint(&self, name: &str) -> Option<&Joint> {
        self.joints.iter().find(|j| j.name == name)
    }

    /// The joint whose child is `link` (None for the root).
    pub fn parent_joint(&self, link: &str) -> Option<&Joint> {
        self.joints.iter().find(|j| j.child == link)
    }

    /// The one link that is no joint's child.
    pub fn root_link(&self) -> Result<&str> {
        let mut roots = self
            .links
            .iter()
            .filter(|l| self.parent_joint(&l.name).is_none());
        match (roots.next(), roots.next()) {
            (Some(r), None) => Ok(&r.name),
            (None, _) => Err(Error::format("URDF has no root link (joints form a cycle)")),
            (Some(a), Some(b)) => Err(Error::format(format!(
                "URDF has several root links ('{}', '{}'): links must form one tree",
                a.name, b.name
            ))),
        }
    }

    /// The joints from `base` down to `tip`, in order (empty when `base == tip`).
    pub fn path(&self, base: &str, tip: &str) -> Result<Vec<&Joint>> {
        for l in [base, tip] {
            if self.link(l).is_none() {
                return Err(Error::param(format!(
                    "link '{l}' is not in URDF '{}'",
                    self.name
                )));
            }
        }
        let mut out = Vec::new();
        let mut cur = tip;
        while cur != base {
            match self.parent_joint(cur) {
                Some(j) => {
                    out.push(j);
                    cur = &j.parent;
                }
                None => {
                    return Err(Error::param(format!(
                        "link '{tip}' is not below link '{base}' in URDF '{}'",
                        self.name
                    )))
                }
            }
            if out.len() > self.joints.len() {
                return Err(Error::format("URDF joints form a cycle"));
            }
        }
        out.reverse();
        Ok(out)
    }

    /// Pose of every link below `root` (root included, first) in the root frame, breadth
    /// first, for joint positions `values` (name, position): mimic joints follow their leader
    /// when not given and must agree with it (1e-9) when given; joints outside the subtree may
    /// be left out).
    pub fn link_poses(&self, root: &str, values: &[(&str, f64)]) -> Result<Vec<(String, Pose)>> {
        if self.link(root).is_none() {
            return Err(Error::param(format!(
                "link '{root}' is not in URDF '{}'",
                self.name
            )));
        }
        for (n, _) in values {
            match self.joint(n) {
                None => {
                    return Err(Error::param(format!(
                        "joint '{n}' is not in URDF '{}'",
                        self.name
                    )))
                }
                Some(j) if !j.joint_type.is_movable() => {
                    return Err(Error::param(format!(
                        "joint '{n}' is {} and takes no position",
                        j.joint_type.as_str()
                    )))
                }
                _ => {}
            }
        }
        let mut out: Vec<(String, Pose)> = alloc::vec![(root.to_string(), Pose::IDENTITY)];
        let mut i = 0;
        while i < out.len() {
            let (parent, pp) = (out[i].0.clone(), out[i].1);
            for j in self.joints.iter().filter(|j| j.parent == parent) {
                let q = self.position_of(j, values)?;
                out.push((j.child.clone(), pp.mul_pose(&j.transform(q))));
            }
            i += 1;
        }
        Ok(out)
    }

    fn position_of(&self, j: &Joint, values: &[(&str, f64)]) -> Result<f64> {
        if matches!(j.joint_type, JointType::Floating | JointType::Planar) {
            return Err(Error::new(
                ErrorKind::Unsupported,
                format!(
                    "joint '{}': {} joints are not supported",
                    j.name,
                    j.joint_type.as_str()
                ),
            ));
        }
        if !j.joint_type.is_movable() {
            return Ok(0.0);
        }
        let find = |n: &str| -> Result<Option<f64>> {
            match values.iter().find(|(k, _)| *k == n) {
                Some((_, v)) if !v.is_finite() => Err(Error::new(
                    ErrorKind::NonFinite,
                    format!("joint '{n}': position {v} is not finite"),
                )),
                Some((_, v)) => Ok(Some(*v)),
                None => Ok(None),
            }
        };
        match &j.mimic {
            None => find(&j.name)?
                .ok_or_else(|| Error::param(format!("joint '{}' has no position", j.name))),
            Some(m) => {
                let lead = find(&m.joint)?.ok_or_else(|| {
                    Error::param(format!(
                        "joint '{}' mimics '{}', which has no position",
                        j.name, m.joint
                    ))
                })?;
                let v = m.multiplier * lead + m.offset;
                if let Some(g) = find(&j.name)? {
                    if (g - v).abs() > 1e-9 {
                        return Err(Error::new(
                            ErrorKind::Mismatch,
                            format!(
                                "joint '{}' = {g} disagrees with its mimic of '{}' ({v})",
                                j.name, m.joint
                            ),
                        ));
                    }
                }
                Ok(v)
            }
        }
    }
}

/// An error at `node`: "URDF line L: <tag name='...'>: message".
fn err_at(node: Node, msg: impl core::fmt::Display) -> Error {
    let pos = node.document().text_pos_at(node.range().start);
    let tag = node.tag_name().name();
    let who = match node.attribute("name") {
        Some(n) => format!("<{tag} name='{n}'>"),
        None => match node
            .ancestors()
            .find(|a| a.is_element() && a.has_attribute("name"))
        {
            Some(a) => format!(
                "<{} name='{}'> <{tag}>",
                a.tag_name().name(),
                a.attribute("name").unwrap_or("")
            ),
            None => format!("<{tag}>"),
        },
    };
    Error::format(format!("URDF line {}: {who}: {msg}", pos.row))
}

fn attr<'a>(node: Node<'a, '_>, name: &str) -> Result<&'a str> {
    node.attribute(name)
        .ok_or_else(|| err_at(node, format!("missing attribute '{name}'")))
}

fn child<'a, 'i>(node: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    node.children().find(|n| n.has_tag_name(tag))
}

fn number(node: Node, name: &str, s: &str) -> Result<f64> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| err_at(node, format!("attribute '{name}': '{s}' is not a number")))?;
    if !v.is_finite() {
        return Err(Error::new(
            ErrorKind::NonFinite,
            err_at(node, format!("attribute '{name}': {s} is not finite")).message(),
        ));
    }
    Ok(v)
}

fn num_attr(node: Node, name: &str, default: Option<f64>) -> Result<f64> {
    match (node.attribute(name), default) {
        (Some(s), _) => number(node, name, s),
        (None, Some(d)) => Ok(d),
        (None, None) => Err(err_at(node, format!("missing attribute '{name}'"))),
    }
}

fn vec3_attr(node: Node, name: &str, default: DVec3) -> Result<DVec3> {
    let Some(s) = node.attribute(name) else {
        return Ok(default);
    };
    let mut v = [0.0; 3];
    let mut n = 0;
    for w in s.split_ascii_whitespace() {
        if n == 3 {
            return Err(err_at(
                node,
                format!("attribute '{name}': expected 3 numbers, got '{s}'"),
            ));
        }
        v[n] = number(node, name, w)?;
        n += 1;
    }
    if n != 3 {
        return Err(err_at(
            node,
            format!("attribute '{name}': expected 3 numbers, got '{s}'"),
        ));
    }
    Ok(DVec3::from_array(v))
}

/// The `<origin>` child of `node` (identity when absent).
fn origin(node: Node) -> Result<Pose> {
    match child(node, "origin") {
        None => Ok(Pose::IDENTITY),
        Some(o) => {
            let xyz = vec3_attr(o, "xyz", DVec3::ZERO)?;
            let rpy = vec3_attr(o, "rpy", DVec3::ZERO)?;
            Ok(Pose::new(rpy_quat(rpy), xyz))
        }
    }
}

/// URDF roll-pitch-yaw: `Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn rpy_quat(rpy: DVec3) -> DQuat {
    DQuat::from_euler(EulerRot::ZYX, rpy.z, rpy.y, rpy.x)
}

fn positive(node: Node, name: &str, v: f64) -> Result<f64> {
    if v > 0.0 {
        Ok(v)
    } else {
        Err(Error::new(
            ErrorKind::InvalidParameter,
            err_at(node, format!("attribute '{name}' must be > 0, got {v}")).message(),
        ))
    }
}

fn parse_shape(node: Node) -> Result<Shape> {
    let origin = origin(node)?;
    let g = child(node, "geometry").ok_or_else(|| err_at(node, "missing <geometry>"))?;
    let Some(shape) = g.children().find(Node::is_element) else {
        return Err(err_at(g, "empty <geometry>"));
    };
    let geometry = match shape.tag_name().name() {
        "box" => {
            let size = vec3_attr(shape, "size", DVec3::NAN)?;
            if size.is_nan() {
                return Err(err_at(shape, "missing attribute 'size'"));
            }
            if !size.cmpgt(DVec3::ZERO).all() {
                return Err(Error::new(
                    ErrorKind::InvalidParameter,
                    err_at(shape, format!("attribute 'size' must be > 0, got {size}")).message(),
                ));
            }
            Geometry::Box { size }
        }
        "cylinder" => Geometry::Cylinder {
            radius: positive(shape, "radius", num_attr(shape, "radius", None)?)?,
            length: positive(shape, "length", num_attr(shape, "length", None)?)?,
        },
        "sphere" => Geometry::Sphere {
            radius: positive(shape, "radius", num_attr(shape, "radius", None)?)?,
        },
        "mesh" => Geometry::Mesh {
            filename: attr(shape, "filename")?.to_string(),
            scale: vec3_attr(shape, "scale", DVec3::ONE)?,
        },
        other => {
            return Err(Error::new(
                ErrorKind::Unsupported,
                err_at(shape, format!("geometry <{other}> is not supported")).message(),
            ))
        }
    };
    Ok(Shape { origin, geometry })
}

fn parse_link(node: Node) -> Result<Link> {
    let name = attr(node, "name")?.to_string();
    let mut visuals = Vec::new();
    let mut collisions = Vec::new();
    for c in node.children().filter(Node::is_element) {
        match c.tag_name().name() {
            "visual" => {
                visuals.push(parse_shape(c).map_err(|e| e.context(format!("link '{name}'")))?)
            }
            "collision" => {
                collisions.push(parse_shape(c).map_err(|e| e.context(format!("link '{name}'")))?)
            }
            _ => {}
        }
    }
    Ok(Link {
        name,
        visuals,
        collisions,
    })
}

fn parse_joint(node: Node) -> Result<Joint> {
    let name = attr(node, "name")?.to_string();
    let ty = attr(node, "type")?;
    let joint_type = match ty {
        "revolute" => JointType::Revolute,
        "continuous" => JointType::Continuous,
        "prismatic" => JointType::Prismatic,
        "fixed" => JointType::Fixed,
        "floating" => JointType::Floating,
        "planar" => JointType::Planar,
        other => {
            return Err(err_at(
                node,
                format!("attribute 'type': unknown joint type '{other}'"),
            ))
        }
    };
    let link_of = |tag: &str| -> Result<String> {
        let c = child(node, tag).ok_or_else(|| err_at(node, format!("missing <{tag}>")))?;
        Ok(attr(c, "link")?.to_string())
    };
    let parent = link_of("parent")?;
    let child_link = link_of("child")?;
    let origin = origin(node)?;
    let axis = match child(node, "axis") {
        None => DVec3::X,
        Some(a) => {
            let v = vec3_attr(a, "xyz", DVec3::X)?;
            let n = v.length();
            if n < 1e-9 {
                return Err(Error::new(
                    ErrorKind::InvalidParameter,
                    err_at(a, "attribute 'xyz': the axis is zero").message(),
                ));
            }
            v / n
        }
    };
    let limit = match child(node, "limit") {
        None => {
            if matches!(joint_type, JointType::Revolute | JointType::Prismatic) {
                return Err(err_at(
                    node,
                    format!("a {ty} joint needs a <limit> element"),
                ));
            }
            None
        }
        Some(l) => {
            let lower = num_attr(l, "lower", Some(0.0))?;
            let upper = num_attr(l, "upper", Some(0.0))?;
            // The specification requires effort and velocity; many files omit them.
            let velocity = num_attr(l, "velocity", Some(0.0))?;
            let effort = num_attr(l, "effort", Some(0.0))?;
            if lower > upper {
                return Err(Error::new(
                    ErrorKind::InvalidParameter,
                    err_at(l, format!("lower = {lower} > upper = {upper}")).message(),
                ));
            }
            if velocity < 0.0 || effort < 0.0 {
                return Err(Error::new(
                    ErrorKind::InvalidParameter,
                    err_at(l, "velocity and effort must be >= 0").message(),
                ));
            }
            Some(Limit {
                lower,
                upper,
                velocity,
                effort,
            })
        }
    };
    let mimic = match child(node, "mimic") {
        None => None,
        Some(m) => Some(Mimic {
            joint: attr(m, "joint")?.to_string(),
            multiplier: num_attr(m, "multiplier", Some(1.0))?,
            offset: num_attr(m, "offset", Some(0.0))?,
        }),
    };
    Ok(Joint {
        name,
        joint_type,
        parent,
        child: child_link,
        origin,
        axis,
        limit,
        mimic,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINI: &str = r#"<robot name="mini">
      <link name="a"/>
      <link name="b"><collision><origin xyz="0 0 0.1"/><geometry><box size="0.1 0.2 0.3"/></geometry></collision></link>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="0 0 1" rpy="0 0 1.5707963267948966"/><axis xyz="0 0 2"/>
        <limit lower="-1" upper="1" velocity="2" effort="3"/></joint>
    </robot>"#;

    #[test]
    fn parses_a_small_robot() {
        let u = Urdf::parse(MINI).unwrap();
        assert_eq!(u.name, "mini");
        assert_eq!(u.root_link().unwrap(), "a");
        let j = u.joint("j").unwrap();
        assert_eq!(j.axis, DVec3::Z);
        assert_eq!(j.limit.unwrap().effort, 3.0);
        let p = j.origin.transform_point(DVec3::X);
        assert!((p - DVec3::new(0.0, 1.0, 1.0)).length() < 1e-12);
        assert_eq!(
            u.link("b").unwrap().collisions[0].geometry,
            Geometry::Box {
                size: DVec3::new(0.1, 0.2, 0.3)
            }
        );
        let poses = u.link_poses("a", &[("j", 0.5)]).unwrap();
        assert_eq!(poses.len(), 2);
        assert!(
            (poses[1].1.angle_to(&Pose::IDENTITY) - (0.5 + core::f64::consts::FRAC_PI_2)).abs()
                < 1e-12
        );
    }

    fn fails(xml: &str, kind: ErrorKind, needle: &str) {
        let e = Urdf::parse(xml).unwrap_err();
        assert_eq!(e.kind(), kind, "{e}");
        assert!(e.message().contains(needle), "'{needle}' not in '{e}'");
    }

    #[test]
    fn bad_input_says_where() {
        fails("<robot><link name='a'>", ErrorKind::Format, "XML");
        fails("<robt/>", ErrorKind::Format, "expected <robot>");
        fails(
            &MINI.replace("xyz=\"0 0 1\"", "xyz=\"0 0\""),
            ErrorKind::Format,
            "attribute 'xyz': expected 3 numbers",
        );
        fails(
            &MINI.replace("upper=\"1\"", "upper=\"x\""),
            ErrorKind::Format,
            "'upper'",
        );
        fails(
            &MINI.replace("upper=\"1\"", "upper=\"-2\""),
            ErrorKind::InvalidParameter,
            "lower",
        );
        fails(
            &MINI.replace("revolute", "rotary"),
            ErrorKind::Format,
            "unknown joint type 'rotary'",
        );
        fails(
            &MINI.replace("<child link=\"b\"/>", "<child link=\"c\"/>"),
            ErrorKind::Format,
            "child link 'c'",
        );
        fails(
            &MINI.replace("0 0 2", "0 0 0"),
            ErrorKind::InvalidParameter,
            "axis is zero",
        );
        fails(
            &MINI.replace("0 0 2", "0 0 NaN"),
            ErrorKind::NonFinite,
            "xyz",
        );
        fails(
            &MINI.replace("<box size=\"0.1 0.2 0.3\"/>", "<box/>"),
            ErrorKind::Format,
            "'size'",
        );
        fails(
            &MINI.replace("<link name=\"a\"/>", "<link name=\"a\"/><link name=\"b\"/>"),
            ErrorKind::Format,
            "duplicate link 'b'",
        );
        fails(
            &MINI.replace(
                "<limit lower=\"-1\" upper=\"1\" velocity=\"2\" effort=\"3\"/>",
                "",
            ),
            ErrorKind::Format,
            "needs a <limit>",
        );
        // Line numbers and the enclosing element: the bad <origin> is on line 5.
        let e = Urdf::parse(&MINI.replace("rpy=\"0 0 1.5707963267948966\"", "rpy=\"a b c\""))
            .unwrap_err();
        assert!(
            e.message()
                .contains("line 5: <joint name='j'> <origin>: attribute 'rpy'"),
            "{e}"
        );
    }
}
