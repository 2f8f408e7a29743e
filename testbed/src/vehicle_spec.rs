//! The car of a scenario file: a preset by name, or a preset with some of
//! its parameters changed.
//!
//! ```toml
//! vehicle = "bmw_320i"            # a preset
//!
//! [vehicle]                       # or a preset base with overrides
//! preset = "f1tenth"
//! mass = 4.2                      # kg; any VehicleParams field, SI units
//! l_r = 0.18                      # m
//! ```
//!
//! The base is always named: a field left out keeps the named preset's
//! value, never a hidden default. Unknown field names are errors.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use vehicle_models::VehicleParams;

use crate::TestbedError;

/// The vehicle presets by name.
pub const VEHICLE_PRESETS: &[&str] = &["f1tenth", "ford_escort", "bmw_320i", "vw_vanagon"];

/// A preset's parameters by name (`f1tenth`, `ford_escort`, `bmw_320i`,
/// `vw_vanagon`; `-` and `_` alike, case-insensitive).
pub fn vehicle_preset(name: &str) -> Result<VehicleParams, TestbedError> {
    match name.trim().to_ascii_lowercase().replace('-', "_").as_str() {
        "f1tenth" => Ok(VehicleParams::f1tenth()),
        "ford_escort" => Ok(VehicleParams::ford_escort()),
        "bmw_320i" => Ok(VehicleParams::bmw_320i()),
        "vw_vanagon" => Ok(VehicleParams::vw_vanagon()),
        _ => Err(TestbedError::Unknown {
            what: "vehicle preset",
            name: name.to_string(),
            known: VEHICLE_PRESETS.join(", "),
        }),
    }
}

/// The car of a scenario: a preset, or a preset with overridden fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum VehicleSpec {
    /// A preset by name.
    Preset(String),
    /// A preset base and the fields that differ from it (SI units).
    Custom {
        /// The base preset's name.
        preset: String,
        /// Field name → value.
        #[serde(flatten)]
        set: BTreeMap<String, f64>,
    },
}

impl VehicleSpec {
    /// The parameters, validated. Errors on an unknown preset or field, or
    /// parameters that fail [`VehicleParams::validate`].
    pub fn params(&self) -> Result<VehicleParams, TestbedError> {
        let p = match self {
            Self::Preset(name) => vehicle_preset(name)?,
            Self::Custom { preset, set } => {
                let base = vehicle_preset(preset)?;
                let mut v = serde_json::to_value(base)
                    .map_err(|e| TestbedError::config(format!("vehicle: {e}")))?;
                let obj = v
                    .as_object_mut()
                    .ok_or_else(|| TestbedError::config("vehicle: parameters are not a table"))?;
                for (k, val) in set {
                    let Some(slot) = obj.get_mut(k) else {
                        let known: Vec<&String> = obj.keys().collect();
                        return Err(TestbedError::config(format!(
                            "vehicle: unknown parameter {k:?} (known: {known:?})"
                        )));
                    };
                    if !val.is_finite() {
                        return Err(TestbedError::config(format!(
                            "vehicle: {k} must be finite, got {val}"
                        )));
                    }
                    *slot = serde_json::json!(val);
                }
                serde_json::from_value(v)
                    .map_err(|e| TestbedError::config(format!("vehicle: {e}")))?
            }
        };
        p.validate()
            .map_err(|e| TestbedError::config(format!("vehicle: {e}")))?;
        Ok(p)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct Doc {
        vehicle: VehicleSpec,
    }

    #[test]
    fn presets_and_overrides_from_toml() {
        let d: Doc = toml::from_str("vehicle = \"bmw-320i\"").unwrap();
        assert_eq!(d.vehicle.params().unwrap(), VehicleParams::bmw_320i());
        let d: Doc = toml::from_str("[vehicle]\npreset = \"f1tenth\"\nmass = 4.2\n").unwrap();
        let p = d.vehicle.params().unwrap();
        assert_eq!(p.mass, 4.2);
        assert_eq!(
            VehicleParams {
                mass: VehicleParams::f1tenth().mass,
                ..p
            },
            VehicleParams::f1tenth()
        );
        let d: Doc = toml::from_str("[vehicle]\npreset = \"f1tenth\"\nmasss = 4.2\n").unwrap();
        assert!(d
            .vehicle
            .params()
            .unwrap_err()
            .to_string()
            .contains("masss"));
        let d: Doc = toml::from_str("vehicle = \"tesla\"").unwrap();
        assert!(d.vehicle.params().is_err());
        let d: Doc = toml::from_str("[vehicle]\npreset = \"f1tenth\"\nl_r = -1.0\n").unwrap();
        assert!(d.vehicle.params().is_err());
    }
}
