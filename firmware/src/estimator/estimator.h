/* The PODA estimator: portable C (no AVR headers), one file per stage,
 * mirrored function for function by the Rust reference in
 * harness/reference/src/ (same f32 operations in the same order; see
 * shared/DESIGN.md §4). Equation numbers are those of Ponte et al.,
 * Electronics 2020 ("the paper").
 *
 * Pipeline per tick (estimator.c):
 *   calib    Eq. (2): raw ADXL345 counts -> calibrated acceleration, m/s^2
 *   prefilt  1-D Kalman low-pass on each acceleration axis and on the LIDAR
 *            range, bias-corrected first (lidar.c)
 *   attitude gyro bias (mean of N samples at rest), then roll/pitch/yaw by
 *            integrating the bias-corrected rates
 *   kf6      paper profile: the 6-state position/velocity Kalman filter,
 *            Eqs. (4)-(12), per-axis 2x2 blocks; flight profile (the
 *            default): flight.c, height from the tilt-compensated range and
 *            the world-frame acceleration, Gauss-Markov x-y velocity, ZUPTs
 *   fusion   paper: Eq. (13), the bias-corrected LIDAR reading fused with the
 *            double-integrated height; flight: the flight filter's height
 *   detect   obstacle / landing zone / touchdown flags with hysteresis
 */
#ifndef ESTIMATOR_H
#define ESTIMATOR_H
#include <stdint.h>

/* A memo of a data-independent covariance step (the Kalman variance and
 * gain recursions depend on the covariance and the configuration only):
 * the covariance of the last two computations, bit for bit, and what they
 * gave. A step from one of those takes the stored result instead of
 * recomputing it (the same f32 values: no division, no product), which is
 * every tick once a recursion has settled on its fixed point or on a
 * two-tick cycle (f32 rounding gives either). The configuration is not in
 * the key: est_config_changed forgets every memo. */
#define EST_MEMO_KEY 3
#define EST_MEMO_VAL 5
#define EST_MEMO_SLOTS 2
typedef struct {
    uint32_t key[EST_MEMO_SLOTS][EST_MEMO_KEY]; /* bit patterns */
    float val[EST_MEMO_SLOTS][EST_MEMO_VAL];
    uint8_t set;  /* bit i: slot i holds a result */
    uint8_t next; /* the slot the next result goes to */
} est_memo_t;

/* Float comparisons on the bit patterns (finite, non-NaN operands, which
 * DESIGN.md §4 guarantees): IEEE-754 single floats of one sign order as
 * their patterns do as integers, so these give exactly the float
 * comparison's result at the cost of an integer compare instead of a
 * libgcc call. */
static inline int32_t est_ibits(float f)
{
    union {
        float f;
        int32_t i;
    } v;
    v.f = f;
    return v.i;
}
/* a < b where a > 0 or b > 0, neither NaN (a negative value, -0
 * included, has a negative pattern, below every positive one) */
static inline uint8_t est_lt_pos(float a, float b)
{
    return est_ibits(a) < est_ibits(b);
}
/* a > b, on the same terms */
static inline uint8_t est_gt_pos(float a, float b)
{
    return est_ibits(a) > est_ibits(b);
}
/* |a| < b for b >= 0 */
static inline uint8_t est_abs_lt(float a, float b)
{
    return (est_ibits(a) & 0x7FFFFFFFL) < est_ibits(b);
}

/* Parameters of one 1-D Kalman low-pass (random-walk state, Sections 2.2, 2.5). */
typedef struct {
    float q; /* process noise variance per step */
    float r; /* measurement noise variance */
} kf1d_params_t;

/* One 1-D Kalman low-pass. */
typedef struct {
    float x;
    float p;
    uint8_t init;
    est_memo_t memo; /* kf1d_gain's */
} kf1d_t;

/* Three 1-D low-passes with the same parameters, started together: their
 * variance and gain evolve identically (they do not depend on the data),
 * so one variance serves all three. */
typedef struct {
    float x[3];
    float p;
    uint8_t init;
    est_memo_t memo; /* kf1d_gain's */
} kf1d3_t;

#define EST_LIDAR_BIAS_MAX 16

/* ITG-3205 at FS_SEL = 3: 14.375 counts per deg/s; in rad/s per count:
 * (pi / 180) / 14.375. */
#define GYRO_RAD_PER_COUNT 1.2141421e-3f

/* Everything the estimator is configured with (sent in the config frame). */
typedef struct {
    float x[12];          /* Eq. (2) matrix X, row-major 3x4: raw counts -> g */
    float g;              /* 9.8066 m/s^2 (g at 45 deg latitude, Section 2.3) */
    float dt;             /* tick period, s */
    kf1d_params_t acc_f;  /* acceleration pre-filter, (m/s^2)^2 */
    kf1d_params_t range_f;/* LIDAR range pre-filter, m^2 */
    float kf_r;           /* Eq. (12): R = kf_r * I, m^2/s^4 (0.80) */
    float kf_p0_pos;      /* initial position variance, m^2 */
    float kf_p0_vel;      /* initial velocity variance, m^2/s^2 */
    float var_floor;      /* lower bound of every variance (keeps them normal) */
    float sigma2_lidar;   /* Eq. (13) sigma_L^2, m^2 */
    float sigma2_acc;     /* Eq. (13) sigma_acc^2, m^2 */
    float obstacle_m;     /* range below this: obstacle */
    float landing_m;      /* fused height below this: landing zone reached */
    float touchdown_m;    /* fused height below this: touchdown */
    float hysteresis_m;   /* a flag clears only above threshold + this */
    uint16_t gyro_bias_n; /* samples averaged for the gyro bias */
    uint8_t profile;      /* EST_PROFILE_PAPER or EST_PROFILE_FLIGHT */
    uint8_t lidar_bias_n; /* points in the LIDAR bias table (0: no correction) */
    float lidar_bias_at[EST_LIDAR_BIAS_MAX]; /* readings, m, strictly increasing */
    float lidar_bias[EST_LIDAR_BIAS_MAX];    /* reading - true range at each, m */
    /* flight profile (flight.c) */
    float fl_acc_q;       /* vertical acceleration noise variance, m^2/s^4 */
    float fl_hacc_q;      /* horizontal acceleration noise variance, m^2/s^4 */
    float fl_range_r;     /* tilt-compensated LIDAR height variance, m^2 */
    float fl_gate_k2;     /* innovation gate on nu^2 / S */
    uint16_t fl_reinit_n; /* consecutive rejections before the height re-initialises */
    float fl_cos_tilt;    /* cos of the largest tilt at which the range is used */
    float fl_vel_tau;     /* horizontal Gauss-Markov velocity correlation time, s */
    float fl_zupt_r;      /* zero-velocity update variance, m^2/s^2 */
    float fl_still_a2;    /* still: | |a|^2 - g^2 | below this, m^2/s^4 ... */
    uint16_t fl_still_n;  /* ... for this many consecutive ticks ... */
    uint16_t fl_still_counts; /* ... no raw accelerometer axis changing by more than this */
    float fl_att_tau;     /* roll/pitch correction towards gravity, time constant, s */
    float fl_p0_vz;       /* vertical velocity variance at the first range, m^2/s^2 */
    /* derived from the fields above by est_config_derive (not on the wire) */
    float fl_gm;          /* 1 - dt / fl_vel_tau */
    float fl_gm2;         /* fl_gm^2 */
    float fl_dtgm;        /* dt * fl_gm */
    float fl_qz[3];       /* vertical Q = fl_acc_q G G^T, G = [dt^2; dt] */
    float fl_qxy[3];      /* horizontal Q = fl_hacc_q G G^T, G = [dt^2; dt] */
    float fl_g2;          /* g^2 */
    float fl_att_k;       /* dt / fl_att_tau */
    float fl_att_1mk;     /* 1 - fl_att_k */
    float fl_half_g;      /* g / 2: the correction needs an upright vehicle */
    float obstacle_clear_m;  /* obstacle_m + hysteresis_m: OBSTACLE clears above (detect.c) */
    float landing_clear_m;   /* landing_m + hysteresis_m */
    float touchdown_clear_m; /* touchdown_m + hysteresis_m */
    float hysteresis2;       /* hysteresis_m^2: the flight height is known while P_hh is below */
    float gyro_k_dt;      /* rad per gyro count per tick (attitude.c) */
    float xg[12];         /* g X: Eq. (2) in m/s^2 (calib_apply) */
    float lidar_slope[EST_LIDAR_BIAS_MAX]; /* bias slope into point i (lidar.c) */
} est_config_t;

#define EST_PROFILE_PAPER 0u
#define EST_PROFILE_FLIGHT 1u

/* Six-position accelerometer calibration (Section 2.3, Eq. (3)). */
#define CAL6_POSITIONS 6
typedef struct {
    int32_t sum[CAL6_POSITIONS][3];
    uint16_t count[CAL6_POSITIONS];
    uint16_t n;      /* samples to average per position */
    uint16_t settle; /* consecutive samples in one orientation before collecting */
    uint16_t stable;
    uint8_t last_pos;
    uint8_t active;
} calib6_t;

/* State carried from tick to tick. */
typedef struct {
    float acc_cal[3];   /* calibrated acceleration, m/s^2 */
    kf1d3_t acc_f;
    kf1d_t range_f;
    int32_t gyro_sum[3];
    uint16_t gyro_n;
    float gyro_bias[3]; /* counts */
    float att[3];       /* roll, pitch, yaw, rad */
    float pos[3];       /* m */
    float vel[3];       /* m/s */
    float p[3];         /* the per-axis covariance [pp pv; pv vv], shared by the three axes */
    float z0;           /* first valid range: the height the integration starts from */
    float range_c;      /* the last valid range, bias-corrected (Eq. 13's z_L), m */
    float fused_h;      /* m */
    uint8_t z0_set;
    uint8_t flags;
    /* flight profile (flight.c); pos[2], vel[2] are its height and vertical velocity */
    float fl_pz[3];      /* vertical covariance {hh, hv, vv} */
    float fl_pxy[3];     /* horizontal covariance, shared by x and y */
    uint16_t fl_rejects; /* ranges rejected in a row */
    uint16_t fl_unaided; /* ticks since the height last took a range (saturates) */
    uint16_t fl_still;   /* still ticks in a row (saturates at fl_still_n) */
    uint8_t fl_h_init;   /* the height has started from a range */
    int16_t fl_prev_accel[3]; /* last tick's raw accelerometer counts */
    uint8_t fl_prev_set;
    est_memo_t fl_pz_pred; /* the vertical covariance prediction's memo */
    est_memo_t fl_pz_upd;  /* the vertical range update's (gain and covariance) */
    float fl_pxy_inc;      /* the horizontal prediction's pp increment, once ... */
    uint8_t fl_pxy_fixed;  /* ... its velocity terms are at their fixed point (a memo) */
    /* the raw sample acc_cal was calibrated from (a memo: est_step) */
    int16_t cal_raw[3];
    uint8_t cal_raw_set;
} est_state_t;

/* flags: the PODA_EST_* bits of poda_proto.h (generated from harness/proto,
 * as poda_proto::est on the Rust side) */

/* One tick's raw inputs (as in the tick frame). */
typedef struct {
    int16_t accel[3];
    int16_t gyro[3];
    uint16_t lidar_cm;
    uint8_t health; /* PODA_DEV_* bits */
} est_input_t;

#define EST_STAGES 6
/* A cycle counter for per-stage costs (its low 16 bits: a stage takes
 * fewer cycles, and stage_cycles[] are 16-bit), or 0 where there is none. */
typedef uint16_t (*est_clock_t)(void);

/* calib.c */
void calib_default(float x[12]);
void calib_apply(const float xg[12], const int16_t raw[3], float out[3]);
void calib6_start(calib6_t *c, uint16_t n, uint16_t settle);
uint8_t calib6_classify(const int16_t raw[3]);
uint8_t calib6_add(calib6_t *c, const int16_t raw[3]);
uint8_t calib6_solve(const calib6_t *c, float x[12]);
/* estimator.c */
const float *est_memo_find(const est_memo_t *m, const float key[EST_MEMO_KEY]);
float *est_memo_claim(est_memo_t *m, const float key[EST_MEMO_KEY]);
const float *est_memo_find1(const est_memo_t *m, float key);
float *est_memo_claim1(est_memo_t *m, float key);
void est_config_changed(est_state_t *s);
/* kf1d.c */
float kf1d_gain(float *p, const kf1d_params_t *par, float floor, est_memo_t *m);
void kf1d_step(kf1d_t *f, const kf1d_params_t *par, float floor, float z);
void kf1d3_step(kf1d3_t *f, const kf1d_params_t *par, float floor, const float z[3]);
/* attitude.c */
void gyro_bias_add(est_state_t *s, const int16_t raw[3], uint16_t n);
void attitude_step(est_state_t *s, const int16_t raw[3], float k_dt);
/* kf6.c */
void kf6_init(est_state_t *s, const est_config_t *c);
void kf6_cov_step(float p[3], float dt, float h, float r, float floor, float *k0, float *k1);
void kf6_axis_update(float *pos, float *vel, float u, float z, float dt, float half_dt2, float h, float k0, float k1);
void kf6_step(est_state_t *s, const est_config_t *c, const float acc[3]);
/* lidar.c */
float lidar_correct(const est_config_t *c, float reading);
void lidar_slopes(est_config_t *c);
/* trig.c */
void trig_sincos(float x, float *s, float *c);
/* flight.c */
void flight_init(est_state_t *s, const est_config_t *c);
void flight_rotate(const float sc[6], const float a[3], float w[3]);
float flight_cov_predict(float p[3], float b, float a, float a2, const float q[3], float floor);
void flight_cov_predict_xy(est_state_t *s, const est_config_t *c);
void flight_cov_predict_cv(float p[3], float dt, const float q[3], float floor);
void flight_cov_predict_cv_memo(est_memo_t *m, float p[3], float dt, const float q[3], float floor);
void flight_q(float q, float dt, float g0, float out[3]);
void flight_pos_gain(float p[3], float sv, float r, float floor, float k[2]);
void flight_pos_update(float *pos, float *vel, const float k[2], float nu);
void flight_zupt(est_state_t *s, const est_config_t *c);
uint8_t flight_range(est_state_t *s, const est_config_t *c, float range, float cos_tilt);
uint8_t flight_unaided(const est_state_t *s, const est_config_t *c);
void flight_tilt(est_state_t *s, const est_config_t *c);
uint8_t flight_calm(est_state_t *s, const int16_t raw[3], uint16_t counts);
void flight_step(est_state_t *s, const est_config_t *c, const int16_t raw[3], uint8_t accel_ok, uint8_t range_ok,
                 float range);
/* fusion.c */
float fusion_height(float z_l, float z_acc, float sigma2_lidar, float sigma2_acc);
/* detect.c */
uint8_t detect_flag(uint8_t on, float value, float threshold, float clear);
uint8_t detect_step(uint8_t flags, const est_config_t *c, float range, uint8_t range_valid, float height,
                    uint8_t height_ok);
/* estimator.c */
void est_config_default(est_config_t *c, float dt);
void est_config_derive(est_config_t *c);
void est_init(est_state_t *s, const est_config_t *c);
void est_step(est_state_t *s, const est_config_t *c, const est_input_t *in, est_clock_t clock,
              uint16_t stage_cycles[EST_STAGES]);
void est_p_diag(const est_state_t *s, const est_config_t *c, float out[6]);
#endif
