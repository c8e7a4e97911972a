//! The audit trail: every view, export, change and deletion of a patient's
//! data, and every login, written before the answer goes out (if the entry
//! cannot be written, the request fails: no unrecorded access). Admins read
//! it at `GET /api/audit`.

use axum::extract::State;
use axum::{Extension, Json};
use serde::Deserialize;
use serde_json::{json, Value};

use super::error::{ApiError, ApiResult, Query};
use super::AppState;
use crate::auth::{Principal, Role, Via};
use crate::records::store::accounts::{AuditEntry, AuditQuery};

/// Writes one entry for `who`.
pub async fn record(
    s: &AppState,
    who: &Principal,
    action: &str,
    patient_id: Option<i64>,
    session_id: Option<i64>,
    detail: impl Into<String>,
) -> ApiResult<()> {
    let e = AuditEntry {
        user_id: Some(who.user.id),
        username: &who.user.username,
        via: match who.via {
            Via::Session => "session",
            Via::Token => "token",
        },
        action,
        patient_id,
        session_id,
        detail: detail.into(),
    };
    Ok(s.store.audit(&e).await?)
}

/// An entry for a caller not (yet) authenticated: a failed login.
pub async fn record_anonymous(s: &AppState, username: &str, action: &str, detail: impl Into<String>) -> ApiResult<()> {
    let e = AuditEntry { username, action, detail: detail.into(), ..Default::default() };
    Ok(s.store.audit(&e).await?)
}

pub fn require_admin(who: &Principal) -> ApiResult<()> {
    if who.role == Role::Admin {
        Ok(())
    } else {
        Err(ApiError::forbidden("only an admin may do this"))
    }
}

#[derive(Deserialize, Default, utoipa::IntoParams)]
#[serde(default, deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct AuditFilter {
    /// Only entries about this patient.
    patient_id: Option<i64>,
    /// Only this user's.
    username: Option<String>,
    /// Only this action, e.g. `patient.view`, `session.export`, `login.failed`.
    action: Option<String>,
    /// Items per page (default 100).
    #[param(minimum = 1, maximum = 500)]
    limit: Option<i64>,
    /// Items to skip (default 0).
    #[param(minimum = 0)]
    offset: Option<i64>,
}

#[utoipa::path(get, path = "/audit", tag = "accounts", params(AuditFilter), responses((status = 200, description = "`{items, total, limit, offset}`, newest first", body = serde_json::Value), (status = 403, description = "Not an admin", body = super::error::ErrorBody), (status = 422, description = "Invalid filter", body = super::error::ErrorBody)))]
pub async fn list(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Query(f): Query<AuditFilter>,
) -> ApiResult<Json<Value>> {
    require_admin(&who)?;
    let (limit, offset) = super::page::page_of(f.limit, f.offset)?;
    let q = AuditQuery { patient_id: f.patient_id, username: f.username, action: f.action, limit, offset };
    let (items, total) = s.store.audit_log(&q).await?;
    Ok(Json(json!({ "items": items, "total": total, "limit": limit, "offset": offset })))
}
