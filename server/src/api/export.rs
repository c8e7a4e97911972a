//! `GET /api/sessions/{id}/export?format=csv&stream=STREAM` — one stream as
//! CSV (streams: `upper`, `forearm`, `encoder`, `joint`; units in the
//! header), or `?format=json` — the session record with every stream's CSV
//! text, as one JSON document. Both are streamed: the response starts at
//! once and memory stays bounded however long the session.

use axum::body::{Body as HttpBody, Bytes};
use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Extension;
use serde::Deserialize;
use tokio::sync::mpsc;

use super::error::{ApiError, ApiResult, Path, Query};
use super::AppState;
use crate::records::export::CsvPages;
use crate::records::setup::SessionSetup;
use crate::records::store::Stream;

#[derive(Deserialize, Default, utoipa::IntoParams)]
#[serde(default, deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct ExportQuery {
    /// `csv` (default: one stream, `stream` required) or `json` (everything).
    #[param(pattern = "^(csv|json)$")]
    format: Option<String>,
    /// The stream of a CSV export.
    #[param(pattern = "^(upper|forearm|encoder|joint)$")]
    stream: Option<String>,
}

#[utoipa::path(get, path = "/sessions/{id}/export", tag = "records", params(("id" = i64, Path, description = "Session id"), ExportQuery), responses((status = 200, description = "Streamed CSV (units in the header) or JSON", content((String = "text/csv"), (serde_json::Value = "application/json"))), (status = 404, description = "Unknown id", body = super::error::ErrorBody), (status = 422, description = "Unknown format or stream", body = super::error::ErrorBody)))]
pub async fn export(
    State(s): State<AppState>,
    Extension(who): Extension<crate::auth::Principal>,
    Path(id): Path<i64>,
    Query(q): Query<ExportQuery>,
) -> ApiResult<Response> {
    let stream = q.stream.as_deref().map(Stream::parse).transpose().map_err(ApiError::unprocessable)?;
    let session = super::records::session_of(&s, id).await?;
    let what = format!("{} {}", q.format.as_deref().unwrap_or("csv"), q.stream.as_deref().unwrap_or(""));
    super::audit::record(&s, &who, "session.export", session.patient_id, Some(id), what.trim()).await?;
    // A small channel: the producer waits for a slow client (memory bound).
    let (tx, rx) = mpsc::channel::<Result<Bytes, std::io::Error>>(4);
    let store = s.store.clone();
    // An unreadable set-up still exports every row: the counts, without
    // the units they would be converted to.
    let setup = SessionSetup::parse(&session.devices).unwrap_or_default();
    match q.format.as_deref().unwrap_or("csv") {
        "csv" => {
            let stream = stream.ok_or_else(|| {
                ApiError::unprocessable(format!("a CSV export is one stream: add ?stream= one of {}", Stream::names()))
            })?;
            let name = format!("attachment; filename=\"session-{id}-{stream}.csv\"");
            tokio::spawn(async move {
                let mut pages = CsvPages::new(store, id, stream, &setup);
                loop {
                    let item = match pages.next_text().await {
                        Ok(Some(t)) => Ok(Bytes::from(t)),
                        Ok(None) => break,
                        Err(e) => Err(std::io::Error::other(e.to_string())),
                    };
                    let failed = item.is_err();
                    if tx.send(item).await.is_err() || failed {
                        break;
                    }
                }
            });
            let headers =
                [(header::CONTENT_TYPE, "text/csv; charset=utf-8".to_string()), (header::CONTENT_DISPOSITION, name)];
            Ok((headers, HttpBody::from_stream(receiver_stream(rx))).into_response())
        }
        "json" => {
            let head = super::records::session_json(&session);
            tokio::spawn(async move {
                let mut text = format!("{{\"session\":{head},\"streams\":{{");
                for (i, stream) in Stream::ALL.into_iter().enumerate() {
                    text.push_str(&format!("{}\"{stream}\":\"", if i > 0 { "," } else { "" }));
                    let mut pages = CsvPages::new(store.clone(), id, stream, &setup);
                    loop {
                        match pages.next_text().await {
                            Ok(Some(t)) => {
                                // CSV text inside a JSON string.
                                let quoted = serde_json::to_string(&t).unwrap_or_default();
                                text.push_str(&quoted[1..quoted.len() - 1]);
                                if tx.send(Ok(Bytes::from(std::mem::take(&mut text)))).await.is_err() {
                                    return;
                                }
                            }
                            Ok(None) => break,
                            Err(e) => {
                                let _ = tx.send(Err(std::io::Error::other(e.to_string()))).await;
                                return;
                            }
                        }
                    }
                    text.push('"');
                }
                text.push_str("}}");
                let _ = tx.send(Ok(Bytes::from(text))).await;
            });
            Ok(([(header::CONTENT_TYPE, "application/json")], HttpBody::from_stream(receiver_stream(rx)))
                .into_response())
        }
        other => Err(ApiError::unprocessable(format!("unknown format `{other}` (csv, json)"))),
    }
}

fn receiver_stream(
    rx: mpsc::Receiver<Result<Bytes, std::io::Error>>,
) -> impl futures_util::Stream<Item = Result<Bytes, std::io::Error>> {
    futures_util::stream::unfold(rx, |mut rx| async move { rx.recv().await.map(|item| (item, rx)) })
}
