//! The `troupe` command line on good and bad files: exit status 2 and one line on stderr for every
//! error, nothing written when the input is bad, `--help` everywhere, `inspect --json` parseable.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The workspace root (two levels above this crate).
fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("..")
}

fn bad_input(name: &str) -> PathBuf {
    workspace_root().join("tests").join("bad-inputs").join(name)
}

fn good_bvh() -> PathBuf {
    workspace_root()
        .join("tests")
        .join("data")
        .join("small.bvh")
}

fn troupe(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_troupe"))
        .args(args)
        .output()
        .expect("run troupe")
}

fn troupe_str(args: &[&str]) -> Output {
    let args: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsStr::new).collect();
    troupe(&args)
}

/// Asserts a failed run: status 2, nothing on stdout, exactly one line on stderr; returns that line.
fn one_line_error(out: &Output) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(2),
        "status of a failed run; stderr: {stderr}"
    );
    assert!(
        out.stdout.is_empty(),
        "stdout of a failed run: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(
        stderr.ends_with('\n') && stderr.matches('\n').count() == 1,
        "stderr must be one line: {stderr:?}"
    );
    let line = stderr.trim_end().to_owned();
    assert!(line.starts_with("troupe: "), "{line}");
    line
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("list the directory")
        .map(|e| {
            e.expect("a directory entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    v.sort();
    v
}

#[test]
fn inspect_of_a_bad_file_prints_one_line_naming_file_and_line() {
    for (name, at) in [
        ("truncated_motion.bvh", ":21: file ends after 3 of 5 frames"),
        ("nan.bvh", ":21: \"NaN\" is not a finite number"),
        ("empty.bvh", ":1: empty file"),
        ("second_root.bvh", ":16: a second ROOT"),
    ] {
        let path = bad_input(name);
        let out = troupe(&["inspect".as_ref(), path.as_os_str()]);
        let line = one_line_error(&out);
        let expected = format!("troupe: {}{at}", path.display());
        assert!(line.starts_with(&expected), "{line}\nwant: {expected}…");
    }
    // --json changes nothing about errors.
    let path = bad_input("too_few_numbers.bvh");
    let out = troupe(&["inspect".as_ref(), "--json".as_ref(), path.as_os_str()]);
    let line = one_line_error(&out);
    assert_eq!(
        line,
        format!(
            "troupe: {}:20: frame 1 has 8 numbers, expected 9",
            path.display()
        )
    );
}

#[test]
fn inspect_of_a_missing_or_binary_file_prints_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.bvh");
    let line = one_line_error(&troupe(&["inspect".as_ref(), missing.as_os_str()]));
    assert!(
        line.starts_with(&format!("troupe: {}: ", missing.display())),
        "{line}"
    );
    // The OS error is said once, not repeated by the error chain.
    let reason = line.rsplit(": ").next().unwrap();
    assert_eq!(line.matches(reason).count(), 1, "{line}");

    let binary = dir.path().join("noise.bvh");
    std::fs::write(&binary, b"HIERARCHY\n\xff\xfe\x00\x01\n").unwrap();
    let line = one_line_error(&troupe(&["inspect".as_ref(), binary.as_os_str()]));
    assert_eq!(
        line,
        format!(
            "troupe: {}:2: not UTF-8 text (binary data?)",
            binary.display()
        )
    );

    let unknown = dir.path().join("motion.fbx");
    std::fs::write(&unknown, b"Kaydara FBX Binary").unwrap();
    let line = one_line_error(&troupe(&["inspect".as_ref(), unknown.as_os_str()]));
    assert!(line.contains("motion.fbx: unknown file type"), "{line}");
}

#[test]
fn convert_of_a_bad_file_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("bad.bvh");
    std::fs::copy(bad_input("truncated_motion.bvh"), &input).unwrap();
    let output = dir.path().join("out.bvh");
    let line = one_line_error(&troupe(&[
        "convert".as_ref(),
        input.as_os_str(),
        output.as_os_str(),
    ]));
    assert!(line.contains("bad.bvh:21:"), "{line}");
    assert!(!output.exists());
    // No temporary file left behind either.
    assert_eq!(files_in(dir.path()), ["bad.bvh"]);
}

#[test]
fn convert_of_a_bad_file_keeps_the_old_output() {
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("out.bvh");
    let old = b"the previous output, which must survive\n";
    std::fs::write(&output, old).unwrap();
    let input = bad_input("end_site_without_offset.bvh");
    let line = one_line_error(&troupe(&[
        "convert".as_ref(),
        input.as_os_str(),
        output.as_os_str(),
    ]));
    assert!(line.contains("end_site_without_offset.bvh:12:"), "{line}");
    assert_eq!(std::fs::read(&output).unwrap(), old);
    assert_eq!(files_in(dir.path()), ["out.bvh"]);

    // A bad option is also refused before anything is written.
    let line = one_line_error(&troupe(&[
        "convert".as_ref(),
        good_bvh().as_os_str(),
        output.as_os_str(),
        "--units-per-metre=-1".as_ref(),
    ]));
    assert!(line.contains("--units-per-metre"), "{line}");
    assert_eq!(std::fs::read(&output).unwrap(), old);
    assert_eq!(files_in(dir.path()), ["out.bvh"]);
}

#[test]
fn convert_of_a_good_file_replaces_the_output_and_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("out.bvh");
    std::fs::write(&output, b"old").unwrap();
    let out = troupe(&[
        "convert".as_ref(),
        good_bvh().as_os_str(),
        output.as_os_str(),
        "--units-per-metre".as_ref(),
        "100".as_ref(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(files_in(dir.path()), ["out.bvh"]);
    let out = troupe(&["inspect".as_ref(), "--json".as_ref(), output.as_os_str()]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["joints"], 7);
    assert_eq!(v["clips"][0]["frames"], 10);
}

#[test]
fn inspect_json_of_a_good_file_is_valid_json() {
    let path = good_bvh();
    let out = troupe(&["inspect".as_ref(), "--json".as_ref(), path.as_os_str()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.stderr.is_empty());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("inspect --json is JSON");
    assert_eq!(v["joints"], 7);
    let clips = v["clips"].as_array().expect("clips is an array");
    assert_eq!(clips.len(), 1);
    assert_eq!(clips[0]["frames"], 10);
    assert!((clips[0]["fps"].as_f64().unwrap() - 30.0).abs() < 1e-3);
    assert_eq!(v["format"], "bvh");
    assert_eq!(v["bvh"]["unit"], "centimetres");

    let out = troupe(&[
        "inspect".as_ref(),
        "--json".as_ref(),
        "--joints".as_ref(),
        path.as_os_str(),
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["joint_list"].as_array().unwrap().len(), 7);
    assert_eq!(v["joint_list"][1]["parent"], "Hips");
}

#[test]
fn help_works_for_every_subcommand() {
    for args in [
        &["--help"][..],
        &["-h"],
        &["help"],
        &["inspect", "--help"],
        &["convert", "--help"],
        &["scene", "--help"],
        &["help", "inspect"],
        &["help", "convert"],
        &["help", "scene"],
        &["graph", "--help"],
    ] {
        let out = troupe_str(args);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{args:?}: {:?}", out.status);
        assert!(stdout.contains("Usage: troupe"), "{args:?}: {stdout}");
    }
    let out = troupe_str(&["--version"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("troupe "));
}

#[test]
fn scene_errors_name_the_json_path_in_one_line() {
    for (name, at) in [
        (
            "scene_missing_character.json",
            ": constraints[3].character: pin_position refers to unknown character \"C\"",
        ),
        (
            "scene_syntax_error.json",
            ": characters: trailing comma at line 5 column 3",
        ),
        (
            "scene_missing_joint.json",
            ": constraints[1].joint: character \"B\" has no joint \"LeftHand\"",
        ),
    ] {
        let path = bad_input(name);
        let line = one_line_error(&troupe(&["scene".as_ref(), path.as_os_str()]));
        assert_eq!(line, format!("troupe: {}{at}", path.display()));
    }
    let path = bad_input("scene_missing_clip.json");
    let line = one_line_error(&troupe(&["scene".as_ref(), path.as_os_str()]));
    assert!(
        line.contains(": characters[1].segments[1].clip: ") && line.contains("no-such-clip.bvh"),
        "{line}"
    );
}

#[test]
fn bench_scale_reports_the_rows_an_issue_asks_for_and_writes_a_plot() {
    let dir = tempfile::tempdir().unwrap();
    let out = troupe(&[
        "bench".as_ref(),
        "scale".as_ref(),
        "--scene".as_ref(),
        "10".as_ref(),
        "--runs".as_ref(),
        "2".as_ref(),
        "--json".as_ref(),
        "--out".as_ref(),
        dir.path().as_os_str(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    // Two relay groups of four and the two bystanders.
    assert_eq!(r["characters"], 10);
    assert_eq!(r["updates"], 2);
    let frames = r["frames"].as_u64().unwrap();
    assert!(frames > 1000, "{frames}");
    let update = r["update_ms"].as_f64().unwrap();
    let p95 = r["update_p95_ms"].as_f64().unwrap();
    assert!(update > 0.0 && p95 >= update, "{update} {p95}");
    // A whole update holds its stages.
    let stages = r["continuous_ms"]["median"].as_f64().unwrap()
        + r["discrete_ms"]["median"].as_f64().unwrap();
    assert!(update >= 0.5 * stages, "{update} vs {stages}");
    for key in ["laplacian_ms", "discrete_ms", "continuous_ms", "apply_ms"] {
        assert!(r[key]["median"].as_f64().is_some(), "{key}: {r}");
    }
    assert!(r["refine_ms"].as_f64().unwrap() > 0.0);
    if cfg!(target_os = "linux") {
        assert!(r["peak_rss_mb"].as_f64().unwrap() > 1.0, "{r}");
    }
    let svg = std::fs::read_to_string(dir.path().join("scale.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("polyline"), "{svg}");
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("scale.json")).unwrap())
            .unwrap();
    assert_eq!(saved[0]["characters"], 10);
}

#[test]
fn a_bench_scene_that_does_not_exist_is_an_error_naming_those_that_do() {
    let line = one_line_error(&troupe_str(&["bench", "scale", "--scene", "1000"]));
    assert!(
        line.contains("no relay crowd of 1000 characters") && line.contains("10, 78, 302, 1002"),
        "{line}"
    );
    let line = one_line_error(&troupe_str(&["bench", "table1", "--scene", "highfive"]));
    assert!(
        line.contains("\"highfive\"") && line.contains("high-five") && line.contains("mocap-relay"),
        "{line}"
    );
}

#[test]
fn bench_table1_prints_the_table_and_writes_json_and_a_plot() {
    let dir = tempfile::tempdir().unwrap();
    let out = troupe(&[
        "bench".as_ref(),
        "table1".as_ref(),
        "--scene".as_ref(),
        "high-five".as_ref(),
        "--out".as_ref(),
        dir.path().as_os_str(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Our row beside the paper's (4 characters, 45.8 ms discrete, 58.9 ms Laplacian).
    let row = stdout
        .lines()
        .find(|l| l.starts_with("high-five"))
        .unwrap_or_else(|| panic!("no high-five row: {stdout}"));
    assert!(row.contains("45.8") && row.contains("58.9"), "{row}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("table1.json")).unwrap())
            .unwrap();
    let r = &json[0];
    assert_eq!(r["scene"], "high-five");
    assert_eq!(r["characters"], 4);
    assert_eq!(r["laplacian_ms"].as_array().unwrap().len(), 24);
    assert_eq!(r["discrete_ms"].as_array().unwrap().len(), 24);
    // Counted per character as the paper counts: its means for the example beside ours.
    assert!(stdout.contains("per character"), "{stdout}");
    let paper: Vec<f64> = (0..4)
        .map(|i| r["paper_per_character"][i].as_f64().unwrap())
        .collect();
    assert_eq!(paper, [10.25, 30.0, 7.75, 4.0]);
    let ours: Vec<f64> = (0..4)
        .map(|i| r["per_character"][i].as_f64().unwrap())
        .collect();
    let hard_constraints = r["hard"].as_f64().unwrap();
    let rigid = r["rigid_frames"].as_f64().unwrap();
    assert!(
        (ours[1] - (hard_constraints + rigid) / 4.0).abs() < 1e-12,
        "{ours:?}"
    );
    assert!(
        (ours[2] - r["discrete_after"].as_f64().unwrap() / 4.0).abs() < 1e-12,
        "{ours:?}"
    );
    let [median, p95] = [0, 1].map(|i| r["laplacian_median_p95"][i].as_f64().unwrap());
    assert!(median > 0.0 && median <= p95, "{median} {p95}");
    let svg = std::fs::read_to_string(dir.path().join("table1.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("polyline") && svg.trim_end().ends_with("</svg>")
    );
}

#[test]
fn scenes_writes_the_demo_scenes_that_the_repository_ships() {
    let dir = tempfile::tempdir().unwrap();
    let scenes = dir.path().join("scenes");
    let clips = workspace_root().join("assets").join("clips");
    let out = troupe(&[
        "scenes".as_ref(),
        scenes.as_os_str(),
        "--clips".as_ref(),
        clips.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        files_in(&scenes),
        [
            "adventure.json",
            "chair.json",
            "high-five.json",
            "mocap-high-five.json",
            "mocap-relay.json",
            "relay.json",
            "spiral-relay.json",
            "stacking.json"
        ]
    );
    // The procedural high five and the real-capture scenes (from assets/mocap) are what the
    // repository ships.
    for name in ["high-five", "mocap-high-five", "mocap-relay"] {
        let committed =
            std::fs::read_to_string(workspace_root().join(format!("assets/scenes/{name}.json")))
                .unwrap();
        let fresh = std::fs::read_to_string(scenes.join(format!("{name}.json"))).unwrap();
        assert_eq!(committed, fresh, "{name}");
    }
    // A missing clips directory is a one-line error, and nothing is written.
    let empty = dir.path().join("nothing");
    let out = troupe(&[
        "scenes".as_ref(),
        empty.as_os_str(),
        "--clips".as_ref(),
        dir.path().join("no-clips").as_os_str(),
    ]);
    one_line_error(&out);
    assert!(!empty.exists());
}

/// `troupe edit SCENE --out OUT`.
fn edit_into(scene: &Path, out: &Path) -> Output {
    troupe(&[
        "edit".as_ref(),
        scene.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ])
}

/// A scene of two walkers on the shipped clip, with names given, at `dir/scene.json`.
fn two_walkers(dir: &Path, a: &str, b: &str, extra_constraint: &str) -> PathBuf {
    let clip = workspace_root().join("assets/clips/walk.bvh");
    let scene = serde_json::json!({
        "version": 1,
        "characters": [
            { "name": a, "segments": [{ "clip": clip }] },
            { "name": b, "segments": [{ "clip": clip }],
              "placement": { "position": [2.0, 0.0], "heading_deg": 0 } }
        ],
        "constraints": [
            { "type": "pin_position", "character": a, "frame": 0, "target": [0.0, 0.0], "hard": true }
        ]
    });
    let mut text = serde_json::to_string_pretty(&scene).unwrap();
    if !extra_constraint.is_empty() {
        text = text.replacen(
            "\"constraints\": [",
            &format!("\"constraints\": [{extra_constraint},"),
            1,
        );
    }
    let path = dir.join("scene.json");
    std::fs::write(&path, text).unwrap();
    path
}

/// `--out` holds one run's complete set: a second run replaces the first's files as a whole (no mix),
/// a staging directory a killed run left is removed, and a directory holding anything else is refused.
#[test]
fn edit_replaces_its_output_directory_as_a_whole() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let first = two_walkers(dir.path(), "A", "B", "");
    let run = |scene: &Path| edit_into(scene, &out);
    assert!(run(&first).status.success());
    assert_eq!(
        files_in(&out),
        [
            ".troupe-output",
            "A.bvh",
            "B.bvh",
            "report.json",
            "scene.glb"
        ]
    );
    // What a killed run leaves: a staging directory beside the output, a temporary file in it.
    std::fs::create_dir(dir.path().join(".troupe-staging-out-killed")).unwrap();
    std::fs::write(dir.path().join(".troupe-999999999-x.tmp"), b"half").unwrap();
    let second = two_walkers(dir.path(), "C", "D", "");
    assert!(run(&second).status.success());
    assert_eq!(
        files_in(&out),
        [
            ".troupe-output",
            "C.bvh",
            "D.bvh",
            "report.json",
            "scene.glb"
        ]
    );
    let leftovers: Vec<String> = files_in(dir.path())
        .into_iter()
        .filter(|n| n.starts_with(".troupe-staging") || n.starts_with(".troupe-old"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    // A directory with a user's own file is not replaced.
    let mine = dir.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), b"keep me").unwrap();
    let refused = edit_into(&second, &mine);
    let line = one_line_error(&refused);
    assert!(
        line.contains("\"notes.txt\", which no edit wrote"),
        "{line}"
    );
    assert_eq!(std::fs::read(mine.join("notes.txt")).unwrap(), b"keep me");
}

/// Two names that sanitise to one file name get two files, named in report.json.
#[test]
fn edit_gives_every_character_its_own_file() {
    let dir = tempfile::tempdir().unwrap();
    let scene = two_walkers(dir.path(), "x/y", "x_y", "");
    let out = dir.path().join("out");
    let run = edit_into(&scene, &out);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert_eq!(
        files_in(&out),
        [
            ".troupe-output",
            "report.json",
            "scene.glb",
            "x_y-2.bvh",
            "x_y.bvh"
        ]
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["characters"][0]["file"], "x_y.bvh");
    assert_eq!(report["characters"][1]["file"], "x_y-2.bvh");
}

/// A pin target of 1e300 is an error naming the constraint (it once reached `f64::clamp` with NaN in
/// the IK and panicked), and nothing is written.
#[test]
fn edit_with_huge_coordinates_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let scene = two_walkers(
        dir.path(),
        "A",
        "B",
        r#"{"type": "pin_position", "character": "B", "frame": 5, "target": [1e300, 0.0], "hard": true}"#,
    );
    let out = dir.path().join("out");
    let run = edit_into(&scene, &out);
    let line = one_line_error(&run);
    assert!(
        line.ends_with(
            "scene.json: constraints[0].target: target [1e300, 0] is not finite within 1e6 m"
        ),
        "{line}"
    );
    assert!(!out.exists());
}

/// An output that is a symbolic link or a device is refused, not replaced by a file; with
/// `--write-through` it is written through.
#[cfg(unix)]
#[test]
fn outputs_onto_links_and_devices_are_refused_unless_written_through() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("target.bvh");
    std::fs::write(&target, b"old").unwrap();
    let link = dir.path().join("link.bvh");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let out = troupe(&["convert".as_ref(), good_bvh().as_os_str(), link.as_os_str()]);
    let line = one_line_error(&out);
    assert!(
        line.contains("is a symbolic link: it is not replaced"),
        "{line}"
    );
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(std::fs::read(&target).unwrap(), b"old");
    let out = troupe(&[
        "convert".as_ref(),
        good_bvh().as_os_str(),
        link.as_os_str(),
        "--write-through".as_ref(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::read_to_string(&target)
            .unwrap()
            .starts_with("HIERARCHY")
    );
    // A pipe named like an output file.
    let fifo = dir.path().join("pipe.bvh");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let out = troupe(&["convert".as_ref(), good_bvh().as_os_str(), fifo.as_os_str()]);
    let line = one_line_error(&out);
    assert!(line.contains("a device, pipe or socket"), "{line}");
    // --runs 0 is no measurement.
    let out = troupe_str(&["bench", "laplacian", "--runs", "0"]);
    let line = one_line_error(&out);
    assert!(line.contains("--runs must be at least 1"), "{line}");
}

/// A temporary file a killed run left beside an output (`.troupe-PID-….tmp` of a process that is gone)
/// is removed by the next write there; one of a running process is kept.
#[cfg(target_os = "linux")]
#[test]
fn a_killed_runs_temporary_file_is_removed_by_the_next_write() {
    let dir = tempfile::tempdir().unwrap();
    let stale = dir.path().join(".troupe-999999999-abc.tmp");
    let live = dir
        .path()
        .join(format!(".troupe-{}-abc.tmp", std::process::id()));
    std::fs::write(&stale, b"half a file").unwrap();
    std::fs::write(&live, b"being written").unwrap();
    let out = dir.path().join("out.bvh");
    let run = troupe(&["convert".as_ref(), good_bvh().as_os_str(), out.as_os_str()]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(!stale.exists(), "the stale temporary file is still there");
    assert!(
        live.exists(),
        "a running process's temporary file was removed"
    );
}

/// A joint name holding a terminal escape sequence is printed escaped, never raw.
#[test]
fn names_with_escape_sequences_are_printed_escaped() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(good_bvh()).unwrap().replacen(
        "JOINT Spine",
        "JOINT Sp\u{1b}]0;pwned\u{7}ine",
        1,
    );
    let path = dir.path().join("escape.bvh");
    std::fs::write(&path, text).unwrap();
    let run = troupe(&["inspect".as_ref(), path.as_os_str(), "--joints".as_ref()]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        !stdout.contains('\u{1b}') && !stdout.contains('\u{7}'),
        "{stdout:?}"
    );
    assert!(stdout.contains("Sp\\u{1b}]0;pwned\\u{7}ine"), "{stdout}");
}
