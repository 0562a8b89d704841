/* One estimator step over a tick's raw inputs, stage by stage. A stage
 * whose sensor was not healthy this tick holds its previous output. */
#include "estimator/estimator.h"
#include "poda_proto.h"
#include <string.h>

/* estimator.h's constants are those of the generated protocol header
 * (poda_proto.h, from harness/proto): a hand edit of either fails here. */
_Static_assert(EST_PROFILE_PAPER == PODA_PROFILE_PAPER, "EST_PROFILE_PAPER is PODA_PROFILE_PAPER");
_Static_assert(EST_PROFILE_FLIGHT == PODA_PROFILE_FLIGHT, "EST_PROFILE_FLIGHT is PODA_PROFILE_FLIGHT");
_Static_assert(EST_LIDAR_BIAS_MAX == PODA_LIDAR_BIAS_MAX, "EST_LIDAR_BIAS_MAX is PODA_LIDAR_BIAS_MAX");
_Static_assert(EST_STAGES == PODA_STAGE_DETECT + 1, "one cycle counter per PODA_STAGE_*");

void est_config_default(est_config_t *c, float dt)
{
    calib_default(c->x);
    c->g = 9.8066f;
    c->dt = dt;
    c->acc_f.q = 0.02f;
    c->acc_f.r = 0.8f;
    c->range_f.q = 1.0e-5f;
    c->range_f.r = 1.69e-4f;
    c->kf_r = 0.8f;
    c->kf_p0_pos = 1.0f;
    c->kf_p0_vel = 1.0f;
    c->var_floor = 1.0e-12f;
    c->sigma2_lidar = 1.69e-4f;
    c->sigma2_acc = 1.0e-4f;
    c->obstacle_m = 0.5f;
    c->landing_m = 0.3f;
    c->touchdown_m = 0.05f;
    c->hysteresis_m = 0.05f;
    c->gyro_bias_n = 50;
    c->profile = EST_PROFILE_FLIGHT;
    c->lidar_bias_n = 0;
    for (uint8_t i = 0; i < EST_LIDAR_BIAS_MAX; i++) {
        c->lidar_bias_at[i] = 0.0f;
        c->lidar_bias[i] = 0.0f;
    }
    c->fl_acc_q = 0.32f;
    c->fl_hacc_q = 0.32f;
    c->fl_range_r = 4.0e-4f;
    c->fl_gate_k2 = 25.0f;
    /* 0.02 s of readings, at least one: at 10 Hz the reading that shows a
     * step in the surface (the GVI plate's edge) is measured just before
     * its tick (PRE_TICK_MS), and the height restarts on it */
    c->fl_reinit_n = (uint16_t)(0.02f / dt + 0.5f);
    if (c->fl_reinit_n < 1)
        c->fl_reinit_n = 1;
    c->fl_cos_tilt = 0.70710677f;
    c->fl_vel_tau = 1.0f;
    c->fl_zupt_r = 1.0e-4f;
    c->fl_still_a2 = 2.5f;
    c->fl_still_n = (uint16_t)(0.5f / dt + 0.5f);
    c->fl_still_counts = 6;
    c->fl_att_tau = 5.0f;
    c->fl_p0_vz = 0.01f;
    est_config_derive(c);
}

/* The flight profile's constants, computed once per configuration. */
void est_config_derive(est_config_t *c)
{
    float dt = c->dt;
    c->fl_gm = 1.0f - dt / c->fl_vel_tau;
    c->fl_gm2 = c->fl_gm * c->fl_gm;
    c->fl_dtgm = dt * c->fl_gm;
    flight_q(c->fl_acc_q, dt, dt * dt, c->fl_qz);
    flight_q(c->fl_hacc_q, dt, dt * dt, c->fl_qxy);
    c->fl_g2 = c->g * c->g;
    c->fl_att_k = dt / c->fl_att_tau;
    c->fl_att_1mk = 1.0f - c->fl_att_k;
    c->fl_half_g = 0.5f * c->g;
    c->obstacle_clear_m = c->obstacle_m + c->hysteresis_m;
    c->landing_clear_m = c->landing_m + c->hysteresis_m;
    c->touchdown_clear_m = c->touchdown_m + c->hysteresis_m;
    c->hysteresis2 = c->hysteresis_m * c->hysteresis_m;
    c->gyro_k_dt = GYRO_RAD_PER_COUNT * dt;
    for (uint8_t i = 0; i < 12; i++)
        c->xg[i] = c->x[i] * c->g;
    lidar_slopes(c);
}

void est_init(est_state_t *s, const est_config_t *c)
{
    uint8_t *b = (uint8_t *)s;
    for (uint16_t i = 0; i < sizeof *s; i++)
        b[i] = 0;
    kf6_init(s, c);
    flight_init(s, c);
}

/* The result stored for exactly this covariance (bit patterns compared
 * as 32-bit words: no float comparison, -0 is not 0), or 0. Slot 0 first,
 * then slot 1 (a key is never in both: it is stored only after a miss).
 * The words written out, not memcmp and memcpy: 150 cycles less on a tick
 * whose memos miss, 240 on the average tick (avr-libc's byte loops take
 * about 8 cycles a byte, a word compare here fails on its first byte). */
_Static_assert(EST_MEMO_SLOTS == 2, "est_memo_find and est_memo_claim know two slots");
_Static_assert(sizeof(((est_memo_t *)0)->key[0]) == EST_MEMO_KEY * sizeof(float), "a key is the floats' bytes");
static inline uint8_t memo_key_eq(const uint32_t k[EST_MEMO_KEY], const float key[EST_MEMO_KEY])
{
    return k[0] == (uint32_t)est_ibits(key[0]) && k[1] == (uint32_t)est_ibits(key[1]) &&
           k[2] == (uint32_t)est_ibits(key[2]);
}

const float *est_memo_find(const est_memo_t *m, const float key[EST_MEMO_KEY])
{
    uint8_t set = m->set;
    if ((set & 1u) && memo_key_eq(m->key[0], key))
        return m->val[0];
    if ((set & 2u) && memo_key_eq(m->key[1], key))
        return m->val[1];
    return 0;
}

/* The same for a key of one float (the others zero: est_memo_claim1). */
const float *est_memo_find1(const est_memo_t *m, float key)
{
    uint32_t k = (uint32_t)est_ibits(key);
    uint8_t set = m->set;
    if ((set & 1u) && m->key[0][0] == k)
        return m->val[0];
    if ((set & 2u) && m->key[1][0] == k)
        return m->val[1];
    return 0;
}

/* Takes the older slot for a result about to be computed from key: the
 * key goes in now (its floats may be overwritten by that computation),
 * and the caller writes what it computes into the returned values (nothing
 * reads the memo in between). Only the values a caller uses are written:
 * no result array built and copied. */
float *est_memo_claim(est_memo_t *m, const float key[EST_MEMO_KEY])
{
    uint8_t j = m->next;
    uint32_t *k = m->key[j];
    for (uint8_t i = 0; i < EST_MEMO_KEY; i++)
        k[i] = (uint32_t)est_ibits(key[i]);
    m->set |= (uint8_t)(j ? 2u : 1u);
    m->next = (uint8_t)(j ^ 1u);
    return m->val[j];
}

/* est_memo_claim for a key of one float: a memo used only through
 * est_memo_find1 and this, whose other key words stay zero. */
float *est_memo_claim1(est_memo_t *m, float key)
{
    float k[EST_MEMO_KEY] = {key, 0.0f, 0.0f};
    return est_memo_claim(m, k);
}

/* A new configuration (SetConfig, a new X): the memos and acc_cal's raw
 * sample were computed with the old one. */
void est_config_changed(est_state_t *s)
{
    s->acc_f.memo.set = 0;
    s->range_f.memo.set = 0;
    s->fl_pz_pred.set = 0;
    s->fl_pz_upd.set = 0;
    s->fl_pxy_fixed = 0;
    s->cal_raw_set = 0;
}

static uint16_t no_clock(void)
{
    return 0;
}

/* Stage 6 of est_step: the detection flags and the status bits.
 * The height is known under the paper profile always (Eq. 13 as
 * written), under the flight profile while its standard deviation is
 * within the hysteresis band (P_hh < hysteresis^2): with the LIDAR
 * blind (turned away from the floor, out of range) the dead-reckoned
 * height soon is not, and raises no landing flag; and while the last
 * range was not rejected by the gate (fl_rejects == 0): a range that far
 * from the height (the edge of a step such as the GVI plate, until the
 * height restarts from it, or an outlier) puts the height in doubt. */
static void est_flags_step(est_state_t *s, const est_config_t *c, uint8_t range_ok)
{
    uint8_t height_ok = c->profile == EST_PROFILE_PAPER ||
                        (s->fl_h_init && s->fl_rejects == 0 && est_lt_pos(s->fl_pz[0], c->hysteresis2));
    uint8_t flags = detect_step(s->flags, c, s->range_f.x, s->range_f.init, s->fused_h, height_ok);
    flags &= (uint8_t)~(PODA_EST_GYRO_BIAS_READY | PODA_EST_RANGE_VALID);
    if (s->gyro_n >= c->gyro_bias_n)
        flags |= PODA_EST_GYRO_BIAS_READY;
    if (range_ok)
        flags |= PODA_EST_RANGE_VALID;
    s->flags = flags;
}

void est_step(est_state_t *s, const est_config_t *c, const est_input_t *in, est_clock_t clock,
              uint16_t stage_cycles[EST_STAGES])
{
    if (!clock)
        clock = no_clock;
    uint16_t t0 = clock(), t1;

    /* 1. calibration, Eq. (2), of a raw sample other than the one acc_cal
     *    came from: where the tick is faster than the accelerometer's
     *    100 Hz (TICK_HZ = 250), the same sample is read two or three
     *    times, and Eq. (2) would give the same acc_cal (X is part of the
     *    configuration: est_config_changed forgets the sample) */
    if ((in->health & PODA_DEV_ACCEL) &&
        (!s->cal_raw_set || s->cal_raw[0] != in->accel[0] || s->cal_raw[1] != in->accel[1] ||
         s->cal_raw[2] != in->accel[2])) {
        calib_apply(c->xg, in->accel, s->acc_cal);
        for (uint8_t i = 0; i < 3; i++)
            s->cal_raw[i] = in->accel[i];
        s->cal_raw_set = 1;
    }
    t1 = clock();
    stage_cycles[0] = (uint16_t)(t1 - t0);
    t0 = t1;

    /* 2. pre-filters: each acceleration axis, and the range in metres */
    if (in->health & PODA_DEV_ACCEL)
        kf1d3_step(&s->acc_f, &c->acc_f, c->var_floor, s->acc_cal);
    uint8_t range_ok = (in->health & PODA_DEV_LIDAR) && in->lidar_cm > 1;
    if (range_ok) {
        float z = lidar_correct(c, (float)in->lidar_cm * 0.01f);
        s->range_c = z;
        kf1d_step(&s->range_f, &c->range_f, c->var_floor, z);
        if (!s->z0_set) {
            s->z0 = z;
            s->z0_set = 1;
        }
    }
    t1 = clock();
    stage_cycles[1] = (uint16_t)(t1 - t0);
    t0 = t1;

    /* 3. gyro bias, then attitude */
    if (in->health & PODA_DEV_GYRO) {
        if (s->gyro_n < c->gyro_bias_n)
            gyro_bias_add(s, in->gyro, c->gyro_bias_n);
        else
            attitude_step(s, in->gyro, c->gyro_k_dt);
    }
    t1 = clock();
    stage_cycles[2] = (uint16_t)(t1 - t0);
    t0 = t1;

    /* 4. paper: position/velocity KF, Eqs. (7)-(11), on the pre-filtered
     *    accelerations; flight: flight.c on the calibrated ones */
    if (c->profile == EST_PROFILE_PAPER) {
        if (in->health & PODA_DEV_ACCEL)
            kf6_step(s, c, s->acc_f.x);
    } else {
        flight_step(s, c, in->accel, (in->health & PODA_DEV_ACCEL) != 0, range_ok, s->range_c);
    }
    t1 = clock();
    stage_cycles[3] = (uint16_t)(t1 - t0);
    t0 = t1;

    /* 5. paper: height fusion, Eq. (13), z_L the bias-corrected reading, the
     *    double-integrated height starting at the first valid range;
     *    flight: the filter's height */
    if (c->profile == EST_PROFILE_PAPER) {
        float z_acc = s->z0 + s->pos[2];
        s->fused_h = s->z0_set ? fusion_height(s->range_c, z_acc, c->sigma2_lidar, c->sigma2_acc) : z_acc;
    } else {
        s->fused_h = s->pos[2];
    }
    t1 = clock();
    stage_cycles[4] = (uint16_t)(t1 - t0);
    t0 = t1;

    /* 6. detection */
    est_flags_step(s, c, range_ok);
    t1 = clock();
    stage_cycles[5] = (uint16_t)(t1 - t0);
}

/* The tick frame's p_diag: position variances x, y, z, then velocity. */
void est_p_diag(const est_state_t *s, const est_config_t *c, float out[6])
{
    if (c->profile == EST_PROFILE_PAPER) {
        for (uint8_t i = 0; i < 3; i++) {
            out[i] = s->p[0];
            out[3 + i] = s->p[2];
        }
    } else {
        out[0] = s->fl_pxy[0];
        out[1] = s->fl_pxy[0];
        out[2] = s->fl_pz[0];
        out[3] = s->fl_pxy[2];
        out[4] = s->fl_pxy[2];
        out[5] = s->fl_pz[2];
    }
}
