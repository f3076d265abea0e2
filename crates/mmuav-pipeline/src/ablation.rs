//! The ablation: on a simulated split with truth, the public code's method (`seed`), the
//! report's (`report`), then one improvement added at a time up to the full method ([`ladder`]), each scored the way the challenge scores
//! (pose MSE, RMSE, type accuracy), with the detections' precision and recall against the truth
//! ([`crate::metrics`]) and the time per sequence.
//!
//! To see where a step loses, each row also has the step's oracle MSE (the same step with the
//! true association instead of the classifier's verdict, [`crate::oracle`]) and two association
//! figures ([`crate::metrics::near_truth_used`], [`crate::metrics::covered`]), overall and per
//! sequence ([`SequenceFigures`]). The detections are made and scored once for both answers.
//!
//! Each step runs [`PipelineConfig::from_stages`] of its [`Stages`]; what the scoring itself
//! needs is in [`AblationConfig`]. Nothing here prints: a [`Progress`] hears of each step.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use mmuav_core::{Point, Stamped, Timestamp};
use mmuav_detect::GroundMap;
use mmuav_eval::{evaluate, EvalConfig, EvalError, EvalReport};
use mmuav_io::csv::{read_results, ResultRow};
use mmuav_io::{IoError, Sequence};
use serde::{Deserialize, Serialize};

use crate::config::Stages;
use crate::label::{LabelRadius, Truth};
use crate::metrics::{detection_counts, mean_of, DetectionCounts, SequenceFigures};
use crate::run::{run_dataset_with_ground, submission_rows};
use crate::{oracle, Finish, PipelineConfig, PipelineError, PipelineModels, SequenceResult};

/// What one step of the ladder switches on, relative to the step before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// The first step: the public code's method ([`Stages::SEED`]).
    Seed,
    /// The report's method ([`Stages::REPORT`]).
    Report,
    /// The new detection front end (background suppression, per-frame windows), with the
    /// learned stages off: the report's classifier, centre and bias were trained on its own
    /// clusters, so each comes back in a later step, trained on the new candidates.
    Detection,
    /// The attention-LSTM classifier.
    Classifier,
    /// PointNet centre regression.
    Centre,
    /// Polynomial bias correction.
    Bias,
    /// Radar detections and the improved tracker.
    Fusion,
    /// The finish becomes this one.
    Finish(Finish),
}

impl Change {
    /// `before` with this change made.
    pub fn apply(self, before: Stages) -> Stages {
        match self {
            Change::Seed => Stages::SEED,
            Change::Report => Stages::REPORT,
            Change::Detection => Stages {
                detection: true,
                classifier: false,
                centre: false,
                bias: false,
                ..before
            },
            Change::Classifier => Stages {
                classifier: true,
                ..before
            },
            Change::Centre => Stages {
                centre: true,
                ..before
            },
            Change::Bias => Stages {
                bias: true,
                ..before
            },
            Change::Fusion => Stages {
                fusion: true,
                ..before
            },
            Change::Finish(finish) => Stages { finish, ..before },
        }
    }
}

/// One row of the ablation: its name in the table, the change it makes and the stages it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    pub name: &'static str,
    pub change: Change,
    pub stages: Stages,
}

/// The ladder's names and changes, in order; [`ladder`] adds the stages.
const STEPS: [(&str, Change); 9] = [
    ("seed (the public code)", Change::Seed),
    ("report (formerly original)", Change::Report),
    (
        "+ background suppression, per-frame windows",
        Change::Detection,
    ),
    (
        "+ attention-LSTM classifier (15 features)",
        Change::Classifier,
    ),
    ("+ PointNet centre regression", Change::Centre),
    ("+ polynomial bias correction", Change::Bias),
    ("+ radar fusion, GNN tracker", Change::Fusion),
    (
        "+ completion: smoothing spline, bounded extrapolation",
        Change::Finish(Finish::Spline),
    ),
    (
        "+ RTS smoother instead of the spline (full)",
        Change::Finish(Finish::Rts),
    ),
];

/// The ablation's rows: the public code, the report, then one improvement added at a time,
/// ending at the full method ([`Stages::FULL`]).
pub fn ladder() -> Vec<Step> {
    let mut stages = Stages::SEED;
    STEPS
        .iter()
        .map(|&(name, change)| {
            stages = change.apply(stages);
            Step {
                name,
                change,
                stages,
            }
        })
        .collect()
}

/// How the ablation scores each step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AblationConfig {
    /// The official scoring of the positions and types: the challenge's matching and its
    /// missing-row penalty (`EvalConfig::default()`, 1 ms tolerance, a missing row counts as
    /// the origin).
    pub eval: EvalConfig,
    /// Truth samples further apart than this are not interpolated across when a detection's
    /// truth is looked up, microseconds. Not tuned: the training labels' 500 ms
    /// (`TrainOptions::truth_max_gap_us`), set with the first ablation (commit 344daa9).
    pub truth_max_gap_us: i64,
    /// A kept detection within this distance of the truth at its time is a true positive,
    /// metres. Not tuned: the training labels' 1.5 m (`TrainOptions::label_distance_m`), so
    /// precision counts what the classifier was taught to accept (commit 344daa9).
    pub label_m: f64,
    /// A truth sample counts as detected when a true positive lies within this time of it,
    /// microseconds. Not tuned: 100 ms, one Mid-360 frame (commit 344daa9).
    pub recall_window_us: i64,
    /// The oracle keeps a detection within this radius of the truth at its time
    /// ([`crate::oracle`]), and the near-truth share counts those. Not tuned: the training
    /// labels' radius (`TrainOptions::label_radius`: 1.5 m, for the radar 8 % of the range),
    /// so the oracle keeps what the classifier was taught to accept.
    pub oracle_radius: LabelRadius,
}

impl Default for AblationConfig {
    fn default() -> Self {
        Self {
            eval: EvalConfig::default(),
            truth_max_gap_us: 500_000,
            label_m: 1.5,
            recall_window_us: 100_000,
            oracle_radius: crate::train::TrainOptions::default().label_radius(),
        }
    }
}

/// One step's scores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The step's name ([`Step::name`]).
    pub name: String,
    /// Pose MSE over the truth rows, m².
    pub mse: f64,
    /// Its square root, m.
    pub rmse: f64,
    /// Type accuracy, 0..=1.
    pub accuracy: f64,
    /// Kept detections that are true positives, 0..=1 ([`crate::metrics`]).
    pub precision: f64,
    /// Truth samples with a true positive near them in time, 0..=1 (a floor: the UAV is not
    /// always in view).
    pub recall: f64,
    /// Wall time of the run (not of the oracle's, not of the scoring) per sequence,
    /// milliseconds.
    pub ms_per_seq: f64,
    /// Pose MSE of the same step with the true association ([`crate::oracle`]), m². `None`
    /// only in rows written before the oracle existed.
    #[serde(default)]
    pub oracle_mse: Option<f64>,
    /// Mean over the sequences with detections near the truth of the share of those the
    /// answer used ([`crate::metrics::near_truth_used`]), 0..=1; `None` if no sequence has any.
    #[serde(default)]
    pub near_truth_used: Option<f64>,
    /// Mean over the sequences of the share of the truth's times the chosen track covers
    /// ([`crate::metrics::covered`]), 0..=1; `None` without truth.
    #[serde(default)]
    pub covered: Option<f64>,
    /// The figures of each sequence with truth, in the split's order.
    #[serde(default)]
    pub per_sequence: Vec<SequenceFigures>,
    /// Type accuracy over the sequences with a true type, with parts of the type stage's vote
    /// left out ([`crate::vision::variants`]); empty without camera models.
    #[serde(default)]
    pub type_variants: Vec<TypeVariant>,
}

/// One variant of the type stage's vote, scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TypeVariant {
    pub name: String,
    /// Share of the sequences with a true type that it answers right.
    pub accuracy: f64,
    pub sequences: usize,
}

/// Why the ablation could not run.
#[derive(Debug, thiserror::Error)]
pub enum AblationError {
    #[error("the ablation needs {path}: {source}")]
    Truth {
        path: PathBuf,
        #[source]
        source: IoError,
    },
    #[error("the ablation's split {path}: {source}")]
    Split {
        path: PathBuf,
        #[source]
        source: IoError,
    },
    #[error("ablation step {step:?}: {source}")]
    Run {
        step: String,
        #[source]
        source: PipelineError,
    },
    #[error("scoring ablation step {step:?}: {source}")]
    Score {
        step: String,
        #[source]
        source: EvalError,
    },
}

/// What the caller hears while the ablation runs (from the worker threads too, hence `Sync`).
/// Every method does nothing by default.
pub trait Progress: Sync {
    /// A step starts running `sequences` sequences.
    fn step_started(&self, _step: &Step, _sequences: usize) {}
    /// A sequence of the running step is done.
    fn sequence_done(&self, _sequence: &str) {}
    /// A step's run is over (before its scoring).
    fn step_run(&self, _step: &Step) {}
    /// A step is scored.
    fn step_done(&self, _row: &Row) {}
}

/// A [`Progress`] that hears nothing.
pub struct Quiet;

impl Progress for Quiet {}

/// A split opened for the ablation: its sequences, its truth (`<root>/<split>_truth.csv`) and
/// its query times (the truth's times).
pub struct Ablation {
    cfg: AblationConfig,
    sequences: Vec<Sequence>,
    truth: Vec<ResultRow>,
    truths: BTreeMap<String, Truth>,
    queries: BTreeMap<String, Vec<Timestamp>>,
}

impl Ablation {
    /// Opens `<root>/<split>/` and reads `<root>/<split>_truth.csv` (what `mmuav simulate`
    /// writes).
    pub fn open(root: &Path, split: &str, cfg: AblationConfig) -> Result<Self, AblationError> {
        let truth_path = root.join(format!("{split}_truth.csv"));
        let truth = read_results(&truth_path).map_err(|source| AblationError::Truth {
            path: truth_path,
            source,
        })?;
        let data = root.join(split);
        let ds = mmuav_io::Dataset::open(&data)
            .map_err(|source| AblationError::Split { path: data, source })?;
        Ok(Self {
            truths: truth_by_sequence(&truth, cfg.truth_max_gap_us),
            queries: crate::query::by_sequence(&truth),
            cfg,
            sequences: ds.sequences,
            truth,
        })
    }

    /// Runs every step of the [`ladder`], in order.
    pub fn run(
        &self,
        models: &PipelineModels,
        progress: &dyn Progress,
    ) -> Result<Vec<Row>, AblationError> {
        ladder()
            .iter()
            .map(|step| self.run_step(step, models, progress))
            .collect()
    }

    /// Runs and scores one step, and its oracle.
    pub fn run_step(
        &self,
        step: &Step,
        models: &PipelineModels,
        progress: &dyn Progress,
    ) -> Result<Row, AblationError> {
        let cfg = PipelineConfig::from_stages(step.stages);
        let run_err = |source| AblationError::Run {
            step: step.name.to_string(),
            source,
        };
        progress.step_started(step, self.sequences.len());
        let clock = Instant::now();
        let answered =
            run_dataset_with_ground(&self.sequences, Some(&self.queries), &cfg, models, &|s| {
                progress.sequence_done(s)
            })
            .map_err(run_err)?;
        let secs = clock.elapsed().as_secs_f64();
        progress.step_run(step);
        // The seed method has its own tracker and finish: no oracle of the staged pipeline
        // stands for it, so its row has none.
        let oracle = if cfg.stages.seed {
            None
        } else {
            Some(self.oracle(&answered, &cfg, models).map_err(run_err)?)
        };
        let results: Vec<SequenceResult> = answered.into_iter().map(|(r, _)| r).collect();
        let rep = self.score(step, &results)?;
        let oracle_rep = match &oracle {
            Some(o) => Some(self.score(step, o)?),
            None => None,
        };
        let oracle_mse = oracle_rep.as_ref().map(|r| r.mse);
        let (c, per_sequence) = self.figures(&results, &cfg, &rep, oracle_rep.as_ref());
        let row = Row {
            name: step.name.to_string(),
            mse: rep.mse,
            rmse: rep.rmse,
            accuracy: rep.accuracy,
            precision: c.precision(),
            recall: c.recall(),
            ms_per_seq: 1e3 * secs / results.len().max(1) as f64,
            oracle_mse,
            near_truth_used: mean_of(per_sequence.iter().map(|f| f.near_truth_used)),
            covered: mean_of(per_sequence.iter().map(|f| f.covered)),
            per_sequence,
            type_variants: self.type_variants(&results, models),
        };
        progress.step_done(&row);
        Ok(row)
    }

    /// The detection counts over the sequences with truth, and each one's figures.
    fn figures(
        &self,
        results: &[SequenceResult],
        cfg: &PipelineConfig,
        rep: &EvalReport,
        oracle_rep: Option<&EvalReport>,
    ) -> (DetectionCounts, Vec<SequenceFigures>) {
        let mut c = DetectionCounts::default();
        let mut per_sequence = Vec::new();
        for r in results {
            if let Some(t) = self.truths.get(&r.name) {
                c.add(&detection_counts(
                    r,
                    t,
                    f64::from(cfg.threshold),
                    self.cfg.label_m,
                    self.cfg.recall_window_us,
                ));
                per_sequence.extend(SequenceFigures::of(
                    r,
                    t,
                    &self.cfg.oracle_radius,
                    rep,
                    oracle_rep,
                ));
            }
        }
        (c, per_sequence)
    }

    /// The oracle's answer for each of the step's answers (in parallel, in their order).
    fn oracle(
        &self,
        answered: &[(SequenceResult, Option<GroundMap>)],
        cfg: &PipelineConfig,
        models: &PipelineModels,
    ) -> Result<Vec<SequenceResult>, PipelineError> {
        use rayon::prelude::*;
        let none = Truth::default();
        answered
            .par_iter()
            .map(|(r, ground)| {
                let truth = self.truths.get(&r.name).unwrap_or(&none);
                oracle::answer(
                    r,
                    ground.as_ref(),
                    truth,
                    &self.cfg.oracle_radius,
                    cfg,
                    models,
                )
            })
            .collect()
    }

    /// The type stage's variants scored against each sequence's true type (its truth rows'
    /// first class).
    fn type_variants(
        &self,
        results: &[SequenceResult],
        models: &PipelineModels,
    ) -> Vec<TypeVariant> {
        let Some(vm) = &models.vision else {
            return Vec::new();
        };
        let mut truth: BTreeMap<&str, mmuav_core::UavType> = BTreeMap::new();
        for r in &self.truth {
            if let Some(c) = r.class {
                truth.entry(r.sequence.as_str()).or_insert(c);
            }
        }
        let staged: Vec<(&crate::vision::TypeOutcome, mmuav_core::UavType)> = results
            .iter()
            .filter_map(|r| Some((r.type_stage.as_ref()?, *truth.get(r.name.as_str())?)))
            .collect();
        if staged.is_empty() {
            return Vec::new();
        }
        let outcomes: Vec<_> = staged.iter().map(|(o, _)| *o).collect();
        let prior = models.uav_type.prior.unwrap_or(mmuav_core::UavType::Mavic3);
        crate::vision::variants(&outcomes, vm.config.lidar_weight, prior)
            .into_iter()
            .map(|(name, answers)| {
                let right = answers
                    .iter()
                    .zip(&staged)
                    .filter(|(a, (_, t))| *a == t)
                    .count();
                TypeVariant {
                    name: name.to_string(),
                    accuracy: right as f64 / staged.len() as f64,
                    sequences: staged.len(),
                }
            })
            .collect()
    }

    /// The challenge's scoring of a step's answers.
    fn score(&self, step: &Step, results: &[SequenceResult]) -> Result<EvalReport, AblationError> {
        evaluate(&submission_rows(results), &self.truth, self.cfg.eval).map_err(|source| {
            AblationError::Score {
                step: step.name.to_string(),
                source,
            }
        })
    }
}

/// The truth of each sequence of a truth CSV (rows without a position are left out).
pub fn truth_by_sequence(rows: &[ResultRow], max_gap_us: i64) -> BTreeMap<String, Truth> {
    let mut m: BTreeMap<String, Vec<Stamped<Point>>> = BTreeMap::new();
    for r in rows {
        if let Some(p) = r.position {
            m.entry(r.sequence.clone())
                .or_default()
                .push(Stamped::new(r.t, p));
        }
    }
    m.into_iter()
        .map(|(k, v)| (k, Truth::new(v, max_gap_us)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names of the fields two stage sets differ in.
    fn differing(a: &Stages, b: &Stages) -> Vec<&'static str> {
        let mut d = Vec::new();
        for (name, differs) in [
            ("seed", a.seed != b.seed),
            ("detection", a.detection != b.detection),
            ("classifier", a.classifier != b.classifier),
            ("centre", a.centre != b.centre),
            ("bias", a.bias != b.bias),
            ("fusion", a.fusion != b.fusion),
            ("finish", a.finish != b.finish),
        ] {
            if differs {
                d.push(name);
            }
        }
        d
    }

    #[test]
    fn the_ladder_goes_from_the_public_code_to_the_full_method_one_change_at_a_time() {
        let l = ladder();
        let names: Vec<&str> = l.iter().map(|s| s.name).collect();
        assert_eq!(
            names,
            [
                "seed (the public code)",
                "report (formerly original)",
                "+ background suppression, per-frame windows",
                "+ attention-LSTM classifier (15 features)",
                "+ PointNet centre regression",
                "+ polynomial bias correction",
                "+ radar fusion, GNN tracker",
                "+ completion: smoothing spline, bounded extrapolation",
                "+ RTS smoother instead of the spline (full)",
            ]
        );
        assert_eq!(l[0].stages, Stages::SEED);
        assert_eq!(l[1].stages, Stages::REPORT);
        assert_eq!(l[l.len() - 1].stages, Stages::FULL);
        // What each step changes, field by field, written out by hand.
        let expected: [&[&str]; 8] = [
            &["seed"],
            &["detection", "classifier", "centre", "bias"],
            &["classifier"],
            &["centre"],
            &["bias"],
            &["fusion"],
            &["finish"],
            &["finish"],
        ];
        for (w, want) in l.windows(2).zip(expected) {
            assert_eq!(differing(&w[0].stages, &w[1].stages), want, "{}", w[1].name);
        }
        // The new front end starts with every learned stage off; each later step switches on
        // what it names.
        assert!(l[0].stages.seed && l.iter().skip(1).all(|s| !s.stages.seed));
        let s = &l[2].stages;
        assert!(s.detection && !s.classifier && !s.centre && !s.bias && !s.fusion);
        assert!(l[3].stages.classifier && l[4].stages.centre && l[5].stages.bias);
        assert!(l[6].stages.fusion && l[6].stages.finish == Finish::Report);
        assert_eq!(l[7].stages.finish, Finish::Spline);
        assert_eq!(l[8].stages.finish, Finish::Rts);
    }

    #[test]
    fn every_change_is_the_one_its_step_names() {
        for w in ladder().windows(2) {
            assert_eq!(w[1].change.apply(w[0].stages), w[1].stages);
            assert_ne!(w[0].stages, w[1].stages, "{} changes nothing", w[1].name);
        }
    }

    #[test]
    fn truth_is_grouped_by_sequence_and_interpolated() {
        let row = |seq: &str, t: i64, x: Option<f64>| ResultRow {
            sequence: seq.to_string(),
            t: Timestamp::from_micros(t),
            position: x.map(|x| Point::new(x, 0.0, 0.0)),
            class: None,
        };
        let rows = [
            row("b", 200, Some(2.0)),
            row("a", 0, Some(0.0)),
            row("b", 0, Some(0.0)),
            row("a", 100, None),
            row("b", 1_000, Some(10.0)),
        ];
        let t = truth_by_sequence(&rows, 500);
        assert_eq!(t.keys().collect::<Vec<_>>(), ["a", "b"]);
        assert_eq!(t["a"].samples().len(), 1);
        let b = &t["b"];
        assert_eq!(b.at(Timestamp::from_micros(100)).map(|p| p.x), Some(1.0));
        // 800 µs between the last two samples: wider than the gap allowed.
        assert_eq!(b.at(Timestamp::from_micros(600)), None);
    }

    #[test]
    fn a_missing_truth_file_is_named() {
        let dir = std::env::temp_dir().join("mmuav-ablation-no-such-root");
        let Err(e) = Ablation::open(&dir, "test", AblationConfig::default()) else {
            panic!("opened a root without a truth file");
        };
        assert!(e.to_string().contains("test_truth.csv"), "{e}");
    }
}
