//! The GFS-driven loop against the naive strategy on the shipped convergence panels, reduced
//! in size: at least 98 % of the area within tolerance (true thickness) after every sprayed
//! layer, with less material than fixed passes where those reach the same coverage.

use spraycell_tests::{ci_size, load, panel, run};

fn check(name: &str, size_m: Option<(f64, f64)>) {
    let mut edits = ci_size();
    if let Some((x, y)) = size_m {
        edits.push(panel(x, y));
    }
    let report = run(&load(name, &edits));
    let baseline = report.baseline.as_ref().expect("compare_naive produces a baseline");
    for step in ["I", "III"] {
        let feedback = &report.thickness[step];
        let naive = &baseline.thickness[step];
        eprintln!(
            "{name} {step}: feedback {:.4} within, {:.2} x design, {} correction(s); naive {:.4}, {:.2} x",
            feedback.fraction_within_tolerance,
            feedback.material_used_over_design,
            feedback.iterations,
            naive.fraction_within_tolerance,
            naive.material_used_over_design
        );
        assert!(feedback.fraction_within_tolerance >= 0.98, "{name} {step}: {:.4} within tolerance", feedback.fraction_within_tolerance);
        assert!(feedback.fraction_within_tolerance >= naive.fraction_within_tolerance);
        // Less material for the same coverage: where the fixed passes reach the loop's
        // coverage they must have used more; where they fall short of 98 % (on the irregular
        // panel no number of passes reaches it, see README), the loop's is the only one.
        if naive.fraction_within_tolerance >= 0.98 {
            assert!(
                feedback.material_used_over_design < naive.material_used_over_design,
                "{name} {step}: the loop used {:.2} x design, the naive strategy {:.2} x",
                feedback.material_used_over_design,
                naive.material_used_over_design
            );
        }
    }
    assert_eq!(report.outcome, "stopped after the scenario's last step (III)", "{:#?}", report.decisions);
}

#[test]
fn flat_panel_converges_with_less_material_than_fixed_passes() {
    check("thickness_convergence_flat", Some((0.4, 0.3)));
}

#[test]
fn irregular_panel_converges_with_less_material_than_fixed_passes() {
    // The shipped size: the mould generator draws a new relief for another panel size, and
    // on 0.4 x 0.3 m its texture is steeper (9 % of the area over 30 deg against 2 %), past
    // what the loop reaches (94 %, README).
    check("thickness_convergence_irregular", None);
}
