//! PODA test vectors (DESIGN.md §2, §6; docs/vectors.md).
//!
//! - [`scenario`]: scenarios as TOML data files a user can copy and edit;
//!   the paper's missions ship in `vectors/scenarios/`.
//! - [`trajectory`], [`world`], [`models`]: smooth, physically consistent
//!   trajectories, a world (floor and objects such as the GVI plate) for the
//!   LIDAR, and the sensor error models with the paper's figures as defaults.
//! - [`generate`]: scenario + seed → per-sensor tracks of raw values (as the
//!   emulated devices will serve them) and the truth.
//! - [`mcap_format`]: one MCAP file per vector, JSON messages with JSON
//!   schemas (Foxglove opens it), written and read back with clear errors.
//! - [`topics`]: every channel's topic and schema, for writer, reader and recorders.
//! - [`calibration`]: the six-position and LiDAR bias procedures, and the
//!   calibration every synthetic vector carries (from its sensor models).
//! - [`expect`]: a scenario's accuracy envelope (its `[expect]` table).
//! - [`noise`]: deterministic random numbers from + − × ÷ and sqrt only, so
//!   the same command and seed give the same bytes on every machine.

pub mod calibration;
pub mod expect;
pub mod faults;
pub mod fmath;
pub mod foxglove_data;
pub mod generate;
pub mod mcap_format;
pub mod models;
pub mod noise;
pub mod scenario;
pub mod topics;
pub mod trajectory;
pub mod world;

pub use poda_devices::Tracks;

/// Generator version, recorded in every vector's metadata.
pub const GENERATOR_VERSION: &str = concat!("poda-vectors ", env!("CARGO_PKG_VERSION"));

/// The true state at one instant of a synthetic vector. World frame: x
/// forward (north), y left (west), z up, metres; attitude roll, pitch, yaw
/// in radians (z-y-x Euler angles, body to world).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[schemars(
    title = "poda.Truth",
    description = "True state: world frame x forward, y left, z up (m); roll/pitch/yaw (rad); acceleration in the world frame (m/s^2); range along the LIDAR axis to the first surface (m, null if none within 40 m)"
)]
pub struct TruthSample {
    pub t_ns: u64,
    /// Position, m.
    pub pos: [f64; 3],
    /// Velocity, m/s.
    pub vel: [f64; 3],
    /// Roll, pitch, yaw, rad.
    pub att: [f64; 3],
    /// Acceleration in the world frame (the derivative of vel), m/s².
    pub acc: [f64; 3],
    /// Distance along the LIDAR's axis to the first surface, m (None when
    /// nothing is within its 40 m).
    pub range_m: Option<f64>,
}

/// A generated vector: the scenario (all parameters), seed, tracks, truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Generated {
    pub scenario: scenario::Scenario,
    pub seed: u64,
    pub tracks: Tracks,
    pub truth: Vec<TruthSample>,
    /// The calibration of the board the sensor models describe (metadata
    /// key `calibration`); None only from [`generate::generate_tracks`].
    pub calibration: Option<calibration::Calibration>,
}
