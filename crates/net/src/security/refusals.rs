//! The log of what zenoh refused ([`refusal_layer`], [`refusals`]): zenoh refuses TLS
//! handshakes and ACL-denied messages inside its own threads and only says so through
//! `tracing`; this layer listens to exactly those events, hands one line per new kind of
//! refusal to the program's reporter and counts them all. The program composes the layer
//! into its tracing subscriber once (the library never installs one).

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::{Mutex, OnceLock, PoisonError};

/// Counts of what zenoh refused in this process (see [`refusals`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RefusalCounts {
    /// TLS connections refused during the handshake (no certificate, a certificate from
    /// another CA, plaintext on a TLS port, ...).
    pub tls_connections: u64,
    /// Puts from a peer refused by access control.
    pub puts: u64,
    /// Subscriber declarations from a peer refused by access control.
    pub subscriptions: u64,
    /// Other messages from a peer refused by access control (liveliness, queries, ...).
    pub other: u64,
    /// Messages this process withheld from a peer because access control does not allow
    /// that peer to receive them (egress).
    pub withheld: u64,
    /// One line per distinct refusal (`what` -> count), in order of first occurrence.
    pub details: Vec<(String, u64)>,
}

impl RefusalCounts {
    /// Refusals of incoming connections and messages (not counting what was withheld).
    pub fn refused(&self) -> u64 {
        self.tls_connections + self.puts + self.subscriptions + self.other
    }

    /// A one-line summary, or `None` when nothing was refused or withheld.
    pub fn summary(&self) -> Option<String> {
        if self.refused() + self.withheld == 0 {
            return None;
        }
        Some(format!(
            "refused {} TLS connection(s), {} put(s), {} subscription(s), {} other message(s); withheld {} message(s) from peers not allowed to receive them",
            self.tls_connections, self.puts, self.subscriptions, self.other, self.withheld
        ))
    }
}

#[derive(Default)]
struct RefusalState {
    counts: RefusalCounts,
    index: BTreeMap<String, usize>,
    /// Peer zid -> the ACL subject zenoh matched it to (certificate common name, link).
    subjects: BTreeMap<String, String>,
    /// Connection failures already printed.
    connect_lines: std::collections::BTreeSet<String>,
}

fn state() -> &'static Mutex<RefusalState> {
    static STATE: OnceLock<Mutex<RefusalState>> = OnceLock::new();
    STATE.get_or_init(Mutex::default)
}

/// What zenoh refused in this process so far.
pub fn refusals() -> RefusalCounts {
    state()
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .counts
        .clone()
}

/// Which counter a refusal goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Tls,
    Put,
    Subscription,
    Other,
    Withheld,
}

/// Counts one refusal; prints `line` the first time it is seen and then every 1000th.
fn record(kind: Kind, line: String, print: bool) {
    let mut st = state().lock().unwrap_or_else(PoisonError::into_inner);
    let c = &mut st.counts;
    match kind {
        Kind::Tls => c.tls_connections += 1,
        Kind::Put => c.puts += 1,
        Kind::Subscription => c.subscriptions += 1,
        Kind::Other => c.other += 1,
        Kind::Withheld => c.withheld += 1,
    }
    let n = match st.index.get(&line) {
        Some(&i) => {
            st.counts.details[i].1 += 1;
            st.counts.details[i].1
        }
        None => {
            let i = st.counts.details.len();
            st.counts.details.push((line.clone(), 1));
            st.index.insert(line.clone(), i);
            1
        }
    };
    drop(st);
    if print && (n == 1 || n.is_multiple_of(1000)) {
        if n == 1 {
            say(&line);
        } else {
            say(&format!("{line} ({n} times so far)"));
        }
    }
}

/// The access-control decision zenoh logged last on this thread, if it was a denial:
/// zenoh's interceptor chain then logs `Msg intercepted!` once per dropped message, without
/// saying which; this is what the count line names.
#[derive(Debug, Clone)]
pub(super) struct Denial {
    pub(super) zid: String,
    pub(super) subject: Option<String>,
    pub(super) action: String,
    pub(super) key: String,
}

thread_local! {
    static LAST_DENIAL: RefCell<Option<Denial>> = const { RefCell::new(None) };
}

/// A readable name for a zenoh ACL subject (`CertCommonName(chair-c1)+Transport(Tls)+zid`).
pub(super) fn subject_name(subject: &str) -> String {
    subject
        .split('+')
        .find_map(|p| p.strip_prefix("CertCommonName(")?.strip_suffix(')'))
        .map(|cn| format!("certificate CN={cn}"))
        .unwrap_or_else(|| subject.to_string())
}

/// Parses one of zenoh's ACL decision lines:
/// `Using cached result: ZID is unauthorized to ACTION on KEY` or
/// `ZID on SUBJECT is unauthorized to ACTION on KEY` (and the `authorized` forms).
pub(super) fn parse_decision(msg: &str) -> Option<(bool, Denial)> {
    let (msg, cached) = match msg.strip_prefix("Using cached result: ") {
        Some(m) => (m, true),
        None => (msg, false),
    };
    let (who, denied, rest) = if let Some((w, r)) = msg.split_once(" is unauthorized to ") {
        (w, true, r)
    } else if let Some((w, r)) = msg.split_once(" is authorized to ") {
        (w, false, r)
    } else {
        return None;
    };
    let (action, key) = rest.rsplit_once(" on ")?;
    let (zid, subject) = match (cached, who.split_once(" on ")) {
        (false, Some((z, s))) => (z, Some(s.to_string())),
        _ => (who, None),
    };
    Some((
        denied,
        Denial {
            zid: zid.to_string(),
            subject,
            action: action.to_string(),
            key: key.to_string(),
        },
    ))
}

/// The message of a tracing event.
struct MessageVisitor(String);

impl tracing::field::Visit for MessageVisitor {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
    fn record_str(&mut self, field: &tracing::field::Field, value: &str) {
        if field.name() == "message" {
            self.0 = value.to_string();
        }
    }
}

const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";
const CHAIN_TARGET: &str = "zenoh::net::routing::interceptor";
const TLS_TARGET: &str = "zenoh_link_tls";
const ORCHESTRATOR_TARGET: &str = "zenoh::net::runtime::orchestrator";

/// The zenoh events the refusal log reads (decided once per call site from its metadata).
fn wanted(meta: &tracing::Metadata<'_>) -> bool {
    use tracing::Level;
    let target = meta.target();
    let level = *meta.level();
    if target == CHAIN_TARGET {
        return level == Level::TRACE; // `Msg intercepted!`
    }
    if target.starts_with(ACL_TARGET) {
        return level == Level::TRACE || level == Level::INFO;
    }
    if target.starts_with(TLS_TARGET) {
        return level <= Level::WARN;
    }
    if target.starts_with(ORCHESTRATOR_TARGET) {
        return level == Level::WARN;
    }
    false
}

struct RefusalLayer;

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for RefusalLayer {
    fn on_event(
        &self,
        event: &tracing::Event<'_>,
        _ctx: tracing_subscriber::layer::Context<'_, S>,
    ) {
        let meta = event.metadata();
        let mut v = MessageVisitor(String::new());
        event.record(&mut v);
        on_zenoh_event(meta.target(), *meta.level(), &v.0);
    }
}

/// Interprets one zenoh log event (the part of the layer that does not need tracing).
fn on_zenoh_event(target: &str, level: tracing::Level, msg: &str) {
    if target == CHAIN_TARGET {
        if msg != "Msg intercepted!" {
            return;
        }
        let denial = LAST_DENIAL.with(|d| d.borrow_mut().take());
        let (kind, line) = match denial {
            Some(d) => {
                let who = d
                    .subject
                    .clone()
                    .or_else(|| {
                        state()
                            .lock()
                            .unwrap_or_else(PoisonError::into_inner)
                            .subjects
                            .get(&d.zid)
                            .cloned()
                    })
                    .map(|s| format!("{} (zid {})", subject_name(&s), d.zid))
                    .unwrap_or_else(|| format!("zid {}", d.zid));
                let action = d.action.to_ascii_lowercase();
                if action.contains("(egress)") {
                    (
                        Kind::Withheld,
                        format!(
                            "access control withheld {} on {} from {who}",
                            d.action, d.key
                        ),
                    )
                } else {
                    let kind = if action.starts_with("put") {
                        Kind::Put
                    } else if action.contains("subscriber") && !action.contains("liveliness") {
                        Kind::Subscription
                    } else {
                        Kind::Other
                    };
                    (
                        kind,
                        format!(
                            "access control refused {} on {} from {who}",
                            d.action, d.key
                        ),
                    )
                }
            }
            None => (
                Kind::Other,
                "access control refused a message from a peer that matches no ACL subject".into(),
            ),
        };
        let print = kind != Kind::Withheld;
        record(kind, line, print);
        return;
    }
    if target.starts_with(ACL_TARGET) {
        if level == tracing::Level::INFO {
            if let Some((zid, _)) = msg.split_once(" did not match any configured ACL subject") {
                say(&format!(
                    "peer {zid} matches no access-control subject (no certificate common name listed): everything it sends is refused"
                ));
            }
            return;
        }
        if msg.starts_with("ACL (") {
            // Start of a key expression's permission cache: decisions that follow are not
            // about a message.
            LAST_DENIAL.with(|d| d.borrow_mut().take());
            return;
        }
        if let Some((denied, d)) = parse_decision(msg) {
            if let Some(s) = &d.subject {
                state()
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .subjects
                    .entry(d.zid.clone())
                    .or_insert_with(|| s.clone());
            }
            LAST_DENIAL.with(|slot| *slot.borrow_mut() = denied.then_some(d));
        }
        return;
    }
    if target.starts_with(TLS_TARGET) {
        // A failed handshake: zenoh's accept loop logs the rustls error with a generic hint.
        if let Some(reason) = msg.strip_suffix(". Hint: increase the system open file limit.") {
            record(
                Kind::Tls,
                format!("refused a TLS connection: {reason}"),
                true,
            );
        } else if let Some(reason) = msg.strip_prefix("Error getting client cert common name: ") {
            record(
                Kind::Tls,
                format!("refused a TLS connection (unreadable certificate): {reason}"),
                true,
            );
        }
        return;
    }
    if target.starts_with(ORCHESTRATOR_TARGET)
        && let Some(rest) = msg.strip_prefix("Unable to connect to ")
    {
        let mut st = state().lock().unwrap_or_else(PoisonError::into_inner);
        let line = format!("cannot connect to {}", rest.replacen("! ", ": ", 1));
        if st.connect_lines.insert(line.clone()) {
            drop(st);
            say(&line);
        }
    }
}

/// Where the layer's lines go: the reporter of the first [`refusal_layer`] made.
static REPORTER: OnceLock<fn(&str)> = OnceLock::new();

fn say(line: &str) {
    if let Some(report) = REPORTER.get() {
        report(line);
    }
}

/// The tracing layer that reads zenoh's refusals: compose it into the program's subscriber
/// (`tracing_subscriber::registry().with(refusal_layer(report))`). Each new kind of refusal
/// (and every 1000th repeat) is handed to `report` as one line; [`refusals`] counts them
/// all. The first layer's reporter is the one used.
pub fn refusal_layer<S>(report: fn(&str)) -> impl tracing_subscriber::Layer<S>
where
    S: tracing::Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>,
{
    use tracing_subscriber::Layer as _;
    let _ = REPORTER.set(report);
    RefusalLayer.with_filter(tracing_subscriber::filter::filter_fn(wanted))
}
