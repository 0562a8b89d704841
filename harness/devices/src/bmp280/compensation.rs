//! The BMP280's trimming words and the datasheet's 32-bit integer
//! compensation (SENSORS.md §6.6, §6.7), as the PODA firmware does it in C,
//! and its inversion: the raw adc values that make the firmware report a
//! wanted temperature and pressure (SENSORS.md §6.8). Nothing here knows
//! about the bus; the device serves [`Calibration::to_bytes`] at 0x88.

use crate::BaroSample;

/// The lowest adc value the Bosch API accepts (it rejects 0 and ≥ 0xFFFF0, §6.7).
pub const ADC_MIN: u32 = 1;
/// The highest adc value the Bosch API accepts.
pub const ADC_MAX: u32 = 0xFFFEF;

/// The twelve trimming words (SENSORS.md §6.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Calibration {
    pub dig_t1: u16,
    pub dig_t2: i16,
    pub dig_t3: i16,
    pub dig_p1: u16,
    pub dig_p2: i16,
    pub dig_p3: i16,
    pub dig_p4: i16,
    pub dig_p5: i16,
    pub dig_p6: i16,
    pub dig_p7: i16,
    pub dig_p8: i16,
    pub dig_p9: i16,
}

impl Default for Calibration {
    /// The datasheet example set.
    fn default() -> Self {
        Self::DATASHEET
    }
}

impl Calibration {
    /// The datasheet example set: realistic and inside Bosch's self-test ranges.
    pub const DATASHEET: Calibration = Calibration {
        dig_t1: 27504,
        dig_t2: 26435,
        dig_t3: -1000,
        dig_p1: 36477,
        dig_p2: -10685,
        dig_p3: 3024,
        dig_p4: 2855,
        dig_p5: 140,
        dig_p6: -7,
        dig_p7: 15500,
        dig_p8: -14600,
        dig_p9: 6000,
    };

    /// The 24 bytes at 0x88–0x9F: each word LSB first, in datasheet order.
    pub fn to_bytes(&self) -> [u8; 24] {
        let words: [[u8; 2]; 12] = [
            self.dig_t1.to_le_bytes(),
            self.dig_t2.to_le_bytes(),
            self.dig_t3.to_le_bytes(),
            self.dig_p1.to_le_bytes(),
            self.dig_p2.to_le_bytes(),
            self.dig_p3.to_le_bytes(),
            self.dig_p4.to_le_bytes(),
            self.dig_p5.to_le_bytes(),
            self.dig_p6.to_le_bytes(),
            self.dig_p7.to_le_bytes(),
            self.dig_p8.to_le_bytes(),
            self.dig_p9.to_le_bytes(),
        ];
        let mut out = [0u8; 24];
        for (chunk, w) in out.chunks_exact_mut(2).zip(words) {
            chunk.copy_from_slice(&w);
        }
        out
    }

    /// The words from the 24 bytes at 0x88–0x9F (the inverse of [`Calibration::to_bytes`]).
    pub fn from_bytes(b: &[u8; 24]) -> Self {
        let u = |i: usize| u16::from_le_bytes([b[2 * i], b[2 * i + 1]]);
        let s = |i: usize| i16::from_le_bytes([b[2 * i], b[2 * i + 1]]);
        Self {
            dig_t1: u(0),
            dig_t2: s(1),
            dig_t3: s(2),
            dig_p1: u(3),
            dig_p2: s(4),
            dig_p3: s(5),
            dig_p4: s(6),
            dig_p5: s(7),
            dig_p6: s(8),
            dig_p7: s(9),
            dig_p8: s(10),
            dig_p9: s(11),
        }
    }

    /// The datasheet's 32-bit integer temperature compensation, shift form
    /// (SENSORS.md §6.7, as the PODA firmware does it in C): returns
    /// `(t_fine, T)` with T in 0.01 °C. `adc_t` is the 20-bit raw value.
    /// Arithmetic wraps as 32-bit two's complement, like the C code, so no
    /// input panics.
    pub fn compensate_t(&self, adc_t: u32) -> (i32, i32) {
        let adc = adc_t as i32;
        let t1 = i32::from(self.dig_t1);
        let t2 = i32::from(self.dig_t2);
        let t3 = i32::from(self.dig_t3);
        let var1 = ((adc >> 3).wrapping_sub(t1 << 1)).wrapping_mul(t2) >> 11;
        let d = (adc >> 4).wrapping_sub(t1);
        let var2 = (d.wrapping_mul(d) >> 12).wrapping_mul(t3) >> 14;
        let t_fine = var1.wrapping_add(var2);
        let t = t_fine.wrapping_mul(5).wrapping_add(128) >> 8;
        (t_fine, t)
    }

    /// The datasheet's 32-bit integer pressure compensation, shift form
    /// (SENSORS.md §6.7): pressure in Pa from the 20-bit `adc_p` and the
    /// `t_fine` of [`Calibration::compensate_t`]. Returns 0 when the
    /// divisor is 0, like the datasheet routine.
    pub fn compensate_p(&self, adc_p: u32, t_fine: i32) -> u32 {
        let adc = adc_p as i32;
        let p1 = i32::from(self.dig_p1);
        let p2 = i32::from(self.dig_p2);
        let p3 = i32::from(self.dig_p3);
        let p4 = i32::from(self.dig_p4);
        let p5 = i32::from(self.dig_p5);
        let p6 = i32::from(self.dig_p6);
        let p7 = i32::from(self.dig_p7);
        let p8 = i32::from(self.dig_p8);
        let p9 = i32::from(self.dig_p9);

        let mut var1 = (t_fine >> 1).wrapping_sub(64000);
        let s = var1 >> 2;
        let ss = s.wrapping_mul(s);
        let mut var2 = (ss >> 11).wrapping_mul(p6);
        var2 = var2.wrapping_add(var1.wrapping_mul(p5).wrapping_mul(2));
        var2 = (var2 >> 2).wrapping_add(p4 << 16);
        var1 = ((p3.wrapping_mul(ss >> 13) >> 3).wrapping_add(p2.wrapping_mul(var1) >> 1)) >> 18;
        var1 = 32768i32.wrapping_add(var1).wrapping_mul(p1) >> 15;
        if var1 == 0 {
            return 0;
        }
        let divisor = var1 as u32;
        let mut p = (1_048_576i32.wrapping_sub(adc) as u32).wrapping_sub((var2 >> 12) as u32).wrapping_mul(3125);
        p = if p < 0x8000_0000 { (p << 1) / divisor } else { (p / divisor).wrapping_mul(2) };
        let q = p >> 3;
        let c9 = p9.wrapping_mul((q.wrapping_mul(q) >> 13) as i32) >> 12;
        let c8 = ((p >> 2) as i32).wrapping_mul(p8) >> 13;
        (p as i32).wrapping_add(c9.wrapping_add(c8).wrapping_add(p7) >> 4) as u32
    }

    /// The smallest adc_T in [`ADC_MIN`]…[`ADC_MAX`] whose integer T is at
    /// least `temp_centi` (0.01 °C), by binary search on
    /// [`Calibration::compensate_t`] (SENSORS.md §6.8 step 2). Out-of-range
    /// targets give the nearest end of the range.
    pub fn invert_t(&self, temp_centi: i32) -> u32 {
        let (mut lo, mut hi) = (ADC_MIN, ADC_MAX);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.compensate_t(mid).1 < temp_centi {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// The adc_P in [`ADC_MIN`]…[`ADC_MAX`] whose pressure at `t_fine` is
    /// closest to `pressure_pa` (the lowest such adc_P on a tie), by binary
    /// search on [`Calibration::compensate_p`] (SENSORS.md §6.8 step 4).
    pub fn invert_p(&self, pressure_pa: u32, t_fine: i32) -> u32 {
        let (mut lo, mut hi) = (ADC_MIN, ADC_MAX);
        // P falls as adc_P rises: find the first adc_P with P ≤ target.
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.compensate_p(mid, t_fine) > pressure_pa {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        let candidates = [lo.saturating_sub(1).max(ADC_MIN), lo, (lo + 1).min(ADC_MAX)];
        let mut best = lo;
        let mut best_err = u32::MAX;
        for a in candidates {
            let err = self.compensate_p(a, t_fine).abs_diff(pressure_pa);
            if err < best_err {
                best = a;
                best_err = err;
            }
        }
        best
    }

    /// The raw sample that makes the firmware's compensation report
    /// `temp_centi` (0.01 °C) and `pressure_pa` (SENSORS.md §6.8).
    pub fn invert(&self, temp_centi: i32, pressure_pa: u32) -> BaroSample {
        let adc_t = self.invert_t(temp_centi);
        let (t_fine, _) = self.compensate_t(adc_t);
        BaroSample { adc_t, adc_p: self.invert_p(pressure_pa, t_fine) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bmp280::encode_adc;

    const CAL: Calibration = Calibration::DATASHEET;

    fn baro(adc_t: u32, adc_p: u32) -> BaroSample {
        BaroSample { adc_t, adc_p }
    }

    #[test]
    fn worked_example() {
        // SENSORS.md §6.7 and shared/tools/bmp280_check.py.
        let (t_fine, t) = CAL.compensate_t(519_888);
        assert_eq!((t_fine, t), (128_422, 2508));
        assert_eq!(CAL.compensate_p(415_148, t_fine), 100_656);
        assert_eq!(
            encode_adc(415_148).into_iter().chain(encode_adc(519_888)).collect::<Vec<_>>(),
            vec![0x65, 0x5A, 0xC0, 0x7E, 0xED, 0x00]
        );
    }

    #[test]
    fn matches_the_python_reference() {
        // (adc_T, adc_P, t_fine, T, P) from temp32/press32 of bmp280_check.py (random.seed(7)).
        let rows: [(u32, u32, i32, i32, u32); 16] = [
            (469781, 279088, 47887, 935, 121214),
            (507001, 541277, 107737, 2104, 78486),
            (325315, 237977, -185916, -3631, 119109),
            (580956, 249351, 226161, 4417, 133280),
            (491726, 505548, 83189, 1625, 83958),
            (330408, 466042, -177628, -3469, 83720),
            (412563, 219658, -44422, -868, 127579),
            (345061, 427355, -153819, -3004, 90413),
            (519242, 236624, 127382, 2488, 131594),
            (426176, 247559, -22420, -438, 123830),
            (588907, 422570, 238858, 4665, 102666),
            (330990, 633508, -176690, -3451, 57799),
            (596460, 264907, 250908, 4901, 131443),
            (417041, 530629, -37180, -726, 76903),
            (628955, 505658, 302687, 5912, 89476),
            (332433, 502568, -174336, -3405, 78120),
        ];
        for (adc_t, adc_p, t_fine, t, p) in rows {
            assert_eq!(CAL.compensate_t(adc_t), (t_fine, t), "adc_T {adc_t}");
            assert_eq!(CAL.compensate_p(adc_p, t_fine), p, "adc_P {adc_p}");
        }
    }

    #[test]
    fn inversion_table() {
        // SENSORS.md §6.8 step 4.
        let table: [(i32, u32, u32, u32, [u8; 6]); 4] = [
            (2500, 101_325, 519_616, 411_176, [0x64, 0x62, 0x80, 0x7E, 0xDC, 0x00]),
            (2000, 95_000, 503_664, 443_645, [0x6C, 0x4F, 0xD0, 0x7A, 0xF7, 0x00]),
            (-1000, 85_000, 408_360, 478_626, [0x74, 0xDA, 0x20, 0x63, 0xB2, 0x80]),
            (4000, 110_000, 567_568, 375_393, [0x5B, 0xA6, 0x10, 0x8A, 0x91, 0x00]),
        ];
        for (t, p, adc_t, adc_p, regs) in table {
            let s = CAL.invert(t, p);
            assert_eq!(s, baro(adc_t, adc_p), "target {t} / {p}");
            let (t_fine, t_out) = CAL.compensate_t(s.adc_t);
            assert_eq!(t_out, t);
            assert_eq!(CAL.compensate_t(s.adc_t - 1).1, t - 1, "smallest adc_T");
            assert_eq!(CAL.compensate_p(s.adc_p, t_fine), p);
            let bytes: Vec<u8> = encode_adc(adc_p).into_iter().chain(encode_adc(adc_t)).collect();
            assert_eq!(bytes, regs.to_vec());
        }
        // Extreme targets clamp to the valid adc range and do not panic.
        assert_eq!(CAL.invert_t(i32::MAX), ADC_MAX);
        assert_eq!(CAL.invert_t(i32::MIN), ADC_MIN);
        let _ = CAL.invert(i32::MIN, u32::MAX);
        let _ = CAL.invert(i32::MAX, 0);
    }

    #[test]
    fn compensation_never_panics() {
        let zero = Calibration::from_bytes(&[0; 24]);
        let ones = Calibration::from_bytes(&[0xFF; 24]);
        for cal in [CAL, zero, ones] {
            for adc in [0, 1, 0x7FFFF, 0x80000, 0xFFFFF, u32::MAX, 0x8000_0000] {
                let (t_fine, _) = cal.compensate_t(adc);
                for tf in [t_fine, i32::MIN, i32::MAX, 0] {
                    let _ = cal.compensate_p(adc, tf);
                }
            }
        }
        assert_eq!(zero.compensate_p(415_148, 128_422), 0, "zero divisor");
    }
}
