//! Scenario files: every shipped scenario parses, validates, round-trips
//! and generates; minimal files get the paper's defaults; bad input (an
//! unknown key, a broken or out-of-range value, a missing file, an unknown
//! name) is an error that names the file and the key; generation is
//! deterministic in (scenario, seed).

mod common;

use common::builtin;
use poda_vectors::generate::generate;
use poda_vectors::scenario::{self, Mission, Scenario, ScenarioError};

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(text, "test.toml")
}

fn err(text: &str) -> String {
    match parse(text) {
        Ok(s) => panic!("expected an error, got {s:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn every_builtin_parses_validates_and_generates() {
    println!(
        "{:<20} {:>8} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8}",
        "scenario", "length", "accel", "gyro", "mag", "baro", "lidar", "truth", "total"
    );
    let mut total = 0;
    for (name, _) in scenario::builtin() {
        let s = builtin(name);
        assert_eq!(&s.name, name, "the name in the file matches its built-in name");
        assert!(!s.description.is_empty(), "{name} has a description");
        s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        let g = generate(&s, 1).unwrap_or_else(|e| panic!("{name}: {e}"));
        let t = &g.tracks;
        let counts = [t.accel.len(), t.gyro.len(), t.mag.len(), t.baro.len(), t.lidar.len(), g.truth.len()];
        let sum: usize = counts.iter().sum();
        total += sum;
        let length = g.scenario.duration_s.expect("filled in");
        println!(
            "{name:<20} {length:>7.1}s {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {sum:>8}",
            counts[0], counts[1], counts[2], counts[3], counts[4], counts[5]
        );
        // Each track spans the whole length at its rate, both ends included.
        let r = &s.rates;
        let expect = |hz: f64| (length * hz + 1e-6).floor() as usize + 1;
        assert_eq!(t.accel.len(), expect(r.accel_hz), "{name} accel");
        assert_eq!(t.gyro.len(), expect(r.gyro_hz), "{name} gyro");
        assert_eq!(t.mag.len(), expect(r.mag_hz), "{name} mag");
        assert_eq!(t.baro.len(), expect(1000.0 / r.baro_period_ms), "{name} baro");
        assert_eq!(t.lidar.len(), expect(r.lidar_hz), "{name} lidar");
        assert_eq!(g.truth.len(), expect(r.truth_hz), "{name} truth");
        let end_ns = (length * 1e9).round() as u64;
        assert!(t.accel.samples().last().is_some_and(|(ts, _)| *ts <= end_ns));
        // The firmware reads at 10 Hz: every sensor but the paper's 4 Hz LIDAR
        // characterisation has at least that.
        for (sensor, hz) in
            [("accel", r.accel_hz), ("gyro", r.gyro_hz), ("mag", r.mag_hz), ("baro", 1000.0 / r.baro_period_ms)]
        {
            assert!(hz >= 10.0, "{name}: {sensor} at {hz} Hz is below the firmware's 10 Hz loop");
        }
    }
    println!("total messages {total}");
    // Keep the committed vectors small (one JSON message per sample).
    assert!(total < 150_000, "{total} samples in all");
}

#[test]
fn builtin_list_matches_the_scenario_directory() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../vectors/scenarios");
    let mut on_disk: Vec<String> = std::fs::read_dir(dir)
        .expect("vectors/scenarios exists")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter_map(|f| f.strip_suffix(".toml").map(String::from))
        .collect();
    on_disk.sort();
    let mut names: Vec<String> = scenario::builtin_names().into_iter().map(String::from).collect();
    names.sort();
    assert_eq!(names, on_disk);
    // The built-in text is the file's text, and find() by path gives the same scenario.
    for (name, text) in scenario::builtin() {
        let path = format!("{dir}/{name}.toml");
        assert_eq!(std::fs::read_to_string(&path).expect("readable"), *text);
        assert_eq!(scenario::find(&path).expect("by path"), builtin(name));
    }
}

#[test]
fn filled_in_scenarios_round_trip_through_toml_and_json() {
    for (name, _) in scenario::builtin() {
        let s = builtin(name);
        let toml_text = s.to_toml().expect("serialises");
        let back =
            Scenario::from_toml_str(&toml_text, "round trip").unwrap_or_else(|e| panic!("{name}: {e}\n{toml_text}"));
        assert_eq!(back, s, "{name} via TOML");
        let json = serde_json::to_string(&s).expect("serialises");
        let back: Scenario = serde_json::from_str(&json).expect("parses");
        assert_eq!(back, s, "{name} via JSON");
        // Every default is written out.
        assert!(
            toml_text.contains("duration_s")
                && toml_text.contains("variance_cm2")
                && toml_text.contains("misalignment")
        );
    }
}

#[test]
fn a_short_file_gets_the_papers_defaults() {
    let s = parse("name = \"my-landing\"\n[mission.landing]\n").expect("valid");
    let Mission::Landing(l) = &s.mission else { panic!("landing") };
    assert_eq!(l.start_m, [0.0, 0.0, 1.5]);
    assert_eq!(l.stations_m, vec![1.2, 0.9, 0.6, 0.3]);
    assert_eq!((l.hover_s, l.descent_s), (20.0, 2.0));
    assert_eq!(l.landing_m, [1.0, 0.5, 0.0]);
    assert_eq!(s.duration_s, Some(120.0), "5 × 20 s hovering + 5 × 2 s descents + 10 s on the ground");
    assert_eq!(s.rates.accel_hz, 100.0);
    assert_eq!(s.rates.baro_period_ms, 38.0);
    assert_eq!(s.rates.lidar_hz, 500.0);
    assert_eq!(s.sensors.lidar.max_range_m, 40.0);
    assert_eq!(s.world.floor_z_m, 0.0);
    // The paper's LIDAR characterisation: 31 stations, 480 samples at 4 Hz each.
    let s = parse("name = \"paper\"\n[rates]\nlidar_hz = 4.0\n[mission.static_lidar]\n").expect("valid");
    let Mission::StaticLidar(m) = &s.mission else { panic!("static_lidar") };
    assert_eq!(m.count(), 31);
    assert_eq!(m.dwell_s * s.rates.lidar_hz, 480.0);
    assert!((m.heights_m()[30] - 1.80).abs() < 1e-12);
    assert_eq!(s.duration_s, Some(31.0 * 120.0 + 30.0 * 5.0));
    // duration_s overrides the natural length.
    let s = parse("name = \"x\"\nduration_s = 10.0\n[mission.take_off]\n").expect("valid");
    assert_eq!(s.length_s(), 10.0);
    assert_eq!(s.natural_length_s(), 30.0);
}

#[test]
fn unknown_keys_are_errors_naming_the_key_and_the_origin() {
    let e = err("name = \"x\"\ncolour = \"red\"\n[mission.static]\n");
    assert!(e.starts_with("test.toml: "), "{e}");
    assert!(e.contains("colour") && e.contains("line 2"), "{e}");
    let e = err("name = \"x\"\n[mission.static]\n[sensors.accel]\nnoise = 1.0\n");
    assert!(e.contains("noise") && e.contains("line 4") && e.contains("noise_counts"), "expected keys listed: {e}");
    let e = err("name = \"x\"\n[mission.static]\nhold = 3.0\n");
    assert!(e.contains("hold") && e.contains("hold_s"), "{e}");
    let e = err("name = \"x\"\n[mission.hover]\n");
    assert!(e.contains("hover") && e.contains("landing"), "the known missions are listed: {e}");
    let e = err("name = \"x\"\n[mission.gvi.pattern.spiral]\n");
    assert!(e.contains("spiral") && e.contains("lanes"), "{e}");
    let e = err("name = \"x\"\n[mission.static]\n[rates]\nimu_hz = 5.0\n");
    assert!(e.contains("imu_hz"), "{e}");
    let e = err("name = \"x\"\n[mission.static]\n[[world.boxes]]\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [1.0, 1.0, 1.0]\ncolor = 1\n");
    assert!(e.contains("color"), "{e}");
    // The origin is the file path for files, "built-in <name>" for built-ins.
    let path = std::env::temp_dir().join(format!("poda-vectors-test-{}.toml", std::process::id()));
    std::fs::write(&path, "name = \"x\"\nwat = 1\n[mission.static]\n").expect("temp file");
    let e = Scenario::from_file(&path).expect_err("unknown key").to_string();
    let _ = std::fs::remove_file(&path);
    assert!(e.starts_with(&path.display().to_string()) && e.contains("wat"), "{e}");
}

#[test]
fn broken_and_out_of_range_values_are_errors_naming_the_field() {
    let cases: [(&str, &str); 14] = [
        ("duration_s = \"long\"\n[mission.static]\n", "duration_s"),
        ("duration_s = -5.0\n[mission.static]\n", "duration_s"),
        ("duration_s = 1e9\n[mission.static]\n", "duration_s"),
        ("[mission.static]\n[rates]\naccel_hz = 5000.0\n", "rates.accel_hz"),
        ("[mission.static]\n[rates]\nmag_hz = 0.1\n", "rates.mag_hz"),
        ("[mission.static]\n[rates]\nbaro_period_ms = 1.0\n", "rates.baro_period_ms"),
        ("[mission.static_lidar]\nstep_m = 0.0\n", "mission.static_lidar.step_m"),
        ("[mission.landing]\ndescent_s = 0.0\n", "mission.landing.descent_s"),
        (
            "[mission.static]\n[sensors.lidar]\nvariance_cm2 = [[30.0, 1.0], [20.0, 2.0]]\n",
            "sensors.lidar.variance_cm2[1][0]",
        ),
        ("[mission.static]\n[sensors.lidar]\ninvalid_probability = 1.5\n", "sensors.lidar.invalid_probability"),
        (
            "[mission.static]\n[sensors.accel]\nmisalignment = [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]\n",
            "sensors.accel.misalignment",
        ),
        ("[mission.static]\n[sensors.accel]\nscale_counts_per_g = [256.0, 256.0]\n", "scale_counts_per_g"),
        ("[mission.gvi]\naltitude_m = 0.3\n", "mission.gvi.altitude_m"),
        ("[mission.static]\npos_m = [0.0, 0.0, -1.0]\n", "below the floor"),
    ];
    for (body, field) in cases {
        let e = err(&format!("name = \"x\"\n{body}"));
        assert!(e.starts_with("test.toml: ") && e.contains(field), "{body:?}: {e}");
    }
    // A path through the GVI plate.
    let e = err("name = \"x\"\n[mission.gvi]\nstart_m = [1.5, 0.0, 0.0]\n");
    assert!(e.contains("gvi plate"), "{e}");
    // A bad name (it becomes a file name).
    assert!(err("name = \"a/b\"\n[mission.static]\n").contains("name"));
    assert!(err("[mission.static]\n").contains("name"), "the name is required");
    assert!(err("name = \"x\"\n").contains("mission"), "the mission is required");
}

#[test]
fn find_by_name_or_path() {
    assert_eq!(scenario::find("landing-2min").expect("built-in").name, "landing-2min");
    let e = scenario::find("landing-3min").expect_err("unknown").to_string();
    for name in scenario::builtin_names() {
        assert!(e.contains(name), "the built-in names are listed: {e}");
    }
    assert!(e.contains("landing-3min"));
    let e = scenario::find("no/such/file.toml").expect_err("missing").to_string();
    assert!(e.contains("no/such/file.toml"), "{e}");
    // Errors in a built-in name it.
    let e = Scenario::from_toml_str("name = 1", "built-in broken").expect_err("bad").to_string();
    assert!(e.starts_with("built-in broken: "), "{e}");
}

#[test]
fn generation_is_deterministic_in_scenario_and_seed() {
    for name in ["static-imu", "gvi-2", "random-flight-3min"] {
        let s = builtin(name);
        let a = generate(&s, 7).expect("generates");
        let b = generate(&s, 7).expect("generates");
        assert_eq!(a, b, "{name}: same scenario and seed, same vector");
        let c = generate(&s, 8).expect("generates");
        assert_ne!(a.tracks.accel, c.tracks.accel, "{name}: another seed, other noise");
        assert_ne!(a.tracks.lidar, c.tracks.lidar, "{name}");
        assert_eq!(a.truth, c.truth, "{name}: the seed changes the noise, not the path");
    }
    // The random flight's path follows its own seed.
    let mut s = builtin("random-flight-3min");
    let a = generate(&s, 1).expect("generates");
    if let Mission::RandomFlight(m) = &mut s.mission {
        m.seed = 2;
    }
    let b = generate(&s, 1).expect("generates");
    assert_ne!(a.truth, b.truth);
    // One sensor's rate does not change another's noise.
    let mut s = builtin("static-imu");
    let a = generate(&s, 3).expect("generates");
    s.rates.lidar_hz = 20.0;
    let b = generate(&s, 3).expect("generates");
    assert_eq!(a.tracks.accel, b.tracks.accel);
    assert_ne!(a.tracks.lidar, b.tracks.lidar);
}

/// A fingerprint of every generated value, pinned: the generator must give
/// the same bits on every machine (DESIGN.md §6). If a deliberate change to
/// the generator or its defaults moves it, update the pin (and regenerate
/// the committed vectors).
#[test]
fn generated_bits_are_pinned() {
    fn fnv(h: &mut u64, bytes: &[u8]) {
        for b in bytes {
            *h ^= u64::from(*b);
            *h = h.wrapping_mul(0x100_0000_01b3);
        }
    }
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for name in ["static-imu", "gvi-1", "random-flight-3min"] {
        let g = generate(&builtin(name), 1).expect("generates");
        for (t, s) in g.tracks.accel.samples() {
            fnv(&mut h, &t.to_le_bytes());
            s.raw.iter().for_each(|v| fnv(&mut h, &v.to_le_bytes()));
        }
        for (_, s) in g.tracks.gyro.samples() {
            fnv(&mut h, &s.temp.to_le_bytes());
            s.rate.iter().for_each(|v| fnv(&mut h, &v.to_le_bytes()));
        }
        for (_, s) in g.tracks.mag.samples() {
            s.raw.iter().for_each(|v| fnv(&mut h, &v.to_le_bytes()));
        }
        for (_, s) in g.tracks.baro.samples() {
            fnv(&mut h, &s.adc_t.to_le_bytes());
            fnv(&mut h, &s.adc_p.to_le_bytes());
        }
        for (_, s) in g.tracks.lidar.samples() {
            fnv(&mut h, &s.distance_cm.to_le_bytes());
        }
        for s in &g.truth {
            for v in s.pos.iter().chain(&s.vel).chain(&s.att).chain(&s.acc).chain(&s.range_m) {
                fnv(&mut h, &v.to_bits().to_le_bytes());
            }
        }
    }
    println!("fingerprint {h:#018x}");
    assert_eq!(h, PINNED, "the generator's output changed (fingerprint {h:#018x})");
}

const PINNED: u64 = 0x6834_f9f2_4553_badc;
