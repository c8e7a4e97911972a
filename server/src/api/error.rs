//! Errors as JSON responses: `{"error": "...", "status": N}` with the
//! right status; a client's mistake is never a 500.

use axum::extract::rejection::JsonRejection;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::de::DeserializeOwned;

/// The shape of every error response (for the OpenAPI document).
#[derive(serde::Serialize, utoipa::ToSchema)]
pub struct ErrorBody {
    pub error: String,
    pub status: u16,
}

#[derive(Debug)]
pub struct ApiError {
    pub status: StatusCode,
    pub message: String,
}

impl ApiError {
    pub fn new(status: StatusCode, message: impl Into<String>) -> Self {
        ApiError { status, message: message.into() }
    }
    pub fn bad_request(m: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, m)
    }
    pub fn not_found(m: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, m)
    }
    pub fn conflict(m: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, m)
    }
    pub fn unauthorized(m: impl Into<String>) -> Self {
        Self::new(StatusCode::UNAUTHORIZED, m)
    }
    pub fn forbidden(m: impl Into<String>) -> Self {
        Self::new(StatusCode::FORBIDDEN, m)
    }
    pub fn unprocessable(m: impl Into<String>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, m)
    }
    /// A device that did not answer: the request was fine, the device not.
    pub fn device(m: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_GATEWAY, m)
    }
}

impl From<crate::records::store::StoreError> for ApiError {
    fn from(e: crate::records::store::StoreError) -> Self {
        use crate::records::store::StoreError::*;
        match e {
            NotFound => ApiError::not_found("not found"),
            Conflict(m) => ApiError::conflict(m),
            DiskFull(m) => ApiError::new(StatusCode::INSUFFICIENT_STORAGE, format!("database disk full: {m}")),
            Locked(m) => ApiError::new(StatusCode::SERVICE_UNAVAILABLE, format!("database busy, retry: {m}")),
            Unavailable(m) => {
                ApiError::new(StatusCode::SERVICE_UNAVAILABLE, format!("database unavailable, retry: {m}"))
            }
            Other(m) => ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, m),
        }
    }
}

/// Each refusal of a station's its status: the request names something
/// missing (404), asks what the station's state does not allow now (409),
/// is wrong in itself (422), or a device or the database failed (502, 503…).
impl From<crate::station::HubError> for ApiError {
    fn from(e: crate::station::HubError) -> Self {
        use crate::station::HubError::*;
        let status = match &e {
            NotConnected { .. } => StatusCode::NOT_FOUND,
            AlreadyConnected { .. }
            | TooManyDevices { .. }
            | AlreadyRunning { .. }
            | CalibrationRunning { .. }
            | Recording { .. }
            | AlreadyRecording { .. }
            | NotRecording => StatusCode::CONFLICT,
            NotAnImu { .. } | UnknownRole { .. } | UnknownMethod { .. } | Reference(_) => {
                StatusCode::UNPROCESSABLE_ENTITY
            }
            Device(_) => StatusCode::BAD_GATEWAY,
            Stopped => StatusCode::SERVICE_UNAVAILABLE,
            // The database's own answer: 503 busy or unavailable, 507 full…
            Store(inner) => return ApiError::from(inner.clone()),
        };
        ApiError::new(status, e.to_string())
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = serde_json::json!({ "error": self.message, "status": self.status.as_u16() });
        (self.status, axum::Json(body)).into_response()
    }
}

pub type ApiResult<T> = Result<T, ApiError>;

/// `Json<T>` whose rejections are our JSON errors (400 malformed, 415 not
/// JSON, 413 too large, 422 well-formed but wrong fields).
pub struct Body<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for Body<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ApiError> {
        // Through a Value first: serde would also take a struct from a JSON
        // array (`[null, null]`), which no client means.
        match axum::Json::<serde_json::Value>::from_request(req, state).await {
            Ok(axum::Json(v)) if v.is_object() => {
                serde_json::from_value(v).map(Body).map_err(|e| ApiError::unprocessable(format!("invalid body: {e}")))
            }
            Ok(_) => Err(ApiError::unprocessable("the body must be a JSON object")),
            Err(e) => Err(match &e {
                JsonRejection::JsonDataError(_) => ApiError::unprocessable(e.body_text()),
                JsonRejection::JsonSyntaxError(_) => ApiError::bad_request(e.body_text()),
                JsonRejection::MissingJsonContentType(_) => {
                    ApiError::new(StatusCode::UNSUPPORTED_MEDIA_TYPE, e.body_text())
                }
                // A body streamed without its length, over the limit: the
                // same words as when the length was announced.
                _ if e.status() == StatusCode::PAYLOAD_TOO_LARGE => ApiError::new(
                    StatusCode::PAYLOAD_TOO_LARGE,
                    format!("the request body is larger than {} kB", super::MAX_BODY / 1024),
                ),
                _ => ApiError::new(e.status(), e.body_text()),
            }),
        }
    }
}

/// `axum::extract::Path` whose rejection is our JSON 400 (`/patients/abc`,
/// an id beyond 64 bits).
pub struct Path<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned + Send> FromRequestParts<S> for Path<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        axum::extract::Path::<T>::from_request_parts(parts, state)
            .await
            .map(|axum::extract::Path(v)| Path(v))
            .map_err(|e| ApiError::bad_request(format!("invalid path: {}", e.body_text())))
    }
}

/// `axum::extract::Query` whose rejection is our JSON 400 (an unknown
/// parameter, a number that is not one).
pub struct Query<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for Query<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        axum::extract::Query::<T>::from_request_parts(parts, state)
            .await
            .map(|axum::extract::Query(v)| Query(v))
            .map_err(|e| ApiError::bad_request(e.body_text()))
    }
}
