#include "drivers/lidar_lite_v3.h"
#include "drivers/fault.h"
#include "hal/timer.h"
#include "hal/twi.h"

/* Each poll is a register write plus a one-byte read, about 70 us at
 * 400 kHz; 150 polls bound the wait at about 10 ms, past the ~4.5 ms a
 * bias-corrected measurement takes. At 10 and 100 Hz the wait also ends
 * 10 ms, or 0.8 of a period if that is shorter (8 ms at 100 Hz), after the
 * acquisition command, which was sent at the end of the last read,
 * normally a tick ago: the first poll decides, and a part stuck busy
 * costs one poll a tick; in a late tick that follows the last one closely
 * the read waits out the rest. (A bound of a whole period would not do:
 * the first poll of the next tick comes about a period after the command,
 * and when it came a little early each tick's wait pushed the next
 * command later, until at 100 Hz every tick of a busy window polled for
 * 10 ms.) (At 250 Hz the 4 ms period is shorter than a measurement: a
 * read may well wait, and reading the clock at each poll would cost it
 * ~300 cycles a tick, so there only the poll count bounds it.) */
#define LIDAR_POLL_BOUND 150u
#if TICK_HZ <= 100
#define LIDAR_BOUND_10MS (10UL * (F_CPU / 1000UL))
#define LIDAR_BOUND_PERIOD (F_CPU / TICK_HZ / 5UL * 4UL)
#define LIDAR_MEASURE_CYCLES (LIDAR_BOUND_PERIOD < LIDAR_BOUND_10MS ? LIDAR_BOUND_PERIOD : LIDAR_BOUND_10MS)
/* When the last acquisition command was sent (cycles_now). */
static uint32_t lidar_cmd_at;
#define LIDAR_COMMAND_SENT() (lidar_cmd_at = cycles_now())
#define LIDAR_WAITING() (cycles_now() - lidar_cmd_at < LIDAR_MEASURE_CYCLES)
#else
#define LIDAR_COMMAND_SENT() ((void)0)
#define LIDAR_WAITING() 1
#endif

/* The measurement started at the end of each read: bias-corrected
 * (0x04, ~4.5 ms), at every rate, since the reads are at least 8 ms apart
 * (LIDAR_RATE_HZ). */
#define LIDAR_ACQ_COMMAND 0x04

/* The last acquisition command was not taken: STATUS read idle right after
 * it, where a measurement keeps the part busy for milliseconds (a part
 * whose registers froze: the distance the next read finds is not new). */
static uint8_t lidar_unstarted;
/* Commands between two such checks: every one, but at 250 Hz (125 reads a
 * second) one in 12 (ten a second, as the 10 Hz build checks), where the
 * STATUS read's 0.1 ms would be a fortieth of the tick's room. Between two
 * checks the last one's finding holds. */
#if TICK_HZ > 200
#define LIDAR_CHECK_EVERY 12u
#else
#define LIDAR_CHECK_EVERY 1u
#endif
static uint8_t lidar_check_wait;

#ifdef PRE_TICK_MS
/* Below 100 Hz the measurement is started at the pre-tick point
 * (lidar_start_before_tick), PRE_TICK_MS before the tick that reads it,
 * not at the end of the read the tick before: the distance a tick reads
 * was measured ~7.5 ms before it instead of ~95 ms (at 10 Hz a tick's
 * worth of climb or descent, and a plate edge seen a tick late). The part
 * holds the distance until the next measurement, so a read with none
 * started since the last one (the pre-tick point was missed: the part was
 * failing then, or the step ran late) starts one itself and waits for it.
 * A failed start is the next read's fault. */
static uint8_t lidar_taken;
static uint8_t lidar_start_fault;
#endif

/* Starts a measurement (ACQ_COMMAND) and, every LIDAR_CHECK_EVERY
 * commands, reads STATUS at once: a measurement keeps the part busy for
 * milliseconds, so idle there is a command not taken. PODA_FAULT_* bits. */
static uint8_t lidar_start(void)
{
    twi_result_t r = twi_write_reg(LIDAR_ADDR, 0x00, LIDAR_ACQ_COMMAND);
    LIDAR_COMMAND_SENT();
    if (r != TWI_OK)
        return twi_fault(r);
#ifdef PRE_TICK_MS
    lidar_taken = 0;
#endif
    /* the new measurement must show busy at once */
    if (lidar_check_wait == 0) {
        uint8_t s = 0;
        if ((r = twi_read_regs(LIDAR_ADDR, 0x01, &s, 1)) != TWI_OK)
            return twi_fault(r);
        lidar_unstarted = !(s & 0x01);
        lidar_check_wait = LIDAR_CHECK_EVERY - 1u;
    } else {
        lidar_check_wait--;
    }
    return 0;
}

#ifdef PRE_TICK_MS
void lidar_start_before_tick(void)
{
    uint8_t f = lidar_start();
    if (f)
        lidar_start_fault = f;
}
#endif

uint8_t lidar_init(uint8_t *status)
{
    *status = 0;
    twi_result_t r;
    if ((r = twi_write(LIDAR_ADDR, 0, 0)) != TWI_OK)
        return twi_fault(r);
    if ((r = twi_read_regs(LIDAR_ADDR, 0x01, status, 1)) != TWI_OK)
        return twi_fault(r);
    if ((r = twi_write_reg(LIDAR_ADDR, 0x02, 0x80)) != TWI_OK)
        return twi_fault(r);
    idle_ms(1);
    if ((r = twi_write_reg(LIDAR_ADDR, 0x04, 0x08)) != TWI_OK)
        return twi_fault(r);
    idle_ms(1);
    if ((r = twi_write_reg(LIDAR_ADDR, 0x1C, 0x00)) != TWI_OK)
        return twi_fault(r);
    idle_ms(1);
    lidar_unstarted = 0;
    lidar_check_wait = 0;
#ifdef PRE_TICK_MS
    lidar_start_fault = 0;
    lidar_taken = 0;
#endif
    r = twi_write_reg(LIDAR_ADDR, 0x00, 0x04);
    LIDAR_COMMAND_SENT();
    return twi_fault(r);
}

uint8_t lidar_read(uint16_t *cm, uint8_t *status)
{
    uint8_t s = 0x01;
    uint8_t polls = 0;
    twi_result_t r;
#ifdef PRE_TICK_MS
    if (lidar_start_fault) {
        uint8_t f = lidar_start_fault;
        lidar_start_fault = 0;
        lidar_taken = 1;
        return f;
    }
    if (lidar_taken) {
        uint8_t f = lidar_start();
        if (f)
            return f;
    }
#endif
    do {
        if ((r = twi_read_regs(LIDAR_ADDR, 0x01, &s, 1)) != TWI_OK)
            return twi_fault(r);
    } while ((s & 0x01) && ++polls < LIDAR_POLL_BOUND && LIDAR_WAITING());
    *status = s;
    uint8_t f = 0;
    if (s & 0x01) {
        f = PODA_FAULT_TIMEOUT; /* still busy: keep the old distance, restart below */
    } else {
        uint8_t b[2];
        if ((r = twi_read_regs(LIDAR_ADDR, 0x8F, b, 2)) != TWI_OK)
            return twi_fault(r);
        *cm = (uint16_t)(((uint16_t)b[0] << 8) | b[1]);
        if (*cm <= LIDAR_INVALID_CM)
            f = PODA_FAULT_INVALID;
        else if (lidar_unstarted)
            f = PODA_FAULT_STALE;
    }
#ifdef PRE_TICK_MS
    lidar_taken = 1;
    return f;
#else
    uint8_t g = lidar_start();
    return g ? g : f;
#endif
}
