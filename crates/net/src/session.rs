//! Zenoh settings and sessions: the `[zenoh]` table ([`ZenohSettings`]), the configuration
//! built from it ([`zenoh_config`]: endpoints, scouting, the congestion wait, TLS and access
//! control after [`crate::security::check`]) and the sessions every Zenoh user of wheelvib
//! opens ([`open_session`], [`open_bounded_session`]).

use crate::NetError;

pub use crate::settings::{DEFAULT_LISTEN, ZenohMode, ZenohSettings};

/// Builds a Zenoh configuration from the settings.
///
/// Sets `mode`, `listen/endpoints`, `connect/endpoints` and
/// `scouting/multicast/enabled`, and the TLS and access-control settings after
/// [`crate::security::check`] (plaintext beyond loopback is refused here). Gossip scouting is left at Zenoh's default (on), which
/// only travels over sessions that already exist, so peers with explicit endpoints on
/// loopback find each other without multicast.
pub fn zenoh_config(settings: &ZenohSettings) -> Result<zenoh::Config, NetError> {
    crate::security::check(settings)?;
    let mut config = zenoh::Config::default();
    let json = |v: &dyn erased::Json| v.to_json();
    let set = |config: &mut zenoh::Config, key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|source| NetError::Config {
                key: key.into(),
                source,
            })
    };
    set(&mut config, "mode", json(&settings.mode.as_str()))?;
    set(&mut config, "listen/endpoints", json(&settings.listen))?;
    set(&mut config, "connect/endpoints", json(&settings.connect))?;
    set(
        &mut config,
        "scouting/multicast/enabled",
        json(&settings.multicast_scouting),
    )?;
    // Blocking congestion control is our back-pressure: a publisher waits for as long as
    // the pipeline needs. Zenoh's default closes the whole session after a put has waited
    // 5 s, which under a sustained slow sink silently loses the rest of every stream on
    // that link (docs/performance.md). 24 h instead (zenoh 1.10 panics
    // on its own "forever", -1, adding it to an Instant); a peer that dies is still
    // detected by the link lease.
    set(
        &mut config,
        "transport/link/tx/queue/congestion_control/block/wait_before_close",
        BLOCK_WAIT_BEFORE_CLOSE_US.to_string(),
    )?;
    crate::security::apply(settings, &mut config)?;
    Ok(config)
}

mod erased {
    /// Serialises a value to JSON (used for json5 config values).
    pub(super) trait Json {
        fn to_json(&self) -> String;
    }
    impl<T: serde::Serialize> Json for T {
        fn to_json(&self) -> String {
            serde_json::to_string(self).unwrap_or_default()
        }
    }
}

/// How long a blocked put may wait for the subscriber before Zenoh closes the session (µs).
pub const BLOCK_WAIT_BEFORE_CLOSE_US: u64 = 86_400_000_000;

/// The same for a session whose receive threads themselves push blocking messages (µs):
/// 30 s. Such sessions are
/// - publishers with a recovery cache, which answer recovery queries on Zenoh's receive
///   thread: if the link dies while a reply waits for room in its queue, that thread is
///   stuck in the reply and never sees the link close, so the session neither fails nor
///   reconnects until the wait ends (found with 64 chairs through a killed router: 24 h);
/// - routers (`wheelvib router`), which forward every sample on their two receive threads:
///   when both wait on the full queue of a subscriber that stopped reading (a frozen
///   process, a laptop asleep), nothing else gets through the router, and not even that
///   subscriber's link can be closed, until the wait ends (found in the chaos test: a
///   router that stopped forwarding for good).
///
/// After 30 s the message is dropped and that link is closed and re-opened instead; what
/// was queued on it is recovered from the publishers' caches.
pub const BOUNDED_BLOCK_WAIT_BEFORE_CLOSE_US: u64 = 30_000_000;

/// Opens a Zenoh session whose blocked pushes give up after
/// [`BOUNDED_BLOCK_WAIT_BEFORE_CLOSE_US`] (see there which sessions need it):
/// [`open_session`] otherwise.
pub async fn open_bounded_session(settings: &ZenohSettings) -> Result<zenoh::Session, NetError> {
    let mut config = zenoh_config(settings)?;
    config
        .insert_json5(
            "transport/link/tx/queue/congestion_control/block/wait_before_close",
            &BOUNDED_BLOCK_WAIT_BEFORE_CLOSE_US.to_string(),
        )
        .map_err(|source| NetError::Config {
            key: "transport/link/tx/queue/congestion_control/block/wait_before_close".into(),
            source,
        })?;
    zenoh::open(config).await.map_err(|source| NetError::Zenoh {
        what: "session open",
        source,
    })
}

/// Opens a Zenoh session with the settings.
pub async fn open_session(settings: &ZenohSettings) -> Result<zenoh::Session, NetError> {
    let config = zenoh_config(settings)?;
    zenoh::open(config).await.map_err(|source| NetError::Zenoh {
        what: "session open",
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_settings_build_a_config() {
        let s = ZenohSettings::default();
        assert_eq!(s.mode, ZenohMode::Peer);
        assert!(!s.multicast_scouting);
        let c = zenoh_config(&s).unwrap();
        // Back-pressure never closes the session.
        let wait = c
            .get_json("transport/link/tx/queue/congestion_control/block/wait_before_close")
            .unwrap();
        assert_eq!(wait, BLOCK_WAIT_BEFORE_CLOSE_US.to_string());
        let bad = serde_json::from_str::<ZenohSettings>(r#"{"mode":"tower"}"#);
        let err = bad.unwrap_err().to_string();
        assert!(
            err.contains("zenoh.mode: \"tower\" is not one of peer, client, router"),
            "{err}"
        );
        let client = serde_json::from_str::<ZenohSettings>(r#"{"mode":"client"}"#).unwrap();
        assert_eq!(client.mode, ZenohMode::Client);
        assert_eq!(
            serde_json::to_string(&ZenohMode::Router).unwrap(),
            "\"router\""
        );
        let bad = ZenohSettings {
            listen: vec!["nonsense".into()],
            ..s
        };
        assert!(zenoh_config(&bad).is_err());
        let toml_err = serde_json::from_str::<ZenohSettings>(r#"{"mode":"peer","typo":1}"#);
        assert!(toml_err.is_err(), "unknown keys are refused");
    }
}
