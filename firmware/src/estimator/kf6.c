/* The 6-state position/velocity Kalman filter, Eqs. (4)-(12), "paper"
 * profile, implemented literally (docs/estimator.md gives the reading):
 *   state x = [x y z vx vy vz]^T, input u = the calibrated, pre-filtered
 *   acceleration (gravity removed from z), measurement z = the same
 *   acceleration, observed through H = [0 I/dt] (Eq. 6), Q = 0, R = r I.
 *
 * Structure used for speed (the result is the same filter):
 * - A, B and H of Eq. (6) are block diagonal per axis, so the 6x6 products
 *   of Eqs. (8)-(11) reduce to three 2-state filters with 2x2 covariances;
 *   every other entry is zero and stays zero.
 * - The covariance and gain recursions, Eqs. (8), (9), (11), do not depend
 *   on the measurements, and A, H, R and P0 are the same for each axis, so
 *   the three 2x2 blocks are equal: one symmetric block [pp pv; pv vv] and
 *   one gain serve all three axes. */
#include "estimator/estimator.h"

void kf6_init(est_state_t *s, const est_config_t *c)
{
    for (uint8_t i = 0; i < 3; i++) {
        s->pos[i] = 0.0f;
        s->vel[i] = 0.0f;
    }
    s->p[0] = c->kf_p0_pos;
    s->p[1] = 0.0f;
    s->p[2] = c->kf_p0_vel;
}

/* Eqs. (8), (9), (11) for one 2x2 block p = {pp, pv, vv}; h = 1/dt. */
void kf6_cov_step(float p[3], float dt, float h, float r, float floor, float *k0, float *k1)
{
    /* Eq. (8): P = A P A^T (+ Q = 0), A = [1 dt; 0 1]. */
    float pv = p[1] + dt * p[2];
    float pp = p[0] + dt * p[1] + dt * pv;
    float vv = p[2];
    /* Eq. (9): K = P H^T (H P H^T + R)^-1, H = [0 h]. */
    float s = vv * h * h + r;
    float hs = h / s;
    *k0 = pv * hs;
    *k1 = vv * hs;
    /* Eq. (11): P = (I - K H) P, K H = [0 k0 h; 0 k1 h]. */
    float a = *k0 * h;
    float b = *k1 * h;
    float n0 = pp - a * pv;
    float n1 = pv - a * vv;
    float n2 = vv - b * vv;
    p[0] = n0 < floor ? floor : n0;
    p[1] = n1;
    p[2] = n2 < floor ? floor : n2;
}

/* Eqs. (7) and (10) for one axis. */
void kf6_axis_update(float *pos, float *vel, float u, float z, float dt, float half_dt2, float h, float k0, float k1)
{
    /* Eq. (7): x = A x + B u, B = [dt^2/2; dt]. */
    float xp = *pos + dt * *vel + half_dt2 * u;
    float xv = *vel + dt * u;
    /* Eq. (10): x = x + K (z - H x). */
    float innov = z - h * xv;
    *pos = xp + k0 * innov;
    *vel = xv + k1 * innov;
}

void kf6_step(est_state_t *s, const est_config_t *c, const float acc[3])
{
    float dt = c->dt;
    float h = 1.0f / dt;
    float half_dt2 = 0.5f * dt * dt;
    float k0, k1;
    kf6_cov_step(s->p, dt, h, c->kf_r, c->var_floor, &k0, &k1);
    for (uint8_t i = 0; i < 3; i++) {
        float u = i == 2 ? acc[i] - c->g : acc[i];
        kf6_axis_update(&s->pos[i], &s->vel[i], u, u, dt, half_dt2, h, k0, k1);
    }
}
