//! All database code: the one place that knows SQL. Two backends run the
//! same statements (`$n` placeholders, `RETURNING`, portable types): a
//! SQLite file for one station's computer, and PostgreSQL shared by several
//! servers (`--db postgres://…`). Each method's body is written once and
//! compiled for both pools (`on_pool!`); the schemas are
//! `migrations/sqlite/` and `migrations/postgres/`, one file per step in
//! both, kept alike (`server/tests/store_backends.rs` checks it).
//!
//! SQLite set-up: WAL journal (readers never block the recorder), a busy
//! timeout (a second writer waits instead of failing), `synchronous=FULL`
//! (each commit is on disk when it returns: with one commit per second of
//! recording, a crash or power cut loses at most that second), foreign keys
//! on, and an integrity check at start-up. PostgreSQL: the server's own
//! durability; the database is created when it does not exist yet (the
//! account needs CREATEDB for that, or a DBA creates it first).

pub mod accounts;
pub mod chunk;
pub mod clinical;

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use sqlx::migrate::MigrateDatabase;
use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{PgPool, Row, SqlitePool};

pub use chunk::{Record, Stream};

#[derive(Clone)]
pub struct Store {
    pool: Pool,
}

/// The database behind a [`Store`].
#[derive(Clone, Debug)]
pub enum Pool {
    Sqlite(SqlitePool),
    Postgres(PgPool),
}

/// Which database a `--db` names: a `postgres://` (or `postgresql://`) URL,
/// or else a SQLite file's path.
#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    Sqlite(std::path::PathBuf),
    Postgres(String),
}

impl Target {
    pub fn parse(text: &str) -> Target {
        if text.starts_with("postgres://") || text.starts_with("postgresql://") {
            Target::Postgres(text.to_string())
        } else {
            Target::Sqlite(text.into())
        }
    }
}

impl std::fmt::Display for Target {
    /// As an operator may see it: a PostgreSQL URL without its password.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Target::Sqlite(p) => write!(f, "{}", p.display()),
            Target::Postgres(url) => match url::Url::parse(url) {
                Ok(mut u) if u.password().is_some() => {
                    let _ = u.set_password(Some("***"));
                    write!(f, "{u}")
                }
                _ => write!(f, "{url}"),
            },
        }
    }
}

/// Runs `$body` once per backend with `$p` the concrete pool: the same
/// statements, type-checked against SQLite's and PostgreSQL's types.
macro_rules! on_pool {
    ($pool:expr, $p:ident => $body:block) => {
        match $pool {
            $crate::records::store::Pool::Sqlite($p) => $body,
            $crate::records::store::Pool::Postgres($p) => $body,
        }
    };
}
pub(crate) use on_pool;

/// What differs between the two dialects, by pool type.
pub(crate) trait Dialect {
    /// A write transaction that takes its lock at once (a read-then-delete
    /// must not see the rows change under it).
    const BEGIN_WRITE: &'static str;
}
impl Dialect for SqlitePool {
    const BEGIN_WRITE: &'static str = "BEGIN IMMEDIATE";
}
impl Dialect for PgPool {
    const BEGIN_WRITE: &'static str = "BEGIN ISOLATION LEVEL SERIALIZABLE";
}
pub(crate) fn begin_write<P: Dialect>(_: &P) -> &'static str {
    P::BEGIN_WRITE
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
    /// The request contradicts what is stored: a taken name, an edit made
    /// on an outdated version.
    Conflict(String),
    /// The database server does not answer (restarting, unreachable).
    Unavailable(String),
    Other(String),
}

impl std::fmt::Display for StoreError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StoreError::DiskFull(m) => write!(f, "database disk full: {m}"),
            StoreError::Locked(m) => write!(f, "database locked: {m}"),
            StoreError::NotFound => write!(f, "not found"),
            StoreError::Conflict(m) => write!(f, "{m}"),
            StoreError::Unavailable(m) => write!(f, "database unavailable: {m}"),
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
        // The database not reached at all (PostgreSQL restarting, the
        // network down): what was to be written waits, and is retried.
        if matches!(e, sqlx::Error::Io(_) | sqlx::Error::PoolTimedOut | sqlx::Error::PoolClosed | sqlx::Error::Tls(_)) {
            return StoreError::Unavailable(msg);
        }
        let code = e.as_database_error().and_then(|d| d.code().map(|c| c.into_owned())).unwrap_or_default();
        // SQLite: SQLITE_FULL = 13, SQLITE_BUSY = 5, SQLITE_LOCKED = 6, a
        // unique or primary key constraint 2067 / 1555. PostgreSQL
        // (SQLSTATE): disk_full 53100, serialization_failure 40001,
        // deadlock 40P01, lock_not_available 55P03, unique_violation 23505;
        // class 57P (the server shutting down or restarting), 08 (connection).
        if code == "13" || code == "53100" || msg.contains("database or disk is full") {
            StoreError::DiskFull(msg)
        } else if ["5", "6", "40001", "40P01", "55P03"].contains(&code.as_str()) || msg.contains("database is locked") {
            StoreError::Locked(msg)
        } else if ["2067", "1555", "23505"].contains(&code.as_str()) || msg.contains("UNIQUE constraint failed") {
            StoreError::Conflict(msg)
        } else if code.starts_with("57P") || code.starts_with("08") {
            StoreError::Unavailable(msg)
        } else {
            StoreError::Other(msg)
        }
    }
}

pub type StoreResult<T> = Result<T, StoreError>;

/// Error figures of joint angles against a reference (the encoder), as a
/// session's results keep them; computed by `analysis::validation`.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Figures {
    pub rmse_deg: f64,
    pub mean_error_deg: f64,
    pub max_error_deg: f64,
    pub correlation: f64,
    /// How many pairs were scored (never 0: nothing scored is no figure).
    pub samples: usize,
}

pub(crate) fn now() -> String {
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
    pub stream: Stream,
    pub seq: i64,
    pub records: Vec<Record>,
}

impl Store {
    /// Opens (creating if needed) and migrates the database at `path`.
    pub async fn open(path: &Path) -> StoreResult<Store> {
        Store::open_with_quota(path, None).await
    }

    /// Opens with a size cap on the database file: beyond it writes fail as
    /// a full disk would (`DiskFull`), so a clinic PC's disk is never filled
    /// by recordings, and the behaviour of a full disk can be tested.
    pub async fn open_with_quota(path: &Path, max_bytes: Option<u64>) -> StoreResult<Store> {
        // A database URL is not a file name: `postgres://…` once became a
        // SQLite file at the relative path `postgres:/…`, silently.
        let text = path.to_string_lossy();
        if text.contains("://") || text.starts_with("postgres:") || text.starts_with("postgresql:") {
            return Err(StoreError::Other(format!(
                "`{text}` is a database URL, not a file: open it with `Store::connect` (`--db postgres://…`)"
            )));
        }
        if let Some(dir) = path.parent() {
            if !dir.as_os_str().is_empty() {
                std::fs::create_dir_all(dir).map_err(|e| StoreError::Other(format!("{}: {e}", dir.display())))?;
            }
        }
        let opts = SqliteConnectOptions::from_str(&format!("sqlite://{}", path.display()))
            .map_err(StoreError::from)?
            .create_if_missing(true)
            // Chunks are 1–3 kB: in 4 kB pages every page would waste a
            // third; in 32 kB pages a dozen share a page (set when the file
            // is created, ignored after).
            .page_size(32_768)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Full)
            .busy_timeout(Duration::from_secs(5))
            .foreign_keys(true);
        let opts = match max_bytes {
            Some(b) => opts.pragma("max_page_count", (b / 32_768).max(16).to_string()),
            None => opts,
        };
        let pool = SqlitePoolOptions::new().max_connections(4).connect_with(opts).await?;
        let row = sqlx::query("PRAGMA quick_check").fetch_one(&pool).await?;
        let verdict: String = row.try_get(0)?;
        if verdict != "ok" {
            return Err(StoreError::Other(format!("integrity check failed: {verdict} (restore from a backup)")));
        }
        sqlx::migrate!("../migrations/sqlite").run(&pool).await.map_err(|e| StoreError::Other(e.to_string()))?;
        Ok(Store { pool: Pool::Sqlite(pool) })
    }

    /// Opens the store a `--db` names: a SQLite file, or a PostgreSQL
    /// database shared with other servers.
    pub async fn connect(target: &Target) -> StoreResult<Store> {
        match target {
            Target::Sqlite(path) => Store::open(path).await,
            Target::Postgres(url) => Store::open_postgres(url).await,
        }
    }

    /// Opens (creating it if needed) and migrates a PostgreSQL database.
    /// Several servers may do so at once: the migrations run under
    /// PostgreSQL's advisory lock, one server at a time.
    pub async fn open_postgres(url: &str) -> StoreResult<Store> {
        let opts = PgConnectOptions::from_str(url).map_err(StoreError::from)?;
        if !sqlx::Postgres::database_exists(url).await? {
            // Another server may create it at the same moment.
            if let Err(e) = sqlx::Postgres::create_database(url).await {
                if !sqlx::Postgres::database_exists(url).await? {
                    return Err(e.into());
                }
            }
        }
        let pool = PgPoolOptions::new()
            .max_connections(8)
            // A database that does not answer fails a request within the
            // API's own time limit, instead of holding it.
            .acquire_timeout(Duration::from_secs(5))
            .connect_with(opts)
            .await?;
        sqlx::migrate!("../migrations/postgres").run(&pool).await.map_err(|e| StoreError::Other(e.to_string()))?;
        Ok(Store { pool: Pool::Postgres(pool) })
    }

    /// The database behind this store (for tests and diagnostics; all SQL
    /// of the server is in this module).
    pub fn pool(&self) -> &Pool {
        &self.pool
    }

    /// Whether the database answers (`/api/health`).
    pub async fn ping(&self) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            sqlx::query("SELECT 1").execute(p).await?;
            Ok(())
        })
    }

    /// Closes every connection: later calls fail (a test's way to take the
    /// database away).
    pub async fn close(&self) {
        on_pool!(&self.pool, p => { p.close().await })
    }

    /// A new recording session; returns its id.
    pub async fn create_session(&self, new: &NewSession) -> StoreResult<i64> {
        on_pool!(&self.pool, p => {
            let row = sqlx::query(
                "INSERT INTO sessions (patient_id, therapist, started_at, protocol, configuration, inclination_deg, \
                 algorithm, algorithm_params, method, notes, status, side, movement, exercise, station) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, 'created', $11, $12, $13, $14) RETURNING id",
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
            .bind(new.side.map(clinical::Side::as_str))
            .bind(new.movement.as_str())
            .bind(new.exercise.map(|t| serde_json::json!({ "target": t }).to_string()))
            .bind(&new.station)
            .fetch_one(p)
            .await?;
            Ok(row.try_get(0)?)
        })
    }

    /// What an exercise counted (JSON), at Stop.
    pub async fn set_session_exercise(&self, id: i64, json: &str) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            sqlx::query("UPDATE sessions SET exercise = $1 WHERE id = $2").bind(json).bind(id).execute(p).await?;
            Ok(())
        })
    }

    pub async fn set_range_of_motion(&self, id: i64, rom_json: &str) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            sqlx::query("UPDATE sessions SET range_of_motion = $1 WHERE id = $2")
                .bind(rom_json)
                .bind(id)
                .execute(p)
                .await?;
            Ok(())
        })
    }

    pub async fn set_session_status(&self, id: i64, status: &str) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            let ended = if status == "recording" { None } else { Some(now()) };
            let r = sqlx::query("UPDATE sessions SET status = $1, ended_at = COALESCE($2, ended_at) WHERE id = $3")
                .bind(status)
                .bind(ended)
                .bind(id)
                .execute(p)
                .await?;
            if r.rows_affected() == 0 {
                return Err(StoreError::NotFound);
            }
            Ok(())
        })
    }

    /// Stores what every board announced (JSON), the relative offset.
    pub async fn set_session_setup(&self, id: i64, devices_json: &str, offset_deg: Option<f64>) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            sqlx::query("UPDATE sessions SET devices = $1, relative_offset_deg = $2 WHERE id = $3")
                .bind(devices_json)
                .bind(offset_deg)
                .bind(id)
                .execute(p)
                .await?;
            Ok(())
        })
    }

    /// The joint-angle method's state at the start of the recording.
    pub async fn set_method_state(&self, id: i64, state_json: &str) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            sqlx::query("UPDATE sessions SET method_state = $1 WHERE id = $2")
                .bind(state_json)
                .bind(id)
                .execute(p)
                .await?;
            Ok(())
        })
    }

    pub async fn method_state(&self, id: i64) -> StoreResult<String> {
        on_pool!(&self.pool, p => {
            let row = sqlx::query("SELECT method_state FROM sessions WHERE id = $1").bind(id).fetch_one(p).await?;
            Ok(row.try_get(0)?)
        })
    }

    /// Appends a device fault to the session's record (it goes on).
    pub async fn add_session_fault(&self, id: i64, fault_json: &str) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            let row = sqlx::query("SELECT faults FROM sessions WHERE id = $1").bind(id).fetch_one(p).await?;
            let faults: String = row.try_get(0)?;
            let mut list: Vec<serde_json::Value> = serde_json::from_str(&faults).unwrap_or_default();
            list.push(serde_json::from_str(fault_json).unwrap_or(serde_json::Value::String(fault_json.into())));
            sqlx::query("UPDATE sessions SET faults = $1 WHERE id = $2")
                .bind(serde_json::Value::Array(list).to_string())
                .bind(id)
                .execute(p)
                .await?;
            Ok(())
        })
    }

    /// Writes chunks in one transaction: all of them or none.
    pub async fn write_chunks(&self, chunks: &[Chunk]) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            let mut tx = p.begin().await?;
            for c in chunks {
                let (Some(first), Some(last)) = (c.records.first(), c.records.last()) else { continue };
                sqlx::query("INSERT INTO chunks (session_id, stream, seq, t_first, t_last, rows, data) VALUES ($1, $2, $3, $4, $5, $6, $7)")
                    .bind(c.session_id)
                    .bind(c.stream.name())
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
        })
    }

    /// Streams of a session with their row counts.
    pub async fn stream_counts(&self, session_id: i64) -> StoreResult<Vec<(String, i64)>> {
        on_pool!(&self.pool, p => {
            let rows =
                sqlx::query("SELECT stream, CAST(SUM(rows) AS BIGINT) FROM chunks WHERE session_id = $1 GROUP BY stream ORDER BY stream")
                    .bind(session_id)
                    .fetch_all(p)
                    .await?;
            rows.iter().map(|r| Ok((r.try_get(0)?, r.try_get(1)?))).collect()
        })
    }

    /// Every record of one stream, in order.
    pub async fn read_stream(&self, session_id: i64, stream: Stream) -> StoreResult<Vec<Record>> {
        let mut out = Vec::new();
        let mut after = 0;
        loop {
            let page = self.stream_page(session_id, stream, after, 256).await?;
            let Some(last) = page.last() else { return Ok(out) };
            after = last.0;
            out.extend(page.into_iter().flat_map(|(_, recs)| recs));
        }
    }

    /// Moves the WAL into the database file (after it, the file alone is
    /// the whole database).
    pub async fn checkpoint(&self) -> StoreResult<()> {
        match &self.pool {
            Pool::Sqlite(p) => {
                sqlx::query("PRAGMA wal_checkpoint(TRUNCATE)").execute(p).await?;
            }
            // No write-ahead file of ours to fold in.
            Pool::Postgres(_) => {}
        }
        Ok(())
    }

    /// An online backup into a new file (`VACUUM INTO`): a consistent copy
    /// while the server keeps recording. Restore = stop the server, put the
    /// copy in place of the database file (and remove its -wal/-shm files).
    pub async fn backup(&self, to: &Path) -> StoreResult<()> {
        let Pool::Sqlite(p) = &self.pool else {
            return Err(StoreError::Other(
                "a PostgreSQL database is backed up by PostgreSQL's own tools (pg_dump, or the server's base backups)"
                    .into(),
            ));
        };
        if to.exists() {
            return Err(StoreError::Other(format!("{} exists; choose a new file", to.display())));
        }
        sqlx::query("VACUUM INTO $1").bind(to.to_string_lossy().into_owned()).execute(p).await?;
        Ok(())
    }

    /// At start-up nothing is recording: a session still marked so was cut
    /// short by a crash or a kill. Returns how many were.
    ///
    /// A database shared with other servers holds their running
    /// recordings too: there only sessions of `stations` (this server's,
    /// by name; names are unique across the servers of a clinic) are
    /// marked. `None`: every one (a SQLite file is one server's).
    pub async fn mark_interrupted(&self, stations: Option<&[String]>) -> StoreResult<u64> {
        on_pool!(&self.pool, p => {
            let mut n = 0;
            match stations {
                None => {
                    let r = sqlx::query("UPDATE sessions SET status = 'interrupted' WHERE status = 'recording'")
                        .execute(p)
                        .await?;
                    n += r.rows_affected();
                }
                Some(names) => {
                    for name in names {
                        let r = sqlx::query(
                            "UPDATE sessions SET status = 'interrupted' WHERE status = 'recording' AND station = $1",
                        )
                        .bind(name)
                        .execute(p)
                        .await?;
                        n += r.rows_affected();
                    }
                }
            }
            Ok(n)
        })
    }

    pub async fn session_status(&self, id: i64) -> StoreResult<String> {
        on_pool!(&self.pool, p => {
            let row = sqlx::query("SELECT status FROM sessions WHERE id = $1").bind(id).fetch_one(p).await?;
            Ok(row.try_get(0)?)
        })
    }
}

/// A patient as stored.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, sqlx::FromRow, PartialEq, utoipa::ToSchema)]
pub struct Patient {
    pub id: i64,
    pub name: String,
    pub code: Option<String>,
    pub date_of_birth: Option<String>,
    /// The affected side (`left`, `right`).
    pub side: String,
    /// `female`, `male`, `other` or `unspecified` (see [`clinical::Sex`]).
    pub sex: String,
    pub diagnosis: String,
    pub notes: String,
    pub created_at: String,
    /// Increases with every change; an edit may name the version it was
    /// made on (see `PatientFields::version`).
    pub version: i64,
}

/// Fields a client may set on a patient.
#[derive(Clone, Debug, Default, serde::Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PatientFields {
    /// Name or pseudonymous code; required on creation.
    #[schema(min_length = 1, max_length = 200, pattern = "\\S")]
    pub name: Option<String>,
    #[schema(max_length = 200)]
    pub code: Option<String>,
    #[schema(pattern = "^[0-9]{4}-[0-9]{2}-[0-9]{2}$")]
    pub date_of_birth: Option<String>,
    /// The affected side.
    pub side: Option<clinical::Side>,
    pub sex: Option<clinical::Sex>,
    #[schema(max_length = 500)]
    pub diagnosis: Option<String>,
    #[schema(max_length = 10000)]
    pub notes: Option<String>,
    /// On an update: the version the edit was made on. If the patient has
    /// changed since, the update is refused (409) instead of overwriting.
    #[serde(default, deserialize_with = "crate::json::integer")]
    pub version: Option<i64>,
}

/// A session as stored (JSON columns decoded by the API).
#[derive(Clone, Debug, serde::Serialize, sqlx::FromRow, PartialEq)]
pub struct Session {
    pub id: i64,
    pub patient_id: Option<i64>,
    pub therapist: String,
    pub started_at: String,
    pub ended_at: Option<String>,
    pub protocol: String,
    pub configuration: String,
    pub inclination_deg: f64,
    pub algorithm: String,
    pub algorithm_params: String,
    pub method: String,
    pub devices: String,
    pub relative_offset_deg: Option<f64>,
    pub status: String,
    pub faults: String,
    pub notes: String,
    /// JSON `{min_deg, max_deg, rom_deg}` once known (see `summary`).
    pub range_of_motion: Option<String>,
    /// Increases with every edit of notes or therapist.
    pub version: i64,
    /// The side measured (`left`, `right`; none on sessions recorded
    /// before it was asked).
    pub side: Option<String>,
    /// `flexion_extension` or `pronation_supination` (see
    /// [`clinical::Movement`]).
    pub movement: String,
    /// An exercise's JSON: `{target}` from Start, the counts too from Stop
    /// (see `assessment::exercise::Outcome`).
    pub exercise: Option<String>,
    /// The station that recorded it ("" for sessions from before stations
    /// or made through the API).
    pub station: String,
}

const SESSION_COLUMNS: &str =
    "id, patient_id, therapist, started_at, ended_at, protocol, configuration, inclination_deg, \
     algorithm, algorithm_params, method, devices, relative_offset_deg, status, faults, notes, range_of_motion, version, side, movement, exercise, station";

impl Store {
    pub async fn create_patient(&self, f: &PatientFields) -> StoreResult<Patient> {
        on_pool!(&self.pool, p => {
            let p = sqlx::query_as::<_, Patient>(
                "INSERT INTO patients (name, code, date_of_birth, side, notes, created_at, sex, diagnosis) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8) \
                 RETURNING id, name, code, date_of_birth, side, sex, diagnosis, notes, created_at, version",
            )
            .bind(f.name.clone().unwrap_or_default())
            .bind(&f.code)
            .bind(&f.date_of_birth)
            .bind(f.side.unwrap_or(clinical::Side::Right).as_str())
            .bind(f.notes.clone().unwrap_or_default())
            .bind(now())
            .bind(f.sex.unwrap_or(clinical::Sex::Unspecified).as_str())
            .bind(f.diagnosis.clone().unwrap_or_default())
            .fetch_one(p)
            .await?;
            Ok(p)
        })
    }

    pub async fn patient(&self, id: i64) -> StoreResult<Patient> {
        on_pool!(&self.pool, p => {
            Ok(sqlx::query_as::<_, Patient>(
                "SELECT id, name, code, date_of_birth, side, sex, diagnosis, notes, created_at, version FROM patients WHERE id = $1",
            )
            .bind(id)
            .fetch_one(p)
            .await?)
        })
    }

    /// A page of patients by name, `limit` at most.
    pub async fn patients(&self, limit: i64, offset: i64) -> StoreResult<(Vec<Patient>, i64)> {
        on_pool!(&self.pool, p => {
            let rows = sqlx::query_as::<_, Patient>(
                "SELECT id, name, code, date_of_birth, side, sex, diagnosis, notes, created_at, version FROM patients ORDER BY name, id LIMIT $1 OFFSET $2",
            )
            .bind(limit)
            .bind(offset)
            .fetch_all(p)
            .await?;
            let total: i64 = sqlx::query("SELECT COUNT(*) FROM patients").fetch_one(p).await?.try_get(0)?;
            Ok((rows, total))
        })
    }

    pub async fn update_patient(&self, id: i64, f: &PatientFields) -> StoreResult<Patient> {
        on_pool!(&self.pool, p => {
            let r = sqlx::query(
                "UPDATE patients SET name = COALESCE($1, name), code = COALESCE($2, code), \
                 date_of_birth = COALESCE($3, date_of_birth), side = COALESCE($4, side), notes = COALESCE($5, notes), \
                 sex = COALESCE($8, sex), diagnosis = COALESCE($9, diagnosis), \
                 version = version + 1 WHERE id = $6 AND (CAST($7 AS BIGINT) IS NULL OR version = $7)",
            )
            .bind(&f.name)
            .bind(&f.code)
            .bind(&f.date_of_birth)
            .bind(f.side.map(clinical::Side::as_str))
            .bind(&f.notes)
            .bind(id)
            .bind(f.version)
            .bind(f.sex.map(clinical::Sex::as_str))
            .bind(&f.diagnosis)
            .execute(p)
            .await?;
            if r.rows_affected() == 0 {
                let now = self.patient(id).await?;
                return Err(stale("patient", id, now.version));
            }
            self.patient(id).await
        })
    }

    /// Deletes a patient. With sessions on record: refused unless
    /// `with_sessions`, which deletes them and their data too.
    pub async fn delete_patient(&self, id: i64, with_sessions: bool) -> StoreResult<DeleteOutcome> {
        on_pool!(&self.pool, p => {
            // IMMEDIATE: this transaction reads before it writes, and a deferred
            // one that finds another writer got in between cannot wait for it
            // (SQLite answers "busy" at once instead of using the busy timeout).
            // On PostgreSQL this is a plain BEGIN: its row locks wait anyway.
            let mut tx = p.begin_with(begin_write(p)).await?;
            let exists = sqlx::query("SELECT 1 FROM patients WHERE id = $1").bind(id).fetch_optional(&mut *tx).await?;
            if exists.is_none() {
                return Err(StoreError::NotFound);
            }
            let sessions: i64 = sqlx::query("SELECT COUNT(*) FROM sessions WHERE patient_id = $1")
                .bind(id)
                .fetch_one(&mut *tx)
                .await?
                .try_get(0)?;
            if sessions > 0 && !with_sessions {
                return Ok(DeleteOutcome::Refused { sessions });
            }
            sqlx::query("DELETE FROM chunks WHERE session_id IN (SELECT id FROM sessions WHERE patient_id = $1)")
                .bind(id)
                .execute(&mut *tx)
                .await?;
            sqlx::query("DELETE FROM results WHERE session_id IN (SELECT id FROM sessions WHERE patient_id = $1)")
                .bind(id)
                .execute(&mut *tx)
                .await?;
            sqlx::query("DELETE FROM sessions WHERE patient_id = $1").bind(id).execute(&mut *tx).await?;
            sqlx::query("DELETE FROM patients WHERE id = $1").bind(id).execute(&mut *tx).await?;
            tx.commit().await?;
            Ok(DeleteOutcome::Deleted { sessions })
        })
    }

    pub async fn session(&self, id: i64) -> StoreResult<Session> {
        on_pool!(&self.pool, p => {
            Ok(sqlx::query_as::<_, Session>(&format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE id = $1"))
                .bind(id)
                .fetch_one(p)
                .await?)
        })
    }

    /// Sessions, newest first, optionally of one patient and within
    /// [from, to) on `started_at` (ISO dates compare as text).
    pub async fn sessions(&self, q: &SessionQuery) -> StoreResult<(Vec<Session>, i64)> {
        on_pool!(&self.pool, p => {
            // CAST keeps the NULL test typed on PostgreSQL too.
            let filter =
                "WHERE (CAST($1 AS BIGINT) IS NULL OR patient_id = $1) AND (CAST($2 AS TEXT) IS NULL OR started_at >= $2) \
                          AND (CAST($3 AS TEXT) IS NULL OR started_at < $3)";
            let rows = sqlx::query_as::<_, Session>(&format!(
                "SELECT {SESSION_COLUMNS} FROM sessions {filter} ORDER BY started_at DESC, id DESC LIMIT $4 OFFSET $5"
            ))
            .bind(q.patient_id)
            .bind(&q.from)
            .bind(&q.to)
            .bind(q.limit)
            .bind(q.offset)
            .fetch_all(p)
            .await?;
            let total: i64 = sqlx::query(&format!("SELECT COUNT(*) FROM sessions {filter}"))
                .bind(q.patient_id)
                .bind(&q.from)
                .bind(&q.to)
                .fetch_one(p)
                .await?
                .try_get(0)?;
            Ok((rows, total))
        })
    }

    /// Edits a session's notes or therapist; with `version`, only if the
    /// session is still at that version (else `Conflict`).
    pub async fn update_session_notes(
        &self,
        id: i64,
        notes: Option<&str>,
        therapist: Option<&str>,
        version: Option<i64>,
    ) -> StoreResult<Session> {
        on_pool!(&self.pool, p => {
            let r = sqlx::query(
                "UPDATE sessions SET notes = COALESCE($1, notes), therapist = COALESCE($2, therapist), version = version + 1 \
                 WHERE id = $3 AND (CAST($4 AS BIGINT) IS NULL OR version = $4)",
            )
            .bind(notes)
            .bind(therapist)
            .bind(id)
            .bind(version)
            .execute(p)
            .await?;
            if r.rows_affected() == 0 {
                let now = self.session(id).await?;
                return Err(stale("session", id, now.version));
            }
            self.session(id).await
        })
    }

    pub async fn delete_session(&self, id: i64) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            let mut tx = p.begin().await?;
            sqlx::query("DELETE FROM chunks WHERE session_id = $1").bind(id).execute(&mut *tx).await?;
            sqlx::query("DELETE FROM results WHERE session_id = $1").bind(id).execute(&mut *tx).await?;
            let r = sqlx::query("DELETE FROM sessions WHERE id = $1").bind(id).execute(&mut *tx).await?;
            if r.rows_affected() == 0 {
                return Err(StoreError::NotFound);
            }
            tx.commit().await?;
            Ok(())
        })
    }

    /// Replaces a session's results of one algorithm × method.
    pub async fn replace_results(
        &self,
        session_id: i64,
        algorithm: &str,
        method: &str,
        rows: &[(String, Figures, serde_json::Value)],
    ) -> StoreResult<()> {
        on_pool!(&self.pool, p => {
            let mut tx = p.begin().await?;
            sqlx::query("DELETE FROM results WHERE session_id = $1 AND algorithm = $2 AND method = $3")
                .bind(session_id)
                .bind(algorithm)
                .bind(method)
                .execute(&mut *tx)
                .await?;
            let at = now();
            for (segment, f, details) in rows {
                sqlx::query(
                    "INSERT INTO results (session_id, algorithm, method, segment, rmse_deg, mean_error_deg, max_error_deg, correlation, details, created_at) \
                     VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10)",
                )
                .bind(session_id)
                .bind(algorithm)
                .bind(method)
                .bind(segment)
                .bind(f.rmse_deg)
                .bind(f.mean_error_deg)
                .bind(f.max_error_deg)
                .bind(f.correlation)
                .bind(details.to_string())
                .bind(&at)
                .execute(&mut *tx)
                .await?;
            }
            tx.commit().await?;
            Ok(())
        })
    }

    pub async fn results(&self, session_id: i64) -> StoreResult<Vec<ResultRow>> {
        on_pool!(&self.pool, p => {
            Ok(sqlx::query_as::<_, ResultRow>(
                "SELECT id, session_id, algorithm, method, segment, rmse_deg, mean_error_deg, max_error_deg, correlation, details, created_at \
                 FROM results WHERE session_id = $1 ORDER BY algorithm, method, segment",
            )
            .bind(session_id)
            .fetch_all(p)
            .await?)
        })
    }

    /// The whole-session validation figures of these sessions, in one
    /// query (a list shows them beside each session).
    pub async fn session_figures(&self, ids: &[i64]) -> StoreResult<Vec<ResultRow>> {
        on_pool!(&self.pool, p => {
            if ids.is_empty() {
                return Ok(Vec::new());
            }
            let marks: Vec<String> = (1..=ids.len()).map(|i| format!("${i}")).collect();
            let sql = format!(
                "SELECT id, session_id, algorithm, method, segment, rmse_deg, mean_error_deg, max_error_deg, correlation, details, created_at \
                 FROM results WHERE segment = 'session' AND session_id IN ({}) ORDER BY session_id, algorithm, method",
                marks.join(", ")
            );
            let mut q = sqlx::query_as::<_, ResultRow>(&sql);
            for id in ids {
                q = q.bind(id);
            }
            Ok(q.fetch_all(p).await?)
        })
    }

    /// Chunks of one stream from `after_seq` on, `limit` at a time: the
    /// export walks a session with bounded memory.
    pub async fn stream_page(
        &self,
        session_id: i64,
        stream: Stream,
        after_seq: i64,
        limit: i64,
    ) -> StoreResult<Vec<(i64, Vec<Record>)>> {
        on_pool!(&self.pool, p => {
            let rows = sqlx::query("SELECT seq, t_first, data FROM chunks WHERE session_id = $1 AND stream = $2 AND seq > $3 ORDER BY seq LIMIT $4")
                .bind(session_id)
                .bind(stream.name())
                .bind(after_seq)
                .bind(limit)
                .fetch_all(p)
                .await?;
            let mut out = Vec::with_capacity(rows.len());
            for r in rows {
                let seq: i64 = r.try_get(0)?;
                let t: f64 = r.try_get(1)?;
                let data: Vec<u8> = r.try_get(2)?;
                out.push((seq, chunk::decode(&data, t).map_err(StoreError::Other)?));
            }
            Ok(out)
        })
    }
}

fn stale(what: &str, id: i64, version: i64) -> StoreError {
    StoreError::Conflict(format!(
        "{what} {id} was changed by someone else meanwhile (it is now at version {version}); reload it and make the change again"
    ))
}

#[derive(Clone, Debug, PartialEq)]
pub enum DeleteOutcome {
    Deleted { sessions: i64 },
    Refused { sessions: i64 },
}

#[derive(Clone, Debug, Default)]
pub struct SessionQuery {
    pub patient_id: Option<i64>,
    pub from: Option<String>,
    pub to: Option<String>,
    pub limit: i64,
    pub offset: i64,
}

#[derive(Clone, Debug, serde::Serialize, sqlx::FromRow, PartialEq)]
pub struct ResultRow {
    pub id: i64,
    pub session_id: i64,
    pub algorithm: String,
    pub method: String,
    pub segment: String,
    pub rmse_deg: f64,
    pub mean_error_deg: f64,
    pub max_error_deg: f64,
    pub correlation: f64,
    pub details: String,
    pub created_at: String,
}

/// What a new session starts with; everything has a default.
#[derive(Clone, Debug, Default, serde::Deserialize, utoipa::ToSchema)]
#[serde(default)]
pub struct NewSession {
    pub patient_id: Option<i64>,
    #[schema(max_length = 200)]
    pub therapist: String,
    #[schema(max_length = 200)]
    pub protocol: String,
    /// P1 or P2 (the thesis' placements); empty: P1.
    #[schema(pattern = "^(P1|P2)?$")]
    pub configuration: String,
    #[schema(minimum = -180.0, maximum = 180.0)]
    pub inclination_deg: f64,
    /// Empty: gonio.
    #[schema(pattern = "^(madgwick|complementary|ekf|gonio)?$")]
    pub algorithm: String,
    #[schema(max_length = 10000)]
    pub algorithm_params: String,
    /// Empty: flexion.
    #[schema(pattern = "^(total|flexion)?$")]
    pub method: String,
    #[schema(max_length = 10000)]
    pub notes: String,
    /// The side measured.
    pub side: Option<clinical::Side>,
    /// Default: flexion–extension.
    pub movement: clinical::Movement,
    /// An exercise to count (a recording's repetitions against it).
    pub exercise: Option<clinical::Target>,
    /// The station that recorded it (its name; set by the station's Start).
    #[schema(max_length = 200)]
    pub station: String,
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_format() {
        assert_eq!(super::format_utc(0, 0), "1970-01-01T00:00:00.000Z");
        assert_eq!(super::format_utc(1_796_000_000, 5), "2026-11-30T00:53:20.005Z");
    }
}
