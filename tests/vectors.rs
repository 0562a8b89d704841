//! The committed vectors are exactly what the generator makes: each file in
//! vectors/ is regenerated from its scenario and seed (vectors/README.md)
//! and compared byte for byte.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_vectors::{generate::generate, mcap_format, scenario};
use std::path::Path;

#[test]
fn every_committed_vector_regenerates_byte_identical() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("vectors");
    let mut checked = 0;
    for (name, _) in scenario::builtin() {
        let path = dir.join(format!("{name}.mcap"));
        let committed = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let s = scenario::find(name).unwrap();
        let bytes = mcap_format::synthetic_bytes(&generate(&s, 1).unwrap()).unwrap();
        assert!(
            bytes == committed,
            "{} differs from `hil gen {name} --seed 1`: regenerate it (vectors/README.md)",
            path.display()
        );
        // And it reads back as the same vector, channels described by schemas.
        let v = mcap_format::read_bytes(&committed, &path).unwrap();
        assert_eq!(v.meta.seed, Some(1));
        assert_eq!(v.meta.scenario.as_ref().and_then(|s| s["name"].as_str()), Some(*name));
        assert!(!v.truth.is_empty());
        checked += 1;
    }
    assert_eq!(checked, 10);
    // Nothing in vectors/ that the README does not account for.
    let files = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "mcap"))
        .count();
    assert_eq!(files, checked);
}
