//! Accounts, login sessions, API tokens and the audit log: their SQL.
//! Tokens arrive here already hashed (see `auth::token`); nothing in the
//! database lets anyone log in.

use super::on_pool;
use sqlx::Row;

use super::{now, Store, StoreError, StoreResult};

/// An account, without its password hash.
#[derive(Clone, Debug, serde::Serialize, sqlx::FromRow, PartialEq, utoipa::ToSchema)]
pub struct User {
    pub id: i64,
    pub username: String,
    /// `admin` or `therapist`.
    pub role: String,
    pub disabled: bool,
    pub created_at: String,
}

const USER_COLUMNS: &str = "id, username, role, disabled, created_at";

/// A personal API token as listed (the secret itself is shown once, at
/// creation, and never stored).
#[derive(Clone, Debug, serde::Serialize, sqlx::FromRow, PartialEq, utoipa::ToSchema)]
pub struct ApiToken {
    pub id: i64,
    pub name: String,
    pub created_at: String,
    /// Unix seconds; null: until revoked.
    pub expires_at: Option<i64>,
    pub last_used_at: Option<String>,
}

/// One audit entry to write.
#[derive(Clone, Debug, Default)]
pub struct AuditEntry<'a> {
    pub user_id: Option<i64>,
    pub username: &'a str,
    /// `session`, `token`, or empty for a caller not authenticated.
    pub via: &'a str,
    pub action: &'a str,
    pub patient_id: Option<i64>,
    pub session_id: Option<i64>,
    pub detail: String,
}

/// What an audit entry keeps of a caller-supplied text at most (a
/// 60 000-character username was stored as it was).
pub const AUDIT_TEXT_MAX: usize = 200;

/// `text` cut to [`AUDIT_TEXT_MAX`] characters, saying that it was.
pub fn audit_text(text: &str) -> std::borrow::Cow<'_, str> {
    match text.char_indices().nth(AUDIT_TEXT_MAX) {
        None => text.into(),
        Some((i, _)) => format!("{}… ({} characters)", &text[..i], text.chars().count()).into(),
    }
}

/// One audit entry as stored.
#[derive(Clone, Debug, serde::Serialize, sqlx::FromRow, PartialEq, utoipa::ToSchema)]
pub struct AuditRow {
    pub id: i64,
    pub at: String,
    pub user_id: Option<i64>,
    pub username: String,
    pub via: String,
    pub action: String,
    pub patient_id: Option<i64>,
    pub session_id: Option<i64>,
    pub detail: String,
}

#[derive(Clone, Debug, Default)]
pub struct AuditQuery {
    pub patient_id: Option<i64>,
    pub username: Option<String>,
    pub action: Option<String>,
    pub limit: i64,
    pub offset: i64,
}

impl Store {
    pub async fn user_count(&self) -> StoreResult<i64> {
        on_pool!(&self.pool, p => {
            Ok(sqlx::query("SELECT COUNT(*) FROM users").fetch_one(p).await?.try_get(0)?)
        })
    }

    /// A new account; a taken username is `Conflict`.
    pub async fn create_user(&self, username: &str, password_hash: &str, role: &str) -> StoreResult<User> {
        on_pool!(&self.pool, p => {
            sqlx::query_as::<_, User>(&format!(
                "INSERT INTO users (username, password_hash, role, created_at) VALUES ($1, $2, $3, $4) RETURNING {USER_COLUMNS}"
            ))
            .bind(username)
            .bind(password_hash)
            .bind(role)
            .bind(now())
            .fetch_one(p)
            .await
            .map_err(|e| match StoreError::from(e) {
                StoreError::Conflict(_) => StoreError::Conflict(format!("the username `{username}` is taken")),
                e => e,
            })
        })
    }

    /// The account and its password hash, by name.
    pub async fn user_with_hash(&self, username: &str) -> StoreResult<Option<(User, String)>> {
        on_pool!(&self.pool, p => {
            let row = sqlx::query(&format!("SELECT {USER_COLUMNS}, password_hash FROM users WHERE username = $1"))
                .bind(username)
                .fetch_optional(p)
                .await?;
            let Some(row) = row else { return Ok(None) };
            let user = <User as sqlx::FromRow<_>>::from_row(&row)?;
            Ok(Some((user, row.try_get("password_hash")?)))
        })
    }

    pub async fn user(&self, id: i64) -> StoreResult<User> {
        on_pool!(&self.pool, p => {
            Ok(sqlx::query_as::<_, User>(&format!("SELECT {USER_COLUMNS} FROM users WHERE id = $1"))
                .bind(id)
                .fetch_one(p)
                .await?)
        })
    }

    pub async fn users(&self) -> StoreResult<Vec<User>> {
        on_pool!(&self.pool, p => {
            Ok(sqlx::query_as::<_, User>(&format!("SELECT {USER_COLUMNS} FROM users ORDER BY username"))
                .fetch_all(p)
                .await?)
        })
    }

    /// Changes an account. Refused (`Conflict`) where it would leave no
    /// enabled admin: the clinic would be locked out of its own server.
    /// A new password or a disabled account ends the account's logins.
    pub async fn update_user(
        &self,
        id: i64,
        role: Option<&str>,
        disabled: Option<bool>,
        password_hash: Option<&str>,
    ) -> StoreResult<User> {
        on_pool!(&self.pool, p => {
            let mut tx = p.begin().await?;
            let r = sqlx::query(
                "UPDATE users SET role = COALESCE($1, role), disabled = COALESCE($2, disabled), \
                 password_hash = COALESCE($3, password_hash) WHERE id = $4",
            )
            .bind(role)
            .bind(disabled)
            .bind(password_hash)
            .bind(id)
            .execute(&mut *tx)
            .await?;
            if r.rows_affected() == 0 {
                return Err(StoreError::NotFound);
            }
            let admins: i64 = sqlx::query("SELECT COUNT(*) FROM users WHERE role = 'admin' AND NOT disabled")
                .fetch_one(&mut *tx)
                .await?
                .try_get(0)?;
            if admins == 0 {
                return Err(StoreError::Conflict("this would leave no enabled admin account".into()));
            }
            // A new password or a disabled account ends every credential made
            // with the old one: logins and API tokens alike (a token surviving a
            // reset would outlive the very leak the reset answers).
            if password_hash.is_some() || disabled == Some(true) {
                sqlx::query("DELETE FROM login_sessions WHERE user_id = $1").bind(id).execute(&mut *tx).await?;
                sqlx::query("DELETE FROM api_tokens WHERE user_id = $1").bind(id).execute(&mut *tx).await?;
            }
            tx.commit().await?;
            self.user(id).await
        })
    }

    pub async fn create_login_session(
        &self,
        token_hash: &str,
        user_id: i64,
        now_s: i64,
        expires_at: i64,
    ) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            sqlx::query(
                "INSERT INTO login_sessions (token_hash, user_id, created_at, expires_at, last_seen_at) VALUES ($1, $2, $3, $4, $5)",
            )
            .bind(token_hash)
            .bind(user_id)
            .bind(now())
            .bind(expires_at)
            .bind(now_s)
            .execute(p)
            .await?;
            Ok(())
        })
    }

    /// The enabled account behind a login session, with the session's
    /// expiry and last use (Unix seconds).
    pub async fn login_session(&self, token_hash: &str) -> StoreResult<Option<(User, i64, i64)>> {
        on_pool!(&self.pool, p => {
            let row = sqlx::query(
                "SELECT u.id, u.username, u.role, u.disabled, u.created_at, s.expires_at, s.last_seen_at \
                 FROM login_sessions s JOIN users u ON u.id = s.user_id WHERE s.token_hash = $1 AND NOT u.disabled",
            )
            .bind(token_hash)
            .fetch_optional(p)
            .await?;
            let Some(row) = row else { return Ok(None) };
            let user = <User as sqlx::FromRow<_>>::from_row(&row)?;
            Ok(Some((user, row.try_get("expires_at")?, row.try_get("last_seen_at")?)))
        })
    }

    pub async fn touch_login_session(&self, token_hash: &str, now_s: i64) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            sqlx::query("UPDATE login_sessions SET last_seen_at = $1 WHERE token_hash = $2")
                .bind(now_s)
                .bind(token_hash)
                .execute(p)
                .await?;
            Ok(())
        })
    }

    pub async fn delete_login_session(&self, token_hash: &str) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            sqlx::query("DELETE FROM login_sessions WHERE token_hash = $1").bind(token_hash).execute(p).await?;
            Ok(())
        })
    }

    /// Drops expired login sessions (they are refused anyway; this keeps
    /// the table small).
    pub async fn purge_login_sessions(&self, now_s: i64) -> StoreResult<u64> {
        on_pool!(&self.pool, p => {
            Ok(sqlx::query("DELETE FROM login_sessions WHERE expires_at < $1")
                .bind(now_s)
                .execute(p)
                .await?
                .rows_affected())
        })
    }

    pub async fn create_api_token(
        &self,
        user_id: i64,
        name: &str,
        token_hash: &str,
        expires_at: Option<i64>,
    ) -> StoreResult<ApiToken> {
        on_pool!(&self.pool, p => {
            Ok(sqlx::query_as::<_, ApiToken>(
                "INSERT INTO api_tokens (user_id, name, token_hash, created_at, expires_at) VALUES ($1, $2, $3, $4, $5) \
                 RETURNING id, name, created_at, expires_at, last_used_at",
            )
            .bind(user_id)
            .bind(name)
            .bind(token_hash)
            .bind(now())
            .bind(expires_at)
            .fetch_one(p)
            .await?)
        })
    }

    pub async fn api_tokens(&self, user_id: i64) -> StoreResult<Vec<ApiToken>> {
        on_pool!(&self.pool, p => {
            Ok(sqlx::query_as::<_, ApiToken>(
                "SELECT id, name, created_at, expires_at, last_used_at FROM api_tokens WHERE user_id = $1 ORDER BY id",
            )
            .bind(user_id)
            .fetch_all(p)
            .await?)
        })
    }

    /// Revokes one of the user's own tokens.
    pub async fn delete_api_token(&self, user_id: i64, id: i64) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            let r = sqlx::query("DELETE FROM api_tokens WHERE id = $1 AND user_id = $2")
                .bind(id)
                .bind(user_id)
                .execute(p)
                .await?;
            if r.rows_affected() == 0 {
                return Err(StoreError::NotFound);
            }
            Ok(())
        })
    }

    /// The enabled account behind an unexpired API token (and marks it used).
    pub async fn api_token_user(&self, token_hash: &str, now_s: i64) -> StoreResult<Option<User>> {
        on_pool!(&self.pool, p => {
            let user = sqlx::query_as::<_, User>(
                "SELECT u.id, u.username, u.role, u.disabled, u.created_at FROM api_tokens t JOIN users u ON u.id = t.user_id \
                 WHERE t.token_hash = $1 AND NOT u.disabled AND (t.expires_at IS NULL OR t.expires_at > $2)",
            )
            .bind(token_hash)
            .bind(now_s)
            .fetch_optional(p)
            .await?;
            if user.is_some() {
                sqlx::query("UPDATE api_tokens SET last_used_at = $1 WHERE token_hash = $2")
                    .bind(now())
                    .bind(token_hash)
                    .execute(p)
                    .await?;
            }
            Ok(user)
        })
    }

    pub async fn audit(&self, e: &AuditEntry<'_>) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            sqlx::query(
                "INSERT INTO audit_log (at, user_id, username, via, action, patient_id, session_id, detail) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
            )
            .bind(now())
            .bind(e.user_id)
            .bind(audit_text(e.username).as_ref())
            .bind(e.via)
            .bind(e.action)
            .bind(e.patient_id)
            .bind(e.session_id)
            .bind(audit_text(&e.detail).as_ref())
            .execute(p)
            .await?;
            Ok(())
        })
    }

    /// Audit entries, newest first.
    pub async fn audit_log(&self, q: &AuditQuery) -> StoreResult<(Vec<AuditRow>, i64)> {
        on_pool!(&self.pool, p => {
            let filter =
                "WHERE (CAST($1 AS BIGINT) IS NULL OR patient_id = $1) AND (CAST($2 AS TEXT) IS NULL OR username = $2) \
                          AND (CAST($3 AS TEXT) IS NULL OR action = $3)";
            let rows = sqlx::query_as::<_, AuditRow>(&format!(
                "SELECT id, at, user_id, username, via, action, patient_id, session_id, detail FROM audit_log {filter} \
                 ORDER BY id DESC LIMIT $4 OFFSET $5"
            ))
            .bind(q.patient_id)
            .bind(&q.username)
            .bind(&q.action)
            .bind(q.limit)
            .bind(q.offset)
            .fetch_all(p)
            .await?;
            let total: i64 = sqlx::query(&format!("SELECT COUNT(*) FROM audit_log {filter}"))
                .bind(q.patient_id)
                .bind(&q.username)
                .bind(&q.action)
                .fetch_one(p)
                .await?
                .try_get(0)?;
            Ok((rows, total))
        })
    }
}
