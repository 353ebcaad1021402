//! Grasp examples (paper III-A): object, object pose, wrist pose, preshape.

use crate::error::{Error, ErrorKind, Result};
use crate::geometry::Pose;
use alloc::string::String;
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// The hand preshape set before closing (paper Fig. 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preshape {
    /// Knuckle at 0: two fingers side by side facing the thumb.
    Parallel,
    /// Knuckle at 60 degrees: three fingers 120 degrees apart.
    Cylindric,
}

/// Which part of the fingers holds the object: the clusters of the learning are made per
/// preshape *and* grip ([`crate::learn`]), because the part cut around a fingertip pinch can
/// look like one cut around a wrapping grasp (a box top's edge, a box side's edge: the
/// dissimilarity is pose-robust) while the hand sits quite differently on it.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Grip {
    /// The object lies between the pads where they meet when closing (the paper's demos:
    /// side grasps, grasps across boxes, top grasps on caps).
    #[default]
    Pads,
    /// A fingertip pinch: the open fingers straddle a low object (a box lying flat, a can on
    /// its side) and their tips close on it above the table.
    Tips,
}

impl Grip {
    /// Both grips, in a fixed order.
    pub const ALL: [Grip; 2] = [Grip::Pads, Grip::Tips];

    /// Whether this is the default grip ([`Grip::Pads`]; for serde's skip).
    pub fn is_pads(&self) -> bool {
        *self == Grip::Pads
    }
}

impl Preshape {
    /// Both preshapes, in a fixed order.
    pub const ALL: [Preshape; 2] = [Preshape::Parallel, Preshape::Cylindric];

    /// `"parallel"` or `"cylindric"`.
    pub fn name(self) -> &'static str {
        match self {
            Preshape::Parallel => "parallel",
            Preshape::Cylindric => "cylindric",
        }
    }

    /// Same as [`Preshape::name`].
    pub fn as_str(self) -> &'static str {
        self.name()
    }

    /// Parse `"parallel"` or `"cylindric"`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "parallel" => Ok(Preshape::Parallel),
            "cylindric" => Ok(Preshape::Cylindric),
            _ => Err(Error::param(alloc::format!(
                "unknown preshape {s:?} (expected parallel or cylindric)"
            ))),
        }
    }
}

impl core::str::FromStr for Preshape {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Preshape::parse(s)
    }
}

/// One demonstrated grasp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Demo {
    /// Identifier, unique within a demo file.
    pub id: String,
    /// Path of the object mesh, relative to the demo file.
    pub object: String,
    /// Pose of the object (mesh coordinates to world).
    pub object_pose: Pose,
    /// Pose of the hand frame `sdh_palm_link` in the world.
    pub wrist_pose: Pose,
    /// Preshape before closing.
    pub preshape: Preshape,
    /// Which part of the fingers holds the object (default: the pads).
    #[serde(default, skip_serializing_if = "Grip::is_pads")]
    pub grip: Grip,
    /// How far the fingers were opened at the preshape, radians (default: the standard
    /// [`DEFAULT_OPENING`](crate::kinematics::sdh::DEFAULT_OPENING), 30 degrees; a pinch
    /// across a box wider than the standard fingers span is demonstrated wider).
    #[serde(
        default = "default_opening",
        skip_serializing_if = "is_default_opening"
    )]
    pub opening: f64,
    /// Free text (how the grasp was placed).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub note: String,
}

/// The standard preshape opening (for serde's default): 30 degrees.
pub fn default_opening() -> f64 {
    crate::kinematics::sdh::DEFAULT_OPENING
}

/// Whether `o` is the standard opening (for serde's skip).
pub fn is_default_opening(o: &f64) -> bool {
    *o == crate::kinematics::sdh::DEFAULT_OPENING
}

impl Demo {
    /// Object mesh coordinates to hand coordinates: `wrist^-1 * object_pose`.
    pub fn object_in_hand(&self) -> Pose {
        self.wrist_pose.inverse().mul_pose(&self.object_pose)
    }
}

/// A demo file: `{"format": "protograsp-demos", "version": 1, "demos": [...]}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemoSet {
    /// Always `"protograsp-demos"`.
    pub format: String,
    /// Format version, [`DemoSet::VERSION`].
    pub version: u32,
    /// Where the grasps come from.
    #[serde(default)]
    pub provenance: String,
    /// The demos.
    pub demos: Vec<Demo>,
}

impl DemoSet {
    /// Current format version.
    pub const VERSION: u32 = 1;
    /// Format tag.
    pub const FORMAT: &'static str = "protograsp-demos";

    /// Parse and check a demo file.
    pub fn from_json(s: &str) -> Result<Self> {
        let d: DemoSet =
            serde_json::from_str(s).map_err(|e| Error::format(alloc::format!("demo file: {e}")))?;
        if d.format != Self::FORMAT {
            return Err(Error::format(alloc::format!(
                "demo file: format is {:?}, expected {:?}",
                d.format,
                Self::FORMAT
            )));
        }
        if d.version != Self::VERSION {
            return Err(Error::new(
                ErrorKind::Version,
                alloc::format!(
                    "demo file version {} (this build reads {})",
                    d.version,
                    Self::VERSION
                ),
            ));
        }
        if d.demos.is_empty() {
            return Err(Error::new(ErrorKind::Empty, "demo file has no demo"));
        }
        for (i, a) in d.demos.iter().enumerate() {
            if d.demos[..i].iter().any(|b| b.id == a.id) {
                return Err(Error::format(alloc::format!(
                    "demo id {:?} appears twice",
                    a.id
                )));
            }
            crate::kinematics::sdh::check_opening(a.opening)
                .map_err(|e| Error::param(alloc::format!("demo {:?}: {e}", a.id)))?;
        }
        Ok(d)
    }

    /// Serialise as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}
