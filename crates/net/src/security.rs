//! Security of the Zenoh links: TLS certificates, the plaintext rule, access control, and
//! the log of what was refused.
//!
//! - [`TlsSettings`] (`[zenoh.tls]`): zenoh's own TLS transport (rustls), mutual by default:
//!   a listener refuses any peer without a certificate signed by `root_ca`.
//! - [`check`]: a `tcp/` endpoint that is not a loopback address is refused unless
//!   `allow_plaintext` is set; a `tls/` endpoint needs the certificates. It runs before any
//!   session is opened (so before anything is bound).
//! - [`AccessControl`] (`[zenoh.access_control]`): zenoh's own ACL, with the same keys as
//!   zenoh's configuration (rules, subjects by certificate common name, policies).
//! - [`refusal_layer`]: zenoh refuses TLS handshakes and ACL-denied messages inside its
//!   own threads and only says so through `tracing`; this layer listens to exactly those
//!   events, reports one line per new kind of refusal and counts them all ([`refusals`]).
//!   The program composes it into its tracing subscriber.

use std::net::IpAddr;
use std::path::Path;

use crate::NetError;
use crate::settings::{ZenohSettings, bad};

pub use crate::settings::{
    AccessControl, AclFlow, AclMessage, AclPermission, AclPolicy, AclRule, AclSubject, TlsSettings,
};

mod refusals;

pub use refusals::{RefusalCounts, refusal_layer, refusals};

/// An endpoint split into protocol and address (`tcp/127.0.0.1:7447#iface=lo` ->
/// `("tcp", "127.0.0.1:7447")`).
fn split_endpoint(endpoint: &str) -> Option<(&str, &str)> {
    let (proto, rest) = endpoint.split_once('/')?;
    let end = rest.find(['?', '#']).unwrap_or(rest.len());
    Some((proto, &rest[..end]))
}

/// True when the address (`host:port`, `[v6]:port`) is on this machine only: `localhost`,
/// 127.0.0.0/8 or `::1`. Any other name or address (including `0.0.0.0`) is not.
pub fn is_loopback_address(address: &str) -> bool {
    let host = if let Some(rest) = address.strip_prefix('[') {
        match rest.split_once(']') {
            Some((h, _)) => h,
            None => return false,
        }
    } else {
        match address.rsplit_once(':') {
            Some((h, _)) => h,
            None => address,
        }
    };
    host.eq_ignore_ascii_case("localhost")
        || host.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// How to enable TLS, for error messages.
const HOW_TO_TLS: &str = "use a tls/ endpoint with --tls-ca FILE --tls-cert FILE --tls-key FILE \
(or [zenoh.tls] root_ca, cert, key in the pipeline file; `just certs DIR` makes trial \
certificates, see docs/security.md)";

/// Checks the settings before a session is opened: the plaintext rule, certificates for
/// `tls/` endpoints (files present and PEM), and the access-control section.
pub fn check(settings: &ZenohSettings) -> Result<(), NetError> {
    let lists = [("listen", &settings.listen), ("connect", &settings.connect)];
    let mut uses_tls = false;
    for (list, endpoints) in lists {
        for ep in endpoints.iter() {
            let Some((proto, address)) = split_endpoint(ep) else {
                continue; // zenoh names the malformed endpoint
            };
            match proto {
                "tcp" if !settings.allow_plaintext && !is_loopback_address(address) => {
                    return Err(NetError::Plaintext {
                        endpoint: ep.clone(),
                        list,
                        how: HOW_TO_TLS,
                    });
                }
                "tls" => {
                    uses_tls = true;
                    let tls = settings.tls.as_ref();
                    if tls.and_then(|t| t.root_ca.as_ref()).is_none() {
                        return Err(bad(
                            "zenoh.tls.root_ca",
                            format!(
                                "{list} endpoint {ep} needs the CA certificate: give --tls-ca FILE (or [zenoh.tls] root_ca)"
                            ),
                        ));
                    }
                    if list == "listen" && tls.and_then(|t| t.cert.as_ref()).is_none() {
                        return Err(bad(
                            "zenoh.tls.cert",
                            format!(
                                "listen endpoint {ep} needs this node's certificate: give --tls-cert FILE --tls-key FILE (or [zenoh.tls] cert, key)"
                            ),
                        ));
                    }
                }
                _ => {}
            }
        }
    }
    if let Some(tls) = &settings.tls {
        match (&tls.cert, &tls.key) {
            (Some(_), None) => {
                return Err(bad(
                    "zenoh.tls.key",
                    "a certificate without its private key: give --tls-key FILE (or [zenoh.tls] key)",
                ));
            }
            (None, Some(_)) => {
                return Err(bad(
                    "zenoh.tls.cert",
                    "a private key without its certificate: give --tls-cert FILE (or [zenoh.tls] cert)",
                ));
            }
            _ => {}
        }
        if uses_tls {
            if let Some(p) = &tls.root_ca {
                check_pem(p, "zenoh.tls.root_ca", "CERTIFICATE")?;
            }
            if let Some(p) = &tls.cert {
                check_pem(p, "zenoh.tls.cert", "CERTIFICATE")?;
            }
            if let Some(p) = &tls.key {
                check_pem(p, "zenoh.tls.key", "PRIVATE KEY")?;
            }
        }
    }
    if let Some(acl) = &settings.access_control {
        acl.validate()?;
    }
    Ok(())
}

/// The file exists, is readable and holds a PEM block whose label ends with `label`.
fn check_pem(path: &Path, key: &str, label: &str) -> Result<(), NetError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad(key, format!("cannot read {}: {e}", path.display())))?;
    let found = text.lines().any(|l| {
        l.strip_prefix("-----BEGIN ")
            .and_then(|l| l.strip_suffix("-----"))
            .is_some_and(|l| l.ends_with(label))
    });
    if found {
        Ok(())
    } else {
        Err(bad(
            key,
            format!("{}: no PEM `{label}` block found", path.display()),
        ))
    }
}

/// Writes the TLS and access-control settings into a zenoh configuration.
pub(crate) fn apply(settings: &ZenohSettings, config: &mut zenoh::Config) -> Result<(), NetError> {
    let mut set = |key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|source| NetError::Config {
                key: key.into(),
                source,
            })
    };
    let json = |p: &Path| serde_json::to_string(&p.to_string_lossy()).unwrap_or_default();
    if let Some(tls) = &settings.tls {
        let base = "transport/link/tls";
        if let Some(ca) = &tls.root_ca {
            set(&format!("{base}/root_ca_certificate"), json(ca))?;
        }
        if let (Some(cert), Some(key)) = (&tls.cert, &tls.key) {
            set(&format!("{base}/listen_certificate"), json(cert))?;
            set(&format!("{base}/listen_private_key"), json(key))?;
            set(&format!("{base}/connect_certificate"), json(cert))?;
            set(&format!("{base}/connect_private_key"), json(key))?;
        }
        // Without a certificate this node can only connect, presenting none (a mutual-TLS
        // listener then refuses it); zenoh needs mTLS off on its side to build that client.
        let mtls = tls.mtls && tls.cert.is_some();
        set(&format!("{base}/enable_mtls"), mtls.to_string())?;
        set(
            &format!("{base}/verify_name_on_connect"),
            tls.verify_name.to_string(),
        )?;
    }
    if let Some(acl) = &settings.access_control {
        let value =
            serde_json::to_string(acl).map_err(|e| bad("zenoh.access_control", e.to_string()))?;
        set("access_control", value)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
