//! The BVH files Troupe writes read the same in every reader: Troupe's own, an independent reader written
//! here from the BVH format's rules (in both of the conventions readers use for position channels), and
//! three.js's `BVHLoader` (run by `tools/bvh-fk-three.mjs`). With `TROUPE_BVH_READERS=bvhio,blender` the
//! Python readers of `tools/bvh-fk-python.py` are compared as well (bvhio, and Blender 4.5 as a module).
//!
//! The reference is the motion before it was written: Troupe's reading of the source file (a shared BVH
//! of every family, a glTF character) or the solved clip of `troupe edit`, by forward kinematics.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::print_stdout
)] // a panic is a failing test; the figures are printed

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use glam::{DQuat, DVec3};
use motion_core::io::bvh::{self, BvhOptions, TPoseMode};

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("..")
}

/// `../shared`, or `None` outside CI; under `CI=true` a missing `../shared` fails the test.
fn shared() -> Option<PathBuf> {
    let dir = std::env::var_os("TROUPE_SHARED")
        .map_or_else(|| workspace_root().join("..").join("shared"), PathBuf::from);
    if dir.join("mocap").is_dir() {
        return Some(dir);
    }
    assert!(
        std::env::var("CI").map_or(true, |v| v != "true"),
        "../shared is missing, and CI needs it"
    );
    eprintln!("../shared not found: skipping");
    None
}

fn troupe(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_troupe"))
        .args(args)
        .output()
        .expect("run troupe");
    assert!(
        out.status.success(),
        "troupe {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

// ---------------------------------------------------------------------------------------------------
// An independent BVH reader, from the format's rules
// ---------------------------------------------------------------------------------------------------

/// One joint as the file states it.
struct SpecJoint {
    name: String,
    parent: Option<usize>,
    offset: DVec3,
    channels: Vec<String>,
    end_site: bool,
}

/// A BVH file: hierarchy in file order and one row of numbers per frame.
struct SpecBvh {
    joints: Vec<SpecJoint>,
    rows: Vec<Vec<f64>>,
}

/// How a reader combines a joint's position channels with its `OFFSET`.
#[derive(Clone, Copy, Debug)]
enum PositionRule {
    /// The channels are added to the offset (three.js).
    Add,
    /// The channels replace the offset (Blender, bvhio).
    Replace,
}

fn parse_spec(text: &str) -> SpecBvh {
    let mut tokens = text.split_whitespace();
    let mut joints: Vec<SpecJoint> = Vec::new();
    let mut stack: Vec<usize> = Vec::new();
    let mut pending: Option<SpecJoint> = None;
    assert_eq!(tokens.next(), Some("HIERARCHY"));
    let number = |t: &mut std::str::SplitWhitespace<'_>| -> f64 {
        t.next().unwrap().parse::<f64>().unwrap()
    };
    loop {
        let token = tokens.next().expect("MOTION");
        match token {
            "ROOT" | "JOINT" => {
                pending = Some(SpecJoint {
                    name: tokens.next().unwrap().to_owned(),
                    parent: stack.last().copied(),
                    offset: DVec3::ZERO,
                    channels: Vec::new(),
                    end_site: false,
                });
            }
            "End" => {
                assert_eq!(tokens.next(), Some("Site"));
                pending = Some(SpecJoint {
                    name: String::from("End Site"),
                    parent: stack.last().copied(),
                    offset: DVec3::ZERO,
                    channels: Vec::new(),
                    end_site: true,
                });
            }
            "{" => {
                joints.push(pending.take().expect("a joint before {"));
                stack.push(joints.len() - 1);
            }
            "}" => {
                stack.pop();
            }
            "OFFSET" => {
                let j = joints.last_mut().unwrap();
                j.offset = DVec3::new(
                    number(&mut tokens),
                    number(&mut tokens),
                    number(&mut tokens),
                );
            }
            "CHANNELS" => {
                let n: usize = tokens.next().unwrap().parse().unwrap();
                let j = joints.last_mut().unwrap();
                j.channels = (0..n).map(|_| tokens.next().unwrap().to_owned()).collect();
            }
            "MOTION" => break,
            other => panic!("unexpected token {other}"),
        }
    }
    assert_eq!(tokens.next(), Some("Frames:"));
    let frames: usize = tokens.next().unwrap().parse().unwrap();
    assert_eq!(tokens.next(), Some("Frame"));
    assert_eq!(tokens.next(), Some("Time:"));
    let _frame_time = number(&mut tokens);
    let width: usize = joints.iter().map(|j| j.channels.len()).sum();
    let values: Vec<f64> = tokens.map(|t| t.parse::<f64>().unwrap()).collect();
    assert_eq!(
        values.len(),
        frames * width,
        "numbers in the MOTION section"
    );
    let rows = values.chunks(width.max(1)).map(<[f64]>::to_vec).collect();
    SpecBvh { joints, rows }
}

impl SpecBvh {
    /// World positions of the joints (end sites left out) at frame `f`, by name, in file units.
    fn positions(&self, f: usize, rule: PositionRule) -> Vec<(String, DVec3)> {
        let row = &self.rows[f];
        let mut k = 0;
        let mut world: Vec<(DVec3, DQuat)> = Vec::with_capacity(self.joints.len());
        let mut out = Vec::new();
        for j in &self.joints {
            let mut position: Option<DVec3> = None;
            // Rotations compose in the order the channels are listed: R = R_c1 R_c2 R_c3.
            let mut rotation = DQuat::IDENTITY;
            for c in &j.channels {
                let v = row[k];
                k += 1;
                let p = position.get_or_insert(DVec3::ZERO);
                match c.as_str() {
                    "Xposition" => p.x = v,
                    "Yposition" => p.y = v,
                    "Zposition" => p.z = v,
                    "Xrotation" => rotation *= DQuat::from_rotation_x(v.to_radians()),
                    "Yrotation" => rotation *= DQuat::from_rotation_y(v.to_radians()),
                    "Zrotation" => rotation *= DQuat::from_rotation_z(v.to_radians()),
                    other => panic!("channel {other}"),
                }
            }
            let has_position = j.channels.iter().any(|c| c.ends_with("position"));
            let local = match (has_position, rule) {
                (false, _) => j.offset,
                (true, PositionRule::Add) => j.offset + position.unwrap(),
                (true, PositionRule::Replace) => position.unwrap(),
            };
            let (pos, rot) = match j.parent {
                Some(p) => {
                    let (pp, pr) = world[p];
                    (pp + pr * local, pr * rotation)
                }
                None => (local, rotation),
            };
            world.push((pos, rot));
            if !j.end_site {
                out.push((j.name.clone(), pos));
            }
        }
        out
    }
}

// ---------------------------------------------------------------------------------------------------
// Other readers
// ---------------------------------------------------------------------------------------------------

/// Joint world positions per sampled frame, by joint name, in file units.
struct Reading {
    frames: Vec<usize>,
    positions: Vec<HashMap<String, DVec3>>,
}

fn parse_reading(json: &str, who: &str) -> Reading {
    let v: serde_json::Value = serde_json::from_str(json.trim().lines().last().unwrap_or(""))
        .unwrap_or_else(|e| panic!("{who}: {e}"));
    let names: Vec<String> = v["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_owned())
        .collect();
    let frames = v["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_u64().unwrap() as usize)
        .collect();
    let positions = v["positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|row| {
            names
                .iter()
                .zip(row.as_array().unwrap())
                .map(|(n, p)| {
                    let p: Vec<f64> = p
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_f64().unwrap())
                        .collect();
                    (n.clone(), DVec3::new(p[0], p[1], p[2]))
                })
                .collect()
        })
        .collect();
    Reading { frames, positions }
}

/// three.js's `BVHLoader`, when Node.js and `tools/node_modules/three` are there (required under CI).
fn three_js(file: &Path, step: usize) -> Option<Reading> {
    let tools = workspace_root().join("tools");
    let available = tools.join("node_modules").join("three").is_dir()
        && Command::new("node").arg("--version").output().is_ok();
    if !available {
        assert!(
            std::env::var("CI").map_or(true, |v| v != "true"),
            "CI needs Node.js and tools/node_modules (npm ci in tools)"
        );
        eprintln!("three.js not installed (cd tools && npm ci): skipping it");
        return None;
    }
    let out = Command::new("node")
        .arg(tools.join("bvh-fk-three.mjs"))
        .arg(file)
        .arg(step.to_string())
        .output()
        .expect("run node");
    assert!(
        out.status.success(),
        "three.js on {}: {}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    Some(parse_reading(
        &String::from_utf8_lossy(&out.stdout),
        "three.js",
    ))
}

/// The Python readers named in `TROUPE_BVH_READERS` (`bvhio`, `blender`).
fn python_readers(file: &Path, step: usize) -> Vec<(String, Reading)> {
    let wanted = std::env::var("TROUPE_BVH_READERS").unwrap_or_default();
    wanted
        .split(',')
        .map(str::trim)
        .filter(|r| !r.is_empty())
        .map(|reader| {
            let out = Command::new("python3")
                .arg(workspace_root().join("tools").join("bvh-fk-python.py"))
                .arg(reader)
                .arg(file)
                .arg(step.to_string())
                .output()
                .expect("run python3");
            assert!(
                out.status.success(),
                "{reader} on {}: {}",
                file.display(),
                String::from_utf8_lossy(&out.stderr)
            );
            (
                reader.to_owned(),
                parse_reading(&String::from_utf8_lossy(&out.stdout), reader),
            )
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------------
// The comparison
// ---------------------------------------------------------------------------------------------------

/// Largest distance (metres) between the reference and any reader, per reader; asserts all ≤ `tol`.
///
/// `reference[f]` holds the joints' world positions in metres at the written file's frame `f`;
/// `metres_per_unit` converts the file's units.
fn compare(
    label: &str,
    file: &Path,
    reference: &[HashMap<String, DVec3>],
    metres_per_unit: f64,
    step: usize,
    tol: f64,
) -> Vec<(String, f64)> {
    let text = std::fs::read_to_string(file).unwrap();
    let spec = parse_spec(&text);
    assert_eq!(spec.rows.len(), reference.len(), "{label}: frames written");
    // The convention every reader agrees on: position channels on joints whose OFFSET is zero only.
    for j in &spec.joints {
        if j.channels.iter().any(|c| c.ends_with("position")) {
            assert!(
                j.offset == DVec3::ZERO,
                "{label}: joint {} has position channels and OFFSET {}",
                j.name,
                j.offset
            );
        }
    }
    assert!(
        spec.joints[0].offset == DVec3::ZERO,
        "{label}: root OFFSET {}",
        spec.joints[0].offset
    );
    let mut readers: Vec<(String, Reading)> = Vec::new();
    for (name, rule) in [
        ("spec (add)", PositionRule::Add),
        ("spec (replace)", PositionRule::Replace),
    ] {
        let frames: Vec<usize> = (0..spec.rows.len()).step_by(step).collect();
        let positions = frames
            .iter()
            .map(|&f| spec.positions(f, rule).into_iter().collect())
            .collect();
        readers.push((name.to_owned(), Reading { frames, positions }));
    }
    if let Some(r) = three_js(file, step) {
        readers.push(("three.js".to_owned(), r));
    }
    readers.extend(python_readers(file, step));
    let mut worst = Vec::new();
    for (name, reading) in &readers {
        let mut max = 0.0f64;
        let mut compared = 0;
        for (f, joints) in reading.frames.iter().zip(&reading.positions) {
            for (joint, expected) in &reference[*f] {
                let got = joints
                    .get(joint)
                    .unwrap_or_else(|| panic!("{label}: {name} has no joint {joint}"));
                max = max.max((*got * metres_per_unit - *expected).length());
                compared += 1;
            }
        }
        assert!(compared > 0, "{label}: {name} compared nothing");
        println!("{label}: {name}: worst joint {max:.3e} m over {compared} joint positions");
        assert!(
            max <= tol,
            "{label}: {name} reads joints {max} m from the reference"
        );
        worst.push((name.clone(), max));
    }
    worst
}

/// World positions of every joint of a skeleton and clip, by name, per frame.
fn fk(skeleton: &motion_core::Skeleton, clip: &motion_core::Clip) -> Vec<HashMap<String, DVec3>> {
    let mut world = Vec::new();
    (0..clip.frame_count())
        .map(|f| {
            clip.world_positions(skeleton, f, &mut world);
            skeleton
                .names()
                .iter()
                .cloned()
                .zip(world.iter().copied())
                .collect()
        })
        .collect()
}

/// The shared files of every family, converted BVH → BVH, read the same by every reader within 1 mm.
#[test]
fn converted_shared_bvh_reads_the_same_everywhere() {
    let Some(shared) = shared() else { return };
    let out = tempfile::tempdir().unwrap();
    let files = [
        "cmu_02_01_walk.bvh",                    // cgspeed MotionBuilder, T-pose frame
        "cmu_141_16_wave_hello.bvh",             // cgspeed re-saved, CRLF
        "cmu_16_11_walk_veer_left.bvh",          // cgspeed
        "cmu_iclone_07_01_walk.bvh",             // iClone: root offset, cm
        "cmu_salsa_t10_dancer1.bvh",             // Daz
        "bandai1_walk_normal_001.bvh",           // six channels on every joint
        "bandai2_walk-turn-left_normal_001.bvh", // travel on another joint
    ];
    for name in files {
        let src = shared.join("mocap").join(name);
        let dst = out.path().join(name);
        troupe(&["convert", src.to_str().unwrap(), dst.to_str().unwrap()]);
        let imp = bvh::read_file(&src, &BvhOptions::default()).unwrap();
        let reference = fk(&imp.skeleton, &imp.clip);
        compare(name, &dst, &reference, 1.0, 5, 1e-3);
        // In centimetres too.
        let cm = out.path().join(format!("cm_{name}"));
        troupe(&[
            "convert",
            src.to_str().unwrap(),
            cm.to_str().unwrap(),
            "--units-per-metre",
            "100",
        ]);
        compare(&format!("{name} (cm)"), &cm, &reference, 0.01, 11, 1e-3);
    }
}

/// glTF characters converted to BVH read as the glTF does.
#[test]
fn converted_gltf_reads_the_same_everywhere() {
    let Some(shared) = shared() else { return };
    let out = tempfile::tempdir().unwrap();
    for name in ["CesiumMan.glb", "RobotExpressive.glb"] {
        let src = shared.join("characters").join(name);
        let dst = out.path().join(format!("{name}.bvh"));
        troupe(&["convert", src.to_str().unwrap(), dst.to_str().unwrap()]);
        let (skeleton, clip) = motion_core::io::gltf_clip(&src, None, None).unwrap();
        let reference = fk(&skeleton, &clip);
        compare(name, &dst, &reference, 1.0, 3, 1e-3);
    }
}

/// `troupe edit` writes BVHs that every reader reads as Troupe's own reading of them, standing on the floor
/// (the first build's root OFFSET put them 1.01 m under it in Blender and bvhio).
#[test]
fn edited_scene_bvh_reads_the_same_everywhere() {
    let out = tempfile::tempdir().unwrap();
    let scene = workspace_root()
        .join("assets")
        .join("scenes")
        .join("demo.json");
    troupe(&[
        "edit",
        scene.to_str().unwrap(),
        "--out",
        out.path().to_str().unwrap(),
    ]);
    let mut checked = 0;
    let mut entries: Vec<PathBuf> = std::fs::read_dir(out.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    entries.sort();
    for path in entries {
        let imp = bvh::read_file(
            &path,
            &BvhOptions::default()
                .with_scale(Some(1.0))
                .with_tpose(TPoseMode::Keep),
        )
        .unwrap();
        let reference = fk(&imp.skeleton, &imp.clip);
        // Feet on the floor: the lowest joint over the clip is within a few centimetres of y = 0.
        let lowest = reference
            .iter()
            .flat_map(|m| m.values().map(|p| p.y))
            .fold(f64::INFINITY, f64::min);
        assert!(
            (-0.02..0.15).contains(&lowest),
            "{}: lowest joint at {lowest} m",
            path.display()
        );
        compare(&path.display().to_string(), &path, &reference, 1.0, 7, 1e-3);
        checked += 1;
    }
    assert_eq!(checked, 3, "the demo scene's three characters");
}

// ---------------------------------------------------------------------------------------------------
// What `troupe edit` writes besides the BVHs
// ---------------------------------------------------------------------------------------------------

/// The JSON chunk of a GLB.
fn glb_json(bytes: &[u8]) -> serde_json::Value {
    assert_eq!(&bytes[0..4], b"glTF");
    let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&bytes[20..20 + len]).unwrap()
}

/// The `Frames:` line of a BVH file.
fn bvh_frames(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let line = text.lines().find(|l| l.starts_with("Frames:")).unwrap();
    line["Frames:".len()..].trim().parse().unwrap()
}

fn edit(scene: &Path, out: &Path) -> serde_json::Value {
    let out_s = out.to_str().unwrap();
    // Under the usual umask, as a user's shell has it.
    let status = Command::new("sh")
        .arg("-c")
        .arg("umask 022 && exec \"$0\" edit \"$1\" --out \"$2\"")
        .arg(env!("CARGO_BIN_EXE_troupe"))
        .arg(scene)
        .arg(out_s)
        .output()
        .expect("run troupe edit");
    assert!(
        status.status.success(),
        "troupe edit {}: {}",
        scene.display(),
        String::from_utf8_lossy(&status.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

/// Every frame of the solved time span is written, a negative time offset moves the output clock
/// instead of cutting the character, the report's frame counts are the files', and the files are
/// 0644 under umask 022.
#[test]
fn edit_writes_every_frame_on_one_clock_with_normal_permissions() {
    use std::os::unix::fs::PermissionsExt as _;
    for name in ["chair", "relay", "demo"] {
        let out = tempfile::tempdir().unwrap();
        let scene = workspace_root()
            .join("assets")
            .join("scenes")
            .join(format!("{name}.json"));
        let report = edit(&scene, out.path());
        let clock = &report["clock"];
        let (start, frame_time, frames) = (
            clock["start_s"].as_f64().unwrap(),
            clock["frame_time_s"].as_f64().unwrap(),
            clock["frames"].as_u64().unwrap() as usize,
        );
        let end = start + (frames - 1) as f64 * frame_time;
        for c in report["characters"].as_array().unwrap() {
            let who = c["name"].as_str().unwrap();
            let span = c["time_span_s"].as_array().unwrap();
            let (t0, t1) = (span[0].as_f64().unwrap(), span[1].as_f64().unwrap());
            assert!(
                start <= t0 + 1e-9,
                "{name} {who}: clock starts {start}, character {t0}"
            );
            assert!(
                end >= t1 - 1e-9,
                "{name} {who}: clock ends {end}, character {t1}"
            );
            assert_eq!(
                c["frames"].as_u64().unwrap() as usize,
                frames,
                "{name} {who}"
            );
            let file = out.path().join(format!("{who}.bvh"));
            assert_eq!(bvh_frames(&file), frames, "{name} {who}: frames in the BVH");
        }
        if name == "chair" {
            assert!(
                start < -1.0,
                "the chair's carriers start at -1.17 s: clock {start}"
            );
        }
        let glb = std::fs::read(out.path().join("scene.glb")).unwrap();
        let json = glb_json(&glb);
        for a in json["animations"].as_array().unwrap() {
            for s in a["samplers"].as_array().unwrap() {
                let input = s["input"].as_u64().unwrap() as usize;
                assert_eq!(
                    json["accessors"][input]["count"].as_u64().unwrap() as usize,
                    frames,
                    "{name}: keys in scene.glb"
                );
            }
        }
        for entry in std::fs::read_dir(out.path()).unwrap() {
            let path = entry.unwrap().path();
            let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o644, "{}", path.display());
        }
    }
}

/// Props are nodes in `scene.glb`, animated with their carriers: the relay's box moves from hand to
/// hand, and rests where it starts before it is picked up.
#[test]
fn edit_writes_props_as_animated_nodes() {
    let out = tempfile::tempdir().unwrap();
    let scene = workspace_root()
        .join("assets")
        .join("scenes")
        .join("relay.json");
    edit(&scene, out.path());
    let glb = std::fs::read(out.path().join("scene.glb")).unwrap();
    let json = glb_json(&glb);
    let scene_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&scene).unwrap()).unwrap();
    let props = scene_json["props"].as_array().unwrap();
    assert!(!props.is_empty());
    let nodes = json["nodes"].as_array().unwrap();
    for prop in props {
        let name = prop["name"].as_str().unwrap();
        let node = nodes
            .iter()
            .position(|n| n["name"] == name && n.get("mesh").is_some())
            .unwrap_or_else(|| panic!("no node for prop {name}"));
        let channels: Vec<&serde_json::Value> = json["animations"][0]["channels"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| c["target"]["node"] == node)
            .collect();
        assert_eq!(channels.len(), 2, "{name}: translation and rotation");
        // The translation track moves by metres (carried), and starts where the scene places it.
        let sampler = &json["animations"][0]["samplers"][channels
            .iter()
            .find(|c| c["target"]["path"] == "translation")
            .unwrap()["sampler"]
            .as_u64()
            .unwrap() as usize];
        let acc = &json["accessors"][sampler["output"].as_u64().unwrap() as usize];
        let view = &json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
        let bin_start = 20 + u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize + 8;
        let offset = bin_start + view["byteOffset"].as_u64().unwrap_or(0) as usize;
        let count = acc["count"].as_u64().unwrap() as usize;
        let values: Vec<f32> = (0..count * 3)
            .map(|i| {
                f32::from_le_bytes(glb[offset + 4 * i..offset + 4 * i + 4].try_into().unwrap())
            })
            .collect();
        let first = DVec3::new(values[0].into(), values[1].into(), values[2].into());
        let place = &prop["placement"]["position"];
        let placed = DVec3::new(
            place[0].as_f64().unwrap(),
            prop["height"].as_f64().unwrap_or(0.0),
            place[1].as_f64().unwrap(),
        );
        assert!(
            (first - placed).length() < 1e-3,
            "{name}: first pose {first} vs placement {placed}"
        );
        let travel = values
            .chunks(3)
            .map(|p| (DVec3::new(p[0].into(), p[1].into(), p[2].into()) - first).length())
            .fold(0.0, f64::max);
        println!("{name}: carried up to {travel:.2} m from where it rests");
        assert!(travel > 2.0, "{name} moves with its carriers ({travel} m)");
    }
    validate(&out.path().join("scene.glb"));
}

/// A scene playing `CesiumMan`'s own animation: `troupe edit` writes the edited motion onto `CesiumMan`'s
/// own 3 273-vertex skin with its textured material, not a mannequin, and the validator passes it.
#[test]
fn edit_writes_a_gltf_character_onto_its_own_skin() {
    let Some(shared) = shared() else { return };
    let dir = tempfile::tempdir().unwrap();
    let cesium = shared.join("characters").join("CesiumMan.glb");
    let robot = shared.join("characters").join("RobotExpressive.glb");
    let scene = serde_json::json!({
        "version": 1,
        "name": "glTF characters",
        "frame_rate": 30,
        "characters": [
            { "name": "cesium", "segments": [{ "clip": cesium }],
              "placement": { "position": [0.0, 0.0], "heading_deg": 0 } },
            { "name": "robot", "segments": [{ "clip": robot, "animation": "Walking" }],
              "placement": { "position": [2.0, 0.0], "heading_deg": 0 } },
        ],
        "constraints": [
            { "type": "pin_position", "character": "cesium", "frame": 0, "target": [0.0, 0.5] }
        ]
    });
    let path = dir.path().join("scene.json");
    std::fs::write(&path, serde_json::to_string_pretty(&scene).unwrap()).unwrap();
    let out = dir.path().join("out");
    edit(&path, &out);
    let glb = std::fs::read(out.join("scene.glb")).unwrap();
    let json = glb_json(&glb);
    let meshes = json["meshes"].as_array().unwrap();
    let accessors = json["accessors"].as_array().unwrap();
    let vertices = |m: &serde_json::Value| {
        accessors[m["primitives"][0]["attributes"]["POSITION"]
            .as_u64()
            .unwrap() as usize]["count"]
            .as_u64()
            .unwrap()
    };
    let cesium_mesh = meshes
        .iter()
        .find(|m| vertices(m) == 3273)
        .expect("CesiumMan's own mesh");
    assert!(cesium_mesh["primitives"][0]["attributes"]["TEXCOORD_0"].is_u64());
    let material = cesium_mesh["primitives"][0]["material"].as_u64().unwrap() as usize;
    let texture = json["materials"][material]["pbrMetallicRoughness"]["baseColorTexture"]["index"]
        .as_u64()
        .expect("a base colour texture") as usize;
    let image = json["textures"][texture]["source"].as_u64().unwrap() as usize;
    assert!(json["images"][image]["bufferView"].is_u64());
    // The robot wears its own parts (19 meshes), not a mannequin.
    assert!(
        meshes.iter().all(|m| m["name"] != "mannequin"),
        "no mannequin"
    );
    assert!(meshes.len() >= 20, "{} meshes", meshes.len());
    validate(&out.join("scene.glb"));
}

/// The Khronos validator finds no error and no warning in `glb`, when installed (required under CI).
fn validate(glb: &Path) {
    let tools = workspace_root().join("tools");
    if tools.join("node_modules").join("gltf-validator").is_dir() {
        let v = Command::new("node")
            .arg(tools.join("validate-gltf.mjs"))
            .arg(glb)
            .output()
            .expect("node");
        let summary: serde_json::Value = serde_json::from_slice(&v.stdout).unwrap();
        let s = &summary[0];
        assert_eq!(s["numErrors"], 0, "{}", String::from_utf8_lossy(&v.stdout));
        assert_eq!(
            s["numWarnings"],
            0,
            "{}",
            String::from_utf8_lossy(&v.stdout)
        );
    } else {
        assert!(
            std::env::var("CI").map_or(true, |v| v != "true"),
            "CI needs the validator"
        );
    }
}
