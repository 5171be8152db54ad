//! The bound on connections: the server's incoming TCP connections pass through a counter;
//! one over `limits.max_connections` is closed as soon as it is accepted (its client sees the
//! connection end before any HTTP/2), counted and logged.

use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::task::{Context, Poll};

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;
use tokio_stream::{Stream, StreamExt};
use tonic::transport::server::{Connected, TcpConnectInfo};

use crate::metrics::Metrics;

/// The config key of the bound.
const KEY: &str = "limits.max_connections";

/// A served connection: counted in `gait_connections` until dropped.
pub struct CountedConnection {
    stream: TcpStream,
    metrics: Arc<Metrics>,
}

impl Drop for CountedConnection {
    fn drop(&mut self) {
        self.metrics.connections.fetch_sub(1, Ordering::Relaxed);
    }
}

/// The connections of `listener` the server may serve: at most `max` at once, the others
/// closed as accepted.
pub fn bounded(
    listener: tokio::net::TcpListener,
    max: usize,
    metrics: Arc<Metrics>,
) -> impl Stream<Item = io::Result<CountedConnection>> {
    tokio_stream::wrappers::TcpListenerStream::new(listener).filter_map(move |accepted| {
        let stream = match accepted {
            Ok(stream) => stream,
            Err(e) => return Some(Err(e)),
        };
        let open = metrics.connections.fetch_add(1, Ordering::Relaxed);
        if open >= max as u64 {
            metrics.connections.fetch_sub(1, Ordering::Relaxed);
            metrics.refuse_by_limit(KEY);
            let refused = metrics.limit_refusals().get(KEY).copied().unwrap_or(0);
            // Logged at 1, 2, 4, 8, ... refusals: a flood does not flood the log.
            if refused.is_power_of_two() {
                tracing::warn!(
                    "closed a connection from {}: {max} are open ({KEY}); {refused} refused so far",
                    stream
                        .peer_addr()
                        .map_or_else(|_| "?".into(), |a| a.to_string())
                );
            }
            return None;
        }
        // Small chunks and policy updates should not wait for Nagle's algorithm.
        let _ = stream.set_nodelay(true);
        Some(Ok(CountedConnection {
            stream,
            metrics: Arc::clone(&metrics),
        }))
    })
}

impl Connected for CountedConnection {
    type ConnectInfo = TcpConnectInfo;

    fn connect_info(&self) -> Self::ConnectInfo {
        self.stream.connect_info()
    }
}

impl AsyncRead for CountedConnection {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_read(cx, buf)
    }
}

impl AsyncWrite for CountedConnection {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.stream).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.stream).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }
}
