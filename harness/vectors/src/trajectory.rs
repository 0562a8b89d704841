//! Smooth, physically consistent trajectories for the paper's missions.
//!
//! A [`Trajectory`] is a sequence of segments, each a hold or a move
//! between two poses along the 7th-order "minimum-snap" rest-to-rest
//! profile s(τ) = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷ (τ = (t − t₀)/T), whose first
//! three derivatives vanish at both ends. So position, velocity,
//! acceleration and jerk are continuous everywhere, and
//! [`Trajectory::state`] gives them analytically (the acceleration *is* the
//! derivative of the velocity, not a finite difference).
//!
//! Attitude (roll φ, pitch θ, yaw ψ: z-y-x Euler angles, body to world;
//! world x forward, y left, z up):
//! * bench missions (static, LIDAR stations, six-position calibration):
//!   the Euler angles themselves follow the profile between poses;
//! * flights ([`Trajectory::coordinated`]): yaw follows the profile, and
//!   roll and pitch are the small-angle tilt that makes the thrust produce
//!   the horizontal acceleration, θ = a_fwd/(g + a_z), φ = −a_left/(g + a_z)
//!   (a_fwd, a_left: the acceleration along and across the heading), so
//!   their rates come from the jerk by the quotient rule, with
//!   ȧ_fwd = j_fwd + ψ̇·a_left and ȧ_left = j_left − ψ̇·a_fwd. The specific
//!   force in the body frame is then along body z up to third order
//!   (≈ a³/(3g²) across it).
//!
//! Either way the body rates (what a gyro measures) are the exact
//! kinematic transform of the Euler-angle rates:
//! p = φ̇ − ψ̇ sin θ, q = θ̇ cos φ + ψ̇ sin φ cos θ, r = −θ̇ sin φ + ψ̇ cos φ cos θ,
//! so Ṙ = R [ω]× holds (tested).
//!
//! [`Trajectory::for_mission`] turns each [`Mission`] of a scenario into
//! segments. Everything uses `+ − × ÷ sqrt` and [`crate::fmath`] only.

use crate::fmath::{sin_cos, RAD_PER_DEG};
use crate::models::G;
use crate::noise::Rng;
use crate::scenario::{Axis, Gvi, GviPattern, Landing, Mission, RandomFlight, SixPosition, StaticLidar, TakeOff};

/// A 3×3 matrix, rows.
pub type Mat3 = [[f64; 3]; 3];

/// Peak of s'(τ) for the profile: the peak speed of a move of length d in
/// time T is `PEAK_SPEED_FACTOR · d / T`.
pub const PEAK_SPEED_FACTOR: f64 = 2.1875;

/// Position and attitude.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Pose {
    /// m, world frame.
    pub pos: [f64; 3],
    /// Roll, pitch, yaw, rad.
    pub att: [f64; 3],
}

impl Pose {
    /// A level pose at `pos` with yaw `yaw_rad`.
    pub fn level(pos: [f64; 3], yaw_rad: f64) -> Self {
        Self { pos, att: [0.0, 0.0, yaw_rad] }
    }
}

/// The full kinematic state at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct State {
    /// Time, s.
    pub t_s: f64,
    /// Position, m.
    pub pos: [f64; 3],
    /// Velocity, m/s.
    pub vel: [f64; 3],
    /// Acceleration, m/s² (world frame; gravity not included).
    pub acc: [f64; 3],
    /// Jerk, m/s³.
    pub jerk: [f64; 3],
    /// Roll, pitch, yaw, rad.
    pub att: [f64; 3],
    /// Time derivative of `att`, rad/s.
    pub att_rate: [f64; 3],
    /// Body angular velocity (p, q, r about body x, y, z), rad/s.
    pub body_rate: [f64; 3],
}

/// A time interval during which the vehicle holds still (a hovering
/// station, a LIDAR station, a calibration position).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hold {
    pub t0_s: f64,
    pub t1_s: f64,
    pub pose: Pose,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    t0: f64,
    t1: f64,
    from: Pose,
    to: Pose,
}

/// s(τ) and its first three derivatives with respect to τ.
pub fn profile(tau: f64) -> [f64; 4] {
    let t = tau.clamp(0.0, 1.0);
    let u = 1.0 - t;
    let t2 = t * t;
    let s = t2 * t2 * (35.0 + t * (-84.0 + t * (70.0 - 20.0 * t)));
    let s1 = 140.0 * t2 * t * u * u * u;
    let s2 = 420.0 * t2 * u * u * (1.0 - 2.0 * t);
    let s3 = 840.0 * t * u * ((1.0 - 2.0 * t) * (1.0 - 2.0 * t) - t * u);
    [s, s1, s2, s3]
}

/// The rotation matrix (body to world) of z-y-x Euler angles.
pub fn rotation_matrix(att: [f64; 3]) -> Mat3 {
    let (sf, cf) = sin_cos(att[0]);
    let (st, ct) = sin_cos(att[1]);
    let (sp, cp) = sin_cos(att[2]);
    [
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ]
}

/// R·v.
pub fn rotate(r: &Mat3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
}

/// Rᵀ·v (world to body).
pub fn rotate_t(r: &Mat3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[0][i] * v[0] + r[1][i] * v[1] + r[2][i] * v[2])
}

/// Body rates from Euler angles and their rates (z-y-x).
pub fn body_rates(att: [f64; 3], att_rate: [f64; 3]) -> [f64; 3] {
    let (sf, cf) = sin_cos(att[0]);
    let (st, ct) = sin_cos(att[1]);
    let [df, dt, dp] = att_rate;
    [df - dp * st, dt * cf + dp * sf * ct, -dt * sf + dp * cf * ct]
}

/// A trajectory: segments from t = 0 to [`Trajectory::end_s`], then the
/// last pose held still for ever.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    segments: Vec<Segment>,
    start: Pose,
    coordinated: bool,
}

/// Builds a [`Trajectory`] segment by segment.
#[derive(Debug, Clone)]
pub struct Plan {
    segments: Vec<Segment>,
    start: Pose,
    pose: Pose,
    t: f64,
    coordinated: bool,
}

impl Plan {
    /// Start at `start` at t = 0. `coordinated`: a flight (roll and pitch
    /// follow the acceleration), else a bench (Euler angles interpolated).
    pub fn new(start: Pose, coordinated: bool) -> Self {
        Self { segments: Vec::new(), start, pose: start, t: 0.0, coordinated }
    }

    /// Stay at the current pose for `dt` s (nothing for dt ≤ 0).
    pub fn hold(&mut self, dt: f64) -> &mut Self {
        if dt > 0.0 {
            self.segments.push(Segment { t0: self.t, t1: self.t + dt, from: self.pose, to: self.pose });
            self.t += dt;
        }
        self
    }

    /// Move to `to` in `dt` s along the rest-to-rest profile. `dt` must be
    /// > 0 (validated scenarios guarantee it); with dt ≤ 0 the pose jumps.
    pub fn move_to(&mut self, to: Pose, dt: f64) -> &mut Self {
        if dt > 0.0 {
            self.segments.push(Segment { t0: self.t, t1: self.t + dt, from: self.pose, to });
            self.t += dt;
        }
        self.pose = to;
        self
    }

    /// The current end time, s.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// The pose at the current end.
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// The finished trajectory.
    pub fn finish(self) -> Trajectory {
        Trajectory { segments: self.segments, start: self.start, coordinated: self.coordinated }
    }
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// Move time for a distance at a peak speed, at least `min_s`, rounded up
/// to a whole 0.1 s (so mission lengths are round numbers).
fn move_time(d: f64, peak_speed: f64, min_s: f64) -> f64 {
    ((PEAK_SPEED_FACTOR * d / peak_speed).max(min_s) * 10.0).ceil() / 10.0
}

impl Trajectory {
    /// The trajectory of a mission. The scenario must be valid
    /// ([`crate::scenario::Scenario::validate`]): this only builds.
    pub fn for_mission(mission: &Mission) -> Trajectory {
        match mission {
            Mission::Static(m) => {
                let mut p = Plan::new(Pose { pos: m.pos_m, att: m.att_deg.map(|a| a * RAD_PER_DEG) }, false);
                p.hold(m.hold_s);
                p.finish()
            }
            Mission::StaticLidar(m) => static_lidar(m),
            Mission::SixPosition(m) => six_position(m),
            Mission::Waypoints(m) => {
                let mut p = Plan::new(Pose::level(m.start_m, m.start_yaw_deg * RAD_PER_DEG), true);
                p.hold(m.start_hold_s);
                for w in &m.points {
                    p.move_to(Pose::level(w.pos_m, w.yaw_deg * RAD_PER_DEG), w.move_s);
                    p.hold(w.hold_s);
                }
                p.finish()
            }
            Mission::Landing(m) => landing(m),
            Mission::TakeOff(m) => take_off(m),
            Mission::RandomFlight(m) => random_flight(m),
            Mission::Gvi(m) => gvi(m),
        }
    }

    /// Whether roll and pitch follow the acceleration (a flight).
    pub fn coordinated(&self) -> bool {
        self.coordinated
    }

    /// End of the last segment, s: the mission's natural length.
    pub fn end_s(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.t1)
    }

    /// The corners of the path: the start position, then the end of each
    /// move (each move is a straight line between consecutive corners).
    pub fn corners(&self) -> Vec<[f64; 3]> {
        let mut pts = vec![self.start.pos];
        pts.extend(self.segments.iter().filter(|s| s.from.pos != s.to.pos).map(|s| s.to.pos));
        pts
    }

    /// The intervals where the vehicle holds still, in time order.
    pub fn holds(&self) -> Vec<Hold> {
        self.segments.iter().filter(|s| s.from == s.to).map(|s| Hold { t0_s: s.t0, t1_s: s.t1, pose: s.from }).collect()
    }

    /// The state at `t_s` (before 0: the start; after the end: the last pose, still).
    pub fn state(&self, t_s: f64) -> State {
        let i = self.segments.partition_point(|s| s.t1 < t_s);
        let (seg, tau) = match self.segments.get(i) {
            Some(s) if t_s >= s.t0 => (*s, (t_s - s.t0) / (s.t1 - s.t0)),
            Some(s) => (Segment { t0: s.t0, t1: s.t1, from: s.from, to: s.from }, 0.0),
            None => {
                let last = self.segments.last().map_or(self.start, |s| s.to);
                (Segment { t0: 0.0, t1: 1.0, from: last, to: last }, 1.0)
            }
        };
        self.eval(seg, tau, t_s)
    }

    fn eval(&self, seg: Segment, tau: f64, t_s: f64) -> State {
        let big_t = seg.t1 - seg.t0;
        let [s, s1, s2, s3] = profile(tau);
        let (k1, k2, k3) = (s1 / big_t, s2 / (big_t * big_t), s3 / (big_t * big_t * big_t));
        let mut st = State { t_s, ..State::default() };
        for i in 0..3 {
            let d = seg.to.pos[i] - seg.from.pos[i];
            st.pos[i] = seg.from.pos[i] + d * s;
            st.vel[i] = d * k1;
            st.acc[i] = d * k2;
            st.jerk[i] = d * k3;
            let da = seg.to.att[i] - seg.from.att[i];
            st.att[i] = seg.from.att[i] + da * s;
            st.att_rate[i] = da * k1;
        }
        if self.coordinated {
            let (psi, dpsi) = (st.att[2], st.att_rate[2]);
            let (sp, cp) = sin_cos(psi);
            let a_fwd = st.acc[0] * cp + st.acc[1] * sp;
            let a_left = -st.acc[0] * sp + st.acc[1] * cp;
            let j_fwd = st.jerk[0] * cp + st.jerk[1] * sp;
            let j_left = -st.jerk[0] * sp + st.jerk[1] * cp;
            // Thrust per unit mass along body z: g + a_z vertically.
            let d = G + st.acc[2];
            let dd = st.jerk[2];
            let da_fwd = j_fwd + dpsi * a_left;
            let da_left = j_left - dpsi * a_fwd;
            st.att[0] = -a_left / d;
            st.att[1] = a_fwd / d;
            st.att_rate[0] = -(da_left * d - a_left * dd) / (d * d);
            st.att_rate[1] = (da_fwd * d - a_fwd * dd) / (d * d);
        }
        st.body_rate = body_rates(st.att, st.att_rate);
        st
    }
}

/// The LIDAR characterisation (Section 2.2): level, still, at each station height.
fn static_lidar(m: &StaticLidar) -> Trajectory {
    let heights = m.heights_m();
    let pos = |h: f64| [m.xy_m[0], m.xy_m[1], h];
    let mut p = Plan::new(Pose::level(pos(heights[0]), 0.0), false);
    for (k, &h) in heights.iter().enumerate() {
        if k > 0 {
            p.move_to(Pose::level(pos(h), 0.0), m.move_s);
        }
        p.hold(m.dwell_s);
    }
    p.finish()
}

/// The six orientations of the calibration (Section 2.3), as roll, pitch
/// (deg), in the order +z, −z, +x, −x, +y, −y up (the axis that reads +1 g).
pub const SIX_POSITIONS_DEG: [[f64; 2]; 6] =
    [[0.0, 0.0], [180.0, 0.0], [0.0, -90.0], [0.0, 90.0], [90.0, 0.0], [-90.0, 0.0]];

fn six_position(m: &SixPosition) -> Trajectory {
    let yaw = m.yaw_deg * RAD_PER_DEG;
    let pose = |k: usize| Pose {
        pos: m.pos_m,
        att: [SIX_POSITIONS_DEG[k][0] * RAD_PER_DEG, SIX_POSITIONS_DEG[k][1] * RAD_PER_DEG, yaw],
    };
    let mut p = Plan::new(pose(0), false);
    for k in 0..6 {
        if k > 0 {
            p.move_to(pose(k), m.move_s);
        }
        p.hold(m.hold_s);
    }
    p.finish()
}

/// The landing with hovering stations (Section 3, Fig. 10): hover at the
/// start, then at each station height, moving towards the landing point in
/// proportion to the height lost, then touch down and stay.
fn landing(m: &Landing) -> Trajectory {
    let (a, b) = (m.start_m, m.landing_m);
    let drop = a[2] - b[2];
    let at_height = |h: f64| {
        let f = if drop > 0.0 { (a[2] - h) / drop } else { 1.0 };
        [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, h]
    };
    let mut p = Plan::new(Pose::level(a, 0.0), true);
    p.hold(m.hover_s);
    for &h in &m.stations_m {
        p.move_to(Pose::level(at_height(h), 0.0), m.descent_s);
        p.hold(m.hover_s);
    }
    p.move_to(Pose::level(b, 0.0), m.descent_s);
    p.hold(m.ground_s);
    p.finish()
}

/// Take-off and climb (Fig. 13).
fn take_off(m: &TakeOff) -> Trajectory {
    let s = m.start_m;
    let mut p = Plan::new(Pose::level(s, 0.0), true);
    p.hold(m.ground_s);
    p.move_to(Pose::level([s[0], s[1], s[2] + m.height_m], 0.0), m.climb_s);
    p.hold(m.hover_s);
    p.finish()
}

/// The flight with random manoeuvres (Fig. 14): random waypoints inside
/// the bounds, random peak speeds, yaw changes and hovers, from the
/// mission's own seed.
fn random_flight(m: &RandomFlight) -> Trajectory {
    let mut rng = Rng::new(m.seed);
    let mut p = Plan::new(Pose::level(m.start_m, m.start_yaw_deg * RAD_PER_DEG), true);
    p.hold(m.start_hold_s);
    let end = m.start_hold_s + m.flight_s;
    let mut yaw = m.start_yaw_deg;
    while p.t() < end {
        let target: [f64; 3] =
            [0, 1, 2].map(|i| m.bounds_min_m[i] + (m.bounds_max_m[i] - m.bounds_min_m[i]) * rng.uniform());
        let speed = m.max_speed_mps * (0.4 + 0.6 * rng.uniform());
        yaw += m.max_yaw_change_deg * (2.0 * rng.uniform() - 1.0);
        let dt = move_time(distance(p.pose().pos, target), speed, m.min_move_s);
        p.move_to(Pose::level(target, yaw * RAD_PER_DEG), dt);
        p.hold(m.hold_s[0] + (m.hold_s[1] - m.hold_s[0]) * rng.uniform());
    }
    p.hold(m.end_hold_s);
    p.finish()
}

/// The waypoints (at the flight altitude) of a GVI pattern.
pub fn gvi_points(m: &Gvi) -> Vec<[f64; 3]> {
    let [cx, cy] = m.plate.center_m;
    let [sx, sy] = m.plate.size_m;
    let z = m.altitude_m;
    match &m.pattern {
        GviPattern::Lanes(l) => {
            let n = l.count.max(1);
            let mut pts = Vec::with_capacity(2 * n as usize);
            for i in 0..n {
                let off = (f64::from(i) - f64::from(n - 1) / 2.0) * l.spacing_m;
                let (a, b) = match l.axis {
                    Axis::X => {
                        let h = sx / 2.0 + l.overshoot_m;
                        ([cx - h, cy + off, z], [cx + h, cy + off, z])
                    }
                    Axis::Y => {
                        let h = sy / 2.0 + l.overshoot_m;
                        ([cx + off, cy - h, z], [cx + off, cy + h, z])
                    }
                };
                if i % 2 == 0 {
                    pts.extend([a, b]);
                } else {
                    pts.extend([b, a]);
                }
            }
            pts
        }
        GviPattern::Loop(l) => {
            let [hx, hy] = l.half_size_m;
            let corners = [[cx - hx, cy - hy, z], [cx + hx, cy - hy, z], [cx + hx, cy + hy, z], [cx - hx, cy + hy, z]];
            let mut pts = vec![corners[0]];
            for _ in 0..l.laps.max(1) {
                pts.extend([corners[1], corners[2], corners[3], corners[0]]);
            }
            pts
        }
    }
}

/// A GVI flight around the plate (Section 3, Fig. 16): on the floor, climb,
/// fly the pattern at the flight altitude holding at each turn, come back,
/// land.
fn gvi(m: &Gvi) -> Trajectory {
    let s = m.start_m;
    let up = [s[0], s[1], m.altitude_m];
    let mut p = Plan::new(Pose::level(s, 0.0), true);
    p.hold(m.ground_s);
    p.move_to(Pose::level(up, 0.0), m.climb_s);
    for q in gvi_points(m).into_iter().chain([up]) {
        let dt = move_time(distance(p.pose().pos, q), m.speed_mps, m.min_move_s);
        p.move_to(Pose::level(q, 0.0), dt);
        p.hold(m.turn_hold_s);
    }
    p.move_to(Pose::level(s, 0.0), m.climb_s);
    p.hold(m.ground_s);
    p.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_derivatives_are_consistent() {
        let h = 1e-6;
        for i in 1..100 {
            let t = i as f64 / 100.0;
            let [a, b] = [profile(t - h), profile(t + h)];
            let p = profile(t);
            for k in 0..3 {
                let num = (b[k] - a[k]) / (2.0 * h);
                assert!((num - p[k + 1]).abs() < 1e-6 * (1.0 + p[k + 1].abs()), "τ {t}, derivative {k}");
            }
        }
        assert_eq!(profile(0.0), [0.0; 4]);
        assert_eq!(profile(1.0), [1.0, 0.0, 0.0, 0.0]);
        assert!((profile(0.5)[1] - PEAK_SPEED_FACTOR).abs() < 1e-15);
    }

    #[test]
    fn holds_and_ends() {
        let mut p = Plan::new(Pose::level([0.0, 0.0, 1.0], 0.0), true);
        p.hold(2.0).move_to(Pose::level([1.0, 0.0, 1.0], 0.0), 3.0).hold(1.0);
        let tr = p.finish();
        assert_eq!(tr.end_s(), 6.0);
        assert_eq!(tr.holds().len(), 2);
        assert_eq!(tr.state(-1.0).pos, [0.0, 0.0, 1.0]);
        assert_eq!(tr.state(100.0).pos, [1.0, 0.0, 1.0]);
        let mid = tr.state(3.5);
        assert!((mid.pos[0] - 0.5).abs() < 1e-12);
        assert!((mid.vel[0] - PEAK_SPEED_FACTOR / 3.0).abs() < 1e-12);
        // Accelerating forward pitches nose down (θ > 0).
        assert!(tr.state(2.5).att[1] > 0.0);
    }
}
