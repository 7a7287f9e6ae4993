//! Command-line arguments: the demo (default), headless rendering, inspection,
//! benchmarks and asset generation.

use std::path::PathBuf;

use clap::{ArgAction, Args, Parser, Subcommand, ValueEnum};
use glam::Vec3;

/// Moving caustics on the CPU: demo window and headless tools.
#[derive(Parser, Debug)]
#[command(version, about)]
pub struct Cli {
    /// What to do; without one, the demo window opens.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// More log output on stderr: -v debug, -vv trace (wins over RUST_LOG).
    #[arg(short, long, action = ArgAction::Count, global = true, conflicts_with = "quiet", help_heading = GLOBAL)]
    pub verbose: u8,
    /// Less log output on stderr: -q hides progress and info messages, -qq warnings too
    /// (wins over RUST_LOG; errors always print).
    #[arg(short, long, action = ArgAction::Count, global = true, help_heading = GLOBAL)]
    pub quiet: u8,
    /// Worker threads for rendering and baking (default: RAYON_NUM_THREADS, else one per
    /// core). Images and bakes are bit-identical for any count.
    #[arg(long, global = true, value_parser = clap::value_parser!(u32).range(1..=1024), help_heading = GLOBAL)]
    pub threads: Option<u32>,
}

/// The help heading of the options every subcommand takes.
const GLOBAL: &str = "Global options";

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Open the demo window (needs a display: X11 or Wayland).
    Play(PlayArgs),
    /// Render a glTF scene to image files, without a window.
    Render(RenderArgs),
    /// Print what importing a glTF scene produces, or the error.
    Inspect(InspectArgs),
    /// Bake (or load from the cache) the caustic volume of every glass and metal
    /// object of a scene, with a progress bar, and print what it cost.
    Bake(BakeArgs),
    /// Compare two linear HDR images (OpenEXR or PFM): RMSE, relative mean absolute error and PSNR,
    /// over the whole image and over the caustic region.
    Compare(CompareArgs),
    /// The paper's figure 8 for a scene: photon-map reference, no caustics, and the
    /// shell and grid layouts in each interpolation mode, as one PNG with error heat
    /// maps, and the errors as a table.
    Strip(StripArgs),
    /// Memory against error for each caustic representation and size: bytes per light
    /// sample, bake, lookup and frame time, and the error against the photon map, as a
    /// table and a plot.
    Quality(QualityArgs),
    /// Measure performance.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Regenerate the scenes in assets/ from their procedural definitions and sources.
    MakeAssets {
        /// Where to write the .glb files.
        #[arg(long, default_value = "assets")]
        out_dir: PathBuf,
        /// The Stanford bunny source mesh.
        #[arg(long, default_value = "assets/source/stanford-bunny.obj")]
        bunny_obj: PathBuf,
    },
}

/// Benchmarks.
#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Primary and shadow rays per second on a scene, the pixel loop's camera stage
    /// with the first hits traced and rasterized, and the incoherent rays: the
    /// integrator's glass and metal paths and a bake's photon rays (median of several
    /// runs).
    Rays(BenchArgs),
    /// Whole-frame time of the real schedule (median of several runs).
    Frame(BenchArgs),
    /// The per-hit caustic lookup alone: ns per hit per layout and mode, against its
    /// compute bound (one thread), and what a frame adds when the light moves.
    Lookup(BenchArgs),
    /// The paper's Table 1: each paper scene without caustics, with a grid and with
    /// shells, in frames per second, and the bake's seconds per light sample.
    Table1(Table1Args),
    /// Frame time against pixels, triangles, emitters and light samples, caustics
    /// off and on, as tables and charts.
    Scaling(crate::scaling::ScalingArgs),
}

/// Options of `bench table1`.
#[derive(Args, Debug)]
pub struct Table1Args {
    /// Folder holding sphere, cube, prism, ring, building and bunny .glb.
    #[arg(long, default_value = "assets")]
    pub assets: PathBuf,
    /// Image width and height in pixels.
    #[arg(long, default_value_t = 360, value_parser = clap::value_parser!(u32).range(16..=4096))]
    pub size: u32,
    /// Timed frames per measurement (the median is reported).
    #[arg(long, default_value_t = 9, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub runs: u32,
    /// Bake every volume again (to measure the bake) instead of loading the cache.
    #[arg(long)]
    pub rebake: bool,
    /// Also write the table to this Markdown file.
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// Print the results as JSON on stdout instead of the table (--markdown still
    /// writes the table).
    #[arg(long)]
    pub json: bool,
}

/// Options of `inspect`.
#[derive(Args, Debug)]
pub struct InspectArgs {
    /// The .gltf or .glb file.
    pub scene: PathBuf,
    /// Print the description as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Options of `compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The image to judge (.exr or .pfm).
    pub test: PathBuf,
    /// The reference (.exr or .pfm), e.g. `render --integrator photonmap --out ref.exr`.
    pub reference: PathBuf,
    /// The reference rendered with `--caustics off` (.exr or .pfm): the caustic region
    /// is where the reference exceeds it by more than --threshold.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Radiance (W/m^2/sr, channel mean) above which a pixel counts as caustic.
    #[arg(long, default_value_t = 0.01)]
    pub threshold: f32,
    /// Print the results as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The view, light and reference of a comparison (`strip`, `quality`).
#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// Width and height of each panel in pixels.
    #[arg(long, default_value_t = 240, value_parser = clap::value_parser!(u32).range(16..=2048))]
    pub size: u32,
    /// Photons per light of the reference.
    #[arg(long, default_value_t = 4_000_000, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    pub photons: u64,
    /// Radius (m) of the reference's density estimate.
    #[arg(long, default_value_t = 0.03)]
    pub photon_radius: f32,
    /// Radiance (W/m^2/sr, channel mean) of the reference's caustic above which a pixel
    /// counts as caustic.
    #[arg(long, default_value_t = 0.01)]
    pub threshold: f32,
    /// PNG exposure.
    #[arg(long, default_value_t = 1.0)]
    pub exposure: f32,
    /// Replace the scene's lights by one toward this direction, e.g. 0.3,1,0.2.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub light_dir: Option<Vec3>,
    /// Angular radius of every light in degrees (0 to 28).
    #[arg(long)]
    pub light_angle: Option<f32>,
    /// Camera position (replaces the scene's camera).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub camera_pos: Option<Vec3>,
    /// Point the camera looks at.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub camera_target: Option<Vec3>,
}

/// Options of `strip`.
#[derive(Args, Debug)]
pub struct StripArgs {
    /// The .gltf or .glb file.
    pub scene: PathBuf,
    /// Where to write the strip (PNG).
    #[arg(long, default_value = "strip.png")]
    pub out: PathBuf,
    /// Cells per axis of the grid layout (the shells come from the model's sidecar).
    #[arg(long, default_value_t = 64)]
    pub grid_resolution: u32,
    /// View, light and reference.
    #[command(flatten)]
    pub view: ViewArgs,
}

/// Options of `quality`.
#[derive(Args, Debug)]
pub struct QualityArgs {
    /// The .gltf or .glb file (its first glass or metal object is measured).
    pub scene: PathBuf,
    /// Where the table (quality.md) and the plot (quality.png) go.
    #[arg(long, default_value = "quality")]
    pub out_dir: PathBuf,
    /// Timed frames per frame-time measurement (the median is reported).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub runs: u32,
    /// Skip full tables whose volume (all light samples, in memory) is larger.
    #[arg(long, default_value_t = 600)]
    pub max_megabytes: u32,
    /// Measure only the representations whose name contains one of these (separated
    /// by `;`, as the names hold commas: `"grid 64;bricks 128^3 8-bit, tolerance"`); all
    /// when absent.
    #[arg(long, value_delimiter = ';')]
    pub only: Vec<String>,
    /// View, light and reference.
    #[command(flatten)]
    pub view: ViewArgs,
}

/// Options shared by the benchmarks.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// The .gltf or .glb files to measure.
    #[arg(required = true)]
    pub scenes: Vec<PathBuf>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 360, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 360, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub height: u32,
    /// Timed runs per measurement (the median is reported).
    #[arg(long, default_value_t = 7, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub runs: u32,
    /// `bench rays` only: also write each scene's world-space triangles, its primary,
    /// shadow and glass-and-metal path rays, and its photons' mesh and rays (raw
    /// little-endian f32) under this folder, for game/tools/embree_compare.py to cast
    /// the same rays with Embree.
    #[arg(long)]
    pub dump: Option<PathBuf>,
    /// Print the results as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Options of the demo window.
#[derive(Args, Debug, Default)]
pub struct PlayArgs {
    /// Scene to open (default: assets/sphere.glb).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Run this many frames once the caustic volumes are loaded or baked, save the
    /// window's image to --screenshot, and exit.
    #[arg(long, requires = "screenshot", value_parser = clap::value_parser!(u64).range(1..))]
    pub frames: Option<u64>,
    /// Where --frames saves the image (PNG).
    #[arg(long, requires = "frames")]
    pub screenshot: Option<PathBuf>,
    /// Start with the simulation paused (objects and the sun hold still; Space resumes).
    #[arg(long)]
    pub paused: bool,
    /// Start with caustics on or off (the panel switches them).
    #[arg(long, value_enum, default_value_t = Switch::On)]
    pub caustics: Switch,
    /// What the emitters read, made in memory from the baked volumes (the panel
    /// switches it).
    #[arg(long, value_enum, default_value_t = ReadArg::AsBaked)]
    pub read: ReadArg,
}

/// The caustic representation the demo starts with.
#[derive(ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ReadArg {
    /// The volumes as baked.
    #[default]
    AsBaked,
    /// 8-bit tables.
    EightBit,
    /// 8-bit multi-resolution bricks at tolerance 0.001 (grid volumes).
    Bricks,
    /// Interpolating wavelets at tolerance 0.01 of the light's square root (grid volumes).
    Wavelets,
    /// Spherical harmonics of order 5 (volumes of 36 or more geodesic light samples).
    Sh5,
    /// The mean and 16 principal components of the light samples (volumes of 17 or
    /// more).
    Pca16,
    /// Spherical harmonics of order 11 per shell per light sample (shell volumes of 144
    /// or more directions per shell).
    ShellSh11,
}

/// Symmetry the light samples exploit.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SymmetryArg {
    /// A geodesic sphere of light directions (see --level).
    None,
    /// One sample: the object looks the same from every direction (a sphere).
    Sphere,
    /// Polar angles only: the object is symmetric about its +Y axis (see --axial-count).
    Axial,
}

/// Volume layout.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutArg {
    /// Uniform grid (see --resolution).
    Grid,
    /// Concentric shells (see --shells and --directions-level).
    Shells,
}

/// Options of `bake`; each overrides the model's `.bake.toml` sidecar (or the default).
#[derive(Args, Debug)]
pub struct BakeArgs {
    /// The .gltf or .glb file.
    pub scene: PathBuf,
    /// Bake even when the cache holds a valid volume.
    #[arg(long)]
    pub force: bool,
    /// Photons per light sample (1000 to 10^9).
    #[arg(long)]
    pub photons: Option<u64>,
    /// Light-direction symmetry.
    #[arg(long, value_enum)]
    pub symmetry: Option<SymmetryArg>,
    /// Geodesic level of the light samples, 0 to 6 (12 to 40962 directions).
    #[arg(long)]
    pub level: Option<u32>,
    /// Polar angles baked with --symmetry axial.
    #[arg(long)]
    pub axial_count: Option<u32>,
    /// Volume layout.
    #[arg(long, value_enum)]
    pub layout: Option<LayoutArg>,
    /// Grid cells per axis.
    #[arg(long)]
    pub resolution: Option<u32>,
    /// Number of shells.
    #[arg(long)]
    pub shells: Option<u32>,
    /// Geodesic level of each shell's directions.
    #[arg(long)]
    pub directions_level: Option<u32>,
    /// Volume radius R as a multiple of the object's bounding radius.
    #[arg(long)]
    pub radius_factor: Option<f32>,
    /// Longest specular chain per photon.
    #[arg(long)]
    pub max_bounces: Option<u32>,
    /// Write a false-colour PNG of each volume's caustic on the plane just under the
    /// object (for the light sample nearest 30 degrees from overhead); `{}` in the name is replaced by
    /// the object's index.
    #[arg(long)]
    pub slice: Option<PathBuf>,
    /// Print the settings and the table as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Light-transport algorithm.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegratorArg {
    /// Direct light, shadows, mirror reflection, Fresnel refraction.
    Whitted,
    /// Shading normals as colours.
    Normals,
    /// Whitted with caustics from a photon map built for the frame (the reference).
    Photonmap,
}

/// Options of `render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The .gltf or .glb file.
    pub scene: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = 360, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 360, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub height: u32,
    /// The image, in the format its extension names: .png (8-bit sRGB after
    /// --exposure), .exr (32-bit float linear radiance) or .pfm (linear radiance). With
    /// --frames it must hold a frame-number placeholder, `{}` or `{:04}` (zero-padded).
    #[arg(long, default_value = "render.png", value_parser = crate::output::parse_image_path)]
    pub out: PathBuf,
    /// Also write linear radiance to this .exr or .pfm file (with --frames, a
    /// placeholder as in --out).
    #[arg(long, value_parser = crate::output::parse_linear_image_path)]
    pub hdr: Option<PathBuf>,
    /// PNG exposure: PNG = sRGB(clamp(exposure * radiance)).
    #[arg(long, default_value_t = 1.0)]
    pub exposure: f32,
    /// Render the scene at this animation time in seconds (default 0).
    #[arg(long, conflicts_with = "frames", allow_hyphen_values = true)]
    pub time: Option<f64>,
    /// Render an image sequence: frames A to B, both included (or one frame N); frame
    /// n shows the animation at n / --fps seconds.
    #[arg(long, value_parser = crate::output::parse_frame_range)]
    pub frames: Option<crate::output::FrameRange>,
    /// Frames per second of --frames.
    #[arg(long, default_value_t = 24.0, requires = "frames")]
    pub fps: f64,
    /// Let --time and --frames go past the end of the scene's animation, which then
    /// starts over (animations loop, as `play` shows them). Without it a time past the
    /// end is refused.
    #[arg(long = "loop")]
    pub wrap: bool,

    /// Replace the scene's lights by one directional light toward this direction
    /// (from the scene to the light), e.g. 0.3,1,0.2.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub light_dir: Option<Vec3>,
    /// Irradiance of every light, W/m^2 on a surface facing it.
    #[arg(long)]
    pub light_irradiance: Option<f32>,
    /// Angular radius of every light in degrees (0 to 28): caustics blur over the cone.
    #[arg(long)]
    pub light_angle: Option<f32>,
    /// Which of the file's cameras to look through, counted from 0 in the order
    /// `game inspect` lists them.
    #[arg(long, default_value_t = 0)]
    pub camera: usize,
    /// Camera position, e.g. 0,3,6 (replaces the scene's camera).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub camera_pos: Option<Vec3>,
    /// Point the camera looks at (default: along the scene camera's view).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub camera_target: Option<Vec3>,
    /// Vertical field of view in degrees.
    #[arg(long)]
    pub fov: Option<f32>,
    /// Samples per pixel along each axis (n*n per pixel, fixed positions).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=16))]
    pub samples_per_axis: u32,
    /// Samples per pixel, 1 to 256, on a square n x n pattern: a count that is not a
    /// square is rounded to the nearest square, with a warning.
    #[arg(long, conflicts_with = "samples_per_axis", value_parser = clap::value_parser!(u32).range(1..=256))]
    pub spp: Option<u32>,
    /// Longest chain of specular bounces.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(0..=64))]
    pub max_depth: u32,
    /// Light-transport algorithm.
    #[arg(long, value_enum, default_value_t = IntegratorArg::Whitted)]
    pub integrator: IntegratorArg,
    /// Photons per light for --integrator photonmap.
    #[arg(long, default_value_t = 4_000_000, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    pub photons: u64,
    /// Radius (m) of the photon map's density estimate.
    #[arg(long, default_value_t = 0.03)]
    pub photon_radius: f32,
    /// Add the baked caustics (baked through the cache first when needed).
    #[arg(long, value_enum, default_value_t = Switch::On)]
    pub caustics: Switch,
    /// How light samples around the light direction are combined.
    #[arg(long, value_enum, default_value_t = InterpolationArg::Blend)]
    pub interp: InterpolationArg,
    /// Points outside a volume's region: use its outermost samples, or fade out over 10% of R.
    #[arg(long, value_enum, default_value_t = OutsideArg::Fade)]
    pub outside: OutsideArg,
    /// How the camera rays find their first hits (one sample per pixel; with more they
    /// are traced).
    #[arg(long, value_enum, default_value_t = CameraHitsArg::Rasterized)]
    pub camera_hits: CameraHitsArg,
}

/// How the camera rays find their first hits.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraHitsArg {
    /// Rasterize the triangles and intersect each camera ray with the nearest at its
    /// pixel (traced where that is not safe).
    Rasterized,
    /// Trace every camera ray through the BVH.
    Traced,
}

impl From<CameraHitsArg> for engine::scene::CameraRayHits {
    fn from(arg: CameraHitsArg) -> Self {
        match arg {
            CameraHitsArg::Rasterized => Self::Rasterized,
            CameraHitsArg::Traced => Self::Traced,
        }
    }
}

/// On or off.
#[derive(ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Switch {
    /// Enabled.
    #[default]
    On,
    /// Disabled.
    Off,
}

/// Light-sample interpolation (paper sec. 5.2).
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum InterpolationArg {
    /// The nearest light sample.
    Nearest,
    /// Barycentric blend of three samples.
    Blend,
    /// Blend with rotational alignment.
    Aligned,
}

/// Outside-region policy.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutsideArg {
    /// The outermost samples.
    Clamp,
    /// Fade to zero over 10% of R.
    Fade,
}

/// Parses "x,y,z" into a vector with finite components within the importer's
/// coordinate limit.
fn parse_vec3(text: &str) -> Result<Vec3, String> {
    let parts: Vec<f32> = text
        .split(',')
        .map(|p| p.trim().parse::<f32>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    let limit = engine::import::MAX_COORDINATE;
    match parts[..] {
        [x, y, z] if [x, y, z].iter().all(|c| c.is_finite() && c.abs() <= limit) => Ok(Vec3::new(x, y, z)),
        [_, _, _] => Err(format!("components must be finite and within +-{limit:e}")),
        _ => Err(format!(
            "expected three comma-separated numbers like 0.3,1,0.2, got {text:?}"
        )),
    }
}
