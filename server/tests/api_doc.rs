//! docs/api.md lists every operation of the OpenAPI document the server
//! generates from its handlers (and nothing that is not there), so the
//! page a reader finds cannot fall behind the code.

use std::collections::BTreeSet;

/// `(METHOD, /api/path)` of every backticked `GET/POST /api/…` in the page.
fn listed(page: &str) -> BTreeSet<(String, String)> {
    let mut out = BTreeSet::new();
    for span in page.split('`').skip(1).step_by(2) {
        let mut words = span.split_whitespace();
        let (Some(methods), Some(path)) = (words.next(), words.next()) else { continue };
        if !path.starts_with("/api") || !methods.chars().all(|c| c.is_ascii_uppercase() || c == '/') {
            continue;
        }
        let path = path.split('?').next().unwrap_or(path);
        for m in methods.split('/') {
            out.insert((m.to_string(), path.to_string()));
        }
    }
    out
}

#[test]
fn the_api_page_lists_every_operation_of_the_openapi_document() {
    let (_, doc) = gonio::api::routes();
    let mut documented = BTreeSet::new();
    for (path, item) in &doc.paths.paths {
        let ops = [
            ("GET", &item.get),
            ("POST", &item.post),
            ("PUT", &item.put),
            ("DELETE", &item.delete),
            ("PATCH", &item.patch),
        ];
        for (m, op) in ops {
            if op.is_some() {
                documented.insert((m.to_string(), path.clone()));
            }
        }
    }
    assert!(documented.len() > 30, "{} operations", documented.len());
    let page = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/api.md")).unwrap();
    let listed = listed(&page);
    let missing: Vec<_> = documented.difference(&listed).collect();
    let extra: Vec<_> = listed.difference(&documented).collect();
    assert!(missing.is_empty(), "in the OpenAPI document, not in docs/api.md: {missing:?}");
    assert!(extra.is_empty(), "in docs/api.md, not in the OpenAPI document: {extra:?}");
}
