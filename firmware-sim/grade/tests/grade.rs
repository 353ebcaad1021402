//! The engine's grades on scenes whose outcome is known from first principles.

mod synthetic;

use protograsp_grade::{grade, GradeParams, Hand, Outcome};
use synthetic::{box_at, down, task, BOX, PADS_X};

#[test]
fn a_box_squeezed_at_its_centre_is_firm() {
    let hand = Hand::sdh().unwrap();
    let t = synthetic::box_centre();
    let g = grade(&hand, &t, &GradeParams::default()).unwrap();
    assert_eq!(g.outcome, Outcome::Firm, "{} {:?}", g.reason, g.measures);
    assert_eq!(g.fingers_on_object, 3, "{g:?}");
    // It rose with the hand (10 cm) and barely moved in it.
    assert!(
        (g.measures.object_rise - 0.1).abs() < 0.005,
        "{:?}",
        g.measures
    );
    assert!(g.measures.lift_shift < 0.003, "{:?}", g.measures);
    // The open hand came down around it without pushing it.
    assert!(
        g.measures.approach_shift < 0.002,
        "{:?} {:?}",
        g.measures,
        g.pushes
    );
    assert!(g.trace.len() > 100);
    // Frictionless pads cannot lift it.
    let t0 = synthetic::box_frictionless();
    let g0 = grade(&hand, &t0, &GradeParams::default()).unwrap();
    assert_eq!(g0.outcome, Outcome::Failure, "{}", g0.reason);
    assert!(g0.reason.starts_with("not lifted"), "{}", g0.reason);
}

#[test]
fn a_bar_held_at_one_end_turns() {
    let hand = Hand::sdh().unwrap();
    // A 30 cm bar lying along y, held 12 cm from its centre of mass.
    let t = synthetic::bar_end();
    let g = grade(&hand, &t, &GradeParams::default()).unwrap();
    assert_ne!(g.outcome, Outcome::Firm, "{} {:?}", g.reason, g.measures);
    assert!(
        g.measures.lift_turn > 5f64.to_radians() || g.outcome == Outcome::Failure,
        "{:?}",
        g.measures
    );
    assert!(!g.slips.is_empty(), "{g:?}");
    // Held at its centre instead, the same bar is firm.
    let c = synthetic::bar_centre();
    let gc = grade(&hand, &c, &GradeParams::default()).unwrap();
    assert_eq!(gc.outcome, Outcome::Firm, "{} {:?}", gc.reason, gc.measures);
}

#[test]
fn a_hand_sweeping_through_the_object_pushes_it() {
    let hand = Hand::sdh().unwrap();
    // The open hand sweeps sideways (along y) at grasp height through a box 14 cm across the
    // closing axis: it does not fit between the open fingers.
    let t = synthetic::wide_sweep();
    let g = grade(&hand, &t, &GradeParams::default()).unwrap();
    assert_eq!(g.outcome, Outcome::Failure, "{}", g.reason);
    assert!(
        g.reason.starts_with("pushed away") || g.reason.starts_with("knocked over"),
        "{}",
        g.reason
    );
    assert!(!g.pushes.is_empty());
    assert!(g.pushes.iter().any(|p| p.shift > 0.02), "{:?}", g.pushes);
}

#[test]
fn the_same_task_gives_the_same_grade_on_one_and_two_threads() {
    let hand = Hand::sdh().unwrap();
    let t = task(box_at(BOX, PADS_X, 0.02, 0.4, 0.5), down(0.6, 0.0, 0.28));
    let p = GradeParams::default();
    let a = grade(&hand, &t, &p).unwrap();
    let b = grade(&hand, &t, &p).unwrap();
    assert_eq!(a, b);
    let on = |n: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap();
        // Two grades at once on the pool, as a parallel evaluation runs them.
        pool.install(|| {
            let (x, y) = rayon::join(
                || grade(&hand, &t, &p).unwrap(),
                || grade(&hand, &t, &p).unwrap(),
            );
            assert_eq!(x, y);
            x
        })
    };
    assert_eq!(on(1), a);
    assert_eq!(on(2), a);
    // The grade is plain data: it survives a JSON round trip.
    let j = serde_json::to_string(&a).unwrap();
    let back: protograsp_grade::Grade = serde_json::from_str(&j).unwrap();
    assert_eq!(back.outcome, a.outcome);
    assert_eq!(back.pushes, a.pushes);
}

#[test]
fn bad_tasks_are_refused_with_a_reason() {
    let hand = Hand::sdh().unwrap();
    let good = synthetic::box_centre();
    let p = GradeParams::default();
    let mut t = good.clone();
    t.object.mass = 0.0;
    assert!(grade(&hand, &t, &p)
        .unwrap_err()
        .to_string()
        .contains("mass"));
    let mut t = good.clone();
    t.approach.clear();
    assert!(grade(&hand, &t, &p)
        .unwrap_err()
        .to_string()
        .contains("approach"));
    let mut t = good.clone();
    t.force = f64::NAN;
    assert!(grade(&hand, &t, &p)
        .unwrap_err()
        .to_string()
        .contains("force"));
    let mut t = good.clone();
    t.object.parts = vec![vec![[0.0; 3]; 4]];
    assert!(grade(&hand, &t, &p).is_err());
    let mut t = good;
    t.approach[3].opening = 2.0;
    assert!(grade(&hand, &t, &p).is_err());
}
