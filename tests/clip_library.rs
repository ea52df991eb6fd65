//! The annotated action clips of `assets/clips` (pick up, put down, carry, relay, high five, push and
//! pushed, jump, duck walk, dodge, shrink back, sit down, carrying a chair): read back from the committed
//! files, their feet plant, no joint flips, speeds are plausible, knees bend forwards, and the annotated
//! moments are what they say (hands on the box's sides, hands meeting a partner's, hips on the seat).

#![allow(clippy::unwrap_used)] // in tests a panic is a failing test, which is what we want
#![allow(clippy::print_stdout)] // the tests print the measurements they assert on

use glam::DVec3;
use motion_core::io::bvh::{self, BvhOptions};
use motion_core::scene::annotation::{ClipAnnotations, from_ground_frame, root_frames};
use motion_core::{Clip, Skeleton};
use troupe_content::procedural::{self, BOX_SIZE, SEAT_HEIGHT, foot_skating};

fn clips_dir() -> std::path::PathBuf {
    troupe::workspace_root().join("assets").join("clips")
}

/// Every action clip as committed, with its committed annotations.
fn committed() -> Vec<(String, Skeleton, Clip, ClipAnnotations)> {
    procedural::action_library()
        .into_iter()
        .map(|(name, _, _)| {
            let imp = bvh::read_file(
                &clips_dir().join(format!("{name}.bvh")),
                &BvhOptions::default(),
            )
            .unwrap();
            let notes =
                ClipAnnotations::load(&clips_dir().join(format!("{name}.events.json"))).unwrap();
            (name, imp.skeleton, imp.clip, notes)
        })
        .collect()
}

#[test]
fn planted_feet_do_not_slide() {
    for (name, skel, clip, _) in committed() {
        for foot in ["LeftFoot", "RightFoot", "LeftToe", "RightToe"] {
            let s = foot_skating(&skel, &clip, skel.find(foot).unwrap());
            let fraction = s.contact_frames as f64 / s.frames as f64;
            println!(
                "{name} {foot}: planted speed mean {:.4} max {:.4} m/s, contacts {:.0}%",
                s.mean_speed,
                s.max_speed,
                100.0 * fraction
            );
            assert!(s.mean_speed < 0.01, "{name} {foot}: {s:?}");
            assert!(fraction > 0.3, "{name} {foot}: contacts {s:?}");
        }
    }
}

#[test]
fn no_joint_flips_and_plausible_speeds() {
    for (name, skel, clip, _) in committed() {
        let n = clip.frame_count();
        let mut worst = (0.0f64, 0usize, 0usize);
        for f in 1..n {
            for (j, (a, b)) in clip
                .rotations(f - 1)
                .iter()
                .zip(clip.rotations(f))
                .enumerate()
            {
                let angle = a.angle_between(*b);
                if angle > worst.0 {
                    worst = (angle, j, f);
                }
            }
        }
        // Largest rotation step of any joint in a frame (30 fps): 0.45 rad is 13.5 rad/s, a quick
        // swing; a flip would be near π.
        println!(
            "{name}: largest joint step {:.3} rad ({} at frame {})",
            worst.0,
            skel.names()[worst.1],
            worst.2
        );
        assert!(
            worst.0 < 0.45,
            "{name}: joint {} flips at frame {}",
            skel.names()[worst.1],
            worst.2
        );
        let frames = root_frames(&skel, &clip);
        let fastest = frames
            .windows(2)
            .map(|w| w[0].0.distance(w[1].0) / clip.frame_time())
            .fold(0.0, f64::max);
        println!("{name}: fastest root speed {fastest:.2} m/s");
        assert!(fastest < 3.5, "{name}: root at {fastest} m/s");
    }
}

#[test]
fn knees_bend_forwards_within_a_human_range() {
    for (name, skel, clip, _) in committed() {
        for side in ["Left", "Right"] {
            let [hip, knee, ankle] =
                ["UpLeg", "Leg", "Foot"].map(|p| skel.find(&format!("{side}{p}")).unwrap());
            let mut w = Vec::new();
            let mut hi = 0.0f64;
            for f in 0..clip.frame_count() {
                clip.world_positions(&skel, f, &mut w);
                let flex = (w[knee] - w[hip])
                    .angle_between(w[ankle] - w[knee])
                    .to_degrees();
                hi = hi.max(flex);
                let q = clip.rotations(f)[knee];
                let q = if q.w < 0.0 { -q } else { q };
                assert!(
                    q.x > 0.0 && q.y.abs() < 1e-5 && q.z.abs() < 1e-5,
                    "{name} {side} frame {f}: {q}"
                );
            }
            println!("{name} {side}: deepest knee flexion {hi:.0}°");
            assert!(hi < 150.0, "{name} {side}: knee flexed {hi}°");
        }
    }
}

fn world_at(skel: &Skeleton, clip: &Clip, f: usize, joint: &str) -> DVec3 {
    let mut w = Vec::new();
    clip.world_positions(skel, f, &mut w);
    w[skel.find(joint).unwrap()]
}

#[test]
fn annotations_say_where_the_hands_are() {
    for (name, skel, clip, notes) in committed() {
        assert_eq!(notes.clip, format!("{name}.bvh"));
        let frames = root_frames(&skel, &clip);
        for e in &notes.events {
            assert!(e.frame < clip.frame_count(), "{name} {}", e.name);
            // Each annotated joint is where the clip puts it, in the root's ground frame.
            for (joint, local) in &e.joints {
                let w = world_at(&skel, &clip, e.frame, joint);
                let p = from_ground_frame(frames[e.frame], DVec3::from_array(*local));
                assert!(
                    p.distance(w) < 1e-3,
                    "{name} {} {joint}: {p} vs {w}",
                    e.name
                );
            }
            if let (Some(prop), Some(size)) = (e.prop, e.prop_size)
                && size == BOX_SIZE
            {
                match (e.joints.get("LeftHand"), e.joints.get("RightHand")) {
                    (Some(l), Some(r)) if name == "push_box" => {
                        // Pushing: both hands on the box's back edge, near its top.
                        for h in [l, r] {
                            let back = prop[2] - 0.5 * size[2];
                            assert!(
                                (h[2] - back).abs() < 0.03,
                                "{name} {}: a hand {:.3} m from the back face",
                                e.name,
                                h[2] - back
                            );
                            assert!((h[1] - size[1]).abs() < 0.04, "{name} {}", e.name);
                        }
                        assert!(prop[1].abs() < 0.01, "{name}: the box is on the ground");
                    }
                    (Some(l), Some(r)) => {
                        // A box between the hands: they grip its sides at the same height.
                        let apart = DVec3::from_array(*l).distance(DVec3::from_array(*r));
                        assert!(
                            (0.38..0.46).contains(&apart),
                            "{name} {}: hands {apart} m apart",
                            e.name
                        );
                        assert!((l[1] - r[1]).abs() < 0.01, "{name} {}", e.name);
                        // Where a put-down leaves it: on the ground, or on a stack one or two
                        // boxes high.
                        let level = match name.as_str() {
                            "pick_up" | "put_down" => Some(0.0),
                            "put_down_on_one" => Some(1.0),
                            "put_down_on_two" => Some(2.0),
                            _ => None,
                        };
                        if let Some(level) = level {
                            assert!(
                                (prop[1] - level * size[1]).abs() < 0.01,
                                "{name}: the box's base is at {} m",
                                prop[1]
                            );
                        }
                    }
                    (Some(h), None) | (None, Some(h)) => {
                        // Carried by two side by side: this one's hand at the top of the side face
                        // on its side, just outside it.
                        let out = (h[0] - prop[0]).abs() - 0.5 * size[0];
                        assert!(
                            (0.0..0.04).contains(&out),
                            "{name} {}: the hand {out:.3} m outside the side face",
                            e.name
                        );
                        assert!(
                            (h[1] - size[1]).abs() < 0.05,
                            "{name} {}: the hand at {:.3} m",
                            e.name,
                            h[1]
                        );
                    }
                    (None, None) => panic!("{name} {}: no hand on the box", e.name),
                }
            }
        }
    }
}

#[test]
fn partners_meet_where_the_annotations_say() {
    let notes = |n: &str| procedural::annotate(n).unwrap();
    // High five: the partner's right hand, placed by the partner offset, meets this one's.
    let slap = notes("high_five").event("slap").unwrap().clone();
    let p = slap.partner.unwrap();
    let mine = DVec3::from_array(slap.joints["RightHand"]);
    let yaw = p.heading_deg.to_radians();
    let theirs =
        DVec3::new(p.offset[1], 0.0, p.offset[0]) + glam::DQuat::from_rotation_y(yaw) * mine;
    println!("high five: hands {:.3} m apart", mine.distance(theirs));
    assert!(mine.distance(theirs) < 0.03);
    // Relay: the receiver facing the giver at the partner offset holds the same box.
    let relay = notes("relay");
    let (give, take) = (
        relay.event("give").unwrap(),
        relay.event("receive").unwrap(),
    );
    let p = give.partner.unwrap();
    let theirs = DVec3::new(p.offset[1], 0.0, p.offset[0])
        + glam::DQuat::from_rotation_y(p.heading_deg.to_radians())
            * DVec3::from_array(take.prop.unwrap());
    let d = DVec3::from_array(give.prop.unwrap()).distance(theirs);
    println!("relay: the two boxes {d:.3} m apart at the hand-over");
    assert!(d < 0.05);
    // Sit down: the hips over the chair's seat, a little above it.
    let sit = notes("sit_down").event("sit").unwrap().clone();
    let hips = DVec3::from_array(sit.joints["Hips"]);
    let chair = DVec3::from_array(sit.prop.unwrap());
    let above = hips.y - SEAT_HEIGHT;
    let off = glam::DVec2::new(hips.x - chair.x, hips.z - chair.z).length();
    println!("sit: hips {above:.3} m above the seat, {off:.3} m from its centre");
    assert!((0.03..0.15).contains(&above) && off < 0.15);
}

#[test]
fn a_jump_leaves_the_ground_and_a_carry_keeps_the_box_steady() {
    let all = committed();
    let (_, skel, clip, notes) = all.iter().find(|c| c.0 == "jump").unwrap();
    let (takeoff, land) = (
        notes.event("takeoff").unwrap().frame,
        notes.event("land").unwrap().frame,
    );
    let mid = takeoff.midpoint(land);
    for foot in ["LeftToe", "RightToe"] {
        let y = world_at(skel, clip, mid, foot).y;
        println!("jump: {foot} {y:.3} m up at mid-flight");
        assert!(y > 0.2, "{foot} only {y} m up");
    }
    // The vault's hands are where the annotation says at the plant, 0.8-0.9 m up (a crouching back),
    // and its feet clear a metre at the top of the flight, over the back.
    let (_, skel, clip, notes) = all.iter().find(|c| c.0 == "vault").unwrap();
    let plant = notes.event("plant").unwrap();
    for (hand, at) in &plant.joints {
        println!("vault: {hand} at {at:?} at the plant");
        assert!((0.7..0.95).contains(&at[1]), "{hand} at {} m", at[1]);
    }
    let (takeoff, land) = (
        notes.event("takeoff").unwrap().frame,
        notes.event("land").unwrap().frame,
    );
    let top = (takeoff..land)
        .map(|f| {
            ["LeftToe", "RightToe"]
                .map(|toe| world_at(skel, clip, f, toe).y)
                .into_iter()
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    println!("vault: both toes up to {top:.3} m");
    assert!(top > 1.0, "the vault's toes rise only {top} m");
    let (_, skel, clip, _) = all.iter().find(|c| c.0 == "carry").unwrap();
    let frames = root_frames(skel, clip);
    let mut spread = 0.0f64;
    let first = motion_core::scene::annotation::to_ground_frame(
        frames[0],
        world_at(skel, clip, 0, "LeftHand"),
    );
    for (f, frame) in frames.iter().enumerate() {
        let local = motion_core::scene::annotation::to_ground_frame(
            *frame,
            world_at(skel, clip, f, "LeftHand"),
        );
        spread = spread.max(local.distance(first));
    }
    println!("carry: the left hand moves {spread:.3} m in the root's frame");
    assert!(spread < 0.08, "{spread}");
}
