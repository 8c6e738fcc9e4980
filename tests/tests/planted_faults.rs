//! Faults planted in the cell, which the GFS is not told about: its checks must find them,
//! and the workflow must stop for a human instead of spraying, or, for a badly worked patch
//! of surface, work it again there and only there.

use gfs::steps::ProductionStep;
use gfs::workflow::{Instruction, StopReason};
use scenarios::report::Report;
use spraycell_tests::{ci_size, load, panel, run, run_recorded};

fn quickstart_with(faults: &[(&'static str, toml::Value)]) -> Report {
    let mut edits = ci_size();
    edits.push(panel(0.3, 0.25));
    edits.push(("classifiers.enabled", toml::Value::Boolean(false)));
    edits.extend_from_slice(faults);
    run(&load("quickstart", &edits))
}

/// The decisions after the first check of step I.
fn after_first_check(report: &Report) -> Vec<&Instruction> {
    let first_check = report
        .decisions
        .iter()
        .position(|d| matches!(d.instruction, Instruction::Check { .. }))
        .expect("a check was asked for");
    report.decisions[first_check + 1..].iter().map(|d| &d.instruction).collect()
}

#[test]
fn a_surging_pump_leaves_too_much_material_and_calls_a_human() {
    let report = quickstart_with(&[("faults.pump_flow_factor", toml::Value::Float(2.5))]);
    let next = after_first_check(&report);
    assert!(
        matches!(next.as_slice(), [Instruction::Stop { reason: StopReason::TooMuchMaterial { .. }, .. }]),
        "{next:#?}"
    );
    assert_eq!(report.outcome, "stopped for human intervention");
}

#[test]
fn an_experimenter_overrides_a_stop_for_too_much_but_never_one_for_a_blind_sensor() {
    let override_stops = ("strategy.override_stops", toml::Value::Boolean(true));
    let report = quickstart_with(&[("faults.pump_flow_factor", toml::Value::Float(2.5)), override_stops.clone()]);
    // The GFS's stop is logged with the override, and step II is worked.
    let check = report.decisions.iter().position(|d| matches!(d.instruction, Instruction::Check { .. })).expect("a check");
    let next = &report.decisions[check + 1];
    assert!(matches!(next.instruction, Instruction::Work { step: gfs::steps::ProductionStep::II }), "{next:#?}");
    assert!(next.reason.contains("experimenter") && next.reason.contains("TooMuchMaterial"), "{}", next.reason);
    assert_eq!(report.timing.steps["II"].passes, 1);
    let report = quickstart_with(&[("faults.slurry_on_windows", toml::Value::Boolean(true)), override_stops]);
    assert!(
        matches!(after_first_check(&report).as_slice(), [Instruction::Stop { reason: StopReason::SensorUnusable { .. }, .. }]),
        "{:#?}",
        report.decisions
    );
}

#[test]
fn slurry_on_the_windows_makes_the_sensor_unusable_and_nothing_is_sprayed() {
    let report = quickstart_with(&[("faults.slurry_on_windows", toml::Value::Boolean(true))]);
    let next = after_first_check(&report);
    assert!(
        matches!(next.as_slice(), [Instruction::Stop { reason: StopReason::SensorUnusable { .. }, .. }]),
        "{next:#?}"
    );
    assert!(!next.iter().any(|i| matches!(i, Instruction::Work { .. } | Instruction::Rework { .. })));
    // One full pass of step I, no correction.
    assert_eq!(report.timing.steps["I"].passes, 1);
}

#[test]
fn over_rolled_patches_are_found_and_compacted_again_where_they_are() {
    let floats = |v: &[f64]| toml::Value::Array(v.iter().map(|&x| toml::Value::Float(x)).collect());
    let mut edits = ci_size();
    edits.push(("strategy.steps", toml::Value::Array(vec!["I".into(), "II".into()])));
    // Patches of 12 cm (3 x 3 on the quickstart panel) over-rolled after step II at the
    // worst severity, five times the roller's force: the professional calls 22 % of the
    // scanned surface undesired (at severities 0.6 to 0.8, 10 %, which the GFS passes).
    edits.push(("defects.steps", toml::Value::Array(vec!["II".into()])));
    edits.push(("defects.patch_size_m", toml::Value::Float(0.12)));
    edits.push(("defects.probability", toml::Value::Float(0.3)));
    edits.push(("defects.severity", floats(&[1.0, 1.0])));
    let rrd = tempfile::Builder::new().suffix(".rrd").tempfile().expect("a temporary file");
    let report = run_recorded(&load("quickstart", &edits), Some(rrd.path()));
    let planted = &report.deliberate_defects;
    assert!(!planted.is_empty() && planted.len() < 9, "this seed spoils some patches, not all: {planted:#?}");
    // The recording shows the run: the spoiled patches outlined, beside the panel, the
    // robot, the tool paths, the cameras' images and the checks' maps.
    let entities = recorded_entities(rrd.path());
    for expected in [
        "world/deliberate_defects/II",
        "world/material",
        "world/robot",
        "world/tool_path/I",
        "world/tool_path/II",
        "world/thickness/I",
        "world/quality/II",
        "metrics/material_sprayed_kg",
    ] {
        assert!(entities.contains(expected), "the recording has no {expected}: {entities:#?}");
    }
    assert!(entities.iter().any(|e| e.starts_with("world/cameras/") && e.ends_with("/depth")), "no depth image: {entities:#?}");
    assert!(entities.iter().any(|e| e.starts_with("images/") && e.ends_with("/intensity")), "no intensity image: {entities:#?}");
    assert!(planted.iter().all(|d| d.step == "II" && d.defect == "OverRolled"), "{planted:#?}");
    // The first check of step II asks for compaction again, over regions on the patches.
    let check = report
        .decisions
        .iter()
        .position(|d| d.step == "II" && matches!(d.instruction, Instruction::Check { .. }))
        .expect("a check of step II");
    let next = &report.decisions[check + 1];
    let Instruction::Rework { step: ProductionStep::II, regions } = &next.instruction else {
        panic!("after the first check of step II: {next:#?}");
    };
    let margin = 0.05;
    for r in regions {
        let [x, y, _] = r.geometry.centroid_base_m;
        let on_a_patch = planted.iter().any(|d| {
            let [[x0, y0], [x1, y1]] = d.area_m;
            x >= x0 - margin && x <= x1 + margin && y >= y0 - margin && y <= y1 + margin
        });
        assert!(on_a_patch, "a re-compaction at ({x:.3}, {y:.3}) away from every spoiled patch: {planted:#?}");
    }
    let reworked: f64 = regions.iter().map(|r| r.geometry.area_m2).sum();
    let spoiled: f64 = planted.iter().map(|d| (d.area_m[1][0] - d.area_m[0][0]) * (d.area_m[1][1] - d.area_m[0][1])).sum();
    assert!(reworked < 2.0 * spoiled && reworked < 0.5 * 0.36 * 0.30, "{reworked:.4} m² compacted again for {spoiled:.4} m² spoiled");
    // Compacted again, the panel passes step II.
    let last = report.decisions.last().expect("decisions");
    assert!(last.reason.starts_with("step II passed its checks"), "{:#?}", report.decisions);
}

/// The entity paths a Rerun recording file logs to, read back with Rerun's own decoder.
fn recorded_entities(path: &std::path::Path) -> std::collections::BTreeSet<String> {
    let file = std::io::BufReader::new(std::fs::File::open(path).expect("the recording"));
    let messages = re_log_encoding::Decoder::<re_log_types::LogMsg>::decode_eager(file).expect("an .rrd file");
    let mut entities = std::collections::BTreeSet::new();
    for message in messages {
        if let re_log_types::LogMsg::ArrowMsg(_, arrow) = message.expect("a readable message") {
            let chunk = re_chunk::Chunk::from_arrow_msg(&arrow).expect("a chunk");
            entities.insert(chunk.entity_path().to_string().trim_start_matches('/').to_owned());
        }
    }
    entities
}
