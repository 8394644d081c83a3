//! Per-link MAVLink 2 signing in the routing core: check what comes in on a link (mode `require`:
//! only good signatures pass) and sign the companion's own frames going out on it. Forwarded frames
//! are never re-signed (a router does not modify frames); the key and the clock come from outside.

use std::sync::Arc;

use propsonar_dialect::signing::{Signer, SigningKey, Verifier, VerifyError};
use serde::Deserialize;

/// Signed streams (sysid, compid, link id) remembered per link; the least recently used one is
/// forgotten beyond this (a link carries a handful of senders).
pub const SIGNED_STREAMS_PER_LINK: usize = 32;

/// What a link does about signatures.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SigningMode {
    /// No checks, no signing.
    #[default]
    Off,
    /// The companion's own frames going out on the link are signed; unsigned frames coming in
    /// pass, signed ones must verify (a bad signature or a replay is dropped).
    SignOutgoing,
    /// As `sign-outgoing`, and frames coming in must be signed: unsigned ones are dropped.
    Require,
}

/// A link's signing setup.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkSigning {
    pub key: SigningKey,
    pub mode: SigningMode,
    /// Link id written into the companion's signatures on this link.
    pub link_id: u8,
}

/// Why a frame coming in was refused by the link's signing rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignatureDrop {
    /// Unsigned (or MAVLink 1) on a link that requires signatures.
    Unsigned,
    /// The signature does not match the key.
    BadSignature,
    /// A timestamp already seen on its stream, or a new stream too old (a replay).
    Replayed,
}

/// The signing state of one link: its verifier (replay table) and its signer (timestamps).
#[derive(Debug, Clone)]
pub(crate) struct SigningState {
    mode: SigningMode,
    verifier: Verifier<SIGNED_STREAMS_PER_LINK>,
    signer: Signer,
}

impl SigningState {
    /// `None` for `mode = off`: the link then costs nothing.
    pub(crate) fn new(signing: &LinkSigning) -> Option<Self> {
        (signing.mode != SigningMode::Off).then(|| SigningState {
            mode: signing.mode,
            verifier: Verifier::new(signing.key.clone()),
            signer: Signer::new(signing.key.clone(), signing.link_id),
        })
    }

    /// Checks a whole frame that came in at signing clock `clock` (10 us units since 2015).
    pub(crate) fn check_incoming(&mut self, frame: &[u8], clock: u64) -> Result<(), SignatureDrop> {
        match self.verifier.verify(frame, clock) {
            Ok(_) => Ok(()),
            Err(VerifyError::Unsigned) | Err(VerifyError::Malformed) => {
                if self.mode == SigningMode::Require {
                    Err(SignatureDrop::Unsigned)
                } else {
                    Ok(())
                }
            }
            Err(VerifyError::BadSignature) => Err(SignatureDrop::BadSignature),
            Err(
                VerifyError::Replayed { .. }
                | VerifyError::Stale { .. }
                | VerifyError::TooFarAhead { .. },
            ) => Err(SignatureDrop::Replayed),
        }
    }

    /// A signed copy of the companion's own unsigned frame `frame` for this link, or `None` when
    /// it cannot be signed (MAVLink 1, already signed, or a CRC that does not match `crc_extra`).
    pub(crate) fn sign_own(
        &mut self,
        frame: &[u8],
        crc_extra: u8,
        clock: u64,
    ) -> Option<Arc<[u8]>> {
        let mut buf = [0u8; propsonar_dialect::MAX_FRAME_LEN];
        buf.get_mut(..frame.len())?.copy_from_slice(frame);
        // Never behind the newest timestamp heard on the link (the spec's local timestamp).
        let clock = self.verifier.local_timestamp(clock);
        let len = self.signer.sign(&mut buf, frame.len(), crc_extra, clock).ok()?;
        Some(Arc::from(&buf[..len]))
    }
}
