//! The receive stages for network-effects studies over the real mesh:
//! [`DelayLine`] holds what other robots say (poses, assignments, their
//! liveliness) for `receive_delay_ms` (+ jitter) before the agent sees it;
//! [`LossStage`] drops a seeded share of the poses and assignments
//! (`receive_loss`).
//!
//! Why a receive delay rather than a delaying relay on the links: on a
//! robot the driver is local, so only what crosses the radio is late. A
//! relay on the agent's Zenoh link would also delay its own state and
//! commands (the simulated robot is across that link), which no robot
//! has. The delay line delays exactly the inter-robot traffic, in arrival
//! order (jitter never reorders, as on one TCP link), and leaves the
//! robot loop alone; in lockstep the same question is answered by
//! `neighbour_delay_ticks`, which reproduces the pure runner bit for bit.
//!
//! Why loss at the receiver and per message: Zenoh's TCP links retransmit, so
//! packet loss on a real link (nftables drops) arrives as delay and
//! jitter, never as a lost pose. A pose sent best effort over a radio is
//! lost whole, for one receiver; that is what this stage reproduces. The
//! draws are seeded and mixed with the agent id, so two agents lose
//! different messages and a rerun loses the same sequence of draws. Pure:
//! no clock, no IO.

use std::collections::VecDeque;
use std::time::Duration;

use rand::{Rng as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;

/// FNV-1a of an id: stable across builds and platforms.
fn id_hash(id: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in id.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Holds items for a fixed delay plus a seeded uniform jitter in
/// `[0, jitter)`, releasing them in the order they came.
#[derive(Clone, Debug)]
pub struct DelayLine<T> {
    delay: Duration,
    jitter: Duration,
    rng: ChaCha8Rng,
    queue: VecDeque<(Duration, T)>,
}

impl<T> DelayLine<T> {
    /// A line with the given delay and jitter; draws seeded by `seed` and `id`.
    pub fn new(delay: Duration, jitter: Duration, seed: u64, id: &str) -> Self {
        Self {
            delay,
            jitter,
            rng: ChaCha8Rng::seed_from_u64(seed ^ id_hash(id) ^ 0x6a69_7474),
            queue: VecDeque::new(),
        }
    }

    /// Whether the line delays anything (a zero line passes items through).
    pub fn active(&self) -> bool {
        !self.delay.is_zero() || !self.jitter.is_zero()
    }

    /// Queues `item` that arrived at `now`; it is due at `now + delay +
    /// jitter`, but never before the item queued ahead of it.
    pub fn push(&mut self, now: Duration, item: T) {
        let jitter = if self.jitter.is_zero() {
            Duration::ZERO
        } else {
            self.jitter.mul_f64(self.rng.random::<f64>())
        };
        let mut due = now + self.delay + jitter;
        if let Some(&(last, _)) = self.queue.back() {
            due = due.max(last);
        }
        self.queue.push_back((due, item));
    }

    /// When the next item is due.
    pub fn next_due(&self) -> Option<Duration> {
        self.queue.front().map(|&(due, _)| due)
    }

    /// The next item if it is due at `now`.
    pub fn pop_due(&mut self, now: Duration) -> Option<T> {
        if self.next_due()? <= now {
            self.queue.pop_front().map(|(_, item)| item)
        } else {
            None
        }
    }

    /// Items waiting.
    pub fn len(&self) -> usize {
        self.queue.len()
    }

    /// Nothing waiting.
    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }
}

/// Drops each offered message with probability `p`.
#[derive(Clone, Debug)]
pub struct LossStage {
    p: f64,
    rng: ChaCha8Rng,
    dropped: u64,
}

impl LossStage {
    /// A stage dropping share `p` (clamped to [0, 1)) with draws seeded by
    /// `seed` and `id`.
    pub fn new(p: f64, seed: u64, id: &str) -> Self {
        Self {
            p: if p.is_finite() {
                p.clamp(0.0, 0.999_999)
            } else {
                0.0
            },
            rng: ChaCha8Rng::seed_from_u64(seed ^ id_hash(id)),
            dropped: 0,
        }
    }

    /// Whether to drop the next message (always `false` at p = 0, without
    /// a draw).
    pub fn drop_next(&mut self) -> bool {
        if self.p <= 0.0 {
            return false;
        }
        let lost = self.rng.random_bool(self.p);
        self.dropped += u64::from(lost);
        lost
    }

    /// Messages dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_come_out_after_the_delay_in_order() {
        let t0 = Duration::from_secs(1);
        let ms = Duration::from_millis;
        let mut line = DelayLine::new(ms(100), Duration::ZERO, 0, "uav1");
        assert!(line.active());
        line.push(t0, 'a');
        line.push(t0 + ms(30), 'b');
        assert_eq!(line.pop_due(t0 + ms(99)), None);
        assert_eq!(line.next_due(), Some(t0 + ms(100)));
        assert_eq!(line.pop_due(t0 + ms(100)), Some('a'));
        assert_eq!(line.pop_due(t0 + ms(129)), None);
        assert_eq!(line.pop_due(t0 + ms(130)), Some('b'));
        assert!(line.is_empty());
    }

    #[test]
    fn jitter_stays_in_its_bounds_and_never_reorders() {
        let t0 = Duration::from_secs(1);
        let ms = Duration::from_millis;
        let mut line = DelayLine::new(ms(50), ms(40), 3, "uav1");
        let mut dues = Vec::new();
        for i in 0..1000u32 {
            let at = t0 + ms(u64::from(i));
            line.push(at, i);
            let due = line.queue.back().unwrap().0;
            assert!(due >= at + ms(50), "item {i} early");
            dues.push(due);
        }
        assert!(dues.windows(2).all(|w| w[0] <= w[1]));
        // Without the order constraint an item is due before at + 90 ms;
        // with it, never later than the previous item's due time.
        let spread: Vec<u128> = dues
            .iter()
            .enumerate()
            .map(|(i, d)| (*d - (t0 + ms(i as u64))).as_millis())
            .collect();
        assert!(spread.iter().all(|&s| (50..90).contains(&s)), "{spread:?}");
        assert!(spread.iter().any(|&s| s >= 70), "jitter drawn: {spread:?}");
        let mut out = Vec::new();
        while let Some(i) = line.pop_due(t0 + ms(5000)) {
            out.push(i);
        }
        assert_eq!(out, (0..1000).collect::<Vec<_>>());
    }

    #[test]
    fn a_zero_line_is_inactive() {
        let line: DelayLine<()> = DelayLine::new(Duration::ZERO, Duration::ZERO, 0, "uav1");
        assert!(!line.active());
    }

    #[test]
    fn zero_loss_drops_nothing() {
        let mut s = LossStage::new(0.0, 7, "uav1");
        assert!((0..10_000).all(|_| !s.drop_next()));
        assert_eq!(s.dropped(), 0);
    }

    #[test]
    fn the_share_dropped_is_the_configured_one() {
        let mut s = LossStage::new(0.3, 7, "uav1");
        let n = 100_000;
        let lost = (0..n).filter(|_| s.drop_next()).count();
        let share = lost as f64 / f64::from(n);
        assert!((share - 0.3).abs() < 0.01, "dropped {share}");
        assert_eq!(s.dropped(), lost as u64);
    }

    #[test]
    fn draws_are_seeded_and_differ_between_agents() {
        let draws = |seed, id| {
            let mut s = LossStage::new(0.5, seed, id);
            (0..64).map(|_| s.drop_next()).collect::<Vec<_>>()
        };
        assert_eq!(draws(1, "uav1"), draws(1, "uav1"));
        assert_ne!(draws(1, "uav1"), draws(1, "uav2"));
        assert_ne!(draws(1, "uav1"), draws(2, "uav1"));
    }
}
