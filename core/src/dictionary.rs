//! The dictionary of prototypes (paper III-D, Fig. 4).
//!
//! Each cluster of part candidates is modelled as a Gaussian in the embedding; its prototype
//! is the member nearest the cluster mean. A [`Prototype`] carries its surface (points and
//! normals in the part frame), its grasp (the wrist pose `sdh_palm_link` in the part frame and
//! the preshape), the finger and palm boxes `B` of that grasp (part frame), and its provenance.
//! Serialised with serde: JSON for people ([`Dictionary::to_json`]), postcard for firmware and
//! the browser ([`Dictionary::to_postcard`]); both readers check the format tag and version.

use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{Obb, Pose};
use crate::grasp::Preshape;
use alloc::string::String;
use alloc::vec::Vec;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Format tag of dictionary files.
pub const FORMAT: &str = "protograsp-dictionary";
/// Current dictionary format version.
pub const VERSION: u32 = 1;

/// The grasp a prototype inherits from its demo.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    /// Pose of the hand frame `sdh_palm_link` in the part frame.
    pub wrist_in_part: Pose,
    /// Preshape before closing.
    pub preshape: Preshape,
}

/// Where a prototype comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// Index of the candidate chosen (into [`Dictionary::candidates`]).
    pub candidate: usize,
    /// Demo id of that candidate.
    pub demo: String,
    /// ROI name of that candidate.
    pub roi: String,
    /// Cluster label within its preshape.
    pub cluster: usize,
    /// All member candidates of the cluster.
    pub members: Vec<usize>,
    /// Demo ids of the members (sorted, unique).
    pub member_demos: Vec<String>,
    /// Mean and per-axis variance of the cluster in the first two embedding coordinates.
    pub mean2: [f64; 2],
    /// Variance of the cluster along the first two embedding coordinates.
    pub var2: [f64; 2],
}

/// A prototypical grasp-predicting part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prototype {
    /// Index in the dictionary.
    pub id: usize,
    /// Preshape of its grasp.
    pub preshape: Preshape,
    /// Grip of its demos (default: the pads).
    #[serde(default)]
    pub grip: crate::grasp::Grip,
    /// Preshape opening of its demo, radians (default: the standard 30 degrees): the fit keeps
    /// the fingers of this opening clear, and the preview opens at least this far.
    #[serde(default = "crate::grasp::default_opening")]
    pub opening: f64,
    /// Surface points in the part frame.
    pub points: Vec<DVec3>,
    /// Unit normals, one per point.
    pub normals: Vec<DVec3>,
    /// The grasp.
    pub grasp: Grasp,
    /// Finger and palm boxes of the grasp, in the part frame (`B` of Eq. 6).
    pub finger_boxes: Vec<Obb>,
    /// Where it comes from.
    pub provenance: Provenance,
}

/// Summary of one candidate (for plots and inspection).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateInfo {
    /// Demo id.
    pub demo: String,
    /// Object mesh path.
    pub object: String,
    /// ROI name.
    pub roi: String,
    /// Preshape.
    pub preshape: Preshape,
    /// Grip (default: the pads).
    #[serde(default)]
    pub grip: crate::grasp::Grip,
    /// Number of points.
    pub points: usize,
}

/// The embedding and clustering of one preshape's candidates (the paper's Fig. 4), of one
/// grip.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PreshapeEmbedding {
    /// Preshape.
    pub preshape: Preshape,
    /// Grip (default: the pads).
    #[serde(default)]
    pub grip: crate::grasp::Grip,
    /// Preshape opening of its demos, radians (default: the standard 30 degrees).
    #[serde(default = "crate::grasp::default_opening")]
    pub opening: f64,
    /// Candidate indices, in matrix order.
    pub candidates: Vec<usize>,
    /// Leading two embedding coordinates per candidate.
    pub coords: Vec<[f64; 2]>,
    /// Cluster label per candidate.
    pub labels: Vec<usize>,
    /// Number of clusters.
    pub k: usize,
    /// Leading eigenvalues of the Gram matrix K.
    pub eigenvalues: Vec<f64>,
    /// Dissimilarity matrix (row-major, candidates order).
    pub dissimilarities: Vec<f64>,
}

impl PreshapeEmbedding {
    /// What its candidates are, for titles (Fig. 4, the page's plots, `learn`'s summary):
    /// `"parallel preshape"`, `"parallel preshape, fingertip pinches"`,
    /// `"parallel preshape, fingertip pinches, opened 75 deg"`.
    pub fn group(&self) -> String {
        let g = match self.grip {
            crate::grasp::Grip::Pads => alloc::format!("{} preshape", self.preshape.name()),
            crate::grasp::Grip::Tips => {
                alloc::format!("{} preshape, fingertip pinches", self.preshape.name())
            }
        };
        if crate::grasp::is_default_opening(&self.opening) {
            return g;
        }
        alloc::format!("{g}, opened {:.0} deg", self.opening.to_degrees())
    }
}

/// A learned dictionary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dictionary {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// Kernel bandwidth the prototypes were compared with.
    pub sigma: f64,
    /// The prototypes.
    pub prototypes: Vec<Prototype>,
    /// Every candidate considered.
    pub candidates: Vec<CandidateInfo>,
    /// Per-preshape embeddings and clusterings.
    pub embeddings: Vec<PreshapeEmbedding>,
}

impl Dictionary {
    /// Check tag, version and contents.
    pub fn validate(&self) -> Result<()> {
        if self.format != FORMAT {
            return Err(Error::format(alloc::format!(
                "dictionary format is {:?}, expected {FORMAT:?}",
                self.format
            )));
        }
        if self.version != VERSION {
            return Err(Error::new(
                ErrorKind::Version,
                alloc::format!(
                    "dictionary version {} (this build reads version {VERSION}); re-learn it with this build",
                    self.version
                ),
            ));
        }
        for p in &self.prototypes {
            if p.points.is_empty() {
                return Err(Error::new(
                    ErrorKind::Empty,
                    alloc::format!("prototype {} has no point", p.id),
                ));
            }
            if p.points.len() != p.normals.len() {
                return Err(Error::new(
                    ErrorKind::Mismatch,
                    alloc::format!(
                        "prototype {}: {} points, {} normals",
                        p.id,
                        p.points.len(),
                        p.normals.len()
                    ),
                ));
            }
            if p.points.iter().chain(&p.normals).any(|v| !v.is_finite()) {
                return Err(Error::new(
                    ErrorKind::NonFinite,
                    alloc::format!("prototype {} has a non-finite point", p.id),
                ));
            }
            crate::kinematics::sdh::check_opening(p.opening)
                .map_err(|e| Error::param(alloc::format!("prototype {}: {e}", p.id)))?;
        }
        Ok(())
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Read JSON, checking format and version first (so an old file says "version", not
    /// "missing field").
    pub fn from_json(s: &str) -> Result<Self> {
        #[derive(Deserialize)]
        struct Head {
            format: Option<String>,
            version: Option<u32>,
        }
        let h: Head = serde_json::from_str(s)
            .map_err(|e| Error::format(alloc::format!("dictionary JSON: {e}")))?;
        if h.format.as_deref() != Some(FORMAT) {
            return Err(Error::format(alloc::format!(
                "not a protograsp dictionary (format {:?})",
                h.format
            )));
        }
        if h.version != Some(VERSION) {
            return Err(Error::new(
                ErrorKind::Version,
                match h.version {
                    Some(v) => alloc::format!("dictionary version {v}, this build reads version {VERSION}; re-learn it with this build"),
                    None => alloc::format!("dictionary has no version field, this build reads version {VERSION}"),
                },
            ));
        }
        let d: Dictionary = serde_json::from_str(s)
            .map_err(|e| Error::format(alloc::format!("dictionary JSON: {e}")))?;
        d.validate()?;
        Ok(d)
    }

    /// Compact binary form (postcard).
    pub fn to_postcard(&self) -> Result<Vec<u8>> {
        postcard::to_allocvec(self).map_err(|e| Error::format(alloc::format!("postcard: {e}")))
    }

    /// Read the binary form, checking format and version.
    pub fn from_postcard(b: &[u8]) -> Result<Self> {
        // format and version are the first two fields: check them before the rest.
        let (head, _): ((String, u32), _) = postcard::take_from_bytes(b)
            .map_err(|e| Error::format(alloc::format!("dictionary postcard header: {e}")))?;
        if head.0 != FORMAT {
            return Err(Error::format(alloc::format!(
                "not a protograsp dictionary (format {:?})",
                head.0
            )));
        }
        if head.1 != VERSION {
            return Err(Error::new(
                ErrorKind::Version,
                alloc::format!(
                    "dictionary version {}, this build reads version {VERSION}",
                    head.1
                ),
            ));
        }
        let d: Dictionary = postcard::from_bytes(b)
            .map_err(|e| Error::format(alloc::format!("dictionary postcard: {e}")))?;
        d.validate()?;
        Ok(d)
    }

    /// Prototypes of a preshape.
    pub fn of(&self, preshape: Preshape) -> impl Iterator<Item = &Prototype> {
        self.prototypes
            .iter()
            .filter(move |p| p.preshape == preshape)
    }
}
