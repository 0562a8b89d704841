//! The scenario's checks ([`Scenario::validate`]): every value bounded and
//! meaningful, the path clear of the floor and the objects; each failure
//! names its field.

use super::*;
use crate::models::invert3;
use crate::world::Aabb;

/// Largest |coordinate| of a position, m.
const MAX_COORD_M: f64 = 1000.0;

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
    /// Checks every value: durations positive and bounded, rates within the
    /// devices' limits, model parameters meaningful, the path clear of the
    /// floor and objects. Errors name the field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.validate_as(&format!("scenario {:?}", self.name))
    }

    pub(super) fn validate_as(&self, origin: &str) -> Result<(), ScenarioError> {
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
        match &self.mission {
            Mission::Static(m) => m.validate(c),
            Mission::StaticLidar(m) => m.validate(c),
            Mission::SixPosition(m) => m.validate(c),
            Mission::Waypoints(m) => m.validate(c),
            Mission::Landing(m) => m.validate(c),
            Mission::TakeOff(m) => m.validate(c),
            Mission::RandomFlight(m) => m.validate(c),
            Mission::Gvi(m) => m.validate(c),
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

/// Durations of a mission's parts are at most a scenario's length.
const D: f64 = MAX_DURATION_S;

impl StaticPose {
    fn validate(&self, c: &Checker) -> Check {
        c.position("mission.static.pos_m", &self.pos_m)?;
        for (i, a) in self.att_deg.iter().enumerate() {
            c.angle(&format!("mission.static.att_deg[{i}]"), *a)?;
        }
        c.positive("mission.static.hold_s", self.hold_s, D)
    }
}

impl StaticLidar {
    fn validate(&self, c: &Checker) -> Check {
        let f = "mission.static_lidar";
        c.position(&format!("{f}.xy_m"), &self.xy_m)?;
        c.range(&format!("{f}.from_m"), self.from_m, 0.0, 40.0)?;
        c.range(&format!("{f}.to_m"), self.to_m, self.from_m, 40.0)?;
        c.positive(&format!("{f}.step_m"), self.step_m, 40.0)?;
        if self.count() > 1000 {
            return Err(c.fail(&format!("{f}.step_m"), format!("{} stations: at most 1000", self.count())));
        }
        c.positive(&format!("{f}.dwell_s"), self.dwell_s, D)?;
        c.positive(&format!("{f}.move_s"), self.move_s, D)
    }
}

impl SixPosition {
    fn validate(&self, c: &Checker) -> Check {
        c.position("mission.six_position.pos_m", &self.pos_m)?;
        c.angle("mission.six_position.yaw_deg", self.yaw_deg)?;
        c.positive("mission.six_position.hold_s", self.hold_s, D)?;
        c.positive("mission.six_position.move_s", self.move_s, D)
    }
}

impl Waypoints {
    fn validate(&self, c: &Checker) -> Check {
        let f = "mission.waypoints";
        c.position(&format!("{f}.start_m"), &self.start_m)?;
        c.angle(&format!("{f}.start_yaw_deg"), self.start_yaw_deg)?;
        c.non_negative(&format!("{f}.start_hold_s"), self.start_hold_s, D)?;
        if self.points.len() > 100_000 {
            return Err(c.fail(&format!("{f}.points"), "at most 100000 points"));
        }
        for (i, w) in self.points.iter().enumerate() {
            let p = format!("{f}.points[{i}]");
            c.position(&format!("{p}.pos_m"), &w.pos_m)?;
            c.angle(&format!("{p}.yaw_deg"), w.yaw_deg)?;
            c.positive(&format!("{p}.move_s"), w.move_s, D)?;
            c.non_negative(&format!("{p}.hold_s"), w.hold_s, D)?;
        }
        if self.start_hold_s + self.points.iter().map(|w| w.move_s + w.hold_s).sum::<f64>() <= 0.0 {
            return Err(c.fail(f, "the mission has no length: give start_hold_s or points"));
        }
        Ok(())
    }
}

impl Landing {
    fn validate(&self, c: &Checker) -> Check {
        let f = "mission.landing";
        c.position(&format!("{f}.start_m"), &self.start_m)?;
        c.position(&format!("{f}.landing_m"), &self.landing_m)?;
        if self.stations_m.len() > 10_000 {
            return Err(c.fail(&format!("{f}.stations_m"), "at most 10000 stations"));
        }
        for (i, h) in self.stations_m.iter().enumerate() {
            c.range(&format!("{f}.stations_m[{i}]"), *h, self.landing_m[2], MAX_COORD_M)?;
        }
        c.non_negative(&format!("{f}.hover_s"), self.hover_s, D)?;
        c.positive(&format!("{f}.descent_s"), self.descent_s, D)?;
        c.non_negative(&format!("{f}.ground_s"), self.ground_s, D)
    }
}

impl TakeOff {
    fn validate(&self, c: &Checker) -> Check {
        let f = "mission.take_off";
        c.position(&format!("{f}.start_m"), &self.start_m)?;
        c.non_negative(&format!("{f}.ground_s"), self.ground_s, D)?;
        c.positive(&format!("{f}.climb_s"), self.climb_s, D)?;
        c.positive(&format!("{f}.height_m"), self.height_m, MAX_COORD_M)?;
        c.non_negative(&format!("{f}.hover_s"), self.hover_s, D)
    }
}

impl RandomFlight {
    fn validate(&self, c: &Checker) -> Check {
        let f = "mission.random_flight";
        c.position(&format!("{f}.start_m"), &self.start_m)?;
        c.angle(&format!("{f}.start_yaw_deg"), self.start_yaw_deg)?;
        c.non_negative(&format!("{f}.start_hold_s"), self.start_hold_s, D)?;
        c.positive(&format!("{f}.flight_s"), self.flight_s, D)?;
        c.non_negative(&format!("{f}.end_hold_s"), self.end_hold_s, D)?;
        c.position(&format!("{f}.bounds_min_m"), &self.bounds_min_m)?;
        c.position(&format!("{f}.bounds_max_m"), &self.bounds_max_m)?;
        for k in 0..3 {
            if self.bounds_min_m[k] > self.bounds_max_m[k] {
                return Err(c.fail(&format!("{f}.bounds_max_m[{k}]"), "must be ≥ bounds_min_m"));
            }
        }
        c.positive(&format!("{f}.max_speed_mps"), self.max_speed_mps, 20.0)?;
        c.positive(&format!("{f}.min_move_s"), self.min_move_s, D)?;
        c.non_negative(&format!("{f}.hold_s[0]"), self.hold_s[0], D)?;
        c.range(&format!("{f}.hold_s[1]"), self.hold_s[1], self.hold_s[0], D)?;
        c.non_negative(&format!("{f}.max_yaw_change_deg"), self.max_yaw_change_deg, 360.0)
    }
}

impl Gvi {
    fn validate(&self, c: &Checker) -> Check {
        let f = "mission.gvi";
        self.plate.validate(c, &format!("{f}.plate"))?;
        c.position(&format!("{f}.start_m"), &self.start_m)?;
        c.non_negative(&format!("{f}.ground_s"), self.ground_s, D)?;
        c.positive(&format!("{f}.climb_s"), self.climb_s, D)?;
        self.validate_altitude(c, f)?;
        c.positive(&format!("{f}.speed_mps"), self.speed_mps, 20.0)?;
        c.positive(&format!("{f}.min_move_s"), self.min_move_s, D)?;
        c.non_negative(&format!("{f}.turn_hold_s"), self.turn_hold_s, D)?;
        self.pattern.validate(c, &format!("{f}.pattern"))
    }

    /// The flight altitude: above the start and clear of the plate.
    fn validate_altitude(&self, c: &Checker, f: &str) -> Check {
        c.range(&format!("{f}.altitude_m"), self.altitude_m, -MAX_COORD_M, MAX_COORD_M)?;
        if self.altitude_m < self.plate.top_m + 0.05 {
            let msg =
                format!("{} m: must be at least 5 cm above the plate's top ({} m)", self.altitude_m, self.plate.top_m);
            return Err(c.fail(&format!("{f}.altitude_m"), msg));
        }
        if self.altitude_m <= self.start_m[2] {
            return Err(c.fail(&format!("{f}.altitude_m"), "must be above the start"));
        }
        Ok(())
    }
}

impl Plate {
    fn validate(&self, c: &Checker, f: &str) -> Check {
        c.position(&format!("{f}.center_m"), &self.center_m)?;
        c.positive(&format!("{f}.size_m[0]"), self.size_m[0], MAX_COORD_M)?;
        c.positive(&format!("{f}.size_m[1]"), self.size_m[1], MAX_COORD_M)?;
        c.positive(&format!("{f}.thickness_m"), self.thickness_m, 10.0)?;
        c.range(&format!("{f}.top_m"), self.top_m, -MAX_COORD_M, MAX_COORD_M)
    }
}

impl GviPattern {
    fn validate(&self, c: &Checker, f: &str) -> Check {
        match self {
            GviPattern::Lanes(l) => {
                let p = format!("{f}.lanes");
                if !(1..=1000).contains(&l.count) {
                    return Err(c.fail(&format!("{p}.count"), format!("{}: must be 1…1000", l.count)));
                }
                c.non_negative(&format!("{p}.spacing_m"), l.spacing_m, MAX_COORD_M)?;
                c.range(&format!("{p}.overshoot_m"), l.overshoot_m, -MAX_COORD_M, MAX_COORD_M)
            }
            GviPattern::Loop(l) => {
                let p = format!("{f}.loop");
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
