//! What several integration tests share: an account and its login, made
//! the way a user makes them (the account in the database, the login
//! through `POST /api/login`).
#![allow(dead_code)]

use axum::body::Body as HttpBody;
use axum::http::{Request, StatusCode};
use gonio::store::Store;
use tower::ServiceExt;

pub const PASSWORD: &str = "elbow-flexion-42";

/// Creates the account and logs it in; returns the `Cookie` header value.
pub async fn login_as(router: &axum::Router, store: &Store, name: &str, role: &str) -> String {
    gonio::auth::create_user(store, name, PASSWORD, role).await.unwrap();
    login(router, name, PASSWORD).await.expect("the new account logs in")
}

/// Logs in; the `Cookie` header value, or the refusal's status.
pub async fn login(router: &axum::Router, name: &str, password: &str) -> Result<String, StatusCode> {
    let body = serde_json::json!({ "username": name, "password": password }).to_string();
    let req =
        Request::post("/api/login").header("content-type", "application/json").body(HttpBody::from(body)).unwrap();
    let resp = router.clone().oneshot(req).await.unwrap();
    if resp.status() != StatusCode::OK {
        return Err(resp.status());
    }
    let cookie = resp.headers().get("set-cookie").expect("a login sets the cookie").to_str().unwrap();
    Ok(cookie.split(';').next().unwrap().to_string())
}
