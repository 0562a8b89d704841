//! The world the LIDAR sees: a horizontal floor plus axis-aligned boxes
//! (such as the aluminium plate of the paper's GVI flights, Section 3).
//!
//! World frame as in [`crate::TruthSample`]: x forward (north), y left
//! (west), z up, metres. The LIDAR range is the distance along the sensor's
//! axis (body −z, pointing down when level) from the sensor to the first
//! surface it meets, under the current attitude ([`World::lidar_range`]).

use crate::trajectory::{rotate, rotation_matrix};

/// How far below the floor a point may be and still be on it: a
/// trajectory that comes to rest on the floor may end a rounding error
/// under it (a landing interpolated to z = 0 gives -4.4e-16 m), and is
/// there neither solid ([`World::is_solid`]) nor out of the LiDAR's sight.
pub const SURFACE_TOLERANCE_M: f64 = 1e-9;

/// An axis-aligned box, e.g. the GVI plate or a table.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aabb {
    /// A label for reports ("gvi plate").
    #[serde(default)]
    pub name: String,
    /// The corner with the smallest x, y, z, m.
    pub min_m: [f64; 3],
    /// The corner with the largest x, y, z, m.
    pub max_m: [f64; 3],
}

impl Aabb {
    /// Whether `p` is inside the box (or on its surface).
    pub fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|i| p[i] >= self.min_m[i] && p[i] <= self.max_m[i])
    }

    /// Distance along the unit direction `dir` from `origin` to where the
    /// ray enters the box (slab method); 0 when `origin` is inside; None
    /// when the ray misses.
    pub fn ray_distance(&self, origin: [f64; 3], dir: [f64; 3]) -> Option<f64> {
        let mut t_near = f64::NEG_INFINITY;
        let mut t_far = f64::INFINITY;
        for i in 0..3 {
            if dir[i] == 0.0 {
                if origin[i] < self.min_m[i] || origin[i] > self.max_m[i] {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / dir[i];
            let (mut t0, mut t1) = ((self.min_m[i] - origin[i]) * inv, (self.max_m[i] - origin[i]) * inv);
            if t0 > t1 {
                std::mem::swap(&mut t0, &mut t1);
            }
            t_near = t_near.max(t0);
            t_far = t_far.min(t1);
            if t_near > t_far {
                return None;
            }
        }
        if t_far < 0.0 {
            return None;
        }
        Some(t_near.max(0.0))
    }
}

/// The floor and the objects on it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct World {
    /// Height of the floor, m (default 0).
    pub floor_z_m: f64,
    /// Objects, each an axis-aligned box (default none; a GVI mission adds
    /// its plate, see [`crate::scenario::Gvi`]).
    pub boxes: Vec<Aabb>,
}

impl Default for World {
    fn default() -> Self {
        Self { floor_z_m: 0.0, boxes: Vec::new() }
    }
}

impl World {
    /// The same world with one more box.
    pub fn with_box(mut self, b: Aabb) -> Self {
        self.boxes.push(b);
        self
    }

    /// Distance from `origin` along the unit vector `dir` to the first
    /// surface (the floor from above, or any box), None if the ray meets
    /// nothing. An origin on the floor (within [`SURFACE_TOLERANCE_M`]
    /// below it) is at distance 0 from it.
    pub fn ray_distance(&self, origin: [f64; 3], dir: [f64; 3]) -> Option<f64> {
        let mut best: Option<f64> = None;
        if dir[2] < 0.0 && origin[2] >= self.floor_z_m - SURFACE_TOLERANCE_M {
            best = Some(((origin[2] - self.floor_z_m) / -dir[2]).max(0.0));
        }
        for b in &self.boxes {
            if let Some(t) = b.ray_distance(origin, dir) {
                best = Some(best.map_or(t, |x| x.min(t)));
            }
        }
        best
    }

    /// The LIDAR range: from the sensor at `pos` + R·`mount_offset` (body
    /// frame), along the body −z axis rotated by the attitude `att` (roll,
    /// pitch, yaw, rad), to the first surface; None if that is farther than
    /// `max_range_m` or there is none.
    pub fn lidar_range(&self, pos: [f64; 3], att: [f64; 3], mount_offset: [f64; 3], max_range_m: f64) -> Option<f64> {
        let r = rotation_matrix(att);
        let off = rotate(&r, mount_offset);
        let origin = [pos[0] + off[0], pos[1] + off[1], pos[2] + off[2]];
        let axis = rotate(&r, [0.0, 0.0, -1.0]);
        self.ray_distance(origin, axis).filter(|&d| d <= max_range_m)
    }

    /// The true height of the LIDAR: the vertical distance from the sensor
    /// (at `pos` + R·`mount_offset`) down to the first surface below it (the
    /// floor, or a box's top), whatever the attitude; None if nothing is
    /// below.
    pub fn height_below(&self, pos: [f64; 3], att: [f64; 3], mount_offset: [f64; 3]) -> Option<f64> {
        let off = rotate(&rotation_matrix(att), mount_offset);
        let origin = [pos[0] + off[0], pos[1] + off[1], pos[2] + off[2]];
        self.ray_distance(origin, [0.0, 0.0, -1.0])
    }

    /// Whether `p` is below the floor or inside a box: a trajectory must
    /// never be there.
    pub fn is_solid(&self, p: [f64; 3]) -> bool {
        p[2] < self.floor_z_m - SURFACE_TOLERANCE_M || self.boxes.iter().any(|b| b.contains(p))
    }

    /// The box `p` is in, if any (for error messages).
    pub fn box_at(&self, p: [f64; 3]) -> Option<&Aabb> {
        self.boxes.iter().find(|b| b.contains(p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plate() -> Aabb {
        Aabb { name: "plate".into(), min_m: [0.85, -0.75, 0.397], max_m: [2.15, 0.75, 0.4] }
    }

    #[test]
    fn floor_and_plate() {
        let w = World::default().with_box(plate());
        // Level, above the floor: the height.
        assert_eq!(w.lidar_range([0.0, 0.0, 1.2], [0.0; 3], [0.0; 3], 40.0), Some(1.2));
        // Over the plate: height minus the plate's top.
        let d = w.lidar_range([1.5, 0.0, 1.2], [0.0; 3], [0.0; 3], 40.0).expect("hit");
        assert!((d - 0.8).abs() < 1e-12, "{d}");
        // Tilted by 60° in roll: twice the height.
        let d = w.lidar_range([0.0, 0.0, 1.0], [std::f64::consts::FRAC_PI_3, 0.0, 0.0], [0.0; 3], 40.0);
        assert!((d.expect("hit") - 2.0).abs() < 1e-12);
        // Upside down: nothing below the sensor's axis.
        assert_eq!(w.lidar_range([0.0, 0.0, 1.0], [std::f64::consts::PI, 0.0, 0.0], [0.0; 3], 40.0), None);
        // Beyond the maximum range.
        assert_eq!(w.lidar_range([0.0, 0.0, 41.0], [0.0; 3], [0.0; 3], 40.0), None);
        // A mount offset 5 cm below the reference point.
        let d = w.lidar_range([0.0, 0.0, 1.0], [0.0; 3], [0.0, 0.0, -0.05], 40.0).expect("hit");
        assert!((d - 0.95).abs() < 1e-12);
        // The height is vertical whatever the tilt, and the plate's top counts.
        let tilted = [std::f64::consts::FRAC_PI_3, 0.0, 0.0];
        assert_eq!(w.height_below([0.0, 0.0, 1.0], tilted, [0.0; 3]), Some(1.0));
        let h = w.height_below([1.5, 0.0, 1.2], [0.0; 3], [0.0, 0.0, -0.05]).expect("hit");
        assert!((h - 0.75).abs() < 1e-12, "{h}");
    }

    #[test]
    fn box_ray_cases() {
        let b = plate();
        assert_eq!(b.ray_distance([0.0, 0.0, 1.0], [0.0, 0.0, -1.0]), None, "beside it");
        assert_eq!(b.ray_distance([1.0, 0.0, 0.0], [0.0, 0.0, -1.0]), None, "below it, looking down");
        let d = b.ray_distance([0.0, 0.0, 0.398], [1.0, 0.0, 0.0]).expect("edge-on hit");
        assert!((d - 0.85).abs() < 1e-12);
        assert_eq!(b.ray_distance([1.0, 0.0, 0.398], [1.0, 0.0, 0.0]), Some(0.0), "inside");
        let w = World::default().with_box(b);
        assert!(w.is_solid([1.0, 0.0, 0.398]));
        assert!(w.is_solid([0.0, 0.0, -0.01]));
        assert!(!w.is_solid([0.0, 0.0, 0.0]));
        assert_eq!(w.box_at([1.0, 0.0, 0.398]).map(|b| b.name.as_str()), Some("plate"));
    }

    #[test]
    fn a_sensor_resting_a_rounding_error_below_the_floor_is_on_it() {
        // hil gen of a landing at [-0.6, 0.8, 0] m ended its descent at
        // z = -4.4e-16: the truth had no height and no range there, and
        // every height flag counted a false alarm on the ground.
        let w = World::default();
        let p = [-0.6, 0.8, -4.440892098500626e-16];
        assert!(!w.is_solid(p));
        assert_eq!(w.height_below(p, [0.0; 3], [0.0; 3]), Some(0.0));
        assert_eq!(w.lidar_range(p, [0.0; 3], [0.0; 3], 40.0), Some(0.0));
        // Below the tolerance it is under the floor, which a trajectory
        // never is: nothing below.
        assert_eq!(w.height_below([0.0, 0.0, -1e-6], [0.0; 3], [0.0; 3]), None);
    }
}
