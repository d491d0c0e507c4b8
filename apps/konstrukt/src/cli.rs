//! The command line, as `README.md` lists it (a stable surface: tests and scripts rely on it).

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// konstrukt: a children's construction set. Without a subcommand, opens the editor.
#[derive(Debug, Parser)]
#[command(
    name = "konstrukt",
    version,
    about,
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    /// What to do; none opens the editor window.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// A scene file, or an LDraw model (.ldr, .mpd, .dat), to open in the editor.
    pub scene: Option<PathBuf>,
    /// Open a built-in demo model: the castle of standard parts (the default) or a
    /// house of LDraw bricks.
    #[arg(long, value_enum, num_args = 0..=1, default_missing_value = "castle")]
    pub demo: Option<Demo>,
    /// The LDraw library: a folder or complete.zip (default: LDRAWDIR, then the
    /// starter library in assets/ldraw).
    #[arg(long, global = true, value_name = "DIR|ZIP")]
    pub ldraw: Option<PathBuf>,
}

/// The headless subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render a still image of a scene.
    Render(RenderArgs),
    /// Time a renderer by the benchmark protocol (docs/BENCHMARKS.md); prints one JSON line.
    Bench(BenchArgs),
    /// Describe an OBJ or LDraw file (or an LDraw library part, e.g. 3001.dat) as one JSON line.
    Inspect {
        /// The OBJ file, LDraw file or library part name.
        file: PathBuf,
    },
    /// Search the LDraw parts library by number, name, category or keyword.
    Parts(PartsArgs),
    /// Write an empty scene (default camera, one light, ambient).
    New {
        /// Where to write it.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
    },
    /// List the places a new part can attach to a scene.
    Phantoms(PhantomArgs),
    /// Place a part at one of its phantoms and write the scene.
    Place(PlaceArgs),
    /// Report overlapping and floating parts as JSON.
    Check {
        /// The scene file.
        scene: PathBuf,
    },
    /// Write the whole model as a world-space OBJ with an MTL beside it, or as LDraw
    /// (.ldr, .mpd).
    Export {
        /// The scene file or LDraw model.
        scene: PathBuf,
        /// The OBJ or LDraw file to write.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
    },
    /// Give a model automatic building steps (from its connection graph) and write it.
    Steps(StepsArgs),
    /// Write an instruction book: a PDF with a picture and a parts list per step.
    Instructions(InstructionsArgs),
}

/// `konstrukt instructions`.
#[derive(Debug, Args)]
pub struct InstructionsArgs {
    /// The scene file or LDraw model.
    pub scene: PathBuf,
    /// The PDF to write.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// Also write every page's main picture as PNG into this folder.
    #[arg(long, value_name = "DIR")]
    pub png: Option<PathBuf>,
    /// Also write the bill of materials as CSV (`part,description,colour,count`).
    #[arg(long, value_name = "CSV")]
    pub bom: Option<PathBuf>,
    /// Steps per page (1, 2 or 4).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4))]
    pub per_page: u32,
    /// How the pictures are drawn.
    #[arg(long, value_enum, default_value_t = Mode::Raster)]
    pub mode: Mode,
    /// Picture resolution in dots per inch (300 for print).
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u32).range(36..=600))]
    pub dpi: u32,
    /// Make automatic steps even when the model has its own.
    #[arg(long)]
    pub auto_steps: bool,
    /// The most parts in one automatic step.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub max_per_step: u32,
    /// Worker threads (default: all cores); the book is the same on any number.
    #[arg(long)]
    pub threads: Option<u32>,
}

/// `konstrukt steps`.
#[derive(Debug, Args)]
pub struct StepsArgs {
    /// The scene file or LDraw model.
    pub scene: PathBuf,
    /// The LDraw model (.ldr, .mpd) or scene file (.json) to write.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// The most parts (or sub-assemblies) in one step.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub max_per_step: u32,
}

/// `konstrukt parts`.
#[derive(Debug, Args)]
pub struct PartsArgs {
    /// What to look for: a part number (`3001`) or words (`slope 45`, `brick 2 x 4`).
    #[arg(required = true, num_args = 1..)]
    pub query: Vec<String>,
    /// At most this many matches.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(usize))]
    pub limit: usize,
    /// One JSON line per match (`file`, `description`, `category`).
    #[arg(long)]
    pub json: bool,
}

/// The built-in demo models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Demo {
    /// A castle of standard parts with a mirror ball and a glass block.
    Castle,
    /// A little house of LDraw bricks from the starter library (`assets/scenes/bricks.ldr`).
    Bricks,
}

/// Which renderer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// The z-buffer design view.
    Raster,
    /// The Whitted ray tracer.
    Trace,
}

/// Shading of the design view.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ShadingArg {
    /// Lighting per vertex, interpolated.
    Gouraud,
    /// Lighting per face.
    Flat,
}

/// `konstrukt render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The scene file (or --demo).
    #[arg(required_unless_present = "demo")]
    pub scene: Option<PathBuf>,
    /// Render a built-in demo model (castle, the default, or bricks).
    #[arg(long, conflicts_with = "scene", value_enum, num_args = 0..=1, default_missing_value = "castle")]
    pub demo: Option<Demo>,
    /// Which renderer.
    #[arg(long, value_enum)]
    pub mode: Mode,
    /// Image width in pixels.
    #[arg(long, default_value_t = 1280, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 720, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub height: u32,
    /// Supersampling: N×N samples per pixel (1, 2 or 4).
    #[arg(long, default_value_t = 1, value_parser = parse_ssaa)]
    pub ssaa: u32,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Design-view shading.
    #[arg(long, value_enum, default_value_t = ShadingArg::Gouraud)]
    pub shading: ShadingArg,
    /// Ray tracer: intersect standard spheres exactly instead of as triangles.
    #[arg(long)]
    pub analytic_spheres: bool,
    /// Ray tracer: maximum recursion depth.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(0..=64))]
    pub max_depth: u32,
    /// The PNG file to write.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

fn parse_ssaa(s: &str) -> Result<u32, String> {
    match s {
        "1" => Ok(1),
        "2" => Ok(2),
        "4" => Ok(4),
        _ => Err(format!("`{s}` is not 1, 2 or 4 (N×N samples per pixel)")),
    }
}

/// What `konstrukt bench` times.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BenchTask {
    /// The z-buffer design view (the protocol's raster task).
    Raster,
    /// The Whitted ray tracer (the protocol's trace task).
    Trace,
    /// The phantoms of a part in a scene or LDraw model (built once, untimed).
    Phantoms,
}

/// `konstrukt bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// What to time.
    #[arg(value_enum)]
    pub task: BenchTask,
    /// For `phantoms`: the scene file or LDraw model.
    #[arg(required_if_eq("task", "phantoms"))]
    pub scene: Option<PathBuf>,
    /// For `phantoms`: the part whose phantoms are timed (as `phantoms --part`).
    #[arg(long, required_if_eq("task", "phantoms"))]
    pub part: Option<String>,
    /// For `phantoms`: degrees about X, Y and Z the part is turned, as `X,Y,Z`.
    #[arg(long, allow_hyphen_values = true)]
    pub rotate: Option<String>,
    /// For `phantoms`: the rotations phantoms are offered in (as `phantoms --orient`).
    #[arg(long, value_enum, default_value_t = OrientArg::Chosen)]
    pub orient: OrientArg,
    /// The mesh, already in world space (raster and trace; raster needs it unless
    /// --scene is given).
    #[arg(long, required_if_eq("task", "trace"), conflicts_with = "model")]
    pub obj: Option<PathBuf>,
    /// For `raster`: time the editor's design view instead of the protocol's task, on
    /// this scene file or LDraw model: its colours and edge lines, with every kind of
    /// culling (see --no-cull). Without --camera the model is framed at 1280×720, as
    /// `render` frames it.
    #[arg(long = "scene", id = "model", value_name = "MODEL")]
    pub model: Option<PathBuf>,
    /// With --scene: draw without frustum and occlusion culling (and so without the
    /// studs' level of detail, which is part of culling).
    #[arg(long, requires = "model")]
    pub no_cull: bool,
    /// With --scene: draw every stud in full detail (by default a stud less than 8
    /// pixels across is drawn with 8 sides instead of 16, and one less than 3 as the
    /// disc on its top).
    #[arg(long, requires = "model")]
    pub no_lod: bool,
    /// With --scene: the diameter in pixels below which a stud is drawn with 8 sides
    /// (default 8; 0: never).
    #[arg(long, requires = "model", conflicts_with = "no_lod", value_name = "PIXELS",
          value_parser = parse_lod_pixels)]
    pub lod_pixels: Option<f32>,
    /// With --scene: the diameter in pixels below which a stud is drawn as its cap
    /// (default 3; 0: never).
    #[arg(long, requires = "model", conflicts_with = "no_lod", value_name = "PIXELS",
          value_parser = parse_lod_pixels)]
    pub cap_pixels: Option<f32>,
    /// With --scene: draw the tubes and posts under bricks even where the eye is on
    /// the closed side of their free end (part of the level of detail, on unless
    /// --no-lod or this).
    #[arg(long, requires = "model", conflicts_with = "no_lod")]
    pub keep_inner: bool,
    /// With --scene: write the camera the model was drawn with, as a protocol camera
    /// file, so that a peer can draw the model flattened to OBJ from the same view.
    #[arg(long, requires = "model", value_name = "FILE")]
    pub save_camera: Option<PathBuf>,
    /// The camera file of the protocol (raster and trace; optional with --scene).
    #[arg(long, required_if_eq("task", "trace"))]
    pub camera: Option<PathBuf>,
    /// Timed frames.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=100000))]
    pub frames: u32,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Write the last frame as a PNG.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The part a `phantoms` or `place` command adds, and how it is turned and scaled.
#[derive(Debug, Args)]
pub struct NewPartArgs {
    /// A standard part (cube, cylinder, pyramid, cone, sphere), a part file (.obj,
    /// .dat, .ldr, .mpd) or an LDraw library part (3001.dat).
    #[arg(long)]
    pub part: String,
    /// Degrees about X, Y and Z, as `X,Y,Z`.
    #[arg(long, allow_hyphen_values = true)]
    pub rotate: Option<String>,
    /// Scale: one factor, or `X,Y,Z`.
    #[arg(long)]
    pub scale: Option<String>,
    /// `any`: phantoms also in every rotation that turns the part to fit (onto a side
    /// stud, a cone pointing outward from a cube's side); `chosen`: only in --rotate's.
    #[arg(long, value_enum, default_value_t = OrientArg::Chosen)]
    pub orient: OrientArg,
}

/// Which rotations of the new part phantoms are offered in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum OrientArg {
    /// Only the rotation given.
    Chosen,
    /// Every rotation that turns the part to fit.
    Any,
}

impl OrientArg {
    /// The scene crate's name for it.
    pub fn orient(self) -> konstrukt_scene::Orient {
        match self {
            Self::Chosen => konstrukt_scene::Orient::Chosen,
            Self::Any => konstrukt_scene::Orient::Any,
        }
    }
}

/// `konstrukt phantoms`.
#[derive(Debug, Args)]
pub struct PhantomArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// The part to add.
    #[command(flatten)]
    pub part: NewPartArgs,
    /// Print JSON (the only format; accepted for scripts).
    #[arg(long)]
    pub json: bool,
}

/// `konstrukt place`.
#[derive(Debug, Args)]
pub struct PlaceArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// The part to add.
    #[command(flatten)]
    pub part: NewPartArgs,
    /// Index in the phantoms list (not needed for the first part of a scene).
    #[arg(long)]
    pub at: Option<usize>,
    /// Colour as `#RRGGBB` (for an LDraw part also an LDraw colour code, 4 is red).
    #[arg(long)]
    pub color: Option<String>,
    /// A texture image for the part.
    #[arg(long)]
    pub texture: Option<PathBuf>,
    /// Where to write the scene (may be the input file).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// A stud size in pixels for `--lod-pixels`: finite, 0 or more.
fn parse_lod_pixels(text: &str) -> Result<f32, String> {
    match text.parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "{text:?} is not a size in pixels (a number, 0 or more)"
        )),
    }
}
