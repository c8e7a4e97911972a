//! The HTTP API under `/api` and the dashboard's static files. [`app`]
//! builds the router; tests drive it with `tower::ServiceExt::oneshot`.

pub mod error;
pub mod export;
pub mod live;
pub mod records;

use std::path::PathBuf;

use axum::extract::{DefaultBodyLimit, State};
use axum::http::StatusCode;
use axum::routing::{get, post, put};
use axum::{Json, Router};
use gonio_firmware::fusion::Algorithm;
use serde::Deserialize;
use serde_json::{json, Value};
use tokio::sync::watch;
use tower_http::services::ServeDir;

use crate::acquisition::{HubCmd, HubHandle};
use crate::store::{NewSession, Store};
use error::{ApiError, ApiResult, Body};

#[derive(Clone)]
pub struct AppState {
    pub hub: HubHandle,
    pub store: Store,
    /// Folders whose entries are candidate ports (the simulator's links).
    pub port_dirs: Vec<PathBuf>,
    pub shutdown: watch::Receiver<bool>,
}

/// Largest request body: the API takes small JSON documents only.
pub const MAX_BODY: usize = 64 * 1024;

pub fn app(state: AppState, web_dir: Option<PathBuf>) -> Router {
    let api = Router::new()
        .route("/health", get(health))
        .route("/ports", get(ports))
        .route("/devices", get(devices).post(connect))
        .route("/devices/disconnect", post(disconnect))
        .route("/devices/role", put(set_role))
        .route("/devices/gyro-calibration", post(gyro_calibration))
        .route("/acquisition", get(acquisition))
        .route("/acquisition/algorithm", post(algorithm))
        .route("/acquisition/method", post(method))
        .route("/acquisition/frequency", post(frequency))
        .route("/acquisition/relative-calibration", post(relative_calibration))
        .route("/acquisition/start", post(start))
        .route("/acquisition/stop", post(stop))
        .route("/live", get(live::live))
        .route("/patients", get(records::list_patients).post(records::create_patient))
        .route("/patients/{id}", get(records::get_patient).put(records::update_patient).delete(records::delete_patient))
        .route("/sessions", get(records::list_sessions).post(records::create_session))
        .route("/sessions/{id}", get(records::get_session).put(records::update_session).delete(records::delete_session))
        .route("/sessions/{id}/results", get(records::results))
        .route("/sessions/{id}/export", get(export::export))
        .fallback(|| async { ApiError::not_found("no such API route") })
        .layer(DefaultBodyLimit::max(MAX_BODY));
    let router = Router::new().nest("/api", api).with_state(state);
    match web_dir {
        Some(dir) => router.fallback_service(ServeDir::new(dir)),
        None => router,
    }
}

async fn health(State(s): State<AppState>) -> Json<Value> {
    let db = match sqlx::query("SELECT 1").execute(s.store.pool()).await {
        Ok(_) => "ok".to_string(),
        Err(e) => e.to_string(),
    };
    Json(json!({ "status": "ok", "version": env!("CARGO_PKG_VERSION"), "database": db }))
}

async fn ports(State(s): State<AppState>) -> Json<Value> {
    Json(json!({ "ports": crate::device::link::candidate_ports(&s.port_dirs) }))
}

async fn devices(State(s): State<AppState>) -> Json<Value> {
    Json(json!({ "devices": s.hub.snapshot.borrow().devices }))
}

#[derive(Deserialize)]
struct PortReq {
    port: String,
}

async fn connect(State(s): State<AppState>, Body(r): Body<PortReq>) -> ApiResult<(StatusCode, Json<Value>)> {
    if r.port.is_empty() {
        return Err(ApiError::unprocessable("`port` must name a serial port"));
    }
    let port = r.port.clone();
    s.hub.call(|reply| HubCmd::Connect { port, reply }).await.map_err(ApiError::conflict)?;
    Ok((StatusCode::CREATED, Json(json!({ "port": r.port, "state": "connecting" }))))
}

async fn disconnect(State(s): State<AppState>, Body(r): Body<PortReq>) -> ApiResult<Json<Value>> {
    s.hub.call(|reply| HubCmd::Disconnect { port: r.port, reply }).await.map_err(ApiError::not_found)?;
    Ok(Json(json!({ "disconnected": true })))
}

#[derive(Deserialize)]
struct RoleReq {
    port: String,
    role: String,
}

async fn set_role(State(s): State<AppState>, Body(r): Body<RoleReq>) -> ApiResult<Json<Value>> {
    let role = r.role.clone();
    s.hub.call(|reply| HubCmd::SetRole { port: r.port, role, reply }).await.map_err(|e| {
        if e.contains("not connected") {
            ApiError::not_found(e)
        } else {
            ApiError::unprocessable(e)
        }
    })?;
    Ok(Json(json!({ "role": r.role })))
}

#[derive(Deserialize)]
struct GyroReq {
    port: String,
    #[serde(default)]
    samples: Option<u16>,
}

async fn gyro_calibration(State(s): State<AppState>, Body(r): Body<GyroReq>) -> ApiResult<Json<Value>> {
    let samples = r.samples.unwrap_or(gonio_firmware::calibration::gyro::DEFAULT_SAMPLES);
    if samples < 50 {
        return Err(ApiError::unprocessable("`samples` must be at least 50"));
    }
    let v = s.hub.call(|reply| HubCmd::GyroCalibration { port: r.port, samples, reply }).await.map_err(|e| {
        if e.contains("not connected") {
            ApiError::not_found(e)
        } else {
            ApiError::device(e)
        }
    })?;
    Ok(Json(v))
}

async fn acquisition(State(s): State<AppState>) -> Json<Value> {
    Json(json!(*s.hub.snapshot.borrow()))
}

#[derive(Deserialize)]
struct AlgorithmReq {
    algorithm: String,
    #[serde(default)]
    params: std::collections::BTreeMap<String, f32>,
}

async fn algorithm(State(s): State<AppState>, Body(r): Body<AlgorithmReq>) -> ApiResult<Json<Value>> {
    let algorithm = Algorithm::from_name(&r.algorithm).ok_or_else(|| {
        ApiError::unprocessable(format!("unknown algorithm `{}` (madgwick, complementary, ekf, gonio)", r.algorithm))
    })?;
    let settings: Vec<String> = r.params.iter().map(|(k, v)| format!("{k}={v}")).collect();
    let params = crate::offline::fuse::parse_params(algorithm, &settings).map_err(ApiError::unprocessable)?;
    let v = s.hub.call(|reply| HubCmd::SelectAlgorithm { algorithm, params, reply }).await.map_err(ApiError::device)?;
    Ok(Json(v))
}

#[derive(Deserialize)]
struct MethodReq {
    method: String,
}

async fn method(State(s): State<AppState>, Body(r): Body<MethodReq>) -> ApiResult<Json<Value>> {
    let m = r.method.clone();
    s.hub.call(|reply| HubCmd::SetMethod { method: m, reply }).await.map_err(ApiError::unprocessable)?;
    Ok(Json(json!({ "method": r.method })))
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct SecondsReq {
    seconds: Option<f64>,
}

fn seconds(r: &SecondsReq, default: f64) -> ApiResult<f64> {
    let s = r.seconds.unwrap_or(default);
    if !(0.5..=300.0).contains(&s) {
        return Err(ApiError::unprocessable("`seconds` must be between 0.5 and 300"));
    }
    Ok(s)
}

async fn frequency(State(s): State<AppState>, Body(r): Body<SecondsReq>) -> ApiResult<Json<Value>> {
    let seconds = seconds(&r, 5.0)?;
    let v = s.hub.call(|reply| HubCmd::MeasureFrequency { seconds, reply }).await.map_err(ApiError::conflict)?;
    Ok(Json(v))
}

async fn relative_calibration(State(s): State<AppState>, Body(r): Body<SecondsReq>) -> ApiResult<Json<Value>> {
    let seconds = seconds(&r, 30.0)?;
    let v =
        s.hub.call(|reply| HubCmd::RelativeCalibration { seconds, reply }).await.map_err(ApiError::unprocessable)?;
    Ok(Json(v))
}

async fn start(State(s): State<AppState>, Body(r): Body<NewSession>) -> ApiResult<(StatusCode, Json<Value>)> {
    let v = s.hub.call(|reply| HubCmd::StartRecording { session: r, reply }).await.map_err(ApiError::conflict)?;
    Ok((StatusCode::CREATED, Json(v)))
}

async fn stop(State(s): State<AppState>) -> ApiResult<Json<Value>> {
    let v = s.hub.call(|reply| HubCmd::StopRecording { reply }).await.map_err(ApiError::conflict)?;
    Ok(Json(v))
}
