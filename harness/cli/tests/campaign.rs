//! `hil campaign`: Monte-Carlo runs across threads and shards. Kept small
//! (the 25 s landing-150cm, cut short where the test allows, 2 seeds).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::hil_env;

use std::path::{Path, PathBuf};
use std::process::Output;

fn hil(args: &[&str]) -> Output {
    hil_env(args, &[])
}

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("campaign").join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        text(&out.stdout),
        text(&out.stderr)
    );
}

fn file(d: &Path) -> String {
    std::fs::read_to_string(d.join("campaign.json")).expect("campaign.json written")
}

#[test]
fn results_are_the_same_on_1_and_2_threads_and_from_1_or_2_shards() {
    let (one, two, s1, s2, merged) = (dir("t1"), dir("t2"), dir("s1"), dir("s2"), dir("merged"));
    let base = ["campaign", "landing-150cm", "--seeds", "1..2"];
    let run = |extra: &[&str], out: &Path| {
        let mut a: Vec<&str> = base.to_vec();
        a.extend_from_slice(extra);
        a.extend_from_slice(&["-o", out.to_str().unwrap()]);
        let o = hil(&a);
        ok(&o);
        o
    };
    let o = run(&["--threads", "1"], &one);
    run(&["--threads", "2"], &two);
    assert_eq!(file(&one), file(&two), "1 and 2 threads give byte-identical campaign.json");

    // The table: both seeds clean, every tick checked bit for bit, the envelope's metrics aggregated.
    let v: serde_json::Value = serde_json::from_str(&file(&one)).unwrap();
    assert_eq!(v["exit_code"], 0);
    assert_eq!(v["runs"].as_array().unwrap().len(), 2);
    let t = &v["tables"][0];
    assert_eq!(t["runs"], 2);
    assert!(t["checked"].as_u64().unwrap() > 400, "{t}");
    assert_eq!(t["divergent_ticks"], 0);
    assert_eq!(t["failed_seeds"].as_array().unwrap().len(), 0);
    let rms =
        t["metrics"].as_array().unwrap().iter().find(|m| m["metric"] == "fused_h_rms_cm").expect("fused_h_rms_cm");
    let per_seed: Vec<f64> =
        v["runs"].as_array().unwrap().iter().map(|r| r["metrics"]["fused_h_rms_cm"].as_f64().unwrap()).collect();
    assert_ne!(per_seed[0], per_seed[1], "the seeds draw different noise");
    assert_eq!(rms["mean"].as_f64().unwrap(), (per_seed[0] + per_seed[1]) / 2.0);
    let worst = if per_seed[0] >= per_seed[1] { 1 } else { 2 };
    assert_eq!(rms["worst_seed"], worst);
    assert_eq!(rms["bound"], 4.0, "landing-150cm's envelope");
    let md = std::fs::read_to_string(one.join("campaign.md")).unwrap();
    assert!(md.contains("| landing-150cm | fused_h_rms_cm | 2 |"), "{md}");
    assert!(text(&o.stdout).contains("| Input | Metric | Runs | Mean | σ |"), "{}", text(&o.stdout));

    // Two shards, merged (given in any order), are the whole campaign.
    run(&["--shard", "1/2"], &s1);
    run(&["--shard", "2/2"], &s2);
    let one_shard: serde_json::Value = serde_json::from_str(&file(&s1)).unwrap();
    assert_eq!(one_shard["runs"].as_array().unwrap().len(), 1);
    let m = hil(&["campaign", "merge", s2.to_str().unwrap(), s1.to_str().unwrap(), "-o", merged.to_str().unwrap()]);
    ok(&m);
    assert_eq!(file(&merged), file(&one), "merged shards give the unsharded campaign.json");
    // A merge of the shards as one shard, of 1/1, is the whole too.
    let m1 = hil(&["campaign", "merge", one.to_str().unwrap(), "-o", dir("merged-1").to_str().unwrap()]);
    ok(&m1);
    // A shard missing is refused, naming it.
    let bad = hil(&["campaign", "merge", s1.to_str().unwrap(), "-o", dir("merged-bad").to_str().unwrap()]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(text(&bad.stderr).contains("shards missing: 2/2"), "{}", text(&bad.stderr));
}

#[test]
fn a_vector_input_is_regenerated_from_its_scenario_at_each_seed() {
    let vector = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../vectors/landing-150cm.mcap");
    let (a, b) = (dir("vector"), dir("scenario"));
    let args = |input: &str, out: &Path| {
        ["campaign", input, "--seeds", "3", "--duration", "4", "-o", out.to_str().unwrap(), "--quiet"]
            .map(String::from)
            .to_vec()
    };
    let o = hil(&args(vector.to_str().unwrap(), &a).iter().map(String::as_str).collect::<Vec<_>>());
    ok(&o);
    ok(&hil(&args("landing-150cm", &b).iter().map(String::as_str).collect::<Vec<_>>()));
    let runs = |d: &Path| serde_json::from_str::<serde_json::Value>(&file(d)).unwrap()["runs"].clone();
    assert_eq!(runs(&a), runs(&b), "the vector's scenario at seed 3 is the built-in's at seed 3");
}

#[test]
fn an_envelope_miss_exits_1_naming_the_seed_and_the_metric() {
    // landing-150cm with a bound no run meets.
    let d = dir("miss");
    std::fs::create_dir_all(&d).unwrap();
    let shown = hil(&["gen", "landing-150cm", "--show"]);
    ok(&shown);
    let mut toml = text(&shown.stdout);
    let at = toml.find("fused_h_rms_cm = ").expect("the envelope bounds fused_h_rms_cm");
    let end = at + toml[at..].find('\n').unwrap();
    toml.replace_range(at..end, "fused_h_rms_cm = 0.01");
    let scenario = d.join("tight.toml");
    std::fs::write(&scenario, toml).unwrap();
    let out = d.join("out");
    let o = hil(&[
        "campaign",
        scenario.to_str().unwrap(),
        "--seeds",
        "1..2",
        "--duration",
        "4",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    for seed in ["seed 1", "seed 2"] {
        assert!(err.lines().any(|l| l.contains(seed) && l.contains("fused_h_rms_cm")), "{err}");
    }
    let v: serde_json::Value = serde_json::from_str(&file(&out)).unwrap();
    let m = v["tables"][0]["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["metric"] == "fused_h_rms_cm")
        .cloned()
        .unwrap();
    assert_eq!(m["exceeded_seeds"], serde_json::json!([1, 2]));
    assert_eq!(v["tables"][0]["failed_seeds"], serde_json::json!([1, 2]));
}

#[test]
fn a_divergent_firmware_fails_the_campaign_naming_the_seed() {
    use poda_runner::firmware::{build_patched, Patch};
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let elf = build_patched(
        tmp,
        "campaign-ulp-flight",
        10,
        &[Patch {
            file: "src/estimator/flight.c",
            from: "    *pos = *pos + k0 * nu;",
            to: "    *pos = *pos + k0 * nu;\n    { union { float f; uint32_t u; } v_; v_.f = *pos; v_.u += 1u; *pos = v_.f; }",
        }],
    )
    .expect("patched firmware builds");
    let out = dir("divergent");
    let o = hil(&[
        "campaign",
        "landing-150cm",
        "--seeds",
        "5",
        "--duration",
        "3",
        "--elf",
        elf.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.lines().any(|l| l.contains("seed 5") && l.contains("[divergence]")), "{err}");
    let v: serde_json::Value = serde_json::from_str(&file(&out)).unwrap();
    assert!(v["tables"][0]["divergent_ticks"].as_u64().unwrap() > 0);
}

#[test]
fn json_output_is_the_campaign_file_with_no_progress_text_and_the_bar_shows_otherwise() {
    let (a, b) = (dir("json"), dir("bar"));
    let args = |out: &Path, json: bool| {
        // the whole 25 s: the first 2 s of the hover, the firmware's start
        // against a limit filter that takes the first reading at once, are
        // 1.7x the limit (fused_h_limit_ratio's bound is 1.5), and ok()
        // needs a clean run
        let mut v = vec!["campaign", "landing-150cm", "--seeds", "1", "-o", out.to_str().unwrap()];
        if json {
            v.push("--json");
        }
        hil_env(&v.iter().map(|s| &**s).collect::<Vec<_>>(), &[("HIL_PROGRESS", "always")])
    };
    let j = args(&a, true);
    ok(&j);
    assert_eq!(text(&j.stdout), file(&a), "stdout is the campaign file");
    assert!(!text(&j.stderr).contains("campaign ["), "no progress under --json: {}", text(&j.stderr));
    let h = args(&b, false);
    ok(&h);
    assert!(text(&h.stderr).contains("campaign ["), "a progress bar is drawn: {}", text(&h.stderr));
    assert!(!text(&h.stdout).contains("campaign ["), "progress goes to stderr only");
}

#[test]
fn bad_arguments_are_usage_errors_that_say_what_is_wrong() {
    let o = hil(&["campaign", "landing-150cm", "--seeds", "3..1", "-o", "x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("empty"), "{}", text(&o.stderr));
    let o = hil(&["campaign", "landing-150cm", "--seeds", "1..2", "--shard", "3/2", "-o", "x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("between 1 and N"), "{}", text(&o.stderr));
    let o = hil(&["campaign", "no-such-scenario", "--seeds", "1", "-o", "x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("no-such-scenario") && text(&o.stderr).contains("landing-2min"),
        "{}",
        text(&o.stderr)
    );
    // More shards than runs: a shard with nothing to run checked nothing.
    let empty = dir("empty-shard");
    let o = hil(&["campaign", "landing-150cm", "--seeds", "1", "--shard", "2/2", "-o", empty.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("no run (shard 2/2): nothing was checked"), "{}", text(&o.stderr));
    let o = hil(&["campaign", "landing-150cm", "-o", "x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--seeds"), "{}", text(&o.stderr));
}
