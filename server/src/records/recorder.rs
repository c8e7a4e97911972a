//! Writing a recording: rows arrive from the station as they are produced
//! and are committed in one transaction per second (or earlier, when a
//! chunk fills). A failed commit (disk full, database locked, PostgreSQL
//! restarting) keeps the rows and retries, so a transient failure loses
//! nothing and the live view never waits for the disk.
//!
//! Every other write about the recording's session goes through here too —
//! a device's fault, the state re-processing starts from, and at the end
//! its status, range of motion and exercise counts — so the station never
//! awaits the database, and a write that fails is retried, then said on the
//! console and (where the database still takes it) on the session.

use std::collections::BTreeMap;
use std::time::Duration;

use tokio::sync::{mpsc, oneshot, watch};

use crate::clock::Clock;
use crate::records::store::{Chunk, Record, Store, StoreError, Stream};

/// Rows per chunk at most (≈ 2.5 s of a 104 Hz board).
const CHUNK_ROWS: usize = 256;
const FLUSH_EVERY: Duration = Duration::from_secs(1);
/// Rows kept while the database refuses them (≈ 5 min of a full rig).
const MAX_PENDING_ROWS: usize = 500_000;
/// Attempts at the end before the disk is given up on.
const FINISH_ATTEMPTS: usize = 5;

/// A write about the session (not a row), kept until it is stored.
#[derive(Clone, Debug)]
pub enum SessionWrite {
    /// A device's fault, as JSON (`{"t", "port", "fault"}`).
    Fault(String),
    /// Where re-processing starts (`records::setup::ReplayStart`'s text).
    ReplayStart(String),
}

/// What the session keeps when its recording ends.
#[derive(Debug)]
pub struct Ending {
    /// `completed` or `interrupted`; `incomplete` replaces it when rows
    /// could not be written.
    pub status: &'static str,
    /// The trusted range of motion (JSON), if any.
    pub range_of_motion: Option<String>,
    /// The exercise's counts (JSON), if one ran.
    pub exercise: Option<String>,
}

/// What Stop answers.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Finished {
    pub session_id: i64,
    pub status: &'static str,
    pub rows_written: u64,
    /// How long the rows took from their time on the host's time base to
    /// being committed.
    pub write_delay: Option<WriteDelay>,
    /// What could not be stored, if anything.
    pub error: Option<String>,
}

pub enum RecMsg {
    Row {
        stream: Stream,
        record: Record,
    },
    Write(SessionWrite),
    /// Flush everything, store the ending, and answer when it is on disk.
    Finish(Ending, oneshot::Sender<Finished>),
}

/// The delay from a row's time to its commit, over every row written:
/// batching (a commit a second) plus the database's own time.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct WriteDelay {
    pub median_s: f64,
    pub p95_s: f64,
    pub max_s: f64,
}

/// Row delays in 10 ms bins up to a minute (the last bin holds the rest):
/// a percentile to 10 ms in bounded memory however long the recording.
struct DelayHistogram {
    bins: Vec<u64>,
    n: u64,
    max_s: f64,
}

impl DelayHistogram {
    const BIN_S: f64 = 0.01;
    const BINS: usize = 6000;

    fn new() -> Self {
        DelayHistogram { bins: vec![0; Self::BINS], n: 0, max_s: 0.0 }
    }

    fn add(&mut self, delay_s: f64) {
        let d = delay_s.max(0.0);
        let k = ((d / Self::BIN_S) as usize).min(Self::BINS - 1);
        self.bins[k] += 1;
        self.n += 1;
        self.max_s = self.max_s.max(d);
    }

    /// The upper edge of the bin holding the `p` quantile.
    fn quantile(&self, p: f64) -> f64 {
        let want = ((self.n as f64 * p).ceil() as u64).max(1);
        let mut seen = 0;
        for (k, c) in self.bins.iter().enumerate() {
            seen += c;
            if seen >= want {
                return ((k + 1) as f64 * Self::BIN_S).min(self.max_s);
            }
        }
        self.max_s
    }

    fn figures(&self) -> Option<WriteDelay> {
        (self.n > 0).then(|| WriteDelay { median_s: self.quantile(0.5), p95_s: self.quantile(0.95), max_s: self.max_s })
    }
}

/// What the recorder reports about itself.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RecorderStatus {
    pub session_id: i64,
    pub rows_written: u64,
    pub rows_pending: u64,
    pub rows_dropped: u64,
    /// The database's complaint, if the last commit failed.
    pub error: Option<String>,
}

pub struct Recorder {
    pub tx: mpsc::UnboundedSender<RecMsg>,
    pub status: watch::Receiver<RecorderStatus>,
}

impl Recorder {
    /// Queues a row (never waits). A recorder that has ended takes none.
    pub fn row(&self, stream: Stream, record: Record) {
        let _ = self.tx.send(RecMsg::Row { stream, record });
    }

    pub fn write(&self, w: SessionWrite) {
        let _ = self.tx.send(RecMsg::Write(w));
    }

    /// Ends the recording; the answer comes once everything is stored (or
    /// given up on).
    pub fn finish(&self, ending: Ending) -> oneshot::Receiver<Finished> {
        let (done, rx) = oneshot::channel();
        let _ = self.tx.send(RecMsg::Finish(ending, done));
        rx
    }
}

struct Writer {
    store: Store,
    clock: Clock,
    delays: DelayHistogram,
    session_id: i64,
    open: BTreeMap<Stream, Vec<Record>>,
    ready: Vec<Chunk>,
    seqs: BTreeMap<Stream, i64>,
    writes: Vec<SessionWrite>,
    st: RecorderStatus,
}

/// Starts the recorder of session `session_id`; `clock` is the time base of
/// its rows (for the write delay).
pub fn start(store: Store, session_id: i64, clock: Clock) -> Recorder {
    let (tx, mut rx) = mpsc::unbounded_channel::<RecMsg>();
    let (status_tx, status) = watch::channel(RecorderStatus { session_id, ..Default::default() });
    tokio::spawn(async move {
        let mut w = Writer {
            store,
            clock,
            delays: DelayHistogram::new(),
            session_id,
            open: BTreeMap::new(),
            ready: Vec::new(),
            seqs: BTreeMap::new(),
            writes: Vec::new(),
            st: RecorderStatus { session_id, ..Default::default() },
        };
        let mut tick = tokio::time::interval(FLUSH_EVERY);
        let finish = loop {
            tokio::select! {
                m = rx.recv() => match m {
                    Some(RecMsg::Row { stream, record }) => w.push(stream, record),
                    Some(RecMsg::Write(x)) => w.writes.push(x),
                    Some(RecMsg::Finish(ending, done)) => break Some((ending, done)),
                    // The station went away without a Stop: write what we have.
                    None => break None,
                },
                _ = tick.tick() => {
                    w.close_open();
                    w.flush().await;
                    let _ = status_tx.send(w.st.clone());
                }
            }
        };
        w.close_open();
        for _ in 0..FINISH_ATTEMPTS {
            w.flush().await;
            if w.ready.is_empty() && w.writes.is_empty() {
                break;
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
        let _ = status_tx.send(w.st.clone());
        let (ending, done) = match finish {
            Some((ending, done)) => (ending, Some(done)),
            None => (Ending { status: "interrupted", range_of_motion: None, exercise: None }, None),
        };
        let finished = w.end(ending).await;
        if let Some(done) = done {
            let _ = done.send(finished);
        }
    });
    Recorder { tx, status }
}

impl Writer {
    fn push(&mut self, stream: Stream, record: Record) {
        let rows = self.open.entry(stream).or_default();
        rows.push(record);
        if rows.len() >= CHUNK_ROWS {
            let rows = std::mem::take(rows);
            self.close(stream, rows);
        }
    }

    fn close(&mut self, stream: Stream, records: Vec<Record>) {
        let seq = self.seqs.entry(stream).or_insert(0);
        *seq += 1;
        self.ready.push(Chunk { session_id: self.session_id, stream, seq: *seq, records });
    }

    fn close_open(&mut self) {
        for (stream, rows) in std::mem::take(&mut self.open) {
            if !rows.is_empty() {
                self.close(stream, rows);
            }
        }
    }

    async fn flush(&mut self) {
        self.flush_writes().await;
        if self.ready.is_empty() {
            return;
        }
        match self.store.write_chunks(&self.ready).await {
            Ok(()) => {
                let now = self.clock.now();
                for c in &self.ready {
                    for r in &c.records {
                        self.delays.add(now - r.t());
                    }
                }
                self.st.rows_written += self.ready.iter().map(|c| c.records.len() as u64).sum::<u64>();
                self.ready.clear();
                self.st.error = None;
            }
            Err(e) => {
                self.st.error = Some(e.to_string());
                // Bounded: beyond this the oldest rows go, and are counted.
                let mut pending: usize = self.ready.iter().map(|c| c.records.len()).sum();
                while pending > MAX_PENDING_ROWS && !self.ready.is_empty() {
                    let c = self.ready.remove(0);
                    pending -= c.records.len();
                    self.st.rows_dropped += c.records.len() as u64;
                }
            }
        }
        self.st.rows_pending = self.ready.iter().map(|c| c.records.len() as u64).sum();
    }

    /// The session's other writes, in order; the first that fails waits
    /// with those after it for the next flush.
    async fn flush_writes(&mut self) {
        while let Some(x) = self.writes.first() {
            let (store, id) = (&self.store, self.session_id);
            let r = match x {
                SessionWrite::Fault(v) => store.add_session_fault(id, v).await,
                SessionWrite::ReplayStart(v) => store.set_method_state(id, v).await,
            };
            match r {
                Ok(()) => {
                    self.writes.remove(0);
                }
                Err(e) => {
                    self.st.error = Some(e.to_string());
                    return;
                }
            }
        }
    }

    /// The ending's writes, then a fault on the session for each write
    /// given up on (said on the console whatever happens).
    async fn end(mut self, ending: Ending) -> Finished {
        let id = self.session_id;
        let mut lost: Vec<String> = Vec::new();
        if !self.ready.is_empty() {
            let rows: u64 = self.ready.iter().map(|c| c.records.len() as u64).sum();
            lost.push(format!("{rows} rows could not be written"));
        }
        for x in std::mem::take(&mut self.writes) {
            lost.push(match x {
                SessionWrite::Fault(v) => format!("a device fault could not be stored ({v})"),
                SessionWrite::ReplayStart(_) => {
                    "the state re-processing starts from could not be stored: the session cannot be re-processed"
                        .to_string()
                }
            });
        }
        let status = if self.ready.is_empty() { ending.status } else { "incomplete" };
        let store = self.store.clone();
        let mut attempt = |what: &str, r: Result<(), StoreError>| {
            if let Err(e) = r {
                lost.push(format!("{what} could not be stored: {e}"));
            }
        };
        if let Some(rom) = &ending.range_of_motion {
            attempt("its range of motion", store.set_range_of_motion(id, rom).await);
        }
        if let Some(ex) = &ending.exercise {
            attempt("its exercise's counts", store.set_session_exercise(id, ex).await);
        }
        attempt("its status", store.set_session_status(id, status).await);
        for what in &lost {
            eprintln!("session {id}: {what}");
            let fault = serde_json::json!({ "t": 0.0, "port": "", "fault": what }).to_string();
            if let Err(e) = store.add_session_fault(id, &fault).await {
                eprintln!("session {id}: neither could that be said on the session: {e}");
            }
        }
        Finished {
            session_id: id,
            status,
            rows_written: self.st.rows_written,
            write_delay: self.delays.figures(),
            error: if lost.is_empty() { None } else { Some(lost.join("; ")) },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::DelayHistogram;

    #[test]
    fn the_write_delay_percentiles_are_those_of_the_rows() {
        let mut h = DelayHistogram::new();
        assert!(h.figures().is_none(), "no row, no figure");
        // 100 rows: 0.005 s … 0.995 s.
        for k in 0..100 {
            h.add(k as f64 * 0.01 + 0.005);
        }
        let f = h.figures().unwrap();
        assert!((f.median_s - 0.50).abs() < 0.011, "{f:?}");
        assert!((f.p95_s - 0.95).abs() < 0.011, "{f:?}");
        assert_eq!(f.max_s, 0.995);
        // A minute and more goes in the last bin, and the maximum says it.
        h.add(120.0);
        assert_eq!(h.figures().unwrap().max_s, 120.0);
    }
}
