#include "config_store.h"
#include "telemetry.h"
#include <avr/eeprom.h>

/* EEPROM layout (fixed addresses, so a host can write and read an image:
 * harness/runner/src/eeprom.rs): the X record at 0x000, the LiDAR bias
 * record at 0x040. Each is a magic, the data and a CRC-16 of the data. */
#define EE_MAGIC 0x5850u /* "PX" */
typedef struct __attribute__((packed)) {
    uint16_t magic;
    float x[12];
    uint16_t crc;
} ee_record_t;

#define EE_X_ADDR ((ee_record_t *)0x000)

#define EE_LIDAR_MAGIC 0x424Cu /* "LB" */
typedef struct __attribute__((packed)) {
    uint16_t magic;
    uint8_t n;
    float at[EST_LIDAR_BIAS_MAX];
    float bias[EST_LIDAR_BIAS_MAX];
    uint16_t crc;
} ee_lidar_t;

#define EE_LIDAR_ADDR ((ee_lidar_t *)0x040)
_Static_assert(sizeof(ee_record_t) <= 0x040, "the X record ends before the LIDAR record");
_Static_assert(sizeof(ee_lidar_t) == 2 + 1 + 2 * 4 * 16 + 2, "LIDAR record layout (harness/runner/src/eeprom.rs)");

void config_to_wire(const est_config_t *c, uint32_t effective_seq, uint8_t source, poda_config_t *w)
{
    w->effective_seq = effective_seq;
    w->source = source;
    for (uint8_t i = 0; i < 12; i++)
        w->x[i] = c->x[i];
    w->g = c->g;
    w->dt = c->dt;
    w->acc_q = c->acc_f.q;
    w->acc_r = c->acc_f.r;
    w->range_q = c->range_f.q;
    w->range_r = c->range_f.r;
    w->kf_r = c->kf_r;
    w->kf_p0_pos = c->kf_p0_pos;
    w->kf_p0_vel = c->kf_p0_vel;
    w->var_floor = c->var_floor;
    w->sigma2_lidar = c->sigma2_lidar;
    w->sigma2_acc = c->sigma2_acc;
    w->obstacle_m = c->obstacle_m;
    w->landing_m = c->landing_m;
    w->touchdown_m = c->touchdown_m;
    w->hysteresis_m = c->hysteresis_m;
    w->gyro_bias_n = c->gyro_bias_n;
    w->profile = c->profile;
    w->lidar_bias_n = c->lidar_bias_n;
    for (uint8_t i = 0; i < EST_LIDAR_BIAS_MAX; i++) {
        w->lidar_bias_at_m[i] = c->lidar_bias_at[i];
        w->lidar_bias_m[i] = c->lidar_bias[i];
    }
    w->fl_acc_q = c->fl_acc_q;
    w->fl_hacc_q = c->fl_hacc_q;
    w->fl_range_r = c->fl_range_r;
    w->fl_gate_k2 = c->fl_gate_k2;
    w->fl_reinit_n = c->fl_reinit_n;
    w->fl_cos_tilt = c->fl_cos_tilt;
    w->fl_vel_tau = c->fl_vel_tau;
    w->fl_zupt_r = c->fl_zupt_r;
    w->fl_still_a2 = c->fl_still_a2;
    w->fl_still_n = c->fl_still_n;
    w->fl_still_counts = c->fl_still_counts;
    w->fl_att_tau = c->fl_att_tau;
    w->fl_p0_vz = c->fl_p0_vz;
}

void config_from_wire(const poda_config_t *w, est_config_t *c)
{
    for (uint8_t i = 0; i < 12; i++)
        c->x[i] = w->x[i];
    c->g = w->g;
    c->dt = w->dt;
    c->acc_f.q = w->acc_q;
    c->acc_f.r = w->acc_r;
    c->range_f.q = w->range_q;
    c->range_f.r = w->range_r;
    c->kf_r = w->kf_r;
    c->kf_p0_pos = w->kf_p0_pos;
    c->kf_p0_vel = w->kf_p0_vel;
    c->var_floor = w->var_floor;
    c->sigma2_lidar = w->sigma2_lidar;
    c->sigma2_acc = w->sigma2_acc;
    c->obstacle_m = w->obstacle_m;
    c->landing_m = w->landing_m;
    c->touchdown_m = w->touchdown_m;
    c->hysteresis_m = w->hysteresis_m;
    c->gyro_bias_n = w->gyro_bias_n;
    c->profile = w->profile;
    c->lidar_bias_n = w->lidar_bias_n;
    for (uint8_t i = 0; i < EST_LIDAR_BIAS_MAX; i++) {
        c->lidar_bias_at[i] = w->lidar_bias_at_m[i];
        c->lidar_bias[i] = w->lidar_bias_m[i];
    }
    c->fl_acc_q = w->fl_acc_q;
    c->fl_hacc_q = w->fl_hacc_q;
    c->fl_range_r = w->fl_range_r;
    c->fl_gate_k2 = w->fl_gate_k2;
    c->fl_reinit_n = w->fl_reinit_n;
    c->fl_cos_tilt = w->fl_cos_tilt;
    c->fl_vel_tau = w->fl_vel_tau;
    c->fl_zupt_r = w->fl_zupt_r;
    c->fl_still_a2 = w->fl_still_a2;
    c->fl_still_n = w->fl_still_n;
    c->fl_still_counts = w->fl_still_counts;
    c->fl_att_tau = w->fl_att_tau;
    c->fl_p0_vz = w->fl_p0_vz;
    est_config_derive(c);
}

static uint8_t is_finite(float v)
{
    return v == v && v < 3.0e38f && v > -3.0e38f;
}

static uint8_t positive(float v)
{
    return is_finite(v) && v > 0.0f;
}

/* The LIDAR bias table: at most 16 points, finite, readings strictly
 * increasing by at least 1 mm (every interpolation interval has a width
 * that keeps the division normal) and biases within +-10 m. */
static uint8_t lidar_table_valid(const poda_config_t *w)
{
    if (w->lidar_bias_n > PODA_LIDAR_BIAS_MAX)
        return 0;
    for (uint8_t i = 0; i < w->lidar_bias_n; i++) {
        float at = w->lidar_bias_at_m[i], b = w->lidar_bias_m[i];
        if (!is_finite(at) || !(at > -1.0e4f && at < 1.0e4f) || !(b > -10.0f && b < 10.0f))
            return 0;
        if (i > 0 && !(at - w->lidar_bias_at_m[i - 1] >= 1.0e-3f))
            return 0;
    }
    return 1;
}

/* The flight profile's parameters: variances, gate and time constant
 * positive, the Gauss-Markov factor 1 - dt/tau in [0, 1), cos(tilt) in
 * (0, 1], counts at least 1, the stillness band not negative. */
static uint8_t flight_valid(const poda_config_t *w)
{
    return positive(w->fl_acc_q) && positive(w->fl_hacc_q) && positive(w->fl_range_r) && positive(w->fl_gate_k2) &&
           w->fl_reinit_n > 0 && positive(w->fl_cos_tilt) && w->fl_cos_tilt <= 1.0f && positive(w->fl_vel_tau) &&
           positive(w->dt) && w->fl_vel_tau >= w->dt && positive(w->fl_zupt_r) && is_finite(w->fl_still_a2) &&
           w->fl_still_a2 >= 0.0f && w->fl_still_n > 0 && positive(w->fl_att_tau) && w->fl_att_tau >= w->dt &&
           positive(w->fl_p0_vz);
}

uint8_t config_valid(const poda_config_t *w)
{
    for (uint8_t i = 0; i < 12; i++)
        if (!is_finite(w->x[i]))
            return 0;
    if (w->profile > PODA_PROFILE_FLIGHT || !lidar_table_valid(w) || !flight_valid(w))
        return 0;
    return positive(w->g) && positive(w->dt) && is_finite(w->acc_q) && w->acc_q >= 0.0f && positive(w->acc_r) &&
           is_finite(w->range_q) && w->range_q >= 0.0f && positive(w->range_r) && positive(w->kf_r) &&
           positive(w->kf_p0_pos) && positive(w->kf_p0_vel) && positive(w->var_floor) &&
           positive(w->sigma2_lidar) && positive(w->sigma2_acc) && is_finite(w->obstacle_m) && is_finite(w->landing_m) &&
           is_finite(w->touchdown_m) && is_finite(w->hysteresis_m) && w->hysteresis_m >= 0.0f && w->gyro_bias_n > 0;
}

uint8_t config_load_x(float x[12])
{
    ee_record_t r;
    eeprom_read_block(&r, EE_X_ADDR, sizeof r);
    if (r.magic != EE_MAGIC || crc16_ccitt((const uint8_t *)r.x, sizeof r.x, 0xFFFFu) != r.crc)
        return 0;
    for (uint8_t i = 0; i < 12; i++)
        x[i] = r.x[i];
    return 1;
}

void config_store_x(const float x[12])
{
    ee_record_t r;
    r.magic = EE_MAGIC;
    for (uint8_t i = 0; i < 12; i++)
        r.x[i] = x[i];
    r.crc = crc16_ccitt((const uint8_t *)r.x, sizeof r.x, 0xFFFFu);
    eeprom_update_block(&r, EE_X_ADDR, sizeof r);
}

/* The CRC of a LIDAR record covers n and both arrays (the bytes between
 * the magic and the CRC). */
static uint16_t lidar_crc(const ee_lidar_t *r)
{
    return crc16_ccitt(&r->n, (uint16_t)(sizeof *r - 4), 0xFFFFu);
}

uint8_t config_load_lidar_bias(est_config_t *c)
{
    ee_lidar_t r;
    eeprom_read_block(&r, EE_LIDAR_ADDR, sizeof r);
    if (r.magic != EE_LIDAR_MAGIC || lidar_crc(&r) != r.crc || r.n > EST_LIDAR_BIAS_MAX)
        return 0;
    /* Checked as a host's table is: a record that would not pass
     * config_valid is not used. */
    for (uint8_t i = 0; i < r.n; i++) {
        if (!is_finite(r.at[i]) || !(r.at[i] > -1.0e4f && r.at[i] < 1.0e4f) || !(r.bias[i] > -10.0f && r.bias[i] < 10.0f))
            return 0;
        if (i > 0 && !(r.at[i] - r.at[i - 1] >= 1.0e-3f))
            return 0;
    }
    c->lidar_bias_n = r.n;
    for (uint8_t i = 0; i < EST_LIDAR_BIAS_MAX; i++) {
        c->lidar_bias_at[i] = r.at[i];
        c->lidar_bias[i] = r.bias[i];
    }
    est_config_derive(c); /* the table's interpolation slopes */
    return 1;
}

void config_store_lidar_bias(const est_config_t *c)
{
    ee_lidar_t r;
    r.magic = EE_LIDAR_MAGIC;
    r.n = c->lidar_bias_n;
    for (uint8_t i = 0; i < EST_LIDAR_BIAS_MAX; i++) {
        r.at[i] = c->lidar_bias_at[i];
        r.bias[i] = c->lidar_bias[i];
    }
    r.crc = lidar_crc(&r);
    eeprom_update_block(&r, EE_LIDAR_ADDR, sizeof r);
}
