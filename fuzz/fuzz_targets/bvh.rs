//! Bytes → BVH import; what imports is written back and must read again.
#![no_main]

use libfuzzer_sys::fuzz_target;
use motion_core::io::bvh::{self, BvhOptions, BvhWriteOptions};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(imp) = bvh::read_str(text, "fuzz.bvh", &BvhOptions::default()) else {
        return;
    };
    let out = bvh::write(&imp.skeleton, &imp.clip, &BvhWriteOptions::default())
        .expect("an imported clip can be written");
    // The writer's output is in metres: read it back at scale 1 (unit detection could pick another
    // unit for a figure of odd size, which is not what this checks).
    let opts = BvhOptions::default().with_scale(Some(1.0)).with_tpose(bvh::TPoseMode::Keep);
    let again = match bvh::read_str(&out, "fuzz-again.bvh", &opts) {
        Ok(again) => again,
        Err(e) => panic!("written BVH does not read back: {e}\n{out}"),
    };
    assert_eq!(again.skeleton.joint_count(), imp.skeleton.joint_count());
    assert_eq!(again.clip.frame_count(), imp.clip.frame_count());
});
