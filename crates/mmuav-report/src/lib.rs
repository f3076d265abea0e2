//! Plots and a self-contained HTML report of trajectories, detections and scores.
//!
//! [`write_report`] turns a plain-data [`ReportInput`] into `index.html` and one SVG file per
//! plot under `plots/`, drawn with `plotters`. The page opens offline (no external URL, no
//! script), every file is written atomically, and the same input always gives the same bytes.

pub mod analysis;
mod fsio;
pub mod html;
pub mod model;
pub mod plots;
mod view;

use std::path::{Path, PathBuf};

pub use analysis::{ErrorSample, ErrorStats, Stretch};
pub use fsio::write_atomic;
pub use model::{
    AblationRow, KeyframeCrop, ReportInput, Scores, SensorDetection, SequenceReport,
    SequenceScores, TimedPoint, TypeVote, PLAUSIBLE_M,
};

use html::SeqPlots;
use view::SeqView;

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot draw the {plot} plot: {message}")]
    Plot { plot: String, message: String },
}

/// What [`write_report`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportSummary {
    /// `out_dir/index.html`.
    pub index: PathBuf,
    /// Every plot file written, in page order.
    pub plots: Vec<PathBuf>,
    /// Sequences in the report.
    pub sequences: usize,
    /// Things the reader should know (skipped non-finite points, thinned detections).
    pub warnings: Vec<String>,
}

/// Folder of the plot files inside the report folder.
pub const PLOTS_DIR: &str = "plots";

/// A file-name-safe form of a sequence name: ASCII letters, digits, `-` and `_`, at most 40.
fn slug(name: &str) -> String {
    let mut s = String::new();
    for c in name.chars() {
        let c = if c.is_ascii_alphanumeric() || c == '_' {
            c.to_ascii_lowercase()
        } else {
            '-'
        };
        if c == '-' && (s.is_empty() || s.ends_with('-')) {
            continue;
        }
        s.push(c);
        if s.len() >= 40 {
            break;
        }
    }
    while s.ends_with('-') {
        s.pop();
    }
    if s.is_empty() {
        "seq".to_string()
    } else {
        s
    }
}

/// Writes `out_dir/index.html` and its plots under `out_dir/plots/` (created as needed).
///
/// Plots are written first and the page last, so a page never refers to a missing plot. Plot
/// files are named `NNN-<sequence>-<kind>.svg` by the sequence's position; files of an earlier
/// What the reader should know about one sequence: skipped, left-out and thinned points.
fn view_warnings(v: &SeqView) -> Vec<String> {
    let name = &v.seq.name;
    let mut w = Vec::new();
    if v.skipped > 0 {
        w.push(format!(
            "sequence {name:?}: {} non-finite points skipped",
            v.skipped
        ));
    }
    if v.implausible > 0 {
        w.push(format!(
            "sequence {name:?}: {}",
            html::implausible_note(v.implausible)
        ));
    }
    if v.n_drawn < v.n_detections {
        w.push(format!(
            "sequence {name:?}: {} of {} detections drawn",
            v.n_drawn, v.n_detections
        ));
    }
    w
}

/// report in the same folder that this one does not name are left in place.
pub fn write_report(input: &ReportInput, out_dir: &Path) -> Result<ReportSummary, ReportError> {
    let plots_dir = out_dir.join(PLOTS_DIR);
    fsio::create_dir(&plots_dir)?;

    let views: Vec<SeqView> = input.sequences.iter().map(SeqView::new).collect();
    let mut written = Vec::new();
    let mut seq_plots = Vec::new();
    let mut warnings = Vec::new();
    for (i, v) in views.iter().enumerate() {
        let stem = format!("{i:03}-{}", slug(&v.seq.name));
        let mut put = |kind: &str, svg: String| -> Result<String, ReportError> {
            let file = format!("{stem}-{kind}.svg");
            let path = plots_dir.join(&file);
            write_atomic(&path, svg.as_bytes())?;
            written.push(path);
            Ok(format!("{PLOTS_DIR}/{file}"))
        };
        let top_frame = plots::top_frame(v);
        let top = put("top", plots::top_view(v, &top_frame)?)?;
        let altitude = put("altitude", plots::altitude(v)?)?;
        let error = if v.has_truth() {
            Some(put("error", plots::error_over_time(v)?)?)
        } else {
            None
        };
        let detections = put("detections", plots::detections_over_time(v)?)?;
        seq_plots.push(SeqPlots {
            top,
            top_frame,
            altitude,
            error,
            detections,
        });
        warnings.extend(view_warnings(v));
    }

    let page = html::page(input, &views, &seq_plots);
    let index = out_dir.join("index.html");
    write_atomic(&index, page.as_bytes())?;
    Ok(ReportSummary {
        index,
        plots: written,
        sequences: views.len(),
        warnings,
    })
}

/// Reads a [`ReportInput`] from JSON text (what the CLI passes).
pub fn input_from_json(text: &str) -> Result<ReportInput, serde_json::Error> {
    serde_json::from_str(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input() -> ReportInput {
        let truth: Vec<TimedPoint> = (0..50)
            .map(|i| TimedPoint::new(1_000_000 + i * 100_000, i as f64, 2.0, 10.0))
            .collect();
        let estimate: Vec<TimedPoint> = (0..50)
            .map(|i| {
                let bump = if (20..25).contains(&i) { 4.0 } else { 0.1 };
                TimedPoint::new(1_000_000 + i * 100_000, i as f64 + bump, 2.0, 10.0)
            })
            .collect();
        ReportInput {
            title: "t <&>".into(),
            sequences: vec![SequenceReport {
                name: "seq 1/ä".into(),
                estimate,
                truth,
                detections: vec![SensorDetection {
                    t_us: 1_000_000,
                    x: 1.0,
                    y: 2.0,
                    z: 3.0,
                    sensor: "radar".into(),
                    score: 0.5,
                    used: false,
                }],
                class_pred: Some("Mavic3".into()),
                class_truth: Some("mavic3".into()),
                type_vote: Some(TypeVote {
                    keyframes: vec![
                        KeyframeCrop {
                            t_us: 1_200_000,
                            image: "data:image/png;base64,iVBORw0KGgo=".into(),
                            probs: [0.1, 0.7, 0.1, 0.1],
                        },
                        KeyframeCrop {
                            t_us: 1_500_000,
                            image: "javascript:alert(1)".into(),
                            probs: [0.6, 0.2, 0.1, 0.1],
                        },
                    ],
                    scores: [0.35, 0.45, 0.1, 0.1],
                    decided_by: "images".into(),
                    group: vec!["seq 1/ä".into(), "seq <2>".into()],
                }),
            }],
            notes: vec!["note <b>".into()],
            ..Default::default()
        }
    }

    fn read_all(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut out = vec![(
            "index.html".to_string(),
            std::fs::read(dir.join("index.html")).unwrap(),
        )];
        let mut names: Vec<_> = std::fs::read_dir(dir.join(PLOTS_DIR))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        for n in names {
            let bytes = std::fs::read(dir.join(PLOTS_DIR).join(&n)).unwrap();
            out.push((n, bytes));
        }
        out
    }

    #[test]
    fn deterministic_bytes() {
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        let sa = write_report(&input(), a.path()).unwrap();
        let sb = write_report(&input(), b.path()).unwrap();
        assert_eq!(sa.plots.len(), 4);
        assert_eq!(sb.sequences, 1);
        let fa = read_all(a.path());
        assert_eq!(fa, read_all(b.path()));
        // Writing again into the same folder gives the same bytes too.
        write_report(&input(), a.path()).unwrap();
        assert_eq!(fa, read_all(a.path()));
    }

    #[test]
    fn page_escapes_and_shows_stretch() {
        let dir = tempfile::tempdir().unwrap();
        write_report(&input(), dir.path()).unwrap();
        let page = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
        assert!(page.contains("t &lt;&amp;&gt;"));
        assert!(page.contains("note &lt;b&gt;"));
        assert!(!page.contains("<b>\n"));
        assert!(page.contains("Worst stretches"));
        // The type vote: what decided, over which group (escaped), each keyframe with its
        // best type; an image that is not a PNG data URI is not put in the page.
        assert!(page.contains("decided by images over the fused group (seq 1/ä, seq &lt;2&gt;)"));
        assert!(page.contains("Mavic 3 0.35 · M30 0.45"));
        assert!(page.contains("src=\"data:image/png;base64,iVBORw0KGgo=\""));
        assert!(page.contains("M30 0.70") && page.contains("Mavic 3 0.60"));
        assert!(!page.contains("javascript:"));
        assert!(page.contains("(frame not readable)"));
        // The bump at samples 20..25 (2.0 s to 2.4 s after t0) is the one stretch.
        assert!(
            page.contains("<td>1</td><td>2.00</td><td>2.40</td>"),
            "{page}"
        );
        assert!(page.contains("plots/000-seq-1-top.svg"));
    }

    #[test]
    fn slugs() {
        assert_eq!(slug("seq 1/ä"), "seq-1");
        assert_eq!(slug("///"), "seq");
        assert_eq!(slug("Sim_Test-03"), "sim_test-03");
        assert_eq!(slug(&"x".repeat(100)).len(), 40);
    }

    #[test]
    fn json_round_trip_with_defaults() {
        let i = input_from_json(
            r#"{"title":"x","sequences":[{"name":"a","detections":[{"t_us":1,"x":0,"y":0,"z":1,"sensor":"avia"}]}]}"#,
        )
        .unwrap();
        assert!(i.sequences[0].detections[0].used);
        assert_eq!(i.sequences[0].detections[0].score, 1.0);
        let text = serde_json::to_string(&input()).unwrap();
        assert_eq!(input_from_json(&text).unwrap(), input());
    }

    #[test]
    fn empty_and_degenerate_inputs() {
        let dir = tempfile::tempdir().unwrap();
        let s = write_report(&ReportInput::default(), dir.path()).unwrap();
        assert!(s.plots.is_empty());
        assert!(dir.path().join("index.html").exists());

        let nan = TimedPoint::new(5, f64::NAN, 0.0, f64::INFINITY);
        let same = TimedPoint::new(5, 3.0, 3.0, 3.0);
        let input = ReportInput {
            title: String::new(),
            sequences: vec![
                SequenceReport::default(),
                SequenceReport {
                    name: "all equal".into(),
                    estimate: vec![same, same, nan],
                    truth: vec![same, nan],
                    ..Default::default()
                },
                SequenceReport {
                    name: "only nan".into(),
                    estimate: vec![nan],
                    truth: vec![nan],
                    detections: vec![SensorDetection {
                        t_us: 0,
                        x: f64::NAN,
                        y: 0.0,
                        z: 0.0,
                        sensor: "x".into(),
                        score: f64::NAN,
                        used: true,
                    }],
                    ..Default::default()
                },
            ],
            scores: Some(Scores {
                mse: f64::NAN,
                ..Default::default()
            }),
            ablation: vec![AblationRow {
                name: "a".into(),
                mse: f64::INFINITY,
                rmse: f64::NAN,
                ..Default::default()
            }],
            notes: vec![],
        };
        let s = write_report(&input, dir.path()).unwrap();
        assert_eq!(s.sequences, 3);
        assert_eq!(s.warnings.len(), 2, "{:?}", s.warnings);
        for p in &s.plots {
            let svg = std::fs::read_to_string(p).unwrap();
            assert!(svg.trim_end().ends_with("</svg>"));
            assert!(!svg.contains("NaN"), "{}", p.display());
        }
    }

    #[test]
    fn extreme_values_do_not_panic() {
        let big = TimedPoint::new(i64::MAX, 1e308, -1e308, 1e300);
        let small = TimedPoint::new(i64::MIN, -1e308, 1e308, -1e300);
        let input = ReportInput {
            title: "extreme".into(),
            sequences: vec![SequenceReport {
                name: "x".into(),
                estimate: vec![big, small],
                truth: vec![small, big],
                detections: vec![SensorDetection {
                    t_us: 0,
                    x: 1e308,
                    y: 1e308,
                    z: 1e308,
                    sensor: "radar".into(),
                    score: 1.0,
                    used: true,
                }],
                ..Default::default()
            }],
            ..Default::default()
        };
        let dir = tempfile::tempdir().unwrap();
        let s = write_report(&input, dir.path()).unwrap();
        // Every point lies beyond the plausibility bound: no truth is left, so no error plot.
        assert_eq!(s.plots.len(), 3);
        assert!(
            s.warnings
                .iter()
                .any(|w| w.contains("5 points beyond ±1000000 m left out")),
            "{:?}",
            s.warnings
        );
    }

    #[test]
    fn reports_unwritable_folder() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a-file");
        std::fs::write(&file, b"x").unwrap();
        let err = write_report(&ReportInput::default(), &file).unwrap_err();
        assert!(matches!(err, ReportError::Io { .. }), "{err}");
    }
}
