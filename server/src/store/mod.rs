//! All database code: the one place that knows SQL. Every statement is
//! written to run unchanged on PostgreSQL as well (`$n` placeholders,
//! `RETURNING`, portable types), so a multi-clinic deployment only swaps the
//! pool type here.
//!
//! SQLite set-up: WAL journal (readers never block the recorder), a busy
//! timeout (a second writer waits instead of failing), `synchronous=FULL`
//! (each commit is on disk when it returns: with one commit per second of
//! recording, a crash or power cut loses at most that second), foreign keys
//! on, and an integrity check at start-up.

pub mod chunk;

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Row, SqlitePool};

pub use chunk::Record;

#[derive(Clone)]
pub struct Store {
    pool: SqlitePool,
}

/// A database failure, sorted into what the operator can act on.
#[derive(Debug, Clone, PartialEq)]
pub enum StoreError {
    /// The disk (or quota) is full: free space; nothing is lost while the
    /// server keeps the pending data.
    DiskFull(String),
    /// Another process holds the database too long.
    Locked(String),
    NotFound,
    Other(String),
}

impl std::fmt::Display for StoreError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StoreError::DiskFull(m) => write!(f, "database disk full: {m}"),
            StoreError::Locked(m) => write!(f, "database locked: {m}"),
            StoreError::NotFound => write!(f, "not found"),
            StoreError::Other(m) => write!(f, "database error: {m}"),
        }
    }
}

impl std::error::Error for StoreError {}

impl From<sqlx::Error> for StoreError {
    fn from(e: sqlx::Error) -> Self {
        if let sqlx::Error::RowNotFound = e {
            return StoreError::NotFound;
        }
        let msg = e.to_string();
        let code = e.as_database_error().and_then(|d| d.code().map(|c| c.into_owned())).unwrap_or_default();
        // SQLITE_FULL = 13, SQLITE_BUSY = 5, SQLITE_LOCKED = 6.
        if code == "13" || msg.contains("database or disk is full") {
            StoreError::DiskFull(msg)
        } else if code == "5" || code == "6" || msg.contains("database is locked") {
            StoreError::Locked(msg)
        } else {
            StoreError::Other(msg)
        }
    }
}

pub type StoreResult<T> = Result<T, StoreError>;

fn now() -> String {
    // RFC 3339 UTC without pulling in a date crate.
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    format_utc(d.as_secs() as i64, d.subsec_millis())
}

/// Civil date from Unix seconds (Howard Hinnant's algorithm).
pub fn format_utc(secs: i64, millis: u32) -> String {
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{millis:03}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// One chunk ready to be written.
#[derive(Clone, Debug)]
pub struct Chunk {
    pub session_id: i64,
    pub stream: String,
    pub seq: i64,
    pub records: Vec<Record>,
}

impl Store {
    /// Opens (creating if needed) and migrates the database at `path`.
    pub async fn open(path: &Path) -> StoreResult<Store> {
        if let Some(dir) = path.parent() {
            if !dir.as_os_str().is_empty() {
                std::fs::create_dir_all(dir).map_err(|e| StoreError::Other(format!("{}: {e}", dir.display())))?;
            }
        }
        let opts = SqliteConnectOptions::from_str(&format!("sqlite://{}", path.display()))
            .map_err(StoreError::from)?
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Full)
            .busy_timeout(Duration::from_secs(5))
            .foreign_keys(true);
        let pool = SqlitePoolOptions::new().max_connections(4).connect_with(opts).await?;
        let store = Store { pool };
        store.check_integrity().await?;
        sqlx::migrate!("../migrations").run(&store.pool).await.map_err(|e| StoreError::Other(e.to_string()))?;
        Ok(store)
    }

    pub fn pool(&self) -> &SqlitePool {
        &self.pool
    }

    async fn check_integrity(&self) -> StoreResult<()> {
        let row = sqlx::query("PRAGMA quick_check").fetch_one(&self.pool).await?;
        let verdict: String = row.try_get(0)?;
        if verdict != "ok" {
            return Err(StoreError::Other(format!("integrity check failed: {verdict} (restore from a backup)")));
        }
        Ok(())
    }

    /// A new recording session; returns its id.
    pub async fn create_session(&self, new: &NewSession) -> StoreResult<i64> {
        let row = sqlx::query(
            "INSERT INTO sessions (patient_id, therapist, started_at, protocol, configuration, inclination_deg, \
             algorithm, algorithm_params, method, notes, status) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, 'created') RETURNING id",
        )
        .bind(new.patient_id)
        .bind(&new.therapist)
        .bind(now())
        .bind(&new.protocol)
        .bind(&new.configuration)
        .bind(new.inclination_deg)
        .bind(&new.algorithm)
        .bind(&new.algorithm_params)
        .bind(&new.method)
        .bind(&new.notes)
        .fetch_one(&self.pool)
        .await?;
        Ok(row.try_get(0)?)
    }

    pub async fn set_session_status(&self, id: i64, status: &str) -> StoreResult<()> {
        let ended = if status == "recording" { None } else { Some(now()) };
        let r = sqlx::query("UPDATE sessions SET status = $1, ended_at = COALESCE($2, ended_at) WHERE id = $3")
            .bind(status)
            .bind(ended)
            .bind(id)
            .execute(&self.pool)
            .await?;
        if r.rows_affected() == 0 {
            return Err(StoreError::NotFound);
        }
        Ok(())
    }

    /// Stores what every board announced (JSON), the relative offset.
    pub async fn set_session_setup(&self, id: i64, devices_json: &str, offset_deg: Option<f64>) -> StoreResult<()> {
        sqlx::query("UPDATE sessions SET devices = $1, relative_offset_deg = $2 WHERE id = $3")
            .bind(devices_json)
            .bind(offset_deg)
            .bind(id)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    /// Appends a device fault to the session's record (it goes on).
    pub async fn add_session_fault(&self, id: i64, fault_json: &str) -> StoreResult<()> {
        let row = sqlx::query("SELECT faults FROM sessions WHERE id = $1").bind(id).fetch_one(&self.pool).await?;
        let faults: String = row.try_get(0)?;
        let mut list: Vec<serde_json::Value> = serde_json::from_str(&faults).unwrap_or_default();
        list.push(serde_json::from_str(fault_json).unwrap_or(serde_json::Value::String(fault_json.into())));
        sqlx::query("UPDATE sessions SET faults = $1 WHERE id = $2")
            .bind(serde_json::Value::Array(list).to_string())
            .bind(id)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    /// Writes chunks in one transaction: all of them or none.
    pub async fn write_chunks(&self, chunks: &[Chunk]) -> StoreResult<()> {
        let mut tx = self.pool.begin().await?;
        for c in chunks {
            let (Some(first), Some(last)) = (c.records.first(), c.records.last()) else { continue };
            sqlx::query("INSERT INTO chunks (session_id, stream, seq, t_first, t_last, rows, data) VALUES ($1, $2, $3, $4, $5, $6, $7)")
                .bind(c.session_id)
                .bind(&c.stream)
                .bind(c.seq)
                .bind(first.t())
                .bind(last.t())
                .bind(c.records.len() as i64)
                .bind(chunk::encode(&c.records))
                .execute(&mut *tx)
                .await?;
        }
        tx.commit().await?;
        Ok(())
    }

    /// Streams of a session with their row counts.
    pub async fn stream_counts(&self, session_id: i64) -> StoreResult<Vec<(String, i64)>> {
        let rows =
            sqlx::query("SELECT stream, SUM(rows) FROM chunks WHERE session_id = $1 GROUP BY stream ORDER BY stream")
                .bind(session_id)
                .fetch_all(&self.pool)
                .await?;
        rows.iter().map(|r| Ok((r.try_get(0)?, r.try_get(1)?))).collect()
    }

    /// Every record of one stream, in order.
    pub async fn read_stream(&self, session_id: i64, stream: &str) -> StoreResult<Vec<Record>> {
        let rows = sqlx::query("SELECT t_first, data FROM chunks WHERE session_id = $1 AND stream = $2 ORDER BY seq")
            .bind(session_id)
            .bind(stream)
            .fetch_all(&self.pool)
            .await?;
        let mut out = Vec::new();
        for r in rows {
            let t: f64 = r.try_get(0)?;
            let data: Vec<u8> = r.try_get(1)?;
            out.extend(chunk::decode(&data, t).map_err(StoreError::Other)?);
        }
        Ok(out)
    }

    /// At start-up nothing is recording: a session still marked so was cut
    /// short by a crash or a kill. Returns how many were.
    pub async fn mark_interrupted(&self) -> StoreResult<u64> {
        let r = sqlx::query("UPDATE sessions SET status = 'interrupted' WHERE status = 'recording'")
            .execute(&self.pool)
            .await?;
        Ok(r.rows_affected())
    }

    pub async fn session_status(&self, id: i64) -> StoreResult<String> {
        let row = sqlx::query("SELECT status FROM sessions WHERE id = $1").bind(id).fetch_one(&self.pool).await?;
        Ok(row.try_get(0)?)
    }
}

/// What a new session starts with; everything has a default.
#[derive(Clone, Debug, Default, serde::Deserialize)]
#[serde(default)]
pub struct NewSession {
    pub patient_id: Option<i64>,
    pub therapist: String,
    pub protocol: String,
    pub configuration: String,
    pub inclination_deg: f64,
    pub algorithm: String,
    pub algorithm_params: String,
    pub method: String,
    pub notes: String,
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_format() {
        assert_eq!(super::format_utc(0, 0), "1970-01-01T00:00:00.000Z");
        assert_eq!(super::format_utc(1_796_000_000, 5), "2026-11-30T00:53:20.005Z");
    }
}
