//! CLI conventions (issue 12, item 3): examples in every subcommand's
//! --help, value lists and suggestions on typos, shell completions,
//! progress on stderr that --json and --quiet silence.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::hil_env;

use std::process::Output;

fn hil(args: &[&str]) -> Output {
    hil_env(args, &[])
}

fn out(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The subcommands `hil help` lists (without `help` itself).
fn subcommands(path: &[&str]) -> Vec<String> {
    let mut args = path.to_vec();
    args.push("--help");
    let h = out(&hil(&args));
    let Some(at) = h.find("Commands:") else { return Vec::new() };
    h[at..]
        .lines()
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(String::from))
        .filter(|c| c != "help")
        .collect()
}

#[test]
fn every_subcommand_help_has_examples() {
    let top = subcommands(&[]);
    assert!(
        top.len() >= 11 && top.contains(&"campaign".to_string()) && top.contains(&"completions".to_string()),
        "{top:?}"
    );
    let mut checked = 0;
    for c in &top {
        let mut paths = vec![vec![c.as_str()]];
        let subs = subcommands(&[c]);
        paths.extend(subs.iter().map(|s| vec![c.as_str(), s.as_str()]));
        for p in paths {
            let mut args = p.clone();
            args.push("--help");
            let o = hil(&args);
            assert!(o.status.success(), "{args:?}: {}", err(&o));
            let h = out(&o);
            assert!(h.contains("Examples:\n  hil "), "`hil {}` has no examples:\n{h}", p.join(" "));
            checked += 1;
        }
    }
    assert!(checked >= 14, "{checked}");
}

#[test]
fn help_lists_devices_profiles_and_fault_kinds() {
    let h = out(&hil(&["run", "--help"]));
    assert!(h.contains("[possible values: adxl345, itg3205, hmc5883l, bmp280, lidar_lite_v3]"), "{h}");
    assert!(h.contains("- paper:") && h.contains("- flight:"), "{h}");
    // --fault's long help: the kinds every device has, and each device's own.
    assert!(h.contains("Kinds on every device: nack, nack_data"), "{h}");
    assert!(h.lines().any(|l| l.contains("lidar_lite_v3") && l.contains("busy")), "{h}");
    let h = out(&hil(&["report", "-h"]));
    assert!(h.contains("[possible values: paper, flight]"), "{h}");
}

#[test]
fn typos_in_devices_profiles_and_fault_kinds_get_suggestions() {
    let cases: [(&[&str], &str); 5] = [
        (&["run", "--detach", "bmp28"], "a similar value exists: 'bmp280'"),
        (&["run", "--profile", "flihgt"], "a similar value exists: 'flight'"),
        (&["run", "--fault", "lidar_lite_v3:bsy@1..2"], "did you mean \"busy\"?"),
        (&["run", "--fault", "hmc5833l:nack@1"], "did you mean \"hmc5883l\"?"),
        (&["run", "--silent-from", "lidar_lite_v2=3"], "did you mean \"lidar_lite_v3\"?"),
    ];
    for (args, says) in cases {
        let o = hil(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(err(&o).contains(says), "{args:?}: {}", err(&o));
        assert!(out(&o).is_empty(), "{args:?}: nothing run");
    }
}

#[test]
fn completions_are_generated_for_each_shell() {
    for (shell, marker) in [
        ("bash", "complete -F"),
        ("zsh", "#compdef hil"),
        ("fish", "complete -c hil"),
        ("elvish", "hil"),
        ("powershell", "hil"),
    ] {
        let o = hil(&["completions", shell]);
        assert!(o.status.success(), "{shell}: {}", err(&o));
        let s = out(&o);
        assert!(s.contains(marker), "{shell}: {s}");
        for sub in ["campaign", "run", "report", "completions"] {
            assert!(s.contains(sub), "{shell} completes {sub}");
        }
    }
    // The values of a ValueEnum are completed too.
    let bash = out(&hil(&["completions", "bash"]));
    assert!(bash.contains("lidar_lite_v3") && bash.contains("paper flight"), "{bash}");
    let o = hil(&["completions", "bsh"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("'bash'"), "{}", err(&o));
}

#[test]
fn progress_is_drawn_on_stderr_and_silenced_by_json_and_quiet() {
    let always = [("HIL_PROGRESS", "always")];
    let shown = hil_env(&["run", "--duration", "3"], &always);
    assert!(shown.status.success(), "{}", err(&shown));
    assert!(err(&shown).contains("run ["), "a bar on stderr: {}", err(&shown));
    assert!(!out(&shown).contains("run ["), "not on stdout");

    let json = hil_env(&["run", "--duration", "3", "--json"], &always);
    assert!(json.status.success(), "{}", err(&json));
    let _: serde_json::Value = serde_json::from_slice(&json.stdout).expect("stdout is one JSON object");
    assert!(!err(&json).contains("run ["), "no progress under --json: {}", err(&json));

    let quiet = hil_env(&["run", "--duration", "3", "--quiet"], &always);
    assert!(quiet.status.success());
    assert!(!err(&quiet).contains("run ["), "{}", err(&quiet));

    // Not a terminal and not forced: no bar.
    let plain = hil(&["run", "--duration", "3"]);
    assert!(!err(&plain).contains("run ["), "{}", err(&plain));

    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("conventions");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("lp.mcap");
    let gen = hil_env(&["gen", "landing-150cm", "-o", file.to_str().unwrap()], &always);
    assert!(gen.status.success(), "{}", err(&gen));
    assert!(err(&gen).contains("gen landing-150cm (seed 1)"), "a spinner: {}", err(&gen));
    let gen = hil_env(&["gen", "landing-150cm", "-o", file.to_str().unwrap(), "--quiet"], &always);
    assert!(gen.status.success());
    assert!(err(&gen).is_empty(), "--quiet: {}", err(&gen));
}
