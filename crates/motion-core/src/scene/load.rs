//! Loading a scene: each character's segments read (from files or, through [`Scene::resolve_with`],
//! from memory), resampled to the scene rate, spliced and placed, then every reference checked.

#![allow(clippy::wildcard_imports)]

use super::*;

impl Scene {
    #[cfg(feature = "json")]
    /// Reads a scene file, loads its clips and checks every reference.
    pub fn load(path: &Path) -> Result<LoadedScene, MotionError> {
        let bytes = crate::io::read_file(path)?;
        let file = path.display().to_string();
        let text = std::str::from_utf8(&bytes)
            .map_err(|_| json_err(&file, "(document)", "not UTF-8 text"))?;
        let scene = Self::from_json(text, &file)?;
        let base = path
            .parent()
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
        scene.resolve(&base, &file)
    }

    /// Loads the clips relative to `base_dir` and validates frame and joint references.
    pub fn resolve(self, base_dir: &Path, file: &str) -> Result<LoadedScene, MotionError> {
        self.resolve_with(base_dir, file, &mut load_clip)
    }

    /// [`Scene::resolve`] with the clips of each segment from `load` (given the segment's path joined
    /// to `base_dir`, and the segment) instead of from files: a scene over clips held in memory
    /// ([`crate::ensemble`]). Every check of [`Scene::resolve`] applies.
    pub fn resolve_with(
        self,
        base_dir: &Path,
        file: &str,
        load: &mut ClipLoader<'_>,
    ) -> Result<LoadedScene, MotionError> {
        let frame_time = 1.0 / self.frame_rate;
        let mut characters = Vec::with_capacity(self.characters.len());
        for (i, spec) in self.characters.iter().enumerate() {
            let mut skeleton: Option<Skeleton> = None;
            let mut clip: Option<Clip> = None;
            let mut files = Vec::new();
            let mut joins = Vec::new();
            for (k, seg) in spec.segments.iter().enumerate() {
                let at = format!("characters[{i}].segments[{k}]");
                let path = base_dir.join(&seg.clip);
                let (skel, raw) = load(&path, seg)
                    .map_err(|e| json_err(file, format!("{at}.clip"), e.to_string()))?;
                let resampled = at_scene_rate(raw, frame_time).map_err(|e| {
                    json_err(file, format!("{at}.clip"), format!("\"{}\": {e}", seg.clip))
                })?;
                let n = resampled.frame_count();
                let to = seg.to.unwrap_or(n);
                if seg.from >= n || to > n {
                    return Err(json_err(
                        file,
                        format!("{at}.{}", if seg.from >= n { "from" } else { "to" }),
                        format!(
                            "frame range {}..{to} is outside 0..{n} of \"{}\" for character \"{}\"",
                            seg.from, seg.clip, spec.name
                        ),
                    ));
                }
                match (&skeleton, &mut clip) {
                    (None, _) => {
                        skeleton = Some(skel);
                        clip = Some(resampled.trimmed(seg.from..to)?);
                    }
                    (Some(s), Some(c)) => {
                        if s.names() != skel.names() || s.parents() != skel.parents() {
                            return Err(json_err(
                                file,
                                format!("{at}.clip"),
                                format!(
                                    "\"{}\" has a different skeleton from the character's first segment",
                                    seg.clip
                                ),
                            ));
                        }
                        joins.push(c.frame_count());
                        crate::body::splice::append_segment(s, c, &resampled, seg.from, to)?;
                    }
                    (Some(_), None) => unreachable!("skeleton and clip are set together"),
                }
                files.push(path);
            }
            let (Some(skeleton), Some(mut clip)) = (skeleton, clip) else {
                return Err(json_err(
                    file,
                    format!("characters[{i}].segments"),
                    "no segments",
                ));
            };
            if let Some(p) = &spec.placement {
                place(&skeleton, &mut clip, p);
            }
            characters.push(LoadedCharacter {
                name: spec.name.clone(),
                skeleton,
                clip,
                files,
                joins,
            });
        }
        let loaded = LoadedScene {
            scene: self,
            characters,
            base_dir: base_dir.to_path_buf(),
        };
        check_frames(&loaded, file)?;
        Ok(loaded)
    }
}

/// Loads the clip file of segment `seg` (relative to `base_dir`) with its import settings, resampled to
/// `frame_time`: the whole source clip the segment's `from`/`to` index.
pub fn load_segment_source(
    base_dir: &Path,
    seg: &Segment,
    frame_time: f64,
) -> Result<(Skeleton, Clip), MotionError> {
    let (skel, raw) = load_clip(&base_dir.join(&seg.clip), seg)?;
    Ok((skel, at_scene_rate(raw, frame_time)?))
}

/// `clip` at the scene's frame time: as it is when its own frame time is the scene's (to
/// [`SAME_RATE_TOLERANCE`]: the scene's rate written with few decimals, `Frame Time: .0333333` for
/// 30 fps, keeps its frames rather than losing the last one to a resampling's rounding), else resampled.
pub(super) fn at_scene_rate(clip: Clip, frame_time: f64) -> Result<Clip, MotionError> {
    if (clip.frame_time() - frame_time).abs() <= 1e-9 {
        Ok(clip)
    } else {
        clip.resampled(frame_time)
    }
}

pub(super) fn load_clip(path: &Path, seg: &Segment) -> Result<(Skeleton, Clip), MotionError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    match ext.as_str() {
        "bvh" => {
            let opts = BvhOptions {
                scale: seg.import.scale,
                fps: seg.import.fps,
                tpose: if seg.import.keep_tpose {
                    TPoseMode::Keep
                } else {
                    TPoseMode::Auto
                },
            };
            let imp = bvh::read_file(path, &opts)?;
            Ok((imp.skeleton, imp.clip))
        }
        "glb" | "gltf" => crate::io::gltf_clip(path, seg.animation.as_deref(), seg.import.fps),
        _ => Err(MotionError::Format {
            file: path.display().to_string(),
            message: "unknown clip format (expected .bvh, .glb or .gltf)".into(),
        }),
    }
}

/// Moves the clip on the ground so that frame 0 stands at the placement, facing its heading.
pub(super) fn place(skeleton: &Skeleton, clip: &mut Clip, placement: &Placement) {
    let path = RootPath::extract(
        skeleton,
        &clip.trimmed(0..1).unwrap_or_else(|_| clip.clone()),
        &PathOptions::default(),
    );
    let target = DAffine3::from_rotation_translation(
        DQuat::from_rotation_y(placement.heading_deg.to_radians()),
        DVec3::new(placement.position[0], 0.0, placement.position[1]),
    );
    clip.transform_root(target * crate::body::splice::ground_frame(&path, 0).inverse());
}
