//! The HTML page: escaping, number formatting, the inline style sheet and the page itself
//! (notes, score tables, ablation table, one section per sequence with its plots). The page
//! loads nothing from outside its folder and needs no script.

use std::fmt::Write as _;

use crate::model::{ReportInput, SequenceScores};
use crate::view::SeqView;

/// Escapes text for HTML element content and quoted attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// A number for a table: a dash when non-finite, fewer decimals when large.
pub fn num(v: f64) -> String {
    if !v.is_finite() {
        return "—".to_string();
    }
    let a = v.abs();
    if a >= 10_000.0 {
        format!("{v:.0}")
    } else if a >= 100.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
    }
}

fn opt_ms(v: Option<f64>) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v:.1}"),
        _ => "—".to_string(),
    }
}

/// A fraction as a percentage.
pub fn percent(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1} %", 100.0 * v)
    } else {
        "—".to_string()
    }
}

/// Absolute time in seconds with all six decimals, exactly (no float rounding).
pub fn abs_time(t_us: i64) -> String {
    let sign = if t_us < 0 { "-" } else { "" };
    let a = t_us.unsigned_abs();
    format!("{sign}{}.{:06}", a / 1_000_000, a % 1_000_000)
}

/// The plot files of one sequence, relative to the report folder.
pub struct SeqPlots {
    pub top: String,
    /// What the top view frames (for its caption).
    pub top_frame: crate::plots::TopFrame,
    pub altitude: String,
    pub error: Option<String>,
    pub detections: String,
}

const CSS: &str = r#"
:root { --fg:#1f2328; --muted:#656d76; --line:#d8dee4; --bg:#f6f8fa; --accent:#d62728; --ok:#1a7f37; --bad:#cf222e; }
* { box-sizing: border-box; }
body { margin:0; background:var(--bg); color:var(--fg);
  font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
main { max-width: 1320px; margin: 0 auto; padding: 24px 28px 48px; }
header h1 { margin: 0 0 6px; font-size: 26px; font-weight: 650; letter-spacing: -0.01em; word-break: break-word; }
header .sub { color: var(--muted); margin: 0 0 12px; }
ul.notes { margin: 0; padding: 10px 16px 10px 30px; background:#fff; border:1px solid var(--line); border-radius: 8px; }
ul.notes li { margin: 2px 0; }
section { background:#fff; border:1px solid var(--line); border-radius: 10px; padding: 18px 22px; margin-top: 20px; }
h2 { margin: 0 0 12px; font-size: 20px; font-weight: 620; word-break: break-word; }
h3 { margin: 16px 0 8px; font-size: 15px; font-weight: 620; color: var(--muted); text-transform: uppercase; letter-spacing: 0.04em; }
.cards { display:flex; flex-wrap:wrap; gap: 12px; margin-bottom: 14px; }
.keyframes { display:flex; flex-wrap:wrap; gap: 6px; }
.keyframes figure { margin: 0; font-size: 11px; text-align: center; }
.card { flex: 1 1 140px; border:1px solid var(--line); border-radius: 8px; padding: 10px 14px; background: var(--bg); }
.card .k { color: var(--muted); font-size: 12px; text-transform: uppercase; letter-spacing: 0.05em; }
.card .v { font-size: 22px; font-weight: 650; font-variant-numeric: tabular-nums; }
table { border-collapse: collapse; width: 100%; font-variant-numeric: tabular-nums; }
th, td { padding: 6px 10px; border-bottom: 1px solid var(--line); text-align: right; white-space: nowrap; }
th { background: var(--bg); font-weight: 600; font-size: 13px; color: var(--muted); }
th:first-child, td:first-child { text-align: left; }
table.narrow { width: auto; min-width: 55%; }
td.name { white-space: normal; word-break: break-word; }
tbody tr:nth-child(even) { background: #fafbfc; }
tbody tr:hover { background: #f0f4f8; }
a { color: #0969da; text-decoration: none; }
a:hover { text-decoration: underline; }
.scoreline { display:flex; flex-wrap:wrap; gap: 6px 18px; margin: 0 0 6px; }
.scoreline span b { font-variant-numeric: tabular-nums; }
.meta { color: var(--muted); font-size: 13px; margin: 0 0 8px; }
.ok { color: var(--ok); font-weight: 600; }
.bad { color: var(--bad); font-weight: 600; }
.muted { color: var(--muted); }
.plots { display:grid; grid-template-columns: repeat(auto-fit, minmax(520px, 1fr)); gap: 14px; margin-top: 14px; }
figure { margin:0; border:1px solid var(--line); border-radius: 8px; padding: 6px; background:#fff; }
figure img { display:block; width:100%; height:auto; }
figcaption { color: var(--muted); font-size: 13px; padding: 4px 6px 2px; }
footer { color: var(--muted); font-size: 12px; text-align:center; margin-top: 28px; }
"#;

/// The whole page.
pub fn page(input: &ReportInput, views: &[SeqView], plots: &[SeqPlots]) -> String {
    let mut h = String::new();
    let title = if input.title.trim().is_empty() {
        "mmuav report"
    } else {
        input.title.as_str()
    };
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n",
        escape(title)
    );
    header(&mut h, title, input, views);
    scores(&mut h, input, views);
    ablation(&mut h, input);
    for (i, (v, p)) in views.iter().zip(plots).enumerate() {
        sequence(&mut h, i, v, p);
    }
    h.push_str("<footer>mmuav-report</footer>\n</main>\n</body>\n</html>\n");
    h
}

fn header(h: &mut String, title: &str, input: &ReportInput, views: &[SeqView]) {
    let n_truth = views.iter().filter(|v| v.has_truth()).count();
    let _ = writeln!(
        h,
        "<header>\n<h1>{}</h1>\n<p class=\"sub\">{} sequence{}, {} with truth</p>",
        escape(title),
        views.len(),
        if views.len() == 1 { "" } else { "s" },
        n_truth
    );
    if !input.notes.is_empty() {
        h.push_str("<ul class=\"notes\">\n");
        for n in &input.notes {
            let _ = writeln!(h, "<li>{}</li>", escape(n));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("</header>\n");
}

fn card(h: &mut String, k: &str, v: &str) {
    let _ = writeln!(
        h,
        "<div class=\"card\"><div class=\"k\">{}</div><div class=\"v\">{}</div></div>",
        escape(k),
        escape(v)
    );
}

/// One row of the per-sequence score table: official when given, else computed here.
struct Row {
    rows: String,
    mse: String,
    rmse: String,
    max: String,
    accuracy: String,
    computed: bool,
}

fn row_for(v: &SeqView, official: Option<&SequenceScores>) -> Row {
    if let Some(s) = official {
        return Row {
            rows: s.rows.to_string(),
            mse: num(s.mse),
            rmse: num(s.rmse),
            max: num(s.max_error),
            accuracy: percent(s.accuracy),
            computed: false,
        };
    }
    let acc = v
        .class_correct()
        .map_or_else(|| "—".to_string(), |ok| percent(if ok { 1.0 } else { 0.0 }));
    match v.stats {
        Some(s) => Row {
            rows: s.n.to_string(),
            mse: num(s.mse),
            rmse: num(s.rmse),
            max: num(s.max),
            accuracy: acc,
            computed: true,
        },
        None => Row {
            rows: "—".to_string(),
            mse: "—".to_string(),
            rmse: "—".to_string(),
            max: "—".to_string(),
            accuracy: acc,
            computed: true,
        },
    }
}

fn class_cell(v: &SeqView) -> String {
    let pred = v.seq.class_pred.as_deref().map_or("—".to_string(), escape);
    let truth = v.seq.class_truth.as_deref().map_or("—".to_string(), escape);
    match v.class_correct() {
        Some(true) => format!("<span class=\"ok\">{pred}</span> / {truth}"),
        Some(false) => format!("<span class=\"bad\">{pred}</span> / {truth}"),
        None => format!("{pred} / {truth}"),
    }
}

fn scores(h: &mut String, input: &ReportInput, views: &[SeqView]) {
    h.push_str("<section id=\"scores\">\n<h2>Scores</h2>\n");
    if let Some(s) = &input.scores {
        h.push_str("<div class=\"cards\">\n");
        card(h, "MSE [m²]", &num(s.mse));
        card(h, "RMSE [m]", &num(s.rmse));
        card(h, "Accuracy", &percent(s.accuracy));
        card(h, "Rows", &s.rows.to_string());
        card(h, "Missing", &s.missing.to_string());
        h.push_str("</div>\n");
    } else {
        // Pool every scored sample of every sequence.
        let all: Vec<_> = views
            .iter()
            .flat_map(|v| v.errors.iter().copied())
            .collect();
        if let Some(s) = crate::analysis::ErrorStats::from_series(&all) {
            h.push_str("<div class=\"cards\">\n");
            card(h, "MSE [m²]*", &num(s.mse));
            card(h, "RMSE [m]*", &num(s.rmse));
            card(h, "Max error [m]*", &num(s.max));
            card(h, "Scored points*", &s.n.to_string());
            h.push_str("</div>\n");
        } else {
            h.push_str(
                "<p class=\"muted\">No scores given and no truth to compute them from.</p>\n",
            );
        }
    }
    if views.is_empty() {
        h.push_str("<p class=\"muted\">No sequences.</p>\n</section>\n");
        return;
    }
    h.push_str(
        "<table>\n<thead><tr><th>Sequence</th><th>Rows</th><th>MSE [m²]</th><th>RMSE [m]</th>\
         <th>Max [m]</th><th>Class pred / true</th><th>Accuracy</th><th>Detections</th></tr></thead>\n<tbody>\n",
    );
    let mut any_computed = false;
    for (i, v) in views.iter().enumerate() {
        let official = input
            .scores
            .as_ref()
            .and_then(|s| s.per_sequence.iter().find(|r| r.sequence == v.seq.name));
        let r = row_for(v, official);
        let mark = if r.computed && v.has_truth() {
            any_computed = true;
            "*"
        } else {
            ""
        };
        let _ = writeln!(
            h,
            "<tr><td class=\"name\"><a href=\"#seq-{i}\">{}</a></td><td>{}</td><td>{}{mark}</td>\
             <td>{}{mark}</td><td>{}{mark}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(display_name(&v.seq.name)),
            r.rows,
            r.mse,
            r.rmse,
            r.max,
            class_cell(v),
            r.accuracy,
            v.n_detections
        );
    }
    h.push_str("</tbody>\n</table>\n");
    if any_computed || (input.scores.is_none() && views.iter().any(|v| v.has_truth())) {
        h.push_str(
            "<p class=\"meta\">* computed here: the estimate against the truth linearly \
             interpolated at the estimate's times.</p>\n",
        );
    }
    h.push_str("</section>\n");
}

fn ablation(h: &mut String, input: &ReportInput) {
    if input.ablation.is_empty() {
        return;
    }
    h.push_str(
        "<section id=\"ablation\">\n<h2>Ablation</h2>\n<table>\n<thead><tr><th>Variant</th>\
         <th>MSE [m²]</th><th>RMSE [m]</th><th>Precision</th><th>Recall</th><th>ms / sequence</th>\
         </tr></thead>\n<tbody>\n",
    );
    let best = input
        .ablation
        .iter()
        .map(|r| r.rmse)
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    for r in &input.ablation {
        let rmse = if r.rmse == best {
            format!("<b>{}</b>", num(r.rmse))
        } else {
            num(r.rmse)
        };
        let _ = writeln!(
            h,
            "<tr><td class=\"name\">{}</td><td>{}</td><td>{rmse}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&r.name),
            num(r.mse),
            r.precision.map_or_else(|| "—".to_string(), percent),
            r.recall.map_or_else(|| "—".to_string(), percent),
            opt_ms(r.ms_per_seq),
        );
    }
    h.push_str("</tbody>\n</table>\n</section>\n");
}

fn figure(h: &mut String, src: &str, alt: &str, caption: &str) {
    let src = escape(src);
    let _ = writeln!(
        h,
        "<figure><a href=\"{src}\"><img src=\"{src}\" alt=\"{}\" width=\"{}\" height=\"{}\"></a>\
         <figcaption>{}</figcaption></figure>",
        escape(alt),
        crate::plots::PLOT_SIZE.0,
        crate::plots::PLOT_SIZE.1,
        escape(caption)
    );
}

fn display_name(name: &str) -> &str {
    if name.trim().is_empty() {
        "(unnamed)"
    } else {
        name
    }
}

fn sequence(h: &mut String, i: usize, v: &SeqView, p: &SeqPlots) {
    let _ = writeln!(
        h,
        "<section class=\"seq\" id=\"seq-{i}\">\n<h2>{}</h2>",
        escape(display_name(&v.seq.name))
    );
    scoreline(h, v);
    let _ = writeln!(h, "<p class=\"meta\">{}</p>", escape(&meta_line(v)));
    if let Some(tv) = &v.seq.type_vote {
        type_vote(h, tv);
    }
    if v.has_truth() && v.stats.is_some() {
        worst_stretches(h, v);
    }
    figures(h, &v.seq.name, p);
    h.push_str("</section>\n");
}

const TYPE_NAMES: [&str; 4] = ["Mavic 3", "M30", "M300", "Phantom 4"];

/// `p` as "Mavic 3 0.12 · M30 0.70 · ...".
fn type_scores(p: &[f64; 4]) -> String {
    TYPE_NAMES
        .iter()
        .zip(p)
        .map(|(n, v)| format!("{n} {v:.2}"))
        .collect::<Vec<_>>()
        .join(" · ")
}

/// The type stage's vote: what decided, over which group, and each keyframe crop with its
/// softmax.
fn type_vote(h: &mut String, tv: &crate::model::TypeVote) {
    let _ = writeln!(
        h,
        "<h3>Type vote</h3>\n<p class=\"meta\">decided by {} over {} ({}): {}</p>",
        escape(&tv.decided_by),
        if tv.group.len() > 1 {
            "the fused group"
        } else {
            "this sequence alone"
        },
        escape(&tv.group.join(", ")),
        escape(&type_scores(&tv.scores))
    );
    if tv.keyframes.is_empty() {
        h.push_str("<p class=\"muted\">No keyframe voted.</p>\n");
        return;
    }
    h.push_str("<div class=\"keyframes\">\n");
    for k in &tv.keyframes {
        let best = (0..4)
            .max_by(|&a, &b| k.probs[a].total_cmp(&k.probs[b]))
            .unwrap_or(0);
        let img = if k.image.starts_with("data:image/png;base64,") {
            format!(
                "<img src=\"{}\" width=\"64\" height=\"64\" alt=\"keyframe crop\">",
                escape(&k.image)
            )
        } else {
            "<span class=\"muted\">(frame not readable)</span>".to_string()
        };
        let _ = writeln!(
            h,
            "<figure>{img}<figcaption>{} · {} {:.2}</figcaption></figure>",
            escape(&abs_time(k.t_us)),
            TYPE_NAMES[best],
            k.probs[best]
        );
    }
    h.push_str("</div>\n");
}

/// The sequence's scores (or why it has none) and its class.
fn scoreline(h: &mut String, v: &SeqView) {
    h.push_str("<p class=\"scoreline\">");
    match v.stats {
        Some(s) => {
            let _ = write!(
                h,
                "<span>MSE <b>{}</b> m²</span><span>RMSE <b>{}</b> m</span>\
                 <span>max <b>{}</b> m</span><span>mean <b>{}</b> m</span>\
                 <span>scored <b>{}</b> points</span>",
                num(s.mse),
                num(s.rmse),
                num(s.max),
                num(s.mean),
                s.n
            );
        }
        None if v.has_truth() => {
            h.push_str("<span class=\"muted\">no estimate within the truth's time span</span>")
        }
        None => h.push_str(
            "<span class=\"muted\">No truth: not scored, no error plot, no worst stretches.</span>",
        ),
    }
    let _ = write!(h, "<span>class {}</span>", class_cell(v));
    h.push_str("</p>\n");
}

/// Counts of points and detections (by sensor), thinning, the time origin, skipped points.
fn meta_line(v: &SeqView) -> String {
    let n_est: usize = v.estimate_runs.iter().map(Vec::len).sum();
    let mut meta = format!(
        "{n_est} estimate points, {} truth points, {} detections",
        v.truth.len(),
        v.n_detections
    );
    if !v.detections.is_empty() {
        let per: Vec<String> = v
            .detections
            .iter()
            .map(|(s, d)| {
                let used = d.iter().filter(|d| d.used).count();
                format!("{s} {} ({used} used)", d.len())
            })
            .collect();
        let _ = write!(meta, " [{}]", per.join(", "));
        if v.n_drawn < v.n_detections {
            let _ = write!(meta, "; {} drawn", v.n_drawn);
        }
    }
    if let Some(t0) = v.t0 {
        let _ = write!(meta, "; time 0 = {} s", abs_time(t0));
    }
    if v.skipped > 0 {
        let _ = write!(meta, "; {} non-finite points skipped", v.skipped);
    }
    if v.implausible > 0 {
        let _ = write!(meta, "; {}", implausible_note(v.implausible));
    }
    meta
}

/// How many points and detections lie beyond the plausibility bound (left out everywhere).
pub fn implausible_note(n: usize) -> String {
    let what = if n == 1 { "point" } else { "points" };
    format!(
        "{n} {what} beyond ±{} m left out",
        crate::model::PLAUSIBLE_M
    )
}

/// The worst-stretches heading, its rule and its table.
fn worst_stretches(h: &mut String, v: &SeqView) {
    let _ = writeln!(
        h,
        "<h3>Worst stretches</h3>\n<p class=\"meta\">Runs where the error stays above {} m \
         (2 × RMSE, at least 1 m), longest and highest first.</p>",
        num(v.threshold)
    );
    if v.stretches.is_empty() {
        h.push_str("<p class=\"muted\">None: the error never exceeds the threshold.</p>\n");
        return;
    }
    h.push_str(
        "<table class=\"narrow\">\n<thead><tr><th>#</th><th>Start [s]</th><th>End [s]</th>\
         <th>Duration [s]</th><th>Points</th><th>Mean error [m]</th><th>Max error [m]</th>\
         </tr></thead>\n<tbody>\n",
    );
    for (k, s) in v.stretches.iter().enumerate() {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{:.2}</td><td>{:.2}</td><td>{:.2}</td><td>{}</td>\
             <td>{}</td><td>{}</td></tr>",
            k + 1,
            v.secs(s.start_us),
            v.secs(s.end_us),
            s.end_us.saturating_sub(s.start_us) as f64 / 1e6,
            s.n,
            num(s.mean_error),
            num(s.max_error)
        );
    }
    h.push_str("</tbody>\n</table>\n");
}

/// The top view's caption: what it frames, and what it leaves out.
pub fn top_caption(frame: &crate::plots::TopFrame) -> String {
    let mut c = if frame.on_track {
        "Top view (x–y, equal scale), framed on the truth and the estimate. "
    } else {
        "Top view (x–y, equal scale). "
    }
    .to_string();
    c += if frame.rig_inside {
        "Rig ▲ at the origin; "
    } else {
        "The rig (the origin) lies outside the frame; "
    };
    c += "filled markers: detections the tracker used, hollow: rejected.";
    match frame.clipped {
        0 => {}
        1 => c += " 1 detection outside the frame is not drawn.",
        n => {
            let _ = write!(c, " {n} detections outside the frame are not drawn.");
        }
    }
    c
}

/// The plots of one sequence.
fn figures(h: &mut String, name: &str, p: &SeqPlots) {
    h.push_str("<div class=\"plots\">\n");
    figure(
        h,
        &p.top,
        &format!("top view of {name}"),
        &top_caption(&p.top_frame),
    );
    figure(
        h,
        &p.altitude,
        &format!("altitude of {name}"),
        "Altitude z over time, estimate against truth, with the detections.",
    );
    if let Some(src) = &p.error {
        figure(
            h,
            src,
            &format!("error of {name}"),
            "3-D error |estimate − truth| at the estimate's times (truth interpolated); worst stretches shaded.",
        );
    }
    figure(
        h,
        &p.detections,
        &format!("detections of {name}"),
        "Range from the rig over time, one colour per sensor; lines: estimate and truth.",
    );
    h.push_str("</div>\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(
            escape(r#"<script>alert("x&y")</script> 'q'"#),
            "&lt;script&gt;alert(&quot;x&amp;y&quot;)&lt;/script&gt; &#39;q&#39;"
        );
        assert_eq!(escape("plain ü text"), "plain ü text");
        assert_eq!(escape(""), "");
    }

    #[test]
    fn numbers() {
        assert_eq!(num(f64::NAN), "—");
        assert_eq!(num(1.23456), "1.235");
        assert_eq!(num(123.456), "123.5");
        assert_eq!(num(123456.7), "123457");
        assert_eq!(percent(0.5), "50.0 %");
        assert_eq!(abs_time(1_700_000_000_123_456), "1700000000.123456");
        assert_eq!(abs_time(-1_500_000), "-1.500000");
    }
}
