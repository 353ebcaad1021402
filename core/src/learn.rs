//! The learning pipeline (paper III-B to III-D): demos -> candidates -> pairwise
//! dissimilarities per preshape -> embedding -> normalised cuts -> prototypes.

use crate::cluster::{normalized_cuts, ClusterCount};
use crate::dictionary::{
    CandidateInfo, Dictionary, Grasp, PreshapeEmbedding, Prototype, Provenance, FORMAT, VERSION,
};
use crate::dissimilarity::{pairwise, DissimilarityParams};
use crate::embedding::Embedding;
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::Obb;
use crate::grasp::{Demo, Grip, Preshape};
use crate::mesh::TriMesh;
use crate::parts::{candidates, part_frame, CandidateParams, PartCandidate};
use crate::progress::Progress;
use crate::rng::Rng;
use crate::similarity::Part;
use alloc::string::String;
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// Everything that controls learning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LearnParams {
    /// Eq. 4 parameters (sigma, perturbations, p, samples, seed, search).
    pub dissimilarity: DissimilarityParams,
    /// Candidate cutting.
    pub candidates: CandidateParams,
    /// Clusters for the parallel preshape (paper: 3).
    pub clusters_parallel: ClusterCount,
    /// Clusters for the cylindric preshape (paper: 2).
    pub clusters_cylindric: ClusterCount,
    /// Clusters for the fingertip pinches ([`Grip::Tips`]) of either preshape (the paper has
    /// none; 1). Older parameter files without it get the default.
    #[serde(default = "default_tips")]
    pub clusters_tips: ClusterCount,
    /// Clusters for each group demonstrated at a wider opening than the standard one, of
    /// either grip and preshape (1): a few wide demos make one part each opening, where the
    /// grip's own count would split them by ROI size. Older parameter files get the default.
    #[serde(default = "default_wide")]
    pub clusters_wide: ClusterCount,
    /// Seed of everything random (overrides the seeds inside the other fields).
    pub seed: u64,
}

impl Default for LearnParams {
    fn default() -> Self {
        LearnParams {
            dissimilarity: DissimilarityParams::default(),
            candidates: CandidateParams::default(),
            clusters_parallel: ClusterCount::Fixed(3),
            clusters_cylindric: ClusterCount::Fixed(2),
            clusters_tips: default_tips(),
            clusters_wide: default_wide(),
            seed: 0,
        }
    }
}

fn default_tips() -> ClusterCount {
    ClusterCount::Fixed(1)
}

fn default_wide() -> ClusterCount {
    ClusterCount::Fixed(1)
}

impl LearnParams {
    /// Set the cluster counts from `"parallel=3,cylindric=2,tips=1,wide=1"` (any subset: the others
    /// keep their defaults), `"auto"` (every count by eigengap, up to 8) or `""` (the
    /// defaults); a count is a positive integer or `auto`.
    ///
    /// ```
    /// use protograsp::cluster::ClusterCount;
    /// let mut p = protograsp::learn::LearnParams::default();
    /// p.set_clusters("parallel=4, tips=auto").unwrap();
    /// assert_eq!(p.clusters_parallel, ClusterCount::Fixed(4));
    /// assert_eq!(p.clusters_cylindric, ClusterCount::Fixed(2));
    /// assert_eq!(p.clusters_tips, ClusterCount::Auto { max: 8 });
    /// assert_eq!(p.clusters_wide, ClusterCount::Fixed(1));
    /// p.set_clusters("wide=2").unwrap();
    /// assert_eq!(p.clusters_wide, ClusterCount::Fixed(2));
    /// assert_eq!(p.clusters_tips, ClusterCount::Fixed(1));
    /// assert!(p.set_clusters("parallel=0").is_err());
    /// assert!(p.set_clusters("spherical=2").is_err());
    /// ```
    pub fn set_clusters(&mut self, s: &str) -> Result<()> {
        const AUTO: ClusterCount = ClusterCount::Auto { max: 8 };
        let d = LearnParams::default();
        let s = s.trim();
        if s == "auto" {
            (
                self.clusters_parallel,
                self.clusters_cylindric,
                self.clusters_tips,
                self.clusters_wide,
            ) = (AUTO, AUTO, AUTO, AUTO);
            return Ok(());
        }
        let mut counts = [
            d.clusters_parallel,
            d.clusters_cylindric,
            d.clusters_tips,
            d.clusters_wide,
        ];
        for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
            let (name, v) = item.split_once('=').ok_or_else(|| {
                Error::param(alloc::format!("clusters item {item:?} is not name=K"))
            })?;
            let k = match v.trim() {
                "auto" => AUTO,
                v => match v.parse() {
                    Ok(k) if k > 0 => ClusterCount::Fixed(k),
                    _ => {
                        return Err(Error::param(alloc::format!(
                            "clusters {name}={v}: not a positive count"
                        )))
                    }
                },
            };
            let slot = match name.trim() {
                "parallel" => 0,
                "cylindric" => 1,
                "tips" => 2,
                "wide" => 3,
                _ => {
                    return Err(Error::param(alloc::format!(
                        "clusters: unknown group {name:?} (parallel, cylindric, tips or wide)"
                    )))
                }
            };
            counts[slot] = k;
        }
        [
            self.clusters_parallel,
            self.clusters_cylindric,
            self.clusters_tips,
            self.clusters_wide,
        ] = counts;
        Ok(())
    }
}

/// The finger and palm boxes of a preshape opened this many radians, in the hand frame,
/// supplied by the hand model ([`Sdh::hand_boxes_opened`](crate::kinematics::Sdh::hand_boxes_opened)).
pub type HandBoxes<'a> = &'a dyn Fn(Preshape, f64) -> Result<Vec<Obb>>;

/// Learn a dictionary from demos; `meshes[i]` is the object mesh of `demos[i]`.
pub fn learn(
    demos: &[Demo],
    meshes: &[&TriMesh],
    hand_boxes: HandBoxes<'_>,
    params: &LearnParams,
    progress: &dyn Progress,
) -> Result<(Dictionary, Vec<PartCandidate>)> {
    if demos.is_empty() {
        return Err(Error::new(ErrorKind::Empty, "no demo to learn from"));
    }
    if demos.len() != meshes.len() {
        return Err(Error::new(
            ErrorKind::Mismatch,
            "one mesh per demo is required",
        ));
    }
    let mut dp = params.dissimilarity;
    dp.seed = Rng::stream(params.seed, &[1]).next_u64();
    dp.validate()?;
    let mut cp = params.candidates;
    cp.seed = Rng::stream(params.seed, &[2]).next_u64();

    progress.begin("part candidates", demos.len() as u64);
    let mut cands: Vec<PartCandidate> = Vec::with_capacity(demos.len() * 3);
    for (i, (d, m)) in demos.iter().zip(meshes).enumerate() {
        if progress.cancelled() {
            return Err(Error::cancelled());
        }
        cands.extend(candidates(i, d, m, &cp)?);
        progress.advance(1);
    }

    let mut dict = Dictionary {
        format: String::from(FORMAT),
        version: VERSION,
        sigma: dp.sigma,
        prototypes: Vec::new(),
        candidates: cands
            .iter()
            .map(|c| CandidateInfo {
                demo: c.demo_id.clone(),
                object: c.object.clone(),
                roi: c.roi.clone(),
                preshape: c.preshape,
                grip: c.grip,
                points: c.cloud.len(),
            })
            .collect(),
        embeddings: Vec::new(),
    };

    // One clustering per preshape, grip and opening; the pads first, so a demo set without
    // pinches learns the paper's dictionary, prototype ids included, and the standard opening
    // first within each (a demo set without wide demos learns the dictionary it did before
    // openings were demonstrated). A wider opening is its own group for the reason the grip
    // is: the hand sits differently on a part that may look alike.
    let mut groups: Vec<(Grip, Preshape, f64)> = Vec::new();
    for (grip, preshape) in Grip::ALL
        .into_iter()
        .flat_map(|g| Preshape::ALL.map(|p| (g, p)))
    {
        let mut openings: Vec<f64> = cands
            .iter()
            .filter(|c| c.preshape == preshape && c.grip == grip)
            .map(|c| c.opening)
            .collect();
        // The standard opening first, then the others from narrow to wide.
        let wider = |o: &f64| !crate::grasp::is_default_opening(o);
        openings.sort_by(|a, b| wider(a).cmp(&wider(b)).then(a.total_cmp(b)));
        openings.dedup();
        groups.extend(openings.into_iter().map(|o| (grip, preshape, o)));
    }
    for (grip, preshape, opening) in groups {
        let idx: Vec<usize> = (0..cands.len())
            .filter(|&i| {
                cands[i].preshape == preshape
                    && cands[i].grip == grip
                    && cands[i].opening == opening
            })
            .collect();
        progress.begin("preparing parts", idx.len() as u64);
        let parts = prepare_parts(&cands, &idx, &dp, progress)?;
        let m = pairwise(&parts, &dp, progress)?;
        let emb = Embedding::from_dissimilarities(&m)?;
        let n = idx.len();
        let mut d2 = alloc::vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                d2[i * n + j] = emb.dist2(i, j);
            }
        }
        let count = match (grip, preshape) {
            _ if !crate::grasp::is_default_opening(&opening) => params.clusters_wide,
            (Grip::Tips, _) => params.clusters_tips,
            (Grip::Pads, Preshape::Parallel) => params.clusters_parallel,
            (Grip::Pads, Preshape::Cylindric) => params.clusters_cylindric,
        };
        // The pads' streams are the paper dictionary's; the tips' are their own, and so is
        // each wider opening's (its angle in millidegrees).
        let mut stream: Vec<u64> = match grip {
            Grip::Pads => alloc::vec![3, preshape as u64],
            Grip::Tips => alloc::vec![3, preshape as u64, 1],
        };
        if !crate::grasp::is_default_opening(&opening) {
            stream.push(libm::round(opening.to_degrees() * 1000.0) as u64);
        }
        let count = match count {
            ClusterCount::Fixed(k) => ClusterCount::Fixed(k.min(n)),
            a => a,
        };
        let cl = normalized_cuts(&d2, n, count, Rng::stream(params.seed, &stream).next_u64())?;
        for c in 0..cl.k {
            let members: Vec<usize> = (0..n).filter(|&i| cl.labels[i] == c).collect();
            let dim = emb.dim();
            let mean: Vec<f64> = (0..dim)
                .map(|d| {
                    members.iter().map(|&i| emb.coords[i][d]).sum::<f64>() / members.len() as f64
                })
                .collect();
            let centre = members
                .iter()
                .copied()
                .min_by(|&a, &b| {
                    let da: f64 = (0..dim)
                        .map(|d| {
                            let e = emb.coords[a][d] - mean[d];
                            e * e
                        })
                        .sum();
                    let db: f64 = (0..dim)
                        .map(|d| {
                            let e = emb.coords[b][d] - mean[d];
                            e * e
                        })
                        .sum();
                    da.total_cmp(&db).then(a.cmp(&b))
                })
                .ok_or_else(|| Error::new(ErrorKind::Empty, "empty cluster"))?;
            let plane = emb.plane();
            let m2 = [0, 1]
                .map(|d| members.iter().map(|&i| plane[i][d]).sum::<f64>() / members.len() as f64);
            let v2 = [0, 1].map(|d| {
                members
                    .iter()
                    .map(|&i| {
                        let e = plane[i][d] - m2[d];
                        e * e
                    })
                    .sum::<f64>()
                    / members.len() as f64
            });
            let cand = &cands[idx[centre]];
            let frame = part_frame(&cand.cloud);
            let to_part = frame.inverse();
            let mut member_demos: Vec<String> = members
                .iter()
                .map(|&i| cands[idx[i]].demo_id.clone())
                .collect();
            member_demos.sort();
            member_demos.dedup();
            let boxes = hand_boxes(preshape, cand.opening)?
                .iter()
                .map(|b| b.transformed(&to_part))
                .collect();
            dict.prototypes.push(Prototype {
                id: dict.prototypes.len(),
                preshape,
                grip,
                opening: cand.opening,
                points: cand
                    .cloud
                    .points
                    .iter()
                    .map(|p| to_part.transform_point(*p))
                    .collect(),
                normals: cand.cloud.normals.clone().unwrap_or_default(),
                grasp: Grasp {
                    wrist_in_part: to_part,
                    preshape,
                },
                finger_boxes: boxes,
                provenance: Provenance {
                    candidate: idx[centre],
                    demo: cand.demo_id.clone(),
                    roi: cand.roi.clone(),
                    cluster: c,
                    members: members.iter().map(|&i| idx[i]).collect(),
                    member_demos,
                    mean2: m2,
                    var2: v2,
                },
            });
        }
        dict.embeddings.push(PreshapeEmbedding {
            preshape,
            grip,
            opening,
            candidates: idx.clone(),
            coords: emb.plane(),
            labels: cl.labels.clone(),
            k: cl.k,
            eigenvalues: emb.eigenvalues.iter().copied().take(10).collect(),
            dissimilarities: m.data.clone(),
        });
    }
    dict.validate()?;
    Ok((dict, cands))
}

/// Prepare the parts of candidates `idx` (in parallel on the host).
fn prepare_parts(
    cands: &[PartCandidate],
    idx: &[usize],
    dp: &DissimilarityParams,
    progress: &dyn Progress,
) -> Result<Vec<Part>> {
    let one = |&i: &usize| -> Result<Part> {
        if progress.cancelled() {
            return Err(Error::cancelled());
        }
        let seed = Rng::stream(dp.seed, &[0x70617274, i as u64]).next_u64();
        let p = Part::prepare(&cands[i].cloud.points, dp.sigma, dp.samples, seed).map_err(|e| {
            e.context(alloc::format!(
                "candidate {i} ({} {})",
                cands[i].demo_id,
                cands[i].roi
            ))
        })?;
        progress.advance(1);
        Ok(p)
    };
    #[cfg(feature = "std")]
    {
        use rayon::prelude::*;
        idx.par_iter().map(one).collect()
    }
    #[cfg(not(feature = "std"))]
    {
        idx.iter().map(one).collect()
    }
}
