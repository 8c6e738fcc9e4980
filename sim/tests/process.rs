//! Integration tests of the process model, one module per topic.

mod common {
    use nalgebra::{Point3, Vector3};
    use sim::deposition::{ClumpConfig, NozzleConfig, PulsationConfig};
    use sim::grid::GridSpec;
    use sim::material::{MaterialConfig, MaterialState};
    use sim::mould::Mould;
    use sim::tool_path::{RasterAxis, RasterSpec, TimedPose, line_pass, raster_path};

    pub const CENTRE: [f64; 3] = [1.3, 0.0, 0.5];

    pub fn flat_state(size_m: [f64; 2], cell_m: f64) -> MaterialState {
        let g = GridSpec::centred(Vector3::from(CENTRE), size_m, cell_m).expect("grid");
        MaterialState::new(Mould::flat(g), MaterialConfig::default(), 0.0, 42).expect("state")
    }

    /// A nozzle without pulsation or lumps: the deterministic footprint alone.
    pub fn steady_nozzle() -> NozzleConfig {
        NozzleConfig {
            pulsation: PulsationConfig {
                amplitude: 0.0,
                drift_amplitude: 0.0,
                ..Default::default()
            },
            clumps: ClumpConfig {
                rate_per_s: 0.0,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    /// A straight pass along x at height `z` above the datum, over the grid centre.
    pub fn x_pass(state: &MaterialState, half_length_m: f64, y_m: f64, z_above_m: f64, speed: f64, t0: f64) -> Vec<TimedPose> {
        pass_along_x(state, [CENTRE[0] - half_length_m, CENTRE[0] + half_length_m], y_m, z_above_m, speed, t0)
    }

    /// A straight pass from `x_m[0]` to `x_m[1]` at height `z` above the datum.
    pub fn pass_along_x(state: &MaterialState, x_m: [f64; 2], y_m: f64, z_above_m: f64, speed: f64, t0: f64) -> Vec<TimedPose> {
        let z = state.grid().origin_m.z + z_above_m;
        line_pass(Point3::new(x_m[0], y_m, z), Point3::new(x_m[1], y_m, z), speed, 0.01, t0).expect("pass")
    }

    /// A serpentine raster over the centre `half_m` square at TCP height `z_above_m`.
    pub fn raster(half_m: f64, spacing_m: f64, z_above_m: f64, speed: f64, t0: f64) -> Vec<TimedPose> {
        raster_path(&RasterSpec {
            x_range_m: [CENTRE[0] - half_m, CENTRE[0] + half_m],
            y_range_m: [CENTRE[1] - half_m, CENTRE[1] + half_m],
            tcp_z_m: CENTRE[2] + z_above_m,
            line_spacing_m: spacing_m,
            speed_m_per_s: speed,
            sample_dt_s: 0.01,
            start_time_s: t0,
            axis: RasterAxis::X,
        })
        .expect("raster")
    }

    /// Value of a field at the cell nearest to a world point.
    pub fn at(state: &MaterialState, field: &[f32], x: f64, y: f64) -> f32 {
        let (ix, iy) = state.grid().nearest_cell(x, y).expect("on grid");
        field[iy * state.grid().nx + ix]
    }

    pub fn total_volume_m3(state: &MaterialState) -> f64 {
        let t = state.truth();
        t.gfrc_m.iter().chain(&t.concrete_m).map(|v| f64::from(*v)).sum::<f64>() * state.grid().cell_area_m2()
    }
}

mod deposition {
    use super::common::*;
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
    use sim::deposition::NozzleConfig;
    use sim::error::ProcessError;
    use sim::material::Layer;
    use sim::rng::component_rng;
    use sim::tool_path::TimedPose;

    #[test]
    fn mass_balance_closes() {
        let mut s = flat_state([0.8, 0.6], 0.001);
        let poses = x_pass(&s, 0.2, 0.0, 0.4, 0.3, 0.0);
        let r = s.spray(Layer::Gfrc, &steady_nozzle(), &poses, &mut component_rng(1, "spray")).expect("spray");
        assert!((r.sprayed_kg - 0.15 * r.duration_s).abs() < 1e-9);
        let residual = r.off_grid_kg / r.sprayed_kg;
        assert!(residual.abs() < 2e-3, "deposited + rebound = sprayed within 0.2 %: {r:?}");
        assert!((0.09..0.12).contains(&(r.rebound_kg / r.sprayed_kg)), "rebound near normal incidence: {r:?}");
        let on_grid = super::common::total_volume_m3(&s) * 2000.0;
        assert!((on_grid - r.deposited_kg).abs() < 1e-6 * r.deposited_kg);

        // With pulsation and lumps the balance still closes (lumps are part of the sprayed mass).
        let mut s = flat_state([0.8, 0.6], 0.001);
        let mut nozzle = NozzleConfig::default();
        nozzle.clumps.rate_per_s = 5.0;
        let r = s.spray(Layer::Gfrc, &nozzle, &poses, &mut component_rng(2, "spray")).expect("spray");
        assert!(r.clump_count > 0);
        assert!((r.off_grid_kg / r.sprayed_kg).abs() < 5e-3, "{r:?}");
    }

    #[test]
    fn footprint_beyond_the_edge_is_reported_off_grid() {
        let mut s = flat_state([0.4, 0.4], 0.001);
        // Pass along the grid's lower edge in y: about half the footprint misses.
        let y = s.grid().y_m(0);
        let poses = x_pass(&s, 0.1, y, 0.4, 0.3, 0.0);
        let r = s.spray(Layer::Gfrc, &steady_nozzle(), &poses, &mut component_rng(1, "spray")).expect("spray");
        let off = r.off_grid_kg / r.sprayed_kg;
        assert!((0.4..0.6).contains(&off), "off-grid share {off}");
    }

    #[test]
    fn thickness_falls_as_one_over_speed() {
        let mut thickness = Vec::new();
        for speed in [0.2, 0.4, 0.8] {
            let mut s = flat_state([0.8, 0.4], 0.001);
            let poses = x_pass(&s, 0.25, 0.0, 0.4, speed, 0.0);
            s.spray(Layer::Gfrc, &steady_nozzle(), &poses, &mut component_rng(1, "spray")).expect("spray");
            thickness.push(f64::from(at(&s, s.thickness_m(Layer::Gfrc), CENTRE[0], 0.0)));
        }
        assert!(thickness[0] > 1e-4);
        for (k, t) in thickness.iter().enumerate() {
            let expect = thickness[0] / 2f64.powi(k as i32);
            assert!((t / expect - 1.0).abs() < 2e-3, "speed x{} gives {t}, expected {expect}", 1 << k);
        }
    }

    #[test]
    fn fibres_print_through_a_thin_gfrc_cover() {
        // One pass at 0.8 m/s leaves a cover far below the 4 mm mist coat; at 0.1 m/s about
        // eight times more. Exposure follows `sprayed + (1 - sprayed)(1 - h / 4 mm)`.
        let cover = |speed: f64| {
            let mut s = flat_state([0.8, 0.4], 0.001);
            let poses = x_pass(&s, 0.25, 0.0, 0.4, speed, 0.0);
            s.spray(Layer::Gfrc, &steady_nozzle(), &poses, &mut component_rng(1, "spray")).expect("spray");
            let h = f64::from(at(&s, s.thickness_m(Layer::Gfrc), CENTRE[0], 0.0));
            (h, f64::from(at(&s, &s.truth().fibre_exposure, CENTRE[0], 0.0)))
        };
        let ((thin_h, thin_f), (thick_h, thick_f)) = (cover(0.8), cover(0.1));
        // One deposit of thickness h on the bare mould sets the skin by the share
        // 1 - exp(-h / memory) (the rest is the mould's, without fibres).
        let m = sim::material::LayerMaterial::gfrc();
        let memory = sim::material::MaterialConfig::default().surface_memory_depth_m;
        let expect = |h: f64| {
            let target = m.sprayed_fibre_exposure + (1.0 - m.sprayed_fibre_exposure) * (1.0 - h / m.fibre_print_through_m).max(0.0);
            (1.0 - (-h / memory).exp()) * target
        };
        assert!(thin_h < 2e-3 && thick_h > thin_h * 7.0, "{thin_h} {thick_h}");
        assert!((thin_f - expect(thin_h)).abs() < 0.02, "thin: {thin_f} vs {}", expect(thin_h));
        assert!(thin_f > thick_f + 0.15, "thin {thin_f}, thick {thick_f}");
        assert!((thick_f - expect(thick_h)).abs() < 0.02, "thick: {thick_f} vs {}", expect(thick_h));
    }

    #[test]
    fn footprint_width_follows_the_cone() {
        let nozzle = steady_nozzle();
        for standoff in [0.25, 0.5, 0.8] {
            let mut s = flat_state([0.9, 0.9], 0.001);
            let poses = x_pass(&s, 0.3, 0.0, standoff, 0.3, 0.0);
            s.spray(Layer::Gfrc, &nozzle, &poses, &mut component_rng(1, "spray")).expect("spray");
            // Cross-track profile at the pass centre: second moment = sigma^2.
            let g = *s.grid();
            let ix = g.nearest_cell(CENTRE[0], 0.0).expect("cell").0;
            let t = s.thickness_m(Layer::Gfrc);
            let (mut m0, mut m2) = (0.0, 0.0);
            for iy in 0..g.ny {
                let v = f64::from(t[iy * g.nx + ix]);
                let y = g.y_m(iy) - CENTRE[1];
                m0 += v;
                m2 += v * y * y;
            }
            let sigma = (m2 / m0).sqrt();
            let expect = nozzle.footprint_sigma_m(standoff);
            assert!((sigma / expect - 1.0).abs() < 0.02, "stand-off {standoff}: sigma {sigma}, cone gives {expect}");
        }
    }

    #[test]
    fn rebound_rises_with_incidence_angle() {
        let mut shares = Vec::new();
        for tilt_deg in [0.0f64, 30.0, 50.0] {
            let mut s = flat_state([1.0, 0.8], 0.002);
            let base = x_pass(&s, 0.15, 0.0, 0.4, 0.3, 0.0);
            // Tilt the spray axis about x, keeping the impact point on the pass line.
            let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt_deg.to_radians());
            let poses: Vec<TimedPose> = base
                .iter()
                .map(|p| {
                    let rot = tilt * p.world_from_tcp.rotation;
                    let axis = rot * Vector3::z();
                    let impact = p.position() + Vector3::new(0.0, 0.0, -0.4);
                    let pos = impact - axis * (0.4 / -axis.z);
                    TimedPose {
                        time_s: p.time_s,
                        world_from_tcp: Isometry3::from_parts(Translation3::from(pos.coords), rot),
                    }
                })
                .collect();
            let r = s.spray(Layer::Gfrc, &steady_nozzle(), &poses, &mut component_rng(1, "spray")).expect("spray");
            shares.push(r.rebound_kg / r.sprayed_kg);
        }
        assert!(shares[0] < shares[1] && shares[1] < shares[2], "{shares:?}");
        // sin^2 law between 10 % and 40 %: 30 deg gives 17.5 %, 50 deg about 27.6 % (plus the
        // spread of incidence inside the cone).
        assert!((shares[1] - 0.175).abs() < 0.01 && (shares[2] - 0.276).abs() < 0.015, "{shares:?}");
    }

    #[test]
    fn bad_parameters_name_themselves() {
        let mut s = flat_state([0.3, 0.3], 0.001);
        let poses = x_pass(&s, 0.1, 0.0, 0.4, 0.3, 0.0);
        let mut rng = component_rng(1, "spray");
        let zero = NozzleConfig {
            flux_kg_per_s: 0.0,
            ..Default::default()
        };
        let e = s.spray(Layer::Gfrc, &zero, &poses, &mut rng).expect_err("zero flux");
        assert!(e.to_string().contains("nozzle.flux_kg_per_s") && e.to_string().contains("(0, 5]"), "{e}");
        let far = x_pass(&s, 0.1, 0.0, 2.0, 0.3, 0.0);
        let e = s.spray(Layer::Gfrc, &NozzleConfig::default(), &far, &mut rng).expect_err("too far");
        assert!(matches!(e, ProcessError::StandOff { index: 0, .. }), "{e}");
        let fast = x_pass(&s, 0.1, 0.0, 0.4, 3.0, 0.0);
        assert!(matches!(s.spray(Layer::Gfrc, &NozzleConfig::default(), &fast, &mut rng), Err(ProcessError::Speed { .. })));
        let mut nan = poses.clone();
        nan[2].time_s = f64::NAN;
        assert!(matches!(s.spray(Layer::Gfrc, &NozzleConfig::default(), &nan, &mut rng), Err(ProcessError::NonFinitePose { index: 2 })));
        s.advance_to(100.0).expect("advance");
        assert!(matches!(s.spray(Layer::Gfrc, &NozzleConfig::default(), &poses, &mut rng), Err(ProcessError::BeforeClock { .. })));
        let bad: Result<NozzleConfig, _> = toml::from_str("flux = 0.1");
        assert!(bad.is_err(), "unknown keys are rejected");
        let _ = Point3::<f64>::origin();
    }

    #[test]
    fn peaks_catch_more_than_valleys() {
        // Central projection: a surface closer to the nozzle intercepts a denser part of the jet.
        use nalgebra::Vector3;
        use sim::grid::GridSpec;
        use sim::material::{MaterialConfig, MaterialState};
        use sim::mould::Mould;
        let g = GridSpec::centred(Vector3::from(CENTRE), [0.6, 0.6], 0.001).expect("grid");
        let h: Vec<f32> = (0..g.len()).map(|i| if g.x_m(i % g.nx) < CENTRE[0] { 0.1 } else { -0.1 }).collect();
        let mut s = MaterialState::new(Mould::from_heights(g, h).expect("mould"), MaterialConfig::default(), 0.0, 1).expect("state");
        // Two long passes at the same nozzle height over the high and the low half.
        let z = CENTRE[2] + 0.5;
        let high = sim::tool_path::line_pass(Point3::new(CENTRE[0] - 0.2, -0.5, z), Point3::new(CENTRE[0] - 0.2, 0.5, z), 0.2, 0.01, 0.0).expect("pass");
        let low = sim::tool_path::line_pass(Point3::new(CENTRE[0] + 0.2, -0.5, z), Point3::new(CENTRE[0] + 0.2, 0.5, z), 0.2, 0.01, 6.0).expect("pass");
        let mut rng = component_rng(1, "spray");
        s.spray(Layer::Gfrc, &steady_nozzle(), &high, &mut rng).expect("high");
        s.spray(Layer::Gfrc, &steady_nozzle(), &low, &mut rng).expect("low");
        let t = s.thickness_m(Layer::Gfrc);
        let (th, tl) = (at(&s, t, CENTRE[0] - 0.2, 0.0), at(&s, t, CENTRE[0] + 0.2, 0.0));
        // A line deposit's centre thickness ~ 1/sigma ~ 1/D: stand-off 0.4 vs 0.6 gives 1.5
        // (a stationary spot would give (0.6/0.4)^2).
        assert!((f64::from(th / tl) - 1.5).abs() < 0.02, "high {th} low {tl}");
    }
}

mod tools {
    use super::common::*;
    use sim::compaction::RollerConfig;
    use sim::material::Layer;
    use sim::rng::component_rng;
    use sim::trowel::TrowelConfig;

    /// A flat panel with a sprayed GFRC layer at time 0..~10 s.
    fn sprayed(size: f64) -> sim::material::MaterialState {
        let mut s = flat_state([size, size], 0.001);
        let poses = raster(0.5 * size, 0.06, 0.4, 0.3, 0.0);
        s.spray(Layer::Gfrc, &steady_nozzle(), &poses, &mut component_rng(3, "spray")).expect("spray");
        s
    }

    #[test]
    fn rolling_compacts_and_more_passes_compact_more() {
        let mut s = sprayed(0.3);
        let c0 = at(&s, &s.truth().compaction, CENTRE[0], 0.0);
        let roller = RollerConfig::default();
        let t0 = s.now_s() + 60.0;
        let pass = x_pass(&s, 0.12, 0.0, f64::from(at(&s, s.thickness_m(Layer::Gfrc), CENTRE[0], 0.0)), 0.15, t0);
        let r = s.roll(&roller, &pass).expect("roll");
        let c1 = at(&s, &s.truth().compaction, CENTRE[0], 0.0);
        let back: Vec<_> = pass.iter().rev().enumerate().map(|(k, p)| sim::tool_path::TimedPose { time_s: s.now_s() + 1.0 + 0.01 * k as f64, ..*p }).collect();
        s.roll(&roller, &back).expect("roll back");
        let c2 = at(&s, &s.truth().compaction, CENTRE[0], 0.0);
        assert!(c0 < c1 && c1 < c2, "{c0} {c1} {c2}");
        assert!(r.set_fraction == 0.0 && r.contact_cells > 0 && r.uncontacted_fraction < 0.3, "{r:?}");
        // The analytic law for one pass at the report's mean pressure.
        let w = r.mean_pressure_pa / roller.reference_pressure_pa;
        let expect = 1.0 - (1.0 - f64::from(c0)) * (-roller.compaction_rate * w).exp();
        assert!((f64::from(c1) - expect).abs() < 0.05, "{c1} vs {expect}");
    }

    #[test]
    fn material_past_its_open_time_does_not_respond() {
        let mut s = sprayed(0.3);
        let before = s.truth().clone();
        let open = s.config().open_time_s;
        let z = f64::from(at(&s, s.thickness_m(Layer::Gfrc), CENTRE[0], 0.0));
        let pass = x_pass(&s, 0.12, 0.0, z, 0.15, open + 100.0);
        let r = s.roll(&RollerConfig::default(), &pass).expect("roll");
        assert!(r.contact_cells > 0);
        assert_eq!(r.set_fraction, 1.0, "{r:?}");
        assert_eq!(s.truth().compaction, before.compaction, "set material is not compacted");
        assert!((s.set_fraction(s.now_s()) - 1.0).abs() < 1e-12);
        let pass = x_pass(&s, 0.12, 0.0, z, 0.1, s.now_s() + 1.0);
        let r = s.trowel(&TrowelConfig::default(), &pass, &mut component_rng(1, "trowel")).expect("trowel");
        assert_eq!(r.set_fraction, 1.0);
        assert_eq!(s.truth().gfrc_m, before.gfrc_m, "set material is not trowelled");
    }

    #[test]
    fn rolling_late_pulls_fibres_out() {
        let fibre_after = |age_fraction: f64| {
            let mut s = sprayed(0.3);
            let z = f64::from(at(&s, s.thickness_m(Layer::Gfrc), CENTRE[0], 0.0));
            let t = (age_fraction * s.config().open_time_s).max(s.now_s() + 1.0);
            let pass = x_pass(&s, 0.12, 0.0, z, 0.15, t);
            let r = s.roll(&RollerConfig::default(), &pass).expect("roll");
            (at(&s, &s.truth().fibre_exposure, CENTRE[0], 0.0), r.late_cells)
        };
        let (early, late_cells_early) = fibre_after(0.1);
        let (late, late_cells) = fibre_after(0.95);
        assert_eq!(late_cells_early, 0);
        assert!(late_cells > 0);
        assert!(late > early + 0.1, "early {early}, late {late}");
    }

    #[test]
    fn a_straight_roller_bridges_a_groove() {
        use nalgebra::Vector3;
        use sim::grid::GridSpec;
        use sim::material::{MaterialConfig, MaterialState};
        use sim::mould::Mould;
        let g = GridSpec::centred(Vector3::from(CENTRE), [0.3, 0.3], 0.001).expect("grid");
        // A 5 mm deep, 20 mm wide groove along x at y in [0.02, 0.04].
        let h = (0..g.len()).map(|i| if (0.02..0.04).contains(&g.y_m(i / g.nx)) { -0.005 } else { 0.0 }).collect();
        let mut s = MaterialState::new(Mould::from_heights(g, h).expect("mould"), MaterialConfig::default(), 0.0, 1).expect("state");
        s.spray(Layer::Gfrc, &steady_nozzle(), &raster(0.15, 0.06, 0.4, 0.3, 0.0), &mut component_rng(3, "spray")).expect("spray");
        let c0 = at(&s, &s.truth().compaction, CENTRE[0], 0.03);
        let z = f64::from(at(&s, s.thickness_m(Layer::Gfrc), CENTRE[0], 0.0));
        let r = s.roll(&RollerConfig::default(), &x_pass(&s, 0.12, 0.03, z, 0.15, 30.0)).expect("roll");
        assert!(r.uncontacted_fraction > 0.1, "{r:?}");
        assert_eq!(at(&s, &s.truth().compaction, CENTRE[0], 0.03), c0, "the groove stays uncompacted");
        assert!(at(&s, &s.truth().compaction, CENTRE[0], 0.075) > c0, "the ridge beside it is compacted");
    }

    #[test]
    fn trowelling_conserves_mass_and_smooths() {
        let mut s = sprayed(0.4);
        let conc = raster(0.2, 0.06, 0.4, 0.3, s.now_s() + 10.0);
        s.spray(Layer::Concrete, &steady_nozzle(), &conc, &mut component_rng(4, "spray")).expect("concrete");
        let v0 = total_volume_m3(&s);
        let rq = |s: &sim::material::MaterialState| {
            let g = *s.grid();
            let t = &s.truth().texture_m;
            let (mut sum, mut n) = (0.0, 0);
            for iy in g.ny / 2 - 20..g.ny / 2 + 20 {
                for ix in g.nx / 2 - 50..g.nx / 2 + 50 {
                    sum += f64::from(t[iy * g.nx + ix]).powi(2);
                    n += 1;
                }
            }
            (sum / n as f64).sqrt()
        };
        let rq0 = rq(&s);
        let z = s.grid().origin_m.z - CENTRE[2] + f64::from(at(&s, s.thickness_m(Layer::Gfrc), CENTRE[0], 0.0) + at(&s, s.thickness_m(Layer::Concrete), CENTRE[0], 0.0));
        let pass = x_pass(&s, 0.15, 0.0, z, 0.12, s.now_s() + 60.0);
        // A hand finisher wipes the blade at the end: what it carried leaves the part.
        let mut wiped = s.clone();
        let wipe = TrowelConfig { wipe_at_end: true, ..TrowelConfig::default() };
        let rw = wiped.trowel(&wipe, &pass, &mut component_rng(1, "trowel")).expect("trowel");
        let r = s.trowel(&TrowelConfig::default(), &pass, &mut component_rng(1, "trowel")).expect("trowel");
        let v1 = total_volume_m3(&s);
        assert!((v1 - v0).abs() < 1e-6 * v0, "volume {v0} -> {v1}");
        assert!(r.carried_off_m3.abs() < 1e-6 * v0, "the pass ends on the part, yet {} m³ left it", r.carried_off_m3);
        assert!(r.contact_cells > 0 && r.set_fraction == 0.0);
        assert!(rq(&s) < 0.5 * rq0, "Rq {rq0} -> {}", rq(&s));
        let v_wiped = total_volume_m3(&wiped);
        assert!(rw.carried_off_m3 > 1e-4 * v0, "wiped {} m³ of {v0}", rw.carried_off_m3);
        assert!((v_wiped + rw.carried_off_m3 - v0).abs() < 1e-6 * v0, "volume {v0} -> {v_wiped} + wiped {}", rw.carried_off_m3);
    }

    /// A pass that runs off the part carries its load off the edge with it: no stop mark on
    /// the last line of the part, at either end of the grid (the sweep once skipped quads
    /// beyond the low-x edge, so passes leaving that way dropped their load on the edge).
    #[test]
    fn a_trowel_run_off_either_edge_leaves_no_stop_mark() {
        let edge_mark = |towards_low_x: bool| {
            let mut s = sprayed(0.3);
            let z = s.grid().origin_m.z - CENTRE[2] + f64::from(at(&s, s.thickness_m(Layer::Gfrc), CENTRE[0], 0.0));
            let outside = if towards_low_x { CENTRE[0] - 0.2 } else { CENTRE[0] + 0.2 };
            let pass = pass_along_x(&s, [CENTRE[0], outside], 0.0, z, 0.12, s.now_s() + 60.0);
            let v0 = total_volume_m3(&s);
            let r = s.trowel(&TrowelConfig::default(), &pass, &mut component_rng(1, "trowel")).expect("trowel");
            let v1 = total_volume_m3(&s);
            assert!(r.carried_off_m3 > 0.0 && (v1 + r.carried_off_m3 - v0).abs() < 1e-6 * v0, "volume {v0} -> {v1}, carried off {} m³", r.carried_off_m3);
            let g = *s.grid();
            let columns: Vec<usize> = if towards_low_x { (0..5).collect() } else { (g.nx - 5..g.nx).collect() };
            let mark = &s.truth().mark_m;
            (g.ny / 2 - 20..g.ny / 2 + 20).flat_map(|iy| columns.iter().map(move |&ix| mark[iy * g.nx + ix])).fold(0f32, f32::max)
        };
        let (low, high) = (edge_mark(true), edge_mark(false));
        assert!(low < 0.2e-3 && high < 0.2e-3, "largest mark on the last 5 mm: {low} m (low-x edge), {high} m (high-x edge)");
    }

    #[test]
    fn late_or_fast_trowelling_leaves_defects() {
        let run = |t_frac: f64, speed: f64| {
            let mut s = sprayed(0.3);
            let z = f64::from(at(&s, s.thickness_m(Layer::Gfrc), CENTRE[0], 0.0));
            let t = (t_frac * s.config().open_time_s).max(s.now_s() + 1.0);
            let pass = x_pass(&s, 0.12, 0.0, z, speed, t);
            s.trowel(&TrowelConfig::default(), &pass, &mut component_rng(1, "trowel")).expect("trowel");
            let tr = s.truth();
            (at(&s, &tr.torn, CENTRE[0], 0.0), at(&s, &tr.mark_m, CENTRE[0], 0.0))
        };
        let (torn_ok, mark_ok) = run(0.1, 0.12);
        let (torn_late, _) = run(0.95, 0.12);
        let (_, mark_fast) = run(0.1, 0.6);
        assert_eq!(torn_ok, 0.0);
        assert!(torn_late > 0.3, "late trowel tears: {torn_late}");
        assert!(mark_fast > mark_ok + 1e-4, "fast trowel chatters: {mark_ok} -> {mark_fast}");
    }
}

mod appearance {
    use super::common::*;
    use sim::material::Layer;
    use sim::rng::component_rng;
    use sim::surface::SurfaceGrid;

    #[test]
    fn wet_surface_is_darker_and_filmed_then_dries() {
        let mut s = flat_state([0.3, 0.3], 0.001);
        let poses = raster(0.15, 0.06, 0.4, 0.3, 0.0);
        s.spray(Layer::Gfrc, &steady_nozzle(), &poses, &mut component_rng(3, "spray")).expect("spray");
        let wet = s.surface(s.now_s());
        let dry = s.surface(s.now_s() + 86_400.0);
        // The output passes the hand-off's own validation.
        SurfaceGrid::new(wet.origin_m, wet.cell_m, wet.nx, wet.ny, wet.height_m.clone(), wet.albedo.clone(), wet.water_film.clone()).expect("valid surface");
        let mean = |v: &[f32]| v.iter().map(|x| f64::from(*x)).sum::<f64>() / v.len() as f64;
        assert!(mean(&wet.water_film) > 0.6 && mean(&dry.water_film) < 1e-3);
        // Under a closed film the albedo is the material's (the camera darkens the film's
        // share itself); once the film has dried off the still moist material is darker.
        assert!(mean(&wet.albedo) < mean(&dry.albedo), "wet {} dry {}", mean(&wet.albedo), mean(&dry.albedo));
        let moist = s.surface(s.now_s() + 3_600.0);
        assert!(mean(&moist.water_film) < 0.05);
        assert!(mean(&moist.albedo) < 0.85 * mean(&dry.albedo), "moist {} dry {}", mean(&moist.albedo), mean(&dry.albedo));
        // Fibres make the sprayed GFRC brighter than plain paste when dry.
        assert!(mean(&dry.albedo) > s.config().gfrc.dry_albedo);
        // The surface height is the layer on the mould.
        let h = at(&s, &dry.height_m, CENTRE[0], 0.0);
        let t = at(&s, s.thickness_m(Layer::Gfrc), CENTRE[0], 0.0);
        assert!((h - t).abs() < 3e-3, "height {h} thickness {t}");
    }
}

mod determinism {
    use super::common::*;
    use sim::compaction::RollerConfig;
    use sim::deposition::NozzleConfig;
    use sim::grid::GridSpec;
    use sim::material::{Layer, MaterialConfig, MaterialState, TrueState};
    use sim::mould::{IrregularMouldConfig, Mould};
    use sim::rng::component_rng;
    use sim::trowel::TrowelConfig;

    fn run() -> (TrueState, Vec<f32>) {
        let g = GridSpec::centred(nalgebra::Vector3::from(CENTRE), [0.3, 0.3], 0.001).expect("grid");
        let mould = Mould::irregular(g, &IrregularMouldConfig::default(), &mut component_rng(5, "mould")).expect("mould");
        let mut s = MaterialState::new(mould, MaterialConfig::default(), 0.0, 9).expect("state");
        let mut rng = component_rng(5, "process");
        let mut nozzle = NozzleConfig::default();
        nozzle.clumps.rate_per_s = 3.0;
        s.spray(Layer::Gfrc, &nozzle, &raster(0.15, 0.06, 0.45, 0.3, 0.0), &mut rng).expect("spray");
        s.roll(&RollerConfig::default(), &x_pass(&s, 0.12, 0.0, 0.03, 0.15, 60.0)).expect("roll");
        s.spray(Layer::Concrete, &nozzle, &raster(0.15, 0.06, 0.45, 0.3, 100.0), &mut rng).expect("spray");
        s.trowel(&TrowelConfig::default(), &x_pass(&s, 0.12, 0.0, 0.05, 0.12, 200.0), &mut rng).expect("trowel");
        let surface = s.surface(300.0);
        (s.truth().clone(), surface.albedo)
    }

    #[test]
    fn same_seed_same_state_with_any_thread_count() {
        let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build().expect("pool");
        let a = pool(1).install(run);
        let b = pool(4).install(run);
        assert!(a == b, "states differ between 1 and 4 threads");
    }
}

mod judgement {
    use sim::manual::{ManualConfig, manual_sample, training_set};
    use sim::professional::{DESIRED, IGNORE, Step, UNDESIRED};
    use sim::rng::component_rng;

    #[test]
    fn labels_map_to_camera_pixels() {
        let sample = manual_sample(Step::II, &ManualConfig::default(), &mut component_rng(3, "manual")).expect("sample");
        let labels = &sample.labels;
        let ids = [0u32, u32::MAX, (labels.labels.len() - 1) as u32];
        let img = labels.to_image(&ids).expect("image");
        assert_eq!(img, vec![labels.labels[0], IGNORE, labels.labels[labels.labels.len() - 1]]);
        let e = labels.to_image(&[labels.labels.len() as u32]).expect_err("off grid");
        assert!(e.to_string().contains("not on the grid"), "{e}");
    }

    #[test]
    fn training_set_covers_a_to_f_with_both_classes_per_sample() {
        // 2 mm cells keep the test quick; the calibration example runs the 1 mm default.
        let config = ManualConfig {
            cell_m: 0.002,
            ..Default::default()
        };
        let set = training_set(&config, 2024, 20).expect("training set");
        assert_eq!(set.len(), 20);
        let mut types = std::collections::BTreeSet::new();
        for s in &set {
            let frac = s.labels.undesired_fraction();
            assert!((0.02..0.98).contains(&frac), "{:?} sample with undesired fraction {frac}", s.step);
            let (good, bad) = s.step.surface_types();
            types.insert(good);
            types.insert(bad);
            // The judgement mostly agrees with the intent, but not everywhere.
            let labelled = s.labels.labels.iter().filter(|l| **l != IGNORE).count();
            let agree = s.labels.labels.iter().zip(&s.intended).filter(|(l, i)| **l != IGNORE && l == i).count();
            let agreement = agree as f64 / labelled as f64;
            assert!((0.55..0.99).contains(&agreement), "{:?} agreement {agreement}", s.step);
        }
        assert_eq!(types.into_iter().collect::<String>(), "ABCDEF");
        assert!(set.iter().all(|s| s.labels.labels.contains(&DESIRED) && s.labels.labels.contains(&UNDESIRED)));
    }
}
