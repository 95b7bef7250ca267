use super::refusals::{parse_decision, subject_name};
use super::*;

#[test]
fn loopback_addresses() {
    for a in [
        "127.0.0.1:7447",
        "127.1.2.3:0",
        "localhost:7447",
        "[::1]:7447",
        "LOCALHOST:1",
    ] {
        assert!(is_loopback_address(a), "{a}");
    }
    for a in [
        "0.0.0.0:7447",
        "192.168.1.10:7447",
        "[::]:7447",
        "router.example:7447",
        "[fe80::1]:7447",
    ] {
        assert!(!is_loopback_address(a), "{a}");
    }
}

fn settings(listen: &[&str], connect: &[&str]) -> ZenohSettings {
    ZenohSettings {
        listen: listen.iter().map(|s| s.to_string()).collect(),
        connect: connect.iter().map(|s| s.to_string()).collect(),
        ..ZenohSettings::default()
    }
}

#[test]
fn plaintext_beyond_loopback_is_refused_unless_allowed() {
    assert!(
        check(&ZenohSettings::default()).is_ok(),
        "the default stays on loopback"
    );
    for s in [
        settings(&["tcp/0.0.0.0:7447"], &[]),
        settings(&[], &["tcp/10.0.0.2:7447"]),
        settings(
            &["tcp/127.0.0.1:7447"],
            &["tcp/router.example:7447#iface=eth0"],
        ),
    ] {
        let e = check(&s).unwrap_err();
        assert!(matches!(e, NetError::Plaintext { .. }), "{e}");
        assert!(e.is_bad_input());
        let m = e.to_string();
        assert!(
            m.contains("tcp/") && m.contains("--tls-ca") && m.contains("--allow-plaintext"),
            "{m}"
        );
        let allowed = ZenohSettings {
            allow_plaintext: true,
            ..s
        };
        assert!(check(&allowed).is_ok());
    }
}

#[test]
fn tls_endpoints_need_certificates() {
    let s = settings(&["tls/127.0.0.1:7447"], &[]);
    let e = check(&s).unwrap_err().to_string();
    assert!(e.contains("--tls-ca"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let pem = |name: &str, label: &str| {
        let p = dir.path().join(name);
        std::fs::write(
            &p,
            format!("-----BEGIN {label}-----\nAAAA\n-----END {label}-----\n"),
        )
        .unwrap();
        p
    };
    let ca = pem("ca.pem", "CERTIFICATE");
    let cert = pem("n.pem", "CERTIFICATE");
    let key = pem("n.key", "PRIVATE KEY");
    let with = |tls: TlsSettings| ZenohSettings {
        tls: Some(tls),
        ..s.clone()
    };
    let only_ca = with(TlsSettings {
        root_ca: Some(ca.clone()),
        ..TlsSettings::default()
    });
    assert!(
        check(&only_ca)
            .unwrap_err()
            .to_string()
            .contains("--tls-cert")
    );
    let no_key = with(TlsSettings {
        root_ca: Some(ca.clone()),
        cert: Some(cert.clone()),
        ..TlsSettings::default()
    });
    assert!(
        check(&no_key)
            .unwrap_err()
            .to_string()
            .contains("--tls-key")
    );
    let swapped = with(TlsSettings {
        root_ca: Some(ca.clone()),
        cert: Some(key.clone()),
        key: Some(key.clone()),
        ..TlsSettings::default()
    });
    let e = check(&swapped).unwrap_err().to_string();
    assert!(e.contains("n.key") && e.contains("CERTIFICATE"), "{e}");
    let missing = with(TlsSettings {
        root_ca: Some(dir.path().join("nope.pem")),
        cert: Some(cert.clone()),
        key: Some(key.clone()),
        ..TlsSettings::default()
    });
    assert!(
        check(&missing)
            .unwrap_err()
            .to_string()
            .contains("nope.pem")
    );
    let good = with(TlsSettings {
        root_ca: Some(ca.clone()),
        cert: Some(cert),
        key: Some(key),
        ..TlsSettings::default()
    });
    check(&good).unwrap();
    // A node without a certificate may still connect (it presents none).
    let client = ZenohSettings {
        tls: Some(TlsSettings {
            root_ca: Some(ca),
            ..TlsSettings::default()
        }),
        ..settings(&[], &["tls/127.0.0.1:7447"])
    };
    check(&client).unwrap();
    let c = crate::zenoh_config(&client).unwrap();
    assert_eq!(
        c.get_json("transport/link/tls/enable_mtls").unwrap(),
        "false"
    );
    let c = crate::zenoh_config(&good).unwrap();
    assert_eq!(
        c.get_json("transport/link/tls/enable_mtls").unwrap(),
        "true"
    );
}

#[test]
fn access_control_is_checked_and_reaches_zenoh() {
    let toml_like = serde_json::json!({
        "default_permission": "deny",
        "rules": [{"id": "chair", "messages": ["put"], "flows": ["ingress"],
                   "key_exprs": ["wheelvib/t/c1/excitation"], "permission": "allow"}],
        "subjects": [{"id": "c1", "cert_common_names": ["chair-c1"]}],
        "policies": [{"rules": ["chair"], "subjects": ["c1"]}]
    });
    let acl: AccessControl = serde_json::from_value(toml_like).unwrap();
    assert!(acl.enabled);
    let s = ZenohSettings {
        access_control: Some(acl.clone()),
        ..ZenohSettings::default()
    };
    let c = crate::zenoh_config(&s).unwrap();
    let got = c.get_json("access_control/enabled").unwrap();
    assert_eq!(got, "true");
    let mut broken = acl.clone();
    broken.policies[0].rules.push("nope".into());
    let e = check(&ZenohSettings {
        access_control: Some(broken),
        ..ZenohSettings::default()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("nope"), "{e}");
    let mut bad_key = acl;
    bad_key.rules[0].key_exprs = vec!["wheelvib//x".into()];
    assert!(
        check(&ZenohSettings {
            access_control: Some(bad_key),
            ..ZenohSettings::default()
        })
        .is_err()
    );
    let typo = serde_json::from_str::<AccessControl>(r#"{"rulez": []}"#);
    assert!(typo.is_err());
}

#[test]
fn zenoh_acl_lines_are_read() {
    let (denied, d) = parse_decision(
        "Using cached result: 1a2b is unauthorized to Put (ingress) on wheelvib/t/c2/excitation",
    )
    .unwrap();
    assert!(denied);
    assert_eq!(
        (d.zid.as_str(), d.action.as_str()),
        ("1a2b", "Put (ingress)")
    );
    assert_eq!(d.key, "wheelvib/t/c2/excitation");
    let (denied, d) = parse_decision(
        "1a2b on CertCommonName(chair-c1)+Transport(Tls)+1a2b is authorized to Declare Subscriber (ingress) on wheelvib/t/*/x",
    )
    .unwrap();
    assert!(!denied);
    assert_eq!(
        subject_name(d.subject.as_deref().unwrap()),
        "certificate CN=chair-c1"
    );
    assert!(parse_decision("ACL (ingress): caching permissions for `a` ...").is_none());
}
