//! Scenario and vehicle files: TOML, `deny_unknown_fields`, every value checked, every error
//! with file, line, column and field. The field-by-field reference is `docs/files.md`.

mod monte_carlo;
mod obstacle;
mod scenario;
mod vehicle_file;

pub use monte_carlo::{Dist, MAX_RUNS, MonteCarlo};
pub use scenario::{
    MAX_EXTENT_M, Scenario, Start, check_detector_for, check_detector_name, load_scenario,
    override_detector, parse_scenario, parse_scenario_with_vehicle,
};
pub use vehicle_file::{Vehicle, load_vehicle, parse_vehicle};

/// Friction of an obstacle whose file gives none (combined with the part's as sqrt(mu mu)).
pub const DEFAULT_OBSTACLE_FRICTION: f64 = 0.5;

use std::path::Path;

use crate::error::InputError;

/// Read a file, with an error that names it.
pub(crate) fn read(path: &Path, what: &str) -> Result<String, InputError> {
    std::fs::read_to_string(path)
        .map_err(|e| InputError::file(path, format!("cannot read the {what} file: {e}")))
}

/// Deserialize TOML text, mapping errors to [`InputError`].
pub(crate) fn from_toml<T: serde::de::DeserializeOwned>(
    path: &Path,
    text: &str,
) -> Result<T, InputError> {
    toml::from_str(text).map_err(|e| InputError::from_toml(path, text, &e))
}
