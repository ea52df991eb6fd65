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
        let opts = BvhOptions {
            scale: Some(1.0),
            tpose: bvh::TPoseMode::Keep,
            ..Default::default()
        };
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
