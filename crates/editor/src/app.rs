//! The editor window (eframe): a 3D viewport, the constraint list, per-character timelines. The UI only
//! reads [`EditorState`] and sends [`Command`]s (STYLE.md §9); the viewport is drawn by
//! [`Renderer3d`] into a texture that egui shows (STYLE.md §10: built once, per frame only uploads).
//!
//! Mouse and keys ([`BINDINGS`], listed in the editor by F1 or the Help button and in the README), as a
//! Blender or Maya user expects: middle-drag (or Alt + left-drag, or left-drag on
//! empty ground) orbits, Shift + middle-drag or right-drag pans, the wheel zooms, `F` frames everything;
//! left-drag a path point to pin and move it (the partner characters follow live), R + left-drag to turn
//! the travel direction there (a direction pin), click to select,
//! Shift-click a frame of another character to link it to the selected one (after a Ctrl-click range
//! end on the selected character: a variational link over the range), `.` focuses the selection;
//! on a timeline, click or drag to scrub, Ctrl-drag to move a frame in time (a time handle); with
//! discrete editing on, Shift-drag on a timeline adds a time zone and Shift + right-drag on the ground a
//! region where steps may change;
//! Space plays and pauses, Ctrl+Z / Ctrl+Shift+Z or Ctrl+Y undo and redo (a drag is one step; every
//! press counts, however quick), Ctrl+S saves.
//! Unsaved work is written every minute to a recovery file in the user's cache folder
//! (`~/.cache/troupe/recovery`, never beside the scene); the next session offers to restore it
//! (as Blender does), and saving removes it. Save as goes on with the new file, its clip paths
//! rewritten from its own folder.

use std::path::PathBuf;

use egui::{Color32, Pos2, Rect, Sense, Stroke, Vec2};

/// A dialog: a fixed window in the middle of the screen.
fn dialog(title: &str) -> egui::Window<'_> {
    egui::Window::new(title)
        .collapsible(false)
        .resizable(false)
        .anchor(egui::Align2::CENTER_CENTER, Vec2::ZERO)
}

/// What the "save changes?" dialog was answered with.
#[derive(Clone, Copy)]
enum Close {
    Save,
    Discard,
    Stay,
}

/// Every mouse and key binding of the editor, as the help window (F1) and the README list them:
/// `(what to press, what it does)`.
pub const BINDINGS: &[(&str, &str)] = &[
    (
        "Middle-drag, Alt + left-drag, left-drag on empty ground",
        "orbit the camera",
    ),
    ("Shift + middle-drag, right-drag", "pan"),
    ("Wheel", "zoom"),
    ("F", "frame everything"),
    (".", "focus the selection"),
    (
        "Left-drag a path point",
        "pin it and move it; partners follow live",
    ),
    (
        "R + left-drag a path point",
        "turn the travel direction there (a direction pin)",
    ),
    ("Click a path point", "select that frame"),
    (
        "Shift-click another character's frame",
        "link it to the selection (a range after a Ctrl-click range end)",
    ),
    ("Click or drag on a timeline", "scrub"),
    (
        "Ctrl-drag on a timeline",
        "move a frame in time (a time handle)",
    ),
    (
        "Shift-drag on a timeline",
        "add a time zone for discrete editing",
    ),
    (
        "Shift + right-drag on the ground",
        "add a region for discrete editing",
    ),
    ("Space", "play / pause"),
    ("Ctrl+Z", "undo (a drag is one step)"),
    ("Ctrl+Shift+Z, Ctrl+Y", "redo"),
    ("Ctrl+S", "save"),
    ("F1", "this help"),
];

use crate::render3d::{OrbitCamera, Renderer3d};
use crate::state::{Command, EditorState, Selection};
use crate::view::{SceneView, color_of, ground_under, project};

struct Viewport {
    renderer: Renderer3d,
    texture: Option<egui::TextureId>,
}

/// The editor application.
#[allow(clippy::struct_excessive_bools)] // separate interaction modes and UI toggles
pub struct TroupeApp {
    /// The state (public for tests and embedding).
    pub state: EditorState,
    view: SceneView,
    /// The viewport camera.
    pub camera: OrbitCamera,
    viewport: Option<Viewport>,
    dragging_pin: bool,
    dragging_time: bool,
    turning: bool,
    zone_start: Option<f64>,
    region_start: Option<glam::DVec2>,
    partner_choice: usize,
    right_hand: bool,
    save_as: String,
    open_path: String,
    import_path: String,
    prop_choice: usize,
    /// Annotation being made: event name, kind, and whether the partner / prop take part.
    event_name: String,
    event_kind: usize,
    with_partner: bool,
    with_prop: bool,
    /// Milliseconds the last viewport draw took (CPU side: frame building, uploads).
    pub draw_ms: f64,
    /// Where the viewport was last drawn (points), for tests that drive it.
    pub viewport_rect: Option<Rect>,
    /// Where the timeline tracks were last drawn (points).
    pub timeline_rect: Option<Rect>,
    /// A recovery file left by a session that did not save, offered for restoring.
    pub recovery: Option<PathBuf>,
    /// The input time (seconds, wall clock) of the last frame that advanced playback.
    last_tick: Option<f64>,
    /// The window was asked to close with unsaved changes: the "save changes?" prompt is up.
    pub closing: bool,
    /// The user chose to close without saving (the next close request goes through).
    close_anyway: bool,
    /// The help window (F1) is open.
    pub help: bool,
    last_autosave: f64,
}

/// Seconds of unsaved work between autosaves to the recovery file.
pub const AUTOSAVE_S: f64 = 60.0;

impl std::fmt::Debug for TroupeApp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TroupeApp")
            .field("state", &self.state)
            .finish_non_exhaustive()
    }
}

fn color32(c: [f32; 3], alpha: u8) -> Color32 {
    let f = |x: f32| (x.clamp(0.0, 1.0) * 255.0) as u8;
    Color32::from_rgba_unmultiplied(f(c[0]), f(c[1]), f(c[2]), alpha)
}

impl TroupeApp {
    /// An editor over `state` (full-body refinement moves to a worker thread).
    #[must_use]
    pub fn new(mut state: EditorState) -> Self {
        state.set_background(true);
        let view = SceneView::new(&state);
        let mut camera = OrbitCamera::default();
        let (min, max) = SceneView::bounds(&state);
        camera.frame_box(min, max);
        let save_as = state
            .path
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        Self {
            open_path: save_as.clone(),
            import_path: String::new(),
            prop_choice: 0,
            event_name: "contact".into(),
            event_kind: 0,
            with_partner: false,
            with_prop: false,
            save_as,
            state,
            view,
            camera,
            viewport: None,
            dragging_pin: false,
            dragging_time: false,
            turning: false,
            zone_start: None,
            region_start: None,
            partner_choice: 0,
            right_hand: true,
            draw_ms: 0.0,
            viewport_rect: None,
            timeline_rect: None,
            recovery: None,
            last_autosave: 0.0,
            last_tick: None,
            closing: false,
            close_anyway: false,
            help: false,
        }
    }

    /// An editor over `state` that offers to restore a recovery file left for its scene.
    #[must_use]
    pub fn with_recovery_check(state: EditorState) -> Self {
        let recovery = state.path.as_deref().and_then(EditorState::recovery_for);
        Self {
            recovery,
            ..Self::new(state)
        }
    }

    /// The help window: every binding ([`BINDINGS`]).
    fn help_window(&mut self, ctx: &egui::Context) {
        let mut open = self.help;
        dialog("Keys and mouse").open(&mut open).show(ctx, |ui| {
            egui::Grid::new("bindings")
                .num_columns(2)
                .spacing([16.0, 4.0])
                .striped(true)
                .show(ui, |ui| {
                    for (keys, action) in BINDINGS {
                        ui.strong(*keys);
                        ui.label(*action);
                        ui.end_row();
                    }
                });
        });
        self.help = open && self.help;
    }

    /// Closing with unsaved changes asks first: save (then close), close without saving, or stay.
    fn close_prompt(&mut self, ctx: &egui::Context) {
        if ctx.input(|i| i.viewport().close_requested())
            && self.state.is_modified()
            && !self.close_anyway
        {
            ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
            self.closing = true;
        }
        if !self.closing {
            return;
        }
        let mut choice = None;
        dialog("Save changes?").show(ctx, |ui| {
            ui.label(format!(
                "{} has unsaved changes.",
                self.state
                    .path
                    .as_ref()
                    .map_or_else(|| "The scene".to_owned(), |p| p.display().to_string())
            ));
            ui.horizontal(|ui| {
                for (label, c) in [
                    ("Save and close", Close::Save),
                    ("Close without saving", Close::Discard),
                    ("Cancel", Close::Stay),
                ] {
                    if ui.button(label).clicked() {
                        choice = Some(c);
                    }
                }
            });
        });
        let Some(choice) = choice else { return };
        self.closing = false;
        match choice {
            Close::Save => match self.state.save(None) {
                Ok(_) => ctx.send_viewport_cmd(egui::ViewportCommand::Close),
                // No file to save to, or it failed: stay open and say why.
                Err(e) => self.state.status.message = Some(e.to_string()),
            },
            Close::Discard => {
                self.close_anyway = true;
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            }
            Close::Stay => {}
        }
    }

    fn recovery_prompt(&mut self, ctx: &egui::Context) {
        let Some(rec) = self.recovery.clone() else {
            return;
        };
        let mut choice = None;
        dialog("Unsaved work found").show(ctx, |ui| {
            ui.label(format!(
                "A previous session left unsaved changes in {}.",
                rec.display()
            ));
            ui.horizontal(|ui| {
                if ui.button("Restore").clicked() {
                    choice = Some(true);
                }
                if ui.button("Discard").clicked() {
                    choice = Some(false);
                }
            });
        });
        match choice {
            Some(true) => {
                if let Some(scene) = self.state.path.clone() {
                    match EditorState::restore_recovery(&scene) {
                        Ok(s) => *self = Self::new(s),
                        Err(e) => self.state.status.message = Some(e.to_string()),
                    }
                }
                self.recovery = None;
            }
            Some(false) => {
                let _ = std::fs::remove_file(&rec);
                self.recovery = None;
            }
            None => {}
        }
    }

    fn autosave(&mut self, ctx: &egui::Context) {
        let now = ctx.input(|i| i.time);
        if !self.state.is_modified() {
            self.last_autosave = now;
            return;
        }
        if now - self.last_autosave >= AUTOSAVE_S {
            self.last_autosave = now;
            match self.state.autosave() {
                Ok(Some(p)) => {
                    self.state.status.message = Some(format!("autosaved to {}", p.display()));
                }
                Ok(None) => {}
                Err(e) => self.state.status.message = Some(e.to_string()),
            }
        }
        ctx.request_repaint_after(std::time::Duration::from_secs(5));
    }

    fn send(&mut self, command: Command) {
        // Errors land in the status bar (state.status.message), never a panic.
        let _ = self.state.apply(command);
    }

    fn open(&mut self, path: &std::path::Path) {
        match EditorState::open(path) {
            Ok(s) => *self = Self::new(s),
            Err(e) => self.state.status.message = Some(e.to_string()),
        }
    }

    fn keys(&mut self, ctx: &egui::Context) {
        // Every key press with the modifiers it was pressed with (its own event's, not the state at
        // the end of the frame: at a low frame rate a quick Ctrl+Z is down and up again by then), and
        // every press counted (two quick Ctrl+Z in one frame undo twice).
        let (mut undo, mut redo, mut plays) = (0usize, 0usize, 0usize);
        let (mut save, mut frame_all, mut focus) = (false, false, false);
        let mut help = false;
        ctx.input(|i| {
            for e in &i.events {
                let egui::Event::Key {
                    key,
                    pressed: true,
                    modifiers: m,
                    ..
                } = e
                else {
                    continue;
                };
                match key {
                    egui::Key::Z if m.command && m.shift => redo += 1,
                    egui::Key::Z if m.command => undo += 1,
                    egui::Key::Y if m.command => redo += 1,
                    egui::Key::S if m.command => save = true,
                    egui::Key::Space => plays += 1,
                    egui::Key::F if !m.command => frame_all = true,
                    egui::Key::Period => focus = true,
                    egui::Key::F1 => help = !help,
                    _ => {}
                }
            }
        });
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        if help {
            self.help = !self.help;
        }
        for _ in 0..undo {
            self.send(Command::Undo);
        }
        for _ in 0..redo {
            self.send(Command::Redo);
        }
        if save {
            self.save(None);
        }
        if plays % 2 == 1 {
            let p = !self.state.playing;
            self.send(Command::Play(p));
        }
        if frame_all {
            let (min, max) = SceneView::bounds(&self.state);
            self.camera.frame_box(min, max);
        }
        if focus
            && let Some(s) = self.state.selection
            && let Some(p) = self.state.edited_points(s.character).get(s.frame)
        {
            self.camera.target = glam::Vec3::new(p.x as f32, 0.9, p.y as f32);
            self.camera.distance = self.camera.distance.min(5.0);
        }
    }

    fn save(&mut self, to: Option<&std::path::Path>) {
        match self.state.save(to) {
            Ok(p) => {
                // Saved as another file: the editor goes on with that file.
                self.open_path = p.display().to_string();
                self.save_as = self.open_path.clone();
                self.state.status.message = Some(format!("saved {}", p.display()));
            }
            Err(e) => self.state.status.message = Some(e.to_string()),
        }
    }

    fn top_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let label = ui.label("Scene:");
            ui.add(egui::TextEdit::singleline(&mut self.open_path).desired_width(260.0))
                .labelled_by(label.id);
            if ui.button("Open").clicked() {
                let p = PathBuf::from(self.open_path.trim());
                self.open(&p);
            }
            ui.separator();
            if ui.button("Save").clicked() {
                self.save(None);
            }
            let label = ui.label("as:");
            ui.add(egui::TextEdit::singleline(&mut self.save_as).desired_width(200.0))
                .labelled_by(label.id);
            if ui.button("Save as").clicked() {
                let p = PathBuf::from(self.save_as.trim());
                self.save(Some(&p));
            }
            ui.separator();
            let (can_undo, can_redo) = self.state.can_undo();
            if ui
                .add_enabled(can_undo, egui::Button::new("Undo"))
                .clicked()
            {
                self.send(Command::Undo);
            }
            if ui
                .add_enabled(can_redo, egui::Button::new("Redo"))
                .clicked()
            {
                self.send(Command::Redo);
            }
            if ui
                .button("Help")
                .on_hover_text("Keys and mouse (F1)")
                .clicked()
            {
                self.help = !self.help;
            }
            if ui.button("Frame all").clicked() {
                let (min, max) = SceneView::bounds(&self.state);
                self.camera.frame_box(min, max);
            }
            if ui
                .button("Export")
                .on_hover_text("one BVH per character and scene.glb, beside the scene")
                .clicked()
            {
                let dir = self
                    .state
                    .path
                    .as_ref()
                    .map_or_else(|| PathBuf::from("export"), |p| p.with_extension("export"));
                self.state.status.message = Some(match self.state.export(&dir) {
                    Ok(files) => format!("exported {} files to {}", files.len(), dir.display()),
                    Err(e) => e.to_string(),
                });
            }
            ui.separator();
            ui.checkbox(&mut self.state.discrete, "discrete editing")
                .on_hover_text("insert and remove steps after each drag (Algorithm 1)");
            if self.state.discrete {
                // Locality, stored in the scene's discrete block.
                let d = &mut self.state.scene.scene.discrete;
                ui.checkbox(&mut d.insertion, "insert");
                ui.checkbox(&mut d.deletion, "delete");
                ui.checkbox(&mut d.replacement, "replace");
                if (!d.time_zones.is_empty() || !d.regions.is_empty())
                    && ui
                        .button("anywhere")
                        .on_hover_text("clear the time zones and ground regions")
                        .clicked()
                {
                    d.time_zones.clear();
                    d.regions.clear();
                }
            }
        });
    }

    fn status_bar(&self, ui: &mut egui::Ui) {
        let dt = ui.input(|i| i.stable_dt).max(1e-4);
        ui.horizontal(|ui| {
            let s = &self.state.status;
            ui.label(format!(
                "{:.0} fps · solve {:.2} ms · refine {:.1} ms · draw {:.2} ms · {} characters · t = {:.2} / {:.2} s{}",
                1.0 / dt,
                s.solve_ms,
                s.refine_ms,
                self.draw_ms,
                self.state.scene.characters.len(),
                self.state.playhead,
                self.state.end_time(),
                if self.state.is_modified() { " · modified" } else { "" }
            ));
            if let Some(m) = &s.message {
                ui.colored_label(Color32::from_rgb(240, 170, 90), m);
            }
            if let Some(first) = s.warnings.first() {
                let more = match s.warnings.len() {
                    1 => String::new(),
                    n => format!(" (+{} more)", n - 1),
                };
                ui.colored_label(Color32::from_rgb(230, 200, 80), format!("warning: {first}{more}"))
                    .on_hover_text(s.warnings.join("\n"));
            }
        });
    }

    /// Marking a moment of contact on the selected character's clip, and turning a marked one into
    /// constraints (Section 6's annotations).
    fn annotation_row(
        &mut self,
        ui: &mut egui::Ui,
        sel: crate::state::Selection,
        others: &[(usize, String)],
        props: usize,
    ) {
        use motion_core::annotation::EventKind as K;
        const KINDS: [(K, &str); 9] = [
            (K::Contact, "contact"),
            (K::Grasp, "grasp"),
            (K::Release, "release"),
            (K::Slap, "slap"),
            (K::Push, "push"),
            (K::Hit, "hit"),
            (K::Sit, "sit"),
            (K::Takeoff, "takeoff"),
            (K::Land, "land"),
        ];
        ui.horizontal(|ui| {
            let label = ui.label("event");
            ui.add(egui::TextEdit::singleline(&mut self.event_name).desired_width(80.0))
                .labelled_by(label.id);
            self.event_kind = self.event_kind.min(KINDS.len() - 1);
            egui::ComboBox::from_label("kind")
                .selected_text(KINDS[self.event_kind].1)
                .show_ui(ui, |ui| {
                    for (i, (_, label)) in KINDS.iter().enumerate() {
                        ui.selectable_value(&mut self.event_kind, i, *label);
                    }
                });
            if !others.is_empty() {
                ui.checkbox(&mut self.with_partner, "partner");
            }
            if props > 0 {
                ui.checkbox(&mut self.with_prop, "prop");
            }
        });
        let partner = (self.with_partner && !others.is_empty())
            .then(|| others[self.partner_choice.min(others.len() - 1)].0);
        let prop =
            (self.with_prop && props > 0).then_some(self.prop_choice.min(props.saturating_sub(1)));
        ui.horizontal(|ui| {
            if ui
                .button("Mark contact")
                .on_hover_text("record the hands (and partner or prop) here in the clip's annotation file")
                .clicked()
            {
                self.send(Command::Annotate {
                    character: sel.character,
                    frame: sel.frame,
                    name: self.event_name.clone(),
                    kind: KINDS[self.event_kind].0,
                    joints: Vec::new(),
                    prop,
                    partner,
                });
            }
            if ui
                .button("Use annotation")
                .on_hover_text("turn the named event into constraints with the partner (same event name) or the prop")
                .clicked()
            {
                self.send(Command::UseAnnotation {
                    character: sel.character,
                    event: self.event_name.clone(),
                    partner: partner.map(|o| (o, self.event_name.clone())),
                    prop,
                });
            }
        });
    }

    fn side_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Characters");
        ui.horizontal(|ui| {
            let label = ui.label("clip:");
            ui.add(egui::TextEdit::singleline(&mut self.import_path).desired_width(200.0))
                .labelled_by(label.id);
            if ui
                .button("Import")
                .on_hover_text("add a character playing this BVH or GLB file")
                .clicked()
            {
                let (_, max) = SceneView::bounds(&self.state);
                self.send(Command::Import {
                    path: PathBuf::from(self.import_path.trim()),
                    position: [f64::from(max.x) + 1.5, 0.0],
                });
            }
        });
        let mut pick = None;
        for (k, c) in self.state.scene.characters.iter().enumerate() {
            let selected = self.state.selection.is_some_and(|s| s.character == k);
            let text =
                egui::RichText::new(c.name.clone()).color(color32(color_of(&self.state, k), 255));
            if ui.selectable_label(selected, text).clicked() {
                pick = Some(k);
            }
        }
        if let Some(k) = pick {
            self.send(Command::Select(Some(Selection {
                character: k,
                frame: 0,
            })));
        }
        if ui
            .button("Duplicate all")
            .on_hover_text(
                "copy every character with the constraints among them, placed beside the group",
            )
            .clicked()
        {
            let (min, max) = SceneView::bounds(&self.state);
            let all: Vec<usize> = (0..self.state.scene.characters.len()).collect();
            self.send(Command::Duplicate {
                characters: all,
                offset: [f64::from(max.x - min.x) + 2.0, 0.0],
            });
        }
        if let Some(sel) = self.state.selection {
            let range = self.state.selection_end.map_or_else(
                || format!("frame {}", sel.frame),
                |to| format!("frames {}–{}", sel.frame.min(to), sel.frame.max(to)),
            );
            ui.label(format!(
                "selected: {} {range} (Ctrl-click: range end, Shift-click another character: link)",
                self.state.scene.characters[sel.character].name
            ));
            let others: Vec<(usize, String)> = self
                .state
                .scene
                .characters
                .iter()
                .enumerate()
                .filter(|(k, _)| *k != sel.character)
                .map(|(k, c)| (k, c.name.clone()))
                .collect();
            if !others.is_empty() {
                ui.horizontal(|ui| {
                    self.partner_choice = self.partner_choice.min(others.len() - 1);
                    egui::ComboBox::from_label("partner")
                        .selected_text(others[self.partner_choice].1.clone())
                        .show_ui(ui, |ui| {
                            for (i, (_, name)) in others.iter().enumerate() {
                                ui.selectable_value(&mut self.partner_choice, i, name);
                            }
                        });
                    ui.checkbox(&mut self.right_hand, "right hand");
                    if ui.button("Hand to hand").clicked() {
                        let to = self.state.selection_end.unwrap_or(sel.frame + 10);
                        let cmd = Command::HandToHand {
                            character: sel.character,
                            frames: [sel.frame.min(to), sel.frame.max(to)],
                            other: others[self.partner_choice].0,
                            right: self.right_hand,
                        };
                        self.send(cmd);
                    }
                });
            }
            let props: Vec<String> = self
                .state
                .scene
                .scene
                .props
                .iter()
                .map(|p| p.name.clone())
                .collect();
            if !props.is_empty() {
                ui.horizontal(|ui| {
                    self.prop_choice = self.prop_choice.min(props.len() - 1);
                    egui::ComboBox::from_label("prop")
                        .selected_text(props[self.prop_choice].clone())
                        .show_ui(ui, |ui| {
                            for (i, p) in props.iter().enumerate() {
                                ui.selectable_value(&mut self.prop_choice, i, p);
                            }
                        });
                    if ui.button("Hands on prop").clicked() {
                        let to = self.state.selection_end.unwrap_or(sel.frame);
                        let cmd = Command::HandsOn {
                            character: sel.character,
                            frames: [sel.frame.min(to), sel.frame.max(to)],
                            prop: props[self.prop_choice].clone(),
                        };
                        self.send(cmd);
                    }
                });
            }
            self.annotation_row(ui, sel, &others, props.len());
        }
        ui.separator();
        ui.heading("Constraints");
        let mut commands = Vec::new();
        egui::ScrollArea::vertical().show(ui, |ui| {
            for (i, c) in self.state.scene.scene.constraints.iter().enumerate() {
                ui.horizontal(|ui| {
                    let frames = match c {
                        motion_core::scene::Constraint::PinPosition { frames, .. }
                        | motion_core::scene::Constraint::PinDirection { frames, .. }
                        | motion_core::scene::Constraint::RelativePosition { frames, .. }
                        | motion_core::scene::Constraint::RelativeDirection { frames, .. }
                        | motion_core::scene::Constraint::PropRelative { frames, .. }
                        | motion_core::scene::Constraint::EndEffector { frames, .. } => {
                            let (a, b) = frames.bounds();
                            if a == b {
                                format!("{a}")
                            } else {
                                format!("{a}–{b}")
                            }
                        }
                        motion_core::scene::Constraint::AbsoluteTime { frame, .. }
                        | motion_core::scene::Constraint::Sync { frame, .. } => format!("{frame}"),
                        motion_core::scene::Constraint::Duration { from, to, .. } => {
                            format!("{from}–{to}")
                        }
                    };
                    ui.label(format!("{i}:"));
                    let switchable = !matches!(
                        c,
                        motion_core::scene::Constraint::Duration { .. }
                            | motion_core::scene::Constraint::PropRelative { .. }
                            | motion_core::scene::Constraint::EndEffector { .. }
                    );
                    if switchable {
                        if ui
                            .small_button(c.kind())
                            .on_hover_text("change to the other kind (position ↔ direction, sync ↔ absolute time)")
                            .clicked()
                        {
                            commands.push(Command::ToggleType { index: i });
                        }
                    } else {
                        ui.label(c.kind());
                    }
                    ui.label(format!("{} @{frames}", c.character()));
                    let instant = match c {
                        motion_core::scene::Constraint::PinPosition { frames, .. }
                        | motion_core::scene::Constraint::PinDirection { frames, .. }
                        | motion_core::scene::Constraint::RelativePosition { frames, .. }
                        | motion_core::scene::Constraint::RelativeDirection { frames, .. } => {
                            match frames {
                                motion_core::constraints::Frames::Instant { frame } => Some(*frame),
                                motion_core::constraints::Frames::Range { .. } => None,
                            }
                        }
                        motion_core::scene::Constraint::AbsoluteTime { frame, .. }
                        | motion_core::scene::Constraint::Sync { frame, .. } => Some(*frame),
                        _ => None,
                    };
                    if let Some(mut f) = instant {
                        let label = ui.label("frame");
                        if ui
                            .add(egui::DragValue::new(&mut f).speed(0.3))
                            .labelled_by(label.id)
                            .changed()
                        {
                            commands.push(Command::SetFrame { index: i, frame: f });
                        }
                    }
                    let mut hard = c.strength().hard;
                    if ui.checkbox(&mut hard, "hard").changed() {
                        commands.push(Command::SetHard { index: i, hard });
                    }
                    if !hard {
                        let mut w = c.strength().weight;
                        let label = ui.label("weight");
                        if ui
                            .add(
                                egui::DragValue::new(&mut w)
                                    .range(0.01..=10_000.0)
                                    .speed(0.1),
                            )
                            .labelled_by(label.id)
                            .changed()
                        {
                            commands.push(Command::SetWeight {
                                index: i,
                                weight: w,
                            });
                        }
                    }
                    if ui.small_button("x").on_hover_text("delete").clicked() {
                        commands.push(Command::Delete { index: i });
                    }
                });
            }
        });
        for c in commands {
            self.send(c);
        }
    }

    fn timeline(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let label = if self.state.playing { "Pause" } else { "Play" };
            if ui.button(label).clicked() {
                let p = !self.state.playing;
                self.send(Command::Play(p));
            }
            ui.checkbox(&mut self.state.looping, "loop");
            let label = ui.label("speed");
            ui.add(
                egui::DragValue::new(&mut self.state.speed)
                    .range(0.1..=4.0)
                    .speed(0.02)
                    .prefix("×"),
            )
            .labelled_by(label.id);
        });
        // The tracks scroll: a 78-character scene's do not fit, and the controls above stay put.
        egui::ScrollArea::vertical()
            .auto_shrink([false, true])
            .show(ui, |ui| self.timeline_tracks(ui));
    }

    /// One track per character: its warped span, clip segments, sync links, the playhead.
    fn timeline_tracks(&mut self, ui: &mut egui::Ui) {
        let n = self.state.scene.characters.len();
        let track = 18.0;
        let (rect, response) = ui.allocate_exact_size(
            Vec2::new(ui.available_width(), track * n as f32 + 10.0),
            Sense::click_and_drag(),
        );
        self.timeline_rect = Some(rect);
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 2.0, Color32::from_gray(30));
        let end = self.state.end_time().max(1e-3);
        let x_of = |t: f64| rect.left() + (t / end) as f32 * rect.width();
        for k in 0..n {
            let times = self.state.times(k);
            let (Some(&t0), Some(&t1)) = (times.first(), times.last()) else {
                continue;
            };
            let y = rect.top() + 5.0 + k as f32 * track;
            let c = color_of(&self.state, k);
            painter.rect_filled(
                Rect::from_min_max(Pos2::new(x_of(t0), y), Pos2::new(x_of(t1), y + track - 4.0)),
                3.0,
                color32(c, 90),
            );
            // Clip segments: every splice (a discrete change, or a segment of the file) is marked, and
            // the segments after the first are shaded so inserted and replaced parts stand out.
            let mut start = 0usize;
            for (j, seg) in self.state.scene.scene.characters[k]
                .segments
                .iter()
                .enumerate()
            {
                let len = seg.to.map_or(times.len().saturating_sub(start), |to| {
                    to.saturating_sub(seg.from)
                });
                let end = (start + len).min(times.len());
                if j > 0 && start < times.len() && end > start {
                    let (xa, xb) = (x_of(times[start]), x_of(times[end - 1]));
                    painter.rect_filled(
                        Rect::from_min_max(Pos2::new(xa, y), Pos2::new(xb, y + track - 4.0)),
                        0.0,
                        color32([1.0, 1.0, 1.0], if j % 2 == 1 { 40 } else { 20 }),
                    );
                    painter.line_segment(
                        [Pos2::new(xa, y - 1.0), Pos2::new(xa, y + track - 3.0)],
                        Stroke::new(2.0, Color32::from_rgb(255, 230, 120)),
                    );
                }
                start = end;
            }
            // A tick every ten frames: their spacing shows the time warp.
            for t in times.iter().step_by(10) {
                let x = x_of(*t);
                painter.line_segment(
                    [Pos2::new(x, y + 2.0), Pos2::new(x, y + track - 6.0)],
                    Stroke::new(1.0, color32(c, 255)),
                );
            }
            painter.text(
                Pos2::new(x_of(t0) + 4.0, y + 1.0),
                egui::Align2::LEFT_TOP,
                &self.state.scene.characters[k].name,
                egui::FontId::proportional(11.0),
                Color32::WHITE,
            );
        }
        // Synchronisation links between tracks.
        for c in &self.state.scene.scene.constraints {
            if let motion_core::scene::Constraint::Sync {
                character,
                frame,
                other,
                other_frame,
                ..
            } = c
                && let (Some(a), Some(b)) = (
                    self.state.scene.character_index(character),
                    self.state.scene.character_index(other),
                )
                && let (Some(ta), Some(tb)) = (
                    self.state.times(a).get(*frame),
                    self.state.times(b).get(*other_frame),
                )
            {
                let ya = rect.top() + 5.0 + a as f32 * track + track * 0.5;
                let yb = rect.top() + 5.0 + b as f32 * track + track * 0.5;
                painter.line_segment(
                    [Pos2::new(x_of(*ta), ya), Pos2::new(x_of(*tb), yb)],
                    Stroke::new(1.5, Color32::from_rgb(80, 230, 230)),
                );
            }
        }
        // Time handles (absolute-time constraints).
        for c in &self.state.scene.scene.constraints {
            if let motion_core::scene::Constraint::AbsoluteTime {
                character, time, ..
            } = c
                && let Some(k) = self.state.scene.character_index(character)
            {
                let y = rect.top() + 5.0 + k as f32 * track + (track - 4.0) * 0.5;
                let x = x_of(*time);
                let d = 5.0;
                painter.add(egui::Shape::convex_polygon(
                    vec![
                        Pos2::new(x, y - d),
                        Pos2::new(x + d, y),
                        Pos2::new(x, y + d),
                        Pos2::new(x - d, y),
                    ],
                    Color32::from_rgb(255, 230, 120),
                    Stroke::new(1.0, Color32::BLACK),
                ));
            }
        }
        let x = x_of(self.state.playhead);
        painter.line_segment(
            [Pos2::new(x, rect.top()), Pos2::new(x, rect.bottom())],
            Stroke::new(2.0, Color32::from_rgb(255, 140, 30)),
        );
        // Ctrl-drag on a track moves the time of the frame under the pointer (a time handle);
        // otherwise clicking or dragging scrubs the playhead.
        let time_at = |p: Pos2| f64::from((p.x - rect.left()) / rect.width().max(1.0)) * end;
        let ctrl = ui.input(|i| i.modifiers.command);
        let shift = ui.input(|i| i.modifiers.shift);
        // Discrete-editing time zones: shaded; Shift-drag adds one.
        if self.state.discrete {
            for z in &self.state.scene.scene.discrete.time_zones {
                painter.rect_filled(
                    Rect::from_min_max(
                        Pos2::new(x_of(z[0]), rect.top()),
                        Pos2::new(x_of(z[1]), rect.bottom()),
                    ),
                    0.0,
                    Color32::from_rgba_unmultiplied(220, 80, 220, 40),
                );
            }
        }
        if self.state.discrete && response.drag_started() && shift {
            self.zone_start = ui.input(|i| i.pointer.press_origin()).map(time_at);
        }
        if let Some(t0) = self.zone_start {
            if response.drag_stopped() {
                if let Some(p) = response.interact_pointer_pos() {
                    let t1 = time_at(p);
                    if (t1 - t0).abs() > 1e-3 {
                        self.state
                            .scene
                            .scene
                            .discrete
                            .time_zones
                            .push([t0.min(t1), t0.max(t1)]);
                    }
                }
                self.zone_start = None;
            }
            return;
        }
        if response.drag_started()
            && ctrl
            && let Some(p) = ui.input(|i| i.pointer.press_origin())
        {
            let k = (((p.y - rect.top() - 5.0) / track).floor().max(0.0) as usize)
                .min(n.saturating_sub(1));
            let frame = self.state.frame_at(k, time_at(p)).round() as usize;
            self.send(Command::BeginTimeDrag {
                character: k,
                frame,
            });
            self.dragging_time = self.state.status.message.is_none();
        }
        if self.dragging_time {
            if let Some(p) = response.interact_pointer_pos() {
                self.send(Command::TimeTo { time: time_at(p) });
            }
            if response.drag_stopped() {
                self.send(Command::EndDrag);
                self.dragging_time = false;
            }
        } else if (response.clicked() || response.dragged())
            && let Some(p) = response.interact_pointer_pos()
        {
            self.send(Command::Seek(time_at(p)));
        }
    }

    /// Where path point `frame` of character `k` appears on screen (points), if the viewport was drawn.
    #[must_use]
    pub fn screen_of(&self, k: usize, frame: usize) -> Option<Pos2> {
        let rect = self.viewport_rect?;
        let p = self.state.edited_points(k).get(frame)?;
        let size = [rect.width().max(1.0), rect.height().max(1.0)];
        let vp = self.camera.view_proj(size[0] / size[1]);
        let s = project(&vp, glam::Vec3::new(p.x as f32, 0.02, p.y as f32), size)?;
        Some(Pos2::new(rect.left() + s[0], rect.top() + s[1]))
    }

    /// The nearest edited path point within `radius` pixels of `pos`, as (character, frame).
    fn pick(
        &self,
        view_proj: &glam::Mat4,
        rect: Rect,
        pos: Pos2,
        radius: f32,
    ) -> Option<(usize, usize)> {
        let size = [rect.width(), rect.height()];
        let local = [pos.x - rect.left(), pos.y - rect.top()];
        let mut near: Vec<(f32, usize, usize)> = Vec::new();
        for k in 0..self.state.scene.characters.len() {
            for (f, p) in self.state.edited_points(k).iter().enumerate() {
                let w = glam::Vec3::new(p.x as f32, 0.02, p.y as f32);
                if let Some(s) = project(view_proj, w, size) {
                    let d = (s[0] - local[0]).hypot(s[1] - local[1]);
                    if d < radius {
                        near.push((d, k, f));
                    }
                }
            }
        }
        let closest = near.iter().map(|n| n.0).fold(f32::INFINITY, f32::min);
        // Where a character stands still, dozens of its frames lie under the cursor: of the points
        // within two pixels of the closest, the frame showing now (within a frame of the playhead)
        // wins, then a frame that already carries a constraint (dragging its pin), then the frame
        // nearest the playhead, then the closest point.
        let pinned = |k: usize, f: usize| {
            let name = &self.state.scene.characters[k].name;
            self.state.scene.scene.constraints.iter().any(|c| {
                c.character() == name && !c.clone().remap_frames(name, &|g| (g != f).then_some(g))
            })
        };
        let from_playhead = |k: usize, f: usize| {
            self.state
                .times(k)
                .get(f)
                .map_or(f64::INFINITY, |t| (t - self.state.playhead).abs())
        };
        let frame_time = 1.0 / self.state.scene.scene.frame_rate;
        let now = |k: usize, f: usize| from_playhead(k, f) <= 0.5 * frame_time;
        near.into_iter()
            .filter(|n| n.0 <= closest + 2.0)
            .min_by(|a, b| {
                now(b.1, b.2)
                    .cmp(&now(a.1, a.2))
                    .then(pinned(b.1, b.2).cmp(&pinned(a.1, a.2)))
                    .then(from_playhead(a.1, a.2).total_cmp(&from_playhead(b.1, b.2)))
                    .then(a.0.total_cmp(&b.0))
            })
            .map(|(_, k, f)| (k, f))
    }

    fn viewport(&mut self, ui: &mut egui::Ui, render_state: Option<&egui_wgpu::RenderState>) {
        let rect = ui.available_rect_before_wrap();
        self.viewport_rect = Some(rect);
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let size = [rect.width().max(1.0), rect.height().max(1.0)];
        let view_proj = self.camera.view_proj(size[0] / size[1]);
        // Interaction.
        let (modifiers, scroll) = ui.input(|i| (i.modifiers, i.smooth_scroll_delta.y));
        if response.hovered() && scroll != 0.0 {
            self.camera.zoom(scroll / 50.0);
        }
        let local = |p: Pos2| [p.x - rect.left(), p.y - rect.top()];
        let press = ui.input(|i| i.pointer.press_origin());
        let turning = ui.input(|i| i.key_down(egui::Key::R));
        if response.drag_started_by(egui::PointerButton::Primary)
            && !modifiers.alt
            && let Some(p) = press.or_else(|| response.interact_pointer_pos())
            && let Some((k, f)) = self.pick(&view_proj, rect, p, 10.0)
        {
            // R held: turn the travel direction at that frame instead of moving it.
            self.send(if turning {
                Command::BeginDirectionDrag {
                    character: k,
                    frame: f,
                }
            } else {
                Command::BeginDrag {
                    character: k,
                    frame: f,
                }
            });
            self.dragging_pin = self.state.status.message.is_none();
            self.turning = turning;
        }
        if self.dragging_pin {
            if response.dragged_by(egui::PointerButton::Primary)
                && let Some(p) = response.interact_pointer_pos()
                && let Some(g) = ground_under(&view_proj, local(p), size)
            {
                if self.turning {
                    if let Some(sel) = self.state.selection
                        && let Some(q) = self.state.edited_points(sel.character).get(sel.frame)
                    {
                        let d = g - *q;
                        if d.length() > 0.05 {
                            self.send(Command::DirectionTo {
                                direction: [d.x, d.y],
                            });
                        }
                    }
                } else {
                    self.send(Command::DragTo { target: [g.x, g.y] });
                }
            }
            if response.drag_stopped() {
                self.send(Command::EndDrag);
                self.dragging_pin = false;
            }
        } else if self.state.discrete
            && modifiers.shift
            && (response.dragged_by(egui::PointerButton::Secondary) || self.region_start.is_some())
        {
            // Shift + right-drag: a ground region where discrete changes may happen.
            if self.region_start.is_none() {
                self.region_start = press.and_then(|p| ground_under(&view_proj, local(p), size));
            }
            if response.drag_stopped() {
                if let (Some(a), Some(p)) =
                    (self.region_start.take(), response.interact_pointer_pos())
                    && let Some(b) = ground_under(&view_proj, local(p), size)
                {
                    self.state
                        .scene
                        .scene
                        .discrete
                        .regions
                        .push(motion_core::scene::Region {
                            min: [a.x.min(b.x), a.y.min(b.y)],
                            max: [a.x.max(b.x), a.y.max(b.y)],
                        });
                }
                self.region_start = None;
            }
        } else {
            let d = response.drag_delta();
            let middle = response.dragged_by(egui::PointerButton::Middle);
            if (middle && (modifiers.shift || modifiers.alt))
                || response.dragged_by(egui::PointerButton::Secondary)
            {
                self.camera.pan(d.x, d.y, size[1]);
            } else if middle || response.dragged_by(egui::PointerButton::Primary) {
                self.camera.orbit(d.x, d.y);
            }
        }
        if response.clicked()
            && let Some(p) = response.interact_pointer_pos()
        {
            let s = self
                .pick(&view_proj, rect, p, 10.0)
                .map(|(character, frame)| Selection { character, frame });
            // Shift-click a frame of another character: hold it where it stands relative to the
            // selected one (relative position and synchronisation).
            match (self.state.selection, s) {
                // Ctrl-click on the selected character: the other end of a frame range.
                (Some(a), Some(b)) if modifiers.command && a.character == b.character => {
                    self.state.selection_end = Some(b.frame);
                }
                (Some(a), Some(b)) if modifiers.shift && a.character != b.character => {
                    match self.state.selection_end.take() {
                        // A range: the partner's frames from the clicked one keep their relation.
                        Some(to) => self.send(Command::LinkRange {
                            character: a.character,
                            frames: [a.frame.min(to), a.frame.max(to)],
                            other: b.character,
                            other_frame: b.frame,
                            weight: 5.0,
                        }),
                        None => self.send(Command::Link {
                            character: b.character,
                            frame: b.frame,
                            other: a.character,
                            other_frame: a.frame,
                        }),
                    }
                }
                _ => {
                    self.state.selection_end = None;
                    self.send(Command::Select(s));
                }
            }
        }
        // A character added or removed (import, undo): new meshes.
        if self.view.character_meshes.len() != self.state.scene.characters.len() {
            self.view = SceneView::new(&self.state);
            if let Some(old) = self.viewport.take()
                && let (Some(id), Some(rs)) = (old.texture, render_state)
            {
                rs.renderer.write().free_texture(&id);
            }
        }
        // Drawing.
        let Some(rs) = render_state else {
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "no wgpu device: the 3D view needs the wgpu renderer",
                egui::FontId::proportional(16.0),
                Color32::LIGHT_RED,
            );
            return;
        };
        let start = std::time::Instant::now();
        let ppp = ui.ctx().pixels_per_point();
        let px = [
            (size[0] * ppp).round() as u32,
            (size[1] * ppp).round() as u32,
        ];
        let viewport = self.viewport.get_or_insert_with(|| Viewport {
            renderer: Renderer3d::new(&rs.device, &self.view.meshes),
            texture: None,
        });
        let frame = self
            .view
            .frame(&self.state, &self.camera, size[0] / size[1]);
        let recreated = viewport.renderer.render(&rs.device, &rs.queue, px, &frame);
        if let Some(view) = viewport.renderer.color_view() {
            let mut renderer = rs.renderer.write();
            match viewport.texture {
                Some(id) if recreated => renderer.update_egui_texture_from_wgpu_texture(
                    &rs.device,
                    view,
                    wgpu::FilterMode::Linear,
                    id,
                ),
                Some(_) => {}
                None => {
                    viewport.texture = Some(renderer.register_native_texture(
                        &rs.device,
                        view,
                        wgpu::FilterMode::Linear,
                    ));
                }
            }
        }
        if let Some(id) = viewport.texture {
            ui.painter().image(
                id,
                rect,
                Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)),
                Color32::WHITE,
            );
        }
        self.draw_ms = start.elapsed().as_secs_f64() * 1e3;
    }
}

impl eframe::App for TroupeApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        if self.state.poll() || self.state.refining() {
            ctx.request_repaint();
        }
        self.recovery_prompt(&ctx);
        self.close_prompt(&ctx);
        self.help_window(&ctx);
        self.autosave(&ctx);
        self.keys(&ctx);
        if self.state.playing {
            // Playback runs on the wall clock: a slow frame advances the playhead by the time it
            // took (frames are dropped, not slowed down), up to a second after a stall.
            let now = ctx.input(|i| i.time);
            let dt = self.last_tick.map_or(0.0, |t| (now - t).clamp(0.0, 1.0));
            self.last_tick = Some(now);
            self.state.tick(dt);
            ctx.request_repaint();
        } else {
            self.last_tick = None;
        }
        egui::Panel::top("top").show(ui, |ui| self.top_bar(ui));
        egui::Panel::bottom("status").show(ui, |ui| self.status_bar(ui));
        egui::Panel::bottom("timeline")
            .resizable(true)
            .default_size(140.0)
            .show(ui, |ui| self.timeline(ui));
        egui::Panel::left("constraints")
            .resizable(true)
            .default_size(330.0)
            .show(ui, |ui| self.side_panel(ui));
        let render_state = frame.wgpu_render_state().cloned();
        egui::CentralPanel::no_frame().show(ui, |ui| self.viewport(ui, render_state.as_ref()));
    }
}

/// Opens the editor window on `state` (blocks until it is closed).
pub fn run(state: EditorState) -> Result<(), String> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("Troupe")
            .with_inner_size([1440.0, 900.0]),
        renderer: eframe::Renderer::Wgpu,
        ..eframe::NativeOptions::default()
    };
    eframe::run_native(
        "Troupe",
        options,
        Box::new(move |_cc| Ok(Box::new(TroupeApp::with_recovery_check(state)))),
    )
    .map_err(|e| format!("the editor window failed: {e}"))
}
