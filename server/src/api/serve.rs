//! The HTTP server around [`super::app`]: what keeps it answering when
//! clients misbehave. `axum::serve` has no knob for these, so connections
//! are accepted here and each is served by hyper with:
//!
//! * a cap on open connections ([`Limits::connections`]): at it, the
//!   connection idle the longest (no request in flight) is closed to make
//!   room, and if none is idle the new one is; so 20 000 idle sockets can
//!   neither exhaust the file table nor keep a real client out;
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

/// Listens on `addr` with a deep accept queue (bursts of connections wait
/// in it instead of having their SYN dropped and retried a second later).
pub fn bind(addr: SocketAddr) -> std::io::Result<TcpListener> {
    let socket = if addr.is_ipv4() { tokio::net::TcpSocket::new_v4()? } else { tokio::net::TcpSocket::new_v6()? };
    socket.set_reuseaddr(true)?;
    socket.bind(addr)?;
    socket.listen(4096)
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

/// The open connections, oldest first, and whether each is serving a
/// request now.
#[derive(Default)]
struct Registry {
    next: u64,
    open: std::collections::BTreeMap<u64, (Arc<std::sync::atomic::AtomicUsize>, Arc<tokio::sync::Notify>)>,
}

impl Registry {
    fn add(&mut self) -> (u64, Arc<std::sync::atomic::AtomicUsize>, Arc<tokio::sync::Notify>) {
        let id = self.next;
        self.next += 1;
        let busy = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let evict = Arc::new(tokio::sync::Notify::new());
        self.open.insert(id, (busy.clone(), evict.clone()));
        (id, busy, evict)
    }

    /// Tells the oldest idle connection to close; false if none is idle.
    fn evict_oldest_idle(&mut self) -> bool {
        let idle = self.open.iter().find(|(_, (busy, _))| busy.load(std::sync::atomic::Ordering::Acquire) == 0);
        match idle.map(|(id, (_, evict))| (*id, evict.clone())) {
            Some((id, evict)) => {
                self.open.remove(&id);
                evict.notify_one();
                true
            }
            None => false,
        }
    }
}

/// Serves `app` on `listener` until `shutdown` resolves; then stops
/// accepting and gives open connections up to 5 s to finish.
pub async fn serve(listener: TcpListener, app: Router, limits: Limits, shutdown: impl Future<Output = ()>) {
    let slots = Arc::new(tokio::sync::Semaphore::new(limits.connections));
    let registry = Arc::new(std::sync::Mutex::new(Registry::default()));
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
        let permit = match slots.clone().try_acquire_owned() {
            Ok(p) => p,
            // Full: the longest-idle connection makes room (it closes at
            // once and gives its slot back); with none idle, the new one is
            // closed before a byte is read.
            Err(_) => {
                if !registry.lock().unwrap().evict_oldest_idle() {
                    drop(stream);
                    continue;
                }
                match tokio::time::timeout(Duration::from_millis(200), slots.clone().acquire_owned()).await {
                    Ok(Ok(p)) => p,
                    _ => {
                        drop(stream);
                        continue;
                    }
                }
            }
        };
        let _ = stream.set_nodelay(true);
        let app = app.clone();
        let mut closing = closing.clone();
        let registry = registry.clone();
        let (id, busy, evict) = registry.lock().unwrap().add();
        tokio::spawn(async move {
            let _permit = permit;
            let in_flight = busy.clone();
            let service = hyper::service::service_fn(move |mut req: hyper::Request<hyper::body::Incoming>| {
                req.extensions_mut().insert(ConnectInfo::<SocketAddr>(peer));
                // Busy from the request's head to its answer's head: such a
                // connection is not idle and is never the one evicted.
                let busy = in_flight.clone();
                busy.fetch_add(1, std::sync::atomic::Ordering::AcqRel);
                let answer = app.clone().oneshot(req.map(axum::body::Body::new));
                async move {
                    let r = answer.await;
                    busy.fetch_sub(1, std::sync::atomic::Ordering::AcqRel);
                    r
                }
            });
            let mut builder = hyper_util::server::conn::auto::Builder::new(TokioExecutor::new());
            builder.http1().timer(TokioTimer::new()).header_read_timeout(limits.header_read);
            let conn = builder.serve_connection_with_upgrades(TokioIo::new(stream), service);
            tokio::pin!(conn);
            tokio::select! {
                _ = conn.as_mut() => {}
                _ = evict.notified() => {}
                _ = closing.changed() => {
                    conn.as_mut().graceful_shutdown();
                    let _ = tokio::time::timeout(Duration::from_secs(5), conn.as_mut()).await;
                }
            }
            registry.lock().unwrap().open.remove(&id);
        });
    }
    let _ = closing_tx.send(true);
    // Wait (up to 5 s) for the connections to end.
    let _ = tokio::time::timeout(Duration::from_secs(6), slots.acquire_many(limits.connections as u32)).await;
}
