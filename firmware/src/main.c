/* PODA firmware, main loop (walking skeleton).
 *
 * Boot: probe and initialise the five sensors, send the hello frame. Then
 * once per tick (Timer1 at TICK_HZ): read every present sensor, send a tick
 * frame with the raw values, per-sensor health and the cycles the step
 * took, and SLEEP (idle) until the next tick. */
#include "drivers/adxl345.h"
#include "drivers/bmp280.h"
#include "drivers/hmc5883l.h"
#include "drivers/itg3205.h"
#include "drivers/lidar_lite_v3.h"
#include "hal/timer.h"
#include "hal/twi.h"
#include "hal/uart.h"
#include "telemetry.h"
#include "version.h"
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#define TICK_US (1000000UL / TICK_HZ)

static poda_hello_t hello;
static poda_tick_t tick;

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
    hello.present = present;
    hello.boot_twi_timeouts = twi_timeouts;
    telemetry_send(PODA_FRAME_HELLO, &hello, sizeof hello);
}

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
    uint8_t stalled = 0;
    for (;;) {
        wait_tick();
        uint8_t late = tick_pending() > 1;
        uint32_t ticks, stamp;
        tick_take(&ticks, &stamp);
        if (seq == 0)
            first_tick = ticks;
        else if (ticks - last_tick > 1)
            late = 1;
        last_tick = ticks;
        uint16_t timeouts_before = twi_timeouts;

        tick.seq = seq;
        tick.t_us = (ticks - first_tick) * TICK_US;
        tick.health = read_sensors(hello.present);
        tick.status = (uint8_t)((twi_timeouts != timeouts_before ? PODA_STATUS_TWI_TIMEOUT : 0) |
                                (late ? PODA_STATUS_OVERRUN : 0) | (stalled ? PODA_STATUS_TX_STALL : 0));
        tick.step_cycles = cycles_now() - stamp;
        stalled = telemetry_send(PODA_FRAME_TICK, &tick, sizeof tick);
        seq++;
    }
}
