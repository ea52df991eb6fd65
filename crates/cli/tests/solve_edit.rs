//! `troupe solve` and `troupe edit` end to end: the binary on the shipped demo and on small problems.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use std::path::PathBuf;
use std::process::Command;

fn troupe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_troupe"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn problem() -> serde_json::Value {
    let points: Vec<[f64; 2]> = (0..90).map(|i| [0.0, i as f64 * 0.04]).collect();
    serde_json::json!({
        "paths": [{"points": points, "frame_time": 1.0 / 30.0}],
        "constraints": [
            {"type": "pin_position", "path": 0, "frame": 0, "target": [0.0, 0.0], "hard": true},
            {"type": "pin_position", "path": 0, "frame": 89, "target": [1.0, 3.5], "hard": true},
            {"type": "duration", "path": 0, "from": 0, "to": 89, "duration": 4.0, "hard": true}
        ]
    })
}

#[test]
fn solve_meets_hard_constraints_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("problem.json");
    std::fs::write(&input, serde_json::to_string(&problem()).unwrap()).unwrap();
    let run = |out: &str| {
        let o = troupe()
            .arg("solve")
            .arg(&input)
            .arg("-o")
            .arg(dir.path().join(out))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read_to_string(dir.path().join(out)).unwrap()
    };
    let a = run("a.json");
    let b = run("b.json");
    let va: serde_json::Value = serde_json::from_str(&a).unwrap();
    let vb: serde_json::Value = serde_json::from_str(&b).unwrap();
    // Bit-for-bit the same answer (timings aside).
    assert_eq!(va["paths"], vb["paths"]);
    let end = &va["paths"][0]["points"][89];
    assert!(
        (end[0].as_f64().unwrap() - 1.0).abs() < 1e-9
            && (end[1].as_f64().unwrap() - 3.5).abs() < 1e-9
    );
    let times = va["paths"][0]["times"].as_array().unwrap();
    assert!((times[89].as_f64().unwrap() - times[0].as_f64().unwrap() - 4.0).abs() < 1e-9);
    assert!(va["residuals"]["hard_max"].as_f64().unwrap() < 1e-9);
}

#[test]
fn solve_errors_name_the_json_path() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("bad.json");
    let mut p = problem();
    p["constraints"][1]["frame"] = serde_json::json!(512);
    std::fs::write(&input, serde_json::to_string(&p).unwrap()).unwrap();
    let o = troupe().arg("solve").arg(&input).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("constraints[1]") && err.contains("frame 512 out of range 0..90"),
        "{err}"
    );
    // Contradictory hard pins are named.
    let mut p = problem();
    p["constraints"].as_array_mut().unwrap().push(serde_json::json!({"type": "pin_position", "path": 0, "frame": 89, "target": [2.0, 3.5], "hard": true}));
    std::fs::write(&input, serde_json::to_string(&p).unwrap()).unwrap();
    let o = troupe().arg("solve").arg(&input).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        err.contains("conflict")
            && err.contains("constraints[1]")
            && err.contains("constraints[3]"),
        "{err}"
    );
    // A typo in a field is an error, not a silent default.
    let text = serde_json::to_string(&problem())
        .unwrap()
        .replacen("\"hard\"", "\"hardd\"", 1);
    std::fs::write(&input, text).unwrap();
    let o = troupe().arg("solve").arg(&input).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("constraints[0].hardd"));
}

#[test]
fn edit_writes_bvh_glb_and_report_for_the_demo_scene() {
    let dir = tempfile::tempdir().unwrap();
    let o = troupe()
        .arg("edit")
        .arg(root().join("assets/scenes/demo.json"))
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["A.bvh", "B.bvh", "C.bvh", "scene.glb", "report.json"] {
        assert!(dir.path().join(f).is_file(), "{f} missing");
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["characters"].as_array().unwrap().len(), 3);
    assert!(
        report["solution"]["residuals"]["hard_max"]
            .as_f64()
            .unwrap()
            < 1e-9
    );
    // C carries the crate: both hands stay on it.
    let effectors = report["characters"][2]["effectors"].as_array().unwrap();
    assert_eq!(effectors.len(), 2);
    for e in effectors {
        assert!(
            e["max_distance_m"].as_f64().unwrap() < 0.01
                && e["unreachable_frames"].as_u64() == Some(0),
            "{e}"
        );
    }
    // Feet stay planted as well as in the source clip.
    for c in report["characters"].as_array().unwrap() {
        let s = &c["refinement"]["foot_sliding_m_s"];
        assert!(
            s[2].as_f64().unwrap() <= s[0].as_f64().unwrap() * 1.05 + 1e-3,
            "{s}"
        );
    }
    // A's end was pinned: its path changed length; time was stretched to 9 s.
    let a = &report["characters"][0];
    assert!((a["time_span_s"][1].as_f64().unwrap() - 9.0).abs() < 1e-6);
    // The written BVH loads back with every character on the same clock.
    let frames: Vec<u64> = ["A.bvh", "B.bvh", "C.bvh"]
        .iter()
        .map(|f| {
            let o = troupe()
                .args(["inspect", "--json"])
                .arg(dir.path().join(f))
                .output()
                .unwrap();
            let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            v["clips"][0]["frames"].as_u64().unwrap()
        })
        .collect();
    assert!(frames.iter().all(|f| *f == frames[0]), "{frames:?}");
    // The GLB passes the Khronos validator when it is installed.
    let validator = root().join("tools/node_modules/gltf-validator");
    if validator.is_dir() {
        let o = Command::new("node")
            .arg(root().join("tools/validate-gltf.mjs"))
            .arg(dir.path().join("scene.glb"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    } else if std::env::var_os("CI").is_some() {
        panic!("gltf-validator is not installed (run npm ci in tools/)");
    }
}

#[test]
fn edit_with_discrete_editing_inserts_steps_and_writes_a_scene_that_loads() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let scene = root().join("assets/scenes/stretch.json");
    let run = troupe()
        .args([
            "edit".as_ref(),
            scene.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let d = &report["discrete"];
    let changes = d["changes"].as_array().unwrap();
    assert!(!changes.is_empty(), "{d}");
    let added: i64 = changes
        .iter()
        .map(|c| c["inserted_frames"].as_i64().unwrap() - c["removed_frames"].as_i64().unwrap())
        .sum();
    assert!(added > 0, "a stretched walk gains frames: {d}");
    assert!(
        d["rank_correlation"]["spearman"].as_f64().unwrap() > 0.5,
        "{d}"
    );
    // The edited scene loads on its own, has the added frames, and its end pin moved with the last frame.
    let edited = out.join("scene.json");
    let check = troupe()
        .args(["scene".as_ref(), edited.as_os_str()])
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
    let text: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&edited).unwrap()).unwrap();
    let frames: i64 = text["characters"][0]["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["to"].as_i64().unwrap() - s["from"].as_i64().unwrap_or(0))
        .sum();
    assert_eq!(frames, 121 + added);
    assert_eq!(
        text["constraints"][1]["frame"].as_i64().unwrap(),
        120 + added
    );
    // The same input gives the same output, bit for bit.
    let out2 = dir.path().join("out2");
    let again = troupe()
        .args([
            "edit".as_ref(),
            scene.as_os_str(),
            "--out".as_ref(),
            out2.as_os_str(),
        ])
        .output()
        .unwrap();
    assert!(again.status.success());
    for f in ["scene.json", "walker.bvh", "scene.glb"] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(out2.join(f)).unwrap(),
            "{f} differs between runs"
        );
    }
}

#[test]
fn graph_reports_the_shipped_clips() {
    let run = troupe()
        .args(["graph", "--json"])
        .arg(root().join("assets/clips"))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(v["sources"], 29);
    assert_eq!(v["groups"], 1);
    assert!(v["similar_pairs"].as_u64().unwrap() > 100, "{v}");
    assert_eq!(v["transitions"], 2 * v["similar_pairs"].as_u64().unwrap());
    // A file that is not a clip is a one-line error.
    let bad = troupe()
        .args(["graph"])
        .arg(root().join("README.md"))
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("README.md"), "{err}");
}

#[test]
fn render_writes_a_picture_of_the_demo_and_bad_sizes_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("shot.png");
    let scene = root().join("assets/scenes/demo.json");
    let run = troupe()
        .args([
            "render".as_ref(),
            scene.as_os_str(),
            "--time".as_ref(),
            "3".as_ref(),
        ])
        .args([
            "--size".as_ref(),
            "320x200".as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // Nothing but our own lines on stderr (mesa's Vulkan driver prints "XDG_RUNTIME_DIR is invalid"
    // when it is set up: the GL adapter comes first). Unless a backend was chosen by hand.
    if std::env::var_os("WGPU_BACKEND").is_none() {
        assert!(
            run.stderr.is_empty(),
            "render's stderr: {}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // Width and height from the IHDR chunk.
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert_eq!((w, h), (320, 200));
    // A character, a path, a grid: more than a few kilobytes of picture, not one flat colour.
    assert!(bytes.len() > 5_000, "{} bytes", bytes.len());
    let bad = troupe()
        .args([
            "render".as_ref(),
            scene.as_os_str(),
            "--size".as_ref(),
            "0x5".as_ref(),
        ])
        .args(["--out".as_ref(), dir.path().join("bad.png").as_os_str()])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--size"));
    assert!(!dir.path().join("bad.png").exists());
}
