//! The ToF twin held against real captures: the same analyses run on the real frames in
//! `shared/reference-data/` and on seeded renders of scenes that reproduce their setting,
//! gathered into one comparison table.
//!
//! * Amplitude-dependent range error ([`amplitude_bias`]): the Azure Kinect capture of a
//!   printed checkerboard (`azure-kinect-plane/collect_{depth16,ir16}-0.png`) against
//!   `scenes/azure_checkerboard.toml`, [`AZURE_FRAMES`] frames averaged and rounded to
//!   whole millimetres as the capture's PNG is. Criteria (issue 8): the dark−bright offset
//!   has the real one's sign and lies within a factor of two of it; the noise-proxy ratio
//!   dark/bright likewise.
//! * Mixed pixels ([`mixed_pixels`]): the ADI ADTF3175 single frame `frame_mode3.bin` (a
//!   person in front of partitions) against one frame of `scenes/adi_person.toml` (a
//!   person's rounded silhouettes in front of a wall) with the flying-pixel filter off;
//!   `scenes/adi_step_edge.toml` (a box face at the same depths) is a diagnostic. Compared per
//!   unit edge length: *mixed pixels per pixel of edge length*, where the edge length is
//!   the band's pixel count divided by its width across the edge, `2k + 1`
//!   ([`MixedPixelStats::mixed_per_edge_pixel`]). Criterion: the same order, within 10×.
//!
//! Both analyses use fixed parameters (below), the same for real and simulated frames; none
//! was chosen from the simulated result.

use std::path::{Path, PathBuf};

use serde::Serialize;
use sim::rng::sub_seed;
use sim::tof::{Camera, SceneFile, TofError};

use gfs::image::Image;

use super::amplitude_bias::{self, AmplitudeBias, AmplitudeBiasError};
use super::mixed_pixels::{self, MixedPixelOptions, MixedPixelStats};
use super::reference_data::{self, ReferenceDataError};
use super::Roi;

/// The checkerboard scene (also in `scenarios/scenes/`).
const AZURE_SCENE: &str = include_str!("../../scenes/azure_checkerboard.toml");
/// Where [`AZURE_SCENE`] lives, for messages.
const AZURE_SCENE_PATH: &str = "scenarios/scenes/azure_checkerboard.toml";
/// The person scene for the ADI comparison.
const ADI_SCENE: &str = include_str!("../../scenes/adi_person.toml");
/// Where [`ADI_SCENE`] lives, for messages.
const ADI_SCENE_PATH: &str = "scenarios/scenes/adi_person.toml";
/// The same depths as a fronto-parallel box face, for a diagnostic.
const ADI_BOX_SCENE: &str = include_str!("../../scenes/adi_step_edge.toml");
/// Where [`ADI_BOX_SCENE`] lives, for messages.
const ADI_BOX_SCENE_PATH: &str = "scenarios/scenes/adi_step_edge.toml";

/// The project's small step edge (60 mm at 0.45 m), for a diagnostic.
const SMALL_STEP_SCENE: &str = include_str!("../../scenes/step_edge.toml");
/// Where [`SMALL_STEP_SCENE`] lives, for messages.
const SMALL_STEP_SCENE_PATH: &str = "scenarios/scenes/step_edge.toml";

/// Frames averaged in the simulated checkerboard capture. The capture was written by the
/// SDK's `examples/depth_eval_tools/collect` tool (`collect/depth16-0.png`), which sums
/// `-nc` captures per view, divides and rounds to whole millimetres (`convertTo(CV_16U)`).
/// How many captures made this image is not recorded; the tool's documented example
/// command uses `-nc=10` (its default is 1, a diagnostic below), so 10 it is. (An earlier
/// version assumed a 2 s recording at 30 fps, 60 frames: the tool records no such thing.)
pub const AZURE_FRAMES: usize = 10;
/// Width and height of the analysed region, pixels, centred in the image. The real and the
/// simulated camera have the same pixel scale on the board (about 18 px per square), so
/// the same region covers the same part of it (about 180 x 125 mm, inside the board).
pub const AZURE_ROI_PX: (usize, usize) = (200, 140);
/// Erosion of the dark and bright classes, pixels (keeps square borders out).
pub const AZURE_EROSION_PX: usize = 2;
/// Depth step of the capture's PNG, metres (whole millimetres).
pub const AZURE_DEPTH_STEP_M: f64 = 1e-3;

/// Mixed-pixel band parameters, the same for the ADI frame and the simulated one: a 5-px
/// band, jumps above 0.3 m, mixed when more than 10 % of the jump from both sides, every
/// valid pixel counted (both cameras have already invalidated their low-confidence pixels).
pub const MIXED_PIXEL_OPTIONS: MixedPixelOptions = MixedPixelOptions {
    half_window_px: 2,
    min_jump_m: 0.3,
    margin: 0.1,
    min_amplitude: 0.0,
};

/// Why the comparison could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    /// A reference capture is missing or unreadable.
    #[error(transparent)]
    ReferenceData(#[from] ReferenceDataError),
    /// A scene file does not parse (the message names the file).
    #[error(transparent)]
    SceneFile(TofError),
    /// A scene could not be built or rendered.
    #[error("{scene}: {source}")]
    Scene {
        /// The scene file.
        scene: &'static str,
        /// What went wrong.
        source: TofError,
    },
    /// The checkerboard analysis failed on a capture.
    #[error("amplitude-bias analysis of {what}: {source}")]
    AmplitudeBias {
        /// Which capture.
        what: String,
        /// What went wrong.
        source: AmplitudeBiasError,
    },
    /// No strong depth edge was found.
    #[error("mixed-pixel analysis of {0}: no depth edge with a jump above 0.3 m (or images of different sizes)")]
    NoEdge(String),
}

/// One row of the comparison table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// What is compared.
    pub quantity: String,
    /// Unit of `real` and `simulated` (empty for ratios and counts).
    pub unit: String,
    /// Measured on the real capture.
    pub real: f64,
    /// Measured on the simulated capture.
    pub simulated: f64,
    /// `simulated / real`.
    pub ratio: f64,
    /// The criterion, in words (`"—"` for rows that only inform).
    pub criterion: String,
    /// Whether the criterion holds; `None` for rows that only inform.
    pub pass: Option<bool>,
}

/// The whole comparison: the table and the analyses behind it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// The reference-data folder used.
    pub reference_dir: PathBuf,
    /// Seed of the simulated cameras (units and noise).
    pub seed: u64,
    /// The table.
    pub rows: Vec<Row>,
    /// Checkerboard analysis of the Azure capture.
    pub azure_real: AmplitudeBias,
    /// Checkerboard analysis of the simulated capture.
    pub azure_simulated: AmplitudeBias,
    /// Mixed pixels on the ADI frame.
    pub adi_real: MixedPixelStats,
    /// Mixed pixels on the simulated person (`adi_person.toml`).
    pub adi_simulated: MixedPixelStats,
    /// Median foreground and background depth in the ADI frame's edge band, metres (the
    /// depths `adi_person.toml` reproduces).
    pub adi_real_band_depths_m: (f64, f64),
    /// Simulator-only runs that locate the causes of failed criteria.
    pub diagnostics: Vec<Diagnostic>,
}

/// A simulator-only number that helps explain a row (not a criterion).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    /// What was run and measured.
    pub what: String,
    /// The value.
    pub value: f64,
}

impl Comparison {
    /// Whether every criterion holds.
    pub fn all_pass(&self) -> bool {
        self.rows.iter().all(|r| r.pass != Some(false))
    }

    /// The table as Markdown.
    pub fn markdown(&self) -> String {
        let mut s = String::from(
            "| quantity | real | simulated | sim / real | criterion | result |\n|---|---:|---:|---:|---|---|\n",
        );
        for r in &self.rows {
            let unit = if r.unit.is_empty() { String::new() } else { format!(" {}", r.unit) };
            let result = match r.pass {
                Some(true) => "pass",
                Some(false) => "**FAIL**",
                None => "—",
            };
            s.push_str(&format!(
                "| {} | {}{unit} | {}{unit} | {:.2} | {} | {result} |\n",
                r.quantity,
                fmt(r.real),
                fmt(r.simulated),
                r.ratio,
                r.criterion
            ));
        }
        if !self.diagnostics.is_empty() {
            s.push_str("\nDiagnostics (simulator only, not criteria):\n\n");
            for d in &self.diagnostics {
                s.push_str(&format!("- {}: {}\n", d.what, fmt(d.value)));
            }
        }
        s
    }
}

/// Four significant digits at most, without exponent for the magnitudes in the table.
fn fmt(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.3}")
    } else {
        format!("{v:.4}")
    }
}

/// Runs both comparisons on the captures in `reference_dir` and renders with `seed`.
/// Deterministic: the same folder and seed give the same table on any machine and thread
/// count.
pub fn compare(reference_dir: &Path, seed: u64) -> Result<Comparison, TwinError> {
    reference_data::require(reference_dir)?;
    let azure_real = azure_real(reference_dir)?;
    let azure_simulated = azure_simulated(seed, AzureRender::CAPTURE)?;
    let (adi_real, adi_real_band_depths_m) = adi_real(reference_dir)?;
    let adi_simulated = raw_frame_mixed_pixels(ADI_SCENE, ADI_SCENE_PATH, seed, &MIXED_PIXEL_OPTIONS)?;
    let diagnostics = diagnostics(seed, &adi_simulated)?;
    let mut rows = Vec::new();
    let mm = |v: f64| v * 1e3;
    rows.push(within_factor(
        "Azure checkerboard: dark − bright depth offset",
        "mm",
        mm(azure_real.dark_minus_bright_m),
        mm(azure_simulated.dark_minus_bright_m),
        2.0,
        "same sign, within 2×",
    ));
    rows.push(within_factor(
        "Azure checkerboard: noise proxy dark / bright",
        "",
        azure_real.noise_ratio(),
        azure_simulated.noise_ratio(),
        2.0,
        "within 2×",
    ));
    rows.push(inform("Azure checkerboard: noise proxy, dark squares", "mm", mm(azure_real.noise_dark_m), mm(azure_simulated.noise_dark_m)));
    rows.push(inform(
        "Azure checkerboard: noise proxy, bright squares",
        "mm",
        mm(azure_real.noise_bright_m),
        mm(azure_simulated.noise_bright_m),
    ));
    rows.push(inform(
        "Azure checkerboard: amplitude dark / bright (scene input)",
        "",
        azure_real.amplitude_ratio,
        azure_simulated.amplitude_ratio,
    ));
    rows.push(inform(
        "Azure checkerboard: depth gradient down the rows at the centre (scene input, the board's tilt)",
        "mm/px",
        mm(azure_real.depth_gradient_m_per_px.1),
        mm(azure_simulated.depth_gradient_m_per_px.1),
    ));
    rows.push(inform(
        "Azure checkerboard: depth gradient along the columns at the centre",
        "mm/px",
        mm(azure_real.depth_gradient_m_per_px.0),
        mm(azure_simulated.depth_gradient_m_per_px.0),
    ));
    rows.push(inform(
        "Azure checkerboard: residual std after quadratic fit",
        "mm",
        mm(azure_real.residual_std_m),
        mm(azure_simulated.residual_std_m),
    ));
    rows.push(inform(
        "ADI edge band (5 px, jump > 0.3 m): mixed fraction",
        "",
        adi_real.fraction_in_band,
        adi_simulated.fraction_in_band,
    ));
    rows.push(within_factor(
        "ADI edge band: mixed pixels per pixel of edge length",
        "",
        adi_real.mixed_per_edge_pixel,
        adi_simulated.mixed_per_edge_pixel,
        10.0,
        "same order, within 10×",
    ));
    Ok(Comparison {
        reference_dir: reference_dir.to_owned(),
        seed,
        rows,
        azure_real,
        azure_simulated,
        adi_real,
        adi_simulated,
        adi_real_band_depths_m,
        diagnostics,
    })
}

/// Simulator-only runs that locate the causes of the gaps (no real counterpart).
fn diagnostics(seed: u64, adi_simulated: &MixedPixelStats) -> Result<Vec<Diagnostic>, TwinError> {
    let no_fpn = azure_simulated(
        seed,
        AzureRender {
            fixed_pattern: false,
            ..AzureRender::CAPTURE
        },
    )?;
    let shot_noise = azure_simulated(
        seed,
        AzureRender {
            frames: 1,
            round_to_mm: false,
            fixed_pattern: false,
            depth_shift_m: 0.0,
        },
    )?;
    let single_capture = azure_simulated(seed, AzureRender { frames: 1, ..AzureRender::CAPTURE })?;
    let shifted: Vec<(f64, AmplitudeBias)> = [0.25e-3, 0.5e-3, 0.75e-3]
        .into_iter()
        .map(|shift| azure_simulated(seed, AzureRender { depth_shift_m: shift, ..AzureRender::CAPTURE }).map(|a| (shift, a)))
        .collect::<Result<_, _>>()?;
    let small_step_options = MixedPixelOptions {
        min_jump_m: 0.03,
        ..MIXED_PIXEL_OPTIONS
    };
    let adi_box = raw_frame_mixed_pixels(ADI_BOX_SCENE, ADI_BOX_SCENE_PATH, seed, &MIXED_PIXEL_OPTIONS)?;
    let small_step = raw_frame_mixed_pixels(SMALL_STEP_SCENE, SMALL_STEP_SCENE_PATH, seed, &small_step_options)?;
    let mut out = vec![
        Diagnostic {
            what: format!("{AZURE_SCENE_PATH} with the fixed-pattern offsets off: noise proxy dark / bright"),
            value: no_fpn.noise_ratio(),
        },
        Diagnostic {
            what: format!("{AZURE_SCENE_PATH}, one capture (the collect tool's default -nc=1), rounded: noise proxy dark / bright"),
            value: single_capture.noise_ratio(),
        },
        Diagnostic {
            what: format!("{AZURE_SCENE_PATH} with the fixed-pattern offsets off: noise proxy bright, mm"),
            value: no_fpn.noise_bright_m * 1e3,
        },
        Diagnostic {
            what: format!("{AZURE_SCENE_PATH} with the fixed-pattern offsets off: dark − bright offset, mm"),
            value: no_fpn.dark_minus_bright_m * 1e3,
        },
        Diagnostic {
            what: format!(
                "{AZURE_SCENE_PATH}, one frame, no fixed pattern, no rounding (shot noise alone): noise proxy dark / bright"
            ),
            value: shot_noise.noise_ratio(),
        },
        Diagnostic {
            what: format!("{AZURE_SCENE_PATH}, one frame, no fixed pattern, no rounding: noise proxy bright, mm"),
            value: shot_noise.noise_bright_m * 1e3,
        },
        Diagnostic {
            what: format!("{ADI_SCENE_PATH}: edge-band pixels (of which mixed: {})", adi_simulated.mixed_pixels),
            value: adi_simulated.band_pixels as f64,
        },
        Diagnostic {
            what: format!(
                "{ADI_BOX_SCENE_PATH} (the same depths as a fronto-parallel box face, 12x brighter than the wall): mixed pixels per pixel of edge length"
            ),
            value: adi_box.mixed_per_edge_pixel,
        },
        Diagnostic {
            what: format!(
                "{SMALL_STEP_SCENE_PATH} (60 mm at 0.45 m, equal amplitudes), filter off, jump > 0.03 m: mixed pixels per pixel of edge length"
            ),
            value: small_step.mixed_per_edge_pixel,
        },
    ];
    out.extend(shifted.iter().map(|(shift, a)| Diagnostic {
        what: format!(
            "{AZURE_SCENE_PATH}, depths {:.2} mm farther before the rounding to mm: noise proxy dark / bright",
            shift * 1e3
        ),
        value: a.noise_ratio(),
    }));
    Ok(out)
}

fn within_factor(quantity: &str, unit: &str, real: f64, simulated: f64, factor: f64, criterion: &str) -> Row {
    let ratio = simulated / real;
    Row {
        quantity: quantity.into(),
        unit: unit.into(),
        real,
        simulated,
        ratio,
        criterion: criterion.into(),
        // A positive ratio is the same sign; NaN fails.
        pass: Some(ratio >= 1.0 / factor && ratio <= factor),
    }
}

fn inform(quantity: &str, unit: &str, real: f64, simulated: f64) -> Row {
    Row {
        quantity: quantity.into(),
        unit: unit.into(),
        real,
        simulated,
        ratio: simulated / real,
        criterion: "—".into(),
        pass: None,
    }
}

fn analyse_board(depth_m: &Image<f64>, amplitude: &Image<f64>, what: String) -> Result<AmplitudeBias, TwinError> {
    let roi = Roi::centred(depth_m.width, depth_m.height, AZURE_ROI_PX.0, AZURE_ROI_PX.1);
    amplitude_bias::analyse(depth_m, amplitude, roi, AZURE_EROSION_PX)
        .map_err(|source| TwinError::AmplitudeBias { what, source })
}

/// The Azure capture: `collect_depth16-0.png` with its co-registered `collect_ir16-0.png`.
fn azure_real(dir: &Path) -> Result<AmplitudeBias, TwinError> {
    let folder = dir.join("azure-kinect-plane");
    let depth_path = folder.join("collect_depth16-0.png");
    let depth = reference_data::read_azure_depth(&depth_path)?;
    let ir = reference_data::read_azure_ir(&folder.join("collect_ir16-0.png"))?;
    analyse_board(&depth, &ir, depth_path.display().to_string())
}

fn scene_error(scene: &'static str) -> impl Fn(TofError) -> TwinError {
    move |source| TwinError::Scene { scene, source }
}

/// How the checkerboard is rendered: as the capture was ([`AzureRender::CAPTURE`]) or
/// with parts left out for a diagnostic.
#[derive(Debug, Clone, Copy)]
struct AzureRender {
    frames: usize,
    round_to_mm: bool,
    fixed_pattern: bool,
    /// Added to the mean depth before rounding, metres: the board moved along the axis by
    /// a fraction of the rounding step (the analysis removes the plane, so only where the
    /// classes' depths fall within their millimetre changes).
    depth_shift_m: f64,
}

impl AzureRender {
    const CAPTURE: Self = Self {
        frames: AZURE_FRAMES,
        round_to_mm: true,
        fixed_pattern: true,
        depth_shift_m: 0.0,
    };
}

/// The simulated checkerboard: mean depth of [`AZURE_FRAMES`] frames, rounded to whole
/// millimetres, and mean intensity.
fn azure_simulated(seed: u64, capture: AzureRender) -> Result<AmplitudeBias, TwinError> {
    let err = scene_error(AZURE_SCENE_PATH);
    let description = SceneFile::parse(AZURE_SCENE, Path::new(AZURE_SCENE_PATH))
        .map_err(TwinError::SceneFile)?
        .build()
        .map_err(&err)?;
    let mut config = description.camera.clone();
    if !capture.fixed_pattern {
        config.systematic.fixed_pattern_sigma_m = 0.0;
    }
    let camera = Camera::new(config, sub_seed(seed, "validate.azure.camera_unit")).map_err(&err)?;
    let scene = description.scene().map_err(&err)?;
    let acquisition = camera
        .acquire(
            &scene,
            &description.world_from_camera,
            capture.frames,
            &description.thermal,
            sub_seed(seed, "validate.azure.noise"),
        )
        .map_err(&err)?;
    let (w, h) = (acquisition.meta.width as usize, acquisition.meta.height as usize);
    let depth = Image {
        width: w,
        height: h,
        data: acquisition
            .mean_depth_m()
            .iter()
            .map(|&d| {
                let d = f64::from(d) + capture.depth_shift_m;
                if capture.round_to_mm { (d / AZURE_DEPTH_STEP_M).round() * AZURE_DEPTH_STEP_M } else { d }
            })
            .collect(),
    };
    let intensity = Image {
        width: w,
        height: h,
        data: acquisition.mean_intensity().iter().map(|&v| f64::from(v)).collect(),
    };
    analyse_board(&depth, &intensity, format!("the render of {AZURE_SCENE_PATH}"))
}

/// The ADI frame `frame_mode3.bin`, and the median foreground and background depth in its
/// edge band.
fn adi_real(dir: &Path) -> Result<(MixedPixelStats, (f64, f64)), TwinError> {
    let path = dir.join("adi-adtf3175-frames").join("frame_mode3.bin");
    let frame = reference_data::read_adi_frame(&path)?;
    let stats = mixed_pixels::measure(&frame.depth_m, &frame.active_brightness, &MIXED_PIXEL_OPTIONS)
        .ok_or_else(|| TwinError::NoEdge(path.display().to_string()))?;
    let depths = mixed_pixels::band_depths(&frame.depth_m, &frame.active_brightness, &MIXED_PIXEL_OPTIONS);
    Ok((stats, depths))
}

/// One raw frame of a simulated scene with depth edges (flying-pixel filter off), measured
/// with `options`.
fn raw_frame_mixed_pixels(
    text: &str,
    path: &'static str,
    seed: u64,
    options: &MixedPixelOptions,
) -> Result<MixedPixelStats, TwinError> {
    let err = scene_error(path);
    let description = SceneFile::parse(text, Path::new(path))
        .map_err(TwinError::SceneFile)?
        .build()
        .map_err(&err)?;
    let mut config = description.camera.clone();
    config.driver.flying_pixels_removal_enable = false;
    let camera = Camera::new(config, sub_seed(seed, "validate.adi.camera_unit")).map_err(&err)?;
    let scene = description.scene().map_err(&err)?;
    let acquisition = camera
        .acquire(&scene, &description.world_from_camera, 1, &description.thermal, sub_seed(seed, "validate.adi.noise"))
        .map_err(&err)?;
    let (w, h) = (acquisition.meta.width as usize, acquisition.meta.height as usize);
    let (scale, offset) = (acquisition.meta.depth_scale_m_per_count, acquisition.meta.depth_offset_m);
    let frame = acquisition.frames.first().ok_or_else(|| TwinError::NoEdge(format!("the render of {path} (no frame)")))?;
    let depth = Image {
        width: w,
        height: h,
        data: frame
            .depth_c16
            .iter()
            .map(|&c| if c == 0 { f64::NAN } else { f64::from(c) * scale + offset })
            .collect(),
    };
    let intensity = Image {
        width: w,
        height: h,
        data: frame.intensity.iter().map(|&v| f64::from(v)).collect(),
    };
    mixed_pixels::measure(&depth, &intensity, options).ok_or_else(|| TwinError::NoEdge(format!("the render of {path}")))
}
