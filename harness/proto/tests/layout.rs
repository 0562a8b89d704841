//! The C header and the protocol doc are generated from the Rust layouts:
//! these tests fail when either drifts.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

fn repo(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

#[test]
fn committed_c_header_matches_the_rust_layouts() {
    let committed =
        std::fs::read_to_string(repo("firmware/include/poda_proto.h")).expect("firmware/include/poda_proto.h");
    assert!(
        committed == poda_proto::c_header(),
        "firmware/include/poda_proto.h is stale: run `cargo run -p poda-proto --example gen_header`"
    );
}

#[test]
fn protocol_doc_has_the_current_tables() {
    let doc = std::fs::read_to_string(repo("docs/protocol.md")).expect("docs/protocol.md");
    assert!(
        doc.contains(&poda_proto::markdown_tables()),
        "docs/protocol.md field tables are stale: regenerate with `cargo run -p poda-proto --example gen_header -- --doc`"
    );
}

#[test]
fn offsets_are_contiguous_and_sizes_add_up() {
    for l in poda_proto::LAYOUTS {
        let mut at = 0;
        for f in l.fields {
            assert_eq!(f.offset, at, "{}.{}", l.name, f.name);
            at += f.size;
        }
        assert_eq!(at, l.size, "{}", l.name);
    }
}

#[test]
fn json_schemas_are_json_and_name_every_field() {
    for l in poda_proto::LAYOUTS {
        let v: serde_json::Value = serde_json::from_str(&poda_proto::json_schema(l)).expect("valid JSON");
        let props = v["properties"].as_object().expect("properties");
        assert_eq!(props.len(), l.fields.len(), "{}", l.name);
        for f in l.fields {
            assert!(props.contains_key(f.name), "{}.{}", l.name, f.name);
        }
    }
}
