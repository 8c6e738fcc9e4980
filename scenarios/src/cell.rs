//! The simulated cell of a scenario: the robot (with its error model), the tools, the camera
//! rig, the mould and material, the obstacles and the clock, and the two things the cell does
//! for the loop — work the part with a tool along a raster, and scan it with the rig.
//!
//! Everything here is the simulator's side: it moves the *true* robot and records what a
//! real controller and camera driver would report (nominal poses, raw frames), with the truth
//! on the side for scoring.

use std::f64::consts::FRAC_PI_2;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use robots::{
    CameraRig, CollisionModel, MotionLimits, Obstacles, PatchRegion, PoseErrorModel, PoseErrorSpec, RasterSpec,
    Robot, SegmentRole, Tool, Trajectory, TrajectoryBuilder, follow_surface, plan_raster, raster,
};
use sim::material::{Layer, MaterialState};
use sim::tof::{Acquisition, CameraMeta, Material, Rig, Scene, SceneObject, Shape, ThermalState};
use sim::tool_path::TimedPose;

use crate::scenario::{MissingMeshes, MouldKind, ProcessSpec, Scenario};
use gfs::steps::ProductionStep;

/// Joint configuration the arm starts from and returns to between tasks: wrist above the
/// panel area, tool pointing down (a configuration within every joint limit).
const HOME_JOINTS: [f64; 6] = [0.0, 0.35, -0.25, 0.0, 1.47, 0.0];

/// Sampling interval of the true TCP along working passes, seconds. The tools integrate
/// their footprint over straight segments, so the interval only has to resolve the path.
const TOOL_SAMPLE_S: f64 = 0.02;

/// Distance above the first pass from which the tool approaches, metres.
const APPROACH_M: f64 = 0.1;
/// Spacing of the poses of a pass that follows the relief, metres: a tenth of the spray
/// footprint's width at 0.4 m, fine against the relief smoothed to that width.
const FOLLOW_STEP_M: f64 = 0.01;

/// Frame rate of the ToF cameras (Helios2: 30 fps; the study averages 30 frames in 1 s).
const CAMERA_FPS: f64 = 30.0;

/// Settling time after a scan move before the acquisition starts, seconds (assumption).
const SETTLE_S: f64 = 0.5;

/// A rectangle on the panel, world x/y, metres: where to work.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Area {
    /// Lower x.
    pub min_x_m: f64,
    /// Upper x.
    pub max_x_m: f64,
    /// Lower y.
    pub min_y_m: f64,
    /// Upper y.
    pub max_y_m: f64,
}

impl Area {
    /// The area with each side that lies past the edge of `panel` moved out to
    /// `overspray_m` past that edge: work that reaches the part's edge goes on past it, as
    /// the full passes do ([`Cell::work`]).
    fn past_edges(self, panel: &Area, overspray_m: f64) -> Self {
        let out = |side: f64, edge: f64, outward: f64| if (side - edge) * outward > 0.0 { edge + outward * overspray_m } else { side };
        Area {
            min_x_m: out(self.min_x_m, panel.min_x_m, -1.0),
            max_x_m: out(self.max_x_m, panel.max_x_m, 1.0),
            min_y_m: out(self.min_y_m, panel.min_y_m, -1.0),
            max_y_m: out(self.max_y_m, panel.max_y_m, 1.0),
        }
    }
}

/// Where the spray gun is switched on during a corrective raster: the cells of the region
/// to correct, grown by a margin, on a square grid in world x/y. The robot program opens the
/// gun over the region and closes it elsewhere, so the correction does not land on areas
/// that already have enough material.
#[derive(Debug, Clone, PartialEq)]
pub struct SprayMask {
    cell_m: f64,
    cells: std::collections::HashSet<(i64, i64)>,
}

impl SprayMask {
    /// The mask of `points` (world x/y, metres, on a grid of `cell_m`) grown by `margin_m`.
    pub fn new(points: impl IntoIterator<Item = [f64; 2]>, cell_m: f64, margin_m: f64) -> Self {
        let r = (margin_m / cell_m).ceil() as i64;
        let mut cells = std::collections::HashSet::new();
        for [x, y] in points {
            let (cx, cy) = ((x / cell_m).round() as i64, (y / cell_m).round() as i64);
            for dy in -r..=r {
                for dx in -r..=r {
                    if (dx * dx + dy * dy) as f64 * cell_m * cell_m <= margin_m * margin_m {
                        cells.insert((cx + dx, cy + dy));
                    }
                }
            }
        }
        Self { cell_m, cells }
    }

    /// The mask with the gun open up to `overspray_m` past the edges of `panel` wherever
    /// the nearest cell of the panel's outline is in the mask: a correction that reaches the
    /// part's edge sprays on past it, as the full passes do, instead of closing the gun
    /// where its footprint still lays material on the edge.
    fn past_edges(&self, panel: &Area, overspray_m: f64) -> Self {
        let index = |v: f64| (v / self.cell_m).round() as i64;
        let ([x0, x1], [y0, y1]) = ([panel.min_x_m, panel.max_x_m].map(index), [panel.min_y_m, panel.max_y_m].map(index));
        let r = (overspray_m / self.cell_m).round() as i64;
        let mut cells = self.cells.clone();
        for iy in y0 - r..=y1 + r {
            for ix in x0 - r..=x1 + r {
                let nearest = (ix.clamp(x0, x1), iy.clamp(y0, y1));
                if nearest != (ix, iy) && self.cells.contains(&nearest) {
                    cells.insert((ix, iy));
                }
            }
        }
        Self { cell_m: self.cell_m, cells }
    }

    /// Whether the gun is open with the nozzle above (`x`, `y`).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        self.cells.contains(&((x / self.cell_m).round() as i64, (y / self.cell_m).round() as i64))
    }

    /// The runs of consecutive poses of a pass whose working point lies over the mask (the
    /// point `landing_m` along the working axis: the nozzle itself for a raster over the
    /// plane, where the jet lands below it; where the jet lands for one bent onto the relief,
    /// [`robots::RasterPath::speed_point_m`]), at least two poses each.
    fn runs(&self, poses: &[TimedPose], landing_m: f64) -> Vec<Vec<TimedPose>> {
        let mut runs = Vec::new();
        let mut run: Vec<TimedPose> = Vec::new();
        for pose in poses {
            let t = pose.position() + pose.working_axis() * landing_m;
            if self.contains(t.x, t.y) {
                run.push(*pose);
            } else if !run.is_empty() {
                runs.push(std::mem::take(&mut run));
            }
        }
        runs.push(run);
        runs.retain(|r| r.len() >= 2);
        runs
    }
}

/// How one working pass set is run: the tool's speed, stand-off and raster line spacing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassSetting {
    /// TCP speed, m/s.
    pub speed_m_per_s: f64,
    /// Stand-off of the TCP from the working surface, metres.
    pub standoff_m: f64,
    /// Distance between the raster's lines, metres.
    pub line_spacing_m: f64,
}

impl From<gfs::deposition::NozzleSetting> for PassSetting {
    /// The GFS's nozzle setting, each of its passes.
    fn from(s: gfs::deposition::NozzleSetting) -> Self {
        Self { speed_m_per_s: s.speed_m_per_s, standoff_m: s.standoff_m, line_spacing_m: s.line_spacing_m }
    }
}

/// What working the part did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WorkOutcome {
    /// Robot time, seconds.
    pub duration_s: f64,
    /// Material that left the nozzle, kg.
    pub sprayed_kg: f64,
    /// Material that stayed on the part, kg.
    pub deposited_kg: f64,
    /// Material that bounced off the surface, kg (the rest of what did not stay went past
    /// the part's edges).
    pub rebound_kg: f64,
    /// Share of the worked footprint that had set (roller and trowel).
    pub set_fraction: f64,
    /// Linear moves that could not reach the requested speed.
    pub speed_warnings: usize,
    /// Smallest clearance of the arm and tool to the cell's obstacles, metres.
    pub min_clearance_m: Option<f64>,
    /// The true TCP path of the working passes (for the recording).
    pub tcp_path_m: Vec<[f32; 3]>,
}

/// One camera's acquisition at one scan pose, with what the controller reported.
#[derive(Debug, Clone)]
pub struct Shot {
    /// Index of the camera in the rig.
    pub camera: usize,
    /// The frames, metadata (reported intrinsics) and ground truth (from a scan, without
    /// the cell ids, which the scan's [`ScannedView`] keeps).
    pub acquisition: Acquisition,
    /// The flange pose the controller reported (nominal kinematics).
    pub reported_base_from_tool0: Isometry3<f64>,
    /// The sensor temperature during the acquisition, °C.
    pub sensor_temperature_c: f64,
}

/// One flange move of the true robot: how long it took, where tool0 really is and what the
/// controller reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlangeMove {
    /// Motion time, seconds.
    pub duration_s: f64,
    /// The true flange pose (kinematic errors and repeatability noise).
    pub true_base_from_tool0: Isometry3<f64>,
    /// The flange pose the controller reports (nominal kinematics).
    pub reported_base_from_tool0: Isometry3<f64>,
}

/// What the simulator keeps of one shot once its frames went to the GFS: the driver's
/// metadata and, for scoring only, which surface cell each pixel saw.
#[derive(Debug, Clone)]
pub struct ScannedView {
    /// Index of the camera in the rig.
    pub camera: usize,
    /// What the driver reported (reported intrinsics; `pose` is the true pose).
    pub meta: CameraMeta,
    /// The ground truth's surface cell per pixel (`u32::MAX` where the ray hit no cell).
    pub truth_cell_id: Vec<u32>,
}

/// A complete scan of the part.
#[derive(Debug, Clone)]
pub struct ScanOutcome {
    /// Every camera at every pose, in the order the shots were delivered.
    pub views: Vec<ScannedView>,
    /// Robot and acquisition time, seconds.
    pub duration_s: f64,
    /// Number of poses.
    pub poses: usize,
}

/// The simulated cell.
pub struct Cell {
    robot: Arc<Robot>,
    errors: PoseErrorModel,
    repeatability_rng: ChaCha8Rng,
    process_rng: ChaCha8Rng,
    acquisition_seed: u64,
    acquisitions: u64,
    /// Table, floor and the mould with the part on it (see [`mould_obstacle`]).
    obstacles: Obstacles,
    /// The camera rig's housings on tool0, present whatever the tool.
    rig_collision: Vec<robots::Geometry>,
    joints: [f64; 6],
    /// The material on the mould (the process model's true state).
    pub material: MaterialState,
    /// The four cameras (nominal and true mounts, true lenses).
    pub rig: Rig,
    /// Cell clock, seconds.
    pub clock_s: f64,
    /// The panel frame: origin at the mould centre on its mean top surface, z up.
    pub base_from_panel: Isometry3<f64>,
    /// Panel extent along x and y, metres.
    pub size_m: [f64; 2],
    /// Per mould cell, the cosine between the design's thickness direction and the vertical
    /// ([`sim::design::DesignModel::thickness_cosines`]): what the true thickness is scored
    /// along. Computed once; the mould does not change.
    pub thickness_cosines: Vec<f32>,
    /// The mould's relief that spray passes follow (`process.spray.follow_relief_m`): its
    /// heights smoothed, metres above the grid datum; `None`: passes over the panel's plane.
    relief_m: Option<Vec<f32>>,
    scenario: Scenario,
    thermal_start_c: f64,
}

/// A raster planned for the cell: the tool path, the arm's trajectory along it, and the
/// least clearance of the arm and tool from the obstacles they may not touch (none when
/// there is no such pair).
struct Planned {
    path: robots::RasterPath,
    trajectory: Trajectory,
    min_clearance_m: Option<f64>,
}

/// Loads a scenario's arm from its URDF (`robot.urdf`) with the scenario's policy for missing
/// collision meshes; a mesh not found under the default policy says how to run without it.
fn load_robot(path: &std::path::Path, missing: MissingMeshes) -> Result<Robot> {
    let options = robots::UrdfOptions {
        missing_meshes: match missing {
            MissingMeshes::Error => robots::MissingMeshes::Error,
            MissingMeshes::Skip => robots::MissingMeshes::Skip,
        },
        ..robots::UrdfOptions::default()
    };
    let chain = robots::Chain::from_urdf_file_with(path, &options);
    let hint = if matches!(chain, Err(robots::UrdfError::MeshNotFound { .. })) {
        "; robot.missing_meshes = \"skip\" runs without the meshes that cannot be found, leaving their links unchecked"
    } else {
        ""
    };
    chain
        .map_err(robots::RobotError::from)
        .and_then(Robot::from_chain)
        .with_context(|| format!("loading the robot from {} (robot.urdf{hint})", path.display()))
}

impl Cell {
    /// Builds the cell of a scenario.
    pub fn new(scenario: &Scenario) -> Result<Self> {
        let seed = scenario.scenario.seed;
        let robot = Arc::new(match &scenario.robot.urdf {
            Some(urdf) => load_robot(&scenario.dir.join(urdf), scenario.robot.missing_meshes)?,
            None => Robot::irb4600_60_205().context("loading the bundled IRB4600 URDF")?,
        });
        let spec = if scenario.robot.pose_errors {
            PoseErrorSpec::default()
        } else {
            PoseErrorSpec {
                absolute_rms_m: 0.0,
                repeatability_rp_m: 0.0,
                ..PoseErrorSpec::default()
            }
        };
        let errors = PoseErrorModel::new(&robot, &spec, &mut sim::rng::component_rng(seed, "robot.errors"))
            .context("building the robot's pose error model")?;
        let centre = Vector3::from(scenario.mould.centre_m);
        let grid = sim::grid::GridSpec::centred(centre, scenario.mould.size_m, scenario.mould.cell_m)
            .context("building the mould grid")?;
        let mould = match scenario.mould.kind {
            MouldKind::Flat => sim::mould::Mould::flat(grid),
            MouldKind::Irregular => sim::mould::Mould::irregular(
                grid,
                &scenario.mould.irregular,
                &mut sim::rng::component_rng(seed, "mould"),
            )
            .context("generating the irregular mould")?,
            MouldKind::Mesh => {
                let mesh = scenario.mould.mesh.as_ref().context("mould.mesh is missing")?;
                sim::mould::Mould::from_mesh_file(&scenario.dir.join(&mesh.path), mesh.unit, scenario.mould.cell_m)
                    .context("rasterising the mould mesh")?
            }
        };
        let grid = *mould.grid();
        let size_m = [grid.nx as f64 * grid.cell_m, grid.ny as f64 * grid.cell_m];
        let panel_centre = Vector3::new(
            grid.origin_m.x + 0.5 * (grid.nx - 1) as f64 * grid.cell_m,
            grid.origin_m.y + 0.5 * (grid.ny - 1) as f64 * grid.cell_m,
            grid.origin_m.z + mean(mould.height_m()),
        );
        let base_from_panel = Isometry3::from_parts(Translation3::from(panel_centre), UnitQuaternion::identity());
        let material = MaterialState::new(mould, scenario.material.clone(), 0.0, sim::rng::sub_seed(seed, "material"))
            .context("creating the material state")?;
        let camera = scenario.scan.camera.config().context("configuring the ToF cameras")?;
        let rig_design = CameraRig::four_around_tool();
        let rig_collision = rig_design.collision();
        let mounts: Vec<(String, Isometry3<f64>)> = rig_design.cameras.into_iter().map(|c| (c.name, c.tool0_from_camera)).collect();
        let mount_error = if scenario.scan.mount_errors {
            sim::tof::MountError::default()
        } else {
            sim::tof::MountError { translation_sigma_m: 0.0, rotation_sigma_rad: 0.0 }
        };
        let rig = Rig::new(&mounts, &camera, &mount_error, sim::rng::sub_seed(seed, "rig"))
            .context("building the camera rig")?;
        let thermal_start_c = scenario
            .conditions
            .sensor_temperature_c
            .unwrap_or(camera.systematic.calibration_temperature_c);
        let mut obstacles = Obstacles::new();
        // The table under the mould, its top 5 mm below the mould's lowest point.
        let table_top = grid.origin_m.z + min(material.mould().height_m()) - 0.005;
        obstacles.add_box(
            "table",
            Isometry3::translation(panel_centre.x, panel_centre.y, table_top - 0.05),
            Vector3::new(size_m[0] + 0.2, size_m[1] + 0.2, 0.1),
        );
        obstacles.add_box("floor", Isometry3::translation(0.0, 0.0, -0.05), Vector3::new(6.0, 6.0, 0.1));
        let design = &scenario.design;
        let part_allowance_m = design.gfrc_thickness_m + design.concrete_thickness_m + design.tolerance_high_m;
        obstacles.add_boxes("mould", mould_obstacle(material.mould(), table_top, part_allowance_m));
        let thickness_cosines = scenario.design.model().thickness_cosines(material.mould());
        let relief_m = scenario.process.spray.follow_relief_m.map(|sigma| material.mould().smoothed_height_m(sigma));
        Ok(Self {
            robot,
            errors,
            repeatability_rng: sim::rng::component_rng(seed, "robot.repeatability"),
            process_rng: sim::rng::component_rng(seed, "process"),
            acquisition_seed: sim::rng::sub_seed(seed, "acquisition"),
            acquisitions: 0,
            obstacles,
            rig_collision,
            joints: HOME_JOINTS,
            material,
            rig,
            clock_s: 0.0,
            base_from_panel,
            size_m,
            thickness_cosines,
            relief_m,
            scenario: scenario.clone(),
            thermal_start_c,
        })
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The current joint configuration.
    pub fn joints(&self) -> [f64; 6] {
        self.joints
    }

    /// The tool of a production step.
    pub fn tool(step: ProductionStep) -> Tool {
        match step {
            ProductionStep::I | ProductionStep::III => Tool::spray_nozzle(),
            ProductionStep::II => Tool::roller(),
            ProductionStep::IV => Tool::trowel(),
        }
    }

    /// The working surface's height above the panel frame for a step: the mould for
    /// spraying GFRC, the GFRC's design surface for compaction and concrete, the total
    /// design surface for trowelling.
    fn working_height_m(&self, step: ProductionStep) -> f64 {
        let d = &self.scenario.design;
        match step {
            ProductionStep::I => 0.0,
            ProductionStep::II | ProductionStep::III => d.gfrc_thickness_m,
            ProductionStep::IV => d.gfrc_thickness_m + d.concrete_thickness_m,
        }
    }

    /// The working surface of a spray step over the smoothed relief at world `(x, y)`
    /// (clamped to the mould): its height and upward normal. The layers below are laid
    /// vertically on it, as [`Self::working_height_m`] lays them on the plane.
    fn relief_at(&self, relief_m: &[f32], step: ProductionStep, x: f64, y: f64) -> (f64, Vector3<f64>) {
        let grid = self.material.grid();
        // Beyond the mould (the run-ups, the lines past its sides) the surface goes on as at
        // its edge, the slope taken a cell inside it, so the path does not kink there.
        let d = grid.cell_m;
        let inside = |v: f64, lo: f64, hi: f64| v.max(lo).min(hi);
        let (x, y) = (inside(x, grid.x_m(1), grid.x_m(grid.nx.saturating_sub(2))), inside(y, grid.y_m(1), grid.y_m(grid.ny.saturating_sub(2))));
        let h = |x: f64, y: f64| grid.sample(relief_m, x, y);
        let (gx, gy) = ((h(x + d, y) - h(x - d, y)) / (2.0 * d), (h(x, y + d) - h(x, y - d)) / (2.0 * d));
        (grid.origin_m.z + h(x, y) + self.working_height_m(step), Vector3::new(-gx, -gy, 1.0).normalize())
    }

    /// The whole panel, world x/y.
    pub fn panel_area(&self) -> Area {
        let c = self.base_from_panel.translation.vector;
        let [hx, hy] = self.size_m.map(|s| 0.5 * s);
        Area {
            min_x_m: c.x - hx,
            max_x_m: c.x + hx,
            min_y_m: c.y - hy,
            max_y_m: c.y + hy,
        }
    }

    /// The default pass setting of a step from the scenario's process section.
    pub fn default_setting(&self, step: ProductionStep) -> PassSetting {
        let p = &self.scenario.process;
        match step {
            ProductionStep::I | ProductionStep::III => PassSetting {
                speed_m_per_s: p.spray.speed_m_per_s,
                standoff_m: p.spray.standoff_m,
                line_spacing_m: p.spray.line_spacing_m,
            },
            ProductionStep::II => PassSetting {
                speed_m_per_s: p.compaction.speed_m_per_s,
                standoff_m: 0.0,
                line_spacing_m: p.compaction.line_spacing_m,
            },
            ProductionStep::IV => PassSetting {
                speed_m_per_s: p.trowel.speed_m_per_s,
                standoff_m: 0.0,
                line_spacing_m: p.trowel.line_spacing_m,
            },
        }
    }

    /// Works the part with the step's tool: a raster over the whole panel (`area` = `None`)
    /// or over one area, at `setting`, moving the true robot and applying the tool to the
    /// material along the true TCP path. Advances the clock by the robot time.
    /// With a `mask`, the spray gun is open only over it (spraying steps). A spraying
    /// step's area or mask that reaches past the panel's edge goes on to 1.5 footprint
    /// sigmas past it, as the full passes' lines do (`overspray_m`), so that a correction
    /// at the edge lays its thickness up to the edge.
    pub fn work(&mut self, step: ProductionStep, area: Option<Area>, setting: PassSetting, mask: Option<&SprayMask>) -> Result<WorkOutcome> {
        let process = self.scenario.process.clone();
        self.work_with(step, area, setting, mask, &process)
    }

    /// [`Cell::work`] with other tools than the scenario's (`process`'s nozzle, roller and
    /// trowel): a tool set up badly on purpose, for the deliberate defects of sample panels.
    pub fn work_with(
        &mut self,
        step: ProductionStep,
        area: Option<Area>,
        setting: PassSetting,
        mask: Option<&SprayMask>,
        process: &ProcessSpec,
    ) -> Result<WorkOutcome> {
        let tool = Self::tool(step);
        // None past the edge for the line tools, whose rasters end at it.
        let (panel, overspray) = (self.panel_area(), self.overspray_m(step, setting));
        let area = area.map(|a| a.past_edges(&panel, overspray));
        let mask = mask.map(|m| m.past_edges(&panel, overspray));
        let Planned { path, trajectory, min_clearance_m } = self.plan_work(self.joints, step, area, setting)?;
        let mut outcome = WorkOutcome {
            duration_s: trajectory.duration_s(),
            speed_warnings: trajectory.warnings().len(),
            min_clearance_m,
            ..WorkOutcome::default()
        };
        let passes = self.pass_poses(&trajectory, &tool, step)?;
        for poses in &passes {
            outcome.tcp_path_m.extend(poses.iter().map(|p| {
                let t = p.world_from_tcp.translation.vector;
                [t.x as f32, t.y as f32, t.z as f32]
            }));
            match step {
                ProductionStep::I | ProductionStep::III => {
                    let layer = if step == ProductionStep::I { Layer::Gfrc } else { Layer::Concrete };
                    let mut nozzle = process.spray.nozzle.clone();
                    nozzle.flux_kg_per_s *= self.scenario.faults.pump_flow_factor;
                    let runs = match &mask {
                        Some(mask) => mask.runs(poses, path.speed_point_m),
                        None => vec![poses.clone()],
                    };
                    for run in &runs {
                        let report = self
                            .material
                            .spray(layer, &nozzle, run, &mut self.process_rng)
                            .with_context(|| format!("spraying in step {}", step.name()))?;
                        outcome.sprayed_kg += report.sprayed_kg;
                        outcome.deposited_kg += report.deposited_kg;
                        outcome.rebound_kg += report.rebound_kg;
                    }
                }
                ProductionStep::II => {
                    let roller = &process.compaction.roller;
                    let report = self.material.roll(roller, poses).context("rolling in step II")?;
                    outcome.set_fraction = outcome.set_fraction.max(report.set_fraction);
                }
                ProductionStep::IV => {
                    let trowel = &process.trowel.trowel;
                    let report = self
                        .material
                        .trowel(trowel, poses, &mut self.process_rng)
                        .context("trowelling in step IV")?;
                    outcome.set_fraction = outcome.set_fraction.max(report.set_fraction);
                }
            }
        }
        self.joints = trajectory.final_joints();
        self.advance(trajectory.duration_s())?;
        Ok(outcome)
    }

    /// Plans one raster of `step`'s tool from the joints `from`, over the whole panel or
    /// `area`, at `setting`, and checks it for collisions; nothing moves.
    fn plan_work(&self, from: [f64; 6], step: ProductionStep, area: Option<Area>, setting: PassSetting) -> Result<Planned> {
        let tool = Self::tool(step);
        let overspray = self.overspray_m(step, setting);
        let spec = RasterSpec {
            base_from_patch: self.base_from_panel * Isometry3::translation(0.0, 0.0, self.working_height_m(step)),
            size_x_m: self.size_m[0],
            size_y_m: self.size_m[1] + 2.0 * overspray,
            standoff_m: setting.standoff_m,
            line_spacing_m: setting.line_spacing_m,
            run_up_m: self.run_up_m(step),
        };
        let region = area.map(|a| {
            let c = self.base_from_panel.translation.vector;
            PatchRegion {
                min_x_m: a.min_x_m - c.x,
                max_x_m: a.max_x_m - c.x,
                min_y_m: a.min_y_m - c.y,
                max_y_m: a.max_y_m - c.y,
            }
        });
        let mut path = raster(&spec, region.as_ref()).context("planning the raster")?;
        if let (Some(relief), ProductionStep::I | ProductionStep::III) = (&self.relief_m, step) {
            path = follow_surface(&path, setting.standoff_m, FOLLOW_STEP_M, |x, y| self.relief_at(relief, step, x, y))
                .context("bending the raster onto the relief")?;
        }
        let mut builder = TrajectoryBuilder::new(Arc::clone(&self.robot), tool.clone(), from, MotionLimits::default())
            .context("starting the motion plan")?;
        plan_raster(&mut builder, &path, setting.speed_m_per_s, APPROACH_M)
            .with_context(|| format!("planning the step {} raster", step.name()))?;
        let trajectory = builder.build();
        let pressing = matches!(step, ProductionStep::II | ProductionStep::IV);
        let min_clearance_m = self.clearance(&trajectory, &tool, pressing, &format!("the step {} trajectory", step.name()))?;
        Ok(Planned { path, trajectory, min_clearance_m })
    }

    /// Plans, without moving the arm or touching the part, what the production of `steps`
    /// asks of the robot whatever the checks decide: each step's raster over the whole
    /// panel at the scenario's stand-off and line spacing, checked for collisions, and,
    /// after the steps for which `scanned` is true, the joint moves to every scan pose, in
    /// the run's order from the home configuration. A panel out of the arm's reach, a
    /// stand-off it cannot hold or a path that collides then fails in a fraction of a
    /// second, with the message the run would give, instead of after the commissioning.
    /// Not planned: the corrections (over regions of the panel, at
    /// `process.spray.correction_standoff_m` where that is set) and the deliberate defects.
    pub fn preflight(&self, steps: &[ProductionStep], scanned: impl Fn(ProductionStep) -> bool) -> Result<()> {
        let mut joints = HOME_JOINTS;
        for &step in steps {
            let planned = self
                .plan_work(joints, step, None, self.default_setting(step))
                .with_context(|| format!("checking the step {} raster before the run", step.name()))?;
            joints = planned.trajectory.final_joints();
            if scanned(step) {
                for pose in self.scan_poses(step) {
                    joints = self
                        .plan_flange_move(joints, &pose, &Self::tool(step))
                        .with_context(|| format!("checking the moves to the scan poses after step {} before the run", step.name()))?
                        .final_joints();
                }
            }
        }
        Ok(())
    }

    /// How far the raster reaches beyond the panel's side edges: spraying continues 1.5
    /// footprint sigmas past the edge (onto the formwork), as shotcrete practice sprays
    /// past edges, so that the edge of the part gets nearly the full thickness (the outer
    /// lines lie half a line spacing inside that reach: README, limitations); none for the
    /// line tools.
    fn overspray_m(&self, step: ProductionStep, setting: PassSetting) -> f64 {
        match step {
            ProductionStep::I | ProductionStep::III => {
                1.5 * self.scenario.process.spray.nozzle.footprint_sigma_m(setting.standoff_m)
            }
            _ => 0.0,
        }
    }

    /// Run-up beyond the panel edge: the spray footprint's reach for the nozzle (so that the
    /// nozzle is at speed over the part), a few centimetres for line tools.
    fn run_up_m(&self, step: ProductionStep) -> f64 {
        match step {
            ProductionStep::I | ProductionStep::III => {
                let nozzle = &self.scenario.process.spray.nozzle;
                2.0 * nozzle.footprint_sigma_m(self.scenario.process.spray.standoff_m)
            }
            _ => 0.03,
        }
    }

    /// The true TCP poses of each working pass, on the cell clock. Line tools get their
    /// pose turned a quarter turn about the working axis: `robots` runs passes along TCP x
    /// with the roller axle and the trowel's long edge along TCP y, while `sim`'s line
    /// tools take the axle or edge along their x axis.
    fn pass_poses(&self, trajectory: &Trajectory, tool: &Tool, step: ProductionStep) -> Result<Vec<Vec<TimedPose>>> {
        let line_tool = matches!(step, ProductionStep::II | ProductionStep::IV);
        let quarter_turn = Isometry3::rotation(Vector3::z() * FRAC_PI_2);
        let mut passes = Vec::new();
        for seg in trajectory.segments().iter().filter(|s| matches!(s.role, SegmentRole::Pass(_))) {
            let n = ((seg.duration_s / TOOL_SAMPLE_S).ceil() as usize).max(1);
            let mut poses = Vec::with_capacity(n + 1);
            for k in 0..=n {
                let t = seg.start_s + seg.duration_s * k as f64 / n as f64;
                let joints = trajectory.joints_at(t).context("sampling the trajectory")?;
                let base_from_tool0 = self.errors.true_base_from_tool0_without_noise(&joints);
                let mut world_from_tcp = base_from_tool0 * tool.tool0_from_tcp;
                if line_tool {
                    world_from_tcp *= quarter_turn;
                }
                poses.push(TimedPose { time_s: self.clock_s + t, world_from_tcp });
            }
            passes.push(poses);
        }
        Ok(passes)
    }

    /// The least clearance along `trajectory` of the arm, `tool` and the camera rig from the
    /// cell's obstacles; an error naming `what`, the bodies and the time where any two touch.
    /// A `pressing` tool (a roller or trowel at work) may touch the part and the table under
    /// it; nothing else may.
    fn clearance(&self, trajectory: &Trajectory, tool: &Tool, pressing: bool, what: &str) -> Result<Option<f64>> {
        let mut model = CollisionModel::new(&self.robot, tool);
        model.attach(&self.robot, "camera_rig", &self.rig_collision);
        if pressing {
            model.allow_contact(tool.name.clone(), "table").allow_contact(tool.name.clone(), "mould");
        }
        let clearance = model
            .trajectory_clearance(trajectory, &self.obstacles, 0.05)
            .context("checking the trajectory for collisions")?;
        // parry's distance is 0 for shapes that touch or overlap.
        if let Some(c) = &clearance
            && c.clearance.distance_m <= 0.0
        {
            bail!("{what} collides: {} meets {} at t = {:.2} s", c.clearance.body, c.clearance.obstacle, c.time_s);
        }
        Ok(clearance.map(|c| c.clearance.distance_m))
    }

    fn advance(&mut self, dt_s: f64) -> Result<()> {
        self.clock_s += dt_s;
        self.material.advance_to(self.clock_s).context("advancing the material clock")?;
        Ok(())
    }

    /// Advances the clock without moving (e.g. GFS processing time).
    pub fn wait(&mut self, dt_s: f64) -> Result<()> {
        self.advance(dt_s)
    }

    /// The scan poses of the flange: a grid over the panel at the scan stand-off, tool0
    /// pointing down; with two views a second set tilted about the panel's y axis so that
    /// every area is also seen obliquely.
    pub fn scan_poses(&self, step: ProductionStep) -> Vec<Isometry3<f64>> {
        let s = &self.scenario.scan;
        let cam = &self.rig.cameras[0].camera.config().reported;
        // The footprint of one pose: the shorter image side at the stand-off (every area is
        // seen by at least one camera; the cameras' tilts make their views overlap).
        let footprint = 2.0 * s.standoff_m * (0.5 * f64::from(cam.height) / cam.fy);
        let step_m = footprint * (1.0 - s.overlap);
        let counts = self.size_m.map(|size| {
            if size <= footprint { 1 } else { ((size - footprint) / step_m).ceil() as usize + 1 }
        });
        let mount_z = CameraRig::MOUNT_Z_M;
        let surface_z = self.working_height_m(step) + self.layer_just_worked_m(step);
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let mut poses = Vec::new();
        for view in 0..s.views {
            let tilt = if view == 0 { UnitQuaternion::identity() } else { UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 20f64.to_radians()) };
            for iy in 0..counts[1] {
                for ix in 0..counts[0] {
                    let offset = |n: usize, i: usize, size: f64| {
                        if n == 1 { 0.0 } else { -0.5 * (size - footprint) + i as f64 * (size - footprint) / (n - 1) as f64 }
                    };
                    let target = Point3::new(offset(counts[0], ix, self.size_m[0]), offset(counts[1], iy, self.size_m[1]), surface_z);
                    // tool0 above the target looking down (tilted for the second view),
                    // cameras `standoff` from the surface.
                    let rotation = tilt * down;
                    let eye = target - rotation * Vector3::new(0.0, 0.0, s.standoff_m + mount_z);
                    poses.push(self.base_from_panel * Isometry3::from_parts(Translation3::from(eye.coords), rotation));
                }
            }
        }
        poses
    }

    /// The design thickness of the layer the step just worked (the surface to scan lies on
    /// top of it): GFRC after I and II, concrete after III and IV, minus what
    /// `working_height_m` already counts.
    fn layer_just_worked_m(&self, step: ProductionStep) -> f64 {
        let d = &self.scenario.design;
        match step {
            ProductionStep::I => d.gfrc_thickness_m,
            ProductionStep::III => d.concrete_thickness_m,
            ProductionStep::II | ProductionStep::IV => 0.0,
        }
    }

    /// Scans the part after `step`: moves to every scan pose (true robot), acquires with
    /// every camera (true camera poses, the surface as it is now) and records the pose the
    /// controller reports. Each shot is handed to `deliver` as soon as it is taken, as a
    /// camera driver streams its frames, so that a scan never holds more than one pose's
    /// frames; the outcome keeps each shot's metadata and truth. Advances the clock by the
    /// motion, settling and acquisition time.
    pub fn scan(&mut self, step: ProductionStep, mut deliver: impl FnMut(Shot) -> Result<()>) -> Result<ScanOutcome> {
        let poses = self.scan_poses(step);
        let frames = self.scenario.scan.frames;
        let start = self.clock_s;
        let mut views = Vec::with_capacity(poses.len() * self.rig.cameras.len());
        for base_from_tool0 in &poses {
            let FlangeMove { duration_s, true_base_from_tool0: true_tool0, reported_base_from_tool0: reported } =
                self.move_flange_to(base_from_tool0, &Self::tool(step)).context("moving to a scan pose")?;
            self.advance(duration_s + SETTLE_S)?;
            let surface = self.material.surface(self.clock_s);
            let mut scene = Scene::with_surface(&surface);
            if self.scenario.faults.slurry_on_windows {
                scene.extend(self.slurry_films(&true_tool0)?).context("placing the slurry on the camera windows")?;
            }
            let temperature = self.sensor_temperature_c();
            let thermal = ThermalState { sensor_temperature_c: temperature };
            let seed = self.acquisition_seed.wrapping_add(self.acquisitions);
            self.acquisitions += 1;
            let acquisitions = self
                .rig
                .acquire(&scene, &true_tool0, frames, &thermal, seed)
                .context("acquiring ToF frames")?;
            for (camera, mut acquisition) in acquisitions.into_iter().enumerate() {
                views.push(ScannedView {
                    camera,
                    meta: acquisition.meta.clone(),
                    truth_cell_id: std::mem::take(&mut acquisition.truth.cell_id),
                });
                deliver(Shot {
                    camera,
                    acquisition,
                    reported_base_from_tool0: reported,
                    sensor_temperature_c: temperature,
                })?;
            }
            self.advance(frames as f64 / CAMERA_FPS)?;
        }
        Ok(ScanOutcome {
            duration_s: self.clock_s - start,
            poses: poses.len(),
            views,
        })
    }

    /// The planted slurry fault: a grey matte film (albedo 0.3, an assumption for cement
    /// paste) 5 mm in front of every camera, covering its whole field of view.
    fn slurry_films(&self, world_from_tool0: &Isometry3<f64>) -> Result<Vec<SceneObject>> {
        let material = Material::matte(0.3)?;
        Ok(self
            .rig
            .cameras
            .iter()
            .map(|camera| {
                let film = camera.world_from_camera(world_from_tool0) * Translation3::new(0.0, 0.0, 0.005);
                SceneObject { shape: Shape::Rectangle { world_from_local: film, half_extents_m: [0.02, 0.02] }, material }
            })
            .collect())
    }

    /// Moves the true robot to the flange pose `base_from_tool0` (a joint move from where it
    /// is with `tool` mounted, checked for collisions) and returns the motion time, where
    /// tool0 really is (the arm's kinematic errors plus fresh repeatability noise) and what
    /// the controller reports (nominal kinematics). The clock is left alone: the caller
    /// advances it.
    pub fn move_flange_to(&mut self, base_from_tool0: &Isometry3<f64>, tool: &Tool) -> Result<FlangeMove> {
        let motion = self.plan_flange_move(self.joints, base_from_tool0, tool)?;
        self.joints = motion.final_joints();
        Ok(FlangeMove {
            duration_s: motion.duration_s(),
            true_base_from_tool0: self.errors.true_base_from_tool0(&self.joints, &mut self.repeatability_rng),
            reported_base_from_tool0: self.errors.reported_base_from_tool0(&self.joints),
        })
    }

    /// Plans a joint move from the joints `from` to the flange pose `base_from_tool0` with
    /// `tool` mounted, checked for collisions of the arm, the tool and the camera rig.
    fn plan_flange_move(&self, from: [f64; 6], base_from_tool0: &Isometry3<f64>, tool: &Tool) -> Result<Trajectory> {
        // The target is the flange's pose, so the plan is the bare flange's.
        let mut builder = TrajectoryBuilder::new(Arc::clone(&self.robot), Tool::bare_flange(), from, MotionLimits::default())
            .context("starting the flange motion")?;
        builder
            .joint_move_to_pose(base_from_tool0, SegmentRole::Transit)
            .context("planning a joint move to a flange pose")?;
        let trajectory = builder.build();
        self.clearance(&trajectory, tool, false, "the joint move")?;
        Ok(trajectory)
    }

    /// Puts the arm back in its home configuration (after commissioning, which runs off the
    /// production clock).
    pub fn return_home(&mut self) {
        self.joints = HOME_JOINTS;
    }

    fn sensor_temperature_c(&self) -> f64 {
        self.thermal_start_c + self.scenario.conditions.temperature_drift_k_per_h * self.clock_s / 3600.0
    }
}

fn mean(values: &[f32]) -> f64 {
    values.iter().map(|&v| f64::from(v)).sum::<f64>() / values.len().max(1) as f64
}

/// Side of the columns the mould obstacle is made of, metres. A choice between fidelity and
/// count: a column's top lies above the thickest part the design allows at any point under
/// it by at most its diagonal times the steepest slope (about 27 mm on the shipped irregular
/// relief's 44°), and a 1 m² panel is 2500 columns before the merge.
const MOULD_COLUMN_M: f64 = 0.02;

/// The mould with the part on it as an obstacle, base frame, as boxes for
/// [`Obstacles::add_boxes`]: square columns of [`MOULD_COLUMN_M`] from the table top up to
/// the highest mould point under each, raised by `allowance_m` (the thickest part the design
/// allows), neighbours of the same height merged into one box (a flat mould is one box: a
/// body above a field of equal columns would otherwise be measured against each of them).
/// Columns are solid, so a body that passes into the relief between two samples of a
/// trajectory still reads as touching it, and their tops lie above the part, so a clearance
/// to them is never more than to the part.
fn mould_obstacle(mould: &sim::mould::Mould, table_top_m: f64, allowance_m: f64) -> Vec<(Isometry3<f64>, Vector3<f64>)> {
    let grid = mould.grid();
    let per_column = ((MOULD_COLUMN_M / grid.cell_m).round() as usize).max(1);
    let heights = mould.height_m();
    // Column edges along x and y: the cells' centres lie half a cell inside them.
    let edges = |n: usize, at: &dyn Fn(usize) -> f64| -> Vec<f64> {
        let mut e: Vec<f64> = (0..n).step_by(per_column).map(|i| at(i) - 0.5 * grid.cell_m).collect();
        e.push(at(n - 1) + 0.5 * grid.cell_m);
        e
    };
    let (xs, ys) = (edges(grid.nx, &|i| grid.x_m(i)), edges(grid.ny, &|i| grid.y_m(i)));
    let (cols, rows) = (xs.len() - 1, ys.len() - 1);
    let tops: Vec<f64> = (0..rows)
        .flat_map(|cy| (0..cols).map(move |cx| (cx, cy)))
        .map(|(cx, cy)| {
            let (x0, y0) = (cx * per_column, cy * per_column);
            let (x1, y1) = ((x0 + per_column).min(grid.nx), (y0 + per_column).min(grid.ny));
            let highest = (y0..y1).flat_map(|iy| (x0..x1).map(move |ix| heights[iy * grid.nx + ix])).fold(f32::NEG_INFINITY, f32::max);
            (grid.origin_m.z + f64::from(highest) + allowance_m).max(table_top_m + grid.cell_m)
        })
        .collect();
    // Runs of equal height along each row of columns, then runs that repeat row after row
    // grown into one rectangle: (first column, end column, first row, height).
    let mut boxes: Vec<(usize, usize, usize, usize, f64)> = Vec::new();
    let mut open: Vec<(usize, usize, usize, f64)> = Vec::new();
    for (cy, row) in tops.chunks(cols).enumerate() {
        let mut runs = Vec::new();
        let mut start = 0;
        for cx in 1..=cols {
            if cx == cols || row[cx] != row[start] {
                runs.push((start, cx, row[start]));
                start = cx;
            }
        }
        let (mut still_open, closed): (Vec<_>, Vec<_>) = open.drain(..).partition(|&(a, b, _, h)| runs.contains(&(a, b, h)));
        boxes.extend(closed.into_iter().map(|(a, b, first, h)| (a, b, first, cy, h)));
        for (a, b, h) in runs {
            if !still_open.iter().any(|&(oa, ob, _, oh)| (oa, ob, oh) == (a, b, h)) {
                still_open.push((a, b, cy, h));
            }
        }
        open = still_open;
    }
    boxes.extend(open.into_iter().map(|(a, b, first, h)| (a, b, first, rows, h)));
    boxes
        .into_iter()
        .map(|(a, b, first, end, top_m)| {
            let (lo_x, hi_x, lo_y, hi_y) = (xs[a], xs[b], ys[first], ys[end]);
            let height = top_m - table_top_m;
            (
                Isometry3::translation(0.5 * (lo_x + hi_x), 0.5 * (lo_y + hi_y), table_top_m + 0.5 * height),
                Vector3::new(hi_x - lo_x, hi_y - lo_y, height),
            )
        })
        .collect()
}

fn min(values: &[f32]) -> f64 {
    values.iter().fold(f64::INFINITY, |m, &v| m.min(f64::from(v)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::overrides::Override;

    /// One GFRC raster over a dome 0.1 m high and 0.3 m in radius on the irregular
    /// convergence panel's 0.6 x 0.4 m (no texture; a 2 mm grid, without the robot's pose
    /// errors), the nozzle vertical or held square to the relief.
    fn spray_the_relief(follow: Option<f64>) -> WorkOutcome {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("thickness_convergence_irregular.toml");
        let value = |key: &str, v: toml::Value| Override::new(key, v).expect("key");
        let mut overrides = vec![
            value("mould.cell_m", toml::Value::Float(0.002)),
            value("robot.pose_errors", toml::Value::Boolean(false)),
            value("mould.irregular.rms_height_m", toml::Value::Float(0.0)),
            value("mould.irregular.peak_count", toml::Value::Integer(1)),
            value("mould.irregular.peak_height_m", toml::Value::Float(0.1)),
            value("mould.irregular.peak_radius_m", toml::Value::Float(0.3)),
            value("mould.irregular.valley_count", toml::Value::Integer(0)),
        ];
        if let Some(sigma) = follow {
            overrides.push(Override::new("process.spray.follow_relief_m", toml::Value::Float(sigma)).expect("key"));
        }
        let scenario = Scenario::load(Some(&path), &overrides).expect("scenario");
        let mut cell = Cell::new(&scenario).expect("cell");
        let setting = cell.default_setting(ProductionStep::I);
        cell.work(ProductionStep::I, None, setting, None).expect("sprays")
    }

    #[test]
    fn a_nozzle_held_square_to_the_relief_loses_less_to_rebound_at_the_same_speed() {
        let (vertical, square) = (spray_the_relief(None), spray_the_relief(Some(0.05)));
        assert_eq!(square.speed_warnings, 0, "the wrist keeps up with the relief smoothed over 0.1 m");
        // The same raster at the same speed on the surface, a little longer over the dome
        // than over the plane: about the same material leaves the nozzle.
        assert!((square.sprayed_kg / vertical.sprayed_kg - 1.0).abs() < 0.03, "{} vs {} kg", square.sprayed_kg, vertical.sprayed_kg);
        // Less of it bounces off (this panel: 6.1 % against 6.6 %); more passes the panel's
        // edges, where the nozzle leans out with the dome's flanks.
        let (vertical_share, square_share) = (vertical.rebound_kg / vertical.sprayed_kg, square.rebound_kg / square.sprayed_kg);
        assert!(square_share < vertical_share - 0.003, "rebound: square {square_share:.4}, vertical {vertical_share:.4}");
    }

    #[test]
    fn work_that_reaches_the_panel_edge_goes_on_past_it() {
        let panel = Area { min_x_m: 0.0, max_x_m: 0.6, min_y_m: -0.2, max_y_m: 0.2 };
        // Inside the panel: unchanged; past its lower y edge: out to the overspray.
        let inside = Area { min_x_m: 0.1, max_x_m: 0.2, min_y_m: -0.1, max_y_m: 0.0 };
        assert_eq!(inside.past_edges(&panel, 0.06), inside);
        let at_edge = Area { min_y_m: -0.24, ..inside };
        assert_eq!(at_edge.past_edges(&panel, 0.06), Area { min_y_m: -0.26, ..inside });
        // A mask of one 10 mm cell, 10 mm inside the corner (0, -0.2), grown by 20 mm: the
        // gun stays open to 60 mm past the edges beside it and past the corner; a mask
        // inside the panel stays as it is.
        let mask = SprayMask::new([[0.01, -0.19]], 0.01, 0.02);
        let past = mask.past_edges(&panel, 0.06);
        assert!(mask.cells.is_subset(&past.cells));
        for (x, y) in [(0.01, -0.26), (-0.06, -0.19), (-0.06, -0.26)] {
            assert!(!mask.contains(x, y) && past.contains(x, y), "({x}, {y})");
        }
        assert!(!past.contains(-0.07, -0.19) && !past.contains(0.01, -0.27) && !past.contains(0.04, -0.25));
        let inner = SprayMask::new([[0.3, 0.0]], 0.01, 0.02);
        assert_eq!(inner.past_edges(&panel, 0.06), inner);
    }

    #[test]
    fn a_correction_at_the_panel_edge_lays_its_thickness_up_to_the_edge() {
        // A correction of the quickstart panel's strip 30 mm wide along its lower x edge,
        // where the raster's lines end, 0.1 m long in the middle, on the corrections' 5 mm
        // cells grown by half the line spacing as `production::rework` does.
        let mut cell = Cell::new(&Scenario::quickstart().expect("quickstart")).expect("cell");
        let panel = cell.panel_area();
        let setting = cell.default_setting(ProductionStep::I);
        let margin = 0.5 * setting.line_spacing_m;
        let y_mid = 0.5 * (panel.min_y_m + panel.max_y_m);
        let points: Vec<[f64; 2]> = (0..6)
            .flat_map(|i| (0..20).map(move |j| [panel.min_x_m + 0.0025 + 0.005 * f64::from(i), y_mid - 0.0475 + 0.005 * f64::from(j)]))
            .collect();
        let area = Area { min_x_m: panel.min_x_m - margin, max_x_m: panel.min_x_m + 0.03 + margin, min_y_m: y_mid - 0.05 - margin, max_y_m: y_mid + 0.05 + margin };
        let mask = SprayMask::new(points, 0.005, margin);
        cell.work(ProductionStep::I, Some(area), setting, Some(&mask)).expect("sprays");
        // Mean GFRC thickness of a band of columns (mm from the edge) over the strip's middle.
        let grid = *cell.material.grid();
        let thickness = cell.material.thickness_m(Layer::Gfrc);
        let band = |from_mm: usize, to_mm: usize| -> f64 {
            let (ix0, iy0) = grid.nearest_cell(panel.min_x_m + 0.0005, y_mid - 0.02).expect("on the grid");
            let cells: Vec<f64> = (iy0..iy0 + 40)
                .flat_map(|iy| (ix0 + from_mm..ix0 + to_mm).map(move |ix| f64::from(thickness[iy * grid.nx + ix])))
                .collect();
            cells.iter().sum::<f64>() / cells.len() as f64
        };
        let (edge, inside) = (band(0, 3), band(15, 25));
        // With the gun open to 60 mm past the edge (1.5 footprint sigmas) the outermost 3 mm
        // get 1.035 times what lies 15-25 mm in; closed 40 mm past it (the mask's margin,
        // half the line spacing), as before, they got 0.945 times.
        assert!(edge > inside, "edge {:.3} mm, inside {:.3} mm", edge * 1e3, inside * 1e3);
    }

    #[test]
    fn the_plan_before_the_run_finds_a_scan_stand_off_the_arm_cannot_hold() {
        let all = [ProductionStep::I, ProductionStep::II, ProductionStep::III, ProductionStep::IV];
        let cell = Cell::new(&Scenario::quickstart().expect("quickstart")).expect("cell");
        cell.preflight(&all, |_| true).expect("the quickstart's work is within reach");
        // Scanning from 1.5 m puts the flange 2.1 m up, beyond the IRB4600's reach; the
        // rasters themselves are fine, so only the scan poses fail, and only where scanned.
        let far = Override::new("scan.standoff_m", toml::Value::Float(1.5)).expect("key");
        let cell = Cell::new(&Scenario::load(None, &[far]).expect("scenario")).expect("cell");
        cell.preflight(&all, |_| false).expect("no scan, no scan pose to reach");
        let message = format!("{:#}", cell.preflight(&all, |step| step == ProductionStep::III).expect_err("out of reach"));
        assert!(message.starts_with("checking the moves to the scan poses after step III before the run") && message.contains("out of reach"), "{message}");
    }

    #[test]
    fn the_mould_obstacle_covers_the_panel_above_every_point_of_the_part() {
        let flat = Cell::new(&Scenario::quickstart().expect("quickstart")).expect("cell");
        let boxes = mould_obstacle(flat.material.mould(), 0.45, 0.04);
        assert_eq!(boxes.len(), 1, "a flat mould is one box");
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("thickness_convergence_irregular.toml");
        let mould = Cell::new(&Scenario::load(Some(&path), &[]).expect("scenario")).expect("cell").material.mould().clone();
        let (grid, table_top) = (*mould.grid(), 0.4);
        let boxes = mould_obstacle(&mould, table_top, 0.04);
        let columns = grid.nx.div_ceil(20) * grid.ny.div_ceil(20);
        assert!(boxes.len() <= columns, "{} boxes for {columns} columns", boxes.len());
        // The boxes tile the panel, stand on the table and hold every point of the part.
        let area: f64 = boxes.iter().map(|(_, size)| size.x * size.y).sum();
        assert!((area - grid.nx as f64 * grid.ny as f64 * grid.cell_m * grid.cell_m).abs() < 1e-9, "{area}");
        for (pose, size) in &boxes {
            assert!((pose.translation.z - 0.5 * size.z - table_top).abs() < 1e-12);
        }
        for iy in (0..grid.ny).step_by(7) {
            for ix in (0..grid.nx).step_by(7) {
                let p = mould.point_world(ix, iy);
                let over: Vec<_> = boxes
                    .iter()
                    .filter(|(pose, size)| (p.x - pose.translation.x).abs() <= 0.5 * size.x && (p.y - pose.translation.y).abs() <= 0.5 * size.y)
                    .collect();
                assert!(!over.is_empty() && over.iter().all(|(pose, size)| pose.translation.z + 0.5 * size.z >= p.z + 0.04 - 1e-9), "cell ({ix}, {iy})");
            }
        }
    }

    #[test]
    fn the_plan_before_the_run_finds_the_nozzle_and_the_cameras_in_a_peak_of_the_mould() {
        // The quickstart panel with one cone 0.25 m high (0.7-1.3 x) in its middle, sprayed
        // from 0.15 m: the nozzle meets the part over the peak. Compacting it, the roller may
        // press on the part, but the arm and the camera rig (0.18 m above the working plane)
        // may not touch it.
        let value = |key: &str, v: toml::Value| Override::new(key, v).expect("key");
        let overrides = [
            value("mould.kind", toml::Value::String("irregular".into())),
            value("mould.irregular.rms_height_m", toml::Value::Float(0.0)),
            value("mould.irregular.peak_count", toml::Value::Integer(1)),
            value("mould.irregular.peak_height_m", toml::Value::Float(0.25)),
            value("mould.irregular.peak_radius_m", toml::Value::Float(0.1)),
            value("mould.irregular.valley_count", toml::Value::Integer(0)),
            value("process.spray.standoff_m", toml::Value::Float(0.15)),
            value("process.spray.line_spacing_m", toml::Value::Float(0.05)),
        ];
        let cell = Cell::new(&Scenario::load(None, &overrides).expect("scenario")).expect("cell");
        let message = format!("{:#}", cell.preflight(&[ProductionStep::I], |_| false).expect_err("the nozzle meets the peak"));
        assert!(message.contains("the step I trajectory collides: spray_nozzle meets mould"), "{message}");
        let message = format!("{:#}", cell.preflight(&[ProductionStep::II], |_| false).expect_err("the rig meets the peak"));
        assert!(message.contains("the step II trajectory collides: camera_rig meets mould"), "{message}");
    }

    #[test]
    fn a_scenario_arm_from_its_own_urdf_is_planned_and_checked_with_its_collision_meshes() {
        // The bundled arm with link_3's collision box as the robots crate's 0.1 m cube mesh
        // scaled to the box: the same arm, so the same plans and clearances.
        let dir = tempfile::tempdir().expect("tempdir");
        let cube = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots/tests/data/fake_pkg/meshes/arm.stl");
        let box_ = r#"<box size="0.42 0.3 0.36"/>"#;
        let urdf = robots::IRB4600_60_205_URDF.replace(box_, &format!(r#"<mesh filename="{}" scale="4.2 3 3.6"/>"#, cube.display()));
        assert_ne!(urdf, robots::IRB4600_60_205_URDF);
        std::fs::write(dir.path().join("arm.urdf"), urdf).expect("write the urdf");
        let with = |file: &str| {
            let mut scenario = Scenario::quickstart().expect("quickstart");
            scenario.dir = dir.path().to_path_buf();
            scenario.robot.urdf = Some(file.into());
            scenario
        };
        let bundled = Cell::new(&Scenario::quickstart().expect("quickstart")).expect("cell");
        let own = Cell::new(&with("arm.urdf")).expect("cell from the urdf");
        for step in [ProductionStep::I, ProductionStep::II] {
            let plan = |cell: &Cell| cell.plan_work(HOME_JOINTS, step, None, cell.default_setting(step)).expect("plans");
            let (a, b) = (plan(&bundled), plan(&own));
            assert_eq!(a.trajectory.final_joints(), b.trajectory.final_joints());
            let (a, b) = (a.min_clearance_m.expect("pairs"), b.min_clearance_m.expect("pairs"));
            assert!((a - b).abs() < 1e-6, "step {}: {a} vs {b}", step.name());
        }
        // A file that is not there, and one that is not a six-axis arm, are errors naming it.
        std::fs::write(dir.path().join("one_joint.urdf"), r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit effort="0" velocity="1"/></joint></robot>"#)
            .expect("write");
        for file in ["absent.urdf", "one_joint.urdf"] {
            let message = format!("{:#}", Cell::new(&with(file)).err().expect(file));
            assert!(message.contains(&dir.path().join(file).display().to_string()) && message.contains("robot.urdf"), "{message}");
        }
    }

    #[test]
    fn a_collision_mesh_not_found_fails_or_is_skipped_as_the_scenario_says() {
        let dir = tempfile::tempdir().expect("tempdir");
        let urdf = robots::IRB4600_60_205_URDF.replace(r#"<box size="0.42 0.3 0.36"/>"#, r#"<mesh filename="meshes/link_3.stl"/>"#);
        std::fs::write(dir.path().join("arm.urdf"), urdf).expect("write the urdf");
        let mut scenario = Scenario::quickstart().expect("quickstart");
        scenario.dir = dir.path().to_path_buf();
        scenario.robot.urdf = Some("arm.urdf".into());
        let message = format!("{:#}", Cell::new(&scenario).err().expect("the mesh is not there"));
        for part in ["arm.urdf", "link_3", "meshes/link_3.stl", r#"robot.missing_meshes = "skip""#] {
            assert!(message.contains(part), "{part}: {message}");
        }
        scenario.robot.missing_meshes = MissingMeshes::Skip;
        let cell = Cell::new(&scenario).expect("the arm without the mesh");
        let skipped = cell.robot().chain().skipped_meshes();
        assert_eq!(skipped.len(), 1);
        assert_eq!((skipped[0].link.as_str(), skipped[0].uri.as_str()), ("link_3", "meshes/link_3.stl"));
    }
}
