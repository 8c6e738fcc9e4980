//! Per-call cost of forward kinematics, the Jacobian, OPW inverse kinematics and trajectory
//! sampling on the bundled IRB 4600 (poses cycle through 256 random configurations), and the
//! collision checks of rasters over a 1 m² mould: `trajectory_clearance` against the same
//! samples each measured exactly with `clearance` (what it did before it bounded its queries
//! by the closest approach so far), as a baseline in the same process.
//!
//! Measured in CPU time of the benchmark thread, not wall time: the development machines are
//! shared, and a busy machine inflates wall time several-fold while CPU time stays put.

use std::hint::black_box;
use std::sync::Arc;

use std::time::Duration;

use cpu_time::ThreadTime;
use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robots::motion::SegmentRole;
use robots::{CameraRig, CollisionModel, MotionLimits, Obstacles, RasterSpec, Robot, Tool, TrajectoryBuilder, plan_raster, raster};

fn configurations(robot: &Robot) -> Vec<[f64; 6]> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..256)
        .map(|_| {
            std::array::from_fn(|i| {
                let l = robot.limits()[i];
                rng.random_range(l.lower..=l.upper)
            })
        })
        .collect()
}

/// CPU time of the calling thread.
struct ThreadCpuTime;

impl Measurement for ThreadCpuTime {
    type Intermediate = ThreadTime;
    type Value = Duration;

    fn start(&self) -> ThreadTime {
        ThreadTime::now()
    }

    fn end(&self, start: ThreadTime) -> Duration {
        start.elapsed()
    }

    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }

    fn zero(&self) -> Duration {
        Duration::ZERO
    }

    fn to_f64(&self, value: &Duration) -> f64 {
        value.as_nanos() as f64
    }

    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuNanoseconds
    }
}

/// Formats nanoseconds of CPU time as ns / µs / ms.
struct CpuNanoseconds;

impl ValueFormatter for CpuNanoseconds {
    fn scale_values(&self, typical_ns: f64, values: &mut [f64]) -> &'static str {
        let (factor, unit) = if typical_ns < 1e3 {
            (1.0, "ns (cpu)")
        } else if typical_ns < 1e6 {
            (1e-3, "µs (cpu)")
        } else {
            (1e-6, "ms (cpu)")
        };
        values.iter_mut().for_each(|v| *v *= factor);
        unit
    }

    fn scale_throughputs(&self, _typical: f64, _throughput: &Throughput, values: &mut [f64]) -> &'static str {
        // No throughput is configured in these benches; report per-call figures unchanged.
        self.scale_values(1.0, values)
    }

    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns (cpu)"
    }
}

fn kinematics(c: &mut Criterion<ThreadCpuTime>) {
    let robot = Robot::irb4600_60_205().expect("bundled robot");
    let joints = configurations(&robot);
    let poses: Vec<Isometry3<f64>> = joints.iter().map(|q| robot.base_from_tool0(q)).collect();
    let tool0 = robot.tool0();
    let opw = robot.opw();
    let tool0_from_tip = robot.chain().fixed_transform(opw.tip, tool0).expect("tool0 on the tip").inverse();
    let ends: Vec<Isometry3<f64>> = poses.iter().map(|p| p * tool0_from_tip * opw.end_from_tip.inverse()).collect();
    let seed = [0.0; 6];

    let mut i = 0;
    c.bench_function("fk_tool0", |b| {
        b.iter(|| {
            i = (i + 1) % joints.len();
            black_box(robot.base_from_tool0(black_box(&joints[i])))
        })
    });
    c.bench_function("fk_all_frames", |b| {
        b.iter(|| {
            i = (i + 1) % joints.len();
            black_box(robot.chain().fk(black_box(&joints[i])))
        })
    });
    c.bench_function("jacobian_tool0", |b| {
        b.iter(|| {
            i = (i + 1) % joints.len();
            black_box(robot.chain().jacobian(black_box(&joints[i]), tool0))
        })
    });
    c.bench_function("opw_solve_8_analytic", |b| {
        b.iter(|| {
            i = (i + 1) % ends.len();
            black_box(opw.parameters.solve(black_box(&ends[i]), &seed))
        })
    });
    c.bench_function("ik_tool0_all_within_limits_sorted", |b| {
        b.iter(|| {
            i = (i + 1) % poses.len();
            black_box(robot.ik_tool0(black_box(&poses[i]), &seed))
        })
    });

    // A 1 m spraying pass sampled as the deposition model does.
    let robot = Arc::new(robot);
    let down = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI);
    let mut plan = TrajectoryBuilder::new(robot.clone(), Tool::spray_nozzle(), [0.0, 0.0, 0.0, 0.0, 0.5, 0.0], MotionLimits::default())
        .expect("builder");
    plan.joint_move_to_pose(&Isometry3::from_parts(Translation3::new(1.2, -0.5, 0.8), down), SegmentRole::Approach)
        .expect("approach");
    plan.linear_move(&Isometry3::from_parts(Translation3::new(1.2, 0.5, 0.8), down), 0.5, SegmentRole::Pass(0))
        .expect("pass");
    let trajectory = plan.build();
    let pass = trajectory.segments()[1];
    let mut k = 0u64;
    let time = |k: u64| pass.start_s + (k % 1000) as f64 / 1000.0 * pass.duration_s;
    c.bench_function("trajectory_tcp_pose_at_linear", |b| {
        b.iter(|| {
            k += 1;
            black_box(trajectory.tcp_pose_at(black_box(time(k))))
        })
    });
    c.bench_function("trajectory_sample_linear", |b| {
        b.iter(|| {
            k += 1;
            black_box(trajectory.sample(black_box(time(k))))
        })
    });
}

/// A 1 m x 1 m mould on a table as obstacles: 2 cm columns whose heights vary by up to
/// 25 mm (`relief`), all of one height (`flat_columns`), or one box (`flat_box`).
fn mould_obstacles(kind: &str, centre: Vector3<f64>, top: f64) -> Obstacles {
    let mut obstacles = Obstacles::new();
    obstacles.add_box("floor", Isometry3::translation(0.0, 0.0, -0.05), Vector3::new(6.0, 6.0, 0.1));
    obstacles.add_box("table", Isometry3::translation(centre.x, centre.y, top - 0.1), Vector3::new(1.2, 1.2, 0.1));
    if kind == "flat_box" {
        obstacles.add_box("mould", Isometry3::translation(centre.x, centre.y, top - 0.025), Vector3::new(1.0, 1.0, 0.05));
        return obstacles;
    }
    let column = 0.02;
    let relief = kind == "relief";
    obstacles.add_boxes(
        "mould",
        (0..50).flat_map(|iy| (0..50).map(move |ix| (ix, iy))).map(|(ix, iy)| {
            let wave = if relief { 0.5 * (0.3 * f64::from(ix)).sin() * (0.2 * f64::from(iy)).cos() } else { 0.5 };
            let height = 0.05 * (0.5 + wave);
            let (x, y) = (centre.x - 0.5 + (f64::from(ix) + 0.5) * column, centre.y - 0.5 + (f64::from(iy) + 0.5) * column);
            (Isometry3::translation(x, y, top - 0.05 + height / 2.0), Vector3::new(column, column, height))
        }),
    );
    obstacles
}

/// The rasters of a 1 m x 1 m panel checked as the cell checks them, every 50 ms:
/// spraying from 0.4 m, and trowelling (the trowel on the surface, which it may touch, the
/// camera housings 0.15 m above it). Each against the same samples measured exactly one by
/// one (`every_sample_exactly`), and spraying over a flat mould of 2500 columns and of one box.
fn collision(c: &mut Criterion<ThreadCpuTime>) {
    let robot = Arc::new(Robot::irb4600_60_205().expect("bundled robot"));
    let (centre, top) = (Vector3::new(1.1, 0.0, 0.5), 0.5);
    let step_s = 0.05;
    let mut group = c.benchmark_group("collision");
    group.sample_size(10);
    for (name, tool, standoff_m, spacing_m, pressing) in
        [("spray", Tool::spray_nozzle(), 0.4, 0.08, false), ("trowel", Tool::trowel(), 0.0, 0.2, true)]
    {
        let spec = RasterSpec {
            base_from_patch: Isometry3::translation(centre.x, centre.y, top),
            size_x_m: 1.0,
            size_y_m: 1.0,
            standoff_m,
            line_spacing_m: spacing_m,
            run_up_m: 0.08,
        };
        let path = raster(&spec, None).expect("raster");
        let mut plan = TrajectoryBuilder::new(robot.clone(), tool.clone(), [0.0, 0.35, -0.25, 0.0, 1.47, 0.0], MotionLimits::default()).expect("builder");
        plan_raster(&mut plan, &path, 0.3, 0.1).expect("plans");
        let trajectory = plan.build();
        let mut model = CollisionModel::new(&robot, &tool);
        model.attach(&robot, "camera_rig", &CameraRig::four_around_tool().collision());
        if pressing {
            model.allow_contact(tool.name.clone(), "mould").allow_contact(tool.name.clone(), "table");
        }
        let kinds: &[&str] = if pressing { &["relief"] } else { &["relief", "flat_columns", "flat_box"] };
        for &kind in kinds {
            let obstacles = mould_obstacles(kind, centre, top);
            group.bench_function(format!("{name}_1m2_{kind}_trajectory_clearance"), |b| {
                b.iter(|| black_box(model.trajectory_clearance(&trajectory, &obstacles, step_s).expect("query")))
            });
        }
        let obstacles = mould_obstacles("relief", centre, top);
        let times: Vec<f64> =
            (0..=(trajectory.duration_s() / step_s).ceil() as usize).map(|i| (i as f64 * step_s).min(trajectory.duration_s())).collect();
        group.bench_function(format!("{name}_1m2_relief_every_sample_exactly"), |b| {
            b.iter(|| {
                let mut least = f64::INFINITY;
                for &t in &times {
                    let joints = trajectory.joints_at(t).expect("within the trajectory");
                    if let Some(c) = model.clearance(&robot, &joints, &obstacles).expect("query") {
                        least = least.min(c.distance_m);
                    }
                }
                black_box(least)
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = kinematics, collision
}
criterion_main!(benches);
