-- Gonio schema. Portable SQL: every type and constraint here means the same
-- on PostgreSQL (INTEGER PRIMARY KEY becomes an identity column there, BLOB
-- becomes BYTEA). Times are ISO-8601 UTC text; JSON columns are TEXT.

CREATE TABLE patients (
    id            INTEGER PRIMARY KEY,
    name          TEXT NOT NULL,
    code          TEXT,
    date_of_birth TEXT,
    side          TEXT NOT NULL DEFAULT 'right',
    notes         TEXT NOT NULL DEFAULT '',
    created_at    TEXT NOT NULL
);

CREATE TABLE sessions (
    id                 INTEGER PRIMARY KEY,
    patient_id         INTEGER REFERENCES patients(id),
    therapist          TEXT NOT NULL DEFAULT '',
    started_at         TEXT NOT NULL,
    ended_at           TEXT,
    protocol           TEXT NOT NULL DEFAULT 'validation',
    configuration      TEXT NOT NULL DEFAULT 'P1',
    inclination_deg    REAL NOT NULL DEFAULT 0,
    algorithm          TEXT NOT NULL DEFAULT 'gonio',
    algorithm_params   TEXT NOT NULL DEFAULT '[]',
    method             TEXT NOT NULL DEFAULT 'total',
    -- JSON: per role, the board's Config report (calibration included).
    devices            TEXT NOT NULL DEFAULT '{}',
    relative_offset_deg REAL,
    status             TEXT NOT NULL DEFAULT 'created',
    -- Device faults during the recording (JSON list); they mark, not end.
    faults             TEXT NOT NULL DEFAULT '[]',
    notes              TEXT NOT NULL DEFAULT ''
);
CREATE INDEX sessions_patient ON sessions(patient_id, started_at);

-- Recorded data in chunks of about a second per stream: the rows of a
-- chunk are packed little-endian records (see server/src/store/chunk.rs).
-- stream: 'upper' | 'forearm' (raw samples), 'encoder', 'joint'.
CREATE TABLE chunks (
    session_id INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    stream     TEXT NOT NULL,
    seq        INTEGER NOT NULL,
    t_first    REAL NOT NULL,
    t_last     REAL NOT NULL,
    rows       INTEGER NOT NULL,
    data       BLOB NOT NULL,
    PRIMARY KEY (session_id, stream, seq)
);

CREATE TABLE results (
    id          INTEGER PRIMARY KEY,
    session_id  INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    algorithm   TEXT NOT NULL,
    method      TEXT NOT NULL,
    segment     TEXT NOT NULL,
    rmse_deg    REAL NOT NULL,
    mean_error_deg REAL NOT NULL,
    max_error_deg  REAL NOT NULL,
    correlation REAL NOT NULL,
    details     TEXT NOT NULL DEFAULT '{}',
    created_at  TEXT NOT NULL
);
CREATE INDEX results_session ON results(session_id);
