//! Calibration from data: each fisheye view's projection of the rig (lidar) frame, estimated
//! from where the UAV was seen in the images against where the 3-D ground truth puts it.
//!
//! Input is a list of [`Correspondence`]s (view, rig-frame point, observed pixel in the whole
//! image, optional weight) from an image detector that misses and errs, an initial [`Rig`]
//! (the simulator's default, or a user's file with intrinsics) and [`FitOptions`]. Per view:
//!
//! 1. **Rotation start, RANSAC.** With points metres to tens of metres away the rotation is
//!    the dominant unknown: the initial lens turns each observed pixel into a ray, and the
//!    rotation carrying the points' directions onto the rays is solved from three
//!    correspondences at a time (seeded draws), kept where most correspondences agree within
//!    [`FitOptions::ransac_tolerance_deg`], and re-solved on those.
//! 2. **Refinement, Levenberg–Marquardt** on the free parameters ([`Free`]: the rotation
//!    always; the focal lengths, principal point, centre, omni `xi` and distortion as asked)
//!    with a Cauchy loss whose scale comes from the median reprojection error of the current
//!    inliers (the MAD of a 2-D error, scaled to σ), over the correspondences within
//!    [`FitOptions::inlier_sigmas`] σ; refit, re-gate and repeat until the inliers settle.
//! 3. **Checks**: enough inliers, rays not all near one direction, pixels spread over the view
//!    where intrinsics are fitted, a well-conditioned normal matrix, convergence, a valid
//!    lens; otherwise an [`EstimateError`] that names the view and the reason.
//!
//! The centre is weakly observable (a 5 cm shift is 3 px at 5 m, a quarter pixel at 60 m, and
//! mostly mimics a turn): it is always regularised, by a Gaussian prior towards the initial
//! centre with σ = [`FitOptions::position_prior_m`], so near points with a range spread move
//! it and far ones leave it where the initial rig put it. Fixed entirely with
//! `Free::position = false`.
//!
//! Deterministic: the draws come from a ChaCha8 generator seeded from [`FitOptions::seed`]
//! and the view index; nothing depends on threads or hash order.
//!
//! The optimiser is written by hand: the problem is at most fifteen parameters per view
//! with a robust loss, a prior and a local rotation parameterisation, which is a page of
//! code on nalgebra's Cholesky; the Rust least-squares crates would add a dependency without
//! taking on the robust reweighting, the gating or the checks, which are most of the work.

mod lm;
mod model;
mod ransac;

use mmuav_core::Point;
use nalgebra::{DMatrix, SymmetricEigen, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::lens::Lens;
use crate::rig::{Camera, Extrinsics, Pixel, Rig};
use lm::{Prior, Problem};
use model::{Layout, Model, Obs};

/// The median of the length of a 2-D error with independent σ = 1 components (Rayleigh).
const RAYLEIGH_MEDIAN: f64 = 1.177_410_022_515_474_7;
/// The Cauchy loss's scale in units of σ (95 % efficiency on Gaussian errors).
const CAUCHY_SIGMAS: f64 = 2.3849;
/// The least σ the loss is scaled by, pixels (noise-free data would collapse it).
const MIN_SIGMA_PX: f64 = 0.05;
/// Below this smallest eigenvalue of the normal matrix scaled to unit diagonal the fit is
/// degenerate. Healthy fits of the simulator's rig sit at 1e-3–1e-1; the omni model with
/// `xi`, focal lengths and distortion all free (they trade against each other) near 1e-7.
const MIN_CONDITION: f64 = 1e-5;

/// The UAV seen in one view at one time, against the 3-D ground truth then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correspondence {
    /// Index of the view in the rig's cameras.
    pub view: usize,
    /// The UAV in the rig (lidar) frame, metres.
    pub point: Point,
    /// Where the detector found it, in the whole side-by-side image.
    pub pixel: Pixel,
    /// Relative weight (default 1), e.g. the detector's confidence.
    pub weight: Option<f64>,
}

/// Which parameters of a view are fitted besides its rotation (always fitted).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Free {
    /// `fx` and `fy`.
    pub focal: bool,
    /// `cx` and `cy`.
    pub centre: bool,
    /// The camera's centre in the rig frame (regularised towards the initial one).
    pub position: bool,
    /// The omni model's `xi`.
    pub xi: bool,
    /// The omni model's `k1`, `k2`, `p1`, `p2`.
    pub distortion: bool,
}

impl Free {
    /// The extrinsics only: rotation and (regularised) centre.
    pub const EXTRINSICS: Free = Free {
        focal: false,
        centre: false,
        position: true,
        xi: false,
        distortion: false,
    };

    /// The defaults: an equidistant lens (the simulator's) fits its focal lengths and
    /// principal point with the extrinsics; an omni-radtan lens (intrinsics from a user's
    /// calibration) fits only the extrinsics.
    pub fn default_for(lens: &Lens) -> Free {
        match lens {
            Lens::Equidistant { .. } => Free {
                focal: true,
                centre: true,
                ..Free::EXTRINSICS
            },
            Lens::OmniRadtan { .. } => Free::EXTRINSICS,
        }
    }

    fn intrinsics(&self) -> bool {
        self.focal || self.centre || self.xi || self.distortion
    }
}

/// How the views are fitted. The defaults suit the simulator's rig and MMAUD-like data:
/// points 5–60 m away, detections with a few pixels of noise, up to a third of them wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// What to fit per view; `None`: [`Free::default_for`] each view's lens.
    pub free: Option<Free>,
    /// Seed of the RANSAC draws (mixed with the view index).
    pub seed: u64,
    /// RANSAC draws per view (256).
    pub ransac_iterations: usize,
    /// Angle within which a correspondence agrees with a RANSAC rotation (10°: wide enough
    /// for initial intrinsics that are ~10 % off).
    pub ransac_tolerance_deg: f64,
    /// Inliers lie within this many σ of their projection (3).
    pub inlier_sigmas: f64,
    /// ... or within this many pixels, whichever is wider (1).
    pub min_inlier_px: f64,
    /// Fewer inliers than this are an error (30).
    pub min_inliers: usize,
    /// σ of the prior on each coordinate of a camera's centre, metres (0.05).
    pub position_prior_m: f64,
    /// Levenberg–Marquardt iterations per refit before "no convergence" (100).
    pub max_iterations: usize,
    /// Refit-and-re-gate rounds at most (10).
    pub max_rounds: usize,
    /// Inlier rays closer than this (RMS angle about their mean, degrees) to one direction
    /// are degenerate (2°).
    pub min_ray_spread_deg: f64,
    /// Where intrinsics are fitted, the inliers' pixels must spread at least this share of
    /// the view's smaller side (standard deviation) along both principal axes (0.05).
    pub min_cover: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            free: None,
            seed: 0x6d6d_7561_7663_616d,
            ransac_iterations: 256,
            ransac_tolerance_deg: 10.0,
            inlier_sigmas: 3.0,
            min_inlier_px: 1.0,
            min_inliers: 30,
            position_prior_m: 0.05,
            max_iterations: 100,
            max_rounds: 10,
            min_ray_spread_deg: 2.0,
            min_cover: 0.05,
        }
    }
}

impl FitOptions {
    fn check(&self) -> Result<(), EstimateError> {
        let positive = [
            ("ransac_tolerance_deg", self.ransac_tolerance_deg),
            ("inlier_sigmas", self.inlier_sigmas),
            ("position_prior_m", self.position_prior_m),
        ];
        let non_negative = [
            ("min_inlier_px", self.min_inlier_px),
            ("min_ray_spread_deg", self.min_ray_spread_deg),
            ("min_cover", self.min_cover),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(EstimateError::Options(format!(
                    "{name} must be positive, not {v}"
                )));
            }
        }
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(EstimateError::Options(format!(
                    "{name} must not be negative, not {v}"
                )));
            }
        }
        let counts = [
            ("ransac_iterations", self.ransac_iterations),
            ("min_inliers", self.min_inliers),
            ("max_iterations", self.max_iterations),
            ("max_rounds", self.max_rounds),
        ];
        match counts.iter().find(|(_, n)| *n == 0) {
            Some((name, _)) => Err(EstimateError::Options(format!("{name} must be at least 1"))),
            None => Ok(()),
        }
    }
}

/// One view's fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// Index of the view in the rig's cameras.
    pub view: usize,
    /// The fitted camera (the initial one with its lens and extrinsics replaced).
    pub camera: Camera,
    /// Usable correspondences of the view.
    pub correspondences: usize,
    /// Correspondences of the view skipped as unusable: a non-finite point or pixel, a weight
    /// that is not positive, a pixel outside the view.
    pub skipped: usize,
    /// Inliers of the final fit, and their share of the usable correspondences.
    pub inliers: usize,
    pub inlier_share: f64,
    /// Median and 90th percentile of the inliers' reprojection errors, pixels.
    pub median_px: f64,
    pub p90_px: f64,
    /// The robust estimate of the detections' noise (σ per axis), pixels.
    pub sigma_px: f64,
    /// Refit rounds and Levenberg–Marquardt iterations in all.
    pub rounds: usize,
    pub iterations: usize,
    /// Standard errors of the fitted parameters (from the normal matrix and `sigma_px`):
    /// `rotation_x/y/z` in degrees (turns about the camera's axes), `position_x/y/z` in
    /// metres, lens parameters in their own units.
    pub std_errors: Vec<(String, f64)>,
    /// Indices (in the list given) of the inlier correspondences.
    pub inlier_indices: Vec<usize>,
}

/// All views' fits and the rig that combines them.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    pub rig: Rig,
    pub fits: Vec<Fit>,
}

/// Why a fit could not be made; every one names the view.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimateError {
    #[error("correspondence {index} names view {view}, but the rig has {views} views")]
    NoSuchView {
        index: usize,
        view: usize,
        views: usize,
    },
    #[error("view {view} is not in the rig, which has {views} views")]
    NoView { view: usize, views: usize },
    #[error("calibration options: {0}")]
    Options(String),
    #[error("initial rig: {0}")]
    Rig(String),
    #[error(
        "view {view} ({name}): {found} inliers of {usable} usable correspondences \
         ({skipped} skipped), at least {needed} needed"
    )]
    TooFew {
        view: usize,
        name: String,
        found: usize,
        usable: usize,
        skipped: usize,
        needed: usize,
    },
    #[error("view {view} ({name}): the data do not determine the fit: {reason}")]
    Degenerate {
        view: usize,
        name: String,
        reason: String,
    },
    #[error("view {view} ({name}): no convergence after {iterations} iterations")]
    NoConvergence {
        view: usize,
        name: String,
        iterations: usize,
    },
    #[error("view {view} ({name}): {reason}")]
    Invalid {
        view: usize,
        name: String,
        reason: String,
    },
}

/// Fits every view of `initial` to the correspondences and combines the fits into a rig;
/// the first view that cannot be fitted is the error (see [`fit_view`] to keep the initial
/// camera for such a view instead).
pub fn estimate(
    initial: &Rig,
    data: &[Correspondence],
    options: &FitOptions,
) -> Result<Estimate, EstimateError> {
    initial
        .check()
        .map_err(|e| EstimateError::Rig(e.to_string()))?;
    let views = initial.cameras.len();
    if let Some((index, c)) = data.iter().enumerate().find(|(_, c)| c.view >= views) {
        return Err(EstimateError::NoSuchView {
            index,
            view: c.view,
            views,
        });
    }
    let fits = (0..views)
        .map(|v| fit_view(initial, v, data, options))
        .collect::<Result<Vec<_>, _>>()?;
    let mut rig = initial.clone();
    for (camera, fit) in rig.cameras.iter_mut().zip(&fits) {
        *camera = fit.camera.clone();
    }
    Ok(Estimate { rig, fits })
}

/// The view being fitted, for errors.
struct Ctx<'a> {
    view: usize,
    camera: &'a Camera,
    usable: usize,
    skipped: usize,
}

impl Ctx<'_> {
    fn name(&self) -> String {
        self.camera.name.clone()
    }

    fn too_few(&self, found: usize, needed: usize) -> EstimateError {
        EstimateError::TooFew {
            view: self.view,
            name: self.name(),
            found,
            usable: self.usable,
            skipped: self.skipped,
            needed,
        }
    }

    fn degenerate(&self, reason: String) -> EstimateError {
        EstimateError::Degenerate {
            view: self.view,
            name: self.name(),
            reason,
        }
    }

    fn invalid(&self, reason: String) -> EstimateError {
        EstimateError::Invalid {
            view: self.view,
            name: self.name(),
            reason,
        }
    }
}

/// Fits one view of `initial` to those of the correspondences that name it.
pub fn fit_view(
    initial: &Rig,
    view: usize,
    data: &[Correspondence],
    options: &FitOptions,
) -> Result<Fit, EstimateError> {
    options.check()?;
    initial
        .check()
        .map_err(|e| EstimateError::Rig(e.to_string()))?;
    let Some(camera) = initial.cameras.get(view) else {
        return Err(EstimateError::NoView {
            view,
            views: initial.cameras.len(),
        });
    };
    let (obs, skipped) = usable(camera, view, data);
    let ctx = Ctx {
        view,
        camera,
        usable: obs.len(),
        skipped,
    };
    let free = options
        .free
        .unwrap_or_else(|| Free::default_for(&camera.lens));
    let layout = Layout::new(&free, &camera.lens).map_err(|e| ctx.invalid(e))?;
    let needed = options.min_inliers.max(3);
    if obs.len() < needed {
        return Err(ctx.too_few(obs.len(), needed));
    }
    let (start, inliers) = rotation_start(&ctx, &obs, options)?;
    check_spread(&ctx, &obs, &inliers, &start, &free, options)?;
    let refined = refine(&ctx, &obs, &layout, &free, start, inliers, options)?;
    check_spread(&ctx, &obs, &refined.inliers, &refined.model, &free, options)?;
    check_condition(&ctx, &layout, &refined.normal)?;
    report(&ctx, &obs, &layout, refined)
}

/// The initial camera turned by the RANSAC rotation, and the correspondences that agree.
fn rotation_start(
    ctx: &Ctx,
    obs: &[Obs],
    options: &FitOptions,
) -> Result<(Model, Vec<usize>), EstimateError> {
    let camera = ctx.camera;
    let start = Model {
        rot: camera.extrinsics.rotation(),
        pos: Vector3::from(camera.extrinsics.position_m),
        lens: camera.lens.clone(),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(
        options.seed ^ (ctx.view as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15),
    );
    let pairs = ransac::pairs(obs, &start);
    let (rot, inliers) = ransac::rotation(
        &pairs,
        options.ransac_iterations,
        options.ransac_tolerance_deg.to_radians(),
        &mut rng,
    )
    .ok_or_else(|| {
        ctx.degenerate(format!(
            "no three of the {} correspondences span two directions 1° apart: the rays are \
             nearly collinear",
            pairs.len()
        ))
    })?;
    let needed = options.min_inliers.max(3);
    if inliers.len() < needed {
        return Err(ctx.too_few(inliers.len(), needed));
    }
    Ok((Model { rot, ..start }, inliers))
}

/// The correspondences of `view` that can be used, in view pixels, and how many were not.
fn usable(camera: &Camera, view: usize, data: &[Correspondence]) -> (Vec<Obs>, usize) {
    let (x0, w, h) = (
        f64::from(camera.offset_x),
        f64::from(camera.width),
        f64::from(camera.height),
    );
    let mut skipped = 0;
    let mut obs = Vec::new();
    for (index, c) in data.iter().enumerate().filter(|(_, c)| c.view == view) {
        let (u, v) = (c.pixel.u - x0, c.pixel.v);
        let weight = c.weight.unwrap_or(1.0);
        let ok = c.point.coords.iter().all(|x| x.is_finite())
            && weight.is_finite()
            && weight > 0.0
            && (-0.5..w - 0.5).contains(&u)
            && (-0.5..h - 0.5).contains(&v);
        if ok {
            obs.push(Obs {
                p: c.point.coords,
                px: (u, v),
                w: weight,
                index,
            });
        } else {
            skipped += 1;
        }
    }
    (obs, skipped)
}

/// The refined model, its inliers (view indices), noise scale and effort.
struct Refined {
    model: Model,
    inliers: Vec<usize>,
    sigma: f64,
    rounds: usize,
    iterations: usize,
    normal: DMatrix<f64>,
}

/// σ from the median error of the given correspondences.
fn robust_sigma(model: &Model, obs: &[Obs], which: &[usize]) -> f64 {
    let mut e: Vec<f64> = which
        .iter()
        .filter_map(|&i| obs.get(i).and_then(|o| model.error_px(o)))
        .collect();
    (median(&mut e) / RAYLEIGH_MEDIAN).max(MIN_SIGMA_PX)
}

/// Refit on the inliers, re-gate all correspondences, until the inliers settle.
fn refine(
    ctx: &Ctx,
    obs: &[Obs],
    layout: &Layout,
    free: &Free,
    start: Model,
    mut inliers: Vec<usize>,
    options: &FitOptions,
) -> Result<Refined, EstimateError> {
    let pos0 = start.pos;
    let mut model = start;
    let mut sigma = robust_sigma(&model, obs, &inliers);
    let (mut rounds, mut iterations) = (0, 0);
    let needed = options.min_inliers.max(3);
    loop {
        rounds += 1;
        let problem = Problem {
            obs,
            active: &inliers,
            layout,
            scale: CAUCHY_SIGMAS * sigma,
            prior: free.position.then_some(Prior {
                pos0,
                kappa: sigma / options.position_prior_m,
            }),
        };
        // A fit that does not settle is often one that the data do not determine: that
        // reason, where the normal matrix shows it, says more than the iteration count.
        let solved = lm::minimise(&problem, model, options.max_iterations);
        if !solved.converged {
            check_condition(ctx, layout, &solved.normal)?;
            return Err(EstimateError::NoConvergence {
                view: ctx.view,
                name: ctx.name(),
                iterations: iterations + solved.iterations,
            });
        }
        iterations += solved.iterations;
        model = solved.model;
        sigma = robust_sigma(&model, obs, &inliers);
        let gate = (options.inlier_sigmas * sigma).max(options.min_inlier_px);
        let next = within(&model, obs, gate);
        if next.len() < needed {
            return Err(ctx.too_few(next.len(), needed));
        }
        let settled = next == inliers;
        inliers = next;
        if settled || rounds >= options.max_rounds {
            return Ok(Refined {
                model,
                inliers,
                sigma,
                rounds,
                iterations,
                normal: solved.normal,
            });
        }
    }
}

/// The correspondences (view indices) that `model` reprojects within `gate` pixels.
fn within(model: &Model, obs: &[Obs], gate: f64) -> Vec<usize> {
    obs.iter()
        .enumerate()
        .filter(|(_, o)| model.error_px(o).is_some_and(|e| e < gate))
        .map(|(i, _)| i)
        .collect()
}

/// Rays near one direction, or (fitting intrinsics) pixels in a small part or along a line
/// of the view, cannot determine the fit.
fn check_spread(
    ctx: &Ctx,
    obs: &[Obs],
    inliers: &[usize],
    model: &Model,
    free: &Free,
    options: &FitOptions,
) -> Result<(), EstimateError> {
    let picked: Vec<&Obs> = inliers.iter().filter_map(|&i| obs.get(i)).collect();
    let n = picked.len().max(1) as f64;
    let dirs: Vec<Vector3<f64>> = picked
        .iter()
        .filter_map(|o| (o.p - model.pos).try_normalize(1e-9))
        .collect();
    let mean = dirs.iter().sum::<Vector3<f64>>();
    let spread_deg = match mean.try_normalize(1e-12) {
        Some(m) => {
            let sq: f64 = dirs
                .iter()
                .map(|d| d.dot(&m).clamp(-1.0, 1.0).acos().powi(2))
                .sum();
            (sq / n).sqrt().to_degrees()
        }
        None => 180.0,
    };
    if spread_deg < options.min_ray_spread_deg {
        return Err(ctx.degenerate(format!(
            "the inliers' rays lie within {spread_deg:.2}° (RMS) of one direction, nearly \
             collinear, so the turn about it is not determined"
        )));
    }
    if !free.intrinsics() {
        return Ok(());
    }
    let (su, sv) = pixel_spread(&picked);
    let side = f64::from(ctx.camera.width.min(ctx.camera.height));
    let need = options.min_cover * side;
    if su < need {
        return Err(ctx.degenerate(format!(
            "the inliers cover a small part of the view ({su:.0} × {sv:.0} px, standard \
             deviations), too little to fit the intrinsics (at least {need:.0} px needed)"
        )));
    }
    if sv < need {
        return Err(ctx.degenerate(format!(
            "the inliers lie along a line in the view ({su:.0} × {sv:.0} px, standard \
             deviations), too narrow to fit the intrinsics (at least {need:.0} px needed)"
        )));
    }
    Ok(())
}

/// Standard deviations of the pixels along their principal axes, larger first.
fn pixel_spread(picked: &[&Obs]) -> (f64, f64) {
    let n = picked.len().max(1) as f64;
    let (mu, mv) = picked
        .iter()
        .fold((0.0, 0.0), |(a, b), o| (a + o.px.0 / n, b + o.px.1 / n));
    let (mut suu, mut suv, mut svv) = (0.0, 0.0, 0.0);
    for o in picked {
        let (du, dv) = (o.px.0 - mu, o.px.1 - mv);
        suu += du * du / n;
        suv += du * dv / n;
        svv += dv * dv / n;
    }
    let mid = 0.5 * (suu + svv);
    let half = (0.25 * (suu - svv).powi(2) + suv * suv).sqrt();
    ((mid + half).max(0.0).sqrt(), (mid - half).max(0.0).sqrt())
}

/// A normal matrix that is (nearly) singular once its parameters are scaled alike means some
/// combination of them is not determined by the data.
fn check_condition(ctx: &Ctx, layout: &Layout, normal: &DMatrix<f64>) -> Result<(), EstimateError> {
    let k = normal.nrows();
    let diag: Vec<f64> = (0..k).map(|j| normal[(j, j)]).collect();
    if let Some(j) = diag.iter().position(|d| !(d.is_finite() && *d > 0.0)) {
        let name = layout.params.get(j).map_or("?", |p| p.1);
        return Err(ctx.degenerate(format!("no correspondence constrains {name}")));
    }
    let scaled = DMatrix::from_fn(k, k, |r, c| normal[(r, c)] / (diag[r] * diag[c]).sqrt());
    let eig = SymmetricEigen::new(scaled);
    let Some((j, &least)) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
    else {
        return Ok(());
    };
    if least >= MIN_CONDITION {
        return Ok(());
    }
    let v = eig.eigenvectors.column(j);
    let involved: Vec<&str> = layout
        .params
        .iter()
        .zip(v.iter())
        .filter(|(_, x)| x.abs() > 0.3)
        .map(|(p, _)| p.1)
        .collect();
    Err(ctx.degenerate(format!(
        "{} cannot be told apart (normalised normal matrix eigenvalue {least:.1e})",
        involved.join(", ")
    )))
}

/// The fit's figures and camera.
fn report(ctx: &Ctx, obs: &[Obs], layout: &Layout, r: Refined) -> Result<Fit, EstimateError> {
    let mut errors: Vec<f64> = r
        .inliers
        .iter()
        .filter_map(|&i| obs.get(i).and_then(|o| r.model.error_px(o)))
        .collect();
    errors.sort_by(f64::total_cmp);
    let p90 = errors
        .get((errors.len() * 9).div_ceil(10).saturating_sub(1))
        .copied()
        .unwrap_or(f64::NAN);
    let median_px = median(&mut errors);
    r.model
        .lens
        .check()
        .map_err(|e| ctx.invalid(format!("the fitted lens is not valid: {e}")))?;
    let rotation = UnitQuaternion::from_rotation_matrix(&r.model.rot).scaled_axis();
    if !(rotation
        .iter()
        .chain(r.model.pos.iter())
        .all(|x| x.is_finite()))
    {
        return Err(ctx.invalid("the fitted extrinsics are not finite".into()));
    }
    let camera = Camera {
        lens: r.model.lens.clone(),
        extrinsics: Extrinsics {
            position_m: r.model.pos.into(),
            rotation_vector_rad: rotation.into(),
        },
        ..ctx.camera.clone()
    };
    Ok(Fit {
        view: ctx.view,
        camera,
        correspondences: ctx.usable,
        skipped: ctx.skipped,
        inliers: r.inliers.len(),
        inlier_share: r.inliers.len() as f64 / ctx.usable.max(1) as f64,
        median_px,
        p90_px: p90,
        sigma_px: r.sigma,
        rounds: r.rounds,
        iterations: r.iterations,
        std_errors: std_errors(layout, &r.normal, r.sigma),
        inlier_indices: r
            .inliers
            .iter()
            .filter_map(|&i| obs.get(i).map(|o| o.index))
            .collect(),
    })
}

/// σ · sqrt(diag(N⁻¹)), rotations in degrees; NaN where the matrix does not invert.
fn std_errors(layout: &Layout, normal: &DMatrix<f64>, sigma: f64) -> Vec<(String, f64)> {
    let inverse = normal.clone().cholesky().map(|c| c.inverse());
    layout
        .params
        .iter()
        .enumerate()
        .map(|(j, (param, name))| {
            let sd = inverse
                .as_ref()
                .map_or(f64::NAN, |inv| sigma * inv[(j, j)].max(0.0).sqrt());
            match param {
                model::Param::Rot(_) => (format!("{name}_deg"), sd.to_degrees()),
                _ => ((*name).to_string(), sd),
            }
        })
        .collect()
}

/// The median (mean of the middle two for an even count); NaN for none. Sorts `v`.
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match (v.get(n / 2), n % 2) {
        (None, _) => f64::NAN,
        (Some(&m), 1) => m,
        (Some(&m), _) => 0.5 * (m + v.get(n / 2 - 1).copied().unwrap_or(m)),
    }
}
