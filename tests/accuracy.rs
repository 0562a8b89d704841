//! The accuracy machinery end to end, on the simulated firmware: tick
//! times line up with the devices' reads, flags are timed against the
//! truth under the configuration the firmware announces. The metrics of
//! every committed vector, snapshotted, and their envelopes are
//! tests/committed_vectors.rs.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_proto::{est, Frame};
use poda_runner::accuracy::{self, Truth};
use poda_runner::vector::VectorSource;
use poda_runner::{firmware, run, RunConfig, RunOutput, SampleSource};
use poda_vectors::scenario::{self, Scenario};
use poda_vectors::{generate::generate, mcap_format};
use std::path::PathBuf;

/// A scenario as a vector in memory, and its truth.
fn vector_of(s: &Scenario, seed: u64) -> (VectorSource, Truth) {
    let g = generate(s, seed).unwrap();
    let path = PathBuf::from(format!("<{}>", s.name));
    let vector = mcap_format::read_bytes(&mcap_format::synthetic_bytes(&g).unwrap(), &path).unwrap();
    let truth = Truth::new(vector.truth.clone(), Some(s));
    (VectorSource { path, vector }, truth)
}

/// Runs a vector as `hil run` does: the board calibrated as the vector says.
fn run_source(source: &VectorSource, setup: impl FnOnce(&mut RunConfig)) -> RunOutput {
    let mut config = RunConfig::new(firmware::default_elf(), source.duration_ns());
    config.eeprom = source.power_up_eeprom();
    setup(&mut config);
    let out = run(&config, source).unwrap();
    assert!(out.check.clean(), "{:#?}", out.check.first);
    out
}

#[test]
fn tick_times_are_the_sensor_read_times() {
    let (source, _) = vector_of(&scenario::hover(1.2, 5.0).unwrap(), 1);
    let out = run_source(&source, |_| {});
    let times = accuracy::tick_times_ns(&out);
    assert_eq!(times.len(), out.ticks.len());
    assert!(out.ticks.len() >= 45);
    let bus = &out.bus;
    let accel = bus.device::<poda_devices::Adxl345>().unwrap().served();
    let lidar = bus.device::<poda_devices::LidarLiteV3>().unwrap().served();
    for (k, t) in times.iter().enumerate() {
        // The accelerometer is read first in each tick: within 100 µs.
        let a = accel[k].t_ns;
        assert!(t.abs_diff(a) <= 100_000, "tick {k}: {t} ns vs accel read {a} ns");
        // The LiDAR last, within the step (under 5 ms).
        assert!(lidar[k].t_ns >= *t && lidar[k].t_ns - t < 5_000_000, "tick {k}");
        // And each tick frame leaves after its reads.
        assert!(out.ticks[k].t_ns > *t);
    }
    for w in times.windows(2) {
        assert_eq!(w[1] - w[0], 100_000_000, "10 Hz");
    }
}

/// At 1.2 m a configuration with landing_m = 1.5 puts the truth inside the
/// landing zone from the tick it takes effect: the flag follows within a
/// tick, no miss, no false alarm, thresholds read from the Config frame.
#[test]
fn flags_are_timed_against_the_truth_under_the_announced_configuration() {
    let (source, truth) = vector_of(&scenario::hover(1.2, 8.0).unwrap(), 2);
    let mut c = poda_reference::EstConfig::default_for(0.1);
    c.landing_m = 1.5;
    let out = run_source(&source, |r| r.commands.push((3_000_000_000, Frame::SetConfig(c.to_wire(0, 0)))));
    let configs = accuracy::configs_of(&out);
    assert_eq!(configs.len(), 2);
    let acc = accuracy::of_run(&out, &truth, &accuracy::Options::default());
    let lz = acc.flags.iter().find(|f| f.flag == "landing_zone").unwrap();
    assert_eq!((lz.crossings, lz.misses, lz.false_alarm_ticks), (1, 0, 0), "{lz:?}");
    assert!(lz.latency_max_s.unwrap() <= 0.1 + 1e-9, "{lz:?}");
    let from = configs[1].effective_seq as usize;
    assert_eq!(lz.on_ticks as usize, out.ticks.len() - from, "on from the announced tick on");
    // The default thresholds meanwhile: nothing crosses 0.05 m or 0.5 m.
    let td = acc.flags.iter().find(|f| f.flag == "touchdown").unwrap();
    assert_eq!(td.crossings, 0);
    // The hover is one station after the settling; its height is the truth's.
    assert_eq!(acc.stations.len(), 1);
    assert!((acc.stations[0].height_m.unwrap() - 1.2).abs() < 1e-9);
}

/// Below obstacle_m from the start: OBSTACLE is expected from the first
/// tick, and the firmware raises it as soon as its range filter has a reading.
#[test]
fn a_hover_below_the_obstacle_threshold_is_flagged_from_the_start() {
    let (source, truth) = vector_of(&scenario::hover(0.4, 4.0).unwrap(), 3);
    let out = run_source(&source, |_| {});
    let acc = accuracy::of_run(&out, &truth, &accuracy::Options::default());
    let ob = acc.flags.iter().find(|f| f.flag == "obstacle").unwrap();
    assert_eq!((ob.crossings, ob.misses), (1, 0), "{ob:?}");
    let first_on = out.ticks.iter().position(|t| t.frame.est_flags & est::OBSTACLE != 0).unwrap();
    let expected = accuracy::tick_times_ns(&out)[first_on] as f64 / 1e9 - accuracy::tick_times_ns(&out)[0] as f64 / 1e9;
    assert!((ob.latency_max_s.unwrap() - expected).abs() < 1e-9, "{ob:?} vs {expected}");
    assert!(expected <= 0.3, "{expected}");
}
