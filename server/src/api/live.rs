//! `GET /api/stations/{station}/live`: a station's WebSocket. Every message is JSON text: `joint`,
//! `encoder`, `status`, `recording`, `reference`, `device_fault`. A client
//! that cannot keep up misses messages (and is told how many, with a
//! `lagged` message); it never slows the others or the recording.

use crate::station::live::Live;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use axum::Extension;
use tokio::sync::broadcast::error::RecvError;

use super::station::At;
use super::AppState;
use crate::auth::Principal;
use crate::station::HubHandle;

/// Live views one account may have open at once (a therapist's tablet, a
/// desk computer, a few tabs); more is a leak or an attack.
pub const MAX_PER_USER: usize = 8;

/// Open live views per account id.
pub type Counts = std::sync::Arc<std::sync::Mutex<std::collections::HashMap<i64, usize>>>;

/// One open live view, given back when it ends.
struct Open {
    counts: Counts,
    user: i64,
}

impl Open {
    fn take(counts: &Counts, user: i64) -> Option<Open> {
        let mut c = counts.lock().unwrap();
        let n = c.entry(user).or_default();
        if *n >= MAX_PER_USER {
            return None;
        }
        *n += 1;
        Some(Open { counts: counts.clone(), user })
    }
}

impl Drop for Open {
    fn drop(&mut self) {
        let mut c = self.counts.lock().unwrap();
        if let Some(n) = c.get_mut(&self.user) {
            *n -= 1;
            if *n == 0 {
                c.remove(&self.user);
            }
        }
    }
}

#[utoipa::path(get, path = "/stations/{station}/live", params(("station" = u32, Path, description = "The station (GET /api/stations)", minimum = 1)), tag = "system", responses((status = 101, description = "WebSocket of JSON text messages: joint, encoder, status, recording, reference, device_fault, lagged"), (status = 429, description = "This account has as many live views open as it may", body = super::error::ErrorBody)))]
pub async fn live(
    ws: WebSocketUpgrade,
    State(state): State<AppState>,
    At(station): At,
    Extension(who): Extension<Principal>,
    headers: HeaderMap,
) -> Response {
    use axum::response::IntoResponse;
    let Some(open) = Open::take(&state.live_views, who.user.id) else {
        return super::error::ApiError::new(
            axum::http::StatusCode::TOO_MANY_REQUESTS,
            format!("this account has {MAX_PER_USER} live views open already; close one"),
        )
        .into_response();
    };
    let credentials = super::accounts::credentials(&headers);
    ws.on_upgrade(move |socket| async move {
        serve(socket, state, station.hub, who, credentials).await;
        drop(open);
    })
}

async fn serve(mut socket: WebSocket, state: AppState, hub: HubHandle, who: Principal, credentials: HeaderMap) {
    let every = std::time::Duration::from_secs(state.auth.lifetimes().live_recheck_s.max(1));
    let mut recheck = tokio::time::interval(every);
    recheck.tick().await;
    let mut rx = hub.live.subscribe();
    let mut shutdown = state.shutdown.clone();
    let hello = Live::Status { status: &hub.snapshot.borrow() }.text();
    if socket.send(Message::Text(hello.into())).await.is_err() {
        return;
    }
    loop {
        tokio::select! {
            m = rx.recv() => match m {
                Ok(text) => {
                    if socket.send(Message::Text(text.as_ref().into())).await.is_err() {
                        return;
                    }
                }
                Err(RecvError::Lagged(missed)) => {
                    let note = Live::Lagged { missed }.text();
                    if socket.send(Message::Text(note.into())).await.is_err() {
                        return;
                    }
                }
                Err(RecvError::Closed) => break,
            },
            incoming = socket.recv() => match incoming {
                // The dashboard sends nothing; a close or an error ends it.
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                Some(Ok(_)) => {}
            },
            _ = shutdown.changed() => break,
            _ = recheck.tick() => {
                // Logged out, expired, disabled or revoked: the feed ends.
                if !super::guard::still_valid(&state, &who, &credentials).await {
                    let note = Live::LoggedOut.text();
                    let _ = socket.send(Message::Text(note.into())).await;
                    break;
                }
            }
        }
    }
    let _ = socket.send(Message::Close(None)).await;
}
