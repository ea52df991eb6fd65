//! The `troupe` command line: `troupe inspect`, `troupe convert`, `troupe edit`, `troupe bench` and
//! friends, headless, over `motion-core`, `motion-graph` and `troupe-content`. With the default feature
//! `editor` the same binary opens the editor window (`troupe editor`, or no subcommand) and renders
//! offscreen (`troupe render`); built with `--no-default-features` it has no GPU, window or UI
//! dependency at all.
//!
//! The CLI only parses arguments, calls the libraries and prints. Errors print one line naming the file
//! (and line or JSON path) and exit with status 2; nothing is written unless the whole output is ready
//! (writers go through a temporary file and a rename).
#![allow(clippy::print_stdout)]

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use motion_core::body::path::{PathOptions, RootPath};
use motion_core::io::bvh::{self, BvhOptions, BvhWriteOptions, TPoseMode};
use motion_core::io::gltf;
use motion_core::{Clip, MotionError, Skeleton};
use serde::Serialize;

/// Prints a line to stdout; a closed pipe (`troupe inspect … | head`) is not an error.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), "{}", $crate::printable(&format!($($t)*)));
    }};
}

#[cfg(feature = "editor")]
mod gui;
mod table1;

/// Without the editor crate (built with `--no-default-features`): the window, offscreen rendering and
/// the editor's benchmark are errors saying how to get them.
#[cfg(not(feature = "editor"))]
mod gui {
    use crate::{BenchArgs, EditorArgs, RenderArgs};

    fn missing(what: &str) -> anyhow::Error {
        anyhow::anyhow!(
            "{what} needs the editor: this troupe was built without the `editor` feature \
             (build it with `cargo build -p troupe-cli --features editor`)"
        )
    }
    pub(crate) fn editor(_: &EditorArgs) -> anyhow::Result<()> {
        Err(missing("troupe editor"))
    }
    pub(crate) fn render(_: &RenderArgs) -> anyhow::Result<()> {
        Err(missing("troupe render"))
    }
    pub(crate) fn bench_editor(_: &BenchArgs) -> anyhow::Result<()> {
        Err(missing("troupe bench editor"))
    }
}

/// Troupe: synchronized multi-character motion editing.
#[derive(Debug, Parser)]
#[command(name = "troupe", version, about, long_about = None)]
pub struct Cli {
    /// What to do (without a subcommand: open the editor on the shipped demo scene).
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Write into an output that is a symbolic link or a device (`-o /dev/stdout`) instead of refusing
    /// it; a regular output file is always replaced atomically.
    #[arg(long, global = true)]
    pub write_through: bool,
}

/// `--write-through`, for the writers of this run.
static WRITE_THROUGH: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Writes an output file the user named (see [`Cli::write_through`]).
fn write_output(path: &Path, bytes: &[u8]) -> Result<(), MotionError> {
    motion_core::io::write_output(
        path,
        bytes,
        WRITE_THROUGH.load(std::sync::atomic::Ordering::Relaxed),
    )
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print what a BVH, GLB or glTF file holds: joints, frames, rate, units, quirks, root path.
    Inspect(InspectArgs),
    /// Convert between BVH and GLB (and rescale or resample on the way).
    Convert(ConvertArgs),
    /// Check a scene file: load every clip and validate every reference.
    Scene(SceneArgs),
    /// Solve a path-editing problem given as JSON (see docs/solve-format.md).
    Solve(SolveArgs),
    /// Apply a scene's constraints: one BVH per character, one GLB of the scene, and report.json.
    Edit(EditArgs),
    /// Measure the solver on benchmark scenes (medians over repeated runs).
    Bench(BenchArgs),
    /// Build the motion graph of clips (BVH/GLB files or directories of them) and report it.
    Graph(GraphArgs),
    /// Render the 3D view of a scene at a time to a PNG, offscreen (no window).
    Render(RenderArgs),
    /// Open the editor window on a scene (the shipped demo when none is given).
    Editor(EditorArgs),
    /// Build the paper's demo scenes (high five, chair, adventure, stacking, relay, spiral relay) from
    /// the annotated clips, and write them as DIR/NAME.json.
    Scenes(ScenesArgs),
}

/// `troupe scenes`.
#[derive(Debug, Args)]
pub struct ScenesArgs {
    /// Output directory; the scenes refer to the clips as `../clips/NAME.bvh`, and the real-capture scenes
    /// (built when `CLIPS/../mocap` holds the shipped CMU captures) to `../mocap/NAME.bvh`.
    #[arg(default_value = "assets/scenes")]
    pub dir: PathBuf,
    /// Directory of the clips (default: DIR/../clips).
    #[arg(long)]
    pub clips: Option<PathBuf>,
}

/// `troupe editor`.
#[derive(Debug, Args)]
pub struct EditorArgs {
    /// The scene file.
    pub scene: Option<PathBuf>,
    /// Start with the playhead at this scene time, seconds.
    #[arg(long, default_value_t = 0.0)]
    pub time: f64,
}

/// `troupe render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// Scene time, seconds.
    #[arg(long, default_value_t = 0.0)]
    pub time: f64,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
    /// Image size, `WIDTHxHEIGHT`.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Camera as YAW,PITCH,DISTANCE (degrees, degrees, metres) about the scene's centre; frames
    /// everything when absent.
    #[arg(long)]
    pub camera: Option<String>,
}

/// `troupe graph`.
#[derive(Debug, Args)]
pub struct GraphArgs {
    /// Clip files or directories (every .bvh, .glb and .gltf inside).
    #[arg(required = true)]
    pub clips: Vec<PathBuf>,
    /// Frame rate the clips are resampled to.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Largest feature distance of a transition.
    #[arg(long)]
    pub max_distance: Option<f64>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `troupe solve`.
#[derive(Debug, Args)]
pub struct SolveArgs {
    /// The problem file (JSON).
    pub problem: PathBuf,
    /// Write the result here (default: standard output).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// `troupe edit`.
#[derive(Debug, Args)]
pub struct EditArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the generated mannequin mesh in the GLB.
    #[arg(long)]
    pub no_mesh: bool,
}

/// What `troupe bench` measures.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum BenchKind {
    /// The continuous core: full update and drag update on Table-1-shaped scenes.
    Laplacian,
    /// The editor's per-frame work during a drag (solve, motion, poses and skinning matrices, GPU upload
    /// and draw) on generated crowd scenes of 10 and 78 characters.
    Editor,
    /// The paper's Table 1 on the demo scenes (`assets/scenes`): per-update discrete evaluation and
    /// Laplacian editing over each scene's scripted drag, beside the paper's figures.
    Table1,
}

/// `troupe bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// What to measure.
    #[arg(value_enum)]
    pub kind: BenchKind,
    /// Clip files or directories of BVH clips whose root paths build the scenes (default: assets/clips).
    #[arg(long, num_args = 1..)]
    pub clips: Vec<PathBuf>,
    /// Repetitions per measurement.
    #[arg(long, default_value_t = 30)]
    pub runs: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Only these scenes (e.g. `8x250`, or `relay` for table1); all when absent.
    #[arg(long)]
    pub scene: Vec<String>,
    /// table1: also write table1.json, table1.svg and table1.txt to this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Import options shared by the subcommands that read motion files.
#[derive(Debug, Clone, Args)]
pub struct ImportArgs {
    /// Metres per file unit (default: detected from the figure's height).
    #[arg(long)]
    pub scale: Option<f64>,
    /// Frame rate of the input, overriding its header (e.g. 60 for the CMU salsa files).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Keep a T-pose first frame (it is dropped when detected by default).
    #[arg(long, conflicts_with = "drop_tpose")]
    pub keep_tpose: bool,
    /// Drop the first frame even if it does not look like a T-pose.
    #[arg(long)]
    pub drop_tpose: bool,
    /// Animation to read from a glTF file (default: all for inspect, the first for convert).
    #[arg(long)]
    pub animation: Option<String>,
}

impl ImportArgs {
    fn bvh_options(&self) -> BvhOptions {
        BvhOptions {
            scale: self.scale,
            fps: self.fps,
            tpose: if self.keep_tpose {
                TPoseMode::Keep
            } else if self.drop_tpose {
                TPoseMode::Drop
            } else {
                TPoseMode::Auto
            },
        }
    }
}

/// `troupe inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The file to inspect (.bvh, .glb, .gltf).
    pub file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// List every joint with its parent and offset.
    #[arg(long)]
    pub joints: bool,
    /// Import options.
    #[command(flatten)]
    pub import: ImportArgs,
}

/// `troupe convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// Input file (.bvh, .glb, .gltf).
    pub input: PathBuf,
    /// Output file (.bvh or .glb).
    pub output: PathBuf,
    /// Import options.
    #[command(flatten)]
    pub import: ImportArgs,
    /// Resample the output to this frame rate.
    #[arg(long)]
    pub resample: Option<f64>,
    /// Units per metre in a BVH output (1 = metres, 100 = centimetres).
    #[arg(long, default_value_t = 1.0)]
    pub units_per_metre: f64,
    /// Add a generated mannequin mesh to a GLB output made from a BVH.
    #[arg(long)]
    pub mesh: bool,
}

/// `troupe scene`.
#[derive(Debug, Args)]
pub struct SceneArgs {
    /// The scene file.
    pub file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs the command line and maps errors to exit status 2.
#[must_use]
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("troupe: {}", one_line(&e));
            ExitCode::from(2)
        }
    }
}

/// The error and its causes as one line: a cause already spelt out by the message before it (a
/// [`MotionError::Io`] shows its OS error) is not repeated, and line breaks become spaces.
fn one_line(e: &anyhow::Error) -> String {
    let mut line = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !line.contains(&cause) {
            line.push_str(": ");
            line.push_str(&cause);
        }
    }
    motion_core::error::escape_control(&line.replace(['\r', '\n'], " "))
}

/// A line for the terminal: control characters (terminal escape sequences in a joint or file name)
/// escaped, line breaks and tabs kept.
pub(crate) fn printable(text: &str) -> String {
    text.split('\n')
        .map(|l| {
            l.split('\t')
                .map(motion_core::error::escape_control)
                .collect::<Vec<_>>()
                .join("\t")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    WRITE_THROUGH.store(cli.write_through, std::sync::atomic::Ordering::Relaxed);
    let Some(command) = cli.command else {
        return gui::editor(&EditorArgs {
            scene: None,
            time: 0.0,
        });
    };
    match command {
        Command::Inspect(args) => inspect(&args),
        Command::Convert(args) => convert(&args),
        Command::Scene(args) => scene(&args),
        Command::Solve(args) => solve(&args),
        Command::Edit(args) => edit(&args),
        Command::Bench(args) => bench(&args),
        Command::Scenes(args) => scenes(&args),
        Command::Graph(args) => graph(&args),
        Command::Render(args) => gui::render(&args),
        Command::Editor(args) => gui::editor(&args),
    }
}

/// The demo scene that ships with the project: `assets/scenes/demo.json` under the working directory,
/// else beside the sources this binary was built from.
#[must_use]
pub fn demo_scene() -> PathBuf {
    workspace_file("assets/scenes/demo.json")
}

/// A file the project ships, `relative` to the checkout: under the working directory, else beside the
/// sources this binary was built from.
#[must_use]
pub fn workspace_file(relative: &str) -> PathBuf {
    let here = PathBuf::from(relative);
    if here.is_file() {
        return here;
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(relative)
}

/// One clip of a file, as the CLI sees it.
struct LoadedClip {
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

fn clip_info(name: &str, skeleton: &Skeleton, clip: &Clip) -> ClipInfo {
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

fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default()
}

fn unknown_format(path: &Path) -> MotionError {
    MotionError::Format {
        file: path.display().to_string(),
        message: "unknown file type (expected .bvh, .glb or .gltf)".into(),
    }
}

fn inspect(args: &InspectArgs) -> anyhow::Result<()> {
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

fn print_inspection(r: &Inspection) {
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

fn gltf_import(path: &Path, import: &ImportArgs) -> Result<gltf::GltfImport, MotionError> {
    if import.scale.is_some() || import.keep_tpose || import.drop_tpose {
        return Err(MotionError::Format {
            file: path.display().to_string(),
            message:
                "--scale, --keep-tpose and --drop-tpose apply to BVH input only (glTF is in metres)"
                    .into(),
        });
    }
    let options = gltf::GltfOptions {
        fps: import.fps.unwrap_or(gltf::DEFAULT_FPS),
        ..Default::default()
    };
    gltf::read_file(path, &options)
}

fn gltf_clips(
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

fn convert(args: &ConvertArgs) -> anyhow::Result<()> {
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
            let opts = BvhWriteOptions {
                units_per_metre: args.units_per_metre,
                crlf: false,
            };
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

fn scene(args: &SceneArgs) -> anyhow::Result<()> {
    #[derive(Serialize)]
    struct CharacterSummary {
        name: String,
        joints: usize,
        frames: usize,
        duration_s: f64,
        time_offset_s: f64,
    }
    let loaded = motion_core::scene::Scene::load(&args.file)?;
    let summary: Vec<CharacterSummary> = loaded
        .characters
        .iter()
        .zip(&loaded.scene.characters)
        .map(|(c, spec)| CharacterSummary {
            name: c.name.clone(),
            joints: c.skeleton.joint_count(),
            frames: c.clip.frame_count(),
            duration_s: c.clip.duration(),
            time_offset_s: spec.time_offset,
        })
        .collect();
    if args.json {
        say!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "file": args.file.display().to_string(),
                "characters": summary,
                "props": loaded.scene.props.len(),
                "constraints": loaded.scene.constraints.len(),
                "discrete_enabled": loaded.scene.discrete.enabled,
            }))?
        );
    } else {
        say!(
            "{}: {} characters, {} props, {} constraints",
            args.file.display(),
            summary.len(),
            loaded.scene.props.len(),
            loaded.scene.constraints.len()
        );
        for c in &summary {
            say!(
                "  {}: {} joints, {} frames ({:.2} s) from t = {:.2} s",
                c.name,
                c.joints,
                c.frames,
                c.duration_s,
                c.time_offset_s
            );
        }
    }
    Ok(())
}

fn solve(args: &SolveArgs) -> anyhow::Result<()> {
    let file = args.problem.display().to_string();
    let bytes = motion_core::io::read_file(&args.problem)?;
    let text = std::str::from_utf8(&bytes).map_err(|_| MotionError::Json {
        file: file.clone(),
        path: "(document)".into(),
        message: "not UTF-8 text".into(),
    })?;
    let problem = motion_core::solver::solve_format::Problem::from_json(text, &file)?;
    let solution = problem.solve(&file)?;
    let mut json = serde_json::to_string_pretty(&solution)?;
    json.push('\n');
    if let Some(path) = &args.output {
        write_output(path, json.as_bytes())?;
    } else {
        say!("{}", json.trim_end());
    }
    Ok(())
}

/// Discrete editing of a scene whose `discrete.enabled` is set: the edited scene (its clip paths made
/// relative to `out`) and the report section.
fn discrete_stage(
    loaded: &motion_core::scene::LoadedScene,
    file: &str,
    out: &Path,
) -> anyhow::Result<(motion_core::scene::Scene, serde_json::Value)> {
    let start = std::time::Instant::now();
    let outcome = motion_graph::scene_edit::edit_scene(loaded, file, 50)?;
    let total_ms = start.elapsed().as_secs_f64() * 1e3;
    let changes: Vec<serde_json::Value> = outcome
        .changes
        .iter()
        .map(|c| {
            let t = c.candidate.transformation;
            serde_json::json!({
                "character": c.character_name,
                "kind": t.kind(),
                "after_frame": t.after(),
                "removed_frames": c.removed_frames,
                "inserted_frames": c.inserted_frames,
                "energy_before": c.energy_before,
                "energy_after": c.energy_after,
            })
        })
        .collect();
    let updates: Vec<serde_json::Value> = outcome
        .updates
        .iter()
        .map(|u| {
            serde_json::json!({
                "enumerated": u.enumerated, "after_pruning": u.after_structural_pruning,
                "evaluated": u.evaluated, "gated": u.gated, "discrete_ms": u.discrete_ms,
                "continuous_ms": u.continuous_ms,
            })
        })
        .collect();
    let g = &outcome.graph;
    let section = serde_json::json!({
        "graph": {"clips": g.sources, "frames": g.frames, "similar_pairs": g.pairs, "build_ms": g.build_ms},
        "changes": changes,
        "updates": updates,
        "rank_correlation": outcome.rank.map(|(r, n)| serde_json::json!({"spearman": r, "candidates": n})),
        "total_ms": total_ms,
    });
    Ok((outcome.scene.rebased(&loaded.base_dir, out), section))
}

fn edit(args: &EditArgs) -> anyhow::Result<()> {
    let file = args.scene.display().to_string();
    let mut loaded = motion_core::scene::Scene::load(&args.scene)?;
    // Everything is written into a staging directory beside `--out` and renamed into place at the end.
    let out = motion_core::io::OutputDir::prepare(&args.out)?;
    let stage = out.staging().to_path_buf();
    let mut discrete = None;
    if loaded.scene.discrete.enabled {
        // Clip paths relative to the staging directory are relative to `--out` too: both are children
        // of the same directory.
        let (scene, section) = discrete_stage(&loaded, &file, &stage)?;
        let mut text = serde_json::to_string_pretty(&scene)?;
        text.push('\n');
        // The edited scene is loaded back from its own text, as a user would open it.
        let edited_path = args.out.join("scene.json");
        let reloaded =
            motion_core::scene::Scene::from_json(&text, &edited_path.display().to_string())?
                .resolve(&stage, &edited_path.display().to_string())?;
        loaded = reloaded;
        discrete = Some((text, section, edited_path));
    }
    let edit = motion_core::scene::reconstruct::SceneEdit::new(
        &loaded,
        motion_core::solver::laplacian::Options::default(),
        &file,
    )?;
    // Everything is computed before anything is written.
    let (clips, report) = edit.outputs(&loaded)?;
    let glb = motion_core::io::export::scene_glb(&loaded, &clips, &report.clock, !args.no_mesh)?;
    let mut report_value = serde_json::to_value(&report)?;
    if let (Some((_, section, _)), Some(obj)) = (&discrete, report_value.as_object_mut()) {
        obj.insert("discrete".into(), section.clone());
    }
    // The file each character is written to (names that sanitise alike get -2, -3, …).
    let stems =
        motion_core::io::export::unique_stems(loaded.characters.iter().map(|c| c.name.as_str()));
    if let Some(list) = report_value
        .get_mut("characters")
        .and_then(serde_json::Value::as_array_mut)
    {
        for (c, stem) in list.iter_mut().zip(&stems) {
            c["file"] = serde_json::json!(format!("{stem}.bvh"));
        }
    }
    let mut report_json = serde_json::to_string_pretty(&report_value)?;
    report_json.push('\n');
    let written = motion_core::io::export::write_bvhs(&loaded, &clips, &stage)?;
    motion_core::io::write_atomic(&stage.join("scene.glb"), &glb)?;
    motion_core::io::write_atomic(&stage.join("report.json"), report_json.as_bytes())?;
    if let Some((text, _, _)) = &discrete {
        motion_core::io::write_atomic(&stage.join("scene.json"), text.as_bytes())?;
    }
    out.commit()?;
    let glb_path = args.out.join("scene.glb");
    let report_path = args.out.join("report.json");
    if let Some((_, section, path)) = &discrete {
        let n = section["changes"].as_array().map_or(0, Vec::len);
        say!(
            "discrete editing: {n} changes in {} updates ({:.0} ms); edited scene written to {}",
            section["updates"].as_array().map_or(0, Vec::len),
            section["total_ms"].as_f64().unwrap_or(0.0),
            path.display()
        );
    }
    say!(
        "{}: {} characters edited, {:.3} s of motion, {} frames per file",
        file,
        loaded.characters.len(),
        edit.end_time(),
        report.clock.frames
    );
    if report.clock.start_s < 0.0 {
        say!(
            "  a character starts before 0 s: frame 0 of every file is at {:.3} s (report.json: clock.start_s)",
            report.clock.start_s
        );
    }
    for c in &report.characters {
        say!(
            "  {}: path {:.2} m -> {:.2} m, time {:.2}-{:.2} s, steps x{:.2}-x{:.2}, {} rigid frames",
            c.name,
            c.path_length_m[0],
            c.path_length_m[1],
            if c.time_span_s[0].abs() < 5e-3 {
                0.0
            } else {
                c.time_span_s[0]
            },
            c.time_span_s[1],
            c.time_step_ratio[0],
            c.time_step_ratio[1],
            c.rigid_frames
        );
        let r = &c.refinement;
        if r.legs_found {
            say!(
                "    feet: sliding {:.3} m/s in the source, {:.3} after path editing, {:.3} after refinement; contact error {:.1e} m, {} unreachable frames",
                r.foot_sliding_m_s[0],
                r.foot_sliding_m_s[1],
                r.foot_sliding_m_s[2],
                r.max_contact_error_m,
                r.unreachable_frames
            );
        }
    }
    say!(
        "  hard residual {:.1e}, soft rms {:.1e} m, solve {:.2} ms",
        report.solution.residuals.hard_max,
        report.solution.residuals.soft_rms,
        report.solution.timing_ms.total_ms
    );
    for w in &report.warnings {
        eprintln!("troupe: warning: {}", printable(&format!("{file}: {w}")));
    }
    for c in &report.characters {
        for e in &c.effectors {
            if e.unreachable_frames > 0 {
                eprintln!(
                    "troupe: warning: {file}: constraints[{}]: target out of reach at {} frames (stays {:.3} m away)",
                    e.constraint, e.unreachable_frames, e.max_distance_m
                );
            }
        }
    }
    say!(
        "wrote {} BVH files, {}, {}",
        written.len(),
        glb_path.display(),
        report_path.display()
    );
    Ok(())
}

fn bench_clip_paths(paths: &[PathBuf]) -> Result<Vec<Vec<glam::DVec2>>, MotionError> {
    let mut files = Vec::new();
    let inputs: Vec<PathBuf> = if paths.is_empty() {
        vec![PathBuf::from("assets/clips")]
    } else {
        paths.to_vec()
    };
    for p in inputs {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(&p)
                .map_err(|e| MotionError::io(&p, e))?
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|f| f.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")))
                .collect();
            v.sort();
            files.extend(v);
        } else {
            files.push(p);
        }
    }
    let mut out = Vec::new();
    for f in &files {
        let imp = bvh::read_file(f, &BvhOptions::default())?;
        let clip = imp.clip.resampled(1.0 / 30.0)?;
        out.push(RootPath::extract(&imp.skeleton, &clip, &PathOptions::default()).points);
    }
    if out.is_empty() {
        return Err(MotionError::invalid(
            "no clips to build benchmark scenes from (pass --clips DIR)",
        ));
    }
    Ok(out)
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn bench(args: &BenchArgs) -> anyhow::Result<()> {
    use motion_core::solver::edit::PathEditor;
    use std::time::Instant;
    use troupe_content::bench::laplacian_scene;
    motion_core::solver::sparse::use_one_thread();
    if args.runs == 0 {
        anyhow::bail!("--runs must be at least 1 (a median of no runs is no measurement)");
    }
    if matches!(args.kind, BenchKind::Editor) {
        return gui::bench_editor(args);
    }
    if matches!(args.kind, BenchKind::Table1) {
        let dir = demo_scene()
            .parent()
            .map_or_else(|| PathBuf::from("assets/scenes"), Path::to_path_buf);
        return crate::table1::run(&dir, &args.scene, args.out.as_ref(), args.json);
    }
    let sources = bench_clip_paths(&args.clips)?;
    let runs = args.runs.max(3);
    let mut rows = Vec::new();
    for (characters, frames) in [(4usize, 150usize), (8, 250), (10, 250), (78, 200)] {
        if !args.scene.is_empty() && !args.scene.contains(&format!("{characters}x{frames}")) {
            continue;
        }
        let s = laplacian_scene(&sources, characters, frames, 1.0 / 30.0);
        let options = motion_core::solver::laplacian::Options::default();
        let mut structure = Vec::with_capacity(runs);
        let mut editor = None;
        for _ in 0..runs.min(10) {
            let t = Instant::now();
            let ed = PathEditor::new(s.paths.clone(), s.constraints.clone(), options.clone())?;
            structure.push(t.elapsed().as_secs_f64() * 1e3);
            editor = Some(ed);
        }
        let Some(mut ed) = editor else { continue };
        let mut full = Vec::with_capacity(runs);
        for _ in 0..runs {
            let t = Instant::now();
            ed.refresh()?;
            full.push(t.elapsed().as_secs_f64() * 1e3);
        }
        ed.begin_drag(s.drag_constraint)?;
        let mut drag = Vec::new();
        for k in 0..runs.max(s.drag_targets.len()) {
            let t = Instant::now();
            ed.drag_to(s.drag_targets[k % s.drag_targets.len()])?;
            drag.push(t.elapsed().as_secs_f64() * 1e3);
        }
        full.sort_by(f64::total_cmp);
        drag.sort_by(f64::total_cmp);
        structure.sort_by(f64::total_cmp);
        let counts = s.counts();
        rows.push(serde_json::json!({
            "scene": format!("{characters}x{frames}"),
            "characters": characters,
            "frames": s.frames(),
            "spatial_soft": counts[0], "spatial_hard": counts[1], "temporal_soft": counts[2], "temporal_hard": counts[3],
            "structure_ms": {"median": percentile(&structure, 0.5), "p95": percentile(&structure, 0.95)},
            "full_ms": {"median": percentile(&full, 0.5), "p95": percentile(&full, 0.95)},
            "drag_ms": {"median": percentile(&drag, 0.5), "p95": percentile(&drag, 0.95)},
            "hard_residual": ed.result().spatial.hard_max.max(ed.result().time_hard_max),
        }));
    }
    if args.json {
        say!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        say!(
            "full = assemble + factor + solve all three systems (symbolic analysis cached); structure = a new editor from scratch"
        );
        say!(
            "{:<8} {:>7} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "scene",
            "frames",
            "soft/hard",
            "structure",
            "full med",
            "full p95",
            "drag med",
            "drag p95",
            "hard res"
        );
        for r in &rows {
            say!(
                "{:<8} {:>7} {:>10} {:>8.3}ms {:>8.3}ms {:>8.3}ms {:>8.3}ms {:>8.3}ms {:>10.1e}",
                r["scene"].as_str().unwrap_or(""),
                r["frames"],
                format!(
                    "{}/{}",
                    r["spatial_soft"].as_u64().unwrap_or(0)
                        + r["temporal_soft"].as_u64().unwrap_or(0),
                    r["spatial_hard"].as_u64().unwrap_or(0)
                        + r["temporal_hard"].as_u64().unwrap_or(0)
                ),
                r["structure_ms"]["median"].as_f64().unwrap_or(f64::NAN),
                r["full_ms"]["median"].as_f64().unwrap_or(f64::NAN),
                r["full_ms"]["p95"].as_f64().unwrap_or(f64::NAN),
                r["drag_ms"]["median"].as_f64().unwrap_or(f64::NAN),
                r["drag_ms"]["p95"].as_f64().unwrap_or(f64::NAN),
                r["hard_residual"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    Ok(())
}

/// Clip files named on the command line: files as given, directories expanded (sorted).
fn clip_files(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("{}: cannot list the directory", p.display()))?
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|f| {
                    matches!(
                        f.extension()
                            .and_then(|e| e.to_str())
                            .map(str::to_ascii_lowercase)
                            .as_deref(),
                        Some("bvh" | "glb" | "gltf")
                    )
                })
                .collect();
            v.sort();
            out.extend(v);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// Loads clips as motion-graph sources at `fps`.
pub fn load_sources(inputs: &[PathBuf], fps: f64) -> anyhow::Result<Vec<motion_graph::Source>> {
    anyhow::ensure!(
        fps.is_finite() && fps > 0.0,
        "--fps must be a positive number"
    );
    let mut sources = Vec::new();
    for f in clip_files(inputs)? {
        let (skeleton, clip) =
            motion_core::io::load_clip_file(&f).with_context(|| format!("{}", f.display()))?;
        let clip = clip
            .resampled(1.0 / fps)
            .with_context(|| format!("{}: resampling", f.display()))?;
        let name = f.file_name().map_or_else(
            || f.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        sources.push(motion_graph::Source::new(name, skeleton, clip));
    }
    anyhow::ensure!(!sources.is_empty(), "no clip files given");
    Ok(sources)
}

fn graph(args: &GraphArgs) -> anyhow::Result<()> {
    let load = std::time::Instant::now();
    let sources = load_sources(&args.clips, args.fps)?;
    let load_ms = load.elapsed().as_secs_f64() * 1e3;
    let mut options = motion_graph::GraphOptions::default();
    if let Some(d) = args.max_distance {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--max-distance must be a positive number"
        );
        options.max_distance = d;
    }
    let g = motion_graph::MotionGraph::build(sources, &options);
    let s = &g.stats;
    let per_clip: Vec<serde_json::Value> = g
        .sources
        .iter()
        .enumerate()
        .map(|(i, src)| {
            let within = g.pairs.iter().filter(|p| p.a.source == i && p.b.source == i).count();
            let across = g
                .pairs
                .iter()
                .filter(|p| (p.a.source == i) != (p.b.source == i))
                .count();
            serde_json::json!({"clip": src.name, "frames": src.clip.frame_count(), "group": src.group,
                "pairs_within": within, "pairs_with_other_clips": across})
        })
        .collect();
    if args.json {
        let v = serde_json::json!({
            "sources": s.sources, "groups": s.groups, "frames": s.frames, "similar_pairs": s.pairs,
            "transitions": 2 * s.pairs, "load_ms": load_ms, "build_ms": s.build_ms,
            "max_distance": options.max_distance,
            "nearest_distance": {"min": s.nearest_min, "median": s.nearest_median, "max": s.nearest_max},
            "pair_distance_median": s.pair_median, "clips": per_clip,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "{} clips in {} skeleton groups, {} frames at {} fps (loaded in {load_ms:.0} ms)",
        s.sources, s.groups, s.frames, args.fps
    );
    println!(
        "{} similar pairs = {} transitions (forward and backward), built in {:.1} ms",
        s.pairs,
        2 * s.pairs,
        s.build_ms
    );
    println!(
        "nearest-frame distance min / median / max: {:.3} / {:.3} / {:.3}; kept pairs median {:.3} (threshold {})",
        s.nearest_min, s.nearest_median, s.nearest_max, s.pair_median, options.max_distance
    );
    for c in &per_clip {
        println!(
            "  {:<48} {:>5} frames  group {}  {:>4} within  {:>4} with other clips",
            c["clip"].as_str().unwrap_or(""),
            c["frames"],
            c["group"],
            c["pairs_within"],
            c["pairs_with_other_clips"]
        );
    }
    Ok(())
}

fn scenes(args: &ScenesArgs) -> anyhow::Result<()> {
    let clips = args
        .clips
        .clone()
        .unwrap_or_else(|| args.dir.join("..").join("clips"));
    let mut built = troupe_content::demo_scenes::build_all(&clips)?;
    // The real-capture scenes, when the captures are there (`assets/mocap` beside `assets/clips`).
    let mocap = clips.join("..").join("mocap");
    if mocap.join("cmu_18_01_walk_shake_hands_subjA.bvh").is_file() {
        built.extend(troupe_content::demo_scenes::build_mocap(&mocap)?);
    }
    std::fs::create_dir_all(&args.dir).map_err(|e| MotionError::io(&args.dir, e))?;
    for (name, scene) in &built {
        let path = args.dir.join(format!("{name}.json"));
        scene.save(&path)?;
        let frames: usize = scene.script.iter().map(|s| s.targets.len()).sum();
        say!(
            "{}: {} characters, {} props, {} constraints, scripted drag of {frames} steps",
            path.display(),
            scene.characters.len(),
            scene.props.len(),
            scene.constraints.len()
        );
    }
    Ok(())
}
