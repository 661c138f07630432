//! Test support: a generated section of a document kept equal to the code.

/// Checks that `docs/<doc>` holds `want` between `<!-- <marker>:begin -->` and
/// `<!-- <marker>:end -->`; with `RIG_UPDATE_DOCS` set, rewrites that section instead. `test` names
/// the test to rerun in the failure message.
pub(crate) fn check_generated_section(doc: &str, marker: &str, want: &str, test: &str) {
    let doc_path = format!("{}/../docs/{doc}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&doc_path).unwrap_or_default();
    let begin = format!("<!-- {marker}:begin -->\n");
    let end = format!("<!-- {marker}:end -->");
    let inside = text
        .split_once(begin.as_str())
        .and_then(|(_, rest)| rest.split_once(end.as_str()))
        .map(|(mid, _)| mid.to_string());
    if inside.as_deref() != Some(want) && std::env::var_os("RIG_UPDATE_DOCS").is_some() {
        let (head, tail) = match text.split_once(begin.as_str()) {
            Some((h, rest)) => (
                h.to_string(),
                rest.split_once(end.as_str())
                    .map_or(String::new(), |(_, t)| t.to_string()),
            ),
            None => (text.clone(), "\n".to_string()),
        };
        std::fs::write(&doc_path, format!("{head}{begin}{want}{end}{tail}"))
            .unwrap_or_else(|e| panic!("writing docs/{doc}: {e}"));
        return;
    }
    assert_eq!(
        inside.as_deref(),
        Some(want),
        "docs/{doc} is out of date: RIG_UPDATE_DOCS=1 cargo test --release --workspace --all-features --lib {test}"
    );
}
