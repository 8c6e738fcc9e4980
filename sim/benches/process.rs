//! Benchmarks of the process model on 1 m^2 at 1 mm (the targets: under 100 ms each
//! for one spray pass, one compaction and one trowelling of 1 m^2).

/// The allocator of the `spraycell` binary, so that the figures are its own.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use sim::compaction::RollerConfig;
use sim::deposition::NozzleConfig;
use sim::grid::GridSpec;
use sim::material::{Layer, MaterialConfig, MaterialState};
use sim::mould::Mould;
use sim::rng::component_rng;
use sim::tool_path::{RasterAxis, RasterSpec, TimedPose, raster_passes, raster_path};
use sim::trowel::TrowelConfig;

const CENTRE: [f64; 3] = [1.3, 0.0, 0.5];

fn state() -> MaterialState {
    let g = GridSpec::centred(Vector3::from(CENTRE), [1.0, 1.0], 0.001).expect("grid");
    MaterialState::new(Mould::flat(g), MaterialConfig::default(), 0.0, 1).expect("state")
}

fn raster(spacing_m: f64, tcp_above_m: f64, speed: f64, start_s: f64) -> RasterSpec {
    RasterSpec {
        x_range_m: [CENTRE[0] - 0.5, CENTRE[0] + 0.5],
        y_range_m: [CENTRE[1] - 0.5, CENTRE[1] + 0.5],
        tcp_z_m: CENTRE[2] + tcp_above_m,
        line_spacing_m: spacing_m,
        speed_m_per_s: speed,
        sample_dt_s: 0.01,
        start_time_s: start_s,
        axis: RasterAxis::X,
    }
}

/// Line passes of a line tool over the square, each its own call (the tool is lifted between).
fn tool_passes(width: f64, z: f64, speed: f64, start_s: f64) -> Vec<Vec<TimedPose>> {
    raster_passes(&raster(0.8 * width, z, speed, start_s)).expect("passes")
}

/// Baseline for the spray figure: the bare arithmetic of one footprint evaluation (a
/// projection, a quadratic form, one exp, an incidence term) over 5 M elements on the rayon
/// pool, about the number of (cell, segment) pairs of one spray pass. The ratio of the two
/// figures, measured in the same process, is what to compare across machines.
fn baseline_evaluations(a: &[f32], out: &mut [f32]) {
    use rayon::prelude::*;
    out.par_chunks_mut(1000).zip(a.par_chunks(1000)).for_each(|(o, a)| {
        for (o, &x) in o.iter_mut().zip(a) {
            let l = 1.0 / (1.2 - x * 0.1);
            let (rx, ry) = (x * l - 0.3, 0.2 * l - 0.1);
            let c = 1.3 * rx * rx + 0.2 * rx * ry + 0.9 * ry * ry;
            let e = c - (0.4 * rx + 0.1 * ry).powi(2) * 0.7;
            if e > 12.0 {
                continue;
            }
            let cos2 = (0.3 - 0.1 * rx).powi(2) / ((1.0 + rx * rx) * (rx * rx + ry * ry + 0.16));
            *o += (-0.5 * e).exp() * l * (0.9 - 0.3 * cos2);
        }
    });
}

fn benches(c: &mut Criterion) {
    let a: Vec<f32> = (0..5_000_000).map(|i| (i % 1000) as f32 * 0.001).collect();
    let mut out = vec![0.0f32; a.len()];
    c.bench_function("baseline_5M_footprint_evaluations", |b| b.iter(|| baseline_evaluations(black_box(&a), &mut out)));

    let nozzle = NozzleConfig::default();
    // One pass: lines 2 sigma apart (80 mm at 0.4 m stand-off: the nominal cone circles overlap
    // by half their diameter), 0.5 m/s, poses every 10 ms.
    let spray_path = raster_path(&raster(0.08, 0.4, 0.5, 0.0)).expect("path");
    let empty = state();
    c.bench_function("spray_pass_1m2_1mm", |b| {
        b.iter_batched(
            || empty.clone(),
            |mut s| black_box(s.spray(Layer::Gfrc, &nozzle, &spray_path, &mut component_rng(1, "spray")).expect("spray")),
            criterion::BatchSize::LargeInput,
        )
    });

    let mut sprayed = empty.clone();
    for k in 0..2 {
        let p = raster_path(&raster(0.06, 0.4, 0.3, 100.0 * k as f64)).expect("path");
        sprayed.spray(Layer::Gfrc, &nozzle, &p, &mut component_rng(k, "spray")).expect("spray");
    }
    let roller = RollerConfig::default();
    let roll_passes = tool_passes(roller.width_m, 0.01, 0.3, 300.0);
    c.bench_function("roll_1m2_1mm", |b| {
        b.iter_batched(
            || sprayed.clone(),
            |mut s| {
                for p in &roll_passes {
                    black_box(s.roll(&roller, p).expect("roll"));
                }
            },
            criterion::BatchSize::LargeInput,
        )
    });

    let trowel = TrowelConfig::default();
    let trowel_passes = tool_passes(trowel.width_m, 0.01, 0.2, 300.0);
    c.bench_function("trowel_1m2_1mm", |b| {
        b.iter_batched(
            || sprayed.clone(),
            |mut s| {
                let mut rng = component_rng(2, "trowel");
                for p in &trowel_passes {
                    black_box(s.trowel(&trowel, p, &mut rng).expect("trowel"));
                }
            },
            criterion::BatchSize::LargeInput,
        )
    });

    c.bench_function("surface_1m2_1mm", |b| b.iter(|| black_box(sprayed.surface(400.0))));
}

criterion_group! {
    name = process;
    config = Criterion::default().sample_size(10);
    targets = benches
}
criterion_main!(process);
