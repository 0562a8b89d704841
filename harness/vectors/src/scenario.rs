//! Scenarios: TOML data files (in progress).

/// A scenario (placeholder until the scenario module lands).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scenario {
    pub name: String,
}
