//! The commands that need the editor crate (feature `editor`): `troupe editor`, `troupe render` and
//! `troupe bench editor`. Without the feature they are errors saying so, and the binary builds without
//! wgpu, winit or egui.

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::{BenchArgs, EditorArgs, RenderArgs, demo_scene, workspace_file};

pub(crate) fn editor(args: &EditorArgs) -> anyhow::Result<()> {
    let path = args.scene.clone().unwrap_or_else(demo_scene);
    let mut state = troupe_editor::state::EditorState::open(&path)?;
    let _ = state.apply(troupe_editor::state::Command::Seek(args.time));
    troupe_editor::app::run(state).map_err(|e| anyhow::anyhow!(e))
}

pub(crate) fn render(args: &RenderArgs) -> anyhow::Result<()> {
    let size = parse_size(&args.size)?;
    anyhow::ensure!(args.time.is_finite(), "--time must be a number");
    let mut state = troupe_editor_state(&args.scene)?;
    let _ = state.apply(troupe_editor::state::Command::Seek(args.time));
    let camera = match &args.camera {
        None => None,
        Some(text) => {
            let v: Vec<f32> = text
                .split(',')
                .map(|x| x.trim().parse::<f32>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("--camera {text}: expected YAW,PITCH,DISTANCE"))?;
            anyhow::ensure!(
                v.len() == 3 && v.iter().all(|x| x.is_finite()) && v[2] > 0.0,
                "--camera {text}: expected YAW,PITCH,DISTANCE with a positive distance"
            );
            let mut c = troupe_editor::render3d::OrbitCamera::default();
            let (min, max) = troupe_editor::view::SceneView::bounds(&state);
            c.frame_box(min, max);
            c.yaw = v[0].to_radians();
            c.pitch = v[1].to_radians().clamp(-1.45, 1.45);
            c.distance = v[2];
            Some(c)
        }
    };
    let adapter = troupe_editor::headless::render_png(&state, camera, size, &args.out)?;
    say!(
        "{}: rendered t = {:.2} s at {}x{} on {adapter} to {}",
        args.scene.display(),
        state.playhead,
        size[0],
        size[1],
        args.out.display()
    );
    Ok(())
}

fn troupe_editor_state(path: &Path) -> anyhow::Result<troupe_editor::state::EditorState> {
    Ok(troupe_editor::state::EditorState::open(path)?)
}

pub(crate) fn bench_editor(args: &BenchArgs) -> anyhow::Result<()> {
    use std::time::Instant;
    use troupe_editor::render3d::{OrbitCamera, Renderer3d};
    use troupe_editor::state::{Command as C, EditorState};
    use troupe_editor::view::SceneView;
    motion_core::solver::sparse::use_one_thread();
    let dir = tempfile::tempdir()?;
    let gpu = troupe_editor::headless::gpu().ok();
    let runs = args.runs.max(3);
    let mut rows = Vec::new();
    // Generated crowds (one chained group), then the spiral relay with discrete editing at release.
    let spiral = workspace_file("assets/scenes/spiral-relay.json");
    let mut scenes: Vec<(String, PathBuf, bool)> = Vec::new();
    for characters in [10usize, 78, 500] {
        let name = format!("crowd{characters}");
        if args.scene.is_empty() || args.scene.iter().any(|s| name.contains(s.as_str())) {
            scenes.push((
                name,
                troupe_content::crowd::crowd_scene(
                    dir.path(),
                    characters,
                    &workspace_file("assets/clips/walk.bvh"),
                )?,
                false,
            ));
        }
    }
    if args.scene.is_empty()
        || args
            .scene
            .iter()
            .any(|s| "spiral-relay".contains(s.as_str()))
    {
        scenes.push(("spiral-relay".into(), spiral, true));
    }
    for (name, path, discrete) in scenes {
        let mut state = EditorState::open(&path)?;
        let characters = state.scene.characters.len();
        let view = SceneView::new(&state);
        let mut camera = OrbitCamera::default();
        let (min, max) = SceneView::bounds(&state);
        camera.frame_box(min, max);
        let mut renderer = gpu
            .as_ref()
            .map(|g| Renderer3d::new(&g.device, &view.meshes));
        let overlay = troupe_editor::view::Overlay::default();
        // The drag handle: the scene's scripted one, else the first character's last frame.
        let (character, frame) = match state.scene.scene.script.first() {
            Some(s) => {
                let c = &state.scene.scene.constraints[s.constraint];
                let (who, f) = troupe_editor::view::constraint_frames(c)[0];
                (state.scene.character_index(who).unwrap_or(0), f)
            }
            None => (0, state.edited_points(0).len() - 1),
        };
        let origin = state.edited_points(character)[frame];
        state
            .apply(C::BeginDrag { character, frame })
            .map_err(|e| anyhow::anyhow!(e))?;
        let _ = state.apply(C::Seek(state.end_time() * 0.5));
        let mut draw = |state: &EditorState| -> (f64, f64, f64) {
            let t0 = Instant::now();
            let frame = view.frame(state, &camera, 16.0 / 9.0, &overlay);
            let t1 = Instant::now();
            let mut t2 = t1;
            let mut t3 = t1;
            if let (Some(g), Some(rd)) = (&gpu, renderer.as_mut()) {
                rd.render(&g.device, &g.queue, [1280, 720], &frame);
                t2 = Instant::now();
                g.wait_idle();
                t3 = Instant::now();
            }
            let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
            (ms(t0, t1), ms(t1, t2), ms(t2, t3))
        };
        let (mut solve, mut poses, mut upload, mut gpu_ms, mut total) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for r in 0..runs {
            let t0 = Instant::now();
            let target = origin + glam::DVec2::new(0.02 * (r % 20) as f64, 0.0);
            state
                .apply(C::DragTo {
                    target: [target.x, target.y],
                })
                .map_err(|e| anyhow::anyhow!(e))?;
            let s = t0.elapsed().as_secs_f64() * 1e3;
            let (p, u, g) = draw(&state);
            solve.push(s);
            poses.push(p);
            upload.push(u);
            gpu_ms.push(g);
            total.push(s + p + u);
        }
        state.discrete = discrete;
        let t = Instant::now();
        state.apply(C::EndDrag).map_err(|e| anyhow::anyhow!(e))?;
        let release = t.elapsed().as_secs_f64() * 1e3;
        // Playback: the clock, the poses and the upload of one frame.
        let _ = state.apply(C::Play(true));
        let mut play = Vec::new();
        for _ in 0..runs {
            let t0 = Instant::now();
            state.tick(1.0 / 60.0);
            let tick = t0.elapsed().as_secs_f64() * 1e3;
            let (p, u, _) = draw(&state);
            play.push(tick + p + u);
        }
        let frames: usize = (0..characters).map(|k| state.edited_points(k).len()).sum();
        let layout = troupe_editor::app::layout_ms(EditorState::open(&path)?, runs.min(20));
        let (cpu, cpu_p95) = median_p95(&mut total);
        let (play_ms, play_p95) = median_p95(&mut play);
        rows.push(serde_json::json!({
            "scene": name, "characters": characters, "frames": frames,
            "cpu_ms": cpu, "cpu_p95_ms": cpu_p95,
            "solve_ms": median_p95(&mut solve).0, "poses_ms": median_p95(&mut poses).0,
            "upload_ms": median_p95(&mut upload).0, "gpu_wait_ms": median_p95(&mut gpu_ms).0,
            "play_cpu_ms": play_ms, "play_cpu_p95_ms": play_p95,
            "layout_ms": layout,
            "release_ms": release, "release_discrete": discrete,
            "gpu": gpu.as_ref().map(|g| g.adapter.clone())}));
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    say!(
        "editor, CPU per frame (medians over {runs} frames): dragging = solve + poses and skinning \
         matrices + uploads and submit; playing = clock + poses + uploads; the GPU's own drawing (wait) \
         apart; layout = egui's outliner, timeline and bars; release = end of the drag with refinement \
         (and discrete editing on the spiral)"
    );
    say!(
        "scene          chars  frames   drag CPU (p95)      solve   poses  upload  GPU wait   play CPU (p95)    layout  release"
    );
    for r in &rows {
        let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
        say!(
            "{:<13} {:>5}  {:>6}  {:>6.2} ms ({:>6.2})  {:>6.2}  {:>6.2}  {:>6.2}  {:>6.1} ms  {:>6.2} ms ({:>5.2})  {:>5.2} ms  {:>6.1} ms",
            r["scene"].as_str().unwrap_or(""),
            r["characters"],
            r["frames"],
            f("cpu_ms"),
            f("cpu_p95_ms"),
            f("solve_ms"),
            f("poses_ms"),
            f("upload_ms"),
            f("gpu_wait_ms"),
            f("play_cpu_ms"),
            f("play_cpu_p95_ms"),
            f("layout_ms"),
            f("release_ms")
        );
    }
    if let Some(g) = &gpu {
        say!("GPU: {}", g.adapter);
    } else {
        say!("no GPU adapter: GPU time not measured");
    }
    Ok(())
}

fn parse_size(text: &str) -> anyhow::Result<[u32; 2]> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| anyhow::anyhow!("--size {text}: expected WIDTHxHEIGHT"))?;
    let (w, h): (u32, u32) = (
        w.trim()
            .parse()
            .with_context(|| format!("--size {text}: width"))?,
        h.trim()
            .parse()
            .with_context(|| format!("--size {text}: height"))?,
    );
    anyhow::ensure!(
        (16..=8192).contains(&w) && (16..=8192).contains(&h),
        "--size {text}: each side must be 16 to 8192 pixels"
    );
    Ok([w, h])
}

/// Median and 95th percentile of `v` (sorted in place).
fn median_p95(v: &mut [f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let p95 = ((v.len() as f64 * 0.95) as usize).min(v.len() - 1);
    (v[v.len() / 2], v[p95])
}
