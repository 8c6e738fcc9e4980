//! The thickness check: classes, regions and the actions they call for.
//!
//! The fused deviation of every design cell (or, in layer mode, the thickness added since an
//! earlier scan) is classified by two thresholds into too little, sufficient or too much
//! material (DESIGN.md, thickness check after steps I and III). Connected regions
//! (8-neighbourhood) of too little, too much or unobserved cells whose surface area reaches
//! the tool footprint become actions: spray more (with the nozzle speed and stand-off that
//! deposit the missing thickness, from the [`DepositionRelation`]), stop for a human
//! (too much material can only be removed by hand, or no nozzle setting can deposit the
//! missing amount), or rescan (a large area was not observed: holes are never filled).
//! Smaller regions are reported but do not trigger actions. Without any action the decision
//! is to continue.
//!
//! [`write_outputs`] writes `thickness.ply`, `thickness.png` and `summary.json`.
//!
//! [`DepositionRelation`]: crate::deposition::DepositionRelation

mod check;
mod output;

pub use check::{
    Action, CheckMode, ClassAreas, Decision, Region, ThicknessClass, ThicknessConfig, ThicknessError,
    ThicknessReport, check_deviation, check_layer,
};
pub use output::{OUTPUT_FILES, OutputError, SUMMARY_VERSION, Summary, write_outputs};
