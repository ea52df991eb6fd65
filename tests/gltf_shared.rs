//! The shared glTF characters load with every clip and mesh, GLB output round-trips through the reader
//! and passes the Khronos glTF validator, and bad glTF files are errors naming the part at fault.

use std::path::{Path, PathBuf};
use std::process::Command;

use motion_core::io::bvh::{self, BvhOptions};
use motion_core::io::gltf::{self, GlbCharacter, GltfImport, GltfOptions, SkinnedMesh};
use motion_core::{Clip, Skeleton};

const ROBOT_CLIPS: [&str; 14] = [
    "Dance", "Death", "Idle", "Jump", "No", "Punch", "Running", "Sitting", "Standing", "ThumbsUp",
    "Walking", "WalkJump", "Wave", "Yes",
];

fn characters_dir() -> Option<PathBuf> {
    let dir = troupe::shared_dir()?.join("characters");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("../shared/characters not found: skipping");
        None
    }
}

fn load(name: &str) -> Option<GltfImport> {
    let path = characters_dir()?.join(name);
    Some(gltf::read_file(&path, &GltfOptions::default()).unwrap_or_else(|e| panic!("{e}")))
}

fn load_walk_bvh() -> Option<(Skeleton, Clip)> {
    let path = troupe::shared_dir()?
        .join("mocap")
        .join("cmu_02_01_walk.bvh");
    let imp = bvh::read_file(&path, &BvhOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    Some((imp.skeleton, imp.clip))
}

fn world(skeleton: &Skeleton, clip: &Clip, f: usize) -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    clip.world_positions(skeleton, f, &mut out);
    out.iter().map(|p| [p.x, p.y, p.z]).collect()
}

fn check_mesh(who: &str, mesh: &SkinnedMesh, joints: usize) {
    let n = mesh.vertex_count();
    assert!(n > 0, "{who}: mesh {} has no vertex", mesh.name);
    assert_eq!(mesh.normals.len(), n, "{who}");
    assert_eq!(mesh.joints.len(), n, "{who}");
    assert_eq!(mesh.weights.len(), n, "{who}");
    assert_eq!(mesh.inverse_bind.len(), joints, "{who}");
    assert!(
        !mesh.indices.is_empty() && mesh.indices.len().is_multiple_of(3),
        "{who}"
    );
    assert!(mesh.indices.iter().all(|&i| (i as usize) < n), "{who}");
    for (js, ws) in mesh.joints.iter().zip(&mesh.weights) {
        let sum: f32 = ws.iter().sum();
        assert!((sum - 1.0).abs() < 1e-5, "{who}: weights sum to {sum}");
        assert!(js.iter().all(|&j| usize::from(j) < joints), "{who}");
    }
    for nrm in &mesh.normals {
        let len = (nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]).sqrt();
        assert!((len - 1.0).abs() < 1e-4, "{who}: normal length {len}");
    }
}

/// Largest distance between corresponding joints over every frame of two clips.
fn worst_joint_error(a: (&Skeleton, &Clip), b: (&Skeleton, &Clip)) -> f64 {
    assert_eq!(a.1.frame_count(), b.1.frame_count());
    assert_eq!(a.0.joint_count(), b.0.joint_count());
    let (mut pa, mut pb) = (Vec::new(), Vec::new());
    let mut worst = 0.0f64;
    for f in 0..a.1.frame_count() {
        a.1.world_positions(a.0, f, &mut pa);
        b.1.world_positions(b.0, f, &mut pb);
        for (p, q) in pa.iter().zip(&pb) {
            worst = worst.max((*p - *q).length());
        }
    }
    worst
}

#[test]
fn shared_characters_load_with_every_clip_and_mesh() {
    let (Some(cesium), Some(robot)) = (load("CesiumMan.glb"), load("RobotExpressive.glb")) else {
        return;
    };
    for (who, imp, joints) in [("CesiumMan", &cesium, 19), ("RobotExpressive", &robot, 43)] {
        println!(
            "{who}: {} joints, {} clips, {} meshes ({} vertices), notes {:?}",
            imp.skeleton.joint_count(),
            imp.clips.len(),
            imp.meshes.len(),
            imp.meshes
                .iter()
                .map(SkinnedMesh::vertex_count)
                .sum::<usize>(),
            imp.notes
        );
        assert_eq!(imp.skeleton.joint_count(), joints, "{who}");
        assert!(!imp.meshes.is_empty(), "{who}: no skinned mesh");
        for mesh in &imp.meshes {
            check_mesh(who, mesh, joints);
        }
        let mut p = Vec::new();
        for (name, clip) in &imp.clips {
            assert!(clip.frame_count() > 1, "{who} {name}");
            assert!((clip.fps() - 30.0).abs() < 1e-9);
            for f in 0..clip.frame_count() {
                clip.world_positions(&imp.skeleton, f, &mut p);
                assert!(p.iter().all(|v| v.is_finite()), "{who} {name} frame {f}");
            }
        }
    }
    assert_eq!(cesium.clips.len(), 1);
    assert_eq!(cesium.clips[0].0, "animation 0");
    assert_eq!(cesium.meshes.len(), 1);
    let names: Vec<&str> = robot.clips.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ROBOT_CLIPS);
    // Four skinned primitives (the hands) and fifteen rigid body parts hanging under joint nodes.
    assert_eq!(robot.meshes.len(), 4);
    assert_eq!(robot.rigid_meshes.len(), 15);
    assert!(robot.rigid_meshes.iter().all(is_rigid));
    assert!(cesium.rigid_meshes.is_empty());

    // CesiumMan stands upright, Y up, in metres: head well above the feet in frame 0.
    let s = &cesium.skeleton;
    let clip = &cesium.clips[0].1;
    let p = world(s, clip, 0);
    let head = s.find("Skeleton_neck_joint_2").unwrap();
    let feet = [
        s.find("leg_joint_L_5").unwrap(),
        s.find("leg_joint_R_5").unwrap(),
    ];
    for foot in feet {
        let rise = p[head][1] - p[foot][1];
        println!("CesiumMan: head {:?}, foot {:?}", p[head], p[foot]);
        // CesiumMan is a short figure (head at about 1.15 m) with one foot lifted in frame 0.
        assert!((0.7..2.0).contains(&rise), "head {rise} m above the foot");
        assert!((1.0..2.0).contains(&p[head][1]), "head at {} m", p[head][1]);
    }
    // The skinned mesh in that pose is where the skeleton is (IBMs mapped and ancestors baked right).
    let mut w = Vec::new();
    clip.world_transforms(s, 0, &mut w);
    let verts = cesium.meshes[0].skinned_positions(&w);
    let top = verts.iter().map(|v| v.y).fold(f64::MIN, f64::max);
    let bottom = verts.iter().map(|v| v.y).fold(f64::MAX, f64::min);
    println!("CesiumMan mesh in frame 0: y from {bottom:.3} to {top:.3}");
    assert!((top - p[head][1]).abs() < 0.3 && bottom < p[feet[0]][1] + 0.1);

    // The robot, too: head above feet, and its four meshes around its skeleton.
    let s = &robot.skeleton;
    let (_, idle) = robot.clips.iter().find(|(n, _)| n == "Idle").unwrap();
    let p = world(s, idle, 0);
    let head = s.find("Head").unwrap();
    let foot = s.find("FootL").unwrap();
    println!("Robot: head {:?}, foot {:?}", p[head], p[foot]);
    assert!(p[head][1] - p[foot][1] > 1.0);
    idle.world_transforms(s, 0, &mut w);
    let ys: Vec<f64> = robot
        .meshes
        .iter()
        .flat_map(|m| m.skinned_positions(&w))
        .map(|v| v.y)
        .collect();
    let (lo, hi) = (
        ys.iter().copied().fold(f64::MAX, f64::min),
        ys.iter().copied().fold(f64::MIN, f64::max),
    );
    println!("Robot skinned meshes in Idle frame 0: y from {lo:.3} to {hi:.3}");
    assert!(lo > p[foot][1] - 1.0 && hi < p[head][1] + 1.5 && hi > p[foot][1]);
}

/// Whether every vertex of `mesh` hangs on one joint with weight 1 (a mesh under a joint node, not a skin).
fn is_rigid(mesh: &SkinnedMesh) -> bool {
    let first = mesh.joints.first().map(|j| j[0]);
    mesh.joints
        .iter()
        .zip(&mesh.weights)
        .all(|(j, w)| Some(j[0]) == first && (w[0] - 1.0).abs() < 1e-6)
}

/// Bounding box of the meshes skinned in the rest pose.
fn rest_pose_skinned_box(imp: &GltfImport) -> ([f64; 3], [f64; 3]) {
    let mut w = Vec::new();
    imp.rest_pose.world_transforms(&imp.skeleton, 0, &mut w);
    let mut lo = [f64::MAX; 3];
    let mut hi = [f64::MIN; 3];
    for v in imp.meshes.iter().flat_map(|m| m.skinned_positions(&w)) {
        for (k, x) in v.to_array().into_iter().enumerate() {
            lo[k] = lo[k].min(x);
            hi[k] = hi[k].max(x);
        }
    }
    (lo, hi)
}

/// The meshes skinned in the rest pose are where plain glTF skinning (world transforms of the original
/// node hierarchy times the file's inverse bind matrices) puts them. The expected boxes were computed
/// independently from the raw files, so this checks the baked ancestors (`Z_UP`, the ×100 armature) and
/// the inverse bind matrices adjusted for them.
#[test]
fn rest_pose_skinning_matches_plain_gltf_skinning() {
    let (Some(cesium), Some(robot)) = (load("CesiumMan.glb"), load("RobotExpressive.glb")) else {
        return;
    };
    for (who, imp, lo, hi) in [
        (
            "CesiumMan",
            &cesium,
            [-0.569, 0.0, -0.131],
            [0.569, 1.507, 0.181],
        ),
        (
            "RobotExpressive hands",
            &robot,
            [-1.521, 0.241, -0.141],
            [1.579, 1.835, 1.329],
        ),
    ] {
        let (got_lo, got_hi) = rest_pose_skinned_box(imp);
        println!("{who}: rest-pose skinned box {got_lo:?} .. {got_hi:?}");
        for k in 0..3 {
            assert!(
                (got_lo[k] - lo[k]).abs() < 2e-3,
                "{who}: min {got_lo:?} vs {lo:?}"
            );
            assert!(
                (got_hi[k] - hi[k]).abs() < 2e-3,
                "{who}: max {got_hi:?} vs {hi:?}"
            );
        }
    }
}

/// The GLBs that the round-trip and validator tests write: (file name, bytes).
fn written_glbs() -> Option<Vec<(String, Vec<u8>)>> {
    let cesium = load("CesiumMan.glb")?;
    let robot = load("RobotExpressive.glb")?;
    let (skel, clip) = load_walk_bvh()?;
    let bvh_clips = vec![("walk".to_owned(), clip)];
    let mannequin = gltf::mannequin_mesh(&skel, 0.04);
    let bvh_glb = gltf::write_glb(&skel, &bvh_clips, Some(&mannequin)).expect("GLB writing");
    let cesium_glb = gltf::write_glb(&cesium.skeleton, &cesium.clips, cesium.meshes.first())
        .expect("GLB writing");
    let robot_glb =
        gltf::write_scene_glb(&[GlbCharacter::from_import(&robot)]).expect("GLB writing");
    let mut walker = GlbCharacter::new("walker", &skel);
    walker.clips = &bvh_clips;
    walker.meshes = std::slice::from_ref(&mannequin);
    let scene = gltf::write_scene_glb(&[
        GlbCharacter::from_import(&cesium),
        GlbCharacter::from_import(&robot),
        walker,
    ])
    .expect("GLB writing");
    Some(vec![
        ("cesium.glb".into(), cesium_glb),
        ("robot.glb".into(), robot_glb),
        ("bvh_walk.glb".into(), bvh_glb),
        ("scene.glb".into(), scene),
    ])
}

fn read_back(bytes: &[u8], name: &str, fps: f64, skin: usize) -> GltfImport {
    let options = GltfOptions::default().with_fps(fps).with_skin(Some(skin));
    gltf::read_slice(bytes, name, None, &options).unwrap_or_else(|e| panic!("{e}"))
}

fn assert_round_trip(who: &str, first: (&Skeleton, &[(String, Clip)]), second: &GltfImport) {
    assert_eq!(second.skeleton.names(), first.0.names(), "{who}");
    assert_eq!(second.skeleton.parents(), first.0.parents(), "{who}");
    assert_eq!(second.clips.len(), first.1.len(), "{who}");
    for ((name, a), (name2, b)) in first.1.iter().zip(&second.clips) {
        assert_eq!(name, name2, "{who}");
        let worst = worst_joint_error((first.0, a), (&second.skeleton, b));
        eprintln!("{who} {name}: worst joint error after a GLB round trip {worst:.2e} m");
        assert!(worst < 1e-4, "{who} {name}: {worst} m");
    }
}

#[test]
fn glb_round_trips_within_a_tenth_of_a_millimetre() {
    let Some(files) = written_glbs() else {
        return;
    };
    let (Some(cesium), Some(robot), Some((skel, clip))) = (
        load("CesiumMan.glb"),
        load("RobotExpressive.glb"),
        load_walk_bvh(),
    ) else {
        return;
    };
    let bvh_fps = clip.fps();
    let bvh_clips = vec![("walk".to_owned(), clip)];
    let get = |name: &str| &files.iter().find(|(n, _)| n == name).unwrap().1;

    let c2 = read_back(get("cesium.glb"), "cesium.glb", 30.0, 0);
    assert_round_trip("CesiumMan", (&cesium.skeleton, &cesium.clips), &c2);
    assert_eq!(c2.meshes.len(), 1);
    assert_eq!(c2.meshes[0].vertex_count(), cesium.meshes[0].vertex_count());
    check_mesh("CesiumMan read back", &c2.meshes[0], 19);

    let r2 = read_back(get("robot.glb"), "robot.glb", 30.0, 0);
    assert_round_trip("RobotExpressive", (&robot.skeleton, &robot.clips), &r2);
    // The rigid body parts are written as meshes skinned to their joint.
    assert_eq!(
        r2.meshes.len(),
        robot.meshes.len() + robot.rigid_meshes.len()
    );
    assert_eq!(r2.rest_pose.rotations(0).len(), 43);
    let mut a = Vec::new();
    let mut b = Vec::new();
    robot.rest_pose.world_positions(&robot.skeleton, 0, &mut a);
    r2.rest_pose.world_positions(&r2.skeleton, 0, &mut b);
    assert!(
        a.iter().zip(&b).all(|(p, q)| (*p - *q).length() < 1e-5),
        "rest pose kept"
    );

    let b2 = read_back(get("bvh_walk.glb"), "bvh_walk.glb", bvh_fps, 0);
    assert_round_trip("cmu_02_01_walk", (&skel, &bvh_clips), &b2);
    for (e2, e) in b2.skeleton.end_sites().iter().zip(skel.end_sites()) {
        match (e2, e) {
            (Some(a), Some(b)) => assert!((*a - *b).length() < 1e-6, "end site {a} vs {b}"),
            (a, b) => assert_eq!(a.is_some(), b.is_some(), "end sites kept"),
        }
    }
    assert_eq!(b2.meshes.len(), 1);
    check_mesh("mannequin read back", &b2.meshes[0], skel.joint_count());

    // One GLB for three characters: each is its own skin, clips merged by name.
    let scene = get("scene.glb");
    let s0 = read_back(scene, "scene.glb", 30.0, 0);
    assert_eq!(s0.skin_count, 3);
    assert_eq!(s0.name, cesium.name);
    assert_round_trip("scene: CesiumMan", (&cesium.skeleton, &cesium.clips), &s0);
    let s1 = read_back(scene, "scene.glb", 30.0, 1);
    assert_round_trip(
        "scene: RobotExpressive",
        (&robot.skeleton, &robot.clips),
        &s1,
    );
    assert_eq!(
        s1.meshes.len(),
        robot.meshes.len() + robot.rigid_meshes.len()
    );
    let s2 = read_back(scene, "scene.glb", bvh_fps, 2);
    assert_eq!(s2.name, "walker");
    // Only the walk moves the walker: the other animations are the other characters'.
    assert_round_trip("scene: walker", (&skel, &bvh_clips), &s2);
}

/// GLB → GLB keeps what the character looks like: every mesh with its UVs and material, and the
/// materials, textures, samplers and images byte for byte (`CesiumMan`'s textured skin, `RobotExpressive`'s
/// skinned and rigid parts with their colours).
#[test]
fn glb_to_glb_keeps_meshes_materials_textures_and_uvs() {
    for name in ["CesiumMan.glb", "RobotExpressive.glb"] {
        let Some(source) = load(name) else { return };
        let bytes = gltf::write_scene_glb(&[GlbCharacter::from_import(&source)]).unwrap();
        let back = read_back(&bytes, name, 30.0, 0);
        let before: Vec<&SkinnedMesh> = source.meshes.iter().chain(&source.rigid_meshes).collect();
        assert_eq!(back.meshes.len(), before.len(), "{name}: meshes");
        let (mut rest_a, mut rest_b) = (Vec::new(), Vec::new());
        source
            .rest_pose
            .world_transforms(&source.skeleton, 0, &mut rest_a);
        back.rest_pose
            .world_transforms(&back.skeleton, 0, &mut rest_b);
        for (a, b) in before.iter().zip(&back.meshes) {
            assert_eq!(a.vertex_count(), b.vertex_count(), "{name} {}", a.name);
            // Where the vertices are at rest (rigid parts are rebound to the character's skin).
            let worst = a
                .skinned_positions(&rest_a)
                .iter()
                .zip(b.skinned_positions(&rest_b))
                .map(|(p, q)| (*p - q).length())
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-4,
                "{name} {}: vertices {worst} m away at rest",
                a.name
            );
            assert_eq!(a.indices, b.indices, "{name} {}", a.name);
            assert_eq!(a.tex_coords, b.tex_coords, "{name} {}: UVs", a.name);
            assert_eq!(a.material, b.material, "{name} {}: material", a.name);
            assert!(a.material.is_some(), "{name} {}: has a material", a.name);
        }
        let (m0, m1) = (&source.materials, &back.materials);
        assert!(!m0.materials.is_empty(), "{name}: materials read");
        assert_eq!(m0.materials, m1.materials, "{name}: materials");
        assert_eq!(m0.textures, m1.textures, "{name}: textures");
        assert_eq!(m0.samplers, m1.samplers, "{name}: samplers");
        assert_eq!(m0.images, m1.images, "{name}: images");
        let original = std::fs::metadata(characters_dir().unwrap().join(name))
            .unwrap()
            .len();
        println!(
            "{name}: {original} bytes in, {} out; {} meshes, {} materials, {} textures, {} images",
            bytes.len(),
            back.meshes.len(),
            m1.materials.len(),
            m1.textures.len(),
            m1.images.len()
        );
    }
    let cesium = load("CesiumMan.glb").unwrap();
    assert_eq!(cesium.meshes[0].vertex_count(), 3273);
    assert_eq!(cesium.materials.images.len(), 1, "CesiumMan's texture");
    assert_eq!(cesium.meshes[0].tex_coords.len(), 1, "CesiumMan's UVs");
}

fn validator_script() -> Option<PathBuf> {
    let root = troupe::workspace_root();
    if root.join("tools/node_modules/gltf-validator").is_dir() {
        return Some(root.join("tools/validate-gltf.mjs"));
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "tools/node_modules/gltf-validator is missing: CI must run `npm ci` in tools/"
    );
    eprintln!(
        "tools/node_modules/gltf-validator not installed (cd tools && npm install): skipping"
    );
    None
}

#[test]
fn written_glbs_pass_the_khronos_validator() {
    let Some(script) = validator_script() else {
        return;
    };
    let Some(files) = written_glbs() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mut paths: Vec<PathBuf> = Vec::new();
    for (name, bytes) in &files {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        paths.push(path);
    }
    // A skeleton-only file too (no mesh, no clip: inverse bind matrices from the rest pose).
    let (skel, _) = load_walk_bvh().unwrap();
    let bare = dir.path().join("skeleton_only.glb");
    gltf::write_glb_file(&bare, &skel, &[], None).unwrap();
    paths.push(bare);
    let output = Command::new("node")
        .arg(&script)
        .args(&paths)
        .output()
        .expect("node must be installed to run the glTF validator");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let summaries: serde_json::Value = serde_json::from_str(&stdout).unwrap_or_else(|e| {
        panic!(
            "validator output is not JSON ({e}): {stdout}\n{}",
            String::from_utf8_lossy(&output.stderr)
        )
    });
    for s in summaries.as_array().unwrap() {
        let file = Path::new(s["file"].as_str().unwrap())
            .file_name()
            .unwrap()
            .to_string_lossy();
        println!(
            "{file}: {} errors, {} warnings, {} infos, {} hints",
            s["numErrors"], s["numWarnings"], s["numInfos"], s["numHints"]
        );
        // Infos (end-site nodes are "empty nodes") and hints are not printed.
        for m in s["messages"].as_array().unwrap() {
            if m["severity"] == "error" || m["severity"] == "warning" {
                println!(
                    "  {} {} {} {}",
                    m["severity"], m["code"], m["pointer"], m["message"]
                );
            }
        }
        assert_eq!(s["numErrors"], 0, "{file}: validator errors");
        assert_eq!(s["numWarnings"], 0, "{file}: validator warnings");
    }
    assert!(
        output.status.success(),
        "validator exit status {}",
        output.status
    );
}

#[test]
fn bad_gltf_files_are_errors_naming_the_part_at_fault() {
    let dir = troupe::workspace_root().join("tests/bad-inputs");
    for (name, expected) in [
        ("accessor_beyond_buffer_view.gltf", "accessor 1"),
        ("buffer_view_beyond_buffer.glb", "buffer view 1"),
    ] {
        let path = dir.join(name);
        let result = std::panic::catch_unwind(|| gltf::read_file(&path, &GltfOptions::default()));
        let err = result
            .unwrap_or_else(|_| panic!("{name}: the reader panicked"))
            .expect_err(name)
            .to_string();
        println!("{name}: {err}");
        assert!(
            err.contains(name),
            "{name}: the error does not name the file: {err}"
        );
        assert!(
            err.contains(expected),
            "{name}: the error does not name {expected}: {err}"
        );
    }
}

/// The robot's body parts are meshes under joint nodes, not skins: they come in bound rigidly to their
/// joint, and at rest they sit where the file puts them — around the skeleton, from the feet to above the
/// head joint — and follow the joint when it moves.
#[test]
fn meshes_under_joint_nodes_are_bound_rigidly_to_their_joint() {
    let Some(robot) = load("RobotExpressive.glb") else {
        return;
    };
    let s = &robot.skeleton;
    let mut w = Vec::new();
    robot.rest_pose.world_transforms(s, 0, &mut w);
    let (mut lo, mut hi) = (glam::DVec3::splat(f64::MAX), glam::DVec3::splat(f64::MIN));
    for t in &w {
        lo = lo.min(t.translation);
        hi = hi.max(t.translation);
    }
    let rigid: Vec<&SkinnedMesh> = robot.rigid_meshes.iter().collect();
    let (mut vlo, mut vhi) = (glam::DVec3::splat(f64::MAX), glam::DVec3::splat(f64::MIN));
    for m in &rigid {
        for v in m.skinned_positions(&w) {
            vlo = vlo.min(v);
            vhi = vhi.max(v);
        }
    }
    println!("robot: joints {lo:.2}..{hi:.2}, rigid parts {vlo:.2}..{vhi:.2}");
    let head = w[s.find("Head").unwrap()].translation;
    assert!(
        vlo.y > lo.y - 0.2 && vlo.y < lo.y + 0.2,
        "feet: {vlo} vs {lo}"
    );
    assert!(
        vhi.y > head.y,
        "the head part tops the head joint: {vhi} vs {head}"
    );
    assert!((vhi - vlo).length() < 2.0 * (hi - lo).length());
    // A rigid part follows its joint: in another frame it keeps its place relative to the joint.
    let (_, walk) = robot.clips.iter().find(|(n, _)| n == "Walking").unwrap();
    let mut w2 = Vec::new();
    walk.world_transforms(s, 10, &mut w2);
    for m in &rigid {
        let j = usize::from(m.joints[0][0]);
        let (a, b) = (m.skinned_positions(&w), m.skinned_positions(&w2));
        for (p, q) in a.iter().zip(&b) {
            let local_a = w[j].inverse().transform_point3(*p);
            let local_b = w2[j].inverse().transform_point3(*q);
            assert!((local_a - local_b).length() < 1e-6, "{}", m.name);
        }
    }
}
