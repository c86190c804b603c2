//! The checkpoint file of a run (`checkpoint.bin`): a header, the run state (bincode) and a
//! checksum, so that a damaged, truncated or foreign file is refused with a message that says
//! what is wrong instead of resuming to a different result. An island run's state is a
//! [`RunState`], a single-population run's a [`SingleState`]; the magic says which.
//!
//! Layout (integers little-endian):
//!
//! | bytes | field |
//! |---|---|
//! | 8 | magic `RIDEGACK` (island run) or `RIDEGACS` (single population) |
//! | 4 | format version ([`FORMAT`]) |
//! | 1 + n | program version that wrote it (length n <= [`MAX_VERSION_LEN`], then UTF-8) |
//! | 16 | config hash (16 hex digits, the hash of the resolved config) |
//! | 8 | payload length p (at most [`MAX_PAYLOAD`]) |
//! | p | payload: the [`RunState`] or [`SingleState`], bincode standard configuration |
//! | 8 | checksum: 64-bit FNV-1a of every byte before it |
//!
//! The checksum is a corruption check (a flipped bit, a torn or truncated write, a file of
//! something else), not authentication: anyone can write a file that passes it. FNV-1a detects
//! every change confined to one byte (each step is a bijection of the state), so every single
//! flipped bit is refused; larger damage passes only with probability about 2^-64.
//!
//! Decoding never panics on arbitrary bytes and bounds every length before allocating: the
//! payload length is checked against the file's size and [`MAX_PAYLOAD`], and bincode decodes
//! with the same limit. A decoded state is then checked against the run's config ([`Expect`],
//! [`ExpectSingle`]): island count, indices and population sizes, chromosome bits, finite
//! objectives, the counters' consistency and the RNG positions.

use crate::error::BadInput;
use crate::search::cmaes;
use crate::search::encoding::{Chromosome, Encoding};
use crate::search::islands::{CodecError, RunState};
use crate::search::operators::Operators;
use crate::search::polish::Pattern;
use crate::search::population::{island_rng, Population, RngState};
use crate::search::run::{stop_after, StopRule};
use crate::search::score::Score;
use crate::search::single::SingleState;

/// The magic bytes of an island run's checkpoint.
pub const MAGIC: &[u8; 8] = b"RIDEGACK";
/// The magic bytes of a single-population run's checkpoint.
pub const MAGIC_SINGLE: &[u8; 8] = b"RIDEGACS";
/// The format version this build writes and reads.
pub const FORMAT: u32 = 1;
/// The longest program version string accepted in a header.
pub const MAX_VERSION_LEN: usize = 64;
/// The largest payload accepted (bytes).
pub const MAX_PAYLOAD: u64 = 1 << 30;
const HASH_LEN: usize = 16;
/// The largest checkpoint file accepted (bytes): the largest payload with the longest header.
/// A file larger than this is refused before it is read.
pub const MAX_FILE: u64 = MAX_PAYLOAD + (8 + 4 + 1 + MAX_VERSION_LEN + HASH_LEN + 8 + 8) as u64;

/// What a checkpoint must match: the run's config.
#[derive(Debug, Clone, PartialEq)]
pub struct Expect {
    /// Hash of the resolved config (16 hex digits).
    pub config_hash: String,
    /// Population size of every island, island 0 first.
    pub populations: Vec<usize>,
    /// Chromosome mask: the bits a chromosome may have.
    pub mask: u64,
}

/// What a single-population run's checkpoint must match: the run's config.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectSingle {
    /// Hash of the resolved config (16 hex digits).
    pub config_hash: String,
    /// The chromosome layout.
    pub encoding: Encoding,
    /// The population's operators (size, algorithm, constraint rule).
    pub operators: Operators,
    /// The search's stopping rule.
    pub rule: StopRule,
    /// The run's seed.
    pub seed: u64,
    /// With a polish: the most evaluations it may run.
    pub polish: Option<u64>,
}

/// Why a checkpoint is refused; the message says what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckpointError {
    /// Not a checkpoint at all (no magic).
    #[error("not a ridega checkpoint (no RIDEGACK or RIDEGACS header)")]
    NotCheckpoint,
    /// The checkpoint of the other kind of run.
    #[error("{0}")]
    Kind(String),
    /// Shorter than its header says.
    #[error("truncated: {0}")]
    Truncated(String),
    /// A format version this build does not read.
    #[error("checkpoint format version {0}, this ridega reads version {FORMAT}")]
    Format(u32),
    /// The checksum does not match: the file is damaged.
    #[error("damaged: checksum {stored:016x} stored, {computed:016x} computed")]
    Checksum {
        /// The checksum in the file.
        stored: u64,
        /// The checksum of the bytes read.
        computed: u64,
    },
    /// Written by another version of the program.
    #[error("written by ridega {0}, this is ridega {v} (resume with the version that wrote it)", v = crate::build::VERSION)]
    Version(String),
    /// Belongs to another config.
    #[error("the checkpoint belongs to config {found}, config.toml hashes to {expected}")]
    Foreign {
        /// The checkpoint's config hash.
        found: String,
        /// The config's hash.
        expected: String,
    },
    /// Passes the checksum but does not hold a valid state.
    #[error("malformed: {0}")]
    Malformed(#[from] Malformed),
}

impl BadInput for CheckpointError {
    /// A checkpoint is a file the user names (`--resume`): every refusal is bad input.
    fn is_bad_input(&self) -> bool {
        true
    }
}

/// What is wrong with a checkpoint that passes its checksum.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Malformed {
    /// The frame around the run state, or the run state as a whole.
    #[error("{0}")]
    State(String),
    /// One island of an island run.
    #[error("island {island}: {what}")]
    Island {
        /// The island.
        island: usize,
        /// What is wrong.
        what: String,
    },
    /// The polish under way of a single-population run.
    #[error("polish: {0}")]
    Polish(String),
}

/// The state of the whole run, malformed as `what` says.
fn malformed(what: impl Into<String>) -> Malformed {
    Malformed::State(what.into())
}

/// Island `i` of an island run, malformed as `what` says.
fn island(i: usize, what: impl Into<String>) -> Malformed {
    Malformed::Island {
        island: i,
        what: what.into(),
    }
}

/// The refusal of a frame or run state that is malformed as `what` says.
fn refused(what: impl Into<String>) -> CheckpointError {
    CheckpointError::Malformed(malformed(what))
}

/// A checkpoint this build cannot write.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// bincode refused the state.
    #[error(transparent)]
    Codec(#[from] CodecError),
    /// The program version, the config hash or the payload does not fit the header.
    #[error("cannot encode the checkpoint: a header field is out of range")]
    Header,
}

/// Encodes an island run's state as a checkpoint file.
pub fn encode(state: &RunState) -> Result<Vec<u8>, EncodeError> {
    encode_as(MAGIC, state, &state.config_hash)
}

/// Encodes a single-population run's state as a checkpoint file.
pub fn encode_single(state: &SingleState) -> Result<Vec<u8>, EncodeError> {
    encode_as(MAGIC_SINGLE, state, &state.config_hash)
}

fn encode_as<T: serde::Serialize>(
    magic: &[u8; 8],
    state: &T,
    hash: &str,
) -> Result<Vec<u8>, EncodeError> {
    let payload = bincode::serde::encode_to_vec(state, bincode::config::standard())
        .map_err(CodecError::Encode)?;
    let v = crate::build::VERSION.as_bytes();
    let h = hash.as_bytes();
    if v.len() > MAX_VERSION_LEN || h.len() != HASH_LEN || payload.len() as u64 > MAX_PAYLOAD {
        return Err(EncodeError::Header);
    }
    Ok(frame_as(magic, v, h, &payload))
}

/// The framing of an island run's payload (header and checksum); `pub` for tests of the
/// decoder.
#[doc(hidden)]
pub fn frame(version: &[u8], hash: &[u8], payload: &[u8]) -> Vec<u8> {
    frame_as(MAGIC, version, hash, payload)
}

/// The framing around a payload under a magic; `pub` for tests of the decoder.
#[doc(hidden)]
pub fn frame_as(magic: &[u8; 8], version: &[u8], hash: &[u8], payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + 64);
    out.extend_from_slice(magic);
    out.extend_from_slice(&FORMAT.to_le_bytes());
    out.push(version.len() as u8);
    out.extend_from_slice(version);
    out.extend_from_slice(hash);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    let mut f = crate::hash::Fnv1a::default();
    f.eat(&out);
    out.extend_from_slice(&f.finish().to_le_bytes());
    out
}

/// A bounded reader over the header.
struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], CheckpointError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        match end {
            Some(e) => {
                let s = &self.b[self.at..e];
                self.at = e;
                Ok(s)
            }
            None => Err(CheckpointError::Truncated(format!(
                "{} bytes end inside the {what}",
                self.b.len()
            ))),
        }
    }

    fn u32(&mut self, what: &str) -> Result<u32, CheckpointError> {
        let s = self.take(4, what)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }

    fn u64(&mut self, what: &str) -> Result<u64, CheckpointError> {
        let s = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_le_bytes(a))
    }
}

/// Decodes and checks an island run's checkpoint file against the run's config.
pub fn decode(bytes: &[u8], expect: &Expect) -> Result<RunState, CheckpointError> {
    let (state, hash): (RunState, &str) = unframe(bytes, MAGIC, &expect.config_hash)?;
    if state.config_hash != hash {
        return Err(malformed(format!(
            "the run state names config {}, the header {hash}",
            state.config_hash
        ))
        .into());
    }
    check(&state, expect)?;
    Ok(state)
}

/// Decodes and checks a single-population run's checkpoint file against the run's config.
pub fn decode_single(bytes: &[u8], expect: &ExpectSingle) -> Result<SingleState, CheckpointError> {
    let (state, hash): (SingleState, &str) = unframe(bytes, MAGIC_SINGLE, &expect.config_hash)?;
    if state.config_hash != hash {
        return Err(malformed(format!(
            "the run state names config {}, the header {hash}",
            state.config_hash
        ))
        .into());
    }
    check_single(&state, expect)?;
    Ok(state)
}

/// Checks the frame (magic, format, version, config hash, lengths, checksum) and decodes the
/// payload; returns it with the header's config hash.
fn unframe<'a, T: serde::de::DeserializeOwned>(
    bytes: &'a [u8],
    magic: &[u8; 8],
    config_hash: &str,
) -> Result<(T, &'a str), CheckpointError> {
    let head = bytes.get(..MAGIC.len());
    if head != Some(magic.as_slice()) {
        let other = if magic == MAGIC { MAGIC_SINGLE } else { MAGIC };
        return Err(if head == Some(other.as_slice()) {
            CheckpointError::Kind(if magic == MAGIC {
                "the checkpoint of a single-population run, the config has [islands]".into()
            } else {
                "the checkpoint of an island run, the config has no [islands]".into()
            })
        } else {
            CheckpointError::NotCheckpoint
        });
    }
    let mut c = Cursor {
        b: bytes,
        at: MAGIC.len(),
    };
    let format = c.u32("format version")?;
    if format != FORMAT {
        return Err(CheckpointError::Format(format));
    }
    let vlen = c.take(1, "program version")?[0] as usize;
    if vlen > MAX_VERSION_LEN {
        return Err(refused(format!(
            "program version of {vlen} bytes (at most {MAX_VERSION_LEN})"
        )));
    }
    let version = c.take(vlen, "program version")?;
    let hash = c.take(HASH_LEN, "config hash")?;
    let plen = c.u64("payload length")?;
    let rest = (bytes.len() - c.at) as u64;
    if plen > MAX_PAYLOAD {
        return Err(refused(format!(
            "payload of {plen} bytes announced (at most {MAX_PAYLOAD})"
        )));
    }
    if rest < plen + 8 {
        return Err(CheckpointError::Truncated(format!(
            "{} bytes, the header announces {}",
            bytes.len(),
            c.at as u64 + plen + 8
        )));
    }
    if rest > plen + 8 {
        return Err(refused(format!(
            "{} bytes after the checksum",
            rest - plen - 8
        )));
    }
    let payload = c.take(plen as usize, "payload")?;
    let body_end = c.at;
    let stored = c.u64("checksum")?;
    let mut f = crate::hash::Fnv1a::default();
    f.eat(&bytes[..body_end]);
    if f.finish() != stored {
        return Err(CheckpointError::Checksum {
            stored,
            computed: f.finish(),
        });
    }
    let version =
        std::str::from_utf8(version).map_err(|_| refused("program version is not UTF-8"))?;
    if version != crate::build::VERSION {
        return Err(CheckpointError::Version(version.to_string()));
    }
    let hash = std::str::from_utf8(hash)
        .ok()
        .filter(|h| h.bytes().all(|b| b.is_ascii_hexdigit()))
        .ok_or_else(|| refused("config hash is not 16 hex digits"))?;
    if hash != config_hash {
        return Err(CheckpointError::Foreign {
            found: hash.to_string(),
            expected: config_hash.to_string(),
        });
    }
    let cfg = bincode::config::standard().with_limit::<{ MAX_PAYLOAD as usize }>();
    let (state, used): (T, usize) = bincode::serde::decode_from_slice(payload, cfg)
        .map_err(|e| refused(format!("run state: {e}")))?;
    if used != payload.len() {
        return Err(refused(format!(
            "{} bytes after the run state",
            payload.len() - used
        )));
    }
    Ok((state, hash))
}

/// The invariants of a state between epochs, against the run's config.
pub fn check(s: &RunState, e: &Expect) -> Result<(), Malformed> {
    let n = e.populations.len();
    if s.islands.len() != n {
        return Err(malformed(format!(
            "{} islands, the config has {n}",
            s.islands.len()
        )));
    }
    let generation = s.islands.first().map(|i| i.generation).unwrap_or(0);
    for (i, (isl, &pop)) in s.islands.iter().zip(&e.populations).enumerate() {
        check_island(isl, i, pop, s.epoch, generation, e.mask)?;
    }
    check_rows(s, e.mask, n, generation)
}

/// Island `i` of a state after `epoch` epochs, against its population `pop`, island 0's
/// generation and the chromosome mask.
fn check_island(
    isl: &Population,
    i: usize,
    pop: usize,
    epoch: u32,
    generation: u64,
    mask: u64,
) -> Result<(), Malformed> {
    let in_mask = |c: u64| c & !mask == 0;
    if isl.index != i {
        return Err(island(i, format!("stored as island {}", isl.index)));
    }
    if isl.members.len() != pop {
        return Err(island(
            i,
            format!("{} members, the config says {pop}", isl.members.len()),
        ));
    }
    let want = if epoch == 0 { 0 } else { pop };
    if isl.objectives.len() != want {
        return Err(island(
            i,
            format!(
                "{} objectives after epoch {epoch}, expected {want}",
                isl.objectives.len(),
            ),
        ));
    }
    if let Some(m) = isl.members.iter().find(|&&m| !in_mask(m)) {
        return Err(island(
            i,
            format!("member {m:#x} has bits outside the chromosome"),
        ));
    }
    // +inf: a design whose evaluation is not a number (infinite objective, infeasible).
    if let Some(v) = isl
        .objectives
        .iter()
        .find(|v| !(v.is_finite() || **v == f64::INFINITY))
    {
        return Err(island(i, format!("objective {v} is not finite or +inf")));
    }
    if !in_mask(isl.best.0) {
        return Err(island(
            i,
            format!("best {:#x} has bits outside the chromosome", isl.best.0),
        ));
    }
    if !(isl.best.1.is_finite() || isl.best.1 == f64::INFINITY) {
        return Err(island(i, format!("best objective {}", isl.best.1)));
    }
    if isl.generation != generation {
        return Err(island(
            i,
            format!("at generation {}, island 0 at {generation}", isl.generation),
        ));
    }
    if epoch == 0 && (isl.generation != 0 || isl.evaluations != 0) {
        return Err(island(i, "counters set before the first epoch"));
    }
    check_island_state(isl)
}

/// An island's violations, its algorithm state and its RNG position.
fn check_island_state(isl: &Population) -> Result<(), Malformed> {
    if !(isl.violations.is_empty() || isl.violations.len() == isl.objectives.len()) {
        return Err(island(
            isl.index,
            format!(
                "{} violations for {} objectives",
                isl.violations.len(),
                isl.objectives.len()
            ),
        ));
    }
    if let Some(v) = isl.violations.iter().find(|v| v.is_nan() || **v < 0.0) {
        return Err(island(
            isl.index,
            format!("violation {v} is not a value >= 0"),
        ));
    }
    if isl.best_violation.is_nan() || isl.best_violation < 0.0 {
        return Err(island(
            isl.index,
            format!("best violation {}", isl.best_violation),
        ));
    }
    if !isl.strategy.is_empty()
        && !cmaes::variables(isl.strategy.len())
            .is_some_and(|n| cmaes::well_formed(&isl.strategy, n))
    {
        return Err(island(
            isl.index,
            format!("a malformed CMA-ES state of {} numbers", isl.strategy.len()),
        ));
    }
    if isl.rng.word_pos >> 68 != 0 {
        return Err(island(
            isl.index,
            format!("RNG word position {} out of range", isl.rng.word_pos),
        ));
    }
    Ok(())
}

/// The run's rows (statistics, epochs, migrations) and its stop against its epoch count.
fn check_rows(s: &RunState, mask: u64, n: usize, generation: u64) -> Result<(), Malformed> {
    let in_mask = |c: u64| c & !mask == 0;
    let rows = if s.epoch == 0 {
        0
    } else {
        generation
            .checked_add(1)
            .ok_or_else(|| malformed("generation out of range"))?
    };
    if s.history.len() as u64 != rows {
        return Err(malformed(format!(
            "{} statistics rows at generation {generation}, expected {rows}",
            s.history.len()
        )));
    }
    if let Some(h) = s.history.iter().find(|h| !in_mask(h.best_so_far)) {
        return Err(malformed(format!(
            "generation {}: best so far has bits outside the chromosome",
            h.generation
        )));
    }
    if s.epochs.len() as u64 != u64::from(s.epoch) * n as u64 {
        return Err(malformed(format!(
            "{} epoch rows after {} epochs of {n} islands",
            s.epochs.len(),
            s.epoch
        )));
    }
    if let Some(r) = s
        .epochs
        .iter()
        .find(|r| r.island >= n || r.epoch >= s.epoch)
    {
        return Err(malformed(format!(
            "epoch row of island {} epoch {}",
            r.island, r.epoch
        )));
    }
    if let Some(r) = s
        .migrations
        .iter()
        .find(|r| r.from >= n || r.to >= n || r.epoch >= s.epoch || !in_mask(r.chromosome))
    {
        return Err(malformed(format!(
            "migration row {} -> {} epoch {} chromosome {:#x}",
            r.from, r.to, r.epoch, r.chromosome
        )));
    }
    if s.stop.is_some() && s.epoch == 0 {
        return Err(malformed("stopped before the first epoch"));
    }
    Ok(())
}

/// The invariants of a single-population state between two steps, against the run's config:
/// every member, objective and violation is the cached score of its chromosome, the counters
/// agree with the cache and the statistics, the stop reason is the stop rule's on the
/// statistics, the RNG is the run's stream, the algorithm's state fits, and a polish is one of
/// this run's.
pub fn check_single(s: &SingleState, e: &ExpectSingle) -> Result<(), Malformed> {
    let p = &s.population;
    let n = e.operators.common.population;
    if p.index != 0 {
        return Err(malformed(format!(
            "population stored as island {}",
            p.index
        )));
    }
    if s.history.is_empty() {
        return Err(malformed("no generation evaluated"));
    }
    if p.members.len() != n || p.objectives.len() != n {
        return Err(malformed(format!(
            "{} members and {} objectives, the config says ga.population = {n}",
            p.members.len(),
            p.objectives.len()
        )));
    }
    check_scores(s, e)?;
    check_counters(s, e.encoding.mask())?;
    check_stream(s, e)?;
    if let Some(q) = &s.polish {
        let Some(ceiling) = e.polish.filter(|_| s.stop.is_some()) else {
            return Err(malformed("a polish the run does not have (yet)"));
        };
        check_polish(q, &e.encoding, ceiling)?;
    }
    Ok(())
}

/// Whether two numbers are the same bits.
fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits()
}

/// The cache's designs fit the chromosome, and every member's and the best design's score is
/// its design's cached one.
fn check_scores(s: &SingleState, e: &ExpectSingle) -> Result<(), Malformed> {
    let mask = e.encoding.mask();
    let p = &s.population;
    let n = p.members.len();
    let tracks = e.operators.common.constraints.tracks_violation();
    if let Some(c) = s.cache.keys().find(|&&c| c & !mask != 0) {
        return Err(malformed(format!(
            "cached design {c:#x} has bits outside the chromosome"
        )));
    }
    let cached = |c: Chromosome| -> Result<Score, Malformed> {
        s.cache
            .get(&c)
            .copied()
            .ok_or_else(|| malformed(format!("design {c:#x} is not in the cache")))
    };
    if (tracks && p.violations.len() != n) || (!tracks && !p.violations.is_empty()) {
        return Err(malformed(format!(
            "{} violations for {n} members under ga.constraints = \"{}\"",
            p.violations.len(),
            if tracks { "feasibility" } else { "penalty" }
        )));
    }
    for (i, &m) in p.members.iter().enumerate() {
        let c = cached(m)?;
        let v = p.violations.get(i).copied().unwrap_or(c.violation);
        if !same(c.value, p.objectives[i]) || !same(c.violation, v) {
            return Err(malformed(format!(
                "member {i}: its score is not its design's"
            )));
        }
    }
    let best = cached(p.best.0)?;
    let best_violation = if tracks { best.violation } else { 0.0 };
    if !same(best.value, p.best.1) || !same(best_violation, p.best_violation) {
        return Err(malformed("the best design's score is not its design's"));
    }
    Ok(())
}

/// The evaluation count against the cache, the statistics rows against the generation and
/// the population.
fn check_counters(s: &SingleState, mask: u64) -> Result<(), Malformed> {
    let p = &s.population;
    if p.evaluations != s.cache.len() as u64 {
        return Err(malformed(format!(
            "{} evaluations, {} designs cached",
            p.evaluations,
            s.cache.len()
        )));
    }
    if p.generation + 1 != s.history.len() as u64 {
        return Err(malformed(format!(
            "{} statistics rows at generation {}",
            s.history.len(),
            p.generation
        )));
    }
    if let Some((i, _)) = s
        .history
        .iter()
        .enumerate()
        .find(|(i, h)| h.generation != *i || h.best_so_far & !mask != 0)
    {
        return Err(malformed(format!("statistics row {i} is malformed")));
    }
    let last = &s.history[s.history.len() - 1];
    if last.evaluations != p.evaluations
        || last.best_so_far != p.best.0
        || !same(last.best_so_far_objective, p.best.1)
    {
        return Err(malformed("the last statistics row is not the population's"));
    }
    Ok(())
}

/// The RNG is the run's stream, the algorithm's state is one its strategy writes, and the stop
/// reason is the stop rule's.
fn check_stream(s: &SingleState, e: &ExpectSingle) -> Result<(), Malformed> {
    let p = &s.population;
    let stream = RngState::of(&island_rng(e.seed, 0));
    if p.rng.seed != stream.seed || p.rng.stream != 0 || p.rng.word_pos >> 68 != 0 {
        return Err(malformed("the RNG is not the run's stream"));
    }
    let strategy = e.operators.strategy();
    if !strategy.state_fits(p, e.encoding.fields().len()) {
        return Err(malformed(format!(
            "a state of {} numbers for ga.algorithm = \"{}\" at generation {}",
            p.strategy.len(),
            strategy.name(),
            p.generation
        )));
    }
    let want = stop_after(&s.history, &e.rule, p, &e.encoding, &e.operators);
    if s.stop != want {
        return Err(malformed(format!(
            "stop reason {:?}, the stop rule gives {want:?}",
            s.stop
        )));
    }
    Ok(())
}

/// A polish under way: its counters against its cache, its centre, its level.
fn check_polish(q: &Pattern, enc: &Encoding, ceiling: u64) -> Result<(), Malformed> {
    let mask = enc.mask();
    let top = enc.fields().iter().map(|f| f.bits).max().unwrap_or(1);
    if q.cache.keys().any(|&c| c & !mask != 0) || q.centre & !mask != 0 {
        return Err(Malformed::Polish(
            "a design has bits outside the chromosome".into(),
        ));
    }
    let centre: Option<&Score> = q.cache.get(&q.centre);
    if !centre.is_some_and(|c| same(c.value, q.best.value) && same(c.violation, q.best.violation)) {
        return Err(Malformed::Polish(
            "the centre's score is not its design's".into(),
        ));
    }
    if q.cache.len() as u64 != q.evaluations + 1
        || q.evaluations > ceiling
        || u64::from(q.moves) > q.evaluations
        || q.level >= top
    {
        return Err(Malformed::Polish(format!(
            "{} evaluations, {} cached, {} moves, level {}",
            q.evaluations,
            q.cache.len(),
            q.moves,
            q.level
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::search::encoding::Field;
    use crate::search::ga::Selection;
    use crate::search::islands::{drive, Archipelago, InProcess};
    use crate::search::operators::Algorithm;
    use crate::search::params::Common;
    use crate::search::problem::Problem;
    use crate::search::run::StopReason;
    use crate::search::score::Score;
    use crate::search::topology::{Emigrants, Replacement, Topology, TopologyName};
    use proptest::prelude::*;
    use std::sync::OnceLock;

    struct Bowl;
    impl Problem for Bowl {
        fn objective(&self, x: &[f64]) -> f64 {
            1.0 + x.iter().map(|v| (v - 0.3).powi(2)).sum::<f64>()
        }
    }

    /// A real run's states: after epoch 0 (fresh), 1 (mid-run) and the last (stopped).
    fn states() -> &'static (Expect, Vec<RunState>) {
        static S: OnceLock<(Expect, Vec<RunState>)> = OnceLock::new();
        S.get_or_init(|| {
            // Three islands (8, 8, 6 members), epochs of 4, 12 generations, ring, 2 migrants.
            let ops = |population| Operators {
                common: Common {
                    population,
                    ..Common::paper()
                },
                ..Operators::paper()
            };
            let plan = Archipelago {
                seed: 1,
                operators: vec![ops(8), ops(8), ops(6)],
                stop: StopRule {
                    tolerance: 1e-3,
                    window: 0,
                    max_generations: 12,
                    max_evaluations: 0,
                    tol_x: 0.0,
                    stagnation: 0,
                },
                interval: 4,
                migrants: 2,
                topology: Topology::Named(TopologyName::Ring),
                emigrants: Emigrants::Best,
                replacement: Replacement::WorstIfBetter,
            };
            let hash = "00000000deadbeef".to_string();
            let enc = Encoding::new(vec![
                Field::new("a", -1.0, 1.0, 1e-3),
                Field::new("b", -1.0, 1.0, 1e-3),
            ])
            .unwrap();
            let mut st = RunState::new(&plan, &enc, hash.clone());
            let mut out = vec![st.clone()];
            let mut ex = InProcess {
                problem: &Bowl,
                encoding: &enc,
                operators: plan.operators.clone(),
            };
            drive(&plan, &enc, &mut st, &mut ex, |s| out.push(s.clone())).unwrap();
            let expect = Expect {
                config_hash: hash,
                populations: st.islands.iter().map(|i| i.members.len()).collect(),
                mask: enc.mask(),
            };
            (expect, out)
        })
    }

    fn bytes(i: usize) -> Vec<u8> {
        encode(&states().1[i]).unwrap()
    }

    #[test]
    fn every_state_of_a_real_run_round_trips_exactly() {
        let (e, all) = states();
        assert!(all.len() >= 4 && all.last().unwrap().stop.is_some());
        for s in all {
            let b = encode(s).unwrap();
            assert_eq!(&decode(&b, e).unwrap(), s);
        }
    }

    #[test]
    fn each_kind_of_damage_is_named() {
        let (e, _) = states();
        let good = bytes(1);
        let mut flipped = good.clone();
        flipped[good.len() / 2] ^= 0x10;
        assert!(matches!(
            decode(&flipped, e),
            Err(CheckpointError::Checksum { .. })
        ));
        assert!(matches!(
            decode(&good[..good.len() - 1], e),
            Err(CheckpointError::Truncated(_))
        ));
        assert!(matches!(
            decode(&good[..20], e),
            Err(CheckpointError::Truncated(_))
        ));
        assert_eq!(decode(b"hello", e), Err(CheckpointError::NotCheckpoint));
        let foreign = Expect {
            config_hash: "0123456789abcdef".into(),
            ..e.clone()
        };
        let err = decode(&good, &foreign).unwrap_err();
        assert!(err.to_string().contains("belongs to config"), "{err}");
        let s = &states().1[1];
        let payload = bincode::serde::encode_to_vec(s, bincode::config::standard()).unwrap();
        let old = frame(b"0.0.1", s.config_hash.as_bytes(), &payload);
        assert_eq!(
            decode(&old, e),
            Err(CheckpointError::Version("0.0.1".into()))
        );
        let mut v2 = good.clone();
        v2[8] = 2;
        assert_eq!(decode(&v2, e), Err(CheckpointError::Format(2)));
        // A huge announced payload is refused before anything is allocated.
        let mut huge = good.clone();
        let at = 8 + 4 + 1 + crate::build::VERSION.len() + 16;
        huge[at..at + 8].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(matches!(
            decode(&huge, e),
            Err(CheckpointError::Malformed(_))
        ));
    }

    /// The invariants, written out independently of [`check`].
    fn well_formed(s: &RunState, e: &Expect) -> bool {
        let n = e.populations.len();
        let ok_bits = |c: u64| c | e.mask == e.mask;
        let first = s.epoch == 0;
        let g = s.islands.first().map_or(0, |i| i.generation);
        s.islands.len() == n
            && s.islands.iter().enumerate().all(|(i, x)| {
                x.index == i
                    && x.members.len() == e.populations[i]
                    && x.objectives.len() == if first { 0 } else { x.members.len() }
                    && x.members.iter().all(|&m| ok_bits(m))
                    && x.objectives
                        .iter()
                        .all(|v| v.is_finite() || *v == f64::INFINITY)
                    && ok_bits(x.best.0)
                    && (x.best.1.is_finite() || x.best.1 == f64::INFINITY)
                    && x.generation == g
                    && (!first || x.generation == 0 && x.evaluations == 0)
                    && x.rng.word_pos < 1u128 << 68
            })
            && s.history.len() as u128 == if first { 0 } else { u128::from(g) + 1 }
            && s.history.iter().all(|h| ok_bits(h.best_so_far))
            && s.epochs.len() as u128 == u128::from(s.epoch) * n as u128
            && s.epochs.iter().all(|r| r.island < n && r.epoch < s.epoch)
            && s.migrations
                .iter()
                .all(|r| r.from < n && r.to < n && r.epoch < s.epoch && ok_bits(r.chromosome))
            && !(first && s.stop.is_some())
    }

    /// Sets one field of a state to a (mostly) random value.
    fn mutate(s: &mut RunState, kind: u8, i: usize, v: u64, x: f64) {
        let n = s.islands.len();
        let isl = &mut s.islands[i % n];
        let m = isl.members.len();
        match kind % 22 {
            0 => s.epoch = v as u32,
            1 => isl.index = v as usize % 8,
            2 => isl.members[i % m] = v,
            3 => isl.members[i % m] = v & 0xff,
            4 => {
                isl.members.pop();
            }
            5 => isl.members.push(v & 0xff),
            6 if !isl.objectives.is_empty() => {
                let k = i % isl.objectives.len();
                isl.objectives[k] = x;
            }
            7 => isl.objectives.push(x),
            8 => isl.best = (v, x),
            9 => isl.best.1 = x,
            10 => isl.generation = v % 64,
            11 => isl.evaluations = v,
            12 => isl.rng.word_pos = u128::from(v) << (i % 72),
            13 => isl.rng.stream = v,
            14 => {
                s.islands.pop();
            }
            15 => {
                let c = s.islands[i % n].clone();
                s.islands.push(c);
            }
            16 => {
                s.history.pop();
            }
            17 if !s.history.is_empty() => {
                let k = i % s.history.len();
                s.history[k].best_so_far = v;
            }
            18 if !s.epochs.is_empty() => {
                let k = i % s.epochs.len();
                s.epochs[k].island = v as usize % 8;
            }
            19 if !s.migrations.is_empty() => {
                let k = i % s.migrations.len();
                s.migrations[k].to = v as usize % 8;
                s.migrations[k].chromosome = v >> (i % 64);
            }
            20 => s.stop = Some(StopReason::MaxGenerations),
            21 => s.epochs.push(s.epochs.first().cloned().unwrap_or_else(|| {
                crate::search::islands::EpochRow {
                    epoch: 0,
                    island: 0,
                    generation: 0,
                    best: x,
                    mean: x,
                    digest: String::new(),
                }
            })),
            _ => {}
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        #[test]
        fn a_flipped_bit_anywhere_is_refused(which in 0usize..4, at in any::<prop::sample::Index>(), bit in 0u8..8) {
            let (e, all) = states();
            let mut b = bytes(which.min(all.len() - 1));
            let k = at.index(b.len());
            b[k] ^= 1 << bit;
            prop_assert!(decode(&b, e).is_err());
        }

        #[test]
        fn a_truncated_file_is_refused(which in 0usize..4, at in any::<prop::sample::Index>()) {
            let (e, all) = states();
            let b = bytes(which.min(all.len() - 1));
            let k = at.index(b.len());
            prop_assert!(decode(&b[..k], e).is_err());
        }

        #[test]
        fn garbage_is_refused_without_a_panic(
            raw in prop::collection::vec(any::<u8>(), 0..600),
            with_header in any::<bool>(),
        ) {
            let (e, _) = states();
            let b = if with_header {
                // A valid frame around random bytes: only the payload decoder stands guard.
                frame(crate::build::VERSION.as_bytes(), e.config_hash.as_bytes(), &raw)
            } else {
                raw
            };
            if let Ok(s) = decode(&b, e) {
                prop_assert!(well_formed(&s, e));
                prop_assert_eq!(encode(&s).unwrap(), b);
            }
        }

        #[test]
        fn a_random_field_value_is_accepted_only_when_well_formed(
            which in 0usize..4,
            muts in prop::collection::vec((any::<u8>(), any::<usize>(), any::<u64>(), any::<f64>()), 1..4),
        ) {
            let (e, all) = states();
            let mut s = all[which.min(all.len() - 1)].clone();
            for (kind, i, v, x) in muts {
                if s.islands.is_empty() {
                    break;
                }
                mutate(&mut s, kind, i, v, x);
            }
            let b = encode(&s).unwrap();
            match decode(&b, e) {
                Ok(d) => {
                    prop_assert!(well_formed(&s, e), "accepted a malformed state");
                    prop_assert_eq!(encode(&d).unwrap(), b);
                }
                Err(err) => prop_assert!(!well_formed(&s, e), "refused a valid state: {}", err),
            }
        }
    }

    /// Every state between two steps of real single-population runs (GA under penalty,
    /// CMA-ES under feasibility, DE, each with the polish), with what they must match.
    fn single_states() -> &'static Vec<(ExpectSingle, Vec<SingleState>)> {
        use crate::search::score::Constraints;
        static S: OnceLock<Vec<(ExpectSingle, Vec<SingleState>)>> = OnceLock::new();
        S.get_or_init(|| {
            let enc = Encoding::new(vec![
                Field::new("a", -1.0, 1.0, 1e-3),
                Field::new("b", -1.0, 1.0, 1e-3),
            ])
            .unwrap();
            let rule = StopRule {
                tolerance: 1e-3,
                window: 0,
                max_generations: 8,
                max_evaluations: 0,
                tol_x: 0.0,
                stagnation: 0,
            };
            // The algorithms' own stops too: CMA-ES by its step size, DE by its spread.
            let converging = StopRule {
                max_generations: 1000,
                tol_x: 1.0,
                stagnation: 200,
                ..rule
            };
            let runs = [
                (Algorithm::Ga, Constraints::Penalty, rule),
                (Algorithm::Cmaes, Constraints::Feasibility, rule),
                (Algorithm::De, Constraints::Penalty, rule),
                (Algorithm::Cmaes, Constraints::Feasibility, converging),
                (Algorithm::De, Constraints::Feasibility, converging),
            ];
            runs.iter()
                .map(|&(algorithm, constraints, rule)| {
                    let mut ops = Operators {
                        common: Common {
                            population: 8,
                            constraints,
                            ..Common::paper()
                        },
                        algorithm,
                        ..Operators::paper()
                    };
                    ops.ga.selection = Selection::Tournament;
                    let e = ExpectSingle {
                        config_hash: "00000000deadbeef".into(),
                        encoding: enc.clone(),
                        operators: ops,
                        rule,
                        seed: 3,
                        polish: Some(40),
                    };
                    let mut s = SingleState::new(&enc, &ops, 3, e.config_hash.clone());
                    let budget = |_: u64| 40u64;
                    let polish = Some((constraints, &budget as &dyn Fn(u64) -> u64));
                    let mut all = Vec::new();
                    while !s.finished(true) {
                        s.step(&Bowl, &enc, &ops, &rule, polish);
                        all.push(s.clone());
                    }
                    (e, all)
                })
                .collect()
        })
    }

    /// The runs with the algorithms' own stops end by them, long before their cap.
    #[test]
    fn the_converging_runs_stop_by_their_own_tests() {
        let ends: Vec<(Option<StopReason>, usize)> = single_states()[3..]
            .iter()
            .map(|(_, all)| {
                let s = all.last().unwrap();
                (s.stop, s.history.len())
            })
            .collect();
        assert_eq!(ends[0].0, Some(StopReason::StepSize), "{ends:?}");
        assert_eq!(ends[1].0, Some(StopReason::Spread), "{ends:?}");
        assert!(ends.iter().all(|&(_, g)| g < 300), "{ends:?}");
    }

    #[test]
    fn every_single_population_state_round_trips_and_resumes_to_the_same_end() {
        for (e, all) in single_states() {
            assert!(all.len() > 12 && all.last().unwrap().polished().is_some());
            for (k, s) in all.iter().enumerate() {
                let b = encode_single(s).unwrap();
                let mut d = decode_single(&b, e).unwrap();
                assert_eq!(&d, s);
                // The same state encodes to the same bytes (the cache is written sorted).
                assert_eq!(encode_single(&d).unwrap(), b);
                // Continued from the decoded state, the run ends where it ended.
                let budget = |_: u64| 40u64;
                let polish = Some((
                    e.operators.common.constraints,
                    &budget as &dyn Fn(u64) -> u64,
                ));
                while !d.finished(true) {
                    d.step(&Bowl, &e.encoding, &e.operators, &e.rule, polish);
                }
                assert_eq!(&d, all.last().unwrap(), "resumed after step {k}");
            }
        }
    }

    #[test]
    fn a_single_population_checkpoint_is_not_an_island_one_nor_of_another_config() {
        let (e, all) = &single_states()[0];
        let b = encode_single(&all[3]).unwrap();
        let (ie, _) = states();
        assert!(matches!(decode(&b, ie), Err(CheckpointError::Kind(_))));
        assert!(matches!(
            decode_single(&bytes(1), e),
            Err(CheckpointError::Kind(_))
        ));
        let other = ExpectSingle {
            config_hash: "0123456789abcdef".into(),
            ..e.clone()
        };
        assert!(matches!(
            decode_single(&b, &other),
            Err(CheckpointError::Foreign { .. })
        ));
        // A state changed behind the checksum is refused by the checks.
        let mut s = all[3].clone();
        s.population.objectives[0] += 1.0;
        assert!(decode_single(&encode_single(&s).unwrap(), e).is_err());
        let mut s = all[3].clone();
        s.stop = Some(StopReason::Converged);
        assert!(decode_single(&encode_single(&s).unwrap(), e).is_err());
        let mut s = all[3].clone();
        s.cache.insert(e.encoding.mask() + 1, Score::of(1.0));
        assert!(decode_single(&encode_single(&s).unwrap(), e).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        #[test]
        fn a_single_population_checkpoint_with_a_flipped_bit_or_cut_short_is_refused(
            run in 0usize..3,
            which in any::<prop::sample::Index>(),
            at in any::<prop::sample::Index>(),
            bit in 0u8..8,
        ) {
            let (e, all) = &single_states()[run];
            let b = encode_single(&all[which.index(all.len())]).unwrap();
            let k = at.index(b.len());
            let mut flipped = b.clone();
            flipped[k] ^= 1 << bit;
            prop_assert!(decode_single(&flipped, e).is_err());
            prop_assert!(decode_single(&b[..k], e).is_err());
        }

        #[test]
        fn single_population_garbage_is_refused_without_a_panic(
            raw in prop::collection::vec(any::<u8>(), 0..600),
        ) {
            let (e, _) = &single_states()[1];
            let b = frame_as(MAGIC_SINGLE, crate::build::VERSION.as_bytes(), e.config_hash.as_bytes(), &raw);
            if let Ok(s) = decode_single(&b, e) {
                prop_assert_eq!(encode_single(&s).unwrap(), b);
            }
        }
    }
}
