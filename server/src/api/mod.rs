//! The HTTP API under `/api` and the dashboard's static files. [`app`]
//! builds the router; tests drive it with `tower::ServiceExt::oneshot`.

pub mod accounts;
pub mod audit;
pub mod error;
pub mod export;
pub mod guard;
pub mod live;
pub mod page;
pub mod records;
pub mod serve;
pub mod station;

use std::path::PathBuf;

use axum::extract::{DefaultBodyLimit, State};
use axum::http::StatusCode;
use axum::routing::get;
use axum::{Json, Router};
use serde_json::{json, Value};
use tokio::sync::watch;
use tower_http::services::ServeDir;

use crate::records::store::Store;
use crate::station::HubHandle;
use error::ApiError;

#[derive(Clone)]
pub struct AppState {
    /// This server's stations (at least one), by id from 1.
    pub stations: std::sync::Arc<Vec<station::Station>>,
    pub store: Store,
    /// Folders whose entries are candidate ports (the simulator's links).
    pub port_dirs: Vec<PathBuf>,
    pub shutdown: watch::Receiver<bool>,
    pub auth: crate::auth::Auth,
    /// The `Host` values this server answers to (`host:port`, lower case);
    /// empty: any (in-process tests). A page on another name that resolves
    /// here (DNS rebinding) is refused.
    pub hosts: std::sync::Arc<Vec<String>>,
    /// Open live views per account (see [`live::MAX_PER_USER`]).
    pub live_views: live::Counts,
}

impl AppState {
    /// One station ("Station 1") on `hub`, default login lifetimes, not
    /// behind a proxy.
    pub fn new(hub: HubHandle, store: Store, port_dirs: Vec<PathBuf>, shutdown: watch::Receiver<bool>) -> AppState {
        let one = station::Station { id: 1, name: "Station 1".into(), hub };
        AppState::with_stations(vec![one], store, port_dirs, shutdown)
    }

    /// These stations (ids from 1, in order).
    pub fn with_stations(
        stations: Vec<station::Station>,
        store: Store,
        port_dirs: Vec<PathBuf>,
        shutdown: watch::Receiver<bool>,
    ) -> AppState {
        assert!(!stations.is_empty(), "a server has at least one station");
        AppState {
            stations: std::sync::Arc::new(stations),
            store,
            port_dirs,
            shutdown,
            auth: crate::auth::Auth::default(),
            hosts: Default::default(),
            live_views: Default::default(),
        }
    }
}

impl AppState {
    /// The station of this id.
    pub fn station(&self, id: u32) -> Option<&station::Station> {
        self.stations.iter().find(|s| s.id == id)
    }

    /// The sessions this server's stations are recording now.
    pub fn recording_now(&self) -> Vec<i64> {
        self.stations.iter().filter_map(|s| s.hub.snapshot.borrow().recording.as_ref().map(|r| r.session_id)).collect()
    }
}

/// What every response says to the browser: run only this server's own
/// scripts and styles, in no frame, never guess a type, send no referrer.
const CSP: &str = "default-src 'self'; frame-ancestors 'none'; object-src 'none'; base-uri 'none'; form-action 'self'";

/// Largest request body: the API takes small JSON documents only.
pub const MAX_BODY: usize = 64 * 1024;

#[derive(utoipa::OpenApi)]
#[openapi(
    info(title = "Gonio API", description = "Devices, live joint angles, recording, patients and sessions of the Gonio wearable goniometer."),
    tags(
        (name = "devices", description = "Serial devices: IMU boards and the encoder"),
        (name = "acquisition", description = "The thesis' buttons: calibrations, frequency, start, stop"),
        (name = "records", description = "Patients, sessions, results, exports"),
        (name = "system", description = "Health and the live feed"),
        (name = "accounts", description = "Login, first-run setup, accounts, API tokens, the audit log"),
    ),
    modifiers(&Security),
    security(("session" = []), ("token" = []))
)]
struct ApiDoc;

/// Both ways in: the login cookie and a personal API token.
struct Security;

impl utoipa::Modify for Security {
    fn modify(&self, doc: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{ApiKey, ApiKeyValue, HttpAuthScheme, HttpBuilder, SecurityScheme};
        let c = doc.components.get_or_insert_with(Default::default);
        c.add_security_scheme("session", SecurityScheme::ApiKey(ApiKey::Cookie(ApiKeyValue::new(crate::auth::COOKIE))));
        c.add_security_scheme(
            "token",
            SecurityScheme::Http(
                HttpBuilder::new()
                    .scheme(HttpAuthScheme::Bearer)
                    .description(Some("A personal API token (read-only)"))
                    .build(),
            ),
        );
    }
}

/// The router and its OpenAPI document, built from the same annotations:
/// a route cannot exist without appearing in the document.
pub fn routes() -> (Router<AppState>, utoipa::openapi::OpenApi) {
    use utoipa::OpenApi;
    use utoipa_axum::router::OpenApiRouter;
    use utoipa_axum::routes;
    let api = OpenApiRouter::<AppState>::with_openapi(ApiDoc::openapi())
        .routes(routes!(health))
        .routes(routes!(accounts::login))
        .routes(routes!(accounts::logout))
        .routes(routes!(accounts::setup_state, accounts::setup))
        .routes(routes!(accounts::me))
        .routes(routes!(accounts::change_password))
        .routes(routes!(accounts::list_users, accounts::create_user))
        .routes(routes!(accounts::update_user))
        .routes(routes!(accounts::unlock_user))
        .routes(routes!(accounts::list_tokens, accounts::create_token))
        .routes(routes!(accounts::delete_token))
        .routes(routes!(audit::list))
        .routes(routes!(definitions))
        .routes(routes!(ports))
        .routes(routes!(station::list))
        .routes(routes!(station::devices, station::connect))
        .routes(routes!(station::disconnect))
        .routes(routes!(station::set_role))
        .routes(routes!(station::gyro_calibration))
        .routes(routes!(station::acquisition))
        .routes(routes!(station::algorithm))
        .routes(routes!(station::method))
        .routes(routes!(station::frequency))
        .routes(routes!(station::relative_calibration))
        .routes(routes!(station::reset_calibration))
        .routes(routes!(station::start))
        .routes(routes!(station::stop))
        .routes(routes!(live::live))
        .routes(routes!(records::list_patients, records::create_patient))
        .routes(routes!(records::get_patient, records::update_patient, records::delete_patient))
        .routes(routes!(records::list_sessions, records::create_session))
        .routes(routes!(records::get_session, records::update_session, records::delete_session))
        .routes(routes!(records::results))
        .routes(routes!(records::validate))
        .routes(routes!(records::summary))
        .routes(routes!(records::assessment))
        .routes(routes!(records::progress))
        .routes(routes!(records::session_report))
        .routes(routes!(records::patient_report))
        .routes(routes!(export::export));
    let (router, mut doc) = OpenApiRouter::new().nest("/api", api).split_for_parts();
    doc.paths.paths.insert(
        "/api/openapi.json".into(),
        utoipa::openapi::path::PathItem::new(
            utoipa::openapi::HttpMethod::Get,
            utoipa::openapi::path::OperationBuilder::new()
                .summary(Some("This document"))
                .tag("system")
                .response("200", utoipa::openapi::Response::new("The OpenAPI 3 document")),
        ),
    );
    (router, doc)
}

pub fn app(state: AppState, web_dir: Option<PathBuf>) -> Router {
    let (router, mut doc) = routes();
    document_common_responses(&mut doc);
    let doc = std::sync::Arc::new(doc);
    let router = router
        .route(
            "/api/openapi.json",
            get(move || {
                let d = doc.clone();
                async move { Json(d.as_ref().clone()) }
            }),
        )
        .route("/api/{*rest}", axum::routing::any(|| async { ApiError::not_found("no such API route") }))
        .method_not_allowed_fallback(|| async {
            ApiError::new(StatusCode::METHOD_NOT_ALLOWED, "method not allowed on this route")
        })
        .layer(axum::middleware::from_fn_with_state(state.clone(), guard::guard))
        .layer(DefaultBodyLimit::max(MAX_BODY))
        .layer(axum::middleware::from_fn(body_limit_up_front))
        .with_state(state.clone());
    let router = match web_dir {
        // Browsers ask for /favicon.ico whatever the page declares.
        Some(dir) => router
            .route("/favicon.ico", axum::routing::get(|| async { axum::response::Redirect::permanent("/favicon.svg") }))
            .fallback_service(ServeDir::new(dir)),
        None => router,
    };
    use axum::http::{header, HeaderValue};
    use tower_http::set_header::SetResponseHeaderLayer;
    // Outermost: every answer, the dashboard's files, the guard's refusals
    // and the fallbacks included, carries the headers and passed the Host check.
    router
        .layer(axum::middleware::from_fn(answer_in_time))
        .layer(axum::middleware::from_fn(no_store_for_api))
        .layer(SetResponseHeaderLayer::overriding(header::CONTENT_SECURITY_POLICY, HeaderValue::from_static(CSP)))
        .layer(SetResponseHeaderLayer::overriding(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff")))
        .layer(SetResponseHeaderLayer::overriding(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY")))
        .layer(SetResponseHeaderLayer::overriding(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer")))
        .layer(axum::middleware::from_fn_with_state(state, guard::known_host))
}

/// How long an answer's head may take, s: then 408.
const ANSWER_S: u64 = 30;
/// The same for a calibration or measurement, which lasts as long as asked
/// (up to 300 s, and a relative calibration's minute of waiting for the arm
/// to be still): a 30 s relative calibration, the dashboard's default, was
/// answered 408 at 30 s while the hub took the pose all the same.
const MEASURING_ANSWER_S: u64 = 300 + crate::pipeline::reference::WAIT_FOR_STILL_S as u64 + ANSWER_S;

/// The routes whose answer comes when a calibration or measurement ends.
fn measuring(path: &str) -> bool {
    ["/acquisition/relative-calibration", "/acquisition/frequency", "/devices/gyro-calibration"]
        .iter()
        .any(|end| path.starts_with("/api/stations/") && path.ends_with(end))
}

/// An answer's head in time, whatever the handler waits for (a body
/// trickling in, a locked database): then 408. Streams (the WebSocket,
/// exports) go on after their head.
async fn answer_in_time(req: axum::extract::Request, next: axum::middleware::Next) -> axum::response::Response {
    use axum::response::IntoResponse;
    let limit = if measuring(req.uri().path()) { MEASURING_ANSWER_S } else { ANSWER_S };
    match tokio::time::timeout(std::time::Duration::from_secs(limit), next.run(req)).await {
        Ok(response) => response,
        Err(_) => ApiError::new(StatusCode::REQUEST_TIMEOUT, format!("no answer within {limit} s")).into_response(),
    }
}

/// A `Content-Length` over the limit is refused before a byte of the body
/// is awaited (a client announcing 99 999 999 999 bytes and sending 12 was
/// left waiting), with the API's JSON error.
async fn body_limit_up_front(req: axum::extract::Request, next: axum::middleware::Next) -> axum::response::Response {
    use axum::response::IntoResponse;
    let announced = req
        .headers()
        .get(axum::http::header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u128>().ok());
    if announced.is_some_and(|n| n > MAX_BODY as u128) {
        return ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!("the request body is larger than {} kB", MAX_BODY / 1024),
        )
        .into_response();
    }
    next.run(req).await
}

/// Patient data and exports are never kept by a browser or a proxy.
async fn no_store_for_api(req: axum::extract::Request, next: axum::middleware::Next) -> axum::response::Response {
    let api = req.uri().path().starts_with("/api");
    let mut res = next.run(req).await;
    if api {
        res.headers_mut().insert(axum::http::header::CACHE_CONTROL, axum::http::HeaderValue::from_static("no-store"));
    }
    res
}

/// What every route may answer besides its own outcomes, said once here
/// for all of them: the open routes' empty security requirement, and the
/// guard's and the extractors' refusals.
fn document_common_responses(doc: &mut utoipa::openapi::OpenApi) {
    use utoipa::openapi::{security::SecurityRequirement, RefOr, Response};
    for (path, item) in doc.paths.paths.iter_mut() {
        let open = guard::OPEN.contains(&path.as_str());
        let ops = [(false, &mut item.get), (true, &mut item.post), (true, &mut item.put), (true, &mut item.delete)];
        for (unsafe_method, op) in ops {
            let Some(op) = op.as_mut() else { continue };
            if open {
                op.security = Some(vec![SecurityRequirement::default()]);
            }
            let has_body = op.request_body.is_some();
            let params = op.parameters.as_deref().unwrap_or_default();
            let has_params = !params.is_empty();
            let has_query = params.iter().any(|p| p.parameter_in == utoipa::openapi::path::ParameterIn::Query);
            let mut add = |code: &str, what: &str| {
                op.responses.responses.entry(code.to_string()).or_insert_with(|| RefOr::T(Response::new(what)));
            };
            if has_body || has_params {
                add(
                    "400",
                    "Malformed request: JSON syntax, a path or query parameter of the wrong type, an unknown parameter",
                );
            }
            if has_body || has_query {
                add("422", "A field or parameter out of its range");
            }
            if has_body {
                add("413", "Request body larger than 64 KiB");
                add("415", "The body is not `Content-Type: application/json`");
            }
            if !open {
                add("401", "Not logged in, login expired, or an unknown API token");
            }
            if path.starts_with("/api/stations/{station}") {
                add("404", "This server has no such station (GET /api/stations)");
            }
            if unsafe_method {
                add("403", "Cross-site request (Origin check), or made with a read-only API token");
            }
            add("503", "The database is busy; retry");
            if unsafe_method {
                add("507", "The database's disk is full");
            }
        }
    }
}

#[utoipa::path(get, path = "/health", tag = "system", responses((status = 200, description = "`{\"status\":\"ok\", \"version\", \"database\":\"ok\"}`", body = serde_json::Value), (status = 503, description = "The database does not answer: `{\"status\":\"unavailable\", \"database\": the reason}`", body = serde_json::Value)))]
async fn health(State(s): State<AppState>) -> (StatusCode, Json<Value>) {
    // A server whose database does not answer is not healthy: a monitor
    // (or a proxy's health check) must see it in the status, not only in
    // the body.
    let (status, db) = match s.store.ping().await {
        Ok(_) => (StatusCode::OK, "ok".to_string()),
        Err(e) => (StatusCode::SERVICE_UNAVAILABLE, e.to_string()),
    };
    let word = if status == StatusCode::OK { "ok" } else { "unavailable" };
    (status, Json(json!({ "status": word, "version": env!("CARGO_PKG_VERSION"), "database": db })))
}

/// The server's own definitions a client needs and must not copy: the
/// joint samples' flag bits, the streams a session stores, the vocabularies
/// of the clinical fields, the methods and algorithms, the trust limits.
#[utoipa::path(get, path = "/definitions", tag = "records", responses((status = 200, description = "Flag bits, streams, vocabularies, methods, algorithms, trust limits", body = serde_json::Value)))]
async fn definitions() -> Json<Value> {
    use crate::pipeline::joint_flags as f;
    use crate::records::store::clinical::{Movement, Sex, Side};
    Json(json!({
        "joint_flags": {
            "referenced": f::REFERENCED, "dedrifted": f::DEDRIFTED, "untrusted": f::UNTRUSTED, "still": f::STILL,
        },
        "streams": crate::records::store::Stream::ALL,
        "sides": Side::ALL.iter().map(|v| v.as_str()).collect::<Vec<_>>(),
        "sexes": Sex::ALL.iter().map(|v| v.as_str()).collect::<Vec<_>>(),
        "movements": Movement::ALL.iter().map(|v| v.as_str()).collect::<Vec<_>>(),
        "methods": crate::pipeline::METHODS,
        "algorithms": gonio_firmware::fusion::Algorithm::ALL.iter().map(|a| a.name()).collect::<Vec<_>>(),
        // `flexion`'s (the default method), and each method's own.
        "trust_deg": {
            "becomes_trusted_at_most": crate::pipeline::flexion::MAX_TRUSTED_DEG,
            "stays_trusted_up_to": crate::pipeline::flexion::LOSE_TRUST_DEG,
        },
        "trust_deg_by_method": {
            "flexion": {
                "becomes_trusted_at_most": crate::pipeline::flexion::MAX_TRUSTED_DEG,
                "stays_trusted_up_to": crate::pipeline::flexion::LOSE_TRUST_DEG,
            },
            "pronation": {
                "becomes_trusted_at_most": crate::pipeline::pronation::MAX_TRUSTED_DEG,
                "stays_trusted_up_to": crate::pipeline::pronation::LOSE_TRUST_DEG,
            },
        },
    }))
}

#[utoipa::path(get, path = "/ports", tag = "devices", responses((status = 200, description = "Candidate serial ports", body = serde_json::Value)))]
async fn ports(State(s): State<AppState>) -> Json<Value> {
    Json(json!({ "ports": crate::device::link::candidate_ports(&s.port_dirs) }))
}
