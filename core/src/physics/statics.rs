//! Grasp statics: can the finger contacts, pressing with at most the grip force each and
//! within their Coulomb friction cones, balance the object's weight and the lift's inertia?
//!
//! # Model
//!
//! * Contact `i` at point `p_i` with unit normal `n_i` pointing *into* the object (the
//!   direction of the normal force on it). Coulomb friction with coefficient `mu`: the contact
//!   force lies in the cone `|f_t| <= mu f_n`, linearised by [`CONE_EDGES`] edges
//!   `e_ij = n_i + mu (cos t_j u_i + sin t_j v_i)` (an inscribed polygon: conservative by
//!   `cos(pi / 8)` = 0.92 at worst). A force is `sum_j a_ij e_ij`, `a_ij >= 0`; its normal
//!   component is `sum_j a_ij`. With `mu = 0` the cone is the normal alone.
//! * Finger `k` presses with a normal force of at most `F_k` (the commanded grip force): the
//!   stalled finger is position-held with its force limit, so it supplies any normal force up
//!   to `F_k` and yields beyond (the L-infinity grasp wrench space of Ferrari and Canny, 1992).
//!   The bound is on the sum over the finger's contact points.
//! * For comparison, [`fixed_normal_load_factor`] holds every finger's normal force at the
//!   *balanced squeeze* instead (force-controlled fingers that neither relax nor push harder
//!   when the load comes); it keeps the wedge effect (fingers on surfaces facing up push the
//!   object down) but is brittle: a few degrees of error in a patch normal leaves a force
//!   imbalance that only friction can absorb. PHYSICS.md compares both with pybullet.
//! * The load is the force `W = m (g + a)` upward that the fingers must supply at the centre
//!   of mass `c` during a lift with upward acceleration `a` (gravity and inertia both act at
//!   `c`, so they exert no torque about it).
//!
//! # Quantities ([`analyse`])
//!
//! * `lambda_full`: the largest `lambda` such that contact forces within the cones and force
//!   bounds give net force `lambda W` and net torque 0 about `c` (linear program). The grasp
//!   holds the object without any contact slipping when `lambda_full >= 1`.
//! * `lambda_force`: the same with the torque rows dropped: the load the contacts could carry
//!   if the object were free to turn in the hand until the torque vanished (it hangs below the
//!   contacts). `lambda_force >= lambda_full`.
//! * `squeeze`: the largest total normal force, in units of the grip force, that the contacts
//!   can exert in equilibrium with no load (net force and torque 0, each finger at most
//!   `F_k`): positive only when the contacts oppose each other within their friction cones
//!   (Nguyen's condition generalised to any number of contacts). A grasp that cannot squeeze
//!   does not hold anything, even if one finger happens to be under the object. The balanced
//!   squeeze `N_k` comes from a second program (maximise the smallest touching finger's
//!   force), or from this one when some touching finger cannot take part.

use super::lp::{Lp, LpError, Sense};
use alloc::format;
use alloc::vec;
use alloc::vec::Vec;
use glam::DVec3;

/// Edges of the linearised friction cone.
pub const CONE_EDGES: usize = 8;

/// One contact of a finger with the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Finger index (0 finger 1, 1 finger 2, 2 thumb): contacts of a finger share its force
    /// bound.
    pub finger: usize,
    /// Contact point, base frame.
    pub point: DVec3,
    /// Unit normal into the object (direction of the normal force on the object).
    pub normal: DVec3,
}

/// The statics problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem<'a> {
    /// The contacts.
    pub contacts: &'a [Contact],
    /// Centre of mass, base frame.
    pub com: DVec3,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Force bound of each finger, newtons.
    pub finger_force: [f64; 3],
    /// The force the contacts must supply, newtons (upward `m (g + a)` for a lift).
    pub load: DVec3,
    /// Length that scales torques into force units in the program (conditioning only; the
    /// object's size is a good value), metres.
    pub torque_scale: f64,
}

/// The results of [`analyse`] (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Statics {
    /// Load factor resisted with full force and torque balance.
    pub lambda_full: f64,
    /// Load factor resisted when the object may turn in the hand (force balance only).
    pub lambda_force: f64,
    /// Largest equilibrium squeeze, in grip-force units (0 for no opposing contacts).
    pub squeeze: f64,
    /// A balanced squeeze: per finger, the normal force (newtons) of the equilibrium without
    /// load that maximises the smallest force of the touching fingers (or, when some touching
    /// finger cannot take part, the largest squeeze). What force-controlled fingers would
    /// press with to hold the object still before the lift.
    pub squeeze_forces: [f64; 3],
}

fn tangents(n: DVec3) -> (DVec3, DVec3) {
    let a = if n.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let u = n.cross(a).normalize();
    (u, n.cross(u))
}

/// Cone edges of every contact: (finger, point, edge).
fn edges(p: &Problem<'_>) -> Vec<(usize, DVec3, DVec3)> {
    let mut out = Vec::new();
    for c in p.contacts {
        let n = c.normal.normalize_or_zero();
        if n == DVec3::ZERO || !c.point.is_finite() {
            continue;
        }
        if p.friction <= 0.0 {
            out.push((c.finger, c.point, n));
            continue;
        }
        let (u, v) = tangents(n);
        for j in 0..CONE_EDGES {
            let t = j as f64 * core::f64::consts::TAU / CONE_EDGES as f64;
            out.push((
                c.finger,
                c.point,
                n + p.friction * (libm::cos(t) * u + libm::sin(t) * v),
            ));
        }
    }
    out
}

/// Build and solve one program: `maximise objective` over the edge weights (and `lambda` when
/// `with_lambda`), wrench rows `force = lambda * load_dir` (`torque = 0` when `torque`), finger
/// bounds in units of `unit` newtons.
/// The load factor: finger normal forces bounded by the grip force, or fixed at `normals`
/// (newtons) when given.
fn load_factor(
    p: &Problem<'_>,
    e: &[(usize, DVec3, DVec3)],
    load: DVec3,
    unit: f64,
    torque: bool,
    normals: Option<&[f64; 3]>,
) -> Result<f64, LpError> {
    build(p, e, load, unit, torque, true, None, normals)
        .solve()
        .map(|s| s.value)
}

/// What the fingers pressing at their full force leave unbalanced ([`pressing_imbalance`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imbalance {
    /// The net force, in units of the fingers' summed force (0: the presses cancel; 1: all
    /// push one way).
    pub force: f64,
    /// The net torque about the centre of mass over the fingers' summed force, metres: the
    /// lever arm of the couple friction has to resist.
    pub torque: f64,
}

/// The net force and torque on an object that the touching fingers exert when each presses
/// with its whole force bound (`finger_force[k]`, shared equally by its contacts) along the
/// contact normals, without friction: the stalled finger of a torque-limited hand keeps
/// pressing at its limit, not at the balanced squeeze. What is left over must be carried by
/// friction while the hand closes, or the object moves (slides or turns into the fingers).
/// None without a contact of a finger (0-2) with a positive bound, or when a point, normal or
/// the centre of mass is not finite.
///
/// ```
/// use protograsp::physics::statics::{pressing_imbalance, Contact};
/// use protograsp::geometry::DVec3;
/// let pair = [
///     Contact { finger: 0, point: DVec3::X * 0.03, normal: -DVec3::X },
///     Contact { finger: 2, point: -DVec3::X * 0.03, normal: DVec3::X },
/// ];
/// let m = pressing_imbalance(&pair, DVec3::ZERO, [10.0, 10.0, 10.0]).unwrap();
/// assert!(m.force < 1e-12 && m.torque < 1e-12);
/// ```
pub fn pressing_imbalance(
    contacts: &[Contact],
    com: DVec3,
    finger_force: [f64; 3],
) -> Option<Imbalance> {
    let mut count = [0usize; 3];
    for c in contacts {
        if let Some(n) = count.get_mut(c.finger) {
            *n += 1;
        }
    }
    let (mut f, mut t, mut total) = (DVec3::ZERO, DVec3::ZERO, 0.0);
    for c in contacts {
        // A contact of no finger (an index past the thumb) presses with nothing.
        let (Some(&bound), Some(&n)) = (finger_force.get(c.finger), count.get(c.finger)) else {
            continue;
        };
        let share = bound / n as f64;
        if !(share.is_finite() && share > 0.0) {
            continue;
        }
        f += c.normal * share;
        t += (c.point - com).cross(c.normal) * share;
        total += share;
    }
    let m = Imbalance {
        force: f.length() / total,
        torque: t.length() / total,
    };
    (total > 0.0 && m.force.is_finite() && m.torque.is_finite()).then_some(m)
}

/// The load factor with every finger's normal force held at the balanced squeeze
/// ([`Statics::squeeze_forces`]): the force-controlled variant of the model, for comparison
/// (see the module docs). 0 when no load can be carried.
pub fn fixed_normal_load_factor(p: &Problem<'_>, s: &Statics, torque: bool) -> f64 {
    let e = edges(p);
    let w = p.load.length();
    if e.is_empty() || w <= 1e-9 {
        return 0.0;
    }
    load_factor(p, &e, p.load / w, w, torque, Some(&s.squeeze_forces)).unwrap_or(0.0)
}

/// The program of [`program`]; with `fair`, the squeeze program that maximises the smallest
/// normal force `t` (the last variable) of the touching fingers instead; with `normals`, each
/// finger's normal force fixed instead of bounded.
#[allow(clippy::too_many_arguments)]
fn build(
    p: &Problem<'_>,
    e: &[(usize, DVec3, DVec3)],
    load: DVec3,
    unit: f64,
    torque: bool,
    with_lambda: bool,
    fair: Option<&[usize]>,
    normals: Option<&[f64; 3]>,
) -> Lp {
    let with_lambda = with_lambda || fair.is_some();
    let ne = e.len();
    let n = ne + usize::from(with_lambda);
    let mut c = vec![0.0; n];
    if with_lambda {
        c[ne] = 1.0;
    } else {
        c[..ne].iter_mut().for_each(|v| *v = 1.0);
    }
    let load = if fair.is_some() { DVec3::ZERO } else { load };
    let mut lp = Lp::new(n, c);
    let rho = p.torque_scale.max(1e-3);
    let rows = if torque { 6 } else { 3 };
    for r in 0..rows {
        let mut a = vec![0.0; n];
        for (k, (_, pt, ed)) in e.iter().enumerate() {
            a[k] = if r < 3 {
                ed[r]
            } else {
                ((*pt - p.com).cross(*ed) / rho)[r - 3]
            };
        }
        if with_lambda && r < 3 {
            a[ne] = -load[r];
        }
        lp.row(a, Sense::Eq, 0.0);
    }
    for f in 0..3 {
        let mut a = vec![0.0; n];
        let mut any = false;
        for (k, (fi, _, _)) in e.iter().enumerate() {
            if *fi == f {
                a[k] = 1.0;
                any = true;
            }
        }
        if any {
            match normals {
                Some(nf) => lp.row(a, Sense::Eq, nf[f].max(0.0) / unit),
                None => lp.row(a, Sense::Le, p.finger_force[f].max(0.0) / unit),
            }
        }
    }
    if let Some(fingers) = fair {
        // Each touching finger's normal force >= t.
        for &f in fingers {
            let mut a = vec![0.0; n];
            for (k, (fi, _, _)) in e.iter().enumerate() {
                if *fi == f {
                    a[k] = 1.0;
                }
            }
            a[ne] = -1.0;
            lp.row(a, Sense::Ge, 0.0);
        }
    }
    if with_lambda {
        // Keep the program bounded even for a zero load.
        let mut a = vec![0.0; n];
        a[ne] = 1.0;
        lp.row(a, Sense::Le, 1e6);
    }
    lp
}

/// Per-finger normal force sums of a solution, newtons.
fn finger_sums(e: &[(usize, DVec3, DVec3)], x: &[f64], unit: f64) -> [f64; 3] {
    let mut out = [0.0; 3];
    for ((f, _, _), v) in e.iter().zip(x) {
        if let Some(o) = out.get_mut(*f) {
            *o += v * unit;
        }
    }
    out
}

/// Solve the three programs of the module docs.
pub fn analyse(p: &Problem<'_>) -> Result<Statics, LpError> {
    solve(p, None)
}

/// [`analyse`] computed only as far as a classification by squeeze, then `lambda_full`, then
/// `lambda_force` needs ([`crate::physics::judge::classify`]): the planner's preview runs it
/// on thousands of closings. `squeeze` is always computed; with `squeeze < min_squeeze` both
/// load factors are NaN (not computed); with `lambda_full >= 1`, `lambda_force` is NaN (it
/// is at least `lambda_full`). `squeeze_forces` come from the squeeze program itself (no
/// balanced-squeeze program). Where a value is computed it equals [`analyse`]'s.
pub fn analyse_for_outcome(p: &Problem<'_>, min_squeeze: f64) -> Result<Statics, LpError> {
    solve(p, Some(min_squeeze))
}

/// Every program ([`analyse`]), or with `lazy = Some(min_squeeze)` only those the
/// classification needs ([`analyse_for_outcome`]).
fn solve(p: &Problem<'_>, lazy: Option<f64>) -> Result<Statics, LpError> {
    let e = edges(p);
    if e.is_empty() {
        return Ok(Statics {
            lambda_full: 0.0,
            lambda_force: 0.0,
            squeeze: 0.0,
            squeeze_forces: [0.0; 3],
        });
    }
    let w = p.load.length();
    let fmax = p.finger_force.iter().copied().fold(0.0f64, f64::max);
    if !(w.is_finite() && fmax.is_finite() && fmax > 0.0) {
        return Err(LpError::Malformed(format!(
            "load {w} N and grip force {fmax} N must be finite, force > 0"
        )));
    }
    // Forces in units of the load (or of the grip force for a zero load).
    let unit = if w > 1e-9 { w } else { fmax };
    let dir = if w > 1e-9 { p.load / w } else { DVec3::ZERO };
    let sq = build(p, &e, DVec3::ZERO, fmax, true, false, None, None).solve()?;
    let Some(min_squeeze) = lazy else {
        let mut touching: Vec<usize> = e.iter().map(|(f, _, _)| *f).collect();
        touching.sort_unstable();
        touching.dedup();
        let fair = build(p, &e, DVec3::ZERO, fmax, true, false, Some(&touching), None).solve()?;
        let squeeze_forces = if fair.value > 1e-6 {
            finger_sums(&e, &fair.x, fmax)
        } else {
            finger_sums(&e, &sq.x, fmax)
        };
        return Ok(Statics {
            lambda_full: load_factor(p, &e, dir, unit, true, None)?,
            lambda_force: load_factor(p, &e, dir, unit, false, None)?,
            squeeze: sq.value,
            squeeze_forces,
        });
    };
    let mut out = Statics {
        lambda_full: f64::NAN,
        lambda_force: f64::NAN,
        squeeze: sq.value,
        squeeze_forces: finger_sums(&e, &sq.x, fmax),
    };
    if sq.value < min_squeeze {
        return Ok(out);
    }
    out.lambda_full = load_factor(p, &e, dir, unit, true, None)?;
    if out.lambda_full < 1.0 {
        out.lambda_force = load_factor(p, &e, dir, unit, false, None)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pinch(mu: f64, mass: f64, offset: f64) -> Statics {
        // Two opposing contacts on x at z = 0, centre of mass `offset` away along x... along y.
        let c = [
            Contact {
                finger: 0,
                point: DVec3::new(0.03, 0.0, 0.0),
                normal: -DVec3::X,
            },
            Contact {
                finger: 2,
                point: DVec3::new(-0.03, 0.0, 0.0),
                normal: DVec3::X,
            },
        ];
        analyse(&Problem {
            contacts: &c,
            com: DVec3::new(0.0, offset, 0.0),
            friction: mu,
            finger_force: [10.0; 3],
            load: DVec3::new(0.0, 0.0, mass * 10.0),
            torque_scale: 0.05,
        })
        .unwrap()
    }

    /// The presses at full force: opposing contacts through the centre of mass cancel; the
    /// same pair sliding past each other leaves a couple of their offset's lever arm; fingers
    /// that all push one way leave their whole force; each finger's force is shared by its
    /// contacts, so two contacts of one finger press like one; a finger without force adds
    /// nothing; no contact, no imbalance.
    #[test]
    fn the_presses_at_full_force_cancel_through_the_centre_and_leave_a_couple_off_it() {
        let c = |finger, x: f64, y: f64, n: DVec3| Contact {
            finger,
            point: DVec3::new(x, y, 0.0),
            normal: n,
        };
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        let through = [c(0, 0.03, 0.0, -DVec3::X), c(2, -0.03, 0.0, DVec3::X)];
        let m = pressing_imbalance(&through, DVec3::ZERO, [10.0; 3]).unwrap();
        assert!(close(m.force, 0.0) && close(m.torque, 0.0), "{m:?}");
        // Offset by +-1 cm along y: no net force, torque 2 F 0.01 over 2 F.
        let sheared = [c(0, 0.03, 0.01, -DVec3::X), c(2, -0.03, -0.01, DVec3::X)];
        let m = pressing_imbalance(&sheared, DVec3::ZERO, [10.0; 3]).unwrap();
        assert!(close(m.force, 0.0) && close(m.torque, 0.01), "{m:?}");
        // The torque is about the centre of mass: the balanced pair, seen from 2 cm off, is
        // still a pair of opposite forces on one line.
        let m = pressing_imbalance(&through, DVec3::new(0.0, 0.02, 0.0), [10.0; 3]).unwrap();
        assert!(close(m.torque, 0.0), "{m:?}");
        // Every finger pushing along +x.
        let one_way = [c(0, 0.0, 0.0, DVec3::X), c(1, 0.0, 0.01, DVec3::X)];
        let m = pressing_imbalance(&one_way, DVec3::ZERO, [10.0; 3]).unwrap();
        assert!(close(m.force, 1.0), "{m:?}");
        // The parallel grip: two fingers, finger 1 on two contacts, against a thumb pressing
        // with their sum.
        let parallel = [
            c(0, 0.03, 0.02, -DVec3::X),
            c(0, 0.03, 0.01, -DVec3::X),
            c(1, 0.03, -0.015, -DVec3::X),
            c(2, -0.03, 0.0, DVec3::X),
        ];
        let m = pressing_imbalance(&parallel, DVec3::ZERO, [10.0, 10.0, 20.0]).unwrap();
        // Finger 1 presses at y = 0.015 on average, finger 2 at -0.015: no force, no torque.
        assert!(close(m.force, 0.0) && close(m.torque, 0.0), "{m:?}");
        // With the thumb at a finger's force, half of the fingers' force is left over.
        let m = pressing_imbalance(&parallel, DVec3::ZERO, [10.0; 3]).unwrap();
        assert!(close(m.force, 10.0 / 30.0), "{m:?}");
        // A finger with no force bound adds nothing; no usable contact gives nothing.
        let m = pressing_imbalance(&one_way, DVec3::ZERO, [10.0, 0.0, 10.0]).unwrap();
        assert!(close(m.force, 1.0) && close(m.torque, 0.0), "{m:?}");
        assert_eq!(pressing_imbalance(&[], DVec3::ZERO, [10.0; 3]), None);
        assert_eq!(pressing_imbalance(&one_way, DVec3::ZERO, [0.0; 3]), None);
        // A contact of no finger is left out; bad numbers give no answer.
        let stray = [one_way[0], c(7, 0.0, 0.0, -DVec3::X)];
        let m = pressing_imbalance(&stray, DVec3::ZERO, [10.0; 3]).unwrap();
        assert!(close(m.force, 1.0), "{m:?}");
        assert_eq!(pressing_imbalance(&through, DVec3::NAN, [10.0; 3]), None);
        let bent = [through[0], c(2, -0.03, 0.0, DVec3::new(f64::NAN, 0.0, 0.0))];
        assert_eq!(pressing_imbalance(&bent, DVec3::ZERO, [10.0; 3]), None);
    }

    /// The lazy analysis classifies every pinch as the full one does, and every value it
    /// computes is the full one's.
    #[test]
    fn the_outcome_analysis_classifies_as_the_full_one() {
        use crate::physics::judge::{classify, JudgeParams};
        let jp = JudgeParams::default();
        let mut outcomes = [0usize; 3];
        for &mu in &[0.0, 0.2, 0.5, 0.9] {
            for &mass in &[0.1, 0.5, 1.5] {
                for &offset in &[0.0, 0.03, 0.1] {
                    for tilt in [0.0, 0.6, 1.2] {
                        // The second contact's normal turned away by `tilt` (1.2 rad: no
                        // opposition within small cones).
                        let c = [
                            Contact {
                                finger: 0,
                                point: DVec3::new(0.03, 0.0, 0.0),
                                normal: -DVec3::X,
                            },
                            Contact {
                                finger: 2,
                                point: DVec3::new(-0.03, 0.0, 0.0),
                                normal: DVec3::new(libm::cos(tilt), 0.0, libm::sin(tilt)),
                            },
                        ];
                        let p = Problem {
                            contacts: &c,
                            com: DVec3::new(0.0, offset, 0.0),
                            friction: mu,
                            finger_force: [10.0; 3],
                            load: DVec3::new(0.0, 0.0, mass * 10.0),
                            torque_scale: 0.05,
                        };
                        let full = analyse(&p).unwrap();
                        let lazy = analyse_for_outcome(&p, jp.min_squeeze).unwrap();
                        let (a, b) = (classify(2, Some(&full), &jp), classify(2, Some(&lazy), &jp));
                        assert_eq!(a, b, "mu {mu} mass {mass} offset {offset} tilt {tilt}");
                        outcomes[a.0 as usize] += 1;
                        assert_eq!(full.squeeze, lazy.squeeze);
                        for (f, l) in [
                            (full.lambda_full, lazy.lambda_full),
                            (full.lambda_force, lazy.lambda_force),
                        ] {
                            assert!(l.is_nan() || f == l, "{f} vs {l}");
                        }
                    }
                }
            }
        }
        // The grid covers every outcome, so the equality above is not vacuous.
        assert!(outcomes.iter().all(|&n| n > 0), "{outcomes:?}");
    }

    #[test]
    fn two_point_pinch() {
        // Friction capacity 2 mu F = 12 N against 10 N: lambda 1.2.
        let s = pinch(0.6, 1.0, 0.0);
        assert!(
            (s.lambda_full - 1.2 * (core::f64::consts::PI / 8.0).cos()).abs() < 0.13,
            "{s:?}"
        );
        assert!(s.lambda_force >= s.lambda_full - 1e-9);
        assert!((s.squeeze - 2.0).abs() < 1e-6, "{s:?}");
        assert!(
            (s.squeeze_forces[0] - 10.0).abs() < 1e-6 && (s.squeeze_forces[2] - 10.0).abs() < 1e-6,
            "{s:?}"
        );
        // No friction: nothing carries the weight, but the contacts still squeeze.
        let s = pinch(0.0, 1.0, 0.0);
        assert!(s.lambda_full.abs() < 1e-9 && (s.squeeze - 2.0).abs() < 1e-6);
        // Centre of mass off the contact line: two point contacts cannot resist the torque
        // about their common axis... they can (friction along z gives torque about x) only
        // with the couple; an offset along y needs torque about x: f_z at both points at
        // y = 0 gives none, so the full balance fails while force balance holds.
        let s = pinch(0.6, 0.1, 0.05);
        assert!(s.lambda_full < 1e-6 && s.lambda_force > 5.0, "{s:?}");
    }

    #[test]
    fn one_sided_contacts_do_not_squeeze() {
        let c = [
            Contact {
                finger: 0,
                point: DVec3::new(0.03, 0.01, 0.0),
                normal: -DVec3::X,
            },
            Contact {
                finger: 1,
                point: DVec3::new(0.03, -0.01, 0.0),
                normal: -DVec3::X,
            },
        ];
        let s = analyse(&Problem {
            contacts: &c,
            com: DVec3::ZERO,
            friction: 0.5,
            finger_force: [10.0; 3],
            load: DVec3::new(0.0, 0.0, 1.0),
            torque_scale: 0.05,
        })
        .unwrap();
        assert!(s.squeeze < 1e-9 && s.lambda_full < 1e-9, "{s:?}");
    }
}
