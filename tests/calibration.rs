//! The six-position accelerometer calibration (paper Section 2.3, Eq. (3))
//! end to end: the firmware under simavr sees six static orientations with
//! a known misalignment, scale and offset; after the host's
//! StartCalibration command it averages each, solves Eq. (3), stores X in
//! EEPROM and reports it. X must recover the model, equal the reference's
//! X bit for bit, and come back from EEPROM on the next boot.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::needless_range_loop)]

use poda_devices::{AccelSample, BaroSample, GyroSample, LidarSample, MagSample, Nanos, Track};
use poda_proto::{config_source, Frame, StartCalibration};
use poda_runner::noise::Rng;
use poda_runner::{firmware, run, RunConfig, SampleSource, SourceError, Tracks};

/// raw = T a_c + o: T = diag(scale) · (misalignment)⁻¹, written directly.
const T: [[f64; 3]; 3] = [[262.0, 3.1, -4.9], [-3.6, 251.5, 1.4], [5.2, -2.4, 258.7]];
const OFFSET: [f64; 3] = [9.0, -6.5, 12.0];
const HOLD_S: f64 = 12.0;
const MOVE_S: f64 = 3.0;

struct SixPosition {
    seed: u64,
}

/// Unit gravity in the sensor frame for position p: +x, −x, +y, −y, +z, −z up.
fn gravity(p: usize) -> [f64; 3] {
    let mut g = [0.0; 3];
    g[p / 2] = if p.is_multiple_of(2) { 1.0 } else { -1.0 };
    g
}

impl SampleSource for SixPosition {
    fn name(&self) -> String {
        "six-position calibration bench".into()
    }
    fn duration_ns(&self) -> Nanos {
        ((HOLD_S + MOVE_S) * 6.0 * 1e9) as Nanos
    }
    fn tracks(&self) -> Result<Tracks, SourceError> {
        let mut rng = Rng::new(self.seed);
        let mut accel = Vec::new();
        let step = 10_000_000; // 100 Hz
        let mut t: Nanos = 0;
        while t <= self.duration_ns() {
            let ts = t as f64 / 1e9;
            let p = ((ts / (HOLD_S + MOVE_S)) as usize).min(5);
            let phase = ts - p as f64 * (HOLD_S + MOVE_S);
            // Hold, then swing linearly towards the next orientation.
            let g = if phase < HOLD_S || p == 5 {
                gravity(p)
            } else {
                let f = (phase - HOLD_S) / MOVE_S;
                let (a, b) = (gravity(p), gravity(p + 1));
                [0, 1, 2].map(|i| a[i] * (1.0 - f) + b[i] * f)
            };
            let raw = [0, 1, 2].map(|i| {
                let v = T[i][0] * g[0] + T[i][1] * g[1] + T[i][2] * g[2] + OFFSET[i] + rng.normal(0.0, 1.0);
                v.round() as i16
            });
            accel.push((t, AccelSample { raw }));
            t += step;
        }
        Ok(Tracks {
            accel: Track::new(accel).expect("ordered"),
            gyro: Track::constant(GyroSample { temp: -16000, rate: [3, -2, 1] }),
            mag: Track::constant(MagSample { raw: [272, 0, 472] }),
            baro: Track::constant(BaroSample { adc_t: 519_616, adc_p: 411_176 }),
            lidar: Track::constant(LidarSample { distance_cm: 30 }),
        })
    }
}

fn calibrate(eeprom: Option<Vec<u8>>) -> poda_runner::RunOutput {
    let source = SixPosition { seed: 11 };
    let mut config = RunConfig::new(firmware::default_elf(), source.duration_ns());
    config.commands.push((0, Frame::StartCalibration(StartCalibration { n: 50, settle: 10 })));
    config.eeprom = eeprom;
    run(&config, &source).expect("run")
}

#[test]
fn six_positions_recover_the_model_bit_exact_and_persist_in_eeprom() {
    let out = calibrate(None);
    let results: Vec<_> =
        out.frames.iter().filter_map(|f| if let Frame::CalResult(r) = &f.frame { Some(r) } else { None }).collect();
    assert_eq!(results.len(), 1, "one calibration result");
    let r = results[0];
    assert_eq!((r.ok, r.n), (1, 50));

    // Bit-exact against the reference's Calib6 on the same tick inputs.
    assert_eq!(out.check.calibrations_checked, 1);
    assert!(out.check.clean(), "{:#?}", out.check.first);

    // X recovers the model: X[:, 0..3] · T = I and X[:, 0..3] · o + X[:, 3] = 0.
    // Averaging 50 samples of σ = 1 count noise leaves ~0.14 counts (5e-4 of
    // 1 g = 256 counts); 3e-3 is six of those.
    let x = r.x.map(f64::from);
    for i in 0..3 {
        for j in 0..3 {
            let xt: f64 = (0..3).map(|k| x[4 * i + k] * T[k][j]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((xt - want).abs() < 3e-3, "(X·T)[{i}][{j}] = {xt}");
        }
        let off: f64 = (0..3).map(|k| x[4 * i + k] * OFFSET[k]).sum::<f64>() + x[4 * i + 3];
        assert!(off.abs() < 3e-3, "offset residual on axis {i}: {off} g");
    }

    // The firmware switched to it from the next tick, and says where it came from.
    let configs: Vec<_> =
        out.frames.iter().filter_map(|f| if let Frame::Config(c) = &f.frame { Some(c) } else { None }).collect();
    assert_eq!(configs.len(), 2);
    assert_eq!(configs[0].source, config_source::DEFAULT);
    assert_eq!(configs[1].source, config_source::SIX_POSITION);
    assert_eq!(configs[1].x.map(f32::to_bits), r.x.map(f32::to_bits));
    let last_cal_tick = out.ticks.iter().rev().find(|t| t.frame.est_flags & poda_proto::est::CALIBRATING != 0).unwrap();
    assert_eq!(configs[1].effective_seq, last_cal_tick.frame.seq + 1);

    // Next power-up with the same EEPROM: X comes back from it.
    let again = calibrate(Some(out.eeprom.clone()));
    let Some(Frame::Config(c)) = again.frames.iter().map(|f| &f.frame).find(|f| matches!(f, Frame::Config(_))) else {
        panic!("no config frame")
    };
    assert_eq!(c.source, config_source::EEPROM);
    assert_eq!(c.x.map(f32::to_bits), r.x.map(f32::to_bits));
    // ...and the hello frame reports it.
    assert_eq!(again.hello.frame.calib_source, config_source::EEPROM);
    assert_eq!(again.hello.frame.calib_x.map(f32::to_bits), r.x.map(f32::to_bits));
    assert_eq!(out.hello.frame.calib_source, config_source::DEFAULT);
    assert!(again.check.clean());

    // The host reads the firmware's EEPROM record (poda_runner::eeprom, the
    // same layout) and writes one the firmware boots from.
    let stored = poda_runner::eeprom::decode(&out.eeprom);
    assert_eq!(stored.x.map(|x| x.map(f32::to_bits)), Some(r.x.map(f32::to_bits)));
    let mut x = r.x;
    x[3] = 0.001;
    let image = poda_runner::eeprom::image(&poda_runner::eeprom::Stored { x: Some(x), lidar_bias: None });
    let host = calibrate(Some(image));
    assert_eq!(host.hello.frame.calib_source, config_source::EEPROM);
    assert_eq!(host.hello.frame.calib_x.map(f32::to_bits), x.map(f32::to_bits));
}
