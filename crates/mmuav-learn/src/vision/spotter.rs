//! The spotter: a light fully-convolutional detector that finds small UAVs in a (downscaled)
//! fisheye view, for the frames where no 3-D track says where to look.
//!
//! Network ([`SpotterNet`]): a 4×4 convolution with stride 2, two 3×3 convolutions each
//! followed by 2×2 max pooling, one more 3×3 convolution (16, 16, 32, 32 channels, ReLU), then
//! two 1×1 heads on the resulting grid of 8×8-pixel cells ([`SPOTTER_STRIDE`]): one logit per
//! cell (is a target's centre in this cell?) and an in-cell offset (two logits, through a
//! sigmoid to [0, 1) of the cell). The receptive field of a cell is 38 px, enough for a
//! few-pixel UAV and its surroundings (a bird, a roof edge, a cloud rim). The view is padded
//! on the right and bottom (edge replicated) to a multiple of 8; candidates are in the input's
//! pixel coordinates (pixel `(i, j)` covers `[i, i+1) × [j, j+1)`).
//!
//! Decoding ([`HeatMap::candidates`]): the cells whose probability reaches the threshold and
//! is a local maximum of its 3×3 neighbourhood, by falling score (ties: the earlier cell),
//! greedily suppressing those within [`DetectParams::nms_radius`] of a kept one, at most
//! [`DetectParams::max_candidates`].
//!
//! Training ([`Spotter::fit`]) on `(view, true UAV pixel positions)` pairs: each step sees a
//! random square patch of a view ([`SpotterTrainConfig::patch`] px; with probability
//! [`SpotterTrainConfig::target_prob`] one that contains a target), mirrored and
//! photometrically jittered; hard negatives (birds, building edges, the lens rim) come from the
//! views themselves. The heat-map loss is the penalty-reduced focal loss of CenterNet: for the
//! cell that holds a target `(1 − p)² · −ln p`, for the others `(1 − y)⁴ · p² · −ln(1 − p)`
//! with `y` a Gaussian (σ = [`SpotterTrainConfig::sigma`] cells) of the distance to the nearest
//! target, so the neighbours of a target are barely penalised; both are divided by the number
//! of targets. The offset loss is the squared error of the offsets at the target cells. The
//! heat bias starts at the logit of 1 %, so that the sky's many cells do not swamp the first
//! steps. Validation (whole held-out views) reports the loss, the precision and recall of the
//! candidates (a target is found when a candidate lies within one cell, [`SPOTTER_STRIDE`]
//! px; `tn` counts the remaining cells) and the RMS position error of the found targets.

use candle_core::{Device, Tensor};
use image::RgbImage;
use mmuav_core::features::FeatureSchema;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::augment::{chance, Photometric};
use super::{input_schema, ChannelNorm, Pixels};
use crate::error::{LearnError, Result};
use crate::model::{positive_sizes, Network, Trained};
use crate::nn::{max_pool2, Conv2d, ConvSpec};
use crate::params::{Init, Params};
use crate::train::{fit, split, ClassMetrics, Objective, Schedule, TrainEvent, Validation};

/// File name of the spotter's weights in a models directory.
pub const SPOTTER_WEIGHTS: &str = "spotter.safetensors";
/// File name of the spotter's config in a models directory.
pub const SPOTTER_CONFIG: &str = "spotter.json";
/// Pixels per heat-map cell along each axis.
pub const SPOTTER_STRIDE: usize = 8;
/// Prior probability of a target in a cell, at initialisation.
const PRIOR: f32 = 0.01;
/// A patch drawn around a target keeps it at least this far (pixels) inside.
const MARGIN: f32 = 4.0;

/// Architecture of the spotter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SpotterConfig {
    /// Channels of the four convolutions.
    pub channels: [usize; 4],
}

impl Default for SpotterConfig {
    fn default() -> Self {
        Self {
            channels: [16, 16, 32, 32],
        }
    }
}

/// The spotter's layers.
#[derive(Debug, Clone)]
pub struct SpotterNet {
    pub(crate) convs: [Conv2d; 4],
    pub(crate) heat: Conv2d,
    pub(crate) offset: Conv2d,
}

impl SpotterNet {
    /// Heat logits `[N, Hc, Wc]` and offset logits `[N, Hc, Wc, 2]` of standardised views
    /// `[N, H, W, 3]` (`H`, `W` multiples of [`SPOTTER_STRIDE`]; `Hc = H / 8`).
    pub fn forward(&self, x: &Tensor) -> Result<(Tensor, Tensor)> {
        let [c1, c2, c3, c4] = &self.convs;
        let h = c1.forward_relu(x)?;
        let h = max_pool2(&c2.forward_relu(&h)?)?;
        let h = max_pool2(&c3.forward_relu(&h)?)?;
        let h = c4.forward_relu(&h)?;
        let heat = self.heat.forward(&h)?.squeeze(3)?;
        Ok((heat, self.offset.forward(&h)?))
    }
}

impl Network for SpotterNet {
    type Config = SpotterConfig;
    type Norm = ChannelNorm;
    const WEIGHTS: &'static str = SPOTTER_WEIGHTS;
    const CONFIG: &'static str = SPOTTER_CONFIG;

    fn schema(_: &SpotterConfig) -> FeatureSchema {
        input_schema()
    }

    fn check(config: &SpotterConfig, norm: &ChannelNorm) -> std::result::Result<(), String> {
        positive_sizes("spotter channels", &config.channels).map_err(|e| e.to_string())?;
        norm.check()
    }

    fn build(config: &SpotterConfig, p: &mut Params) -> Result<Self> {
        let [a, b, c, d] = config.channels;
        let first = ConvSpec {
            c_in: 3,
            c_out: a,
            kernel: 4,
            stride: 2,
            pad: 1,
        };
        let prior = (PRIOR / (1.0 - PRIOR)).ln();
        Ok(Self {
            convs: [
                Conv2d::new(p, "conv1", first)?,
                Conv2d::new(p, "conv2", ConvSpec::same(a, b, 3))?,
                Conv2d::new(p, "conv3", ConvSpec::same(b, c, 3))?,
                Conv2d::new(p, "conv4", ConvSpec::same(c, d, 3))?,
            ],
            heat: Conv2d::with_init(
                p,
                "heat",
                ConvSpec::same(d, 1, 1),
                Init::FanIn(d),
                Init::Const(prior),
            )?,
            offset: Conv2d::with_init(
                p,
                "offset",
                ConvSpec::same(d, 2, 1),
                Init::FanIn(d),
                Init::Zeros,
            )?,
        })
    }
}

/// One training view and the pixel positions of the UAVs in it (none for an empty sky).
#[derive(Debug, Clone, PartialEq)]
pub struct SpotterSample {
    pub image: RgbImage,
    pub targets: Vec<[f32; 2]>,
}

/// A found UAV: its position in the input's pixel coordinates and the cell's probability.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub x: f32,
    pub y: f32,
    pub score: f32,
}

/// How the heat map becomes candidates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DetectParams {
    /// Minimum cell probability.
    pub threshold: f32,
    /// At most this many candidates, the best first.
    pub max_candidates: usize,
    /// A candidate this close (pixels) to a better one is suppressed.
    pub nms_radius: f32,
}

impl Default for DetectParams {
    fn default() -> Self {
        Self {
            threshold: 0.5,
            max_candidates: 10,
            nms_radius: 12.0,
        }
    }
}

/// The spotter's output for one view: per cell, the probability of a target and its in-cell
/// offset (fractions of a cell), row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap {
    pub(crate) cols: usize,
    pub(crate) rows: usize,
    pub(crate) prob: Vec<f32>,
    pub(crate) offset: Vec<[f32; 2]>,
    pub(crate) width: usize,
    pub(crate) height: usize,
}

impl HeatMap {
    /// Cells across.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Cells down.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Probability of a target in each cell, row-major (`cols · rows` values).
    pub fn prob(&self) -> &[f32] {
        &self.prob
    }

    /// In-cell offset `[x, y]` of each cell, fractions of a cell in [0, 1).
    pub fn offset(&self) -> &[[f32; 2]] {
        &self.offset
    }

    /// The input's size, pixels (candidates are clamped into it).
    pub fn input_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Whether cell `i` is a local maximum (ties: the earlier cell wins).
    fn is_peak(&self, i: usize) -> bool {
        let (cx, cy) = ((i % self.cols) as isize, (i / self.cols) as isize);
        let p = self.prob[i];
        for dy in -1..=1 {
            for dx in -1..=1 {
                let (x, y) = (cx + dx, cy + dy);
                if (dx, dy) == (0, 0)
                    || x < 0
                    || y < 0
                    || x >= self.cols as isize
                    || y >= self.rows as isize
                {
                    continue;
                }
                let j = y as usize * self.cols + x as usize;
                let q = self.prob[j];
                if q > p || (q == p && j < i) {
                    return false;
                }
            }
        }
        true
    }

    /// The candidates (see the module docs).
    pub fn candidates(&self, params: &DetectParams) -> Vec<Candidate> {
        let mut peaks: Vec<usize> = (0..self.prob.len())
            .filter(|&i| self.prob[i] >= params.threshold && self.is_peak(i))
            .collect();
        peaks.sort_by(|&a, &b| self.prob[b].total_cmp(&self.prob[a]).then(a.cmp(&b)));
        let s = SPOTTER_STRIDE as f32;
        let mut out: Vec<Candidate> = Vec::new();
        for i in peaks {
            if out.len() >= params.max_candidates {
                break;
            }
            let [ox, oy] = self.offset[i];
            let x = (((i % self.cols) as f32 + ox) * s).clamp(0.0, self.width as f32);
            let y = (((i / self.cols) as f32 + oy) * s).clamp(0.0, self.height as f32);
            let r2 = params.nms_radius * params.nms_radius;
            if out
                .iter()
                .all(|c| (c.x - x).powi(2) + (c.y - y).powi(2) > r2)
            {
                out.push(Candidate {
                    x,
                    y,
                    score: self.prob[i],
                });
            }
        }
        out
    }
}

/// The training-time augmentation of a patch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SpotterAugment {
    /// Probability of a left-right mirror, and (independently) of a top-bottom one.
    pub flip_prob: f64,
    pub photometric: Photometric,
}

impl Default for SpotterAugment {
    fn default() -> Self {
        Self {
            flip_prob: 0.5,
            photometric: Photometric::default(),
        }
    }
}

impl SpotterAugment {
    /// No augmentation.
    pub fn none() -> Self {
        Self {
            flip_prob: 0.0,
            photometric: Photometric::none(),
        }
    }
}

/// How to train the spotter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SpotterTrainConfig {
    /// Epochs, batch size (patches), optimiser, validation fraction (whole views), patience,
    /// seed.
    #[serde(flatten)]
    pub schedule: Schedule,
    /// Side of the square training patches, pixels (a multiple of 8; every training view must
    /// be at least this large). 0: whole views, which must then share one size.
    pub patch: usize,
    /// Patches drawn from each training view per epoch.
    pub patches_per_view: usize,
    /// Probability that a patch is drawn around one of the view's targets (when it has any).
    pub target_prob: f64,
    /// Width (cells) of the Gaussian that spares a target's neighbour cells in the loss.
    pub sigma: f32,
    /// Weight of the offset loss.
    pub offset_weight: f32,
    pub augment: SpotterAugment,
    /// Decoding for the validation metrics.
    pub detect: DetectParams,
}

impl Default for SpotterTrainConfig {
    fn default() -> Self {
        Self {
            schedule: Schedule {
                epochs: 30,
                batch_size: 8,
                learning_rate: 3e-3,
                weight_decay: 1e-4,
                val_fraction: 0.2,
                patience: Some(6),
                seed: 0,
                cosine: false,
            },
            patch: 96,
            patches_per_view: 2,
            target_prob: 0.5,
            sigma: 0.5,
            offset_weight: 1.0,
            augment: SpotterAugment::default(),
            detect: DetectParams::default(),
        }
    }
}

impl SpotterTrainConfig {
    fn validate(&self) -> Result<()> {
        self.schedule.validate()?;
        self.augment.photometric.validate()?;
        positive_sizes("patches_per_view", &[self.patches_per_view])?;
        let probs = [self.target_prob, self.augment.flip_prob];
        let ok = self.patch.is_multiple_of(SPOTTER_STRIDE)
            && probs.iter().all(|p| (0.0..=1.0).contains(p))
            && self.sigma.is_finite()
            && self.sigma > 0.0
            && self.offset_weight.is_finite()
            && self.offset_weight >= 0.0;
        if ok {
            Ok(())
        } else {
            Err(LearnError::Config(format!(
                "spotter training: patch must be a multiple of {SPOTTER_STRIDE}, target_prob and flip_prob in [0, 1], sigma > 0, offset_weight >= 0"
            )))
        }
    }
}

/// An input error unless `sample` is a usable view (at least one cell, targets inside).
fn check_sample(i: usize, s: &SpotterSample) -> Result<()> {
    let (w, h) = (s.image.width() as f32, s.image.height() as f32);
    let min = SPOTTER_STRIDE as u32;
    if s.image.width() < min || s.image.height() < min {
        return Err(LearnError::Input(format!(
            "spotter sample {i}: the view is {w}x{h}, smaller than one {min}x{min} cell"
        )));
    }
    for t in &s.targets {
        if !(t[0].is_finite()
            && t[1].is_finite()
            && (0.0..w).contains(&t[0])
            && (0.0..h).contains(&t[1]))
        {
            return Err(LearnError::Input(format!(
                "spotter sample {i}: target ({}, {}) lies outside the {w}x{h} view",
                t[0], t[1]
            )));
        }
    }
    Ok(())
}

/// The training targets of one view's heat-map grid.
struct Labels {
    /// 1 at target cells.
    pos: Vec<f32>,
    /// Weight of the negative term: `(1 − y)⁴` away from the target cells, 0 at them.
    neg: Vec<f32>,
    /// In-cell offsets at target cells (0 elsewhere), and their mask.
    offset: Vec<f32>,
    offset_mask: Vec<f32>,
    n_pos: usize,
}

impl Labels {
    fn new(targets: &[[f32; 2]], cols: usize, rows: usize, sigma: f32) -> Self {
        let n = cols * rows;
        let mut y = vec![0f32; n];
        let mut pos = vec![0f32; n];
        let mut offset = vec![0f32; 2 * n];
        let mut offset_mask = vec![0f32; 2 * n];
        let s = SPOTTER_STRIDE as f32;
        for t in targets {
            let (gx, gy) = (t[0] / s, t[1] / s);
            let (cx, cy) = ((gx as usize).min(cols - 1), (gy as usize).min(rows - 1));
            for j in cy.saturating_sub(2)..(cy + 3).min(rows) {
                for i in cx.saturating_sub(2)..(cx + 3).min(cols) {
                    let d2 = (i as f32 + 0.5 - gx).powi(2) + (j as f32 + 0.5 - gy).powi(2);
                    let k = j * cols + i;
                    y[k] = y[k].max((-d2 / (2.0 * sigma * sigma)).exp());
                }
            }
            let k = cy * cols + cx;
            pos[k] = 1.0;
            offset[2 * k] = gx - cx as f32;
            offset[2 * k + 1] = gy - cy as f32;
            offset_mask[2 * k] = 1.0;
            offset_mask[2 * k + 1] = 1.0;
        }
        let neg = y
            .iter()
            .zip(&pos)
            .map(|(&y, &p)| if p > 0.0 { 0.0 } else { (1.0 - y).powi(4) })
            .collect();
        let n_pos = pos.iter().filter(|&&p| p > 0.0).count();
        Self {
            pos,
            neg,
            offset,
            offset_mask,
            n_pos,
        }
    }

    /// The labels of several views of one grid size, concatenated.
    fn concat(all: Vec<Labels>) -> Labels {
        let mut out = Labels {
            pos: Vec::new(),
            neg: Vec::new(),
            offset: Vec::new(),
            offset_mask: Vec::new(),
            n_pos: 0,
        };
        for l in all {
            out.pos.extend(l.pos);
            out.neg.extend(l.neg);
            out.offset.extend(l.offset);
            out.offset_mask.extend(l.offset_mask);
            out.n_pos += l.n_pos;
        }
        out
    }
}

/// `ln(1 + eˣ)`, stably: `max(x, 0) + ln(1 + e^{−|x|})`.
fn softplus(x: &Tensor) -> Result<Tensor> {
    Ok((x.relu()? + (x.abs()?.neg()?.exp()? + 1.0)?.log()?)?)
}

/// The spotter's loss (see the module docs) of heat logits `z` `[N, Hc, Wc]` and offset
/// logits `o` `[N, Hc, Wc, 2]` against `labels`.
fn spotter_loss(z: &Tensor, o: &Tensor, labels: &Labels, offset_weight: f32) -> Result<Tensor> {
    let dev = &Device::Cpu;
    let shape = z.shape().clone();
    let pos = Tensor::from_slice(&labels.pos, &shape, dev)?;
    let neg = Tensor::from_slice(&labels.neg, &shape, dev)?;
    let sp = softplus(z)?; // −ln(1 − p)
    let sn = (&sp - z)?; // −ln p
    let p = sn.neg()?.exp()?;
    let pos_term = (pos * (p.affine(-1.0, 1.0)?.sqr()? * &sn)?)?;
    let neg_term = (neg * (p.sqr()? * sp)?)?;
    let heat = (pos_term + neg_term)?.sum_all()?;
    let t = Tensor::from_slice(&labels.offset, o.shape(), dev)?;
    let m = Tensor::from_slice(&labels.offset_mask, o.shape(), dev)?;
    let d = (candle_nn::ops::sigmoid(o)? - t)?;
    let off = (d.sqr()? * m)?.sum_all()?;
    let total = (heat + off.affine(f64::from(offset_weight), 0.0)?)?;
    Ok(total.affine(1.0 / labels.n_pos.max(1) as f64, 0.0)?)
}

/// A patch origin along one axis that keeps the target `t` at least [`MARGIN`] inside.
fn origin_near(t: f32, side: usize, size: usize, rng: &mut ChaCha8Rng) -> usize {
    let max = size - side;
    let lo = ((t + MARGIN - side as f32).ceil().max(0.0) as usize).min(max);
    let hi = ((t - MARGIN).floor().max(0.0) as usize).min(max);
    if lo < hi {
        rng.random_range(lo..=hi)
    } else {
        lo.min(hi)
    }
}

/// One augmented training patch of `s` and its targets in the patch's coordinates.
fn draw_patch(
    s: &SpotterSample,
    cfg: &SpotterTrainConfig,
    rng: &mut ChaCha8Rng,
) -> (Pixels, Vec<[f32; 2]>) {
    let (w, h) = (s.image.width() as usize, s.image.height() as usize);
    let (pw, ph) = if cfg.patch == 0 {
        (w, h)
    } else {
        (cfg.patch, cfg.patch)
    };
    let aim = !s.targets.is_empty() && chance(rng, cfg.target_prob);
    let (x0, y0) = if aim {
        let t = s.targets[rng.random_range(0..s.targets.len())];
        (origin_near(t[0], pw, w, rng), origin_near(t[1], ph, h, rng))
    } else {
        (rng.random_range(0..=w - pw), rng.random_range(0..=h - ph))
    };
    let fx = chance(rng, cfg.augment.flip_prob);
    let fy = chance(rng, cfg.augment.flip_prob);
    let mut px = Pixels::crop_of(&s.image, x0, y0, pw, ph).flipped(fx, fy);
    cfg.augment.photometric.apply(&mut px, rng);
    let (ox, oy) = (x0 as f32, y0 as f32);
    let targets = s
        .targets
        .iter()
        .map(|t| [t[0] - ox, t[1] - oy])
        .filter(|t| (0.0..pw as f32).contains(&t[0]) && (0.0..ph as f32).contains(&t[1]))
        .map(|[x, y]| {
            [
                if fx { pw as f32 - x } else { x },
                if fy { ph as f32 - y } else { y },
            ]
        })
        .collect();
    (px.padded_to(SPOTTER_STRIDE), targets)
}

/// Found targets: a candidate within one cell of a target, matched greedily (targets in order,
/// each to its nearest free candidate). Returns `(tp, fp, fn, Σ squared error)`.
fn match_targets(cands: &[Candidate], targets: &[[f32; 2]]) -> (usize, usize, usize, f64) {
    let r2 = (SPOTTER_STRIDE * SPOTTER_STRIDE) as f32;
    let mut used = vec![false; cands.len()];
    let (mut tp, mut sq) = (0usize, 0f64);
    for t in targets {
        let best = cands
            .iter()
            .enumerate()
            .filter(|(j, _)| !used[*j])
            .map(|(j, c)| (j, (c.x - t[0]).powi(2) + (c.y - t[1]).powi(2)))
            .filter(|(_, d2)| *d2 <= r2)
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        if let Some((j, d2)) = best {
            used[j] = true;
            tp += 1;
            sq += f64::from(d2);
        }
    }
    (tp, cands.len() - tp, targets.len() - tp, sq)
}

/// The heat maps of the network's outputs (heat logits `z`, offset logits `o`) for views of
/// `width × height` pixels.
fn heat_maps(z: &Tensor, o: &Tensor, width: usize, height: usize) -> Result<Vec<HeatMap>> {
    let (n, rows, cols) = z.dims3()?;
    let p = candle_nn::ops::sigmoid(z)?
        .flatten_all()?
        .to_vec1::<f32>()?;
    let o = candle_nn::ops::sigmoid(o)?
        .flatten_all()?
        .to_vec1::<f32>()?;
    let cells = rows * cols;
    Ok((0..n)
        .map(|b| HeatMap {
            cols,
            rows,
            prob: p[b * cells..(b + 1) * cells].to_vec(),
            offset: o[2 * b * cells..2 * (b + 1) * cells]
                .chunks_exact(2)
                .map(|c| [c[0], c[1]])
                .collect(),
            width,
            height,
        })
        .collect())
}

/// Training on patches; validation on whole held-out views.
struct SpotterObjective<'a> {
    samples: &'a [SpotterSample],
    norm: &'a ChannelNorm,
    train: &'a SpotterTrainConfig,
    val: Vec<usize>,
}

impl SpotterObjective<'_> {
    /// The loss, the heat map and the targets of one validation view.
    fn validate_view(&self, net: &SpotterNet, i: usize) -> Result<(f32, HeatMap)> {
        let s = &self.samples[i];
        let (w, h) = (s.image.width() as usize, s.image.height() as usize);
        let px = Pixels::from_rgb(&s.image).padded_to(SPOTTER_STRIDE);
        let x = self.norm.tensor(&[&px])?;
        let (z, o) = net.forward(&x)?;
        let (_, rows, cols) = z.dims3()?;
        let labels = Labels::new(&s.targets, cols, rows, self.train.sigma);
        let loss = spotter_loss(&z, &o, &labels, self.train.offset_weight)?;
        let map = heat_maps(&z, &o, w, h)?.into_iter().next();
        let map = map.ok_or_else(|| LearnError::Data("empty heat map".into()))?;
        Ok((loss.to_scalar::<f32>()?, map))
    }
}

impl Objective<SpotterNet> for SpotterObjective<'_> {
    fn loss(
        &mut self,
        net: &SpotterNet,
        ids: &[usize],
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<Tensor>> {
        let mut patches = Vec::with_capacity(ids.len());
        let mut labels = Vec::with_capacity(ids.len());
        for &i in ids {
            let (px, targets) = draw_patch(&self.samples[i], self.train, rng);
            let (cols, rows) = (px.width / SPOTTER_STRIDE, px.height / SPOTTER_STRIDE);
            labels.push(Labels::new(&targets, cols, rows, self.train.sigma));
            patches.push(px);
        }
        let refs: Vec<&Pixels> = patches.iter().collect();
        let (z, o) = net.forward(&self.norm.tensor(&refs)?)?;
        let labels = Labels::concat(labels);
        spotter_loss(&z, &o, &labels, self.train.offset_weight).map(Some)
    }

    fn validate(&mut self, net: &SpotterNet) -> Result<Validation> {
        let (mut loss, mut sq) = (0f64, 0f64);
        let (mut tp, mut fp, mut fn_, mut cells) = (0, 0, 0, 0);
        for &i in &self.val {
            let (l, map) = self.validate_view(net, i)?;
            let cands = map.candidates(&self.train.detect);
            let (t, f, m, s) = match_targets(&cands, &self.samples[i].targets);
            loss += f64::from(l);
            (tp, fp, fn_, sq) = (tp + t, fp + f, fn_ + m, sq + s);
            cells += map.prob.len();
        }
        let tn = cells.saturating_sub(tp + fp + fn_);
        Ok(Validation {
            loss: (loss / self.val.len().max(1) as f64) as f32,
            metrics: Some(ClassMetrics::from_counts(tp, fp, tn, fn_)),
            rmse: (tp > 0).then(|| (sq / tp as f64).sqrt() as f32),
            accuracy: None,
        })
    }
}

/// A trained spotter.
pub type Spotter = Trained<SpotterNet>;

/// Per-channel norm of u8 images, without converting them whole.
fn norm_of(images: &[&RgbImage]) -> ChannelNorm {
    let px: Vec<Pixels> = images
        .iter()
        .map(|img| {
            // Every 4th pixel of every 4th row is plenty for three means and stds.
            let (w, h) = (img.width() as usize, img.height() as usize);
            let data = (0..h)
                .step_by(4)
                .flat_map(|y| (0..w).step_by(4).map(move |x| (x, y)))
                .flat_map(|(x, y)| img.get_pixel(x as u32, y as u32).0)
                .map(|v| f32::from(v) / 255.0)
                .collect();
            Pixels {
                width: w.div_ceil(4),
                height: h.div_ceil(4),
                data,
            }
        })
        .collect();
    ChannelNorm::from_images(px.iter())
}

impl Trained<SpotterNet> {
    /// Trains a spotter on `(view, targets)` samples (see the module docs). A view smaller than
    /// one cell or than the training patch, or a target outside its view, is an error naming
    /// the sample.
    pub fn fit(
        samples: &[SpotterSample],
        config: &SpotterConfig,
        train: &SpotterTrainConfig,
        progress: &mut dyn FnMut(TrainEvent),
    ) -> Result<Self> {
        positive_sizes("spotter channels", &config.channels)?;
        train.validate()?;
        for (i, s) in samples.iter().enumerate() {
            check_sample(i, s)?;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(train.schedule.seed);
        let parts = split::shuffled(
            (0..samples.len()).collect(),
            train.schedule.val_fraction,
            &mut rng,
        );
        check_sizes(samples, &parts.train, train.patch)?;
        let views: Vec<&RgbImage> = parts.train.iter().map(|&i| &samples[i].image).collect();
        let norm = norm_of(&views);
        let mut order = Vec::with_capacity(parts.train.len() * train.patches_per_view);
        for _ in 0..train.patches_per_view {
            order.extend_from_slice(&parts.train);
        }
        let n_val = parts.val.len();
        let mut objective = SpotterObjective {
            samples,
            norm: &norm,
            train,
            val: parts.val,
        };
        let net = fit(
            config,
            &train.schedule,
            order,
            n_val,
            &mut rng,
            &mut objective,
            progress,
        )?;
        Ok(Trained::new(config.clone(), norm, net))
    }

    /// The heat map of one view (any size of at least one cell).
    pub fn heat_map(&self, view: &RgbImage) -> Result<HeatMap> {
        let min = SPOTTER_STRIDE as u32;
        if view.width() < min || view.height() < min {
            return Err(LearnError::Input(format!(
                "the spotter needs a view of at least {min}x{min} pixels, got {}x{}",
                view.width(),
                view.height()
            )));
        }
        let px = Pixels::from_rgb(view).padded_to(SPOTTER_STRIDE);
        let x = self.norm.tensor(&[&px])?;
        let (w, h) = (view.width() as usize, view.height() as usize);
        let (z, o) = self.net.forward(&x)?;
        heat_maps(&z, &o, w, h)?
            .into_iter()
            .next()
            .ok_or_else(|| LearnError::Data("empty heat map".into()))
    }

    /// The candidate UAV positions in one view, the best first.
    pub fn detect(&self, view: &RgbImage, params: &DetectParams) -> Result<Vec<Candidate>> {
        Ok(self.heat_map(view)?.candidates(params))
    }
}

/// A data error unless the training views fit the patch (or share one size for whole views).
fn check_sizes(samples: &[SpotterSample], train: &[usize], patch: usize) -> Result<()> {
    let Some(&first) = train.first() else {
        return Err(LearnError::Data(
            "the spotter needs at least one training view".into(),
        ));
    };
    let size0 = samples[first].image.dimensions();
    for &i in train {
        let (w, h) = samples[i].image.dimensions();
        if patch == 0 && (w, h) != size0 {
            return Err(LearnError::Data(format!(
                "spotter sample {i} is {w}x{h} but sample {first} is {}x{}: training on whole views (patch 0) needs one size",
                size0.0, size0.1
            )));
        }
        if (w as usize) < patch || (h as usize) < patch {
            return Err(LearnError::Data(format!(
                "spotter sample {i} is {w}x{h}, smaller than the {patch}x{patch} training patch"
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(cols: usize, rows: usize, prob: Vec<f32>) -> HeatMap {
        let n = prob.len();
        HeatMap {
            cols,
            rows,
            prob,
            offset: vec![[0.5, 0.25]; n],
            width: cols * SPOTTER_STRIDE,
            height: rows * SPOTTER_STRIDE,
        }
    }

    #[test]
    fn candidates_are_thresholded_local_maxima_after_nms() {
        #[rustfmt::skip]
        let m = map(4, 3, vec![
            0.9, 0.8, 0.1, 0.0,
            0.2, 0.1, 0.1, 0.7,
            0.0, 0.6, 0.6, 0.3,
        ]);
        let c = m.candidates(&DetectParams {
            threshold: 0.5,
            max_candidates: 10,
            nms_radius: 1.0,
        });
        // Peaks: (0,0) 0.9; (3,1) 0.7; of the tied (1,2)/(2,2) the earlier. 0.8 is not a peak.
        let pos: Vec<(f32, f32, f32)> = c.iter().map(|c| (c.x, c.y, c.score)).collect();
        assert_eq!(
            pos,
            vec![(4.0, 2.0, 0.9), (28.0, 10.0, 0.7), (12.0, 18.0, 0.6)]
        );
        // A wide NMS radius keeps only those farther than 20 px from a better one.
        let c = m.candidates(&DetectParams {
            threshold: 0.5,
            max_candidates: 10,
            nms_radius: 20.0,
        });
        assert_eq!(c.len(), 2, "{c:?}");
        let c = m.candidates(&DetectParams {
            threshold: 0.65,
            max_candidates: 1,
            nms_radius: 1.0,
        });
        assert_eq!(c.len(), 1);
    }

    #[test]
    fn labels_mark_the_target_cell_and_spare_its_neighbours() {
        // Target at (13, 6): cell (1, 0), offset (0.625, 0.75).
        let l = Labels::new(&[[13.0, 6.0]], 4, 2, 0.5);
        assert_eq!(l.n_pos, 1);
        assert_eq!(l.pos[1], 1.0);
        assert_eq!(l.neg[1], 0.0);
        assert_eq!(&l.offset[2..4], &[0.625, 0.75]);
        assert_eq!(l.offset_mask.iter().sum::<f32>(), 2.0);
        // Neighbour (2, 0): centre (2.5, 0.5) vs (1.625, 0.75): d² = 0.828125.
        let y = (-0.828_125f32 / 0.5).exp();
        assert!((l.neg[2] - (1.0 - y).powi(4)).abs() < 1e-6);
        // Far cells weigh fully.
        assert!(l.neg[7] > 0.99);
    }

    #[test]
    fn the_loss_by_hand() {
        // One view of 2 cells: a target in cell 0, logits 0 (p = ½), no neighbour sparing
        // (tiny sigma): (½)²·ln 2 + 1·(½)²·ln 2; offsets sigmoid(0) = ½ vs (0.25, 0.5).
        let l = Labels::new(&[[2.0, 4.0]], 2, 1, 1e-3);
        let z = Tensor::zeros((1, 1, 2), candle_core::DType::F32, &Device::Cpu).unwrap();
        let o = Tensor::zeros((1, 1, 2, 2), candle_core::DType::F32, &Device::Cpu).unwrap();
        let v = spotter_loss(&z, &o, &l, 2.0)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        let want = 0.5 * 2f32.ln() + 2.0 * 0.25f32.powi(2);
        assert!((v - want).abs() < 1e-6, "{v} vs {want}");
    }

    #[test]
    fn matching_counts_found_missed_and_false() {
        let c = |x, y| Candidate { x, y, score: 1.0 };
        let cands = [c(10.0, 10.0), c(50.0, 50.0), c(13.0, 14.0)];
        let (tp, fp, fn_, sq) = match_targets(&cands, &[[12.0, 14.0], [90.0, 90.0]]);
        assert_eq!((tp, fp, fn_), (1, 2, 1));
        assert_eq!(sq, 1.0);
    }

    #[test]
    fn bad_samples_are_named() {
        let s = SpotterSample {
            image: RgbImage::new(16, 16),
            targets: vec![[3.0, 16.0]],
        };
        let e = check_sample(4, &s).unwrap_err().to_string();
        assert!(
            e.contains("spotter sample 4: target (3, 16) lies outside the 16x16 view"),
            "{e}"
        );
        let s = SpotterSample {
            image: RgbImage::new(16, 4),
            targets: vec![],
        };
        assert!(check_sample(0, &s)
            .unwrap_err()
            .to_string()
            .contains("smaller than one 8x8 cell"));
    }

    #[test]
    fn patches_keep_their_targets_and_mirror_them() {
        let s = SpotterSample {
            image: RgbImage::new(64, 48),
            targets: vec![[40.5, 20.0]],
        };
        let cfg = SpotterTrainConfig {
            patch: 16,
            target_prob: 1.0,
            augment: SpotterAugment {
                flip_prob: 0.5,
                photometric: Photometric::none(),
            },
            ..SpotterTrainConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..20 {
            let (px, t) = draw_patch(&s, &cfg, &mut rng);
            assert_eq!((px.width, px.height), (16, 16));
            assert_eq!(t.len(), 1);
            assert!(
                t[0].iter().all(|v| (MARGIN..=16.0 - MARGIN).contains(v)),
                "{t:?}"
            );
        }
    }
}
