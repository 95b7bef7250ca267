//! `wheelvib router`: a Zenoh router joining nodes on several hosts.

use std::future::Future;

use crate::{NetError, ZenohMode, ZenohSettings, open_bounded_session};

/// A Zenoh router listening on `listen` (plain settings otherwise), until `shutdown`.
pub async fn router(
    listen: Vec<String>,
    shutdown: impl Future<Output = ()>,
    on_ready: impl FnOnce(),
) -> Result<(), NetError> {
    let cfg = ZenohSettings {
        mode: ZenohMode::Router,
        listen,
        connect: vec![],
        multicast_scouting: false,
        ..ZenohSettings::default()
    };
    router_with(&cfg, shutdown, on_ready).await
}

/// Like [`router`], with full session settings (TLS, access control); the mode is set to
/// `router`.
pub async fn router_with(
    settings: &ZenohSettings,
    shutdown: impl Future<Output = ()>,
    on_ready: impl FnOnce(),
) -> Result<(), NetError> {
    let cfg = ZenohSettings {
        mode: ZenohMode::Router,
        ..settings.clone()
    };
    // A router forwards on its receive threads: their blocked pushes must give up.
    let session = open_bounded_session(&cfg).await?;
    on_ready();
    shutdown.await;
    let _ = session.close().await;
    Ok(())
}
