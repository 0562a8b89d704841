//! A scenario's `[[faults]]`: sensor faults `hil run` puts on the bus when
//! it runs the vector (docs/faults.md). The entries are
//! [`poda_devices::FaultEntry`]s, validated by the one spec parser the
//! command line's `--fault` uses too ([`poda_devices::fault_spec`]), and
//! stored with the rest of the scenario in a vector's metadata, so the
//! vector replays with its faults.
//!
//! ```toml
//! [[faults]]
//! device = "lidar_lite_v3"
//! kind = "busy"
//! start_s = 30.0
//! end_s = 40.0
//!
//! [[faults]]
//! device = "adxl345"
//! kind = "noise"
//! start_s = 10.0
//! end_s = 12.0
//! sigma = 2.0
//! ```

use poda_devices::fault_spec::{specs_of, FaultSpecError};
use poda_devices::FaultEntry;

/// Checks the entries of a scenario `length_s` long; an error's field is
/// `faults[INDEX].FIELD`.
pub fn validate(entries: &[FaultEntry], length_s: f64) -> Result<(), FaultSpecError> {
    specs_of(entries)?;
    for (i, e) in entries.iter().enumerate() {
        if e.start_s >= length_s {
            return Err(FaultSpecError {
                field: format!("faults[{i}].start_s"),
                message: format!("{} s is not before the scenario's end, {length_s} s", e.start_s),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::scenario::{Scenario, ScenarioError};

    const BASE: &str = "name = \"f\"\nduration_s = 20.0\n[mission.landing]\nstations_m = [1.0, 0.5]\n";

    fn parse(faults: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_toml_str(&format!("{BASE}{faults}"), "my.toml")
    }

    #[test]
    fn faults_parse_and_survive_the_metadata() {
        let s = parse(
            "[[faults]]\ndevice = \"lidar_lite_v3\"\nkind = \"busy\"\nstart_s = 3.0\nend_s = 4.0\n\
             [[faults]]\ndevice = \"adxl345\"\nkind = \"noise\"\nstart_s = 10\nsigma = 2.0\n",
        )
        .expect("valid faults");
        assert_eq!(s.faults.len(), 2);
        assert_eq!(s.faults[1].sigma, Some(2.0));
        let json = serde_json::to_value(&s).expect("serialises");
        let back: Scenario = serde_json::from_value(json.clone()).expect("parses back");
        assert_eq!(back, s);
        let specs = poda_devices::fault_spec::specs_of(&back.faults).expect("valid");
        assert_eq!(specs[0].to_string(), "lidar_lite_v3:busy@3..4");
        // No faults: nothing in the metadata (vectors without faults unchanged).
        let plain = parse("").expect("valid");
        assert!(serde_json::to_value(&plain).expect("serialises").get("faults").is_none());
    }

    fn bad(faults: &str, says: &str) {
        let e = parse(faults).expect_err("invalid").to_string();
        assert!(e.starts_with("my.toml: "), "{e}");
        assert!(e.contains(says), "{e}");
    }

    #[test]
    fn errors_name_the_file_the_entry_and_the_field() {
        let entry =
            |rest: &str| format!("[[faults]]\ndevice = \"lidar_lite_v3\"\nkind = \"busy\"\nstart_s = 3.0\n{rest}");
        let two = |rest: &str| format!("{}{}", entry(""), entry(rest));
        bad(&two("end_s = 2.0\n"), "faults[1].end_s: the end, 2 s, is not after the start, 3 s");
        bad(&entry("sigma = 1.0\n"), "faults[0].sigma: unknown parameter \"sigma\" for a busy fault");
        bad(&entry("").replace("lidar_lite_v3", "lidar"), "faults[0].device: unknown device \"lidar\"");
        bad(
            &entry("").replace("busy", "saturate"),
            "faults[0].kind: unknown fault kind \"saturate\" for lidar_lite_v3",
        );
        bad(&entry("").replace("3.0", "25.0"), "faults[0].start_s: 25 s is not before the scenario's end, 20 s");
        bad(&entry("colour = 1\n"), "unknown field `colour`");
    }
}
