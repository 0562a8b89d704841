//! Independent textbook cross-check of the PODA estimator. The firmware's C
//! estimator (firmware/src/estimator/) and its bit-exact f32 mirror
//! (poda-reference) share every structural shortcut: one covariance for the
//! three per-axis KF blocks, one variance for the three acceleration
//! pre-filters, 2×2 blocks instead of the 6×6 filter, a hand-written
//! Gauss–Jordan for Eq. (3). A wrong algorithm in the C would be mirrored
//! faithfully, so the bit-exact conformance tests cannot see it. Here a plain
//! nalgebra f64 implementation written from the paper (Ponte et al.,
//! Electronics 2020, Eqs. (1)–(13)) with full matrices and one independent
//! scalar filter per axis runs on the same inputs as the reference, and every
//! output of every step must agree within a tolerance derived from f32
//! rounding: a first-order forward error bound, accumulated step by step
//! along the run from the textbook's own magnitudes (see [`Budget`]). Variants
//! of the textbook with a deliberate error (H = [0 I], g not subtracted, …)
//! are shown to fall far outside that tolerance, and an algebraically
//! equivalent one (the Joseph form of Eq. (11)) inside it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{
    Matrix3, Matrix3x4, Matrix3x6, Matrix4, Matrix4x6, Matrix6, Matrix6x3, Rotation3, Vector3, Vector4, Vector6,
};
use poda_hil::rng::TestRng;
use poda_proto::dev;
use poda_reference::calib::{classify, Calib6};
use poda_reference::{EstConfig, EstInput, Estimator};

/// f32 machine epsilon, 2⁻²³ ≈ 1.19e-7. One correctly rounded f32 operation
/// has a relative error of at most half of it (the unit roundoff); every
/// bound below counts a full ε per rounding, a factor 2 of margin.
const EPS: f64 = f32::EPSILON as f64;
/// The tolerance is SAFETY × the first-order bound. The bound leaves out
/// second-order terms: the largest first-order relative error in any run is
/// the ≤ 1.3e-2 of the first velocity-variance update at Δt = 0.01 (see
/// [`Budget`]), so second-order terms are ≲ 1.3e-2 of the first-order ones,
/// and a factor 2 covers them with a wide margin.
const SAFETY: f64 = 2.0;
/// Relative slack for the f64 textbook's own rounding (~1e-16 times the same
/// amplification factors, < 1e-12 everywhere here).
const F64_SLACK: f64 = 1e-12;
/// g at 45° latitude, Section 2.3.
const G45: f64 = 9.8066;
/// ITG-3205 at FS_SEL = 3: 14.375 LSB per °/s, in rad/s per count.
const GYRO_RAD_PER_COUNT: f64 = std::f64::consts::PI / 180.0 / 14.375;
const HEALTHY: u8 = dev::ACCEL | dev::GYRO | dev::LIDAR;

// ---------------------------------------------------------------------------
// Deterministic inputs

/// `n` ticks of a noisy hover: accelerometer counts around `mean` ± 12
/// (256 counts = 1 g), gyro counts around a fixed bias ± 20 with a steady
/// 2 °/s roll between ticks 100 and 200, LIDAR 100–150 cm, all healthy.
fn random_inputs(n: usize, seed: u64, mean: [f64; 3]) -> Vec<EstInput> {
    let mut r = TestRng(seed);
    (0..n)
        .map(|k| {
            let roll = if (100..200).contains(&k) { 29 } else { 0 };
            let accel = [0, 1, 2].map(|i| (mean[i].round() as i32 + r.int(-12, 12)) as i16);
            let gyro = [4 + roll + r.int(-20, 20), -6 + r.int(-20, 20), 2 + r.int(-20, 20)].map(|v| v as i16);
            EstInput { accel, gyro, lidar_cm: r.int(100, 150) as u16, health: HEALTHY }
        })
        .collect()
}

// ---------------------------------------------------------------------------
// The textbook, from the paper

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Variant {
    /// The paper, as DESIGN.md §8 and kf6.c read it.
    Paper,
    /// Eq. (11) in Joseph form, P = (I−KH)P(I−KH)ᵀ + KRKᵀ: algebraically the
    /// same filter, so it must stay inside the tolerance.
    Joseph,
    /// Wrong: H = [0 I] instead of [0 I/Δt].
    HWithoutDt,
    /// Wrong: gravity not subtracted from the z acceleration.
    GravityKept,
    /// Wrong: B's position rows Δt² instead of Δt²/2.
    BWithoutHalf,
    /// Wrong: the pre-filters without process noise (q = 0).
    PrefilterWithoutQ,
    /// Wrong: the gyro bias from N − 1 samples.
    GyroBiasOffByOne,
    /// Wrong: the weights of Eq. (13) swapped.
    FusionWeightsSwapped,
}

/// One 1-D Kalman low-pass (Sections 2.2, 2.5): random-walk state observed
/// directly, x_k = x_{k−1} + w (var q), z_k = x_k + v (var r); the first
/// measurement initialises it with variance r.
#[derive(Clone, Copy, Debug, Default)]
struct LowPass {
    x: f64,
    p: f64,
    init: bool,
}

impl LowPass {
    fn step(&mut self, q: f64, r: f64, z: f64) {
        if !self.init {
            *self = LowPass { x: z, p: r, init: true };
            return;
        }
        let p_pred = self.p + q;
        let k = p_pred / (p_pred + r);
        self.x += k * (z - self.x);
        self.p = (1.0 - k) * p_pred;
    }
}

/// The gyro bias as the paper takes it, the mean of the first `n` samples
/// (at rest), then the attitude integrated from the bias-corrected rates.
#[derive(Clone, Debug)]
struct GyroBias {
    n: u32,
    sum: Vector3<f64>,
    count: u32,
    bias: Option<Vector3<f64>>,
}

impl GyroBias {
    fn new(n: u32) -> Self {
        GyroBias { n, sum: Vector3::zeros(), count: 0, bias: None }
    }

    /// One healthy gyro sample: into the mean until the bias is known, then
    /// into `att` over `dt`.
    fn step(&mut self, inp: &EstInput, att: &mut Vector3<f64>, dt: f64) {
        let raw = Vector3::from(inp.gyro.map(f64::from));
        match self.bias {
            None => {
                self.sum += raw;
                self.count += 1;
                if self.count == self.n {
                    self.bias = Some(self.sum / f64::from(self.count));
                }
            }
            Some(bias) => *att += (raw - bias) * GYRO_RAD_PER_COUNT * dt,
        }
    }
}

#[derive(Clone, Debug)]
struct Textbook {
    variant: Variant,
    dt: f64,
    g: f64,
    /// Eq. (2): X, raw counts → g.
    xcal: Matrix3x4<f64>,
    acc_q: f64,
    acc_r: f64,
    range_q: f64,
    range_r: f64,
    kf_r: f64,
    sigma2_lidar: f64,
    sigma2_acc: f64,
    /// Eq. (6).
    a: Matrix6<f64>,
    b: Matrix6x3<f64>,
    h: Matrix3x6<f64>,
    /// Eq. (12).
    r: Matrix3<f64>,

    acc_cal: Vector3<f64>,
    /// One independent filter per axis, each with its own variance.
    acc_f: [LowPass; 3],
    range_f: LowPass,
    gyro: GyroBias,
    att: Vector3<f64>,
    /// [x y z vx vy vz]ᵀ and its 6×6 covariance.
    x: Vector6<f64>,
    p: Matrix6<f64>,
    /// The last KF input u (= measurement z), m/s².
    u: Vector3<f64>,
    z0: Option<f64>,
    /// Eq. (13)'s z_L: the last valid reading (the Conclusions' raw LiDAR).
    z_l: Option<f64>,
    fused_h: f64,
}

impl Textbook {
    /// The configuration's parameters, widened to f64: they are inputs, the
    /// same for both sides. Only g, 1/14.375 °/s and π come from the paper.
    fn new(c: &EstConfig, variant: Variant) -> Self {
        let f = f64::from;
        let dt = f(c.dt);
        let mut a = Matrix6::identity();
        let mut b = Matrix6x3::zeros();
        let mut h = Matrix3x6::zeros();
        for i in 0..3 {
            a[(i, i + 3)] = dt;
            b[(i, i)] = if variant == Variant::BWithoutHalf { dt * dt } else { 0.5 * dt * dt };
            b[(i + 3, i)] = dt;
            h[(i, i + 3)] = if variant == Variant::HWithoutDt { 1.0 } else { 1.0 / dt };
        }
        let (pp, pv) = (f(c.kf_p0_pos), f(c.kf_p0_vel));
        let q_scale = if variant == Variant::PrefilterWithoutQ { 0.0 } else { 1.0 };
        Textbook {
            variant,
            dt,
            g: G45,
            xcal: Matrix3x4::from_row_slice(&c.x.map(f)),
            acc_q: q_scale * f(c.acc_f.q),
            acc_r: f(c.acc_f.r),
            range_q: q_scale * f(c.range_f.q),
            range_r: f(c.range_f.r),
            kf_r: f(c.kf_r),
            sigma2_lidar: f(c.sigma2_lidar),
            sigma2_acc: f(c.sigma2_acc),
            a,
            b,
            h,
            r: Matrix3::identity() * f(c.kf_r),
            acc_cal: Vector3::zeros(),
            acc_f: [LowPass::default(); 3],
            range_f: LowPass::default(),
            gyro: GyroBias::new(u32::from(c.gyro_bias_n) - u32::from(variant == Variant::GyroBiasOffByOne)),
            att: Vector3::zeros(),
            x: Vector6::zeros(),
            p: Matrix6::from_diagonal(&Vector6::new(pp, pp, pp, pv, pv, pv)),
            u: Vector3::zeros(),
            z0: None,
            z_l: None,
            fused_h: 0.0,
        }
    }

    /// One tick. A stage whose sensor is not healthy is skipped and holds
    /// its outputs (estimator.c); a LIDAR reading of 0 or 1 cm is no return.
    fn step(&mut self, inp: &EstInput) {
        let accel_ok = inp.health & dev::ACCEL != 0;
        if accel_ok {
            // Eq. (2), times g.
            let [ax, ay, az] = inp.accel.map(f64::from);
            self.acc_cal = self.xcal * Vector4::new(ax, ay, az, 1.0) * self.g;
            for i in 0..3 {
                self.acc_f[i].step(self.acc_q, self.acc_r, self.acc_cal[i]);
            }
        }
        if inp.health & dev::LIDAR != 0 && inp.lidar_cm > 1 {
            let z = f64::from(inp.lidar_cm) / 100.0;
            self.range_f.step(self.range_q, self.range_r, z);
            self.z0.get_or_insert(z);
            self.z_l = Some(z);
        }
        if inp.health & dev::GYRO != 0 {
            self.gyro.step(inp, &mut self.att, self.dt);
        }
        if accel_ok {
            self.kf_step();
        }
        // Eq. (13); before the first range the height is the integrated one.
        let z_acc = self.z0.unwrap_or(0.0) + self.x[2];
        self.fused_h = if let Some(z_l) = self.z_l {
            let (l, a) = (self.sigma2_lidar, self.sigma2_acc);
            let w = if self.variant == Variant::FusionWeightsSwapped { a / (a + l) } else { l / (a + l) };
            z_l + w * (z_acc - z_l)
        } else {
            z_acc
        };
    }

    /// Eqs. (7)–(11) with u = z = the pre-filtered calibrated acceleration,
    /// gravity removed from z (kf6.c's reading), Q = 0.
    fn kf_step(&mut self) {
        let mut u = Vector3::new(self.acc_f[0].x, self.acc_f[1].x, self.acc_f[2].x);
        if self.variant != Variant::GravityKept {
            u[2] -= self.g;
        }
        let z = u;
        let x_pred = self.a * self.x + self.b * u; // (7)
        let p_pred = self.a * self.p * self.a.transpose(); // (8)
        let s = self.h * p_pred * self.h.transpose() + self.r;
        let k = p_pred * self.h.transpose() * s.try_inverse().expect("H P Hᵀ + R is positive definite"); // (9)
        self.x = x_pred + k * (z - self.h * x_pred); // (10)
        let i_kh = Matrix6::identity() - k * self.h;
        self.p = if self.variant == Variant::Joseph {
            i_kh * p_pred * i_kh.transpose() + k * self.r * k.transpose()
        } else {
            i_kh * p_pred // (11)
        };
        self.u = u;
    }
}

// ---------------------------------------------------------------------------
// The tolerance: a first-order forward error bound of the f32 computation

/// Absolute first-order bounds on |reference − exact| for every output,
/// carried from step to step. Each f32 operation of the reference (in the
/// order estimator.c / kf6.c / kf1d.c do them) contributes ε × the magnitude
/// of its result (or of its operands, for a subtraction that cancels),
/// propagated to the outputs through the exact map's partial derivatives,
/// which are evaluated with the textbook's values (exact to ~1e-16). Errors
/// carried in from the previous step propagate through the same derivatives.
/// What this gives, per quantity:
/// - calibrated acceleration: 3ε × Σ|X_ij a_j| g + 2ε|a_c| (four products
///   and three sums, × g, and g's own f32 representation);
/// - pre-filters: (1−k)e + k e_z + local; the data-independent variance
///   recursion p ↦ (1−k)(p+q) contracts (derivative (1−k)² < 1), so its
///   relative error stays at a few ε and the value's error at
///   ~ (local error)/k: about 4ε|x|/0.146 for the acceleration (steady gain
///   0.146) and 4ε|x|/0.215 for the range, independent of the run length;
/// - attitude: a plain running sum, so the bound grows linearly with the
///   number of steps n: ≈ ε Σ(|rate|Δt + |att|);
/// - KF covariance: the exact map is contracting in v (∂v'/∂v = (r/s)²)
///   but (I−KH)P cancels: v' = v − b v with b = vh²/(vh²+r) close to 1
///   while v h² ≫ r, so the relative error of v' is ~ 9ε b/(1−b), i.e.
///   9ε p0_vel/(r Δt²) ≈ 1.3e-2 on the first step at Δt = 0.01 (1.3e-4 at
///   Δt = 0.1; the reference really is 8e-4 and 1.1e-5 off there); it then
///   decays like 1/n (information adds) while the new local errors add up,
///   ~ nε; the position variance is not observed (Q = 0, H sees only
///   velocity), so its error just accumulates;
/// - position and velocity: the exact update is v' = (1−b) v + Δt u and
///   p' = p + (Δt − a) v + Δt²/2 u, so errors in v and the input u
///   (calibration + pre-filter, and the cancellation a_z − g: the z input
///   is ~0.02 m/s² while its error scales with |a_z| ≈ g) are integrated
///   once into velocity and twice into position, ~ nε and n²ε growth at
///   worst. The gains' errors enter multiplied by the innovation (≈ −v/Δt,
///   large); they are taken a posteriori, from the reference's own
///   covariance (which is checked against its own bound above) instead of
///   from that bound (see [`Budget::kf_step`]). The rest is a worst case
///   (every rounding of the same sign), so the bound is loose by one to two
///   orders of magnitude; a real algorithmic error changes these quantities
///   at O(1) relative, far beyond it (see the variants test).
/// - fused height: Eq. (13) over the range and z0 + position bounds.
#[derive(Clone, Debug, Default)]
struct Budget {
    cal: [f64; 3],
    acc_f: [LowPassBound; 3],
    range_f: LowPassBound,
    bias: [f64; 3],
    att: [f64; 3],
    pp: [f64; 3],
    pv: [f64; 3],
    vv: [f64; 3],
    pos: [f64; 3],
    vel: [f64; 3],
    z0: f64,
    /// The bound of Eq. (13)'s z_L, the last reading.
    z_l: f64,
    fused_h: f64,
}

/// The bounds of one pre-filter: its value, and its variance relative.
#[derive(Clone, Copy, Debug, Default)]
struct LowPassBound {
    x: f64,
    rho_p: f64,
}

impl LowPassBound {
    /// One pre-filter step (kf1d.c: pp = p + q; k = pp/(pp + r);
    /// p = (1 − k) pp; x = x + k (z − x)) on a measurement z with bound e_z.
    fn step(&mut self, before: &LowPass, after: &LowPass, (q, r): (f64, f64), z: f64, e_z: f64) {
        if !before.init {
            *self = LowPassBound { x: e_z, rho_p: 0.0 };
            return;
        }
        let pp = before.p + q;
        let k = pp / (pp + r);
        let rho_pp = before.p * self.rho_p / pp + EPS;
        let rho_k = (1.0 - k) * rho_pp + 2.0 * EPS;
        self.rho_p = (1.0 - k) * rho_pp + 2.0 * EPS * k / (1.0 - k) + 2.0 * EPS;
        let d = (z - before.x).abs();
        self.x = (1.0 - k) * self.x + k * e_z + k * d * (rho_k + 2.0 * EPS) + EPS * after.x.abs();
    }
}

impl Budget {
    /// Advances the bounds over one step of `tb` (the Paper textbook) from
    /// `before`.
    fn step(&mut self, before: &Textbook, tb: &Textbook, inp: &EstInput, ref_p: [f32; 3]) {
        let dt = tb.dt;
        if inp.health & dev::ACCEL != 0 {
            let raw = inp.accel.map(f64::from);
            for i in 0..3 {
                let row = tb.xcal.row(i);
                let mag: f64 = (0..3).map(|j| (row[j] * raw[j]).abs()).sum::<f64>() + row[3].abs();
                self.cal[i] = 3.0 * EPS * mag * tb.g + 2.0 * EPS * tb.acc_cal[i].abs();
                let (z, e_z) = (tb.acc_cal[i], self.cal[i]);
                self.acc_f[i].step(&before.acc_f[i], &tb.acc_f[i], (tb.acc_q, tb.acc_r), z, e_z);
            }
        }
        if inp.health & dev::LIDAR != 0 && inp.lidar_cm > 1 {
            let z = f64::from(inp.lidar_cm) / 100.0;
            // cm × 0.01f32: the constant's representation and the product.
            let e_z = EPS * z;
            self.range_f.step(&before.range_f, &tb.range_f, (tb.range_q, tb.range_r), z, e_z);
            if before.z0.is_none() {
                self.z0 = e_z;
            }
            self.z_l = e_z;
        }
        if inp.health & dev::GYRO != 0 {
            match (before.gyro.bias, tb.gyro.bias) {
                (None, Some(bias)) => self.bias = bias.map(|b| EPS * b.abs()).into(),
                (Some(bias), _) => {
                    for i in 0..3 {
                        let d = f64::from(inp.gyro[i]) - bias[i];
                        let rate = d * GYRO_RAD_PER_COUNT;
                        // (raw − bias) × c: the subtraction, the product, c's representation.
                        let e_rate = GYRO_RAD_PER_COUNT * (self.bias[i] + EPS * d.abs()) + 2.0 * EPS * rate.abs();
                        self.att[i] += dt * e_rate + EPS * ((rate * dt).abs() + tb.att[i].abs());
                    }
                }
                (None, None) => {}
            }
        }
        if inp.health & dev::ACCEL != 0 {
            self.kf_step(before, tb, ref_p);
        }
        let z0 = tb.z0.unwrap_or(0.0);
        let z_acc = z0 + tb.x[2];
        let e_zacc = self.z0 + self.pos[2] + EPS * z_acc.abs();
        self.fused_h = if let Some(z_l) = tb.z_l {
            let w = tb.sigma2_lidar / (tb.sigma2_acc + tb.sigma2_lidar);
            let d = (z_acc - z_l).abs();
            (1.0 - w) * self.z_l + w * e_zacc + 3.0 * EPS * w * d + EPS * (d + tb.fused_h.abs())
        } else {
            e_zacc
        };
    }

    /// kf6.c's operations: per axis, the 2×2 block {pp, pv, vv}, the gains
    /// k0, k1, then the state. `ref_p` is the reference's covariance block
    /// before the step.
    fn kf_step(&mut self, before: &Textbook, tb: &Textbook, ref_p: [f32; 3]) {
        let dt = tb.dt;
        let h = 1.0 / dt;
        let r = tb.kf_r;
        for i in 0..3 {
            let (pp, pv, vv) = (before.p[(i, i)], before.p[(i, i + 3)], before.p[(i + 3, i + 3)]);
            let w = pv + dt * vv; // predicted pv
            let ppm = pp + dt * pv + dt * w; // predicted pp
            let s = vv * h * h + r;
            let (k0, k1) = (w * h / s, vv * h / s);
            let (a, b) = (k0 * h, k1 * h);
            let (n0, n1, n2) = (ppm - a * w, w - a * vv, vv - b * vv);
            let (e0, e1, e2) = (self.pp[i], self.pv[i], self.vv[i]);
            let (rs, dta) = (r / s, (dt - a).abs());
            let e_w = EPS * (dt * vv.abs() + w.abs());
            // The gains' errors, a posteriori: the exact gains of the
            // reference's own covariance (checked against its bound, p_*)
            // against the textbook's, plus the roundings of computing them.
            // A priori they would be (h/s)(e1 + |Δt−a| e2) and (h r/s²) e2,
            // bounds that grow as nε and, multiplied by the innovation
            // (≈ v/Δt) and summed over the steps, would put n²ε into the
            // position bound, ~100× the rounding the covariance really has.
            let (rk0, rk1) = kf_gains(ref_p.map(f64::from), dt, r);
            let ek0 = (rk0 - k0).abs() + e_w * h / s + 6.0 * EPS * k0.abs();
            let ek1 = (rk1 - k1).abs() + 6.0 * EPS * k1.abs();
            let loc0 = e_w * (dt - 2.0 * a).abs()
                + EPS
                    * (dt * pv.abs()
                        + (pp + dt * pv).abs()
                        + dt * w.abs()
                        + ppm.abs()
                        + 9.0 * (a * w).abs()
                        + n0.abs());
            let loc1 = e_w * (1.0 - b).abs() + EPS * (9.0 * (b * w).abs() + n1.abs());
            let loc2 = EPS * (9.0 * (b * vv).abs() + n2.abs());
            self.vv[i] = rs * rs * e2 + loc2;
            self.pv[i] = rs * e1 + rs * dta * e2 + loc1;
            self.pp[i] = e0 + 2.0 * dta * e1 + dta * dta * e2 + loc0;

            // The input: the pre-filter's bound; for z also the subtraction
            // of g and g's f32 representation.
            let u = tb.u[i];
            let e_u = self.acc_f[i].x + if i == 2 { EPS * (u.abs() + 0.5 * tb.g) } else { 0.0 };
            let (pos, vel) = (before.x[i], before.x[i + 3]);
            let xv = vel + dt * u;
            let innov = u - h * xv;
            let xp = pos + dt * vel + 0.5 * dt * dt * u;
            let (vel1, pos1) = (xv + k1 * innov, xp + k0 * innov);
            let e_innov = EPS * (2.0 * h * xv.abs() + innov.abs());
            let e_xv = EPS * (dt * u.abs() + xv.abs());
            let (ep, ev) = (self.pos[i], self.vel[i]);
            self.vel[i] = (1.0 - b).abs() * ev
                + dt * e_u
                + innov.abs() * ek1
                + (1.0 - b).abs() * e_xv
                + k1.abs() * e_innov
                + EPS * ((k1 * innov).abs() + vel1.abs());
            self.pos[i] = ep
                + dta * ev
                + 0.5 * dt * dt * e_u
                + innov.abs() * ek0
                + a.abs() * e_xv
                + k0.abs() * e_innov
                + EPS
                    * ((k0 * innov).abs()
                        + dt * vel.abs()
                        + 1.5 * dt * dt * u.abs()
                        + (pos + dt * vel).abs()
                        + xp.abs()
                        + pos1.abs());
        }
    }
}

// ---------------------------------------------------------------------------
// Comparison

/// err ≤ tol, false for NaN.
fn within(err: f64, tol: f64) -> bool {
    err <= tol
}

/// The comparison record of one output component.
#[derive(Clone, Debug)]
struct Stat {
    name: &'static str,
    idx: usize,
    max_err: f64,
    max_ratio: f64,
    at: usize,
    last_err: f64,
    last_value: f64,
    last_tol: f64,
}

#[derive(Debug, Default)]
struct Checker {
    stats: Vec<Stat>,
    failures: Vec<String>,
}

impl Checker {
    /// |reference − textbook| ≤ SAFETY × bound + F64_SLACK × |textbook|.
    fn check(&mut self, name: &'static str, step: usize, idx: usize, reference: f32, textbook: f64, bound: f64) {
        let tol = SAFETY * bound + F64_SLACK * textbook.abs();
        let err = (f64::from(reference) - textbook).abs();
        let ratio = if err == 0.0 { 0.0 } else { err / tol };
        let pos = match self.stats.iter().position(|s| (s.name, s.idx) == (name, idx)) {
            Some(p) => p,
            None => {
                self.stats.push(Stat {
                    name,
                    idx,
                    max_err: 0.0,
                    max_ratio: 0.0,
                    at: 0,
                    last_err: 0.0,
                    last_value: 0.0,
                    last_tol: 0.0,
                });
                self.stats.len() - 1
            }
        };
        let s = &mut self.stats[pos];
        s.max_err = s.max_err.max(err);
        if ratio.is_nan() || ratio > s.max_ratio {
            s.max_ratio = ratio;
            s.at = step;
        }
        (s.last_err, s.last_value, s.last_tol) = (err, textbook, tol);
        if !within(err, tol) && self.failures.len() < 20 {
            self.failures.push(format!(
                "step {step}: {name}[{idx}] reference {reference:e}, textbook {textbook:e}, |diff| {err:.3e} > tol {tol:.3e}"
            ));
        }
    }

    fn worst(&self) -> &Stat {
        self.stats.iter().max_by(|a, b| a.max_ratio.total_cmp(&b.max_ratio)).expect("something was checked")
    }

    /// Per component: the largest |diff| over the run, the largest
    /// |diff|/tol and its step, and at the last step the value, |diff| and
    /// tol, and both relative to |value|.
    fn report(&self, title: &str) {
        println!("{title}");
        println!(
            "  {:<12} {:>10} {:>9} {:>5} | last: {:>11} {:>10} {:>10} {:>9} {:>9}",
            "component", "max|diff|", "max d/tol", "step", "value", "|diff|", "tol", "rel diff", "rel tol"
        );
        for s in &self.stats {
            let v = s.last_value.abs();
            println!(
                "  {:<12} {:>10.3e} {:>9.3e} {:>5} | {:>11.4e} {:>10.3e} {:>10.3e} {:>9.2e} {:>9.2e}",
                format!("{}[{}]", s.name, s.idx),
                s.max_err,
                s.max_ratio,
                s.at,
                s.last_value,
                s.last_err,
                s.last_tol,
                s.last_err / v,
                s.last_tol / v
            );
        }
    }

    fn assert_ok(&self, title: &str) {
        self.report(title);
        assert!(self.failures.is_empty(), "{title}: textbook and reference disagree:\n{}", self.failures.join("\n"));
    }
}

/// Eq. (9)'s gains for one axis, [K_pos, K_vel], from the block
/// {pp, pv, vv} before the prediction.
fn kf_gains([_, pv, vv]: [f64; 3], dt: f64, r: f64) -> (f64, f64) {
    let h = 1.0 / dt;
    let s = vv * h * h + r;
    ((pv + dt * vv) * h / s, vv * h / s)
}

/// Runs the reference, the Paper textbook (which carries the tolerance) and
/// the `variant` textbook on `inputs`, comparing the variant with the
/// reference after every step.
fn run(cfg: &EstConfig, inputs: &[EstInput], variant: Variant) -> Checker {
    let mut est = Estimator::new(*cfg);
    let mut paper = Textbook::new(cfg, Variant::Paper);
    let mut tb = Textbook::new(cfg, variant);
    let mut budget = Budget::default();
    let mut ck = Checker::default();
    for (k, inp) in inputs.iter().enumerate() {
        let ref_p = est.state.p;
        est.step(inp);
        let before = paper.clone();
        paper.step(inp);
        budget.step(&before, &paper, inp, ref_p);
        if variant != Variant::Paper {
            tb.step(inp);
        } else {
            tb = paper.clone();
        }
        structural_checks(&tb, k);

        let o = est.outputs();
        for i in 0..3 {
            ck.check("acc_cal", k, i, o.acc_cal[i], tb.acc_cal[i], budget.cal[i]);
            ck.check("acc_f", k, i, o.acc_f[i], tb.acc_f[i].x, budget.acc_f[i].x);
            ck.check("att", k, i, o.att[i], tb.att[i], budget.att[i]);
            ck.check("pos", k, i, o.pos[i], tb.x[i], budget.pos[i]);
            ck.check("vel", k, i, o.vel[i], tb.x[i + 3], budget.vel[i]);
            ck.check("p_pos", k, i, o.p_diag[i], tb.p[(i, i)], budget.pp[i]);
            ck.check("p_vel", k, i, o.p_diag[i + 3], tb.p[(i + 3, i + 3)], budget.vv[i]);
            // The reference keeps one symmetric block: its pv against both
            // off-diagonal entries of each of the textbook's three blocks.
            ck.check("p_posvel", k, i, est.state.p[1], tb.p[(i, i + 3)], budget.pv[i]);
            ck.check("p_velpos", k, i, est.state.p[1], tb.p[(i + 3, i)], budget.pv[i]);
        }
        ck.check("range_f", k, 0, o.range_f, tb.range_f.x, budget.range_f.x);
        ck.check("fused_h", k, 0, o.fused_h, tb.fused_h, budget.fused_h);
    }
    ck
}

/// What the shortcuts rely on, checked on the full textbook: the 6×6
/// covariance has no cross-axis entries (Eq. (6) is block diagonal per
/// axis), and the variances are far above the reference's floor (1e-12),
/// so the floor never acts.
fn structural_checks(tb: &Textbook, step: usize) {
    for r in 0..6 {
        for c in 0..6 {
            if r % 3 != c % 3 {
                assert_eq!(tb.p[(r, c)], 0.0, "step {step}: P[{r}][{c}] is not zero");
            }
        }
        assert!(tb.p[(r, r)] > 1e-9, "step {step}: P[{r}][{r}] = {:e} is near the floor", tb.p[(r, r)]);
    }
    for f in tb.acc_f.iter().chain([&tb.range_f]) {
        assert!(!f.init || f.p > 1e-9, "step {step}: pre-filter variance {:e}", f.p);
    }
}

// ---------------------------------------------------------------------------
// 1. Random inputs

const LEVEL: [f64; 3] = [5.0, -3.0, 256.0];

#[test]
fn random_inputs_dt_0_1_match_the_textbook() {
    let cfg = EstConfig::paper_for(0.1);
    run(&cfg, &random_inputs(300, 1, LEVEL), Variant::Paper).assert_ok("300 random steps, dt = 0.1");
}

#[test]
fn random_inputs_dt_0_01_match_the_textbook() {
    let cfg = EstConfig::paper_for(0.01);
    run(&cfg, &random_inputs(300, 2, LEVEL), Variant::Paper).assert_ok("300 random steps, dt = 0.01");
}

/// The same with a full calibration matrix (the known misalignment, scales
/// and offsets of the calibration test below, as f32) and raw counts that
/// calibrate to a level hover.
#[test]
fn random_inputs_with_a_misaligned_calibration_match_the_textbook() {
    let known = Known::new();
    let mut cfg = EstConfig::paper_for(0.1);
    cfg.x = matrix3x4_to_f32(&known.x());
    let mean = known.raw_for(&Vector3::new(0.0, 0.0, 1.0));
    run(&cfg, &random_inputs(300, 3, [mean[0], mean[1], mean[2]]), Variant::Paper)
        .assert_ok("300 random steps, dt = 0.1, misaligned calibration");
}

// ---------------------------------------------------------------------------
// 2. Six-position calibration, Eq. (3)

/// A known accelerometer error model, Eq. (1): a_c = A_m diag(1/s) (a − o),
/// a_c in g, a in counts (s in counts per g: 256 ± 3 %).
struct Known {
    am: Matrix3<f64>,
    s: Vector3<f64>,
    o: Vector3<f64>,
}

impl Known {
    fn new() -> Self {
        Known {
            am: Rotation3::from_euler_angles(0.021, -0.015, 0.032).into_inner(),
            s: Vector3::new(256.0 * 1.03, 256.0 * 0.97, 256.0 * 1.018),
            o: Vector3::new(10.0, -7.0, 4.0),
        }
    }

    /// X of Eq. (2): [A_m diag(1/s) | −A_m diag(1/s) o].
    fn x(&self) -> Matrix3x4<f64> {
        let m = self.am * Matrix3::from_diagonal(&self.s.map(|v| 1.0 / v));
        let mut x = Matrix3x4::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&m);
        x.set_column(3, &(-m * self.o));
        x
    }

    /// The raw mean that reads `a_c` (Eq. (1) inverted).
    fn raw_for(&self, a_c: &Vector3<f64>) -> Vector3<f64> {
        self.o + Matrix3::from_diagonal(&self.s) * self.am.transpose() * a_c
    }
}

fn matrix3x4_to_f32(x: &Matrix3x4<f64>) -> [f32; 12] {
    let mut out = [0.0f32; 12];
    for i in 0..3 {
        for j in 0..4 {
            out[4 * i + j] = x[(i, j)] as f32;
        }
    }
    out
}

/// Entrywise absolute value.
fn abs<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> nalgebra::SMatrix<f64, R, C> {
    m.map(f64::abs)
}

/// Feeds `cal` the six positions of the known sensor: `settle` + 1 samples
/// to settle, then `n` integer samples whose sum is round(mean × n), so the
/// mean is reproduced to 1/(2n) count. Returns A (position p = 2·axis + (1
/// if gravity is along −axis) reads a_c = ±e_axis) and the sums.
fn six_positions(known: &Known, cal: &mut Calib6, n: u16, settle: u16) -> (Matrix3x6<f64>, [[i32; 3]; 6]) {
    let ac = Matrix3x6::from_fn(|i, p| {
        if i == p / 2 {
            if p % 2 == 0 {
                1.0
            } else {
                -1.0
            }
        } else {
            0.0
        }
    });
    let mut sums = [[0i32; 3]; 6];
    let mut done = false;
    for (p, sum) in sums.iter_mut().enumerate() {
        let mean = known.raw_for(&ac.column(p).into_owned());
        // Integer samples whose sum over N is round(mean × N): the mean is
        // reproduced to 1/(2N) count.
        let target = [0, 1, 2].map(|j| (mean[j] * f64::from(n)).round() as i32);
        *sum = target;
        let sample = |t: i32| {
            [0, 1, 2].map(|j| {
                (target[j].div_euclid(i32::from(n)) + i32::from(t < target[j].rem_euclid(i32::from(n)))) as i16
            })
        };
        for _ in 0..=settle {
            assert!(!cal.add(sample(0)), "complete too early");
        }
        for t in 0..i32::from(n) {
            let raw = sample(t);
            assert_eq!(usize::from(classify(raw)), p, "sample {raw:?} of position {p}");
            done = cal.add(raw);
        }
        assert_eq!((cal.sum[p], cal.count[p]), (target, n), "position {p} accumulated other samples");
    }
    assert!(done, "the six positions are complete");
    (ac, sums)
}

#[test]
fn six_position_calibration_matches_eq3_and_recovers_the_known_parameters() {
    const N: u16 = 1024; // a power of two: sum / N is exact in f32
    const SETTLE: u16 = 5;
    let known = Known::new();
    let x_known = known.x();

    let mut cal = Calib6::start(N, SETTLE);
    let (ac, sums) = six_positions(&known, &mut cal, N, SETTLE);

    // Eq. (3) with full matrices: U (4×6) the mean raw samples with a 1.
    let u = Matrix4x6::from_fn(|j, p| if j == 3 { 1.0 } else { f64::from(sums[p][j]) / f64::from(N) });
    for v in u.iter() {
        assert_eq!(f64::from(*v as f32), *v, "the means are exact in f32 ({v})");
    }
    let m = u * u.transpose();
    let m_inv: Matrix4<f64> = m.try_inverse().expect("U Uᵀ is invertible");
    let x_tb = ac * u.transpose() * m_inv;
    let x_ref = cal.solve().expect("the reference solves Eq. (3)");

    // Tolerance, reference vs textbook: first-order componentwise bound of
    // the f32 solve. Forming M = U Uᵀ (six products and sums per entry)
    // errs by ≤ 3ε|U||U|ᵀ; Gauss–Jordan inversion of the 4×4 M by ≤ 8ε
    // |M⁻¹||M||M⁻¹| (c·n·u with c n ≤ 16); B = A Uᵀ (differences of exact
    // means) by ≤ ε|B|; X = B M⁻¹ (four products, three sums) by 4ε|B||M⁻¹|.
    // So |δX| ≤ |B||M⁻¹|(3ε|U||U|ᵀ + 8ε|M|)|M⁻¹| + 5ε|B||M⁻¹|, times SAFETY.
    let b = ac * u.transpose();
    let (ab, am_inv) = (abs(&b), abs(&m_inv));
    let bound_ref = ab * am_inv * (abs(&u) * abs(&u).transpose() * (3.0 * EPS) + abs(&m) * (8.0 * EPS)) * am_inv
        + ab * am_inv * (5.0 * EPS);
    // Tolerance, textbook vs the known X: the data reproduce the means only
    // to δU ≤ 1/(2N) in the first three rows, and X_tb = X_known − X_known δU U⁺
    // exactly (U U⁺ = I), so |X_tb − X_known| ≤ |X_known| |δU| |U⁺|.
    let u_pinv = u.transpose() * m_inv;
    let du = Matrix4x6::from_fn(|j, _| if j == 3 { 0.0 } else { 0.5 / f64::from(N) });
    let bound_known = abs(&x_known) * du * abs(&u_pinv);

    println!("six-position calibration: X (row-major 3x4)");
    println!(
        "  {:>3} {:>14} {:>14} {:>14} {:>10} {:>10} {:>10} {:>10}",
        "ij", "known", "textbook", "reference", "|tb-ref|", "tol", "|tb-known|", "tol"
    );
    let mut failures = vec![];
    let (mut worst_ref, mut worst_known) = (0.0f64, 0.0f64);
    for i in 0..3 {
        for j in 0..4 {
            let r = f64::from(x_ref[4 * i + j]);
            let (t, kn) = (x_tb[(i, j)], x_known[(i, j)]);
            let tol_ref = SAFETY * bound_ref[(i, j)] + F64_SLACK * t.abs();
            let tol_known = SAFETY * bound_known[(i, j)] + F64_SLACK * t.abs();
            let (d_ref, d_known) = ((t - r).abs(), (t - kn).abs());
            println!("  {i}{j} {kn:>14.7e} {t:>14.7e} {r:>14.7e} {d_ref:>10.2e} {tol_ref:>10.2e} {d_known:>10.2e} {tol_known:>10.2e}");
            worst_ref = worst_ref.max(d_ref / tol_ref);
            worst_known = worst_known.max(d_known / tol_known);
            if !within(d_ref, tol_ref) {
                failures.push(format!("X[{i}][{j}]: reference {r:e} vs textbook {t:e}: {d_ref:.3e} > {tol_ref:.3e}"));
            }
            if !within(d_known, tol_known) {
                failures.push(format!("X[{i}][{j}]: textbook {t:e} vs known {kn:e}: {d_known:.3e} > {tol_known:.3e}"));
            }
            let (dk, tk) = ((r - kn).abs(), tol_ref + tol_known);
            if !within(dk, tk) {
                failures.push(format!("X[{i}][{j}]: reference {r:e} vs known {kn:e}: {dk:.3e} > {tk:.3e}"));
            }
        }
    }
    println!("  worst |tb-ref|/tol {worst_ref:.3e}, worst |tb-known|/tol {worst_known:.3e}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---------------------------------------------------------------------------
// 3. Health gaps

#[test]
fn health_gaps_hold_the_outputs_and_match_the_textbook() {
    let cfg = EstConfig::paper_for(0.1);
    let mut inputs = random_inputs(300, 4, LEVEL);
    for (k, inp) in inputs.iter_mut().enumerate() {
        let mut bad = 0;
        if k < 3 || (100..130).contains(&k) {
            bad |= dev::ACCEL;
        }
        if (10..20).contains(&k) || (150..160).contains(&k) {
            bad |= dev::GYRO; // the first gap falls within the bias samples
        }
        if k < 5 || (200..220).contains(&k) {
            bad |= dev::LIDAR;
        }
        inp.health &= !bad;
        // What an unhealthy device left in the frame must not matter.
        if bad & dev::ACCEL != 0 {
            inp.accel = [i16::MIN, i16::MAX, i16::MIN];
        }
        if bad & dev::GYRO != 0 {
            inp.gyro = [i16::MAX; 3];
        }
        if bad & dev::LIDAR != 0 {
            inp.lidar_cm = u16::MAX;
        }
        // Healthy, but no return.
        if k == 240 || k == 241 {
            inp.lidar_cm = (k - 240) as u16;
        }
    }

    // The reference holds a stage's outputs while its sensor is unhealthy.
    let mut est = Estimator::new(cfg);
    let mut prev = est.outputs();
    for (k, inp) in inputs.iter().enumerate() {
        est.step(inp);
        let o = est.outputs();
        if inp.health & dev::ACCEL == 0 {
            assert_eq!(
                (o.acc_cal, o.acc_f, o.pos, o.vel, o.p_diag),
                (prev.acc_cal, prev.acc_f, prev.pos, prev.vel, prev.p_diag),
                "step {k}"
            );
        }
        if inp.health & dev::LIDAR == 0 || inp.lidar_cm <= 1 {
            assert_eq!(o.range_f.to_bits(), prev.range_f.to_bits(), "step {k}");
        }
        if inp.health & dev::GYRO == 0 {
            assert_eq!(o.att, prev.att, "step {k}");
        }
        if k < 5 {
            assert_eq!(o.fused_h, o.pos[2], "step {k}: no range yet, the height is the integrated one");
        }
        prev = o;
    }

    run(&cfg, &inputs, Variant::Paper).assert_ok("300 steps with health gaps, dt = 0.1");
}

// ---------------------------------------------------------------------------
// The tolerance discriminates

#[test]
fn wrong_textbook_variants_fall_outside_the_tolerance() {
    let wrong = [
        Variant::HWithoutDt,
        Variant::GravityKept,
        Variant::BWithoutHalf,
        Variant::PrefilterWithoutQ,
        Variant::GyroBiasOffByOne,
        Variant::FusionWeightsSwapped,
    ];
    for (dt, seed) in [(0.1f32, 1), (0.01, 2)] {
        let cfg = EstConfig::paper_for(dt);
        let inputs = random_inputs(300, seed, LEVEL);
        let joseph = run(&cfg, &inputs, Variant::Joseph);
        joseph.assert_ok(&format!("Joseph form, dt = {dt}"));
        for v in wrong {
            let ck = run(&cfg, &inputs, v);
            let w = ck.worst();
            println!("dt = {dt}: {v:?}: worst {}[{}] |diff|/tol = {:.3e} (step {})", w.name, w.idx, w.max_ratio, w.at);
            assert!(
                w.max_ratio > 10.0,
                "dt = {dt}: the wrong variant {v:?} stays within 10x the tolerance ({:.3e})",
                w.max_ratio
            );
        }
    }
}

// ---------------------------------------------------------------------------
// 4. The flight profile (docs/estimator.md, "flight profile"), independently
//
// A plain f64 implementation written from the profile's description, not from
// flight.c: full 2×2 matrices (A, B, Q, H) for the vertical and for each
// horizontal axis separately, nalgebra's Z-Y-X rotation and the library's
// sin/cos, the Kalman update in the Joseph form, the LIDAR table interpolated
// by a linear scan with a division per tick. The reference keeps one
// covariance for x and y, precomputed Q, its own sin/cos polynomials, a
// bisection and precomputed slopes. The two must agree within stated
// tolerances (f32 rounding over a few hundred steps, the polynomials'
// 3.7e-5 / 3.3e-4 bounds at |r| ≤ π/4, far less at the few degrees here);
// wrong variants (gravity left in, no tilt compensation, no Gauss–Markov
// decay, no bias table) fall far outside.

use nalgebra::{Matrix2, Vector2};

#[derive(Clone, Copy, Debug, PartialEq)]
enum FlightVariant {
    Right,
    GravityNotRemoved,
    NoTiltCompensation,
    NoVelocityDecay,
    NoBiasTable,
}

struct Flight {
    variant: FlightVariant,
    dt: f64,
    g: f64,
    xcal: Matrix3x4<f64>,
    acc_q: f64,
    acc_r: f64,
    table: Vec<(f64, f64)>,
    fl_q: f64,
    fl_hq: f64,
    fl_r: f64,
    gate_k2: f64,
    reinit_n: u32,
    cos_tilt: f64,
    tau: f64,
    zupt_r: f64,
    still_a2: f64,
    still_n: u32,
    still_counts: i32,
    att_tau: f64,
    p0_vel: f64,
    // state
    acc_cal: Vector3<f64>,
    acc_f: [LowPass; 3],
    gyro: GyroBias,
    att: Vector3<f64>,
    /// [h, v_z] and its covariance.
    z: Vector2<f64>,
    pz: Matrix2<f64>,
    /// [p, v] and covariance of x and of y.
    xy: [Vector2<f64>; 2],
    pxy: [Matrix2<f64>; 2],
    h_init: bool,
    rejects: u32,
    still: u32,
    prev: Option<[i16; 3]>,
}

impl Flight {
    fn new(c: &EstConfig, variant: FlightVariant) -> Self {
        let f = f64::from;
        let n = c.lidar_bias_n as usize;
        let table = (0..n).map(|i| (f(c.lidar_bias_at[i]), f(c.lidar_bias[i]))).collect();
        Flight {
            variant,
            dt: f(c.dt),
            g: G45,
            xcal: Matrix3x4::from_row_slice(&c.x.map(f)),
            acc_q: f(c.acc_f.q),
            acc_r: f(c.acc_f.r),
            table,
            fl_q: f(c.fl_acc_q),
            fl_hq: f(c.fl_hacc_q),
            fl_r: f(c.fl_range_r),
            gate_k2: f(c.fl_gate_k2),
            reinit_n: u32::from(c.fl_reinit_n),
            cos_tilt: f(c.fl_cos_tilt),
            tau: f(c.fl_vel_tau),
            zupt_r: f(c.fl_zupt_r),
            still_a2: f(c.fl_still_a2),
            still_n: u32::from(c.fl_still_n),
            still_counts: i32::from(c.fl_still_counts),
            att_tau: f(c.fl_att_tau),
            p0_vel: f(c.fl_p0_vz),
            acc_cal: Vector3::zeros(),
            acc_f: [LowPass::default(); 3],
            gyro: GyroBias::new(u32::from(c.gyro_bias_n)),
            att: Vector3::zeros(),
            z: Vector2::zeros(),
            pz: Matrix2::new(f(c.fl_range_r), 0.0, 0.0, f(c.fl_p0_vz)),
            xy: [Vector2::zeros(); 2],
            pxy: [Matrix2::new(0.0, 0.0, 0.0, f(c.kf_p0_vel)); 2],
            h_init: false,
            rejects: 0,
            still: 0,
            prev: None,
        }
    }

    /// reading − bias(reading), linear between the points, constant beyond.
    fn corrected(&self, reading: f64) -> f64 {
        if self.variant == FlightVariant::NoBiasTable || self.table.is_empty() {
            return reading;
        }
        let t = &self.table;
        let bias = if reading <= t[0].0 {
            t[0].1
        } else if reading >= t[t.len() - 1].0 {
            t[t.len() - 1].1
        } else {
            let i = t.iter().position(|p| reading < p.0).unwrap();
            let (a, b) = (t[i - 1], t[i]);
            a.1 + (reading - a.0) * (b.1 - a.1) / (b.0 - a.0)
        };
        reading - bias
    }

    /// The Kalman update with a scalar measurement y = H x + v (var r), Joseph form.
    fn update(x: &mut Vector2<f64>, p: &mut Matrix2<f64>, h: Vector2<f64>, y: f64, r: f64) {
        let s = (h.transpose() * *p * h)[(0, 0)] + r;
        let k = *p * h / s;
        *x += k * (y - (h.transpose() * *x)[(0, 0)]);
        let i_kh = Matrix2::identity() - k * h.transpose();
        *p = i_kh * *p * i_kh.transpose() + k * r * k.transpose();
    }

    fn step(&mut self, inp: &EstInput) {
        let accel_ok = inp.health & dev::ACCEL != 0;
        let (dt, g) = (self.dt, self.g);
        if accel_ok {
            let [ax, ay, az] = inp.accel.map(f64::from);
            self.acc_cal = self.xcal * Vector4::new(ax, ay, az, 1.0) * g;
            for i in 0..3 {
                self.acc_f[i].step(self.acc_q, self.acc_r, self.acc_cal[i]);
            }
        }
        let range_ok = inp.health & dev::LIDAR != 0 && inp.lidar_cm > 1;
        let range = self.corrected(f64::from(inp.lidar_cm) / 100.0);
        if inp.health & dev::GYRO != 0 {
            self.gyro.step(inp, &mut self.att, dt);
        }
        if accel_ok && self.gyro.bias.is_some() && self.acc_cal[2] > g / 2.0 {
            let k = dt / self.att_tau;
            let a = self.acc_cal;
            self.att[0] += k * (a[1] / a[2] - self.att[0]);
            self.att[1] += k * (-a[0] / a[2] - self.att[1]);
        }
        if accel_ok {
            self.motion(inp);
        }
        if range_ok {
            self.range_update(range);
        }
    }

    /// An accelerometer tick after the prefilter: still (a ZUPT) or moving
    /// (the height and x-y predictions from the world-frame acceleration).
    fn motion(&mut self, inp: &EstInput) {
        let (dt, g) = (self.dt, self.g);
        let calm = self
            .prev
            .is_some_and(|p| (0..3).all(|i| (i32::from(inp.accel[i]) - i32::from(p[i])).abs() <= self.still_counts));
        self.prev = Some(inp.accel);
        let still = calm && (self.acc_cal.norm_squared() - g * g).abs() < self.still_a2;
        self.still = if still { (self.still + 1).min(self.still_n) } else { 0 };
        if self.still >= self.still_n {
            // At rest: the velocities are zero, known to zupt_r.
            for (x, p) in [(&mut self.z, &mut self.pz)].into_iter().chain(self.xy.iter_mut().zip(self.pxy.iter_mut())) {
                x[1] = 0.0;
                p[(0, 1)] = 0.0;
                p[(1, 0)] = 0.0;
                p[(1, 1)] = self.zupt_r;
            }
            // The height keeps its process noise, (B q B^T)(0, 0) = q dt^4.
            if self.h_init {
                self.pz[(0, 0)] += self.fl_q * dt * dt * dt * dt;
            }
        } else {
            let rot = Rotation3::from_euler_angles(self.att[0], self.att[1], self.att[2]);
            let af = Vector3::new(self.acc_f[0].x, self.acc_f[1].x, self.acc_f[2].x);
            let w = rot * af;
            let gm = if self.variant == FlightVariant::NoVelocityDecay { 1.0 } else { 1.0 - dt / self.tau };
            let b = Vector2::new(dt * dt, dt);
            if self.h_init {
                let u = if self.variant == FlightVariant::GravityNotRemoved { w[2] } else { w[2] - g };
                let a = Matrix2::new(1.0, dt, 0.0, 1.0);
                self.z = a * self.z + b * u;
                self.pz = a * self.pz * a.transpose() + b * self.fl_q * b.transpose();
            }
            let a = Matrix2::new(1.0, dt * gm, 0.0, gm);
            for i in 0..2 {
                self.xy[i] = a * self.xy[i] + b * w[i];
                self.pxy[i] = a * self.pxy[i] * a.transpose() + b * self.fl_hq * b.transpose();
            }
        }
    }

    /// A valid range: the tilt-compensated height measurement, gated.
    fn range_update(&mut self, range: f64) {
        let ct =
            if self.variant == FlightVariant::NoTiltCompensation { 1.0 } else { self.att[0].cos() * self.att[1].cos() };
        if self.att[0].cos() * self.att[1].cos() >= self.cos_tilt {
            let y = range * ct;
            if !self.h_init {
                self.z = Vector2::new(y, 0.0);
                self.pz = Matrix2::new(self.fl_r, 0.0, 0.0, self.p0_vel);
                self.h_init = true;
            } else {
                let nu = y - self.z[0];
                let s = self.pz[(0, 0)] + self.fl_r;
                if nu * nu > self.gate_k2 * s {
                    self.rejects += 1;
                    if self.rejects >= self.reinit_n {
                        self.z[0] = y;
                        self.pz[(0, 0)] = self.fl_r;
                        self.pz[(0, 1)] = 0.0;
                        self.pz[(1, 0)] = 0.0;
                        self.rejects = 0;
                    }
                } else {
                    self.rejects = 0;
                    Self::update(&mut self.z, &mut self.pz, Vector2::new(1.0, 0.0), y, self.fl_r);
                }
            }
        }
    }
}

/// A flight-like input: at rest for `still` ticks (accelerometer counts
/// steady within ±1), then vibrating (±24 counts), a 2 °/s roll between
/// ticks 100 and 200, the range 120 ± 3 cm with a 40 cm step from tick 250
/// to 300 (the GVI plate) and an invalid reading every 37th tick.
fn flight_inputs(n: usize, seed: u64, still: usize) -> Vec<EstInput> {
    let mut r = TestRng(seed);
    (0..n)
        .map(|k| {
            let shake = if k < still { 1 } else { 24 };
            let roll = if (100..200).contains(&k) { 29 } else { 0 };
            let accel =
                [5 + r.int(-shake, shake), -3 + r.int(-shake, shake), 256 + r.int(-shake, shake)].map(|v| v as i16);
            let gyro = [4 + roll + r.int(-20, 20), -6 + r.int(-20, 20), 2 + r.int(-20, 20)].map(|v| v as i16);
            let plate = if (250..300).contains(&k) { 40 } else { 0 };
            let lidar_cm = if k % 37 == 36 { 1 } else { (120 - plate + r.int(-3, 3)) as u16 };
            EstInput { accel, gyro, lidar_cm, health: HEALTHY }
        })
        .collect()
}

/// Stated tolerances: height and position 2 mm, velocity 1 cm/s, attitude
/// 1e-5 rad, variances 1 % (relative) + 1e-9.
fn flight_worst(cfg: &EstConfig, inputs: &[EstInput], variant: FlightVariant) -> (f64, String) {
    let mut est = Estimator::new(*cfg);
    let mut tb = Flight::new(cfg, variant);
    let mut worst = (0.0f64, String::new());
    let mut note = |what: &str, k: usize, a: f32, b: f64, tol: f64| {
        let e = (f64::from(a) - b).abs() / tol;
        if e > worst.0 {
            worst = (e, format!("{what} at step {k}: reference {a}, textbook {b} ({e:.2} × tolerance)"));
        }
    };
    for (k, inp) in inputs.iter().enumerate() {
        est.step(inp);
        tb.step(inp);
        let o = est.outputs();
        for i in 0..3 {
            note("att", k, o.att[i], tb.att[i], 1e-5);
        }
        note("fused_h", k, o.fused_h, tb.z[0], 2e-3);
        note("vel_z", k, o.vel[2], tb.z[1], 1e-2);
        for i in 0..2 {
            note("pos_xy", k, o.pos[i], tb.xy[i][0], 2e-3);
            note("vel_xy", k, o.vel[i], tb.xy[i][1], 1e-2);
        }
        let var = |t: f64| 1e-2 * t.abs() + 1e-9;
        note("p_h", k, o.p_diag[2], tb.pz[(0, 0)], var(tb.pz[(0, 0)]));
        note("p_vz", k, o.p_diag[5], tb.pz[(1, 1)], var(tb.pz[(1, 1)]));
        note("p_x", k, o.p_diag[0], tb.pxy[0][(0, 0)], var(tb.pxy[0][(0, 0)]));
        note("p_vy", k, o.p_diag[4], tb.pxy[1][(1, 1)], var(tb.pxy[1][(1, 1)]));
    }
    worst
}

fn flight_config(dt: f32) -> EstConfig {
    let mut c = EstConfig::default_for(dt);
    c.set_lidar_bias(&[(0.385, 0.085), (0.64, 0.045), (1.03, 0.03), (1.225, 0.025), (1.815, 0.015)]).unwrap();
    c
}

#[test]
fn flight_profile_matches_its_f64_textbook() {
    for (dt, seed) in [(0.1f32, 11), (0.01, 12)] {
        let cfg = flight_config(dt);
        let (w, at) = flight_worst(&cfg, &flight_inputs(400, seed, 60), FlightVariant::Right);
        println!("dt {dt}: worst {at}");
        assert!(w <= 1.0, "dt {dt}: {at}");
    }
}

#[test]
fn wrong_flight_variants_fall_outside_the_tolerance() {
    let cfg = flight_config(0.1);
    let inputs = flight_inputs(400, 13, 60);
    for v in [
        FlightVariant::GravityNotRemoved,
        FlightVariant::NoTiltCompensation,
        FlightVariant::NoVelocityDecay,
        FlightVariant::NoBiasTable,
    ] {
        let (w, at) = flight_worst(&cfg, &inputs, v);
        println!("{v:?}: worst {at}");
        assert!(w > 2.0, "{v:?} is within 2 × tolerance: {at}");
    }
}
