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
    let (begin, end) = (poda_proto::header::DOC_BEGIN, poda_proto::header::DOC_END);
    let a = doc.find(begin).expect("docs/protocol.md has the generated part's begin marker") + begin.len();
    let b = doc.find(end).expect("docs/protocol.md has the generated part's end marker");
    assert!(
        doc[a..b].trim_start_matches('\n') == poda_proto::markdown_tables(),
        "docs/protocol.md generated part is stale: regenerate with `cargo run -p poda-proto --example gen_header -- --doc`"
    );
}

#[test]
fn protocol_doc_covers_every_frame_command_and_table() {
    let gen = poda_proto::markdown_tables();
    for l in poda_proto::LAYOUTS {
        assert!(gen.contains(&poda_proto::header::heading(l.name, l.type_byte, l.size)), "{}", l.name);
    }
    assert!(gen.contains(&poda_proto::header::heading("SetConfig", poda_proto::SET_CONFIG, poda_proto::Config::SIZE)));
    assert!(gen.contains(&format!("Protocol version: **{}**", poda_proto::PROTO_VERSION)));
    for (ty, name, _, _) in poda_proto::COMMANDS {
        assert!(gen.contains(&format!("| 0x{ty:02X} | {name} |")), "command {name}");
    }
    let tables: [&[(&str, u8, &str)]; 5] = [
        &poda_proto::status::TABLE,
        &poda_proto::est::TABLE,
        &poda_proto::config_source::TABLE,
        &poda_proto::profile::TABLE,
        &poda_proto::reset_cause::TABLE,
    ];
    for t in tables {
        for (name, v, _) in t {
            assert!(gen.contains(&format!("| {name} | 0x{v:02X} |")), "{name}");
        }
    }
    for (i, name) in poda_proto::dev::NAMES.iter().enumerate() {
        assert!(gen.contains(&format!("| {i} | 0x{:02X} | {name} |", 1u8 << i)), "{name}");
    }
    // Every command the firmware accepts is documented with its answer.
    let types: Vec<u8> = poda_proto::COMMANDS.iter().map(|c| c.0).collect();
    let host_layouts = poda_proto::LAYOUTS.iter().filter(|l| l.type_byte & 0x80 != 0).map(|l| l.type_byte);
    for t in host_layouts.chain([poda_proto::SET_CONFIG]) {
        assert!(types.contains(&t), "command 0x{t:02X} has no entry in COMMANDS");
    }
}

#[test]
fn wire_max_is_what_cobs_gives_for_a_body_without_zeros() {
    for l in poda_proto::LAYOUTS {
        let mut raw = vec![l.type_byte];
        raw.extend(std::iter::repeat_n(0x55u8, l.size));
        raw.extend([0x55, 0x55]);
        let enc = poda_proto::cobs::encode(&raw);
        assert_eq!(enc.len() + 1, poda_proto::header::wire_max(l.size), "{}", l.name);
    }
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
