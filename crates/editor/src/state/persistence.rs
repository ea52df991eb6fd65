//! Files: the scene text, save and save-as (clip paths rewritten for the new folder), export of the
//! edited motion, and autosave and recovery outside the scene's folder.

#![allow(clippy::wildcard_imports)]

use super::*;

impl EditorState {
    /// The scene as text: the file as opened when nothing changed, otherwise the scene serialised.
    pub fn scene_text(&self) -> Result<String, MotionError> {
        if !self.is_modified()
            && let Some(t) = &self.original_text
        {
            return Ok(t.clone());
        }
        let mut text = serde_json::to_string_pretty(&self.scene.scene)
            .map_err(|e| MotionError::invalid(format!("the scene cannot be written: {e}")))?;
        text.push('\n');
        Ok(text)
    }

    /// Exports the edited scene to `dir`: one BVH per character and `scene.glb` (each character's own
    /// glTF meshes, or a mannequin; props as animated nodes), all characters on the output clock,
    /// refined; everything computed before anything is written.
    pub fn export(&self, dir: &Path) -> Result<Vec<PathBuf>, MotionError> {
        let (clips, report) = self.edit.outputs(&self.scene)?;
        let glb = motion_core::io::export::scene_glb(&self.scene, &clips, &report.clock, true)?;
        std::fs::create_dir_all(dir).map_err(|e| MotionError::io(dir, e))?;
        let mut written = motion_core::io::export::write_bvhs(&self.scene, &clips, dir)?;
        let path = dir.join("scene.glb");
        motion_core::io::write_atomic(&path, &glb)?;
        written.push(path);
        Ok(written)
    }

    /// Where unsaved work is kept between saves: `NAME-HASH.recovery.json` in the user's cache folder
    /// ([`recovery_dir`]), `HASH` naming the scene file's absolute path — never beside the scene, so that
    /// a scene in a checkout or a read-only folder gets no stray files.
    #[must_use]
    pub fn recovery_path(scene: &Path) -> PathBuf {
        let abs = std::fs::canonicalize(scene).unwrap_or_else(|_| {
            std::env::current_dir().map_or_else(|_| scene.to_path_buf(), |d| d.join(scene))
        });
        // FNV-1a over the path's bytes: the same file, the same name, on every run.
        let hash = abs
            .to_string_lossy()
            .bytes()
            .fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
                (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
            });
        let stem = scene
            .file_stem()
            .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
        recovery_dir().join(format!("{stem}-{hash:016x}.recovery.json"))
    }

    /// A recovery file for `scene` newer than the scene itself (left by a session that did not save).
    #[must_use]
    pub fn recovery_for(scene: &Path) -> Option<PathBuf> {
        let rec = Self::recovery_path(scene);
        let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
        match (modified(&rec), modified(scene)) {
            (Some(r), Some(s)) if r >= s => Some(rec),
            (Some(_), None) => Some(rec),
            _ => None,
        }
    }

    /// Writes unsaved work to the recovery file (atomically); nothing when nothing changed.
    pub fn autosave(&self) -> Result<Option<PathBuf>, MotionError> {
        let Some(path) = &self.path else {
            return Ok(None);
        };
        if !self.is_modified() {
            return Ok(None);
        }
        let rec = Self::recovery_path(path);
        if let Some(dir) = rec.parent() {
            std::fs::create_dir_all(dir).map_err(|e| MotionError::io(dir, e))?;
        }
        motion_core::io::write_atomic(&rec, self.scene_text()?.as_bytes())?;
        Ok(Some(rec))
    }

    /// Opens the recovery file of `scene` in place of the scene (saving goes to `scene`).
    pub fn restore_recovery(scene: &Path) -> Result<Self, MotionError> {
        let rec = Self::recovery_path(scene);
        // The recovered text names its clips as the scene file does: relative to the scene's folder.
        let text = std::fs::read_to_string(&rec).map_err(|e| MotionError::io(&rec, e))?;
        let base = scene.parent().unwrap_or_else(|| Path::new("."));
        let loaded = Scene::from_json(&text, &rec.display().to_string())?
            .resolve(base, &rec.display().to_string())?;
        let mut state = Self::new(loaded, Some(rec.clone()), Some(text))?;
        let original = std::fs::read_to_string(scene).ok();
        state.path = Some(scene.to_path_buf());
        // Compared with the scene on disk, the recovered work counts as modified.
        if let Some(text) = original
            && let Ok(s) = Scene::from_json(&text, &scene.display().to_string())
        {
            state.original = Snapshot {
                constraints: s.constraints,
                characters: s.characters,
                props: s.props,
            };
            state.original_text = Some(text);
        }
        Ok(state)
    }

    /// Saves the scene (atomically) to `path`, or to the file it came from. Saved to another file
    /// ("save as"), its clip paths are rewritten relative to the new file's folder, and the editor goes
    /// on with the new file: its name, its folder, nothing unsaved (the old file's recovery file is
    /// removed).
    pub fn save(&mut self, path: Option<&Path>) -> Result<PathBuf, MotionError> {
        let target = path
            .map(Path::to_path_buf)
            .or_else(|| self.path.clone())
            .ok_or_else(|| MotionError::invalid("the scene has no file yet: use save as"))?;
        let save_as = path.is_some_and(|p| Some(p) != self.path.as_deref());
        if save_as {
            let to_dir = match target.parent() {
                Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                _ => PathBuf::from("."),
            };
            let rebased = self.scene.scene.rebased(&self.scene.base_dir, &to_dir);
            let mut text = serde_json::to_string_pretty(&rebased)
                .map_err(|e| MotionError::invalid(format!("the scene cannot be written: {e}")))?;
            text.push('\n');
            motion_core::io::write_atomic(&target, text.as_bytes())?;
            if let Some(own) = &self.path {
                let _ = std::fs::remove_file(Self::recovery_path(own));
            }
            self.scene.scene = rebased;
            self.scene.base_dir = to_dir;
            self.path = Some(target.clone());
            self.original_text = Some(text);
            self.original = self.snapshot();
            self.original_discrete = self.scene.scene.discrete.clone();
            return Ok(target);
        }
        let text = self.scene_text()?;
        // A scene opened through a symbolic link is saved to the file the link names (the link stays).
        let file = if std::fs::symlink_metadata(&target).is_ok_and(|m| m.file_type().is_symlink()) {
            std::fs::canonicalize(&target).map_err(|e| MotionError::io(&target, e))?
        } else {
            target.clone()
        };
        motion_core::io::write_atomic(&file, text.as_bytes())?;
        if let Some(own) = &self.path {
            // Saved: the recovery file is no longer needed.
            let _ = std::fs::remove_file(Self::recovery_path(own));
        }
        if path.is_none() || Some(target.as_path()) == self.path.as_deref() {
            self.original_text = Some(text);
            self.original = self.snapshot();
            self.original_discrete = self.scene.scene.discrete.clone();
        }
        Ok(target)
    }
}
