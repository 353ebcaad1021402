//! `protograsp plan --json` prints the plan the browser makes, byte for byte: on the shipped
//! rendered mug snapshot its `choice` is `web/tests/data/mug_plan.json`, the recorded native
//! plan the browser's wasm-bindgen test and the end-to-end test compare the page with. Bad
//! start joints are refused with a message and a non-zero exit code.
//!
//! The binary is looked up next to this test's executable (built by `cargo test --workspace`
//! or `cargo build`); the test says so and passes without checking when it is missing.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

const CAMERA: &str = "--camera-pose=0.15,0.0,0.75,0.199262,-0.67845,0.67845,-0.199262";

#[test]
fn the_cli_plans_the_mug_as_the_browser_does() {
    let Some(bin) = protograsp_tests::workspace_bin("protograsp") else {
        eprintln!("skipping: the protograsp binary is not built next to this test");
        return;
    };
    let out = Command::new(&bin)
        .arg("plan")
        .arg(root().join("www/assets/mug_snapshot.pcd"))
        .arg("--dict")
        .arg(root().join("www/assets/dictionary.json"))
        .args([CAMERA, "--seed", "0", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let recorded = std::fs::read_to_string(root().join("web/tests/data/mug_plan.json")).unwrap();
    assert!(
        text.trim_end() == format!("{{\"choice\":{recorded}}}"),
        "`protograsp plan --json` differs from web/tests/data/mug_plan.json (re-bless it with PROTOGRASP_BLESS=1 cargo test -p protograsp-web after a deliberate change)"
    );
    let bad = Command::new(&bin)
        .arg("plan")
        .arg(root().join("www/assets/mug_snapshot.pcd"))
        .arg("--dict")
        .arg(root().join("www/assets/dictionary.json"))
        .args(["--start", "0,0,0", "--json"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("--start") && err.contains("7 numbers"),
        "{err}"
    );
}
