//! Forward kinematics against an independent reference (scripts/ref_fk.py: xml.etree + 4x4
//! matrices), the Jacobian against finite differences, chain construction and serde.
//!
//! The constants between the BEGIN/END markers are the output of `python3 scripts/ref_fk.py`;
//! regenerate them with that command if the vendored URDFs change.

use protograsp::geometry::{DQuat, DVec3, Pose};
use protograsp::kinematics::urdf::Urdf;
use protograsp::kinematics::{Chain, Sdh};
use protograsp::rng::Rng;
use protograsp::ErrorKind;

#[rustfmt::skip]
#[allow(clippy::approx_constant, clippy::type_complexity, clippy::excessive_precision)]
mod reference {
// BEGIN ref_fk.py (python3 scripts/ref_fk.py)
/// (q, [(link, position, quaternion wxyz)]) in the iiwa_link_0 frame.
pub const IIWA_REF: &[([f64; 7], &[(&str, [f64; 3], [f64; 4])])] = &[
    (
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        &[
            ("iiwa_link_1", [0.0, 0.0, 0.15], [1.0, 0.0, 0.0, 0.0]),
            ("iiwa_link_2", [0.0, 0.0, 0.33999999999999997], [4.3297802811774664e-17, 4.3297802811774664e-17, 0.7071067811865475, 0.7071067811865476]),
            ("iiwa_link_3", [-1.5747477717949504e-33, -1.2858791391047208e-17, 0.5499999999999999], [1.0, -3.0814879110195774e-33, -6.123233995736766e-17, -6.123233995736766e-17]),
            ("iiwa_link_4", [-2.3268289183799715e-17, -1.2858791391047205e-17, 0.74], [0.7071067811865476, 0.7071067811865475, -8.659560562354933e-17, 0.0]),
            ("iiwa_link_5", [-4.898587196589413e-17, 6.162975822039155e-33, 0.95], [1.2246467991473532e-16, -6.123233995736766e-17, 6.123233995736766e-17, 1.0]),
            ("iiwa_link_6", [-8.712137329134271e-17, -0.060699999999999976, 1.14], [1.2989340843532398e-16, 4.329780281177465e-17, 0.7071067811865476, 0.7071067811865475]),
            ("iiwa_link_7", [-8.21738002227874e-17, 2.7755575615628914e-17, 1.2209999999999999], [1.0, 3.0814879110195774e-33, -6.123233995736767e-17, -1.8369701987210297e-16]),
            ("iiwa_link_ee", [-8.768471081895049e-17, 2.7755575615628914e-17, 1.2659999999999998], [1.0, 3.0814879110195774e-33, -6.123233995736767e-17, -1.8369701987210297e-16]),
        ],
    ),
    (
        [0.3, -0.5, 0.7, 1.2, -0.4, 0.9, -1.1],
        &[
            ("iiwa_link_1", [0.0, 0.0, 0.15], [0.9887710779360422, 0.0, 0.0, 0.14943813247359922]),
            ("iiwa_link_2", [0.0, 0.0, 0.33999999999999997], [0.07059288589999418, -0.2753603505648709, 0.651288474745862, 0.7035741925769523]),
            ("iiwa_link_3", [-0.0961826692779313, -0.029752786191878, 0.5242923379969783], [0.8503006452922329, -0.04915157902114468, -0.2424723516909543, 0.4645213596389284]),
            ("iiwa_link_4", [-0.1832050843389168, -0.05667197369881523, 0.6910330247561491], [0.24264459479493325, 0.5562067704879662, -0.19028090451278826, 0.7717193832332739]),
            ("iiwa_link_5", [-0.3063024913972574, -0.22673702045654626, 0.6860422085098896], [0.29072069796121974, 0.6226281275428011, 0.3524444787721503, -0.6352940893417109]),
            ("iiwa_link_6", [-0.3686143484635191, -0.41596489002491355, 0.6763192538370171], [0.09246633896397935, 0.49454515925739767, -0.4610098427143812, -0.7309890467949127]),
            ("iiwa_link_7", [-0.44366086130554494, -0.4257904200693011, 0.7435276600790823], [0.9355246846240461, 0.31135704537916925, -0.14260036632143033, -0.08669192740288381]),
            ("iiwa_link_ee", [-0.45809670876495145, -0.4508932111664165, 0.7779726334026796], [0.9355246846240461, 0.31135704537916925, -0.14260036632143033, -0.08669192740288381]),
        ],
    ),
    (
        [-2.1, 1.4, -0.6, -1.9, 2.5, -1.7, 2.9],
        &[
            ("iiwa_link_1", [0.0, 0.0, 0.15], [0.49757104789172696, -0.0, -0.0, -0.8674232255940169]),
            ("iiwa_link_2", [0.0, 0.0, 0.33999999999999997], [0.2424653649057489, 0.6957831356268266, -0.12603899466951066, 0.6642368153159851]),
            ("iiwa_link_3", [-0.10447509606736768, -0.17863638183040487, 0.3756931000090506], [0.16750555358617136, 0.4391237455137998, 0.471366910883455, -0.7462743871847076]),
            ("iiwa_link_4", [-0.19900018298546224, -0.3402597749150569, 0.4079868571600964], [0.8120725544651364, -0.4076329232046014, -0.23584319673481052, 0.3446034717730584]),
            ("iiwa_link_5", [-0.27615652234235905, -0.24992455910717382, 0.2348209018398125], [0.29564243160157805, -0.6890429773978481, -0.6614526959038205, -0.017194738060889454]),
            ("iiwa_link_6", [-0.2900171054427936, -0.1651669094691543, 0.05479725043824063], [0.8017842451028869, 0.1769299885012164, -0.5256985292910792, -0.22243844041655503]),
            ("iiwa_link_7", [-0.3321402389325957, -0.10027955624392619, 0.12007177086102726], [0.6232649586652556, -0.41277871533495697, -0.2661174438384824, -0.6085524049342766]),
            ("iiwa_link_ee", [-0.32446001672661506, -0.06255003349846529, 0.14336334230364378], [0.6232649586652556, -0.41277871533495697, -0.2661174438384824, -0.6085524049342766]),
        ],
    ),
    (
        [1.0, 2.0, 2.9, -0.1, -2.9, 0.05, -3.0],
        &[
            ("iiwa_link_1", [0.0, 0.0, 0.15], [0.8775825618903728, 0.0, 0.0, 0.47942553860420295]),
            ("iiwa_link_2", [0.0, 0.0, 0.33999999999999997], [0.7053354692273113, -0.3390050494210449, -0.6205445805637456, -0.050018754981393174]),
            ("iiwa_link_3", [0.10317205425111522, 0.16068095425920143, 0.25260916432510006], [0.2000095567672852, -0.6844655458731266, -0.48946944213727384, -0.5019190760752006]),
            ("iiwa_link_4", [0.1965181985735528, 0.30605896049371695, 0.17354126538114303], [0.6241967551433716, -0.3070977271465561, -0.717262424565404, -0.04005010807055858]),
            ("iiwa_link_5", [0.29953109787158083, 0.47577548992019847, 0.10509681916638745], [0.28711829160775365, -0.7114300961375761, -0.3960179105642429, -0.5045791508239866]),
            ("iiwa_link_6", [0.44452405867908895, 0.5976755661557014, 0.04263160700753071], [0.7077786075324968, -0.3158587975570427, -0.629119231329049, -0.05909023182494344]),
            ("iiwa_link_7", [0.4317000194957555, 0.6936006738040901, 0.012976797251449568], [0.31085832358189114, -0.7505199102959421, -0.3508606032834405, -0.46581520367288093]),
            ("iiwa_link_ee", [0.45334822762922466, 0.7293074146098725, -0.0037976996303848154], [0.31085832358189114, -0.7505199102959421, -0.3508606032834405, -0.46581520367288093]),
        ],
    ),
];
/// Joint order of SDH_REF's q.
pub const SDH_REF_JOINTS: [&str; 7] = ["sdh_knuckle_joint", "sdh_finger_12_joint", "sdh_finger_13_joint", "sdh_finger_22_joint", "sdh_finger_23_joint", "sdh_thumb_2_joint", "sdh_thumb_3_joint"];
/// (q, [(link, position, quaternion wxyz)]) in the sdh_palm_link frame.
pub const SDH_REF: &[([f64; 7], &[(&str, [f64; 3], [f64; 4])])] = &[
    (
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        &[
            ("sdh_finger_11_link", [0.01905, 0.033, 0.0745], [1.7948965149208059e-09, 0.0, 0.0, 1.0]),
            ("sdh_finger_12_link", [0.01905, 0.033, 0.091], [1.7948965149208059e-09, 0.0, 0.0, 1.0]),
            ("sdh_finger_13_link", [0.01905, 0.033, 0.1775], [1.7948965149208059e-09, 0.0, 0.0, 1.0]),
            ("sdh_finger_21_link", [0.01905, -0.033, 0.0745], [1.7948965149208059e-09, 0.0, 0.0, 1.0]),
            ("sdh_finger_22_link", [0.01905, -0.033, 0.091], [1.7948965149208059e-09, 0.0, 0.0, 1.0]),
            ("sdh_finger_23_link", [0.01905, -0.033, 0.1775], [1.7948965149208059e-09, 0.0, 0.0, 1.0]),
            ("sdh_thumb_1_link", [-0.03811, 0.0, 0.0745], [1.0, 0.0, 0.0, 0.0]),
            ("sdh_thumb_2_link", [-0.03811, 0.0, 0.091], [1.0, 0.0, 0.0, 0.0]),
            ("sdh_thumb_3_link", [-0.03811, 0.0, 0.1775], [1.0, 0.0, 0.0, 0.0]),
            ("sdh_grasp_link", [0.0, 0.0, 0.15], [1.0, 0.0, 0.0, 0.0]),
        ],
    ),
    (
        [1.0471975511965976, -0.5, 0.4, -0.3, 0.2, 0.6, -0.7],
        &[
            ("sdh_finger_11_link", [0.01905, 0.033, 0.0745], [0.499999998445574, -0.0, -0.0, -0.8660254046818868]),
            ("sdh_finger_12_link", [0.01905, 0.033, 0.091], [0.4844562093492197, -0.2142581139332993, -0.1237019792426903, -0.8391027721132682]),
            ("sdh_finger_13_link", [0.03978515467355684, 0.06891434109966002, 0.16691089160351724], [0.49937512864499967, -0.04328323029330373, -0.02498958455765022, -0.8649430984346906]),
            ("sdh_finger_21_link", [0.01905, -0.033, 0.0745], [0.5000000015544259, 0.0, 0.0, 0.8660254028869905]),
            ("sdh_finger_22_link", [0.01905, -0.033, 0.091], [0.4943855405049926, 0.1294172188821282, -0.07471906646909013, 0.8563008711325648]),
            ("sdh_finger_23_link", [0.03183124885863292, -0.05513777259086208, 0.1736366063093649], [0.4993751317499664, 0.04328323020359628, -0.024989584713028073, 0.8649430966420373]),
            ("sdh_thumb_1_link", [-0.03811, 0.0, 0.0745], [1.0, 0.0, 0.0, 0.0]),
            ("sdh_thumb_2_link", [-0.03811, 0.0, 0.091], [0.955336489125606, 0.0, 0.2955202066613396, 0.0]),
            ("sdh_thumb_3_link", [0.01073157394867056, 0.0, 0.16239153068968715], [0.9987502603949663, 0.0, -0.0499791692706783, 0.0]),
            ("sdh_grasp_link", [0.0, 0.0, 0.15], [1.0, 0.0, 0.0, 0.0]),
        ],
    ),
];
// END ref_fk.py
}
use reference::*;

fn pose_close(p: &Pose, t: [f64; 3], q: [f64; 4], tol: f64) -> bool {
    let r = DQuat::from_xyzw(q[1], q[2], q[3], q[0]);
    (p.t - DVec3::from_array(t)).length() < tol && p.r.dot(r).abs() > 1.0 - tol
}

#[test]
fn iiwa_fk_matches_reference() {
    let c = Chain::iiwa7().unwrap();
    let names = c.link_names();
    assert_eq!(names[0], "iiwa_link_0");
    for (q, links) in IIWA_REF {
        let poses = c.link_poses(q).unwrap();
        for (name, t, r) in links.iter() {
            let i = names.iter().position(|n| n == name).unwrap();
            assert!(
                pose_close(&poses[i], *t, *r, 1e-12),
                "{name} at {q:?}: {:?} vs {t:?} {r:?}",
                poses[i]
            );
        }
        let tip = c.forward(q).unwrap();
        let (_, t, r) = links.last().unwrap();
        assert!(pose_close(&tip, *t, *r, 1e-12));
    }
}

#[test]
fn sdh_fk_matches_reference() {
    let h = Sdh::new().unwrap();
    for (q, links) in SDH_REF {
        let joints: Vec<(&str, f64)> = SDH_REF_JOINTS
            .iter()
            .copied()
            .zip(q.iter().copied())
            .collect();
        let poses = h.link_poses(&joints).unwrap();
        for (name, t, r) in links.iter() {
            let p = poses.iter().find(|(n, _)| n == name).unwrap().1;
            assert!(
                pose_close(&p, *t, *r, 1e-12),
                "{name}: {p:?} vs {t:?} {r:?}"
            );
        }
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    let c = Chain::iiwa7().unwrap();
    let mut rng = Rng::new(11);
    for _ in 0..20 {
        let q = c.random_configuration(&mut rng);
        let j = c.jacobian(&q).unwrap();
        assert_eq!(j.len(), 7);
        let t0 = c.forward(&q).unwrap();
        let h = 1e-6;
        for (i, col) in j.iter().enumerate() {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[i] += h;
            qm[i] -= h;
            let (tp, tm) = (c.forward(&qp).unwrap(), c.forward(&qm).unwrap());
            let v = (tp.t - tm.t) / (2.0 * h);
            // Angular velocity from the relative rotation tp * tm^-1 (base frame).
            let d = (tp.r * tm.r.conjugate()).normalize();
            let (axis, ang) = d.to_axis_angle();
            let w = axis * ang / (2.0 * h);
            let lin = DVec3::new(col[0], col[1], col[2]);
            let rot = DVec3::new(col[3], col[4], col[5]);
            assert!((lin - v).length() < 1e-7, "joint {i}: {lin} vs {v}");
            assert!((rot - w).length() < 1e-7, "joint {i}: {rot} vs {w}");
            let _ = t0;
        }
    }
}

#[test]
fn chain_checks_inputs_and_limits() {
    let c = Chain::iiwa7().unwrap();
    assert_eq!(
        c.forward(&[0.0; 6]).unwrap_err().kind(),
        ErrorKind::Mismatch
    );
    let mut q = [0.0; 7];
    q[2] = f64::NAN;
    assert_eq!(c.forward(&q).unwrap_err().kind(), ErrorKind::NonFinite);
    q[2] = 0.0;
    c.check_limits(&q).unwrap();
    q[3] = 2.2;
    let e = c.check_limits(&q).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidParameter);
    assert!(
        e.message().contains("iiwa_joint_4") && e.message().contains("upper limit 2.094"),
        "{e}"
    );
    q[3] = -2.2;
    assert!(c
        .check_limits(&q)
        .unwrap_err()
        .message()
        .contains("lower limit"));
    // Limits from the URDF.
    assert!((c.joints()[6].upper - 3.0543261909900763).abs() < 1e-15);
    assert_eq!(c.joints()[0].velocity, 10.0);
    assert_eq!(c.joints()[0].effort, 300.0);
}

#[test]
fn chain_from_urdf_errors() {
    let u = Urdf::parse(protograsp::kinematics::chain::IIWA7_URDF).unwrap();
    assert!(Chain::from_urdf(&u, "iiwa_link_0", "nope").is_err());
    let e = Chain::from_urdf(&u, "iiwa_link_ee", "iiwa_link_0").unwrap_err();
    assert!(e.message().contains("not below"), "{e}");
    // A sub-chain works and matches the full chain's link pose.
    let sub = Chain::from_urdf(&u, "iiwa_link_0", "iiwa_link_4").unwrap();
    assert_eq!(sub.dof(), 4);
    let full = Chain::iiwa7().unwrap();
    let q = [0.3, -0.5, 0.7, 1.2, -0.4, 0.9, -1.1];
    let a = sub.forward(&q[..4]).unwrap();
    let b = full.link_poses(&q).unwrap()[4];
    assert!((a.t - b.t).length() < 1e-12 && a.angle_to(&b) < 1e-7);
    // Only fixed joints between the links: no movable joint.
    assert_eq!(
        Chain::from_urdf(&u, "world", "iiwa_link_0")
            .unwrap_err()
            .kind(),
        ErrorKind::Empty
    );
}

#[test]
fn chain_serde_round_trip_and_validation() {
    let c = Chain::iiwa7().unwrap();
    let s = serde_json::to_string(&c).unwrap();
    let d: Chain = serde_json::from_str(&s).unwrap();
    let q = [0.3, -0.5, 0.7, 1.2, -0.4, 0.9, -1.1];
    let (a, b) = (c.forward(&q).unwrap(), d.forward(&q).unwrap());
    assert!((a.t - b.t).length() < 1e-12 && a.angle_to(&b) < 1e-7);
    assert_eq!(c.reach().unwrap().max, d.reach().unwrap().max);
    let bad = s.replacen("\"lower\":-2.9670597283903604", "\"lower\":9.0", 1);
    assert_ne!(bad, s);
    assert!(serde_json::from_str::<Chain>(&bad).is_err());
    let bad_axis = s.replacen("\"axis\":[0.0,0.0,1.0]", "\"axis\":[0.0,0.0,2.0]", 1);
    assert_ne!(bad_axis, s);
    assert!(serde_json::from_str::<Chain>(&bad_axis).is_err());
}

#[test]
fn vendored_urdfs_parse_and_bad_urdfs_fail() {
    for (s, n) in [
        (protograsp::kinematics::chain::IIWA7_URDF, 10),
        (protograsp::kinematics::sdh::SDH_URDF, 13),
    ] {
        let u = Urdf::parse(s).unwrap();
        assert_eq!(u.links.len(), n, "{}", u.name);
        assert_eq!(u.root_link().unwrap(), "world");
    }
    let u = Urdf::parse(protograsp::kinematics::sdh::SDH_URDF).unwrap();
    let m = u
        .joint("sdh_finger_21_joint")
        .unwrap()
        .mimic
        .as_ref()
        .unwrap();
    assert_eq!(
        (m.joint.as_str(), m.multiplier, m.offset),
        ("sdh_knuckle_joint", 1.0, 0.0)
    );
    // Hostile and truncated inputs: typed errors, no panic.
    let src = protograsp::kinematics::chain::IIWA7_URDF;
    for cut in [0, 10, 100, 1000, 5000, src.len() - 20] {
        let e = Urdf::parse(&src[..cut]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Format, "{e}");
    }
    let cases = [
        (
            src.replacen(
                "<parent link=\"iiwa_link_0\"/>",
                "<parent link=\"iiwa_link_9\"/>",
                1,
            ),
            "iiwa_link_9",
        ),
        (
            src.replacen("type=\"revolute\"", "type=\"spherical\"", 1),
            "spherical",
        ),
        (
            src.replacen("lower=\"-2.9670597283903604\"", "lower=\"abc\"", 1),
            "'lower'",
        ),
        (
            src.replacen(
                "<child link=\"iiwa_link_4\"/>",
                "<child link=\"iiwa_link_2\"/>",
                1,
            ),
            "already has parent",
        ),
        (
            src.replacen("<mesh filename", "<mesh file", 1),
            "'filename'",
        ),
        (
            src.replacen(
                "<robot name=\"iiwa7\">",
                "<robot name=\"iiwa7\"><link name=\"stray\"/>",
                1,
            ),
            "several root links",
        ),
    ];
    for (xml, needle) in cases {
        let e = Urdf::parse(&xml).unwrap_err();
        assert!(e.message().contains(needle), "'{needle}' not in '{e}'");
    }
}
