//! Writes firmware/include/poda_proto.h from the Rust layouts, and prints
//! the field tables for docs/protocol.md.
fn main() -> std::io::Result<()> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../firmware/include/poda_proto.h");
    std::fs::write(&path, poda_proto::c_header())?;
    eprintln!("wrote {}", path.display());
    if std::env::args().any(|a| a == "--doc") {
        print!("{}", poda_proto::markdown_tables());
    }
    Ok(())
}
