//! Unit tests of the metrics on cases built by hand: every expected value
//! is worked out from the construction, not read back from the code.

use super::*;
use poda_proto::{dev, est, Config, Tick};
use poda_vectors::expect::Expect;

const MS: u64 = 1_000_000;
const S: u64 = 1_000_000_000;

fn config() -> Config {
    poda_reference::EstConfig::default_for(0.1).to_wire(0, 0)
}

/// A truth sampled at 10 Hz from `f(t_s) -> (pos, vel, height)`, level.
fn truth(end_s: f64, f: impl Fn(f64) -> ([f64; 3], [f64; 3])) -> Truth {
    let n = (end_s * 10.0).round() as u64;
    let samples: Vec<TruthSample> = (0..=n)
        .map(|i| {
            let t = i as f64 / 10.0;
            let (pos, vel) = f(t);
            TruthSample { t_ns: i * 100 * MS, pos, vel, att: [0.0; 3], acc: [0.0; 3], range_m: Some(pos[2]) }
        })
        .collect();
    let height_m = samples.iter().map(|s| Some(s.pos[2])).collect();
    Truth { samples, height_m, has_height: true, excluded: Vec::new() }
}

/// Ticks at 10 Hz from 0 to `end_s`, each made by `f(k, t_s, &mut tick)`
/// from a tick with every device healthy and the range valid.
fn ticks(end_s: f64, f: impl Fn(usize, f64, &mut Tick)) -> (Vec<Tick>, Vec<Nanos>) {
    let n = (end_s * 10.0).round() as usize;
    let mut out = Vec::new();
    for k in 0..=n {
        let mut t = Tick {
            seq: k as u32,
            t_us: k as u32 * 100_000,
            health: dev::ALL,
            est_flags: est::RANGE_VALID,
            ..Tick::default()
        };
        f(k, k as f64 / 10.0, &mut t);
        out.push(t);
    }
    let times = (0..=n as u64).map(|k| k * 100 * MS).collect();
    (out, times)
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn interpolation_and_wrap() {
    let tr = truth(1.0, |t| ([t, 0.0, 1.0 + t], [1.0, 0.0, 1.0]));
    let at = tr.at(25 * MS).expect("inside");
    assert!(close(at.pos[0], 0.025, 1e-12) && close(at.height_m.unwrap(), 1.025, 1e-12));
    assert!(tr.at(1_000 * MS).is_some(), "the last sample itself");
    assert!(tr.at(1_000 * MS + 1).is_none(), "past the end");
    // Angles interpolate the short way round.
    let mut s = tr.clone();
    s.samples[0].att[2] = 3.1;
    s.samples[1].att[2] = -3.1;
    let yaw = s.at(50 * MS).unwrap().att[2];
    assert!(close(wrap(yaw), std::f64::consts::PI, 1e-9), "{yaw}");
    assert!(close(wrap(3.0 * std::f64::consts::PI), std::f64::consts::PI, 1e-12));
    assert!(close(wrap(-0.5), -0.5, 1e-15));
}

#[test]
fn errors_rms_bias_max_of_known_offsets() {
    // Hover at 1 m; fused_h reads +3 cm, range_f alternates +1 / -1 cm,
    // vel.x reads 0.2 m/s, pos.x drifts by 0.01 m per tick.
    let tr = truth(10.0, |_| ([0.0, 0.0, 1.0], [0.0; 3]));
    let (tk, times) = ticks(10.0, |k, _, t| {
        t.fused_h = 1.03;
        t.range_f = if k % 2 == 0 { 1.01 } else { 0.99 };
        t.vel = [0.2, 0.0, 0.0];
        t.pos = [0.01 * k as f32, 0.0, 0.0];
    });
    let a = compute(&tk, &times, &tr, &[config()], &Options::default());
    assert_eq!(a.ticks_compared, 101);
    let f = a.fused_h.expect("fused_h compared");
    assert!(close(f.rms, 0.03, 1e-6) && close(f.bias, 0.03, 1e-6) && close(f.max_abs, 0.03, 1e-6), "{f:?}");
    let r = a.range_f.expect("range_f compared");
    assert!(close(r.rms, 0.01, 1e-6) && r.bias.abs() < 2e-4, "{r:?}");
    assert!(close(a.vel_abs_max_ms, 0.2, 1e-6) && close(a.vel_err_rms_ms, 0.2, 1e-6));
    let px = a.pos.x.expect("pos.x");
    assert!(close(px.max_abs, 1.0, 1e-5) && close(px.max_at_s, 10.0, 1e-9), "{px:?}");
    assert!(close(a.pos_xy_abs_max_m, 1.0, 1e-5));
    // The mean of 0.01 k over k = 0..100 is 0.5.
    assert!(close(px.bias, 0.5, 1e-5));
    // The flight profile (the default): pos[2] is the height, here 0 against 1 m.
    assert_eq!(a.pos_z, PosZ::Height);
    assert!(close(a.pos.z.unwrap().bias, -1.0, 1e-9));
    // The paper profile: the KF's z displacement, here 0 against 0.
    let mut paper = config();
    paper.profile = poda_proto::profile::PAPER;
    let b = compute(&tk, &times, &tr, &[paper], &Options::default());
    assert_eq!(b.pos_z, PosZ::Displacement);
    assert!(b.pos.z.unwrap().max_abs < 1e-12);
}

#[test]
fn range_is_compared_only_once_the_filter_has_a_reading() {
    let tr = truth(2.0, |_| ([0.0, 0.0, 1.0], [0.0; 3]));
    let (tk, times) = ticks(2.0, |k, _, t| {
        if k < 10 {
            t.est_flags = 0;
            t.range_f = 0.0;
        } else {
            t.range_f = 1.0;
        }
    });
    let a = compute(&tk, &times, &tr, &[config()], &Options::default());
    let r = a.range_f.unwrap();
    assert_eq!(r.n, 11);
    assert!(r.max_abs < 1e-6);
}

#[test]
fn stations_skip_the_settling_and_give_table_1_rows() {
    // Hover at 1.2 m for 20 s, descend to 0.9 m in 2 s, hover 20 s.
    let tr = truth(42.0, |t| {
        if t < 20.0 {
            ([0.0, 0.0, 1.2], [0.0; 3])
        } else if t < 22.0 {
            ([0.0, 0.0, 1.2 - 0.15 * (t - 20.0)], [0.0, 0.0, -0.15])
        } else {
            ([0.0, 0.0, 0.9], [0.0; 3])
        }
    });
    let w = stations::find(&tr, &Options::default());
    assert_eq!(w.len(), 2, "{w:?}");
    assert_eq!((w[0].start_ns, w[0].end_ns), (5 * S, 19_900 * MS));
    assert_eq!((w[1].start_ns, w[1].end_ns), (27 * S, 42 * S));
    // fused_h alternates ±1 cm around truth + 0.5 cm; lidar alternates
    // ±2 cm; acc_cal.x alternates ±0.5 m/s² and acc_f.x ±0.1.
    let (tk, times) = ticks(42.0, |k, ts, t| {
        let h = tr.at((ts * 1e9).round() as u64).unwrap().height_m.unwrap() as f32;
        let s = if k % 2 == 0 { 1.0f32 } else { -1.0 };
        t.fused_h = h + 0.005 + 0.01 * s;
        t.range_f = h;
        t.lidar_cm = (h * 100.0).round() as u16 + if k % 2 == 0 { 2 } else { 0 };
        t.acc_cal = [0.5 * s, 0.0, 9.8];
        t.acc_f = [0.1 * s, 0.0, 9.8];
    });
    let a = compute(&tk, &times, &tr, &[config()], &Options::default());
    assert_eq!(a.stations.len(), 2);
    let st = &a.stations[1];
    assert_eq!(st.ticks, 151, "27.0 … 42.0 s at 10 Hz");
    assert!(close(st.height_m.unwrap(), 0.9, 1e-9));
    // n = 151 alternating ±d (76 of one sign): sample variance ≈ d² n/(n−1).
    let var = |d: f64| d * d * 151.0 / 150.0;
    assert!(close(st.fused_h_var_cm2.unwrap(), var(1.0), 0.01), "{st:?}");
    assert!(close(st.lidar_raw_var_cm2.unwrap(), var(1.0), 0.01), "{st:?}");
    assert!(close(st.acc_raw_var_ms4[0].unwrap(), var(0.5), 0.01), "{st:?}");
    assert!(close(st.acc_f_var_ms4[0].unwrap(), var(0.1), 0.001), "{st:?}");
    assert!(st.acc_raw_var_ms4[1].unwrap() < 1e-12);
    assert!(close(st.fused_h_bias_cm.unwrap(), 0.5, 0.02), "{st:?}");
    // rms² = bias² + mean square of ±1 cm: √(0.25 + 1).
    assert!(close(st.fused_h_rms_cm.unwrap(), 1.25f64.sqrt(), 0.02), "{st:?}");
    assert!(st.range_f_bias_cm.unwrap().abs() < 1e-4);
    assert!(st.range_f_var_cm2.unwrap() < 1e-6);
    // Too short a hover is no station.
    let short = truth(7.0, |_| ([0.0, 0.0, 1.0], [0.0; 3]));
    assert!(stations::find(&short, &Options::default()).is_empty());
}

#[test]
fn flags_latency_false_alarms_and_misses() {
    // Descend from 1.0 m at 0.1 m/s: the height crosses landing_m 0.30
    // (by the 1 mm tolerance) at 7.01 s and touchdown_m 0.05 at 9.51 s,
    // then stays on the ground.
    let tr =
        truth(
            15.0,
            |t| {
                if t < 10.0 {
                    ([0.0, 0.0, 1.0 - 0.1 * t], [0.0, 0.0, -0.1])
                } else {
                    ([0.0, 0.0, 0.0], [0.0; 3])
                }
            },
        );
    let (tk, times) = ticks(15.0, |_, ts, t| {
        let mut flags = est::RANGE_VALID;
        if ts >= 7.45 {
            flags |= est::LANDING_ZONE; // on at 7.5 s: 0.49 s late
        }
        if (2.0..2.35).contains(&ts) {
            flags |= est::LANDING_ZONE; // at 0.8 m: 4 ticks of false alarm
        }
        if (6.35..6.45).contains(&ts) {
            flags |= est::LANDING_ZONE; // at 0.36 m: inside the 10 cm band, no alarm
        }
        if ts > 0.0 {
            flags |= est::OBSTACLE; // on from the second tick
        }
        t.est_flags = flags; // TOUCHDOWN never comes on
    });
    let a = compute(&tk, &times, &tr, &[config()], &Options::default());
    let lz = a.flags.iter().find(|f| f.flag == "landing_zone").unwrap();
    assert_eq!(lz.crossings, 1);
    assert_eq!(lz.latencies_s.len(), 1);
    assert!(close(lz.latency_max_s.unwrap(), 0.49, 1e-6), "{lz:?}");
    assert_eq!(lz.false_alarm_ticks, 4, "{lz:?}");
    assert_eq!(lz.misses, 0);
    let td = a.flags.iter().find(|f| f.flag == "touchdown").unwrap();
    assert_eq!((td.crossings, td.misses, td.on_ticks), (1, 1, 0), "{td:?}");
    // OBSTACLE (0.5 m, range = height here) crosses at 5.01 s; already on: 0.
    // False alarms: on while the range is ≥ 0.6 m, i.e. 0.1 … 4.0 s.
    let ob = a.flags.iter().find(|f| f.flag == "obstacle").unwrap();
    assert_eq!(ob.latency_max_s, Some(0.0));
    assert_eq!(ob.false_alarm_ticks, 40, "{ob:?}");
    // The false-alarm time: the ticks' periods (dt = 0.1 s) summed.
    assert!(close(lz.false_alarm_s, 0.4, 1e-6) && close(ob.false_alarm_s, 4.0, 1e-5), "{lz:?} {ob:?}");
    // ... and when the first one came, to look at; none: none.
    assert!(close(ob.false_alarm_first_s.unwrap(), 0.1, 1e-9), "{ob:?}");
    assert!(close(lz.false_alarm_first_s.unwrap(), 2.0, 1e-9), "{lz:?}");
    assert_eq!(td.false_alarm_first_s, None);
    for (bound, met) in [(0.5, true), (0.3, false)] {
        let env = Envelope { expect: Expect { landing_zone_false_alarm_s: Some(bound), ..Expect::default() } };
        assert_eq!(env.verdict(&a).met(), met, "landing_zone_false_alarm_s ≤ {bound}");
    }

    // The envelope names the metric, the value and the bound.
    let env = Envelope {
        expect: Expect {
            landing_zone_latency_s: Some(1.0),
            touchdown_latency_s: Some(1.0),
            landing_zone_false_alarm_ticks: Some(0.0),
            station_fused_h_rms_cm: Some(2.0),
            ..Expect::default()
        },
    };
    let v = env.verdict(&a);
    let names: Vec<_> = v.exceeded.iter().map(|e| e.metric).collect();
    assert_eq!(names, ["touchdown_latency_s", "landing_zone_false_alarm_ticks"]);
    assert_eq!(v.exceeded[1].to_string(), "landing_zone_false_alarm_ticks = 4 exceeds its bound 0");
    assert!(v.exceeded[0].to_string().contains("missed"), "{}", v.exceeded[0]);
    assert_eq!(v.not_measured, ["station_fused_h_rms_cm"], "the descent has no station long enough");
    assert!(!v.met());
}

#[test]
fn a_truth_resting_on_the_threshold_has_not_crossed_it() {
    // The paper's 30 cm station on LANDING_ZONE's 0.30 m, then down to the ground at 10 s.
    let tr = truth(14.0, |t| {
        if t < 10.0 {
            ([0.0, 0.0, 0.3], [0.0; 3])
        } else {
            ([0.0, 0.0, (0.3 - 0.1 * (t - 10.0)).max(0.0)], [0.0, 0.0, -0.1])
        }
    });
    let (tk, times) = ticks(14.0, |_, ts, t| t.est_flags = if ts >= 10.3 { est::LANDING_ZONE } else { 0 });
    let a = compute(&tk, &times, &tr, &[config()], &Options::default());
    let lz = a.flags.iter().find(|f| f.flag == "landing_zone").unwrap();
    assert_eq!((lz.crossings, lz.misses), (1, 0), "{lz:?}");
    // 0.299 m is reached at 10.01 s; the flag comes on at 10.3 s.
    assert!(close(lz.latency_max_s.unwrap(), 0.29, 1e-6), "{lz:?}");
}

#[test]
fn a_start_below_the_threshold_is_a_crossing_at_the_first_tick() {
    let tr = truth(5.0, |_| ([0.0, 0.0, 0.0], [0.0; 3]));
    let (tk, times) = ticks(5.0, |k, _, t| t.est_flags = if k >= 3 { est::TOUCHDOWN } else { 0 });
    let a = compute(&tk, &times, &tr, &[config()], &Options::default());
    let td = a.flags.iter().find(|f| f.flag == "touchdown").unwrap();
    assert_eq!(td.crossings, 1);
    assert!(close(td.latency_max_s.unwrap(), 0.3, 1e-9));
}

#[test]
fn thresholds_follow_the_configuration_in_effect() {
    // At a constant 1.2 m, a configuration from tick 20 on with landing_m
    // 1.5 puts the truth below the threshold: a crossing at tick 20.
    let tr = truth(5.0, |_| ([0.0, 0.0, 1.2], [0.0; 3]));
    let mut later = config();
    later.effective_seq = 20;
    later.landing_m = 1.5;
    let (tk, times) = ticks(5.0, |k, _, t| t.est_flags = if k >= 21 { est::LANDING_ZONE } else { 0 });
    let a = compute(&tk, &times, &tr, &[config(), later], &Options::default());
    let lz = a.flags.iter().find(|f| f.flag == "landing_zone").unwrap();
    assert_eq!((lz.crossings, lz.misses, lz.false_alarm_ticks), (1, 0, 0), "{lz:?}");
    assert!(close(lz.latency_max_s.unwrap(), 0.1, 1e-9));
}

#[test]
fn every_expect_key_is_a_metric() {
    let tr = truth(42.0, |t| {
        let h = if t < 30.0 { 1.0 } else { 0.0 };
        ([0.0, 0.0, h], [0.0; 3])
    });
    let (tk, times) = ticks(42.0, |_, ts, t| {
        t.fused_h = if ts < 30.0 { 1.0 } else { 0.0 };
        t.est_flags =
            est::RANGE_VALID | if ts >= 30.0 { est::LANDING_ZONE | est::TOUCHDOWN | est::OBSTACLE } else { 0 };
    });
    let mut a = compute(&tk, &times, &tr, &[config()], &Options::default());
    // The limit ratio is the caller's to compute (poda_report; hil run does).
    assert_eq!(envelope::metric(&a, "fused_h_limit_ratio"), None);
    assert_eq!(envelope::metric(&a, "station_fused_h_limit_ratio"), None);
    a.fused_h_limit_ratio = Some(1.2);
    a.station_fused_h_limit_ratio = Some(1.1);
    // The during-faults metrics need a run with faults (the excluded spans).
    assert_eq!(envelope::metric(&a, "fault_fused_h_abs_max_cm"), None);
    a.during_faults = Some(DuringFaults { windows_s: vec![(1.0, Some(2.0))], ticks: 10, fused_h: a.fused_h });
    for name in Expect::NAMES {
        assert!(envelope::metric(&a, name).is_some(), "{name} is not measured on a run that has everything");
    }
    assert_eq!(envelope::metric(&a, "no_such_metric"), None);
    // Without the true height, the height metrics are not measured.
    let no_h = Truth { has_height: false, height_m: vec![None; tr.samples.len()], ..tr };
    let b = compute(&tk, &times, &no_h, &[config()], &Options::default());
    assert_eq!(envelope::metric(&b, "fused_h_rms_cm"), None);
    assert_eq!(envelope::metric(&b, "landing_zone_latency_s"), None);
    assert!(envelope::metric(&b, "obstacle_latency_s").is_some());
}

#[test]
fn envelope_from_metadata_json_names_a_bad_key() {
    let ok = serde_json::json!({ "name": "x", "expect": { "misses": 0.0 } });
    assert!(Envelope::from_scenario_json(&ok).unwrap().is_some());
    assert!(Envelope::from_scenario_json(&serde_json::json!({ "name": "x" })).unwrap().is_none());
    let bad = serde_json::json!({ "expect": { "missed": 0.0 } });
    let e = Envelope::from_scenario_json(&bad).unwrap_err().to_string();
    assert!(e.contains("missed"), "{e}");
    let neg = serde_json::json!({ "expect": { "misses": -1.0 } });
    let e = Envelope::from_scenario_json(&neg).unwrap_err().to_string();
    assert!(e.contains("expect.misses"), "{e}");
}

/// A fault window left out: the ticks inside are not compared (the run's
/// fused-height error stays that of the good ticks) and are judged on
/// their own in `during_faults`.
#[test]
fn excluded_spans_are_judged_on_their_own() {
    let tr = truth(10.0, |_| ([0.0, 0.0, 1.0], [0.0; 3]));
    // 2 cm high everywhere, 50 cm high from 4 s to before 6 s.
    let (tk, times) = ticks(10.0, |_, ts, t| t.fused_h = if (4.0..6.0).contains(&ts) { 1.5 } else { 1.02 });
    let all = compute(&tk, &times, &tr, &[config()], &Options::default());
    assert!(all.during_faults.is_none());
    assert!(close(all.fused_h.unwrap().max_abs, 0.5, 1e-6));
    let tr = tr.excluding(vec![(4 * S, 6 * S)]);
    assert!(tr.at(5 * S).is_none() && tr.at_any(5 * S).is_some() && tr.at(6 * S).is_some());
    let a = compute(&tk, &times, &tr, &[config()], &Options::default());
    assert_eq!(a.ticks_compared, 101 - 20);
    assert!(close(a.fused_h.unwrap().max_abs, 0.02, 1e-6), "{:?}", a.fused_h);
    let d = a.during_faults.clone().expect("judged on their own");
    assert_eq!((d.ticks, d.windows_s.clone()), (20, vec![(4.0, Some(6.0))]));
    assert!(close(d.fused_h.unwrap().max_abs, 0.5, 1e-6));
    // Faults on two devices over one window, one overlapping it, one apart
    // and one to the end: the union, in order.
    let tr = truth(10.0, |_| ([0.0, 0.0, 1.0], [0.0; 3])).excluding(vec![
        (8 * S, Nanos::MAX),
        (4 * S, 6 * S),
        (5 * S, 7 * S),
        (4 * S, 6 * S),
        (S, 2 * S),
    ]);
    assert_eq!(tr.excluded, vec![(S, 2 * S), (4 * S, 7 * S), (8 * S, Nanos::MAX)]);
    let d = compute(&tk, &times, &tr, &[config()], &Options::default()).during_faults.expect("faults");
    assert_eq!(d.windows_s, vec![(1.0, Some(2.0)), (4.0, Some(7.0)), (8.0, None)]);
    assert!(close(envelope::metric(&a, "fault_fused_h_abs_max_cm").unwrap(), 50.0, 1e-4));
}

/// Every tick inside a fault window: the summary says there was nothing
/// to compare (no table of dashes, no unknown thresholds) and shows the
/// window once however many devices it was applied to.
#[test]
fn a_run_with_nothing_to_compare_says_so() {
    let tr = truth(10.0, |_| ([0.0, 0.0, 1.0], [0.0; 3]));
    let (tk, times) = ticks(10.0, |_, _, t| t.fused_h = 1.5);
    let tr = tr.excluding(vec![(0, Nanos::MAX), (0, Nanos::MAX)]);
    let a = compute(&tk, &times, &tr, &[config()], &Options::default());
    assert_eq!(a.ticks_compared, 0);
    let h = a.human();
    assert!(h.contains("nothing to compare"), "{h}");
    assert!(!h.contains("NaN") && !h.contains("crossings"), "{h}");
    assert!(h.contains("during the faults (0.0 s-end;"), "{h}");
    // No false alarm and no miss over no tick is not a bound met.
    for name in ["misses", "false_alarm_ticks", "landing_zone_false_alarm_ticks", "obstacle_latency_s"] {
        assert_eq!(envelope::metric(&a, name), None, "{name}");
    }
}

/// An envelope none of whose bounds the run could measure says it was not
/// checked, not that its bounds were met.
#[test]
fn an_envelope_with_nothing_measured_is_not_checked() {
    let tr = truth(10.0, |_| ([0.0, 0.0, 1.0], [0.0; 3]));
    let (tk, times) = ticks(10.0, |_, _, t| t.fused_h = 1.5);
    let a = compute(&tk, &times, &tr.excluding(vec![(0, Nanos::MAX)]), &[config()], &Options::default());
    let json = serde_json::json!({ "name": "x", "expect": { "misses": 0.0, "fused_h_rms_cm": 2.0 } });
    let env = Envelope::from_scenario_json(&json).unwrap().unwrap();
    let v = env.verdict(&a);
    assert!(v.met() && v.not_measured.len() == 2, "{v:?}");
    let h = v.human();
    assert!(h.contains("NOT CHECKED, none of its 2 bounds") && !h.contains("met"), "{h}");
}
