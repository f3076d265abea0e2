//! The per-sequence plots, drawn with `plotters` into SVG strings: top view, altitude over
//! time, error over time and detections by sensor over time. Every plot draws axes even when it
//! has no data, so the page layout never changes shape.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::analysis::padded_range;
use crate::model::{SensorDetection, TimedPoint};
use crate::view::SeqView;
use crate::ReportError;

/// Pixel size of every plot.
pub const PLOT_SIZE: (u32, u32) = (640, 420);

const FONT: &str = "sans-serif";
const ESTIMATE: RGBColor = RGBColor(214, 39, 40);
const TRUTH: RGBColor = RGBColor(40, 40, 40);
const GRID: RGBColor = RGBColor(225, 228, 232);
const GRID_BOLD: RGBColor = RGBColor(200, 204, 210);
const REJECTED: RGBColor = RGBColor(120, 120, 120);
const UNKNOWN_SENSOR_COLOURS: [RGBColor; 5] = [
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

// Label and margin sizes, also used to guess the plotting area for an equal-aspect top view.
const MARGIN: u32 = 12;
const CAPTION: u32 = 22;
const X_LABEL_AREA: u32 = 44;
const Y_LABEL_AREA: u32 = 60;

type DrawResult = Result<(), DrawingAreaErrorKind<std::io::Error>>;
type Area<'b> = DrawingArea<SVGBackend<'b>, Shift>;
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The colour of a sensor's markers: fixed for the rig's sensors, cycled for others (by their
/// position among the sensors of the sequence).
pub fn sensor_colour(sensor: &str, index: usize) -> RGBColor {
    match sensor {
        "mid360" => RGBColor(31, 119, 180),
        "avia" => RGBColor(255, 127, 14),
        "radar" => RGBColor(44, 160, 44),
        _ => UNKNOWN_SENSOR_COLOURS[index % UNKNOWN_SENSOR_COLOURS.len()],
    }
}

fn render(
    name: &str,
    draw: impl for<'b> FnOnce(&Area<'b>) -> DrawResult,
) -> Result<String, ReportError> {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, PLOT_SIZE).into_drawing_area();
        let result = root
            .fill(&WHITE)
            .and_then(|_| draw(&root))
            .and_then(|_| root.present());
        result.map_err(|e| ReportError::Plot {
            plot: name.to_string(),
            message: e.to_string(),
        })?;
    }
    Ok(buf)
}

/// The largest axis end passed to plotters: far beyond any plausible coordinate
/// ([`crate::PLAUSIBLE_M`]) or time span (about 2e13 s), far below where its key-point search
/// stops terminating (ranges near `f64::MAX`). Not tuned.
const AXIS_LIMIT: f64 = 1e15;

/// An axis range plotters can draw: `r` when both ends are finite, within ±[`AXIS_LIMIT`] and
/// apart; else `(-1, 1)` (only reachable by hostile input, which the views already filter).
fn axis(r: (f64, f64)) -> (f64, f64) {
    let ok = |v: f64| v.is_finite() && v.abs() <= AXIS_LIMIT;
    if ok(r.0) && ok(r.1) && r.1 > r.0 {
        r
    } else {
        (-1.0, 1.0)
    }
}

/// A chart over the ranges `x` and `y`, each made safe by [`axis`].
fn chart_on<'a, 'b>(
    root: &'a Area<'b>,
    caption: &str,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<Chart<'a, 'b>, DrawingAreaErrorKind<std::io::Error>> {
    let (x, y) = (axis(x), axis(y));
    builder(root, caption).build_cartesian_2d(x.0..x.1, y.0..y.1)
}

/// `base` with what the plot leaves out in parentheses: `extra` (if any), then the points
/// beyond the plausibility bound.
fn caption_with(base: &str, extra: Option<String>, view: &SeqView) -> String {
    let mut notes: Vec<String> = extra.into_iter().collect();
    match view.implausible {
        0 => {}
        1 => notes.push("1 implausible point left out".to_string()),
        n => notes.push(format!("{n} implausible points left out")),
    }
    if notes.is_empty() {
        base.to_string()
    } else {
        format!("{base} ({})", notes.join(", "))
    }
}

fn builder<'a, 'b>(root: &'a Area<'b>, caption: &str) -> ChartBuilder<'a, 'b, SVGBackend<'b>> {
    let mut b = ChartBuilder::on(root);
    b.caption(caption, (FONT, CAPTION).into_font().style(FontStyle::Bold))
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA);
    b
}

macro_rules! mesh {
    ($chart:expr, $x:expr, $y:expr) => {
        $chart
            .configure_mesh()
            .x_desc($x)
            .y_desc($y)
            .bold_line_style(GRID_BOLD)
            .light_line_style(GRID)
            .max_light_lines(1)
            .axis_desc_style((FONT, 16))
            .label_style((FONT, 14))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .draw()?
    };
}

macro_rules! legend {
    ($chart:expr, $pos:expr) => {
        $chart
            .configure_series_labels()
            .position($pos)
            .background_style(WHITE.mix(0.9))
            .border_style(GRID_BOLD)
            .label_font((FONT, 14))
            .margin(8)
            .draw()?
    };
}

/// A tick label without float noise: as few decimals as the value needs, at most 3.
fn tick(v: f64) -> String {
    if v == 0.0 {
        return "0".to_string();
    }
    let mut s = format!("{v:.3}");
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" {
        "0".to_string()
    } else {
        s
    }
}

fn line_legend(c: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
}

fn dot_legend(c: RGBColor, filled: bool) -> impl Fn((i32, i32)) -> Circle<(i32, i32), i32> {
    move |(x, y)| {
        let style = if filled {
            c.filled()
        } else {
            c.stroke_width(1)
        };
        Circle::new((x + 10, y), 4, style)
    }
}

/// A message in the middle of an empty plot.
fn empty_note(chart: &mut Chart<'_, '_>, text: &str) -> DrawResult {
    let x = chart.x_range();
    let y = chart.y_range();
    // Below the middle, clear of the rig marker at the origin.
    let at = (0.5 * (x.start + x.end), y.start + 0.3 * (y.end - y.start));
    chart.draw_series(std::iter::once(Text::new(
        text.to_string(),
        at,
        (FONT, 16)
            .into_font()
            .color(&REJECTED)
            .pos(Pos::new(HPos::Center, VPos::Center)),
    )))?;
    Ok(())
}

/// Detection markers mapped to plot coordinates: rejected ones (hollow) below used ones
/// (filled), and within each the most numerous sensor at the bottom so sparse sensors stay
/// visible. Only the detections `keep` accepts are drawn. No legend entries; see
/// [`sensor_legend`].
fn draw_markers<F, K>(chart: &mut Chart<'_, '_>, view: &SeqView, map: F, keep: K) -> DrawResult
where
    F: Fn(&SensorDetection) -> (f64, f64),
    K: Fn(&SensorDetection) -> bool,
{
    let mut order: Vec<usize> = (0..view.detections.len()).collect();
    order.sort_by_key(|&i| (std::cmp::Reverse(view.detections[i].1.len()), i));
    for used in [false, true] {
        for &i in &order {
            let (sensor, dets) = &view.detections[i];
            let c = sensor_colour(sensor, i);
            let style = if used {
                c.mix(0.85).filled()
            } else {
                c.mix(0.8).stroke_width(1)
            };
            chart.draw_series(
                dets.iter()
                    .filter(|d| d.used == used && keep(d))
                    .map(|d| Circle::new(map(d), 3, style)),
            )?;
        }
    }
    Ok(())
}

/// Legend entries for the sensors with a drawn detection (one `keep` accepts), and for
/// rejected detections when any is drawn.
fn sensor_legend<K>(chart: &mut Chart<'_, '_>, view: &SeqView, keep: K) -> DrawResult
where
    K: Fn(&SensorDetection) -> bool,
{
    for (i, (sensor, dets)) in view.detections.iter().enumerate() {
        if !dets.iter().any(|d| keep(d)) {
            continue;
        }
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label(sensor.as_str())
            .legend(dot_legend(sensor_colour(sensor, i), true));
    }
    if view
        .detections
        .iter()
        .any(|(_, d)| d.iter().any(|d| !d.used && keep(d)))
    {
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label("rejected (hollow)")
            .legend(dot_legend(REJECTED, false));
    }
    Ok(())
}

/// Truth and estimate as lines (the estimate breaks at non-finite points; a lone point is a
/// dot), with legend entries.
fn draw_track<F>(chart: &mut Chart<'_, '_>, view: &SeqView, map: F) -> DrawResult
where
    F: Fn(&TimedPoint) -> (f64, f64),
{
    if view.has_truth() {
        chart
            .draw_series(LineSeries::new(
                view.truth.iter().map(&map),
                TRUTH.stroke_width(2),
            ))?
            .label("truth")
            .legend(line_legend(TRUTH));
    }
    for (i, run) in view.estimate_runs.iter().enumerate() {
        let series = chart.draw_series(LineSeries::new(
            run.iter().map(&map),
            ESTIMATE.stroke_width(2),
        ))?;
        if i == 0 {
            series.label("estimate").legend(line_legend(ESTIMATE));
        }
    }
    chart.draw_series(
        view.estimate_runs
            .iter()
            .filter(|r| r.len() == 1)
            .map(|r| Circle::new(map(&r[0]), 3, ESTIMATE.filled())),
    )?;
    Ok(())
}

/// Every drawn point of a plot in its coordinates: detections, truth and estimate.
fn all_points<D, P>(view: &SeqView, det: D, pt: P) -> Vec<(f64, f64)>
where
    D: Fn(&SensorDetection) -> (f64, f64),
    P: Fn(&TimedPoint) -> (f64, f64),
{
    view.detections
        .iter()
        .flat_map(|(_, d)| d.iter().map(|d| det(d)))
        .chain(view.truth.iter().map(&pt))
        .chain(view.estimate_points().map(&pt))
        .collect()
}

/// The legend corner covering the fewest points (upper right on ties, then upper left, lower
/// right, lower left). A corner box is 38 % of the width and 42 % of the height.
fn legend_corner(points: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> SeriesLabelPosition {
    let w = x.1 - x.0;
    let h = y.1 - y.0;
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let mut best = (usize::MAX, SeriesLabelPosition::UpperRight);
    for (pos, right, upper) in corners {
        let n = points
            .iter()
            .filter(|(px, py)| {
                let fx = (px - x.0) / w;
                let fy = (py - y.0) / h;
                let in_x = if right { fx > 0.62 } else { fx < 0.38 };
                let in_y = if upper { fy > 0.58 } else { fy < 0.42 };
                in_x && in_y
            })
            .count();
        if n < best.0 {
            best = (n, pos);
        }
    }
    best.1
}

fn no_data(view: &SeqView) -> bool {
    view.estimate_runs.is_empty() && view.truth.is_empty() && view.n_drawn == 0
}

/// Whether a track or marker plot has any legend entry (else no empty legend box is drawn).
fn has_legend(view: &SeqView) -> bool {
    view.has_truth() || !view.estimate_runs.is_empty() || !view.detections.is_empty()
}

/// Widens the smaller of two ranges so one metre spans as many pixels on both axes.
fn equal_aspect(x: (f64, f64), y: (f64, f64), px: (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let scale = ((x.1 - x.0) / px.0).max((y.1 - y.0) / px.1);
    let widen = |r: (f64, f64), px: f64| {
        let mid = 0.5 * (r.0 + r.1);
        let half = 0.5 * scale * px;
        (mid - half, mid + half)
    };
    (widen(x, px.0), widen(y, px.1))
}

fn ranges(points: &[(f64, f64)]) -> ((f64, f64), (f64, f64)) {
    (
        padded_range(points.iter().map(|p| p.0)),
        padded_range(points.iter().map(|p| p.1)),
    )
}

/// The top view's frame reaches this fraction of the trajectory's larger side beyond it, on
/// every side; not tuned (a choice: the detections near the flight stay in view).
pub const TOP_MARGIN_FRACTION: f64 = 0.15;
/// ... and at least this far, metres (a hovering UAV's frame is not a few centimetres wide);
/// not tuned.
pub const TOP_MIN_MARGIN_M: f64 = 5.0;

/// What the top view shows: its ranges (metres, equal scale on both axes) and what falls
/// outside them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TopFrame {
    pub x: (f64, f64),
    pub y: (f64, f64),
    /// Plausible detections (before thinning) outside the frame: not drawn.
    pub clipped: usize,
    /// Whether the rig (the origin) lies inside the frame (else its marker is left out).
    pub rig_inside: bool,
    /// Whether the frame was set by the trajectory (else by every detection and the rig).
    pub on_track: bool,
}

impl TopFrame {
    /// Whether `(x, y)` lies inside the frame (edges included).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x.0 && x <= self.x.1 && y >= self.y.0 && y <= self.y.1
    }
}

/// The pixel size of the top view's plotting area (a guess from the label and margin sizes).
fn top_view_px() -> (f64, f64) {
    (
        f64::from(PLOT_SIZE.0 - 2 * MARGIN - Y_LABEL_AREA),
        f64::from(PLOT_SIZE.1 - 2 * MARGIN - X_LABEL_AREA - CAPTION - 10),
    )
}

/// The trajectory's bounding box grown by the margin on every side; `None` when that is not
/// finite.
fn around(track: &[(f64, f64)]) -> Option<((f64, f64), (f64, f64))> {
    let lo_hi = |f: fn(&(f64, f64)) -> f64| {
        track
            .iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    let (x, y) = (lo_hi(|p| p.0), lo_hi(|p| p.1));
    let side = (x.1 - x.0).max(y.1 - y.0);
    let m = (TOP_MARGIN_FRACTION * side).max(TOP_MIN_MARGIN_M);
    let (x, y) = ((x.0 - m, x.1 + m), (y.0 - m, y.1 + m));
    // A finite width implies finite ends (no track: infinite ends, a NaN width).
    ((x.1 - x.0).is_finite() && (y.1 - y.0).is_finite()).then_some((x, y))
}

/// The top view's frame: the truth and the estimate plus a margin (at equal scale), so far
/// clutter does not shrink the flight to a dot; detections outside it are counted, not drawn.
/// Without a trajectory (or where its frame would overflow) the frame holds every detection and
/// the rig.
pub fn top_frame(view: &SeqView) -> TopFrame {
    let track: Vec<(f64, f64)> = view
        .truth
        .iter()
        .chain(view.estimate_points())
        .map(|p| (p.x, p.y))
        .collect();
    let framed = around(&track);
    let on_track = framed.is_some();
    let (x, y) = framed.unwrap_or_else(|| {
        let mut pts = all_points(view, |d| (d.x, d.y), |p| (p.x, p.y));
        pts.push((0.0, 0.0));
        ranges(&pts)
    });
    let (x, y) = equal_aspect(x, y, top_view_px());
    let mut frame = TopFrame {
        x,
        y,
        clipped: 0,
        rig_inside: false,
        on_track,
    };
    frame.clipped = view
        .seq
        .detections
        .iter()
        .filter(|d| d.is_plausible() && !frame.contains(d.x, d.y))
        .count();
    frame.rig_inside = frame.contains(0.0, 0.0);
    frame
}

/// Top view (x–y) of estimate, truth and the detections within `frame`, with the rig at the
/// origin when it is inside.
pub fn top_view(view: &SeqView, frame: &TopFrame) -> Result<String, ReportError> {
    let (x, y) = (frame.x, frame.y);
    let mut pts = all_points(view, |d| (d.x, d.y), |p| (p.x, p.y));
    pts.retain(|&(px, py)| frame.contains(px, py));
    let corner = legend_corner(&pts, x, y);
    let far = match frame.clipped {
        0 => None,
        1 => Some("1 far detection not drawn".to_string()),
        n => Some(format!("{n} far detections not drawn")),
    };
    let caption = caption_with("Top view", far, view);
    render("top view", |root| {
        let mut chart = chart_on(root, &caption, x, y)?;
        mesh!(chart, "x [m]", "y [m]");
        draw_markers(
            &mut chart,
            view,
            |d| (d.x, d.y),
            |d| frame.contains(d.x, d.y),
        )?;
        draw_track(&mut chart, view, |p| (p.x, p.y))?;
        sensor_legend(&mut chart, view, |_| true)?;
        if frame.rig_inside {
            chart.draw_series(std::iter::once(
                EmptyElement::at((0.0, 0.0))
                    + TriangleMarker::new((0, 0), 7, BLACK.filled())
                    + Text::new("rig", (9, -4), (FONT, 14).into_font()),
            ))?;
        }
        if no_data(view) {
            empty_note(&mut chart, "no positions")?;
        }
        if has_legend(view) {
            legend!(chart, corner);
        }
        Ok(())
    })
}

/// Altitude (z) over time of estimate, truth and detections.
pub fn altitude(view: &SeqView) -> Result<String, ReportError> {
    let det = |d: &SensorDetection| (view.secs(d.t_us), d.z);
    let pt = |p: &TimedPoint| (view.secs(p.t_us), p.z);
    let pts = all_points(view, det, pt);
    let (t, z) = ranges(&pts);
    let corner = legend_corner(&pts, t, z);
    let caption = caption_with("Altitude over time", None, view);
    render("altitude", |root| {
        let mut chart = chart_on(root, &caption, t, z)?;
        mesh!(chart, "time since start [s]", "z [m]");
        draw_markers(&mut chart, view, det, |_| true)?;
        draw_track(&mut chart, view, pt)?;
        sensor_legend(&mut chart, view, |_| true)?;
        if no_data(view) {
            empty_note(&mut chart, "no positions")?;
        }
        if has_legend(view) {
            legend!(chart, corner);
        }
        Ok(())
    })
}

/// The 3-D error over time, the worst-stretch threshold and the worst stretches shaded.
pub fn error_over_time(view: &SeqView) -> Result<String, ReportError> {
    let pts: Vec<(f64, f64)> = view
        .errors
        .iter()
        .map(|e| (view.secs(e.t_us), e.error))
        .collect();
    let t = padded_range(pts.iter().map(|p| p.0));
    let top = view.stats.map_or(1.0, |s| s.max.max(view.threshold)) * 1.1;
    let top = if top.is_finite() && top > 0.0 {
        top
    } else {
        1.0
    };
    let corner = legend_corner(&pts, t, (0.0, top));
    let caption = caption_with("3-D error over time", None, view);
    render("error", |root| {
        let mut chart = chart_on(root, &caption, t, (0.0, top))?;
        mesh!(chart, "time since start [s]", "error [m]");
        let half_step = 0.5 * (t.1 - t.0) / view.errors.len().max(1) as f64;
        if !view.stretches.is_empty() {
            chart
                .draw_series(view.stretches.iter().map(|s| {
                    let a = view.secs(s.start_us) - half_step;
                    let b = view.secs(s.end_us) + half_step;
                    Rectangle::new([(a, 0.0), (b, top)], ESTIMATE.mix(0.12).filled())
                }))?
                .label("worst stretches")
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 20, y + 5)], ESTIMATE.mix(0.2).filled())
                });
        }
        chart
            .draw_series(DashedLineSeries::new(
                [(t.0, view.threshold), (t.1, view.threshold)],
                6,
                4,
                REJECTED.stroke_width(1),
            ))?
            .label(format!("threshold {} m", tick(view.threshold)))
            .legend(line_legend(REJECTED));
        chart
            .draw_series(LineSeries::new(
                pts.iter().copied(),
                ESTIMATE.stroke_width(2),
            ))?
            .label("|estimate - truth|")
            .legend(line_legend(ESTIMATE));
        if pts.len() == 1 {
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, ESTIMATE.filled())))?;
        }
        if pts.is_empty() {
            empty_note(&mut chart, "no estimate within the truth's time span")?;
        }
        legend!(chart, corner);
        Ok(())
    })
}

fn range_of(p: &TimedPoint) -> f64 {
    (p.x * p.x + p.y * p.y + p.z * p.z).sqrt()
}

/// Range from the rig over time of every sensor's detections, with the estimate's and the
/// truth's range as lines for reference.
pub fn detections_over_time(view: &SeqView) -> Result<String, ReportError> {
    let det = |d: &SensorDetection| (view.secs(d.t_us), d.range());
    let pt = |p: &TimedPoint| (view.secs(p.t_us), range_of(p));
    let pts = all_points(view, det, pt);
    let t = padded_range(pts.iter().map(|p| p.0));
    let r = padded_range(pts.iter().map(|p| p.1).chain([0.0]));
    let r = (r.0.max(0.0), r.1);
    let corner = legend_corner(&pts, t, r);
    let thinned = (view.n_drawn < view.n_detections).then(|| {
        format!(
            "1 in {} of {}",
            view.n_detections.div_ceil(view.n_drawn.max(1)),
            view.n_detections
        )
    });
    let caption = caption_with("Detections by sensor", thinned, view);
    render("detections", |root| {
        let mut chart = chart_on(root, &caption, t, r)?;
        mesh!(chart, "time since start [s]", "range from rig [m]");
        draw_markers(&mut chart, view, det, |_| true)?;
        draw_track(&mut chart, view, pt)?;
        sensor_legend(&mut chart, view, |_| true)?;
        if view.n_drawn == 0 {
            empty_note(&mut chart, "no detections")?;
        }
        if has_legend(view) {
            legend!(chart, corner);
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_have_no_float_noise() {
        assert_eq!(tick(0.30000000000000004), "0.3");
        assert_eq!(tick(12.0), "12");
        assert_eq!(tick(-0.0001), "0");
        assert_eq!(tick(-2.5), "-2.5");
        assert_eq!(tick(0.0), "0");
    }

    #[test]
    fn legend_avoids_points() {
        let pts = [(9.0, 9.0), (9.5, 9.5), (1.0, 9.0)];
        let pos = legend_corner(&pts, (0.0, 10.0), (0.0, 10.0));
        assert!(matches!(pos, SeriesLabelPosition::LowerRight));
        let pos = legend_corner(&[], (0.0, 10.0), (0.0, 10.0));
        assert!(matches!(pos, SeriesLabelPosition::UpperRight));
    }

    fn det(x: f64, y: f64) -> SensorDetection {
        SensorDetection {
            t_us: 0,
            x,
            y,
            z: 10.0,
            sensor: "radar".into(),
            score: 1.0,
            used: true,
        }
    }

    #[test]
    fn top_view_frames_the_trajectory_and_counts_what_it_clips() {
        use crate::model::SequenceReport;
        // Truth from (40, 45) to (60, 55), the estimate inside it: a 20 m side, so the margin
        // is its 5 m floor (15 % would be 3 m).
        let truth: Vec<TimedPoint> = (0..=10)
            .map(|i| TimedPoint::new(i, 40.0 + 2.0 * i as f64, 45.0 + i as f64, 10.0))
            .collect();
        let estimate = vec![
            TimedPoint::new(4, 49.0, 49.0, 10.0),
            TimedPoint::new(5, 50.0, 50.0, 10.0),
        ];
        let seq = SequenceReport {
            name: "s".into(),
            estimate,
            truth,
            detections: vec![
                det(50.0, 50.0),
                det(66.0, 50.0), // beyond the margin in x, inside the equal-scale widening
                det(200.0, 0.0),
                det(-150.0, 30.0),
                det(50.0, 61.0),
                det(f64::NAN, 0.0), // skipped, not clipped
            ],
            ..Default::default()
        };
        let view = SeqView::new(&seq);
        let f = top_frame(&view);
        // y: the trajectory's 45..55 plus 5 m; x widened about its middle to the same scale.
        assert!(
            (f.y.0 - 40.0).abs() < 1e-9 && (f.y.1 - 60.0).abs() < 1e-9,
            "{f:?}"
        );
        let px = top_view_px();
        let half_x = 0.5 * 20.0 / px.1 * px.0;
        assert!((f.x.0 - (50.0 - half_x)).abs() < 1e-9, "{f:?}");
        assert!((f.x.1 - (50.0 + half_x)).abs() < 1e-9, "{f:?}");
        assert!(f.x.0 < 35.0 && f.x.1 > 66.0);
        assert_eq!(f.clipped, 3);
        assert!(!f.rig_inside && f.on_track);

        // The drawn markers are the two inside the frame (plus the legend's dot).
        let svg = top_view(&view, &f).unwrap();
        assert_eq!(svg.matches("<circle").count(), 2 + 1);
        assert!(svg.contains("Top view (3 far detections not drawn)"));
        // Without a trajectory the frame holds every detection and the rig.
        let bare = SequenceReport {
            detections: seq.detections.clone(),
            ..Default::default()
        };
        let view = SeqView::new(&bare);
        let f = top_frame(&view);
        assert_eq!(f.clipped, 0);
        assert!(f.rig_inside && !f.on_track && f.x.0 < -150.0 && f.x.1 > 200.0);
    }

    #[test]
    fn equal_aspect_widens_the_narrow_axis() {
        let (x, y) = equal_aspect((0.0, 10.0), (0.0, 1.0), (100.0, 50.0));
        assert!((x.1 - x.0 - 10.0).abs() < 1e-12);
        assert!((y.1 - y.0 - 5.0).abs() < 1e-12);
        assert!((y.0 + 2.0).abs() < 1e-12);
    }
}
