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

mod bench;
mod edit;
mod graph;
#[cfg(feature = "editor")]
mod gui;
mod inspect;
mod scale;
mod table1;

use bench::bench;
use edit::{edit, scene, solve};
use graph::graph;
pub use graph::load_sources;
pub use inspect::{ClipInfo, Inspection, JointInfo, MeshInfo, inspect_file};
use inspect::{convert, inspect};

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
    /// How each stage's cost grows with the crowd: relay crowds of about 10, 78, 300 and 1 000
    /// characters (the spiral relay's procedure), each dragged by its handle (`--scene 78` for one size;
    /// `--runs` drag updates per size, at most the script's 24; the 1 000 crowd takes minutes).
    Scale,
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
    /// table1, scale: also write the JSON, an SVG plot and the text table to this directory.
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
        BvhOptions::default()
            .with_scale(self.scale)
            .with_fps(self.fps)
            .with_tpose(if self.keep_tpose {
                TPoseMode::Keep
            } else if self.drop_tpose {
                TPoseMode::Drop
            } else {
                TPoseMode::Auto
            })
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
    if here.exists() {
        return here;
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(relative)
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
