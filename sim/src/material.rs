//! The material on the mould: the true per-cell state and the mix parameters.
//!
//! [`MaterialState`] owns the [`Mould`] and a [`TrueState`]: per-cell layer thickness of GFRC
//! and concrete (vertical, metres, all deposited mass including lumps, ridges and run-off),
//! the micro-texture of the top surface, and the surface condition fields that the tools
//! change (compaction, fibre exposure, voids, tool marks, torn surface, finish) with the
//! times that drive open time and wetness. The tools are in [`crate::deposition`],
//! [`crate::compaction`] and [`crate::trowel`]; the visible surface is
//! [`MaterialState::surface`] in the `appearance` module.
//!
//! *Surface condition fields describe the top ~`surface_memory_depth_m` of material*: a new
//! deposit of thickness `d` replaces a fraction `1 - exp(-d / depth)` of them by the as-sprayed
//! values (assumption: a thin, exponentially weighted skin decides what is seen and felt).

use rayon::prelude::*;
use serde::Deserialize;

use crate::error::{ProcessError, check_range};
use crate::maths::ErfTable;
use crate::noise::Fbm;
use crate::rng::mix64;
use crate::grid::GridSpec;
use crate::mould::Mould;
use crate::tool_path::TimedPose;

/// Standard gravity, m/s^2.
const G_M_PER_S2: f64 = 9.81;

/// A material layer of the product.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layer {
    /// The glass-fibre-reinforced concrete face layer (step I, compacted in step II).
    Gfrc,
    /// The concrete back-up layer (step III, trowelled in step IV).
    Concrete,
}

/// Physical and as-sprayed properties of one layer's mix.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LayerMaterial {
    /// Fresh density, kg/m^3.
    pub density_kg_per_m3: f64,
    /// Rebound fraction at normal incidence.
    pub rebound_normal: f64,
    /// Rebound fraction extrapolated to grazing incidence (90 deg); rebound rises with
    /// `sin^2` of the incidence angle between the two.
    pub rebound_grazing: f64,
    /// Bingham yield stress of the fresh mix, Pa: a fresh layer flows down a slope `theta`
    /// where its normal thickness exceeds `yield / (density * g * sin theta)`.
    pub yield_stress_pa: f64,
    /// Diffuse reflectance of the dry surface at the ToF wavelength (850 nm class).
    pub dry_albedo: f64,
    /// Water-film coverage right after application, `[0, 1]`.
    pub water_film: f64,
    /// RMS height of the as-sprayed micro-texture at the nominal stand-off, metres.
    pub spray_rq_m: f64,
    /// Correlation length (coarsest noise lattice) of the as-sprayed micro-texture, metres.
    pub spray_texture_scale_m: f64,
    /// Fraction of the as-sprayed surface showing fibres, `[0, 1]`.
    pub sprayed_fibre_exposure: f64,
    /// Layer thickness below which the fibres are not covered and print through, metres (0:
    /// the layer has no fibres). Fibres of spray-up GFRC lie flat in the plane of the layer;
    /// where less than this covers the face, the exposed fraction of a fresh skin rises
    /// linearly from `sprayed_fibre_exposure` (at this thickness) to 1 (at none). GFRC default
    /// 4 mm: the fibre-free mist coat that keeps fibres off the face is 3–5 mm thick (PCI
    /// MNL-130; fibre show-through where it is thinner); linearity is an assumption.
    pub fibre_print_through_m: f64,
    /// Open-pore area fraction of the as-sprayed surface, `[0, 1]`.
    pub sprayed_voids: f64,
    /// Degree of compaction of the as-sprayed layer, `[0, 1]` (1 = fully compacted).
    pub sprayed_compaction: f64,
    /// Relative thickness lost between compaction 0 and 1 (air expelled), `[0, 0.5]`.
    pub compaction_shrinkage: f64,
    /// Exponent `k` of the stand-off effect: as-sprayed roughness and voids scale with
    /// `(standoff / nominal)^k` and compaction with its inverse (particles arrive slower).
    pub standoff_exponent: f64,
}

impl LayerMaterial {
    /// The yield depth `tau_y / (rho g)`, metres: the depth of fresh mix whose weight shears
    /// its base at the yield stress. A layer deeper than `d_c / sin(theta)` flows down a slope
    /// `theta` (see `runoff`), and a heap of paste slumps to the plastic-heap profile
    /// `h^2 = 2 d_c x` at distance `x` from its edge (see `trowel`).
    pub fn yield_depth_m(&self) -> f64 {
        self.yield_stress_pa / (self.density_kg_per_m3 * G_M_PER_S2)
    }

    /// Defaults for a sprayed GFRC premix (see the crate README for sources and assumptions).
    pub fn gfrc() -> Self {
        Self {
            density_kg_per_m3: 2000.0,
            rebound_normal: 0.10,
            rebound_grazing: 0.40,
            yield_stress_pa: 400.0,
            dry_albedo: 0.45,
            water_film: 0.8,
            spray_rq_m: 0.35e-3,
            spray_texture_scale_m: 4e-3,
            sprayed_fibre_exposure: 0.30,
            fibre_print_through_m: 4e-3,
            sprayed_voids: 0.08,
            sprayed_compaction: 0.5,
            compaction_shrinkage: 0.10,
            standoff_exponent: 1.0,
        }
    }

    /// Defaults for a sprayed (wet-mix) concrete back-up layer.
    pub fn concrete() -> Self {
        Self {
            density_kg_per_m3: 2300.0,
            rebound_normal: 0.10,
            rebound_grazing: 0.40,
            yield_stress_pa: 600.0,
            dry_albedo: 0.40,
            water_film: 0.9,
            spray_rq_m: 0.45e-3,
            spray_texture_scale_m: 5e-3,
            sprayed_fibre_exposure: 0.0,
            fibre_print_through_m: 0.0,
            sprayed_voids: 0.06,
            sprayed_compaction: 0.6,
            compaction_shrinkage: 0.08,
            standoff_exponent: 1.0,
        }
    }

    fn validate(&self, p: LayerParamNames) -> Result<(), ProcessError> {
        check_range(p.density, self.density_kg_per_m3, 1000.0, 3500.0, "[1000, 3500] kg/m^3")?;
        check_range(p.rebound_normal, self.rebound_normal, 0.0, 0.6, "[0, 0.6]")?;
        check_range(p.rebound_grazing, self.rebound_grazing, self.rebound_normal, 0.95, "[rebound_normal, 0.95]")?;
        check_range(p.yield_stress, self.yield_stress_pa, 1.0, 1e5, "[1, 100000] Pa")?;
        check_range(p.dry_albedo, self.dry_albedo, 0.01, 1.0, "[0.01, 1]")?;
        check_range(p.water_film, self.water_film, 0.0, 1.0, "[0, 1]")?;
        check_range(p.spray_rq, self.spray_rq_m, 0.0, 5e-3, "[0, 0.005] m")?;
        check_range(p.spray_scale, self.spray_texture_scale_m, 1e-4, 0.1, "[0.0001, 0.1] m")?;
        check_range(p.fibre, self.sprayed_fibre_exposure, 0.0, 1.0, "[0, 1]")?;
        check_range(p.print_through, self.fibre_print_through_m, 0.0, 0.05, "[0, 0.05] m")?;
        check_range(p.voids, self.sprayed_voids, 0.0, 1.0, "[0, 1]")?;
        check_range(p.compaction, self.sprayed_compaction, 0.0, 1.0, "[0, 1]")?;
        check_range(p.shrinkage, self.compaction_shrinkage, 0.0, 0.5, "[0, 0.5]")?;
        check_range(p.standoff_exponent, self.standoff_exponent, 0.0, 4.0, "[0, 4]")?;
        Ok(())
    }
}

struct LayerParamNames {
    density: &'static str,
    rebound_normal: &'static str,
    rebound_grazing: &'static str,
    yield_stress: &'static str,
    dry_albedo: &'static str,
    water_film: &'static str,
    spray_rq: &'static str,
    spray_scale: &'static str,
    fibre: &'static str,
    print_through: &'static str,
    voids: &'static str,
    compaction: &'static str,
    shrinkage: &'static str,
    standoff_exponent: &'static str,
}

macro_rules! layer_names {
    ($layer:literal) => {
        LayerParamNames {
            density: concat!("material.", $layer, ".density_kg_per_m3"),
            rebound_normal: concat!("material.", $layer, ".rebound_normal"),
            rebound_grazing: concat!("material.", $layer, ".rebound_grazing"),
            yield_stress: concat!("material.", $layer, ".yield_stress_pa"),
            dry_albedo: concat!("material.", $layer, ".dry_albedo"),
            water_film: concat!("material.", $layer, ".water_film"),
            spray_rq: concat!("material.", $layer, ".spray_rq_m"),
            spray_scale: concat!("material.", $layer, ".spray_texture_scale_m"),
            fibre: concat!("material.", $layer, ".sprayed_fibre_exposure"),
            print_through: concat!("material.", $layer, ".fibre_print_through_m"),
            voids: concat!("material.", $layer, ".sprayed_voids"),
            compaction: concat!("material.", $layer, ".sprayed_compaction"),
            shrinkage: concat!("material.", $layer, ".compaction_shrinkage"),
            standoff_exponent: concat!("material.", $layer, ".standoff_exponent"),
        }
    };
}

impl Default for LayerMaterial {
    fn default() -> Self {
        Self::gfrc()
    }
}

/// The mix and surface-appearance parameters shared by all operators.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MaterialConfig {
    /// The GFRC face layer.
    pub gfrc: LayerMaterial,
    /// The concrete back-up layer.
    pub concrete: LayerMaterial,
    /// Open time of the mix, seconds after a cell's first deposit of its top layer: older
    /// material no longer responds to the roller or the trowel.
    pub open_time_s: f64,
    /// Fraction of the open time after which working the material does harm (fibres pulled
    /// out by the roller, torn surface under the trowel), `[0, 1]`.
    pub late_work_fraction: f64,
    /// Depth of the surface skin whose condition is seen and felt, metres.
    pub surface_memory_depth_m: f64,
    /// Time constant of the water film's decay after wetting, seconds.
    pub water_film_time_constant_s: f64,
    /// Time constant of surface moisture (darkening) after wetting, seconds.
    pub moisture_time_constant_s: f64,
    /// Relative albedo loss of a fully moist surface (`albedo = dry * (1 - wet_darkening * m)`).
    pub wet_darkening: f64,
    /// Diffuse reflectance of the bare mould (oiled form face).
    pub mould_albedo: f64,
    /// Diffuse reflectance of exposed glass fibres.
    pub fibre_albedo: f64,
    /// Height by which exposed fibre bundles stand proud of the surface, metres.
    pub fibre_relief_m: f64,
    /// Size (noise lattice) of exposed fibre spots, metres.
    pub fibre_scale_m: f64,
    /// Depth of open pores, metres.
    pub pore_depth_m: f64,
    /// Size (noise lattice) of open pores, metres.
    pub pore_scale_m: f64,
    /// Relative albedo loss inside a pore (shadowing), `[0, 1]`.
    pub pore_darkening: f64,
    /// Relative RMS of the albedo speckle of the paste (sand, cement grains), `[0, 0.5]`.
    pub albedo_noise: f64,
    /// Size (noise lattice) of the albedo speckle, metres.
    pub albedo_noise_scale_m: f64,
    /// Thickness below which a layer counts as absent, metres.
    pub min_layer_m: f64,
}

impl Default for MaterialConfig {
    fn default() -> Self {
        Self {
            gfrc: LayerMaterial::gfrc(),
            concrete: LayerMaterial::concrete(),
            open_time_s: 1800.0,
            late_work_fraction: 0.75,
            surface_memory_depth_m: 1e-3,
            water_film_time_constant_s: 900.0,
            moisture_time_constant_s: 7200.0,
            wet_darkening: 0.4,
            mould_albedo: 0.30,
            fibre_albedo: 0.70,
            fibre_relief_m: 0.15e-3,
            fibre_scale_m: 1.0e-3,
            pore_depth_m: 0.8e-3,
            pore_scale_m: 1.5e-3,
            pore_darkening: 0.3,
            albedo_noise: 0.04,
            albedo_noise_scale_m: 2e-3,
            min_layer_m: 1e-4,
        }
    }
}

impl MaterialConfig {
    /// Checks every parameter against its valid range.
    pub fn validate(&self) -> Result<(), ProcessError> {
        self.gfrc.validate(layer_names!("gfrc"))?;
        self.concrete.validate(layer_names!("concrete"))?;
        check_range("material.open_time_s", self.open_time_s, 1.0, 86_400.0, "[1, 86400] s")?;
        check_range("material.late_work_fraction", self.late_work_fraction, 0.0, 1.0, "[0, 1]")?;
        check_range("material.surface_memory_depth_m", self.surface_memory_depth_m, 1e-5, 0.01, "[0.00001, 0.01] m")?;
        check_range("material.water_film_time_constant_s", self.water_film_time_constant_s, 1.0, 1e6, "[1, 1e6] s")?;
        check_range("material.moisture_time_constant_s", self.moisture_time_constant_s, 1.0, 1e7, "[1, 1e7] s")?;
        check_range("material.wet_darkening", self.wet_darkening, 0.0, 0.9, "[0, 0.9]")?;
        check_range("material.mould_albedo", self.mould_albedo, 0.01, 1.0, "[0.01, 1]")?;
        check_range("material.fibre_albedo", self.fibre_albedo, 0.01, 1.0, "[0.01, 1]")?;
        check_range("material.fibre_relief_m", self.fibre_relief_m, 0.0, 2e-3, "[0, 0.002] m")?;
        check_range("material.fibre_scale_m", self.fibre_scale_m, 1e-4, 0.02, "[0.0001, 0.02] m")?;
        check_range("material.pore_depth_m", self.pore_depth_m, 0.0, 5e-3, "[0, 0.005] m")?;
        check_range("material.pore_scale_m", self.pore_scale_m, 1e-4, 0.02, "[0.0001, 0.02] m")?;
        check_range("material.pore_darkening", self.pore_darkening, 0.0, 1.0, "[0, 1]")?;
        check_range("material.albedo_noise", self.albedo_noise, 0.0, 0.5, "[0, 0.5]")?;
        check_range("material.albedo_noise_scale_m", self.albedo_noise_scale_m, 1e-4, 0.05, "[0.0001, 0.05] m")?;
        check_range("material.min_layer_m", self.min_layer_m, 1e-6, 1e-3, "[0.000001, 0.001] m")?;
        Ok(())
    }

    /// The properties of `layer`.
    pub fn layer(&self, layer: Layer) -> &LayerMaterial {
        match layer {
            Layer::Gfrc => &self.gfrc,
            Layer::Concrete => &self.concrete,
        }
    }
}

/// The true per-cell state: the ground truth that scenarios score the GFS against.
///
/// Every field has one value per grid cell (row-major, cell id `iy * nx + ix`). Thickness is
/// vertical (along world z); [`crate::design::DesignModel::thickness_cosines`] converts it
/// to the design's thickness direction.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueState {
    /// GFRC layer thickness, metres (vertical, including lumps and trowel ridges).
    pub gfrc_m: Vec<f32>,
    /// Concrete layer thickness, metres (vertical).
    pub concrete_m: Vec<f32>,
    /// Micro-relief of the top surface, metres (zero-mean, carries no mass): spray texture,
    /// roller ribs and edge marks, trowel chatter, tears.
    pub texture_m: Vec<f32>,
    /// Degree of compaction of the top layer's skin, `[0, 1]`.
    pub compaction: Vec<f32>,
    /// Fraction of the surface showing glass fibres, `[0, 1]`.
    pub fibre_exposure: Vec<f32>,
    /// Open-pore area fraction of the surface, `[0, 1]`.
    pub voids: Vec<f32>,
    /// Height of sprayed lumps (clumps) standing on the surface, metres (record; the lump's
    /// mass is in the layer thickness).
    pub clump_m: Vec<f32>,
    /// Height of tool marks (roller edge marks and ribs, trowel ridges and chatter), metres
    /// (record of what the tools left).
    pub mark_m: Vec<f32>,
    /// Torn-surface severity from trowelling stiff material, `[0, 1]`.
    pub torn: Vec<f32>,
    /// Degree of trowel finish, `[0, 1]`.
    pub finish: Vec<f32>,
    /// Time of the first GFRC deposit, seconds (valid where there is GFRC).
    pub gfrc_time_s: Vec<f32>,
    /// Time of the first concrete deposit, seconds (valid where there is concrete).
    pub concrete_time_s: Vec<f32>,
    /// Time of the last wetting (deposit or trowel pass), seconds.
    pub wet_time_s: Vec<f32>,
}

impl TrueState {
    fn new(n: usize) -> Self {
        let z = || vec![0.0f32; n];
        Self {
            gfrc_m: z(),
            concrete_m: z(),
            texture_m: z(),
            compaction: z(),
            fibre_exposure: z(),
            voids: z(),
            clump_m: z(),
            mark_m: z(),
            torn: z(),
            finish: z(),
            gfrc_time_s: z(),
            concrete_time_s: z(),
            wet_time_s: z(),
        }
    }

    /// Thickness of `layer` at cell `i`, mutable.
    pub(crate) fn thickness_mut(&mut self, layer: Layer, i: usize) -> &mut f32 {
        match layer {
            Layer::Gfrc => &mut self.gfrc_m[i],
            Layer::Concrete => &mut self.concrete_m[i],
        }
    }

    /// Thickness field of `layer`.
    pub fn thickness(&self, layer: Layer) -> &[f32] {
        match layer {
            Layer::Gfrc => &self.gfrc_m,
            Layer::Concrete => &self.concrete_m,
        }
    }
}

/// The mould with the material on it, and the clock.
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialState {
    mould: Mould,
    config: MaterialConfig,
    now_s: f64,
    patterns: Patterns,
    pub(crate) truth: TrueState,
}

/// The fixed fine patterns of the surface (a property of the panel, drawn once): for pores and
/// fibre spots the rank of a smooth noise field as a fraction of `u16::MAX` (a cell shows a
/// pore where its rank is below its void fraction), and the paste speckle (unit variance).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Patterns {
    pub(crate) pore_rank: Vec<u16>,
    pub(crate) fibre_rank: Vec<u16>,
    pub(crate) speckle: Vec<f32>,
}

impl Patterns {
    fn new(grid: &GridSpec, config: &MaterialConfig, seed: u64) -> Self {
        let pores = Fbm::new(mix64(seed ^ 1), config.pore_scale_m, 2);
        let fibres = Fbm::new(mix64(seed ^ 2), config.fibre_scale_m, 2);
        let speckle = Fbm::new(mix64(seed ^ 3), config.albedo_noise_scale_m, 2);
        let cdf = ErfTable::new();
        let rank = |v: f32| (cdf.normal_cdf(v) * f32::from(u16::MAX)).round() as u16;
        let n = grid.len();
        let (mut pore_rank, mut fibre_rank, mut speck) = (vec![0u16; n], vec![0u16; n], vec![0.0f32; n]);
        pore_rank
            .par_chunks_mut(grid.nx)
            .zip(fibre_rank.par_chunks_mut(grid.nx))
            .zip(speck.par_chunks_mut(grid.nx))
            .enumerate()
            .for_each(|(iy, ((p, f), sp))| {
                let y = grid.y_m(iy);
                for ix in 0..grid.nx {
                    let x = grid.x_m(ix);
                    p[ix] = rank(pores.at(x, y));
                    f[ix] = rank(fibres.at(x, y));
                    sp[ix] = speckle.at(x, y);
                }
            });
        Self {
            pore_rank,
            fibre_rank,
            speckle: speck,
        }
    }
}

impl MaterialState {
    /// An empty mould at time `start_s`. `pattern_seed` seeds the fixed fine patterns of
    /// pores, fibres and paste speckle (derive it with [`crate::rng::sub_seed`]).
    pub fn new(mould: Mould, config: MaterialConfig, start_s: f64, pattern_seed: u64) -> Result<Self, ProcessError> {
        config.validate()?;
        check_range("material.start_s", start_s, 0.0, 1e7, "[0, 1e7] s")?;
        let n = mould.grid().len();
        let patterns = Patterns::new(mould.grid(), &config, pattern_seed);
        Ok(Self {
            mould,
            config,
            now_s: start_s,
            patterns,
            truth: TrueState::new(n),
        })
    }

    /// The mould.
    pub fn mould(&self) -> &Mould {
        &self.mould
    }

    /// The grid (the mould's).
    pub fn grid(&self) -> &GridSpec {
        self.mould.grid()
    }

    /// The mix and appearance parameters.
    pub fn config(&self) -> &MaterialConfig {
        &self.config
    }

    /// The true per-cell state (ground truth).
    pub fn truth(&self) -> &TrueState {
        &self.truth
    }

    /// The material clock, seconds: the end time of the last operation or
    /// [`MaterialState::advance_to`].
    pub fn now_s(&self) -> f64 {
        self.now_s
    }

    /// Moves the clock forward to `time_s` (waiting: the material ages, dries and sets).
    pub fn advance_to(&mut self, time_s: f64) -> Result<(), ProcessError> {
        if !(time_s.is_finite() && time_s >= self.now_s) {
            return Err(ProcessError::Parameter {
                name: "time_s",
                value: time_s,
                valid: "finite and not before the material clock",
            });
        }
        self.now_s = time_s;
        Ok(())
    }

    /// Vertical thickness of `layer` at every cell, metres.
    pub fn thickness_m(&self, layer: Layer) -> &[f32] {
        self.truth.thickness(layer)
    }

    /// The top layer at cell `i`, if any material is there.
    pub fn top_layer(&self, i: usize) -> Option<Layer> {
        let min = self.config.min_layer_m as f32;
        if self.truth.concrete_m[i] > min {
            Some(Layer::Concrete)
        } else if self.truth.gfrc_m[i] > min {
            Some(Layer::Gfrc)
        } else {
            None
        }
    }

    /// Age of the top layer at cell `i` at `time_s` (since its first deposit), if any.
    pub fn top_age_s(&self, i: usize, time_s: f64) -> Option<f64> {
        self.top_layer(i).map(|l| {
            let t0 = match l {
                Layer::Gfrc => self.truth.gfrc_time_s[i],
                Layer::Concrete => self.truth.concrete_time_s[i],
            };
            time_s - f64::from(t0)
        })
    }

    /// Age of the top layer at cell `i` at `time_s` as a fraction of the open time (infinite
    /// where there is no material).
    pub(crate) fn age_fraction(&self, i: usize, time_s: f64) -> f64 {
        self.top_age_s(i, time_s).map_or(f64::INFINITY, |a| a / self.config.open_time_s)
    }

    /// Fraction of the cells with material whose top layer has passed its open time at
    /// `time_s` (0 if there is no material): 1 means nothing can be worked any more.
    pub fn set_fraction(&self, time_s: f64) -> f64 {
        let (mut with, mut set) = (0usize, 0usize);
        for i in 0..self.grid().len() {
            if let Some(age) = self.top_age_s(i, time_s) {
                with += 1;
                if age > self.config.open_time_s {
                    set += 1;
                }
            }
        }
        if with == 0 { 0.0 } else { set as f64 / with as f64 }
    }

    /// Smooth surface height at cell `i` (mould + layers), metres above the grid datum.
    pub(crate) fn smooth_height(&self, i: usize) -> f32 {
        self.mould.height_m()[i] + self.truth.gfrc_m[i] + self.truth.concrete_m[i]
    }

    /// Surface height with micro-relief at cell `i`, metres above the grid datum.
    pub(crate) fn relief_height(&self, i: usize) -> f32 {
        self.smooth_height(i) + self.truth.texture_m[i]
    }

    /// Height that bears a pressing tool at cell `i`: the smooth surface without lumps (the
    /// micro-texture and lumps are soft and squashed), metres above the grid datum.
    pub(crate) fn support_height(&self, i: usize) -> f32 {
        self.smooth_height(i) - self.truth.clump_m[i]
    }

    /// The fixed fine surface patterns.
    pub(crate) fn patterns(&self) -> &Patterns {
        &self.patterns
    }

    /// Checks that a path starts at or after the clock.
    pub(crate) fn check_path_start(&self, poses: &[TimedPose]) -> Result<(), ProcessError> {
        let Some(first) = poses.first() else {
            return Err(ProcessError::TooFewPoses { len: 0 });
        };
        if first.time_s < self.now_s {
            return Err(ProcessError::BeforeClock {
                time_s: first.time_s,
                now_s: self.now_s,
            });
        }
        Ok(())
    }

    /// Moves the clock to the end of a path that has been applied.
    pub(crate) fn finish_path(&mut self, poses: &[TimedPose]) {
        if let Some(last) = poses.last() {
            self.now_s = self.now_s.max(last.time_s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn config_parses_with_defaults_and_rejects_unknown_keys() {
        let c: MaterialConfig = toml::from_str("open_time_s = 1200.0\n[gfrc]\ndry_albedo = 0.5\n").expect("parse");
        assert_eq!(c.open_time_s, 1200.0);
        assert_eq!(c.gfrc.dry_albedo, 0.5);
        assert_eq!(c.gfrc.density_kg_per_m3, 2000.0);
        assert!(toml::from_str::<MaterialConfig>("open_time = 3.0").is_err());
        let bad = MaterialConfig {
            open_time_s: -5.0,
            ..Default::default()
        };
        let e = bad.validate().expect_err("negative open time");
        assert!(e.to_string().contains("material.open_time_s"), "{e}");
        let mut bad = MaterialConfig::default();
        bad.concrete.rebound_grazing = 0.05;
        let e = bad.validate().expect_err("grazing below normal");
        assert!(e.to_string().contains("material.concrete.rebound_grazing"), "{e}");
    }

    #[test]
    fn clock_only_moves_forward() {
        let g = GridSpec::centred(Vector3::zeros(), [0.01, 0.01], 0.001).expect("grid");
        let mut s = MaterialState::new(Mould::flat(g), MaterialConfig::default(), 10.0, 1).expect("state");
        assert!(s.advance_to(5.0).is_err());
        s.advance_to(20.0).expect("forward");
        assert_eq!(s.now_s(), 20.0);
        assert_eq!(s.set_fraction(1e6), 0.0, "no material, nothing set");
    }
}
