//! Local surface features of a scan, per pixel (organized) or per point (unorganized).
//!
//! - [`areal`]: covariance eigenvalue features (Weinmann et al. 2015), covariance / (N − 1).
//! - [`profile`]: ISO 4287 roughness of the residual heights once the neighbourhood's
//!   second-order form is removed (the same moments as `gfs roughness`).
//! - [`reflectance`]: statistics of the reflectance image in the radius' pixel window.
//! - [`neighbourhood`]: exact (kiddo radius search) and fast (summed-area windows).
//! - [`image`]: all of them per pixel of an organized scan, at several radii in one call.
//! - [`cloud`]: areal features of an unorganized cloud, as CSV.
//! - [`integral`]: summed-area tables.
//! - [`radii`]: the study's 13 log-spaced radii.

pub mod areal;
pub mod cloud;
pub mod image;
pub mod integral;
pub mod neighbourhood;
pub mod profile;
pub mod radii;
pub mod reflectance;

pub use image::{FEATURE_COUNT, FeatureError, FeatureImage, SurfaceScan, SurfaceScanBuf, compute_features, feature_names};
pub use neighbourhood::Method;
