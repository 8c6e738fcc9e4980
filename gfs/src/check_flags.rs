//! The flags of the part checks `gfs thickness` and `gfs surface`, in their units
//! (millimetres, degrees), and the library settings they stand for, both ways.
//!
//! The commands parse these flags into settings ([`ThicknessFlags::settings`],
//! [`SurfaceFlags::settings`]). A cell that ran a check through the library writes down the
//! command that redoes it ([`ThicknessFlags::for_settings`], then [`ThicknessFlags::args`]),
//! so that anyone can redo its checks from its files alone. Going back is exact or an
//! error: each flag gets a decimal value that converts to the very number the check used,
//! bit for bit, and settings that no flag can express (a fusion or averaging parameter the
//! commands leave at its default) are refused rather than approximated.
//!
//! Lengths and areas are given in millimetres ([`Millimetres`], [`SquareMillimetres`])
//! and read by moving the decimal point, not by multiplying by 1e-3: `68.2` mm is the
//! double nearest 0.0682 m, as a scenario file's `0.0682` is, and every length in metres
//! has a millimetre text that reads back to it. A product with 1e-3 has none for 2.3 % of
//! lengths (4.3 % of areas with 1e-6): no double `x` gives `x * 1e-3` equal to them
//! (200 000 values each, log-uniform over 0.1 mm – 1 m and 0.1 mm² – 0.1 m², 2026-12-25).

use thiserror::Error;

use crate::acquisition::AcquisitionConfig;
use crate::deposition::{DepositionError, NozzleLimits};
use crate::fusion::FusionConfig;
use crate::quality::QualityOptions;
use crate::scan::LoadOptions;
use crate::thickness::ThicknessConfig;

/// Errors of the flags, and of writing settings as flags.
#[derive(Debug, Error)]
pub enum FlagError {
    /// A flag's value is out of its range.
    #[error("{flag} {value} {rule}")]
    Invalid {
        /// The flag.
        flag: &'static str,
        /// Its value, as the flag gives it.
        value: String,
        /// What it must be.
        rule: &'static str,
    },
    /// A setting is not a finite number, which no flag gives.
    #[error("{flag}: the check's value {value} is not a finite number")]
    NotFinite {
        /// The flag.
        flag: &'static str,
        /// The setting.
        value: f64,
    },
    /// The thresholds are not ordered.
    #[error("--low {low} mm must be below --high {high} mm")]
    Band {
        /// `--low`.
        low: Millimetres,
        /// `--high`.
        high: Millimetres,
    },
    /// The nozzle limits are not a nozzle's.
    #[error("the nozzle limits (--nozzle-standoff-mm {standoff}, --nozzle-max-speed-mm-s {speed}, --line-spacing-mm {spacing}): {cause}")]
    Nozzle {
        /// `--nozzle-standoff-mm`.
        standoff: Millimetres,
        /// `--nozzle-max-speed-mm-s`.
        speed: Millimetres,
        /// `--line-spacing-mm`.
        spacing: Millimetres,
        /// Why.
        cause: DepositionError,
    },
    /// No value of an angle flag converts to the setting exactly.
    #[error("{flag}: no value in degrees converts exactly to the check's {value} rad")]
    Inexact {
        /// The flag.
        flag: &'static str,
        /// The setting, in the library's units.
        value: f64,
    },
    /// Settings differ from the commands' defaults where no flag sets them.
    #[error("the check's {what} differ from the defaults of the gfs commands, which have no flag for them")]
    Unexpressible {
        /// Which settings.
        what: &'static str,
    },
}

/// A quantity given on the command line in a unit of `10^-E` of its SI unit and held in
/// SI: the decimal text is read with its point moved `E` places (`"68.2"` with `E = 3` is
/// the double nearest 0.0682), and printed the same way back, so that text and value
/// round-trip bit for bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaled<const E: i32> {
    /// The value in SI units.
    pub si: f64,
}

/// A length in millimetres on the command line, metres inside.
pub type Millimetres = Scaled<3>;
/// An area in square millimetres on the command line, square metres inside.
pub type SquareMillimetres = Scaled<6>;

impl<const E: i32> Scaled<E> {
    /// The flag value of `si`, or an error if it is not finite (no text gives it).
    pub fn from_si(flag: &'static str, si: f64) -> Result<Self, FlagError> {
        if si.is_finite() { Ok(Self { si }) } else { Err(FlagError::NotFinite { flag, value: si }) }
    }
}

impl<const E: i32> std::str::FromStr for Scaled<E> {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let t = text.trim();
        let invalid = || format!("`{text}` is not a number");
        // Non-finite values are read as they are, for the range check to name them.
        if let Ok(v) = t.parse::<f64>()
            && !v.is_finite()
        {
            return Ok(Self { si: v });
        }
        let (mantissa, exponent) = match t.split_once(['e', 'E']) {
            Some((m, e)) => (m, e.parse::<i32>().map_err(|_| invalid())?),
            None => (t, 0),
        };
        let digits = mantissa.strip_prefix(['-', '+']).unwrap_or(mantissa);
        if !digits.chars().any(|c| c.is_ascii_digit()) || digits.chars().any(|c| !(c.is_ascii_digit() || c == '.')) || digits.matches('.').count() > 1 {
            return Err(invalid());
        }
        let shifted = exponent.checked_sub(E).ok_or_else(invalid)?;
        format!("{mantissa}e{shifted}").parse::<f64>().map(|si| Self { si }).map_err(|_| invalid())
    }
}

impl<const E: i32> std::fmt::Display for Scaled<E> {
    /// The shortest decimal that reads back to the value, in the flag's unit, without an
    /// exponent (`68.2`, `-2`, `0.5`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if !self.si.is_finite() {
            return write!(f, "{}", self.si);
        }
        let text = format!("{:e}", self.si);
        let (mantissa, exponent) = text.split_once('e').expect("LowerExp writes an exponent");
        let exponent: i32 = exponent.parse().expect("LowerExp writes an integer exponent");
        let (sign, mantissa) = mantissa.strip_prefix('-').map_or(("", mantissa), |m| ("-", m));
        let digits: String = mantissa.chars().filter(|c| *c != '.').collect();
        // The value is 0.d1d2d3… × 10^point.
        let point = exponent + E + 1;
        let body = if digits.bytes().all(|d| d == b'0') {
            "0".to_string()
        } else if point <= 0 {
            format!("0.{}{digits}", "0".repeat(point.unsigned_abs() as usize))
        } else if point as usize >= digits.len() {
            format!("{digits}{}", "0".repeat(point as usize - digits.len()))
        } else {
            format!("{}.{}", &digits[..point as usize], &digits[point as usize..])
        };
        write!(f, "{sign}{body}")
    }
}

/// The flags of the georeferencing of the scans, shared by both checks.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct ViewFlags {
    /// Raw-frame samples below this confidence are invalid.
    #[arg(long, default_value_t = 1)]
    pub min_confidence: u16,
    /// Correct each camera scan's one-bounce multipath, estimated from its own measured
    /// surface and reflectance (gfs::multipath), with the modulation frequencies in its
    /// meta.json (modulation_mhz). Needs the cameras' reflectance calibrations.
    #[arg(long)]
    pub multipath_correction: bool,
}

impl ViewFlags {
    /// The library's options for these flags.
    pub fn options(&self) -> LoadOptions {
        LoadOptions {
            acquisition: AcquisitionConfig { min_confidence: self.min_confidence, ..AcquisitionConfig::default() },
            multipath_correction: self.multipath_correction,
        }
    }

    /// The flags for `options`, or an error if no flags give them.
    pub fn for_options(options: &LoadOptions) -> Result<Self, FlagError> {
        let flags = Self { min_confidence: options.acquisition.min_confidence, multipath_correction: options.multipath_correction };
        if flags.options() != *options {
            return Err(FlagError::Unexpressible { what: "frame averaging settings" });
        }
        Ok(flags)
    }

    fn args(&self, args: &mut Vec<String>) {
        args.push(format!("--min-confidence={}", self.min_confidence));
        if self.multipath_correction {
            args.push("--multipath-correction".into());
        }
    }
}

/// The check settings of `gfs thickness`, apart from its files.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct ThicknessFlags {
    /// Lower threshold, mm: deviation from the design (or layer thickness with
    /// --reference-scan) below which there is too little material.
    #[arg(long, allow_negative_numbers = true)]
    pub low: Millimetres,
    /// Upper threshold, mm: above it there is too much material.
    #[arg(long, allow_negative_numbers = true)]
    pub high: Millimetres,
    /// The surface is wet: drop near-orthogonal observations.
    #[arg(long)]
    pub wet: bool,
    /// Half-angle of the cone around the normal in which wet observations are dropped, degrees.
    #[arg(long, default_value_t = 10.0)]
    pub wet_cone_deg: f64,
    /// Observations more inclined than this to the design normal are dropped, degrees.
    #[arg(long, default_value_t = 75.0)]
    pub max_incidence_deg: f64,
    /// Grid cell size on the design, mm.
    #[arg(long, default_value = "2")]
    pub cell_mm: Millimetres,
    /// Smallest region that triggers an action (the tool footprint), mm².
    #[arg(long, default_value = "10000")]
    pub min_area_mm2: SquareMillimetres,
    /// How far beyond a too-thin region a correction deposits, mm (margin plus footprint
    /// half-width); a correction then adds no more than the cells it reaches can take
    /// (default 0: unlimited).
    #[arg(long, default_value = "0")]
    pub correction_reach_mm: Millimetres,
    /// Value corrections aim at, mm (default: 0 within the thresholds, or their middle in
    /// layer mode).
    #[arg(long, allow_negative_numbers = true)]
    pub target_mm: Option<Millimetres>,
    /// Preferred stand-off of a correction's passes, mm (the nozzle's nominal one).
    #[arg(long, default_value_t = Millimetres { si: NozzleLimits::default().standoff_nominal_m })]
    pub nozzle_standoff_mm: Millimetres,
    /// Fastest traverse speed of a correction's passes, mm/s.
    #[arg(long, default_value_t = Millimetres { si: NozzleLimits::default().speed_max_m_per_s })]
    pub nozzle_max_speed_mm_s: Millimetres,
    /// Line spacing of a correction's raster, mm.
    #[arg(long, default_value_t = Millimetres { si: NozzleLimits::default().line_spacing_m })]
    pub line_spacing_mm: Millimetres,
    /// The georeferencing of the scans.
    #[command(flatten)]
    pub views: ViewFlags,
}

/// What `gfs thickness` checks with: the library's settings of its flags.
#[derive(Debug, Clone, PartialEq)]
pub struct ThicknessSettings {
    /// The check.
    pub check: ThicknessConfig,
    /// The fusion of the views (the reference scans of a layer check are fused dry).
    pub fusion: FusionConfig,
    /// The reading of the scans.
    pub loading: LoadOptions,
    /// The design grid's cell size, metres.
    pub cell_m: f64,
}

impl ThicknessFlags {
    /// The settings these flags stand for, or an error naming the flag out of range.
    pub fn settings(&self) -> Result<ThicknessSettings, FlagError> {
        for (flag, value) in [("--low", self.low), ("--high", self.high), ("--cell-mm", self.cell_mm), ("--correction-reach-mm", self.correction_reach_mm)] {
            finite(flag, value.si, value)?;
        }
        finite("--min-area-mm2", self.min_area_mm2.si, self.min_area_mm2)?;
        if self.low.si >= self.high.si {
            return Err(FlagError::Band { low: self.low, high: self.high });
        }
        let check = ThicknessConfig {
            low_m: self.low.si,
            high_m: self.high.si,
            target_m: self.target_mm.map(|t| t.si),
            min_region_area_m2: self.min_area_mm2.si,
            correction_reach_m: self.correction_reach_mm.si,
            nozzle: NozzleLimits {
                standoff_nominal_m: self.nozzle_standoff_mm.si,
                speed_max_m_per_s: self.nozzle_max_speed_mm_s.si,
                line_spacing_m: self.line_spacing_mm.si,
                ..NozzleLimits::default()
            },
        };
        check.nozzle.validate().map_err(|cause| FlagError::Nozzle {
            standoff: self.nozzle_standoff_mm,
            speed: self.nozzle_max_speed_mm_s,
            spacing: self.line_spacing_mm,
            cause,
        })?;
        let fusion = FusionConfig {
            wet: self.wet,
            wet_min_incidence_rad: self.wet_cone_deg.to_radians(),
            max_incidence_rad: self.max_incidence_deg.to_radians(),
            ..FusionConfig::default()
        };
        Ok(ThicknessSettings { check, fusion, loading: self.views.options(), cell_m: self.cell_mm.si })
    }

    /// The flags that give exactly `settings`, or an error saying what they cannot give.
    pub fn for_settings(settings: &ThicknessSettings) -> Result<Self, FlagError> {
        let (check, fusion) = (&settings.check, &settings.fusion);
        let flags = Self {
            low: Millimetres::from_si("--low", check.low_m)?,
            high: Millimetres::from_si("--high", check.high_m)?,
            wet: fusion.wet,
            wet_cone_deg: degrees("--wet-cone-deg", fusion.wet_min_incidence_rad)?,
            max_incidence_deg: degrees("--max-incidence-deg", fusion.max_incidence_rad)?,
            cell_mm: Millimetres::from_si("--cell-mm", settings.cell_m)?,
            min_area_mm2: SquareMillimetres::from_si("--min-area-mm2", check.min_region_area_m2)?,
            correction_reach_mm: Millimetres::from_si("--correction-reach-mm", check.correction_reach_m)?,
            target_mm: check.target_m.map(|t| Millimetres::from_si("--target-mm", t)).transpose()?,
            nozzle_standoff_mm: Millimetres::from_si("--nozzle-standoff-mm", check.nozzle.standoff_nominal_m)?,
            nozzle_max_speed_mm_s: Millimetres::from_si("--nozzle-max-speed-mm-s", check.nozzle.speed_max_m_per_s)?,
            line_spacing_mm: Millimetres::from_si("--line-spacing-mm", check.nozzle.line_spacing_m)?,
            views: ViewFlags::for_options(&settings.loading)?,
        };
        let back = flags.settings()?;
        for (differs, what) in [
            (back.check != settings.check, "thickness check settings"),
            (back.fusion != settings.fusion, "fusion settings"),
            (back.loading != settings.loading, "scan reading settings"),
        ] {
            if differs {
                return Err(FlagError::Unexpressible { what });
            }
        }
        Ok(flags)
    }

    /// The flags as command-line arguments, every value given (`--low=-2`, …).
    pub fn args(&self) -> Vec<String> {
        let mut args = vec![format!("--low={}", self.low), format!("--high={}", self.high)];
        if let Some(t) = self.target_mm {
            args.push(format!("--target-mm={t}"));
        }
        args.extend([
            format!("--cell-mm={}", self.cell_mm),
            format!("--min-area-mm2={}", self.min_area_mm2),
            format!("--correction-reach-mm={}", self.correction_reach_mm),
            format!("--nozzle-standoff-mm={}", self.nozzle_standoff_mm),
            format!("--nozzle-max-speed-mm-s={}", self.nozzle_max_speed_mm_s),
            format!("--line-spacing-mm={}", self.line_spacing_mm),
            format!("--max-incidence-deg={}", self.max_incidence_deg),
        ]);
        wet_args(&mut args, self.wet, self.wet_cone_deg);
        self.views.args(&mut args);
        args
    }
}

/// The check settings of `gfs surface`, apart from its files.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct SurfaceFlags {
    /// Grid cell size on the design, mm.
    #[arg(long, default_value = "2")]
    pub cell_mm: Millimetres,
    /// Tool footprint, mm²: undesired patches smaller than this are removed from each
    /// view's map, and smaller regions on the part are listed but not worked again.
    #[arg(long, default_value = "2500")]
    pub footprint_mm2: SquareMillimetres,
    /// Spatial sigma of the bilateral filter of the probabilities, pixels.
    #[arg(long, default_value_t = QualityOptions::default().bilateral_sigma_px)]
    pub bilateral_sigma_px: f64,
    /// The surface is wet: pixels seen within --wet-cone-deg of orthogonal are not
    /// classified (their glints read as texture); another view covers them.
    #[arg(long)]
    pub wet: bool,
    /// Half-angle of the cone around the normal in which wet pixels are left out, degrees.
    #[arg(long, default_value_t = 10.0)]
    pub wet_cone_deg: f64,
    /// The georeferencing of the scans.
    #[command(flatten)]
    pub views: ViewFlags,
}

/// What `gfs surface` checks with: the library's settings of its flags.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceSettings {
    /// The post-processing of each view's map and of the part's.
    pub options: QualityOptions,
    /// The reading of the scans.
    pub loading: LoadOptions,
    /// The design grid's cell size, metres.
    pub cell_m: f64,
}

impl SurfaceFlags {
    /// The settings these flags stand for, or an error naming the flag out of range.
    pub fn settings(&self) -> Result<SurfaceSettings, FlagError> {
        positive("--cell-mm", self.cell_mm.si, self.cell_mm)?;
        positive("--footprint-mm2", self.footprint_mm2.si, self.footprint_mm2)?;
        positive("--wet-cone-deg", self.wet_cone_deg, self.wet_cone_deg)?;
        positive("--bilateral-sigma-px", self.bilateral_sigma_px, self.bilateral_sigma_px)?;
        if self.wet_cone_deg >= 90.0 {
            return Err(FlagError::Invalid { flag: "--wet-cone-deg", value: self.wet_cone_deg.to_string(), rule: "must be below 90" });
        }
        let options = QualityOptions {
            footprint_m2: self.footprint_mm2.si,
            bilateral_sigma_px: self.bilateral_sigma_px,
            wet_min_incidence_rad: self.wet.then(|| self.wet_cone_deg.to_radians()),
            ..QualityOptions::default()
        };
        Ok(SurfaceSettings { options, loading: self.views.options(), cell_m: self.cell_mm.si })
    }

    /// The flags that give exactly `settings`, or an error saying what they cannot give.
    pub fn for_settings(settings: &SurfaceSettings) -> Result<Self, FlagError> {
        let options = &settings.options;
        let flags = Self {
            cell_mm: Millimetres::from_si("--cell-mm", settings.cell_m)?,
            footprint_mm2: SquareMillimetres::from_si("--footprint-mm2", options.footprint_m2)?,
            bilateral_sigma_px: options.bilateral_sigma_px,
            wet: options.wet_min_incidence_rad.is_some(),
            wet_cone_deg: match options.wet_min_incidence_rad {
                Some(cone) => degrees("--wet-cone-deg", cone)?,
                None => 10.0,
            },
            views: ViewFlags::for_options(&settings.loading)?,
        };
        let back = flags.settings()?;
        if back.options != settings.options {
            return Err(FlagError::Unexpressible { what: "post-processing settings" });
        }
        if back.loading != settings.loading {
            return Err(FlagError::Unexpressible { what: "scan reading settings" });
        }
        Ok(flags)
    }

    /// The flags as command-line arguments, every value given (`--cell-mm=5`, …).
    pub fn args(&self) -> Vec<String> {
        let mut args = vec![
            format!("--cell-mm={}", self.cell_mm),
            format!("--footprint-mm2={}", self.footprint_mm2),
            format!("--bilateral-sigma-px={}", self.bilateral_sigma_px),
        ];
        wet_args(&mut args, self.wet, self.wet_cone_deg);
        self.views.args(&mut args);
        args
    }
}

/// `--wet` if so, and the cone either way (both commands name them alike).
fn wet_args(args: &mut Vec<String>, wet: bool, cone_deg: f64) {
    if wet {
        args.push("--wet".into());
    }
    args.push(format!("--wet-cone-deg={cone_deg}"));
}

/// An error unless `value` (the flag's `shown`) is finite.
fn finite(flag: &'static str, value: f64, shown: impl std::fmt::Display) -> Result<(), FlagError> {
    if value.is_finite() { Ok(()) } else { Err(FlagError::Invalid { flag, value: shown.to_string(), rule: "is not a finite number" }) }
}

/// An error unless `value` (the flag's `shown`) is finite and positive.
fn positive(flag: &'static str, value: f64, shown: impl std::fmt::Display) -> Result<(), FlagError> {
    if value.is_finite() && value > 0.0 { Ok(()) } else { Err(FlagError::Invalid { flag, value: shown.to_string(), rule: "must be a positive number" }) }
}

/// The flag value in degrees that `to_radians` takes to `radians` bit for bit: the one
/// nearest `radians.to_degrees()` within a few units in the last place (a setting that
/// came from degrees through `to_radians` has one; 16 steps either way are searched).
fn degrees(flag: &'static str, radians: f64) -> Result<f64, FlagError> {
    let start = radians.to_degrees();
    if !start.is_finite() {
        return Err(FlagError::NotFinite { flag, value: radians });
    }
    let (mut up, mut down) = (start, start);
    for _ in 0..=16 {
        for candidate in [up, down] {
            if candidate.to_radians().to_bits() == radians.to_bits() {
                return Ok(candidate);
            }
        }
        (up, down) = (up.next_up(), down.next_down());
    }
    Err(FlagError::Inexact { flag, value: radians })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Thickness {
        #[command(flatten)]
        flags: ThicknessFlags,
    }

    #[derive(Parser)]
    struct Surface {
        #[command(flatten)]
        flags: SurfaceFlags,
    }

    /// Settings as a run derives them: thresholds from a tolerance band, a reach from a
    /// footprint's radius, angles from degrees, none of them a round number of mm.
    fn run_like(seed: u64) -> ThicknessSettings {
        let f = |k: u64| ((seed.wrapping_mul(6364136223846793005).wrapping_add(k * 1442695040888963407) >> 11) as f64) / (1u64 << 53) as f64;
        let footprint = 1e-3 + 4e-3 * f(1);
        ThicknessSettings {
            check: ThicknessConfig {
                low_m: -0.001 - 0.003 * f(2),
                high_m: 0.002 + 0.004 * f(3),
                target_m: Some(0.0005 + 0.001 * f(4)),
                min_region_area_m2: footprint,
                correction_reach_m: 0.5 * (0.04 + 0.06 * f(5)) + (footprint / std::f64::consts::PI).sqrt(),
                nozzle: NozzleLimits { standoff_nominal_m: 0.2 + 0.3 * f(6), speed_max_m_per_s: 0.3 + 0.7 * f(7), line_spacing_m: 0.04 + 0.06 * f(5), ..NozzleLimits::default() },
            },
            fusion: FusionConfig { wet: seed.is_multiple_of(2), wet_min_incidence_rad: (5.0 + 15.0 * f(8)).to_radians(), ..FusionConfig::default() },
            loading: LoadOptions { multipath_correction: seed.is_multiple_of(3), ..LoadOptions::default() },
            cell_m: 0.001 + 0.009 * f(9),
        }
    }

    #[test]
    fn settings_written_as_flags_parse_back_to_the_same_settings_bit_for_bit() {
        for seed in 0..500 {
            let settings = run_like(seed);
            let flags = ThicknessFlags::for_settings(&settings).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
            let parsed = Thickness::try_parse_from(std::iter::once("gfs".to_string()).chain(flags.args())).expect("parses").flags;
            assert_eq!(parsed, flags, "seed {seed}");
            assert_eq!(parsed.settings().expect("valid"), settings, "seed {seed}");

            let surface = SurfaceSettings {
                options: QualityOptions { footprint_m2: settings.check.min_region_area_m2, bilateral_sigma_px: 6.0, wet_min_incidence_rad: settings.fusion.wet.then_some(settings.fusion.wet_min_incidence_rad), ..QualityOptions::default() },
                loading: settings.loading.clone(),
                cell_m: settings.cell_m,
            };
            let flags = SurfaceFlags::for_settings(&surface).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
            let parsed = Surface::try_parse_from(std::iter::once("gfs".to_string()).chain(flags.args())).expect("parses").flags;
            assert_eq!(parsed.settings().expect("valid"), surface, "seed {seed}");
        }
    }

    #[test]
    fn settings_no_flag_can_give_are_refused_naming_them() {
        let mut settings = run_like(1);
        settings.fusion.max_abs_deviation_m *= 2.0;
        assert!(matches!(ThicknessFlags::for_settings(&settings), Err(FlagError::Unexpressible { what: "fusion settings" })));
        let mut settings = run_like(1);
        settings.loading.acquisition.outlier_k += 1.0;
        assert!(matches!(ThicknessFlags::for_settings(&settings), Err(FlagError::Unexpressible { what: "frame averaging settings" })));
        let mut settings = run_like(1);
        settings.check.nozzle.speed_min_m_per_s *= 0.5;
        assert!(matches!(ThicknessFlags::for_settings(&settings), Err(FlagError::Unexpressible { what: "thickness check settings" })));
        let surface = SurfaceSettings { options: QualityOptions { bilateral_sigma_p: 0.5, ..QualityOptions::default() }, loading: LoadOptions::default(), cell_m: 0.005 };
        assert!(matches!(SurfaceFlags::for_settings(&surface), Err(FlagError::Unexpressible { what: "post-processing settings" })));
        let mut settings = run_like(1);
        settings.cell_m = f64::NAN;
        assert!(matches!(ThicknessFlags::for_settings(&settings), Err(FlagError::NotFinite { flag: "--cell-mm", .. })));
        // An angle in radians gets the degrees that convert to it bit for bit, or an error:
        // every one that came from degrees (as a scenario's do) gets them.
        for k in 0..1000u32 {
            let from_degrees = (f64::from(k) * 0.0901).to_radians();
            let deg = degrees("--wet-cone-deg", from_degrees).expect("from degrees");
            assert_eq!(deg.to_radians().to_bits(), from_degrees.to_bits());
            let any = 1e-3 * f64::from(k) + 0.1234567;
            if let Ok(deg) = degrees("--wet-cone-deg", any) {
                assert_eq!(deg.to_radians().to_bits(), any.to_bits());
            }
        }
    }

    #[test]
    fn millimetres_read_and_print_as_decimals_moved_three_places() {
        let mm = |t: &str| t.parse::<Millimetres>().expect(t).si;
        assert_eq!(mm("68.2").to_bits(), 0.0682f64.to_bits());
        assert_eq!(mm("-2").to_bits(), (-0.002f64).to_bits());
        assert_eq!(mm("5").to_bits(), 0.005f64.to_bits());
        assert_eq!("2500".parse::<SquareMillimetres>().expect("area").si.to_bits(), 0.0025f64.to_bits());
        for (si, text) in [(0.0682, "68.2"), (-0.002, "-2"), (0.4, "400"), (1.5e-7, "0.00015"), (12.0, "12000"), (0.0, "0")] {
            assert_eq!(Millimetres { si }.to_string(), text);
        }
        assert_eq!(mm("6.82e1").to_bits(), 0.0682f64.to_bits());
        assert_eq!(mm("-2E0").to_bits(), (-0.002f64).to_bits());
        for bad in ["", "x", "1e", "e3", "1.2.3", "--2", ".", "1e3.5", "0x10"] {
            assert!(bad.parse::<Millimetres>().is_err(), "{bad:?}");
        }
        // Every double round-trips through its text, including those that no product
        // `x * 1e-3` reaches.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..20_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let si = f64::from_bits(state) % 10.0;
            if !si.is_finite() {
                continue;
            }
            let text = Millimetres { si }.to_string();
            assert_eq!(text.parse::<Millimetres>().expect("reads").si.to_bits(), si.to_bits(), "{si:e} as {text}");
        }
    }

    #[test]
    fn flags_out_of_range_are_errors_naming_the_flag() {
        let flags = |args: &[&str]| Thickness::try_parse_from(std::iter::once(&"gfs").chain(args)).expect("parses").flags;
        assert_eq!(flags(&["--low", "4", "--high", "3"]).settings().expect_err("band").to_string(), "--low 4 mm must be below --high 3 mm");
        assert!(flags(&["--low=-2", "--high=3", "--nozzle-standoff-mm", "900"]).settings().expect_err("limits").to_string().contains("--nozzle-standoff-mm 900"));
        assert_eq!(flags(&["--low=-2", "--high=3", "--cell-mm", "inf"]).settings().expect_err("cell").to_string(), "--cell-mm inf is not a finite number");
        let surface = Surface::try_parse_from(["gfs", "--wet-cone-deg", "90"]).expect("parses").flags;
        assert_eq!(surface.settings().expect_err("cone").to_string(), "--wet-cone-deg 90 must be below 90");
    }
}
