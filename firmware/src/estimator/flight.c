/* The flight profile (docs/estimator.md, "flight profile"): a well-posed
 * filter for what a PODA user flies with, built from the paper's own future
 * work (Conclusions): gravity removed in the world frame, process noise, the
 * LIDAR range as the height measurement, zero-velocity updates.
 *
 * Vertical: x = [h, v_z], h the height of the LIDAR above the surface below
 *   (the same state as Eq. 4's z, measured from the surface, not from z0).
 *   Predict with the world-frame vertical acceleration u = (R a)_z - g as
 *   the input, semi-implicit Euler v += dt u, h += dt v (Eq. 7 with Q > 0:
 *   the accelerometer noise enters as white acceleration noise of variance
 *   fl_acc_q, Q = q G G^T, G = [dt^2, dt]; A = [1 dt; 0 1]).
 *   Measure z = range * cos(roll) cos(pitch) (the bias-corrected range,
 *   tilt-compensated; unused beyond the tilt limit), H = [1 0], R = fl_range_r;
 *   a range whose innovation nu has nu^2 > fl_gate_k2 S is rejected, and
 *   after fl_reinit_n rejections in a row (a real step in the surface, such
 *   as the GVI plate) the height restarts from the range. Once the height
 *   has taken no range for fl_vel_tau (the LIDAR blind, out of range, turned
 *   away, or a faulty sensor), it holds: the vertical velocity decays as the
 *   horizontal one does (Gauss-Markov, no acceleration input), so the
 *   height moves by at most about v tau instead of running away on the
 *   accelerometer's slow errors, and its variance grows (flight_unaided).
 * Horizontal: x = [p, v] per axis (x forward, y left, world frame), driven
 *   by the world-frame acceleration, with a first-order Gauss-Markov
 *   velocity v_k = gm v_{k-1} + dt u, gm = 1 - dt/tau, p_k = p_{k-1} + dt v_k
 *   (semi-implicit Euler: A = [1 dt gm; 0 gm], G = [dt^2; dt]): nothing in
 *   this sensor set observes horizontal velocity, so its error is bounded
 *   by the model. The covariance recursion does not depend on the data and
 *   is the same for x and y, so one 2x2 block serves both (as in kf6.c).
 * At rest (for fl_still_n ticks in a row: no raw accelerometer axis changed
 *   by more than fl_still_counts since the tick before, which the motors'
 *   vibration never allows in flight, and | |a|^2 - g^2 | < fl_still_a2,
 *   which a smooth acceleration does not pass): a zero-velocity update of
 *   all three velocities, nothing integrated, the height's variance still
 *   growing by its process noise (flight_zupt).
 * Attitude: the gyro integration (attitude.c) with roll and pitch pulled
 *   towards the accelerometer's gravity direction (flight_tilt).
 * Each 2x2 covariance is kept as {pp, pv, vv}. */
#include "estimator/estimator.h"

void flight_init(est_state_t *s, const est_config_t *c)
{
    s->fl_pz[0] = c->fl_range_r;
    s->fl_pz[1] = 0.0f;
    s->fl_pz[2] = c->fl_p0_vz;
    s->fl_pxy[0] = c->var_floor; /* the displacement starts at exactly 0 */
    s->fl_pxy[1] = 0.0f;
    s->fl_pxy[2] = c->kf_p0_vel;
    s->fl_pxy_fixed = 0;
    s->fl_h_init = 0;
    s->fl_rejects = 0;
    s->fl_still = 0;
    s->fl_unaided = 0;
}

/* w = Rz(yaw) Ry(pitch) Rx(roll) a: body to world (Z-Y-X Euler angles),
 * sc = {sin roll, cos roll, sin pitch, cos pitch, sin yaw, cos yaw}. */
void flight_rotate(const float sc[6], const float a[3], float w[3])
{
    float y1 = sc[1] * a[1] - sc[0] * a[2];
    float z1 = sc[0] * a[1] + sc[1] * a[2];
    float x2 = sc[3] * a[0] + sc[2] * z1;
    w[2] = sc[3] * z1 - sc[2] * a[0];
    w[0] = sc[5] * x2 - sc[4] * y1;
    w[1] = sc[4] * x2 + sc[5] * y1;
}

/* P = A P A^T + Q for A = [1 b; 0 a] (a2 = a^2), Q = {qpp, qpv, qvv}:
 * pp + (2 b pv + b^2 vv + qpp) as pp + inc, inc = b (pv + (pv + b vv)) + qpp,
 * a function of pv and vv only. Returns inc. */
float flight_cov_predict(float p[3], float b, float a, float a2, const float q[3], float floor)
{
    float pv = p[1] + b * p[2];
    float inc = b * (p[1] + pv) + q[0];
    float pp = p[0] + inc;
    float vv = a2 * p[2] + q[2];
    pv = a * pv + q[1];
    p[0] = est_lt_pos(pp, floor) ? floor : pp;
    p[1] = pv;
    p[2] = est_lt_pos(vv, floor) ? floor : vv;
    return inc;
}

/* The horizontal covariance's prediction. Its velocity terms do not depend
 * on pp, and with no measurement they reach a fixed point (a few seconds
 * after a zero-velocity update, at 1 - a^2 a tick); a prediction from there
 * leaves them as they are and adds the same inc to pp, which is then all
 * this computes: the same bits as the whole prediction (fl_pxy_fixed, a
 * memo: flight_zupt and est_config_changed clear it). */
void flight_cov_predict_xy(est_state_t *s, const est_config_t *c)
{
    float *p = s->fl_pxy;
    if (s->fl_pxy_fixed) {
        float pp = p[0] + s->fl_pxy_inc;
        p[0] = est_lt_pos(pp, c->var_floor) ? c->var_floor : pp;
        return;
    }
    int32_t pv = est_ibits(p[1]), vv = est_ibits(p[2]);
    s->fl_pxy_inc = flight_cov_predict(p, c->fl_dtgm, c->fl_gm, c->fl_gm2, c->fl_qxy, c->var_floor);
    s->fl_pxy_fixed = est_ibits(p[1]) == pv && est_ibits(p[2]) == vv;
}

/* The same for A = [1 dt; 0 1] (the vertical filter). */
void flight_cov_predict_cv(float p[3], float dt, const float q[3], float floor)
{
    float pv = p[1] + dt * p[2];
    float pp = p[0] + dt * (p[1] + pv) + q[0];
    float vv = p[2] + q[2];
    pv = pv + q[1];
    p[0] = est_lt_pos(pp, floor) ? floor : pp;
    p[1] = pv;
    p[2] = est_lt_pos(vv, floor) ? floor : vv;
}

/* flight_cov_predict_cv through a memo: in flight (a prediction and a
 * range update every tick) the vertical covariance settles within seconds
 * on a fixed point (100 Hz) or a two-tick cycle (10 Hz), where the
 * prediction's inputs are those it has seen before. */
void flight_cov_predict_cv_memo(est_memo_t *m, float p[3], float dt, const float q[3], float floor)
{
    const float *v = est_memo_find(m, p); /* the key: p itself */
    if (v) {
        for (uint8_t i = 0; i < 3; i++)
            p[i] = v[i];
        return;
    }
    float *val = est_memo_claim(m, p);
    flight_cov_predict_cv(p, dt, q, floor);
    for (uint8_t i = 0; i < 3; i++)
        val[i] = p[i];
}

/* Q = q G G^T, G = [g0; dt] (est_config_derive: g0 = dt^2 for the
 * semi-implicit Euler steps of both filters). */
void flight_q(float q, float dt, float g0, float out[3])
{
    float qg = g0 * q;
    out[0] = g0 * qg;
    out[1] = dt * qg;
    out[2] = dt * (dt * q);
}

/* The gain k = P H^T / S (H = [1 0], S = sv = pp + r) and the updated
 * covariance P = (I - k H) P of a measurement of the position component,
 * its first row as pp - k0 pp = k0 r, pv - k0 pv = k1 r. */
void flight_pos_gain(float p[3], float sv, float r, float floor, float k[2])
{
    float inv_s = 1.0f / sv;
    float k0 = p[0] * inv_s;
    float k1 = p[1] * inv_s;
    float pp = k0 * r;
    float pv = k1 * r;
    float vv = p[2] - k1 * p[1];
    p[0] = est_lt_pos(pp, floor) ? floor : pp;
    p[1] = pv;
    p[2] = est_lt_pos(vv, floor) ? floor : vv;
    k[0] = k0;
    k[1] = k1;
}

/* The state update with that gain, innovation nu. */
void flight_pos_update(float *pos, float *vel, const float k[2], float nu)
{
    float k0 = k[0], k1 = k[1];
    *pos = *pos + k0 * nu;
    *vel = *vel + k1 * nu;
}

/* At rest (the zero-velocity condition): every velocity is zero, known to
 * fl_zupt_r, uncorrelated with the position, and nothing is integrated:
 * the limit of a zero-velocity Kalman update whose variance r is far below
 * the velocity's (the vibration-free accelerometer says the vehicle is on
 * the ground or on the bench). The displacement holds. */
/* At rest: every velocity zero (known to fl_zupt_r), nothing integrated.
 * The height keeps the height term of its process noise (fl_qz[0]), so the
 * range still moves it: a still vehicle's height changes when the surface
 * below does or the board is moved slowly, and a variance that only shrank
 * would freeze it (lidar-static's 5 cm station steps were left up to 6 cm
 * behind). */
void flight_zupt(est_state_t *s, const est_config_t *c)
{
    float r = c->fl_zupt_r;
    for (uint8_t i = 0; i < 3; i++)
        s->vel[i] = 0.0f;
    s->fl_pxy[1] = 0.0f;
    s->fl_pxy[2] = r;
    s->fl_pxy_fixed = 0;
    s->fl_pz[1] = 0.0f;
    s->fl_pz[2] = r;
    if (s->fl_h_init)
        s->fl_pz[0] = s->fl_pz[0] + c->fl_qz[0];
}

/* The range as a height measurement: tilt limit, gate, re-initialisation.
 * 1 when the height took the range (first, accepted or restarted from it). */
uint8_t flight_range(est_state_t *s, const est_config_t *c, float range, float cos_tilt)
{
    if (est_lt_pos(cos_tilt, c->fl_cos_tilt))
        return 0;
    float z = range * cos_tilt;
    float *p = s->fl_pz;
    if (!s->fl_h_init) {
        s->pos[2] = z;
        s->vel[2] = 0.0f;
        p[0] = c->fl_range_r;
        p[1] = 0.0f;
        p[2] = c->fl_p0_vz;
        s->fl_h_init = 1;
        return 1;
    }
    float nu = z - s->pos[2];
    float sv = p[0] + c->fl_range_r;
    if (est_gt_pos(nu * nu, c->fl_gate_k2 * sv)) {
        s->fl_rejects++;
        if (s->fl_rejects >= c->fl_reinit_n) {
            s->pos[2] = z;
            p[0] = c->fl_range_r;
            p[1] = 0.0f;
            s->fl_rejects = 0;
            return 1;
        }
        return 0;
    }
    s->fl_rejects = 0;
    /* the gain and the covariance depend on the covariance and the
     * configuration only: memoised (the fixed point of predict + update) */
    float k[2];
    est_memo_t *m = &s->fl_pz_upd;
    const float *v = est_memo_find(m, p); /* the key: p itself */
    if (v) {
        for (uint8_t i = 0; i < 3; i++)
            p[i] = v[i];
        k[0] = v[3];
        k[1] = v[4];
    } else {
        float *val = est_memo_claim(m, p);
        flight_pos_gain(p, sv, c->fl_range_r, c->var_floor, k);
        for (uint8_t i = 0; i < 3; i++)
            val[i] = p[i];
        val[3] = k[0];
        val[4] = k[1];
    }
    flight_pos_update(&s->pos[2], &s->vel[2], k, nu);
    return 1;
}

/* 1 once the height has taken no range for fl_vel_tau: it then holds
 * (the float test only when a tick went without one). */
uint8_t flight_unaided(const est_state_t *s, const est_config_t *c)
{
    return s->fl_unaided != 0 && !est_lt_pos((float)s->fl_unaided * c->dt, c->fl_vel_tau);
}

/* Roll and pitch corrected towards the accelerometer's gravity direction
 * (a complementary filter, gain dt/fl_att_tau): small angles, roll_g =
 * a_y/a_z, pitch_g = -a_x/a_z (tan^-1 of either to 3e-4 rad below 0.1 rad),
 * only while upright (a_z > g/2). The gyro integration's drift is slow, the
 * vibration's gravity-direction noise fast: a time constant of seconds keeps
 * the first bounded and averages the second. */
void flight_tilt(est_state_t *s, const est_config_t *c)
{
    const float *a = s->acc_cal;
    if (!est_gt_pos(a[2], c->fl_half_g))
        return;
    /* att + k (g_angle - att) as (1 - k) att + (k / a_z) a */
    float kinv = c->fl_att_k / a[2];
    s->att[0] = c->fl_att_1mk * s->att[0] + kinv * a[1];
    s->att[1] = c->fl_att_1mk * s->att[1] - kinv * a[0];
}

/* 1 if no raw axis changed by more than `counts` since the last tick
 * (integer arithmetic: the cheap test that fails on every vibrating tick). */
uint8_t flight_calm(est_state_t *s, const int16_t raw[3], uint16_t counts)
{
    uint8_t calm = s->fl_prev_set;
    for (uint8_t i = 0; i < 3; i++) {
        int32_t d = (int32_t)raw[i] - (int32_t)s->fl_prev_accel[i];
        if (d < 0)
            d = -d;
        if (d > (int32_t)counts)
            calm = 0;
        s->fl_prev_accel[i] = raw[i];
    }
    s->fl_prev_set = 1;
    return calm;
}

void flight_step(est_state_t *s, const est_config_t *c, const int16_t raw[3], uint8_t accel_ok, uint8_t range_ok,
                 float range)
{
    float sc[6];
    if (accel_ok && s->gyro_n >= c->gyro_bias_n)
        flight_tilt(s, c);
    trig_sincos(s->att[0], &sc[0], &sc[1]);
    trig_sincos(s->att[1], &sc[2], &sc[3]);
    if (accel_ok) {
        const float *a = s->acc_cal;
        /* stillness: calm raw counts and | |a|^2 - g^2 | small, fl_still_n
         * ticks in a row */
        uint8_t still = 0;
        if (flight_calm(s, raw, c->fl_still_counts)) {
            float a2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
            float d = a2 - c->fl_g2;
            still = est_abs_lt(d, c->fl_still_a2);
        }
        if (still) {
            if (s->fl_still < c->fl_still_n)
                s->fl_still++;
        } else {
            s->fl_still = 0;
        }
        if (s->fl_still >= c->fl_still_n) {
            flight_zupt(s, c);
        } else {
            float dt = c->dt;
            float w[3];
            trig_sincos(s->att[2], &sc[4], &sc[5]);
            flight_rotate(sc, s->acc_f.x, w);
            /* vertical: starts at the first usable range */
            if (s->fl_h_init) {
                if (flight_unaided(s, c)) {
                    /* no range for fl_vel_tau: the height holds */
                    s->vel[2] = c->fl_gm * s->vel[2];
                    s->pos[2] = s->pos[2] + dt * s->vel[2];
                    flight_cov_predict(s->fl_pz, c->fl_dtgm, c->fl_gm, c->fl_gm2, c->fl_qz, c->var_floor);
                } else {
                    float u = w[2] - c->g;
                    s->vel[2] = s->vel[2] + dt * u;
                    s->pos[2] = s->pos[2] + dt * s->vel[2];
                    flight_cov_predict_cv_memo(&s->fl_pz_pred, s->fl_pz, dt, c->fl_qz, c->var_floor);
                }
            }
            /* horizontal, Gauss-Markov velocity, semi-implicit Euler */
            for (uint8_t i = 0; i < 2; i++) {
                s->vel[i] = c->fl_gm * s->vel[i] + dt * w[i];
                s->pos[i] = s->pos[i] + dt * s->vel[i];
            }
            flight_cov_predict_xy(s, c);
        }
    }
    if (range_ok && flight_range(s, c, range, sc[1] * sc[3]))
        s->fl_unaided = 0;
    else if (s->fl_unaided < 0xFFFFu)
        s->fl_unaided++;
}
