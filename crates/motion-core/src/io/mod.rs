//! File formats: BVH and glTF/GLB, plus atomic file writing shared by every writer.

pub mod bvh;
pub mod export;
#[cfg(feature = "json")]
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
///
/// An existing `path` that is not a regular file — a symbolic link, a device, a pipe, a directory — is
/// an error, not replaced: writing to a link or `/dev/…` by accident must not swap it for a file. Use
/// [`write_output`] with `through` set to write into such a target on purpose.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), MotionError> {
    if let Ok(meta) = std::fs::symlink_metadata(path)
        && !meta.file_type().is_file()
    {
        let what = if meta.file_type().is_symlink() {
            "a symbolic link"
        } else if meta.is_dir() {
            "a directory"
        } else {
            "a device, pipe or socket"
        };
        return Err(MotionError::Format {
            file: path.display().to_string(),
            message: format!(
                "the output exists and is {what}: it is not replaced (write through it on purpose \
                 with --write-through)"
            ),
        });
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    remove_stale_temporaries(dir);
    let prefix = format!(".troupe-{}-", std::process::id());
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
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
    env_limit("TROUPE_MAX_INPUT_BYTES", MAX_INPUT_BYTES)
}

/// A limit read from the environment variable `name` when it holds a number, else `default`.
pub(crate) fn env_limit<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(default)
}

/// Removes the temporary files a killed run of Troupe left in `dir`: `.troupe-PID-….tmp` whose process
/// no longer runs (checked in `/proc`; elsewhere nothing is removed).
fn remove_stale_temporaries(dir: &Path) {
    let proc_dir = Path::new("/proc");
    if !proc_dir.join("self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let Some(rest) = name
            .strip_prefix(".troupe-")
            .and_then(|r| r.strip_suffix(".tmp"))
        else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        if pid != std::process::id()
            && !proc_dir.join(pid.to_string()).exists()
            && entry.file_type().is_ok_and(|t| t.is_file())
        {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// Writes an output the user named: atomically ([`write_atomic`]), or with `through` by opening the
/// existing path for writing and writing into it, as a shell redirection does — following a symbolic
/// link to its target, writing to a device such as `/dev/stdout`.
pub fn write_output(path: &Path, bytes: &[u8], through: bool) -> Result<(), MotionError> {
    let special = std::fs::symlink_metadata(path).is_ok_and(|m| !m.file_type().is_file());
    if through && special {
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .truncate(true)
            .open(path)
            .map_err(|e| MotionError::io(path, e))?;
        file.write_all(bytes)
            .map_err(|e| MotionError::io(path, e))?;
        return file.flush().map_err(|e| MotionError::io(path, e));
    }
    write_atomic(path, bytes)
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

#[cfg(feature = "json")]
/// Loads one animation of a glTF/GLB file as a skeleton and clip, sampled at `fps` (30 when absent).
///
/// `animation` names the animation; the first one is taken when it is `None`. A file without animations
/// gives its rest pose as a one-frame clip.
pub fn gltf_clip(
    path: &Path,
    animation: Option<&str>,
    fps: Option<f64>,
) -> Result<(crate::body::skeleton::Skeleton, crate::body::clip::Clip), MotionError> {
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

/// Without the `json` feature there is no glTF support at all: loading a `.gltf` or `.glb` is an error
/// naming the file.
#[cfg(not(feature = "json"))]
pub fn gltf_clip(
    path: &Path,
    _animation: Option<&str>,
    _fps: Option<f64>,
) -> Result<(crate::body::skeleton::Skeleton, crate::body::clip::Clip), MotionError> {
    Err(MotionError::Format {
        file: path.display().to_string(),
        message:
            "this build reads no glTF or GLB (motion-core's features `json` and `gltf` are off)"
                .into(),
    })
}

/// Loads a clip file by its extension: a BVH with default import settings (units detected, T-pose
/// dropped), or the first animation of a glTF/GLB file.
pub fn load_clip_file(
    path: &Path,
) -> Result<(crate::body::skeleton::Skeleton, crate::body::clip::Clip), MotionError> {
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

/// Name of the marker file that says a directory holds one run's outputs (and may be replaced whole).
pub const OUTPUT_MARKER: &str = ".troupe-output";

/// A directory of outputs written as a whole: everything goes into a fresh staging directory beside it,
/// which [`OutputDir::commit`] renames into place, so the directory holds one run's complete set or the
/// previous one — never a mix, never a half-written file. Staging directories left by a killed run are
/// removed by the next one.
///
/// An existing directory is replaced only if it looks like a previous output: empty, marked with
/// [`OUTPUT_MARKER`], or holding nothing but the files an edit writes (`*.bvh`, `*.glb`, `*.json`).
/// Anything else (`--out .` in a project folder, say) is an error, so that no user file is removed.
#[derive(Debug)]
pub struct OutputDir {
    target: std::path::PathBuf,
    staging: Option<tempfile::TempDir>,
}

impl OutputDir {
    /// Prepares to write `target`.
    pub fn prepare(target: &Path) -> Result<Self, MotionError> {
        let io = |e: std::io::Error| MotionError::io(target, e);
        let refuse = |message: String| MotionError::Format {
            file: target.display().to_string(),
            message,
        };
        match std::fs::symlink_metadata(target) {
            Ok(meta) if meta.is_dir() => {
                let marked = target.join(OUTPUT_MARKER).is_file();
                let ours = |name: &str| {
                    let lower = name.to_ascii_lowercase();
                    name == OUTPUT_MARKER
                        || [".bvh", ".glb", ".json"].iter().any(|e| lower.ends_with(e))
                };
                if !marked {
                    for entry in std::fs::read_dir(target).map_err(io)? {
                        let entry = entry.map_err(io)?;
                        let name = entry.file_name().to_string_lossy().into_owned();
                        let is_file = entry.file_type().map_err(io)?.is_file();
                        if !(is_file && ours(&name)) {
                            return Err(refuse(format!(
                                "the output directory holds \"{}\", which no edit wrote: choose a new \
                                 directory (it is replaced as a whole)",
                                crate::error::escape_control(&name)
                            )));
                        }
                    }
                }
            }
            Ok(_) => {
                return Err(refuse(
                    "the output exists and is not a directory".to_owned(),
                ));
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(e)),
        }
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => std::path::PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(|e| MotionError::io(&parent, e))?;
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .ok_or_else(|| refuse("the output directory needs a name".to_owned()))?;
        let (staging_prefix, old_prefix) = (
            format!(".troupe-staging-{name}-"),
            format!(".troupe-old-{name}-"),
        );
        // What a killed run left behind.
        if let Ok(entries) = std::fs::read_dir(&parent) {
            for entry in entries.flatten() {
                let n = entry.file_name().to_string_lossy().into_owned();
                if (n.starts_with(&staging_prefix) || n.starts_with(&old_prefix))
                    && entry.file_type().is_ok_and(|t| t.is_dir())
                {
                    let _ = std::fs::remove_dir_all(entry.path());
                }
            }
        }
        let mut builder = tempfile::Builder::new();
        builder.prefix(&staging_prefix);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            // mkdir(2) applies the umask, as for any new directory.
            builder.permissions(std::fs::Permissions::from_mode(0o777));
        }
        let staging = builder
            .tempdir_in(&parent)
            .map_err(|e| MotionError::io(&parent, e))?;
        Ok(Self {
            target: target.to_path_buf(),
            staging: Some(staging),
        })
    }

    /// The staging directory to write into (a sibling of the target, so that relative paths from
    /// either resolve alike).
    #[must_use]
    pub fn staging(&self) -> &Path {
        self.staging
            .as_ref()
            .map_or(&self.target, tempfile::TempDir::path)
    }

    /// The directory the outputs end up in.
    #[must_use]
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Puts the staged outputs in place of the target (and its previous contents).
    pub fn commit(mut self) -> Result<(), MotionError> {
        let Some(staging) = self.staging.take() else {
            return Ok(());
        };
        let io = |e: std::io::Error| MotionError::io(&self.target, e);
        std::fs::write(staging.path().join(OUTPUT_MARKER), b"troupe edit output\n").map_err(io)?;
        let staged = staging.keep();
        if std::fs::symlink_metadata(&self.target).is_ok() {
            let parent = staged.parent().unwrap_or(Path::new("."));
            let name = self
                .target
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let old = tempfile::Builder::new()
                .prefix(&format!(".troupe-old-{name}-"))
                .tempdir_in(parent)
                .map_err(io)?
                .keep();
            // rename(2) onto an empty directory replaces it.
            std::fs::rename(&self.target, &old).map_err(io)?;
            std::fs::rename(&staged, &self.target).map_err(io)?;
            let _ = std::fs::remove_dir_all(&old);
        } else {
            std::fs::rename(&staged, &self.target).map_err(io)?;
        }
        Ok(())
    }
}
