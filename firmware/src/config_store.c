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
}

static uint8_t is_finite(float v)
{
    return v == v && v < 3.0e38f && v > -3.0e38f;
}

static uint8_t positive(float v)
{
    return is_finite(v) && v > 0.0f;
}

uint8_t config_valid(const poda_config_t *w)
{
    for (uint8_t i = 0; i < 12; i++)
        if (!is_finite(w->x[i]))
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
