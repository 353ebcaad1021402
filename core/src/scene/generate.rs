//! Drawing scenes from a pool of objects: which objects, resting face, yaw, position,
//! camera, mass and friction, all from one seed.
//!
//! Scene `i` of a split uses its own random stream `(seed, split, i)`, so a scene does not
//! change when more are drawn. Targets go round the split's objects in a seeded order, so
//! `k` scenes over `m` objects give every object `k / m` scenes, rounded either way. Each
//! placed object rests on one of its [resting faces](super::rest) (uniformly drawn), turned
//! about the vertical by a uniform yaw, its lowest point on the table (`z = 0`), its centre of
//! mass over a position drawn from the [`Workspace`] sector and accepted when the arm reaches
//! a pre-grasp there; further objects keep their footprint circles (the largest horizontal
//! distance of their vertices from their centre) [`GenParams::gap`] apart. The camera is the
//! paper's Kinect on a structure 1.5 m from the robot with probability
//! [`CameraParams::fixed_share`], else a placement around the target (azimuth within
//! ±[`CameraParams::azimuth`] of the fixed camera's, distance and height from ranges), always
//! looking at the target's centre.

use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::hull::ConvexHull;
use super::reach::{Approach, Workspace};
use super::rest::{resting_faces, RestParams, RestingFace};
use crate::kinematics::Chain;
use crate::render::look_at_pose;
use crate::rng::Rng;
use crate::{Error, ErrorKind, Pose, Result, TriMesh};

/// Which use an object of a pool is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Demonstrations are taught on it (never drawn into scenes).
    Training,
    /// Tune on these.
    Dev,
    /// Report once per change; never tune on these.
    Test,
}

impl Split {
    /// `"training"`, `"dev"` or `"test"`.
    pub fn name(self) -> &'static str {
        match self {
            Split::Training => "training",
            Split::Dev => "dev",
            Split::Test => "test",
        }
    }
    fn id(self) -> u64 {
        self as u64
    }
}

/// One object of a pool.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoolObject {
    /// Unique name.
    pub name: String,
    /// Visual mesh, relative to the pool file.
    pub mesh: String,
    /// Collision mesh (convex parts), relative to the pool file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collision: Option<String>,
    /// Uniform scale giving the real size (1 for metre meshes at true size).
    pub scale: f64,
    /// Where the scale comes from.
    #[serde(default)]
    pub scale_basis: String,
    /// The split.
    pub split: Split,
    /// Mass range, kg (when the mass is known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<[f64; 2]>,
    /// Density range, kg/m³, times the convex hull's volume (when the mass is not known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<[f64; 2]>,
    /// Friction coefficient range against the finger pads.
    pub friction: [f64; 2],
    /// Free text.
    #[serde(default)]
    pub note: String,
}

/// A mesh left out of a pool, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    /// The mesh, relative to the pool file.
    pub mesh: String,
    /// Why.
    pub reason: String,
}

/// A pool file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pool {
    /// Format version (1).
    pub version: u32,
    /// Free text.
    #[serde(default)]
    pub note: String,
    /// The objects.
    pub objects: Vec<PoolObject>,
    /// Meshes left out.
    #[serde(default)]
    pub skipped: Vec<Skipped>,
}

fn range_ok(r: [f64; 2]) -> bool {
    r[0].is_finite() && r[1].is_finite() && r[0] > 0.0 && r[1] >= r[0]
}

impl Pool {
    /// Parse and check a pool: version 1, unique names and meshes, positive scales, one of
    /// mass or density, ranges with `0 < lo <= hi`.
    pub fn from_json(text: &str) -> Result<Pool> {
        let p: Pool = serde_json::from_str(text).map_err(|e| Error::format(format!("{e}")))?;
        if p.version != 1 {
            return Err(Error::new(
                ErrorKind::Version,
                format!("pool version {}, expected 1", p.version),
            ));
        }
        for (i, o) in p.objects.iter().enumerate() {
            let at = |m: &str| Error::param(format!("pool object {} ({}): {m}", i, o.name));
            if p.objects[..i].iter().any(|x| x.name == o.name) {
                return Err(at("duplicate name"));
            }
            if p.objects[..i].iter().any(|x| x.mesh == o.mesh) {
                return Err(at("mesh listed twice"));
            }
            if !(o.scale.is_finite() && o.scale > 0.0) {
                return Err(at("scale must be > 0"));
            }
            match (o.mass, o.density) {
                (Some(m), None) if range_ok(m) => {}
                (None, Some(d)) if range_ok(d) => {}
                _ => {
                    return Err(at(
                        "give exactly one of mass or density, as [lo, hi] with 0 < lo <= hi",
                    ))
                }
            }
            if !range_ok(o.friction) {
                return Err(at("friction must be [lo, hi] with 0 < lo <= hi"));
            }
        }
        Ok(p)
    }

    /// The objects of one split.
    pub fn split(&self, s: Split) -> impl Iterator<Item = (usize, &PoolObject)> {
        self.objects
            .iter()
            .enumerate()
            .filter(move |(_, o)| o.split == s)
    }
}

/// An object ready to be placed: its scaled mesh, hull, centre of mass and resting faces.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The pool entry.
    pub object: PoolObject,
    /// The mesh at real size.
    pub mesh: TriMesh,
    /// Its convex hull.
    pub hull: ConvexHull,
    /// Hull volume, m³.
    pub volume: f64,
    /// Centre of mass (the hull's centroid: uniform density), mesh frame.
    pub com: DVec3,
    /// Stable resting faces, steadiest first.
    pub faces: Vec<RestingFace>,
}

impl Prepared {
    /// Scale `mesh` (as read from `object.mesh`) and find its resting faces.
    ///
    /// Errors: the hull's ([`ConvexHull::new`]), and [`ErrorKind::InvalidParameter`] when
    /// the object has no stable resting face.
    pub fn new(object: &PoolObject, mut mesh: TriMesh, rest: &RestParams) -> Result<Prepared> {
        mesh.scale(object.scale);
        let hull = ConvexHull::new(&mesh.vertices).map_err(|e| e.context(&object.name))?;
        let (volume, com) = hull.volume_centroid();
        let faces = resting_faces(&hull, com, rest)?;
        if faces.is_empty() {
            return Err(Error::param(format!(
                "{}: no stable resting face",
                object.name
            )));
        }
        Ok(Prepared {
            object: object.clone(),
            mesh,
            hull,
            volume,
            com,
            faces,
        })
    }

    /// Mass range, kg: the pool's, or density times hull volume.
    pub fn mass_range(&self) -> [f64; 2] {
        match (self.object.mass, self.object.density) {
            (Some(m), _) => m,
            (None, Some(d)) => [d[0] * self.volume, d[1] * self.volume],
            (None, None) => [0.1, 0.1],
        }
    }

    /// The pose resting face `face` down, turned by `yaw` about the vertical, with the centre
    /// of mass over `(x, y)` and the lowest vertex at `z = 0`.
    pub fn rest_pose(&self, face: usize, yaw: f64, x: f64, y: f64) -> Pose {
        let f = &self.faces[face.min(self.faces.len() - 1)];
        let r = (DQuat::from_rotation_z(yaw) * f.rotation()).normalize();
        let low = self
            .hull
            .vertices
            .iter()
            .map(|v| (r * *v).z)
            .fold(f64::INFINITY, f64::min);
        let c = r * self.com;
        Pose::new(r, DVec3::new(x - c.x, y - c.y, -low))
    }

    /// Height of the object's top and its footprint radius (largest horizontal distance of a
    /// hull vertex from the centre of mass) at `pose`.
    pub fn extent(&self, pose: &Pose) -> (f64, f64) {
        let c = pose.transform_point(self.com);
        let mut top = f64::NEG_INFINITY;
        let mut rad: f64 = 0.0;
        for v in &self.hull.vertices {
            let w = pose.transform_point(*v);
            top = top.max(w.z);
            rad = rad.max(libm::hypot(w.x - c.x, w.y - c.y));
        }
        (top, rad)
    }
}

/// Camera placements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraParams {
    /// The fixed camera's position (the paper's Kinect 1.5 m from the robot, facing it over
    /// the table): (1.5, 0, 1.0) m.
    pub fixed: DVec3,
    /// Share of scenes seen by the fixed camera (0.5).
    pub fixed_share: f64,
    /// Other placements: azimuth about the target within this angle of the fixed camera's,
    /// radians (100°, so views from the sides and partly from the robot's side).
    pub azimuth: f64,
    /// Horizontal distance from the target, m ([0.7, 1.4]).
    pub distance: [f64; 2],
    /// Height above the table, m ([0.6, 1.2]).
    pub height: [f64; 2],
}

impl Default for CameraParams {
    fn default() -> Self {
        CameraParams {
            fixed: DVec3::new(1.5, 0.0, 1.0),
            fixed_share: 0.5,
            azimuth: 100f64.to_radians(),
            distance: [0.7, 1.4],
            height: [0.6, 1.2],
        }
    }
}

/// Settings of [`generate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenParams {
    /// Seed.
    pub seed: u64,
    /// Scenes to draw.
    pub count: usize,
    /// Objects per scene, at least 1 (the first is the target): drawn uniformly in
    /// `[objects.0, objects.1]`, fewer when the split has fewer objects.
    pub objects: (usize, usize),
    /// Free space between footprints, m (0.02).
    pub gap: f64,
    /// Where objects go.
    pub workspace: Workspace,
    /// The camera.
    pub camera: CameraParams,
    /// Positions tried per object before giving up (200).
    pub tries: usize,
}

impl Default for GenParams {
    fn default() -> Self {
        GenParams {
            seed: 0,
            count: 10,
            objects: (1, 1),
            gap: 0.02,
            workspace: Workspace::default(),
            camera: CameraParams::default(),
            tries: 200,
        }
    }
}

/// One object placed in a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// Index into the prepared objects.
    pub object: usize,
    /// Resting face index ([`Prepared::faces`]).
    pub face: usize,
    /// Yaw, radians.
    pub yaw: f64,
    /// Mesh-to-world pose (of the scaled mesh).
    pub pose: Pose,
    /// Mass, kg.
    pub mass: f64,
    /// Friction coefficient.
    pub friction: f64,
    /// The pre-grasp the arm reaches.
    pub approach: Approach,
}

/// One drawn scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Index within the split.
    pub index: usize,
    /// The split.
    pub split: Split,
    /// The object to grasp.
    pub target: Placement,
    /// Other objects on the table.
    pub others: Vec<Placement>,
    /// Camera optical frame (x right, y down, z forward) in the base frame.
    pub camera: Pose,
    /// Whether the camera is the fixed one.
    pub fixed_camera: bool,
    /// Seed for rendering the snapshot's noise.
    pub render_seed: u64,
}

fn lerp(r: [f64; 2], u: f64) -> f64 {
    r[0] + (r[1] - r[0]) * u
}

/// Draw `params.count` scenes of `split` from `objects` (those of other splits are never
/// drawn).
///
/// Errors: [`ErrorKind::Empty`] when the split has no object; [`ErrorKind::InvalidParameter`]
/// for bad settings or when an object finds no reachable free position in `params.tries`.
pub fn generate(
    objects: &[Prepared],
    split: Split,
    arm: &Chain,
    params: &GenParams,
) -> Result<Vec<Scene>> {
    params.workspace.check()?;
    let (lo, hi) = params.objects;
    if lo == 0 || hi < lo || params.gap.is_nan() || params.gap < 0.0 || params.tries == 0 {
        return Err(Error::param(format!(
            "GenParams: need 1 <= objects.0 <= objects.1, gap >= 0, tries > 0; got {params:?}"
        )));
    }
    let c = &params.camera;
    if !(c.fixed.is_finite()
        && (0.0..=1.0).contains(&c.fixed_share)
        && range_ok(c.distance)
        && range_ok(c.height))
    {
        return Err(Error::param(format!("CameraParams: bad ranges {c:?}")));
    }
    let ids: Vec<usize> = (0..objects.len())
        .filter(|&i| objects[i].object.split == split)
        .collect();
    if ids.is_empty() {
        return Err(Error::new(
            ErrorKind::Empty,
            format!("no {} object in the pool", split.name()),
        ));
    }
    // Targets go round the objects in a seeded order.
    let mut order = ids.clone();
    let mut shuffle = Rng::stream(params.seed, &[split.id(), u64::MAX]);
    for i in (1..order.len()).rev() {
        order.swap(i, shuffle.below(i + 1));
    }
    let mut out = Vec::with_capacity(params.count);
    for index in 0..params.count {
        let mut rng = Rng::stream(params.seed, &[split.id(), index as u64]);
        let target = order[index % order.len()];
        let n = (lo + rng.below(hi - lo + 1)).min(ids.len());
        let mut chosen = alloc::vec![target];
        while chosen.len() < n {
            let k = ids[rng.below(ids.len())];
            if !chosen.contains(&k) {
                chosen.push(k);
            }
        }
        let mut placed: Vec<(Placement, DVec3, f64)> = Vec::new();
        for &k in &chosen {
            let o = &objects[k];
            let mut found = None;
            for _ in 0..params.tries {
                let face = rng.below(o.faces.len());
                let yaw = (rng.uniform() * 2.0 - 1.0) * core::f64::consts::PI;
                let (x, y) = params.workspace.draw(rng.uniform(), rng.uniform());
                let pose = o.rest_pose(face, yaw, x, y);
                let (top, rad) = o.extent(&pose);
                let centre = DVec3::new(x, y, 0.0);
                let free = placed
                    .iter()
                    .all(|(_, c, r)| libm::hypot(c.x - x, c.y - y) >= r + rad + params.gap);
                if !free {
                    continue;
                }
                let mut ws = params.workspace;
                ws.ik.seed = rng.next_u64();
                if let Some(approach) = ws.reachable(arm, x, y, top, rad)? {
                    let m = o.mass_range();
                    found = Some((
                        Placement {
                            object: k,
                            face,
                            yaw,
                            pose,
                            mass: lerp(m, rng.uniform()),
                            friction: lerp(o.object.friction, rng.uniform()),
                            approach,
                        },
                        centre,
                        rad,
                    ));
                    break;
                }
            }
            match found {
                Some(p) => placed.push(p),
                None => {
                    return Err(Error::param(format!(
                        "scene {index}: no reachable free position for {} in {} tries",
                        o.object.name, params.tries
                    )))
                }
            }
        }
        let t = &placed[0].0;
        let look = t.pose.transform_point(objects[t.object].com);
        let fixed = rng.uniform() < c.fixed_share;
        let eye = if fixed {
            c.fixed
        } else {
            let base = libm::atan2(c.fixed.y - look.y, c.fixed.x - look.x);
            let a = base + (rng.uniform() * 2.0 - 1.0) * c.azimuth;
            let d = lerp(c.distance, rng.uniform());
            let h = lerp(c.height, rng.uniform());
            DVec3::new(look.x + d * libm::cos(a), look.y + d * libm::sin(a), h)
        };
        let camera = look_at_pose(eye, look, DVec3::Z)?;
        let render_seed = rng.next_u64();
        let mut it = placed.into_iter().map(|p| p.0);
        let target = it
            .next()
            .ok_or_else(|| Error::new(ErrorKind::Empty, "no object"))?;
        out.push(Scene {
            index,
            split,
            target,
            others: it.collect(),
            camera,
            fixed_camera: fixed,
            render_seed,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pool_object(name: &str, split: Split) -> PoolObject {
        PoolObject {
            name: name.into(),
            mesh: format!("{name}.obj"),
            collision: None,
            scale: 1.0,
            scale_basis: String::new(),
            split,
            mass: Some([0.2, 0.3]),
            density: None,
            friction: [0.4, 0.8],
            note: String::new(),
        }
    }

    fn objects() -> Vec<Prepared> {
        let rest = RestParams::default();
        let mut v = Vec::new();
        for (k, (name, split)) in [
            ("a", Split::Test),
            ("b", Split::Test),
            ("c", Split::Test),
            ("d", Split::Dev),
            ("t", Split::Training),
        ]
        .iter()
        .enumerate()
        {
            let half = DVec3::new(0.02 + 0.01 * k as f64, 0.03, 0.06);
            // Off-origin mesh frame: placement must use the centre of mass, not the origin.
            let mut m = TriMesh::cuboid(half);
            m.transform(&Pose::from_translation(DVec3::new(0.3, -0.2, 0.5)));
            v.push(Prepared::new(&pool_object(name, *split), m, &rest).unwrap());
        }
        v
    }

    #[test]
    fn same_seed_same_scenes_every_object_rests_and_is_reachable() {
        let objs = objects();
        let arm = Chain::iiwa7().unwrap();
        let p = GenParams {
            seed: 5,
            count: 6,
            objects: (1, 3),
            ..Default::default()
        };
        let a = generate(&objs, Split::Test, &arm, &p).unwrap();
        let b = generate(&objs, Split::Test, &arm, &p).unwrap();
        assert_eq!(a, b);
        let c = generate(&objs, Split::Test, &arm, &GenParams { seed: 6, ..p }).unwrap();
        assert_ne!(a, c);
        // A longer draw keeps the first scenes.
        let longer = generate(&objs, Split::Test, &arm, &GenParams { count: 8, ..p }).unwrap();
        assert_eq!(&longer[..6], &a[..]);
        let mut targets = Vec::new();
        for s in &a {
            targets.push(s.target.object);
            let all: Vec<&Placement> = core::iter::once(&s.target).chain(&s.others).collect();
            for (i, pl) in all.iter().enumerate() {
                let o = &objs[pl.object];
                assert_eq!(o.object.split, Split::Test);
                // Lowest point on the table.
                let low = o
                    .mesh
                    .vertices
                    .iter()
                    .map(|v| pl.pose.transform_point(*v).z)
                    .fold(f64::INFINITY, f64::min);
                assert!(low.abs() < 1e-3, "{low}");
                // The resting face is down.
                let n = pl.pose.r * o.faces[pl.face].normal;
                assert!((n - DVec3::NEG_Z).length() < 1e-9);
                let c = pl.pose.transform_point(o.com);
                assert!(p.workspace.contains(c.x, c.y), "{c}");
                let (top, rad) = o.extent(&pl.pose);
                assert!(p
                    .workspace
                    .reachable(&arm, c.x, c.y, top, rad)
                    .unwrap()
                    .is_some());
                assert!((0.2..=0.3).contains(&pl.mass) && (0.4..=0.8).contains(&pl.friction));
                // Footprints apart.
                for q in &all[..i] {
                    let d = q.pose.transform_point(objs[q.object].com);
                    let (_, r2) = objs[q.object].extent(&q.pose);
                    assert!(libm::hypot(c.x - d.x, c.y - d.y) >= rad + r2 + p.gap - 1e-12);
                }
            }
            // The camera looks at the target from at least 0.5 m.
            let look = s.target.pose.transform_point(objs[s.target.object].com);
            let z = s.camera.r * DVec3::Z;
            let to = look - s.camera.t;
            assert!(to.length() > 0.5 && (to.normalize() - z).length() < 1e-9);
        }
        // Targets go round the three test objects: each twice in six scenes.
        targets.sort();
        assert_eq!(targets, [0, 0, 1, 1, 2, 2]);
        // Dev draws only the dev object; training is never drawn.
        let d = generate(&objs, Split::Dev, &arm, &GenParams { count: 2, ..p }).unwrap();
        assert!(d
            .iter()
            .all(|s| s.target.object == 3 && s.others.is_empty()));
        assert_eq!(
            generate(&objs[..3], Split::Dev, &arm, &p)
                .unwrap_err()
                .kind(),
            ErrorKind::Empty
        );
    }

    #[test]
    fn pool_checks() {
        let mut pool = Pool {
            version: 1,
            note: String::new(),
            objects: alloc::vec![pool_object("a", Split::Dev), pool_object("b", Split::Test)],
            skipped: Vec::new(),
        };
        let ok = serde_json::to_string(&pool).unwrap();
        assert_eq!(Pool::from_json(&ok).unwrap(), pool);
        pool.objects[1].mesh = "a.obj".into();
        let e = Pool::from_json(&serde_json::to_string(&pool).unwrap()).unwrap_err();
        assert!(e.message().contains("mesh listed twice"), "{e}");
        pool.objects[1].mesh = "b.obj".into();
        pool.objects[1].density = Some([500.0, 800.0]);
        let e = Pool::from_json(&serde_json::to_string(&pool).unwrap()).unwrap_err();
        assert!(
            e.message().contains("exactly one of mass or density"),
            "{e}"
        );
        assert!(Pool::from_json(&ok.replace("\"version\":1", "\"version\":2")).is_err());
    }
}
