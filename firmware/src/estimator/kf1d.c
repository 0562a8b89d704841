/* 1-D Kalman low-pass pre-filter (Sections 2.2 and 2.5): a random-walk
 * state x observed directly, x_k = x_{k-1} + w (var q), z_k = x_k + v
 * (var r). The first measurement initialises the state with variance r.
 * The variance recursion does not depend on the data, so filters with the
 * same parameters started together share it (kf1d3_t). */
#include "estimator/estimator.h"

/* Predicts the variance, returns the gain, updates the variance. The
 * memo m returns the stored result when the variance is one it was
 * computed from: the recursion reaches its fixed point within 50 ticks
 * (33 for the range filter's defaults), then no division per tick
 * (est_config_changed forgets it). */
float kf1d_gain(float *p, const kf1d_params_t *par, float floor, est_memo_t *m)
{
    float key = *p;
    const float *v = est_memo_find1(m, key);
    if (v) {
        *p = v[0];
        return v[1];
    }
    float pp = *p + par->q;       /* predict */
    float k = pp / (pp + par->r); /* gain */
    float pn = k * par->r;        /* correct: (1 - k) pp = k r */
    *p = est_lt_pos(pn, floor) ? floor : pn;
    float *val = est_memo_claim1(m, key);
    val[0] = *p;
    val[1] = k;
    return k;
}

void kf1d_step(kf1d_t *f, const kf1d_params_t *par, float floor, float z)
{
    if (!f->init) {
        f->x = z;
        f->p = par->r;
        f->init = 1;
        return;
    }
    float k = kf1d_gain(&f->p, par, floor, &f->memo);
    f->x = f->x + k * (z - f->x);
}

void kf1d3_step(kf1d3_t *f, const kf1d_params_t *par, float floor, const float z[3])
{
    if (!f->init) {
        for (uint8_t i = 0; i < 3; i++)
            f->x[i] = z[i];
        f->p = par->r;
        f->init = 1;
        return;
    }
    float k = kf1d_gain(&f->p, par, floor, &f->memo);
    for (uint8_t i = 0; i < 3; i++)
        f->x[i] = f->x[i] + k * (z[i] - f->x[i]);
}
