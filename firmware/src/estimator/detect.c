/* Obstacle and landing detection (Section 3): a range or height below a
 * threshold raises a flag, which clears only once the value is above the
 * threshold plus a hysteresis band, so noise at the threshold cannot make
 * it chatter. LANDING_ZONE and TOUCHDOWN judge the height estimate only
 * while it is known (height_ok): a height dead-reckoned without a range
 * raises no landing flag and clears those it had. */
#include "estimator/estimator.h"
#include "poda_proto.h"

/* on: clears above `clear` (the threshold plus the hysteresis band,
 * est_config_derive); off: raised below `threshold`. */
uint8_t detect_flag(uint8_t on, float value, float threshold, float clear)
{
    if (on)
        return value > clear ? 0 : 1;
    return value < threshold ? 1 : 0;
}

uint8_t detect_step(uint8_t flags, const est_config_t *c, float range, uint8_t range_valid, float height,
                    uint8_t height_ok)
{
    uint8_t out = flags & (uint8_t)~(PODA_EST_OBSTACLE | PODA_EST_LANDING_ZONE | PODA_EST_TOUCHDOWN);
    if (range_valid && detect_flag(flags & PODA_EST_OBSTACLE, range, c->obstacle_m, c->obstacle_clear_m))
        out |= PODA_EST_OBSTACLE;
    if (height_ok && detect_flag(flags & PODA_EST_LANDING_ZONE, height, c->landing_m, c->landing_clear_m))
        out |= PODA_EST_LANDING_ZONE;
    if (height_ok && detect_flag(flags & PODA_EST_TOUCHDOWN, height, c->touchdown_m, c->touchdown_clear_m))
        out |= PODA_EST_TOUCHDOWN;
    return out;
}
