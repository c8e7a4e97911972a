//! Who may use the server: roles, the authenticated caller, login sessions
//! and the first-run setup secret. The HTTP side (cookies, the guard in
//! front of every route, the login routes) is in `api::guard` and
//! `api::accounts`; this module knows no HTTP.

pub mod limiter;
pub mod password;
pub mod token;

use std::sync::{Arc, Mutex};

use crate::records::store::accounts::User;
use crate::records::store::{Store, StoreResult};

/// Name of the login cookie.
pub const COOKIE: &str = "gonio_session";

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Everything a therapist may, plus accounts, the audit log and
    /// deleting patients.
    Admin,
    /// Devices, recording, patients and sessions.
    Therapist,
}

impl Role {
    pub fn from_name(s: &str) -> Option<Role> {
        match s {
            "admin" => Some(Role::Admin),
            "therapist" => Some(Role::Therapist),
            _ => None,
        }
    }
}

/// How the caller proved who they are.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Via {
    /// The login cookie (the dashboard, or a script that logged in).
    Session,
    /// A personal API token (`Authorization: Bearer gonio_…`): read-only.
    Token,
}

/// The authenticated caller of a request.
#[derive(Clone, Debug)]
pub struct Principal {
    pub user: User,
    pub role: Role,
    pub via: Via,
    /// Digest of the login session's or token's secret.
    pub secret_digest: String,
    /// Unix seconds; `None` for a token without expiry.
    pub expires_at: Option<i64>,
}

impl Principal {
    /// The caller `user` proved to be; the role is read off the account.
    pub fn new(user: User, via: Via, secret_digest: String, expires_at: Option<i64>) -> Principal {
        let role = Role::from_name(&user.role).unwrap_or(Role::Therapist);
        Principal { user, role, via, secret_digest, expires_at }
    }
}

/// Lifetimes of a login.
#[derive(Clone, Copy, Debug)]
pub struct Lifetimes {
    /// From login on, whatever happens (a working day).
    pub absolute_s: i64,
    /// Without any request (an open live view counts) the login ends.
    pub idle_s: i64,
    /// How often an open live view re-checks its login (and keeps it
    /// alive: watching the live view is using the server).
    pub live_recheck_s: u64,
}

impl Default for Lifetimes {
    fn default() -> Self {
        Lifetimes { absolute_s: 12 * 3600, idle_s: 3600, live_recheck_s: 30 }
    }
}

/// The server's authentication state.
#[derive(Clone, Default)]
pub struct Auth {
    inner: Arc<Inner>,
}

#[derive(Default)]
struct Inner {
    limiter: limiter::Limiter,
    /// The setup secret's own count: failed logins cannot block the
    /// operator's real secret, nor the other way round.
    setup_limiter: limiter::Limiter,
    hashing: Hashing,
    /// Digest of the one-time first-run secret, while no account exists.
    setup: Mutex<Option<String>>,
    lifetimes: Lifetimes,
    /// Behind a TLS proxy: the cookie is `Secure`, `X-Forwarded-Host`
    /// names the public host.
    behind_proxy: bool,
    /// The proxies whose `X-Forwarded-For` is believed (empty: loopback,
    /// where a TLS proxy on the same machine connects from).
    trusted_proxies: Vec<std::net::IpAddr>,
}

pub fn unix_now() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs() as i64)
}

impl Auth {
    pub fn new(lifetimes: Lifetimes, behind_proxy: bool) -> Auth {
        Auth { inner: Arc::new(Inner { lifetimes, behind_proxy, ..Default::default() }) }
    }

    pub fn lifetimes(&self) -> Lifetimes {
        self.inner.lifetimes
    }

    pub fn behind_proxy(&self) -> bool {
        self.inner.behind_proxy
    }

    /// Behind the proxy, with these proxy addresses trusted to name clients.
    pub fn with_trusted_proxies(lifetimes: Lifetimes, proxies: Vec<std::net::IpAddr>) -> Auth {
        Auth {
            inner: Arc::new(Inner { lifetimes, behind_proxy: true, trusted_proxies: proxies, ..Default::default() }),
        }
    }

    /// Whether a connection from `peer` may name its client in
    /// `X-Forwarded-For`: behind the proxy, from a trusted proxy only.
    pub fn trusts_forwarding_from(&self, peer: Option<std::net::IpAddr>) -> bool {
        if !self.inner.behind_proxy {
            return false;
        }
        match peer {
            // In-process (no socket): what the caller says.
            None => true,
            Some(p) if self.inner.trusted_proxies.is_empty() => p.is_loopback(),
            Some(p) => self.inner.trusted_proxies.contains(&p),
        }
    }

    pub fn limiter(&self) -> &limiter::Limiter {
        &self.inner.limiter
    }

    pub fn setup_limiter(&self) -> &limiter::Limiter {
        &self.inner.setup_limiter
    }

    /// Verifies a password on this server's hashing threads; `Busy` at once
    /// when their queue is full.
    pub async fn verify_password(&self, password: String, phc: String) -> Result<bool, Busy> {
        let (tx, rx) = tokio::sync::oneshot::channel();
        let job: Job = Box::new(move || {
            let _ = tx.send(password::verify(&password, &phc));
        });
        self.inner.hashing.jobs.try_send(job).map_err(|_| Busy)?;
        rx.await.map_err(|_| Busy)
    }

    /// A new first-run secret (to print on the console); replaces any
    /// earlier one.
    pub fn arm_setup(&self) -> String {
        let secret = token::new_secret();
        *self.inner.setup.lock().unwrap() = Some(token::digest(&secret));
        secret
    }

    pub fn setup_pending(&self) -> bool {
        self.inner.setup.lock().unwrap().is_some()
    }

    /// Uses up the first-run secret if `secret` is it.
    pub fn take_setup(&self, secret: &str) -> bool {
        let mut s = self.inner.setup.lock().unwrap();
        let ok = s.as_deref().is_some_and(|d| token::same(d, &token::digest(secret)));
        if ok {
            *s = None;
        }
        ok
    }

    /// Opens a login session; returns the secret for the cookie and its
    /// expiry (Unix seconds).
    pub async fn open_session(&self, store: &Store, user_id: i64) -> StoreResult<(String, i64)> {
        let now = unix_now();
        let secret = token::new_secret();
        let expires = now + self.inner.lifetimes.absolute_s;
        store.create_login_session(&token::digest(&secret), user_id, now, expires).await?;
        Ok((secret, expires))
    }

    /// The caller behind a login cookie's secret, if the login is still
    /// valid (and notes the use); an expired or idle one is deleted.
    pub async fn session_principal(&self, store: &Store, secret: &str) -> StoreResult<Option<Principal>> {
        let digest = token::digest(secret);
        let Some((user, expires_at, last_seen)) = store.login_session(&digest).await? else { return Ok(None) };
        let now = unix_now();
        if now >= expires_at || now - last_seen >= self.inner.lifetimes.idle_s {
            store.delete_login_session(&digest).await?;
            return Ok(None);
        }
        // One write a minute at most, not one per request.
        if now - last_seen >= 60 {
            store.touch_login_session(&digest, now).await?;
        }
        Ok(Some(Principal::new(user, Via::Session, digest, Some(expires_at))))
    }

    pub async fn token_principal(&self, store: &Store, secret: &str) -> StoreResult<Option<Principal>> {
        if !secret.starts_with(token::API_PREFIX) {
            return Ok(None);
        }
        let digest = token::digest(secret);
        let Some(user) = store.api_token_user(&digest, unix_now()).await? else { return Ok(None) };
        Ok(Some(Principal::new(user, Via::Token, digest, None)))
    }
}

/// Creates an account after checking the name, role and password policy
/// (the one way accounts are made: API, first-run setup, `gonio user add`).
pub async fn create_user(store: &Store, username: &str, password: &str, role: &str) -> Result<User, CreateUserError> {
    check_username(username).map_err(CreateUserError::Invalid)?;
    if Role::from_name(role).is_none() {
        return Err(CreateUserError::Invalid(format!("unknown role `{role}` (admin, therapist)")));
    }
    let hash = new_password_hash(password).await.map_err(CreateUserError::Invalid)?;
    store.create_user(username, &hash, role).await.map_err(CreateUserError::Store)
}

#[derive(Debug)]
pub enum CreateUserError {
    Invalid(String),
    Store(crate::records::store::StoreError),
}

impl std::fmt::Display for CreateUserError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CreateUserError::Invalid(m) => write!(f, "{m}"),
            CreateUserError::Store(e) => write!(f, "{e}"),
        }
    }
}

pub fn check_username(name: &str) -> Result<(), String> {
    let ok = (2..=64).contains(&name.len())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || "._-@".contains(c))
        && name.chars().next().is_some_and(|c| c.is_ascii_alphanumeric());
    if ok {
        Ok(())
    } else {
        Err("a username is 2–64 characters: letters, digits and . _ - @, starting with a letter or digit".into())
    }
}

/// Requests that may wait for a hashing thread; past them the answer is
/// "busy" at once.
pub const HASHING_QUEUE: usize = 8;

/// Threads that verify passwords: all cores but one, so a flood of logins
/// leaves a core to everything else. Each hash takes 19 MiB and tens of
/// milliseconds on purpose; on threads of their own the memory is the same
/// few buffers reused (on the blocking pool, every thread's allocator kept
/// its own: 250 parallel logins once took 4.7 GB, and 357 MB with the
/// hashes limited but spread over the pool's threads).
pub fn hashing_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get().saturating_sub(1)).max(1)
}

/// The server is hashing as many passwords as it will: try again shortly.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Busy;

type Job = Box<dyn FnOnce() + Send>;

/// A server's password-verifying threads and their bounded queue.
struct Hashing {
    jobs: std::sync::mpsc::SyncSender<Job>,
}

impl Default for Hashing {
    fn default() -> Self {
        let (jobs, rx) = std::sync::mpsc::sync_channel::<Job>(HASHING_QUEUE);
        let rx = Arc::new(Mutex::new(rx));
        for k in 0..hashing_threads() {
            let rx = rx.clone();
            let spawned = std::thread::Builder::new().name(format!("gonio-hash-{k}")).spawn(move || loop {
                let job = match rx.lock() {
                    Ok(r) => r.recv(),
                    Err(_) => return,
                };
                match job {
                    Ok(job) => job(),
                    // The server (its Auth) is gone.
                    Err(_) => return,
                }
            });
            if spawned.is_err() {
                break;
            }
        }
        Hashing { jobs }
    }
}

/// Checks a new password against the policy and hashes it, off the async
/// threads (argon2 takes tens of milliseconds on purpose).
pub async fn new_password_hash(password: &str) -> Result<String, String> {
    password::check_policy(password)?;
    let pw = password.to_string();
    tokio::task::spawn_blocking(move || password::hash(&pw)).await.map_err(|e| e.to_string())?
}
