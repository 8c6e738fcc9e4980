//! The ToF twin against real captures (issue 8): runs `scenarios::validation::twin::compare`
//! on the reference data when the folder is there (it is in CI; set
//! SPRAYCELL_REFERENCE_DATA elsewhere) and checks the criteria. Without the folder
//! it prints that it was skipped, and why, and passes.

use scenarios::validation::{reference_data, twin};

/// Rows whose criterion the model does not meet today (see scenarios/README.md, "The twin
/// against real captures"). The test checks that they still fail, so that a fix of the
/// model has to move them here and in the README to the rows that pass.
/// None at present: the noise ratio met its criterion once the scene's board had the
/// capture's tilt.
const KNOWN_GAPS: [&str; 0] = [];

#[test]
fn twin_against_real_captures() {
    let dir = reference_data::default_dir();
    if reference_data::require(&dir).is_err() {
        println!("skipped: reference data not found at {} (set SPRAYCELL_REFERENCE_DATA)", dir.display());
        return;
    }
    let c = twin::compare(&dir, 0).expect("comparison on the reference data");
    println!("{}", c.markdown());

    // The earlier Python measurements of the real captures, reproduced by the Rust analyses.
    let offset_mm = c.azure_real.dark_minus_bright_m * 1e3;
    assert!((0.70..0.80).contains(&offset_mm), "real dark - bright {offset_mm} mm");
    let noise_ratio = c.azure_real.noise_ratio();
    assert!((2.6..3.1).contains(&noise_ratio), "real noise ratio {noise_ratio}");
    let real_gradient_mm = c.azure_real.depth_gradient_m_per_px.1 * 1e3;
    assert!((0.15..0.18).contains(&real_gradient_mm), "real board's depth gradient {real_gradient_mm} mm/px");
    // The scene reproduces the capture's tilt (its input), within 10 %.
    let sim_gradient_mm = c.azure_simulated.depth_gradient_m_per_px.1 * 1e3;
    assert!((sim_gradient_mm / real_gradient_mm - 1.0).abs() < 0.1, "simulated board's depth gradient {sim_gradient_mm} mm/px");
    assert!((0.11..0.13).contains(&c.adi_real.fraction_in_band), "real mixed fraction {}", c.adi_real.fraction_in_band);

    let criteria: Vec<_> = c.rows.iter().filter(|r| r.pass.is_some()).collect();
    assert_eq!(criteria.len(), 3, "offset, noise ratio, mixed pixels");
    for row in criteria {
        let known_gap = KNOWN_GAPS.contains(&row.quantity.as_str());
        match (row.pass, known_gap) {
            (Some(true), false) => {}
            (Some(false), true) => println!("known gap (criterion not met): {} real {} simulated {}", row.quantity, row.real, row.simulated),
            (Some(true), true) => panic!("{} now meets its criterion: remove it from KNOWN_GAPS and update the README", row.quantity),
            _ => panic!("criterion not met: {row:?}"),
        }
    }
    // The dark-bright offset: same sign and within a factor of two (the row's criterion).
    let sim_mm = c.azure_simulated.dark_minus_bright_m * 1e3;
    assert!(sim_mm > 0.0 && sim_mm / offset_mm >= 0.5 && sim_mm / offset_mm <= 2.0, "simulated {sim_mm} mm");

    // Deterministic: the same seed gives the same table.
    let again = twin::compare(&dir, 0).expect("second comparison");
    assert_eq!(again.rows, c.rows);
}
