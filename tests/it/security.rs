//! Mutual TLS, the plaintext rule and access control, with real processes on loopback.
//! Certificates are made inside the tests (rcgen); nothing is checked in.

use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::Duration;

use crate::common::*;
use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose,
};
use zenoh::Wait;

const DATASET: &str = "sine_2hz_5mm.csv";

/// A CA and the certificates it signed, as PEM files in a folder.
struct Pki {
    dir: PathBuf,
}

impl Pki {
    /// A CA called `name` in `dir/name/`, signing one certificate per common name.
    fn new(dir: &Path, name: &str, common_names: &[&str]) -> Self {
        let dir = dir.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let ca_key = KeyPair::generate().unwrap();
        let mut p = CertificateParams::new(Vec::<String>::new()).unwrap();
        p.distinguished_name
            .push(DnType::CommonName, format!("{name} test CA"));
        p.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        p.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let ca = CertifiedIssuer::self_signed(p, ca_key).unwrap();
        std::fs::write(dir.join("ca.pem"), ca.pem()).unwrap();
        for cn in common_names {
            let key = KeyPair::generate().unwrap();
            let mut p =
                CertificateParams::new(vec!["localhost".to_string(), "127.0.0.1".to_string()])
                    .unwrap();
            p.distinguished_name.push(DnType::CommonName, *cn);
            p.extended_key_usages = vec![
                ExtendedKeyUsagePurpose::ServerAuth,
                ExtendedKeyUsagePurpose::ClientAuth,
            ];
            let cert = p.signed_by(&key, &ca).unwrap();
            std::fs::write(dir.join(format!("{cn}.pem")), cert.pem()).unwrap();
            std::fs::write(dir.join(format!("{cn}.key")), key.serialize_pem()).unwrap();
        }
        Self { dir }
    }
    fn ca(&self) -> String {
        self.dir.join("ca.pem").display().to_string()
    }
    fn cert(&self, cn: &str) -> String {
        self.dir.join(format!("{cn}.pem")).display().to_string()
    }
    fn key(&self, cn: &str) -> String {
        self.dir.join(format!("{cn}.key")).display().to_string()
    }
    /// `--tls-ca CA --tls-cert CN.pem --tls-key CN.key`
    fn flags(&self, cn: &str) -> Vec<String> {
        vec![
            "--tls-ca".into(),
            self.ca(),
            "--tls-cert".into(),
            self.cert(cn),
            "--tls-key".into(),
            self.key(cn),
        ]
    }
}

fn kill(mut child: Child) {
    child.kill().unwrap();
    child.wait().unwrap();
}

fn strs(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// The three-role ACL of docs/security.md for trial `field` and chairs c1, c2: each chair
/// puts only its own excitation, the recorder subscribes only to responses and alarms, the
/// solver node puts and subscribes on the trial prefix.
const ACL: &str = r#"
[zenoh.access_control]
enabled = true
default_permission = "deny"

[[zenoh.access_control.rules]]
id = "c1-excitation"
messages = ["put", "reply"]
flows = ["ingress"]
key_exprs = ["wheelvib/field/c1/excitation"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "c1-cache"
messages = ["put", "declare_queryable", "liveliness_token"]
flows = ["ingress"]
key_exprs = ["wheelvib/field/c1/excitation/@adv/pub/**"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "c1-cache-queries"
messages = ["query"]
flows = ["egress"]
key_exprs = ["wheelvib/field/c1/excitation/@adv/pub/**"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "c2-excitation"
messages = ["put", "reply"]
flows = ["ingress"]
key_exprs = ["wheelvib/field/c2/excitation"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "c2-cache"
messages = ["put", "declare_queryable", "liveliness_token"]
flows = ["ingress"]
key_exprs = ["wheelvib/field/c2/excitation/@adv/pub/**"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "c2-cache-queries"
messages = ["query"]
flows = ["egress"]
key_exprs = ["wheelvib/field/c2/excitation/@adv/pub/**"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "c1-ack"
messages = ["declare_liveliness_subscriber", "liveliness_token"]
key_exprs = ["wheelvib/field/c1/ended"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "c2-ack"
messages = ["declare_liveliness_subscriber", "liveliness_token"]
key_exprs = ["wheelvib/field/c2/ended"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "chairs-see-solvers"
messages = ["declare_subscriber"]
flows = ["egress"]
key_exprs = ["wheelvib/field/*/excitation", "wheelvib/field/*/excitation/@adv/pub/**"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "solver-trial"
messages = ["put", "declare_subscriber", "declare_liveliness_subscriber", "liveliness_token", "reply"]
key_exprs = ["wheelvib/field/**"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "solver-recovery"
messages = ["put", "declare_subscriber", "query"]
key_exprs = ["wheelvib/field/*/excitation/@adv/pub/**"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "solver-results-cache"
messages = ["put", "declare_subscriber", "declare_queryable", "liveliness_token", "query"]
key_exprs = ["wheelvib/field/*/response/@adv/pub/**", "wheelvib/field/*/alarm/@adv/pub/**"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "recorder-results"
messages = ["put", "declare_subscriber", "reply"]
key_exprs = ["wheelvib/*/*/response", "wheelvib/*/*/alarm"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "recorder-recovery"
messages = ["put", "declare_subscriber", "query"]
key_exprs = ["wheelvib/*/*/response/@adv/pub/**", "wheelvib/*/*/alarm/@adv/pub/**"]
permission = "allow"

[[zenoh.access_control.rules]]
id = "recorder-confirms"
messages = ["liveliness_token"]
key_exprs = ["wheelvib/*/*/recorded"]
permission = "allow"

[[zenoh.access_control.subjects]]
id = "chair-c1"
cert_common_names = ["chair-c1"]

[[zenoh.access_control.subjects]]
id = "chair-c2"
cert_common_names = ["chair-c2"]

[[zenoh.access_control.subjects]]
id = "solver"
cert_common_names = ["solver"]

[[zenoh.access_control.subjects]]
id = "recorder"
cert_common_names = ["recorder"]

[[zenoh.access_control.policies]]
rules = ["c1-excitation", "c1-cache", "c1-cache-queries", "c1-ack", "chairs-see-solvers"]
subjects = ["chair-c1"]

[[zenoh.access_control.policies]]
rules = ["c2-excitation", "c2-cache", "c2-cache-queries", "c2-ack", "chairs-see-solvers"]
subjects = ["chair-c2"]

[[zenoh.access_control.policies]]
rules = ["solver-trial", "solver-recovery", "solver-results-cache"]
subjects = ["solver"]

[[zenoh.access_control.policies]]
rules = ["recorder-results", "recorder-recovery", "recorder-confirms"]
subjects = ["recorder"]
"#;

fn replay_args(input: &Path, chair: &str, connect: &str, tls: Vec<String>) -> Vec<String> {
    let mut a = strs(&[
        "replay",
        input.to_str().unwrap(),
        "--trial",
        "field",
        "--chair",
        chair,
        "--connect",
        connect,
        "--speed",
        "max",
    ]);
    a.extend(tls);
    a
}

/// Router (with the ACL), solver node, recorder and replay over `tls/127.0.0.1`, each with a
/// certificate of the trial CA: the recorder's table equals `simulate`, bit for bit. Before
/// the good replay, four intruders try: plain TCP to the TLS port, TLS without a client
/// certificate, a certificate from another CA, and chair c1's certificate publishing as
/// chair c2. The router refuses and reports each; none of their data reaches the solver node
/// or a table, and the pipeline goes on to process the good stream.
#[test]
fn four_processes_over_mutual_tls_equal_simulate_and_intruders_are_refused() {
    let dir = tmp();
    let d = dir.path();
    let pki = Pki::new(d, "trial", &["router", "solver", "recorder", "chair-c1"]);
    let rogue = Pki::new(d, "rogue", &["chair-c1"]);
    let port = free_port();
    let ep = format!("tls/127.0.0.1:{port}");
    let input = dataset(DATASET);

    // The router's own file: listen endpoint, certificates relative to the file, the ACL.
    let router_file = d.join("router.toml");
    std::fs::write(
        &router_file,
        format!(
            "[zenoh]\nlisten = [\"{ep}\"]\n[zenoh.tls]\nroot_ca = \"trial/ca.pem\"\ncert = \"trial/router.pem\"\nkey = \"trial/router.key\"\n{ACL}"
        ),
    )
    .unwrap();
    let (router, router_err) = spawn(&strs(&["router", router_file.to_str().unwrap()]), d);
    wait_line(&router_err, "listening");

    let mut rec = strs(&[
        "record",
        "--connect",
        &ep,
        "--mode",
        "client",
        "--out",
        "recorded",
        "--prefix",
        "wheelvib/field/*",
        "--exit-on-eos",
    ]);
    rec.extend(pki.flags("recorder"));
    let (recorder, rec_err) = spawn(&rec, d);
    wait_line(&rec_err, "ready");

    // The solver node's pipeline file names its certificates relative to itself.
    let pipe = d.join("solver.toml");
    std::fs::write(
        &pipe,
        "exit_on_eos = true\n[source]\nkind = \"live\"\nkey_exprs = [\"wheelvib/field/*/excitation\"]\n[zenoh]\nmode = \"client\"\nlisten = []\n[zenoh.tls]\nroot_ca = \"trial/ca.pem\"\ncert = \"trial/solver.pem\"\nkey = \"trial/solver.key\"\n[sinks]\nparquet_dir = \"solved\"\nzenoh_results = true\n",
    )
    .unwrap();
    let (solver, solver_err) = spawn(&strs(&["run", pipe.to_str().unwrap(), "--connect", &ep]), d);
    wait_line(&solver_err, "ready");

    // 1. Plain TCP to the TLS port.
    let plain = spawn(
        &replay_args(&input, "c2", &format!("tcp/127.0.0.1:{port}"), vec![]),
        d,
    );
    wait_line(
        &router_err,
        "refused a TLS connection: received corrupt message",
    );
    kill(plain.0);
    // 2. TLS, trusting the right CA, but presenting no certificate.
    let anonymous = spawn(
        &replay_args(&input, "c2", &ep, strs(&["--tls-ca", &pki.ca()])),
        d,
    );
    wait_line(
        &router_err,
        "refused a TLS connection: peer sent no certificates",
    );
    kill(anonymous.0);
    // 3. A certificate from another CA (the right CA trusted, so the router judges it).
    let mut other_ca = rogue.flags("chair-c1");
    other_ca[1] = pki.ca();
    let forged = spawn(&replay_args(&input, "c2", &ep, other_ca), d);
    wait_line(
        &router_err,
        "refused a TLS connection: invalid peer certificate: UnknownIssuer",
    );
    kill(forged.0);
    // 4. Chair c1's genuine certificate, publishing under chair c2's key.
    let impostor = spawn(&replay_args(&input, "c2", &ep, pki.flags("chair-c1")), d);
    wait_line(
        &router_err,
        "access control refused Put (ingress) on wheelvib/field/c2/excitation from certificate CN=chair-c1",
    );
    kill(impostor.0);
    // 5. A chair trying to read the occupants' responses: its subscription is refused.
    let eavesdropper = tls_client(&ep, &pki, "chair-c1");
    let overheard = eavesdropper
        .declare_subscriber("wheelvib/field/*/response")
        .wait()
        .unwrap();
    wait_line(
        &router_err,
        "access control refused Declare Subscriber (ingress) on wheelvib/field/*/response from certificate CN=chair-c1",
    );

    // The pipeline is still running: the good replay goes through.
    let good = spawn(&replay_args(&input, "c1", &ep, pki.flags("chair-c1")), d);
    wait_ok(good.0, "replay of chair c1", good.1);
    let solver_log = wait_ok(solver, "solver node", solver_err);
    let _ = wait_ok(recorder, "recorder", rec_err);
    assert!(
        matches!(overheard.try_recv(), Ok(None)),
        "a refused subscriber received a response"
    );
    drop(overheard);
    eavesdropper.close().wait().unwrap();
    signal_term(&router);
    let router_log = wait_ok(router, "router", router_err);
    eprintln!("router's log:\n{router_log}");

    let sim = d.join("sim");
    simulate_stream(&input, &sim, "field", "c1", &[]);
    let expect = read_table(&sim, "response", "field", "c1", None);
    assert_bit_identical(
        &expect,
        &read_table(&d.join("recorded"), "response", "field", "c1", None),
        "recorder over mutual TLS",
    );
    assert_bit_identical(
        &expect,
        &read_table(&d.join("solved"), "response", "field", "c1", None),
        "solver node over mutual TLS",
    );
    // Nothing of the intruders' stream reached the solver node or a table.
    for out in ["solved", "recorded"] {
        for f in files_below(&d.join(out)) {
            assert!(
                !f.to_string_lossy().contains("chair=c2"),
                "an intruder's stream reached {}",
                f.display()
            );
        }
    }
    assert!(
        solver_log.contains("done: 1 stream(s)") && !solver_log.contains("field/c2"),
        "{solver_log}"
    );
    // The router reports what it refused, with counts.
    let summary = router_log
        .lines()
        .find(|l| l.starts_with("security: refused"))
        .unwrap_or_else(|| panic!("no refusal summary: {router_log}"));
    let count = |what: &str| -> u64 {
        let head = summary.split(what).next().unwrap();
        head.rsplit(' ').nth(1).unwrap().parse().unwrap()
    };
    assert!(count("TLS connection(s)") >= 3, "{summary}");
    assert!(count("put(s)") >= 1, "{summary}");
    assert!(count("subscription(s)") >= 1, "{summary}");
    assert!(
        router_log.contains("wheelvib/field/c2/excitation from certificate CN=chair-c1"),
        "{router_log}"
    );
    // The legitimate nodes' recovery on the results path (the solver node's cached
    // publishers, the recorder's heartbeat subscription) is allowed by the rules.
    let refused_legit = router_log.lines().find(|l| {
        l.contains("access control refused")
            && (l.contains("CN=solver") || l.contains("CN=recorder"))
    });
    assert!(
        refused_legit.is_none(),
        "{refused_legit:?}
{router_log}"
    );
}

/// A zenoh session of the test process with `cn`'s certificate (mutual TLS): `mode`,
/// listening on `listen` and connecting to `connect` only (no scouting).
fn tls_session(
    mode: &str,
    listen: &[&str],
    connect: &[&str],
    pki: &Pki,
    cn: &str,
) -> zenoh::Session {
    let list = |eps: &[&str]| {
        let quoted: Vec<String> = eps.iter().map(|e| format!("\"{e}\"")).collect();
        format!("[{}]", quoted.join(","))
    };
    let mut cfg = zenoh::Config::default();
    for (k, v) in [
        ("mode", format!("\"{mode}\"")),
        ("listen/endpoints", list(listen)),
        ("connect/endpoints", list(connect)),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        (
            "transport/link/tls/root_ca_certificate",
            format!("\"{}\"", pki.ca()),
        ),
        (
            "transport/link/tls/connect_certificate",
            format!("\"{}\"", pki.cert(cn)),
        ),
        (
            "transport/link/tls/connect_private_key",
            format!("\"{}\"", pki.key(cn)),
        ),
        (
            "transport/link/tls/listen_certificate",
            format!("\"{}\"", pki.cert(cn)),
        ),
        (
            "transport/link/tls/listen_private_key",
            format!("\"{}\"", pki.key(cn)),
        ),
        ("transport/link/tls/enable_mtls", "true".into()),
    ] {
        cfg.insert_json5(k, &v).unwrap();
    }
    zenoh::open(cfg).wait().expect("mutual TLS session")
}

/// A zenoh client session of the test process, with `cn`'s certificate.
fn tls_client(ep: &str, pki: &Pki, cn: &str) -> zenoh::Session {
    tls_session("client", &[], &[ep], pki, cn)
}

/// A zenoh peer session of the test process with `cn`'s certificate, connected to `ep`
/// only (no listening, no scouting).
fn tls_peer(ep: &str, pki: &Pki, cn: &str) -> zenoh::Session {
    tls_session("peer", &[], &[ep], pki, cn)
}

/// Blocks until `session` knows a subscriber for `key` (a matching listener: no sleeps).
fn wait_for_subscriber(session: &zenoh::Session, key: &str) {
    let probe = session.declare_publisher(key.to_string()).wait().unwrap();
    wait_matching(&probe, Some(Duration::from_secs(60)));
}

/// zenoh-link-tls 1.10.2 let a link's reader and writer use the one rustls connection at the
/// same time: a write could then fail with "handshake not complete", and the link was closed
/// and re-opened, losing what it carried (most often on a loaded machine; vendor/README.md).
/// Heavy traffic both ways over one mutual-TLS link: every message arrives, in order.
#[test]
fn a_tls_link_carrying_heavy_traffic_both_ways_loses_nothing() {
    const MESSAGES: u32 = 3000;
    const BYTES: usize = 16 * 1024;
    let dir = tmp();
    let pki = Pki::new(dir.path(), "trial", &["a", "b"]);
    let ep = format!("tls/127.0.0.1:{}", free_port());
    let a = tls_session("peer", &[&ep], &[], &pki, "a");
    let b = tls_session("client", &[], &[&ep], &pki, "b");
    let from_b = a.declare_subscriber("stress/b").wait().unwrap();
    let from_a = b.declare_subscriber("stress/a").wait().unwrap();
    wait_for_subscriber(&a, "stress/a");
    wait_for_subscriber(&b, "stress/b");
    let send = |session: &zenoh::Session, key: &'static str| {
        let publisher = session
            .declare_publisher(key)
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .unwrap();
        for i in 0..MESSAGES {
            let mut payload = vec![(i % 251) as u8; BYTES];
            payload[..4].copy_from_slice(&i.to_le_bytes());
            publisher.put(payload).wait().unwrap();
        }
    };
    let receive = |sub: &zenoh::pubsub::Subscriber<
        zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>,
    >,
                   what: &str| {
        for i in 0..MESSAGES {
            let sample = sub
                .recv_timeout(Duration::from_secs(60))
                .unwrap()
                .unwrap_or_else(|| panic!("{what}: message {i} of {MESSAGES} did not arrive"));
            let bytes = sample.payload().to_bytes();
            let got = u32::from_le_bytes(bytes[..4].try_into().unwrap());
            assert_eq!(
                (got, bytes.len()),
                (i, BYTES),
                "{what}: messages lost or cut"
            );
        }
    };
    std::thread::scope(|s| {
        s.spawn(|| send(&a, "stress/a"));
        s.spawn(|| send(&b, "stress/b"));
        s.spawn(|| receive(&from_a, "a to b"));
        receive(&from_b, "b to a");
    });
    b.close().wait().unwrap();
    a.close().wait().unwrap();
}

fn signal_term(child: &Child) {
    let st = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

/// The ACL in a pipeline file: `wheelvib run` listens on TLS itself, refuses a chair
/// publishing under another chair's key, keeps solving the allowed stream and reports what it
/// refused at the end.
#[test]
fn a_pipeline_with_access_control_refuses_and_reports() {
    let dir = tmp();
    let d = dir.path();
    let pki = Pki::new(d, "trial", &["solver", "chair-c1"]);
    let port = free_port();
    let ep = format!("tls/127.0.0.1:{port}");
    let input = dataset(DATASET);
    let pipe = d.join("live.toml");
    // The solver node itself holds the ACL; the chairs talk to it directly.
    let acl = ACL;
    std::fs::write(
        &pipe,
        format!(
            "expect_streams = 1\n[source]\nkind = \"live\"\nkey_exprs = [\"wheelvib/field/*/excitation\"]\n[zenoh]\nlisten = [\"{ep}\"]\n[zenoh.tls]\nroot_ca = \"trial/ca.pem\"\ncert = \"trial/solver.pem\"\nkey = \"trial/solver.key\"\n[sinks]\nparquet_dir = \"live\"\n{acl}"
        ),
    )
    .unwrap();
    let (solver, solver_err) = spawn(&strs(&["run", pipe.to_str().unwrap()]), d);
    wait_line(&solver_err, "ready");
    let impostor = spawn(&replay_args(&input, "c2", &ep, pki.flags("chair-c1")), d);
    wait_line(
        &solver_err,
        "access control refused Put (ingress) on wheelvib/field/c2/excitation",
    );
    kill(impostor.0);
    let good = spawn(&replay_args(&input, "c1", &ep, pki.flags("chair-c1")), d);
    wait_ok(good.0, "replay of chair c1", good.1);
    let log = wait_ok(solver, "solver node", solver_err);
    assert!(log.contains("done: 1 stream(s)"), "{log}");
    assert!(log.contains("security: refused"), "{log}");
    let sim = d.join("sim");
    simulate_stream(&input, &sim, "field", "c1", &[]);
    assert_bit_identical(
        &read_table(&sim, "response", "field", "c1", None),
        &read_table(&d.join("live"), "response", "field", "c1", None),
        "pipeline with access control",
    );
    assert!(
        !files_below(&d.join("live"))
            .iter()
            .any(|f| f.to_string_lossy().contains("chair=c2"))
    );
}

/// `run --listen tcp/0.0.0.0:PORT` without `--allow-plaintext` exits 2 before binding or
/// writing anything; so do the other commands with a plaintext endpoint beyond loopback.
#[test]
fn plaintext_beyond_loopback_exits_2_before_binding() {
    let dir = tmp();
    let d = dir.path();
    let port = free_port();
    let ep = format!("tcp/0.0.0.0:{port}");
    let o = run(&["run", "--listen", &ep], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains(&ep) && e.contains("--tls-ca") && e.contains("--allow-plaintext"),
        "{e}"
    );
    assert!(!e.contains("ready"), "{e}");
    assert!(
        files_below(d).is_empty(),
        "nothing is written: {:?}",
        files_below(d)
    );
    // The port was never bound: it is still free for us.
    std::net::TcpListener::bind(("127.0.0.1", port)).expect("port untouched");

    let input = dataset(DATASET);
    for args in [
        strs(&[
            "replay",
            input.to_str().unwrap(),
            "--trial",
            "t",
            "--chair",
            "c",
            "--connect",
            "tcp/192.0.2.1:7447",
        ]),
        strs(&["record", "--out", "rec", "--connect", "tcp/192.0.2.1:7447"]),
        strs(&["router", "--listen", &ep]),
    ] {
        let o = run(&args.iter().map(String::as_str).collect::<Vec<_>>(), d);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("--allow-plaintext"), "{}", stderr(&o));
    }
    assert!(files_below(d).is_empty());
}

/// TLS settings that cannot work exit 2 naming the flag or file, before connecting.
#[test]
fn tls_endpoints_need_their_certificates() {
    let dir = tmp();
    let d = dir.path();
    let o = run(&["router", "--listen", "tls/127.0.0.1:0"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--tls-ca"), "{}", stderr(&o));
    let pki = Pki::new(d, "trial", &["router"]);
    let o = run(
        &[
            "router",
            "--listen",
            "tls/127.0.0.1:0",
            "--tls-ca",
            &pki.ca(),
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--tls-cert"), "{}", stderr(&o));
    let o = run(
        &[
            "router",
            "--listen",
            "tls/127.0.0.1:0",
            "--tls-ca",
            &pki.ca(),
            "--tls-cert",
            &pki.key("router"),
            "--tls-key",
            &pki.key("router"),
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("router.key") && stderr(&o).contains("CERTIFICATE"),
        "{}",
        stderr(&o)
    );
}

/// The `just certs` recipe (scripts/trial-certs.sh, openssl) makes certificates that zenoh's
/// TLS accepts: a router with the router certificate, a chair connecting with its own.
#[test]
fn trial_certificates_from_the_recipe_work() {
    if std::process::Command::new("openssl")
        .arg("version")
        .output()
        .is_err()
    {
        eprintln!("note: openssl not found; the recipe's certificates are not checked");
        return;
    }
    let dir = tmp();
    let d = dir.path();
    let st = std::process::Command::new(repo().join("scripts/trial-certs.sh"))
        .arg(d.join("certs"))
        .status()
        .unwrap();
    assert!(st.success());
    let c = |f: &str| d.join("certs").join(f).display().to_string();
    let port = free_port();
    let ep = format!("tls/127.0.0.1:{port}");
    let (router, router_err) = spawn(
        &strs(&[
            "router",
            "--listen",
            &ep,
            "--tls-ca",
            &c("ca.pem"),
            "--tls-cert",
            &c("router.pem"),
            "--tls-key",
            &c("router.key"),
        ]),
        d,
    );
    wait_line(&router_err, "listening");
    // A client session fails to open unless the handshake succeeds both ways.
    let mut cfg = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"client\"".to_string()),
        ("connect/endpoints", format!("[\"{ep}\"]")),
        ("scouting/multicast/enabled", "false".into()),
        (
            "transport/link/tls/root_ca_certificate",
            format!("\"{}\"", c("ca.pem")),
        ),
        (
            "transport/link/tls/connect_certificate",
            format!("\"{}\"", c("chair-c1.pem")),
        ),
        (
            "transport/link/tls/connect_private_key",
            format!("\"{}\"", c("chair-c1.key")),
        ),
        ("transport/link/tls/enable_mtls", "true".into()),
    ] {
        cfg.insert_json5(k, &v).unwrap();
    }
    let session = zenoh::open(cfg)
        .wait()
        .expect("mutual TLS with the recipe's certificates");
    session.close().wait().unwrap();
    signal_term(&router);
    let log = wait_ok(router, "router", router_err);
    assert!(!log.contains("refused"), "{log}");
}

/// The access-control section of the router example in docs/security.md (from
/// `[zenoh.access_control]` to the end of that TOML block).
fn documented_acl() -> String {
    let doc = std::fs::read_to_string(repo().join("docs/security.md")).unwrap();
    let block = doc
        .split("```toml\n")
        .find(|b| b.starts_with("# router.toml (example)"))
        .expect("docs/security.md has the router example");
    let block = &block[..block.find("```").expect("the block ends")];
    let acl = &block[block
        .find("[zenoh.access_control]")
        .expect("the example has an ACL")..];
    acl.to_string()
}

/// Alarm kinds of a stream's alarms table (none if it has no alarms).
fn alarm_kinds(out: &Path, trial: &str, chair: &str) -> Vec<String> {
    let dir = out
        .join("alarms")
        .join(format!("trial={trial}"))
        .join(format!("chair={chair}"));
    if !dir.exists() {
        return Vec::new();
    }
    let a = read_table(out, "alarms", trial, chair, None);
    let kinds = a.column("kind").unwrap().str().unwrap().clone();
    (0..a.height())
        .map(|i| kinds.get(i).unwrap_or_default().to_string())
        .collect()
}

/// Recovery under default-deny: a router with the documented three-role ACL (mutual TLS)
/// is killed while chair c1 replays in real time and restarted 3 s later. The chair's
/// cache, heartbeats and the solver node's recovery queries are allowed by the documented
/// rules, so every missed chunk is recovered: the solver node's table equals `simulate` bit
/// for bit, with an `input_recovered` notice and no `input_gap`, and the router refuses
/// nothing of the legitimate nodes. The router's restart is timed by the chair's heartbeats,
/// heard on a direct TLS link to the chair.
#[test]
fn a_router_with_the_documented_acl_still_recovers_a_stream_across_a_restart() {
    let dir = tmp();
    let d = dir.path();
    let pki = Pki::new(d, "trial", &["router", "solver", "chair-c1", "watcher"]);
    let ep = format!("tls/127.0.0.1:{}", free_port());
    let chair_ep = format!("tls/127.0.0.1:{}", free_port());
    let input = dataset(DATASET);
    let router_file = d.join("router.toml");
    std::fs::write(
        &router_file,
        format!(
            "[zenoh]\nlisten = [\"{ep}\"]\n[zenoh.tls]\nroot_ca = \"trial/ca.pem\"\ncert = \"trial/router.pem\"\nkey = \"trial/router.key\"\n{}",
            documented_acl()
        ),
    )
    .unwrap();
    let start_router = || {
        let (router, err) = spawn(&strs(&["router", router_file.to_str().unwrap()]), d);
        wait_line(&err, "listening");
        (router, err)
    };
    let (router, router_err) = start_router();
    let pipe = d.join("solver.toml");
    std::fs::write(
        &pipe,
        "exit_on_eos = true\n[source]\nkind = \"live\"\nkey_exprs = [\"wheelvib/field/*/excitation\"]\n[zenoh]\nmode = \"client\"\nlisten = []\n[zenoh.tls]\nroot_ca = \"trial/ca.pem\"\ncert = \"trial/solver.pem\"\nkey = \"trial/solver.key\"\n[sinks]\nparquet_dir = \"solved\"\n",
    )
    .unwrap();
    let (solver, solver_err) = spawn(&strs(&["run", pipe.to_str().unwrap(), "--connect", &ep]), d);
    wait_line(&solver_err, "ready");
    let mut args = replay_args(&input, "c1", &ep, pki.flags("chair-c1"));
    let speed = args.iter().position(|a| a == "max").unwrap();
    args[speed] = "1".into();
    args.extend(strs(&["--listen", &chair_ep]));
    let (replay, replay_err) = spawn(&args, d);
    // The chair's heartbeats (the number of its last chunk), straight from the chair: a
    // peer, which keeps trying to connect until the chair listens (a client would give up).
    let watcher = tls_peer(&chair_ep, &pki, "watcher");
    let beats = watcher
        .declare_subscriber("wheelvib/field/c1/excitation/@adv/pub/**")
        .wait()
        .unwrap();
    let wait_for = |sn: u32| loop {
        let s = beats
            .recv_timeout(Duration::from_secs(300))
            .unwrap()
            .expect("a heartbeat within 300 s");
        if wheelvib_net::recovery::decode_heartbeat(s.payload()).is_some_and(|n| n >= sn) {
            return;
        }
    };
    // Killed 2 s into the stream (0.1 s chunks), restarted 3 s later.
    wait_for(20);
    kill(router);
    drop(router_err);
    wait_for(50);
    let (router, router_err) = start_router();
    wait_ok(replay, "replay of chair c1", replay_err);
    let solver_log = wait_ok(solver, "solver node", solver_err);
    drop(beats);
    watcher.close().wait().unwrap();
    signal_term(&router);
    let router_log = wait_ok(router, "restarted router", router_err);

    let sim = d.join("sim");
    simulate_stream(&input, &sim, "field", "c1", &[]);
    assert_bit_identical(
        &read_table(&sim, "response", "field", "c1", None),
        &read_table(&d.join("solved"), "response", "field", "c1", None),
        "solver node behind a restarted router with the documented ACL",
    );
    let kinds = alarm_kinds(&d.join("solved"), "field", "c1");
    assert!(
        kinds.iter().any(|k| k == "input_recovered"),
        "{kinds:?}\n{solver_log}"
    );
    assert!(
        !kinds
            .iter()
            .any(|k| k == "input_gap" || k == "stream_incomplete"),
        "{kinds:?}\n{solver_log}"
    );
    let line = solver_log
        .lines()
        .find(|l| l.contains("recovered from the publisher's cache"))
        .unwrap_or_else(|| panic!("{solver_log}"));
    assert!(line.contains(" 0 chunk(s) lost"), "{line}");
    assert!(!line.contains(": 0 chunk(s) recovered"), "{line}");
    assert!(
        !router_log.contains("access control refused"),
        "the documented ACL refused a legitimate node:\n{router_log}"
    );
}
