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

/// Largest file [`read_file`] reads by default: 512 MiB, well above any motion file we have met (the
/// largest shared BVH is 2.6 MB). The environment variable `TROUPE_MAX_INPUT_BYTES` raises (or lowers) it.
pub const MAX_INPUT_BYTES: u64 = 512 << 20;

/// The input size limit in force: `TROUPE_MAX_INPUT_BYTES` when it is set to a number, else
/// [`MAX_INPUT_BYTES`].
#[must_use]
pub fn max_input_bytes() -> u64 {
    std::env::var("TROUPE_MAX_INPUT_BYTES")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(MAX_INPUT_BYTES)
}

/// Reads a whole file, naming it in the error.
///
/// Only a regular file is read (a symbolic link is followed to one): a FIFO, a device or a directory is
/// an error before it is opened, so that nothing blocks on a pipe or reads `/dev/zero` forever, and a
/// file larger than [`max_input_bytes`] is an error naming the limit, even if it grows while being read.
pub fn read_file(path: &Path) -> Result<Vec<u8>, MotionError> {
    use std::io::Read as _;
    let io = |e: std::io::Error| MotionError::io(path, e);
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a directory"
        } else {
            "not a regular file (a pipe, socket or device)"
        };
        return Err(MotionError::Format {
            file: path.display().to_string(),
            message: format!("{what}: only regular files are read"),
        });
    }
    let limit = max_input_bytes();
    let too_large = || MotionError::Format {
        file: path.display().to_string(),
        message: format!(
            "larger than the input limit of {limit} bytes (set TROUPE_MAX_INPUT_BYTES to raise it)"
        ),
    };
    if meta.len() > limit {
        return Err(too_large());
    }
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(too_large());
    }
    Ok(bytes)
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
