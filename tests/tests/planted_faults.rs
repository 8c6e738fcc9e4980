//! Faults planted in the cell, which the GFS is not told about: its checks must find them and
//! the workflow must stop for a human instead of spraying.

use gfs::workflow::{Instruction, StopReason};
use scenarios::report::Report;
use spraycell_tests::{ci_size, load, panel, run};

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
