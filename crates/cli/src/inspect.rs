//! `troupe inspect` and `troupe convert`: what a motion file holds, and BVH ↔ GLB conversion.

#![allow(clippy::wildcard_imports)]

use crate::*;

/// One clip of a file, as the CLI sees it.
pub(crate) struct LoadedClip {
    name: String,
    skeleton: Skeleton,
    clip: Clip,
}

/// What `inspect` found in a file.
#[derive(Debug, Serialize)]
pub struct Inspection {
    /// The file as given.
    pub file: String,
    /// "bvh" or "gltf".
    pub format: String,
    /// Joint count.
    pub joints: usize,
    /// Joint names (with `--joints`: parents and offsets too).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub joint_list: Vec<JointInfo>,
    /// BVH import report (units, T-pose, quirks), for BVH files.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bvh: Option<bvh::ImportReport>,
    /// Skinned meshes (glTF).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub meshes: Vec<MeshInfo>,
    /// One entry per clip (a BVH has one, a glTF one per animation).
    pub clips: Vec<ClipInfo>,
}

/// A joint of `inspect --joints`.
#[derive(Debug, Serialize)]
pub struct JointInfo {
    /// Name.
    pub name: String,
    /// Parent name.
    pub parent: Option<String>,
    /// Rest offset, metres.
    pub offset: [f64; 3],
}

/// A mesh of `inspect`.
#[derive(Debug, Serialize)]
pub struct MeshInfo {
    /// Vertices.
    pub vertices: usize,
    /// Triangles.
    pub triangles: usize,
}

/// A clip of `inspect`.
#[derive(Debug, Serialize)]
pub struct ClipInfo {
    /// Name ("motion" for a BVH).
    pub name: String,
    /// Frames.
    pub frames: usize,
    /// Frames per second.
    pub fps: f64,
    /// Seconds from first to last frame.
    pub duration_s: f64,
    /// Pelvis path length on the ground, metres.
    pub root_path_length_m: f64,
    /// Ground speed range over frame steps, m/s: minimum, median, maximum.
    pub root_speed_m_s: [f64; 3],
    /// Frames whose tangent is degenerate (standing still).
    pub stationary_frames: usize,
    /// Root height range, metres.
    pub root_height_m: [f64; 2],
}

pub(crate) fn clip_info(name: &str, skeleton: &Skeleton, clip: &Clip) -> ClipInfo {
    let path = RootPath::extract(skeleton, clip, &PathOptions::default());
    let mut speeds = path.speeds();
    speeds.sort_by(f64::total_cmp);
    let speed = if speeds.is_empty() {
        [0.0; 3]
    } else {
        [
            speeds[0],
            speeds[speeds.len() / 2],
            speeds[speeds.len() - 1],
        ]
    };
    let mut world = Vec::new();
    let pelvis = skeleton.pelvis();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for f in 0..clip.frame_count() {
        clip.world_positions(skeleton, f, &mut world);
        lo = lo.min(world[pelvis].y);
        hi = hi.max(world[pelvis].y);
    }
    ClipInfo {
        name: name.to_owned(),
        frames: clip.frame_count(),
        fps: clip.fps(),
        duration_s: clip.duration(),
        root_path_length_m: path.length(),
        root_speed_m_s: speed,
        stationary_frames: path.degenerate.iter().filter(|d| **d).count(),
        root_height_m: [lo, hi],
    }
}

pub(crate) fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default()
}

pub(crate) fn unknown_format(path: &Path) -> MotionError {
    MotionError::Format {
        file: path.display().to_string(),
        message: "unknown file type (expected .bvh, .glb or .gltf)".into(),
    }
}

pub(crate) fn inspect(args: &InspectArgs) -> anyhow::Result<()> {
    let report = inspect_file(&args.file, &args.import, args.joints)?;
    if args.json {
        say!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_inspection(&report);
    }
    Ok(())
}

/// Inspects a file (the work behind `troupe inspect`).
pub fn inspect_file(
    path: &Path,
    import: &ImportArgs,
    joints: bool,
) -> Result<Inspection, MotionError> {
    let (format, bvh_report, meshes, clips) = match extension(path).as_str() {
        "bvh" => {
            let imp = bvh::read_file(path, &import.bvh_options())?;
            let clip = LoadedClip {
                name: "motion".into(),
                skeleton: imp.skeleton,
                clip: imp.clip,
            };
            ("bvh", Some(imp.report), Vec::new(), vec![clip])
        }
        "glb" | "gltf" => {
            let (clips, meshes) = gltf_clips(path, import)?;
            ("gltf", None, meshes, clips)
        }
        _ => return Err(unknown_format(path)),
    };
    let skeleton = clips.first().map(|c| c.skeleton.clone());
    let joint_list = match (&skeleton, joints) {
        (Some(s), true) => (0..s.joint_count())
            .map(|j| JointInfo {
                name: s.names()[j].clone(),
                parent: s.parents()[j].map(|p| s.names()[p].clone()),
                offset: s.offsets()[j].to_array(),
            })
            .collect(),
        _ => Vec::new(),
    };
    Ok(Inspection {
        file: path.display().to_string(),
        format: format.into(),
        joints: skeleton.as_ref().map_or(0, Skeleton::joint_count),
        joint_list,
        bvh: bvh_report,
        meshes,
        clips: clips
            .iter()
            .map(|c| clip_info(&c.name, &c.skeleton, &c.clip))
            .collect(),
    })
}

pub(crate) fn print_inspection(r: &Inspection) {
    say!("{} ({})", r.file, r.format);
    say!("  joints: {}", r.joints);
    for j in &r.joint_list {
        let o = j.offset;
        say!(
            "    {:<28} parent {:<28} offset ({:.4}, {:.4}, {:.4}) m",
            j.name,
            j.parent.as_deref().unwrap_or("-"),
            o[0],
            o[1],
            o[2]
        );
    }
    if let Some(b) = &r.bvh {
        say!(
            "  units: {} ({} m per unit, {}), figure height {:.3} m",
            b.unit,
            b.metres_per_unit,
            if b.unit_detected { "detected" } else { "given" },
            b.figure_height_m
        );
        say!(
            "  file: {} frames at {:.3} fps, {} channels, {} end sites",
            b.file_frames,
            1.0 / b.file_frame_time,
            b.channels,
            b.end_sites
        );
        for q in &b.quirks {
            say!("  quirk: {q}");
        }
    }
    for (i, m) in r.meshes.iter().enumerate() {
        say!(
            "  mesh {i}: {} vertices, {} triangles",
            m.vertices,
            m.triangles
        );
    }
    for c in &r.clips {
        say!(
            "  clip \"{}\": {} frames, {:.3} fps, {:.3} s",
            c.name,
            c.frames,
            c.fps,
            c.duration_s
        );
        say!(
            "    root path {:.3} m, speed {:.3} / {:.3} / {:.3} m/s (min / median / max), {} stationary frames, root height {:.3}–{:.3} m",
            c.root_path_length_m,
            c.root_speed_m_s[0],
            c.root_speed_m_s[1],
            c.root_speed_m_s[2],
            c.stationary_frames,
            c.root_height_m[0],
            c.root_height_m[1]
        );
    }
}

pub(crate) fn gltf_import(
    path: &Path,
    import: &ImportArgs,
) -> Result<gltf::GltfImport, MotionError> {
    if import.scale.is_some() || import.keep_tpose || import.drop_tpose {
        return Err(MotionError::Format {
            file: path.display().to_string(),
            message:
                "--scale, --keep-tpose and --drop-tpose apply to BVH input only (glTF is in metres)"
                    .into(),
        });
    }
    let options = gltf::GltfOptions::default().with_fps(import.fps.unwrap_or(gltf::DEFAULT_FPS));
    gltf::read_file(path, &options)
}

pub(crate) fn gltf_clips(
    path: &Path,
    import: &ImportArgs,
) -> Result<(Vec<LoadedClip>, Vec<MeshInfo>), MotionError> {
    let imp = gltf_import(path, import)?;
    let meshes = imp
        .meshes
        .iter()
        .map(|m| MeshInfo {
            vertices: m.vertex_count(),
            triangles: m.triangle_count(),
        })
        .collect();
    let mut clips: Vec<LoadedClip> = imp
        .clips
        .iter()
        .filter(|(name, _)| import.animation.as_ref().is_none_or(|a| a == name))
        .map(|(name, clip)| LoadedClip {
            name: name.clone(),
            skeleton: imp.skeleton.clone(),
            clip: clip.clone(),
        })
        .collect();
    if let Some(a) = &import.animation
        && clips.is_empty()
    {
        {
            return Err(MotionError::Format {
                file: path.display().to_string(),
                message: format!(
                    "no animation \"{a}\" (the file has: {})",
                    imp.clips
                        .iter()
                        .map(|(n, _)| n.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        }
    }
    if clips.is_empty() {
        clips.push(LoadedClip {
            name: "rest pose".into(),
            skeleton: imp.skeleton.clone(),
            clip: imp.rest_pose.clone(),
        });
    }
    Ok((clips, meshes))
}

pub(crate) fn convert(args: &ConvertArgs) -> anyhow::Result<()> {
    let mut clips = match extension(&args.input).as_str() {
        "bvh" => {
            let imp = bvh::read_file(&args.input, &args.import.bvh_options())?;
            vec![LoadedClip {
                name: "motion".into(),
                skeleton: imp.skeleton,
                clip: imp.clip,
            }]
        }
        "glb" | "gltf" => gltf_clips(&args.input, &args.import)?.0,
        _ => return Err(unknown_format(&args.input).into()),
    };
    if let Some(fps) = args.resample {
        if !(fps.is_finite() && fps > 0.0) {
            anyhow::bail!("--resample {fps} is not a positive frame rate");
        }
        for c in &mut clips {
            c.clip = c.clip.resampled(1.0 / fps)?;
        }
    }
    match extension(&args.output).as_str() {
        "bvh" => {
            let Some(first) = clips.first() else {
                anyhow::bail!("{}: no animation to write", args.input.display())
            };
            if !(args.units_per_metre.is_finite() && args.units_per_metre > 0.0) {
                anyhow::bail!("--units-per-metre must be a positive number");
            }
            let opts = BvhWriteOptions::default()
                .with_units_per_metre(args.units_per_metre)
                .with_crlf(false);
            let text = bvh::write(&first.skeleton, &first.clip, &opts)?;
            write_output(&args.output, text.as_bytes())?;
            say!(
                "wrote {} ({} joints, {} frames at {:.3} fps)",
                args.output.display(),
                first.skeleton.joint_count(),
                first.clip.frame_count(),
                first.clip.fps()
            );
        }
        "glb" => {
            let Some(first) = clips.first() else {
                anyhow::bail!("{}: no animation to write", args.input.display())
            };
            let skeleton = first.skeleton.clone();
            let named: Vec<(String, Clip)> = clips
                .iter()
                .map(|c| (c.name.clone(), c.clip.clone()))
                .collect();
            let mesh = if args.mesh {
                Some(gltf::mannequin_mesh(
                    &skeleton,
                    gltf::DEFAULT_MANNEQUIN_RADIUS,
                ))
            } else {
                None
            };
            // A glTF input keeps its own meshes and rest pose.
            let source = if matches!(extension(&args.input).as_str(), "glb" | "gltf") {
                Some(gltf_import(&args.input, &args.import)?)
            } else {
                None
            };
            let bytes = match &source {
                Some(imp) => {
                    let mut character = gltf::GlbCharacter::from_import(imp);
                    character.clips = &named;
                    gltf::write_scene_glb(&[character])?
                }
                None => gltf::write_glb(&skeleton, &named, mesh.as_ref())?,
            };
            write_output(&args.output, &bytes)?;
            say!(
                "wrote {} ({} joints, {} animation(s), {} bytes)",
                args.output.display(),
                skeleton.joint_count(),
                named.len(),
                bytes.len()
            );
        }
        _ => {
            return Err(MotionError::Format {
                file: args.output.display().to_string(),
                message: "unknown output type (expected .bvh or .glb)".into(),
            }
            .into());
        }
    }
    Ok(())
}
