//! Islands over the network: the Zenoh transport (feature `zenoh`), both ends.
//!
//! The coordinator opens a Zenoh peer session that listens on `islands.listen` (multicast
//! scouting off, endpoints explicit) and declares:
//!
//! * a queryable `ridega/join`, where a worker proves it knows the run's secret (a sealed hello,
//!   [`crate::fabric::auth`]) and is answered with the run's offer: run id, config hash and the
//!   run's config files (`config.toml` and the road profiles next to it), sealed and bound to the
//!   hello's nonce;
//! * a liveliness subscriber on `ridega/<run>/alive/w/*`, where joined workers' tokens appear
//!   and disappear (process gone, host down, link cut: Zenoh drops a peer's tokens when its
//!   session closes or its lease expires);
//! * a liveliness token `ridega/<run>/alive/coordinator`, which workers watch.
//!
//! A worker (`ridega-worker --connect ENDPOINT`) opens a client session to the coordinator,
//! joins, writes the offered files into a private temporary folder, loads and verifies the
//! config exactly as a local worker does, then declares its queryable `ridega/<run>/w/<id>` and
//! its token ([`ZenohEndpoint`]), and serves requests in the one serve loop of every transport
//! ([`crate::fabric::serve::serve`]). The coordinator's end is [`ZenohLink`].
//!
//! A token proves nothing: any peer on the network can declare any key, the key of a worker
//! that joined and died included (its id is in the key). So a token that appears is only a
//! hint: the coordinator sends a sealed probe (a HELLO request, under the run's secret, with its
//! counter) to that worker's key, and the worker counts as joined (reported as
//! [`Heard::Joined`], given a slot and islands) only once an answer to that probe, sealed by
//! the worker id that joined and bound to the probe, comes back. A probe answered by nobody or
//! by a peer without the secret is refused and counted; while the token stays, the worker is
//! probed again every [`PROBE_TIMEOUT`]. A peer without the secret thus never holds a slot,
//! and the run never waits for it.
//!
//! Every epoch request is one `get` on the worker's key with a deadline; the reply is the
//! island after the epoch. A request that ends with no authenticated reply (the worker was
//! killed: Zenoh closes the query with zero replies and no error; its deadline passed; its link
//! lease expired) is reported as [`Heard::Lost`], and the pool sends the island elsewhere.
//! Requests are sealed with the coordinator's growing counter (a worker refuses a counter it has
//! seen, so a replayed request is refused); a reply is sealed with the request's counter as its
//! bound, so it counts only for the request it answers.

use crate::config::ValidConfig;
use crate::fabric::auth::{AuthError, Secret};
use crate::fabric::endpoint::{Endpoint, Incoming, Refusal};
use crate::fabric::error::{report, Cause, FabricError};
use crate::fabric::link::{Heard, Link, Origin};
use crate::fabric::serve::{serve, Loaded, ServeError};
use crate::fabric::wire::{kind, DecodeError, IslandMsg};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tracing::{debug, info, trace, warn};
use zenoh::handlers::{CallbackDrop, FifoChannelHandler};
use zenoh::query::{ConsolidationMode, Query, QueryTarget, Reply};
use zenoh::sample::{Sample, SampleKind};
use zenoh::Wait;

/// The key where workers join.
pub const JOIN_KEY: &str = "ridega/join";
/// Most worker slots a Zenoh run gives out (joins beyond it are refused).
pub const MAX_SLOTS: usize = 256;
/// The lease of a link when no `islands.zenoh_config` is given: a peer that sends nothing (a
/// frozen process, a cut link) is dropped after this. Zenoh's own default is 10 s.
pub const DEFAULT_LEASE: Duration = Duration::from_secs(3);
/// How long a worker keeps trying to join before it gives up (exit code 2).
pub const JOIN_TIMEOUT: Duration = Duration::from_secs(60);
/// How long a worker waits for a coordinator whose token disappeared to come back.
pub const COORDINATOR_GRACE: Duration = Duration::from_secs(30);
/// How long a probe of a worker whose token appeared may go unanswered before it counts as
/// failed (and is sent again while the token stays). A worker reads its requests one batch at
/// a time, so a worker back after a link cut may answer only after the epoch it was computing:
/// this is the pool's no-result floor. An unanswered probe delays nothing (it carries no
/// island).
pub const PROBE_TIMEOUT: Duration = Duration::from_secs(120);
/// The bincode limit of a hello or offer (an offer carries the road profiles).
const OFFER_LIMIT: usize = 256 << 20;

fn zerr(what: impl std::fmt::Display, e: zenoh::Error) -> FabricError {
    FabricError::Zenoh {
        what: what.to_string(),
        source: Some(cause(e)),
    }
}

/// A Zenoh error as the cause of a fabric error, shown in one line ([`plain`]).
fn cause(e: zenoh::Error) -> Cause {
    Cause::shown(plain(&e), e)
}

/// A Zenoh error as one line for the user: Zenoh's messages end with the source location that
/// raised them (` at /…/zenoh-1.10.2/src/….rs:447.`) and its parsers' errors span several
/// lines; both go.
pub fn plain(e: impl std::fmt::Display) -> String {
    let text = e.to_string();
    let mut out = String::with_capacity(text.len());
    let mut rest = text.as_str();
    while let Some(i) = rest.find(" at /") {
        out.push_str(&rest[..i]);
        let tail = &rest[i + 4..];
        // the location runs to ".rs:<digits>", then an optional '.'
        match tail.find(".rs:") {
            Some(j) => {
                let after = &tail[j + 4..];
                let digits = after.bytes().take_while(u8::is_ascii_digit).count();
                let mut skip = j + 4 + digits;
                if tail[skip..].starts_with('.') {
                    skip += 1;
                }
                rest = &tail[skip..];
            }
            None => {
                out.push_str(" at ");
                rest = tail;
            }
        }
    }
    out.push_str(rest);
    let one_line: Vec<&str> = out
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && *l != "|" && !l.starts_with("= "))
        .collect();
    let joined = one_line.join(" ");
    joined.trim_end_matches(['.', ' ']).to_string()
}

fn worker_key(run: u64, wid: u64) -> String {
    format!("ridega/{run:016x}/w/{wid:016x}")
}

fn alive_key(run: u64, wid: u64) -> String {
    format!("ridega/{run:016x}/alive/w/{wid:016x}")
}

fn coordinator_key(run: u64) -> String {
    format!("ridega/{run:016x}/alive/coordinator")
}

fn request_domain(run: u64, wid: u64) -> Vec<u8> {
    format!("ridega/request/{run:016x}/{wid:016x}").into_bytes()
}

fn reply_domain(run: u64, wid: u64) -> Vec<u8> {
    format!("ridega/reply/{run:016x}/{wid:016x}").into_bytes()
}

const HELLO_DOMAIN: &[u8] = b"ridega/hello";

fn offer_domain(wid: u64) -> Vec<u8> {
    format!("ridega/offer/{wid:016x}").into_bytes()
}

fn bincode_config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<OFFER_LIMIT>()
}

fn encode<T: Serialize>(v: &T) -> Vec<u8> {
    // Plain structs of numbers, strings and byte vectors always encode.
    bincode::serde::encode_to_vec(v, bincode_config()).unwrap_or_default()
}

/// Why a hello or an offer does not decode.
#[derive(Debug, thiserror::Error)]
pub enum Undecodable {
    /// The bytes hold more than the value.
    #[error("{0} trailing bytes")]
    Trailing(usize),
    /// The bytes are not a value of the type.
    #[error(transparent)]
    Bincode(#[from] bincode::error::DecodeError),
}

fn decode<T: for<'de> Deserialize<'de>>(b: &[u8]) -> Result<T, Undecodable> {
    let (v, n) = bincode::serde::decode_from_slice(b, bincode_config())?;
    if n == b.len() {
        Ok(v)
    } else {
        Err(Undecodable::Trailing(b.len() - n))
    }
}

/// What a worker says when it joins.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Hello {
    /// Its random id for this process (its key names it).
    wid: u64,
    pid: u32,
    host: String,
    /// `--worker K` of a worker the coordinator spawned.
    slot: Option<u32>,
    version: String,
}

/// What the coordinator answers a worker that joins.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Offer {
    run_id: u64,
    config_hash: String,
    workers: u32,
    /// `config.toml` and the files it names, by their paths relative to it.
    files: Vec<(String, Vec<u8>)>,
}

/// The Zenoh settings of one end: the user's file (or Zenoh's defaults), then what ridega
/// requires on top: the mode, the endpoints, multicast scouting off and, without a user file,
/// a [`DEFAULT_LEASE`] lease.
pub fn session_config(
    file: Option<&Path>,
    mode: &str,
    listen: &[String],
    connect: &[String],
) -> Result<zenoh::Config, FabricError> {
    let mut c = match file {
        Some(p) => {
            let key = format!("islands.zenoh_config {}", p.display());
            crate::files::check_regular(p, crate::files::MAX_SMALL_FILE_BYTES)
                .map_err(|e| FabricError::config(&key, Some(Cause::of(e))))?;
            zenoh::Config::from_file(p).map_err(|e| {
                FabricError::config(format!("{key}: not a Zenoh configuration"), Some(cause(e)))
            })?
        }
        None => zenoh::Config::default(),
    };
    let json = |v: &[String]| serde_json::to_string(v).unwrap_or_default();
    let mut set = |k: &str, v: String| {
        c.insert_json5(k, &v)
            .map_err(|e| FabricError::config(format!("zenoh setting {k} = {v}"), Some(cause(e))))
    };
    set("mode", format!("\"{mode}\""))?;
    set("scouting/multicast/enabled", "false".into())?;
    set("listen/endpoints", json(listen))?;
    set("connect/endpoints", json(connect))?;
    if file.is_none() {
        set(
            "transport/link/tx/lease",
            DEFAULT_LEASE.as_millis().to_string(),
        )?;
    }
    Ok(c)
}

/// A free TCP port of 127.0.0.1 as a Zenoh endpoint (for workers the coordinator starts
/// itself, when `islands.listen` is not given).
pub fn free_local_endpoint() -> std::io::Result<String> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    Ok(format!("tcp/127.0.0.1:{port}"))
}

/// What a joining worker is given: `config.toml` (without this host's paths, the Zenoh file and
/// the secret file, which mean nothing elsewhere and are not part of its hash) and the road
/// profiles it names, by their paths relative to it.
pub fn offer_files(cfg: &crate::config::Config) -> Result<Vec<(String, Vec<u8>)>, FabricError> {
    let mut offered = cfg.clone();
    if let Some(i) = offered.islands.as_mut() {
        i.zenoh_config = None;
        i.secret_file = None;
    }
    let (folder, copies) = offered.for_folder();
    let text = folder.to_toml().map_err(FabricError::Offer)?;
    let mut files = vec![("config.toml".to_string(), text.into_bytes())];
    for (from, rel) in copies {
        let bytes =
            crate::files::read_regular(&from, crate::files::MAX_PROFILE_BYTES).map_err(|e| {
                FabricError::Zenoh {
                    what: format!("cannot read {}", from.display()),
                    source: Some(Cause::of(e)),
                }
            })?;
        files.push((rel.to_string_lossy().into_owned(), bytes));
    }
    Ok(files)
}

/// An endpoint as the user wrote it: `tcp/HOST:PORT` (or another Zenoh locator).
pub fn check_endpoint(what: &str, e: &str) -> Result<(), FabricError> {
    e.parse::<zenoh::config::EndPoint>()
        .map(|_| ())
        .map_err(|err| FabricError::Endpoint {
            what: what.to_string(),
            endpoint: e.to_string(),
            reason: Cause::shown(err.to_string(), err),
        })
}

/// What the transport's callbacks hand to [`ZenohLink::receive`].
enum Ev {
    Join(Query),
    Alive {
        key: String,
        up: bool,
    },
    Reply {
        seq: u64,
        result: Result<Vec<u8>, String>,
    },
    Done {
        seq: u64,
    },
}

#[derive(Debug)]
struct Peer {
    hello: Hello,
    /// Its liveliness token is up (anyone can declare it: a hint only).
    token: bool,
    /// It answered a probe since its token last appeared, and was reported as joined.
    alive: bool,
    /// The counter of the probe in flight, if any.
    probe: Option<u64>,
    slot: Option<usize>,
}

/// A request in flight: to the worker of a slot, or a probe (no slot).
#[derive(Debug)]
struct Open {
    slot: Option<usize>,
    wid: u64,
    answered: bool,
}

/// The coordinator's end of the Zenoh transport.
pub struct ZenohLink {
    session: zenoh::Session,
    secret: Secret,
    run_id: u64,
    config_hash: u64,
    offer: Vec<u8>,
    tx: mpsc::Sender<Ev>,
    rx: mpsc::Receiver<Ev>,
    _join: zenoh::query::Queryable<()>,
    _alive: zenoh::pubsub::Subscriber<()>,
    _token: zenoh::liveliness::LivelinessToken,
    peers: HashMap<u64, Peer>,
    slots: HashMap<usize, u64>,
    seq: u64,
    open: HashMap<u64, Open>,
    /// Where the coordinator listens (for messages).
    pub listen: String,
}

impl std::fmt::Debug for ZenohLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohLink")
            .field("run_id", &format_args!("{:016x}", self.run_id))
            .field("listen", &self.listen)
            .field("peers", &self.peers.len())
            .finish_non_exhaustive()
    }
}

/// What the coordinator offers joining workers.
#[derive(Debug, Clone)]
pub struct RunOffer {
    /// Run id.
    pub run_id: u64,
    /// The config hash (16 hex digits).
    pub config_hash: String,
    /// `config.toml` and the files it names, relative to it.
    pub files: Vec<(String, Vec<u8>)>,
}

impl ZenohLink {
    /// Opens the coordinator's session listening on `listen`, and declares the join
    /// queryable, the workers' liveliness subscriber and the coordinator's token.
    pub fn open(
        listen: &str,
        zenoh_config: Option<&Path>,
        secret: Secret,
        offer: RunOffer,
    ) -> Result<ZenohLink, FabricError> {
        let cfg = session_config(zenoh_config, "peer", &[listen.to_string()], &[])?;
        let session = zenoh::open(cfg).wait().map_err(|e| {
            FabricError::config(
                format!("islands.listen = \"{listen}\": cannot listen there"),
                Some(cause(e)),
            )
        })?;
        let (tx, rx) = mpsc::channel();
        let run_id = offer.run_id;
        let config_hash =
            u64::from_str_radix(&offer.config_hash, 16).map_err(|e| FabricError::Zenoh {
                what: format!("config hash {}", offer.config_hash),
                source: Some(Cause::of(e)),
            })?;
        let t = tx.clone();
        let join = session
            .declare_queryable(JOIN_KEY)
            .callback(move |q| {
                let _ = t.send(Ev::Join(q));
            })
            .wait()
            .map_err(|e| zerr("declaring the join queryable", e))?;
        let t = tx.clone();
        let alive = session
            .liveliness()
            .declare_subscriber(format!("ridega/{run_id:016x}/alive/w/*"))
            .history(true)
            .callback(move |s| {
                let _ = t.send(Ev::Alive {
                    key: s.key_expr().as_str().to_string(),
                    up: s.kind() == SampleKind::Put,
                });
            })
            .wait()
            .map_err(|e| zerr("declaring the liveliness subscriber", e))?;
        let token = session
            .liveliness()
            .declare_token(coordinator_key(run_id))
            .wait()
            .map_err(|e| zerr("declaring the coordinator's token", e))?;
        let offer = encode(&Offer {
            run_id,
            config_hash: offer.config_hash,
            workers: MAX_SLOTS as u32,
            files: offer.files,
        });
        info!(listen, run_id = %format_args!("{run_id:016x}"), "zenoh: listening for workers");
        Ok(ZenohLink {
            session,
            secret,
            run_id,
            config_hash,
            offer,
            tx,
            rx,
            _join: join,
            _alive: alive,
            _token: token,
            peers: HashMap::new(),
            slots: HashMap::new(),
            seq: 0,
            open: HashMap::new(),
            listen: listen.to_string(),
        })
    }

    fn join(&mut self, q: Query) -> Option<Heard> {
        let bytes = q
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        let refuse = |q: &Query, why: &str| {
            let _ = q.reply_err(format!("refused: {why}")).wait();
        };
        let hello = match self.secret.open(HELLO_DOMAIN, &bytes) {
            Ok(s) => decode::<Hello>(s.payload)
                .map(|h| (h, s.seq))
                .map_err(|e| e.to_string()),
            Err(e) => Err(e.to_string()),
        };
        let (hello, nonce) = match hello {
            Ok(h) => h,
            Err(why) => {
                refuse(&q, &why);
                return Some(Heard::Refused {
                    who: "a worker joining".into(),
                    why,
                });
            }
        };
        if self.peers.contains_key(&hello.wid) {
            let why = format!("worker id {:016x} has joined before", hello.wid);
            refuse(&q, &why);
            return Some(Heard::Refused {
                who: format!("worker {} pid {}", hello.host, hello.pid),
                why,
            });
        }
        if self.peers.len() >= MAX_SLOTS {
            let why = format!("the run has {MAX_SLOTS} workers already");
            refuse(&q, &why);
            return Some(Heard::Refused {
                who: format!("worker {} pid {}", hello.host, hello.pid),
                why,
            });
        }
        let sealed = self
            .secret
            .seal(&offer_domain(hello.wid), 0, nonce, &self.offer);
        if let Err(e) = q.reply(q.key_expr().clone(), sealed).wait() {
            warn!(error = %e, "zenoh: could not answer a join");
            return None;
        }
        debug!(wid = %format_args!("{:016x}", hello.wid), host = %hello.host, pid = hello.pid, "zenoh: worker joined");
        self.peers.insert(
            hello.wid,
            Peer {
                hello,
                token: false,
                alive: false,
                probe: None,
                slot: None,
            },
        );
        None
    }

    fn alive(&mut self, key: &str, up: bool) -> Option<Heard> {
        let wid = key
            .rsplit('/')
            .next()
            .and_then(|w| u64::from_str_radix(w, 16).ok());
        let Some(p) = wid.and_then(|w| self.peers.get_mut(&w)) else {
            if up {
                return Some(Heard::Refused {
                    who: format!("liveliness token {key}"),
                    why: "no worker of that id has joined".into(),
                });
            }
            return None;
        };
        let wid = p.hello.wid;
        p.token = up;
        match (up, p.alive) {
            (true, false) => {
                // Only a hint: the worker counts once it answers a sealed probe.
                if p.probe.is_none() {
                    self.probe(wid);
                }
                None
            }
            (false, true) => {
                p.alive = false;
                p.slot.map(|slot| Heard::Lost {
                    slot,
                    why: "its liveliness token is gone (process exited, host down, link cut or lease expired)".into(),
                })
            }
            _ => None,
        }
    }

    /// Sends worker `wid` a sealed HELLO, which only a holder of the run's secret can answer
    /// (see the module doc); its answer, or the lack of one, comes back as a reply and a done
    /// event of a request without a slot.
    fn probe(&mut self, wid: u64) {
        let mut m = IslandMsg::new(kind::HELLO);
        m.run_id = self.run_id;
        m.config_hash = self.config_hash;
        match self.request(wid, None, &m, PROBE_TIMEOUT) {
            Ok(seq) => {
                if let Some(p) = self.peers.get_mut(&wid) {
                    p.probe = Some(seq);
                }
                debug!(wid = %format_args!("{wid:016x}"), seq, "zenoh: probing a worker whose token appeared");
            }
            Err(e) => warn!(error = %e, "zenoh: could not probe a worker whose token appeared"),
        }
    }

    /// The peer that answered probe `seq` with `msg` (authenticated and bound to it) if the
    /// answer is the HELLO the probe asks for: it has joined.
    fn probed(&mut self, wid: u64, seq: u64, msg: &IslandMsg) -> Option<Heard> {
        let p = self.peers.get_mut(&wid)?;
        if p.probe != Some(seq) {
            return None;
        }
        p.probe = None;
        if msg.kind != kind::HELLO
            || msg.run_id != self.run_id
            || msg.config_hash != self.config_hash
        {
            return Some(Heard::Refused {
                who: format!("worker id {wid:016x}"),
                why: format!("answered a probe with a message of kind {}", msg.kind),
            });
        }
        if !p.token || p.alive {
            return None;
        }
        p.alive = true;
        Some(Heard::Joined {
            peer: wid,
            pid: p.hello.pid,
            host: p.hello.host.clone(),
            slot: p.hello.slot.map(|s| s as usize),
        })
    }

    fn reply(&mut self, seq: u64, result: Result<Vec<u8>, String>) -> Option<Heard> {
        let o = self.open.get_mut(&seq)?;
        let (slot, wid) = (o.slot, o.wid);
        let to = match slot {
            Some(k) => format!("a request to slot {k}"),
            None => format!("the probe of worker id {wid:016x}"),
        };
        let bytes = match result {
            Ok(b) => b,
            Err(text) => {
                return Some(Heard::Refused {
                    who: format!("the answer to {to}"),
                    why: format!("an error reply: {text}"),
                })
            }
        };
        let opened = self
            .secret
            .open(&reply_domain(self.run_id, wid), &bytes)
            .map_err(|e| e.to_string())
            .and_then(|s| {
                if s.bound == seq {
                    IslandMsg::from_bytes(s.payload).map_err(|e| e.to_string())
                } else {
                    Err(format!(
                        "answers request {}, not this one ({seq}): a replayed reply",
                        s.bound
                    ))
                }
            });
        match (opened, slot) {
            (Ok(msg), Some(slot)) => {
                o.answered = true;
                Some(Heard::Message {
                    origin: Origin::Slot(slot),
                    msg: Box::new(msg),
                })
            }
            (Ok(msg), None) => {
                o.answered = true;
                self.probed(wid, seq, &msg)
            }
            (Err(why), _) => Some(Heard::Refused {
                who: format!("a reply to {to}"),
                why,
            }),
        }
    }

    fn done(&mut self, seq: u64) -> Option<Heard> {
        let o = self.open.remove(&seq)?;
        let Some(slot) = o.slot else {
            // A probe: unanswered, the token's holder has not shown it knows the secret.
            let p = self.peers.get_mut(&o.wid)?;
            if p.probe != Some(seq) {
                return None;
            }
            p.probe = None;
            if !p.token || p.alive {
                return None;
            }
            let (host, pid) = (p.hello.host.clone(), p.hello.pid);
            // The token is still there: ask again (a worker back after a link cut may still
            // be computing the epoch it had).
            self.probe(o.wid);
            return Some(Heard::Refused {
                who: format!(
                    "the holder of the liveliness token of worker id {:016x} (joined as {host} pid {pid})",
                    o.wid
                ),
                why: format!(
                    "no authenticated answer to a probe within {PROBE_TIMEOUT:.0?}: not given work"
                ),
            });
        };
        if o.answered || self.slots.get(&slot) != Some(&o.wid) {
            return None;
        }
        Some(Heard::Lost {
            slot,
            why: "a request ended with no reply (the worker is gone, or its deadline passed)"
                .into(),
        })
    }

    /// Sends `msg` sealed to worker `wid` (for `slot`, or a probe), answered within
    /// `deadline`; returns its counter.
    fn request(
        &mut self,
        wid: u64,
        slot: Option<usize>,
        msg: &IslandMsg,
        deadline: Duration,
    ) -> Result<u64, FabricError> {
        self.seq += 1;
        let seq = self.seq;
        let payload = self
            .secret
            .seal(&request_domain(self.run_id, wid), seq, 0, &msg.to_bytes());
        let (t1, t2) = (self.tx.clone(), self.tx.clone());
        let to = match slot {
            Some(k) => format!("request to slot {k}"),
            None => format!("probe of worker id {wid:016x}"),
        };
        self.session
            .get(worker_key(self.run_id, wid))
            .payload(payload)
            .timeout(deadline)
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .with(CallbackDrop {
                callback: move |r: Reply| {
                    let result = match r.result() {
                        Ok(s) => Ok(s.payload().to_bytes().into_owned()),
                        Err(e) => Err(e
                            .payload()
                            .try_to_string()
                            .map(|s| s.into_owned())
                            .unwrap_or_else(|_| "(not text)".into())),
                    };
                    let _ = t1.send(Ev::Reply { seq, result });
                },
                drop: move || {
                    let _ = t2.send(Ev::Done { seq });
                },
            })
            .wait()
            .map_err(|e| zerr(to, e))?;
        self.open.insert(
            seq,
            Open {
                slot,
                wid,
                answered: false,
            },
        );
        trace!(?slot, seq, kind = msg.kind, "zenoh: request sent");
        Ok(seq)
    }

    fn handle(&mut self, ev: Ev) -> Option<Heard> {
        match ev {
            Ev::Join(q) => self.join(q),
            Ev::Alive { key, up } => self.alive(&key, up),
            Ev::Reply { seq, result } => self.reply(seq, result),
            Ev::Done { seq } => self.done(seq),
        }
    }
}

impl Link for ZenohLink {
    fn name(&self) -> &'static str {
        "zenoh"
    }

    fn send(
        &mut self,
        slot: usize,
        msg: &IslandMsg,
        deadline: Duration,
    ) -> Result<(), FabricError> {
        let Some(&wid) = self.slots.get(&slot) else {
            return Err(FabricError::Zenoh {
                what: format!("no worker in slot {slot}"),
                source: None,
            });
        };
        self.request(wid, Some(slot), msg, deadline).map(|_| ())
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<Heard>, FabricError> {
        let t0 = Instant::now();
        loop {
            if crate::fabric::signal::termination_requested() {
                return Err(FabricError::Terminated);
            }
            let left = timeout.saturating_sub(t0.elapsed());
            match self.rx.recv_timeout(left.min(Duration::from_millis(50))) {
                Ok(ev) => {
                    if let Some(h) = self.handle(ev) {
                        return Ok(Some(h));
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) if left.is_zero() => return Ok(None),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(FabricError::Zenoh {
                        what: "the session's channel closed".into(),
                        source: None,
                    })
                }
            }
            if t0.elapsed() >= timeout {
                return Ok(None);
            }
        }
    }

    fn bind(&mut self, peer: u64, slot: usize) {
        if let Some(p) = self.peers.get_mut(&peer) {
            if let Some(old) = p.slot.replace(slot) {
                self.slots.remove(&old);
            }
            self.slots.insert(slot, peer);
        }
    }

    fn forget(&mut self, slot: usize) {
        if let Some(w) = self.slots.remove(&slot) {
            if let Some(p) = self.peers.get_mut(&w) {
                p.slot = None;
            }
        }
    }
}

/// How a worker joins a run over the network.
#[derive(Debug, Clone)]
pub struct Remote {
    /// The coordinator's endpoint.
    pub connect: String,
    /// The run's secret.
    pub secret: Secret,
    /// A Zenoh JSON5 file (TLS, access control, the user's network).
    pub zenoh_config: Option<PathBuf>,
    /// `--worker K` when the coordinator started this worker.
    pub slot: Option<usize>,
    /// How long to keep trying to join.
    pub join_timeout: Duration,
}

fn random_u64() -> u64 {
    let mut b = [0u8; 8];
    let _ = getrandom::getrandom(&mut b);
    u64::from_le_bytes(b)
}

/// Joins: the offer of the coordinator at `r.connect`, or why not (exit code 2).
fn join(session: &zenoh::Session, r: &Remote, wid: u64) -> Result<Offer, ServeError> {
    let nonce = random_u64();
    let hello = encode(&Hello {
        wid,
        pid: std::process::id(),
        host: crate::fabric::link::host_name(),
        slot: r.slot.map(|s| s as u32),
        version: env!("CARGO_PKG_VERSION").to_string(),
    });
    let sealed = r.secret.seal(HELLO_DOMAIN, nonce, 0, &hello);
    let t0 = Instant::now();
    let mut tries = 0u32;
    loop {
        tries += 1;
        let replies = session
            .get(JOIN_KEY)
            .payload(sealed.clone())
            .timeout(Duration::from_secs(2))
            .consolidation(ConsolidationMode::None)
            .wait()
            .map_err(|e| ServeError::load_from("joining", cause(e)))?;
        let mut refused = None;
        while let Ok(reply) = replies.recv() {
            match reply.result() {
                Ok(s) => {
                    let b = s.payload().to_bytes();
                    match r.secret.open(&offer_domain(wid), &b) {
                        Ok(o) if o.bound == nonce => {
                            return decode::<Offer>(o.payload)
                                .map_err(|e| ServeError::load_from("the coordinator's offer", e))
                        }
                        Ok(_) => warn!("zenoh: an offer for another hello; ignored"),
                        Err(AuthError::Tag) => {
                            warn!("zenoh: an offer that failed authentication; ignored")
                        }
                        Err(e) => warn!(error = %e, "zenoh: an unusable offer; ignored"),
                    }
                }
                Err(e) => {
                    refused = Some(
                        e.payload()
                            .try_to_string()
                            .map(|s| s.into_owned())
                            .unwrap_or_default(),
                    )
                }
            }
        }
        if let Some(why) = refused {
            return Err(ServeError::load(format!(
                "the coordinator at {} refused this worker ({why}); is the secret the run's?",
                r.connect
            )));
        }
        if t0.elapsed() >= r.join_timeout {
            return Err(ServeError::load(format!(
                "no ridega coordinator answered at {} within {:.0?} ({tries} tries)",
                r.connect, r.join_timeout
            )));
        }
        debug!(tries, "zenoh: no coordinator answered yet; retrying");
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// Writes the offered files into `dir` (names are checked: relative, no `..`).
fn unpack(dir: &Path, files: &[(String, Vec<u8>)]) -> Result<PathBuf, ServeError> {
    for (name, bytes) in files {
        let rel = Path::new(name);
        if rel.is_absolute()
            || rel
                .components()
                .any(|c| !matches!(c, std::path::Component::Normal(_)))
        {
            return Err(ServeError::load(format!(
                "the coordinator offered a file named {name:?}: not a plain relative path"
            )));
        }
        let to = dir.join(rel);
        if let Some(p) = to.parent() {
            std::fs::create_dir_all(p)
                .map_err(|e| ServeError::load_from(p.display().to_string(), e))?;
        }
        std::fs::write(&to, bytes)
            .map_err(|e| ServeError::load_from(to.display().to_string(), e))?;
    }
    Ok(dir.join("config.toml"))
}

/// The worker's end over Zenoh: join, load, then serve requests ([`serve`]) until a shutdown,
/// a coordinator gone for [`COORDINATOR_GRACE`], or SIGINT/SIGTERM.
pub fn serve_remote(r: &Remote) -> Result<(), ServeError> {
    let session = connect(r)?;
    let wid = random_u64();
    let offer = join(&session, r, wid)?;
    let loaded = load_offer(&offer)?;
    let run = offer.run_id;
    info!(wid = %format_args!("{wid:016x}"), run = %format_args!("{run:016x}"), "zenoh: joined; serving");
    let mut endpoint = ZenohEndpoint::declare(session, r.secret.clone(), run, wid)?;
    serve(&mut endpoint, &loaded, r.slot)
}

/// A client session to the coordinator at `r.connect`. The coordinator may not listen yet
/// (workers and coordinator started together, as on Slurm): keep trying to connect, as to
/// join, for `r.join_timeout`.
fn connect(r: &Remote) -> Result<zenoh::Session, ServeError> {
    let cfg = session_config(
        r.zenoh_config.as_deref(),
        "client",
        &[],
        std::slice::from_ref(&r.connect),
    )
    .map_err(|e| ServeError::load_from(report(&e), e))?;
    let t0 = Instant::now();
    loop {
        match zenoh::open(cfg.clone()).wait() {
            Ok(s) => return Ok(s),
            Err(e) if t0.elapsed() >= r.join_timeout => {
                return Err(ServeError::load_from(
                    format!(
                        "cannot reach a coordinator at {} within {:.0?}",
                        r.connect, r.join_timeout
                    ),
                    cause(e),
                ))
            }
            Err(e) => {
                debug!(error = %plain(e), "zenoh: the coordinator does not answer yet; retrying");
                std::thread::sleep(Duration::from_millis(500));
            }
        }
    }
}

/// The offered config, unpacked into a scratch folder, loaded and verified exactly as a local
/// worker's. The offered files are read only for loading: the worker then holds all it needs
/// in memory, and a worker killed from here on leaves no folder behind.
fn load_offer(offer: &Offer) -> Result<Loaded, ServeError> {
    let dir = crate::fabric::scratch::Scratch::new()
        .map_err(|e| ServeError::load_from("a temporary folder", e))?;
    let path = unpack(dir.path(), &offer.files)?;
    let cfg = ValidConfig::load(&path, &[])?;
    if cfg.hash() != offer.config_hash {
        return Err(ServeError::load(format!(
            "the offered config hashes to {}, the coordinator says {}",
            cfg.hash(),
            offer.config_hash
        )));
    }
    Loaded::new(cfg, offer.run_id, offer.workers as usize)
}

/// A request the Zenoh worker holds: the query it came on and its counter.
#[derive(Debug)]
pub struct Ticket {
    query: Query,
    seq: u64,
}

/// The worker's end over Zenoh: its queryable at `ridega/<run>/w/<id>`, its liveliness token,
/// the coordinator's token watched, and the counters of the requests taken and the replies
/// sealed. A request counts only when it is sealed under the run's secret with a counter above
/// the last one taken (a refused one is answered with the reason); a reply is sealed with the
/// request's counter as its bound.
pub struct ZenohEndpoint {
    // Dropped in this order: the token, the watch, the queryable, then the session.
    _token: zenoh::liveliness::LivelinessToken,
    coordinator: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    queryable: zenoh::query::Queryable<FifoChannelHandler<Query>>,
    _session: zenoh::Session,
    secret: Secret,
    request_domain: Vec<u8>,
    reply_domain: Vec<u8>,
    /// The counter of the last request taken.
    last_seq: u64,
    /// The counter of the last reply sealed.
    my_seq: u64,
    /// Since when the coordinator's token is gone, if it is.
    gone_since: Option<Instant>,
}

impl std::fmt::Debug for ZenohEndpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohEndpoint")
            .field("last_seq", &self.last_seq)
            .field("my_seq", &self.my_seq)
            .finish_non_exhaustive()
    }
}

impl ZenohEndpoint {
    /// Declares worker `wid`'s queryable of run `run`, the watch of the coordinator's token and
    /// the worker's own token (failures are [`ServeError::Load`]: exit code 2).
    pub fn declare(
        session: zenoh::Session,
        secret: Secret,
        run: u64,
        wid: u64,
    ) -> Result<ZenohEndpoint, ServeError> {
        let queryable = session
            .declare_queryable(worker_key(run, wid))
            .wait()
            .map_err(|e| ServeError::load_from("declaring the worker's queryable", e))?;
        let coordinator = session
            .liveliness()
            .declare_subscriber(coordinator_key(run))
            .history(true)
            .wait()
            .map_err(|e| ServeError::load_from("watching the coordinator", e))?;
        let token = session
            .liveliness()
            .declare_token(alive_key(run, wid))
            .wait()
            .map_err(|e| ServeError::load_from("declaring the worker's token", e))?;
        Ok(ZenohEndpoint {
            _token: token,
            coordinator,
            queryable,
            _session: session,
            secret,
            request_domain: request_domain(run, wid),
            reply_domain: reply_domain(run, wid),
            last_seq: 0,
            my_seq: 0,
            gone_since: None,
        })
    }

    /// Opens a request: checks its seal and that its counter is above the last one taken, and
    /// reads the message.
    fn open_request(&mut self, q: &Query) -> Result<(u64, IslandMsg), Refused> {
        let bytes = q
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        let s = self.secret.open(&self.request_domain, &bytes)?;
        if s.seq <= self.last_seq {
            return Err(Refused::Replayed {
                seq: s.seq,
                last: self.last_seq,
            });
        }
        let msg = IslandMsg::from_bytes(s.payload)?;
        self.last_seq = s.seq;
        Ok((s.seq, msg))
    }
}

/// Why the Zenoh worker refused a request (it answers the query with the reason).
#[derive(Debug, thiserror::Error)]
pub enum Refused {
    /// The seal does not verify, or the message is too short to hold one.
    #[error(transparent)]
    Auth(#[from] AuthError),
    /// The counter is not above the last one taken.
    #[error("counter {seq} not above {last}: a replayed request")]
    Replayed {
        /// The request's counter.
        seq: u64,
        /// The last counter taken.
        last: u64,
    },
    /// The payload is not a message.
    #[error(transparent)]
    Decode(#[from] DecodeError),
}

impl Endpoint for ZenohEndpoint {
    type Ticket = Ticket;
    const POLL: Duration = Duration::from_millis(200);
    const ANSWERS_SHUTDOWN: bool = true;
    /// Every refused request is reported: each is a request a peer of the network sent.
    const REPORTED: u64 = u64::MAX;

    fn hello(&mut self) -> Result<(), FabricError> {
        // The coordinator probes the worker's key when its token appears.
        Ok(())
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<Incoming<Ticket>>, FabricError> {
        if crate::fabric::signal::termination_requested() {
            return Err(FabricError::Terminated);
        }
        let query = match self.queryable.recv_timeout(timeout) {
            Ok(Some(q)) => q,
            Ok(None) => return Ok(None),
            Err(e) => return Err(zerr("the queryable", e)),
        };
        Ok(Some(match self.open_request(&query) {
            Ok((seq, msg)) => Incoming::Request {
                ticket: Ticket { query, seq },
                msg: Box::new(msg),
            },
            Err(why) => {
                let _ = query.reply_err(format!("refused: {why}")).wait();
                Incoming::Refused(Refusal {
                    report: format!("ridega-worker: refused a request: {why}"),
                })
            }
        }))
    }

    fn answer(&mut self, t: Ticket, reply: IslandMsg) -> Result<(), FabricError> {
        self.my_seq += 1;
        let sealed = self
            .secret
            .seal(&self.reply_domain, self.my_seq, t.seq, &reply.to_bytes());
        if let Err(e) = t.query.reply(t.query.key_expr().clone(), sealed).wait() {
            warn!(error = %e, "zenoh: could not send a reply");
        }
        drop(t);
        if reply.kind == kind::SHUTDOWN {
            // The worker stops: let the reply leave before the session closes.
            std::thread::sleep(Duration::from_millis(50));
        }
        Ok(())
    }

    fn coordinator_gone(&mut self) -> bool {
        while let Ok(Some(s)) = self.coordinator.try_recv() {
            self.gone_since = match s.kind() {
                SampleKind::Put => None,
                SampleKind::Delete => Some(Instant::now()),
            };
        }
        self.gone_since
            .is_some_and(|t| t.elapsed() > COORDINATOR_GRACE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fabric::convert::to_msg;
    use std::thread::JoinHandle;

    fn free_port() -> u16 {
        std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .expect("a free port")
    }

    #[test]
    fn zenoh_errors_are_one_line_without_source_locations() {
        let e = "Unable to connect to any of [tcp/127.0.0.1:9]!  at /root/.cargo/registry/src/x/zenoh-1.10.2/src/net/runtime/orchestrator.rs:447.";
        assert_eq!(plain(e), "Unable to connect to any of [tcp/127.0.0.1:9]!");
        let e = "[a at /x/tcp.rs:61.] at /y/unicast.rs:338.";
        assert_eq!(plain(e), "[a]");
        let e = " --> 1:1\n  |\n1 | this is not\n  | ^---\n  = expected array";
        assert_eq!(plain(e), "--> 1:1 1 | this is not | ^---");
        assert_eq!(plain("meet at noon"), "meet at noon");
    }

    /// A coordinator end over loopback TCP, offering `paper-islands.toml`.
    struct Fixture {
        cfg: ValidConfig,
        listen: String,
        secret: Secret,
        run_id: u64,
        link: ZenohLink,
    }

    impl Fixture {
        fn new() -> Fixture {
            let text = format!("{}\n", include_str!("../../../configs/paper-islands.toml"));
            let cfg = ValidConfig::from_toml_str(&text).expect("paper-islands");
            let listen = format!("tcp/127.0.0.1:{}", free_port());
            let secret = Secret::generate().expect("random");
            let run_id = 0x5eed_2014;
            let offer = RunOffer {
                run_id,
                config_hash: cfg.hash().to_string(),
                files: vec![(
                    "config.toml".into(),
                    cfg.config().to_toml().expect("toml").into_bytes(),
                )],
            };
            let link =
                ZenohLink::open(&listen, None, secret.clone(), offer).expect("coordinator session");
            Fixture {
                cfg,
                listen,
                secret,
                run_id,
                link,
            }
        }

        /// A real worker end (in a thread) joining with `secret`.
        fn worker(&self, secret: Secret) -> JoinHandle<Result<(), ServeError>> {
            let remote = Remote {
                connect: self.listen.clone(),
                secret,
                zenoh_config: None,
                slot: None,
                join_timeout: Duration::from_secs(20),
            };
            std::thread::spawn(move || serve_remote(&remote))
        }

        /// The next join or refusal the coordinator hears, within 30 s.
        fn heard(&mut self) -> Heard {
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(30) {
                let heard = self.link.receive(Duration::from_millis(200));
                if let Some(h @ (Heard::Joined { .. } | Heard::Refused { .. })) =
                    heard.expect("receive")
                {
                    return h;
                }
            }
            panic!("the coordinator heard no join within 30 s");
        }

        /// A worker of the run's secret, joined (it answered the probe) and bound to slot 0.
        fn joined_worker(&mut self) -> (u64, JoinHandle<Result<(), ServeError>>) {
            let worker = self.worker(self.secret.clone());
            let peer = match self.heard() {
                Heard::Joined { peer, .. } => peer,
                other => panic!("expected the worker to join, heard {other:?}"),
            };
            self.link.bind(peer, 0);
            (peer, worker)
        }

        fn hash(&self) -> u64 {
            u64::from_str_radix(self.cfg.hash(), 16).expect("hex")
        }

        /// Island 0's request for a 2-generation epoch.
        fn request(&self) -> IslandMsg {
            let state = self.cfg.initial_state().expect("state");
            let ids = (self.run_id, self.hash());
            to_msg(&state.islands[0], kind::EPOCH_REQUEST, ids, 0, 0, 2, &[])
        }

        /// Sends `req` to slot 0 and checks that its result comes back from there.
        fn served(&mut self, req: &IslandMsg) {
            self.link
                .send(0, req, Duration::from_secs(30))
                .expect("sent");
            match self.link.receive(Duration::from_secs(30)).expect("receive") {
                Some(Heard::Message { origin, msg }) => {
                    assert_eq!(origin, Origin::Slot(0));
                    assert_eq!(msg.kind, kind::EPOCH_RESULT);
                    assert_eq!(msg.generation, 2);
                }
                other => panic!("expected the result, heard {other:?}"),
            }
        }

        /// Shuts the worker of slot 0 down and checks that it ends cleanly.
        fn shut_down(&mut self, worker: JoinHandle<Result<(), ServeError>>) {
            let mut stop = IslandMsg::new(kind::SHUTDOWN);
            stop.run_id = self.run_id;
            stop.config_hash = self.hash();
            self.link
                .send(0, &stop, Duration::from_secs(5))
                .expect("shutdown");
            worker
                .join()
                .expect("thread")
                .expect("the worker ends cleanly");
        }
    }

    /// A worker with another secret is refused on both sides: the coordinator hears a refusal,
    /// the worker ends with exit code 2 and says why.
    #[test]
    fn zenoh_refuses_a_join_with_another_secret() {
        let mut f = Fixture::new();
        let intruder = f.worker(Secret::generate().expect("random"));
        match f.heard() {
            Heard::Refused { why, .. } => assert!(why.contains("authentication failed"), "{why}"),
            other => panic!("expected a refusal, heard {other:?}"),
        }
        let e = intruder
            .join()
            .expect("thread")
            .expect_err("the intruder is refused");
        assert!(e.to_string().contains("refused this worker"), "{e}");
        assert_eq!(e.exit_code(), 2);
    }

    /// A joined worker answers a sealed request and stops on a shutdown.
    #[test]
    fn zenoh_worker_answers_a_sealed_request_and_stops_on_shutdown() {
        let mut f = Fixture::new();
        let (_, worker) = f.joined_worker();
        f.served(&f.request());
        f.shut_down(worker);
    }

    /// A rogue session beside a joined worker: a request with a counter already used (a
    /// replay) or a tag of another secret is refused, with the reason as the error reply.
    #[test]
    fn zenoh_worker_refuses_replayed_or_forged_requests() {
        let mut f = Fixture::new();
        let (peer, worker) = f.joined_worker();
        let req = f.request();
        f.served(&req);
        let rogue = zenoh::open(
            session_config(None, "client", &[], std::slice::from_ref(&f.listen)).expect("config"),
        )
        .wait()
        .expect("rogue session");
        let ask = |payload: Vec<u8>| -> String {
            let replies = rogue
                .get(worker_key(f.run_id, peer))
                .payload(payload)
                .timeout(Duration::from_secs(10))
                .wait()
                .expect("get");
            let mut texts = Vec::new();
            while let Ok(r) = replies.recv() {
                match r.result() {
                    Ok(_) => texts.push("a real reply".to_string()),
                    Err(e) => texts.push(e.payload().try_to_string().expect("text").into_owned()),
                }
            }
            texts.join("; ")
        };
        let domain = request_domain(f.run_id, peer);
        // counter 1 was the real request's
        let replayed = ask(f.secret.seal(&domain, 1, 0, &req.to_bytes()));
        assert!(replayed.contains("replayed"), "{replayed}");
        let other = Secret::generate().expect("random");
        let forged = ask(other.seal(&domain, 99, 0, &req.to_bytes()));
        assert!(forged.contains("authentication failed"), "{forged}");
        f.shut_down(worker);
    }
}

// The coordinator's set-up of the Zenoh transport for a pool.

/// A Zenoh pool's settings: the transport a pool opens ([`crate::fabric::link::Transport`]).
#[derive(Debug, Clone)]
pub struct ZenohSetup {
    /// The coordinator's endpoint (`islands.listen`).
    pub listen: String,
    /// The endpoint local workers connect to (the listen endpoint, 0.0.0.0 as 127.0.0.1).
    pub connect: String,
    /// `islands.zenoh_config`.
    pub zenoh_config: Option<PathBuf>,
    /// The run's secret.
    pub secret: Secret,
    /// Local or external workers.
    pub spawn: crate::fabric::link::Spawn,
    /// `config.toml` and the files it names, offered to joining workers.
    pub files: Vec<(String, Vec<u8>)>,
    /// Printed on stderr once the coordinator listens (how to start external workers).
    pub hint: Option<String>,
}

impl crate::fabric::link::Transport for ZenohSetup {
    fn name(&self) -> &'static str {
        "zenoh"
    }

    fn open(
        &self,
        run: &crate::fabric::link::Opening,
    ) -> Result<crate::fabric::link::Opened, FabricError> {
        let offer = RunOffer {
            run_id: run.run_id,
            config_hash: run.config_hash.to_string(),
            files: self.files.clone(),
        };
        let link = ZenohLink::open(
            &self.listen,
            self.zenoh_config.as_deref(),
            self.secret.clone(),
            offer,
        )?;
        if let Some(h) = &self.hint {
            eprintln!("{h}");
        }
        // The secret goes in the environment, never on the command line.
        let mut args = vec!["--connect".into(), self.connect.clone().into()];
        if let Some(f) = &self.zenoh_config {
            args.extend(["--zenoh-config".into(), f.as_os_str().to_owned()]);
        }
        Ok(crate::fabric::link::Opened {
            link: Box::new(link),
            spawn: self.spawn,
            max_slots: MAX_SLOTS,
            worker: crate::fabric::link::WorkerArgs {
                args,
                env: vec![(crate::fabric::auth::SECRET_ENV, self.secret.to_hex())],
            },
        })
    }
}
