//! A sequence-wide search for a sparse radar target: the returns of the whole sequence that lie
//! on one constant-velocity line, found by random sample consensus.
//!
//! A UAV 100 m out may give the radar one return in ten frames among hundreds of clutter
//! returns. No three of five scans hold it, so no track is ever confirmed, yet over ten seconds
//! its returns line up: a straight, steady flight through the clutter, which (spread over the
//! radar's cone to hundreds of metres) almost never lines up by chance. Fixed reflectors line up
//! too, standing still (their line has no speed) and low; multipath mirrors lie below the
//! ground. So a line counts only when it moves and lies in the air from end to end.
//!
//! [`find_radar_line`] draws pairs of returns 1-4 s apart among those high enough (a seeded
//! ChaCha stream, so the search is deterministic), takes the line through each pair, counts
//! the returns within a gate of it (at most one per radar message, the nearest), refits the
//! line to those by least squares twice, and keeps the line least likely by chance that passes
//! [`RadarLineConfig`]; chance is the clutter about the line, counted in the shell from one to
//! three gates and scaled to the gate's volume.
//!
//! Written here because the sample consensus needs this gate (growing with range, one return
//! per message) and time as the line's parameter, which no RANSAC crate offers.

use mmuav_core::{Detection, Point, Sensor, Timestamp, Vec3};
use rand::{Rng, SeedableRng};

/// What makes a line of radar returns a target.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RadarLineConfig {
    /// Line hypotheses drawn.
    pub samples: usize,
    /// The pair drawn for a hypothesis lies this far apart in time, seconds.
    pub pair_min_s: f64,
    pub pair_max_s: f64,
    /// The line's speed lies in this range, m/s: a fixed reflector's returns line up with no
    /// speed.
    pub min_speed_mps: f64,
    pub max_speed_mps: f64,
    /// A return is on the line within the larger of `gate_m` and `gate_per_m` × its range,
    /// metres (the radar's angle noise grows with range).
    pub gate_m: f64,
    pub gate_per_m: f64,
    /// The pair, and the line over its inliers' whole span, lie at least this high (rig
    /// frame), metres.
    pub min_z_m: f64,
    /// The least inliers, and the least time between the first and the last, seconds.
    pub min_inliers: usize,
    pub min_span_s: f64,
    /// The inliers are at most this likely by chance (log10 of a probability): a Poisson count
    /// with the clutter's expected share of the gate as its mean, estimated from the returns
    /// between one and three gates from the line (a local constant-false-alarm test: far out
    /// the gate is wide and catches clutter by chance). The best of thousands of hypotheses is
    /// kept, so the bound is far below one in thousands.
    pub max_chance_log10: f64,
    /// The seed of the sample stream.
    pub seed: u64,
}

/// A line found: its inliers (indices into the detections searched) and the line through
/// them, `position(t) = mean + velocity (t - t_mean)`.
#[derive(Debug, Clone, PartialEq)]
pub struct RadarLine {
    pub inliers: Vec<usize>,
    /// log10 of the chance that clutter alone put this many returns in the line's gate.
    pub log10_chance: f64,
    pub t_mean: Timestamp,
    pub mean: Point,
    pub velocity: Vec3,
}

impl RadarLine {
    /// The line's position at `t`.
    pub fn position(&self, t: Timestamp) -> Point {
        self.mean + self.velocity * t.secs_since(self.t_mean)
    }
}

/// A line hypothesis: a point at a time and a velocity.
#[derive(Debug, Clone, Copy)]
struct Hypothesis {
    t0: Timestamp,
    p0: Point,
    v: Vec3,
}

impl Hypothesis {
    fn at(&self, t: Timestamp) -> Point {
        self.p0 + self.v * t.secs_since(self.t0)
    }
}

/// The returns of `radar` (time-sorted `(time, position, index)`) within the gate of `h`, at
/// most one per time (the nearest), in time order; and how many returns lie between one and
/// three gates from the line (the clutter about it).
fn inliers(
    radar: &[(Timestamp, Point, usize)],
    h: &Hypothesis,
    cfg: &RadarLineConfig,
) -> (Vec<usize>, usize) {
    let mut out: Vec<(Timestamp, f64, usize)> = Vec::new();
    let mut around = 0;
    for (k, (t, p, _)) in radar.iter().enumerate() {
        let q = h.at(*t);
        let gate = cfg.gate_m.max(cfg.gate_per_m * q.coords.norm());
        let e = (p - q).norm();
        if e.is_nan() || e > gate {
            if e <= 3.0 * gate {
                around += 1;
            }
            continue;
        }
        match out.last_mut() {
            Some(last) if last.0 == *t => {
                if e < last.1 {
                    *last = (*t, e, k);
                }
            }
            _ => out.push((*t, e, k)),
        }
    }
    (out.into_iter().map(|(_, _, k)| k).collect(), around)
}

/// log10 of the chance that a Poisson count of mean `lambda` (> 0) reaches `n`.
fn poisson_tail_log10(n: usize, lambda: f64) -> f64 {
    // ln pmf(k) = -lambda + k ln lambda - ln k!, summed from n on (200 terms: the tail of a
    // mean of a few is long gone by then) in log space.
    let ln_l = lambda.ln();
    let mut ln_fact = (1..=n).map(|i| (i as f64).ln()).sum::<f64>();
    let mut terms = Vec::with_capacity(200);
    for k in n..n + 200 {
        if k > n {
            ln_fact += (k as f64).ln();
        }
        terms.push(-lambda + k as f64 * ln_l - ln_fact);
    }
    let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let sum: f64 = terms.iter().map(|t| (t - top).exp()).sum();
    (top + sum.ln()) / std::f64::consts::LN_10
}

/// The least-squares line through `radar[ks]` (time as the parameter); `None` with all at one
/// time.
fn refit(radar: &[(Timestamp, Point, usize)], ks: &[usize]) -> Option<Hypothesis> {
    let first = radar.get(*ks.first()?)?.0;
    let n = ks.len() as f64;
    let mut st = 0.0;
    let mut sp = Vec3::zeros();
    for &k in ks {
        let (t, p, _) = radar.get(k)?;
        st += t.secs_since(first);
        sp += p.coords;
    }
    let (mt, mp) = (st / n, sp / n);
    let (mut stt, mut stp) = (0.0, Vec3::zeros());
    for &k in ks {
        let (t, p, _) = radar.get(k)?;
        let dt = t.secs_since(first) - mt;
        stt += dt * dt;
        stp += (p.coords - mp) * dt;
    }
    if stt.is_nan() || stt <= 0.0 {
        return None;
    }
    let t0 = Timestamp::from_micros(first.micros() + (mt * 1e6).round() as i64);
    Some(Hypothesis {
        t0,
        p0: Point::from(mp),
        v: stp / stt,
    })
}

/// The radar target on a line among `detections` (only the radar's are searched; see the
/// module doc), or `None`.
pub fn find_radar_line(detections: &[Detection], cfg: &RadarLineConfig) -> Option<RadarLine> {
    let mut radar: Vec<(Timestamp, Point, usize)> = detections
        .iter()
        .enumerate()
        .filter(|(_, d)| {
            d.sensor == Sensor::Radar && d.position.coords.iter().all(|v| v.is_finite())
        })
        .map(|(i, d)| (d.t, d.position, i))
        .collect();
    radar.sort_by_key(|r| (r.0, r.2));
    if radar.len() < cfg.min_inliers.max(2) {
        return None;
    }
    // The pairs are drawn from the returns high enough (both ends of a line in the air are).
    let high: Vec<usize> = (0..radar.len())
        .filter(|&k| radar[k].1.z >= cfg.min_z_m)
        .collect();
    if high.len() < 2 {
        return None;
    }
    let times: Vec<Timestamp> = high.iter().map(|&k| radar[k].0).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed);
    let micros = |s: f64| (s * 1e6).round() as i64;
    // (log10 of the chance, the line, its inliers)
    let mut best: Option<(f64, Hypothesis, Vec<usize>)> = None;
    for _ in 0..cfg.samples {
        let a = rng.random_range(0..high.len());
        let (ti, pi, _) = radar[high[a]];
        let lo = times.partition_point(|t| t.micros() < ti.micros() + micros(cfg.pair_min_s));
        let hi = times.partition_point(|t| t.micros() <= ti.micros() + micros(cfg.pair_max_s));
        if lo >= hi {
            continue;
        }
        let (tj, pj, _) = radar[high[rng.random_range(lo..hi)]];
        let v = (pj - pi) / tj.secs_since(ti);
        if !(cfg.min_speed_mps..=cfg.max_speed_mps).contains(&v.norm()) {
            continue;
        }
        let mut h = Hypothesis { t0: ti, p0: pi, v };
        let (mut ks, mut around) = inliers(&radar, &h, cfg);
        for _ in 0..2 {
            match refit(&radar, &ks) {
                Some(r) => h = r,
                None => break,
            }
            (ks, around) = inliers(&radar, &h, cfg);
        }
        let (Some(&a), Some(&b)) = (ks.first(), ks.last()) else {
            continue;
        };
        let span = radar[b].0.secs_since(radar[a].0);
        // The line is in the air over its whole span (it is straight: its ends say so).
        let low_z = h.at(radar[a].0).z.min(h.at(radar[b].0).z);
        let speed = h.v.norm();
        if ks.len() < cfg.min_inliers
            || span < cfg.min_span_s
            || low_z < cfg.min_z_m
            || !(cfg.min_speed_mps..=cfg.max_speed_mps).contains(&speed)
        {
            continue;
        }
        // The clutter's share of the gate: the returns around the line (one added, so that
        // an empty shell still says something), scaled by the volumes (the gate's sphere is
        // 1/26 of the shell from one to three gates).
        let chance = (around as f64 + 1.0) / 26.0;
        let log10_p = poisson_tail_log10(ks.len(), chance);
        if log10_p > cfg.max_chance_log10 {
            continue;
        }
        // The least likely by chance; the first drawn keeps a tie.
        if best.as_ref().is_none_or(|(e, _, _)| log10_p < *e) {
            best = Some((log10_p, h, ks));
        }
    }
    let (log10_chance, h, ks) = best?;
    Some(RadarLine {
        inliers: ks.iter().map(|&k| radar[k].2).collect(),
        log10_chance,
        t_mean: h.t0,
        mean: h.p0,
        velocity: h.v,
    })
}

#[cfg(test)]
mod tests {
    use super::poisson_tail_log10;

    #[test]
    fn the_poisson_tail_matches_its_sum() {
        // P(X >= 0) = 1; P(X >= 1) = 1 - e^-l; P(X >= 2) = 1 - e^-l (1 + l).
        let l: f64 = 0.7;
        assert!(poisson_tail_log10(0, l).abs() < 1e-9);
        let p1 = 1.0 - (-l).exp();
        assert!((poisson_tail_log10(1, l) - p1.log10()).abs() < 1e-9);
        let p2 = 1.0 - (-l).exp() * (1.0 + l);
        assert!((poisson_tail_log10(2, l) - p2.log10()).abs() < 1e-9);
        // Far in the tail: 10 counts of mean 0.5 are under 1e-9 likely.
        assert!(poisson_tail_log10(10, 0.5) < -9.0);
    }
}
