//! Mirrors `firmware/src/estimator/detect.c`: obstacle and landing flags
//! with hysteresis; LANDING_ZONE and TOUCHDOWN only while the height is
//! known (`height_ok`).

use crate::estimator::EstConfig;
use poda_proto::est;

/// `detect_flag`: on, it clears above `clear` (the threshold plus the
/// hysteresis band, [`EstConfig::derive`]); off, it is raised below `threshold`.
pub fn detect_flag(on: bool, value: f32, threshold: f32, clear: f32) -> bool {
    if on {
        return !(value > clear);
    }
    value < threshold
}

/// `detect_step`.
pub fn detect_step(flags: u8, c: &EstConfig, range: f32, range_valid: bool, height: f32, height_ok: bool) -> u8 {
    let mut out = flags & !(est::OBSTACLE | est::LANDING_ZONE | est::TOUCHDOWN);
    if range_valid && detect_flag(flags & est::OBSTACLE != 0, range, c.obstacle_m, c.obstacle_clear_m) {
        out |= est::OBSTACLE;
    }
    if height_ok && detect_flag(flags & est::LANDING_ZONE != 0, height, c.landing_m, c.landing_clear_m) {
        out |= est::LANDING_ZONE;
    }
    if height_ok && detect_flag(flags & est::TOUCHDOWN != 0, height, c.touchdown_m, c.touchdown_clear_m) {
        out |= est::TOUCHDOWN;
    }
    out
}
