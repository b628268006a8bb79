//! Subscriptions shared by the agents of one session.
//!
//! Why: Zenoh matches every sample a session receives (and every put of
//! its own) against each of the session's subscribers in turn. With one
//! subscriber per agent and key, a host of K agents holds ~20·K of them
//! and each sample costs a scan of them all: profiled at 200 agents in
//! hosts of 25, that scan (`keyexpr::intersects`, `send_push`) was half of
//! all CPU. The bus declares one Zenoh subscriber per distinct key and
//! hands each sample to the agents that asked for that key, so a host's
//! subscribers are its distinct keys (the fleet's topics, its cells, its
//! robots' states), not its agents times its keys.
//!
//! Each agent still asks for what it alone needs and gets exactly that:
//! [`Subscription`] is its registration, and dropping it (the agent ends,
//! or its task is aborted: a `kill`) takes it off at once. A key's first
//! registration declares its subscriber before `subscribe` returns, as a
//! `declare_subscriber` would, so the ordering the lockstep protocol
//! relies on (a subscription made before the agent's command is in force
//! before the next clock: `shard`) holds; a later registration joins a
//! subscriber already in force.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, RwLock};

use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

/// What an agent does with a sample (never blocks: it queues it).
pub type Callback = Arc<dyn Fn(&Sample) + Send + Sync>;

type Sinks = Arc<RwLock<Vec<(u64, Callback)>>>;

struct Route {
    sinks: Sinks,
    _subscriber: Subscriber<()>,
}

/// The shared subscriptions of one session.
pub struct Bus {
    session: zenoh::Session,
    routes: Mutex<HashMap<String, Route>>,
    next: AtomicU64,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus").finish_non_exhaustive()
    }
}

/// One agent's registration for one key; dropping it ends it (and the
/// key's Zenoh subscriber with the last one).
#[derive(Debug)]
pub struct Subscription {
    bus: Arc<Bus>,
    key: String,
    token: u64,
}

impl Bus {
    /// A bus over `session`.
    pub fn new(session: zenoh::Session) -> Arc<Self> {
        Arc::new(Bus {
            session,
            routes: Mutex::new(HashMap::new()),
            next: AtomicU64::new(1),
        })
    }

    /// The session.
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// Zenoh subscribers declared now (for tests and logs).
    pub fn subscribers(&self) -> usize {
        self.lock().len()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<String, Route>> {
        self.routes.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Hands every sample on `key` to `callback` until the returned
    /// registration is dropped.
    pub async fn subscribe(
        self: &Arc<Self>,
        key: String,
        callback: Callback,
    ) -> anyhow::Result<Subscription> {
        let token = self.next.fetch_add(1, Ordering::Relaxed);
        let registration = Subscription {
            bus: self.clone(),
            key: key.clone(),
            token,
        };
        if let Some(route) = self.lock().get(&key) {
            write(&route.sinks).push((token, callback));
            return Ok(registration);
        }
        let sinks: Sinks = Arc::new(RwLock::new(vec![(token, callback.clone())]));
        let fan = sinks.clone();
        let subscriber = self
            .session
            .declare_subscriber(key.clone())
            .callback(move |sample: Sample| {
                let sinks = fan.read().unwrap_or_else(|e| e.into_inner());
                for (_, sink) in sinks.iter() {
                    sink(&sample);
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))?;
        let mut routes = self.lock();
        match routes.get(&key) {
            // Another agent declared the key meanwhile: join its route and
            // let ours go (it is dropped once the lock is released).
            Some(route) => {
                write(&route.sinks).push((token, callback));
                drop(routes);
                drop(subscriber);
            }
            None => {
                routes.insert(
                    key,
                    Route {
                        sinks,
                        _subscriber: subscriber,
                    },
                );
            }
        }
        Ok(registration)
    }
}

fn write(sinks: &Sinks) -> std::sync::RwLockWriteGuard<'_, Vec<(u64, Callback)>> {
    sinks.write().unwrap_or_else(|e| e.into_inner())
}

impl Drop for Subscription {
    fn drop(&mut self) {
        let gone = {
            let mut routes = self.bus.lock();
            let Some(route) = routes.get(&self.key) else {
                return;
            };
            let empty = {
                let mut sinks = write(&route.sinks);
                sinks.retain(|(t, _)| *t != self.token);
                sinks.is_empty()
            };
            if empty {
                routes.remove(&self.key)
            } else {
                None
            }
        };
        // The Zenoh subscriber is undeclared outside the lock.
        drop(gone);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicUsize;
    use std::time::Duration;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn one_zenoh_subscriber_per_key_feeds_every_registration_until_dropped() {
        let mut config = zenoh::Config::default();
        config
            .insert_json5("scouting/multicast/enabled", "false")
            .unwrap();
        config.insert_json5("listen/endpoints", "[]").unwrap();
        let session = zenoh::open(config).await.unwrap();
        let bus = Bus::new(session.clone());
        let counts: Vec<Arc<AtomicUsize>> = (0..3).map(|_| Arc::new(AtomicUsize::new(0))).collect();
        let cb = |c: &Arc<AtomicUsize>| -> Callback {
            let c = c.clone();
            Arc::new(move |_s: &Sample| {
                c.fetch_add(1, Ordering::SeqCst);
            })
        };
        let a = bus.subscribe("t/a".into(), cb(&counts[0])).await.unwrap();
        let b = bus.subscribe("t/a".into(), cb(&counts[1])).await.unwrap();
        let c = bus.subscribe("t/c".into(), cb(&counts[2])).await.unwrap();
        assert_eq!(bus.subscribers(), 2, "one per distinct key");
        session.put("t/a", "x").await.unwrap();
        session.put("t/c", "x").await.unwrap();
        let n = |i: usize| counts[i].load(Ordering::SeqCst);
        // Local delivery is synchronous in the put; allow the runtime a turn.
        for _ in 0..100 {
            if (n(0), n(1), n(2)) == (1, 1, 1) {
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        assert_eq!((n(0), n(1), n(2)), (1, 1, 1));
        drop(a);
        session.put("t/a", "x").await.unwrap();
        for _ in 0..100 {
            if n(1) == 2 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        assert_eq!((n(0), n(1)), (1, 2), "a dropped registration gets nothing");
        drop((b, c));
        assert_eq!(bus.subscribers(), 0, "the last one undeclares the key");
        session.close().await.unwrap();
    }
}
