/* sin and cos from + - * and an int conversion only (DESIGN.md §4: the
 * avr-libc sinf/cosf are not reproducible bit for bit), for the flight
 * profile's rotation of the acceleration into the world frame and its tilt
 * compensation of the range; harness/reference/src/trig.rs computes the
 * same f32 operations in the same order.
 *
 * An angle within [-pi/4, pi/4] (roll and pitch in flight, yaw near its
 * start) is used as it is; another is reduced to r = x - q pi/2 with q the
 * nearest integer to x 2/pi (pi/2 in two f32 parts, Cody-Waite), |r| <= pi/4,
 * and q mod 4 picks the quadrant. Then Taylor polynomials
 *   sin r = r - r^3/3! + r^5/5!    (|error| <= r^7/7!: 3.7e-5 at pi/4, 1.6e-10 at 0.1)
 *   cos r = 1 - r^2/2! + r^4/4!    (|error| <= r^6/6!: 3.3e-4 at pi/4, 1.4e-9 at 0.1)
 * (the degree is the cycle budget's: the estimator uses these for tilts of
 * a few degrees, where the error is below f32 resolution; at the reduced
 * range's edge the 3e-4 is 3 mm/s^2 of gravity, far below the vibration).
 * Below |x| < 1/32 rad (1.8 degrees: a level board's roll and pitch, a yaw
 * near its start) one term less of each,
 *   sin x = x - x^3/3!    (|error| <= x^5/5!: 2.5e-10, 8e-9 of sin x)
 *   cos x = 1 - x^2/2!    (|error| <= x^4/4!: 4.1e-8, under one ulp of cos x)
 * two multiplications and two additions less on the estimator's most
 * frequent calls (its worst ticks are those of a still board).
 * |x| is clamped to 1e5 rad: beyond, an f32 angle has no fraction of a
 * turn left. */
#include "estimator/estimator.h"

#define SMALL 0.03125f /* 1/32, exact */
#define PIO4 0.78539819f
#define TWO_OVER_PI 0.63661975f
#define PIO2_HI 1.5707964f
#define PIO2_LO_NEG 4.3711388e-8f /* PIO2_HI - pi/2 */

void trig_sincos(float x, float *s, float *c)
{
    if (est_abs_lt(x, SMALL)) {
        float x2 = x * x;
        *s = x + (x * x2) * -1.6666667e-1f;
        *c = 1.0f + x2 * -0.5f;
        return;
    }
    int32_t q = 0;
    float r = x;
    if (!est_abs_lt(x, PIO4)) { /* |x| < pi/4 (estimator.h: on the bit patterns) */
        /* the clamp and the sign on the bit patterns (|x| >= pi/4 here) */
        if (!est_abs_lt(x, 1.0e5f))
            x = est_ibits(x) < 0 ? -1.0e5f : 1.0e5f;
        float t = x * TWO_OVER_PI;
        q = (int32_t)(est_ibits(t) < 0 ? t - 0.5f : t + 0.5f);
        float fq = (float)q;
        r = (x - fq * PIO2_HI) + fq * PIO2_LO_NEG;
    }
    float r2 = r * r;
    float sn = r + (r * r2) * (-1.6666667e-1f + r2 * 8.3333333e-3f);
    float cs = 1.0f + r2 * (-0.5f + r2 * 4.1666668e-2f);
    switch ((uint8_t)(q & 3)) {
    case 0:
        *s = sn;
        *c = cs;
        break;
    case 1:
        *s = cs;
        *c = -sn;
        break;
    case 2:
        *s = -sn;
        *c = -cs;
        break;
    default:
        *s = -cs;
        *c = sn;
        break;
    }
}
