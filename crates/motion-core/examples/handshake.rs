//! An embedder's whole loop on real capture: two people who walk up and shake hands (CMU `18_01`/`19_01`,
//! shipped in `assets/mocap`); B held to A at the handshake, in place and in time; A's start dragged
//! 1 m aside in ten steps; poses read back; one BVH per character written.
#![allow(clippy::print_stdout)]
use std::path::Path;

use motion_core::{Ensemble, MotionError};

fn main() -> Result<(), MotionError> {
    let mocap = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/mocap");
    let mut troupe = Ensemble::new(30.0);
    troupe.add_character_file("A", &mocap.join("cmu_18_01_walk_shake_hands_subjA.bvh"))?;
    troupe.add_character_file("B", &mocap.join("cmu_19_01_walk_shake_hands_subjB.bvh"))?;
    let shake = 31; // the frame at which their right hands are closest
    troupe.relate("B", shake, "A", shake)?;
    troupe.sync("B", shake, "A", shake)?;
    let ha = troupe.joint("A", "RightHand")?;
    let hb = troupe.joint("B", "RightHand")?;
    let wrists = |troupe: &mut Ensemble| -> Result<f64, MotionError> {
        let t = troupe.time_of("A", shake)?;
        let (a, b) = (troupe.pose_at("A", t)?, troupe.pose_at("B", t)?);
        Ok(a[ha].translation.distance(b[hb].translation))
    };
    let captured = wrists(&mut troupe)?;
    let was = troupe.pose_at("A", 0.0)?[0].translation;
    let start = troupe.pin("A", 0)?;
    let [x, z] = troupe.target(start)?;
    for step in 1..=10 {
        troupe.drag(start, [x + 0.1 * f64::from(step), z])?;
    }
    let gap = wrists(&mut troupe)?;
    let now = troupe.pose_at("A", 0.0)?[0].translation;
    println!("wrists at the handshake: {captured:.3} m apart as captured, {gap:.3} m after");
    let out = std::env::temp_dir().join(format!("troupe-handshake-{}", std::process::id()));
    std::fs::create_dir_all(&out).map_err(|e| MotionError::io(&out, e))?;
    for file in troupe.write_bvh(&out)? {
        println!("wrote {}", file.display());
    }
    assert!(
        (now - was).length() > 0.95,
        "A's start moved 1 m: {was} -> {now}"
    );
    assert!(
        (gap - captured).abs() < 0.02,
        "the handshake held: {gap:.3} m"
    );
    std::fs::remove_dir_all(&out).map_err(|e| MotionError::io(&out, e))
}

#[test]
fn the_handshake_holds_after_the_drag() {
    main().expect("the example runs");
}
