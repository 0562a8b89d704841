//! Host commands to the simulated firmware over its serial input: a new
//! estimator configuration takes effect at the tick the firmware announces
//! (and the checker follows it bit for bit); damaged commands and line
//! noise are rejected and flagged without disturbing the loop.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_proto::{config_source, status, Frame};
use poda_reference::EstConfig;
use poda_runner::synthetic::Hover;
use poda_runner::{firmware, run, RunConfig, RunOutput};

fn hover(seconds: f64, setup: impl FnOnce(&mut RunConfig)) -> RunOutput {
    let mut config = RunConfig::new(firmware::default_elf(), (seconds * 1e9) as u64);
    setup(&mut config);
    run(&config, &Hover { duration_s: seconds, ..Hover::default() }).expect("run")
}

fn new_config() -> poda_proto::Config {
    let mut c = EstConfig::default_for(0.1);
    c.acc_f.r = 0.2;
    c.landing_m = 1.5; // the hover at 1.2 m is then inside the landing zone
    c.to_wire(0, 0)
}

#[test]
fn set_config_takes_effect_at_the_announced_tick_and_the_checker_follows() {
    let base = hover(6.0, |_| {});
    let changed = hover(6.0, |c| c.commands.push((3_000_000_000, Frame::SetConfig(new_config()))));
    assert!(base.check.clean() && changed.check.clean(), "{:#?}", changed.check.first);

    let configs: Vec<_> =
        changed.frames.iter().filter_map(|f| if let Frame::Config(c) = &f.frame { Some(*c) } else { None }).collect();
    assert_eq!(configs.len(), 2);
    let c = configs[1];
    assert_eq!(c.source, config_source::HOST);
    assert_eq!(c.acc_r, 0.2);
    let e = c.effective_seq as usize;
    assert!((28..=32).contains(&e), "effective from tick {e}");
    // Identical up to the change, different after it.
    for k in 0..e {
        assert_eq!(base.ticks[k].frame, changed.ticks[k].frame, "tick {k}");
    }
    assert_ne!(base.ticks[e].frame.acc_f, changed.ticks[e].frame.acc_f);
    assert_eq!(base.ticks[e].frame.est_flags & poda_proto::est::LANDING_ZONE, 0);
    assert_ne!(changed.ticks[e].frame.est_flags & poda_proto::est::LANDING_ZONE, 0);
}

#[test]
fn get_config_sends_the_configuration_in_use_again_and_changes_nothing() {
    let base = hover(6.0, |_| {});
    let asked = hover(6.0, |c| {
        c.commands.push((2_000_000_000, Frame::GetConfig(poda_proto::GetConfig { hello: 0 })));
        c.commands.push((3_000_000_000, Frame::GetConfig(poda_proto::GetConfig { hello: 1 })));
        c.commands.push((4_000_000_000, Frame::GetConfig(poda_proto::GetConfig { hello: 2 })));
    });
    assert!(asked.check.clean(), "{:#?}", asked.check.first);
    let configs: Vec<_> =
        asked.frames.iter().filter_map(|f| if let Frame::Config(c) = &f.frame { Some(*c) } else { None }).collect();
    assert_eq!(configs.len(), 3, "the boot's and two answers (hello 2 is rejected)");
    for (c, from) in configs[1..].iter().zip([18..=22, 28..=32]) {
        assert!(from.contains(&c.effective_seq), "an answer says from tick {}", c.effective_seq);
        // The same configuration, from the same source: only effective_seq differs.
        assert_eq!(poda_proto::Config { effective_seq: 0, ..*c }, configs[0]);
    }
    // hello 1: the boot's hello again, with the next tick's seq, right
    // before the Config frame; no reset.
    let hellos: Vec<_> = asked.frames.iter().filter(|f| matches!(f.frame, Frame::Hello(_))).collect();
    assert_eq!(hellos.len(), 2);
    let Frame::Hello(again) = hellos[1].frame else { unreachable!() };
    assert_eq!(again.next_seq, configs[2].effective_seq);
    assert_eq!(poda_proto::Hello { next_seq: 0, ..again }, asked.hello.frame);
    assert!(asked.resets.is_empty(), "a hello sent again is no reset");
    // Every tick as without the commands (no reset, the estimator goes on),
    // but the one after the rejected command, which says so; the cycle
    // counts aside (the command's bytes arrive under interrupts).
    assert_eq!(base.ticks.len(), asked.ticks.len());
    let mut rejected = Vec::new();
    for (b, a) in base.ticks.iter().zip(&asked.ticks) {
        let (b, a) = (&b.frame, &a.frame);
        if a.status & status::CMD_REJECTED != 0 {
            rejected.push(a.seq);
        }
        let same = poda_proto::Tick {
            status: b.status,
            step_cycles: b.step_cycles,
            stage_cycles: b.stage_cycles,
            est_cycles: b.est_cycles,
            ..*a
        };
        assert_eq!(same, *b, "tick {}", a.seq);
    }
    assert!(matches!(rejected[..], [k] if (38..=42).contains(&k)), "rejected at {rejected:?}");
    assert_eq!(asked.check.ticks_checked, base.check.ticks_checked);
}

#[test]
fn damaged_commands_and_line_noise_are_rejected_and_flagged() {
    let good = Frame::SetConfig(new_config()).to_wire();
    let mut bad_crc = good.clone();
    bad_crc[10] ^= 0x40;
    let truncated = good[..good.len() / 2].to_vec();
    let mut noise: Vec<u8> = (0..300u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
    noise.push(0);
    let out = hover(6.0, |c| {
        c.host_bytes.push((1_000_000_000, bad_crc));
        c.host_bytes.push((1_500_000_000, [truncated, vec![0]].concat()));
        c.host_bytes.push((2_000_000_000, noise));
        // A good command after all that still works.
        c.commands.push((3_000_000_000, Frame::SetConfig(new_config())));
    });
    let rejected = out.ticks.iter().filter(|t| t.frame.status & status::CMD_REJECTED != 0).count();
    assert!(rejected >= 3, "{rejected} ticks flagged a rejected command");
    assert!(out.ticks.len() >= 55, "{} ticks", out.ticks.len());
    for w in out.ticks.windows(2) {
        assert_eq!(w[1].frame.seq, w[0].frame.seq + 1);
    }
    let host_configs =
        out.frames.iter().filter(|f| matches!(&f.frame, Frame::Config(c) if c.source == config_source::HOST)).count();
    assert_eq!(host_configs, 1, "only the good command applied");
    assert!(out.check.clean(), "{:#?}", out.check.first);
    assert_eq!(out.decoder.corrupt_frames, 0);
}

#[test]
fn a_configuration_that_would_divide_by_zero_is_rejected() {
    let mut bad = new_config();
    bad.sigma2_lidar = 0.0;
    bad.sigma2_acc = 0.0; // Eq. (13) would divide 0 by 0
    let mut nan = new_config();
    nan.kf_r = f32::NAN;
    let out = hover(5.0, |c| {
        c.commands.push((1_000_000_000, Frame::SetConfig(bad)));
        c.commands.push((2_000_000_000, Frame::SetConfig(nan)));
    });
    let rejected = out.ticks.iter().filter(|t| t.frame.status & status::CMD_REJECTED != 0).count();
    assert_eq!(rejected, 2, "both flagged");
    let host =
        out.frames.iter().filter(|f| matches!(&f.frame, Frame::Config(c) if c.source == config_source::HOST)).count();
    assert_eq!(host, 0, "neither applied");
    assert!(out.check.clean());
    assert!(out.ticks.iter().all(|t| t.frame.fused_h.is_finite()));
}

#[test]
fn a_bad_lidar_table_profile_or_flight_parameter_is_rejected() {
    let with_table = |at: &[f32], bias: &[f32]| {
        let mut c = new_config();
        c.lidar_bias_n = at.len() as u8;
        c.lidar_bias_at_m[..at.len()].copy_from_slice(at);
        c.lidar_bias_m[..bias.len()].copy_from_slice(bias);
        c
    };
    let unsorted = with_table(&[0.3, 0.9, 0.6], &[0.085, 0.03, 0.04]);
    let repeated = with_table(&[0.3, 0.3], &[0.085, 0.03]);
    let nan_bias = with_table(&[0.3, 0.9], &[f32::NAN, 0.03]);
    let mut too_long = with_table(&[0.3, 0.9], &[0.085, 0.03]);
    too_long.lidar_bias_n = 17;
    let mut profile = new_config();
    profile.profile = 2;
    let mut range_r = new_config();
    range_r.fl_range_r = 0.0;
    let mut tau = new_config();
    tau.fl_vel_tau = 0.05; // shorter than dt: 1 - dt/tau < 0
    let mut tilt = new_config();
    tilt.fl_cos_tilt = 1.5;
    let bad = [unsorted, repeated, nan_bias, too_long, profile, range_r, tau, tilt];
    for (i, b) in bad.iter().enumerate() {
        assert!(EstConfig::from_wire(b).validate().is_err(), "bad config {i} passes the reference's check");
    }
    let good = with_table(&[0.3, 0.9, 1.2], &[0.085, 0.032, 0.025]);
    EstConfig::from_wire(&good).validate().expect("a good table");
    let out = hover(7.0, |c| {
        for (i, b) in bad.iter().enumerate() {
            c.commands.push((500_000_000 * (i as u64 + 1), Frame::SetConfig(*b)));
        }
        c.commands.push((5_000_000_000, Frame::SetConfig(good)));
    });
    let rejected = out.ticks.iter().filter(|t| t.frame.status & status::CMD_REJECTED != 0).count();
    assert_eq!(rejected, bad.len(), "every bad one flagged, each in its own tick");
    let host: Vec<_> = out
        .frames
        .iter()
        .filter_map(|f| match &f.frame {
            Frame::Config(c) if c.source == config_source::HOST => Some(*c),
            _ => None,
        })
        .collect();
    assert_eq!(host.len(), 1, "only the good one applied");
    assert_eq!(host[0].lidar_bias_n, 3);
    assert_eq!(&host[0].lidar_bias_at_m[..3], &[0.3, 0.9, 1.2]);
    assert!(out.check.clean(), "{:#?}", out.check.first);
}

/// The firmware's `est_config_default` (estimator.c) and the reference's
/// `EstConfig::default_for` (estimator.rs) are the same configuration,
/// field for field and bit for bit, at both prebuilt tick rates: the first
/// configuration frame of a fresh board is the default, and a value changed
/// on one side alone fails here, naming the field.
#[test]
fn a_fresh_board_boots_with_the_reference_default_configuration() {
    for hz in [10u32, 100] {
        let elf = firmware::prebuilt(hz).expect("prebuilt firmware");
        let out = run(&RunConfig::new(elf, 500_000_000), &Hover { duration_s: 0.5, ..Hover::default() }).expect("run");
        let Some(got) = out.frames.iter().find_map(|f| if let Frame::Config(c) = &f.frame { Some(*c) } else { None })
        else {
            panic!("{hz} Hz: no configuration frame after the hello")
        };
        assert_eq!(got.source, config_source::DEFAULT, "{hz} Hz: a fresh board runs its default");
        let mut want = EstConfig::default_for(1.0f32 / hz as f32).to_wire(got.effective_seq, config_source::DEFAULT);
        want.lidar_bias_source = config_source::DEFAULT;
        let (got_json, want_json) = (serde_json::to_value(got).unwrap(), serde_json::to_value(want).unwrap());
        let differing: Vec<String> = want_json
            .as_object()
            .unwrap()
            .iter()
            .filter(|(k, v)| got_json.get(k.as_str()) != Some(*v))
            .map(|(k, v)| format!("{k}: firmware {} reference {v}", got_json[k.as_str()]))
            .collect();
        assert!(differing.is_empty(), "{hz} Hz: the defaults differ:\n{}", differing.join("\n"));
        assert_eq!(
            Frame::Config(got).to_wire(),
            Frame::Config(want).to_wire(),
            "{hz} Hz: the same values, not the same bits"
        );
    }
}
