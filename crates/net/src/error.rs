//! What can go wrong in the shared Zenoh layer.

/// An error of the Zenoh layer: bad settings (refused before anything is bound) or a Zenoh
/// operation that failed.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// Invalid Zenoh settings.
    #[error("invalid Zenoh setting `{key}`: {source}")]
    Config {
        /// Setting.
        key: String,
        /// Cause.
        #[source]
        source: zenoh::Error,
    },
    /// A plaintext endpoint beyond loopback without `allow_plaintext`.
    #[error(
        "plaintext {list} endpoint `{endpoint}` is not a loopback address: anyone on that network could read and forge the data. To encrypt and authenticate it, {how}; to send it unencrypted anyway, pass --allow-plaintext (allow_plaintext = true in [zenoh])"
    )]
    Plaintext {
        /// The endpoint as given.
        endpoint: String,
        /// `listen` or `connect`.
        list: &'static str,
        /// How to enable TLS.
        how: &'static str,
    },
    /// Invalid TLS or access-control settings (a missing or unreadable certificate, ...).
    #[error("`{key}`: {message}")]
    Security {
        /// Setting (e.g. `zenoh.tls.cert`).
        key: String,
        /// What is wrong, naming the file when there is one.
        message: String,
    },
    /// A Zenoh operation failed.
    #[error("Zenoh {what} failed: {source}")]
    Zenoh {
        /// The operation.
        what: &'static str,
        /// Cause.
        #[source]
        source: zenoh::Error,
    },
}

impl NetError {
    /// True for settings the user can fix (exit 2); false for a Zenoh failure at run time.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, NetError::Zenoh { .. })
    }
}
