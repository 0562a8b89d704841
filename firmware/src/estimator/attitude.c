/* Gyro bias calibration and attitude from the rate gyros (Section 2.3):
 * the bias is the mean of the first N samples at rest (as the Arduino
 * zeroCalibrate functions do), then roll, pitch and yaw are the integrals
 * of the bias-corrected body rates (small-angle, one Euler step per tick). */
#include "estimator/estimator.h"


void gyro_bias_add(est_state_t *s, const int16_t raw[3], uint16_t n)
{
    for (uint8_t i = 0; i < 3; i++)
        s->gyro_sum[i] += raw[i];
    s->gyro_n++;
    if (s->gyro_n == n) {
        float inv_n = 1.0f / (float)n; /* one division for the three axes */
        for (uint8_t i = 0; i < 3; i++)
            s->gyro_bias[i] = (float)s->gyro_sum[i] * inv_n;
    }
}

/* k_dt = GYRO_RAD_PER_COUNT * dt (est_config_derive): the angle increment per count. */
void attitude_step(est_state_t *s, const int16_t raw[3], float k_dt)
{
    for (uint8_t i = 0; i < 3; i++)
        s->att[i] = s->att[i] + ((float)raw[i] - s->gyro_bias[i]) * k_dt;
}
