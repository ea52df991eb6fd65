//! Every BVH file in `../shared/mocap` loads with its quirks handled and round-trips through the writer.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use motion_core::io::bvh::{self, BvhOptions, BvhWriteOptions};

#[test]
fn every_shared_bvh_loads_with_plausible_units() {
    let files = troupe::shared_bvh_files();
    if files.is_empty() {
        eprintln!("../shared/mocap not found: skipping");
        return;
    }
    assert_eq!(files.len(), 19, "expected the 19 shared BVH files");
    for path in &files {
        let imp = bvh::read_file(path, &BvhOptions::default()).unwrap();
        let name = path.file_name().unwrap().to_string_lossy();
        let r = &imp.report;
        println!(
            "{name}: {} joints, {} frames, unit {} ({}), height {:.3} m, tpose {} quirks {:?}",
            imp.skeleton.joint_count(),
            imp.clip.frame_count(),
            r.unit,
            r.metres_per_unit,
            r.figure_height_m,
            r.tpose_dropped,
            r.quirks
        );
        assert!(
            (1.3..2.1).contains(&r.figure_height_m),
            "{name}: height {}",
            r.figure_height_m
        );
        let expect_tpose = name.starts_with("cmu_salsa")
            || ["cmu_01_01", "cmu_02_01", "cmu_18_01", "cmu_19_01"]
                .iter()
                .any(|p| name.starts_with(p));
        assert_eq!(r.tpose_dropped, expect_tpose, "{name}: T-pose detection");
        // No quaternion flips between frames after import.
        for f in 1..imp.clip.frame_count() {
            for (a, b) in imp.clip.rotations(f - 1).iter().zip(imp.clip.rotations(f)) {
                assert!(
                    a.dot(*b) >= 0.0,
                    "{name}: quaternion sign flip at frame {f}"
                );
            }
        }
    }
}

#[test]
fn every_shared_bvh_round_trips_within_a_tenth_of_a_millimetre() {
    let files = troupe::shared_bvh_files();
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy();
        let first = bvh::read_file(path, &BvhOptions::default()).unwrap();
        let text = bvh::write(&first.skeleton, &first.clip, &BvhWriteOptions::default()).unwrap();
        let opts = BvhOptions::default()
            .with_scale(Some(1.0))
            .with_tpose(bvh::TPoseMode::Keep);
        let second = bvh::read_str(&text, "round-trip.bvh", &opts).unwrap();
        assert_eq!(
            second.clip.frame_count(),
            first.clip.frame_count(),
            "{name}"
        );
        let mut worst = 0.0f64;
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for f in 0..first.clip.frame_count() {
            first.clip.world_positions(&first.skeleton, f, &mut a);
            second.clip.world_positions(&second.skeleton, f, &mut b);
            for (p, q) in a.iter().zip(&b) {
                worst = worst.max((*p - *q).length());
            }
        }
        println!("{name}: worst joint error after round trip {worst:.2e} m");
        assert!(worst < 1e-4, "{name}: round-trip error {worst} m");
    }
}

#[test]
fn a_converters_ease_in_after_its_t_pose_is_dropped() {
    // Issue 13, defect 8: the Daz-friendly conversions blend out of the T-pose they prepend. In the
    // shared salsa files the arms swing 10° a frame for the first frames after it (0.25° a frame once
    // the dance has begun), and another Daz file's root jumps 0.26 and 0.12 m; both were kept, and a
    // salsa dancer written back by Troupe began with an arms-out pose that the next read took for a
    // T-pose and dropped. Now: the ease-in is dropped with a quirk, the first imported frame moves no
    // more than the dance does, the same file with two root jumps inserted after its T-pose (38 and 12
    // cm off frame 1, in the file's centimetres) imports to the same frames, and what Troupe writes
    // reads back with every frame.
    let files: Vec<_> = troupe::shared_bvh_files()
        .into_iter()
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("cmu_salsa")
        })
        .collect();
    if files.is_empty() {
        return; // shared_bvh_files fails under CI=true when ../shared is missing
    }
    // RMS change of the joints' rotations from frame f to f + 1, degrees.
    let swing = |c: &motion_core::Clip, f: usize| {
        let (a, b) = (c.rotations(f), c.rotations(f + 1));
        (a.iter()
            .zip(b)
            .skip(1)
            .map(|(p, q)| p.angle_between(*q).powi(2))
            .sum::<f64>()
            / (a.len() - 1) as f64)
            .sqrt()
            .to_degrees()
    };
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy();
        let text = std::fs::read_to_string(path).unwrap();
        let clean = bvh::read_str(&text, &name, &BvhOptions::default()).unwrap();
        let quirk = clean
            .report
            .quirks
            .iter()
            .find(|q| q.contains("ease-in"))
            .unwrap_or_else(|| panic!("{name}: {:?}", clean.report.quirks));
        let mut later: Vec<f64> = (10..130).map(|f| swing(&clean.clip, f)).collect();
        later.sort_by(f64::total_cmp);
        let median = later[later.len() / 2];
        println!(
            "{name}: {quirk}; first step {:.2}°, median {median:.2}°",
            swing(&clean.clip, 0)
        );
        assert!(
            swing(&clean.clip, 0) < 6.0 * median,
            "{name}: the first frame still swings {:.2}° (median {median:.2}°)",
            swing(&clean.clip, 0)
        );
        // The file's lines: the frame count, then frame 0 (the T-pose) and frame 1.
        let lines: Vec<&str> = text.lines().collect();
        let frames_at = lines.iter().position(|l| l.starts_with("Frames:")).unwrap();
        let first = frames_at + 2;
        let frame1: Vec<f64> = lines[first + 1]
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect();
        let eased = |dx: f64| {
            let mut row = frame1.clone();
            row[0] += dx;
            row.iter()
                .map(|v| format!("{v}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let n: usize = lines[frames_at]
            .trim_start_matches("Frames:")
            .trim()
            .parse()
            .unwrap();
        let mut out: Vec<String> = lines[..frames_at].iter().map(|s| (*s).to_owned()).collect();
        out.push(format!("Frames: {}", n + 2));
        out.push(lines[frames_at + 1].to_owned());
        out.push(lines[first].to_owned());
        out.push(eased(38.0));
        out.push(eased(12.0));
        out.extend(lines[first + 1..].iter().map(|s| (*s).to_owned()));
        let imp = bvh::read_str(&out.join("\n"), &name, &BvhOptions::default()).unwrap();
        println!("{name} with two root jumps: {:?}", imp.report.quirks);
        assert!(imp.report.tpose_dropped, "{name}: the T-pose is dropped");
        assert_eq!(imp.clip.frame_count(), clean.clip.frame_count(), "{name}");
        for f in [0, 1, imp.clip.frame_count() - 1] {
            assert_eq!(
                imp.clip.translations(f),
                clean.clip.translations(f),
                "{name}: frame {f}"
            );
        }
        // Written back, read again: every frame.
        let written =
            bvh::write(&clean.skeleton, &clean.clip, &BvhWriteOptions::default()).unwrap();
        let back = bvh::read_str(&written, "back.bvh", &BvhOptions::default()).unwrap();
        assert_eq!(
            back.clip.frame_count(),
            clean.clip.frame_count(),
            "{name} written back: {:?}",
            back.report.quirks
        );
    }
}
