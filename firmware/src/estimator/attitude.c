/* Gyro bias calibration and attitude from the rate gyros (Section 2.3):
 * the bias is the mean of the first N samples at rest (as the Arduino
 * zeroCalibrate functions do), then roll, pitch and yaw are the integrals
 * of the bias-corrected body rates (small-angle, one Euler step per tick). */
#include "estimator/estimator.h"

/* ITG-3205 at FS_SEL = 3: 14.375 counts per deg/s; in rad/s per count:
 * (pi / 180) / 14.375. */
#define GYRO_RAD_PER_COUNT 1.2141421e-3f

void gyro_bias_add(est_state_t *s, const int16_t raw[3], uint16_t n)
{
    for (uint8_t i = 0; i < 3; i++)
        s->gyro_sum[i] += raw[i];
    s->gyro_n++;
    if (s->gyro_n == n) {
        float fn = (float)n;
        for (uint8_t i = 0; i < 3; i++)
            s->gyro_bias[i] = (float)s->gyro_sum[i] / fn;
    }
}

void attitude_step(est_state_t *s, const int16_t raw[3], float dt)
{
    for (uint8_t i = 0; i < 3; i++) {
        float rate = ((float)raw[i] - s->gyro_bias[i]) * GYRO_RAD_PER_COUNT;
        s->att[i] = s->att[i] + rate * dt;
    }
}
