//! The bad-input corpus (`tests/bad-inputs/`): every malformed BVH or scene file gives the one error it
//! must give — the message and the line (BVH) or JSON path (scene) — and nothing panics.
//!
//! Inputs too big or too binary to commit (a 100 000-joint chain, non-UTF-8 bytes) are generated here.
//! Crashes found by fuzzing (`fuzz/`) are added to the corpus as regression cases.

use std::fmt::Write as _;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use motion_core::io::bvh::{self, BvhOptions, BvhWriteOptions};
use motion_core::scene::Scene;

fn corpus_dir() -> PathBuf {
    troupe::workspace_root().join("tests").join("bad-inputs")
}

fn corpus(name: &str) -> PathBuf {
    corpus_dir().join(name)
}

fn small_bvh() -> PathBuf {
    troupe::workspace_root()
        .join("tests")
        .join("data")
        .join("small.bvh")
}

/// Runs `f`, turning a panic into a test failure that names the input.
fn no_panic<T>(what: &str, f: impl FnOnce() -> T) -> T {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(v) => v,
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                .unwrap_or_default();
            panic!("{what}: panicked instead of returning an error: {msg}");
        }
    }
}

/// The error of loading a BVH file (fails the test if it loads or panics).
fn bvh_error(path: &Path) -> String {
    let what = path.display().to_string();
    match no_panic(&what, || bvh::read_file(path, &BvhOptions::default())) {
        Ok(imp) => panic!(
            "{what}: loaded ({} joints, {} frames) but should fail",
            imp.skeleton.joint_count(),
            imp.clip.frame_count()
        ),
        Err(e) => e.to_string(),
    }
}

/// `(file, line, message)`: loading `tests/bad-inputs/<file>` fails with exactly `<path>:<line>: <message>`.
const BVH_CASES: &[(&str, usize, &str)] = &[
    ("empty.bvh", 1, "empty file: expected HIERARCHY"),
    (
        "truncated_hierarchy.bvh",
        9,
        "unexpected end of file inside HIERARCHY (truncated file?)",
    ),
    (
        "truncated_motion.bvh",
        21,
        "file ends after 3 of 5 frames (truncated file?)",
    ),
    (
        "channel_count.bvh",
        5,
        "CHANNELS says 6 channels but lists 5 for joint \"Hips\"",
    ),
    ("unknown_channel.bvh", 9, "unknown channel \"Wrotation\""),
    (
        "too_few_numbers.bvh",
        20,
        "frame 1 has 8 numbers, expected 9",
    ),
    (
        "too_many_numbers.bvh",
        20,
        "frame 1 has more than 9 numbers",
    ),
    ("nan.bvh", 21, "\"NaN\" is not a finite number"),
    ("inf.bvh", 19, "\"inf\" is not a finite number"),
    (
        "out_of_range.bvh",
        20,
        "1e308 is out of range (|value| > 1e9)",
    ),
    (
        "negative_frame_time.bvh",
        18,
        "frame time -0.0333333 is not positive",
    ),
    ("zero_frame_time.bvh", 18, "frame time 0 is not positive"),
    (
        "frames_not_number.bvh",
        17,
        "expected \"Frames: N\" with a whole number",
    ),
    (
        "missing_motion.bvh",
        16,
        "expected MOTION, found \"Frames:\"",
    ),
    (
        "missing_frame_time.bvh",
        17,
        "no \"Frame Time:\" line (truncated file?)",
    ),
    (
        "missing_closing_brace.bvh",
        15,
        "MOTION before the hierarchy was closed (missing \"}\")",
    ),
    (
        "extra_closing_brace.bvh",
        16,
        "unbalanced \"}\": the ROOT's braces are already closed",
    ),
    (
        "end_site_without_offset.bvh",
        12,
        "End Site of \"Chest\" has no OFFSET",
    ),
    (
        "second_root.bvh",
        16,
        "a second ROOT: only one skeleton per file is supported",
    ),
    // Tokens that used to be dropped silently.
    (
        "brace_with_offset.bvh",
        7,
        "unexpected \"OFFSET\" after \"{\" (one keyword per line)",
    ),
    (
        "brace_then_joint.bvh",
        19,
        "unexpected \"JOINT\" after \"}\" (one keyword per line)",
    ),
    (
        "text_after_hierarchy.bvh",
        1,
        "unexpected text after HIERARCHY",
    ),
    ("text_after_motion.bvh", 49, "unexpected text after MOTION"),
    (
        "second_offset.bvh",
        9,
        "joint \"Spine\" has a second OFFSET",
    ),
    (
        "duplicate_joint_name.bvh",
        20,
        "a second joint called \"LeftUpLeg\"",
    ),
    ("end_site_misspelt.bvh", 14, "expected \"End Site\""),
    (
        "huge_frame_count.bvh",
        21,
        "file ends after 3 of 100000000000000 frames (truncated file?)",
    ),
    (
        "huge_channel_count.bvh",
        9,
        "CHANNELS says 4000000000 channels but lists 3 for joint \"Chest\"",
    ),
    ("duplicate_channel.bvh", 9, "channel Zrotation listed twice"),
    (
        "zero_frames.bvh",
        17,
        "\"Frames: 0\": the file has no motion",
    ),
    (
        "more_frames_than_stated.bvh",
        21,
        "more frame lines than the 2 that \"Frames:\" states",
    ),
    ("joint_before_root.bvh", 2, "JOINT before ROOT"),
    (
        "offset_two_numbers.bvh",
        8,
        "OFFSET needs 3 numbers, found 2",
    ),
    // Found by `fuzz/` (bvh target): such a name was written back as an opening brace.
    (
        "fuzz_brace_in_joint_name.bvh",
        6,
        "JOINT name \"Chest {\" contains a lone brace",
    ),
];

/// BVH files of the corpus that must load (odd but valid), write and read back.
const BVH_GOOD: &[&str] = &[
    "zero_offsets.bvh",
    // Found by `fuzz/` (bvh target): the writer rounded this frame time to `0.000000000`.
    "fuzz_tiny_frame_time.bvh",
];

#[test]
fn every_bad_bvh_gives_its_error_and_line() {
    let mut failures = Vec::new();
    for &(name, line, message) in BVH_CASES {
        let path = corpus(name);
        let got = bvh_error(&path);
        let expected = format!("{}:{line}: {message}", path.display());
        if got != expected {
            failures.push(format!("{name}:\n   got: {got}\n  want: {expected}"));
        }
        // The same text held in memory gives the same error under the name it is given.
        let text = std::fs::read_to_string(&path).unwrap();
        let got = no_panic(name, || bvh::read_str(&text, name, &BvhOptions::default()))
            .err()
            .map(|e| e.to_string());
        let expected = format!("{name}:{line}: {message}");
        if got.as_deref() != Some(expected.as_str()) {
            failures.push(format!(
                "{name} (read_str):\n   got: {got:?}\n  want: {expected}"
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

/// Every BVH and scene file of the corpus has a case here (glTF/GLB files there are checked by the
/// glTF reader's tests).
#[test]
fn every_corpus_file_has_a_case() {
    let mut names: Vec<String> = std::fs::read_dir(corpus_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| {
            Path::new(n).extension().is_some_and(|e| {
                ["bvh", "json", "gltf", "glb"]
                    .iter()
                    .any(|x| e.eq_ignore_ascii_case(x))
            })
        })
        .collect();
    names.sort();
    let known: Vec<&str> = BVH_CASES
        .iter()
        .map(|c| c.0)
        .chain(BVH_GOOD.iter().copied())
        .chain(SCENE_CASES.iter().map(|c| c.0))
        .chain(SOLVE_CASES.iter().map(|c| c.0))
        .chain(GLTF_CASES.iter().map(|c| c.0))
        .chain([
            "accessor_beyond_buffer_view.gltf",
            "buffer_view_beyond_buffer.glb",
        ])
        .collect();
    let missing: Vec<&String> = names
        .iter()
        .filter(|n| !known.contains(&n.as_str()))
        .collect();
    assert!(
        missing.is_empty(),
        "corpus files without a case in tests/bad_inputs.rs: {missing:?}"
    );
}

#[test]
fn zero_length_offsets_load() {
    let path = corpus("zero_offsets.bvh");
    let imp = no_panic("zero_offsets.bvh", || {
        bvh::read_file(&path, &BvhOptions::default())
    })
    .unwrap();
    assert_eq!(imp.skeleton.joint_count(), 2);
    assert_eq!(imp.clip.frame_count(), 3);
    assert!(
        imp.skeleton
            .offsets()
            .iter()
            .chain(imp.skeleton.end_sites().iter().flatten())
            .all(|o| *o == glam::DVec3::ZERO)
    );
    assert!(imp.report.figure_height_m.is_finite());
}

#[test]
fn odd_but_valid_files_load_write_and_read_back() {
    for name in BVH_GOOD {
        let path = corpus(name);
        let imp = no_panic(name, || bvh::read_file(&path, &BvhOptions::default()))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let out = bvh::write(&imp.skeleton, &imp.clip, &BvhWriteOptions::default()).unwrap();
        let opts = BvhOptions::default()
            .with_scale(Some(1.0))
            .with_tpose(bvh::TPoseMode::Keep);
        let again = bvh::read_str(&out, name, &opts)
            .unwrap_or_else(|e| panic!("{name} written does not read back: {e}\n{out}"));
        assert_eq!(again.skeleton.names(), imp.skeleton.names(), "{name}");
        assert_eq!(again.clip.frame_count(), imp.clip.frame_count(), "{name}");
        let (a, b) = (again.clip.frame_time(), imp.clip.frame_time());
        assert!(
            (a - b).abs() <= 1e-9 * b,
            "{name}: frame time {a} after {b}"
        );
    }
}

/// The fuzzers' seeds are valid inputs (so that fuzzing starts deep inside the parsers).
#[test]
fn fuzz_seeds_are_valid() {
    let seeds = troupe::workspace_root().join("fuzz").join("seeds");
    let mut count = 0;
    for entry in std::fs::read_dir(seeds.join("bvh")).unwrap() {
        let path = entry.unwrap().path();
        bvh::read_file(&path, &BvhOptions::default())
            .unwrap_or_else(|e| panic!("seed {}: {e}", path.display()));
        count += 1;
    }
    for entry in std::fs::read_dir(seeds.join("scene")).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        Scene::from_json(&text, &path.display().to_string()).unwrap_or_else(|e| panic!("seed {e}"));
        count += 1;
    }
    assert!(count >= 6);
}

#[test]
fn binary_garbage_is_not_utf8_at_its_line() {
    let dir = tempfile::tempdir().unwrap();
    // Valid text for three lines, then bytes that are no UTF-8 on line 4.
    let path = dir.path().join("binary.bvh");
    let mut bytes = b"HIERARCHY\nROOT Hips\n{\n\tOFFSET ".to_vec();
    bytes.extend_from_slice(&[0xff, 0xfe, 0x00, 0x80, 0xc3, 0x28, b'\n', 0x9f]);
    std::fs::write(&path, &bytes).unwrap();
    assert_eq!(
        bvh_error(&path),
        format!("{}:4: not UTF-8 text (binary data?)", path.display())
    );

    // Pure noise from the first byte (a PNG header, say).
    let path = dir.path().join("image.bvh");
    std::fs::write(&path, b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR").unwrap();
    assert_eq!(
        bvh_error(&path),
        format!("{}:1: not UTF-8 text (binary data?)", path.display())
    );

    // Valid UTF-8 but control characters: nothing of the file is quoted, so no escape sequence reaches
    // the terminal (and no content of a file that is not BVH at all, such as a system file).
    let path = dir.path().join("control.bvh");
    std::fs::write(&path, b"\x00\x1b[2J\x07\nHIERARCHY\n").unwrap();
    assert_eq!(
        bvh_error(&path),
        format!(
            "{}:1: not a BVH file: it does not start with HIERARCHY",
            path.display()
        )
    );
}

/// A chain of `depth` joints, each 1 unit above its parent, with `frames` frames.
fn deep_chain(depth: usize, frames: usize) -> String {
    let mut s = String::with_capacity(depth * 64);
    s.push_str(
        "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n",
    );
    for j in 1..depth {
        let _ = write!(
            s,
            "JOINT j{j}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Yrotation Xrotation\n"
        );
    }
    s.push_str("End Site\n{\nOFFSET 0 1 0\n}\n");
    for _ in 0..depth {
        s.push_str("}\n");
    }
    let _ = write!(s, "MOTION\nFrames: {frames}\nFrame Time: 0.04\n");
    let line = {
        let mut l = String::from("0 0 0 0 0 0");
        for _ in 1..depth {
            l.push_str(" 0 0 0");
        }
        l.push('\n');
        l
    };
    for _ in 0..frames {
        s.push_str(&line);
    }
    s
}

#[test]
fn a_100_000_joint_chain_loads_without_overflowing_the_stack() {
    const DEPTH: usize = 100_000;
    let text = deep_chain(DEPTH, 2);
    let start = Instant::now();
    let opts = BvhOptions::default().with_scale(Some(0.01));
    let imp = no_panic("deep chain", || bvh::read_str(&text, "deep.bvh", &opts)).unwrap();
    let load = start.elapsed();
    assert_eq!(imp.skeleton.joint_count(), DEPTH);
    assert_eq!(imp.skeleton.max_depth(), DEPTH - 1);
    assert_eq!(imp.clip.frame_count(), 2);

    // Forward kinematics is one pass over the joints, not a recursion.
    let mut world = Vec::new();
    imp.clip.world_positions(&imp.skeleton, 1, &mut world);
    assert_eq!(world.len(), DEPTH);
    let tip = world[DEPTH - 1];
    assert!(
        (tip.y - (DEPTH - 1) as f64 * 0.01).abs() < 1e-6,
        "tip at {tip}"
    );

    // The writer is iterative too, and its output reads back.
    let out = bvh::write(&imp.skeleton, &imp.clip, &BvhWriteOptions::default()).unwrap();
    let again = bvh::read_str(
        &out,
        "deep-again.bvh",
        &BvhOptions::default().with_scale(Some(1.0)),
    )
    .unwrap();
    assert_eq!(again.skeleton.parents(), imp.skeleton.parents());
    let total = start.elapsed();
    assert!(
        total < Duration::from_mins(1),
        "100 000 joints took {load:?} to load, {total:?} with the round trip"
    );
}

#[test]
fn joints_times_frames_is_capped_before_allocating() {
    // 5000 joints without channels below a one-channel root, and 20 000 one-number frame lines: a
    // 150 kB file that would need 100 million joint transforms (over 5 GB). The issue's 3 355 joints ×
    // 20 000 frames (67 million, 3.7 GB) is over the limit too.
    let mut s = String::from("HIERARCHY\nROOT r\n{\nCHANNELS 1 Yrotation\n");
    for j in 1..5000 {
        let _ = write!(s, "JOINT j{j} {{\n}}\n");
    }
    s.push_str("}\nMOTION\nFrames: 20000\nFrame Time: 0.01\n");
    let frames_line = s.lines().count() - 1;
    for _ in 0..20_000 {
        s.push_str("0\n");
    }
    let e = no_panic("wide file", || {
        bvh::read_str(&s, "wide.bvh", &BvhOptions::default())
    })
    .err()
    .map(|e| e.to_string());
    assert_eq!(
        e.as_deref(),
        Some(
            format!(
                "wide.bvh:{frames_line}: 20000 frames of 5000 joints is more than the {} joint transforms a clip may hold (TROUPE_MAX_TRANSFORMS raises the limit)",
                motion_core::body::clip::MAX_TRANSFORMS
            )
            .as_str()
        )
    );
}

#[test]
fn resampling_a_huge_duration_is_an_error_not_an_allocation() {
    // Frame time 1e9 s (the largest number a BVH may hold): 2 frames span 31 years.
    let text = std::fs::read_to_string(small_bvh())
        .unwrap()
        .replace("Frame Time: 0.033333333", "Frame Time: 1000000000");
    let imp = bvh::read_str(&text, "slow.bvh", &BvhOptions::default()).unwrap();
    let e = no_panic("resample", || imp.clip.resampled(1.0 / 30.0))
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("more than the 8388608 joint transforms a clip may hold"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------------------------------
// Scenes.

/// `(file, json path, message)`: `Scene::load` of `tests/bad-inputs/<file>` fails with exactly
/// `<path>: <json path>: <message>`; a message ending in `…` only has to start the real one.
const SCENE_CASES: &[(&str, &str, &str)] = &[
    (
        "scene_syntax_error.json",
        "characters",
        "trailing comma at line 5 column 3",
    ),
    (
        "scene_wrong_type.json",
        "characters[0].segments[0].from",
        "invalid type: string \"start\", expected usize at line 4 column 76",
    ),
    (
        "scene_unknown_field.json",
        "characters[0].colour",
        "unknown field `colour`, expected one of …",
    ),
    (
        "scene_unknown_constraint_field.json",
        "constraints[0].hardd",
        "unknown field for a pin_position constraint (expected one of: character, frame, frames, sample_every, target, hard, weight)",
    ),
    (
        "scene_unknown_version.json",
        "version",
        "unsupported scene version 7 (this build reads version 1)",
    ),
    (
        "scene_missing_character.json",
        "constraints[3].character",
        "pin_position refers to unknown character \"C\"",
    ),
    (
        "scene_duplicate_character.json",
        "characters[2].name",
        "character name \"A\" is already used by characters[0]",
    ),
    (
        "scene_negative_weight.json",
        "constraints[1].weight",
        "weight -0.5 is not a positive number up to 1e12",
    ),
    (
        "scene_missing_clip.json",
        "characters[1].segments[1].clip",
        "…no-such-clip.bvh: …",
    ),
    (
        "scene_missing_joint.json",
        "constraints[1].joint",
        "character \"B\" has no joint \"LeftHand\"",
    ),
    (
        "scene_bad_clip.json",
        "characters[0].segments[0].clip",
        "…nan.bvh:21: \"NaN\" is not a finite number",
    ),
    // Sizes that used to panic or take gigabytes (a time offset of 1e15 s, coordinates of 1e300).
    (
        "scene_huge_time_offset.json",
        "characters[0].time_offset",
        "time offset must be finite, within ±3600 s",
    ),
    (
        "scene_huge_placement.json",
        "characters[0].placement",
        "placement must be finite, within 1e5 m of the origin",
    ),
    (
        "scene_huge_scale.json",
        "characters[0].segments[0].import.scale",
        "scale must be a positive number between 1e-6 and 1e6",
    ),
    (
        "scene_trailing_text.json",
        "(document)",
        "text after the end of the JSON document (trailing characters at line 25 column 1)",
    ),
];

/// `(file, message)`: `gltf::read_file` of `tests/bad-inputs/<file>` fails with exactly
/// `<path>: <message>`.
const GLTF_CASES: &[(&str, &str)] = &[
    (
        "gltf_channel_node.gltf",
        "animations[0].channels[0].target.node: 9999 is not below 1 (nodes)",
    ),
    (
        "gltf_position_accessor.gltf",
        "meshes[0].primitives[0].attributes.POSITION: 99 is not below 3 (accessors)",
    ),
    (
        "gltf_uri_parent.gltf",
        "buffer 0: URI \"../data/small.bvh\" leaves the model's folder (only files inside it are read; GltfOptions::allow_outside_uris allows more)",
    ),
    (
        "gltf_uri_percent.gltf",
        "buffer 0: URI \"/etc/passwd\" leaves the model's folder (only files inside it are read; GltfOptions::allow_outside_uris allows more)",
    ),
    // Found by `fuzz/` (gltf target): the gltf crate unwrapped an unknown channel path and panicked.
    (
        "fuzz_gltf_channel_path.gltf",
        "animations[0].channels[0].target.path: \"transoatiln\" is not one of translation, rotation, scale, weights",
    ),
    (
        "gltf_uri_scheme.gltf",
        "buffer 0: URI \"file:///etc/passwd\" is not a relative path or data: URI (not supported)",
    ),
];

/// `(file, message)`: `troupe solve`'s reading and solving of `tests/bad-inputs/<file>` fails with
/// exactly `<file>: <message>`.
const SOLVE_CASES: &[(&str, &str)] = &[
    (
        "solve_path_out_of_range.json",
        "constraints[0]: pin_position: path 5 does not exist (1 paths)",
    ),
    (
        "solve_other_out_of_range.json",
        "constraints[0]: relative_position: path 3 does not exist (1 paths)",
    ),
    (
        "solve_weight_zero.json",
        "constraints[0]: pin_position: weight 0 is not a positive number up to 1e12",
    ),
    (
        "solve_weight_negative.json",
        "constraints[0]: pin_position: weight -1 is not a positive number up to 1e12",
    ),
    (
        "solve_huge_time.json",
        "constraints[1]: absolute_time: time 1e300 s is not within ±1e7 s",
    ),
    (
        "solve_huge_t0.json",
        "paths[0]: t0 1e17 s is not within ±1e7 s",
    ),
    (
        "solve_nan_target.json",
        "constraints[0].target[0]: expected value at line 1 column 323",
    ),
    (
        "solve_trailing_text.json",
        "(document): text after the end of the JSON document (trailing characters at line 1 column 348)",
    ),
];

#[test]
fn every_bad_gltf_gives_its_error() {
    let mut failures = Vec::new();
    for &(name, message) in GLTF_CASES {
        let path = corpus(name);
        let got = no_panic(name, || {
            motion_core::io::gltf::read_file(&path, &motion_core::io::gltf::GltfOptions::default())
        })
        .err()
        .map(|e| e.to_string());
        let expected = format!("{}: {message}", path.display());
        if got.as_deref() != Some(expected.as_str()) {
            failures.push(format!("{name}:\n   got: {got:?}\n  want: {expected}"));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn every_bad_solve_problem_gives_its_error() {
    use motion_core::solver::solve_format::Problem;
    let mut failures = Vec::new();
    for &(name, message) in SOLVE_CASES {
        let text = std::fs::read_to_string(corpus(name)).unwrap();
        let got = no_panic(name, || {
            Problem::from_json(&text, name).and_then(|p| p.solve(name))
        })
        .err()
        .map(|e| e.to_string());
        let expected = format!("{name}: {message}");
        if got.as_deref() != Some(expected.as_str()) {
            failures.push(format!("{name}:\n   got: {got:?}\n  want: {expected}"));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

/// Pipes, devices and directories are refused before they are opened (nothing blocks on a FIFO or
/// reads `/dev/zero` forever), and a symbolic link out of a glTF model's folder is not followed.
#[cfg(unix)]
#[test]
fn special_files_are_refused_and_links_do_not_escape() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("clip.bvh");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .expect("mkfifo");
    assert!(made.success());
    let start = Instant::now();
    let err = no_panic("fifo", || bvh::read_file(&fifo, &BvhOptions::default()))
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        format!(
            "{}: not a regular file (a pipe, socket or device): only regular files are read",
            fifo.display()
        )
    );
    let err = motion_core::io::read_file(Path::new("/dev/zero"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("not a regular file"), "{err}");
    let err = motion_core::io::read_file(dir.path())
        .unwrap_err()
        .to_string();
    assert!(err.contains("a directory"), "{err}");
    // A scene whose clip is the FIFO.
    let scene = dir.path().join("scene.json");
    std::fs::write(
        &scene,
        r#"{"version": 1, "characters": [{"name": "A", "segments": [{"clip": "clip.bvh"}]}]}"#,
    )
    .unwrap();
    let err = scene_error(&scene);
    assert!(err.contains("not a regular file"), "{err}");
    assert!(start.elapsed() < Duration::from_secs(10), "a FIFO blocked");
    // A glTF whose buffer is a link inside its folder that leads out of it.
    let models = dir.path().join("models");
    std::fs::create_dir(&models).unwrap();
    std::fs::write(dir.path().join("secret.bin"), [0u8; 96]).unwrap();
    std::os::unix::fs::symlink(dir.path().join("secret.bin"), models.join("buffer.bin")).unwrap();
    let text = std::fs::read_to_string(corpus("gltf_uri_parent.gltf"))
        .unwrap()
        .replace("../data/small.bvh", "buffer.bin");
    let model = models.join("model.gltf");
    std::fs::write(&model, text).unwrap();
    let err =
        motion_core::io::gltf::read_file(&model, &motion_core::io::gltf::GltfOptions::default())
            .unwrap_err()
            .to_string();
    assert!(err.contains("resolves outside the model's folder"), "{err}");
    // Allowed on purpose, it is read.
    let options = motion_core::io::gltf::GltfOptions::default().with_allow_outside_uris(true);
    assert!(motion_core::io::gltf::read_file(&model, &options).is_ok());
}

/// The error of `Scene::load` (fails the test if it loads or panics).
fn scene_error(path: &Path) -> String {
    let what = path.display().to_string();
    match no_panic(&what, || Scene::load(path)) {
        Ok(_) => panic!("{what}: loaded but should fail"),
        Err(e) => e.to_string(),
    }
}

/// Whether `got` matches `pattern`, where `…` stands for any text.
fn matches_pattern(got: &str, pattern: &str) -> bool {
    let parts: Vec<&str> = pattern.split('…').collect();
    let mut rest = got;
    for (i, part) in parts.iter().enumerate() {
        if i == 0 {
            let Some(r) = rest.strip_prefix(part) else {
                return false;
            };
            rest = r;
        } else if i == parts.len() - 1 {
            return rest.ends_with(part);
        } else {
            let Some(at) = rest.find(part) else {
                return false;
            };
            rest = &rest[at + part.len()..];
        }
    }
    rest.is_empty()
}

#[test]
fn every_bad_scene_gives_its_error_and_json_path() {
    let mut failures = Vec::new();
    for &(name, json_path, message) in SCENE_CASES {
        let path = corpus(name);
        let got = scene_error(&path);
        let expected = format!("{}: {json_path}: {message}", path.display());
        if !matches_pattern(&got, &expected) {
            failures.push(format!("{name}:\n   got: {got}\n  want: {expected}"));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn the_committed_small_clip_and_a_scene_using_it_load() {
    let imp = bvh::read_file(&small_bvh(), &BvhOptions::default()).unwrap();
    assert_eq!(imp.clip.frame_count(), 10);
    assert!(!imp.report.tpose_dropped);
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(small_bvh(), dir.path().join("small.bvh")).unwrap();
    let scene = dir.path().join("ok.json");
    std::fs::write(
        &scene,
        scene_with_constraint(
            r#"{"type": "sync", "character": "A", "frame": 9, "other": "B", "other_frame": 0}"#,
        ),
    )
    .unwrap();
    let loaded = Scene::load(&scene).unwrap();
    assert_eq!(loaded.characters.len(), 2);
    assert_eq!(loaded.characters[1].clip.frame_count(), 10);
}

fn scene_with_constraint(constraint: &str) -> String {
    format!(
        r#"{{
  "version": 1,
  "characters": [
    {{"name": "A", "segments": [{{"clip": "small.bvh"}}]}},
    {{"name": "B", "segments": [{{"clip": "small.bvh"}}], "placement": {{"position": [1, 0]}}}}
  ],
  "constraints": [
    {{"type": "pin_position", "character": "A", "frame": 0, "target": [0, 0]}},
    {constraint}
  ]
}}
"#
    )
}

#[test]
fn frame_out_of_range_names_the_constraint_and_the_character() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(small_bvh(), dir.path().join("small.bvh")).unwrap();
    let cases = [
        (
            r#"{"type": "pin_position", "character": "B", "frame": 512, "target": [0, 0]}"#,
            "constraints[1].frame: frame 512 out of range 0..10 for character \"B\"",
        ),
        (
            r#"{"type": "pin_direction", "character": "B", "frames": [2, 10], "direction": [0, 1]}"#,
            "constraints[1].frames: frame 10 out of range 0..10 for character \"B\"",
        ),
        (
            r#"{"type": "sync", "character": "A", "frame": 1, "other": "B", "other_frame": 10}"#,
            "constraints[1].other_frame: frame 10 out of range 0..10 for character \"B\"",
        ),
        // `other_frame + (last - first)` must not overflow.
        (
            r#"{"type": "relative_position", "character": "A", "frames": [0, 5], "other": "B", "other_frame": 18446744073709551615}"#,
            "constraints[1].other_frame: frame 18446744073709551615 out of range 0..10 for character \"B\"",
        ),
        (
            r#"{"type": "end_effector", "character": "B", "joint": "Head", "frame": 3, "target": {"joint": {"character": "A", "joint": "Head", "frame": 99}}}"#,
            "constraints[1].target.joint.frame: frame 99 out of range 0..10 for character \"A\"",
        ),
        (
            r#"{"type": "end_effector", "character": "B", "joint": "Nose", "frame": 3, "target": {"world": [0, 1, 0]}}"#,
            "constraints[1].joint: character \"B\" has no joint \"Nose\"",
        ),
        (
            r#"{"type": "duration", "character": "A", "from": 2, "to": 40, "duration": 1}"#,
            "constraints[1].to: frame 40 out of range 0..10 for character \"A\"",
        ),
    ];
    let mut failures = Vec::new();
    for (k, (constraint, message)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("scene{k}.json"));
        std::fs::write(&path, scene_with_constraint(constraint)).unwrap();
        let got = scene_error(&path);
        let expected = format!("{}: {message}", path.display());
        if got != expected {
            failures.push(format!("{constraint}:\n   got: {got}\n  want: {expected}"));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn a_scene_at_1000_fps_of_a_clip_spanning_years_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(small_bvh())
        .unwrap()
        .replace("Frame Time: 0.033333333", "Frame Time: 1000000000");
    std::fs::write(dir.path().join("small.bvh"), text).unwrap();
    let path = dir.path().join("slow.json");
    std::fs::write(
        &path,
        r#"{"version": 1, "frame_rate": 1000, "characters": [{"name": "A", "segments": [{"clip": "small.bvh"}]}]}"#,
    )
    .unwrap();
    let got = scene_error(&path);
    let expected = format!(
        "{}: characters[0].segments[0].clip: \"small.bvh\": invalid motion data: resampling …",
        path.display()
    );
    assert!(matches_pattern(&got, &expected), "{got}");
}

#[test]
fn scene_text_errors_without_files() {
    let cases: &[(&str, &str)] = &[
        (
            "",
            "s.json: (document): EOF while parsing a value at line 1 column 0",
        ),
        (
            "[]",
            "s.json: (document): invalid length 0, expected struct Scene with 8 elements at line 1 column 2",
        ),
        (
            "{",
            "s.json: (document): EOF while parsing an object at line 1 column 1",
        ),
        (
            r#"{"version": 1, "characters": [{"name": "A", "#,
            "s.json: characters[0]: EOF while parsing a value at line 1 column 44",
        ),
        (
            r#"{"version": 1}"#,
            "s.json: (document): missing field `characters` at line 1 column 14",
        ),
        (
            r#"{"version": -1, "characters": []}"#,
            "s.json: version: invalid value: integer `-1`, expected u32 at line 1 column 14",
        ),
        (
            r#"{"version": 1, "characters": [{"name": "A", "segments": []}]}"#,
            "s.json: characters[0].segments: character \"A\" has no segments",
        ),
        (
            r#"{"version": 1, "frame_rate": 0, "characters": []}"#,
            "s.json: frame_rate: 0 is not a frame rate in (0, 1000]",
        ),
        (
            r#"{"version": 1, "characters": [], "script": [{"constraint": 0, "targets": [[0, 0]]}]}"#,
            "s.json: script[0].constraint: constraint 0 is not a pin_position (a scripted drag moves a pin)",
        ),
        (
            r#"{"version": 1, "characters": [], "script": [{"constraint": 0, "targets": [[0, "x"]]}]}"#,
            "s.json: script[0].targets[0][1]: invalid type: string \"x\", expected f64 at line 1 column 81",
        ),
    ];
    let mut failures = Vec::new();
    for (text, expected) in cases {
        let got = no_panic(text, || Scene::from_json(text, "s.json"))
            .err()
            .map(|e| e.to_string());
        if got.as_deref() != Some(*expected) {
            failures.push(format!("{text}:\n   got: {got:?}\n  want: {expected}"));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn deeply_nested_json_is_an_error_not_a_stack_overflow() {
    let depth = 100_000;
    let text = format!(
        r#"{{"version": 1, "characters": [], "constraints": [{{"type": "sync", "character": {}{}}}]}}"#,
        "[".repeat(depth),
        "]".repeat(depth)
    );
    let e = no_panic("nested", || Scene::from_json(&text, "deep.json"))
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.starts_with("deep.json: constraints[0]"), "{e}");
    assert!(e.contains("recursion limit exceeded"), "{e}");
}

/// A 30 fps clip whose header rounds the frame time (`.0333333`) keeps every frame in a 30 fps scene
/// (resampling it lost the last one to rounding: 100 frames became 99).
#[test]
fn a_rounded_frame_time_keeps_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(small_bvh()).unwrap();
    let frames_in = bvh::read_str(&text, "small.bvh", &BvhOptions::default())
        .unwrap()
        .clip
        .frame_count();
    let rounded = text.replace("Frame Time: 0.033333333", "Frame Time: .0333333");
    assert_ne!(rounded, text, "the clip's frame time line");
    std::fs::write(dir.path().join("clip.bvh"), rounded).unwrap();
    let scene = dir.path().join("scene.json");
    std::fs::write(
        &scene,
        r#"{"version": 1, "frame_rate": 30, "characters": [{"name": "A", "segments": [{"clip": "clip.bvh"}]}]}"#,
    )
    .unwrap();
    let loaded = Scene::load(&scene).unwrap();
    assert_eq!(loaded.characters[0].clip.frame_count(), frames_in);
}
