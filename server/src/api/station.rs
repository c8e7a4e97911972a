//! One station's routes, under `/api/stations/{station}/…`: its devices,
//! their calibration, the thesis' buttons, Start and Stop. A station is a
//! treatment room's pair of boards and encoder with its own hub
//! (`crate::station`); a server holds any number of them
//! (`gonio serve --station NAME …`, `--simulate N`), sharing accounts,
//! patients and sessions. `GET /api/stations` lists them.

use axum::extract::{FromRequestParts, State};
use axum::http::request::Parts;
use axum::http::StatusCode;
use axum::{Extension, Json};
use gonio_firmware::fusion::Algorithm;
use serde::Deserialize;
use serde_json::{json, Value};

use super::error::{ApiError, ApiResult, Body, Path};
use super::AppState;
use crate::auth::Principal;
use crate::pipeline::reference::IfMoving;
use crate::records::store::NewSession;
use crate::station::{HubCmd, HubHandle};

/// A station of this server: a name people use ("Room 2") and its hub.
#[derive(Clone)]
pub struct Station {
    /// From 1, in the order given at start-up; the API's `{station}`.
    pub id: u32,
    pub name: String,
    pub hub: HubHandle,
}

/// The station a route's `{station}` names; 404 for one this server does
/// not have.
pub struct At(pub Station);

impl FromRequestParts<AppState> for At {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, s: &AppState) -> Result<At, ApiError> {
        let Path(id) = Path::<u32>::from_request_parts(parts, s).await?;
        s.station(id).cloned().map(At).ok_or_else(|| {
            ApiError::not_found(format!("this server has no station {id} (GET /api/stations lists them)"))
        })
    }
}

#[utoipa::path(get, path = "/stations", tag = "devices", responses((status = 200, description = "This server's stations: `{items: [{id, name, recording: {session_id, patient_id}|null, devices, streaming}]}`", body = serde_json::Value)))]
pub async fn list(State(s): State<AppState>) -> Json<Value> {
    let items: Vec<Value> = s
        .stations
        .iter()
        .map(|st| {
            let snap = st.hub.snapshot.borrow();
            json!({
                "id": st.id,
                "name": st.name,
                "recording": snap.recording.as_ref().map(|r| json!({ "session_id": r.session_id })),
                "devices": snap.devices.len(),
                "streaming": snap.devices.iter().filter(|d| d.state == crate::device::DeviceState::Streaming).count(),
            })
        })
        .collect();
    Json(json!({ "items": items }))
}

#[utoipa::path(get, path = "/stations/{station}/devices", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "devices", responses((status = 200, description = "Every connected device's status", body = serde_json::Value)))]
pub(super) async fn devices(At(st): At) -> Json<Value> {
    Json(json!({ "devices": st.hub.snapshot.borrow().devices }))
}

#[derive(Deserialize, utoipa::ToSchema)]
pub(super) struct PortReq {
    #[schema(min_length = 1, max_length = 4096)]
    port: String,
}

impl PortReq {
    fn check(&self) -> ApiResult<()> {
        if self.port.is_empty() || self.port.chars().count() > 4096 {
            return Err(ApiError::unprocessable("`port` must name a serial port (a path of at most 4096 characters)"));
        }
        Ok(())
    }

    /// Only serial devices are opened: the path (or what its links lead to,
    /// as `/dev/serial/by-id/…` and the simulator's links do) must be a
    /// character device under `/dev/tty*` or `/dev/pts/`. Anything else,
    /// missing or not, gets the same answer, so the server running as root
    /// tells nobody which files exist.
    fn check_serial(&self) -> ApiResult<()> {
        use std::os::unix::fs::FileTypeExt;
        self.check()?;
        let real = std::fs::canonicalize(&self.port).ok();
        let serial = real.as_ref().is_some_and(|p| {
            let s = p.to_string_lossy();
            (s.starts_with("/dev/tty") || s.starts_with("/dev/pts/"))
                && std::fs::metadata(p).is_ok_and(|m| m.file_type().is_char_device())
        });
        if serial {
            Ok(())
        } else {
            Err(ApiError::unprocessable(format!(
                "`{}` is not a serial port on this computer (plug the board in, or pick one from GET /api/ports)",
                crate::records::store::accounts::audit_text(&self.port)
            )))
        }
    }
}

#[utoipa::path(post, path = "/stations/{station}/devices", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "devices", request_body = PortReq, responses((status = 201, description = "Connecting", body = serde_json::Value), (status = 409, description = "Already connected, or as many devices connected as a server takes", body = super::error::ErrorBody), (status = 422, description = "Not a serial port on this computer", body = super::error::ErrorBody)))]
pub(super) async fn connect(At(st): At, Body(r): Body<PortReq>) -> ApiResult<(StatusCode, Json<Value>)> {
    r.check_serial()?;
    let port = r.port.clone();
    st.hub.call(|reply| HubCmd::Connect { port, reply }).await?;
    Ok((StatusCode::CREATED, Json(json!({ "port": r.port, "state": "connecting" }))))
}

#[utoipa::path(post, path = "/stations/{station}/devices/disconnect", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "devices", request_body = PortReq, responses((status = 200, description = "Disconnected", body = serde_json::Value), (status = 404, description = "Not connected", body = super::error::ErrorBody)))]
pub(super) async fn disconnect(At(st): At, Body(r): Body<PortReq>) -> ApiResult<Json<Value>> {
    r.check()?;
    st.hub.call(|reply| HubCmd::Disconnect { port: r.port, reply }).await?;
    Ok(Json(json!({ "disconnected": true })))
}

#[derive(Deserialize, utoipa::ToSchema)]
pub(super) struct RoleReq {
    port: String,
    #[schema(pattern = "^(upper_arm|forearm|encoder)$")]
    role: String,
}

#[utoipa::path(put, path = "/stations/{station}/devices/role", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "devices", request_body = RoleReq, responses((status = 200, description = "Role set", body = serde_json::Value), (status = 404, description = "Not connected", body = super::error::ErrorBody), (status = 422, description = "Unknown role", body = super::error::ErrorBody)))]
pub(super) async fn set_role(At(st): At, Body(r): Body<RoleReq>) -> ApiResult<Json<Value>> {
    let role = crate::station::devices::parse_role(&r.role)?;
    st.hub.call(|reply| HubCmd::SetRole { port: r.port, role, reply }).await?;
    Ok(Json(json!({ "role": r.role })))
}

#[derive(Deserialize, utoipa::ToSchema)]
pub(super) struct GyroReq {
    port: String,
    #[serde(default)]
    #[schema(minimum = 50)]
    samples: Option<u16>,
}

#[utoipa::path(post, path = "/stations/{station}/devices/gyro-calibration", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "acquisition", request_body = GyroReq, responses((status = 200, description = "The calibration's result (status ok, moved, bias_out_of_range, aborted; bias; std)", body = serde_json::Value), (status = 404, description = "Not connected", body = super::error::ErrorBody), (status = 409, description = "A gyroscope calibration is already running on it", body = super::error::ErrorBody), (status = 422, description = "Not an IMU board, or too few samples", body = super::error::ErrorBody), (status = 502, description = "The board did not answer", body = super::error::ErrorBody)))]
pub(super) async fn gyro_calibration(At(st): At, Body(r): Body<GyroReq>) -> ApiResult<Json<Value>> {
    let samples = r.samples.unwrap_or(gonio_firmware::calibration::gyro::DEFAULT_SAMPLES);
    if samples < 50 {
        return Err(ApiError::unprocessable("`samples` must be at least 50"));
    }
    let v = st.hub.call(|reply| HubCmd::GyroCalibration { port: r.port, samples, reply }).await?;
    Ok(Json(v))
}

#[utoipa::path(get, path = "/stations/{station}/acquisition", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "acquisition", responses((status = 200, description = "Devices, algorithm, method, reference, recording", body = serde_json::Value)))]
pub(super) async fn acquisition(At(st): At) -> Json<Value> {
    Json(json!(*st.hub.snapshot.borrow()))
}

#[derive(Deserialize, utoipa::ToSchema)]
pub(super) struct AlgorithmReq {
    #[schema(pattern = "^(madgwick|complementary|ekf|gonio)$")]
    algorithm: String,
    #[serde(default)]
    params: std::collections::BTreeMap<String, f32>,
}

#[utoipa::path(post, path = "/stations/{station}/acquisition/algorithm", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "acquisition", request_body = AlgorithmReq, responses((status = 200, description = "Selected on every board", body = serde_json::Value), (status = 422, description = "Unknown algorithm or parameter", body = super::error::ErrorBody), (status = 502, description = "A board refused", body = super::error::ErrorBody)))]
pub(super) async fn algorithm(At(st): At, Body(r): Body<AlgorithmReq>) -> ApiResult<Json<Value>> {
    let algorithm = Algorithm::from_name(&r.algorithm).ok_or_else(|| {
        ApiError::unprocessable(format!("unknown algorithm `{}` (madgwick, complementary, ekf, gonio)", r.algorithm))
    })?;
    let settings: Vec<String> = r.params.iter().map(|(k, v)| format!("{k}={v}")).collect();
    let params = crate::analysis::fuse::parse_params(algorithm, &settings).map_err(ApiError::unprocessable)?;
    let v = st.hub.call(|reply| HubCmd::SelectAlgorithm { algorithm, params, reply }).await?;
    Ok(Json(v))
}

#[derive(Deserialize, utoipa::ToSchema)]
pub(super) struct MethodReq {
    #[schema(pattern = "^(total|flexion)$")]
    method: String,
}

#[utoipa::path(post, path = "/stations/{station}/acquisition/method", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "acquisition", request_body = MethodReq, responses((status = 200, description = "Method set", body = serde_json::Value), (status = 422, description = "Unknown method", body = super::error::ErrorBody)))]
pub(super) async fn method(At(st): At, Body(r): Body<MethodReq>) -> ApiResult<Json<Value>> {
    let m = r.method.clone();
    st.hub.call(|reply| HubCmd::SetMethod { method: m, reply }).await?;
    Ok(Json(json!({ "method": r.method })))
}

#[derive(Deserialize, Default, utoipa::ToSchema)]
#[serde(default)]
pub(super) struct SecondsReq {
    #[schema(minimum = 0.5, maximum = 300.0)]
    seconds: Option<f64>,
}

/// A relative calibration: still for `seconds` (default 30), and what to
/// do if the arm moves meanwhile.
#[derive(serde::Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub(super) struct ReferenceReq {
    #[schema(minimum = 0.5, maximum = 300.0)]
    seconds: Option<f64>,
    /// `refuse` (default): say so, to be repeated; `wait`: take the first
    /// still second within the next minute; `functional`: take the moment
    /// the arm moved least (the encoder is then not zeroed).
    #[serde(default)]
    if_moving: IfMoving,
}

fn seconds(r: &SecondsReq, default: f64) -> ApiResult<f64> {
    let s = r.seconds.unwrap_or(default);
    if !(0.5..=300.0).contains(&s) {
        return Err(ApiError::unprocessable("`seconds` must be between 0.5 and 300"));
    }
    Ok(s)
}

#[utoipa::path(post, path = "/stations/{station}/acquisition/frequency", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "acquisition", request_body = SecondsReq, responses((status = 200, description = "Real sampling rate per board", body = serde_json::Value), (status = 409, description = "Already measuring", body = super::error::ErrorBody), (status = 422, description = "Invalid duration", body = super::error::ErrorBody)))]
pub(super) async fn frequency(At(st): At, Body(r): Body<SecondsReq>) -> ApiResult<Json<Value>> {
    let seconds = seconds(&r, 5.0)?;
    let v = st.hub.call(|reply| HubCmd::MeasureFrequency { seconds, reply }).await?;
    Ok(Json(v))
}

#[utoipa::path(post, path = "/stations/{station}/acquisition/relative-calibration", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "acquisition", request_body = ReferenceReq, responses((status = 200, description = "Reference offset, the pose it was taken in (`pose.kind`: `start`, `later_still`, `functional`) and whether the encoder was zeroed in it", body = serde_json::Value), (status = 409, description = "A relative calibration is already running, or a recording is starting", body = super::error::ErrorBody), (status = 422, description = "The arm moved (and no still moment came, or no functional pose could be taken), or no data", body = super::error::ErrorBody)))]
pub(super) async fn relative_calibration(At(st): At, Body(r): Body<ReferenceReq>) -> ApiResult<Json<Value>> {
    let seconds = seconds(&SecondsReq { seconds: r.seconds }, 30.0)?;
    let if_moving = r.if_moving;
    let v = st.hub.call(|reply| HubCmd::RelativeCalibration { seconds, if_moving, reply }).await?;
    Ok(Json(v))
}

#[utoipa::path(post, path = "/stations/{station}/acquisition/start", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "acquisition", request_body = NewSession, responses((status = 201, description = "Recording; the new session's id", body = serde_json::Value), (status = 409, description = "Already recording (or starting), or a relative calibration is running", body = super::error::ErrorBody), (status = 503, description = "The database does not answer: no session was created", body = super::error::ErrorBody), (status = 507, description = "The database's disk is full: no session was created", body = super::error::ErrorBody)))]
pub(super) async fn start(
    State(s): State<AppState>,
    At(st): At,
    Extension(who): Extension<Principal>,
    Body(mut r): Body<NewSession>,
) -> ApiResult<(StatusCode, Json<Value>)> {
    super::records::check_new_session(&s, &mut r).await?;
    // Where it was recorded: the station's name, as the lists show it.
    r.station = st.name.clone();
    // The therapist of a recording is the account that records it, not a
    // name anyone may type in.
    r.therapist = who.user.username.clone();
    let patient = r.patient_id;
    let v = st.hub.call(|reply| HubCmd::StartRecording { session: Box::new(r), reply }).await?;
    super::audit::record(&s, &who, "session.record", patient, v["session_id"].as_i64(), "start").await?;
    Ok((StatusCode::CREATED, Json(v)))
}

#[utoipa::path(post, path = "/stations/{station}/acquisition/reset-calibration", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "acquisition", responses((status = 200, description = "Every calibration forgotten: the reference pose and each board's gyroscope calibration", body = serde_json::Value), (status = 409, description = "A recording or a calibration is running", body = super::error::ErrorBody)))]
pub(super) async fn reset_calibration(At(st): At) -> ApiResult<Json<Value>> {
    st.hub.call(|reply| HubCmd::ResetCalibration { reply }).await?;
    Ok(Json(json!({ "reset": true })))
}

#[utoipa::path(post, path = "/stations/{station}/acquisition/stop", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "acquisition", responses((status = 200, description = "The session, flushed and closed", body = serde_json::Value), (status = 409, description = "Not recording", body = super::error::ErrorBody)))]
pub(super) async fn stop(
    State(s): State<AppState>,
    At(st): At,
    Extension(who): Extension<Principal>,
) -> ApiResult<Json<Value>> {
    let v = st.hub.call(|reply| HubCmd::StopRecording { reply }).await?;
    // The recording is stored whatever this read says: its audit entry
    // then names no patient, and the console says why.
    let patient = match s.store.session(v.session_id).await {
        Ok(x) => x.patient_id,
        Err(e) => {
            eprintln!("session {}: its patient could not be read for the audit log: {e}", v.session_id);
            None
        }
    };
    super::audit::record(&s, &who, "session.record", patient, Some(v.session_id), "stop").await?;
    Ok(Json(json!(v)))
}
