//! Scenarios: what a synthetic vector contains, as TOML data files a user
//! can copy and edit (DESIGN.md §6).
//!
//! A scenario names a mission (the trajectory: [`Mission`]), the world the
//! LIDAR sees ([`World`]), the sample rate of each sensor ([`Rates`]) and
//! each sensor's error model ([`Sensors`]). Every field but `name` and
//! `mission` has a default with the paper's figures, so a file can be
//! short:
//!
//! ```toml
//! name = "my-landing"
//! [mission.landing]
//! stations_m = [1.0, 0.5]
//! ```
//!
//! Unknown keys are errors (every struct is `deny_unknown_fields`), and
//! errors name the file (or "built-in <name>") and the key or line as the
//! TOML parser reports it. The paper's missions ship in
//! `vectors/scenarios/*.toml` and are compiled in ([`builtin`], [`find`]).
//! A parsed scenario has every default filled in (including `duration_s`),
//! and serialises (TOML or JSON) back to the same value, so it can be
//! written into a vector's metadata.
//!
//! Units are in the field names: `_m` metres, `_s` seconds, `_hz` hertz,
//! `_deg` degrees, `_ms2` m/s², `_dps` °/s, `_ga` gauss, `_pa` pascals,
//! `_cm`/`_cm2` centimetres / cm², `_counts` raw device counts.
//!
//! The types are in `types`, their checks in `validate`.

mod types;
mod validate;

pub use types::*;

use crate::expect::Expect;
use crate::trajectory::Trajectory;
use crate::world::World;
use std::path::Path;

/// Longest scenario, s (a day).
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Most samples per track.
pub const MAX_SAMPLES_PER_TRACK: f64 = 1e8;

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("{origin}: {field}: {message}")]
    Invalid { origin: String, field: String, message: String },
    #[error("no built-in scenario or scenario file named {name:?}; the built-in scenarios are: {}", builtins.join(", "))]
    Unknown { name: String, builtins: Vec<String> },
}

/// The shipped scenarios: (name, TOML text), from `vectors/scenarios/`.
pub fn builtin() -> &'static [(&'static str, &'static str)] {
    const BUILTIN: [(&str, &str); 10] = [
        ("static-imu", include_str!("../../../../vectors/scenarios/static-imu.toml")),
        ("lidar-static", include_str!("../../../../vectors/scenarios/lidar-static.toml")),
        ("six-position", include_str!("../../../../vectors/scenarios/six-position.toml")),
        ("landing-2min", include_str!("../../../../vectors/scenarios/landing-2min.toml")),
        ("takeoff-climb", include_str!("../../../../vectors/scenarios/takeoff-climb.toml")),
        ("random-flight-3min", include_str!("../../../../vectors/scenarios/random-flight-3min.toml")),
        ("landing-150cm", include_str!("../../../../vectors/scenarios/landing-150cm.toml")),
        ("gvi-1", include_str!("../../../../vectors/scenarios/gvi-1.toml")),
        ("gvi-2", include_str!("../../../../vectors/scenarios/gvi-2.toml")),
        ("gvi-3", include_str!("../../../../vectors/scenarios/gvi-3.toml")),
    ];
    &BUILTIN
}

/// The built-in hover of `hil run` without a vector: level and still at
/// `height_m` above the floor for `duration_s`, motors running (the
/// accelerometer vibrates), every sensor at its default rate and model: a
/// scenario like any other, so it has the truth and the generator's world.
/// It sets no accuracy envelope. Errors name the value that is out of range.
pub fn hover(height_m: f64, duration_s: f64) -> Result<Scenario, ScenarioError> {
    let s = Scenario {
        name: "hover".into(),
        description: format!("built-in hover: level and still at {height_m} m for {duration_s} s, motors on"),
        duration_s: Some(duration_s),
        rates: Rates::default(),
        mission: Mission::Waypoints(Waypoints {
            start_m: [0.0, 0.0, height_m],
            start_yaw_deg: 0.0,
            start_hold_s: duration_s,
            points: Vec::new(),
        }),
        world: World::default(),
        sensors: Sensors::default(),
        expect: Expect::default(),
        faults: Vec::new(),
    };
    s.validate_as("built-in hover")?;
    Ok(s)
}

/// The names of the shipped scenarios.
pub fn builtin_names() -> Vec<&'static str> {
    builtin().iter().map(|(n, _)| *n).collect()
}

/// A built-in scenario by name, else a scenario file by path (a built-in
/// name wins over a file of that name: write `./name` for the file). An
/// unknown name is an error listing the built-in names.
pub fn find(name_or_path: &str) -> Result<Scenario, ScenarioError> {
    if let Some((name, text)) = builtin().iter().find(|(n, _)| *n == name_or_path) {
        return Scenario::from_toml_str(text, &format!("built-in {name}"));
    }
    let path = Path::new(name_or_path);
    let looks_like_path = name_or_path.contains(['/', '\\']) || name_or_path.ends_with(".toml");
    if looks_like_path || path.is_file() {
        return Scenario::from_file(path);
    }
    Err(ScenarioError::Unknown {
        name: name_or_path.to_string(),
        builtins: builtin_names().into_iter().map(String::from).collect(),
    })
}

impl Scenario {
    /// Parses and validates a scenario, and fills in `duration_s`. `origin`
    /// names where the text came from (a file path, "built-in <name>") for
    /// error messages.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let mut s: Scenario = toml::from_str(text)
            .map_err(|e| ScenarioError::Parse { origin: origin.to_string(), message: e.to_string() })?;
        s.validate_as(origin)?;
        s.duration_s = Some(s.length_s());
        Ok(s)
    }

    /// Reads a scenario file ([`Scenario::from_toml_str`] with the path as origin).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|source| ScenarioError::Io { path: path.display().to_string(), source })?;
        Scenario::from_toml_str(&text, &path.display().to_string())
    }

    /// The scenario as TOML (every field, defaults included).
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    /// The mission's natural length, s (the end of its trajectory).
    pub fn natural_length_s(&self) -> f64 {
        Trajectory::for_mission(&self.mission).end_s()
    }

    /// The length of the vector, s: `duration_s`, or the natural length.
    pub fn length_s(&self) -> f64 {
        self.duration_s.unwrap_or_else(|| self.natural_length_s())
    }

    /// The world with the mission's objects (the GVI plate) added.
    pub fn world_with_objects(&self) -> World {
        match &self.mission {
            Mission::Gvi(g) => self.world.clone().with_box(g.plate.to_box()),
            _ => self.world.clone(),
        }
    }
}

/// The world (with the mission's objects) of a scenario stored as JSON (a
/// vector's metadata); the default world, the ground, without one.
pub fn world_of_json(scenario: Option<&serde_json::Value>) -> World {
    scenario
        .and_then(|v| serde_json::from_value::<Scenario>(v.clone()).ok())
        .map(|s| s.world_with_objects())
        .unwrap_or_default()
}
