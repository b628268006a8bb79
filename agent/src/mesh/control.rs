//! A hosted agent's pause and resume (`crate::host`, docs/hosts.md): paused,
//! it handles nothing; its liveliness tokens go after its lease, as the
//! router drops a stopped process, and come back on the resume, when what
//! queued past the lease is discarded but for the liveliness changes.

use std::future::Future;
use std::time::Duration;

use flockmesh_coordinator::net::zerr;
use tokio::sync::mpsc;
use zenoh::liveliness::LivelinessToken;

use super::Arrival;
use crate::runtime::node::Input;
use crate::transport::inbox::Inbox;

/// One control message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Stop doing anything (SIGSTOP).
    Pause,
    /// Continue (SIGCONT).
    Resume,
}

/// An agent's control channel and the lease its pause emulates.
#[derive(Debug)]
pub struct Controls {
    rx: Option<mpsc::UnboundedReceiver<Control>>,
    lease: Duration,
}

impl Controls {
    /// No control: a lone agent (SIGSTOP does the real thing).
    pub fn none() -> Self {
        Controls {
            rx: None,
            lease: Duration::MAX,
        }
    }

    /// Controlled through `rx`; a pause takes the tokens down after `lease`.
    pub fn new(rx: mpsc::UnboundedReceiver<Control>, lease: Duration) -> Self {
        Controls {
            rx: Some(rx),
            lease,
        }
    }

    /// The next message; never completes without a channel.
    pub(super) async fn recv(&mut self) -> Control {
        if let Some(rx) = self.rx.as_mut() {
            if let Some(c) = rx.recv().await {
                return c;
            }
            self.rx = None;
        }
        std::future::pending().await
    }
}

/// The agent's liveliness tokens: the candidate one (if it stands for
/// election) first, so whoever sees it alive sees whether it stands.
pub(super) struct Tokens {
    session: zenoh::Session,
    keys: [Option<String>; 2],
    held: Vec<LivelinessToken>,
}

impl Tokens {
    pub(super) async fn declare(
        session: &zenoh::Session,
        candidate: Option<String>,
        alive: String,
    ) -> anyhow::Result<Self> {
        let mut t = Tokens {
            session: session.clone(),
            keys: [candidate, Some(alive)],
            held: Vec::new(),
        };
        t.up().await?;
        Ok(t)
    }

    async fn up(&mut self) -> anyhow::Result<()> {
        for key in self.keys.iter().flatten() {
            let token = self.session.liveliness().declare_token(key.clone()).await;
            self.held
                .push(token.map_err(zerr("declaring a liveliness token"))?);
        }
        Ok(())
    }

    /// Undeclares them, the alive token first.
    pub(super) async fn down(&mut self) {
        while let Some(t) = self.held.pop() {
            let _ = t.undeclare().await;
        }
    }
}

/// How a pause ended: resumed (`lapsed`: past the lease), or shut down.
pub(super) enum Paused {
    Resumed { lapsed: bool },
    Shutdown,
}

/// Paused until a resume or the shutdown; the tokens go after the lease.
pub(super) async fn paused<F: Future<Output = ()> + Unpin>(
    controls: &mut Controls,
    tokens: &mut Tokens,
    shutdown: &mut F,
) -> anyhow::Result<Paused> {
    tracing::info!("paused");
    let lease = tokio::time::sleep(controls.lease.min(Duration::from_secs(86_400 * 365)));
    tokio::pin!(lease);
    let mut lapsed = false;
    let end = loop {
        tokio::select! {
            _ = &mut *shutdown => break Paused::Shutdown,
            c = controls.recv() => if c == Control::Resume { break Paused::Resumed { lapsed } },
            _ = &mut lease, if !lapsed => {
                tracing::info!("paused past the lease: liveliness tokens gone");
                tokens.down().await;
                lapsed = true;
            }
        }
    };
    if lapsed && matches!(end, Paused::Resumed { .. }) {
        tokens.up().await?;
    }
    tracing::info!(lapsed, "resumed");
    Ok(end)
}

/// After a pause past the lease: drops what queued, but the liveliness
/// changes, which are queued again in order.
pub(super) fn discard(
    rx: &mut mpsc::UnboundedReceiver<Arrival>,
    inbox: &mut Inbox<Arrival>,
    tx: &mpsc::UnboundedSender<Arrival>,
) {
    inbox.drain();
    let mut kept = Vec::new();
    while let Ok(a) = rx.try_recv() {
        if let Arrival::Input(Input::AliveGone(_) | Input::Candidate(..)) = &a {
            kept.push(a);
        }
    }
    for a in kept {
        let _ = tx.send(a);
    }
}
