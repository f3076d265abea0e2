//! A fuzzing harness on stable Rust for mmuav's readers (cargo-fuzz needs nightly). It mutates
//! seed inputs with structure-aware mutators ([`mutate`]), feeds each input to a reader through
//! a real file, and records every panic (caught with `catch_unwind`), every hang (an input not
//! done within the timeout: its thread is abandoned and the run goes on), the slowest input,
//! and the process's peak memory. Runs are reproducible from their seed.
//!
//! Written by hand: the stable engines on crates.io either need a nightly compiler or
//! instrument a separate process per input; this project needs a bounded in-process run that
//! CI can afford and a long run that prints what it found.

pub mod mutate;
pub mod seeds;

use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What can go wrong in the harness itself (not in the readers it tests).
#[derive(Debug, thiserror::Error)]
pub enum FuzzError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("no seed inputs for {0}")]
    NoSeeds(&'static str),
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> FuzzError + '_ {
    move |source| FuzzError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A reader under test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// `mmuav_io::npy::read_points`: a point-cloud frame.
    Points,
    /// `mmuav_io::npy::read_position`: a ground-truth position.
    Position,
    /// `mmuav_io::npy::read_class`: a class label.
    Class,
    /// `mmuav_io::csv::read_results`: a query, truth or submission CSV.
    Results,
    /// `mmuav_io::Sequence::open` and `load_points` on a sequence whose frame file name is
    /// mutated (the dataset index's stem parsing).
    Index,
    /// `mmuav_learn::Models::read_from` on a model set (the five files of a models folder)
    /// with one file mutated: the input is that file's index byte, then its content.
    Models,
    /// `mmuav_io::image`: a camera frame (PNG or JPEG) decoded at the seeds' small size
    /// ([`seeds::IMAGE_SIZE`], which the decoder's limits follow, so every input is cheap), cut
    /// and shrunk, and its header read alone.
    Image,
}

impl Target {
    pub const ALL: [Target; 7] = [
        Target::Points,
        Target::Position,
        Target::Class,
        Target::Results,
        Target::Index,
        Target::Models,
        Target::Image,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Target::Points => "npy points",
            Target::Position => "npy position",
            Target::Class => "npy class",
            Target::Results => "results csv",
            Target::Index => "dataset index",
            Target::Models => "model files",
            Target::Image => "image frame",
        }
    }

    fn mutate(self, rng: &mut ChaCha8Rng, data: &mut Vec<u8>) {
        match self {
            Target::Points | Target::Position | Target::Class => mutate::npy(rng, data),
            Target::Results => mutate::csv(rng, data),
            Target::Index => mutate::bytes(rng, data),
            Target::Image => mutate::image(rng, data),
            Target::Models => {
                // Mutate the file, not its index byte (mostly).
                let mut body = data.split_off(1.min(data.len()));
                mutate::bytes(rng, &mut body);
                data.extend(body);
            }
        }
    }

    /// Writes `input` where the reader expects it under `dir` and returns the path to read.
    fn place(self, dir: &Path, n: u64, input: &[u8]) -> Result<PathBuf, FuzzError> {
        match self {
            Target::Index => {
                // The input is the frame's file name; the content is a valid cloud.
                let seq = dir.join(format!("seq{n}"));
                let folder = seq.join(mmuav_core::Modality::Lidar360.folder());
                std::fs::create_dir_all(&folder).map_err(io_err(&folder))?;
                // A file name the file system takes: no '/', no NUL, at most 200 bytes.
                let mut name = String::new();
                for c in String::from_utf8_lossy(input).chars() {
                    if c == '/' || c == '\0' {
                        continue;
                    }
                    if name.len() + c.len_utf8() > 200 {
                        break;
                    }
                    name.push(c);
                }
                let name = if name.is_empty() || name == "." || name == ".." {
                    "x".to_string()
                } else {
                    name
                };
                let p = folder.join(name);
                // A name the file system still refuses is no input for the reader.
                std::fs::write(&p, seeds::tiny_cloud()).map_err(io_err(&p))?;
                Ok(seq)
            }
            _ => {
                let ext = match self {
                    Target::Results => "csv",
                    Target::Models => "bin",
                    Target::Image => "png",
                    _ => "npy",
                };
                let p = dir.join(format!("input{n}.{ext}"));
                std::fs::write(&p, input).map_err(io_err(&p))?;
                Ok(p)
            }
        }
    }

    /// Runs the reader; its own errors are fine (that is what bad input should give).
    fn read(self, path: &Path) {
        match self {
            Target::Points => drop(mmuav_io::npy::read_points(path)),
            Target::Position => drop(mmuav_io::npy::read_position(path)),
            Target::Class => drop(mmuav_io::npy::read_class(path)),
            Target::Results => drop(mmuav_io::csv::read_results(path)),
            Target::Index => {
                if let Ok(seq) = mmuav_io::Sequence::open(path) {
                    drop(seq.load_points(mmuav_core::Modality::Lidar360));
                }
            }
            Target::Models => {
                let Ok(input) = std::fs::read(path) else {
                    return;
                };
                let set = seeds::model_set();
                let Some((&which, body)) = input.split_first() else {
                    return;
                };
                let which = usize::from(which) % set.len().max(1);
                let files: Vec<(&str, &[u8])> = set
                    .iter()
                    .enumerate()
                    .map(|(i, (name, bytes))| {
                        (*name, if i == which { body } else { bytes.as_slice() })
                    })
                    .collect();
                let source = mmuav_learn::MemorySource {
                    origin: Path::new("fuzzed models"),
                    files: &files,
                };
                drop(mmuav_learn::Models::read_from(&source));
            }
            Target::Image => read_image(path),
        }
    }
}

/// The image target's reads: the whole frame at the seeds' size, a crop at half size, the
/// whole frame at an eighth, and the header alone.
fn read_image(path: &Path) {
    use mmuav_io::image::{frame_size, Crop, DecodedFrame, Downscale};
    drop(frame_size(path));
    if let Ok(frame) = DecodedFrame::open(path, Some(seeds::IMAGE_SIZE)) {
        let crop = Crop {
            x: 3,
            y: 2,
            w: 40,
            h: 20,
        };
        drop(frame.cut(Some(crop), Downscale::X2));
        drop(frame.cut(None, Downscale::X8));
    }
}

/// How a run goes.
#[derive(Debug, Clone)]
pub struct Config {
    pub seed: u64,
    /// Inputs per target.
    pub inputs: usize,
    /// Longest an input may take before it counts as a hang.
    pub timeout: Duration,
    /// Where failing inputs are saved (none: not saved).
    pub save_failures: Option<PathBuf>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            seed: 1,
            inputs: 1000,
            timeout: Duration::from_secs(10),
            save_failures: None,
        }
    }
}

/// What went wrong on one input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FailureKind {
    Panic(String),
    Hang,
}

#[derive(Debug, Clone)]
pub struct Failure {
    pub target: Target,
    pub index: usize,
    pub kind: FailureKind,
    pub input: Vec<u8>,
}

/// The outcome of one target's run.
#[derive(Debug, Clone)]
pub struct TargetReport {
    pub target: Target,
    pub tried: usize,
    /// Inputs the file system refused to hold (file names), so never read.
    pub unplaceable: usize,
    pub failures: Vec<Failure>,
    /// The slowest input that finished, and its time.
    pub slowest: Option<(Duration, Vec<u8>)>,
    pub elapsed: Duration,
}

impl TargetReport {
    pub fn panics(&self) -> usize {
        self.failures
            .iter()
            .filter(|f| matches!(f.kind, FailureKind::Panic(_)))
            .count()
    }

    pub fn hangs(&self) -> usize {
        self.failures
            .iter()
            .filter(|f| f.kind == FailureKind::Hang)
            .count()
    }
}

/// The message of the last panic, captured by the hook this harness installs while it runs.
static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);

/// Installs, once, a panic hook that records the panics of the harness's input threads
/// (named `fuzz-input`) instead of printing them, and hands every other panic to the hook
/// that was there before.
fn install_panic_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if std::thread::current().name() == Some(INPUT_THREAD) {
                if let Ok(mut last) = LAST_PANIC.lock() {
                    *last = Some(info.to_string());
                }
            } else {
                previous(info);
            }
        }));
    });
}

/// The name of the threads that read inputs.
const INPUT_THREAD: &str = "fuzz-input";

/// Runs `cfg.inputs` mutated inputs through `target`, from `seeds` (each input: a random seed
/// with one to four mutations). `progress` hears of every finished input.
pub fn run(
    target: Target,
    seeds: &[Vec<u8>],
    cfg: &Config,
    progress: &mut dyn FnMut(usize),
) -> Result<TargetReport, FuzzError> {
    if seeds.is_empty() {
        return Err(FuzzError::NoSeeds(target.name()));
    }
    let dir = tempfile::tempdir().map_err(io_err(Path::new("temporary folder")))?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ (target as u64).wrapping_mul(0x9e37));
    install_panic_hook();
    let start = Instant::now();
    let mut report = TargetReport {
        target,
        tried: 0,
        unplaceable: 0,
        failures: Vec::new(),
        slowest: None,
        elapsed: Duration::ZERO,
    };
    let result = (|| {
        for index in 0..cfg.inputs {
            let mut input = seeds[rng.random_range(0..seeds.len())].clone();
            for _ in 0..rng.random_range(1..=4) {
                target.mutate(&mut rng, &mut input);
            }
            let path = match target.place(dir.path(), index as u64, &input) {
                Ok(p) => p,
                // The file system refused the input (an index target's file name): it never
                // reached the reader; counted, not a failure.
                Err(FuzzError::Io { .. }) if target == Target::Index => {
                    report.unplaceable += 1;
                    progress(index + 1);
                    continue;
                }
                Err(e) => return Err(e),
            };
            let t0 = Instant::now();
            let outcome = run_one(target, path.clone(), cfg.timeout);
            let took = t0.elapsed();
            let hung = outcome.is_none();
            report.tried += 1;
            match outcome {
                Some(Ok(())) => {
                    if report.slowest.as_ref().is_none_or(|(d, _)| took > *d) {
                        report.slowest = Some((took, input.clone()));
                    }
                }
                Some(Err(msg)) => report.failures.push(Failure {
                    target,
                    index,
                    kind: FailureKind::Panic(msg),
                    input,
                }),
                None => report.failures.push(Failure {
                    target,
                    index,
                    kind: FailureKind::Hang,
                    input,
                }),
            }
            // A hung reader may still hold its file: leave it.
            if !hung {
                let _ = std::fs::remove_dir_all(&path).or_else(|_| std::fs::remove_file(&path));
            }
            progress(index + 1);
        }
        Ok(())
    })();
    report.elapsed = start.elapsed();
    if let Some(dir) = &cfg.save_failures {
        save(dir, &report)?;
    }
    result.map(|()| report)
}

/// Reads `path` in a worker thread: `Some(Ok)` done, `Some(Err(message))` panicked, `None`
/// not done within `timeout` (the thread is left behind).
fn run_one(target: Target, path: PathBuf, timeout: Duration) -> Option<Result<(), String>> {
    let (tx, rx) = mpsc::channel();
    let spawned = std::thread::Builder::new()
        .name(INPUT_THREAD.into())
        .spawn(move || {
            let r = panic::catch_unwind(AssertUnwindSafe(|| target.read(&path)));
            let msg = r.map_err(|_| {
                LAST_PANIC
                    .lock()
                    .ok()
                    .and_then(|mut m| m.take())
                    .unwrap_or_else(|| "panic".to_string())
            });
            let _ = tx.send(msg);
        });
    if spawned.is_err() {
        return Some(Err("could not start a thread".into()));
    }
    rx.recv_timeout(timeout).ok()
}

fn save(dir: &Path, report: &TargetReport) -> Result<(), FuzzError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    for f in &report.failures {
        let kind = match f.kind {
            FailureKind::Panic(_) => "panic",
            FailureKind::Hang => "hang",
        };
        let name = format!(
            "{}-{kind}-{}.bin",
            report.target.name().replace(' ', "_"),
            f.index
        );
        let p = dir.join(name);
        std::fs::write(&p, &f.input).map_err(io_err(&p))?;
    }
    Ok(())
}

/// Peak resident memory of this process so far, MiB (Linux; `None` elsewhere).
pub fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}
