//! File formats: BVH and glTF/GLB, plus atomic file writing shared by every writer.

pub mod bvh;
pub mod gltf;

pub mod units;

use std::io::Write;
use std::path::Path;

use crate::error::MotionError;

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, flushed, then renamed.
///
/// A crash or an error midway leaves the previous file (or no file) in place, never a partial one. The
/// file gets the permissions any newly created file would (`0666` less the umask: `0644` under the usual
/// umask `022`), not the owner-only mode of a temporary file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), MotionError> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".troupe-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        // open(2) applies the umask to this mode, as it does for any new file.
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder
        .tempfile_in(dir)
        .map_err(|e| MotionError::io(path, e))?;
    tmp.write_all(bytes).map_err(|e| MotionError::io(path, e))?;
    tmp.as_file()
        .sync_all()
        .map_err(|e| MotionError::io(path, e))?;
    tmp.persist(path)
        .map_err(|e| MotionError::io(path, e.error))?;
    Ok(())
}

/// Reads a whole file, naming it in the error.
pub fn read_file(path: &Path) -> Result<Vec<u8>, MotionError> {
    std::fs::read(path).map_err(|e| MotionError::io(path, e))
}

/// Loads one animation of a glTF/GLB file as a skeleton and clip, sampled at `fps` (30 when absent).
///
/// `animation` names the animation; the first one is taken when it is `None`. A file without animations
/// gives its rest pose as a one-frame clip.
pub fn gltf_clip(
    path: &Path,
    animation: Option<&str>,
    fps: Option<f64>,
) -> Result<(crate::skeleton::Skeleton, crate::clip::Clip), MotionError> {
    let options = gltf::GltfOptions {
        fps: fps.unwrap_or(gltf::DEFAULT_FPS),
        ..Default::default()
    };
    let import = gltf::read_file(path, &options)?;
    let file = path.display().to_string();
    let clip = match animation {
        Some(name) => import
            .clips
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, c)| c.clone())
            .ok_or_else(|| MotionError::Format {
                file: file.clone(),
                message: format!(
                    "no animation \"{name}\" (the file has: {})",
                    import
                        .clips
                        .iter()
                        .map(|(n, _)| n.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })?,
        None => import
            .clips
            .first()
            .map_or_else(|| import.rest_pose.clone(), |(_, c)| c.clone()),
    };
    Ok((import.skeleton, clip))
}

/// Loads a clip file by its extension: a BVH with default import settings (units detected, T-pose
/// dropped), or the first animation of a glTF/GLB file.
pub fn load_clip_file(
    path: &Path,
) -> Result<(crate::skeleton::Skeleton, crate::clip::Clip), MotionError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    match ext.as_str() {
        "bvh" => {
            let imp = bvh::read_file(path, &bvh::BvhOptions::default())?;
            Ok((imp.skeleton, imp.clip))
        }
        "glb" | "gltf" => gltf_clip(path, None, None),
        _ => Err(MotionError::Format {
            file: path.display().to_string(),
            message: "unknown clip format (expected .bvh, .glb or .gltf)".into(),
        }),
    }
}
