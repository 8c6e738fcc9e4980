//! File formats at the GFS's boundary: NPY arrays, 16- and 8-bit PNG images, PLY point
//! clouds, and atomic writes so that a failure never leaves a partial file behind.

mod atomic;
mod error;
pub mod npy;
pub mod ply;
pub mod png16;

pub use atomic::{write_atomic, write_together};
pub use error::{IoError, chain_message};
