//! Root-path decomposition on every shared BVH: an unchanged path gives the clip back; a rigidly moved
//! path moves the whole body rigidly.

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want

use glam::{DMat2, DVec2, DVec3};
use motion_core::body::path::{PathOptions, RootPath};
use motion_core::io::bvh::{self, BvhOptions};

#[test]
fn unchanged_path_recomposes_every_shared_clip_within_a_micrometre() {
    for file in troupe::shared_bvh_files() {
        let name = file.file_name().unwrap().to_string_lossy().to_string();
        let imp = bvh::read_file(&file, &BvhOptions::default()).unwrap();
        let path = RootPath::extract(&imp.skeleton, &imp.clip, &PathOptions::default());
        let rebuilt = path.apply(&imp.clip, &path.points);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let mut worst = 0.0f64;
        for f in 0..imp.clip.frame_count() {
            imp.clip.world_positions(&imp.skeleton, f, &mut a);
            rebuilt.world_positions(&imp.skeleton, f, &mut b);
            for (p, q) in a.iter().zip(&b) {
                worst = worst.max((*p - *q).length());
            }
        }
        let stationary = path.degenerate.iter().filter(|d| **d).count();
        println!(
            "{name}: length {:.2} m, {stationary} degenerate tangents, recomposition error {worst:.1e} m",
            path.length()
        );
        assert!(worst < 1e-6, "{name}: {worst}");
    }
}

#[test]
fn rotated_path_rotates_the_body() {
    let Some(dir) = troupe::shared_dir() else {
        return;
    };
    let imp = bvh::read_file(
        &dir.join("mocap/cmu_16_11_walk_veer_left.bvh"),
        &BvhOptions::default(),
    )
    .unwrap();
    let path = RootPath::extract(&imp.skeleton, &imp.clip, &PathOptions::default());
    let angle = 1.1f64;
    let rot = DMat2::from_angle(angle);
    let shift = DVec2::new(3.0, -2.0);
    let moved: Vec<DVec2> = path.points.iter().map(|p| rot * *p + shift).collect();
    let out = path.apply(&imp.clip, &moved);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut worst = 0.0f64;
    for f in 0..imp.clip.frame_count() {
        imp.clip.world_positions(&imp.skeleton, f, &mut a);
        out.world_positions(&imp.skeleton, f, &mut b);
        for (p, q) in a.iter().zip(&b) {
            // (x, z) rotated by `angle` in the ground plane, y unchanged.
            let g = rot * DVec2::new(p.x, p.z) + shift;
            let expected = DVec3::new(g.x, p.y, g.y);
            worst = worst.max((expected - *q).length());
        }
    }
    assert!(worst < 1e-6, "rigid motion error {worst}");
}
