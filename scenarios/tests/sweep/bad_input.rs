//! Bad input: a clear error before anything runs, and nothing computed is overwritten.

use scenarios::sweep::shard::{self, run_shard};
use scenarios::sweep::{ExecOptions, Plan, SweepError, SweepSpec, run_local};

use crate::fixture::{Fixture, METRICS, finished_runs, quiet, report_bytes};
use crate::runner::TestRunner;

#[test]
fn an_unknown_key_path_fails_before_anything_runs() {
    let fx = Fixture::new(&format!(
        "seeds = [1]\n{METRICS}\n[grid]\nprocess.spray.sped_m_per_s = [0.2]\n"
    ));
    let runner = TestRunner::working(1_000);
    let err = run_local(&fx.spec(), &fx.out(), &runner, &quiet()).expect_err("unknown key");
    let message = err.to_string();
    assert!(matches!(err, SweepError::UnknownKey { .. }), "{message}");
    assert!(
        message.contains("axis `process.spray.sped_m_per_s`"),
        "{message}"
    );
    assert!(
        message.contains("no key `sped_m_per_s` in `process.spray`"),
        "{message}"
    );
    assert!(
        message.contains("passes, speed_m_per_s, standoff_m"),
        "{message}"
    );
    assert_eq!(runner.calls(), 0);
    assert!(!fx.out().exists(), "nothing is written");
}

#[test]
fn a_value_of_the_wrong_type_fails_before_anything_runs() {
    let fx = Fixture::new("seeds = [1]\n[grid]\nprocess.spray.speed_m_per_s = [0.2, \"fast\"]\n");
    let runner = TestRunner::working(1_000);
    let err =
        run_local(&fx.spec(), &fx.out(), &runner, &quiet()).expect_err("a string for a float");
    assert_eq!(
        err.to_string(),
        format!(
            "axis `process.spray.speed_m_per_s`: value \"fast\" is a string, but the base scenario {} has a float there",
            fx.dir.path().join("base.toml").display()
        )
    );
    let fx = Fixture::new("seeds = [1]\n[grid]\nprocess.spray.passes = [2, 2.5]\n");
    let err =
        run_local(&fx.spec(), &fx.out(), &runner, &quiet()).expect_err("a float for an integer");
    assert!(err.to_string().contains("value 2.5 is a float"), "{err}");
    assert_eq!(runner.calls(), 0);
    assert!(!fx.out().exists());
}

#[test]
fn an_empty_axis_is_an_error_naming_it() {
    let fx = Fixture::new("seeds = [1]\n[grid]\nprocess.spray.speed_m_per_s = []\n");
    let err = SweepSpec::from_file(&fx.sweep_path()).expect_err("empty axis");
    assert_eq!(
        err.to_string(),
        format!(
            "{}: axis `process.spray.speed_m_per_s` has no values",
            fx.sweep_path().display()
        )
    );
}

#[test]
fn a_missing_base_scenario_names_the_file() {
    let fx = Fixture::new("seeds = [1]\n[grid]\nprocess.spray.speed_m_per_s = [0.2]\n");
    std::fs::remove_file(fx.dir.path().join("base.toml")).expect("remove");
    let err = Plan::new(&fx.spec(), 1).expect_err("no base");
    assert!(
        err.to_string().starts_with(&format!(
            "cannot read {}",
            fx.dir.path().join("base.toml").display()
        )),
        "{err}"
    );
}

#[test]
fn a_shard_index_out_of_range_is_refused() {
    let fx = Fixture::grid("[0.2, 0.3]", "[0.4]", "[1]");
    let out = fx.out();
    shard::plan(&fx.spec(), &out, 2, &TestRunner::working(1_000)).expect("plan");
    let runner = TestRunner::working(1_000);
    let err = run_shard(&out, 2, &runner, &quiet()).expect_err("out of range");
    assert_eq!(
        err.to_string(),
        format!(
            "shard index 2 is out of range: the sweep in {} has 2 shards (0..=1)",
            out.display()
        )
    );
    assert_eq!(runner.calls(), 0);
    assert!(finished_runs(&out).is_empty());
}

#[test]
fn a_results_directory_of_another_sweep_is_refused_untouched() {
    let fx = Fixture::grid("[0.2, 0.3]", "[0.4]", "[1]");
    let out = fx.out();
    run_local(&fx.spec(), &out, &TestRunner::working(1_000), &quiet()).expect("first sweep");
    let plan = Plan::load(&out).expect("plan");
    let reports: Vec<Vec<u8>> = plan
        .runs
        .iter()
        .map(|r| report_bytes(&out, &r.id))
        .collect();
    let plan_bytes = std::fs::read(out.join("sweep.json")).expect("plan");

    // Another sweep: one more speed.
    let other = Fixture::grid("[0.2, 0.3, 0.4]", "[0.4]", "[1]");
    let runner = TestRunner::working(1_000);
    let err = run_local(&other.spec(), &out, &runner, &quiet()).expect_err("another sweep");
    assert!(matches!(err, SweepError::OtherSweep { .. }), "{err}");
    assert!(
        err.to_string()
            .contains("holds the results of another sweep"),
        "{err}"
    );
    let err = shard::plan(&other.spec(), &out, 2, &TestRunner::working(1_000)).expect_err("planning it there too");
    assert!(matches!(err, SweepError::OtherSweep { .. }), "{err}");
    // The same sweep with an edited base scenario is another sweep as well.
    std::fs::write(
        fx.dir.path().join("base.toml"),
        crate::fixture::BASE.replace("passes = 2", "passes = 3"),
    )
    .expect("edit base");
    let err = run_local(&fx.spec(), &out, &runner, &quiet()).expect_err("edited base");
    assert!(matches!(err, SweepError::OtherSweep { .. }), "{err}");

    assert_eq!(runner.calls(), 0);
    assert_eq!(
        std::fs::read(out.join("sweep.json")).expect("plan"),
        plan_bytes
    );
    let after: Vec<Vec<u8>> = plan
        .runs
        .iter()
        .map(|r| report_bytes(&out, &r.id))
        .collect();
    assert_eq!(after, reports);
}

#[test]
fn a_non_empty_directory_without_a_sweep_is_refused() {
    let fx = Fixture::grid("[0.2]", "[0.4]", "[1]");
    let out = fx.out();
    std::fs::create_dir_all(&out).expect("mkdir");
    std::fs::write(out.join("notes.txt"), "mine").expect("a user's file");
    let err = run_local(&fx.spec(), &out, &TestRunner::working(1_000), &quiet())
        .expect_err("not a sweep dir");
    assert!(matches!(err, SweepError::NotASweepDir { .. }), "{err}");
    assert_eq!(std::fs::read_dir(&out).expect("list").count(), 1);
}

#[test]
fn an_edited_plan_is_refused() {
    let fx = Fixture::grid("[0.2, 0.3]", "[0.4]", "[1]");
    let out = fx.out();
    shard::plan(&fx.spec(), &out, 1, &TestRunner::working(1_000)).expect("plan");
    let text = std::fs::read_to_string(out.join("sweep.json")).expect("plan");
    std::fs::write(out.join("sweep.json"), text.replacen("0.3", "0.35", 1)).expect("edit");
    let err = run_shard(&out, 0, &TestRunner::working(1_000), &quiet()).expect_err("edited plan");
    assert!(err.to_string().contains("the plan was edited"), "{err}");
}

#[test]
fn zero_jobs_or_shards_are_refused() {
    let fx = Fixture::grid("[0.2]", "[0.4]", "[1]");
    let err = shard::plan(&fx.spec(), &fx.out(), 0, &TestRunner::working(1_000)).expect_err("zero shards");
    assert!(err.to_string().contains("at least one shard"), "{err}");
    let options = ExecOptions {
        jobs: Some(0),
        ..quiet()
    };
    let err = run_local(&fx.spec(), &fx.out(), &TestRunner::working(1_000), &options)
        .expect_err("zero jobs");
    assert!(err.to_string().starts_with("invalid --jobs 0"), "{err}");
    assert!(!fx.out().exists(), "nothing is written");
}
