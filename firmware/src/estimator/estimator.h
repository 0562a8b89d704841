/* The PODA estimator: portable C (no AVR headers), one file per stage,
 * mirrored function for function by the Rust reference in
 * harness/reference/src/ (same f32 operations in the same order; see
 * shared/DESIGN.md §4). Equation numbers are those of Ponte et al.,
 * Electronics 2020 ("the paper").
 *
 * Pipeline per tick (estimator.c):
 *   calib    Eq. (2): raw ADXL345 counts -> calibrated acceleration, m/s^2
 *   prefilt  1-D Kalman low-pass on each acceleration axis and the LIDAR range
 *   attitude gyro bias (mean of N samples at rest), then roll/pitch/yaw by
 *            integrating the bias-corrected rates
 *   kf6      the 6-state position/velocity Kalman filter, Eqs. (4)-(12),
 *            "paper" profile, per-axis 2x2 blocks
 *   fusion   Eq. (13): LIDAR range fused with the double-integrated height
 *   detect   obstacle / landing zone / touchdown flags with hysteresis
 */
#ifndef ESTIMATOR_H
#define ESTIMATOR_H
#include <stdint.h>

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
} kf1d_t;

/* Three 1-D low-passes with the same parameters, started together: their
 * variance and gain evolve identically (they do not depend on the data),
 * so one variance serves all three. */
typedef struct {
    float x[3];
    float p;
    uint8_t init;
} kf1d3_t;

#define EST_LIDAR_BIAS_MAX 16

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
    uint16_t fl_still_n;  /* ... for this many consecutive ticks */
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
    float fused_h;      /* m */
    uint8_t z0_set;
    uint8_t flags;
} est_state_t;

/* flags */
#define EST_FLAG_OBSTACLE 0x01u
#define EST_FLAG_LANDING_ZONE 0x02u
#define EST_FLAG_TOUCHDOWN 0x04u
#define EST_FLAG_GYRO_BIAS_READY 0x08u
#define EST_FLAG_RANGE_VALID 0x10u
#define EST_FLAG_CALIBRATING 0x20u

/* One tick's raw inputs (as in the tick frame). */
typedef struct {
    int16_t accel[3];
    int16_t gyro[3];
    uint16_t lidar_cm;
    uint8_t health; /* PODA_DEV_* bits */
} est_input_t;

#define EST_STAGES 6
/* A cycle counter for per-stage costs, or 0 where there is none. */
typedef uint32_t (*est_clock_t)(void);

/* calib.c */
void calib_default(float x[12]);
void calib_apply(const float x[12], float g, const int16_t raw[3], float out[3]);
void calib6_start(calib6_t *c, uint16_t n, uint16_t settle);
uint8_t calib6_classify(const int16_t raw[3]);
uint8_t calib6_add(calib6_t *c, const int16_t raw[3]);
uint8_t calib6_solve(const calib6_t *c, float x[12]);
/* kf1d.c */
float kf1d_gain(float *p, const kf1d_params_t *par, float floor);
void kf1d_step(kf1d_t *f, const kf1d_params_t *par, float floor, float z);
void kf1d3_step(kf1d3_t *f, const kf1d_params_t *par, float floor, const float z[3]);
/* attitude.c */
void gyro_bias_add(est_state_t *s, const int16_t raw[3], uint16_t n);
void attitude_step(est_state_t *s, const int16_t raw[3], float dt);
/* kf6.c */
void kf6_init(est_state_t *s, const est_config_t *c);
void kf6_cov_step(float p[3], float dt, float h, float r, float floor, float *k0, float *k1);
void kf6_axis_update(float *pos, float *vel, float u, float z, float dt, float half_dt2, float h, float k0, float k1);
void kf6_step(est_state_t *s, const est_config_t *c, const float acc[3]);
/* fusion.c */
float fusion_height(float z_l, float z_acc, float sigma2_lidar, float sigma2_acc);
/* detect.c */
uint8_t detect_flag(uint8_t on, float value, float threshold, float hysteresis);
uint8_t detect_step(uint8_t flags, const est_config_t *c, float range, uint8_t range_valid, float height);
/* estimator.c */
void est_config_default(est_config_t *c, float dt);
void est_init(est_state_t *s, const est_config_t *c);
void est_step(est_state_t *s, const est_config_t *c, const est_input_t *in, est_clock_t clock,
              uint16_t stage_cycles[EST_STAGES]);
#endif
