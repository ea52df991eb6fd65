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
//!
//! About 2 300 lines: the window's panels (top bar, outliner, timeline, viewport with its gizmos and
//! picking, Problems, help) share one `TroupeApp` and its per-frame input handling; the state they
//! change is in [`crate::state`], split by concern.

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
    ("Wheel", "zoom towards the pointer"),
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
    ("Left / Right (Shift: ten)", "step a frame back / forward"),
    ("Home / End", "to the start / end of the play range"),
    ("Click a body", "select the character: the gizmo appears"),
    (
        "Drag the gizmo's centre / ring",
        "move / turn the selected characters (a group from the outliner)",
    ),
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
    /// The character under the pointer in the viewport.
    pub hovered: Option<usize>,
    /// Characters selected as a whole (a click on a body, a group or character in the outliner):
    /// the move gizmo moves them.
    pub picked: Vec<usize>,
    /// Constraints the problems panel or the outliner points at (drawn red in the viewport).
    pub highlighted: Vec<usize>,
    /// Onion skin: the picked characters drawn faint every `ghost_step` seconds around the playhead.
    ghosts: bool,
    ghost_step: f64,
    gizmo_drag: Option<GizmoDrag>,
    /// The outliner's filter text.
    pub filter: String,
    /// The timeline shows its tracks (collapsed: the transport row only).
    timeline_open: bool,
    /// Orbiting turns about the picked characters.
    orbit_selection: bool,
    /// The selection changed in the viewport: the outliner opens and scrolls to it once.
    reveal: bool,
    /// The constraints' descriptions for the outliner, and the state revision they were made at.
    descriptions: (u64, Vec<String>),
    /// The outliner's groups and each character's constraints, and the revision they were made at.
    #[allow(clippy::type_complexity)]
    outline: (u64, Vec<Vec<usize>>, Vec<Vec<usize>>),
    /// The last error that named constraints, and those constraints (the problems panel).
    pub fault: Option<(String, Vec<usize>)>,
}

/// A drag of the move gizmo: from which ground point, about which centre, moving or turning.
#[derive(Clone, Debug)]
struct GizmoDrag {
    turning: bool,
    centre: glam::DVec2,
    start: glam::DVec2,
    now: glam::DVec2,
    characters: Vec<usize>,
}

impl GizmoDrag {
    /// The move so far: offset and turn (degrees, as placements turn).
    fn motion(&self) -> ([f64; 2], f64) {
        if self.turning {
            let (a, b) = (self.start - self.centre, self.now - self.centre);
            // Headings turn +Z towards +X: the angle from a to b that way.
            let turn = (a.x * b.y - a.y * b.x).atan2(a.dot(b));
            ([0.0, 0.0], -turn.to_degrees())
        } else {
            let d = self.now - self.start;
            ([d.x, d.y], 0.0)
        }
    }
}

/// The characters tied together by constraints (relative, sync, a hand on another's joint) or by a
/// prop they carry in turn: the groups the outliner lists, in order of their first character.
#[must_use]
pub fn groups(state: &EditorState) -> Vec<Vec<usize>> {
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let n = state.scene.characters.len();
    let mut parent: Vec<usize> = (0..n).collect();
    let mut join = |a: Option<usize>, b: Option<usize>| {
        if let (Some(a), Some(b)) = (a, b) {
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            parent[ra.max(rb)] = ra.min(rb);
        }
    };
    let names: std::collections::HashMap<&str, usize> = state
        .scene
        .characters
        .iter()
        .enumerate()
        .map(|(k, c)| (c.name.as_str(), k))
        .collect();
    let index = |name: &str| names.get(name).copied();
    for c in &state.scene.scene.constraints {
        for (name, _) in crate::view::constraint_frames(c) {
            join(index(c.character()), index(name));
        }
        if let motion_core::scene::Constraint::EndEffector {
            target: motion_core::scene::EffectorTarget::Joint { character, .. },
            ..
        } = c
        {
            join(index(c.character()), index(character));
        }
    }
    for p in &state.scene.scene.props {
        let carriers: Vec<Option<usize>> = p
            .attachments
            .iter()
            .flat_map(|a| a.characters.iter().map(|c| index(c)))
            .collect();
        for w in carriers.windows(2) {
            join(w[0], w[1]);
        }
    }
    let mut out: Vec<Vec<usize>> = Vec::new();
    let mut slot = vec![usize::MAX; n];
    for k in 0..n {
        let r = root(&mut parent, k);
        if slot[r] == usize::MAX {
            slot[r] = out.len();
            out.push(Vec::new());
        }
        out[slot[r]].push(k);
    }
    out
}

/// `text` with the arrows the editor's font lacks written in ASCII.
fn plain(text: &str) -> String {
    text.replace('\u{2194}', "<->").replace('\u{2192}', "->")
}

/// The scene constraints an error message names (`constraints[3]`), in order, without repeats.
#[must_use]
pub fn constraints_named(message: &str) -> Vec<usize> {
    let mut out = Vec::new();
    let mut rest = message;
    while let Some(i) = rest.find("constraints[") {
        rest = &rest[i + "constraints[".len()..];
        let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
        if rest[digits.len()..].starts_with(']')
            && let Ok(k) = digits.parse::<usize>()
            && !out.contains(&k)
        {
            out.push(k);
        }
    }
    out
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
            hovered: None,
            picked: Vec::new(),
            highlighted: Vec::new(),
            ghosts: false,
            ghost_step: 0.5,
            gizmo_drag: None,
            filter: String::new(),
            timeline_open: true,
            orbit_selection: false,
            reveal: false,
            fault: None,
            descriptions: (u64::MAX, Vec::new()),
            outline: (u64::MAX, Vec::new(), Vec::new()),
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
                if ui
                    .button("Restore")
                    .on_hover_text("open the recovered work")
                    .clicked()
                {
                    choice = Some(true);
                }
                if ui
                    .button("Discard")
                    .on_hover_text("delete the recovery file and go on with the scene as saved")
                    .clicked()
                {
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

    /// The problems panel: the constraints the last error names, by description, each pointing at
    /// itself in the viewport (red) and the outliner, and the warnings of the last refinement.
    fn problems(&mut self, ctx: &egui::Context) {
        if let Some(m) = &self.state.status.message {
            let named = constraints_named(m);
            if !named.is_empty() && self.fault.as_ref().is_none_or(|f| f.0 != *m) {
                // A new error: point at everything it names (it stays until dismissed or replaced).
                self.highlighted.clone_from(&named);
                self.fault = Some((m.clone(), named));
            }
        }
        let warnings = self.state.status.warnings.clone();
        let Some((message, faults)) = self
            .fault
            .clone()
            .or_else(|| (!warnings.is_empty()).then(|| (String::new(), Vec::new())))
        else {
            return;
        };
        let mut show = None;
        let mut dismiss = false;
        egui::Window::new("Problems")
            .anchor(egui::Align2::RIGHT_TOP, Vec2::new(-8.0, 40.0))
            .resizable(false)
            .max_width(380.0)
            .show(ctx, |ui| {
                if !faults.is_empty() {
                    ui.horizontal(|ui| {
                        ui.label(egui::RichText::new("The last change failed:").strong());
                        if ui
                            .small_button("dismiss")
                            .on_hover_text("hide this list")
                            .clicked()
                        {
                            dismiss = true;
                        }
                    });
                    ui.add(egui::Label::new(plain(&message)).wrap());
                    for &i in &faults {
                        let Some(c) = self.state.scene.scene.constraints.get(i) else {
                            continue;
                        };
                        let text = format!(
                            "constraints[{i}]: {}",
                            plain(&motion_core::solver::solve_format::describe_constraint(c))
                        );
                        if ui
                            .link(text)
                            .on_hover_text("show it in the viewport and select its frame")
                            .clicked()
                        {
                            show = Some(i);
                        }
                    }
                }
                if !warnings.is_empty() {
                    ui.label(egui::RichText::new("Beyond the source's range:").strong());
                    for w in &warnings {
                        ui.label(w);
                    }
                }
            });
        if dismiss {
            self.fault = None;
            self.highlighted.clear();
        }
        if let Some(i) = show {
            self.highlighted = vec![i];
            self.filter.clear();
            if let Some(c) = self.state.scene.scene.constraints.get(i)
                && let Some((name, frame)) = crate::view::constraint_frames(c).first().copied()
                && let Some(k) = self.state.scene.character_index(name)
            {
                self.reveal = true;
                self.send(Command::Select(Some(Selection {
                    character: k,
                    frame,
                })));
            }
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
        let mut step = 0i64;
        let (mut home, mut end) = (false, false);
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
                    egui::Key::ArrowLeft => step -= if m.shift { 10 } else { 1 },
                    egui::Key::ArrowRight => step += if m.shift { 10 } else { 1 },
                    egui::Key::Home => home = true,
                    egui::Key::End => end = true,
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
        if step != 0 {
            self.step_frames(step as f64);
        }
        if home {
            let t = self.state.play_span()[0];
            self.send(Command::Seek(t));
        }
        if end {
            let t = self.state.play_span()[1];
            self.send(Command::Seek(t));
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
            if ui
                .button("Open")
                .on_hover_text("open the scene file named on the left")
                .clicked()
            {
                let p = PathBuf::from(self.open_path.trim());
                self.open(&p);
            }
            ui.separator();
            if ui
                .button("Save")
                .on_hover_text("write the scene to its file (Ctrl+S)")
                .clicked()
            {
                self.save(None);
            }
            let label = ui.label("as:");
            ui.add(egui::TextEdit::singleline(&mut self.save_as).desired_width(200.0))
                .labelled_by(label.id);
            if ui
                .button("Save as")
                .on_hover_text(
                    "write the scene to the file named on the left and go on with that file",
                )
                .clicked()
            {
                let p = PathBuf::from(self.save_as.trim());
                self.save(Some(&p));
            }
            ui.separator();
            let (can_undo, can_redo) = self.state.can_undo();
            if ui
                .add_enabled(can_undo, egui::Button::new("Undo"))
                .on_hover_text("undo the last change (Ctrl+Z; a drag is one step)")
                .clicked()
            {
                self.send(Command::Undo);
            }
            if ui
                .add_enabled(can_redo, egui::Button::new("Redo"))
                .on_hover_text("redo (Ctrl+Shift+Z or Ctrl+Y)")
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
            ui.checkbox(&mut self.orbit_selection, "orbit selection")
                .on_hover_text("orbiting turns about the selected characters");
            if ui
                .button("Frame all")
                .on_hover_text("fit every path in the view (F)")
                .clicked()
            {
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
                ui.checkbox(&mut d.insertion, "insert")
                    .on_hover_text("steps may be inserted (copies of the clip's own cycles)");
                ui.checkbox(&mut d.deletion, "delete")
                    .on_hover_text("steps may be removed");
                ui.checkbox(&mut d.replacement, "replace")
                    .on_hover_text("a stretch may be replaced by another clip's");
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
                ui.colored_label(Color32::from_rgb(240, 170, 90), plain(m));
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
        use motion_core::scene::annotation::EventKind as K;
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
                ui.checkbox(&mut self.with_partner, "partner")
                    .on_hover_text("the partner chosen above takes part in the event");
            }
            if props > 0 {
                ui.checkbox(&mut self.with_prop, "prop")
                    .on_hover_text("the prop chosen above takes part in the event");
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
                    ui.checkbox(&mut self.right_hand, "right hand")
                        .on_hover_text("the right hand (else the left) reaches the partner's");
                    if ui.button("Hand to hand").on_hover_text("put the selected character's hand on the partner's over the selected range").clicked() {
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
                    if ui
                        .button("Hands on prop")
                        .on_hover_text("put both hands on the prop over the selected range")
                        .clicked()
                    {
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
        self.outliner(ui);
    }

    /// The outliner: groups (characters tied by constraints or a carried prop), their characters and
    /// each character's constraints, then the props; filtered by name or description. Selecting here
    /// selects in the viewport and back.
    fn outliner(&mut self, ui: &mut egui::Ui) {
        ui.heading("Outliner");
        ui.horizontal(|ui| {
            let label = ui.label("filter:");
            ui.add(
                egui::TextEdit::singleline(&mut self.filter)
                    .desired_width(180.0)
                    .hint_text("character or constraint"),
            )
            .labelled_by(label.id)
            .on_hover_text(
                "show only characters and constraints whose name or description contains this",
            );
            if !self.filter.is_empty()
                && ui
                    .small_button("clear")
                    .on_hover_text("show everything")
                    .clicked()
            {
                self.filter.clear();
            }
        });
        let filter = self.filter.to_lowercase();
        if self.descriptions.0 != self.state.revision()
            || self.descriptions.1.len() != self.state.scene.scene.constraints.len()
        {
            self.descriptions = (
                self.state.revision(),
                self.state
                    .scene
                    .scene
                    .constraints
                    .iter()
                    .map(|c| plain(&motion_core::solver::solve_format::describe_constraint(c)))
                    .collect(),
            );
        }
        let descriptions = std::mem::take(&mut self.descriptions.1);
        let matches = |text: &str| filter.is_empty() || text.to_lowercase().contains(&filter);
        if self.outline.0 != self.state.revision()
            || self.outline.2.len() != self.state.scene.characters.len()
        {
            let names: std::collections::HashMap<&str, usize> = self
                .state
                .scene
                .characters
                .iter()
                .enumerate()
                .map(|(k, c)| (c.name.as_str(), k))
                .collect();
            let mut by_character = vec![Vec::new(); self.state.scene.characters.len()];
            for (i, c) in self.state.scene.scene.constraints.iter().enumerate() {
                if let Some(&k) = names.get(c.character().as_str()) {
                    by_character[k].push(i);
                }
            }
            self.outline = (self.state.revision(), groups(&self.state), by_character);
        }
        let (_, groups, by_character) = std::mem::take(&mut self.outline);
        let selected_character = self.state.selection.map(|s| s.character);
        let mut commands = Vec::new();
        let mut pick: Option<Vec<usize>> = None;
        let mut highlight: Option<usize> = None;
        egui::ScrollArea::vertical()
            .id_salt("outliner")
            .show(ui, |ui| {
                for (g, members) in groups.iter().enumerate() {
                    let names: Vec<&str> = members
                        .iter()
                        .map(|&k| self.state.scene.characters[k].name.as_str())
                        .collect();
                    let shown: Vec<usize> = members
                        .iter()
                        .copied()
                        .filter(|&k| {
                            matches(&self.state.scene.characters[k].name)
                                || by_character[k].iter().any(|&i| matches(&descriptions[i]))
                        })
                        .collect();
                    if shown.is_empty() {
                        continue;
                    }
                    let title = if names.len() > 4 {
                        format!("group {} · {} characters", g + 1, names.len())
                    } else {
                        format!("group {} · {}", g + 1, names.join(", "))
                    };
                    let open = (!filter.is_empty()
                        || selected_character.is_some_and(|k| members.contains(&k)))
                    .then_some(true);
                    let header = egui::CollapsingHeader::new(title)
                        .id_salt(("group", g))
                        .default_open(groups.len() <= 3 && members.len() <= 24)
                        .open(if filter.is_empty() {
                            open.filter(|_| self.reveal)
                        } else {
                            Some(true)
                        })
                        .show(ui, |ui| {
                            // A big group lists its characters in a scroll area of their own, laying
                            // out only the rows it shows; each character's constraints open from the
                            // selection (below the list).
                            if shown.len() > 24 {
                                let row = ui.spacing().interact_size.y;
                                egui::ScrollArea::vertical()
                                    .id_salt(("members", g))
                                    .max_height(12.0 * row)
                                    .show_rows(ui, row, shown.len(), |ui, range| {
                                        for &k in &shown[range] {
                                            let c = &self.state.scene.characters[k];
                                            let selected = self.picked.contains(&k)
                                                || selected_character == Some(k);
                                            let text = egui::RichText::new(c.name.clone())
                                                .color(color32(color_of(&self.state, k), 255));
                                            if ui
                                                .selectable_label(selected, text)
                                                .on_hover_text(
                                                    "select this character (the gizmo moves it)",
                                                )
                                                .clicked()
                                            {
                                                pick = Some(vec![k]);
                                            }
                                        }
                                    });
                                if let Some(k) = selected_character.filter(|k| shown.contains(k)) {
                                    let c = &self.state.scene.characters[k];
                                    let own: Vec<usize> = by_character[k]
                                        .iter()
                                        .copied()
                                        .filter(|&i| matches(&c.name) || matches(&descriptions[i]))
                                        .collect();
                                    ui.label(format!("{}: {} constraints", c.name, own.len()));
                                    for i in own {
                                        constraint_row(
                                            ui,
                                            i,
                                            &self.state.scene.scene.constraints[i],
                                            &descriptions[i],
                                            self.highlighted.contains(&i),
                                            &mut commands,
                                            &mut highlight,
                                        );
                                    }
                                }
                                return;
                            }
                            for &k in &shown {
                                let c = &self.state.scene.characters[k];
                                let selected =
                                    self.picked.contains(&k) || selected_character == Some(k);
                                let text = egui::RichText::new(c.name.clone())
                                    .color(color32(color_of(&self.state, k), 255));
                                let r = ui
                                    .selectable_label(selected, text)
                                    .on_hover_text("select this character (the gizmo moves it)");
                                if r.clicked() {
                                    pick = Some(vec![k]);
                                }
                                if selected && self.reveal {
                                    r.scroll_to_me(Some(egui::Align::Center));
                                }
                                let own: Vec<usize> = by_character[k]
                                    .iter()
                                    .copied()
                                    .filter(|&i| matches(&c.name) || matches(&descriptions[i]))
                                    .collect();
                                if own.is_empty() {
                                    continue;
                                }
                                egui::CollapsingHeader::new(format!("{} constraints", own.len()))
                                    .id_salt(("constraints", k))
                                    .default_open(self.state.scene.scene.constraints.len() <= 24)
                                    .open((!filter.is_empty()).then_some(true))
                                    .show(ui, |ui| {
                                        for i in own {
                                            constraint_row(
                                                ui,
                                                i,
                                                &self.state.scene.scene.constraints[i],
                                                &descriptions[i],
                                                self.highlighted.contains(&i),
                                                &mut commands,
                                                &mut highlight,
                                            );
                                        }
                                    });
                            }
                        });
                    header.header_response.on_hover_text(
                        "the characters held together by constraints or a carried prop",
                    );
                    if members.len() > 1
                        && ui
                            .small_button(format!("select group {}", g + 1))
                            .on_hover_text("pick the whole group: the gizmo moves and turns it")
                            .clicked()
                    {
                        pick = Some(members.clone());
                    }
                }
                let props: Vec<&motion_core::scene::PropSpec> = self
                    .state
                    .scene
                    .scene
                    .props
                    .iter()
                    .filter(|p| matches(&p.name))
                    .collect();
                if !props.is_empty() {
                    egui::CollapsingHeader::new(format!("props · {}", props.len()))
                        .id_salt("props")
                        .show(ui, |ui| {
                            for p in props {
                                let carriers: Vec<&str> = p
                                    .attachments
                                    .iter()
                                    .flat_map(|a| a.characters.iter().map(String::as_str))
                                    .collect();
                                ui.label(format!(
                                    "{} ({:?}) · carried by {}",
                                    p.name,
                                    p.kind,
                                    carriers.join(", ")
                                ));
                            }
                        });
                }
            });
        self.reveal = false;
        self.descriptions.1 = descriptions;
        self.outline = (self.state.revision(), groups, by_character);
        for c in commands {
            self.send(c);
        }
        if let Some(i) = highlight {
            self.highlighted = vec![i];
            if let Some(c) = self.state.scene.scene.constraints.get(i)
                && let Some((name, frame)) = crate::view::constraint_frames(c).first().copied()
                && let Some(k) = self.state.scene.character_index(name)
            {
                self.send(Command::Select(Some(Selection {
                    character: k,
                    frame,
                })));
            }
        }
        if let Some(ks) = pick {
            let k = ks[0];
            let frame = (self.state.frame_at(k, self.state.playhead).round() as usize)
                .min(self.state.times(k).len().saturating_sub(1));
            self.picked = ks;
            self.send(Command::Select(Some(Selection {
                character: k,
                frame,
            })));
        }
    }

    /// Steps the playhead by `frames` frames of the scene's frame rate.
    fn step_frames(&mut self, frames: f64) {
        let dt = 1.0 / self.state.scene.scene.frame_rate.max(1.0);
        let t = (self.state.playhead / dt).round() * dt + frames * dt;
        self.send(Command::Seek(t));
    }

    fn timeline(&mut self, ui: &mut egui::Ui) {
        let rate = self.state.scene.scene.frame_rate.max(1.0);
        ui.horizontal(|ui| {
            let arrow = if self.timeline_open { "v" } else { ">" };
            if ui
                .small_button(arrow)
                .on_hover_text("show or hide the tracks")
                .clicked()
            {
                self.timeline_open = !self.timeline_open;
            }
            if ui
                .button("|<")
                .on_hover_text("to the start (Home)")
                .clicked()
            {
                let start = self.state.play_span()[0];
                self.send(Command::Seek(start));
            }
            if ui
                .button("<")
                .on_hover_text("back one frame (Left)")
                .clicked()
            {
                self.step_frames(-1.0);
            }
            let label = if self.state.playing { "Pause" } else { "Play" };
            if ui
                .button(label)
                .on_hover_text("play or pause (Space)")
                .clicked()
            {
                let p = !self.state.playing;
                self.send(Command::Play(p));
            }
            if ui
                .button(">")
                .on_hover_text("forward one frame (Right)")
                .clicked()
            {
                self.step_frames(1.0);
            }
            if ui.button(">|").on_hover_text("to the end (End)").clicked() {
                let end = self.state.play_span()[1];
                self.send(Command::Seek(end));
            }
            let label = ui.label("frame");
            let mut frame = (self.state.playhead * rate).round() as i64;
            if ui
                .add(
                    egui::DragValue::new(&mut frame)
                        .range(0..=(self.state.end_time() * rate).ceil() as i64),
                )
                .labelled_by(label.id)
                .on_hover_text(format!(
                    "the current frame at the scene's {rate} frames per second (drag or type)"
                ))
                .changed()
            {
                self.send(Command::Seek(frame as f64 / rate));
            }
            ui.label(format!("{:.2} s", self.state.playhead));
            ui.separator();
            ui.checkbox(&mut self.state.looping, "loop")
                .on_hover_text("play the range over and over");
            let label = ui.label("speed");
            ui.add(
                egui::DragValue::new(&mut self.state.speed)
                    .range(0.1..=4.0)
                    .speed(0.02)
                    .prefix("×"),
            )
            .labelled_by(label.id)
            .on_hover_text("playback speed");
            ui.separator();
            let t = self.state.playhead;
            let [a, b] = self.state.play_span();
            if ui
                .button("in")
                .on_hover_text("start the play range here")
                .clicked()
            {
                self.state.play_range = Some([t, b.max(t + 1.0 / rate)]);
            }
            if ui
                .button("out")
                .on_hover_text("end the play range here")
                .clicked()
            {
                self.state.play_range = Some([a.min(t - 1.0 / rate).max(0.0), t]);
            }
            if self.state.play_range.is_some() {
                ui.label(format!("range {a:.2}–{b:.2} s"));
                if ui
                    .small_button("x")
                    .on_hover_text("play the whole scene")
                    .clicked()
                {
                    self.state.play_range = None;
                }
            }
            ui.separator();
            ui.checkbox(&mut self.ghosts, "ghosts").on_hover_text(
                "onion skin: the selected characters also drawn faint around the playhead",
            );
            if self.ghosts {
                ui.add(
                    egui::DragValue::new(&mut self.ghost_step)
                        .range(0.05..=5.0)
                        .speed(0.01)
                        .suffix(" s"),
                )
                .on_hover_text("time between ghosts (three before, three after)");
            }
        });
        if !self.timeline_open {
            self.timeline_rect = None;
            return;
        }
        self.ruler(ui);
        // The tracks scroll: a 78-character scene's do not fit, and the controls above stay put.
        egui::ScrollArea::vertical()
            .auto_shrink([false, true])
            .show(ui, |ui| self.timeline_tracks(ui));
    }

    /// The time ruler above the tracks: seconds labelled, frames ticked where they fit, the play range
    /// shaded, the playhead; click or drag on it to scrub.
    fn ruler(&mut self, ui: &mut egui::Ui) {
        let (rect, response) = ui.allocate_exact_size(
            Vec2::new(ui.available_width() - 12.0, 18.0),
            Sense::click_and_drag(),
        );
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::from_gray(45));
        let end = self.state.end_time().max(1e-3);
        let x_of = |t: f64| rect.left() + (t / end) as f32 * rect.width();
        let rate = self.state.scene.scene.frame_rate.max(1.0);
        if let Some([a, b]) = self.state.play_range {
            painter.rect_filled(
                Rect::from_min_max(
                    Pos2::new(x_of(a), rect.top()),
                    Pos2::new(x_of(b), rect.bottom()),
                ),
                0.0,
                Color32::from_rgba_unmultiplied(90, 160, 255, 70),
            );
        }
        // Labels every 1, 2, 5 or 10 s: about one per 80 points.
        let per = f64::from(rect.width() / 80.0).max(1.0);
        let step = [1.0, 2.0, 5.0, 10.0, 20.0, 60.0]
            .into_iter()
            .find(|s| end / s <= per)
            .unwrap_or(60.0);
        let frame_px = rect.width() / (end * rate) as f32;
        if frame_px >= 4.0 {
            for f in 0..=(end * rate) as usize {
                let x = x_of(f as f64 / rate);
                painter.line_segment(
                    [
                        Pos2::new(x, rect.bottom() - 3.0),
                        Pos2::new(x, rect.bottom()),
                    ],
                    Stroke::new(1.0, Color32::from_gray(110)),
                );
            }
        }
        let mut t = 0.0;
        while t <= end + 1e-9 {
            let x = x_of(t);
            painter.line_segment(
                [Pos2::new(x, rect.top() + 9.0), Pos2::new(x, rect.bottom())],
                Stroke::new(1.0, Color32::from_gray(170)),
            );
            painter.text(
                Pos2::new(x + 2.0, rect.top()),
                egui::Align2::LEFT_TOP,
                format!("{t:.0}s·{}", (t * rate).round()),
                egui::FontId::proportional(10.0),
                Color32::from_gray(200),
            );
            t += step;
        }
        let x = x_of(self.state.playhead);
        painter.line_segment(
            [Pos2::new(x, rect.top()), Pos2::new(x, rect.bottom())],
            Stroke::new(2.0, Color32::from_rgb(255, 140, 30)),
        );
        if (response.clicked() || response.dragged())
            && let Some(p) = response.interact_pointer_pos()
        {
            let t = f64::from((p.x - rect.left()) / rect.width().max(1.0)) * end;
            self.send(Command::Seek(t));
        }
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
        let names: std::collections::HashMap<&str, usize> = self
            .state
            .scene
            .characters
            .iter()
            .enumerate()
            .map(|(k, c)| (c.name.as_str(), k))
            .collect();
        // Only the tracks the scroll area shows are drawn (a 500-character scene has 500).
        let clip = ui.clip_rect();
        let first = (((clip.top() - rect.top() - 5.0) / track).floor().max(0.0) as usize).min(n);
        let last =
            ((((clip.bottom() - rect.top() - 5.0) / track).ceil().max(0.0)) as usize + 1).min(n);
        for k in first..last {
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
                && let (Some(&a), Some(&b)) =
                    (names.get(character.as_str()), names.get(other.as_str()))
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
                && let Some(&k) = names.get(character.as_str())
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

    /// The move gizmo of the picked characters: its ground centre (their roots' mean at the playhead)
    /// and radius (around all of them).
    #[must_use]
    pub fn gizmo(&self) -> Option<(glam::DVec2, f64)> {
        let roots: Vec<glam::DVec2> = self
            .picked
            .iter()
            .filter(|&&k| k < self.state.scene.characters.len())
            .map(|&k| {
                let r = self.state.root_at(k, self.state.playhead).translation;
                glam::DVec2::new(r.x, r.z)
            })
            .collect();
        if roots.is_empty() {
            return None;
        }
        let centre = roots.iter().copied().sum::<glam::DVec2>() / roots.len() as f64;
        let spread = roots.iter().map(|r| r.distance(centre)).fold(0.0, f64::max);
        Some((centre, (spread + 0.6).max(0.8)))
    }

    /// The character whose body (a joint of its pose at the playhead) is within 18 pixels of `pos`.
    fn pick_body(&self, view_proj: &glam::Mat4, rect: Rect, pos: Pos2) -> Option<usize> {
        let size = [rect.width(), rect.height()];
        let local = [pos.x - rect.left(), pos.y - rect.top()];
        let mut best: Option<(f32, usize)> = None;
        for k in 0..self.state.scene.characters.len() {
            for w in self.state.pose_at(k, self.state.playhead) {
                if let Some(s) = project(view_proj, w.translation.as_vec3(), size) {
                    let d = (s[0] - local[0]).hypot(s[1] - local[1]);
                    if d < 18.0 && best.is_none_or(|b| d < b.0) {
                        best = Some((d, k));
                    }
                }
            }
        }
        best.map(|b| b.1)
    }

    /// Which gizmo handle the ground point `g` is on: `Some(false)` the centre (move), `Some(true)` the
    /// ring (turn).
    fn gizmo_handle(&self, g: glam::DVec2) -> Option<bool> {
        let (c, r) = self.gizmo()?;
        let d = g.distance(c);
        if d < 0.35 * r {
            Some(false)
        } else if (d - r).abs() < 0.15 * r {
            Some(true)
        } else {
            None
        }
    }

    /// What the viewport draws over the scene (see [`crate::view::Overlay`]).
    fn overlay(&self) -> crate::view::Overlay {
        let selected = if self.picked.is_empty() {
            self.state
                .selection
                .map(|s| vec![s.character])
                .unwrap_or_default()
        } else {
            self.picked.clone()
        };
        let t = self.state.playhead;
        let ghosts = if self.ghosts {
            (1..=3)
                .flat_map(|i| {
                    [
                        t - f64::from(i) * self.ghost_step,
                        t + f64::from(i) * self.ghost_step,
                    ]
                })
                .filter(|g| (0.0..=self.state.end_time()).contains(g))
                .collect()
        } else {
            Vec::new()
        };
        let gizmo = self.gizmo().map(|(c, r)| match &self.gizmo_drag {
            Some(d) if !d.turning => (c + (d.now - d.start), r),
            _ => (c, r),
        });
        crate::view::Overlay {
            hovered: self.hovered,
            selected,
            highlighted: self.highlighted.clone(),
            ghosts,
            gizmo,
        }
    }

    fn viewport(&mut self, ui: &mut egui::Ui, render_state: Option<&egui_wgpu::RenderState>) {
        let rect = ui.available_rect_before_wrap();
        self.viewport_rect = Some(rect);
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let size = [rect.width().max(1.0), rect.height().max(1.0)];
        let view_proj = self.camera.view_proj(size[0] / size[1]);
        // Interaction.
        let (modifiers, scroll) = ui.input(|i| (i.modifiers, i.smooth_scroll_delta.y));
        let local = |p: Pos2| [p.x - rect.left(), p.y - rect.top()];
        let hover = ui
            .input(|i| i.pointer.hover_pos())
            .filter(|p| rect.contains(*p));
        if response.hovered() && scroll != 0.0 {
            // Zoom towards the ground point under the pointer (it stays under the pointer).
            let steps = scroll / 100.0;
            let before = self.camera.distance;
            self.camera.zoom(steps);
            let ratio = self.camera.distance / before;
            if let Some(g) = hover.and_then(|p| ground_under(&view_proj, local(p), size)) {
                let g = glam::Vec3::new(g.x as f32, 0.0, g.y as f32);
                self.camera.target = g + (self.camera.target - g) * ratio;
            }
        }
        let press = ui.input(|i| i.pointer.press_origin());
        let turning = ui.input(|i| i.key_down(egui::Key::R));
        // Hover: what a press would take, said by the cursor; the body under the pointer lights up.
        self.hovered = None;
        if let Some(p) = hover
            && !self.dragging_pin
            && self.gizmo_drag.is_none()
        {
            let on_gizmo =
                ground_under(&view_proj, local(p), size).and_then(|g| self.gizmo_handle(g));
            if let Some(turn) = on_gizmo {
                ui.ctx().set_cursor_icon(if turn {
                    egui::CursorIcon::Alias
                } else {
                    egui::CursorIcon::Move
                });
            } else if self.pick(&view_proj, rect, p, 10.0).is_some() {
                ui.ctx().set_cursor_icon(if turning {
                    egui::CursorIcon::Alias
                } else {
                    egui::CursorIcon::Grab
                });
            } else if let Some(k) = self.pick_body(&view_proj, rect, p) {
                self.hovered = Some(k);
                ui.ctx().set_cursor_icon(egui::CursorIcon::PointingHand);
            }
        }
        if self.dragging_pin {
            ui.ctx().set_cursor_icon(egui::CursorIcon::Grabbing);
        }
        // The move gizmo: drag its centre to move the picked characters, its ring to turn them.
        if response.drag_started_by(egui::PointerButton::Primary)
            && !modifiers.alt
            && let Some(p) = press.or_else(|| response.interact_pointer_pos())
            && let Some(g) = ground_under(&view_proj, local(p), size)
            && let Some(turn) = self.gizmo_handle(g)
            && let Some((centre, _)) = self.gizmo()
        {
            self.gizmo_drag = Some(GizmoDrag {
                turning: turn,
                centre,
                start: g,
                now: g,
                characters: self.picked.clone(),
            });
        }
        if let Some(drag) = &mut self.gizmo_drag {
            if let Some(p) = response.interact_pointer_pos()
                && let Some(g) = ground_under(&view_proj, local(p), size)
            {
                drag.now = g;
            }
            if response.drag_stopped() {
                let (offset, turn_deg) = drag.motion();
                let cmd = Command::Move {
                    characters: drag.characters.clone(),
                    offset,
                    turn_deg,
                    about: [drag.centre.x, drag.centre.y],
                };
                self.gizmo_drag = None;
                self.send(cmd);
            }
        } else if response.drag_started_by(egui::PointerButton::Primary)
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
                if self.orbit_selection
                    && (response.drag_started_by(egui::PointerButton::Primary)
                        || response.drag_started_by(egui::PointerButton::Middle))
                    && let Some((c, _)) = self.gizmo()
                {
                    self.camera.target = glam::Vec3::new(c.x as f32, 0.9, c.y as f32);
                }
                self.camera.orbit(d.x, d.y);
            }
        }
        if response.clicked()
            && let Some(p) = response.interact_pointer_pos()
        {
            self.reveal = true;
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
                (_, Some(_)) => {
                    self.state.selection_end = None;
                    self.picked.clear();
                    self.send(Command::Select(s));
                }
                // Not on a path: a click on a body picks the character (the gizmo appears), on
                // empty ground clears the selection.
                (_, None) => {
                    self.state.selection_end = None;
                    let body = self.pick_body(&view_proj, rect, p);
                    self.picked = body.into_iter().collect();
                    let s = body.map(|k| Selection {
                        character: k,
                        frame: (self.state.frame_at(k, self.state.playhead).round() as usize)
                            .min(self.state.times(k).len().saturating_sub(1)),
                    });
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
        let overlay = self.overlay();
        let viewport = self.viewport.get_or_insert_with(|| Viewport {
            renderer: Renderer3d::new(&rs.device, &self.view.meshes),
            texture: None,
        });
        let frame = self
            .view
            .frame(&self.state, &self.camera, size[0] / size[1], &overlay);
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

impl TroupeApp {
    /// Everything around the viewport: the top bar, the status bar, the timeline and the outliner
    /// (what `troupe bench editor` lays out to measure the interface's own cost).
    pub fn panels(&mut self, ui: &mut egui::Ui) {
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
        self.problems(&ctx);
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
        self.panels(ui);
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

/// One constraint of the outliner: its kind (a button switching it to its counterpart where there is
/// one), what it holds, its frame, hard or soft and weight, delete; clicking the description points at
/// it in the viewport.
#[allow(clippy::too_many_arguments)]
fn constraint_row(
    ui: &mut egui::Ui,
    i: usize,
    c: &motion_core::scene::Constraint,
    description: &str,
    highlighted: bool,
    commands: &mut Vec<Command>,
    highlight: &mut Option<usize>,
) {
    use motion_core::scene::Constraint as C;
    ui.horizontal(|ui| {
        let text = egui::RichText::new(format!("{i}: {description}"));
        let text = if highlighted {
            text.color(Color32::from_rgb(255, 90, 70))
        } else {
            text
        };
        if ui
            .selectable_label(highlighted, text)
            .on_hover_text("show it in the viewport (red) and select its frame")
            .clicked()
        {
            *highlight = Some(i);
        }
        let switchable = !matches!(
            c,
            C::Duration { .. } | C::PropRelative { .. } | C::EndEffector { .. }
        );
        if switchable
            && ui
                .small_button("switch")
                .on_hover_text(
                    "change to the other kind (position / direction, sync / absolute time)",
                )
                .clicked()
        {
            commands.push(Command::ToggleType { index: i });
        }
        let instant = match c {
            C::PinPosition { frames, .. }
            | C::PinDirection { frames, .. }
            | C::RelativePosition { frames, .. }
            | C::RelativeDirection { frames, .. } => match frames {
                motion_core::solver::constraints::Frames::Instant { frame } => Some(*frame),
                motion_core::solver::constraints::Frames::Range { .. } => None,
            },
            C::AbsoluteTime { frame, .. } | C::Sync { frame, .. } => Some(*frame),
            _ => None,
        };
        if let Some(mut f) = instant {
            let label = ui.label("frame");
            if ui
                .add(egui::DragValue::new(&mut f).speed(0.3))
                .labelled_by(label.id)
                .on_hover_text("the constrained frame (drag or type)")
                .changed()
            {
                commands.push(Command::SetFrame { index: i, frame: f });
            }
        }
        let mut hard = c.strength().hard;
        if ui
            .checkbox(&mut hard, "hard")
            .on_hover_text("hard: met exactly; soft: weighed against the shape of the motion")
            .changed()
        {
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
                .on_hover_text("how strongly a soft constraint pulls")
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
/// Milliseconds egui takes to lay out everything around the viewport (top bar, outliner, timeline,
/// status bar) for `state` in a 1440×900 window: the median of `runs` frames after three to settle.
#[must_use]
pub fn layout_ms(state: crate::state::EditorState, runs: usize) -> f64 {
    let mut app = TroupeApp::new(state);
    let ctx = egui::Context::default();
    let input = || egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(1440.0, 900.0),
        )),
        ..egui::RawInput::default()
    };
    let mut times = Vec::new();
    for r in 0..runs + 3 {
        let start = std::time::Instant::now();
        let _ = ctx.run_ui(input(), |ui| app.panels(ui));
        if r >= 3 {
            times.push(start.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(f64::total_cmp);
    times.get(times.len() / 2).copied().unwrap_or(f64::NAN)
}
