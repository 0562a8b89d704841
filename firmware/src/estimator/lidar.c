/* LIDAR bias correction (Section 2.2: "the average residual bias, which was
 * removed in the experimental campaigns"), applied in both profiles before
 * the range pre-filter: corrected = reading - b(reading), with b linearly
 * interpolated in the table of (reading, bias) points of the configuration
 * and held constant beyond its ends; an empty table corrects nothing. The
 * table is what a characterisation such as lidar-static measures: reading
 * minus the known station distance, as a function of the reading. */
#include "estimator/estimator.h"

/* The slope of the bias into each point, computed once per configuration
 * (est_config_derive): no division per tick. */
void lidar_slopes(est_config_t *c)
{
    c->lidar_slope[0] = 0.0f;
    for (uint8_t i = 1; i < EST_LIDAR_BIAS_MAX; i++)
        c->lidar_slope[i] =
            i < c->lidar_bias_n ? (c->lidar_bias[i] - c->lidar_bias[i - 1]) / (c->lidar_bias_at[i] - c->lidar_bias_at[i - 1])
                                : 0.0f;
}

float lidar_correct(const est_config_t *c, float reading)
{
    uint8_t n = c->lidar_bias_n;
    if (n == 0)
        return reading;
    const float *at = c->lidar_bias_at;
    const float *b = c->lidar_bias;
    /* a reading is positive (est_step: over 1 cm), so its comparisons
     * with the points are those of the bit patterns */
    if (!est_gt_pos(reading, at[0]))
        return reading - b[0];
    if (!est_lt_pos(reading, at[n - 1]))
        return reading - b[n - 1];
    /* bisection: at[lo] <= reading < at[hi] */
    uint8_t lo = 0, hi = (uint8_t)(n - 1);
    while (hi - lo > 1) {
        uint8_t mid = (uint8_t)((lo + hi) >> 1);
        if (est_lt_pos(reading, at[mid]))
            hi = mid;
        else
            lo = mid;
    }
    return reading - (b[lo] + (reading - at[lo]) * c->lidar_slope[hi]);
}
