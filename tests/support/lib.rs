//! Shared helpers for the end-to-end tests in tests/: run the real
//! firmware under simavr on the built-in hover scenario.

pub mod rng;

use poda_devices::Fault;
use poda_runner::accuracy::{AccuracyReport, Envelope, Truth};
use poda_runner::synthetic::Hover;
use poda_runner::vector::VectorSource;
use poda_runner::{firmware, run, RunConfig, RunOutput, SampleSource};
use poda_vectors::scenario::Scenario;

/// Runs the prebuilt firmware at `tick_hz` on a hover of `seconds` virtual
/// seconds, with the given faults.
pub fn run_hover(tick_hz: u32, seconds: f64, faults: &[(&str, Fault)]) -> RunOutput {
    let elf = firmware::prebuilt(tick_hz).expect("prebuilt firmware for this rate");
    let mut config = RunConfig::new(elf, (seconds * 1e9) as u64);
    config.faults = faults.iter().map(|(n, f)| (n.to_string(), *f)).collect();
    let source = Hover { duration_s: seconds, ..Hover::default() };
    match run(&config, &source) {
        Ok(out) => out,
        Err(e) => panic!("run failed: {e}"),
    }
}

/// Runs a synthetic vector as `hil run` does (the board calibrated as the
/// vector says; bit-exact against the reference, or the test fails) and
/// judges its accuracy against the `[expect]` envelope in its metadata,
/// the fused height's ratio to the achievable limit included. Returns the
/// scenario, the run and the report (its `envelope` is the verdict).
pub fn run_against_envelope(source: &VectorSource) -> (Scenario, RunOutput, AccuracyReport) {
    let meta = source.vector.meta.scenario.clone().expect("a synthetic vector has its scenario");
    let s: Scenario = serde_json::from_value(meta.clone()).expect("the scenario in the metadata parses");
    let envelope = Envelope::from_scenario_json(&meta).expect("its envelope parses").expect("an [expect] envelope");
    let mut config = RunConfig::new(firmware::default_elf(), source.duration_ns());
    config.eeprom = source.power_up_eeprom();
    let out = run(&config, source).unwrap_or_else(|e| panic!("{}: run failed: {e}", s.name));
    assert!(out.check.clean(), "{}: {:#?}", s.name, out.check.first);
    let truth = Truth::new(source.vector.truth.clone(), Some(&s));
    let mut report = AccuracyReport::of_run(&out, &truth, Some(&envelope));
    poda_report::RunData::limit_into(&s, &out, &source.vector.truth, &mut report, Some(&envelope))
        .unwrap_or_else(|e| panic!("{}: the achievable limit: {e}", s.name));
    (s, out, report)
}

/// FNV-1a, 64 bit: a stable fingerprint of a whole byte stream for snapshots.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// A reviewer-readable digest of a run: summary figures, the whole-stream
/// hash and a decimated trace of the estimates (every `every`-th tick).
pub fn digest(title: &str, out: &RunOutput, every: usize) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let h = &out.hello.frame;
    let _ = writeln!(s, "scenario: {title}");
    let _ = writeln!(
        s,
        "firmware {} protocol {} tick {} Hz present {:#04x}",
        h.fw_version_string(),
        h.proto_version,
        h.tick_hz,
        h.present
    );
    let _ = writeln!(
        s,
        "frames {} ticks {} corrupt {} divergences {} checked {}",
        out.decoder.frames,
        out.ticks.len(),
        out.decoder.corrupt_frames,
        out.check.divergences,
        out.check.ticks_checked
    );
    let _ = writeln!(s, "stream bytes {} fnv1a64 {:#018x}", out.uart.len(), fnv1a64(&out.uart));
    let max = |f: &dyn Fn(&poda_proto::Tick) -> u32| out.ticks.iter().map(|t| f(&t.frame)).max().unwrap_or(0);
    let _ = writeln!(s, "max cycles: step {} estimator {}", max(&|t| t.step_cycles), max(&|t| t.est_cycles));
    // Statistics over the second half (after the filters have settled).
    let tail: Vec<_> = out.ticks[out.ticks.len() / 2..].iter().map(|t| t.frame).collect();
    let stat = |name: &str, f: &dyn Fn(&poda_proto::Tick) -> f32| {
        let v: Vec<f64> = tail.iter().map(|t| f(t) as f64).collect();
        let n = v.len().max(1) as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
        format!("  {name:<10} mean {mean:>12.6} var {var:>12.6e}\n")
    };
    s += "second half:\n";
    s += &stat("range_f", &|t| t.range_f);
    s += &stat("fused_h", &|t| t.fused_h);
    s += &stat("acc_f.x", &|t| t.acc_f[0]);
    s += &stat("acc_f.y", &|t| t.acc_f[1]);
    s += &stat("acc_f.z", &|t| t.acc_f[2]);
    s += &stat("att.roll", &|t| t.att[0]);
    let _ = writeln!(s, "trace (every {every}th tick):");
    let _ = writeln!(
        s,
        "{:>5} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>9} {:>5}",
        "seq", "t_s", "pos.x", "pos.y", "pos.z", "vel.x", "vel.y", "vel.z", "range_f", "fused_h", "yaw", "flags"
    );
    for t in out.ticks.iter().step_by(every.max(1)) {
        let f = &t.frame;
        let _ = writeln!(
            s,
            "{:>5} {:>8.3} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>8.4} {:>8.4} {:>9.5} {:>#5x}",
            f.seq,
            f.t_us as f64 / 1e6,
            f.pos[0],
            f.pos[1],
            f.pos[2],
            f.vel[0],
            f.vel[1],
            f.vel[2],
            f.range_f,
            f.fused_h,
            f.att[2],
            f.est_flags
        );
    }
    s
}
