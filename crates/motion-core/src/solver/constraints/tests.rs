//! The one constraint type: its schema, checks and renumbering for names and indices alike.

use super::*;

fn scene_pin(weight: f64) -> Constraint<String> {
    Constraint::PinPosition {
        character: "A".into(),
        frames: Frames::Instant { frame: 3 },
        target: DVec2::new(1.0, 2.0),
        strength: Strength::soft(weight),
    }
}

#[test]
fn one_schema_for_scenes_and_problems() {
    let scene: Constraint<String> = serde_json::from_str(
        r#"{"type": "relative_position", "character": "B", "frames": [20, 60], "other": "A", "other_frame": 20, "weight": 2.0}"#,
    )
    .unwrap();
    // The same text with indices is a solver constraint; the first release's `path` reads the same.
    let new: Constraint = serde_json::from_str(
        r#"{"type": "relative_position", "character": 1, "frames": [20, 60], "other": 0, "other_frame": 20, "weight": 2.0}"#,
    )
    .unwrap();
    let old: Constraint = serde_json::from_str(
        r#"{"type": "relative_position", "path": 1, "frames": [20, 60], "other": 0, "other_frame": 20, "weight": 2.0}"#,
    )
    .unwrap();
    assert_eq!(new, old);
    let names = ["A", "B"];
    let resolved = scene
        .map_characters(|n| names.iter().position(|m| m == n).ok_or(n.clone()))
        .unwrap();
    assert_eq!(resolved, new);
    // Writing names the field `character`, and reads back unchanged.
    let text = serde_json::to_string(&new).unwrap();
    assert!(
        text.contains(r#""character":1"#) && !text.contains("path"),
        "{text}"
    );
    assert_eq!(serde_json::from_str::<Constraint>(&text).unwrap(), new);
    // An unknown name is the mapping's error.
    let lonely = ["A"];
    assert_eq!(
        scene.map_characters(|n| lonely.iter().position(|m| m == n).ok_or(n.clone())),
        Err("B".to_owned())
    );
}

#[test]
fn one_check_of_values_and_frames() {
    for w in [0.0, -1.0, f64::NAN, 1e13] {
        let named = scene_pin(w).check_values().unwrap_err();
        let indexed = scene_pin(w)
            .map_characters(|_| Ok::<usize, ()>(0))
            .unwrap()
            .check_values()
            .unwrap_err();
        assert_eq!(named, indexed);
        assert_eq!(named.field, "weight");
    }
    assert!(scene_pin(30.0).check_values().is_ok());
    let sync: Constraint = Constraint::Sync {
        character: 0,
        frame: 5,
        other: 1,
        other_frame: 40,
        offset: 0.0,
        strength: Strength::hard(),
    };
    let count = |k: &usize| [100, 30].get(*k).copied();
    let f = sync
        .check_frames(count, |k| format!("path {k}"))
        .unwrap_err();
    assert_eq!(f.field, "other_frame");
    assert_eq!(f.message, "frame 40 out of range 0..30 for path 1");
}

#[test]
fn one_renumbering_keeps_paired_ranges_whole() {
    let rel = Constraint::RelativePosition {
        character: 0,
        frames: Frames::Range {
            frames: [20, 40],
            sample_every: 10,
        },
        other: 1,
        other_frame: 50,
        offset: None,
        strength: Strength::hard(),
    };
    // Frames 10..=14 removed: both ends move by 5 and the length is kept.
    let cut = |f: usize| match f {
        0..10 => Some(f),
        10..15 => None,
        _ => Some(f - 5),
    };
    let mut c = rel.clone();
    assert!(c.remap_frames(&0, &cut));
    assert_eq!(
        c.frames(),
        Some(&Frames::Range {
            frames: [15, 35],
            sample_every: 10
        })
    );
    // The partner's frames 50..=70 move the same way.
    let mut c = rel.clone();
    assert!(c.remap_frames(&1, &cut));
    let Constraint::RelativePosition { other_frame, .. } = c else {
        unreachable!()
    };
    assert_eq!(other_frame, 45);
    // Frames removed inside the range would unpair it: blocked.
    let inside = |f: usize| {
        if (25..30).contains(&f) {
            None
        } else {
            Some(if f < 25 { f } else { f - 5 })
        }
    };
    assert!(!rel.clone().remap_frames(&0, &inside));
    // A pin's range may shrink.
    let mut pin = Constraint::PinPosition {
        character: 0,
        frames: Frames::Range {
            frames: [20, 40],
            sample_every: 10,
        },
        target: DVec2::ZERO,
        strength: Strength::hard(),
    };
    assert!(pin.remap_frames(&0, &inside));
    assert_eq!(
        pin.frames(),
        Some(&Frames::Range {
            frames: [20, 35],
            sample_every: 10
        })
    );
    // Another character's renumbering leaves it alone.
    let mut other = rel.clone();
    assert!(other.remap_frames(&2, &|_| None));
    assert_eq!(other, rel);
}

#[test]
fn the_solver_refuses_scene_only_kinds() {
    let c: Constraint = serde_json::from_str(
        r#"{"type": "end_effector", "character": 0, "joint": "LeftHand", "frame": 3, "target": {"world": [0, 1, 0]}}"#,
    )
    .unwrap();
    assert!(c.is_scene_only());
    let path = crate::solver::laplacian::PathSpec::new(
        (0..10)
            .map(|i| DVec2::new(0.0, f64::from(i) * 0.04))
            .collect(),
        1.0 / 30.0,
    );
    let e = crate::solver::laplacian::validate(&[path], &[c]).unwrap_err();
    assert!(e.to_string().contains("needs a scene"), "{e}");
}
