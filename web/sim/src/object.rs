//! The object the page simulates: the true mesh when the page knows it (a rendered scene),
//! else the planner's own estimate of the object from the snapshot.

use protograsp::fit::GraspPlan;
use protograsp::geometry::Pose;
use protograsp::plan::preview::{Perceived, Priors};
use protograsp::snapshot::Scene;
use protograsp::{Error, ErrorKind, Result, TriMesh};
use protograsp_grade::ObjectSpec;

/// The engine's object of a mesh at `pose` (base frame, table `z = 0`): the convex parts of
/// the collision mesh when given (a shipped `*_collision.obj` convex decomposition), else the
/// visual mesh's own decomposition (its hull when convex); the centre of mass of the uniform
/// solid the visual mesh bounds ([`ObjectSpec::from_mesh`], the simulator's rule), validated.
pub fn mesh_object(
    mesh: &TriMesh,
    collision: Option<&TriMesh>,
    pose: &Pose,
    mass: f64,
    friction: f64,
) -> Result<ObjectSpec> {
    let o = ObjectSpec::from_mesh(mesh, collision, pose, mass, friction);
    o.validate()?;
    Ok(o)
}

/// Index of the object of `scene` that `grasp` takes: the one whose bounding box is nearest
/// the grasped part's frame origin.
pub fn grasped_object(scene: &Scene, grasp: &GraspPlan) -> Result<usize> {
    let p = grasp.part_pose.t;
    scene
        .objects
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let c = p.max(o.aabb.min).min(o.aabb.max);
            (i, (c - p).length())
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
        .ok_or_else(|| Error::new(ErrorKind::Empty, "the snapshot shows no object to simulate"))
}

/// The planner's estimate of the object `grasp` takes ([`Perceived::from_scene`]: the seen
/// pixels completed by mirror symmetry) as one convex part, with the planner's priors for
/// mass and friction; and the base frame to the table frame it lives in (table `z = 0`,
/// where the engine simulates).
pub fn perceived_object(
    scene: &Scene,
    grasp: &GraspPlan,
    priors: &Priors,
) -> Result<(ObjectSpec, Pose)> {
    let k = grasped_object(scene, grasp)?;
    let p = Perceived::from_scene(scene, k, priors)?;
    let o = ObjectSpec {
        parts: vec![p.model.samples.iter().map(|v| v.to_array()).collect()],
        pose: Pose::IDENTITY,
        mass: priors.mass,
        friction: priors.friction,
        com: Some(p.model.com.to_array()),
    };
    o.validate()?;
    Ok((o, p.to_table))
}
