/* Accelerometer calibration, Section 2.3.
 * Eq. (1): a_c = A_m diag(1/s) (a - o); Eq. (2) rearranges it as
 * a_c = X u with u = [a_x a_y a_z 1]^T and the 3x4 matrix X; Eq. (3) is the
 * least-squares solution X = a_c u^T (u u^T)^-1 over the six static
 * positions (each axis at +1 g and -1 g). a_c is normalised (|a_c| = 1 g);
 * the estimator works in m/s^2, so the result is scaled by g. */
#include "estimator/estimator.h"

/* ADXL345 full resolution: 3.9 mg per count. */
#define ADXL_G_PER_COUNT 3.9e-3f
/* Orientation classification thresholds, in counts (256 counts = 1 g). */
#define CAL6_MIN_DOMINANT 200 /* 0.78 g on the axis that sees gravity */
#define CAL6_MAX_OTHER 77     /* 0.30 g on the other two */

void calib_default(float x[12])
{
    for (uint8_t i = 0; i < 12; i++)
        x[i] = 0.0f;
    x[0] = ADXL_G_PER_COUNT;
    x[5] = ADXL_G_PER_COUNT;
    x[10] = ADXL_G_PER_COUNT;
}

/* Eq. (2): a_c = X [a_x a_y a_z 1]^T, then times g (m/s^2). */
void calib_apply(const float xg[12], const int16_t raw[3], float out[3])
{
    float ax = (float)raw[0], ay = (float)raw[1], az = (float)raw[2];
    for (uint8_t i = 0; i < 3; i++) {
        const float *row = xg + 4 * i;
        out[i] = row[0] * ax + row[1] * ay + row[2] * az + row[3];
    }
}

void calib6_start(calib6_t *c, uint16_t n, uint16_t settle)
{
    for (uint8_t p = 0; p < CAL6_POSITIONS; p++) {
        c->sum[p][0] = c->sum[p][1] = c->sum[p][2] = 0;
        c->count[p] = 0;
    }
    c->n = n;
    c->settle = settle;
    c->stable = 0;
    c->last_pos = 0xFF;
    c->active = 1;
}

static int16_t iabs16(int16_t v)
{
    return v < 0 ? (int16_t)-v : v;
}

/* Which of the six positions a raw sample is in: 2*axis + (1 if gravity is
 * along the negative axis), or 0xFF when no axis clearly sees 1 g. */
uint8_t calib6_classify(const int16_t raw[3])
{
    for (uint8_t a = 0; a < 3; a++) {
        int16_t b = raw[(a + 1) % 3], c = raw[(a + 2) % 3];
        if (iabs16(raw[a]) >= CAL6_MIN_DOMINANT && iabs16(b) <= CAL6_MAX_OTHER && iabs16(c) <= CAL6_MAX_OTHER)
            return (uint8_t)(2 * a + (raw[a] < 0 ? 1 : 0));
    }
    return 0xFF;
}

/* Adds one sample: counted for its position once the orientation has held
 * for `settle` samples, until that position has n. Returns 1 when all six
 * positions are complete. */
uint8_t calib6_add(calib6_t *c, const int16_t raw[3])
{
    uint8_t pos = calib6_classify(raw);
    if (pos == 0xFF || pos != c->last_pos) {
        c->last_pos = pos;
        c->stable = 0;
    } else if (c->stable < c->settle) {
        c->stable++;
    } else if (c->count[pos] < c->n) {
        for (uint8_t j = 0; j < 3; j++)
            c->sum[pos][j] += raw[j];
        c->count[pos]++;
    }
    for (uint8_t p = 0; p < CAL6_POSITIONS; p++)
        if (c->count[p] < c->n)
            return 0;
    return 1;
}

/* Eq. (3): X = A U^T (U U^T)^-1, U = [u_1 .. u_6] (4x6) the mean raw sample
 * of each position with a 1 appended, A (3x6) the unit gravity vector each
 * position should read. (U U^T) is inverted by Gauss-Jordan elimination
 * with partial pivoting. Returns 0 if it is singular. */
uint8_t calib6_solve(const calib6_t *c, float x[12])
{
    float u[CAL6_POSITIONS][4];
    for (uint8_t p = 0; p < CAL6_POSITIONS; p++) {
        float n = (float)c->count[p];
        for (uint8_t j = 0; j < 3; j++)
            u[p][j] = (float)c->sum[p][j] / n;
        u[p][3] = 1.0f;
    }
    /* M = U U^T (4x4) augmented with I, and B = A U^T (3x4). */
    float m[4][8];
    float b[3][4];
    for (uint8_t j = 0; j < 4; j++) {
        for (uint8_t k = 0; k < 4; k++) {
            float s = 0.0f;
            for (uint8_t p = 0; p < CAL6_POSITIONS; p++)
                s = s + u[p][j] * u[p][k];
            m[j][k] = s;
            m[j][4 + k] = j == k ? 1.0f : 0.0f;
        }
    }
    for (uint8_t i = 0; i < 3; i++) {
        for (uint8_t k = 0; k < 4; k++) {
            /* A[i][p] is +1 for position 2i, -1 for 2i+1, 0 otherwise. */
            b[i][k] = u[2 * i][k] - u[2 * i + 1][k];
        }
    }
    for (uint8_t col = 0; col < 4; col++) {
        uint8_t piv = col;
        float best = m[col][col] < 0.0f ? -m[col][col] : m[col][col];
        for (uint8_t r = (uint8_t)(col + 1); r < 4; r++) {
            float v = m[r][col] < 0.0f ? -m[r][col] : m[r][col];
            if (v > best) {
                best = v;
                piv = r;
            }
        }
        if (!(best > 1e-20f))
            return 0;
        if (piv != col) {
            for (uint8_t k = 0; k < 8; k++) {
                float t = m[col][k];
                m[col][k] = m[piv][k];
                m[piv][k] = t;
            }
        }
        float d = m[col][col];
        for (uint8_t k = 0; k < 8; k++)
            m[col][k] = m[col][k] / d;
        for (uint8_t r = 0; r < 4; r++) {
            if (r == col)
                continue;
            float f = m[r][col];
            for (uint8_t k = 0; k < 8; k++)
                m[r][k] = m[r][k] - f * m[col][k];
        }
    }
    /* X = B M^-1 */
    for (uint8_t i = 0; i < 3; i++) {
        for (uint8_t k = 0; k < 4; k++) {
            float s = 0.0f;
            for (uint8_t j = 0; j < 4; j++)
                s = s + b[i][j] * m[j][4 + k];
            x[4 * i + k] = s;
        }
    }
    return 1;
}
