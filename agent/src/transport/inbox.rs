//! The realtime inbox: high-rate samples (neighbour poses, the own
//! robot's state) wait here for the next control step instead of waking
//! the loop one by one.
//!
//! Why: a realtime agent with ten neighbours at 50 Hz receives about 550
//! samples a second, and its loop uses them only at its next step. Handing
//! each one over a waking channel costs two thread switches per sample
//! (the Zenoh receive thread wakes the loop, the loop sleeps again); on a
//! Raspberry Pi that is most of the agent's CPU. The inbox is the same
//! lock-free unbounded queue, but nobody waits on it: a send only pushes,
//! and the loop drains it at the top of each step. Each sample carries
//! its arrival instant, taken in the callback, so the neighbour table,
//! the failsafe and the receive-delay stage see when it really arrived,
//! not when it was drained.
//!
//! Lockstep does not use it: there a pose may complete the pending tick,
//! so it must wake the loop. Rare or urgent inputs (the estop, the goal,
//! assignments, liveliness, queries) always take the waking channel.
//!
//! Zenoh's rule holds (ZENOH.md): the send never blocks and never calls
//! Zenoh, so the receive thread is never held.

use std::time::Instant;

use tokio::sync::mpsc;

/// The sending half, cloned into Zenoh callbacks.
#[derive(Debug)]
pub struct InboxSender<T>(mpsc::UnboundedSender<(Instant, T)>);

impl<T> Clone for InboxSender<T> {
    fn clone(&self) -> Self {
        Self(self.0.clone())
    }
}

impl<T> InboxSender<T> {
    /// Stamps `item` with the current instant and queues it. Never blocks
    /// and wakes nobody; returns `false` once the inbox is gone (the loop
    /// has ended).
    pub fn send(&self, item: T) -> bool {
        self.0.send((Instant::now(), item)).is_ok()
    }
}

/// The receiving half, drained by the loop.
#[derive(Debug)]
pub struct Inbox<T>(mpsc::UnboundedReceiver<(Instant, T)>);

impl<T> Inbox<T> {
    /// The next queued item with its arrival instant, oldest first;
    /// `None` when the inbox is empty (or every sender is gone).
    pub fn try_next(&mut self) -> Option<(Instant, T)> {
        self.0.try_recv().ok()
    }

    /// Everything queued now, oldest first.
    pub fn drain(&mut self) -> Vec<(Instant, T)> {
        let mut out = Vec::with_capacity(self.0.len());
        while let Some(item) = self.try_next() {
            out.push(item);
        }
        out
    }
}

/// A new inbox.
pub fn inbox<T>() -> (InboxSender<T>, Inbox<T>) {
    let (tx, rx) = mpsc::unbounded_channel();
    (InboxSender(tx), Inbox(rx))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drains_in_arrival_order_with_arrival_stamps() {
        let (tx, mut rx) = inbox();
        let before = Instant::now();
        assert!(tx.send(1));
        std::thread::sleep(std::time::Duration::from_millis(5));
        let middle = Instant::now();
        assert!(tx.clone().send(2));
        assert!(tx.send(3));
        let got = rx.drain();
        let values: Vec<i32> = got.iter().map(|(_, v)| *v).collect();
        assert_eq!(values, vec![1, 2, 3]);
        assert!(got[0].0 >= before && got[0].0 < middle, "stamped at send");
        assert!(got[1].0 >= middle && got[2].0 >= got[1].0);
        assert!(rx.drain().is_empty());
        assert!(rx.try_next().is_none());
    }

    #[test]
    fn a_send_from_another_thread_is_seen_at_the_next_drain() {
        let (tx, mut rx) = inbox::<&'static str>();
        std::thread::spawn(move || tx.send("pose"))
            .join()
            .unwrap_or_default();
        assert_eq!(rx.drain().len(), 1);
    }

    #[test]
    fn send_reports_a_dropped_inbox() {
        let (tx, rx) = inbox::<u8>();
        drop(rx);
        assert!(!tx.send(7));
    }
}
