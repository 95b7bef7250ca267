//! The `[zenoh]` settings as data: the session's mode and endpoints ([`ZenohSettings`]),
//! its certificates ([`TlsSettings`], `[zenoh.tls]`) and access control
//! ([`AccessControl`], `[zenoh.access_control]`) with the checks of their own values.
//! What they mean for a link is `crate::security`'s; opening a session, `crate::session`'s.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::NetError;

/// Zenoh session settings (the `[zenoh]` table of a pipeline file).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZenohSettings {
    /// `peer`, `client` or `router`.
    pub mode: ZenohMode,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Multicast scouting (off by default; explicit endpoints are used instead).
    pub multicast_scouting: bool,
    /// Certificates for `tls/` endpoints (`[zenoh.tls]`, see [`crate::security`]).
    pub tls: Option<TlsSettings>,
    /// Allow plaintext `tcp/` endpoints on addresses other than loopback (default false:
    /// such an endpoint is refused).
    pub allow_plaintext: bool,
    /// Zenoh access control (`[zenoh.access_control]`, see [`crate::security`]).
    pub access_control: Option<AccessControl>,
}

/// A Zenoh session's role: `mode = "peer"`, `"client"` or `"router"` (anything else is
/// refused when the settings are read).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum ZenohMode {
    /// A peer: talks to the peers and routers it is given or finds (the default).
    #[default]
    Peer,
    /// A client: talks through one router.
    Client,
    /// A router: joins peers and clients on several hosts.
    Router,
}

impl std::str::FromStr for ZenohMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "peer" => Ok(ZenohMode::Peer),
            "client" => Ok(ZenohMode::Client),
            "router" => Ok(ZenohMode::Router),
            other => Err(format!("{other:?} is not one of peer, client, router")),
        }
    }
}

impl TryFrom<String> for ZenohMode {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse().map_err(|e| format!("zenoh.mode: {e}"))
    }
}

impl From<ZenohMode> for String {
    fn from(m: ZenohMode) -> String {
        m.as_str().to_string()
    }
}

impl ZenohMode {
    /// The mode as Zenoh's configuration names it.
    pub fn as_str(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
        }
    }
}

/// The default listen endpoint.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

impl Default for ZenohSettings {
    fn default() -> Self {
        Self {
            mode: ZenohMode::Peer,
            listen: vec![DEFAULT_LISTEN.into()],
            connect: Vec::new(),
            multicast_scouting: false,
            tls: None,
            allow_plaintext: false,
            access_control: None,
        }
    }
}

/// `[zenoh.tls]`: certificates for `tls/` endpoints (PEM files).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsSettings {
    /// The CA certificate that signs every node's certificate; peers are verified against it.
    #[serde(default)]
    pub root_ca: Option<PathBuf>,
    /// This node's certificate, signed by `root_ca`. Its common name is the node's identity
    /// for access control. Needed to listen on `tls/`, and to be accepted by a mutual-TLS
    /// listener.
    #[serde(default)]
    pub cert: Option<PathBuf>,
    /// The private key of `cert`.
    #[serde(default)]
    pub key: Option<PathBuf>,
    /// Mutual TLS: a listener refuses peers without a certificate signed by `root_ca`
    /// (default true).
    #[serde(default = "yes")]
    pub mtls: bool,
    /// Check, when connecting, that the listener's certificate names the host of the
    /// endpoint (default true; the trial certificates name `localhost`, `127.0.0.1` and the
    /// host given to `just certs`).
    #[serde(default = "yes")]
    pub verify_name: bool,
}

fn yes() -> bool {
    true
}

impl Default for TlsSettings {
    fn default() -> Self {
        Self {
            root_ca: None,
            cert: None,
            key: None,
            mtls: true,
            verify_name: true,
        }
    }
}

impl TlsSettings {
    /// Makes relative paths relative to `base` (the folder of the file they were read from).
    pub fn resolve(&mut self, base: &Path) {
        for p in [&mut self.root_ca, &mut self.cert, &mut self.key]
            .into_iter()
            .flatten()
        {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        }
    }
}

/// Allow or deny.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AclPermission {
    /// Let the message through.
    Allow,
    /// Drop it.
    #[default]
    Deny,
}

/// A kind of message an ACL rule applies to (zenoh's names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AclMessage {
    /// Publication of a sample.
    Put,
    /// Deletion of a key.
    Delete,
    /// Subscriber declaration.
    DeclareSubscriber,
    /// Query.
    Query,
    /// Queryable declaration.
    DeclareQueryable,
    /// Reply to a query.
    Reply,
    /// Liveliness token declaration (e.g. `wheelvib/<trial>/<chair>/ended`).
    LivelinessToken,
    /// Liveliness subscriber declaration.
    DeclareLivelinessSubscriber,
    /// Liveliness query.
    LivelinessQuery,
}

/// Direction, seen from the process that holds the ACL.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AclFlow {
    /// Messages from the subject into this process.
    Ingress,
    /// Messages from this process to the subject.
    Egress,
}

/// `[[zenoh.access_control.rules]]`
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AclRule {
    /// Name used by policies.
    pub id: String,
    /// Key expressions the rule covers (a message's key must be included in one).
    pub key_exprs: Vec<String>,
    /// Message kinds.
    pub messages: Vec<AclMessage>,
    /// Directions (default both).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flows: Option<Vec<AclFlow>>,
    /// Allow or deny.
    pub permission: AclPermission,
}

/// `[[zenoh.access_control.subjects]]`: who a policy applies to.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AclSubject {
    /// Name used by policies.
    pub id: String,
    /// TLS certificate common names (the `CN` of `--tls-cert`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cert_common_names: Vec<String>,
    /// Zenoh ids.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub zids: Vec<String>,
    /// Network interfaces.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub interfaces: Vec<String>,
    /// Link protocols (`tcp`, `tls`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub link_protocols: Vec<String>,
}

/// `[[zenoh.access_control.policies]]`: which rules apply to which subjects.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AclPolicy {
    /// Optional name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
    /// Rule ids.
    pub rules: Vec<String>,
    /// Subject ids.
    pub subjects: Vec<String>,
}

/// `[zenoh.access_control]`: zenoh's access control, same keys as zenoh's own
/// configuration. Applies to the links of this process (a router's ACL covers every node
/// connected to it).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccessControl {
    /// On (default true when the table is present).
    #[serde(default = "yes")]
    pub enabled: bool,
    /// What happens to a message no rule allows (default `deny`).
    #[serde(default)]
    pub default_permission: AclPermission,
    /// Rules.
    #[serde(default)]
    pub rules: Vec<AclRule>,
    /// Subjects.
    #[serde(default)]
    pub subjects: Vec<AclSubject>,
    /// Policies.
    #[serde(default)]
    pub policies: Vec<AclPolicy>,
}

pub(crate) fn bad(key: &str, why: impl Into<String>) -> NetError {
    NetError::Security {
        key: key.into(),
        message: why.into(),
    }
}

impl AccessControl {
    /// Checks ids, references and key expressions (zenoh's own check runs at session open,
    /// with less precise messages).
    pub fn validate(&self) -> Result<(), NetError> {
        let key = "zenoh.access_control";
        for r in &self.rules {
            if r.key_exprs.is_empty() || r.messages.is_empty() {
                return Err(bad(
                    &format!("{key}.rules"),
                    format!(
                        "rule {:?} needs at least one key_exprs and one messages entry",
                        r.id
                    ),
                ));
            }
            if r.flows.as_ref().is_some_and(Vec::is_empty) {
                return Err(bad(
                    &format!("{key}.rules"),
                    format!(
                        "rule {:?}: flows must not be empty (omit it for both)",
                        r.id
                    ),
                ));
            }
            for k in &r.key_exprs {
                zenoh::key_expr::OwnedKeyExpr::autocanonize(k.clone()).map_err(|e| {
                    bad(
                        &format!("{key}.rules"),
                        format!("rule {:?}: invalid key expression {k:?}: {e}", r.id),
                    )
                })?;
            }
        }
        for s in &self.subjects {
            if s.cert_common_names.is_empty()
                && s.zids.is_empty()
                && s.interfaces.is_empty()
                && s.link_protocols.is_empty()
            {
                return Err(bad(
                    &format!("{key}.subjects"),
                    format!(
                        "subject {:?} names nobody: give cert_common_names (or zids, interfaces, link_protocols)",
                        s.id
                    ),
                ));
            }
        }
        for p in &self.policies {
            for r in &p.rules {
                if !self.rules.iter().any(|x| &x.id == r) {
                    return Err(bad(
                        &format!("{key}.policies"),
                        format!("policy refers to rule {r:?}, which is not defined"),
                    ));
                }
            }
            for s in &p.subjects {
                if !self.subjects.iter().any(|x| &x.id == s) {
                    return Err(bad(
                        &format!("{key}.policies"),
                        format!("policy refers to subject {s:?}, which is not defined"),
                    ));
                }
            }
        }
        Ok(())
    }
}
