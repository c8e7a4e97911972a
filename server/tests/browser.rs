//! The dashboard in a real browser: runs the scripts in `tests/browser/`
//! (Playwright driving Debian's Chromium) against this build's
//! `gonio serve --simulate`: `dashboard.mjs`, a therapist's whole day at a
//! desktop's width, and `widths.mjs`, setup to export at 390, 768, 1024 and
//! 1440 px with every error case next to its field, `stations.mjs`, two
//! rooms of one server recording two patients at once, and
//! `pronation.mjs`, both forearms assessed in pronation–supination. They need `node`,
//! `tests/browser/node_modules` (`npm ci` there), `/usr/bin/chromium` and
//! `pdftotext` (Debian's poppler-utils, to read the printed report back);
//! without them they say so and pass locally, but fail under CI
//! (`CI=true`), where `.ci/run` installs them. Screenshots go to
//! `$SCREENSHOTS` (default `target/screenshots`).

use std::path::Path;
use std::process::Command;
use std::sync::Mutex;

/// One script at a time: each runs a simulated server and a browser, and
/// two at once on a 2-core machine slow the live angle's convergence past
/// the scripts' waits.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn run(script: &str) {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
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
        .arg(root.join("tests/browser").join(script))
        .env("GONIO_BIN", env!("CARGO_BIN_EXE_gonio"))
        .env("SCREENSHOTS", &shots)
        .env("CHROMIUM", &chromium)
        .status()
        .expect("node runs");
    assert!(status.success(), "{script} failed (output above; screenshots in {shots})");
}

#[test]
fn the_dashboard_end_to_end_in_chromium() {
    run("dashboard.mjs");
}

#[test]
fn setup_to_export_at_a_phones_a_tablets_a_laptops_and_a_desktops_width() {
    run("widths.mjs");
}

#[test]
fn two_stations_of_one_server_record_two_patients_at_once() {
    run("stations.mjs");
}

#[test]
fn pronation_and_supination_of_both_forearms_from_the_dashboard() {
    run("pronation.mjs");
}
