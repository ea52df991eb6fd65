//! Criterion group `editor`: the editor's CPU work per frame on generated crowds of 78 and 500 walkers
//! (`troupe_content::crowd::crowd_scene`, one chained group, the first walker's end pin dragged):
//! `drag_frame_crowdN` is one drag step (the solve) and the frame it draws (poses, skinning matrices,
//! lines; no GPU), `play_frame_crowdN` one frame of playback, `layout_crowdN` egui laying out the top
//! bar, outliner, timeline and status bar in a 1440×900 window. `troupe bench editor` measures the same
//! with a GPU's uploads and the release of the drag.

use criterion::{Criterion, criterion_group, criterion_main};
use troupe_editor::render3d::OrbitCamera;
use troupe_editor::state::{Command, EditorState};
use troupe_editor::view::{Overlay, SceneView};

fn bench(c: &mut Criterion) {
    motion_core::solver::sparse::use_one_thread();
    let dir = tempfile::tempdir().expect("a temporary folder");
    let mut group = c.benchmark_group("editor");
    group.sample_size(10);
    for n in [78usize, 500] {
        let walk =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/clips/walk.bvh");
        let path =
            troupe_content::crowd::crowd_scene(dir.path(), n, &walk).expect("the crowd is written");
        let mut state = EditorState::open(&path).expect("the crowd opens");
        assert_eq!(state.scene.characters.len(), n, "the crowd has {n} walkers");
        let view = SceneView::new(&state);
        let mut camera = OrbitCamera::default();
        let (min, max) = SceneView::bounds(&state);
        camera.frame_box(min, max);
        let overlay = Overlay::default();
        let last = state.edited_points(0).len() - 1;
        let end = state.edited_points(0)[last];
        state
            .apply(Command::BeginDrag {
                character: 0,
                frame: last,
            })
            .expect("the drag starts");
        let _ = state.apply(Command::Seek(state.end_time() * 0.5));
        let mut flip = 0.0;
        group.bench_function(format!("drag_frame_crowd{n}"), |b| {
            b.iter(|| {
                flip = 0.02 - flip;
                state
                    .apply(Command::DragTo {
                        target: [end.x + flip, end.y],
                    })
                    .expect("the drag step solves");
                view.frame(&state, &camera, 16.0 / 9.0, &overlay)
            });
        });
        state.apply(Command::EndDrag).expect("the drag ends");
        let _ = state.apply(Command::Play(true));
        group.bench_function(format!("play_frame_crowd{n}"), |b| {
            b.iter(|| {
                state.tick(1.0 / 60.0);
                view.frame(&state, &camera, 16.0 / 9.0, &overlay)
            });
        });
        let state = EditorState::open(&path).expect("the crowd opens");
        let mut app = troupe_editor::app::TroupeApp::new(state);
        let ctx = egui::Context::default();
        let input = || egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(1440.0, 900.0),
            )),
            ..egui::RawInput::default()
        };
        group.bench_function(format!("layout_crowd{n}"), |b| {
            b.iter(|| ctx.run_ui(input(), |ui| app.panels(ui)));
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
