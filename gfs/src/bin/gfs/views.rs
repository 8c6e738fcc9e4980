//! How `gfs thickness` and `gfs surface` turn camera scans into views: the flags both share.

use gfs::acquisition::AcquisitionConfig;
use gfs::scan::LoadOptions;

/// Flags of the georeferencing of the scans.
#[derive(clap::Args)]
pub struct ViewArgs {
    /// Raw-frame samples below this confidence are invalid.
    #[arg(long, default_value_t = 1)]
    min_confidence: u16,
    /// Correct each camera scan's one-bounce multipath, estimated from its own measured
    /// surface and reflectance (gfs::multipath), with the modulation frequencies in its
    /// meta.json (modulation_mhz). Needs the cameras' reflectance calibrations; a run's
    /// `gfs.multipath_correction` is this.
    #[arg(long)]
    multipath_correction: bool,
}

impl ViewArgs {
    /// The library's options for these flags.
    pub fn options(&self) -> LoadOptions {
        LoadOptions {
            acquisition: AcquisitionConfig { min_confidence: self.min_confidence, ..AcquisitionConfig::default() },
            multipath_correction: self.multipath_correction,
        }
    }
}
