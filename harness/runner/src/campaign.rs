//! Monte-Carlo campaigns (`hil campaign`): every input (a scenario, or a
//! vector whose metadata carries its scenario) generated in memory at each
//! seed of a range, run under simavr one simulator per thread, each run
//! checked bit for bit against the reference and against its scenario's
//! accuracy envelope as `hil run` checks a vector, and the accuracy metrics
//! aggregated per input (mean, σ, percentiles, worst seed).
//!
//! Results do not depend on the thread count: runs are independent and
//! deterministic, and they are put back in job order (input, then seed)
//! before anything is aggregated. A campaign splits into shards (`--shard
//! k/N` takes every N-th job from the k-th); [`merge`] joins the shards'
//! files into the one the whole campaign would have written, byte for byte.
//! Nothing timed goes into a [`Campaign`] (wall times are the caller's).

use crate::accuracy::{envelope, AccuracyReport, Envelope, Truth};
use crate::run::{run, RunConfig, RunOutput};
use crate::source::SampleSource;
use crate::vector::VectorSource;
use crate::verdict::{self, Finding, Verdict};
use poda_vectors::expect::Expect;
use poda_vectors::scenario::Scenario;
use poda_vectors::TruthSample;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The version of the campaign file's layout.
pub const FORMAT: u32 = 1;
/// The campaign file in a campaign's directory.
pub const FILE: &str = "campaign.json";

/// Why a campaign (or a merge) could not run.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    #[error("{input}: {message}")]
    Input { input: String, message: String },
    #[error("--seeds {spec:?}: {message}")]
    Seeds { spec: String, message: String },
    #[error("--shard {spec:?}: {message}")]
    Shard { spec: String, message: String },
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("cannot merge: {0}")]
    Merge(String),
    #[error("a campaign worker thread panicked")]
    Panicked,
}

fn input_err(input: &str, message: impl std::fmt::Display) -> CampaignError {
    CampaignError::Input { input: input.to_string(), message: message.to_string() }
}

/// An inclusive range of seeds, `A..B` (or one seed, `A`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Seeds {
    pub first: u64,
    pub last: u64,
}

impl Seeds {
    /// The most seeds one campaign takes.
    pub const MAX: u64 = 1_000_000;

    pub fn parse(spec: &str) -> Result<Self, CampaignError> {
        let bad = |message: &str| CampaignError::Seeds { spec: spec.to_string(), message: message.to_string() };
        let num =
            |s: &str| s.trim().parse::<u64>().map_err(|_| bad(&format!("{:?} is not a seed (0 or more)", s.trim())));
        let (first, last) = match spec.split_once("..") {
            Some((a, b)) => (num(a)?, num(b.strip_prefix('=').unwrap_or(b))?),
            None => {
                let a = num(spec)?;
                (a, a)
            }
        };
        if last < first {
            return Err(bad("the range is empty (expected FIRST..LAST, both included, FIRST <= LAST)"));
        }
        if last - first >= Self::MAX {
            return Err(bad(&format!("more than {} seeds", Self::MAX)));
        }
        Ok(Seeds { first, last })
    }

    /// How many seeds (at least 1).
    pub fn count(&self) -> u64 {
        self.last - self.first + 1
    }

    pub fn iter(&self) -> impl Iterator<Item = u64> {
        self.first..=self.last
    }
}

impl std::fmt::Display for Seeds {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}..{}", self.first, self.last)
    }
}

/// One slice of a campaign: shard `k` of `n` (1-based) takes the jobs
/// `k-1`, `k-1+n`, `k-1+2n`, ... (so every shard gets every input).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub k: u32,
    pub n: u32,
}

impl Shard {
    pub fn parse(spec: &str) -> Result<Self, CampaignError> {
        let bad = |message: &str| CampaignError::Shard { spec: spec.to_string(), message: message.to_string() };
        let (k, n) = spec.split_once('/').ok_or_else(|| bad("expected K/N, e.g. 1/4"))?;
        let k: u32 = k.trim().parse().map_err(|_| bad(&format!("{k:?} is not a shard number")))?;
        let n: u32 = n.trim().parse().map_err(|_| bad(&format!("{n:?} is not a number of shards")))?;
        if n == 0 || k == 0 || k > n {
            return Err(bad("K must be between 1 and N (and N at least 1)"));
        }
        Ok(Shard { k, n })
    }

    /// True if job `index` is in this shard.
    pub fn takes(&self, index: usize) -> bool {
        index % self.n as usize == (self.k - 1) as usize
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

/// A campaign input: a scenario (built-in name or TOML file), or a vector
/// (MCAP) whose metadata carries the scenario it was generated from.
#[derive(Debug, Clone)]
pub struct Input {
    /// As given on the command line.
    pub label: String,
    pub scenario: Scenario,
}

impl Input {
    /// `arg` as a vector file (`*.mcap`, or an existing file that is not
    /// TOML) or else as a scenario (`poda_vectors::scenario::find`).
    pub fn resolve(arg: &str) -> Result<Self, CampaignError> {
        let path = Path::new(arg);
        let is_vector = arg.ends_with(".mcap") || (path.is_file() && !arg.ends_with(".toml"));
        let scenario = if is_vector {
            let v = VectorSource::open(path).map_err(|e| input_err(arg, e))?;
            let json = v.vector.meta.scenario.ok_or_else(|| {
                input_err(arg, "the vector carries no scenario in its metadata (a recording of a board?): a campaign regenerates a vector from its scenario at every seed")
            })?;
            let s: Scenario = serde_json::from_value(json)
                .map_err(|e| input_err(arg, format!("the scenario in its metadata does not parse: {e}")))?;
            s.validate().map_err(|e| input_err(arg, e))?;
            s
        } else {
            poda_vectors::scenario::find(arg).map_err(|e| input_err(arg, e))?
        };
        Ok(Input { label: arg.to_string(), scenario })
    }
}

/// A stable digest of a file (FNV-1a, 64 bits): shards run on different
/// machines must have run the same firmware to be merged.
pub fn digest(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// An input as the campaign file names it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputId {
    /// As given on the command line.
    pub input: String,
    /// Its scenario's name.
    pub scenario: String,
    /// Its scenario's envelope (`[expect]`), by metric.
    pub bounds: BTreeMap<String, f64>,
}

/// What identifies a campaign: two shards merge only if they agree on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Identity {
    pub inputs: Vec<InputId>,
    pub seeds: Seeds,
    /// The firmware's file name and digest (not its path: shards run on
    /// different machines).
    pub firmware: String,
    pub firmware_digest: String,
    /// Virtual seconds each run was cut to, if shorter than its scenario.
    pub duration_s: Option<f64>,
}

/// How to run a campaign.
pub struct Options<'a> {
    pub elf: PathBuf,
    pub seeds: Seeds,
    /// Worker threads (one simulator each); at least 1.
    pub threads: usize,
    pub shard: Option<Shard>,
    /// Cut each run to this many virtual seconds.
    pub duration_s: Option<f64>,
    /// Adds to a run's accuracy what this crate cannot compute (`hil`
    /// passes the achievable limit of `poda_report`); an error is noted in
    /// the run's record.
    pub accuracy_hook: Option<&'a AccuracyHook>,
    /// Called as each run ends (in completion order, from the workers).
    pub on_run: Option<&'a (dyn Fn(&RunRecord) + Sync)>,
}

/// See [`Options::accuracy_hook`].
pub type AccuracyHook =
    dyn Fn(&Scenario, &RunOutput, &[TruthSample], &mut AccuracyReport, Option<&Envelope>) -> Result<(), String> + Sync;

/// One run of a campaign: its verdict and its accuracy metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Index of the input in [`Identity::inputs`].
    pub input: usize,
    pub seed: u64,
    /// `hil run`'s exit status for this run: 0 clean, 1 findings, 2 could not run.
    pub exit_code: u8,
    /// Ticks checked against the reference.
    pub checked: u64,
    /// Ticks whose estimates differ from the reference's in any bit.
    pub divergent_ticks: u64,
    /// The verdict's findings, one line each (`[rule] message`).
    pub findings: Vec<String>,
    /// The envelope bounds this run exceeded (metric names).
    pub exceeded: Vec<String>,
    /// Every measured envelope metric (`poda_vectors::expect::Expect::NAMES`);
    /// null: infinite (a flag missed a crossing).
    pub metrics: BTreeMap<String, Option<f64>>,
    /// What the accuracy hook could not compute, if anything.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// One metric of one input over its seeds. Every metric is an error or a
/// count (lower is better), so the worst seed is the one with the largest value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricStats {
    pub metric: String,
    /// Seeds that measured it.
    pub runs: u64,
    /// Over the finite values.
    pub mean: Option<f64>,
    /// Sample standard deviation (n - 1); None under 2 finite values.
    pub sigma: Option<f64>,
    pub min: Option<f64>,
    pub p5: Option<f64>,
    pub p50: Option<f64>,
    pub p95: Option<f64>,
    /// The largest value (None: infinite in some seed).
    pub max: Option<f64>,
    pub worst_seed: u64,
    /// The scenario's bound on it, if any.
    pub bound: Option<f64>,
    /// Seeds whose value exceeded the bound.
    pub exceeded_seeds: Vec<u64>,
}

/// The Monte-Carlo table of one input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputTable {
    pub input: String,
    pub scenario: String,
    pub runs: u64,
    /// Seeds whose run was not clean (any finding: a divergence, an
    /// envelope bound exceeded, ...).
    pub failed_seeds: Vec<u64>,
    /// Ticks checked over all seeds, and how many diverged.
    pub checked: u64,
    pub divergent_ticks: u64,
    pub metrics: Vec<MetricStats>,
}

/// A campaign (or one shard of it): what ran, every run, and the tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Campaign {
    pub format: u32,
    pub identity: Identity,
    /// None for a whole campaign (run whole, or merged).
    pub shard: Option<Shard>,
    pub runs: Vec<RunRecord>,
    pub tables: Vec<InputTable>,
    /// The worst run's exit status.
    pub exit_code: u8,
}

/// Runs `f(0..n)` on `threads` threads (each takes the next index when it
/// is free) and returns the results in index order.
pub fn parallel_map<T: Send>(
    n: usize,
    threads: usize,
    f: &(dyn Fn(usize) -> T + Sync),
) -> Result<Vec<T>, CampaignError> {
    let next = AtomicUsize::new(0);
    let threads = threads.clamp(1, n.max(1));
    let done: Vec<Vec<(usize, T)>> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n {
                            return mine;
                        }
                        mine.push((i, f(i)));
                    }
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().map_err(|_| CampaignError::Panicked)).collect::<Result<_, _>>()
    })?;
    let mut all: Vec<(usize, T)> = done.into_iter().flatten().collect();
    all.sort_by_key(|(i, _)| *i);
    Ok(all.into_iter().map(|(_, t)| t).collect())
}

/// The faults of a vector's scenario (its metadata's `[[faults]]`).
pub fn scenario_faults(
    scenario_json: Option<&serde_json::Value>,
    name: &str,
) -> Result<Vec<poda_devices::FaultSpec>, String> {
    let Some(entries) = scenario_json.and_then(|j| j.get("faults")) else { return Ok(Vec::new()) };
    let entries: Vec<poda_devices::FaultEntry> =
        serde_json::from_value(entries.clone()).map_err(|e| format!("{name}: metadata: the scenario's faults: {e}"))?;
    poda_devices::fault_spec::specs_of(&entries).map_err(|e| format!("{name}: metadata: the scenario's faults: {e}"))
}

/// The truth the envelope judges a run with these faults against: the
/// window (and recovery) of every fault on a device the estimator reads
/// left out; inside, the estimates are reported on their own
/// (`accuracy.during_faults`, bounded by the `[expect]` key
/// `fault_fused_h_abs_max_cm`). A fault on the magnetometer or the
/// barometer leaves the estimate judged throughout.
pub fn judged_truth(truth: &Truth, faults: &poda_devices::Faults) -> Truth {
    let recovery = (crate::accuracy::FAULT_RECOVERY_S * 1e9) as u64;
    let estimated = |name: &str| {
        poda_proto::dev::NAMES
            .iter()
            .position(|n| *n == name)
            .is_some_and(|i| poda_reference::EST_INPUT_DEVICES & (1 << i) != 0)
    };
    let windows: Vec<_> = faults
        .iter()
        .filter(|f| estimated(&f.device))
        .map(|f| (f.window.start_ns, f.window.end_ns.map_or(u64::MAX, |e| e.saturating_add(recovery))))
        .collect();
    if windows.is_empty() {
        return truth.clone();
    }
    truth.clone().excluding(windows)
}

/// Each envelope bound the accuracy exceeds, as a finding `accuracy.<metric>`.
pub fn envelope_findings(verdict: &mut Verdict, accuracy: Option<&AccuracyReport>) {
    if let Some(env) = accuracy.and_then(|a| a.envelope.as_ref()) {
        for e in &env.exceeded {
            verdict.push(Finding::new(
                &format!("accuracy.{}", e.metric),
                format!("accuracy envelope exceeded: {e}"),
                serde_json::to_value(e).unwrap_or_default(),
            ));
        }
    }
}

/// One job: input `input` generated at `seed`, run and judged as `hil run`
/// judges that vector (its calibration in EEPROM, its scenario's faults).
fn run_one(inputs: &[Input], input: usize, seed: u64, opts: &Options) -> RunRecord {
    let item = &inputs[input];
    match try_run_one(item, seed, opts) {
        Ok((verdict, accuracy, checked, divergent_ticks, note)) => {
            let exceeded = accuracy
                .as_ref()
                .and_then(|a| a.envelope.as_ref())
                .map(|e| e.exceeded.iter().map(|x| x.metric.to_string()).collect())
                .unwrap_or_default();
            let metrics = accuracy
                .as_ref()
                .map(|a| {
                    Expect::NAMES
                        .iter()
                        .filter_map(|name| {
                            envelope::metric(&a.accuracy, name).map(|v| (name.to_string(), v.is_finite().then_some(v)))
                        })
                        .collect()
                })
                .unwrap_or_default();
            RunRecord {
                input,
                seed,
                exit_code: verdict.exit_code(),
                checked,
                divergent_ticks,
                findings: verdict.findings.iter().map(|f| f.to_string()).collect(),
                exceeded,
                metrics,
                note,
            }
        }
        Err(message) => RunRecord {
            input,
            seed,
            exit_code: 2,
            checked: 0,
            divergent_ticks: 0,
            findings: vec![format!("[could_not_run] {message}")],
            exceeded: Vec::new(),
            metrics: BTreeMap::new(),
            note: None,
        },
    }
}

type Judged = (Verdict, Option<AccuracyReport>, u64, u64, Option<String>);

fn try_run_one(item: &Input, seed: u64, opts: &Options) -> Result<Judged, String> {
    let g = poda_vectors::generate::generate(&item.scenario, seed).map_err(|e| format!("generating: {e}"))?;
    let path = PathBuf::from(format!("{} seed {seed}", item.label));
    let bytes = poda_vectors::mcap_format::synthetic_bytes(&g).map_err(|e| format!("writing the vector: {e}"))?;
    let vector = poda_vectors::mcap_format::read_bytes(&bytes, &path).map_err(|e| format!("reading it back: {e}"))?;
    let source = VectorSource { path, vector };
    let name = source.name();
    let scenario_json = source.vector.meta.scenario.clone();
    let envelope = match &scenario_json {
        Some(j) => Envelope::from_scenario_json(j).map_err(|e| format!("{name}: metadata: {e}"))?,
        None => None,
    };
    let truth = Truth::new(source.vector.truth.clone(), Some(&item.scenario));
    let duration_ns = match opts.duration_s {
        Some(d) => ((d * 1e9) as u64).min(source.duration_ns()),
        None => source.duration_ns(),
    };
    let mut config = RunConfig::new(opts.elf.clone(), duration_ns);
    config.faults.extend(scenario_faults(scenario_json.as_ref(), &name)?);
    config.eeprom = source.power_up_eeprom();
    let out = run(&config, &source).map_err(|e| format!("running {} on {name}: {e}", opts.elf.display()))?;
    let mut verdict = verdict::of_run(&out);
    let mut accuracy = (!truth.samples.is_empty())
        .then(|| AccuracyReport::of_run(&out, &judged_truth(&truth, &config.faults), envelope.as_ref()));
    let mut note = None;
    if let (Some(hook), Some(acc)) = (opts.accuracy_hook, accuracy.as_mut()) {
        if let Err(e) = hook(&item.scenario, &out, &source.vector.truth, acc, envelope.as_ref()) {
            note = Some(e);
        }
    }
    envelope_findings(&mut verdict, accuracy.as_ref());
    Ok((verdict, accuracy, out.check.ticks_checked, out.check.divergent_ticks, note))
}

/// The identity of a campaign of these inputs on this firmware.
pub fn identity(inputs: &[Input], opts: &Options) -> Result<Identity, CampaignError> {
    let elf = std::fs::read(&opts.elf).map_err(|e| CampaignError::File {
        path: opts.elf.clone(),
        message: format!("cannot read the firmware: {e}"),
    })?;
    Ok(Identity {
        inputs: inputs
            .iter()
            .map(|i| InputId {
                input: i.label.clone(),
                scenario: i.scenario.name.clone(),
                bounds: i.scenario.expect.bounds().into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
            })
            .collect(),
        seeds: opts.seeds,
        firmware: opts.elf.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        firmware_digest: digest(&elf),
        duration_s: opts.duration_s,
    })
}

/// Runs a campaign (or its shard) and aggregates it.
pub fn run_campaign(inputs: &[Input], opts: &Options) -> Result<Campaign, CampaignError> {
    if inputs.is_empty() {
        return Err(CampaignError::Merge("no input to run".into()));
    }
    let identity = identity(inputs, opts)?;
    let jobs: Vec<(usize, u64)> = (0..inputs.len())
        .flat_map(|i| opts.seeds.iter().map(move |s| (i, s)))
        .enumerate()
        .filter(|(j, _)| match opts.shard {
            Some(sh) => sh.takes(*j),
            None => true,
        })
        .map(|(_, job)| job)
        .collect();
    let runs = parallel_map(jobs.len(), opts.threads, &|j| {
        let (input, seed) = jobs[j];
        let r = run_one(inputs, input, seed, opts);
        if let Some(f) = opts.on_run {
            f(&r);
        }
        r
    })?;
    Ok(assemble(identity, opts.shard, runs))
}

/// A value of sorted finite values at fraction `q` (linear between ranks).
fn percentile(sorted: &[f64], q: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let pos = q * last as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    Some(sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64))
}

fn stats(metric: &str, values: &[(u64, Option<f64>)], bound: Option<f64>) -> MetricStats {
    let finite: Vec<f64> = values.iter().filter_map(|(_, v)| *v).collect();
    let n = finite.len();
    let mean = (n > 0).then(|| finite.iter().sum::<f64>() / n as f64);
    let sigma = match mean {
        Some(m) if n > 1 => Some((finite.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64).sqrt()),
        _ => None,
    };
    let mut sorted = finite.clone();
    sorted.sort_by(f64::total_cmp);
    let key = |v: &Option<f64>| v.unwrap_or(f64::INFINITY);
    // The largest value; the first seed of it on a tie.
    let worst = values.iter().fold(None::<&(u64, Option<f64>)>, |w, x| match w {
        Some(w) if key(&w.1) >= key(&x.1) => Some(w),
        _ => Some(x),
    });
    MetricStats {
        metric: metric.to_string(),
        runs: values.len() as u64,
        mean,
        sigma,
        min: sorted.first().copied(),
        p5: percentile(&sorted, 0.05),
        p50: percentile(&sorted, 0.50),
        p95: percentile(&sorted, 0.95),
        max: worst.and_then(|w| w.1),
        worst_seed: worst.map_or(0, |w| w.0),
        bound,
        exceeded_seeds: match bound {
            Some(b) => values.iter().filter(|(_, v)| key(v) > b).map(|(s, _)| *s).collect(),
            None => Vec::new(),
        },
    }
}

/// The campaign from its runs (in any order): runs sorted by job, then
/// one table per input.
fn assemble(identity: Identity, shard: Option<Shard>, mut runs: Vec<RunRecord>) -> Campaign {
    runs.sort_by_key(|r| (r.input, r.seed));
    let tables = identity
        .inputs
        .iter()
        .enumerate()
        .map(|(i, id)| {
            let mine: Vec<&RunRecord> = runs.iter().filter(|r| r.input == i).collect();
            let names: Vec<&str> =
                Expect::NAMES.iter().copied().filter(|n| mine.iter().any(|r| r.metrics.contains_key(*n))).collect();
            let metrics = names
                .iter()
                .map(|n| {
                    let values: Vec<(u64, Option<f64>)> =
                        mine.iter().filter_map(|r| r.metrics.get(*n).map(|v| (r.seed, *v))).collect();
                    stats(n, &values, id.bounds.get(*n).copied())
                })
                .collect();
            InputTable {
                input: id.input.clone(),
                scenario: id.scenario.clone(),
                runs: mine.len() as u64,
                failed_seeds: mine.iter().filter(|r| r.exit_code != 0).map(|r| r.seed).collect(),
                checked: mine.iter().map(|r| r.checked).sum(),
                divergent_ticks: mine.iter().map(|r| r.divergent_ticks).sum(),
                metrics,
            }
        })
        .collect();
    let exit_code = runs.iter().map(|r| r.exit_code).max().unwrap_or(1);
    Campaign { format: FORMAT, identity, shard, runs, tables, exit_code }
}

impl Identity {
    /// The inputs as given, comma-separated.
    pub fn labels(&self) -> String {
        self.inputs.iter().map(|i| i.input.as_str()).collect::<Vec<_>>().join(", ")
    }
}

impl Campaign {
    /// The campaign file's text (pretty JSON, a newline at the end).
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }

    /// Writes [`FILE`] into `dir` (created if needed).
    pub fn write(&self, dir: &Path) -> Result<PathBuf, CampaignError> {
        let file_err =
            |path: &Path, e: std::io::Error| CampaignError::File { path: path.to_path_buf(), message: e.to_string() };
        std::fs::create_dir_all(dir).map_err(|e| file_err(dir, e))?;
        let path = dir.join(FILE);
        std::fs::write(&path, self.to_json()).map_err(|e| file_err(&path, e))?;
        Ok(path)
    }

    /// Reads the campaign file of `dir` (or the file itself).
    pub fn read(dir: &Path) -> Result<Self, CampaignError> {
        let path = if dir.is_dir() { dir.join(FILE) } else { dir.to_path_buf() };
        let text = std::fs::read_to_string(&path)
            .map_err(|e| CampaignError::File { path: path.clone(), message: e.to_string() })?;
        let c: Campaign = serde_json::from_str(&text)
            .map_err(|e| CampaignError::File { path: path.clone(), message: format!("not a campaign file: {e}") })?;
        if c.format != FORMAT {
            return Err(CampaignError::File {
                path,
                message: format!("campaign format {} (this hil reads {FORMAT})", c.format),
            });
        }
        Ok(c)
    }

    /// Every run that was not clean, one line each naming its input, seed
    /// and what it found (the metrics that exceeded their bound among them).
    pub fn problems(&self) -> Vec<String> {
        self.runs
            .iter()
            .filter(|r| r.exit_code != 0)
            .map(|r| {
                let input = self.identity.inputs.get(r.input).map_or("?", |i| i.input.as_str());
                let what = if r.findings.is_empty() { "nothing checked".to_string() } else { r.findings.join("; ") };
                format!("{input} seed {}: exit {}: {what}", r.seed, r.exit_code)
            })
            .collect()
    }
}

/// Joins shards of one campaign into the whole: every shard of the same
/// campaign (inputs, seeds, firmware), each once, all `n` of them.
pub fn merge(parts: Vec<Campaign>) -> Result<Campaign, CampaignError> {
    let first = parts.first().ok_or_else(|| CampaignError::Merge("no campaign to merge".into()))?;
    let identity = first.identity.clone();
    let n = match first.shard {
        Some(s) => s.n,
        None => 1,
    };
    let mut seen = vec![false; n as usize];
    for p in &parts {
        if p.identity != identity {
            return Err(CampaignError::Merge(format!(
                "shard {} is of another campaign (inputs {}, seeds {}, firmware {} {}) than the first (inputs {}, seeds {}, firmware {} {})",
                p.shard.map_or("whole".into(), |s| s.to_string()),
                p.identity.labels(),
                p.identity.seeds,
                p.identity.firmware,
                p.identity.firmware_digest,
                identity.labels(),
                identity.seeds,
                identity.firmware,
                identity.firmware_digest
            )));
        }
        let k = match p.shard {
            Some(s) if s.n == n => s.k,
            None if n == 1 => 1,
            other => {
                return Err(CampaignError::Merge(format!(
                    "shard {} does not split the campaign in {n} like the first",
                    other.map_or("whole".into(), |s| s.to_string())
                )))
            }
        };
        if std::mem::replace(&mut seen[(k - 1) as usize], true) {
            return Err(CampaignError::Merge(format!("shard {k}/{n} is given twice")));
        }
    }
    let missing: Vec<String> =
        seen.iter().enumerate().filter(|(_, s)| !**s).map(|(i, _)| format!("{}/{n}", i + 1)).collect();
    if !missing.is_empty() {
        return Err(CampaignError::Merge(format!("shards missing: {}", missing.join(", "))));
    }
    let runs: Vec<RunRecord> = parts.into_iter().flat_map(|p| p.runs).collect();
    let expected = identity.inputs.len() as u64 * identity.seeds.count();
    if runs.len() as u64 != expected {
        return Err(CampaignError::Merge(format!("the shards hold {} runs, the campaign has {expected}", runs.len())));
    }
    Ok(assemble(identity, None, runs))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_and_shards_parse_or_say_what_is_wrong() {
        assert_eq!(Seeds::parse("1..3").unwrap(), Seeds { first: 1, last: 3 });
        assert_eq!(Seeds::parse("7").unwrap().count(), 1);
        assert_eq!(Seeds::parse("2..=4").unwrap(), Seeds { first: 2, last: 4 });
        assert!(Seeds::parse("3..1").unwrap_err().to_string().contains("empty"));
        assert!(Seeds::parse("a..3").unwrap_err().to_string().contains("\"a\" is not a seed"));
        assert_eq!(Shard::parse("2/3").unwrap(), Shard { k: 2, n: 3 });
        assert!(Shard::parse("0/3").is_err());
        assert!(Shard::parse("4/3").is_err());
        assert!(Shard::parse("1").unwrap_err().to_string().contains("K/N"));
        let s = Shard { k: 2, n: 3 };
        let taken: Vec<usize> = (0..8).filter(|i| s.takes(*i)).collect();
        assert_eq!(taken, vec![1, 4, 7]);
    }

    #[test]
    fn statistics_of_a_metric_over_seeds() {
        let v = [(1, Some(1.0)), (2, Some(3.0)), (3, Some(2.0)), (4, Some(4.0))];
        let s = stats("fused_h_rms_cm", &v, Some(3.5));
        assert_eq!(s.mean, Some(2.5));
        assert!((s.sigma.unwrap() - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(s.p50, Some(2.5));
        assert_eq!(s.min, Some(1.0));
        assert_eq!((s.max, s.worst_seed), (Some(4.0), 4));
        assert_eq!(s.exceeded_seeds, vec![4]);
        assert!((s.p95.unwrap() - 3.85).abs() < 1e-12);
        // An infinite value (a missed crossing) is the worst and exceeds any bound.
        let s = stats("touchdown_latency_s", &[(1, Some(0.2)), (2, None)], Some(1.0));
        assert_eq!((s.max, s.worst_seed, s.exceeded_seeds.clone()), (None, 2, vec![2]));
        assert_eq!(s.mean, Some(0.2));
        assert_eq!(s.sigma, None);
    }

    #[test]
    fn parallel_map_keeps_index_order_for_any_thread_count() {
        for threads in [1, 2, 5] {
            let out = parallel_map(17, threads, &|i| i * i).unwrap();
            assert_eq!(out, (0..17).map(|i| i * i).collect::<Vec<_>>());
        }
    }

    fn record(input: usize, seed: u64, v: f64) -> RunRecord {
        RunRecord {
            input,
            seed,
            exit_code: 0,
            checked: 10,
            divergent_ticks: 0,
            findings: Vec::new(),
            exceeded: Vec::new(),
            metrics: [("fused_h_rms_cm".to_string(), Some(v))].into_iter().collect(),
            note: None,
        }
    }

    fn identity_of(inputs: &[&str], seeds: Seeds) -> Identity {
        Identity {
            inputs: inputs
                .iter()
                .map(|s| InputId { input: s.to_string(), scenario: s.to_string(), bounds: BTreeMap::new() })
                .collect(),
            seeds,
            firmware: "poda.elf".into(),
            firmware_digest: "0".into(),
            duration_s: None,
        }
    }

    #[test]
    fn shards_merge_into_the_whole_and_bad_sets_are_refused() {
        let seeds = Seeds { first: 1, last: 3 };
        let id = identity_of(&["static-imu"], seeds);
        let runs: Vec<RunRecord> = (1..=3).map(|s| record(0, s, s as f64 * 0.1)).collect();
        let whole = assemble(id.clone(), None, runs.clone());
        let shard = |k: u32| {
            let mine = runs.iter().enumerate().filter(|(j, _)| Shard { k, n: 2 }.takes(*j)).map(|(_, r)| r.clone());
            assemble(id.clone(), Some(Shard { k, n: 2 }), mine.collect())
        };
        let merged = merge(vec![shard(2), shard(1)]).unwrap();
        assert_eq!(merged.to_json(), whole.to_json());
        let err = merge(vec![shard(1)]).unwrap_err().to_string();
        assert!(err.contains("shards missing: 2/2"), "{err}");
        let err = merge(vec![shard(1), shard(1)]).unwrap_err().to_string();
        assert!(err.contains("given twice"), "{err}");
        let mut other = shard(2);
        other.identity.seeds = Seeds { first: 1, last: 4 };
        let err = merge(vec![shard(1), other]).unwrap_err().to_string();
        assert!(err.contains("another campaign"), "{err}");
    }
}
