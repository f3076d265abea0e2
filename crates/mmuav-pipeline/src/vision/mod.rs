//! The type stage: the UAV's type from the fisheye images, the report's classification
//! pipeline with the pose pipeline's own track as the main source of regions of interest.
//!
//! Per sequence ([`evidence`]): the track, interpolated at each image frame's time and
//! projected through the rig's calibration, gives a candidate box per frame with the UAV's
//! span in pixels as its confidence; the `k` best, spread in time, are the keyframes. Only the
//! keyframes and a few frames for the sequence's look (its fusion descriptor) are decoded. The
//! crop classifier scores each keyframe's crop. The lidar size cue ([`crate::uavtype::TypeModel`]) is a second
//! voter.
//!
//! Over a split ([`decide`]): the sequences are grouped by their descriptors (sequence fusion,
//! [`mmuav_vision::fusion`]), and each group's soft vote ([`mmuav_vision::vote`]) is copied to
//! its members.
//!
//! The stage's models live in the models folder's `vision/`: the calibration
//! (`cameras.json`), the crop classifier, the spotter and `vision.json` (the fusion threshold,
//! the lidar weight, the framing and the keyframe count).

use std::path::Path;

use image::RgbImage;
use mmuav_camera::{Rig, Roi};
use mmuav_core::{Modality, Point, Stamped, Timestamp, UavType};
use mmuav_io::image::{load_frames, Downscale, Pick, ReadOptions};
use mmuav_io::Sequence;
use mmuav_learn::vision::{CropClassifier, DetectParams, Spotter};
use mmuav_learn::ModelSource;
use mmuav_vision::fusion::{frame_descriptor, mean_descriptor};
use mmuav_vision::keyframes::{select, track_candidates, Candidate, Framing, Source};
use mmuav_vision::onnx::{OnnxClassifier, OnnxDetector};
use mmuav_vision::refine::{against_sky, Refine};
use mmuav_vision::vote::{Ballots, Decision, Probs, Vote};
use serde::{Deserialize, Serialize};

use rayon::prelude::*;

use crate::run::SequenceResult;
use crate::{PipelineError, PipelineModels};

pub mod train;

pub use train::{train_vision, VisionInput, VisionTrainOptions, VisionTrainReport};

/// File of the stage's settings in the models folder's `vision/`.
pub const VISION_CONFIG: &str = "vision.json";
/// The format version of `vision.json` this build writes and reads (files without one are
/// read as it: the layout is the same).
pub const VISION_CONFIG_FORMAT: u32 = 1;
/// File of the calibration in the models folder's `vision/`.
pub const CAMERAS: &str = "cameras.json";

/// The stage's learned and chosen settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VisionConfig {
    /// Sequences whose descriptors' centred cosine reaches this are one recording.
    pub fusion_threshold: f64,
    /// The lidar cue's weight in the vote, in keyframes.
    pub lidar_weight: f64,
    /// How track candidates are framed.
    pub framing: Framing,
    /// Keyframes per sequence.
    pub keyframes: usize,
    /// Least time between two keyframes, µs.
    pub keyframe_gap_us: i64,
    /// Frames decoded per sequence for its descriptor (besides the keyframes).
    pub descriptor_frames: usize,
    /// Where the calibration came from (for the report).
    pub calibration: String,
    /// How a candidate's box closes on the object before the crop.
    #[serde(default)]
    pub refine: Refine,
    /// How the crops the classifier was trained on were put against their sky
    /// ([`CROP_LOOK`]); files without it are of look 1.
    #[serde(default = "first_look")]
    pub crop_look: u32,
    /// Classify each crop in its eight quarter-turn and mirror images and average
    /// ([`VisionModels::classify`]).
    #[serde(default = "yes")]
    pub symmetric: bool,
    /// The sequence descriptor the fusion threshold was learnt on ([`FUSION_LOOK`]); files
    /// without it are of look 1.
    #[serde(default = "first_look")]
    pub fusion_look: u32,
    /// The training split's median sequence descriptor, which the run's descriptors are
    /// centred on before their cosine ([`mmuav_vision::fusion::similarities`]); empty: the
    /// run's own median.
    #[serde(default)]
    pub fusion_reference: Vec<f32>,
    /// Frames of a sequence the spotter reads (downscaled by [`SPOTTER_DOWNSCALE`]) where no
    /// track gives a candidate.
    #[serde(default = "default_spotter_frames")]
    pub spotter_frames: usize,
    /// How the spotter's heat map becomes candidates.
    #[serde(default)]
    pub spotter_detect: DetectParams,
    /// Side of the box cut around a spotter candidate (full-resolution pixels) before it
    /// closes on the object ([`Refine`]): the spotter does not know the range.
    #[serde(default = "default_spotter_box")]
    pub spotter_box_px: f64,
}

fn default_spotter_frames() -> usize {
    8
}

fn default_spotter_box() -> f64 {
    64.0
}

/// The spotter reads frames shrunk by this factor (a UAV within ~10 m still spans a few
/// pixels there, and a 320×240 view costs a few milliseconds).
pub const SPOTTER_DOWNSCALE: Downscale = Downscale::X4;

fn yes() -> bool {
    true
}

/// The crops this build cuts: 1 moved each channel's sky to mid-grey by subtraction, 2 is the
/// grey ratio to the sky ([`against_sky`]). A classifier learnt on one look misreads the
/// other, so loading refuses models of another look.
pub const CROP_LOOK: u32 = 2;

/// The sequence descriptors this build computes: 1 was a colour grid and histogram, 2 is
/// the edges of the skyline at each view's rim ([`mmuav_vision::fusion`]). A threshold learnt
/// on one means nothing on the other, so loading refuses models of another look.
pub const FUSION_LOOK: u32 = 2;

fn first_look() -> u32 {
    1
}

impl Default for VisionConfig {
    fn default() -> Self {
        VisionConfig {
            fusion_threshold: 1.01,
            lidar_weight: 1.0,
            framing: Framing::default(),
            keyframes: 12,
            keyframe_gap_us: 200_000,
            descriptor_frames: 4,
            calibration: "the simulator's default rig".into(),
            refine: Refine::default(),
            crop_look: CROP_LOOK,
            symmetric: true,
            fusion_look: FUSION_LOOK,
            fusion_reference: Vec::new(),
            spotter_frames: default_spotter_frames(),
            spotter_detect: DetectParams::default(),
            spotter_box_px: default_spotter_box(),
        }
    }
}

/// The type stage's models.
#[derive(Debug, Clone)]
pub struct VisionModels {
    pub rig: Rig,
    pub crops: Option<CropClassifier>,
    /// A user's ONNX crop classifier, used instead of `crops` where given (`mmuav run
    /// --type-onnx`); never saved with the models.
    pub onnx: Option<OnnxClassifier>,
    /// The image detector for sequences no track frames (trained by `mmuav train`).
    pub spotter: Option<Spotter>,
    /// A user's YOLO-style ONNX detector (`mmuav run --detect-onnx`), used instead of the
    /// spotter where given; never saved with the models.
    pub detector: Option<OnnxDetector>,
    pub config: VisionConfig,
}

impl VisionModels {
    /// Each crop's probability per type, from the user's ONNX classifier where given, else
    /// the built-in one; `None` with neither.
    ///
    /// With [`VisionConfig::symmetric`], each crop is classified in its eight rotations by
    /// quarter turns and mirrors and the probabilities are averaged: seen from below, a UAV
    /// shows at any yaw and either way up the image, so every one of them is the same object.
    pub fn classify(&self, crops: &[RgbImage]) -> Option<Result<Vec<Probs>, String>> {
        let symmetric = self.config.symmetric;
        if let Some(o) = &self.onnx {
            return Some(classify_with(
                |c| o.classify(c).map_err(|e| e.to_string()),
                crops,
                symmetric,
            ));
        }
        let c = self.crops.as_ref()?;
        Some(classify_with(
            |x| c.predict(x).map_err(|e| e.to_string()),
            crops,
            symmetric,
        ))
    }
}

/// `crops` scored by `predict`; with `symmetric`, each in its eight [`dihedral`] images, the
/// probabilities averaged.
pub(crate) fn classify_with(
    predict: impl Fn(&[RgbImage]) -> Result<Vec<[f32; 4]>, String>,
    crops: &[RgbImage],
    symmetric: bool,
) -> Result<Vec<Probs>, String> {
    let n = if symmetric { 8 } else { 1 };
    let raw = if symmetric {
        let all: Vec<RgbImage> = crops.iter().flat_map(dihedral).collect();
        predict(&all)?
    } else {
        predict(crops)?
    };
    Ok(raw
        .chunks(n)
        .map(|c| {
            let mut p = [0.0f64; 4];
            for q in c {
                for (a, b) in p.iter_mut().zip(q) {
                    *a += f64::from(*b) / n as f64;
                }
            }
            p
        })
        .collect())
}

/// The eight images of `crop` under the square's symmetries: four quarter turns, each also
/// mirrored.
fn dihedral(crop: &RgbImage) -> [RgbImage; 8] {
    use image::imageops::{flip_horizontal, rotate90};
    let r1 = rotate90(crop);
    let r2 = rotate90(&r1);
    let r3 = rotate90(&r2);
    [
        flip_horizontal(crop),
        flip_horizontal(&r1),
        flip_horizontal(&r2),
        flip_horizontal(&r3),
        crop.clone(),
        r1,
        r2,
        r3,
    ]
}

/// One keyframe's vote.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeyframeVote {
    pub t: Timestamp,
    pub view: usize,
    pub roi: Roi,
    /// The UAV's span in the frame, pixels.
    pub span_px: f64,
    pub range_m: Option<f64>,
    pub probs: Probs,
    /// What framed it: the track, or an image detector (the spotter, a user's ONNX model)
    /// where no track did.
    #[serde(default = "track_source")]
    pub source: Source,
}

fn track_source() -> Source {
    Source::Track
}

/// What one sequence offers the vote.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TypeEvidence {
    pub name: String,
    /// Image frames in the sequence.
    pub frames: usize,
    pub keyframes: Vec<KeyframeVote>,
    /// The sequence's look, for fusion (none without decodable frames).
    pub descriptor: Option<Vec<f32>>,
    /// The lidar cue's probabilities, where it has evidence.
    pub lidar: Option<Probs>,
    /// Frames that would not decode, with why.
    pub skipped: Vec<String>,
}

impl TypeEvidence {
    /// The ballots of this sequence.
    pub fn ballots(&self) -> Ballots {
        Ballots {
            keyframes: self.keyframes.iter().map(|k| k.probs).collect(),
            lidar: self.lidar,
        }
    }
}

/// The position at `t` by linear interpolation of a time-sorted track, within its span only.
pub fn interpolate(track: &[Stamped<Point>], t: Timestamp) -> Option<Point> {
    let (first, last) = (track.first()?, track.last()?);
    if t < first.t || t > last.t {
        return None;
    }
    let i = track.partition_point(|s| s.t <= t);
    let a = &track[i.saturating_sub(1)];
    let Some(b) = track.get(i) else {
        return Some(a.value);
    };
    let span = b.t.since(a.t);
    if span <= 0 {
        return Some(a.value);
    }
    let f = t.since(a.t) as f64 / span as f64;
    Some(a.value + (b.value - a.value) * f)
}

/// Evenly spread frame indices, `n` of `total`.
pub(crate) fn spread(total: usize, n: usize) -> Vec<usize> {
    if total == 0 || n == 0 {
        return Vec::new();
    }
    let n = n.min(total);
    (0..n).map(|k| (2 * k + 1) * total / (2 * n)).collect()
}

/// The crop of a candidate box out of a full-size frame, tightened on the object the image
/// shows there ([`Refine`]; the box as it is where nothing stands out), with the box used.
/// The crop is then put against its own sky ([`against_sky`]). Training and running cut
/// crops through this one function.
pub fn cut(img: &RgbImage, c: &Candidate, refine: &Refine) -> Option<(RgbImage, Roi)> {
    let span = c.span_px.unwrap_or(f64::from(c.roi.w.max(c.roi.h)));
    let tight = refine.apply(img, &c.roi, span).unwrap_or(c.roi);
    Some((against_sky(&crop_of(img, &tight)?), tight))
}

/// The crop of `roi` out of a full-size frame.
pub(crate) fn crop_of(img: &RgbImage, roi: &Roi) -> Option<RgbImage> {
    let fits = roi.w > 0
        && roi.h > 0
        && u64::from(roi.x) + u64::from(roi.w) <= u64::from(img.width())
        && u64::from(roi.y) + u64::from(roi.h) <= u64::from(img.height());
    fits.then(|| image::imageops::crop_imm(img, roi.x, roi.y, roi.w, roi.h).to_image())
}

/// A sequence's keyframes along a track, cut, with its descriptor: what running and
/// training both read from a sequence's images.
pub(crate) struct Keyframes {
    /// Each keyframe's candidate, crop ([`cut`]) and the box it was cut from.
    pub crops: Vec<(Candidate, RgbImage, Roi)>,
    /// The sequence's look, from the keyframes and `config.descriptor_frames` spread frames.
    pub descriptor: Option<Vec<f32>>,
    /// Frames that would not decode, with why.
    pub skipped: Vec<String>,
}

/// The `k` best track candidates of `seq` (at least `gap_us` apart), decoded with a few
/// frames spread in time, cut, and the sequence's descriptor from all of them.
pub(crate) fn keyframes(
    seq: &Sequence,
    track: &[Stamped<Point>],
    rig: &Rig,
    config: &VisionConfig,
    k: usize,
    gap_us: i64,
    finder: Finder<'_>,
) -> Keyframes {
    let frames = seq.frames(Modality::Image);
    let times: Vec<Timestamp> = frames.iter().map(|f| f.t).collect();
    let at = |t| interpolate(track, t);
    let mut cands = track_candidates(rig, &times, at, &config.framing);
    if cands.is_empty() {
        cands = track_candidates(rig, &times, at, &config.framing.far());
    }
    let mut finder_notes = Vec::new();
    if cands.is_empty() {
        match finder {
            Finder::None => {}
            Finder::Spotter(sp) => (cands, finder_notes) = spotter_candidates(seq, rig, sp, config),
            Finder::Onnx(det) => (cands, finder_notes) = onnx_candidates(seq, rig, det, config),
        }
    }
    let keys: Vec<Candidate> = select(&cands, k, gap_us);
    let mut picks: Vec<Pick> = keys.iter().map(|c| Pick::Index(c.frame)).collect();
    picks.extend(
        spread(frames.len(), config.descriptor_frames)
            .into_iter()
            .map(Pick::Index),
    );
    let (loaded, notes) = load_frames(seq, &picks, &ReadOptions::expecting(rig.width, rig.height));
    let descs: Vec<Vec<f32>> = loaded
        .iter()
        .map(|f| frame_descriptor(&f.image, rig))
        .collect();
    let crops = keys
        .into_iter()
        .filter_map(|c| {
            let f = loaded.iter().find(|f| f.index == c.frame)?;
            let (crop, roi) = cut(&f.image, &c, &config.refine)?;
            Some((c, crop, roi))
        })
        .collect();
    let mut skipped: Vec<String> = notes
        .skipped
        .iter()
        .map(|s| format!("{}: {}", s.path.display(), s.reason))
        .collect();
    skipped.extend(finder_notes);
    Keyframes {
        crops,
        descriptor: mean_descriptor(&descs),
        skipped,
    }
}

/// What proposes boxes in a sequence no track frames.
#[derive(Clone, Copy)]
pub(crate) enum Finder<'a> {
    None,
    Spotter(&'a Spotter),
    Onnx(&'a OnnxDetector),
}

impl VisionModels {
    /// The user's ONNX detector where given, else the spotter.
    pub(crate) fn finder(&self) -> Finder<'_> {
        match (&self.detector, &self.spotter) {
            (Some(d), _) => Finder::Onnx(d),
            (None, Some(s)) => Finder::Spotter(s),
            (None, None) => Finder::None,
        }
    }
}

/// A detector's find in one view: where (whole-image pixels), the side of its box and its
/// score.
struct Find {
    at: mmuav_camera::Pixel,
    side: f64,
    score: f64,
}

/// Candidates from an image detector over frames already decoded: `find` searches one view
/// of one frame (`None` where the view lies outside the image, an error to name in the notes);
/// each find becomes a box of its side, with its score as the confidence. Frames that did not
/// decode (`read`) and views the detector failed on are named in the notes, after `what`.
fn finds_to_candidates(
    seq: &Sequence,
    rig: &Rig,
    (loaded, read): (
        Vec<mmuav_io::image::LoadedFrame>,
        mmuav_io::image::ImageNotes,
    ),
    what: &str,
    source: Source,
    find: impl Fn(&RgbImage, &mmuav_camera::Camera) -> Option<Result<Vec<Find>, String>>,
) -> (Vec<Candidate>, Vec<String>) {
    let frames = seq.frames(Modality::Image);
    let mut notes: Vec<String> = read
        .skipped
        .iter()
        .map(|s| format!("{} ({what}): {}", s.path.display(), s.reason))
        .collect();
    let mut out = Vec::new();
    for fr in &loaded {
        let Some(meta) = frames.get(fr.index) else {
            continue;
        };
        for (vi, cam) in rig.cameras.iter().enumerate() {
            let finds = match find(&fr.image, cam) {
                None => continue,
                Some(Ok(f)) => f,
                Some(Err(e)) => {
                    notes.push(format!(
                        "{}: frame {} view {vi}: {what}: {e}",
                        seq.name, fr.index
                    ));
                    continue;
                }
            };
            for f in finds {
                let Some(roi) = cam.square(f.at, f.side) else {
                    continue;
                };
                out.push(Candidate {
                    frame: fr.index,
                    t: meta.t,
                    view: vi,
                    roi,
                    confidence: f.score,
                    range_m: None,
                    span_px: None,
                    source,
                });
            }
        }
    }
    (out, notes)
}

/// Candidates from a user's ONNX detector, for a sequence no track frames: the spotter's
/// `config.spotter_frames` frames, at full resolution, each view given to the detector whole;
/// each box becomes a square of its larger side times the framing's context (at least the
/// framing's smallest side).
fn onnx_candidates(
    seq: &Sequence,
    rig: &Rig,
    det: &OnnxDetector,
    config: &VisionConfig,
) -> (Vec<Candidate>, Vec<String>) {
    let picks: Vec<Pick> = spread(seq.frames(Modality::Image).len(), config.spotter_frames)
        .into_iter()
        .map(Pick::Index)
        .collect();
    let frames = load_frames(seq, &picks, &ReadOptions::expecting(rig.width, rig.height));
    finds_to_candidates(
        seq,
        rig,
        frames,
        "ONNX detector",
        Source::Onnx,
        |img, cam| {
            let view = view_of(img, cam, 1)?;
            Some(det.detect(&view).map_err(|e| e.to_string()).map(|boxes| {
                boxes
                    .into_iter()
                    .map(|b| Find {
                        at: mmuav_camera::Pixel {
                            u: f64::from(b.cx) - 0.5 + f64::from(cam.offset_x),
                            v: f64::from(b.cy) - 0.5,
                        },
                        side: (f64::from(b.w.max(b.h)) * config.framing.context)
                            .max(config.framing.min_side),
                        score: f64::from(b.score),
                    })
                    .collect()
            }))
        },
    )
}

/// Candidates from the spotter, for a sequence no track frames: `config.spotter_frames`
/// frames spread in time, decoded at [`SPOTTER_DOWNSCALE`], each view searched, each find a
/// `spotter_box_px` box at full resolution with the find's probability as its confidence.
fn spotter_candidates(
    seq: &Sequence,
    rig: &Rig,
    spotter: &Spotter,
    config: &VisionConfig,
) -> (Vec<Candidate>, Vec<String>) {
    let frames = spotter_frames(seq, rig, config.spotter_frames);
    finds_to_candidates(seq, rig, frames, "spotter", Source::Spotter, |img, cam| {
        let view = spotter_view(img, cam)?;
        Some(
            spotter
                .detect(&view, &config.spotter_detect)
                .map_err(|e| e.to_string())
                .map(|found| {
                    found
                        .into_iter()
                        .map(|c| Find {
                            at: from_spotter_view(cam, [c.x, c.y]),
                            side: config.spotter_box_px,
                            score: f64::from(c.score),
                        })
                        .collect()
                }),
        )
    })
}

/// `n` frames of `seq` spread in time, decoded at [`SPOTTER_DOWNSCALE`]: what the spotter
/// reads, in training and in a run.
pub(crate) fn spotter_frames(
    seq: &Sequence,
    rig: &Rig,
    n: usize,
) -> (
    Vec<mmuav_io::image::LoadedFrame>,
    mmuav_io::image::ImageNotes,
) {
    let picks: Vec<Pick> = spread(seq.frames(Modality::Image).len(), n)
        .into_iter()
        .map(Pick::Index)
        .collect();
    let opts = ReadOptions {
        downscale: SPOTTER_DOWNSCALE,
        ..ReadOptions::expecting(rig.width, rig.height)
    };
    load_frames(seq, &picks, &opts)
}

/// One view of a frame decoded at 1 / `factor` of full size; `None` where the view lies
/// outside the image.
fn view_of(img: &RgbImage, cam: &mmuav_camera::Camera, factor: u32) -> Option<RgbImage> {
    let f = factor.max(1);
    let (x0, w, h) = (cam.offset_x / f, cam.width / f, cam.height / f);
    (w > 0 && h > 0 && x0 + w <= img.width() && h <= img.height())
        .then(|| image::imageops::crop_imm(img, x0, 0, w, h).to_image())
}

/// One view of a frame decoded at [`SPOTTER_DOWNSCALE`]; `None` where the view lies outside
/// the image.
pub(crate) fn spotter_view(img: &RgbImage, cam: &mmuav_camera::Camera) -> Option<RgbImage> {
    view_of(img, cam, SPOTTER_DOWNSCALE.factor())
}

/// A whole-image pixel of view `cam` in that view shrunk by [`SPOTTER_DOWNSCALE`] (pixel
/// centres map to pixel centres); [`from_spotter_view`] is its inverse.
pub(crate) fn to_spotter_view(cam: &mmuav_camera::Camera, px: mmuav_camera::Pixel) -> [f32; 2] {
    let f = f64::from(SPOTTER_DOWNSCALE.factor());
    [
        ((px.u - f64::from(cam.offset_x) + 0.5) / f - 0.5) as f32,
        ((px.v + 0.5) / f - 0.5) as f32,
    ]
}

/// A pixel of view `cam` shrunk by [`SPOTTER_DOWNSCALE`] in whole-image pixels.
pub(crate) fn from_spotter_view(
    cam: &mmuav_camera::Camera,
    [x, y]: [f32; 2],
) -> mmuav_camera::Pixel {
    let f = f64::from(SPOTTER_DOWNSCALE.factor());
    mmuav_camera::Pixel {
        u: (f64::from(x) + 0.5) * f - 0.5 + f64::from(cam.offset_x),
        v: (f64::from(y) + 0.5) * f - 0.5,
    }
}

/// One sequence's evidence: keyframes from `track` (the UAV's positions, time-sorted), their
/// crops scored by the classifier, the sequence's descriptor, and the lidar cue `lidar`.
pub fn evidence(
    seq: &Sequence,
    track: &[Stamped<Point>],
    lidar: Option<Probs>,
    vm: &VisionModels,
) -> Result<TypeEvidence, PipelineError> {
    let mut ev = TypeEvidence {
        name: seq.name.clone(),
        frames: seq.frames(Modality::Image).len(),
        lidar,
        ..Default::default()
    };
    if ev.frames == 0 {
        return Ok(ev);
    }
    let c = &vm.config;
    let kf = keyframes(
        seq,
        track,
        &vm.rig,
        c,
        c.keyframes,
        c.keyframe_gap_us,
        vm.finder(),
    );
    ev.skipped = kf.skipped;
    ev.descriptor = kf.descriptor;
    let (meta, crops): (Vec<(Candidate, Roi)>, Vec<RgbImage>) = kf
        .crops
        .into_iter()
        .map(|(c, crop, roi)| ((c, roi), crop))
        .unzip();
    if crops.is_empty() {
        return Ok(ev);
    }
    let probs = match vm.classify(&crops) {
        Some(r) => {
            r.map_err(|e| PipelineError::Data(format!("{}: crop classifier: {e}", seq.name)))?
        }
        None => return Ok(ev),
    };
    ev.keyframes = meta
        .into_iter()
        .zip(probs)
        .map(|((c, roi), p)| KeyframeVote {
            t: c.t,
            view: c.view,
            roi,
            span_px: c.span_px.unwrap_or(c.confidence),
            range_m: c.range_m,
            probs: p,
            source: c.source,
        })
        .collect();
    Ok(ev)
}

/// Groups the sequences of a split and decides each one's type.
pub fn decide(
    evidence: &[TypeEvidence],
    config: &VisionConfig,
    prior: UavType,
) -> (Vec<usize>, Vec<Decision>) {
    let groups = fusion_groups(evidence, config);
    let refs: Vec<&TypeEvidence> = evidence.iter().collect();
    let ballots = ballots_in(&refs, &groups);
    let vote = Vote {
        lidar_weight: config.lidar_weight,
        prior,
    };
    let d = vote.decide(&groups, &ballots);
    (groups, d)
}

/// Fusion groups: sequences with descriptors grouped at the config's threshold, centred on
/// its reference; those without descriptors are each their own group.
pub fn fusion_groups(evidence: &[TypeEvidence], config: &VisionConfig) -> Vec<usize> {
    let with: Vec<usize> = (0..evidence.len())
        .filter(|&i| evidence[i].descriptor.is_some())
        .collect();
    let descs: Vec<Vec<f32>> = with
        .iter()
        .filter_map(|&i| evidence[i].descriptor.clone())
        .collect();
    let reference = (!config.fusion_reference.is_empty()).then_some(&config.fusion_reference[..]);
    let sim = mmuav_vision::fusion::similarities(&descs, reference);
    let found = mmuav_vision::fusion::group(&sim, config.fusion_threshold);
    let mut groups = vec![usize::MAX; evidence.len()];
    for (k, &i) in with.iter().enumerate() {
        groups[i] = found[k];
    }
    let first_free = found.iter().max().map_or(0, |m| m + 1);
    let alone = groups.iter_mut().filter(|g| **g == usize::MAX);
    for (next, g) in (first_free..).zip(alone) {
        *g = next;
    }
    groups
}

/// What the type stage concluded for one sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TypeOutcome {
    pub evidence: TypeEvidence,
    /// The fusion group (the "real sequence") it was voted in, and that group's members.
    pub group: usize,
    pub members: Vec<String>,
    pub decision: Decision,
}

/// The type stage over a split's results: each sequence's evidence (from its own track,
/// [`SequenceResult::track`]), the fusion groups, the vote; each result's `class` becomes the
/// vote's answer and its `type_stage` says why. Without vision models it does nothing.
pub fn apply(
    seqs: &[Sequence],
    results: Vec<&mut SequenceResult>,
    models: &PipelineModels,
) -> Result<(), PipelineError> {
    let Some(vm) = &models.vision else {
        return Ok(());
    };
    let by_name: std::collections::HashMap<&str, &Sequence> =
        seqs.iter().map(|s| (s.name.as_str(), s)).collect();
    let evidence: Vec<TypeEvidence> = results
        .par_iter()
        .map(|r| {
            let Some(seq) = by_name.get(r.name.as_str()) else {
                return Ok(TypeEvidence {
                    name: r.name.clone(),
                    lidar: r.lidar_type,
                    ..Default::default()
                });
            };
            evidence(seq, &r.track, r.lidar_type, vm).map_err(|e| e.in_sequence(&r.name))
        })
        .collect::<Result<_, PipelineError>>()?;
    let prior = models.uav_type.prior.unwrap_or(UavType::Mavic3);
    let (groups, decisions) = decide(&evidence, &vm.config, prior);
    let names: Vec<String> = evidence.iter().map(|e| e.name.clone()).collect();
    let members = |g: usize| -> Vec<String> {
        names
            .iter()
            .zip(&groups)
            .filter(|(_, h)| **h == g)
            .map(|(n, _)| n.clone())
            .collect()
    };
    for (((r, ev), g), d) in results
        .into_iter()
        .zip(evidence)
        .zip(&groups)
        .zip(decisions)
    {
        let members = members(*g);
        r.class = Some(d.uav);
        r.type_stage = Some(TypeOutcome {
            evidence: ev,
            group: *g,
            members,
            decision: d,
        });
    }
    Ok(())
}

/// Each sequence's ballots when the split is grouped as `groups`. The keyframes of an image
/// detector (the spotter, a user's ONNX model: no range, no track behind them) vote only in
/// groups where no member has a keyframe framed by its track: on a fresh split one spotter pair of crops outvoted a sibling's four track
/// keyframes and turned an M30 recording into an M300.
fn ballots_in(evidence: &[&TypeEvidence], groups: &[usize]) -> Vec<Ballots> {
    let tracked: std::collections::BTreeSet<usize> = evidence
        .iter()
        .zip(groups)
        .filter(|(ev, _)| ev.keyframes.iter().any(|k| k.source == Source::Track))
        .map(|(_, &g)| g)
        .collect();
    evidence
        .iter()
        .zip(groups)
        .map(|(ev, g)| {
            let mut b = ev.ballots();
            if tracked.contains(g) {
                b.keyframes = ev
                    .keyframes
                    .iter()
                    .filter(|k| k.source == Source::Track)
                    .map(|k| k.probs)
                    .collect();
            }
            b
        })
        .collect()
}

/// The type stage's ablation: each sequence's answer with parts of the vote left out, from
/// what the stage saw (`outcomes`, one per sequence of a split, in its order):
/// `lidar cue alone`, `images alone` (each sequence's own keyframes, no fusion, no lidar),
/// `images + fusion`, `images + lidar cue` (no fusion) and `images + fusion + lidar cue` (the
/// stage as it runs).
pub fn variants(
    outcomes: &[&TypeOutcome],
    lidar_weight: f64,
    prior: UavType,
) -> Vec<(&'static str, Vec<UavType>)> {
    let own: Vec<usize> = (0..outcomes.len()).collect();
    let fused: Vec<usize> = outcomes.iter().map(|o| o.group).collect();
    let evidence: Vec<&TypeEvidence> = outcomes.iter().map(|o| &o.evidence).collect();
    let ballots = |groups: &[usize], images: bool, lidar: bool| -> Vec<Ballots> {
        ballots_in(&evidence, groups)
            .into_iter()
            .map(|b| Ballots {
                keyframes: if images { b.keyframes } else { Vec::new() },
                lidar: if lidar { b.lidar } else { None },
            })
            .collect()
    };
    let run = |groups: &[usize], b: &[Ballots], weight: f64| -> Vec<UavType> {
        Vote {
            lidar_weight: weight,
            prior,
        }
        .decide(groups, b)
        .into_iter()
        .map(|d| d.uav)
        .collect()
    };
    vec![
        (
            "lidar cue alone",
            run(&own, &ballots(&own, false, true), 1.0),
        ),
        ("images alone", run(&own, &ballots(&own, true, false), 0.0)),
        (
            "images + fusion",
            run(&fused, &ballots(&fused, true, false), 0.0),
        ),
        (
            "images + lidar cue",
            run(&own, &ballots(&own, true, true), lidar_weight),
        ),
        (
            "images + fusion + lidar cue",
            run(&fused, &ballots(&fused, true, true), lidar_weight),
        ),
    ]
}

/// Saves the stage's models into `dir` (the models folder's `vision/`), atomically file by
/// file.
pub fn save(vm: &VisionModels, dir: &Path) -> Result<(), PipelineError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| PipelineError::Data(format!("{}: {e}", dir.display())))?;
    vm.rig
        .save(&dir.join(CAMERAS))
        .map_err(|e| PipelineError::Data(e.to_string()))?;
    let json = crate::models::versioned_json(&vm.config, VISION_CONFIG_FORMAT)
        .map_err(|e| PipelineError::Data(format!("{VISION_CONFIG}: {e}")))?;
    mmuav_core::atomic::write_bytes(&dir.join(VISION_CONFIG), json.as_bytes())
        .map_err(|e| PipelineError::Data(format!("{}: {e}", dir.join(VISION_CONFIG).display())))?;
    if let Some(c) = &vm.crops {
        c.save(dir)
            .map_err(|e| PipelineError::Data(e.to_string()))?;
    }
    if let Some(sp) = &vm.spotter {
        sp.save(dir)
            .map_err(|e| PipelineError::Data(e.to_string()))?;
    }
    Ok(())
}

/// Loads the stage's models from a models folder's `vision/` (any [`ModelSource`]: a folder,
/// the embedded defaults); `None` where it holds no calibration.
pub fn read_from(source: &dyn ModelSource) -> Result<Option<VisionModels>, PipelineError> {
    let Some(cams) = source.read(CAMERAS)? else {
        return Ok(None);
    };
    let text = std::str::from_utf8(&cams.bytes)
        .map_err(|e| PipelineError::Data(format!("{}: not UTF-8: {e}", cams.path.display())))?;
    let rig = Rig::from_json(text)
        .map_err(|e| PipelineError::Data(format!("{}: {e}", cams.path.display())))?;
    let conf = source.require(VISION_CONFIG)?;
    let config: VisionConfig =
        crate::models::parse_versioned(&conf, "type-stage settings", VISION_CONFIG_FORMAT)?;
    if config.crop_look != CROP_LOOK {
        return Err(PipelineError::Data(format!(
            "{}: its crop classifier was trained on crops of look {}, this build cuts look {CROP_LOOK} (retrain the type stage with mmuav train)",
            conf.path.display(),
            config.crop_look
        )));
    }
    if config.fusion_look != FUSION_LOOK {
        return Err(PipelineError::Data(format!(
            "{}: its fusion threshold was learnt on sequence descriptors of look {}, this build computes look {FUSION_LOOK} (retrain the type stage with mmuav train)",
            conf.path.display(),
            config.fusion_look
        )));
    }
    let crops = CropClassifier::read_from(source)?;
    let spotter = Spotter::read_from(source)?;
    Ok(Some(VisionModels {
        rig,
        crops,
        onnx: None,
        spotter,
        detector: None,
        config,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetric_scores_average_the_eight_images() {
        // A mark in one corner lands in each of the four corners twice under the eight
        // symmetries; a scorer that sees only the top-left corner votes for it a quarter of
        // the time.
        let mut crop = RgbImage::new(5, 3);
        crop.put_pixel(0, 0, image::Rgb([255, 255, 255]));
        let top_left = |c: &[RgbImage]| -> Result<Vec<[f32; 4]>, String> {
            Ok(c.iter()
                .map(|i| {
                    if i.get_pixel(0, 0)[0] > 0 {
                        [1.0, 0.0, 0.0, 0.0]
                    } else {
                        [0.0, 1.0, 0.0, 0.0]
                    }
                })
                .collect())
        };
        let two = [crop.clone(), RgbImage::new(4, 4)];
        let p = classify_with(top_left, &two, true).unwrap();
        assert_eq!(p, vec![[0.25, 0.75, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]);
        let p = classify_with(top_left, &two, false).unwrap();
        assert_eq!(p, vec![[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]);
    }

    fn at(ms: i64, x: f64) -> Stamped<Point> {
        Stamped::new(Timestamp::from_micros(ms * 1000), Point::new(x, 0.0, 5.0))
    }

    #[test]
    fn interpolation_stays_inside_the_track() {
        let track = vec![at(0, 0.0), at(100, 1.0), at(300, 3.0)];
        let p = |ms: i64| interpolate(&track, Timestamp::from_micros(ms * 1000));
        assert_eq!(p(50).unwrap().x, 0.5);
        assert_eq!(p(200).unwrap().x, 2.0);
        assert_eq!(p(300).unwrap().x, 3.0);
        assert!(p(301).is_none() && p(-1).is_none());
        assert!(interpolate(&[], Timestamp::from_micros(0)).is_none());
    }

    fn outcome(name: &str, group: usize, kf: &[[f64; 4]], lidar: Option<[f64; 4]>) -> TypeOutcome {
        let ev = TypeEvidence {
            name: name.into(),
            frames: 10,
            keyframes: kf
                .iter()
                .map(|p| KeyframeVote {
                    t: Timestamp::from_micros(0),
                    view: 0,
                    roi: Roi {
                        x: 0,
                        y: 0,
                        w: 8,
                        h: 8,
                    },
                    span_px: 40.0,
                    range_m: None,
                    probs: *p,
                    source: Source::Track,
                })
                .collect(),
            lidar,
            ..Default::default()
        };
        let decision = Vote {
            lidar_weight: 0.0,
            prior: UavType::Mavic3,
        }
        .decide(&[0], &[ev.ballots()])
        .remove(0);
        TypeOutcome {
            evidence: ev,
            group,
            members: vec![name.into()],
            decision,
        }
    }

    #[test]
    fn variants_leave_out_what_they_say() {
        let m300 = [0.1, 0.1, 0.7, 0.1];
        let m30 = [0.1, 0.6, 0.2, 0.1];
        let lidar_p4 = Some([0.0, 0.0, 0.0, 1.0]);
        // a: two M300 keyframes; b (a's group): one M30 keyframe; c: none, lidar says Phantom 4.
        let a = outcome("a", 0, &[m300, m300], None);
        let b = outcome("b", 0, &[m30], lidar_p4);
        let c = outcome("c", 1, &[], lidar_p4);
        let v = variants(&[&a, &b, &c], 5.0, UavType::Mavic3);
        let get = |name: &str| v.iter().find(|(n, _)| *n == name).unwrap().1.clone();
        use UavType::*;
        assert_eq!(get("lidar cue alone"), vec![Mavic3, Phantom4, Phantom4]);
        assert_eq!(get("images alone"), vec![M300, M30, Mavic3]);
        assert_eq!(get("images + fusion"), vec![M300, M300, Mavic3]);
        // b alone: 0.1 + 5 for Phantom 4 beats 0.6 for M30.
        assert_eq!(get("images + lidar cue"), vec![M300, Phantom4, Phantom4]);
        // a and b fused: M300 1.6 against Phantom 4 0.3 + 5.
        assert_eq!(
            get("images + fusion + lidar cue"),
            vec![Phantom4, Phantom4, Phantom4]
        );
    }

    #[test]
    fn spotter_keyframes_vote_only_where_no_track_framed_the_group() {
        let m300 = [0.0, 0.0, 1.0, 0.0];
        let m30 = [0.1, 0.6, 0.2, 0.1];
        let spotted = |name: &str, group: usize| {
            let mut o = outcome(name, group, &[m300, m300, m300], None);
            for k in &mut o.evidence.keyframes {
                k.source = Source::Spotter;
            }
            o
        };
        // a: one M30 keyframe from its track; b, in a's group: three M300 keyframes from the
        // spotter; c: spotter keyframes alone in its group.
        let a = outcome("a", 0, &[m30], None);
        let (b, c) = (spotted("b", 0), spotted("c", 1));
        let v = variants(&[&a, &b, &c], 0.0, UavType::Mavic3);
        let get = |name: &str| v.iter().find(|(n, _)| *n == name).unwrap().1.clone();
        use UavType::*;
        assert_eq!(get("images + fusion"), vec![M30, M30, M300]);
        // Unfused, b is a group of its own without a track keyframe: its spotter votes.
        assert_eq!(get("images alone"), vec![M30, M300, M300]);
    }

    #[test]
    fn spread_picks_the_middles() {
        assert_eq!(spread(100, 4), vec![12, 37, 62, 87]);
        assert_eq!(spread(2, 4), vec![0, 1]);
        assert!(spread(0, 4).is_empty());
    }
}
