//! Patients, sessions and results: `/api/patients`, `/api/sessions`.
//! Lists are paginated (`?limit=&offset=`, limit ≤ 500) and answer
//! `{"items": [...], "total": N, "limit": L, "offset": O}`.
//!
//! Deleting a patient who has sessions is refused (409) unless the request
//! says `?with_sessions=true`, which deletes the sessions and all their
//! recorded data with the patient.

use axum::extract::State;
use axum::http::StatusCode;
use axum::{Extension, Json};
use serde::Deserialize;
use serde_json::{json, Value};

use super::audit::record;
use super::error::{ApiError, ApiResult, Body, Path, Query};
use super::page::{page_of, MAX_PAGE};
use super::AppState;
use crate::auth::Principal;
use crate::records::store::{DeleteOutcome, NewSession, Patient, PatientFields, Session, SessionQuery};

#[derive(Deserialize, Default, utoipa::IntoParams)]
#[serde(default, deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct Page {
    /// Items per page (default 100).
    #[param(minimum = 1, maximum = 500)]
    limit: Option<i64>,
    /// Items to skip (default 0).
    #[param(minimum = 0)]
    offset: Option<i64>,
}

fn page(p: &Page) -> ApiResult<(i64, i64)> {
    page_of(p.limit, p.offset)
}

fn check_patient(f: &PatientFields) -> ApiResult<()> {
    match &f.name {
        Some(n) if n.trim().is_empty() => return Err(ApiError::unprocessable("`name` must not be empty")),
        Some(n) if n.chars().count() > 200 => {
            return Err(ApiError::unprocessable("`name` is longer than 200 characters"))
        }
        _ => {}
    }
    for (name, v, max) in [("code", &f.code, 200), ("diagnosis", &f.diagnosis, 500), ("notes", &f.notes, 10_000)] {
        if v.as_ref().is_some_and(|v| v.chars().count() > max) {
            return Err(ApiError::unprocessable(format!("`{name}` is longer than {max} characters")));
        }
    }
    if let Some(d) = &f.date_of_birth {
        let ok = d.len() == 10
            && d.as_bytes()[4] == b'-'
            && d.as_bytes()[7] == b'-'
            && d.chars().filter(|c| c.is_ascii_digit()).count() == 8;
        if !ok {
            return Err(ApiError::unprocessable("`date_of_birth` must be YYYY-MM-DD"));
        }
    }
    Ok(())
}

/// A new patient: the name (or a pseudonymous code) is required.
#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewPatient {
    #[schema(min_length = 1, max_length = 200, pattern = "\\S")]
    name: String,
    #[schema(max_length = 200)]
    code: Option<String>,
    #[schema(pattern = "^[0-9]{4}-[0-9]{2}-[0-9]{2}$")]
    date_of_birth: Option<String>,
    /// The affected side (default: right).
    side: Option<crate::records::store::clinical::Side>,
    sex: Option<crate::records::store::clinical::Sex>,
    #[schema(max_length = 500)]
    diagnosis: Option<String>,
    #[schema(max_length = 10000)]
    notes: Option<String>,
}

#[utoipa::path(post, path = "/patients", tag = "records", request_body = NewPatient, responses((status = 201, description = "The stored patient", body = Patient), (status = 422, description = "Missing or invalid fields", body = super::error::ErrorBody)))]
pub async fn create_patient(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Body(n): Body<NewPatient>,
) -> ApiResult<(StatusCode, Json<Value>)> {
    let f = PatientFields {
        name: Some(n.name),
        code: n.code,
        date_of_birth: n.date_of_birth,
        side: n.side,
        sex: n.sex,
        diagnosis: n.diagnosis,
        notes: n.notes,
        version: None,
    };
    check_patient(&f)?;
    let p = s.store.create_patient(&f).await?;
    record(&s, &who, "patient.create", Some(p.id), None, "").await?;
    Ok((StatusCode::CREATED, Json(json!(p))))
}

#[utoipa::path(get, path = "/patients", tag = "records", params(Page), responses((status = 200, description = "`{items, total, limit, offset}`", body = serde_json::Value), (status = 422, description = "Invalid page", body = super::error::ErrorBody)))]
pub async fn list_patients(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Query(p): Query<Page>,
) -> ApiResult<Json<Value>> {
    let (limit, offset) = page(&p)?;
    let (items, total) = s.store.patients(limit, offset).await?;
    record(&s, &who, "patient.list", None, None, format!("{} of {total} from {offset}", items.len())).await?;
    Ok(Json(json!({ "items": items, "total": total, "limit": limit, "offset": offset })))
}

#[utoipa::path(get, path = "/patients/{id}", tag = "records", params(("id" = i64, Path, description = "Patient id")), responses((status = 200, description = "The patient", body = Patient), (status = 404, description = "Unknown id", body = super::error::ErrorBody)))]
pub async fn get_patient(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Value>> {
    let p = patient_of(&s, id).await?;
    record(&s, &who, "patient.view", Some(id), None, "").await?;
    Ok(Json(json!(p)))
}

#[utoipa::path(put, path = "/patients/{id}", tag = "records", params(("id" = i64, Path, description = "Patient id")), request_body = PatientFields, responses((status = 200, description = "The updated patient", body = Patient), (status = 404, description = "Unknown id", body = super::error::ErrorBody), (status = 409, description = "Changed by someone else since `version`", body = super::error::ErrorBody), (status = 422, description = "Invalid fields", body = super::error::ErrorBody)))]
pub async fn update_patient(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
    Body(f): Body<PatientFields>,
) -> ApiResult<Json<Value>> {
    check_patient(&f)?;
    let p = s.store.update_patient(id, &f).await.map_err(|e| match e {
        crate::records::store::StoreError::NotFound => ApiError::not_found(format!("patient {id} not found")),
        e => e.into(),
    })?;
    record(&s, &who, "patient.update", Some(id), None, changed_fields(&f)).await?;
    Ok(Json(json!(p)))
}

#[derive(Deserialize, Default, utoipa::IntoParams)]
#[serde(default, deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct DeleteQuery {
    /// Also delete the patient's sessions and their data; without it a
    /// patient with sessions is refused (409).
    with_sessions: bool,
}

#[utoipa::path(delete, path = "/patients/{id}", tag = "records", params(("id" = i64, Path, description = "Patient id"), DeleteQuery), responses((status = 200, description = "Deleted", body = serde_json::Value), (status = 404, description = "Unknown id", body = super::error::ErrorBody), (status = 403, description = "Not an admin", body = super::error::ErrorBody), (status = 409, description = "Has sessions", body = super::error::ErrorBody)))]
pub async fn delete_patient(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
    Query(q): Query<DeleteQuery>,
) -> ApiResult<Json<Value>> {
    // Erasing a patient's record is an administrative act (a request under
    // data-protection law, a duplicate), not a clinical one.
    super::audit::require_admin(&who)?;
    for rid in s.recording_now() {
        if s.store.session(rid).await.ok().and_then(|x| x.patient_id) == Some(id) {
            return Err(ApiError::conflict(format!("patient {id} is being recorded; stop the recording first")));
        }
    }
    match s.store.delete_patient(id, q.with_sessions).await {
        Ok(DeleteOutcome::Deleted { sessions }) => {
            record(&s, &who, "patient.delete", Some(id), None, format!("with {sessions} session(s)")).await?;
            Ok(Json(json!({ "deleted": id, "sessions_deleted": sessions })))
        }
        Ok(DeleteOutcome::Refused { sessions }) => Err(ApiError::conflict(format!(
            "patient {id} has {sessions} session(s); delete them first, or repeat with ?with_sessions=true to delete them and their data"
        ))),
        Err(crate::records::store::StoreError::NotFound) => Err(ApiError::not_found(format!("patient {id} not found"))),
        Err(e) => Err(e.into()),
    }
}

fn changed_fields(f: &PatientFields) -> String {
    let set = [
        ("name", f.name.is_some()),
        ("code", f.code.is_some()),
        ("date_of_birth", f.date_of_birth.is_some()),
        ("side", f.side.is_some()),
        ("sex", f.sex.is_some()),
        ("diagnosis", f.diagnosis.is_some()),
        ("notes", f.notes.is_some()),
    ];
    set.iter().filter(|(_, on)| *on).map(|(k, _)| *k).collect::<Vec<_>>().join(",")
}

/// Fills a new session's defaults and refuses what it cannot hold (the
/// same rules for `POST /sessions` and for starting a recording, where the
/// hub labels the session with the algorithm and method that run).
pub async fn check_new_session(s: &AppState, n: &mut NewSession) -> ApiResult<()> {
    if let Some(pid) = n.patient_id {
        s.store.patient(pid).await.map_err(|e| match e {
            crate::records::store::StoreError::NotFound => ApiError::unprocessable(format!("patient {pid} not found")),
            e => e.into(),
        })?;
    }
    for (field, default) in [(&mut n.protocol, "validation"), (&mut n.configuration, "P1")] {
        if field.is_empty() {
            *field = default.into();
        }
    }
    if n.configuration != "P1" && n.configuration != "P2" {
        return Err(ApiError::unprocessable("`configuration` must be P1 or P2"));
    }
    if !n.algorithm.is_empty() && gonio_firmware::fusion::Algorithm::from_name(&n.algorithm).is_none() {
        return Err(ApiError::unprocessable(format!("unknown algorithm `{}`", n.algorithm)));
    }
    if !n.method.is_empty() && !crate::pipeline::METHODS.contains(&n.method.as_str()) {
        return Err(ApiError::unprocessable(format!(
            "unknown method `{}` ({})",
            n.method,
            crate::pipeline::METHODS.join(", ")
        )));
    }
    if !n.algorithm_params.is_empty() && serde_json::from_str::<Value>(&n.algorithm_params).is_err() {
        return Err(ApiError::unprocessable("`algorithm_params` must be JSON text, e.g. `[]` or `{\"beta\":0.1}`"));
    }
    if let Some(t) = &n.exercise {
        t.check().map_err(|e| ApiError::unprocessable(format!("`exercise`: {e}")))?;
    }
    if !(-180.0..=180.0).contains(&n.inclination_deg) {
        return Err(ApiError::unprocessable("`inclination_deg` must be between -180 and 180"));
    }
    for (name, v, max) in [
        ("therapist", &n.therapist, 200),
        ("protocol", &n.protocol, 200),
        ("station", &n.station, 200),
        ("notes", &n.notes, 10_000),
        ("algorithm_params", &n.algorithm_params, 10_000),
    ] {
        if v.chars().count() > max {
            return Err(ApiError::unprocessable(format!("`{name}` is longer than {max} characters")));
        }
    }
    Ok(())
}

/// A session with its JSON columns as JSON.
pub fn session_json(x: &Session) -> Value {
    let parse = |s: &str| serde_json::from_str::<Value>(s).unwrap_or(Value::String(s.to_string()));
    let mut v = json!(x);
    v["algorithm_params"] = parse(&x.algorithm_params);
    v["devices"] = parse(&x.devices);
    v["faults"] = parse(&x.faults);
    v["range_of_motion"] = x.range_of_motion.as_deref().map_or(Value::Null, parse);
    v["exercise"] = x.exercise.as_deref().map_or(Value::Null, parse);
    v
}

#[derive(Deserialize, Default, utoipa::IntoParams)]
#[serde(default, deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct SessionFilter {
    /// Only this patient's.
    patient_id: Option<i64>,
    /// Started at or after (ISO 8601).
    from: Option<String>,
    /// Started before (ISO 8601).
    to: Option<String>,
    /// Items per page (default 100).
    #[param(minimum = 1, maximum = 500)]
    limit: Option<i64>,
    /// Items to skip (default 0).
    #[param(minimum = 0)]
    offset: Option<i64>,
}

#[utoipa::path(get, path = "/sessions", tag = "records", params(SessionFilter), responses((status = 200, description = "`{items, total, limit, offset}`, newest first; each session with `validation`, its whole-session figures per algorithm × method", body = serde_json::Value), (status = 422, description = "Invalid filter", body = super::error::ErrorBody)))]
pub async fn list_sessions(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Query(f): Query<SessionFilter>,
) -> ApiResult<Json<Value>> {
    let (limit, offset) = page(&Page { limit: f.limit, offset: f.offset })?;
    let patient = f.patient_id;
    let (items, total) =
        s.store.sessions(&SessionQuery { patient_id: f.patient_id, from: f.from, to: f.to, limit, offset }).await?;
    let ids: Vec<i64> = items.iter().map(|x| x.id).collect();
    let figures = s.store.session_figures(&ids).await?;
    record(&s, &who, "session.list", patient, None, format!("{} of {total} from {offset}", items.len())).await?;
    let items: Vec<Value> = items
        .iter()
        .map(|x| {
            let mut v = session_json(x);
            v["validation"] = json!(figures.iter().filter(|f| f.session_id == x.id).collect::<Vec<_>>());
            v
        })
        .collect();
    Ok(Json(json!({ "items": items, "total": total, "limit": limit, "offset": offset })))
}

#[utoipa::path(post, path = "/sessions", tag = "records", request_body = NewSession, responses((status = 201, description = "The stored session", body = serde_json::Value), (status = 422, description = "Unknown patient or invalid field", body = super::error::ErrorBody)))]
pub async fn create_session(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Body(mut n): Body<NewSession>,
) -> ApiResult<(StatusCode, Json<Value>)> {
    check_new_session(&s, &mut n).await?;
    for (field, default) in [(&mut n.algorithm, "gonio"), (&mut n.method, "flexion"), (&mut n.algorithm_params, "[]")] {
        if field.is_empty() {
            *field = default.into();
        }
    }
    let id = s.store.create_session(&n).await?;
    let x = s.store.session(id).await?;
    record(&s, &who, "session.create", x.patient_id, Some(id), "").await?;
    Ok((StatusCode::CREATED, Json(session_json(&x))))
}

#[utoipa::path(get, path = "/sessions/{id}", tag = "records", params(("id" = i64, Path, description = "Session id")), responses((status = 200, description = "The session with its streams' row counts", body = serde_json::Value), (status = 404, description = "Unknown id", body = super::error::ErrorBody)))]
pub async fn get_session(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Value>> {
    let x = session_of(&s, id).await?;
    record(&s, &who, "session.view", x.patient_id, Some(id), "").await?;
    let mut v = session_json(&x);
    v["streams"] = json!(s.store.stream_counts(id).await?.into_iter().collect::<std::collections::BTreeMap<_, _>>());
    Ok(Json(v))
}

#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SessionPatch {
    #[schema(max_length = 10000)]
    notes: Option<String>,
    #[schema(max_length = 200)]
    therapist: Option<String>,
    /// The version the edit was made on; if the session changed since, the
    /// edit is refused (409) instead of overwriting the other one.
    #[serde(default, deserialize_with = "crate::json::integer")]
    version: Option<i64>,
}

#[utoipa::path(put, path = "/sessions/{id}", tag = "records", params(("id" = i64, Path, description = "Session id")), request_body = SessionPatch, responses((status = 200, description = "The updated session", body = serde_json::Value), (status = 403, description = "`therapist` changed by a non-admin", body = super::error::ErrorBody), (status = 404, description = "Unknown id", body = super::error::ErrorBody), (status = 409, description = "Changed by someone else since `version`", body = super::error::ErrorBody), (status = 422, description = "Invalid fields", body = super::error::ErrorBody)))]
pub async fn update_session(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
    Body(p): Body<SessionPatch>,
) -> ApiResult<Json<Value>> {
    let long = |v: &Option<String>, max: usize| v.as_ref().is_some_and(|v| v.chars().count() > max);
    if p.therapist.is_some() {
        super::audit::require_admin(&who).map_err(|_| {
            ApiError::forbidden("a session's therapist is the account that recorded it; only an admin can correct it")
        })?;
    }
    if long(&p.notes, 10_000) || long(&p.therapist, 200) {
        return Err(ApiError::unprocessable("`notes` is at most 10000 bytes, `therapist` 200"));
    }
    let x =
        s.store.update_session_notes(id, p.notes.as_deref(), p.therapist.as_deref(), p.version).await.map_err(|e| {
            match e {
                crate::records::store::StoreError::NotFound => ApiError::not_found(format!("session {id} not found")),
                e => e.into(),
            }
        })?;
    let what = [("notes", p.notes.is_some()), ("therapist", p.therapist.is_some())];
    let detail = what.iter().filter(|(_, on)| *on).map(|(k, _)| *k).collect::<Vec<_>>().join(",");
    record(&s, &who, "session.update", x.patient_id, Some(id), detail).await?;
    Ok(Json(session_json(&x)))
}

#[utoipa::path(delete, path = "/sessions/{id}", tag = "records", params(("id" = i64, Path, description = "Session id")), responses((status = 200, description = "Deleted with its data", body = serde_json::Value), (status = 403, description = "Not an admin (a recorded session is a clinical record)", body = super::error::ErrorBody), (status = 404, description = "Unknown id", body = super::error::ErrorBody), (status = 409, description = "Recording now", body = super::error::ErrorBody)))]
pub async fn delete_session(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Value>> {
    // A recorded session is a clinical record: only an admin removes one.
    super::audit::require_admin(&who)?;
    let x = session_of(&s, id).await?;
    // Recording here, or on another server of a shared database (its
    // status says so until it stops, or until that server restarts).
    if s.recording_now().contains(&id) || x.status == "recording" {
        return Err(ApiError::conflict(format!("session {id} is recording; stop it first")));
    }
    s.store.delete_session(id).await.map_err(|e| match e {
        crate::records::store::StoreError::NotFound => ApiError::not_found(format!("session {id} not found")),
        e => e.into(),
    })?;
    record(&s, &who, "session.delete", x.patient_id, Some(id), "").await?;
    Ok(Json(json!({ "deleted": id })))
}

#[utoipa::path(get, path = "/sessions/{id}/results", tag = "records", params(("id" = i64, Path, description = "Session id")), responses((status = 200, description = "Validation figures per algorithm × method × segment", body = serde_json::Value), (status = 404, description = "Unknown id", body = super::error::ErrorBody)))]
pub async fn results(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Value>> {
    let x = session_of(&s, id).await?;
    record(&s, &who, "session.results", x.patient_id, Some(id), "").await?;
    Ok(Json(json!({ "session_id": id, "items": s.store.results(id).await? })))
}

#[utoipa::path(post, path = "/sessions/{id}/validate", tag = "records", params(("id" = i64, Path, description = "Session id")), responses((status = 200, description = "Figures against the encoder (per session, block, repetition), also stored as the session's results", body = serde_json::Value), (status = 404, description = "Unknown id", body = super::error::ErrorBody), (status = 422, description = "No joint angles or no encoder data", body = super::error::ErrorBody)))]
pub async fn validate(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Value>> {
    let x = session_of(&s, id).await?;
    record(&s, &who, "session.validate", x.patient_id, Some(id), "").await?;
    let f = crate::analysis::validation::validate_session(&s.store, id).await.map_err(ApiError::unprocessable)?;
    Ok(Json(json!(f)))
}

#[derive(Deserialize, Default, utoipa::IntoParams)]
#[serde(default, deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct SummaryQuery {
    /// Plot resolution (default 1500).
    #[param(minimum = 10, maximum = 10000)]
    points: Option<usize>,
}

#[utoipa::path(get, path = "/sessions/{id}/summary", tag = "records", params(("id" = i64, Path, description = "Session id"), SummaryQuery), responses((status = 200, description = "The session's joint angle and encoder thinned for a plot (every peak kept), and the range of motion over trusted angles", body = serde_json::Value), (status = 404, description = "Unknown id", body = super::error::ErrorBody), (status = 422, description = "Invalid resolution", body = super::error::ErrorBody)))]
pub async fn summary(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
    Query(q): Query<SummaryQuery>,
) -> ApiResult<Json<Value>> {
    let points = q.points.unwrap_or(1500);
    if !(10..=10_000).contains(&points) {
        return Err(ApiError::unprocessable("`points` must be between 10 and 10000"));
    }
    let x = session_of(&s, id).await?;
    record(&s, &who, "session.view", x.patient_id, Some(id), "summary").await?;
    Ok(Json(json!(crate::records::summary::session_summary(&s.store, id, points).await?)))
}

#[utoipa::path(get, path = "/sessions/{id}/assessment", tag = "records", params(("id" = i64, Path, description = "Session id")), responses((status = 200, description = "The assessment over the trusted angles for the session's movement: flexion–extension (every repetition found — start, peak, return, with hysteresis —, maximum flexion, extension deficit or hyperextension, arc) or, recorded with the joint angle `pronation`, pronation–supination (`movement`, each turn into pronation and into supination, their maxima, the arc), each against published norms with their sources", body = serde_json::Value), (status = 404, description = "Unknown id", body = super::error::ErrorBody), (status = 422, description = "Nothing to assess: no trusted angle, no complete repetition, or a movement its joint angle does not measure (the reason)", body = super::error::ErrorBody)))]
pub async fn assessment(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Value>> {
    let x = session_of(&s, id).await?;
    record(&s, &who, "session.view", x.patient_id, Some(id), "assessment").await?;
    let a = crate::analysis::assessment::session(&s.store, &x)
        .await?
        .map_err(|e| ApiError::unprocessable(e.to_string()))?;
    let mut v = json!(a);
    v["session_id"] = json!(id);
    Ok(Json(v))
}

#[utoipa::path(get, path = "/patients/{id}/progress", tag = "records", params(("id" = i64, Path, description = "Patient id")), responses((status = 200, description = "`{patient_id, items}`: every session of the patient, oldest first, with its range of motion (null where no angle was trusted)", body = serde_json::Value), (status = 404, description = "Unknown id", body = super::error::ErrorBody)))]
pub async fn progress(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Value>> {
    patient_of(&s, id).await?;
    record(&s, &who, "patient.progress", Some(id), None, "").await?;
    let sessions = sessions_oldest_first(&s, id).await?;
    let mut items = Vec::new();
    for x in &sessions {
        let rom = crate::records::summary::session_rom(&s.store, x).await?;
        items.push(json!({
            "session_id": x.id,
            "started_at": x.started_at,
            "status": x.status,
            "configuration": x.configuration,
            "inclination_deg": x.inclination_deg,
            "method": x.method,
            "side": x.side,
            "movement": x.movement,
            "range_of_motion": rom,
        }));
    }
    Ok(Json(json!({ "patient_id": id, "items": items })))
}

#[utoipa::path(get, path = "/sessions/{id}/report", tag = "records", params(("id" = i64, Path, description = "Session id")), responses((status = 200, description = "The session's report (`gonio-report/1`): the patient (record number, date of birth, sex, affected side, diagnosis), the session's side, movement, start (UTC), therapist, range of motion, assessment against the norms or why there is none, validation figures against the encoder; what the printable page shows", body = serde_json::Value), (status = 404, description = "Unknown id", body = super::error::ErrorBody)))]
pub async fn session_report(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Value>> {
    let x = session_of(&s, id).await?;
    record(&s, &who, "session.report", x.patient_id, Some(id), "").await?;
    Ok(Json(json!(crate::analysis::report::session_report(&s.store, &x).await?)))
}

#[utoipa::path(get, path = "/patients/{id}/report", tag = "records", params(("id" = i64, Path, description = "Patient id")), responses((status = 200, description = "The patient's report (`gonio-report/1`): the patient and every session, oldest first, each with its figures (the progress), and the left/right asymmetry of the latest assessed session of each side", body = serde_json::Value), (status = 404, description = "Unknown id", body = super::error::ErrorBody)))]
pub async fn patient_report(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Value>> {
    let p = patient_of(&s, id).await?;
    record(&s, &who, "patient.report", Some(id), None, "").await?;
    let sessions = sessions_oldest_first(&s, id).await?;
    Ok(Json(json!(crate::analysis::report::patient_report(&s.store, &p, &sessions).await?)))
}

/// A patient's sessions (the latest [`MAX_PAGE`]), oldest first: the
/// order progress is read in.
async fn sessions_oldest_first(s: &AppState, patient_id: i64) -> ApiResult<Vec<Session>> {
    let q = SessionQuery { patient_id: Some(patient_id), from: None, to: None, limit: MAX_PAGE, offset: 0 };
    let (mut sessions, _) = s.store.sessions(&q).await?;
    sessions.reverse();
    Ok(sessions)
}

/// The patient, or a 404 that names it (a busy database keeps its status).
pub async fn patient_of(s: &AppState, id: i64) -> ApiResult<Patient> {
    s.store.patient(id).await.map_err(|e| match e {
        crate::records::store::StoreError::NotFound => ApiError::not_found(format!("patient {id} not found")),
        e => e.into(),
    })
}

/// The session, or a 404 that names it (other database failures keep their
/// own status: a busy database is not a missing session).
pub async fn session_of(s: &AppState, id: i64) -> ApiResult<Session> {
    s.store.session(id).await.map_err(|e| match e {
        crate::records::store::StoreError::NotFound => ApiError::not_found(format!("session {id} not found")),
        e => e.into(),
    })
}
