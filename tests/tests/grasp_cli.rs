//! The robot commands end to end, as processes: a `firmware-sim` server with an object on the
//! table, `protograsp robot state`, `protograsp robot move-joints` (refused out of the limits,
//! with a non-zero exit code), an unreachable robot, and `protograsp grasp` (render, plan,
//! approach, close, lift, outcome) over TCP.
//!
//! The binaries are looked up next to this test's executable (`cargo test --workspace` builds
//! `firmware-sim`; `protograsp` is built by `cargo build` or the main job); the test says so
//! and passes without checking when they are missing.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn server(sim: &Path, extra: &[&str]) -> (Server, String) {
    let mut child = Command::new(sim)
        // A generous watchdog: the test machine may be loaded by parallel builds.
        .args(["--listen", "127.0.0.1:0", "--watchdog-ms", "5000"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start firmware-sim");
    let out = child.stdout.take().unwrap();
    let mut line = String::new();
    BufReader::new(out).read_line(&mut line).unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .expect("listening line")
        .to_string();
    (Server(child), format!("tcp://{addr}"))
}

#[test]
fn robot_commands_and_a_grasp_over_tcp() {
    let (Some(cli), Some(sim)) = (
        protograsp_tests::workspace_bin("protograsp"),
        protograsp_tests::workspace_bin("firmware-sim"),
    ) else {
        eprintln!(
            "grasp_cli: protograsp or firmware-sim binary not built next to the tests; skipped"
        );
        return;
    };
    // The YCB mug standing on the table at (0.6, 0.18), as in scene mug_3 of data/scenes/novel.json.
    let scenes: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("data/scenes/novel.json")).unwrap(),
    )
    .unwrap();
    let scene = scenes["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "mug_3")
        .unwrap()
        .clone();
    let join = |v: &serde_json::Value| {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap().to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let pose = join(&scene["pose"]);
    let camera = join(&scene["camera_pose"]);
    let mesh = root().join("data/meshes/ycb-novel/mug.obj");
    let (_srv, robot) = server(
        &sim,
        &[
            "--object",
            mesh.to_str().unwrap(),
            "--object-pose",
            &pose,
            "--mass",
            "0.118",
            "--friction",
            "0.5",
        ],
    );

    let out = Command::new(&cli)
        .args(["robot", "state", "--robot", &robot, "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["joints"].as_array().unwrap().len(), 7);

    let out = Command::new(&cli)
        .args([
            "robot",
            "move-joints",
            "--robot",
            &robot,
            "0,2.5,0,-1.4,0,1.1,0",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("joint 2 (iiwa_joint_2)") && err.contains("2.0944"),
        "{err}"
    );

    let out = Command::new(&cli)
        .args([
            "robot",
            "move-joints",
            "--robot",
            &robot,
            "0,0.7,0,-1.4,0,1.1,0",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let gone = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let nobody = format!("tcp://{}", gone.local_addr().unwrap());
    drop(gone);
    let out = Command::new(&cli)
        .args([
            "robot",
            "state",
            "--robot",
            &nobody,
            "--timeout-ms",
            "100",
            "--connect-attempts",
            "1",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unreachable"));

    // Plan on a rendered snapshot and execute over TCP.
    let tmp = std::env::temp_dir().join(format!("protograsp-grasp-cli-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let dict = tmp.join("dict.json");
    let snap = tmp.join("snap.pcd");
    let st = Command::new(&cli)
        .args([
            "learn",
            root().join("data/demos.json").to_str().unwrap(),
            "--out",
            dict.to_str().unwrap(),
            "--quiet",
        ])
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    let st = Command::new(&cli)
        .args([
            "render",
            mesh.to_str().unwrap(),
            &format!("--object-pose={pose}"),
            &format!("--camera-pose={camera}"),
            "--out",
            snap.to_str().unwrap(),
        ])
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    let out = Command::new(&cli)
        .args([
            "grasp",
            snap.to_str().unwrap(),
            "--dict",
            dict.to_str().unwrap(),
            &format!("--camera-pose={camera}"),
            "--robot",
            &robot,
            "--json",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let outcome = v["outcome"]
        .as_str()
        .expect("the simulator judges the grasp");
    assert!(["firm", "loose", "failure"].contains(&outcome), "{v}");
    assert_eq!(v["plan"]["joints"].as_array().unwrap().len(), 7);
    assert_eq!(v["robot"]["mode"], "Holding");
    let _ = std::fs::remove_dir_all(&tmp);
}
