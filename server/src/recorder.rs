//! Writing a recording: rows arrive from the hub as they are produced and
//! are committed in one transaction per second (or earlier, when a chunk
//! fills). A failed commit (disk full, database locked) keeps the rows and
//! retries, so a transient failure loses nothing and the live view never
//! waits for the disk.

use std::collections::BTreeMap;
use std::time::Duration;

use tokio::sync::{mpsc, oneshot, watch};

use crate::store::{Chunk, Record, Store};

/// Rows per chunk at most (≈ 2.5 s of a 104 Hz board).
const CHUNK_ROWS: usize = 256;
const FLUSH_EVERY: Duration = Duration::from_secs(1);
/// Rows kept while the database refuses them (≈ 5 min of a full rig).
const MAX_PENDING_ROWS: usize = 500_000;

pub enum RecMsg {
    Row {
        stream: &'static str,
        record: Record,
    },
    /// Flush everything and answer when it is on disk.
    Finish(oneshot::Sender<Result<(), String>>),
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

pub fn start(store: Store, session_id: i64) -> Recorder {
    let (tx, mut rx) = mpsc::unbounded_channel::<RecMsg>();
    let (status_tx, status) = watch::channel(RecorderStatus { session_id, ..Default::default() });
    tokio::spawn(async move {
        let mut open: BTreeMap<&'static str, Vec<Record>> = BTreeMap::new();
        let mut ready: Vec<Chunk> = Vec::new();
        let mut seqs: BTreeMap<&'static str, i64> = BTreeMap::new();
        let mut st = RecorderStatus { session_id, ..Default::default() };
        let mut tick = tokio::time::interval(FLUSH_EVERY);
        let close = |stream: &'static str, rows: Vec<Record>, seqs: &mut BTreeMap<&'static str, i64>| {
            let seq = seqs.entry(stream).or_insert(0);
            *seq += 1;
            Chunk { session_id, stream: stream.to_string(), seq: *seq, records: rows }
        };
        loop {
            let finish = tokio::select! {
                m = rx.recv() => match m {
                    Some(RecMsg::Row { stream, record }) => {
                        let rows = open.entry(stream).or_default();
                        rows.push(record);
                        if rows.len() >= CHUNK_ROWS {
                            let rows = std::mem::take(rows);
                            ready.push(close(stream, rows, &mut seqs));
                        }
                        continue;
                    }
                    Some(RecMsg::Finish(done)) => Some(done),
                    // The hub went away (shutdown): write what we have.
                    None => None,
                },
                _ = tick.tick() => {
                    for (stream, rows) in open.iter_mut() {
                        if !rows.is_empty() {
                            let rows = std::mem::take(rows);
                            ready.push(close(stream, rows, &mut seqs));
                        }
                    }
                    flush(&store, &mut ready, &mut st).await;
                    let _ = status_tx.send(st.clone());
                    continue;
                }
            };
            for (stream, rows) in std::mem::take(&mut open) {
                if !rows.is_empty() {
                    ready.push(close(stream, rows, &mut seqs));
                }
            }
            // Finishing: retry a few times before giving up on the disk.
            for _ in 0..5 {
                flush(&store, &mut ready, &mut st).await;
                if ready.is_empty() {
                    break;
                }
                tokio::time::sleep(Duration::from_millis(200)).await;
            }
            let _ = status_tx.send(st.clone());
            if let Some(done) = finish {
                let _ = done.send(if ready.is_empty() { Ok(()) } else { Err(st.error.clone().unwrap_or_default()) });
            }
            break;
        }
    });
    Recorder { tx, status }
}

async fn flush(store: &Store, ready: &mut Vec<Chunk>, st: &mut RecorderStatus) {
    if ready.is_empty() {
        return;
    }
    match store.write_chunks(ready).await {
        Ok(()) => {
            st.rows_written += ready.iter().map(|c| c.records.len() as u64).sum::<u64>();
            ready.clear();
            st.error = None;
        }
        Err(e) => {
            st.error = Some(e.to_string());
            // Bounded: beyond this the oldest rows go, and are counted.
            let mut pending: usize = ready.iter().map(|c| c.records.len()).sum();
            while pending > MAX_PENDING_ROWS && !ready.is_empty() {
                let c = ready.remove(0);
                pending -= c.records.len();
                st.rows_dropped += c.records.len() as u64;
            }
        }
    }
    st.rows_pending = ready.iter().map(|c| c.records.len() as u64).sum();
}
