/* The State frame: see state_frame.h. */
#include "state_frame.h"
#include "config_store.h"
#include "telemetry.h"
#include <util/crc16.h>

_Static_assert(sizeof(poda_state_t) <= sizeof(poda_config_t), "telemetry_send's buffer holds the State frame");

/* CRC-16 of the configuration's wire form with the fields that say when
 * and whence zero: the same bytes for the same configuration. It is
 * computed again only after state_frame_config_changed() (main.c calls it
 * wherever the configuration changes: boot, SetConfig, a calibration's
 * result, each announced by a Config frame), with avr-libc's CRC-XMODEM
 * step (the CCITT polynomial, MSB first: from 0xFFFF, CRC-16/CCITT-FALSE,
 * telemetry.c's CRC), so the State frame costs the next tick no time:
 * sensor reads keep their instants and the estimates their values. A
 * change that forgot to say so would show on the host as a State frame
 * whose CRC is not the configuration's (the checker's ResumeConfig). */
static uint8_t config_dirty = 1;

void state_frame_config_changed(void)
{
    config_dirty = 1;
}

static uint16_t config_crc(const est_config_t *c)
{
    static uint16_t crc;
    if (!config_dirty)
        return crc;
    poda_config_t w;
    config_to_wire(c, 0, 0, &w);
    w.lidar_bias_source = 0;
    const uint8_t *b = (const uint8_t *)&w;
    crc = 0xFFFFu;
    for (uint16_t i = 0; i < sizeof w; i++)
        crc = _crc_xmodem_update(crc, b[i]);
    config_dirty = 0;
    return crc;
}

void state_frame_fill(uint32_t seq, const est_state_t *s, const est_config_t *c, const calib6_t *cal,
                      poda_state_t *w)
{
    w->seq = seq;
    w->every = (uint8_t)PODA_STATE_EVERY;
    w->config_crc = config_crc(c);
    for (uint8_t i = 0; i < 3; i++) {
        w->acc_cal[i] = s->acc_cal[i];
        w->acc_f_x[i] = s->acc_f.x[i];
        w->gyro_sum[i] = s->gyro_sum[i];
        w->gyro_bias[i] = s->gyro_bias[i];
        w->att[i] = s->att[i];
        w->pos[i] = s->pos[i];
        w->vel[i] = s->vel[i];
        w->p[i] = s->p[i];
        w->fl_pz[i] = s->fl_pz[i];
        w->fl_pxy[i] = s->fl_pxy[i];
        w->fl_prev_accel[i] = s->fl_prev_accel[i];
    }
    w->acc_f_p = s->acc_f.p;
    w->acc_f_init = s->acc_f.init;
    w->range_f_x = s->range_f.x;
    w->range_f_p = s->range_f.p;
    w->range_f_init = s->range_f.init;
    w->gyro_n = s->gyro_n;
    w->z0 = s->z0;
    w->range_c = s->range_c;
    w->fused_h = s->fused_h;
    w->z0_set = s->z0_set;
    w->flags = s->flags;
    w->fl_rejects = s->fl_rejects;
    w->fl_unaided = s->fl_unaided;
    w->fl_still = s->fl_still;
    w->fl_h_init = s->fl_h_init;
    w->fl_prev_set = s->fl_prev_set;
    for (uint8_t p = 0; p < CAL6_POSITIONS; p++) {
        for (uint8_t j = 0; j < 3; j++)
            w->cal_sum[3 * p + j] = cal->sum[p][j];
        w->cal_count[p] = cal->count[p];
    }
    w->cal_n = cal->n;
    w->cal_settle = cal->settle;
    w->cal_stable = cal->stable;
    w->cal_last_pos = cal->last_pos;
    w->cal_active = cal->active;
}

void state_frame_after_tick(uint32_t seq, const est_state_t *s, const est_config_t *c, const calib6_t *cal)
{
#if PODA_STATE_EVERY > 0
    /* After the ticks seq with (seq + 1) % PODA_STATE_EVERY == 0: seq counts
     * up by one a call from 0 at boot, so a countdown says the same without
     * the modulo (at 250 Hz, every 25, a 32-bit division: ~600 cycles a
     * tick). */
    _Static_assert(PODA_STATE_EVERY <= 255, "the countdown is a uint8_t");
    static uint8_t wait = (uint8_t)(PODA_STATE_EVERY - 1);
    if (wait != 0) {
        wait--;
        return;
    }
    wait = (uint8_t)(PODA_STATE_EVERY - 1);
    static poda_state_t w;
    state_frame_fill(seq, s, c, cal, &w);
    (void)telemetry_send(PODA_FRAME_STATE, &w, sizeof w);
#else
    (void)seq;
    (void)s;
    (void)c;
    (void)cal;
#endif
}
