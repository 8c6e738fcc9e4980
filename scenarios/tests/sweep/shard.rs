//! Sharded execution: plan, run every shard, collect.

use std::collections::HashSet;

use scenarios::sweep::shard::{self, collect_dir, run_shard};
use scenarios::sweep::Plan;

use crate::fixture::{Fixture, finished_runs, quiet};
use crate::runner::TestRunner;

#[test]
fn shards_partition_the_runs_and_collect_gathers_them() {
    let fx = Fixture::grid("[0.2, 0.3, 0.4]", "[0.3, 0.5]", "[1, 2]");
    let out = fx.out();
    let plan = shard::plan(&fx.spec(), &out, 3, &TestRunner::working(1_000)).expect("plan");
    let mut seen = HashSet::new();
    for index in 0..3 {
        let runs = plan.shard(&out, index).expect("shard");
        assert_eq!(runs.len(), 4);
        for run in runs {
            assert!(
                seen.insert(run.id.clone()),
                "run {} is in two shards",
                run.id
            );
        }
    }
    assert_eq!(seen.len(), 12);

    let partial = collect_dir(&out).expect("collect before anything ran");
    assert_eq!((partial.pending, partial.ok), (12, 0));

    let runner = TestRunner::working(1_000);
    let exec = run_shard(&out, 1, &runner, &quiet()).expect("shard 1");
    assert_eq!((exec.runs, exec.executed), (4, 4));
    let partial = collect_dir(&out).expect("collect part-way");
    assert_eq!((partial.pending, partial.ok), (8, 4));
    for index in [0, 2, 1] {
        run_shard(&out, index, &runner, &quiet()).expect("shard");
    }
    assert_eq!(runner.calls(), 12, "shard 1 ran twice but computed once");
    let results = collect_dir(&out).expect("collect");
    assert_eq!((results.ok, results.pending, results.failed), (12, 0, 0));
    assert_eq!(finished_runs(&out).len(), 12);
}

#[test]
fn replanning_the_same_sweep_keeps_finished_runs() {
    let fx = Fixture::grid("[0.2, 0.3]", "[0.4]", "[1, 2, 3]");
    let out = fx.out();
    shard::plan(&fx.spec(), &out, 2, &TestRunner::working(1_000)).expect("plan");
    let runner = TestRunner::working(1_000);
    run_shard(&out, 0, &runner, &quiet()).expect("shard 0");
    let done = finished_runs(&out);
    let plan = shard::plan(&fx.spec(), &out, 3, &TestRunner::working(1_000)).expect("replan into 3 shards");
    assert_eq!(Plan::load(&out).expect("plan").shards, 3);
    assert_eq!(finished_runs(&out), done);
    for index in 0..3 {
        run_shard(&out, index, &runner, &quiet()).expect("shard");
    }
    assert_eq!(runner.calls(), plan.runs.len());
}
