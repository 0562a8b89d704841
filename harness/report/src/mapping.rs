//! Field mapping (the F in PODA): a 2.5-D height grid of a GVI flight from
//! position and range, the plate's edges and height recovered from it, and
//! their errors against the world file (the scenario's plate).
//!
//! Each LIDAR reading is a point of the surface: where the beam meets it,
//! (x, y) = sensor position + range · beam direction (the attitude tilts
//! the beam), elevation = sensor altitude − range · cos(roll) cos(pitch).
//! The points come from one of two position sources:
//! - [`Source::External`]: the truth's position, altitude and attitude, as
//!   an external positioning system (motion capture, a total station,
//!   RTK) would give them to a few mm: the map then shows what the LIDAR
//!   alone can resolve.
//! - [`Source::OnBoard`]: what the platform has by itself: the firmware's
//!   x-y (double-integrated acceleration, unaided: it drifts) and
//!   attitude, from the take-off point, and the altitude of the limit
//!   smoother (LIDAR and accelerometer, [`crate::limit`]).
//!
//! The points split into two levels (floor and plate) by two-means on the
//! elevation; the plate height is the difference of the levels' medians.
//! An edge is crossed between two consecutive readings of different
//! levels (each level held for [`DEBOUNCE`] readings): the crossing is the
//! midpoint of their points; the motion says which x edge and which y
//! edge it can be (entering while moving +x: x_min, ...); motion mostly
//! along x (|dx| > 2|dy|) crosses the x edge, mostly along y the y edge,
//! and a diagonal one the edge nearer the plate points' extent (their
//! 2–98 % quantiles); each edge is the
//! median of its crossings. An edge no crossing is nearest to is "not
//! crossed" (gvi-1's lanes run along x and never cross the y edges).

use crate::limit::LimitRun;
use crate::series::RunData;
use poda_vectors::scenario::Mission;
use poda_vectors::trajectory::rotation_matrix;
use poda_vectors::world::Aabb;

/// Grid cell size, m.
pub const CELL_M: f64 = 0.05;
/// Readings of the same level needed on each side of an edge crossing.
pub const DEBOUNCE: usize = 3;

/// Where the points' positions come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    External,
    OnBoard,
}

impl Source {
    /// Its name in JSON and in the Foxglove topic `/foxglove/map/<name>`.
    pub fn name(self) -> &'static str {
        match self {
            Source::External => "external",
            Source::OnBoard => "on_board",
        }
    }

    pub fn describe(self) -> &'static str {
        match self {
            Source::External => "external position (truth: motion capture / total station grade)",
            Source::OnBoard => "on-board only (firmware x-y unaided, limit-smoother altitude)",
        }
    }
}

/// One surface point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    pub tick: usize,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// An edge of the plate as recovered, beside the world file's.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Edge {
    /// "x_min", "x_max", "y_min", "y_max".
    pub name: &'static str,
    pub true_m: f64,
    /// None when the flight never crossed it.
    pub found_m: Option<f64>,
    pub error_m: Option<f64>,
    pub crossings: usize,
}

/// A map and what was recovered from it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MapResult {
    pub source: Source,
    pub points: usize,
    pub plate_height_true_m: f64,
    pub plate_height_m: Option<f64>,
    pub plate_height_error_m: Option<f64>,
    pub edges: Vec<Edge>,
    /// Grid cells (x, y of the lower corner, mean elevation).
    #[serde(skip)]
    pub cells: Vec<([f64; 2], f64)>,
}

impl MapResult {
    /// The largest edge error among the edges found.
    pub fn worst_edge_error_m(&self) -> Option<f64> {
        self.edges.iter().filter_map(|e| e.error_m.map(f64::abs)).reduce(f64::max)
    }
}

/// The maps as a Foxglove file (`foxglove.Grid` per position source over
/// the world's scene with the plate): `path`, for the 3D panel.
pub fn write_foxglove(path: &std::path::Path, maps: &[MapResult], plate: &Aabb) -> Result<(), crate::ReportError> {
    use poda_vectors::foxglove_data as fx;
    let floor = plate.min_m[2];
    let grids: Vec<(&str, _)> =
        maps.iter().filter_map(|m| Some((m.source.name(), fx::elevation_grid(0, &m.cells, CELL_M, floor)?))).collect();
    let world = poda_vectors::world::World::default().with_box(plate.clone());
    fx::write_map_file(path, &grids, &world)
        .map_err(|reason| crate::ReportError::Data { run: path.display().to_string(), reason })
}

/// The plate of a GVI scenario, as a box (None for other missions).
pub fn plate_of(run: &RunData) -> Option<Aabb> {
    match &run.scenario.as_ref()?.mission {
        Mission::Gvi(g) => Some(g.plate.to_box()),
        _ => None,
    }
}

/// The surface points of a run from a position source.
pub fn points(run: &RunData, limit: &LimitRun, source: Source) -> Vec<Point> {
    let series = run.series();
    let origin = series.truth.first().copied().flatten();
    let offset = run.scenario.as_ref().map_or([0.0; 3], |s| s.sensors.lidar.mount_offset_m);
    let mut out = Vec::new();
    for (j, m) in limit.measured_h.iter().enumerate() {
        // The reading of tick j + lag, measured at tick j.
        let Some(reading) = run.ticks.get(j + run.lidar_lag()) else { continue };
        if m.is_none() {
            continue;
        }
        let (pos, att, alt) = match source {
            Source::External => {
                let Some(t) = series.truth[j] else { continue };
                (t.pos, t.att, None)
            }
            Source::OnBoard => {
                let Some(o) = origin else { continue };
                let tk = &run.ticks[j].1;
                let p = [o.pos[0] + f64::from(tk.pos[0]), o.pos[1] + f64::from(tk.pos[1]), 0.0];
                let a = [f64::from(tk.att[0]), f64::from(tk.att[1]), o.att[2] + f64::from(tk.att[2])];
                (p, a, Some(limit.smoothed_z[j] + o.pos[2]))
            }
        };
        let Some(model) = run.noise_model().and_then(Result::ok) else { continue };
        let (range, _) = model.lidar_range(reading.1.lidar_cm);
        let r = rotation_matrix(att);
        let beam = [-r[0][2], -r[1][2], -r[2][2]];
        let off = [0, 1, 2].map(|i| r[i][0] * offset[0] + r[i][1] * offset[1] + r[i][2] * offset[2]);
        let sensor_z = alt.unwrap_or(pos[2] + off[2]);
        out.push(Point {
            tick: j,
            x: pos[0] + off[0] + range * beam[0],
            y: pos[1] + off[1] + range * beam[1],
            z: sensor_z + range * beam[2],
        });
    }
    out
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 })
}

/// Two-means split of the elevations: the threshold between the levels.
pub fn two_level_threshold(z: &[f64]) -> Option<f64> {
    let (lo, hi) = z.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if hi.is_nan() || lo.is_nan() || hi <= lo {
        return None;
    }
    let mut t = (lo + hi) / 2.0;
    for _ in 0..50 {
        let (a, b): (Vec<f64>, Vec<f64>) = z.iter().partition(|&&v| v < t);
        if a.is_empty() || b.is_empty() {
            return None;
        }
        let next = (a.iter().sum::<f64>() / a.len() as f64 + b.iter().sum::<f64>() / b.len() as f64) / 2.0;
        if (next - t).abs() < 1e-6 {
            break;
        }
        t = next;
    }
    Some(t)
}

/// The map of a GVI run from one position source.
pub fn map(run: &RunData, limit: &LimitRun, plate: &Aabb, source: Source) -> MapResult {
    let pts = points(run, limit, source);
    let z: Vec<f64> = pts.iter().map(|p| p.z).collect();
    let true_h = plate.max_m[2];
    let threshold = two_level_threshold(&z);
    let on_plate: Vec<bool> = pts.iter().map(|p| threshold.is_some_and(|t| p.z >= t)).collect();
    let floor = median(pts.iter().zip(&on_plate).filter(|(_, &o)| !o).map(|(p, _)| p.z).collect());
    let top = median(pts.iter().zip(&on_plate).filter(|(_, &o)| o).map(|(p, _)| p.z).collect());
    let plate_height = floor.zip(top).map(|(f, t)| t - f);
    let crossings = edge_crossings(&pts, &on_plate, plate_extent(&pts, &on_plate));
    let names = ["x_min", "x_max", "y_min", "y_max"];
    let truth = [plate.min_m[0], plate.max_m[0], plate.min_m[1], plate.max_m[1]];
    let edges = (0..4)
        .map(|i| {
            let found = median(crossings[i].clone());
            Edge {
                name: names[i],
                true_m: truth[i],
                found_m: found,
                error_m: found.map(|f| f - truth[i]),
                crossings: crossings[i].len(),
            }
        })
        .collect();
    MapResult {
        source,
        points: pts.len(),
        plate_height_true_m: true_h,
        plate_height_m: plate_height,
        plate_height_error_m: plate_height.map(|h| h - true_h),
        edges,
        cells: grid_cells(&pts, floor.unwrap_or(0.0)),
    }
}

/// The plate points' extent (2 % and 98 % quantiles of x and y): which
/// edge a crossing is at.
fn plate_extent(pts: &[Point], on_plate: &[bool]) -> Option<[f64; 4]> {
    let quantile = |mut v: Vec<f64>, q: f64| -> Option<f64> {
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some(v[((v.len() - 1) as f64 * q).round() as usize])
    };
    let plate_x: Vec<f64> = pts.iter().zip(on_plate).filter(|(_, &o)| o).map(|(p, _)| p.x).collect();
    let plate_y: Vec<f64> = pts.iter().zip(on_plate).filter(|(_, &o)| o).map(|(p, _)| p.y).collect();
    Some([
        quantile(plate_x.clone(), 0.02)?,
        quantile(plate_x, 0.98)?,
        quantile(plate_y.clone(), 0.02)?,
        quantile(plate_y, 0.98)?,
    ])
}

/// Crossings between consecutive readings of different levels, by edge
/// (x_min, x_max, y_min, y_max): where each was, m.
fn edge_crossings(pts: &[Point], on_plate: &[bool], extent: Option<[f64; 4]>) -> [Vec<f64>; 4] {
    let mut crossings: [Vec<f64>; 4] = Default::default();
    for w in 0..pts.len().saturating_sub(1) {
        let (a, b) = (pts[w], pts[w + 1]);
        if b.tick != a.tick + 1 || on_plate[w] == on_plate[w + 1] {
            continue;
        }
        // A crossing holds its levels for DEBOUNCE consecutive readings either side.
        let before = w + 1 >= DEBOUNCE
            && (w + 1 - DEBOUNCE..=w).all(|i| on_plate[i] == on_plate[w] && pts[i].tick + (w - i) == a.tick);
        let after = (w + 1..w + 1 + DEBOUNCE)
            .all(|i| i < pts.len() && on_plate[i] == on_plate[w + 1] && pts[i].tick == b.tick + (i - w - 1));
        if !(before && after) {
            continue;
        }
        let (mx, my) = ((a.x + b.x) / 2.0, (a.y + b.y) / 2.0);
        // The motion says which x edge and which y edge it can be (entering
        // while moving +x: x_min; leaving while moving +x: x_max; ...); of
        // the two, the one nearer the plate points' extent.
        let Some(bb) = extent else { continue };
        let entering = on_plate[w + 1];
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let ex = if (dx > 0.0) == entering { 0 } else { 1 };
        let ey = if (dy > 0.0) == entering { 2 } else { 3 };
        let along_x = if dx.abs() > 2.0 * dy.abs() {
            true
        } else if dy.abs() > 2.0 * dx.abs() {
            false
        } else {
            (mx - bb[ex]).abs() <= (my - bb[ey]).abs()
        };
        let (edge, v) = if along_x { (ex, mx) } else { (ey, my) };
        crossings[edge].push(v);
    }
    crossings
}

/// The grid: mean elevation above the floor level (`base`) per cell.
fn grid_cells(pts: &[Point], base: f64) -> Vec<([f64; 2], f64)> {
    let mut grid: std::collections::BTreeMap<(i64, i64), (f64, usize)> = Default::default();
    for p in pts {
        let key = ((p.x / CELL_M).floor() as i64, (p.y / CELL_M).floor() as i64);
        let e = grid.entry(key).or_insert((0.0, 0));
        e.0 += p.z - base;
        e.1 += 1;
    }
    grid.into_iter().map(|((i, j), (s, n))| ([i as f64 * CELL_M, j as f64 * CELL_M], s / n as f64)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threshold_and_median() {
        let z = [0.0, 0.01, -0.01, 0.4, 0.41, 0.39, 0.0];
        let t = two_level_threshold(&z).expect("two levels");
        assert!(t > 0.05 && t < 0.35, "{t}");
        assert_eq!(two_level_threshold(&[0.2, 0.2]), None);
        assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(vec![]), None);
    }
}
