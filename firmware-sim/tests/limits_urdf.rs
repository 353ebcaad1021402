//! The controller's joint table against the URDF it was copied from.

use firmware_sim::limits::{Limits, IIWA7_JOINTS};

fn attr(tag: &str, name: &str) -> f64 {
    let key = format!("{name}=\"");
    let start = tag.find(&key).unwrap_or_else(|| panic!("{name} in {tag}")) + key.len();
    let end = start + tag[start..].find('"').unwrap();
    tag[start..end].trim().parse().unwrap()
}

fn tag<'a>(s: &'a str, open: &str) -> &'a str {
    let start = s.find(open).unwrap_or_else(|| panic!("{open}"));
    let end = start + s[start..].find("/>").unwrap();
    &s[start..end]
}

#[test]
fn joint_table_matches_the_urdf() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../shared/data/robots/kuka-iiwa/iiwa7_expanded.urdf"
    );
    let Ok(urdf) = std::fs::read_to_string(path) else {
        eprintln!("skipped: {path} not found");
        return;
    };
    for j in IIWA7_JOINTS.iter() {
        let at = urdf
            .find(&format!("<joint name=\"{}\" type=\"revolute\">", j.name))
            .unwrap_or_else(|| panic!("{} not in the URDF", j.name));
        let body = &urdf[at..];
        let body = &body[..body.find("</joint>").unwrap()];
        let limit = tag(body, "<limit ");
        let safety = tag(body, "<safety_controller ");
        assert_eq!(attr(limit, "lower"), j.lower, "{}", j.name);
        assert_eq!(attr(limit, "upper"), j.upper, "{}", j.name);
        assert_eq!(attr(limit, "velocity"), j.velocity, "{}", j.name);
        assert_eq!(attr(limit, "effort"), j.effort, "{}", j.name);
        assert_eq!(attr(safety, "soft_lower_limit"), j.soft_lower, "{}", j.name);
        assert_eq!(attr(safety, "soft_upper_limit"), j.soft_upper, "{}", j.name);
    }
    let l = Limits::default();
    let d = Limits::datasheet();
    for i in 0..7 {
        assert!(d.position[i].0 > l.position[i].0 && d.position[i].1 < l.position[i].1);
        assert!(d.velocity[i] < l.velocity[i]);
    }
}
