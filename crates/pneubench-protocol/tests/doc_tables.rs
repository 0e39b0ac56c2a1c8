//! The tables of `docs/PROTOCOL.md` are the ones the definitions generate. After a change to
//! the definitions, `PNEUBENCH_BLESS=1 cargo test -p pneubench-protocol --test doc_tables`
//! rewrites them in place.

use pneubench_protocol::namespace::DOC_SECTIONS;

fn generated(name: &str, write: fn(&mut dyn std::fmt::Write) -> std::fmt::Result) -> String {
    let mut text = String::new();
    write(&mut text).unwrap();
    format!("<!-- generated: {name} -->\n{text}<!-- end: {name} -->")
}

#[test]
fn doc_tables_match_the_definitions() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/PROTOCOL.md");
    let mut doc = std::fs::read_to_string(&path).unwrap();
    let bless = std::env::var_os("PNEUBENCH_BLESS").is_some();
    for (name, write) in DOC_SECTIONS {
        let (open, close) = (
            format!("<!-- generated: {name} -->"),
            format!("<!-- end: {name} -->"),
        );
        let start = doc
            .find(&open)
            .unwrap_or_else(|| panic!("docs/PROTOCOL.md has no `{open}`"));
        let end = doc[start..]
            .find(&close)
            .map(|i| start + i + close.len())
            .unwrap_or_else(|| panic!("docs/PROTOCOL.md has no `{close}`"));
        let want = generated(name, write);
        if bless {
            doc.replace_range(start..end, &want);
        } else {
            assert_eq!(
                doc[start..end],
                want,
                "the `{name}` table of docs/PROTOCOL.md is out of date: rerun with PNEUBENCH_BLESS=1"
            );
        }
    }
    if bless {
        std::fs::write(&path, doc).unwrap();
    }
}
