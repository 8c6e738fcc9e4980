//! The `spraycell sweep` commands that run no scenario, end to end: `plan` (which only
//! checks every run's scenario with the closed loop) and `collect` of the real binary, with
//! the shards run by the test runner in between.

use std::process::{Command, Output};

use scenarios::sweep::shard::run_shard;
use scenarios::sweep::{ExecOptions, Plan};

use crate::fixture::{Fixture, METRICS, SCENARIO_BASE};
use crate::runner::TestRunner;

fn spraycell(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spraycell"))
        .args(args)
        .output()
        .expect("run spraycell")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn plan_run_shards_and_collect_through_the_cli() {
    // `sweep plan` reads every run's scenario as the closed loop would: a base it accepts.
    let fx = Fixture::grid_on(SCENARIO_BASE, "[0.2, 0.3]", "[0.3, 0.5]", "[1, 2]");
    let out = fx.out();
    let plan = spraycell(&[
        "sweep".as_ref(),
        "plan".as_ref(),
        fx.sweep_path().as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--shards".as_ref(),
        "2".as_ref(),
    ]);
    assert!(plan.status.success(), "{}", text(&plan.stderr));
    assert!(
        text(&plan.stdout).contains("8 runs (4 parameter combinations x seeds) in 2 shards"),
        "{}",
        text(&plan.stdout)
    );
    assert_eq!(Plan::load(&out).expect("plan").shards, 2);

    let out_of_range = spraycell(&[
        "sweep".as_ref(),
        "run".as_ref(),
        out.as_os_str(),
        "--shard".as_ref(),
        "2".as_ref(),
    ]);
    assert_eq!(out_of_range.status.code(), Some(1));
    assert_eq!(
        text(&out_of_range.stderr),
        format!(
            "error: shard index 2 is out of range: the sweep in {} has 2 shards (0..=1)\n",
            out.display()
        )
    );

    let runner = TestRunner::working(1_000);
    let options = ExecOptions {
        jobs: Some(1),
        progress: false,
        retry_failed: false,
    };
    run_shard(&out, 0, &runner, &options).expect("shard 0");
    let collect = spraycell(&["sweep".as_ref(), "collect".as_ref(), out.as_os_str()]);
    assert!(collect.status.success(), "{}", text(&collect.stderr));
    assert!(
        text(&collect.stdout)
            .contains("results of 8 runs: 4 ok, 0 failed, 0 with a metric error, 4 pending"),
        "{}",
        text(&collect.stdout)
    );
    run_shard(&out, 1, &runner, &options).expect("shard 1");
    let collect = spraycell(&["sweep".as_ref(), "collect".as_ref(), out.as_os_str()]);
    assert!(
        text(&collect.stdout).contains("8 ok"),
        "{}",
        text(&collect.stdout)
    );
    assert!(out.join("results/runs.parquet").exists());
}

#[test]
fn bad_input_is_one_clear_error_line() {
    let fx = Fixture::new(&format!(
        "seeds = [1]\n{METRICS}\n[grid]\nprocess.spray.standof_m = [0.3]\n"
    ));
    let out = fx.out();
    for args in [
        vec![
            "sweep".as_ref(),
            "plan".as_ref(),
            fx.sweep_path().as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            "--shards".as_ref(),
            "2".as_ref(),
        ],
        vec![
            "sweep".as_ref(),
            fx.sweep_path().as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ],
    ] {
        let output = spraycell(&args);
        assert_eq!(output.status.code(), Some(1));
        let stderr = text(&output.stderr);
        assert!(
            stderr.starts_with("error: axis `process.spray.standof_m`: the base scenario"),
            "{stderr}"
        );
        assert!(
            stderr.contains("has no key `standof_m` in `process.spray`"),
            "{stderr}"
        );
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(!out.exists());
    }
    let output = spraycell(&[
        "sweep".as_ref(),
        "collect".as_ref(),
        fx.dir.path().as_os_str(),
    ]);
    assert!(
        text(&output.stderr).contains("holds no planned sweep (no sweep.json)"),
        "{}",
        text(&output.stderr)
    );
}
