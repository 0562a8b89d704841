/* What a driver saw wrong: PODA_FAULT_* bits (poda_proto.h), 0 = all well.
 * Every driver's init and read return these, so main.c can report them per
 * device in the tick frame and decide what to do about them. */
#ifndef DRV_FAULT_H
#define DRV_FAULT_H
#include "hal/twi.h"
#include "poda_proto.h"
#include <stdint.h>

/* The fault bit of a TWI result (0 for TWI_OK). */
static inline uint8_t twi_fault(twi_result_t r)
{
    switch (r) {
    case TWI_OK:
        return 0;
    case TWI_NACK_ADDR:
        return PODA_FAULT_NACK;
    case TWI_NACK_DATA:
        return PODA_FAULT_NACK_DATA;
    case TWI_TIMEOUT:
        return PODA_FAULT_TIMEOUT;
    default:
        return PODA_FAULT_BUS_ERROR;
    }
}
#endif
