//! Rerun recordings of a run, for visual debugging: the mould and material surface as they
//! evolve, the robot, the tool paths, the camera frusta, depth and intensity images, the
//! fused clouds coloured by thickness class and by quality label, and the metrics over time.
//!
//! Recordings are written to a file with the Rerun SDK pinned at 0.36.3 (viewer features
//! off); open them with the viewer of the same version (`pip install rerun-sdk==0.36.3`,
//! `rerun FILE.rrd`). Entities live under `world/` (robot base frame, metres, z up) on the
//! `sim_time` timeline (simulated seconds).

use std::path::Path;

use anyhow::{Context, Result};
use gfs::postprocess::{DESIRED, UNDESIRED};
use gfs::steps::ProductionStep;
use gfs::thickness::ThicknessClass;
use re_sdk::{RecordingStream, RecordingStreamBuilder};
use re_sdk_types::{archetypes, components, datatypes};

use crate::cell::{Cell, ScanOutcome, WorkOutcome};
use crate::defects::PlannedDefect;
use crate::inspection::{AveragedView, GfsStation, Inspection};

/// Largest number of vertices of the logged surface mesh (the grid is subsampled to it).
const MAX_SURFACE_VERTICES: usize = 120_000;
/// Every n-th pixel of a view goes into the logged quality cloud.
const CLOUD_PIXEL_STRIDE: usize = 3;

/// An open recording.
pub struct Recording {
    rec: RecordingStream,
}

impl Recording {
    /// Creates a recording that streams into `path`.
    pub fn create(path: &Path) -> Result<Self> {
        let rec = RecordingStreamBuilder::new("spraycell")
            .save(path)
            .with_context(|| format!("creating the Rerun recording {}", path.display()))?;
        rec.log_static("world", &archetypes::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        Ok(Self { rec })
    }

    /// Flushes everything to the file.
    pub fn finish(self) -> Result<()> {
        self.rec.flush_blocking().context("flushing the Rerun recording")?;
        Ok(())
    }

    fn at(&self, cell: &Cell) {
        self.rec.set_duration_secs("sim_time", cell.clock_s);
    }

    /// The mould and the robot at the start.
    pub fn log_mould(&self, cell: &Cell) -> Result<()> {
        self.at(cell);
        self.log_surface(cell)?;
        self.log_robot(cell)
    }

    /// A tool pass: its path, the surface after it, the robot.
    pub fn log_work(&self, cell: &Cell, step: ProductionStep, outcome: &WorkOutcome) -> Result<()> {
        self.at(cell);
        if !outcome.tcp_path_m.is_empty() {
            self.rec.log(
                format!("world/tool_path/{}", step.name()),
                &archetypes::LineStrips3D::new([outcome.tcp_path_m.clone()]).with_colors([step_colour(step)]),
            )?;
        }
        self.log_surface(cell)?;
        self.log_robot(cell)?;
        self.rec.log("metrics/material_sprayed_kg", &archetypes::Scalars::single(outcome.sprayed_kg))?;
        Ok(())
    }

    /// The patches spoiled on purpose after `step` (`[defects]`): their outlines on the
    /// panel, labelled with the defect and its severity.
    pub fn log_defects(&self, cell: &Cell, step: ProductionStep, planned: &[PlannedDefect]) -> Result<()> {
        self.at(cell);
        // 4 cm above the mould's mean surface: over the layers (37 mm by default).
        let z = (cell.base_from_panel.translation.vector.z + 0.04) as f32;
        let strips: Vec<Vec<[f32; 3]>> = planned
            .iter()
            .map(|d| {
                let a = &d.area;
                let (x0, x1, y0, y1) = (a.min_x_m as f32, a.max_x_m as f32, a.min_y_m as f32, a.max_y_m as f32);
                vec![[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z], [x0, y0, z]]
            })
            .collect();
        let labels: Vec<String> = planned.iter().map(|d| format!("{:?} {:.2}", d.defect, d.severity)).collect();
        self.rec.log(
            format!("world/deliberate_defects/{}", step.name()),
            &archetypes::LineStrips3D::new(strips).with_colors([components::Color::from_rgb(220, 0, 220)]).with_labels(labels),
        )?;
        Ok(())
    }

    /// A scan and its checks: camera frusta and the GFS's averaged images of the last pose,
    /// the fused thickness map and the quality labels on the part, and the check's metrics.
    pub fn log_scan(
        &self,
        cell: &Cell,
        step: ProductionStep,
        scan: &ScanOutcome,
        data: &[AveragedView],
        inspection: &Inspection,
        station: &GfsStation,
    ) -> Result<()> {
        self.at(cell);
        let last_pose = scan.views.len().saturating_sub(cell.rig.cameras.len());
        for (shot, averaged) in scan.views.iter().zip(data).skip(last_pose) {
            let name = &cell.rig.cameras[shot.camera].name;
            let meta = &shot.meta;
            if let Some(pose) = &meta.pose {
                let [w, x, y, z] = pose.quaternion_wxyz;
                self.rec.log(
                    format!("world/cameras/{name}"),
                    &archetypes::Transform3D::from_translation_rotation(
                        pose.position_m.map(|v| v as f32),
                        datatypes::Quaternion::from_xyzw([x as f32, y as f32, z as f32, w as f32]),
                    ),
                )?;
            }
            self.rec.log(
                format!("world/cameras/{name}"),
                &archetypes::Pinhole::from_focal_length_and_resolution(
                    [meta.fx as f32, meta.fy as f32],
                    [meta.width as f32, meta.height as f32],
                )
                .with_principal_point([meta.cx as f32, meta.cy as f32])
                .with_camera_xyz(components::ViewCoordinates::RDF),
            )?;
            self.rec.log(
                format!("world/cameras/{name}/depth"),
                &archetypes::DepthImage::from_data_type_and_bytes(
                    bytes_f32(&averaged.averaged.depth_m.data),
                    [meta.width, meta.height],
                    datatypes::ChannelDatatype::F32,
                )
                .with_meter(1.0),
            )?;
            self.rec.log(
                format!("images/{name}/intensity"),
                &archetypes::Image::from_color_model_and_bytes(
                    bytes_f32(&averaged.averaged.intensity.data),
                    [meta.width, meta.height],
                    datatypes::ColorModel::L,
                    datatypes::ChannelDatatype::F32,
                ),
            )?;
        }
        if let (Some(report), Some(fused)) = (&inspection.thickness, &inspection.fused) {
            let grid = match step {
                ProductionStep::I | ProductionStep::II => &station.design_gfrc.grid,
                _ => &station.design_total.grid,
            };
            let (mut points, mut colours) = (Vec::new(), Vec::new());
            for (i, class) in report.classes.iter().enumerate() {
                let d = f64::from(fused.deviation_m[i]);
                let Some(p) = grid.point_at(i, if d.is_finite() { d } else { 0.0 }) else { continue };
                points.push([p.x as f32, p.y as f32, p.z as f32]);
                colours.push(class_colour(*class));
            }
            self.rec.log(
                format!("world/thickness/{}", step.name()),
                &archetypes::Points3D::new(points).with_colors(colours).with_radii([0.002f32]),
            )?;
            self.rec.log(
                format!("metrics/thickness_{}/too_little_m2", step.name()),
                &archetypes::Scalars::single(report.areas.too_little_m2),
            )?;
            self.rec.log(
                format!("metrics/thickness_{}/too_much_m2", step.name()),
                &archetypes::Scalars::single(report.areas.too_much_m2),
            )?;
        }
        if !inspection.quality_maps.is_empty() {
            let (mut points, mut colours) = (Vec::new(), Vec::new());
            for (view, map) in &inspection.quality_maps {
                let view = &inspection.views[*view];
                for (p, &label) in view.points_base.iter().zip(&map.label_filtered.data).step_by(CLOUD_PIXEL_STRIDE) {
                    let colour = match label {
                        DESIRED => [40, 200, 60],
                        UNDESIRED => [220, 40, 40],
                        _ => continue,
                    };
                    if p.x.is_finite() {
                        points.push([p.x, p.y, p.z]);
                        colours.push(components::Color::from_rgb(colour[0], colour[1], colour[2]));
                    }
                }
            }
            self.rec.log(
                format!("world/quality/{}", step.name()),
                &archetypes::Points3D::new(points).with_colors(colours).with_radii([0.0015f32]),
            )?;
        }
        if let Some(map) = &inspection.surface {
            self.rec.log(
                format!("metrics/surface_{}/desired_fraction", step.name()),
                &archetypes::Scalars::single(map.desired_fraction()),
            )?;
        }
        Ok(())
    }

    /// The material surface as a mesh coloured by its albedo.
    fn log_surface(&self, cell: &Cell) -> Result<()> {
        let surface = cell.material.surface(cell.clock_s);
        let stride = ((surface.nx * surface.ny) as f64 / MAX_SURFACE_VERTICES as f64).sqrt().ceil().max(1.0) as usize;
        let xs: Vec<usize> = (0..surface.nx).step_by(stride).collect();
        let ys: Vec<usize> = (0..surface.ny).step_by(stride).collect();
        let mut positions = Vec::with_capacity(xs.len() * ys.len());
        let mut colours = Vec::with_capacity(xs.len() * ys.len());
        for &iy in &ys {
            for &ix in &xs {
                let p = surface.cell_centre_world(ix, iy);
                positions.push([p.x as f32, p.y as f32, p.z as f32]);
                let i = iy * surface.nx + ix;
                let a = (surface.albedo[i] * 255.0 / 0.7).clamp(0.0, 255.0) as u8;
                let wet = (surface.water_film[i] * 120.0) as u8;
                colours.push(components::Color::from_rgb(a, a, a.saturating_add(wet)));
            }
        }
        let w = xs.len() as u32;
        let mut triangles = Vec::new();
        for r in 0..ys.len().saturating_sub(1) as u32 {
            for c in 0..w.saturating_sub(1) {
                let i = r * w + c;
                triangles.push([i, i + 1, i + w]);
                triangles.push([i + 1, i + w + 1, i + w]);
            }
        }
        self.rec.log(
            "world/material",
            &archetypes::Mesh3D::new(positions)
                .with_triangle_indices(triangles)
                .with_vertex_colors(colours),
        )?;
        Ok(())
    }

    /// The arm as a line through its frames.
    fn log_robot(&self, cell: &Cell) -> Result<()> {
        let frames = cell.robot().chain().fk(&cell.joints()).context("robot forward kinematics")?;
        let strip: Vec<[f32; 3]> = frames
            .iter()
            .map(|f| {
                let t = f.translation.vector;
                [t.x as f32, t.y as f32, t.z as f32]
            })
            .collect();
        self.rec.log(
            "world/robot",
            &archetypes::LineStrips3D::new([strip]).with_colors([components::Color::from_rgb(255, 140, 0)]).with_radii([0.02f32]),
        )?;
        Ok(())
    }
}

fn bytes_f32(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn step_colour(step: ProductionStep) -> components::Color {
    match step {
        ProductionStep::I => components::Color::from_rgb(80, 160, 255),
        ProductionStep::II => components::Color::from_rgb(255, 200, 60),
        ProductionStep::III => components::Color::from_rgb(160, 90, 255),
        ProductionStep::IV => components::Color::from_rgb(60, 220, 200),
    }
}

fn class_colour(class: ThicknessClass) -> components::Color {
    match class {
        ThicknessClass::OffDesign => components::Color::from_rgb(90, 90, 90),
        ThicknessClass::Unobserved => components::Color::from_rgb(0, 0, 0),
        ThicknessClass::TooLittle => components::Color::from_rgb(40, 90, 230),
        ThicknessClass::Sufficient => components::Color::from_rgb(40, 200, 60),
        ThicknessClass::TooMuch => components::Color::from_rgb(230, 40, 40),
    }
}
