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

use crate::expect::Expect;
use crate::models::{invert3, AccelModel, BaroModel, GyroModel, LidarModel, MagModel};
use crate::trajectory::Trajectory;
use crate::world::{Aabb, World};
use std::path::Path;

/// Longest scenario, s (a day).
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Most samples per track.
pub const MAX_SAMPLES_PER_TRACK: f64 = 1e8;
/// Largest |coordinate| of a position, m.
const MAX_COORD_M: f64 = 1000.0;

/// A scenario. See the module documentation.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (letters, digits, `-`, `_`, `.`), used in file names.
    pub name: String,
    /// What it is and where it comes from.
    #[serde(default)]
    pub description: String,
    /// Length, s. Omitted: the mission's natural length (filled in on
    /// parsing). Shorter than the mission cuts it; longer holds the last
    /// pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// Sample rate of each track.
    #[serde(default)]
    pub rates: Rates,
    /// The trajectory.
    pub mission: Mission,
    /// The floor and objects (a GVI mission adds its plate).
    #[serde(default)]
    pub world: World,
    /// The sensor error models.
    #[serde(default)]
    pub sensors: Sensors,
    /// The accuracy envelope `hil run` checks (docs/accuracy.md); omitted:
    /// no bounds.
    #[serde(default, skip_serializing_if = "Expect::is_empty")]
    pub expect: Expect,
    /// Sensor faults `hil run` puts on the bus (docs/faults.md); omitted: none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<poda_devices::FaultEntry>,
}

/// Sample rate of each track. Defaults: those of the built-in hover
/// source (the devices' configured rates in the firmware).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Rates {
    /// ADXL345, Hz (0.1–3200; default 100, its BW_RATE 0x0A).
    pub accel_hz: f64,
    /// ITG-3205, Hz (3.90625–8000; default 100).
    pub gyro_hz: f64,
    /// HMC5883L, Hz (0.75–160; default 75, CRA DO = 110).
    pub mag_hz: f64,
    /// BMP280 conversion period, ms (5.5–4065.5; default 38: normal mode,
    /// ×2 T, ×16 P, t_sb 0.5 ms, as the firmware configures it).
    pub baro_period_ms: f64,
    /// LIDAR-Lite v3, Hz (up to 1000; default 500; the paper's
    /// characterisation used 4).
    pub lidar_hz: f64,
    /// The truth track, Hz (up to 1000; default 100).
    pub truth_hz: f64,
}

impl Default for Rates {
    fn default() -> Self {
        Self { accel_hz: 100.0, gyro_hz: 100.0, mag_hz: 75.0, baro_period_ms: 38.0, lidar_hz: 500.0, truth_hz: 100.0 }
    }
}

/// The five sensor models.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Sensors {
    pub accel: AccelModel,
    pub gyro: GyroModel,
    pub mag: MagModel,
    pub baro: BaroModel,
    pub lidar: LidarModel,
}

/// The mission: one table `[mission.<kind>]`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Mission {
    /// Still, on a bench, for the static IMU test (Fig. 6).
    Static(StaticPose),
    /// The LIDAR static characterisation (Section 2.2, Figs. 4–5).
    StaticLidar(StaticLidar),
    /// The six-position accelerometer calibration (Section 2.3).
    SixPosition(SixPosition),
    /// A flight through given waypoints.
    Waypoints(Waypoints),
    /// A landing with hovering stations (Section 3, Fig. 10), or a plain
    /// landing with none (Fig. 15).
    Landing(Landing),
    /// Take-off and climb (Fig. 13).
    TakeOff(TakeOff),
    /// A flight with random manoeuvres (Fig. 14).
    RandomFlight(RandomFlight),
    /// A general visual inspection flight around the aluminium plate (Fig. 16).
    Gvi(Gvi),
}

impl Mission {
    /// The key of the mission's table, e.g. "landing".
    pub fn kind(&self) -> &'static str {
        match self {
            Mission::Static(_) => "static",
            Mission::StaticLidar(_) => "static_lidar",
            Mission::SixPosition(_) => "six_position",
            Mission::Waypoints(_) => "waypoints",
            Mission::Landing(_) => "landing",
            Mission::TakeOff(_) => "take_off",
            Mission::RandomFlight(_) => "random_flight",
            Mission::Gvi(_) => "gvi",
        }
    }

    /// Whether the motors run (a flight: the accelerometer vibrates), as
    /// opposed to a bench test.
    pub fn motors_on(&self) -> bool {
        !matches!(self, Mission::Static(_) | Mission::StaticLidar(_) | Mission::SixPosition(_))
    }
}

/// `[mission.static]`: the platform still at one pose.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StaticPose {
    /// Position, m (default on a stand 0.5 m above the floor).
    pub pos_m: [f64; 3],
    /// Roll, pitch, yaw, deg (default level).
    pub att_deg: [f64; 3],
    /// How long, s (default 60).
    pub hold_s: f64,
}

impl Default for StaticPose {
    fn default() -> Self {
        Self { pos_m: [0.0, 0.0, 0.5], att_deg: [0.0; 3], hold_s: 60.0 }
    }
}

/// `[mission.static_lidar]`: the LIDAR held level and still at heights
/// `from_m`, `from_m + step_m`, … `to_m` above the floor (the paper:
/// 30–180 cm in 5 cm steps, 31 stations, 120 s each at 4 Hz = 480 samples),
/// moved between stations in `move_s`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StaticLidar {
    /// Horizontal position, m.
    pub xy_m: [f64; 2],
    /// First station height, m (default 0.30).
    pub from_m: f64,
    /// Last station height, m (default 1.80).
    pub to_m: f64,
    /// Step, m (default 0.05).
    pub step_m: f64,
    /// Time at each station, s (default 120, the paper's).
    pub dwell_s: f64,
    /// Time to move between stations, s (default 5).
    pub move_s: f64,
}

impl Default for StaticLidar {
    fn default() -> Self {
        Self { xy_m: [0.0, 0.0], from_m: 0.30, to_m: 1.80, step_m: 0.05, dwell_s: 120.0, move_s: 5.0 }
    }
}

impl StaticLidar {
    /// Number of stations.
    pub fn count(&self) -> usize {
        ((self.to_m - self.from_m) / self.step_m).round().max(0.0) as usize + 1
    }

    /// The station heights, m.
    pub fn heights_m(&self) -> Vec<f64> {
        (0..self.count()).map(|i| self.from_m + i as f64 * self.step_m).collect()
    }
}

/// `[mission.six_position]`: the six stationary positions of the
/// calibration (Section 2.3), each sensing axis in turn pointing up then
/// down: +z, −z, +x, −x, +y, −y (the axis that reads +1 g), rotated
/// between them in `move_s`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SixPosition {
    /// Where the sensor sits, m.
    pub pos_m: [f64; 3],
    /// Heading, deg.
    pub yaw_deg: f64,
    /// Time in each position, s (default 10).
    pub hold_s: f64,
    /// Time to turn to the next position, s (default 4).
    pub move_s: f64,
}

impl Default for SixPosition {
    fn default() -> Self {
        Self { pos_m: [0.0, 0.0, 0.8], yaw_deg: 0.0, hold_s: 10.0, move_s: 4.0 }
    }
}

/// `[mission.waypoints]`: a flight from `start_m` through `points`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Waypoints {
    /// Start, m.
    pub start_m: [f64; 3],
    /// Start heading, deg.
    pub start_yaw_deg: f64,
    /// Time at the start before the first move, s (default 5).
    pub start_hold_s: f64,
    /// `[[mission.waypoints.points]]`, in order.
    pub points: Vec<Waypoint>,
}

impl Default for Waypoints {
    fn default() -> Self {
        Self { start_m: [0.0, 0.0, 0.0], start_yaw_deg: 0.0, start_hold_s: 5.0, points: Vec::new() }
    }
}

/// One waypoint.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Position, m.
    pub pos_m: [f64; 3],
    /// Heading there, deg (default 0).
    #[serde(default)]
    pub yaw_deg: f64,
    /// Time to get there from the previous point, s.
    pub move_s: f64,
    /// Time to hover there, s (default 0).
    #[serde(default)]
    pub hold_s: f64,
}

/// `[mission.landing]`: hover at `start_m`, then at each station height
/// (moving towards the landing point in proportion to the height lost),
/// `hover_s` at each, `descent_s` between, then touch down at `landing_m`
/// and stay `ground_s`. Defaults: the paper's 2-min landing (Section 3):
/// from [0, 0, 150] cm, stations 120, 90, 60, 30 cm, 20 s each, 2 s
/// descents, landing point [100, 50, 0] cm.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Landing {
    pub start_m: [f64; 3],
    /// Station heights, m, in order.
    pub stations_m: Vec<f64>,
    pub hover_s: f64,
    pub descent_s: f64,
    pub landing_m: [f64; 3],
    pub ground_s: f64,
}

impl Default for Landing {
    fn default() -> Self {
        Self {
            start_m: [0.0, 0.0, 1.5],
            stations_m: vec![1.2, 0.9, 0.6, 0.3],
            hover_s: 20.0,
            descent_s: 2.0,
            landing_m: [1.0, 0.5, 0.0],
            ground_s: 10.0,
        }
    }
}

/// `[mission.take_off]`: on the floor for `ground_s` (motors running),
/// climb `height_m` in `climb_s`, hover `hover_s` (Fig. 13: to 150 cm).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TakeOff {
    pub start_m: [f64; 3],
    pub ground_s: f64,
    pub climb_s: f64,
    pub height_m: f64,
    pub hover_s: f64,
}

impl Default for TakeOff {
    fn default() -> Self {
        Self { start_m: [0.0; 3], ground_s: 10.0, climb_s: 6.0, height_m: 1.5, hover_s: 14.0 }
    }
}

/// `[mission.random_flight]`: hover at `start_m`, then random manoeuvres
/// for `flight_s`: fly to a random point inside the bounds at a random peak
/// speed (40–100 % of `max_speed_mps`, each move at least `min_move_s`),
/// turning by a random yaw change up to ±`max_yaw_change_deg`, hover a
/// random time in `hold_s`, and so on; then hover `end_hold_s`. The path is
/// fixed by `seed` (the generator's seed only changes the sensor noise).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RandomFlight {
    pub seed: u64,
    pub start_m: [f64; 3],
    pub start_yaw_deg: f64,
    pub start_hold_s: f64,
    pub flight_s: f64,
    pub end_hold_s: f64,
    pub bounds_min_m: [f64; 3],
    pub bounds_max_m: [f64; 3],
    pub max_speed_mps: f64,
    pub min_move_s: f64,
    /// Shortest and longest hover at each point, s.
    pub hold_s: [f64; 2],
    pub max_yaw_change_deg: f64,
}

impl Default for RandomFlight {
    fn default() -> Self {
        Self {
            seed: 1,
            start_m: [0.0, 0.0, 1.0],
            start_yaw_deg: 0.0,
            start_hold_s: 8.0,
            flight_s: 170.0,
            end_hold_s: 2.0,
            bounds_min_m: [-1.5, -1.5, 0.5],
            bounds_max_m: [1.5, 1.5, 2.0],
            max_speed_mps: 1.0,
            min_move_s: 1.5,
            hold_s: [0.0, 3.0],
            max_yaw_change_deg: 90.0,
        }
    }
}

/// `[mission.gvi]`: a general visual inspection flight (Section 3,
/// Fig. 16): on the floor at `start_m` for `ground_s`, climb to
/// `altitude_m` in `climb_s`, fly the `pattern` over and around the plate
/// at peak speed `speed_mps` holding `turn_hold_s` at each turn, return
/// above the start, descend and stay `ground_s`. The plate is added to the
/// world as a box.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Gvi {
    pub plate: Plate,
    pub start_m: [f64; 3],
    pub ground_s: f64,
    pub climb_s: f64,
    pub altitude_m: f64,
    pub speed_mps: f64,
    pub min_move_s: f64,
    pub turn_hold_s: f64,
    pub pattern: GviPattern,
}

impl Default for Gvi {
    fn default() -> Self {
        Self {
            plate: Plate::default(),
            start_m: [0.0; 3],
            ground_s: 8.0,
            climb_s: 4.0,
            altitude_m: 1.0,
            speed_mps: 0.5,
            min_move_s: 1.0,
            turn_hold_s: 2.0,
            pattern: GviPattern::default(),
        }
    }
}

/// The aluminium plate of the GVI flights: 1300 mm × 1500 mm × 3 mm, its
/// top 400 mm above the floor (Section 3).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Plate {
    /// Centre (x, y), m.
    pub center_m: [f64; 2],
    /// Size along x and y, m.
    pub size_m: [f64; 2],
    pub thickness_m: f64,
    /// Height of its top surface, m.
    pub top_m: f64,
}

impl Default for Plate {
    fn default() -> Self {
        Self { center_m: [1.5, 0.0], size_m: [1.3, 1.5], thickness_m: 0.003, top_m: 0.4 }
    }
}

impl Plate {
    /// The plate as a box.
    pub fn to_box(&self) -> Aabb {
        let [cx, cy] = self.center_m;
        let [hx, hy] = [self.size_m[0] / 2.0, self.size_m[1] / 2.0];
        Aabb {
            name: "gvi plate".into(),
            min_m: [cx - hx, cy - hy, self.top_m - self.thickness_m],
            max_m: [cx + hx, cy + hy, self.top_m],
        }
    }
}

/// The path flown over the plate: `[mission.gvi.pattern.lanes]` or
/// `[mission.gvi.pattern.loop]`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum GviPattern {
    /// Straight legs across the plate, back and forth.
    Lanes(Lanes),
    /// A rectangle around the plate's centre, `laps` times.
    Loop(LoopPattern),
}

impl Default for GviPattern {
    fn default() -> Self {
        GviPattern::Lanes(Lanes::default())
    }
}

/// Straight legs along `axis`, `count` of them `spacing_m` apart centred on
/// the plate, each extending `overshoot_m` past the plate's edges (so the
/// LIDAR range steps from the floor to the plate and back).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Lanes {
    pub axis: Axis,
    pub count: u32,
    pub spacing_m: f64,
    pub overshoot_m: f64,
}

impl Default for Lanes {
    fn default() -> Self {
        Self { axis: Axis::X, count: 3, spacing_m: 0.5, overshoot_m: 0.5 }
    }
}

/// A rectangle of half-sizes `half_size_m` (x, y) around the plate's centre.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LoopPattern {
    pub half_size_m: [f64; 2],
    pub laps: u32,
}

impl Default for LoopPattern {
    fn default() -> Self {
        Self { half_size_m: [0.9, 0.4], laps: 2 }
    }
}

/// A horizontal axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
}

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
        ("static-imu", include_str!("../../../vectors/scenarios/static-imu.toml")),
        ("lidar-static", include_str!("../../../vectors/scenarios/lidar-static.toml")),
        ("six-position", include_str!("../../../vectors/scenarios/six-position.toml")),
        ("landing-2min", include_str!("../../../vectors/scenarios/landing-2min.toml")),
        ("takeoff-climb", include_str!("../../../vectors/scenarios/takeoff-climb.toml")),
        ("random-flight-3min", include_str!("../../../vectors/scenarios/random-flight-3min.toml")),
        ("landing-150cm", include_str!("../../../vectors/scenarios/landing-150cm.toml")),
        ("gvi-1", include_str!("../../../vectors/scenarios/gvi-1.toml")),
        ("gvi-2", include_str!("../../../vectors/scenarios/gvi-2.toml")),
        ("gvi-3", include_str!("../../../vectors/scenarios/gvi-3.toml")),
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

/// Checks for [`Scenario::validate`]: each failure names its field.
struct Checker {
    origin: String,
}

type Check = Result<(), ScenarioError>;

impl Checker {
    fn fail(&self, field: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid { origin: self.origin.clone(), field: field.to_string(), message: message.into() }
    }

    fn finite(&self, field: &str, v: f64) -> Check {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v} is not a finite number")))
        }
    }

    fn range(&self, field: &str, v: f64, lo: f64, hi: f64) -> Check {
        self.finite(field, v)?;
        if v >= lo && v <= hi {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v} is outside {lo}…{hi}")))
        }
    }

    fn positive(&self, field: &str, v: f64, hi: f64) -> Check {
        self.finite(field, v)?;
        if v > 0.0 && v <= hi {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v} must be > 0 and at most {hi}")))
        }
    }

    fn non_negative(&self, field: &str, v: f64, hi: f64) -> Check {
        self.range(field, v, 0.0, hi)
    }

    /// An angle in degrees: within ±360 (1e30° would saturate every sensor).
    fn angle(&self, field: &str, deg: f64) -> Check {
        self.range(field, deg, -360.0, 360.0)
    }

    fn all_finite(&self, field: &str, v: &[f64]) -> Check {
        for (i, x) in v.iter().enumerate() {
            self.finite(&format!("{field}[{i}]"), *x)?;
        }
        Ok(())
    }

    fn position(&self, field: &str, p: &[f64]) -> Check {
        for (i, x) in p.iter().enumerate() {
            self.range(&format!("{field}[{i}]"), *x, -MAX_COORD_M, MAX_COORD_M)?;
        }
        Ok(())
    }

    fn matrix(&self, field: &str, m: &[[f64; 3]; 3]) -> Check {
        for (i, row) in m.iter().enumerate() {
            self.all_finite(&format!("{field}[{i}]"), row)?;
        }
        Ok(())
    }

    fn table(&self, field: &str, t: &[[f64; 2]], min_value: Option<f64>) -> Check {
        if t.is_empty() {
            return Err(self.fail(field, "needs at least one [range_cm, value] pair"));
        }
        for (i, [x, y]) in t.iter().enumerate() {
            self.range(&format!("{field}[{i}][0]"), *x, 0.0, 1e6)?;
            self.finite(&format!("{field}[{i}][1]"), *y)?;
            if let Some(lo) = min_value {
                if *y < lo {
                    return Err(self.fail(&format!("{field}[{i}][1]"), format!("{y} must be ≥ {lo}")));
                }
            }
            if i > 0 && *x <= t[i - 1][0] {
                return Err(self.fail(&format!("{field}[{i}][0]"), "the ranges must increase strictly"));
            }
        }
        Ok(())
    }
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

    /// Checks every value: durations positive and bounded, rates within the
    /// devices' limits, model parameters meaningful, the path clear of the
    /// floor and objects. Errors name the field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.validate_as(&format!("scenario {:?}", self.name))
    }

    fn validate_as(&self, origin: &str) -> Result<(), ScenarioError> {
        let c = Checker { origin: origin.to_string() };
        let name_ok = !self.name.is_empty()
            && self.name.len() <= 100
            && self.name.chars().all(|ch| ch.is_ascii_alphanumeric() || matches!(ch, '-' | '_' | '.'));
        if !name_ok {
            return Err(c.fail("name", format!("{:?}: use 1–100 letters, digits, '-', '_' or '.'", self.name)));
        }
        self.validate_mission(&c)?;
        // Only now is the trajectory safe to build.
        let length = self.length_s();
        if let Some(d) = self.duration_s {
            c.positive("duration_s", d, MAX_DURATION_S)?;
        } else if !(length > 0.0 && length <= MAX_DURATION_S) {
            return Err(
                c.fail("duration_s", format!("the mission lasts {length} s: it must be in (0, {MAX_DURATION_S}]"))
            );
        }
        self.validate_rates(&c, length)?;
        self.validate_world(&c)?;
        self.validate_sensors(&c)?;
        crate::faults::validate(&self.faults, length).map_err(|e| c.fail(&e.field, e.message))?;
        if let Some((field, message)) = self.expect.invalid() {
            return Err(c.fail(&field, message));
        }
        self.validate_path(&c)
    }

    fn validate_rates(&self, c: &Checker, length: f64) -> Check {
        let r = &self.rates;
        let rates = [
            ("rates.accel_hz", r.accel_hz, 0.1, 3200.0),
            ("rates.gyro_hz", r.gyro_hz, 3.906_25, 8000.0),
            ("rates.mag_hz", r.mag_hz, 0.75, 160.0),
            ("rates.lidar_hz", r.lidar_hz, 0.01, 1000.0),
            ("rates.truth_hz", r.truth_hz, 0.01, 1000.0),
        ];
        for (field, hz, lo, hi) in rates {
            c.range(field, hz, lo, hi)?;
            if length * hz > MAX_SAMPLES_PER_TRACK {
                return Err(
                    c.fail(field, format!("{hz} Hz for {length} s is more than {MAX_SAMPLES_PER_TRACK} samples"))
                );
            }
        }
        c.range("rates.baro_period_ms", r.baro_period_ms, 5.5, 4065.5)?;
        if length * 1000.0 / r.baro_period_ms > MAX_SAMPLES_PER_TRACK {
            return Err(c.fail("rates.baro_period_ms", "too many samples"));
        }
        Ok(())
    }

    fn validate_world(&self, c: &Checker) -> Check {
        c.range("world.floor_z_m", self.world.floor_z_m, -MAX_COORD_M, MAX_COORD_M)?;
        for (i, b) in self.world.boxes.iter().enumerate() {
            let f = format!("world.boxes[{i}]");
            c.position(&format!("{f}.min_m"), &b.min_m)?;
            c.position(&format!("{f}.max_m"), &b.max_m)?;
            if (0..3).any(|k| b.min_m[k] > b.max_m[k]) {
                return Err(c.fail(&f, "min_m must be ≤ max_m on every axis"));
            }
        }
        Ok(())
    }

    fn validate_mission(&self, c: &Checker) -> Check {
        const D: f64 = MAX_DURATION_S;
        match &self.mission {
            Mission::Static(m) => {
                c.position("mission.static.pos_m", &m.pos_m)?;
                for (i, a) in m.att_deg.iter().enumerate() {
                    c.angle(&format!("mission.static.att_deg[{i}]"), *a)?;
                }
                c.positive("mission.static.hold_s", m.hold_s, D)
            }
            Mission::StaticLidar(m) => {
                let f = "mission.static_lidar";
                c.position(&format!("{f}.xy_m"), &m.xy_m)?;
                c.range(&format!("{f}.from_m"), m.from_m, 0.0, 40.0)?;
                c.range(&format!("{f}.to_m"), m.to_m, m.from_m, 40.0)?;
                c.positive(&format!("{f}.step_m"), m.step_m, 40.0)?;
                if m.count() > 1000 {
                    return Err(c.fail(&format!("{f}.step_m"), format!("{} stations: at most 1000", m.count())));
                }
                c.positive(&format!("{f}.dwell_s"), m.dwell_s, D)?;
                c.positive(&format!("{f}.move_s"), m.move_s, D)
            }
            Mission::SixPosition(m) => {
                c.position("mission.six_position.pos_m", &m.pos_m)?;
                c.angle("mission.six_position.yaw_deg", m.yaw_deg)?;
                c.positive("mission.six_position.hold_s", m.hold_s, D)?;
                c.positive("mission.six_position.move_s", m.move_s, D)
            }
            Mission::Waypoints(m) => {
                let f = "mission.waypoints";
                c.position(&format!("{f}.start_m"), &m.start_m)?;
                c.angle(&format!("{f}.start_yaw_deg"), m.start_yaw_deg)?;
                c.non_negative(&format!("{f}.start_hold_s"), m.start_hold_s, D)?;
                if m.points.len() > 100_000 {
                    return Err(c.fail(&format!("{f}.points"), "at most 100000 points"));
                }
                for (i, w) in m.points.iter().enumerate() {
                    let p = format!("{f}.points[{i}]");
                    c.position(&format!("{p}.pos_m"), &w.pos_m)?;
                    c.angle(&format!("{p}.yaw_deg"), w.yaw_deg)?;
                    c.positive(&format!("{p}.move_s"), w.move_s, D)?;
                    c.non_negative(&format!("{p}.hold_s"), w.hold_s, D)?;
                }
                if m.start_hold_s + m.points.iter().map(|w| w.move_s + w.hold_s).sum::<f64>() <= 0.0 {
                    return Err(c.fail(f, "the mission has no length: give start_hold_s or points"));
                }
                Ok(())
            }
            Mission::Landing(m) => {
                let f = "mission.landing";
                c.position(&format!("{f}.start_m"), &m.start_m)?;
                c.position(&format!("{f}.landing_m"), &m.landing_m)?;
                if m.stations_m.len() > 10_000 {
                    return Err(c.fail(&format!("{f}.stations_m"), "at most 10000 stations"));
                }
                for (i, h) in m.stations_m.iter().enumerate() {
                    c.range(&format!("{f}.stations_m[{i}]"), *h, m.landing_m[2], MAX_COORD_M)?;
                }
                c.non_negative(&format!("{f}.hover_s"), m.hover_s, D)?;
                c.positive(&format!("{f}.descent_s"), m.descent_s, D)?;
                c.non_negative(&format!("{f}.ground_s"), m.ground_s, D)
            }
            Mission::TakeOff(m) => {
                let f = "mission.take_off";
                c.position(&format!("{f}.start_m"), &m.start_m)?;
                c.non_negative(&format!("{f}.ground_s"), m.ground_s, D)?;
                c.positive(&format!("{f}.climb_s"), m.climb_s, D)?;
                c.positive(&format!("{f}.height_m"), m.height_m, MAX_COORD_M)?;
                c.non_negative(&format!("{f}.hover_s"), m.hover_s, D)
            }
            Mission::RandomFlight(m) => {
                let f = "mission.random_flight";
                c.position(&format!("{f}.start_m"), &m.start_m)?;
                c.angle(&format!("{f}.start_yaw_deg"), m.start_yaw_deg)?;
                c.non_negative(&format!("{f}.start_hold_s"), m.start_hold_s, D)?;
                c.positive(&format!("{f}.flight_s"), m.flight_s, D)?;
                c.non_negative(&format!("{f}.end_hold_s"), m.end_hold_s, D)?;
                c.position(&format!("{f}.bounds_min_m"), &m.bounds_min_m)?;
                c.position(&format!("{f}.bounds_max_m"), &m.bounds_max_m)?;
                for k in 0..3 {
                    if m.bounds_min_m[k] > m.bounds_max_m[k] {
                        return Err(c.fail(&format!("{f}.bounds_max_m[{k}]"), "must be ≥ bounds_min_m"));
                    }
                }
                c.positive(&format!("{f}.max_speed_mps"), m.max_speed_mps, 20.0)?;
                c.positive(&format!("{f}.min_move_s"), m.min_move_s, D)?;
                c.non_negative(&format!("{f}.hold_s[0]"), m.hold_s[0], D)?;
                c.range(&format!("{f}.hold_s[1]"), m.hold_s[1], m.hold_s[0], D)?;
                c.non_negative(&format!("{f}.max_yaw_change_deg"), m.max_yaw_change_deg, 360.0)
            }
            Mission::Gvi(m) => {
                let f = "mission.gvi";
                c.position(&format!("{f}.plate.center_m"), &m.plate.center_m)?;
                c.positive(&format!("{f}.plate.size_m[0]"), m.plate.size_m[0], MAX_COORD_M)?;
                c.positive(&format!("{f}.plate.size_m[1]"), m.plate.size_m[1], MAX_COORD_M)?;
                c.positive(&format!("{f}.plate.thickness_m"), m.plate.thickness_m, 10.0)?;
                c.range(&format!("{f}.plate.top_m"), m.plate.top_m, -MAX_COORD_M, MAX_COORD_M)?;
                c.position(&format!("{f}.start_m"), &m.start_m)?;
                c.non_negative(&format!("{f}.ground_s"), m.ground_s, D)?;
                c.positive(&format!("{f}.climb_s"), m.climb_s, D)?;
                c.range(&format!("{f}.altitude_m"), m.altitude_m, -MAX_COORD_M, MAX_COORD_M)?;
                if m.altitude_m < m.plate.top_m + 0.05 {
                    let msg = format!(
                        "{} m: must be at least 5 cm above the plate's top ({} m)",
                        m.altitude_m, m.plate.top_m
                    );
                    return Err(c.fail(&format!("{f}.altitude_m"), msg));
                }
                if m.altitude_m <= m.start_m[2] {
                    return Err(c.fail(&format!("{f}.altitude_m"), "must be above the start"));
                }
                c.positive(&format!("{f}.speed_mps"), m.speed_mps, 20.0)?;
                c.positive(&format!("{f}.min_move_s"), m.min_move_s, D)?;
                c.non_negative(&format!("{f}.turn_hold_s"), m.turn_hold_s, D)?;
                match &m.pattern {
                    GviPattern::Lanes(l) => {
                        let p = format!("{f}.pattern.lanes");
                        if !(1..=1000).contains(&l.count) {
                            return Err(c.fail(&format!("{p}.count"), format!("{}: must be 1…1000", l.count)));
                        }
                        c.non_negative(&format!("{p}.spacing_m"), l.spacing_m, MAX_COORD_M)?;
                        c.range(&format!("{p}.overshoot_m"), l.overshoot_m, -MAX_COORD_M, MAX_COORD_M)
                    }
                    GviPattern::Loop(l) => {
                        let p = format!("{f}.pattern.loop");
                        c.positive(&format!("{p}.half_size_m[0]"), l.half_size_m[0], MAX_COORD_M)?;
                        c.positive(&format!("{p}.half_size_m[1]"), l.half_size_m[1], MAX_COORD_M)?;
                        if !(1..=1000).contains(&l.laps) {
                            return Err(c.fail(&format!("{p}.laps"), format!("{}: must be 1…1000", l.laps)));
                        }
                        Ok(())
                    }
                }
            }
        }
    }

    fn validate_sensors(&self, c: &Checker) -> Check {
        let s = &self.sensors;
        let a = &s.accel;
        c.matrix("sensors.accel.misalignment", &a.misalignment)?;
        if invert3(&a.misalignment).is_none() {
            return Err(c.fail("sensors.accel.misalignment", "the matrix is singular"));
        }
        for i in 0..3 {
            c.range(&format!("sensors.accel.scale_counts_per_g[{i}]"), a.scale_counts_per_g[i], 1.0, 4096.0)?;
            c.range(&format!("sensors.accel.offset_counts[{i}]"), a.offset_counts[i], -4096.0, 4095.0)?;
            c.non_negative(&format!("sensors.accel.noise_counts[{i}]"), a.noise_counts[i], 4096.0)?;
            c.non_negative(&format!("sensors.accel.vibration.rms_ms2[{i}]"), a.vibration.rms_ms2[i], 1000.0)?;
        }
        c.non_negative("sensors.accel.vibration.freq_hz", a.vibration.freq_hz, 1e5)?;
        c.positive("sensors.accel.vibration.bandwidth_hz", a.vibration.bandwidth_hz, 1e5)?;

        let g = &s.gyro;
        for i in 0..3 {
            c.range(&format!("sensors.gyro.bias_dps[{i}]"), g.bias_dps[i], -2000.0, 2000.0)?;
        }
        c.non_negative("sensors.gyro.drift_dps_per_sqrt_s", g.drift_dps_per_sqrt_s, 100.0)?;
        c.non_negative("sensors.gyro.noise_dps", g.noise_dps, 2000.0)?;
        c.range("sensors.gyro.temp_c", g.temp_c, -40.0, 85.0)?;

        let m = &s.mag;
        c.all_finite("sensors.mag.field_ga", &m.field_ga)?;
        c.all_finite("sensors.mag.hard_iron_ga", &m.hard_iron_ga)?;
        c.matrix("sensors.mag.soft_iron", &m.soft_iron)?;
        c.non_negative("sensors.mag.noise_ga", m.noise_ga, 10.0)?;

        let b = &s.baro;
        c.range("sensors.baro.p0_pa", b.p0_pa, 30_000.0, 110_000.0)?;
        c.range("sensors.baro.temp_c", b.temp_c, -40.0, 85.0)?;
        c.non_negative("sensors.baro.noise_pa", b.noise_pa, 10_000.0)?;

        let l = &s.lidar;
        c.table("sensors.lidar.bias_cm", &l.bias_cm, None)?;
        c.table("sensors.lidar.variance_cm2", &l.variance_cm2, Some(0.0))?;
        c.range("sensors.lidar.invalid_probability", l.invalid_probability, 0.0, 1.0)?;
        c.positive("sensors.lidar.max_range_m", l.max_range_m, 40.0)?;
        c.position("sensors.lidar.mount_offset_m", &l.mount_offset_m)
    }

    /// The path must stay above the floor and out of every box: every move
    /// is a straight line between two poses, so check each.
    fn validate_path(&self, c: &Checker) -> Check {
        let world = self.world_with_objects();
        let points = Trajectory::for_mission(&self.mission).corners();
        let field = format!("mission.{}", self.mission.kind());
        for (i, p) in points.iter().enumerate() {
            if p[2] < world.floor_z_m - 1e-9 {
                let msg = format!("the path goes below the floor (z = {} m < {} m) at {p:?}", p[2], world.floor_z_m);
                return Err(c.fail(&field, msg));
            }
            let next = points.get(i + 1).copied().unwrap_or(*p);
            if let Some(b) = world.boxes.iter().find(|b| segment_hits(b, *p, next)) {
                let msg = format!("the path from {p:?} to {next:?} passes through the box {:?}", b.name);
                return Err(c.fail(&field, msg));
            }
        }
        Ok(())
    }
}

/// Whether the straight segment a→b touches the box.
fn segment_hits(b: &Aabb, a: [f64; 3], to: [f64; 3]) -> bool {
    let d = [to[0] - a[0], to[1] - a[1], to[2] - a[2]];
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if len == 0.0 {
        return b.contains(a);
    }
    let dir = d.map(|v| v / len);
    b.ray_distance(a, dir).is_some_and(|t| t <= len)
}
