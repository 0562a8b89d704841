//! The checker catches a deliberate one-ulp change in a firmware stage and
//! names that stage's field: the firmware sources are copied, one line is
//! patched to add one unit in the last place to a result, and the patched
//! copy is built and run under simavr against the unchanged reference.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_runner::firmware::{build_patched, Patch};
use poda_runner::synthetic::Hover;
use poda_runner::{run, RunConfig};

fn run_patched(name: &str, patch: Patch) -> poda_runner::checker::CheckReport {
    run_patched_as(name, patch, None).0
}

/// With `Some(profile)`, a SetConfig with that profile goes out at the
/// start; returns the report and the first tick computed with it.
fn run_patched_as(name: &str, patch: Patch, prof: Option<u8>) -> (poda_runner::checker::CheckReport, u32) {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let elf = build_patched(dir, name, 10, &[patch]).expect("patched firmware builds");
    let mut config = RunConfig::new(elf, 3_000_000_000);
    if let Some(p) = prof {
        let mut c = poda_reference::EstConfig::default_for(0.1);
        c.profile = p;
        config.commands.push((1, poda_proto::Frame::SetConfig(c.to_wire(0, 0))));
    }
    let out = run(&config, &Hover { duration_s: 3.0, ..Hover::default() }).expect("run");
    let from = out
        .frames
        .iter()
        .rev()
        .find_map(|f| match &f.frame {
            poda_proto::Frame::Config(c) => Some(c.effective_seq),
            _ => None,
        })
        .unwrap_or(0);
    (out.check, from)
}

/// C that adds one ulp to a positive float `r` and returns it.
fn plus_one_ulp(expr: &str) -> String {
    format!("{{ union {{ float f; uint32_t u; }} v_; v_.f = {expr}; v_.u += 1u; return v_.f; }}")
}

#[test]
fn one_ulp_in_fusion_is_caught_and_named_fused_h() {
    // Eq. (13) runs in the paper profile: switched to at the start.
    let to = plus_one_ulp("z_l + w * (z_acc - z_l)");
    let (report, from) = run_patched_as(
        "ulp-fusion",
        Patch { file: "src/estimator/fusion.c", from: "return z_l + w * (z_acc - z_l);", to: &to },
        Some(poda_proto::profile::PAPER),
    );
    assert!(report.divergences > 0);
    let first = &report.first[0];
    assert_eq!(first.field, "fused_h", "{first}");
    assert_eq!(first.ulps, 1, "{first}");
    assert!(from >= 1, "the paper profile takes over after the boot tick");
    assert_eq!(first.seq, from, "caught on the first paper-profile tick");
    // Only the fusion stage's output differs: earlier stages still agree.
    // (and the State frames' copy of it)
    assert!(report.first.iter().all(|d| d.field == "fused_h" || d.field == "state.fused_h"), "{:#?}", report.first);
    assert_eq!(report.divergent_ticks, report.ticks_checked - from as u64);
}

#[test]
fn one_ulp_in_the_flight_height_update_is_caught_and_named_pos() {
    let report = run_patched(
        "ulp-flight",
        Patch {
            file: "src/estimator/flight.c",
            from: "    *pos = *pos + k0 * nu;",
            to: "    *pos = *pos + k0 * nu;\n    { union { float f; uint32_t u; } v_; v_.f = *pos; v_.u += 1u; *pos = v_.f; }",
        },
    );
    assert!(report.divergences > 0);
    let first = &report.first[0];
    assert_eq!(first.field, "pos[2]", "{first}");
    assert_eq!(first.ulps, 1, "{first}");
    for d in &report.first {
        assert!(!["acc_cal", "acc_f", "range_f", "att"].iter().any(|s| d.field.starts_with(s)), "{d}");
    }
}

#[test]
fn one_ulp_in_the_kf_position_update_is_caught_and_named_pos() {
    let (report, _) = run_patched_as(
        "ulp-kf6",
        Patch {
            file: "src/estimator/kf6.c",
            from: "    *pos = xp + k0 * innov;",
            to: "    *pos = xp + k0 * innov;\n    { union { float f; uint32_t u; } v_; v_.f = *pos; v_.u += 1u; *pos = v_.f; }",
        },
        Some(poda_proto::profile::PAPER),
    );
    assert!(report.divergences > 0);
    let first = &report.first[0];
    assert!(first.field.starts_with("pos["), "{first}");
    assert_eq!(first.ulps, 1, "{first}");
    // Nothing upstream of the KF diverges.
    for d in &report.first {
        assert!(!["acc_cal", "acc_f", "range_f", "att", "p_diag"].iter().any(|s| d.field.starts_with(s)), "{d}");
    }
}

#[test]
fn the_unpatched_firmware_is_bit_exact() {
    let report = run_patched("unpatched", Patch { file: "src/estimator/fusion.c", from: "return", to: "return" });
    assert!(report.clean(), "{:#?}", report.first);
    assert!(report.ticks_checked >= 28);
}
