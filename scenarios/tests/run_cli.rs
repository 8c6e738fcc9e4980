//! `spraycell run --set KEY=VALUE`: the keys set change the experiment and are recorded in the
//! report; a key the scenario does not know, a value out of range or of the wrong type fails
//! before anything is written, naming the key.

use std::path::Path;
use std::process::{Command, Output};

fn spraycell(args: &[&str], out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spraycell"))
        .arg("run")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("run spraycell")
}

/// The quickstart cut down to a few seconds: a small panel, step I only, 2 frames a pose, no
/// classifiers and no camera calibration.
const SMALL: [&str; 6] = [
    "mould.size_m=[0.3, 0.25]",
    "strategy.steps=[\"I\"]",
    "scan.frames=2",
    "classifiers.enabled=false",
    "commissioning.depth_compensation=false",
    "commissioning.hand_eye=false",
];

/// `--set` arguments for every key of `set`.
fn set_args<'a>(set: &[&'a str]) -> Vec<&'a str> {
    set.iter().flat_map(|s| ["--set", *s]).collect()
}

#[test]
fn set_keys_change_the_run_and_the_report_records_them() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let output = spraycell(&set_args(&SMALL), &out);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&output.stderr));
    assert!(stdout.starts_with("scenario quickstart (seed 7, mould.size_m = [0.3, 0.25], strategy.steps = [\"I\"], scan.frames = 2,"), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).expect("report.json")).expect("json");
    let recorded: Vec<&str> = report["overrides"].as_array().expect("overrides").iter().filter_map(|v| v.as_str()).collect();
    assert_eq!(
        recorded,
        [
            "mould.size_m = [0.3, 0.25]",
            "strategy.steps = [\"I\"]",
            "scan.frames = 2",
            "classifiers.enabled = false",
            "commissioning.depth_compensation = false",
            "commissioning.hand_eye = false"
        ]
    );
    // Step I only, and no classifier was trained.
    let steps: Vec<&String> = report["thickness"].as_object().expect("thickness").keys().collect();
    assert_eq!(steps, ["I"]);
    assert!(report["classification"].as_object().expect("classification").is_empty());
    assert_eq!(report["decisions"].as_array().expect("decisions").len(), 3, "{}", report["decisions"]);

    // A second run into the directory with a mistyped recording path fails before it
    // removes anything of this run's.
    let missing = dir.path().join("missing").join("run.rrd");
    let mut args = set_args(&SMALL);
    args.extend(["--rerun", missing.to_str().expect("a UTF-8 temp path")]);
    let output = spraycell(&args, &out);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success() && stderr.contains("recording's directory") && stderr.contains("does not exist"), "{stderr}");
    let list = std::fs::read_to_string(out.join(".spraycell-outputs")).expect("the list");
    for name in list.lines().filter(|l| !l.starts_with('#')) {
        assert!(out.join(name).exists(), "{name} was removed");
    }
    assert!(list.contains("report.json\n"), "{list}");
}

#[test]
fn a_bad_set_fails_naming_the_key_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    for (set, expected) in [
        ("scan.frames=0", "`scan.frames` is 0, expected 1 to 200"),
        ("scan.framez=3", "unknown field `framez`"),
        ("scan.standoff_m=near", "`--set scan.standoff_m`: value \"near\" is a string, but the scenario has a float there"),
        ("strategy.kind=sometimes", "unknown variant `sometimes`"),
        ("scan.frames", "there is no `=`"),
    ] {
        let output = spraycell(&["--set", set], &out);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{set} was accepted");
        assert!(stderr.contains(expected), "{set}: {stderr}");
        assert!(!out.exists(), "{set}: an output directory was written");
    }
}

#[test]
fn a_run_that_fails_leaves_no_report_not_even_an_earlier_one_nor_the_earlier_runs_maps() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    std::fs::create_dir_all(out.join("quality_IV_3")).expect("out");
    std::fs::write(out.join("report.json"), "{\"scenario\": \"an earlier run\"}").expect("an earlier report");
    // An earlier run's map of a check this run does not reach, and a file of the user's.
    std::fs::write(out.join("quality_IV_3").join("quality.png"), b"png").expect("an earlier map");
    std::fs::write(out.join(".spraycell-outputs"), "quality_IV_3\nreport.json\n").expect("the earlier run's list");
    std::fs::write(out.join("notes.txt"), b"mine").expect("a user's file");
    // A panel beyond the arm's reach: the run fails when it plans the first raster.
    let mut set = SMALL.to_vec();
    set.push("mould.centre_m=[2.2, 0.0, 0.5]");
    let output = spraycell(&set_args(&set), &out);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "the unreachable panel was produced");
    // Found by the plan made before the commissioning, with the message the run would give.
    assert!(stderr.contains("before the run") && stderr.contains("planning the step I raster") && stderr.contains("out of reach"), "{stderr}");
    assert!(!out.join("report.json").exists(), "a report.json is left in {}", out.display());
    assert!(!out.join("quality_IV_3").exists(), "the earlier run's map is left in {}", out.display());
    assert!(out.join("notes.txt").exists(), "the user's file was removed");
    // Nothing was written, so the failed run's list names nothing.
    let list = std::fs::read_to_string(out.join(".spraycell-outputs")).expect("the failed run's list");
    assert_eq!(list.lines().filter(|l| !l.starts_with('#')).count(), 0, "{list}");
    assert_eq!(std::fs::read_dir(&out).expect("out").count(), 2, "only the user's file and the list");
}
