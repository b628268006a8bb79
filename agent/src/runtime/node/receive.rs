//! The node's receiving side: the rules that decide whether a sample may
//! act (decoding and its bounds, who owns a neighbour's slot, whether a
//! clear may release an estop), and the count of every sample refused.

use flockmesh_schemas::{
    decode, parse_key, DecodeErrorKind, DropReason, Estop, Message, Pose, Stamp, Topic,
};

use super::{stamp_order, Event, Node, Now};
use crate::runtime::neighbours::{NeighbourError, PoseSample, Upsert};

impl Node {
    /// Counts a refused sample on `key` (its claimed sender from the key)
    /// and logs it when the rate limit allows.
    pub(super) fn drop_sample(
        &mut self,
        reason: DropReason,
        key: &str,
        error: &dyn std::fmt::Display,
    ) {
        let sender = parse_key(key).ok().and_then(|k| k.topic.agent().cloned());
        if let Some(l) = self
            .drops
            .record(reason, sender.as_ref(), key, self.now.mono)
        {
            self.event(Event::Rejected {
                key: key.to_owned(),
                reason,
                error: error.to_string(),
                sender_total: l.sender_total,
                suppressed: l.suppressed,
            });
        }
    }

    pub(super) fn decode<M: Message>(&mut self, key: &str, bytes: &[u8]) -> Option<M> {
        match decode::<M>(bytes) {
            Ok(m) => Some(m),
            Err(e) => {
                let reason = match &e.kind {
                    DecodeErrorKind::Invalid(v) if v.is_implausible() => DropReason::Implausible,
                    _ => DropReason::Malformed,
                };
                self.drop_sample(reason, key, &e);
                None
            }
        }
    }

    pub(super) fn pose(&mut self, key: &str, bytes: &[u8], now: Now) {
        let id = match parse_key(key) {
            Ok(p) => match p.topic {
                Topic::Pose { id } | Topic::CellPose { id, .. } => id,
                _ => return,
            },
            Err(e) => {
                self.drop_sample(DropReason::Malformed, key, &e);
                return;
            }
        };
        if id == self.config.id {
            return;
        }
        self.report.poses_received += 1;
        if self.loss.drop_next() {
            return;
        }
        let Some(pose) = self.decode::<Pose>(key, bytes) else {
            return;
        };
        let sample = PoseSample::from(&pose);
        if let Stamp::Tick(t) = pose.header.stamp {
            self.lockstep.insert(id.as_str(), t, sample);
        }
        match self.table.upsert(id.as_str(), sample, now.mono) {
            Ok(Upsert::Ignored { stored_seq, seq }) => self.drop_sample(
                DropReason::OutOfSequence,
                key,
                &format_args!("seq {seq} does not continue the live sequence at {stored_seq}"),
            ),
            Ok(_) => {}
            Err(e @ NeighbourError::TooFast { .. }) => {
                self.drop_sample(DropReason::Implausible, key, &e)
            }
            Err(e @ NeighbourError::NonFinite { .. }) => {
                self.drop_sample(DropReason::Malformed, key, &e)
            }
            Err(e @ NeighbourError::Full { .. }) => {
                self.drop_sample(DropReason::TableFull, key, &e)
            }
        }
    }

    /// Whether an estop message may act: an engage always may (it is the
    /// safe side, and the newest stamp is kept); a clear only when it is
    /// not older than the estop it releases (a replayed clear is not), by
    /// stamps of the same kind. A clear with nothing latched changes
    /// nothing and is let through.
    pub(super) fn estop_accepts(&mut self, e: &Estop) -> bool {
        if e.engaged {
            let newest = match self.estop_stamp {
                Some(s) if stamp_order(&s) > stamp_order(&e.header.stamp) => s,
                _ => e.header.stamp,
            };
            self.estop_stamp = Some(newest);
            return true;
        }
        let Some(latched) = self.estop_stamp else {
            return true;
        };
        let (kind, value) = stamp_order(&e.header.stamp);
        let (latched_kind, latched_value) = stamp_order(&latched);
        if kind != latched_kind || value < latched_value {
            return false;
        }
        self.estop_stamp = None;
        true
    }
}
