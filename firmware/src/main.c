/* PODA firmware, main loop.
 *
 * Boot: probe and initialise the five sensors, load the calibration matrix
 * X and the LIDAR bias table from EEPROM (config_store.c), send the hello frame and the estimator configuration.
 * Then once per tick (Timer1 at TICK_HZ): read every present sensor that
 * is due (READ_EVERY: a part slower than the tick is not read every tick), run
 * the estimator (src/estimator/), send a tick frame with the raw values,
 * the estimates, per-sensor health and fault flags and the cycles each
 * part took, handle host commands, and SLEEP (idle) until the next tick.
 *
 * Faults (docs/faults.md): each driver returns PODA_FAULT_* bits. A device
 * missing at boot is probed again every REPROBE_TICKS; a present device
 * whose read failed (a TWI error, the LiDAR's busy bound) is re-initialised
 * (its configuration written again) before its next read, every tick until
 * that succeeds; one whose read fails again right after a re-initialisation
 * that succeeded (it answers, but still cannot be read: a LiDAR stuck busy)
 * is then only read each tick, and re-initialised again every
 * REPROBE_TICKS, so a part that stays broken does not cost a
 * re-initialisation every tick. A value flagged invalid, stale or out of
 * range is sent but not given to the estimator. A watchdog resets a main loop that stops
 * coming round (the next hello's reset_cause has WDRF). */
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
#include <string.h>

#define TICK_US (1000000UL / TICK_HZ)
/* Ticks between two probes of a missing device: a quarter second. */
#define REPROBE_TICKS (TICK_HZ >= 4 ? TICK_HZ / 4 : 1)
/* A value unchanged for STALE_MS is stale: this many repeats (at least 2).
 * Fault-free, the vectors' devices repeat a raw value up to 3 times in a
 * row at 10 Hz (the gyro and the barometer at rest), never 5. */
#define STALE_MS 500UL
/* Parts whose samples come slower than the tick are read no faster than
 * they make them: every READ_EVERY(rate) ticks (the HMC5883L's 75 Hz:
 * every tick at 10 and 100 Hz, every 3rd at 250 Hz, still at or above its
 * rate, so no sample is missed that a read every tick would have seen; the
 * BMP280 and the LiDAR, whose every read starts the next conversion or
 * measurement, no faster than it completes: the BMP280 at 20 Hz, every
 * tick at 10 Hz, every 5th at 100 Hz, every 12th at 250 Hz, and the LiDAR
 * every 2nd tick at 250 Hz, LIDAR_RATE_HZ). A tick that does not read a present, working part leaves
 * its health bit clear and its fault bits 0 (not read, nothing wrong); the
 * tick frame keeps its last values. A missing or failing part is probed or
 * re-initialised on its own schedule, due or not. */
#define READ_EVERY(rate) (TICK_HZ > (rate) ? (uint8_t)(TICK_HZ / (rate)) : (uint8_t)1)
/* The repeats (reads, not ticks) of STALE_MS at one read every `every` ticks, at least 2. */
#define STALE_REPEATS(every)                                                                                           \
    (TICK_HZ * STALE_MS / 1000UL / (every) >= 2 ? (uint8_t)(TICK_HZ * STALE_MS / 1000UL / (every)) : (uint8_t)2)
/* The devices whose read says whether a sample came since the last read
 * (ADXL345 DATA_READY, ITG-3205 RAW_DATA_RDY, HMC5883L RDY: each cleared
 * by the read): a value is stale at once when this many reads in a row
 * found no new sample and the same value, one more than a sample period
 * holds reads at `read_hz` (the ADXL345 and ITG-3205 at 100 Hz: 1 at
 * 10 Hz, 2 at 100 Hz, 3 at 250 Hz, where they skip ticks by design). */
/* The HMC5883L loses a measurement that completes while its output is
 * locked, during the data's burst (SENSORS.md §5.1.5): its gap is up to two
 * periods, so it counts reads at twice its read rate: 1 at 10 Hz, 3 at 100
 * and at 83 Hz (not_ready_reads below). */
#define NOT_READY_READS(read_hz, odr_hz) ((uint8_t)((read_hz) / (odr_hz) + 1))
/* The watchdog: 2.5 tick periods or more at 10 Hz and faster (the longest
 * step, re-probes included, is well under one period), 2 s below. */
#define WDT_TIMEOUT (TICK_HZ >= 8 ? WDTO_250MS : WDTO_2S)
/* Faults that mean the read failed: the device is re-initialised next. */
#define LINK_FAULTS PODA_FAULT_LINK
#define N_DEVICES 5

static poda_hello_t hello;
static poda_tick_t tick;
static est_config_t config;
static uint8_t config_source;
static uint8_t lidar_bias_source;
static est_state_t est;
static calib6_t cal;
#ifndef PODA_INJECT
/* Devices configured (found at boot or brought back) and devices whose last
 * read failed; per device, the last raw value and how often it repeated. */
static uint8_t present, failing;
/* Failing devices whose read failed right after a re-initialisation that
 * succeeded: re-initialised again only when a probe is due. */
static uint8_t relapsed;
/* This tick's reads that found no new sample (the ADXL345, ITG-3205 and
 * HMC5883L), and those whose ready flag was still set right after a read
 * that found the value of the last read: a part frozen with its flag set
 * (a working one has just cleared it: sensor_step). */
static uint8_t not_ready, frozen;
/* This tick's reads that found the raw value of the device's last read
 * (not counting a read in the tick it was (re-)initialised): compared once,
 * in sensor_step, for look_again and stale. */
static uint8_t repeated;
/* TICK_HZ >= 100: a LiDAR re-initialised in a tick is read at the next one.
 * lidar_init ends by starting a measurement (about 4.5 ms), and waiting for
 * it after the init's own 3 ms made each re-initialising tick late; its
 * tick reports it re-initialised and not read (neither health nor a fault,
 * as a part not due), and the next read counts as the re-initialisation's
 * for the relapse rule (`deferred`). At 10 Hz the wait fits in the tick. */
#define LIDAR_READ_NEXT_TICK (TICK_HZ >= 100)
#define LIDAR_INDEX 4u
_Static_assert(PODA_DEV_LIDAR == 1u << LIDAR_INDEX, "the LiDAR is device 4");
#if LIDAR_READ_NEXT_TICK
static uint8_t deferred;
#endif
static struct {
    uint8_t last[8];
    uint8_t repeats;
    uint8_t not_ready; /* ADXL345, ITG-3205, HMC5883L: reads in a row with no new sample */
    uint8_t consumed;  /* ADXL345, ITG-3205: look_again cleared a sample's flag */
    uint8_t read_wait; /* ticks to its next due read (READ_EVERY) */
} watch[N_DEVICES];
/* Per device (PODA_DEV_* bit order): ticks between two reads, and the
 * repeated reads that make its value stale. */
#define MAG_EVERY READ_EVERY(HMC5883L_ODR_HZ)
#define BARO_EVERY READ_EVERY(BMP280_RATE_HZ)
#define LIDAR_EVERY READ_EVERY(LIDAR_RATE_HZ)
static const uint8_t read_every[N_DEVICES] = {1, 1, MAG_EVERY, BARO_EVERY, LIDAR_EVERY};
static const uint8_t stale_repeats[N_DEVICES] = {STALE_REPEATS(1), STALE_REPEATS(1), STALE_REPEATS(MAG_EVERY),
                                                 STALE_REPEATS(BARO_EVERY), STALE_REPEATS(1)};
/* The devices with a ready flag (the first three) and their NOT_READY_READS
 * (the BMP280 and the LiDAR have none: their reads are always fresh). */
#define READY_DEVICES 3u
static const uint8_t not_ready_reads[N_DEVICES] = {NOT_READY_READS(TICK_HZ, ADXL345_ODR_HZ),
                                                   NOT_READY_READS(TICK_HZ, ITG3205_ODR_HZ),
                                                   NOT_READY_READS(2 * TICK_HZ / MAG_EVERY, HMC5883L_ODR_HZ), 1, 1};
#endif

/* Work that may take longer than the watchdog allows (EEPROM writes: up to
 * ~3.4 ms a byte on the part) runs under a 2 s timeout. The injection
 * build has no watchdog: it waits on the host for as long as the host
 * takes. */
static void slow_begin(void)
{
#ifndef PODA_INJECT
    wdt_reset();
    wdt_enable(WDTO_2S);
#endif
}

static void slow_end(void)
{
#ifndef PODA_INJECT
    wdt_reset();
    wdt_enable(WDT_TIMEOUT);
#endif
}

#ifdef PODA_INJECT
/* Injection build: sensor values come from the host's Inject frames. */
static poda_inject_t inject;
static volatile uint8_t inject_pending;
#endif

/* The Config frame of the configuration in use. */
static void config_frame(uint32_t effective_seq)
{
    poda_config_t w;
    config_to_wire(&config, effective_seq, config_source, &w);
    w.lidar_bias_source = lidar_bias_source;
    telemetry_send(PODA_FRAME_CONFIG, &w, sizeof w);
}

static void send_config(uint32_t effective_seq)
{
    state_frame_config_changed(); /* every change of the configuration is announced here */
    config_frame(effective_seq);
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
        est_config_derive(&config); /* g X */
        est_config_changed(&est);
        config_source = PODA_CONFIG_SOURCE_SIX_POSITION;
        slow_begin();
        config_store_x(x);
        slow_end();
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
        poda_get_config_t get_config;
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
            slow_begin();
            config_store_x(config.x);
            config_store_lidar_bias(&config);
            slow_end();
            send_config(next_seq);
        } else if (type == PODA_FRAME_GETCONFIG) {
            /* the configuration in use again (a host that lost its Config
             * frame), after the hello (a host that joined the running
             * board): nothing changes, the memos and the State frame's
             * CRC stay valid */
            if (cmd.get_config.hello > 1) {
                rejected = 1;
                continue;
            }
            if (cmd.get_config.hello) {
                hello.next_seq = next_seq; /* the same boot, not a reset */
                telemetry_send(PODA_FRAME_HELLO, &hello, sizeof hello);
                hello.next_seq = 0;
            }
            config_frame(next_seq);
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

#ifndef PODA_INJECT
/* The BMP280's compensated temperature and pressure for the tick frame's
 * raw values. The raw pair often repeats (a conversion not done, a
 * pressure at rest): the last result is kept with the pair it
 * came from (and forgotten when the part is initialised, which reads its
 * trimming again), and the datasheet's integer compensation (~3 000
 * cycles, a 32-bit division among them) runs only for a new pair. */
static struct {
    uint32_t adc_t, adc_p;
    int32_t t_centi;
    uint32_t p_pa;
    uint8_t set;
} baro_last;

static void baro_compensate(void)
{
    if (!baro_last.set || baro_last.adc_t != tick.baro_adc_t || baro_last.adc_p != tick.baro_adc_p) {
        int32_t t_fine;
        baro_last.t_centi = bmp280_compensate_t(&bmp280_calib, (int32_t)tick.baro_adc_t, &t_fine);
        baro_last.p_pa = bmp280_compensate_p(&bmp280_calib, (int32_t)tick.baro_adc_p, t_fine);
        baro_last.adc_t = tick.baro_adc_t;
        baro_last.adc_p = tick.baro_adc_p;
        baro_last.set = 1;
    }
    tick.baro_t_centi = baro_last.t_centi;
    tick.baro_p_pa = baro_last.p_pa;
}

/* Device i (PODA_DEV_* bit order): probe and configure; PODA_FAULT_* bits,
 * 0 when present and configured. The IDs go to the hello frame's fields
 * (at a re-probe, after the hello was sent, they are only scratch). */
static uint8_t sensor_init(uint8_t i)
{
    switch (i) {
    case 0:
        return adxl345_init(&hello.adxl_devid);
    case 1:
        return itg3205_init(&hello.itg_whoami);
    case 2:
        return hmc5883l_init(hello.hmc_id);
    case 3:
        baro_last.set = 0; /* the trimming is read again */
        return bmp280_init(&hello.bmp_id, hello.bmp_calib);
    default:
        return lidar_init(&hello.lidar_status);
    }
}

/* Device i's read into the tick frame; PODA_FAULT_* bits. *fresh: the
 * device said a new sample came (the ADXL345, ITG-3205 and HMC5883L; the
 * others leave it 1). */
static uint8_t sensor_read(uint8_t i, uint8_t *fresh)
{
    switch (i) {
    case 0:
        return adxl345_read(tick.accel, fresh);
    case 1:
        return itg3205_read(&tick.gyro_temp, tick.gyro, fresh);
    case 2:
        return hmc5883l_read(tick.mag, fresh);
    case 3: {
        uint8_t f = bmp280_read(&tick.baro_adc_t, &tick.baro_adc_p);
        if (!(f & LINK_FAULTS))
            baro_compensate();
        return f;
    }
    default:
        return lidar_read(&tick.lidar_cm, &tick.lidar_status);
    }
}

/* Device i's ready flag read again (i < READY_DEVICES); PODA_FAULT_* bits. */
static uint8_t sensor_ready(uint8_t i, uint8_t *set)
{
    switch (i) {
    case 0:
        return adxl345_ready(set);
    case 1:
        return itg3205_ready(set);
    default:
        return hmc5883l_ready(set);
    }
}

/* Device i's raw value in the tick frame whose repeats make it stale, and
 * its size (0: the LiDAR, whose distance may well repeat; its busy bound
 * says when it stopped measuring). */
static uint8_t sensor_raw(uint8_t i, const void **raw)
{
    switch (i) {
    case 0:
        *raw = tick.accel;
        return sizeof tick.accel;
    case 1:
        *raw = &tick.gyro_temp;
        return sizeof tick.gyro_temp + sizeof tick.gyro;
    case 2:
        *raw = tick.mag;
        return sizeof tick.mag;
    case 3:
        *raw = &tick.baro_adc_t;
        return sizeof tick.baro_adc_t + sizeof tick.baro_adc_p;
    default:
        return 0;
    }
}

/* After a read of device i (< READY_DEVICES) whose flag said a new sample
 * came but whose value is the last read's: its flag is looked at again at
 * once. A working part's read has just cleared it (samples rarely repeat
 * exactly; at rest the gyro's do, up to 3 reads); a frozen part's stays
 * set: `frozen`. Set, it may also be a sample that came in the ~100 us
 * since, so a working part's flag is cleared and looked at a third time:
 * the ITG-3205's look clears it, the ADXL345's clears with a read of a
 * data byte (DATAZ1, 0x37: not the burst's first, and the data registers
 * keep the sample). The HMC5883L's clears only with all six data bytes
 * read (a partial read locks its output), so its one look decides. A flag
 * cleared so was a sample's: the next read may find it clear (`consumed`).
 * PODA_FAULT_* bits of the looks. */
static uint8_t look_again(uint8_t i)
{
    uint8_t set = 0, f = sensor_ready(i, &set);
    if (!set || f || i == 2) {
        if (set && !f)
            frozen |= (uint8_t)(1u << i);
        return f;
    }
    if (i == 0 && (f = adxl345_clear_ready()) != 0)
        return f;
    if ((f = sensor_ready(i, &set)) != 0)
        return f;
    if (set)
        frozen |= (uint8_t)(1u << i);
    else
        watch[i].consumed = 1;
    return 0;
}

/* STALE when the raw value has been the same as the last read's (`same`,
 * from sensor_step) for stale_repeats[i] reads in a row (a backstop), when a device with a ready
 * flag found no new sample and the same value for not_ready_reads[i] reads
 * in a row (`ready` 0: it stopped sampling) or showed it still set right
 * after a read that repeated the last value (`stuck`: look_again), when the
 * BMP280's read found its conversion not done or not started (its driver's
 * STALE), or when the device was
 * (re-)initialised this tick (`init`: it has not measured yet; the LiDAR
 * has: its read waits for the measurement its init started). */
static uint8_t stale(uint8_t i, uint8_t init, uint8_t ready, uint8_t stuck, uint8_t same)
{
    const void *raw = 0;
    uint8_t n = sensor_raw(i, &raw);
    if (n == 0)
        return 0;
    uint8_t f = stuck ? PODA_FAULT_STALE : 0;
    /* A changed value is a new sample, whatever the flag said (one that
     * came between the flag's read and the data's). */
    if (init || ready || !same) {
        watch[i].not_ready = 0;
    } else {
        if (watch[i].not_ready < 255)
            watch[i].not_ready++;
        if (watch[i].not_ready >= not_ready_reads[i])
            f = PODA_FAULT_STALE;
    }
    memcpy(watch[i].last, raw, n);
    if (!same) {
        watch[i].repeats = 0;
        return init ? PODA_FAULT_STALE : f;
    }
    if (watch[i].repeats < 255)
        watch[i].repeats++;
    return watch[i].repeats >= stale_repeats[i] ? PODA_FAULT_STALE : f;
}

/* One device's part of the tick: a probe if it is missing and one is due,
 * a re-initialisation if its last read failed (its reinit bit), then its
 * read. Sets its health bit when the read succeeded; returns its fault
 * bits (not yet the stale check: read_sensors does it once every device
 * has been read, so the reads follow each other as closely as they can). */
static uint8_t sensor_step(uint8_t i, uint8_t probe_due)
{
    uint8_t bit = (uint8_t)(1u << i), f;
    if ((!(present & bit) || (failing & bit)) && (probe_due || !(relapsed & bit))) {
        if (!(present & bit) && !probe_due)
            return PODA_FAULT_MISSING;
        f = sensor_init(i);
        if (f != 0)
            return (present & bit) ? f : (uint8_t)(f | PODA_FAULT_MISSING);
        present |= bit;
        tick.reinit |= bit; /* failing clears with the read below, if it succeeds */
#if LIDAR_READ_NEXT_TICK
        if (i == LIDAR_INDEX) {
            failing &= (uint8_t)~bit;
            deferred |= bit;
            return 0;
        }
#endif
    }
    uint8_t fresh = 1;
    f = sensor_read(i, &fresh);
    uint8_t first_read = tick.reinit & bit;
#if LIDAR_READ_NEXT_TICK
    first_read |= deferred & bit;
    deferred &= (uint8_t)~bit;
#endif
    if (!(f & LINK_FAULTS) && !first_read) {
        const void *raw = 0;
        uint8_t n = sensor_raw(i, &raw);
        if (n != 0 && memcmp(watch[i].last, raw, n) == 0)
            repeated |= bit;
    }
    if (!(f & LINK_FAULTS) && i < READY_DEVICES) {
        /* A flag the last look found set and cleared was a sample's: this
         * read may find it clear, and it is not a missed sample. */
        if (watch[i].consumed)
            fresh = 1;
        watch[i].consumed = 0;
        if (fresh && (repeated & bit))
            f |= look_again(i);
    }
    if (!fresh)
        not_ready |= bit;
    if (f & LINK_FAULTS) {
        if (first_read)
            relapsed |= bit;
        failing |= bit;
        return f;
    }
    failing &= (uint8_t)~bit;
    relapsed &= (uint8_t)~bit;
    tick.health |= bit;
    return f;
}
#endif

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
    uint8_t found = 0;
#ifdef PODA_INJECT
    /* No sensors: the host provides every value. The BMP280 compensation
     * uses the datasheet's example trimming set, as the emulated part does. */
    static const uint8_t example_trim[24] = {0x70, 0x6B, 0x43, 0x67, 0x18, 0xFC, 0x7D, 0x8E, 0x43, 0xD6, 0xD0, 0x0B,
                                             0x27, 0x0B, 0x8C, 0x00, 0xF9, 0xFF, 0x8C, 0x3C, 0xF8, 0xC6, 0x70, 0x17};
    for (uint8_t i = 0; i < 24; i++)
        hello.bmp_calib[i] = example_trim[i];
    bmp280_set_calibration(hello.bmp_calib);
    found = PODA_DEV_ACCEL | PODA_DEV_GYRO | PODA_DEV_MAG | PODA_DEV_BARO | PODA_DEV_LIDAR;
    hello.mode = 1;
#else
    for (uint8_t i = 0; i < N_DEVICES; i++)
        if (sensor_init(i) == 0)
            found |= (uint8_t)(1u << i);
    present = found;
    failing = 0;
    relapsed = 0;
#if LIDAR_READ_NEXT_TICK
    deferred = 0;
#endif
#endif
    hello.present = found;
    hello.boot_twi_timeouts = twi_timeouts;

    est_config_default(&config, 1.0f / (float)TICK_HZ);
    config_source = config_load_x(config.x) ? PODA_CONFIG_SOURCE_EEPROM : PODA_CONFIG_SOURCE_DEFAULT;
    lidar_bias_source = config_load_lidar_bias(&config) && config.lidar_bias_n ? PODA_CONFIG_SOURCE_EEPROM
                                                                               : PODA_CONFIG_SOURCE_DEFAULT;
    est_config_derive(&config); /* with the stored X (g X) */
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
static uint8_t read_injected(uint8_t present)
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

static void read_sensors(void)
{
    tick.health = read_injected(hello.present);
    tick.present = hello.present;
}
#else
#ifdef PRE_TICK_MS
/* The pre-tick point (hal/timer.h): the LiDAR's measurement for the next
 * tick, if that tick reads a present part that is not failing (a failing
 * or missing one is initialised at the read, which starts one). */
static void pre_tick(void)
{
    if ((present & PODA_DEV_LIDAR) && !(failing & PODA_DEV_LIDAR) && watch[LIDAR_INDEX].read_wait == 0)
        lidar_start_before_tick();
}
#endif

/* Reads every sensor into the tick frame: health, faults, present and
 * reinit; a probe of the missing ones every REPROBE_TICKS. */
static void read_sensors(void)
{
    /* Ticks to the next probe: 0 at seq 0, then every REPROBE_TICKS (a
     * counter, not seq % REPROBE_TICKS: nothing slow before the reads). */
    static uint8_t probe_wait;
    tick.health = 0;
    tick.reinit = 0;
    not_ready = 0;
    frozen = 0;
    repeated = 0;
    for (uint8_t i = 0; i < N_DEVICES; i++) {
        uint8_t bit = (uint8_t)(1u << i);
        if (watch[i].read_wait != 0 && (present & bit) && !(failing & bit)) {
            watch[i].read_wait--; /* not due: not read, nothing wrong */
            tick.faults[i] = 0;
            continue;
        }
        watch[i].read_wait = (uint8_t)(read_every[i] - 1u);
        tick.faults[i] = sensor_step(i, probe_wait == 0);
    }
    probe_wait = probe_wait == 0 ? (uint8_t)(REPROBE_TICKS - 1) : (uint8_t)(probe_wait - 1);
    for (uint8_t i = 0; i < N_DEVICES; i++)
        if (tick.health & (1u << i))
            tick.faults[i] |= stale(i, (tick.reinit >> i) & 1u, !((not_ready >> i) & 1u), (frozen >> i) & 1u,
                                    (repeated >> i) & 1u);
    tick.present = present;
}
#endif

/* The devices whose values the estimator uses: read, and not flagged
 * invalid, stale or out of range (poda_proto's Tick::usable). */
static uint8_t usable(void)
{
    uint8_t h = tick.health;
    for (uint8_t i = 0; i < N_DEVICES; i++)
        if (tick.faults[i] & PODA_FAULT_VALUE)
            h &= (uint8_t)~(1u << i);
    return h;
}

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
    in.health = usable();
    uint8_t calibrating = 0;
    if (cal.active && (in.health & PODA_DEV_ACCEL)) {
        calibrating = 1;
        if (calib6_add(&cal, in.accel))
            cal.active = 2; /* complete: solved after this tick's frame */
    }
    uint32_t t0 = cycles_now();
    est_step(&est, &config, &in, cycles_now16, tick.stage_cycles);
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
    slow_end(); /* the watchdog on */

    uint32_t first_tick = 0, seq = 0, last_tick = 0;
    uint8_t stalled = 0, rejected = 0;
    for (;;) {
        /* TWI timeouts from here on are this tick's (the pre-tick LiDAR start too) */
        uint16_t timeouts_before = twi_timeouts;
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
#ifdef PRE_TICK_MS
        if (wait_pre_tick())
            pre_tick();
#endif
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
#ifdef PODA_HANG_AT_SEQ
        /* Test build: the main loop hangs at this tick, once (not after
         * the watchdog reset it causes), as a stuck loop would. */
        if (seq == PODA_HANG_AT_SEQ && !(hello.reset_cause & _BV(WDRF)))
            for (;;)
                ;
#endif

        tick.seq = seq;
        tick.t_us = (ticks - first_tick) * TICK_US;
        read_sensors();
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
        wdt_reset(); /* once a tick, after the tick's work */
    }
}
