/* PODA firmware, main loop.
 *
 * Boot: probe and initialise the five sensors, load the calibration matrix
 * X and the LIDAR bias table from EEPROM (config_store.c), send the hello frame and the estimator configuration.
 * Then once per tick (Timer1 at TICK_HZ): read every present sensor, run
 * the estimator (src/estimator/), send a tick frame with the raw values,
 * the estimates, per-sensor health and the cycles each part took, handle
 * host commands, and SLEEP (idle) until the next tick. */
#include "drivers/adxl345.h"
#include "drivers/bmp280.h"
#include "drivers/hmc5883l.h"
#include "drivers/itg3205.h"
#include "config_store.h"
#include "drivers/lidar_lite_v3.h"
#include "estimator/estimator.h"
#include "hal/timer.h"
#include "hal/twi.h"
#include "hal/uart.h"
#include "state_frame.h"
#include "telemetry.h"
#include "version.h"
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#define TICK_US (1000000UL / TICK_HZ)

static poda_hello_t hello;
static poda_tick_t tick;
static est_config_t config;
static uint8_t config_source;
static uint8_t lidar_bias_source;
static est_state_t est;
static calib6_t cal;

#ifdef PODA_INJECT
/* Injection build: sensor values come from the host's Inject frames. */
static poda_inject_t inject;
static volatile uint8_t inject_pending;
#endif

static void send_config(uint32_t effective_seq)
{
    poda_config_t w;
    config_to_wire(&config, effective_seq, config_source, &w);
    w.lidar_bias_source = lidar_bias_source;
    telemetry_send(PODA_FRAME_CONFIG, &w, sizeof w);
}

/* Six-position calibration done: solve Eq. (3), store X, report. */
static void finish_calibration(uint32_t next_seq)
{
    poda_cal_result_t r;
    float x[12];
    r.ok = calib6_solve(&cal, x);
    r.n = cal.n;
    for (uint8_t p = 0; p < CAL6_POSITIONS; p++)
        for (uint8_t j = 0; j < 3; j++)
            r.sums[3 * p + j] = cal.sum[p][j];
    for (uint8_t i = 0; i < 12; i++)
        r.x[i] = r.ok ? x[i] : 0.0f;
    cal.active = 0;
    telemetry_send(PODA_FRAME_CALRESULT, &r, sizeof r);
    if (r.ok) {
        for (uint8_t i = 0; i < 12; i++)
            config.x[i] = x[i];
        config_source = PODA_CONFIG_SOURCE_SIX_POSITION;
        config_store_x(x);
        send_config(next_seq);
    }
}

/* Applies host commands; changes take effect from tick next_seq. */
static uint8_t handle_commands(uint32_t next_seq)
{
    static union {
        uint8_t bytes[CMD_BODY_MAX];
        poda_config_t config;
        poda_start_calibration_t cal;
        poda_reset_t reset;
#ifdef PODA_INJECT
        poda_inject_t inject;
#endif
    } cmd;
    uint8_t type, rejected = 0;
    uint16_t n;
    while (telemetry_poll_command(&type, cmd.bytes, &n, &rejected)) {
        if (type == PODA_CMD_SET_CONFIG) {
            if (!config_valid(&cmd.config)) {
                rejected = 1;
                continue;
            }
            config_from_wire(&cmd.config, &config);
            est_config_changed(&est);
            config_source = PODA_CONFIG_SOURCE_HOST;
            lidar_bias_source = config.lidar_bias_n ? PODA_CONFIG_SOURCE_HOST : PODA_CONFIG_SOURCE_DEFAULT;
            config_store_x(config.x);
            config_store_lidar_bias(&config);
            send_config(next_seq);
        } else if (type == PODA_FRAME_STARTCALIBRATION) {
            calib6_start(&cal, cmd.cal.n, cmd.cal.settle);
#ifdef PODA_INJECT
        } else if (type == PODA_FRAME_INJECT) {
            inject = cmd.inject;
            inject_pending = 1;
            return rejected; /* one step per Inject: leave the rest for later */
#endif
        } else if (type == PODA_FRAME_RESET && cmd.reset.magic == PODA_RESET_MAGIC) {
            uart_flush();
            cli();
            wdt_enable(WDTO_15MS); /* a watchdog reset, as a host expects from DTR */
            for (;;)
                ;
        }
    }
    return rejected;
}

static void boot(uint8_t reset_cause)
{
    hello.proto_version = PODA_PROTO_VERSION;
    hello.fw_version[0] = FW_VERSION_MAJOR;
    hello.fw_version[1] = FW_VERSION_MINOR;
    hello.fw_version[2] = FW_VERSION_PATCH;
    hello.f_cpu = F_CPU;
    hello.baud = BAUD;
    hello.tick_hz = TICK_HZ;
    hello.reset_cause = reset_cause;
    uint8_t present = 0;
#ifdef PODA_INJECT
    /* No sensors: the host provides every value. The BMP280 compensation
     * uses the datasheet's example trimming set, as the emulated part does. */
    static const uint8_t example_trim[24] = {0x70, 0x6B, 0x43, 0x67, 0x18, 0xFC, 0x7D, 0x8E, 0x43, 0xD6, 0xD0, 0x0B,
                                             0x27, 0x0B, 0x8C, 0x00, 0xF9, 0xFF, 0x8C, 0x3C, 0xF8, 0xC6, 0x70, 0x17};
    for (uint8_t i = 0; i < 24; i++)
        hello.bmp_calib[i] = example_trim[i];
    bmp280_set_calibration(hello.bmp_calib);
    present = PODA_DEV_ACCEL | PODA_DEV_GYRO | PODA_DEV_MAG | PODA_DEV_BARO | PODA_DEV_LIDAR;
    hello.mode = 1;
#else
    if (adxl345_init(&hello.adxl_devid))
        present |= PODA_DEV_ACCEL;
    if (itg3205_init(&hello.itg_whoami))
        present |= PODA_DEV_GYRO;
    if (hmc5883l_init(hello.hmc_id))
        present |= PODA_DEV_MAG;
    if (bmp280_init(&hello.bmp_id, hello.bmp_calib))
        present |= PODA_DEV_BARO;
    if (lidar_init(&hello.lidar_status))
        present |= PODA_DEV_LIDAR;
#endif
    hello.present = present;
    hello.boot_twi_timeouts = twi_timeouts;

    est_config_default(&config, 1.0f / (float)TICK_HZ);
    config_source = config_load_x(config.x) ? PODA_CONFIG_SOURCE_EEPROM : PODA_CONFIG_SOURCE_DEFAULT;
    lidar_bias_source = config_load_lidar_bias(&config) && config.lidar_bias_n ? PODA_CONFIG_SOURCE_EEPROM
                                                                               : PODA_CONFIG_SOURCE_DEFAULT;
    est_init(&est, &config);
    for (uint8_t i = 0; i < 12; i++)
        hello.calib_x[i] = config.x[i];
    hello.calib_source = config_source;
    hello.lidar_bias_source = lidar_bias_source;
    /* A delimiter first: a host that opened the port while the board ran
     * (or saw noise at power-up) is in sync before the hello frame. */
    const uint8_t sync = 0;
    uart_write(&sync, 1);
    telemetry_send(PODA_FRAME_HELLO, &hello, sizeof hello);
    send_config(0);
}

#ifdef PODA_INJECT
/* Takes the host's values for this tick; returns their health bits. */
static uint8_t read_sensors(uint8_t present)
{
    for (uint8_t i = 0; i < 3; i++) {
        tick.accel[i] = inject.accel[i];
        tick.gyro[i] = inject.gyro[i];
        tick.mag[i] = inject.mag[i];
    }
    tick.gyro_temp = inject.gyro_temp;
    tick.baro_adc_t = inject.baro_adc_t;
    tick.baro_adc_p = inject.baro_adc_p;
    tick.lidar_cm = inject.lidar_cm;
    tick.lidar_status = 0x20;
    int32_t t_fine;
    tick.baro_t_centi = bmp280_compensate_t(&bmp280_calib, (int32_t)tick.baro_adc_t, &t_fine);
    tick.baro_p_pa = bmp280_compensate_p(&bmp280_calib, (int32_t)tick.baro_adc_p, t_fine);
    return inject.health & present;
}
#else
/* Reads every present sensor into the tick frame; returns the health bits. */
static uint8_t read_sensors(uint8_t present)
{
    uint8_t health = 0;
    if ((present & PODA_DEV_ACCEL) && adxl345_read(tick.accel))
        health |= PODA_DEV_ACCEL;
    if ((present & PODA_DEV_GYRO) && itg3205_read(&tick.gyro_temp, tick.gyro))
        health |= PODA_DEV_GYRO;
    if ((present & PODA_DEV_MAG) && hmc5883l_read(tick.mag))
        health |= PODA_DEV_MAG;
    if ((present & PODA_DEV_BARO) && bmp280_read(&tick.baro_adc_t, &tick.baro_adc_p)) {
        int32_t t_fine;
        tick.baro_t_centi = bmp280_compensate_t(&bmp280_calib, (int32_t)tick.baro_adc_t, &t_fine);
        tick.baro_p_pa = bmp280_compensate_p(&bmp280_calib, (int32_t)tick.baro_adc_p, t_fine);
        health |= PODA_DEV_BARO;
    }
    if ((present & PODA_DEV_LIDAR) && lidar_read(&tick.lidar_cm, &tick.lidar_status))
        health |= PODA_DEV_LIDAR;
    return health;
}
#endif

/* Runs the estimator on this tick's raw values and copies the estimates
 * into the tick frame. */
static void estimate(void)
{
    est_input_t in;
    for (uint8_t i = 0; i < 3; i++) {
        in.accel[i] = tick.accel[i];
        in.gyro[i] = tick.gyro[i];
    }
    in.lidar_cm = tick.lidar_cm;
    in.health = tick.health;
    uint8_t calibrating = 0;
    if (cal.active && (in.health & PODA_DEV_ACCEL)) {
        calibrating = 1;
        if (calib6_add(&cal, in.accel))
            cal.active = 2; /* complete: solved after this tick's frame */
    }
    uint32_t t0 = cycles_now();
    est_step(&est, &config, &in, cycles_now, tick.stage_cycles);
    tick.est_cycles = cycles_now() - t0;
    for (uint8_t i = 0; i < 3; i++) {
        tick.acc_cal[i] = est.acc_cal[i];
        tick.acc_f[i] = est.acc_f.x[i];
        tick.att[i] = est.att[i];
        tick.pos[i] = est.pos[i];
        tick.vel[i] = est.vel[i];
    }
    est_p_diag(&est, &config, tick.p_diag);
    tick.range_f = est.range_f.x;
    tick.fused_h = est.fused_h;
    tick.est_flags = (uint8_t)(est.flags | (calibrating ? PODA_EST_CALIBRATING : 0));
}

int main(void)
{
    uint8_t reset_cause = MCUSR;
    MCUSR = 0;
    wdt_disable();
    uart_init();
    timer_init();
    twi_init();
    sei();
    boot(reset_cause);
    tick_start();

    uint32_t first_tick = 0, seq = 0, last_tick = 0;
    uint8_t stalled = 0, rejected = 0;
    for (;;) {
#ifdef PODA_INJECT
        /* One step per Inject frame, as soon as it has arrived. */
        while (!inject_pending) {
            idle_until_interrupt();
            rejected |= handle_commands(seq);
        }
        inject_pending = 0;
        uint8_t late = 0;
        uint32_t ticks = seq, stamp = cycles_now();
        (void)tick_pending;
#else
        wait_tick();
        uint8_t late = tick_pending() > 1;
        uint32_t ticks, stamp;
        tick_take(&ticks, &stamp);
#endif
        if (seq == 0)
            first_tick = ticks;
        else if (ticks - last_tick > 1)
            late = 1;
        last_tick = ticks;
        uint16_t timeouts_before = twi_timeouts;

        tick.seq = seq;
        tick.t_us = (ticks - first_tick) * TICK_US;
        tick.health = read_sensors(hello.present);
        estimate();
        tick.status = (uint8_t)((twi_timeouts != timeouts_before ? PODA_STATUS_TWI_TIMEOUT : 0) |
                                (late ? PODA_STATUS_OVERRUN : 0) | (stalled ? PODA_STATUS_TX_STALL : 0) |
                                (rejected ? PODA_STATUS_CMD_REJECTED : 0));
        tick.step_cycles = cycles_now() - stamp;
        stalled = telemetry_send(PODA_FRAME_TICK, &tick, sizeof tick);
        state_frame_after_tick(seq, &est, &config, &cal);
        seq++;
        if (cal.active == 2)
            finish_calibration(seq);
        rejected = handle_commands(seq);
    }
}
