//! The run seal: how a launched mesh tells its own processes' samples from
//! anyone else's on the same network.
//!
//! Why: a simulated fleet runs on plain loopback TCP (no certificates to
//! make for a demo), so any process on the host could publish a robot's
//! state, a command or the lockstep clock, and the robots would act on it.
//! The launcher (`flockmesh-simbridge run`) draws a fresh 128-bit secret
//! from the operating system's entropy for each run and hands it to the
//! agents it starts in their environment ([`SEAL_ENV`], never in a file of
//! the run folder). Every sample on a sealed channel carries it as its
//! Zenoh attachment, and every receiver drops and counts a sample on such
//! a channel without it: the agents take their clock, their robot's state
//! and (lockstep) the poses of the tick only from the run's own processes,
//! and the simbridge takes commands and telemetry only from its agents.
//! Realtime poses are not sealed, so a real robot's agent can join a
//! simulated fleet; the receivers' own rules defend them.
//!
//! The seal is a shared secret, not a signature: it keeps out whoever does
//! not have it (another process, a stranger on the LAN), not a process that
//! can read the agents' environment. The field's protection is mutual TLS
//! and access control (deploy/README.md).

use std::fmt;

/// The environment variable that carries the seal to a launched agent.
pub const SEAL_ENV: &str = "FLOCKMESH_RUN_SEAL";

/// Bytes of a seal.
pub const SEAL_BYTES: usize = 16;

/// A run's seal.
#[derive(Clone, PartialEq, Eq)]
pub struct Seal([u8; SEAL_BYTES]);

impl fmt::Debug for Seal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // A secret is never printed.
        f.write_str("Seal(..)")
    }
}

/// A seal that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{SEAL_ENV} = {value:?} is invalid: must be {} hexadecimal digits", SEAL_BYTES * 2)]
pub struct SealError {
    /// What was given (its length only, if long: it may be a secret).
    pub value: String,
}

impl Seal {
    /// A fresh seal from the operating system's entropy.
    pub fn generate() -> Self {
        use rand::RngCore as _;
        let mut bytes = [0u8; SEAL_BYTES];
        rand::rng().fill_bytes(&mut bytes);
        Self(bytes)
    }

    /// The seal in [`SEAL_ENV`], if set.
    pub fn from_env() -> Result<Option<Self>, SealError> {
        match std::env::var(SEAL_ENV) {
            Ok(text) => Self::parse(&text).map(Some),
            Err(_) => Ok(None),
        }
    }

    /// A seal from its hexadecimal text.
    pub fn parse(text: &str) -> Result<Self, SealError> {
        let refuse = || SealError {
            value: if text.len() <= SEAL_BYTES * 2 + 8 {
                text.to_owned()
            } else {
                format!("<{} characters>", text.len())
            },
        };
        if text.len() != SEAL_BYTES * 2 || !text.is_ascii() {
            return Err(refuse());
        }
        let mut bytes = [0u8; SEAL_BYTES];
        for (i, b) in bytes.iter_mut().enumerate() {
            *b = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).map_err(|_| refuse())?;
        }
        Ok(Self(bytes))
    }

    /// Its hexadecimal text (what goes in [`SEAL_ENV`]).
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// The bytes a sealed sample carries as its attachment.
    pub fn as_bytes(&self) -> &[u8] {
        &self.0
    }

    /// Whether a sample's attachment is this seal (compared in constant
    /// time, so a timing does not tell how much of a guess was right).
    pub fn opens(&self, attachment: Option<&[u8]>) -> bool {
        let Some(a) = attachment else {
            return false;
        };
        a.len() == SEAL_BYTES && a.iter().zip(self.0).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_its_text_and_opens_only_itself() {
        let s = Seal::generate();
        let back = Seal::parse(&s.to_hex()).unwrap();
        assert_eq!(back, s);
        assert!(s.opens(Some(s.as_bytes())));
        assert!(!s.opens(None));
        assert!(!s.opens(Some(&s.as_bytes()[..SEAL_BYTES - 1])));
        let mut other = s.as_bytes().to_vec();
        other[SEAL_BYTES - 1] ^= 1;
        assert!(!s.opens(Some(&other)));
        assert_ne!(Seal::generate(), s, "two runs draw two seals");
        assert_eq!(format!("{s:?}"), "Seal(..)");
    }

    #[test]
    fn bad_text_is_refused_by_name() {
        let e = Seal::parse("xyz").unwrap_err();
        assert_eq!(
            e.to_string(),
            "FLOCKMESH_RUN_SEAL = \"xyz\" is invalid: must be 32 hexadecimal digits"
        );
        assert!(Seal::parse(&"g".repeat(32)).is_err());
        assert!(Seal::parse(&"é".repeat(16)).is_err());
    }
}
