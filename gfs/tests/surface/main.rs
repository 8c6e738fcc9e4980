//! Integration tests of the surface-quality check and the roughness tools (GFS part 2),
//! one module per topic.

mod classification;
mod features;
mod part_check;
mod radius_study;
mod reference_data;
mod scene;
