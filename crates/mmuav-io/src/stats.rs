//! Per-modality statistics of a sequence or a whole split, so simulated and real data can be
//! compared side by side (`mmuav stats`). Camera frames are counted from the index, never
//! decoded: only the first frame's header is read, for the frame size.

use std::fmt::Write as _;
use std::path::Path;

use mmuav_core::{Modality, Timestamp};

use crate::{Dataset, IoError, Sequence};

/// Statistics of one point-cloud modality over one or more sequences.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct StreamStats {
    pub modality: String,
    pub sequences: usize,
    pub frames: usize,
    /// Messages per second (frames over the time spanned, per sequence, summed).
    pub rate_hz: f64,
    /// Real (non-padding, finite) points per frame.
    pub points_min: usize,
    pub points_median: usize,
    pub points_max: usize,
    pub points_mean: f64,
    pub empty_frames: usize,
    /// Stored rows per frame (with padding), min and max.
    pub rows_min: usize,
    pub rows_max: usize,
    /// Non-finite rows dropped.
    pub non_finite_rows: usize,
    /// Horizontal range of all points, 5/50/95 %, metres.
    pub hrange_p5_50_95: [f64; 3],
    /// 3-D range of all points, 5/50/95/99 %, metres.
    pub range_p5_50_95_99: [f64; 4],
    /// z of all points, 1/50/95/99 %, metres.
    pub z_p1_50_95_99: [f64; 4],
}

/// Statistics of every point-cloud modality, plus the ground truth's rate where present.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SequenceStats {
    pub path: String,
    pub sequences: usize,
    pub seconds: f64,
    pub streams: Vec<StreamStats>,
    pub truth_frames: usize,
    pub truth_rate_hz: f64,
    pub skipped_files: usize,
    /// The camera frames, where at least one sequence has an `Image/` folder (absent from the
    /// JSON otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub image: Option<ImageStats>,
}

/// The camera frames of the sequences that have an `Image/` folder, from the index alone.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ImageStats {
    pub sequences: usize,
    pub frames: usize,
    /// Frames per second (per sequence, averaged).
    pub rate_hz: f64,
    /// Width and height of the first frame, from its header; `None` where there is no frame.
    pub size: Option<(u32, u32)>,
}

impl SequenceStats {
    pub fn stream(&self, m: Modality) -> Option<&StreamStats> {
        self.streams.iter().find(|s| s.modality == m.short())
    }
}

/// Statistics of a sequence, split or dataset root.
pub fn sequence_stats(path: &Path) -> Result<SequenceStats, IoError> {
    let ds = Dataset::open(path)?;
    stats_of(&path.display().to_string(), &ds.sequences)
}

/// Statistics over a set of sequences.
pub fn stats_of(label: &str, seqs: &[Sequence]) -> Result<SequenceStats, IoError> {
    let mut out = SequenceStats {
        path: label.to_string(),
        sequences: seqs.len(),
        ..Default::default()
    };
    for m in Modality::POINT_SENSORS {
        let mut counts = Vec::new();
        let mut rows = Vec::new();
        let (mut hr, mut rr, mut zz) = (Vec::new(), Vec::new(), Vec::new());
        let mut st = StreamStats {
            modality: m.short().to_string(),
            ..Default::default()
        };
        for s in seqs {
            if !s.has(m) {
                continue;
            }
            st.sequences += 1;
            st.rate_hz += rate(s.frames(m).iter().map(|f| f.t));
            for f in s.frames(m) {
                let c = crate::npy::read_points(&f.path)?;
                counts.push(c.points.len());
                rows.push(c.notes.stored_rows);
                st.non_finite_rows += c.notes.non_finite_rows;
                for p in &c.points {
                    let h = p.x.hypot(p.y);
                    hr.push(h);
                    rr.push(h.hypot(p.z));
                    zz.push(p.z);
                }
            }
        }
        if st.sequences == 0 {
            continue;
        }
        st.rate_hz /= st.sequences as f64;
        st.frames = counts.len();
        st.empty_frames = counts.iter().filter(|&&c| c == 0).count();
        st.points_mean = if counts.is_empty() {
            0.0
        } else {
            counts.iter().sum::<usize>() as f64 / counts.len() as f64
        };
        rows.sort_unstable();
        st.rows_min = rows.first().copied().unwrap_or(0);
        st.rows_max = rows.last().copied().unwrap_or(0);
        counts.sort_unstable();
        st.points_min = counts.first().copied().unwrap_or(0);
        st.points_max = counts.last().copied().unwrap_or(0);
        st.points_median = counts.get(counts.len() / 2).copied().unwrap_or(0);
        st.hrange_p5_50_95 = percentiles(&mut hr, [5.0, 50.0, 95.0]);
        st.range_p5_50_95_99 = percentiles(&mut rr, [5.0, 50.0, 95.0, 99.0]);
        st.z_p1_50_95_99 = percentiles(&mut zz, [1.0, 50.0, 95.0, 99.0]);
        out.streams.push(st);
    }
    let mut span = 0.0;
    for s in seqs {
        let times = Modality::POINT_SENSORS
            .iter()
            .flat_map(|m| s.frames(*m).iter().map(|f| f.t));
        if let (Some(a), Some(b)) = (times.clone().min(), times.max()) {
            span += b.secs_since(a);
        }
        out.truth_frames += s.frames(Modality::GroundTruth).len();
        out.truth_rate_hz += rate(s.frames(Modality::GroundTruth).iter().map(|f| f.t));
        out.skipped_files += s.skipped().count();
    }
    out.seconds = span;
    if !seqs.is_empty() {
        out.truth_rate_hz /= seqs.len() as f64;
    }
    out.image = image_stats(seqs)?;
    Ok(out)
}

/// The image frames' count, rate and size, where any sequence has `Image/`.
fn image_stats(seqs: &[Sequence]) -> Result<Option<ImageStats>, IoError> {
    let mut st = ImageStats::default();
    for s in seqs.iter().filter(|s| s.has(Modality::Image)) {
        let frames = s.frames(Modality::Image);
        st.sequences += 1;
        st.frames += frames.len();
        st.rate_hz += rate(frames.iter().map(|f| f.t));
        if let (None, Some(first)) = (st.size, frames.first()) {
            st.size = Some(crate::image::frame_size(&first.path)?);
        }
    }
    if st.sequences == 0 {
        return Ok(None);
    }
    st.rate_hz /= st.sequences as f64;
    Ok(Some(st))
}

/// Messages per second of a time-sorted stream: (n - 1) over the span.
fn rate(times: impl Iterator<Item = Timestamp>) -> f64 {
    let v: Vec<Timestamp> = times.collect();
    match (v.first(), v.last()) {
        (Some(a), Some(b)) if v.len() > 1 && b > a => (v.len() - 1) as f64 / b.secs_since(*a),
        _ => 0.0,
    }
}

/// Nearest-rank percentiles; zeros for an empty set.
pub fn percentiles<const N: usize>(values: &mut [f64], ps: [f64; N]) -> [f64; N] {
    let mut out = [0.0; N];
    if values.is_empty() {
        return out;
    }
    values.sort_unstable_by(f64::total_cmp);
    let n = values.len();
    for (o, p) in out.iter_mut().zip(ps) {
        let i = ((p / 100.0) * (n - 1) as f64).round() as usize;
        *o = values[i.min(n - 1)];
    }
    out
}

/// The statistics of one or more datasets as a table, one column each.
pub fn format_table(all: &[SequenceStats]) -> String {
    let mut s = String::new();
    let w = 26;
    let _ = write!(s, "{:<28}", "");
    for st in all {
        let n = st.path.chars().count();
        let label = if n > w {
            format!("…{}", st.path.chars().skip(n + 1 - w).collect::<String>())
        } else {
            st.path.clone()
        };
        let _ = write!(s, "{label:>w$}  ");
    }
    s.push('\n');
    let line = |s: &mut String, name: &str, f: &dyn Fn(&SequenceStats) -> String| {
        let _ = write!(s, "{name:<28}");
        for st in all {
            let _ = write!(s, "{:>w$}  ", f(st));
        }
        s.push('\n');
    };
    line(&mut s, "sequences", &|st| st.sequences.to_string());
    line(&mut s, "seconds", &|st| format!("{:.1}", st.seconds));
    line(&mut s, "truth frames (rate Hz)", &|st| {
        format!("{} ({:.1})", st.truth_frames, st.truth_rate_hz)
    });
    line(&mut s, "skipped files", &|st| st.skipped_files.to_string());
    for m in Modality::POINT_SENSORS {
        let _ = writeln!(s, "[{}]", m.folder());
        let get = |st: &SequenceStats, f: &dyn Fn(&StreamStats) -> String| {
            st.stream(m).map_or("-".to_string(), f)
        };
        line(&mut s, "  frames (rate Hz)", &|st| {
            get(st, &|x| format!("{} ({:.2})", x.frames, x.rate_hz))
        });
        line(&mut s, "  rows stored min..max", &|st| {
            get(st, &|x| format!("{}..{}", x.rows_min, x.rows_max))
        });
        line(&mut s, "  points min/median/max", &|st| {
            get(st, &|x| {
                format!("{}/{}/{}", x.points_min, x.points_median, x.points_max)
            })
        });
        line(&mut s, "  points mean", &|st| {
            get(st, &|x| format!("{:.1}", x.points_mean))
        });
        line(&mut s, "  empty frames", &|st| {
            get(st, &|x| x.empty_frames.to_string())
        });
        line(&mut s, "  non-finite rows", &|st| {
            get(st, &|x| x.non_finite_rows.to_string())
        });
        line(&mut s, "  horiz range p5/50/95 m", &|st| {
            get(st, &|x| fmt3(&x.hrange_p5_50_95))
        });
        line(&mut s, "  range p5/50/95/99 m", &|st| {
            get(st, &|x| fmt3(&x.range_p5_50_95_99))
        });
        line(&mut s, "  z p1/50/95/99 m", &|st| {
            get(st, &|x| fmt3(&x.z_p1_50_95_99))
        });
    }
    image_lines(&mut s, all, &line);
    s
}

/// One row of the table: a name, then one cell per column.
type Line<'a> = dyn Fn(&mut String, &str, &dyn Fn(&SequenceStats) -> String) + 'a;

/// The `[Image]` section, where any column has camera frames (none otherwise, so tables of
/// sequences without images are as before).
fn image_lines(s: &mut String, all: &[SequenceStats], line: &Line<'_>) {
    if !all.iter().any(|st| st.image.is_some()) {
        return;
    }
    let _ = writeln!(s, "[{}]", Modality::Image.folder());
    let get = |st: &SequenceStats, f: &dyn Fn(&ImageStats) -> String| {
        st.image.as_ref().map_or("-".to_string(), f)
    };
    line(s, "  frames (rate Hz)", &|st| {
        get(st, &|x| format!("{} ({:.2})", x.frames, x.rate_hz))
    });
    line(s, "  frame size", &|st| {
        get(st, &|x| {
            x.size.map_or("-".into(), |(w, h)| format!("{w}x{h}"))
        })
    });
}

fn fmt3(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.1}"))
        .collect::<Vec<_>>()
        .join("/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let mut v: Vec<f64> = (0..=100).rev().map(f64::from).collect();
        assert_eq!(
            percentiles(&mut v, [0.0, 5.0, 50.0, 100.0]),
            [0.0, 5.0, 50.0, 100.0]
        );
        assert_eq!(percentiles(&mut [], [50.0]), [0.0]);
    }
}
