//! What the two WebSocket endpoints (`/v1/stream` and `/foxglove`) share:
//! the socket's limits, the reading half in its own task, sending with a
//! timeout, closing, the subscribe timeout, and the 426 for a plain GET.
//!
//! The reading half has its own task so that sending a frame never polls
//! (and re-arms) the receive side: tungstenite prepares its read buffer on
//! every poll, and a session that polled it once per outgoing frame spent
//! most of its time doing that.

use std::time::Duration;

use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use futures_util::stream::SplitSink;
use futures_util::{SinkExt, StreamExt};
use tokio::sync::mpsc;

use super::error::ApiError;

/// Largest message a client may send, bytes.
pub const MAX_CLIENT_MESSAGE: usize = 64 * 1024;
pub const PING_PERIOD: Duration = Duration::from_secs(15);
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(45);
pub const SEND_TIMEOUT: Duration = Duration::from_secs(30);

/// WebSocket close codes (RFC 6455).
pub const CLOSE_GOING_AWAY: u16 = 1001;
pub const CLOSE_POLICY: u16 = 1008;
pub const CLOSE_TOO_BIG: u16 = 1009;

/// The writing half of a session's socket.
pub type Sender = SplitSink<WebSocket, Message>;

/// The limits of both endpoints; `max_flush` is the most payload a session
/// gathers before one flush.
pub fn configure(ws: WebSocketUpgrade, max_flush: usize) -> WebSocketUpgrade {
    ws.max_message_size(MAX_CLIENT_MESSAGE)
        .max_frame_size(MAX_CLIENT_MESSAGE)
        // Clients send small control messages; the default 128 KiB read
        // buffer would be prepared on every read.
        .read_buffer_size(4 * 1024)
        // Bounded per client: a blocked send waits instead of buffering.
        .write_buffer_size(64 * 1024)
        .max_write_buffer_size(2 * max_flush + 64 * 1024)
}

/// A plain request to a WebSocket endpoint: 426 with the error body.
pub fn upgrade_required(why: &str) -> Response {
    ApiError::new(
        StatusCode::UPGRADE_REQUIRED,
        "upgrade_required",
        format!("this endpoint is a WebSocket ({why}); connect with a WebSocket client"),
    )
    .into_response()
}

/// What the reading half of a session passes on.
#[derive(Debug)]
pub enum Incoming {
    Message(Message),
    /// The connection failed; `too_big` if a client frame was over the limit.
    Failed {
        too_big: bool,
    },
}

/// The reading half's task, ended with the session.
#[derive(Debug)]
pub struct Reader(tokio::task::JoinHandle<()>);

impl Drop for Reader {
    fn drop(&mut self) {
        self.0.abort();
    }
}

/// Splits `socket`: the writing half, the client's messages, and the task
/// that reads them (`what` names the endpoint in the logs).
pub fn split(socket: WebSocket, what: &'static str) -> (Sender, mpsc::Receiver<Incoming>, Reader) {
    let (sender, mut incoming) = socket.split();
    let (to_session, from_client) = mpsc::channel::<Incoming>(16);
    let reader = tokio::spawn(async move {
        while let Some(m) = incoming.next().await {
            let (m, last) = match m {
                Ok(m) => (Incoming::Message(m), false),
                Err(e) => {
                    let text = e.to_string();
                    tracing::debug!(error = %text, endpoint = what, "stream client gone");
                    let too_big = text.contains("too long") || text.contains("too big");
                    (Incoming::Failed { too_big }, true)
                }
            };
            if to_session.send(m).await.is_err() || last {
                break;
            }
        }
    });
    (sender, from_client, Reader(reader))
}

/// Queues `messages` and flushes once; gives up after [`SEND_TIMEOUT`]
/// (the client is not reading).
pub async fn send(
    socket: &mut Sender,
    messages: impl IntoIterator<Item = Message>,
    what: &'static str,
) -> Result<(), ()> {
    let all = async {
        for m in messages {
            socket.feed(m).await?;
        }
        socket.flush().await
    };
    match tokio::time::timeout(SEND_TIMEOUT, all).await {
        Ok(Ok(())) => Ok(()),
        Ok(Err(_)) => Err(()),
        Err(_) => {
            tracing::info!(
                endpoint = what,
                "stream client not reading for 30 s; dropped"
            );
            Err(())
        }
    }
}

/// Sends a close frame, waiting at most a second.
pub async fn close(socket: &mut Sender, code: u16, reason: &'static str) {
    let frame = CloseFrame {
        code,
        reason: reason.into(),
    };
    let _ = tokio::time::timeout(
        Duration::from_secs(1),
        socket.send(Message::Close(Some(frame))),
    )
    .await;
}

/// The subscribe timeout of a session: it runs while the session has no
/// subscription, from the session's start, the end of its last
/// subscription, or its last other use.
#[derive(Debug)]
pub struct Unused {
    timeout: Duration,
    since: Option<tokio::time::Instant>,
}

impl Unused {
    pub fn new(timeout: Duration) -> Unused {
        Unused {
            timeout,
            since: Some(tokio::time::Instant::now()),
        }
    }

    /// After a client message: whether the session now has a subscription,
    /// and whether the message was another use of it.
    pub fn follow(&mut self, subscribed: bool, used: bool) {
        if subscribed {
            self.since = None;
        } else if used || self.since.is_none() {
            self.since = Some(tokio::time::Instant::now());
        }
    }

    /// Resolves when the timeout has run out (never while subscribed).
    pub async fn expired(&self) {
        match self.since {
            Some(t) => tokio::time::sleep_until(t + self.timeout).await,
            None => std::future::pending().await,
        }
    }
}

/// Closes a session that stayed without a subscription (1008), counted.
pub async fn close_unused(socket: &mut Sender, limits: &crate::state::limits::Limits) {
    limits.metrics().sessions_unsubscribed.inc();
    close(
        socket,
        CLOSE_POLICY,
        "no subscription within the subscribe timeout",
    )
    .await;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(start_paused = true)]
    async fn the_subscribe_timeout_runs_only_without_a_subscription() {
        let t = Duration::from_secs(30);
        let mut u = Unused::new(t);
        let t0 = tokio::time::Instant::now();
        assert_eq!(u.since, Some(t0));
        tokio::time::advance(Duration::from_secs(10)).await;
        // A message that is no use (a bad op) does not restart it.
        u.follow(false, false);
        assert_eq!(u.since, Some(t0));
        // A publish or command does.
        u.follow(false, true);
        assert_eq!(u.since, Some(t0 + Duration::from_secs(10)));
        u.follow(true, false);
        assert_eq!(u.since, None);
        tokio::time::advance(Duration::from_secs(100)).await;
        // The last unsubscribe starts it again.
        u.follow(false, false);
        let t1 = tokio::time::Instant::now();
        assert_eq!(u.since, Some(t1));
        let expired = tokio::time::timeout(t - Duration::from_millis(1), u.expired()).await;
        assert!(expired.is_err(), "expired early");
        tokio::time::timeout(Duration::from_millis(2), u.expired())
            .await
            .expect("expired on time");
    }
}
