//! Mirrors `firmware/src/state_frame.c`: the State frame's body from the
//! estimator's state, the calibration's accumulators and the configuration
//! ([`state_frame_fill`], field for field as the C fills it), and the way
//! back ([`state_from_frame`]): the reference built from a State frame, so
//! a host that lost frames checks on from the tick after it.
//!
//! The memo tables (`est_memo_t`) are not in the frame: they hold results
//! the covariance and the configuration determine, the same f32 values as
//! recomputing them, so a state loaded with empty memos computes the same
//! bits (the checker's resume tests hold the firmware, whose memos are
//! warm, to that).

use crate::calib::{Calib6, CAL6_POSITIONS};
use crate::estimator::{EstConfig, EstMemo, EstState};
use crate::kf1d::{Kf1d, Kf1d3};
use crate::main_calib::CalSequence;
use poda_proto::State;

/// `PODA_STATE_EVERY`'s default (firmware/src/state_frame.h): a State frame every this many ticks.
pub const STATE_EVERY: u8 = 2;

/// `config_crc`: CRC-16/CCITT-FALSE of the configuration's wire form with
/// `effective_seq`, `source` and `lidar_bias_source` zero.
pub fn config_crc(c: &EstConfig) -> u16 {
    let mut w = c.to_wire(0, 0);
    w.lidar_bias_source = 0;
    let mut body = Vec::with_capacity(poda_proto::Config::SIZE);
    w.encode(&mut body);
    poda_proto::crc::crc16(&body)
}

/// `state_frame_fill`: the State frame's body for the state after tick `seq`.
pub fn state_frame_fill(seq: u32, s: &EstState, c: &EstConfig, cal: &CalSequence, every: u8) -> State {
    let k = cal.calib6();
    let mut cal_sum = [0i32; 3 * CAL6_POSITIONS];
    for p in 0..CAL6_POSITIONS {
        for j in 0..3 {
            cal_sum[3 * p + j] = k.sum[p][j];
        }
    }
    State {
        seq,
        every,
        config_crc: config_crc(c),
        acc_cal: s.acc_cal,
        acc_f_x: s.acc_f.x,
        acc_f_p: s.acc_f.p,
        acc_f_init: u8::from(s.acc_f.init),
        range_f_x: s.range_f.x,
        range_f_p: s.range_f.p,
        range_f_init: u8::from(s.range_f.init),
        gyro_sum: s.gyro_sum,
        gyro_n: s.gyro_n,
        gyro_bias: s.gyro_bias,
        att: s.att,
        pos: s.pos,
        vel: s.vel,
        p: s.p,
        z0: s.z0,
        range_c: s.range_c,
        fused_h: s.fused_h,
        z0_set: u8::from(s.z0_set),
        flags: s.flags,
        fl_pz: s.fl_pz,
        fl_pxy: s.fl_pxy,
        fl_rejects: s.fl_rejects,
        fl_unaided: s.fl_unaided,
        fl_still: s.fl_still,
        fl_h_init: u8::from(s.fl_h_init),
        fl_prev_accel: s.fl_prev_accel,
        fl_prev_set: u8::from(s.fl_prev_set),
        cal_sum,
        cal_count: k.count,
        cal_n: k.n,
        cal_settle: k.settle,
        cal_stable: k.stable,
        cal_last_pos: k.last_pos,
        cal_active: cal.active_code(),
    }
}

/// The inverse of [`state_frame_fill`]: the estimator state (with empty
/// memos) and the calibration sequence a State frame describes.
pub fn state_from_frame(w: &State) -> (EstState, CalSequence) {
    let s = EstState {
        acc_cal: w.acc_cal,
        acc_f: Kf1d3 { x: w.acc_f_x, p: w.acc_f_p, init: w.acc_f_init != 0, memo: EstMemo::default() },
        range_f: Kf1d { x: w.range_f_x, p: w.range_f_p, init: w.range_f_init != 0, memo: EstMemo::default() },
        gyro_sum: w.gyro_sum,
        gyro_n: w.gyro_n,
        gyro_bias: w.gyro_bias,
        att: w.att,
        pos: w.pos,
        vel: w.vel,
        p: w.p,
        z0: w.z0,
        range_c: w.range_c,
        fused_h: w.fused_h,
        z0_set: w.z0_set != 0,
        flags: w.flags,
        fl_pz: w.fl_pz,
        fl_pxy: w.fl_pxy,
        fl_rejects: w.fl_rejects,
        fl_unaided: w.fl_unaided,
        fl_still: w.fl_still,
        fl_h_init: w.fl_h_init != 0,
        fl_prev_accel: w.fl_prev_accel,
        fl_prev_set: w.fl_prev_set != 0,
        ..EstState::default()
    };
    let mut k = Calib6::default();
    for p in 0..CAL6_POSITIONS {
        for j in 0..3 {
            k.sum[p][j] = w.cal_sum[3 * p + j];
        }
    }
    k.count = w.cal_count;
    k.n = w.cal_n;
    k.settle = w.cal_settle;
    k.stable = w.cal_stable;
    k.last_pos = w.cal_last_pos;
    (s, CalSequence::from_parts(k, w.cal_active))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{EstInput, Estimator};
    use poda_proto::dev;

    fn input(k: u32) -> EstInput {
        let shake = if k.is_multiple_of(2) { 20 } else { -20 };
        let lidar = if k % 37 == 5 { 0 } else { 120 + (k % 9) as u16 };
        EstInput { accel: [shake, -shake, 264 + shake], gyro: [3, -2, 1], lidar_cm: lidar, health: dev::ALL }
    }

    /// A reference loaded from the frame of a running one (warm memos)
    /// goes on bit for bit with empty memos: the memos change no value.
    #[test]
    fn a_state_loaded_from_its_frame_goes_on_bit_for_bit_with_empty_memos() {
        for config in [EstConfig::default_for(0.1), EstConfig::paper_for(0.1)] {
            let mut a = Estimator::new(config);
            let mut cal = CalSequence::default();
            cal.start(3, 1);
            for k in 0..300 {
                cal.step(dev::ALL, input(k).accel);
                a.step(&input(k));
            }
            assert!(a.state.acc_f.memo.set != 0, "the memos are warm");
            let w = state_frame_fill(299, &a.state, &a.config, &cal, STATE_EVERY);
            let (s, cal2) = state_from_frame(&w);
            assert_eq!(cal2, cal);
            assert_eq!(s.acc_f.memo.set, 0, "no memo comes from the frame");
            let mut b = Estimator { config: a.config, state: s };
            assert_eq!(state_frame_fill(299, &b.state, &b.config, &cal2, STATE_EVERY), w, "the frame round-trips");
            for k in 300..600 {
                a.step(&input(k));
                b.step(&input(k));
                let (oa, ob) = (a.outputs(), b.outputs());
                for ((n, i, x), (_, _, y)) in oa.floats().zip(ob.floats()) {
                    assert_eq!(x.to_bits(), y.to_bits(), "tick {k}: {n}[{i}]");
                }
                assert_eq!(oa.est_flags, ob.est_flags);
            }
            let mut a2 = a.state;
            let mut b2 = b.state;
            for m in [&mut a2, &mut b2] {
                m.acc_f.memo = Default::default();
                m.range_f.memo = Default::default();
                m.fl_pz_pred = Default::default();
                m.fl_pz_upd = Default::default();
                m.cal_raw = None;
            }
            assert_eq!(a2, b2, "the whole state agrees, memos aside");
        }
    }

    #[test]
    fn the_configuration_crc_tells_configurations_apart() {
        let a = EstConfig::default_for(0.1);
        let mut b = a;
        b.acc_f.q = 0.05;
        assert_ne!(config_crc(&a), config_crc(&b));
        assert_eq!(config_crc(&a), config_crc(&EstConfig::from_wire(&a.to_wire(7, 3))));
    }
}
