//! Logging in and out, the first-run setup, one's own account and API
//! tokens, and (admins) everyone's accounts. The login cookie is
//! `HttpOnly` (no script reads it), `SameSite=Strict` (no other site's page
//! sends it), `Secure` behind a TLS proxy, and lasts as long as the login.

use std::net::{IpAddr, SocketAddr};

use axum::extract::{ConnectInfo, FromRequestParts, State};
use axum::http::{header, request::Parts, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::{Extension, Json};
use serde::Deserialize;
use serde_json::{json, Value};

use super::audit::{record, record_anonymous, require_admin};
use super::error::{ApiError, ApiResult, Body, Path};
use super::AppState;
use crate::auth::{self, token, unix_now, CreateUserError, Principal, Via, COOKIE};
use crate::records::store::StoreError;

/// The client's address, where the server knows it (not in router tests).
/// Behind the TLS proxy every connection comes from the proxy: the client
/// is the last address the proxy appended to `X-Forwarded-For`.
pub struct ClientAddr(pub Option<IpAddr>);

impl FromRequestParts<AppState> for ClientAddr {
    type Rejection = std::convert::Infallible;
    async fn from_request_parts(parts: &mut Parts, s: &AppState) -> Result<Self, Self::Rejection> {
        let peer = parts.extensions.get::<ConnectInfo<SocketAddr>>().map(|c| c.0.ip());
        // Only a trusted proxy's word: any client that reaches the backend
        // directly could put any address there.
        let forwarded = s
            .auth
            .trusts_forwarding_from(peer)
            .then(|| parts.headers.get("x-forwarded-for"))
            .flatten()
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.rsplit(',').next())
            .and_then(|a| a.trim().parse().ok());
        Ok(ClientAddr(forwarded.or(peer)))
    }
}

fn set_cookie(s: &AppState, secret: &str, max_age: i64) -> (header::HeaderName, HeaderValue) {
    let secure = if s.auth.behind_proxy() { "; Secure" } else { "" };
    let v = format!("{COOKIE}={secret}; Path=/; HttpOnly; SameSite=Strict; Max-Age={max_age}{secure}");
    (header::SET_COOKIE, HeaderValue::from_str(&v).expect("cookie text is ASCII"))
}

fn create_error(e: CreateUserError) -> ApiError {
    match e {
        CreateUserError::Invalid(m) => ApiError::unprocessable(m),
        CreateUserError::Store(e) => e.into(),
    }
}

/// The answer to a successful login or setup: the cookie and who you are.
async fn logged_in(
    s: &AppState,
    user: crate::records::store::accounts::User,
    status: StatusCode,
) -> ApiResult<Response> {
    let (secret, expires_at) = s.auth.open_session(&s.store, user.id).await?;
    let cookie = set_cookie(s, &secret, expires_at - unix_now());
    Ok((status, [cookie], Json(json!({ "user": user, "expires_at": expires_at }))).into_response())
}

#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LoginReq {
    username: String,
    password: String,
}

#[utoipa::path(post, path = "/login", tag = "accounts", request_body = LoginReq, responses((status = 200, description = "Logged in: `{user, expires_at}` and the session cookie", body = serde_json::Value), (status = 401, description = "Wrong username or password", body = super::error::ErrorBody), (status = 429, description = "Too many failed logins; `Retry-After` says when to try again", body = super::error::ErrorBody)))]
pub async fn login(
    State(s): State<AppState>,
    ClientAddr(addr): ClientAddr,
    Body(r): Body<LoginReq>,
) -> ApiResult<Response> {
    // Counted before anything is hashed: a burst gets its share of
    // attempts and `429` for the rest at once.
    let attempt = match s.auth.limiter().begin(&r.username, addr) {
        Ok(a) => a,
        Err(wait) => return Ok(too_many("too many login attempts for this account from this address", wait)),
    };
    let detail = addr.map(|a| a.to_string()).unwrap_or_default();
    // A name no account can have is refused without hashing anything (it
    // tells an attacker nothing: no account has it).
    if auth::check_username(&r.username).is_err() {
        s.auth.limiter().failed(attempt);
        record_anonymous(&s, &r.username, "login.failed", detail).await?;
        return Err(ApiError::unauthorized("wrong username or password"));
    }
    let found = s.store.user_with_hash(&r.username).await?;
    let hash = found.as_ref().map_or_else(|| auth::password::decoy().to_string(), |(_, h)| h.clone());
    let Ok(ok) = s.auth.verify_password(r.password, hash).await else {
        s.auth.limiter().abandoned(attempt);
        return Ok(busy());
    };
    match found {
        Some((user, _)) if ok && !user.disabled => {
            s.auth.limiter().succeeded(attempt);
            let who = Principal::new(user.clone(), Via::Session, String::new(), None);
            record(&s, &who, "login", None, None, detail).await?;
            logged_in(&s, user, StatusCode::OK).await
        }
        _ => {
            s.auth.limiter().failed(attempt);
            record_anonymous(&s, &r.username, "login.failed", detail).await?;
            Err(ApiError::unauthorized("wrong username or password"))
        }
    }
}

/// `429` with `Retry-After`.
fn too_many(what: &str, wait: u64) -> Response {
    let when = if wait < 90 { format!("{wait} s") } else { format!("{} min", wait.div_ceil(60)) };
    let mut res = ApiError::new(StatusCode::TOO_MANY_REQUESTS, format!("{what}; try again in {when}")).into_response();
    res.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from(wait));
    res
}

/// `503` with `Retry-After: 1`: every hashing slot is taken.
fn busy() -> Response {
    let mut res =
        ApiError::new(StatusCode::SERVICE_UNAVAILABLE, "the server is busy checking passwords; try again in a moment")
            .into_response();
    res.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from(1u64));
    res
}

#[utoipa::path(post, path = "/logout", tag = "accounts", responses((status = 200, description = "Logged out; the cookie is cleared", body = serde_json::Value)))]
pub async fn logout(State(s): State<AppState>, Extension(who): Extension<Principal>) -> ApiResult<Response> {
    if who.via != Via::Session {
        return Err(ApiError::unprocessable("an API token is not a login; revoke it at DELETE /api/tokens/{id}"));
    }
    s.store.delete_login_session(&who.secret_digest).await?;
    record(&s, &who, "logout", None, None, "").await?;
    Ok(([set_cookie(&s, "", 0)], Json(json!({ "logged_out": true }))).into_response())
}

#[utoipa::path(get, path = "/setup", tag = "accounts", responses((status = 200, description = "`{needed}`: whether the first account is still to be created (with the secret printed on the server's console)", body = serde_json::Value)))]
pub async fn setup_state(State(s): State<AppState>) -> Json<Value> {
    Json(json!({ "needed": s.auth.setup_pending() }))
}

#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SetupReq {
    /// The one-time secret `gonio serve` printed on its console.
    token: String,
    username: String,
    password: String,
}

#[utoipa::path(post, path = "/setup", tag = "accounts", request_body = SetupReq, responses((status = 201, description = "The first (admin) account, logged in", body = serde_json::Value), (status = 403, description = "Wrong or used setup secret", body = super::error::ErrorBody), (status = 409, description = "Accounts exist already", body = super::error::ErrorBody), (status = 422, description = "Invalid username or password", body = super::error::ErrorBody), (status = 429, description = "Too many wrong secrets", body = super::error::ErrorBody)))]
pub async fn setup(
    State(s): State<AppState>,
    ClientAddr(addr): ClientAddr,
    Body(r): Body<SetupReq>,
) -> ApiResult<Response> {
    if s.store.user_count().await? > 0 {
        return Err(ApiError::conflict("the server has accounts already; log in"));
    }
    // Check the account first, so a typo in the password does not use up
    // the secret.
    auth::check_username(&r.username).map_err(ApiError::unprocessable)?;
    auth::password::check_policy(&r.password).map_err(ApiError::unprocessable)?;
    let attempt = match s.auth.setup_limiter().begin("(setup)", addr) {
        Ok(a) => a,
        Err(wait) => return Ok(too_many("too many wrong setup secrets from this address", wait)),
    };
    if !s.auth.take_setup(r.token.trim()) {
        s.auth.setup_limiter().failed(attempt);
        return Err(ApiError::forbidden("wrong or used setup secret (see the server's console)"));
    }
    s.auth.setup_limiter().succeeded(attempt);
    let user = auth::create_user(&s.store, &r.username, &r.password, "admin").await.map_err(create_error)?;
    let who = Principal::new(user.clone(), Via::Session, String::new(), None);
    record(&s, &who, "setup", None, None, "first admin account").await?;
    logged_in(&s, user, StatusCode::CREATED).await
}

#[utoipa::path(get, path = "/me", tag = "accounts", responses((status = 200, description = "`{user, via, expires_at}`", body = serde_json::Value), (status = 401, description = "Not logged in", body = super::error::ErrorBody)))]
pub async fn me(Extension(who): Extension<Principal>) -> Json<Value> {
    Json(json!({ "user": who.user, "via": who.via, "expires_at": who.expires_at }))
}

#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PasswordReq {
    current: String,
    #[schema(min_length = 10, max_length = 256)]
    new: String,
}

#[utoipa::path(put, path = "/me/password", tag = "accounts", request_body = PasswordReq, responses((status = 200, description = "Changed; every other login of the account ends, this one is renewed", body = serde_json::Value), (status = 403, description = "Wrong current password", body = super::error::ErrorBody), (status = 422, description = "New password refused", body = super::error::ErrorBody)))]
pub async fn change_password(
    State(s): State<AppState>,
    ClientAddr(addr): ClientAddr,
    Extension(who): Extension<Principal>,
    Body(r): Body<PasswordReq>,
) -> ApiResult<Response> {
    // A stolen login must not become a way to guess the password: the
    // current one is limited like a login (its own count) and audited.
    let key = format!("(current password) {}", who.user.username);
    let attempt = match s.auth.limiter().begin(&key, addr) {
        Ok(a) => a,
        Err(wait) => return Ok(too_many("too many wrong current passwords", wait)),
    };
    let (_, hash) = s.store.user_with_hash(&who.user.username).await?.ok_or(StoreError::NotFound)?;
    let Ok(ok) = s.auth.verify_password(r.current, hash).await else {
        s.auth.limiter().abandoned(attempt);
        return Ok(busy());
    };
    if !ok {
        s.auth.limiter().failed(attempt);
        record(&s, &who, "user.password.failed", None, None, "wrong current password").await?;
        return Err(ApiError::forbidden("the current password is wrong"));
    }
    s.auth.limiter().succeeded(attempt);
    let hash = auth::new_password_hash(&r.new).await.map_err(ApiError::unprocessable)?;
    let user = s.store.update_user(who.user.id, None, None, Some(&hash)).await?;
    record(&s, &who, "user.password", None, None, "own password").await?;
    logged_in(&s, user, StatusCode::OK).await
}

#[utoipa::path(get, path = "/users", tag = "accounts", responses((status = 200, description = "`{items}`: every account", body = serde_json::Value), (status = 403, description = "Not an admin", body = super::error::ErrorBody)))]
pub async fn list_users(State(s): State<AppState>, Extension(who): Extension<Principal>) -> ApiResult<Json<Value>> {
    require_admin(&who)?;
    Ok(Json(json!({ "items": s.store.users().await? })))
}

#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewUser {
    #[schema(min_length = 2, max_length = 64, pattern = "^[A-Za-z0-9][A-Za-z0-9._@-]*$")]
    username: String,
    #[schema(min_length = 10, max_length = 256)]
    password: String,
    /// `admin` or `therapist`.
    #[schema(pattern = "^(admin|therapist)$")]
    role: String,
}

#[utoipa::path(post, path = "/users", tag = "accounts", request_body = NewUser, responses((status = 201, description = "The new account", body = crate::records::store::accounts::User), (status = 403, description = "Not an admin", body = super::error::ErrorBody), (status = 409, description = "Username taken", body = super::error::ErrorBody), (status = 422, description = "Invalid username, role or password", body = super::error::ErrorBody)))]
pub async fn create_user(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Body(r): Body<NewUser>,
) -> ApiResult<(StatusCode, Json<Value>)> {
    require_admin(&who)?;
    let user = auth::create_user(&s.store, &r.username, &r.password, &r.role).await.map_err(create_error)?;
    record(&s, &who, "user.create", None, None, format!("{} ({})", user.username, user.role)).await?;
    Ok((StatusCode::CREATED, Json(json!(user))))
}

#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UserPatch {
    #[schema(pattern = "^(admin|therapist)$")]
    role: Option<String>,
    disabled: Option<bool>,
    /// A new password (the account's logins end).
    #[schema(min_length = 10, max_length = 256)]
    password: Option<String>,
}

#[utoipa::path(put, path = "/users/{id}", tag = "accounts", params(("id" = i64, Path, description = "Account id")), request_body = UserPatch, responses((status = 200, description = "The changed account", body = crate::records::store::accounts::User), (status = 403, description = "Not an admin", body = super::error::ErrorBody), (status = 404, description = "Unknown id", body = super::error::ErrorBody), (status = 409, description = "Would leave no enabled admin", body = super::error::ErrorBody), (status = 422, description = "Invalid role or password", body = super::error::ErrorBody)))]
pub async fn update_user(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
    Body(r): Body<UserPatch>,
) -> ApiResult<Json<Value>> {
    require_admin(&who)?;
    if let Some(role) = &r.role {
        auth::Role::from_name(role)
            .ok_or_else(|| ApiError::unprocessable(format!("unknown role `{role}` (admin, therapist)")))?;
    }
    let hash = match r.password {
        Some(p) => Some(auth::new_password_hash(&p).await.map_err(ApiError::unprocessable)?),
        None => None,
    };
    let user = s.store.update_user(id, r.role.as_deref(), r.disabled, hash.as_deref()).await.map_err(|e| match e {
        StoreError::NotFound => ApiError::not_found(format!("account {id} not found")),
        e => e.into(),
    })?;
    let what = [
        r.role.as_ref().map(|r| format!("role {r}")),
        r.disabled.map(|d| if d { "disabled".into() } else { "enabled".into() }),
        hash.as_ref().map(|_| "password reset".into()),
    ];
    let detail = format!("{}: {}", user.username, what.into_iter().flatten().collect::<Vec<_>>().join(", "));
    record(&s, &who, "user.update", None, None, detail).await?;
    Ok(Json(json!(user)))
}

#[utoipa::path(post, path = "/users/{id}/unlock", tag = "accounts", params(("id" = i64, Path, description = "Account id")), responses((status = 200, description = "`{addresses}`: how many addresses had to wait before trying this account again; none has to now", body = serde_json::Value), (status = 403, description = "Not an admin", body = super::error::ErrorBody), (status = 404, description = "Unknown id", body = super::error::ErrorBody)))]
pub async fn unlock_user(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Value>> {
    require_admin(&who)?;
    let user = s.store.user(id).await.map_err(|e| match e {
        StoreError::NotFound => ApiError::not_found(format!("account {id} not found")),
        e => e.into(),
    })?;
    let n = s.auth.limiter().unlock(&user.username);
    record(&s, &who, "user.unlock", None, None, format!("{}: {n} waiting addresses", user.username)).await?;
    Ok(Json(json!({ "addresses": n })))
}

#[utoipa::path(get, path = "/tokens", tag = "accounts", responses((status = 200, description = "`{items}`: your API tokens (never their secrets)", body = serde_json::Value)))]
pub async fn list_tokens(State(s): State<AppState>, Extension(who): Extension<Principal>) -> ApiResult<Json<Value>> {
    Ok(Json(json!({ "items": s.store.api_tokens(who.user.id).await? })))
}

#[derive(Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewToken {
    /// What it is for ("nightly export", …).
    #[schema(min_length = 1, max_length = 100, pattern = "\\S")]
    name: String,
    /// Lifetime in days; default 90.
    #[schema(minimum = 1, maximum = 365)]
    #[serde(default, deserialize_with = "crate::json::integer")]
    days: Option<i64>,
}

#[utoipa::path(post, path = "/tokens", tag = "accounts", request_body = NewToken, responses((status = 201, description = "`{id, name, token, expires_at}`: the secret is shown this once. Use it as `Authorization: Bearer <token>` for GET requests", body = serde_json::Value), (status = 403, description = "Made with a token (log in to make tokens)", body = super::error::ErrorBody), (status = 422, description = "Invalid name or lifetime", body = super::error::ErrorBody)))]
pub async fn create_token(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Body(r): Body<NewToken>,
) -> ApiResult<(StatusCode, Json<Value>)> {
    let days = r.days.unwrap_or(90);
    if !(1..=365).contains(&days) {
        return Err(ApiError::unprocessable("`days` must be between 1 and 365"));
    }
    if r.name.trim().is_empty() || r.name.chars().count() > 100 {
        return Err(ApiError::unprocessable("`name` must be 1–100 characters"));
    }
    let secret = format!("{}{}", token::API_PREFIX, token::new_secret());
    let expires_at = unix_now() + days * 86_400;
    let t = s.store.create_api_token(who.user.id, r.name.trim(), &token::digest(&secret), Some(expires_at)).await?;
    record(&s, &who, "token.create", None, None, t.name.clone()).await?;
    Ok((StatusCode::CREATED, Json(json!({ "id": t.id, "name": t.name, "token": secret, "expires_at": expires_at }))))
}

#[utoipa::path(delete, path = "/tokens/{id}", tag = "accounts", params(("id" = i64, Path, description = "Token id")), responses((status = 200, description = "Revoked", body = serde_json::Value), (status = 404, description = "Not one of your tokens", body = super::error::ErrorBody)))]
pub async fn delete_token(
    State(s): State<AppState>,
    Extension(who): Extension<Principal>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Value>> {
    s.store.delete_api_token(who.user.id, id).await.map_err(|e| match e {
        StoreError::NotFound => ApiError::not_found(format!("you have no token {id}")),
        e => e.into(),
    })?;
    record(&s, &who, "token.delete", None, None, id.to_string()).await?;
    Ok(Json(json!({ "revoked": id })))
}

/// For the WebSocket: the headers it was opened with, to re-check its
/// login while it stays open.
pub fn credentials(h: &HeaderMap) -> HeaderMap {
    let mut out = HeaderMap::new();
    for k in [header::COOKIE, header::AUTHORIZATION] {
        for v in h.get_all(&k) {
            out.append(k.clone(), v.clone());
        }
    }
    out
}
