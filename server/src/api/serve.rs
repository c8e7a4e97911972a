//! The HTTP server around [`super::app`]: what keeps it answering when
//! clients misbehave. `axum::serve` has no knob for these, so connections
//! are accepted here and each is served by hyper with:
//!
//! * a cap on open connections ([`Limits::connections`]): past it a new
//!   connection is closed at once, so 20 000 idle sockets cannot exhaust the
//!   file table or starve `/api/health`;
//! * a header-read timeout: a client that does not finish its request's
//!   headers in time (slowloris) is disconnected; an idle keep-alive
//!   connection is closed after the same time;
//! * the file limit raised to its hard maximum at start.
//!
//! Request timeouts and the body limit taken from `Content-Length` before
//! anything is read are tower layers in [`super::app`].

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::ConnectInfo;
use axum::Router;
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use tokio::net::TcpListener;
use tower::ServiceExt;

#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Connections open at once.
    pub connections: usize,
    /// A request's headers must arrive within this (and an idle
    /// keep-alive connection is closed after it).
    pub header_read: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { connections: 1024, header_read: Duration::from_secs(10) }
    }
}

/// Raises the soft limit on open files to the hard one; the new soft limit.
pub fn raise_file_limit() -> u64 {
    // SAFETY: getrlimit/setrlimit read and write the struct given.
    unsafe {
        let mut r: libc::rlimit = std::mem::zeroed();
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut r) != 0 {
            return 0;
        }
        if r.rlim_cur < r.rlim_max {
            let wanted = libc::rlimit { rlim_cur: r.rlim_max, rlim_max: r.rlim_max };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &wanted) == 0 {
                return wanted.rlim_cur as u64;
            }
        }
        r.rlim_cur as u64
    }
}

/// Serves `app` on `listener` until `shutdown` resolves; then stops
/// accepting and gives open connections up to 5 s to finish.
pub async fn serve(listener: TcpListener, app: Router, limits: Limits, shutdown: impl Future<Output = ()>) {
    let slots = Arc::new(tokio::sync::Semaphore::new(limits.connections));
    let (closing_tx, closing) = tokio::sync::watch::channel(false);
    tokio::pin!(shutdown);
    loop {
        let (stream, peer) = tokio::select! {
            a = listener.accept() => match a {
                Ok(a) => a,
                // Out of files or similar: back off a little, keep serving.
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            _ = &mut shutdown => break,
        };
        let Ok(permit) = slots.clone().try_acquire_owned() else {
            // Full: closed at once, before a byte is read.
            drop(stream);
            continue;
        };
        let _ = stream.set_nodelay(true);
        let app = app.clone();
        let mut closing = closing.clone();
        tokio::spawn(async move {
            let _permit = permit;
            let service = hyper::service::service_fn(move |mut req: hyper::Request<hyper::body::Incoming>| {
                req.extensions_mut().insert(ConnectInfo::<SocketAddr>(peer));
                app.clone().oneshot(req.map(axum::body::Body::new))
            });
            let mut builder = hyper_util::server::conn::auto::Builder::new(TokioExecutor::new());
            builder.http1().timer(TokioTimer::new()).header_read_timeout(limits.header_read);
            let conn = builder.serve_connection_with_upgrades(TokioIo::new(stream), service);
            tokio::pin!(conn);
            tokio::select! {
                _ = conn.as_mut() => {}
                _ = closing.changed() => {
                    conn.as_mut().graceful_shutdown();
                    let _ = tokio::time::timeout(Duration::from_secs(5), conn.as_mut()).await;
                }
            }
        });
    }
    let _ = closing_tx.send(true);
    // Wait (up to 5 s) for the connections to end.
    let _ = tokio::time::timeout(Duration::from_secs(6), slots.acquire_many(limits.connections as u32)).await;
}
