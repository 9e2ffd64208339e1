//! Deadlines on what a peer sends, for both listening ports. A socket that opens and
//! then sends nothing, or only part of its first request, would otherwise be held for
//! as long as the kernel keeps it, and enough of them deny service. So a connection
//! must send its first bytes within the handshake timeout, and (where set) must not go
//! silent for longer than the idle timeout; a read past a deadline fails with
//! `TimedOut`, and the server closes the connection.

use std::io;
use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::time::{Instant, Sleep};

/// The bytes that open a connection: the HTTP/2 client preface is 24 bytes, and a TLS
/// ClientHello or an HTTP/1 request line is longer.
const FIRST_BYTES: usize = 24;

/// When a connection must have sent what.
#[derive(Debug, Clone, Copy)]
pub struct Deadlines {
    /// For the first [`FIRST_BYTES`], counted from the accept.
    pub handshake: Duration,
    /// Longest silence after them; `None` leaves that to the protocol (HTTP/2 pings).
    pub idle: Option<Duration>,
}

/// A connection held to its [`Deadlines`].
#[derive(Debug)]
pub struct Deadlined<T> {
    inner: T,
    deadlines: Deadlines,
    /// First bytes still to come.
    first_bytes_left: usize,
    /// Fires at the current deadline; `None` once there is none.
    timer: Option<Pin<Box<Sleep>>>,
}

impl<T> Deadlined<T> {
    /// `inner`, just accepted.
    pub fn new(inner: T, deadlines: Deadlines) -> Self {
        Self {
            inner,
            deadlines,
            first_bytes_left: FIRST_BYTES,
            timer: Some(Box::pin(tokio::time::sleep(deadlines.handshake))),
        }
    }

    fn bytes_read(&mut self, n: usize) {
        let was_handshaking = self.first_bytes_left > 0;
        self.first_bytes_left = self.first_bytes_left.saturating_sub(n);
        if self.first_bytes_left > 0 {
            return;
        }
        match (self.deadlines.idle, self.timer.as_mut()) {
            (Some(idle), Some(timer)) => timer.as_mut().reset(Instant::now() + idle),
            (None, _) if was_handshaking => self.timer = None,
            _ => {}
        }
    }
}

impl<T: AsyncRead + Unpin> AsyncRead for Deadlined<T> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let before = buf.filled().len();
        match Pin::new(&mut self.inner).poll_read(cx, buf) {
            Poll::Ready(Ok(())) => {
                let n = buf.filled().len() - before;
                if n > 0 {
                    self.bytes_read(n);
                }
                Poll::Ready(Ok(()))
            }
            Poll::Ready(Err(error)) => Poll::Ready(Err(error)),
            Poll::Pending => {
                let handshaking = self.first_bytes_left > 0;
                match self.timer.as_mut().map(|timer| timer.as_mut().poll(cx)) {
                    Some(Poll::Ready(())) => Poll::Ready(Err(io::Error::new(
                        io::ErrorKind::TimedOut,
                        if handshaking {
                            "the peer did not open its connection in time"
                        } else {
                            "the peer sent nothing for too long"
                        },
                    ))),
                    _ => Poll::Pending,
                }
            }
        }
    }
}

impl<T: AsyncWrite + Unpin> AsyncWrite for Deadlined<T> {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
}

impl<T: tonic::transport::server::Connected> tonic::transport::server::Connected for Deadlined<T> {
    type ConnectInfo = T::ConnectInfo;

    fn connect_info(&self) -> Self::ConnectInfo {
        self.inner.connect_info()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    fn deadlines(idle: Option<u64>) -> Deadlines {
        Deadlines {
            handshake: Duration::from_secs(5),
            idle: idle.map(Duration::from_secs),
        }
    }

    #[tokio::test(start_paused = true)]
    async fn a_peer_that_sends_too_little_too_late_times_out() {
        let (client, server) = tokio::io::duplex(64);
        let mut server = Deadlined::new(server, deadlines(None));
        let mut client = client;
        client.write_all(b"PRI * HTTP/2.0").await.unwrap();
        let mut buf = [0u8; 64];
        assert_eq!(server.read(&mut buf).await.unwrap(), 14);
        let error = server.read(&mut buf).await.unwrap_err();
        assert_eq!(error.kind(), io::ErrorKind::TimedOut);
        assert!(error.to_string().contains("did not open"), "{error}");
    }

    #[tokio::test(start_paused = true)]
    async fn after_the_first_bytes_only_the_idle_deadline_holds() {
        let (mut client, server) = tokio::io::duplex(64);
        let mut patient = Deadlined::new(server, deadlines(None));
        client.write_all(&[b'x'; FIRST_BYTES]).await.unwrap();
        let mut buf = [0u8; 64];
        assert_eq!(patient.read(&mut buf).await.unwrap(), FIRST_BYTES);
        // No idle deadline: a minute of silence is fine.
        let waited = tokio::time::timeout(Duration::from_secs(60), patient.read(&mut buf)).await;
        assert!(waited.is_err(), "the read should still be waiting");

        let (mut client, server) = tokio::io::duplex(64);
        let mut strict = Deadlined::new(server, deadlines(Some(10)));
        client.write_all(&[b'x'; FIRST_BYTES]).await.unwrap();
        assert_eq!(strict.read(&mut buf).await.unwrap(), FIRST_BYTES);
        tokio::time::sleep(Duration::from_secs(8)).await;
        client.write_all(b"more").await.unwrap();
        // Each read moves the idle deadline on.
        assert_eq!(strict.read(&mut buf).await.unwrap(), 4);
        tokio::time::sleep(Duration::from_secs(8)).await;
        client.write_all(b"more").await.unwrap();
        assert_eq!(strict.read(&mut buf).await.unwrap(), 4);
        let error = strict.read(&mut buf).await.unwrap_err();
        assert!(
            error.to_string().contains("nothing for too long"),
            "{error}"
        );
    }
}
