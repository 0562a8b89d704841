//! Writes firmware/include/poda_proto.h from the Rust layouts; with `--doc`,
//! also rewrites the generated part of docs/protocol.md (between its
//! markers) from them.
fn main() -> std::io::Result<()> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let path = root.join("firmware/include/poda_proto.h");
    std::fs::write(&path, poda_proto::c_header())?;
    eprintln!("wrote {}", path.display());
    if std::env::args().any(|a| a == "--doc") {
        let doc_path = root.join("docs/protocol.md");
        let doc = std::fs::read_to_string(&doc_path)?;
        let (begin, end) = (poda_proto::header::DOC_BEGIN, poda_proto::header::DOC_END);
        let (Some(a), Some(b)) = (doc.find(begin), doc.find(end)) else {
            return Err(std::io::Error::other(format!(
                "{}: the markers {begin:?} and {end:?} are missing",
                doc_path.display()
            )));
        };
        if b < a {
            return Err(std::io::Error::other(format!(
                "{}: the end marker comes before the begin marker",
                doc_path.display()
            )));
        }
        let new = format!("{}{begin}\n{}{end}{}", &doc[..a], poda_proto::markdown_tables(), &doc[b + end.len()..]);
        std::fs::write(&doc_path, new)?;
        eprintln!("wrote {}", doc_path.display());
    }
    Ok(())
}
