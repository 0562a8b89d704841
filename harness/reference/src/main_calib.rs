//! Mirrors the calibration sequencing of `firmware/src/main.c`: the
//! six-position procedure (`calib6_t cal`) started by a StartCalibration
//! command (`handle_commands`), fed each tick's accelerometer sample while
//! it is healthy (`estimate`: the tick's CALIBRATING flag), and, once all
//! six positions are complete (`cal.active = 2`), solved and reported after
//! that tick's frame (`finish_calibration`).

use crate::calib::{Calib6, CAL6_POSITIONS};

use poda_proto::dev::ACCEL as DEV_ACCEL;

/// What `finish_calibration` reports (the CalResult frame's body).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalReport {
    /// `calib6_solve` succeeded (the matrix was not singular).
    pub ok: bool,
    pub n: u16,
    /// Per position, the x/y/z sums (`r.sums[3 * p + j] = cal.sum[p][j]`).
    pub sums: [i32; 3 * CAL6_POSITIONS],
    /// The solved X (zero when not `ok`).
    pub x: [f32; 12],
}

/// `cal` of main.c and the steps that use it. Like main.c's static
/// `calib6_t`, it starts zeroed and keeps its sums after a calibration
/// finished (the State frame carries them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CalSequence {
    cal: Calib6,
    /// All six positions complete, solved after this tick's frame (`cal.active == 2`).
    complete: bool,
}

impl CalSequence {
    /// `handle_commands`, StartCalibration: `calib6_start(&cal, n, settle)`.
    pub fn start(&mut self, n: u16, settle: u16) {
        self.cal = Calib6::start(n, settle);
        self.complete = false;
    }

    /// A calibration is collecting samples (`cal.active == 1`).
    pub fn active(&self) -> bool {
        self.cal.active
    }

    /// `estimate`: while the procedure is active and the accelerometer
    /// healthy, the tick's sample goes into it (`calib6_add`); returns
    /// whether this tick was calibrating (its CALIBRATING flag). When the
    /// sample completed all six positions the procedure stops collecting
    /// (`cal.active = 2`: solved after this tick's frame).
    pub fn step(&mut self, health: u8, accel: [i16; 3]) -> bool {
        if !self.cal.active || health & DEV_ACCEL == 0 {
            return false;
        }
        if self.cal.add(accel) {
            self.cal.active = false;
            self.complete = true;
        }
        true
    }

    /// `finish_calibration`: solves Eq. (3) from the sums and reports;
    /// the procedure ends (`cal.active = 0`, the sums kept). None if no
    /// calibration completed since the last one finished.
    pub fn finish(&mut self) -> Option<CalReport> {
        if !self.complete {
            return None;
        }
        self.complete = false;
        let cal = &self.cal;
        let solved = cal.solve();
        let mut sums = [0i32; 3 * CAL6_POSITIONS];
        for p in 0..CAL6_POSITIONS {
            for j in 0..3 {
                sums[3 * p + j] = cal.sum[p][j];
            }
        }
        Some(CalReport { ok: solved.is_some(), n: cal.n, sums, x: solved.unwrap_or([0.0; 12]) })
    }

    /// The procedure's accumulators (zero until a calibration is started).
    pub fn calib6(&self) -> &Calib6 {
        &self.cal
    }

    /// main.c's `cal.active`: 0 idle, 1 collecting, 2 complete (solved
    /// after this tick's frame).
    pub fn active_code(&self) -> u8 {
        if self.cal.active {
            1
        } else if self.complete {
            2
        } else {
            0
        }
    }

    /// The sequence as main.c's `cal` holds it: the accumulators and the
    /// `active` code (a State frame's; a code above 2 is taken as 2).
    pub fn from_parts(mut cal: Calib6, active: u8) -> Self {
        cal.active = active == 1;
        Self { cal, complete: active >= 2 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unhealthy_accelerometer_sample_is_not_calibrating_and_not_counted() {
        let mut s = CalSequence::default();
        assert!(!s.step(DEV_ACCEL, [0, 0, 256]), "nothing started");
        s.start(1, 0);
        assert!(!s.step(0, [0, 0, 256]));
        assert!(s.step(DEV_ACCEL, [0, 0, 256]));
        assert_eq!(s.calib6().last_pos, 4, "+z classified");
    }

    #[test]
    fn six_positions_complete_then_finish_solves_and_ends() {
        let mut s = CalSequence::default();
        s.start(2, 0);
        let g = 256i16;
        let mut direct = Calib6::start(2, 0);
        for raw in [[g, 0, 0], [-g, 0, 0], [0, g, 0], [0, -g, 0], [0, 0, g], [0, 0, -g]] {
            for _ in 0..3 {
                assert!(s.step(DEV_ACCEL, raw), "{raw:?}");
                direct.add(raw);
            }
        }
        assert!(!s.active(), "complete after the last position's samples");
        assert!(!s.step(DEV_ACCEL, [0, 0, g]), "no longer collecting");
        let r = s.finish().unwrap();
        assert!(r.ok);
        assert_eq!(r.n, 2);
        assert_eq!(r.sums[0], 2 * i32::from(g));
        assert_eq!(Some(r.x), direct.solve());
        assert_eq!(s.finish(), None);
    }
}
