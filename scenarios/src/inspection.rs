//! The GFS as it runs in the cell: what crosses from the simulated cell into the real GFS,
//! and the GFS's checks on it.
//!
//! [`CellData`] is everything a real cell hands the GFS for one camera at one scan pose: the
//! raw frames as the driver delivers them, the intrinsics the camera reports and the flange
//! pose the controller reports (millimetres and a quaternion). [`cell_data`] converts the
//! simulator's output into exactly that — nothing of the truth crosses — and [`GfsStation`]
//! runs the GFS's thickness and surface checks on it.

use std::time::Instant;

use anyhow::{Context, Result, bail};
use gfs::acquisition::{self, AcquisitionConfig, AveragedFrame};
use gfs::camera::{BrownConrady, Intrinsics};
use gfs::deposition::DepositionRelation;
use gfs::design::DesignMesh;
use gfs::design_grid::DesignGrid;
use gfs::frame::RawFrame;
use gfs::fusion::{self, FusedSurface, FusionConfig};
use gfs::georef::{CameraModel, GeoView, ViewConditions, georeference};
use gfs::scan::ViewMeta;
use gfs::image::Image;
use gfs::model_file::SurfaceModel;
use gfs::pose::ControllerPose;
use gfs::quality::{QualityMap, QualityOptions};
use gfs::steps::{CheckedStep, ProductionStep};
use gfs::surface_map::{self, SurfaceMap};
use gfs::thickness::{ThicknessConfig, ThicknessReport, check_deviation};

use crate::cell::Shot;

/// What a real cell gives the GFS for one camera at one scan pose.
#[derive(Debug, Clone)]
pub struct CellData {
    /// Camera id (the rig position).
    pub camera_id: String,
    /// The frames as the driver delivers them.
    pub frames: Vec<RawFrame>,
    /// The intrinsics the camera reports.
    pub intrinsics: Intrinsics,
    /// Exposure time the driver reports, microseconds.
    pub exposure_us: f64,
    /// The flange pose the controller reports.
    pub pose: ControllerPose,
    /// The sensor temperature the camera reports, °C.
    pub temperature_c: f64,
    /// The modulation frequencies of the operating mode the camera reports, Hz.
    pub modulation_hz: Vec<f64>,
}

impl CellData {
    /// The acquisition's conditions, as the calibrations need them.
    pub fn conditions(&self) -> ViewConditions {
        ViewConditions { temperature_c: Some(self.temperature_c), exposure_us: Some(self.exposure_us) }
    }

    /// What the view's camera scan directory says about it (`gfs::scan::write_frames`).
    pub fn scan_meta(&self) -> ViewMeta<'_> {
        ViewMeta { camera_id: &self.camera_id, intrinsics: &self.intrinsics, pose: &self.pose, conditions: self.conditions(), modulation_hz: &self.modulation_hz }
    }
}

/// Converts one simulated shot into what a real cell would deliver: frames, reported
/// intrinsics and exposure, reported pose. The ground truth stays behind; the frames move
/// across without a copy.
pub fn cell_data(shot: Shot, camera_id: &str) -> Result<CellData> {
    let Shot { acquisition, reported_base_from_tool0, sensor_temperature_c, .. } = shot;
    let meta = &acquisition.meta;
    let (w, h) = (meta.width as usize, meta.height as usize);
    let image = |data: Vec<u16>| Image::new(w, h, data).context("a frame does not match its metadata size");
    let frames = acquisition
        .frames
        .into_iter()
        .map(|f| {
            RawFrame::new(
                image(f.depth_c16)?,
                image(f.intensity)?,
                image(f.confidence)?,
                meta.depth_scale_m_per_count,
                meta.depth_offset_m,
            )
            .context("building a raw frame")
        })
        .collect::<Result<Vec<_>>>()?;
    let intrinsics = Intrinsics {
        width: w,
        height: h,
        fx: meta.fx,
        fy: meta.fy,
        cx: meta.cx,
        cy: meta.cy,
        distortion: BrownConrady::from(meta.distortion),
    };
    Ok(CellData {
        camera_id: camera_id.to_owned(),
        frames,
        intrinsics,
        exposure_us: meta.exposure_us,
        pose: ControllerPose::from_isometry(&reported_base_from_tool0),
        temperature_c: sensor_temperature_c,
        modulation_hz: meta.modulation_mhz.iter().map(|mhz| mhz * 1e6).collect(),
    })
}

/// What the GFS keeps of one camera's view once it has averaged the frames (pipeline step
/// a): the averaged frame and the view's metadata. The raw frames are not kept; a scan's
/// checks run on these.
#[derive(Debug, Clone)]
pub struct AveragedView {
    /// Camera id (the rig position).
    pub camera_id: String,
    /// The frames averaged, masked and cleared of flying pixels.
    pub averaged: AveragedFrame,
    /// The intrinsics the camera reports.
    pub intrinsics: Intrinsics,
    /// Exposure time the driver reports, microseconds.
    pub exposure_us: f64,
    /// The flange pose the controller reports.
    pub pose: ControllerPose,
    /// The sensor temperature the camera reports, °C.
    pub temperature_c: f64,
    /// The modulation frequencies of the operating mode the camera reports, Hz.
    pub modulation_hz: Vec<f64>,
}

impl AveragedView {
    /// The acquisition's conditions, as the calibrations need them.
    pub fn conditions(&self) -> ViewConditions {
        ViewConditions { temperature_c: Some(self.temperature_c), exposure_us: Some(self.exposure_us) }
    }

    /// What the view's camera scan directory says about it (`gfs::scan::write_averaged`).
    pub fn scan_meta(&self) -> ViewMeta<'_> {
        ViewMeta { camera_id: &self.camera_id, intrinsics: &self.intrinsics, pose: &self.pose, conditions: self.conditions(), modulation_hz: &self.modulation_hz }
    }

    /// The share of the view's pixels that are valid after averaging.
    pub fn valid_fraction(&self) -> f64 {
        self.averaged.stats.valid_pixels as f64 / (self.intrinsics.width * self.intrinsics.height).max(1) as f64
    }
}

/// A design surface as the GFS holds it: the mesh from the CAD export and its check grid.
pub struct Design {
    /// The mesh.
    pub mesh: DesignMesh,
    /// The grid along its normal.
    pub grid: DesignGrid,
}

/// The results of one round of checks.
#[derive(Debug, Clone, Default)]
pub struct Inspection {
    /// The thickness check.
    pub thickness: Option<ThicknessReport>,
    /// The fused surface it was computed from.
    pub fused: Option<FusedSurface>,
    /// The surface check on the part.
    pub surface: Option<SurfaceMap>,
    /// The per-view quality maps (index into the scan's views).
    pub quality_maps: Vec<(usize, QualityMap)>,
    /// The georeferenced views.
    pub views: Vec<GeoView>,
    /// Wall time of georeferencing the views and of the thickness check (fusion, check), s.
    pub thickness_wall_s: f64,
    /// Wall time of the surface check (features, classifier, filters, projection), s.
    pub surface_wall_s: f64,
    /// Why the scan's data cannot be used, if they cannot.
    pub sensor_problem: Option<String>,
}

/// A camera whose every view of a scan has fewer valid pixels than this is unusable (a
/// healthy camera looking at the part has well over half; an assumption with a wide margin).
const MIN_VALID_PIXEL_FRACTION: f64 = 0.05;

/// The GFS of the cell, with its calibration, design and classifiers.
pub struct GfsStation {
    /// One camera model per rig camera (reported intrinsics, hand–eye, corrections).
    pub cameras: Vec<CameraModel>,
    /// The same cameras uncalibrated (drawing mounts, no depth compensation), kept to score
    /// the calibration's effect (`commissioning.compare_uncalibrated`); never used for a
    /// decision.
    pub uncalibrated: Option<Vec<CameraModel>>,
    /// Averaging and masking of the frames.
    pub acquisition: AcquisitionConfig,
    /// Multi-view fusion.
    pub fusion: FusionConfig,
    /// Thresholds and footprint of the thickness check.
    pub thickness: ThicknessConfig,
    /// Nozzle speed and stand-off versus deposited thickness, fitted from test passes.
    pub deposition: DepositionRelation,
    /// The design surface after the GFRC layer (checked after I, II).
    pub design_gfrc: Design,
    /// The design surface of the finished part (checked after III, IV).
    pub design_total: Design,
    /// The surface classifiers per checked step.
    pub models: Vec<(CheckedStep, SurfaceModel)>,
    /// Post-processing of the surface check.
    pub quality: QualityOptions,
}

impl GfsStation {
    /// The design surface the checks of `step` compare with.
    pub fn design(&self, step: ProductionStep) -> &Design {
        match step {
            ProductionStep::I | ProductionStep::II => &self.design_gfrc,
            ProductionStep::III | ProductionStep::IV => &self.design_total,
        }
    }

    /// Averages the frames of one view as they arrive (pipeline step a). A view without a
    /// single valid pixel is kept, empty ([`acquisition::acquire_view`]), so that a scan's
    /// views stay aligned with its shots; `sensor_problem` judges the camera.
    pub fn average(&self, data: CellData) -> Result<AveragedView> {
        let averaged = acquisition::acquire_view(&data.frames, &data.intrinsics, &self.acquisition)
            .with_context(|| format!("averaging the frames of camera {}", data.camera_id))?;
        Ok(AveragedView {
            camera_id: data.camera_id,
            averaged,
            intrinsics: data.intrinsics,
            exposure_us: data.exposure_us,
            pose: data.pose,
            temperature_c: data.temperature_c,
            modulation_hz: data.modulation_hz,
        })
    }

    /// Georeferences every averaged view.
    pub fn georeference(&self, data: &[AveragedView]) -> Result<Vec<GeoView>> {
        self.georeference_with(&self.cameras, data)
    }

    /// Fuses one scan on the step's design surface with the uncalibrated camera models (the
    /// thickness check's fusion, as an uncalibrated GFS would run it); `None` without them.
    pub fn fuse_uncalibrated(&self, step: ProductionStep, data: &[AveragedView]) -> Result<Option<FusedSurface>> {
        let Some(cameras) = &self.uncalibrated else { return Ok(None) };
        let views = self.georeference_with(cameras, data)?;
        let fused = fusion::fuse(&self.design(step).grid, &views, &self.fusion).context("fusing the uncalibrated views")?;
        Ok(Some(fused))
    }

    /// Georeferences every averaged view with `cameras`.
    fn georeference_with(&self, cameras: &[CameraModel], data: &[AveragedView]) -> Result<Vec<GeoView>> {
        data.iter()
            .map(|d| {
                let camera = find_camera(cameras, &d.camera_id)?;
                if camera.intrinsics != d.intrinsics {
                    bail!("camera {} reports intrinsics that differ from the GFS's calibration", d.camera_id);
                }
                let base_from_tool0 = d.pose.base_from_tool0().context("the reported pose")?;
                georeference(camera, &d.averaged, &base_from_tool0, &d.conditions())
                    .with_context(|| format!("georeferencing camera {}", d.camera_id))
            })
            .collect()
    }

    /// The cameras that delivered (almost) nothing in every view of a scan: a covered
    /// window, a failed illumination or a camera looking at nothing. `None` when every
    /// camera is usable.
    fn sensor_problem(data: &[AveragedView]) -> Option<String> {
        let mut ids: Vec<&str> = data.iter().map(|d| d.camera_id.as_str()).collect();
        ids.sort_unstable();
        ids.dedup();
        let blind: Vec<String> = ids
            .into_iter()
            .filter_map(|id| {
                let best = data
                    .iter()
                    .filter(|d| d.camera_id == id)
                    .map(AveragedView::valid_fraction)
                    .fold(0.0, f64::max);
                (best < MIN_VALID_PIXEL_FRACTION).then(|| format!("{id} ({:.1} % valid pixels at best)", best * 100.0))
            })
            .collect();
        (!blind.is_empty()).then(|| format!("camera(s) without usable data in every view: {}", blind.join(", ")))
    }

    /// Runs the checks of `step` on one scan's averaged views.
    pub fn inspect(&self, step: ProductionStep, data: &[AveragedView], thickness: bool, surface: bool) -> Result<Inspection> {
        let start = Instant::now();
        let views = self.georeference(data)?;
        let mut out = Inspection { sensor_problem: Self::sensor_problem(data), ..Inspection::default() };
        if out.sensor_problem.is_some() {
            // No check on data from a blind camera: the workflow stops for a human.
            out.views = views;
            return Ok(out);
        }
        if thickness {
            let design = self.design(step);
            let fused = fusion::fuse(&design.grid, &views, &self.fusion).context("fusing the views")?;
            let report = check_deviation(&design.grid, &fused, &self.thickness, &self.deposition)
                .context("checking the thickness")?;
            out.thickness = Some(report);
            out.fused = Some(fused);
        }
        out.thickness_wall_s = start.elapsed().as_secs_f64();
        if let Some(checked) = step.surface_check().filter(|_| surface) {
            let start = Instant::now();
            let model = self
                .models
                .iter()
                .find(|(s, _)| *s == checked)
                .map(|(_, m)| m)
                .with_context(|| format!("no surface classifier for step {}", checked.name()))?;
            let check = surface_map::check_part(&self.design(step).grid, model, &views, &self.quality)
                .context("checking the surface of the part")?;
            out.quality_maps = check.views;
            out.surface = Some(check.map);
            out.surface_wall_s = start.elapsed().as_secs_f64();
        }
        out.views = views;
        Ok(out)
    }
}

fn find_camera<'a>(cameras: &'a [CameraModel], id: &str) -> Result<&'a CameraModel> {
    cameras
        .iter()
        .find(|c| c.camera_id == id)
        .with_context(|| format!("the GFS has no calibration for camera {id}"))
}
