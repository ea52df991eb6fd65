//! The root package of the Troupe workspace: integration tests (`tests/`) and criterion benchmarks
//! (`benches/`) live here. It re-exports the libraries and offers helpers to find the shared data.

pub use motion_core;

use std::path::{Path, PathBuf};

/// The workspace root (where `Cargo.toml` and `assets/` are).
#[must_use]
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The shared data directory `../shared` beside the checkout, if it is there
/// (or where the `TROUPE_SHARED` environment variable points).
///
/// # Panics
/// Under `CI=true` when it is missing: CI has it, so a test that needs it must fail there rather than
/// skip itself.
#[must_use]
pub fn shared_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("TROUPE_SHARED")
        .map_or_else(|| workspace_root().join("..").join("shared"), PathBuf::from);
    let found = dir.join("mocap").is_dir();
    assert!(
        found || std::env::var("CI").map_or(true, |v| v != "true"),
        "{}: the shared data is missing, and CI needs it",
        dir.display()
    );
    found.then_some(dir)
}

/// The input set a benchmark measures: `shared` (the captures in `../shared`) when they are there,
/// `assets` (the project's own clips) when not. Criterion IDs end with it (`drag/8x250/shared`), so
/// figures from the two sets never meet under one name; under `CI=true` a missing `../shared` fails
/// ([`shared_dir`]).
#[must_use]
pub fn input_set() -> &'static str {
    if shared_dir().is_some() {
        "shared"
    } else {
        "assets"
    }
}

/// A criterion ID naming its input set: `name/shared` or `name/assets` ([`input_set`]).
#[must_use]
pub fn bench_id(name: &str) -> String {
    format!("{name}/{}", input_set())
}

/// Every BVH file in `../shared/mocap`, sorted by name (empty if the directory is absent).
#[must_use]
pub fn shared_bvh_files() -> Vec<PathBuf> {
    let Some(dir) = shared_dir() else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("mocap"))
        .map(|rd| {
            rd.filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")))
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    files
}

/// The frame at which joint `ja` of clip `a` and joint `jb` of clip `b` (two performers of one take,
/// sharing a clock) are closest: a handshake's frame from the two right hands.
///
/// # Panics
/// If either clip has no frames.
#[must_use]
pub fn closest_frame(
    (sa, ca, ja): (
        &motion_core::body::skeleton::Skeleton,
        &motion_core::Clip,
        usize,
    ),
    (sb, cb, jb): (
        &motion_core::body::skeleton::Skeleton,
        &motion_core::Clip,
        usize,
    ),
) -> usize {
    let (mut wa, mut wb) = (Vec::new(), Vec::new());
    let mut distance = |f: usize| {
        ca.world_positions(sa, f, &mut wa);
        cb.world_positions(sb, f, &mut wb);
        (wa[ja] - wb[jb]).length()
    };
    (0..ca.frame_count().min(cb.frame_count()))
        .map(|f| (f, distance(f)))
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .map(|(f, _)| f)
        .expect("both clips have frames")
}

/// The solver's input for a clip, as a scene builds it ([`PathSpec::from_clip`] from frame 0 at 0 s).
///
/// [`PathSpec::from_clip`]: motion_core::solver::laplacian::PathSpec::from_clip
#[must_use]
pub fn path_spec(
    skeleton: &motion_core::body::skeleton::Skeleton,
    clip: &motion_core::Clip,
) -> (
    motion_core::solver::laplacian::PathSpec,
    motion_core::body::path::RootPath,
) {
    motion_core::solver::laplacian::PathSpec::from_clip(skeleton, clip, 0.0)
}

/// Root paths (at frame time `h`) of the clips the benchmarks build scenes from: every shared captured
/// clip when `../shared` is present, else the project's own `assets/clips`.
#[must_use]
pub fn bench_sources(h: f64) -> Vec<Vec<glam::DVec2>> {
    use motion_core::body::path::{PathOptions, RootPath};
    use motion_core::io::bvh::{self, BvhOptions};
    // Every shared clip, as `troupe bench laplacian --clips ../shared/mocap` reads them.
    let mut files: Vec<(std::path::PathBuf, Option<f64>)> =
        shared_bvh_files().into_iter().map(|p| (p, None)).collect();
    if files.is_empty() {
        let own = workspace_root().join("assets").join("clips");
        let mut v: Vec<_> = std::fs::read_dir(own)
            .map(|rd| {
                rd.filter_map(Result::ok)
                    .map(|e| e.path())
                    .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        files = v.into_iter().map(|p| (p, None)).collect();
    }
    files
        .iter()
        .filter_map(|(path, fps)| {
            let imp = bvh::read_file(path, &BvhOptions::default().with_fps(*fps)).ok()?;
            let clip = imp.clip.resampled(h).ok()?;
            Some(RootPath::extract(&imp.skeleton, &clip, &PathOptions::default()).points)
        })
        .collect()
}

/// Frame time (seconds) the real-capture tests edit at: 30 fps, the scenes' own.
pub const TEST_FRAME_TIME: f64 = 1.0 / 30.0;

/// A BVH file read as a scene reads it (`fps` overriding the header's rate when given: the salsa files
/// say 120 and are 60) and resampled to [`TEST_FRAME_TIME`].
///
/// # Panics
/// If the file does not read or resample: in a test, that is a failure.
#[must_use]
pub fn load_bvh(
    path: &Path,
    fps: Option<f64>,
) -> (motion_core::body::skeleton::Skeleton, motion_core::Clip) {
    use motion_core::io::bvh::{self, BvhOptions};
    let options = BvhOptions::default().with_fps(fps);
    let imp = bvh::read_file(path, &options).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let clip = imp
        .clip
        .resampled(TEST_FRAME_TIME)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (imp.skeleton, clip)
}

/// The CMU `18_01`/`19_01` handshake pair of `../shared/mocap`, loaded by [`load_bvh`].
pub struct HandshakePair {
    /// Subject A's file.
    pub a: PathBuf,
    /// Subject B's file.
    pub b: PathBuf,
    /// A's skeleton.
    pub sa: motion_core::body::skeleton::Skeleton,
    /// A's motion at 30 fps.
    pub ca: motion_core::Clip,
    /// B's skeleton.
    pub sb: motion_core::body::skeleton::Skeleton,
    /// B's motion at 30 fps.
    pub cb: motion_core::Clip,
    /// A's right hand joint.
    pub ha: usize,
    /// B's right hand joint.
    pub hb: usize,
    /// The handshake frame: the right hands closest ([`closest_frame`]).
    pub shake: usize,
}

/// The handshake pair from the shared data folder `dir`.
///
/// # Panics
/// If the files do not load or have no right hands.
#[must_use]
pub fn handshake_pair(dir: &Path) -> HandshakePair {
    let mocap = dir.join("mocap");
    let a = mocap.join("cmu_18_01_walk_shake_hands_subjA.bvh");
    let b = mocap.join("cmu_19_01_walk_shake_hands_subjB.bvh");
    let ((sa, ca), (sb, cb)) = (load_bvh(&a, None), load_bvh(&b, None));
    let hand =
        |s: &motion_core::body::skeleton::Skeleton| s.find("RightHand").expect("a right hand");
    let (ha, hb) = (hand(&sa), hand(&sb));
    let shake = closest_frame((&sa, &ca, ha), (&sb, &cb, hb));
    HandshakePair {
        a,
        b,
        sa,
        ca,
        sb,
        cb,
        ha,
        hb,
        shake,
    }
}
