//! The scenario's types: what a TOML scenario file holds, every field with
//! its default (the paper's figures).

use crate::expect::Expect;
use crate::models::{AccelModel, BaroModel, GyroModel, LidarModel, MagModel};
use crate::world::{Aabb, World};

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
    /// BMP280 sample period of the track, ms (5.5–4065.5; default 38: a
    /// conversion at the firmware's ×2 T, ×16 P oversampling, 37.5 ms, with
    /// normal mode's 0.5 ms standby; the firmware runs one forced conversion
    /// a read, at 20 Hz at most).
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
