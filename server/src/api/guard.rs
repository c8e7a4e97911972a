//! The guard in front of every `/api` route: who is calling (login cookie
//! or API token), whether that may do this (API tokens only read), and
//! whether a state-changing request comes from our own pages (the Origin
//! check that stops cross-site request forgery). Only health, the OpenAPI
//! document, login and first-run setup are open; login and setup still get
//! the Origin check (a forged login would be a login as the attacker).

use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::error::ApiError;
use super::AppState;
use crate::auth::{Principal, COOKIE};
use crate::records::store::accounts::audit_text;

/// Routes anyone may call.
pub const OPEN: [&str; 4] = ["/api/health", "/api/openapi.json", "/api/login", "/api/setup"];

pub async fn guard(State(s): State<AppState>, mut req: Request, next: Next) -> Response {
    let path = req.uri().path();
    if !path.starts_with("/api/") && path != "/api" {
        return next.run(req).await;
    }
    let unsafe_method = !matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    let upgrade = req.headers().contains_key(header::UPGRADE);
    if unsafe_method || upgrade {
        if let Err(e) = same_origin(req.headers(), s.auth.behind_proxy()) {
            return e.into_response();
        }
    }
    if OPEN.contains(&path) {
        return next.run(req).await;
    }
    match authenticate(&s, req.headers()).await {
        Ok(p) => {
            let what = format!("{} {}", req.method(), audit_text(req.uri().path()));
            let res = if p.via == crate::auth::Via::Token && unsafe_method {
                ApiError::forbidden("API tokens are read-only (exports, lists); log in to make changes").into_response()
            } else {
                req.extensions_mut().insert(p.clone());
                next.run(req).await
            };
            // A refused attempt is on the audit trail like a granted one
            // (a therapist trying an admin's action, a token trying to write).
            if res.status() == axum::http::StatusCode::FORBIDDEN {
                if let Err(e) = super::audit::record(&s, &p, "refused", None, None, what).await {
                    eprintln!("audit log: a refused request could not be recorded: {e:?}");
                }
            }
            res
        }
        Err(e) => e.into_response(),
    }
}

/// The login cookie's secret, if the request carries one.
/// Refuses a request for a host name this server is not (DNS rebinding: a
/// page on `evil.example` whose name resolves to 127.0.0.1 would otherwise
/// be same-origin with itself and reach the API).
pub async fn known_host(State(s): State<AppState>, req: Request, next: Next) -> Response {
    if !s.hosts.is_empty() {
        let host = req.headers().get(header::HOST).and_then(|v| v.to_str().ok()).map(str::to_ascii_lowercase);
        if !host.as_ref().is_some_and(|h| s.hosts.contains(h)) {
            return ApiError::new(
                axum::http::StatusCode::MISDIRECTED_REQUEST,
                format!("this server is not `{}`: open it at {}", host.unwrap_or_default(), s.hosts.join(" or ")),
            )
            .into_response();
        }
    }
    next.run(req).await
}

/// The `Host` values of a server listening on `bind` (and, behind a TLS
/// proxy, of the public names it is reached by).
pub fn hosts_for(bind: std::net::SocketAddr, public: &[String]) -> Vec<String> {
    let port = bind.port();
    let mut v = vec![format!("{}:{port}", bind.ip()).to_ascii_lowercase()];
    if let std::net::IpAddr::V6(ip) = bind.ip() {
        v.push(format!("[{ip}]:{port}"));
    }
    if bind.ip().is_loopback() {
        // The loopback names, with the port or without (a script's client
        // may leave it out): no attacker controls what they resolve to.
        for name in ["localhost", "127.0.0.1", "[::1]"] {
            v.extend([format!("{name}:{port}"), name.to_string()]);
        }
    }
    v.extend(public.iter().map(|h| h.to_ascii_lowercase()));
    v.sort();
    v.dedup();
    v
}

pub fn session_cookie(h: &HeaderMap) -> Option<&str> {
    h.get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|c| c.trim().split_once('='))
        .find(|(k, _)| *k == COOKIE)
        .map(|(_, v)| v)
}

async fn authenticate(s: &AppState, h: &HeaderMap) -> Result<Principal, ApiError> {
    if let Some(auth) = h.get(header::AUTHORIZATION) {
        let secret = auth.to_str().ok().and_then(|v| v.strip_prefix("Bearer ")).map(str::trim);
        let Some(secret) = secret else {
            return Err(ApiError::unauthorized("the Authorization header must be `Bearer <API token>`"));
        };
        return s
            .auth
            .token_principal(&s.store, secret)
            .await?
            .ok_or_else(|| ApiError::unauthorized("unknown, revoked or expired API token"));
    }
    let Some(secret) = session_cookie(h) else {
        return Err(ApiError::unauthorized("log in first (POST /api/login)"));
    };
    s.auth
        .session_principal(&s.store, secret)
        .await?
        .ok_or_else(|| ApiError::unauthorized("your login has expired or ended; log in again"))
}

/// Whether a login or token still holds (a long-lived WebSocket asks).
pub async fn still_valid(s: &AppState, p: &Principal, h: &HeaderMap) -> bool {
    matches!(authenticate(s, h).await, Ok(q) if q.user.id == p.user.id)
}

/// A state-changing request must come from a page of this server. Browsers
/// send `Origin` on every cross-site (and every same-site non-GET fetch)
/// request; clients that are not browsers send neither it nor
/// `Sec-Fetch-Site`, and have no ambient cookie to abuse.
fn same_origin(h: &HeaderMap, behind_proxy: bool) -> Result<(), ApiError> {
    let host = behind_proxy
        .then(|| h.get("x-forwarded-host"))
        .flatten()
        .or_else(|| h.get(header::HOST))
        .and_then(|v| v.to_str().ok());
    // The dashboard is served over http on loopback, https behind the proxy.
    let scheme = if behind_proxy { "https" } else { "http" };
    match h.get(header::ORIGIN).map(|v| v.to_str().unwrap_or("")) {
        Some(origin) => {
            let authority = origin
                .split_once("://")
                .filter(|(s, _)| s.eq_ignore_ascii_case(scheme))
                .map(|(_, a)| a.trim_end_matches('/'));
            match (authority, host) {
                (Some(a), Some(h)) if a.eq_ignore_ascii_case(h) => Ok(()),
                _ => Err(ApiError::forbidden(format!(
                    "cross-site request refused: Origin `{origin}` is not this server ({})",
                    host.unwrap_or("no Host header")
                ))),
            }
        }
        None => match h.get("sec-fetch-site").and_then(|v| v.to_str().ok()) {
            Some("same-origin") | Some("none") | None => Ok(()),
            Some(site) => Err(ApiError::forbidden(format!("cross-site request refused (Sec-Fetch-Site: {site})"))),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(pairs: &[(&'static str, &'static str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.append(*k, v.parse().unwrap());
        }
        h
    }

    #[test]
    fn origin_check() {
        assert!(
            same_origin(&headers(&[("host", "127.0.0.1:8080"), ("origin", "http://127.0.0.1:8080")]), false).is_ok()
        );
        assert!(same_origin(&headers(&[("host", "127.0.0.1:8080"), ("origin", "http://evil.example")]), false).is_err());
        assert!(same_origin(&headers(&[("host", "127.0.0.1:8080"), ("origin", "null")]), false).is_err());
        // The scheme counts: another scheme is another origin.
        assert!(
            same_origin(&headers(&[("host", "127.0.0.1:8080"), ("origin", "ftp://127.0.0.1:8080")]), false).is_err()
        );
        assert!(
            same_origin(&headers(&[("host", "gonio.clinic"), ("origin", "http://gonio.clinic")]), true).is_err(),
            "behind the TLS proxy the dashboard is https"
        );
        assert!(same_origin(&headers(&[("host", "gonio.clinic"), ("origin", "https://gonio.clinic")]), true).is_ok());
        assert!(same_origin(&headers(&[("host", "127.0.0.1:8080")]), false).is_ok(), "not a browser");
        assert!(same_origin(&headers(&[("host", "a"), ("sec-fetch-site", "cross-site")]), false).is_err());
        let proxied = [
            ("host", "127.0.0.1:8080"),
            ("x-forwarded-host", "gonio.clinic.example"),
            ("origin", "https://gonio.clinic.example"),
        ];
        assert!(same_origin(&headers(&proxied), true).is_ok());
        assert!(same_origin(&headers(&proxied), false).is_err(), "X-Forwarded-Host is trusted only behind a proxy");
    }

    #[test]
    fn cookie_among_others() {
        let h = headers(&[("cookie", "theme=dark; gonio_session=abc123; x=y")]);
        assert_eq!(session_cookie(&h), Some("abc123"));
        assert_eq!(session_cookie(&headers(&[("cookie", "gonio_sessionx=1")])), None);
    }
}
