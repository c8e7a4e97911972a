//! The dashboard in a real browser: runs `tests/browser/dashboard.mjs`
//! (Playwright driving Debian's Chromium) against this build's
//! `gonio serve --simulate`. It needs `node`, `tests/browser/node_modules`
//! (`npm ci` there), `/usr/bin/chromium` and `pdftotext` (Debian's
//! poppler-utils, to read the printed report back); without them it says so and
//! passes locally, but fails under CI (`CI=true`), where `.ci/run` installs
//! them. Screenshots go to `$SCREENSHOTS` (default `target/screenshots`).

use std::path::Path;
use std::process::Command;

#[test]
fn the_dashboard_end_to_end_in_chromium() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let script = root.join("tests/browser/dashboard.mjs");
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    let missing: Vec<&str> = [
        (Command::new("node").arg("--version").output().is_err(), "node"),
        (!root.join("tests/browser/node_modules/playwright-core").exists(), "tests/browser/node_modules (npm ci)"),
        (!Path::new(&chromium).exists(), "chromium"),
        (Command::new("pdftotext").arg("-v").output().is_err(), "pdftotext (poppler-utils)"),
    ]
    .into_iter()
    .filter_map(|(m, what)| m.then_some(what))
    .collect();
    if !missing.is_empty() {
        assert!(std::env::var("CI").is_err(), "browser tests cannot run under CI without: {}", missing.join(", "));
        eprintln!("SKIPPED the browser tests: missing {} (see .ci/run)", missing.join(", "));
        return;
    }
    let shots = std::env::var("SCREENSHOTS").unwrap_or_else(|_| root.join("target/screenshots").display().to_string());
    let status = Command::new("node")
        .arg(&script)
        .env("GONIO_BIN", env!("CARGO_BIN_EXE_gonio"))
        .env("SCREENSHOTS", &shots)
        .env("CHROMIUM", &chromium)
        .status()
        .expect("node runs");
    assert!(status.success(), "the browser tests failed (output above; screenshots in {shots})");
}
