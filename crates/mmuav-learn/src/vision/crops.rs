//! The crop classifier: which of the four UAV types a region-of-interest crop shows.
//!
//! The report crops the UAV's region of interest from the fisheye frames and classifies the
//! crops with EfficientNet-B7; here a small CNN trained from scratch stands in. A crop of any
//! size is resized to [`CROP_SIZE`]² (`image`'s `Triangle` filter: bilinear when enlarging,
//! and when shrinking its support widens with the factor, so it averages like a box filter
//! instead of aliasing), scaled to [0, 1] and standardised per channel ([`ChannelNorm`]).
//! 32 px keeps a batch of 16 crops within a few milliseconds on one core while a 10–30 px UAV
//! keeps its arms and body visible; the model file records the size and loading refuses
//! another.
//!
//! Network ([`CropNet`]): 3×3 convolution blocks (by default three, of 16, 32 and 64 channels;
//! ReLU; 2×2 max pooling after each but the last), global average pooling and one linear layer to the four
//! logits, in [`UavType`] index order. Training ([`CropClassifier::fit`]) follows the report:
//! from `(crop, type, group)` samples, where the group is the real sequence, at most
//! [`CropTrainConfig::max_per_group`] crops per group (drawn at random), class-balanced by
//! repeating the crops of the smaller classes, augmented afresh at every use ([`CropAugment`]:
//! mirrors, rotation by any angle, zoom, shift, blur, contrast, brightness, noise), with
//! softmax cross-entropy, AdamW and early stopping on a held-out share (whole groups where the
//! class has at least two, else a share of its crops), whose loss and accuracy go out through
//! [`TrainEvent`]. At test time the report soft-votes the softmax of the `k` most confident
//! keyframes of a sequence: [`soft_vote`].

use candle_core::{Device, Tensor};
use image::imageops::FilterType;
use image::RgbImage;
use mmuav_core::features::FeatureSchema;
use mmuav_core::UavType;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use super::augment::{Jitter, Photometric};
use super::{input_schema, ChannelNorm, Pixels};
use crate::error::{LearnError, Result};
use crate::model::{positive_sizes, Network, Trained};
use crate::nn::{global_avg_pool, max_pool2, Conv2d, ConvSpec, Linear};
use crate::params::Params;
use crate::train::{fit, Objective, Schedule, TrainEvent, Validation};

/// File name of the crop classifier's weights in a models directory.
pub const CROP_WEIGHTS: &str = "crop-classifier.safetensors";
/// File name of the crop classifier's config in a models directory.
pub const CROP_CONFIG: &str = "crop-classifier.json";
/// Side of the square every crop is resized to (see the module docs).
pub const CROP_SIZE: usize = 32;
/// Number of UAV types (outputs).
const N_TYPES: usize = UavType::ALL.len();
/// Crops per inference batch.
const PREDICT_CHUNK: usize = 64;

/// Architecture of the crop classifier.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CropConfig {
    /// Side the crops are resized to. This build reads [`CROP_SIZE`] only; the value is
    /// recorded so that a model made for another size is refused on load.
    pub size: usize,
    /// Channels of the convolution blocks, one entry a block (2×2 max pooling after every
    /// block but the last, so at most five blocks on a 32 px crop).
    pub channels: Vec<usize>,
}

impl Default for CropConfig {
    fn default() -> Self {
        Self {
            size: CROP_SIZE,
            channels: vec![16, 32, 64],
        }
    }
}

impl CropConfig {
    fn validate(&self) -> Result<()> {
        if self.size != CROP_SIZE {
            return Err(LearnError::Config(format!(
                "crop size {0}x{0}, but this build resizes crops to {CROP_SIZE}x{CROP_SIZE} (retrain the model)",
                self.size
            )));
        }
        if self.channels.is_empty() || self.channels.len() > 5 {
            return Err(LearnError::Config(format!(
                "crop classifier: {} convolution blocks, but it takes 1 to 5",
                self.channels.len()
            )));
        }
        positive_sizes("crop classifier channels", &self.channels)
    }
}

/// The crop classifier's layers.
#[derive(Debug, Clone)]
pub struct CropNet {
    pub(crate) convs: Vec<Conv2d>,
    pub(crate) head: Linear,
}

impl CropNet {
    /// Logits `[N, 4]` of standardised crops `[N, S, S, 3]`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        for (i, conv) in self.convs.iter().enumerate() {
            h = conv.forward_relu(&h)?;
            if i + 1 < self.convs.len() {
                h = max_pool2(&h)?;
            }
        }
        self.head.forward(&global_avg_pool(&h)?)
    }
}

impl Network for CropNet {
    type Config = CropConfig;
    type Norm = ChannelNorm;
    const WEIGHTS: &'static str = CROP_WEIGHTS;
    const CONFIG: &'static str = CROP_CONFIG;

    fn schema(_: &CropConfig) -> FeatureSchema {
        input_schema()
    }

    fn check(config: &CropConfig, norm: &ChannelNorm) -> std::result::Result<(), String> {
        config.validate().map_err(|e| e.to_string())?;
        norm.check()
    }

    fn build(config: &CropConfig, p: &mut Params) -> Result<Self> {
        let mut convs = Vec::with_capacity(config.channels.len());
        let mut from = 3;
        for (i, &to) in config.channels.iter().enumerate() {
            convs.push(Conv2d::new(
                p,
                &format!("conv{}", i + 1),
                ConvSpec::same(from, to, 3),
            )?);
            from = to;
        }
        Ok(Self {
            convs,
            head: p.scoped("head", |p| Linear::new(p, "w", "b", from, N_TYPES))?,
        })
    }
}

/// One training crop: the image, its UAV type, and its group (the real sequence it comes
/// from; crops of one group are held out together and capped together).
#[derive(Debug, Clone, PartialEq)]
pub struct CropSample {
    pub image: RgbImage,
    pub uav: UavType,
    pub group: u32,
}

/// The augmentation of each training crop, drawn afresh at every use.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct CropAugment {
    pub jitter: Jitter,
    pub photometric: Photometric,
}

impl CropAugment {
    /// No augmentation.
    pub fn none() -> Self {
        Self {
            jitter: Jitter::none(),
            photometric: Photometric::none(),
        }
    }

    /// One augmented copy of a resized crop.
    pub fn apply(&self, crop: &Pixels, rng: &mut ChaCha8Rng) -> Pixels {
        let mut out = self.jitter.apply(crop, rng);
        self.photometric.apply(&mut out, rng);
        out
    }
}

/// How to train the crop classifier.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CropTrainConfig {
    /// Epochs, batch size, optimiser, validation fraction (whole groups per class where there
    /// are at least two), patience, seed.
    #[serde(flatten)]
    pub schedule: Schedule,
    /// At most this many crops per group (the report's N ≤ 300 per real sequence).
    pub max_per_group: usize,
    pub augment: CropAugment,
}

impl Default for CropTrainConfig {
    fn default() -> Self {
        Self {
            schedule: Schedule {
                epochs: 40,
                batch_size: 32,
                learning_rate: 3e-3,
                weight_decay: 1e-4,
                val_fraction: 0.2,
                patience: Some(8),
                seed: 0,
                cosine: false,
            },
            max_per_group: 300,
            augment: CropAugment::default(),
        }
    }
}

impl CropTrainConfig {
    fn validate(&self) -> Result<()> {
        self.schedule.validate()?;
        positive_sizes("max_per_group", &[self.max_per_group])?;
        self.augment.jitter.validate()?;
        self.augment.photometric.validate()
    }
}

/// A crop resized to [`CROP_SIZE`]² as the classifier reads it (see the module docs); an
/// empty image is an error naming `what`.
pub fn prepare(crop: &RgbImage, what: &dyn Fn() -> String) -> Result<Pixels> {
    if crop.width() == 0 || crop.height() == 0 {
        return Err(LearnError::Input(format!(
            "{} is empty ({}x{})",
            what(),
            crop.width(),
            crop.height()
        )));
    }
    let s = CROP_SIZE as u32;
    let resized = image::imageops::resize(crop, s, s, FilterType::Triangle);
    Ok(Pixels::from_rgb(&resized))
}

/// The crops a training run uses: balanced training indices (with repeats) and validation.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Selection {
    train: Vec<usize>,
    val: Vec<usize>,
}

/// At most `cap` random crops of each group, in sample order.
fn capped_groups(samples: &[CropSample], cap: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut groups: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (i, s) in samples.iter().enumerate() {
        groups.entry(s.group).or_default().push(i);
    }
    let mut kept = Vec::new();
    for (_, mut idx) in groups {
        if idx.len() > cap {
            idx.shuffle(rng);
            idx.truncate(cap);
        }
        kept.extend(idx);
    }
    kept.sort_unstable();
    kept
}

/// Splits one class's crops (`units`: its groups' crop lists) into training and validation.
fn split_class(
    mut units: Vec<Vec<usize>>,
    val_fraction: f64,
    rng: &mut ChaCha8Rng,
) -> (Vec<usize>, Vec<usize>) {
    if val_fraction <= 0.0 {
        return (units.concat(), Vec::new());
    }
    if units.len() >= 2 {
        units.shuffle(rng);
        let n = units.len();
        let n_val = ((n as f64 * val_fraction).round() as usize).clamp(1, n - 1);
        let train = units.split_off(n_val);
        return (train.concat(), units.concat());
    }
    let mut idx = units.concat();
    idx.shuffle(rng);
    let n_val = ((idx.len() as f64 * val_fraction).round() as usize).min(idx.len() - 1);
    let train = idx.split_off(n_val);
    (train, idx)
}

/// `idx` repeated up to `target` entries: whole copies, then a random subset.
fn balanced(idx: &[usize], target: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut out = Vec::with_capacity(target);
    for _ in 0..target / idx.len() {
        out.extend_from_slice(idx);
    }
    let mut rest = idx.to_vec();
    rest.shuffle(rng);
    out.extend_from_slice(&rest[..target % idx.len()]);
    out
}

/// The capped, split and class-balanced selection (see the module docs).
fn select(
    samples: &[CropSample],
    train: &CropTrainConfig,
    rng: &mut ChaCha8Rng,
) -> Result<Selection> {
    let kept = capped_groups(samples, train.max_per_group, rng);
    let mut units: BTreeMap<(u8, u32), Vec<usize>> = BTreeMap::new();
    for i in kept {
        let s = &samples[i];
        units.entry((s.uav.index(), s.group)).or_default().push(i);
    }
    let mut per_class: Vec<Vec<usize>> = vec![Vec::new(); N_TYPES];
    let mut val = Vec::new();
    for (c, class_train) in per_class.iter_mut().enumerate() {
        let class_units: Vec<Vec<usize>> = units
            .iter()
            .filter(|((k, _), _)| usize::from(*k) == c)
            .map(|(_, v)| v.clone())
            .collect();
        if class_units.is_empty() {
            continue;
        }
        let (t, v) = split_class(class_units, train.schedule.val_fraction, rng);
        *class_train = t;
        val.extend(v);
    }
    let present: Vec<&Vec<usize>> = per_class.iter().filter(|c| !c.is_empty()).collect();
    if present.len() < 2 {
        return Err(LearnError::Data(format!(
            "the crop classifier needs at least two UAV types in its training split, got {}",
            present.len()
        )));
    }
    let target = present.iter().map(|c| c.len()).max().unwrap_or(0);
    let mut balanced_train = Vec::with_capacity(target * present.len());
    for class in present {
        balanced_train.extend(balanced(class, target, rng));
    }
    val.sort_unstable();
    Ok(Selection {
        train: balanced_train,
        val,
    })
}

/// Softmax cross-entropy and accuracy of logits rows against labels, in plain numbers.
fn ce_accuracy(logits: &[[f32; N_TYPES]], labels: &[usize]) -> (f32, f32) {
    let mut loss = 0f64;
    let mut right = 0usize;
    for (z, &y) in logits.iter().zip(labels) {
        let p = softmax(z);
        loss -= f64::from(p[y].max(1e-12)).ln();
        if argmax(&p) == y {
            right += 1;
        }
    }
    let n = labels.len().max(1) as f64;
    ((loss / n) as f32, (right as f64 / n) as f32)
}

/// Softmax of one row (in f64 for the sums).
fn softmax(z: &[f32; N_TYPES]) -> [f32; N_TYPES] {
    let m = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let e: Vec<f64> = z.iter().map(|v| f64::from(v - m).exp()).collect();
    let s: f64 = e.iter().sum();
    let mut out = [0f32; N_TYPES];
    for (o, v) in out.iter_mut().zip(&e) {
        *o = (v / s) as f32;
    }
    out
}

/// Index of the largest value (the first of ties).
fn argmax(p: &[f32; N_TYPES]) -> usize {
    let mut best = 0;
    for (i, v) in p.iter().enumerate() {
        if *v > p[best] {
            best = i;
        }
    }
    best
}

/// Logit rows of prepared crops, in batches.
fn logits_of(net: &CropNet, norm: &ChannelNorm, crops: &[&Pixels]) -> Result<Vec<[f32; N_TYPES]>> {
    let mut out = Vec::with_capacity(crops.len());
    for chunk in crops.chunks(PREDICT_CHUNK) {
        let z = net.forward(&norm.tensor(chunk)?)?;
        for row in z.to_vec2::<f32>()? {
            let mut r = [0f32; N_TYPES];
            for (a, b) in r.iter_mut().zip(row) {
                *a = b;
            }
            out.push(r);
        }
    }
    Ok(out)
}

/// Training on the selected crops: augmented copies, softmax cross-entropy.
struct CropObjective<'a> {
    samples: &'a [CropSample],
    prepared: &'a [Option<Pixels>],
    norm: &'a ChannelNorm,
    augment: &'a CropAugment,
    val: Vec<usize>,
}

impl CropObjective<'_> {
    fn crop(&self, i: usize) -> Result<&Pixels> {
        self.prepared
            .get(i)
            .and_then(Option::as_ref)
            .ok_or_else(|| LearnError::Data(format!("crop sample {i} was not prepared")))
    }
}

impl Objective<CropNet> for CropObjective<'_> {
    fn loss(
        &mut self,
        net: &CropNet,
        ids: &[usize],
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<Tensor>> {
        let mut crops = Vec::with_capacity(ids.len());
        for &i in ids {
            crops.push(self.augment.apply(self.crop(i)?, rng));
        }
        let refs: Vec<&Pixels> = crops.iter().collect();
        let labels: Vec<u32> = ids
            .iter()
            .map(|&i| u32::from(self.samples[i].uav.index()))
            .collect();
        let y = Tensor::from_vec(labels, ids.len(), &Device::Cpu)?;
        let z = net.forward(&self.norm.tensor(&refs)?)?;
        Ok(Some(candle_nn::loss::cross_entropy(&z, &y)?))
    }

    fn validate(&mut self, net: &CropNet) -> Result<Validation> {
        let mut crops = Vec::with_capacity(self.val.len());
        for &i in &self.val {
            crops.push(self.crop(i)?);
        }
        let z = logits_of(net, self.norm, &crops)?;
        let labels: Vec<usize> = self
            .val
            .iter()
            .map(|&i| usize::from(self.samples[i].uav.index()))
            .collect();
        let (loss, accuracy) = ce_accuracy(&z, &labels);
        Ok(Validation {
            loss,
            metrics: None,
            rmse: None,
            accuracy: Some(accuracy),
        })
    }
}

/// A trained crop classifier.
pub type CropClassifier = Trained<CropNet>;

impl Trained<CropNet> {
    /// Trains a crop classifier on `(crop, type, group)` samples (see the module docs). At
    /// least two types must remain in the training split; an empty crop is an error.
    pub fn fit(
        samples: &[CropSample],
        config: &CropConfig,
        train: &CropTrainConfig,
        progress: &mut dyn FnMut(TrainEvent),
    ) -> Result<Self> {
        config.validate()?;
        train.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(train.schedule.seed);
        let sel = select(samples, train, &mut rng)?;
        let mut prepared: Vec<Option<Pixels>> = vec![None; samples.len()];
        for &i in sel.train.iter().chain(&sel.val) {
            if prepared[i].is_none() {
                prepared[i] = Some(prepare(&samples[i].image, &|| format!("crop sample {i}"))?);
            }
        }
        let mut distinct: Vec<usize> = sel.train.clone();
        distinct.sort_unstable();
        distinct.dedup();
        let norm = ChannelNorm::from_images(distinct.iter().filter_map(|&i| prepared[i].as_ref()));
        let n_val = sel.val.len();
        let mut objective = CropObjective {
            samples,
            prepared: &prepared,
            norm: &norm,
            augment: &train.augment,
            val: sel.val,
        };
        let net = fit(
            config,
            &train.schedule,
            sel.train,
            n_val,
            &mut rng,
            &mut objective,
            progress,
        )?;
        Ok(Trained::new(config.clone(), norm, net))
    }

    /// The softmax over the four types (in [`UavType`] index order) of each crop; an empty
    /// crop is an error naming its index.
    pub fn predict(&self, crops: &[RgbImage]) -> Result<Vec<[f32; 4]>> {
        let mut prepared = Vec::with_capacity(crops.len());
        for (i, c) in crops.iter().enumerate() {
            prepared.push(prepare(c, &|| format!("crop {i}"))?);
        }
        let refs: Vec<&Pixels> = prepared.iter().collect();
        let z = logits_of(&self.net, &self.norm, &refs)?;
        Ok(z.iter().map(softmax).collect())
    }
}

/// The report's keyframe vote: the mean softmax of the `k` crops with the highest confidence
/// (the second of each pair; ties go to the earlier crop) and its most probable type; `None`
/// without crops or for `k = 0`.
pub fn soft_vote(scored: &[([f32; 4], f32)], k: usize) -> Option<([f32; 4], UavType)> {
    if scored.is_empty() || k == 0 {
        return None;
    }
    let mut order: Vec<usize> = (0..scored.len()).collect();
    order.sort_by(|&a, &b| scored[b].1.total_cmp(&scored[a].1).then(a.cmp(&b)));
    let chosen = &order[..k.min(order.len())];
    let mut mean = [0f32; 4];
    for &i in chosen {
        for (m, p) in mean.iter_mut().zip(&scored[i].0) {
            *m += p / chosen.len() as f32;
        }
    }
    Some((mean, UavType::ALL[argmax(&mean)]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(uav: UavType, group: u32) -> CropSample {
        CropSample {
            image: RgbImage::new(4, 4),
            uav,
            group,
        }
    }

    #[test]
    fn groups_are_capped_split_whole_and_classes_balanced() {
        // Mavic: groups 0 (10 crops), 1 (3), 2 (3), 3 (3), 4 (3); M30: group 9 (6 crops).
        let mut s: Vec<CropSample> = (0..10).map(|_| sample(UavType::Mavic3, 0)).collect();
        for g in 1..5 {
            s.extend((0..3).map(|_| sample(UavType::Mavic3, g)));
        }
        s.extend((0..6).map(|_| sample(UavType::M30, 9)));
        let cfg = CropTrainConfig {
            max_per_group: 4,
            ..CropTrainConfig::default()
        };
        let sel = select(&s, &cfg, &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
        // Mavic has 4 + 4·3 = 16 capped crops in 5 groups: one group (round(0.2·5)) held out.
        let held: Vec<u32> = sel.val.iter().map(|&i| s[i].group).collect();
        let mavic_held: Vec<u32> = held.iter().copied().filter(|&g| g != 9).collect();
        assert!(!mavic_held.is_empty() && mavic_held.iter().all(|&g| g == mavic_held[0]));
        // M30's single group: a share of its crops (round(0.2·4) = 1 of the 4 capped).
        assert_eq!(held.iter().filter(|&&g| g == 9).count(), 1);
        // No crop both trains and validates; group 0 contributes at most 4 distinct crops.
        assert!(sel.train.iter().all(|i| !sel.val.contains(i)));
        let mut distinct = sel.train.clone();
        distinct.sort_unstable();
        distinct.dedup();
        assert!(distinct.iter().filter(|&&i| s[i].group == 0).count() <= 4);
        // Balanced: as many M30 entries (3 distinct, repeated) as Mavic ones.
        let m30 = sel
            .train
            .iter()
            .filter(|&&i| s[i].uav == UavType::M30)
            .count();
        assert_eq!(m30 * 2, sel.train.len());
        assert_eq!(
            sel,
            select(&s, &cfg, &mut ChaCha8Rng::seed_from_u64(2)).unwrap()
        );
    }

    #[test]
    fn one_class_is_refused() {
        let s: Vec<CropSample> = (0..5).map(|g| sample(UavType::M300, g)).collect();
        let e = select(
            &s,
            &CropTrainConfig::default(),
            &mut ChaCha8Rng::seed_from_u64(0),
        );
        assert!(e
            .unwrap_err()
            .to_string()
            .contains("at least two UAV types"));
    }

    #[test]
    fn soft_vote_averages_the_most_confident() {
        let scored = [
            ([0.9, 0.1, 0.0, 0.0], 0.2),
            ([0.0, 0.6, 0.4, 0.0], 0.9),
            ([0.0, 0.2, 0.8, 0.0], 0.8),
            ([0.0, 0.0, 0.1, 0.9], 0.8),
        ];
        // The top two: crop 1 (0.9) and crop 2 (0.8, before crop 3 on the tie).
        let (p, t) = soft_vote(&scored, 2).unwrap();
        assert_eq!(p, [0.0, 0.4, 0.6, 0.0]);
        assert_eq!(t, UavType::M300);
        assert_eq!(soft_vote(&scored, 1).unwrap().1, UavType::M30);
        assert_eq!(soft_vote(&scored, 10).unwrap().1, UavType::M300);
        assert!(soft_vote(&[], 3).is_none() && soft_vote(&scored, 0).is_none());
    }

    #[test]
    fn ce_and_accuracy_by_hand() {
        // Uniform logits: loss ln 4; argmax ties go to class 0.
        let (l, a) = ce_accuracy(&[[0.0; 4], [0.0; 4]], &[0, 1]);
        assert!((l - 4f32.ln()).abs() < 1e-6);
        assert_eq!(a, 0.5);
    }

    #[test]
    fn empty_crops_are_errors_naming_them() {
        let e = prepare(&RgbImage::new(0, 5), &|| "crop 7".into()).unwrap_err();
        assert_eq!(e.to_string(), "invalid input: crop 7 is empty (0x5)");
        let p = prepare(&RgbImage::new(3, 50), &|| "x".into()).unwrap();
        assert_eq!((p.width, p.height), (CROP_SIZE, CROP_SIZE));
    }
}
