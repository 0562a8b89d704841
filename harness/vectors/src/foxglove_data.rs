//! Foxglove's well-known schemas beside a vector's own channels
//! (docs/foxglove.md): what the 3D, Plot and Map panels understand.
//!
//! Frames (right-handed, z up, as [`crate::TruthSample`]):
//! - `world`: x forward (north), y left, z up, the floor at `floor_z_m`;
//! - `base_link`: the true body (truth position and attitude), child of `world`;
//! - `estimate`: the firmware's estimate in a run recording, child of `world`.
//!
//! Channels (protobuf, schemas from the official `foxglove` crate):
//! - `/foxglove/tf` (`foxglove.FrameTransform`): world → base_link, at the truth rate;
//! - `/foxglove/truth/pose` (`foxglove.PoseInFrame`): the same pose, for the Plot panel;
//! - `/foxglove/lidar` (`foxglove.LaserScan`): the LIDAR's one beam, in
//!   base_link, pointing along body −z, its range the device's raw reading
//!   (the latest sample at each truth time);
//! - `/foxglove/scene` (`foxglove.SceneUpdate`): the floor and every box of
//!   the world (the GVI plate), once at time 0;
//! - in a recording, `/foxglove/estimate/pose` and `/foxglove/estimate/tf`
//!   from each tick's pos and att ([`estimate_pose`]);
//! - in a report's field map (`hil report` on a GVI run),
//!   `/foxglove/map/external` and `/foxglove/map/on_board`
//!   (`foxglove.Grid`): the 2.5-D elevation grid ([`elevation_grid`]).
//!
//! Every message is stamped with the vector's own time (ns from its start),
//! as its log time is; encoding is deterministic, so a regenerated vector
//! is byte-identical.

use crate::fmath::sin_cos;
use crate::world::{Aabb, World};
use crate::TruthSample;
use foxglove::messages::{
    packed_element_field::NumericType, Color, CubePrimitive, FrameTransform, Grid, LaserScan, PackedElementField, Pose,
    PoseInFrame, Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector2, Vector3,
};

pub use foxglove::{messages, Encode};

pub const WORLD_FRAME: &str = "world";
pub const BODY_FRAME: &str = "base_link";
pub const ESTIMATE_FRAME: &str = "estimate";

pub const TF_TOPIC: &str = "/foxglove/tf";
pub const TRUTH_POSE_TOPIC: &str = "/foxglove/truth/pose";
pub const LIDAR_TOPIC: &str = "/foxglove/lidar";
pub const SCENE_TOPIC: &str = "/foxglove/scene";
pub const ESTIMATE_POSE_TOPIC: &str = "/foxglove/estimate/pose";
pub const ESTIMATE_TF_TOPIC: &str = "/foxglove/estimate/tf";
/// A field map's topic: `/foxglove/map/<source>` (external, on_board).
pub const MAP_TOPIC_PREFIX: &str = "/foxglove/map/";

/// A Foxglove timestamp of `t_ns` from the start of the vector.
pub fn stamp(t_ns: u64) -> Timestamp {
    Timestamp::new((t_ns / 1_000_000_000) as u32, (t_ns % 1_000_000_000) as u32)
}

/// The quaternion of z-y-x Euler angles (roll, pitch, yaw; body to world),
/// q = q_z(yaw) q_y(pitch) q_x(roll) (the generator's own sin/cos, so the
/// bytes are the same on every machine).
pub fn quaternion(att: [f64; 3]) -> Quaternion {
    let (sr, cr) = sin_cos(att[0] * 0.5);
    let (sp, cp) = sin_cos(att[1] * 0.5);
    let (sy, cy) = sin_cos(att[2] * 0.5);
    Quaternion {
        w: cr * cp * cy + sr * sp * sy,
        x: sr * cp * cy - cr * sp * sy,
        y: cr * sp * cy + sr * cp * sy,
        z: cr * cp * sy - sr * sp * cy,
    }
}

fn v3(p: [f64; 3]) -> Vector3 {
    Vector3 { x: p[0], y: p[1], z: p[2] }
}

fn pose(pos: [f64; 3], att: [f64; 3]) -> Pose {
    Pose { position: Some(v3(pos)), orientation: Some(quaternion(att)) }
}

/// The transform parent → child at `t_ns`.
pub fn transform(t_ns: u64, child: &str, pos: [f64; 3], att: [f64; 3]) -> FrameTransform {
    FrameTransform {
        timestamp: Some(stamp(t_ns)),
        parent_frame_id: WORLD_FRAME.into(),
        child_frame_id: child.into(),
        translation: Some(v3(pos)),
        rotation: Some(quaternion(att)),
    }
}

/// A pose in the world frame at `t_ns`.
pub fn pose_in_world(t_ns: u64, pos: [f64; 3], att: [f64; 3]) -> PoseInFrame {
    PoseInFrame { timestamp: Some(stamp(t_ns)), frame_id: WORLD_FRAME.into(), pose: Some(pose(pos, att)) }
}

/// Where the estimate's origin is in the world frame: the truth's first x,
/// y (the estimator starts at x = y = 0 where the vehicle stands; z is the
/// height it keeps), or 0 without a truth.
pub fn estimate_origin(truth: &[TruthSample]) -> [f64; 3] {
    truth.first().map_or([0.0; 3], |f| [f.pos[0], f.pos[1], 0.0])
}

/// The estimate's pose from a tick's `pos` (m; z the height the estimator
/// keeps) moved by `origin` ([`estimate_origin`]; the sum rounded to f32,
/// as the tick's own values are) and `att` (roll, pitch, yaw, rad).
pub fn estimate_pose(t_ns: u64, pos: [f32; 3], att: [f32; 3], origin: [f64; 3]) -> (PoseInFrame, FrameTransform) {
    let p = [0, 1, 2].map(|i| f64::from((f64::from(pos[i]) + origin[i]) as f32));
    let a = att.map(f64::from);
    (pose_in_world(t_ns, p, a), transform(t_ns, ESTIMATE_FRAME, p, a))
}

/// The LIDAR's one beam (body −z: +x rotated by +90° about y) of `range_m`.
pub fn lidar_scan(t_ns: u64, range_m: f64) -> LaserScan {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    LaserScan {
        timestamp: Some(stamp(t_ns)),
        frame_id: BODY_FRAME.into(),
        pose: Some(Pose { position: Some(v3([0.0; 3])), orientation: Some(Quaternion { x: 0.0, y: h, z: 0.0, w: h }) }),
        start_angle: 0.0,
        end_angle: 0.0,
        ranges: vec![range_m],
        intensities: Vec::new(),
    }
}

fn cube(b: &Aabb, color: Color) -> CubePrimitive {
    let c = [0, 1, 2].map(|i| 0.5 * (b.min_m[i] + b.max_m[i]));
    let s = [0, 1, 2].map(|i| b.max_m[i] - b.min_m[i]);
    CubePrimitive { pose: Some(pose(c, [0.0; 3])), size: Some(v3(s)), color: Some(color) }
}

/// The floor (a 20 m square, 1 cm thick, its top at `floor_z_m`) and every
/// box of the world, as scene entities in the world frame.
pub fn scene(world: &World) -> SceneUpdate {
    let floor = Aabb {
        name: "floor".into(),
        min_m: [-10.0, -10.0, world.floor_z_m - 0.01],
        max_m: [10.0, 10.0, world.floor_z_m],
    };
    let grey = Color { r: 0.55, g: 0.55, b: 0.55, a: 1.0 };
    let metal = Color { r: 0.8, g: 0.82, b: 0.85, a: 1.0 };
    let entity = |id: String, b: &Aabb, color: Color| SceneEntity {
        timestamp: Some(stamp(0)),
        frame_id: WORLD_FRAME.into(),
        id,
        frame_locked: true,
        cubes: vec![cube(b, color)],
        ..Default::default()
    };
    let mut entities = vec![entity("floor".into(), &floor, grey)];
    for (i, b) in world.boxes.iter().enumerate() {
        let id = if b.name.is_empty() { format!("box{i}") } else { b.name.clone() };
        entities.push(entity(id, b, metal));
    }
    SceneUpdate { deletions: Vec::new(), entities }
}

/// The truth channels' messages at one truth sample.
pub fn truth_messages(s: &TruthSample) -> (FrameTransform, PoseInFrame) {
    (transform(s.t_ns, BODY_FRAME, s.pos, s.att), pose_in_world(s.t_ns, s.pos, s.att))
}

/// A 2.5-D elevation map as a `foxglove.Grid` in the world frame: `cells`
/// are (x, y of a cell's lower corner, elevation above the floor, m) on a
/// square lattice of `cell_m`; the grid spans their bounding box, one
/// `elevation` float32 per cell, NaN where no reading fell. The grid's
/// origin is its lower corner at `floor_z_m`. None for no cells.
pub fn elevation_grid(t_ns: u64, cells: &[([f64; 2], f64)], cell_m: f64, floor_z_m: f64) -> Option<Grid> {
    let index = |v: f64| (v / cell_m).round() as i64;
    let (i0, i1) = (cells.iter().map(|c| index(c.0[0])).min()?, cells.iter().map(|c| index(c.0[0])).max()?);
    let (j0, j1) = (cells.iter().map(|c| index(c.0[1])).min()?, cells.iter().map(|c| index(c.0[1])).max()?);
    let (cols, rows) = ((i1 - i0 + 1) as usize, (j1 - j0 + 1) as usize);
    let mut data = vec![f32::NAN; cols * rows];
    for (c, z) in cells {
        let (i, j) = ((index(c[0]) - i0) as usize, (index(c[1]) - j0) as usize);
        data[j * cols + i] = *z as f32;
    }
    Some(Grid {
        timestamp: Some(stamp(t_ns)),
        frame_id: WORLD_FRAME.into(),
        pose: Some(Pose {
            position: Some(v3([i0 as f64 * cell_m, j0 as f64 * cell_m, floor_z_m])),
            orientation: Some(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }),
        }),
        column_count: cols as u32,
        cell_size: Some(Vector2 { x: cell_m, y: cell_m }),
        row_stride: (cols * 4) as u32,
        cell_stride: 4,
        fields: vec![PackedElementField { name: "elevation".into(), offset: 0, r#type: NumericType::Float32 as i32 }],
        data: data.iter().flat_map(|z| z.to_le_bytes()).collect::<Vec<u8>>().into(),
    })
}

/// Writes field maps as a Foxglove file with the official `foxglove`
/// crate's MCAP writer: each `(source, grid)` on `/foxglove/map/<source>`
/// and the world's scene on `/foxglove/scene`, logged at time 0, so the 3D
/// panel shows each map over the true plate. Replaces `path` if it exists.
pub fn write_map_file(path: &std::path::Path, maps: &[(&str, Grid)], world: &World) -> Result<(), String> {
    use foxglove::{ChannelBuilder, Context, McapWriter, PartialMetadata};
    let ctx = Context::new();
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let writer = McapWriter::new().context(&ctx).create(std::io::BufWriter::new(file)).map_err(|e| e.to_string())?;
    let at_zero = PartialMetadata { log_time: Some(0) };
    let scene = ChannelBuilder::new(SCENE_TOPIC).context(&ctx).build::<SceneUpdate>();
    scene.log_with_meta(&self::scene(world), at_zero);
    for (source, grid) in maps {
        let ch = ChannelBuilder::new(format!("{MAP_TOPIC_PREFIX}{source}")).context(&ctx).build::<Grid>();
        ch.log_with_meta(grid, at_zero);
    }
    writer.close().map_err(|e| e.to_string())?;
    Ok(())
}

/// Encodes a message (protobuf).
pub fn encode<T: Encode>(msg: &T) -> Result<Vec<u8>, String> {
    let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(64));
    msg.encode(&mut buf).map_err(|e| e.to_string())?;
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Decode;

    fn rotate(q: &Quaternion, v: [f64; 3]) -> [f64; 3] {
        // v' = q v q*, expanded
        let (w, x, y, z) = (q.w, q.x, q.y, q.z);
        [
            (1.0 - 2.0 * (y * y + z * z)) * v[0] + 2.0 * (x * y - w * z) * v[1] + 2.0 * (x * z + w * y) * v[2],
            2.0 * (x * y + w * z) * v[0] + (1.0 - 2.0 * (x * x + z * z)) * v[1] + 2.0 * (y * z - w * x) * v[2],
            2.0 * (x * z - w * y) * v[0] + 2.0 * (y * z + w * x) * v[1] + (1.0 - 2.0 * (x * x + y * y)) * v[2],
        ]
    }

    #[test]
    fn the_quaternion_is_the_generators_rotation() {
        let att = [0.1, -0.2, 0.7];
        let q = quaternion(att);
        let m = crate::trajectory::rotation_matrix(att);
        for v in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.3, -0.5, 0.8]] {
            let a = rotate(&q, v);
            let b = crate::trajectory::rotate(&m, v);
            for i in 0..3 {
                assert!((a[i] - b[i]).abs() < 1e-12, "{v:?}: {a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn the_beam_points_down_the_body_axis() {
        let s = lidar_scan(5, 1.25);
        let q = s.pose.unwrap().orientation.unwrap();
        let d = rotate(&q, [1.0, 0.0, 0.0]);
        assert!((d[0]).abs() < 1e-12 && (d[1]).abs() < 1e-12 && (d[2] + 1.0).abs() < 1e-12, "{d:?}");
    }

    #[test]
    fn messages_round_trip_and_encode_the_same_bytes() {
        let t = TruthSample { t_ns: 1_500_000_000, pos: [1.0, 2.0, 0.5], att: [0.0, 0.1, 0.2], ..Default::default() };
        let (tf, p) = truth_messages(&t);
        let a = encode(&tf).unwrap();
        assert_eq!(a, encode(&tf).unwrap());
        assert_eq!(FrameTransform::decode(&a[..]).unwrap(), tf);
        assert_eq!(PoseInFrame::decode(&encode(&p).unwrap()[..]).unwrap(), p);
        assert_eq!(tf.timestamp, Some(Timestamp::new(1, 500_000_000)));
        let w = World::default().with_box(Aabb { name: "plate".into(), min_m: [0.0; 3], max_m: [1.0, 1.0, 0.4] });
        let sc = scene(&w);
        assert_eq!(sc.entities.len(), 2);
        assert_eq!(sc.entities[1].id, "plate");
        assert_eq!(sc.entities[1].cubes[0].size, Some(v3([1.0, 1.0, 0.4])));
    }

    #[test]
    fn the_grid_puts_each_cell_at_its_place_and_nan_where_none_fell() {
        let cells = [([0.10, -0.05], 0.0), ([0.20, -0.05], 0.4), ([0.10, 0.05], 0.39)];
        let g = elevation_grid(7, &cells, 0.05, 0.0).unwrap();
        assert_eq!((g.column_count, g.row_stride, g.cell_stride), (3, 12, 4));
        let z: Vec<f32> = g.data.chunks(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect();
        assert_eq!(z.len(), 9, "3 columns x 3 rows");
        let origin = g.pose.unwrap().position.unwrap();
        assert!((origin.x - 0.10).abs() < 1e-12 && (origin.y + 0.05).abs() < 1e-12, "{origin:?}");
        assert_eq!((z[0], z[2], z[6]), (0.0, 0.4, 0.39));
        assert!(z[1].is_nan() && z[8].is_nan());
        assert_eq!(Grid::decode(&encode(&g).unwrap()[..]).unwrap(), g);
        assert!(elevation_grid(0, &[], 0.05, 0.0).is_none());
    }
}
