//! The editor's background work: full-body refinement and discrete editing on worker threads (the
//! latest request wins; results are taken in by [`EditorState::poll`]), the bodies riding their edited
//! roots meanwhile, and props following their carriers.

#![allow(clippy::wildcard_imports)]

use super::*;

impl EditorState {
    /// Full-body refinement of every character along the current result.
    pub(super) fn refine(&mut self) {
        self.follow_attachments();
        if self.background && self.clips.len() == self.scene.characters.len() {
            self.refine_in_background();
            return;
        }
        let start = Instant::now();
        let (clips, _, _) = self.edit.full_clips(&self.scene);
        self.clips = clips;
        self.roots_stale = false;
        self.pending = None;
        self.status.refine_ms = start.elapsed().as_secs_f64() * 1e3;
        self.status.warnings = self.edit.range_warnings(&self.scene, &self.clips);
    }

    /// Prop attachment times follow their carriers' frames through the last change of timing
    /// ([`motion_core::scene::props::follow_carriers`]): a sync or a time handle that retimes a carrier moves
    /// its pick-up and put-down with it, so the box is not left in mid-air while the carrier walks on.
    pub(super) fn follow_attachments(&mut self) {
        let now: Vec<Vec<f64>> = (0..self.scene.characters.len())
            .map(|k| self.times(k).to_vec())
            .collect();
        if let Some(old) = self.attachment_clock.take()
            && old.len() == now.len()
        {
            let names: Vec<String> = self
                .scene
                .scene
                .characters
                .iter()
                .map(|c| c.name.clone())
                .collect();
            let index = |c: &str| names.iter().position(|n| n == c);
            motion_core::scene::props::follow_carriers(
                &mut self.scene.scene.props,
                &index,
                &old,
                &now,
            );
        }
        self.attachment_clock = Some(now);
    }

    /// Full-body refinement on a worker thread (a solver of its own over a copy of the scene): until it
    /// reports, the bodies ride their edited roots. A newer request supersedes an older one.
    pub(super) fn refine_in_background(&mut self) {
        self.generation += 1;
        let generation = self.generation;
        let scene = self.scene.clone();
        let file = self.file();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let start = Instant::now();
            let clips = SceneEdit::new(&scene, Options::default(), &file)
                .map(|edit| edit.full_clips(&scene).0)
                .map_err(|e| e.to_string());
            let _ = tx.send((generation, clips, start.elapsed().as_secs_f64() * 1e3));
        });
        self.pending = Some(rx);
        self.roots_stale = true;
    }

    /// Discrete editing on a worker thread over a copy of the scene, for the current request
    /// ([`EditorState::poll`] takes the result unless something newer came first).
    pub(super) fn discrete_in_background(&mut self) {
        let generation = self.generation;
        let scene = self.scene.clone();
        let file = self.file();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let start = Instant::now();
            let run = || -> Result<Option<DiscreteResult>, String> {
                let outcome = motion_graph::scene_edit::edit_scene(&scene, &file, 20)
                    .map_err(|e| format!("discrete editing skipped: {e}"))?;
                if outcome.changes.is_empty() {
                    return Ok(None);
                }
                let changes = outcome.changes.len();
                let loaded = outcome
                    .scene
                    .resolve(&scene.base_dir, &file)
                    .map_err(|e| e.to_string())?;
                let edit = SceneEdit::new(&loaded, Options::default(), &file).map_err(|e| {
                    format!(
                        "discrete editing: {changes} changes left out, the changed scene does not solve: {e}"
                    )
                })?;
                let clips = edit.full_clips(&loaded).0;
                Ok(Some(DiscreteResult {
                    scene: loaded,
                    edit,
                    clips,
                    changes,
                }))
            };
            let result = run();
            let _ = tx.send((generation, result, start.elapsed().as_secs_f64() * 1e3));
        });
        self.pending_discrete = Some(rx);
    }

    /// Takes the discrete worker's result if it is for the latest request.
    pub(super) fn poll_discrete(&mut self) -> bool {
        let Some(rx) = &self.pending_discrete else {
            return false;
        };
        match rx.try_recv() {
            Ok((generation, result, ms)) => {
                self.pending_discrete = None;
                if generation != self.generation || self.drag.is_some() {
                    return false;
                }
                match result {
                    Ok(Some(r)) => {
                        self.attachment_clock = None;
                        self.revision += 1;
                        self.scene = r.scene;
                        self.edit = r.edit;
                        self.clips = r.clips;
                        self.roots_stale = false;
                        // Its clips are refined already: a refinement of the old segments is stale.
                        self.pending = None;
                        self.generation += 1;
                        self.status.solve_ms = ms;
                        self.status.message =
                            Some(format!("discrete editing: {} changes", r.changes));
                        true
                    }
                    Ok(None) => false,
                    Err(e) => {
                        self.status.message = Some(e);
                        false
                    }
                }
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => false,
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                self.pending_discrete = None;
                false
            }
        }
    }

    /// Takes the workers' results (refined clips, discrete changes) if they are for the latest request;
    /// returns whether the motion changed.
    pub fn poll(&mut self) -> bool {
        let discrete = self.poll_discrete();
        let Some(rx) = &self.pending else {
            return discrete;
        };
        match rx.try_recv() {
            Ok((generation, result, ms)) => {
                self.pending = None;
                if generation != self.generation {
                    return false;
                }
                match result {
                    Ok(clips) if clips.len() == self.scene.characters.len() => {
                        self.clips = clips;
                        self.roots_stale = false;
                        self.status.refine_ms = ms;
                        self.status.warnings = self.edit.range_warnings(&self.scene, &self.clips);
                        true
                    }
                    Ok(_) => false,
                    Err(e) => {
                        self.status.message = Some(e);
                        false
                    }
                }
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => discrete,
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                self.pending = None;
                discrete
            }
        }
    }

    /// Whether a background refinement or discrete edit is still running.
    #[must_use]
    pub fn refining(&self) -> bool {
        self.pending.is_some() || self.pending_discrete.is_some()
    }

    /// Runs full-body refinement on a worker thread from now on (the window does; tests and the command
    /// line refine in place).
    pub fn set_background(&mut self, on: bool) {
        self.background = on;
    }

    /// Rebuilds the solver for the current constraints; on failure restores `previous`.
    pub(super) fn rebuild(&mut self, previous: Vec<scene::Constraint>) -> Result<(), CommandError> {
        let start = Instant::now();
        match SceneEdit::new(&self.scene, Options::default(), &self.file()) {
            Ok(edit) => {
                self.edit = edit;
                self.status.solve_ms = start.elapsed().as_secs_f64() * 1e3;
                self.refine();
                Ok(())
            }
            Err(e) => {
                self.scene.scene.constraints = previous;
                Err(e.into())
            }
        }
    }

    /// Recomposes the roots of the characters whose edited path changed since the last call, while
    /// the shown clips lag the paths (a drag touches one group: the others keep theirs).
    pub(super) fn refresh_stale_roots(&mut self) {
        if !self.roots_stale {
            return;
        }
        let n = self.scene.characters.len();
        self.stale_roots.resize_with(n, StaleRoots::default);
        self.stale_roots.truncate(n);
        let paths = &self.edit.editor.result().paths;
        for (k, entry) in self.stale_roots.iter_mut().enumerate() {
            let (Some(out), Some(root_path)) = (paths.get(k), self.edit.paths.root_paths.get(k))
            else {
                continue;
            };
            if entry.points == out.points
                && entry.flipped == out.flipped
                && entry.rotation == out.rigid_rotation
                && entry.roots.len() == out.points.len()
            {
                continue;
            }
            entry.roots = root_path.recompose_with(&out.points, &out.flipped, &out.rigid_rotation);
            entry.points.clone_from(&out.points);
            entry.flipped.clone_from(&out.flipped);
            entry.rotation.clone_from(&out.rigid_rotation);
        }
    }

    /// Character `k`'s roots on its edited path, from the cache when it is current (its points as the
    /// path's, compared at both ends), else recomposed now.
    pub(super) fn edited_roots(&self, k: usize) -> std::borrow::Cow<'_, [DAffine3]> {
        let out = &self.edit.editor.result().paths[k];
        if let Some(e) = self.stale_roots.get(k)
            && e.roots.len() == out.points.len()
            && e.points.first() == out.points.first()
            && e.points.last() == out.points.last()
        {
            return std::borrow::Cow::Borrowed(&e.roots);
        }
        std::borrow::Cow::Owned(self.edit.paths.root_paths[k].recompose_with(
            &out.points,
            &out.flipped,
            &out.rigid_rotation,
        ))
    }

    /// Discrete editing of the current result (Algorithm 1 until nothing improves, at most 20 changes);
    /// returns how many changes it made.
    pub(super) fn discrete_edit(&mut self) -> Result<usize, CommandError> {
        let start = Instant::now();
        let file = self.file();
        let outcome = match motion_graph::scene_edit::edit_scene(&self.scene, &file, 20) {
            Ok(outcome) => outcome,
            Err(e) => {
                // The motion-graph pieces do not solve where the scene's own clips do (their stationary
                // stretches can differ by a frame): the drag's continuous result stands.
                self.status.message = Some(format!("discrete editing skipped: {e}"));
                return Ok(0);
            }
        };
        if outcome.changes.is_empty() {
            return Ok(0);
        }
        let loaded = outcome
            .scene
            .resolve(&self.scene.base_dir, &file)
            .map_err(CommandError::from)?;
        let edit = match SceneEdit::new(&loaded, Options::default(), &file) {
            Ok(edit) => edit,
            Err(e) => {
                // The changed clips do not solve under the scene's hard constraints (a stationary
                // stretch moved under a relative constraint, say): keep the continuous result, say why.
                self.status.message = Some(format!(
                    "discrete editing: {} changes left out, the changed scene does not solve: {e}",
                    outcome.changes.len()
                ));
                return Ok(0);
            }
        };
        self.attachment_clock = None;
        self.scene = loaded;
        self.edit = edit;
        self.status.solve_ms = start.elapsed().as_secs_f64() * 1e3;
        Ok(outcome.changes.len())
    }
}
