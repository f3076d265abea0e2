//! Static-background suppression: a voxel model of what is always there, and the ground.
//!
//! The rig stands still and the scene is fixed; the UAV moves through (mostly) clear sky. A
//! [`BackgroundModel`] is built from a set of frames (a whole sequence offline, or a sliding
//! history online) and then says of any point whether it is background.
//!
//! # The rule
//!
//! 1. **Voxels and presence.** Points are binned into cubic voxels (`voxel_m`, hashed integer
//!    keys, fixed hasher, so the model is the same on every run). The frames are cut into time
//!    blocks of `block_frames` frames (at most 32 blocks; at least 4 where the frames allow), and
//!    each voxel records in which blocks it was hit. A Livox Mid-360 scans non-repetitively, so a
//!    wall voxel is hit in only a fraction of the frames, but it is hit again and again over
//!    time: its *presence* (share of blocks with a hit) is high even where its per-frame hit
//!    rate is low. A voxel is *persistent* when its presence is at least `min_presence`.
//!    A UAV crossing a voxel touches one block; one that hovers for 3 s of an 8.7 s sequence
//!    touches about a third of the blocks: both stay below the default 0.6.
//! 2. **Free-floating objects are not background.** A UAV that hovers for most of the history
//!    looks persistent. It differs from structure in shape and surroundings: persistent voxels
//!    are grouped into 26-connected components; a component is *free-floating* when it is
//!    small (`free_max_extent_m` on every axis), clear of the ground (its lowest voxel at least
//!    `free_min_height_m` above the ground estimate, and no part of it touches a ground voxel
//!    or a persistent voxel below that height), and surrounded by empty space (no persistent
//!    voxel, nor one at half the presence threshold, in a shell `free_clearance_m` wide
//!    around it; the ground's own voxels do not count there, `free_clearance_ignores_ground`:
//!    a UAV hovering low over open ground has the ground within that shell, and what stands
//!    on the ground touches it; a shell voxel counts only in the time blocks in which the
//!    component was hit too, `free_clearance_same_time`: the spot a UAV hovered at before it
//!    moved on is not structure around it). Walls, trees, poles and buildings are large or reach the ground, so their
//!    components never qualify. With `keep_free_objects` (default) free-floating components are
//!    kept as foreground: a hovering UAV is never suppressed; a genuinely fixed floating object
//!    (rare) is left for the classifier, which sees it never move.
//! 3. **Static voxels and their neighbours** (the 26 around each) are suppressed: "next to" a
//!    static voxel catches the sparse fringe of structure that falls into rarely hit voxels.
//! 4. **Ground.** Per `ground_cell_m` xy cell, the ground height is a low percentile
//!    (`ground_cell_percentile`) of the points' heights within `[g - ground_below_m,
//!    g + ground_max_rise_m]` of the global ground level `g` (the `ground_percentile` of all
//!    heights), from voxels of that height band, accepted only where the cell has at least
//!    `ground_min_points` such points and the chosen layer is persistent. Cells without a valid
//!    estimate take the mean of their valid neighbours, else `g`. Points below the ground height
//!    plus `ground_band_m` are background. A hovering UAV above a cell without ground returns
//!    (the Mid-360 sees no ground within ~8 m of the rig) cannot become "ground": it is far above
//!    `g + ground_max_rise_m`, and a lower one is not persistent unless it stays for most of the
//!    history.
//!
//! Building costs one hash look-up per point (with a one-entry cache: consecutive Livox points
//! are close), then work per voxel: the occupied 26-neighbours of every voxel are found once
//! (a merge over the sorted voxel keys) and serve the presence count, the free-floating
//! components and the dilation. Classifying a point costs one or two look-ups, or none for the
//! points the model was built on when their voxels were recorded while building
//! ([`crate::WindowClusterer::background_and_run`]). No per-point allocation.

use mmuav_core::Point;
use serde::{Deserialize, Serialize};

use crate::error::{fraction, non_negative, positive, DetectError};
use crate::voxel::{
    cell_of, is_real, key_map, neighbour_lists, pack, shifted, unpack, KeyMap, KeyTable,
    NEIGHBOURS_26,
};

/// Settings of the background model. See the module doc for the rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BackgroundConfig {
    /// Voxel side, metres.
    pub voxel_m: f64,
    /// Frames per time block (presence is counted in blocks).
    pub block_frames: usize,
    /// Share of time blocks a voxel must be hit in to be persistent.
    pub min_presence: f64,
    /// Suppress points in the 26 voxels around a static voxel too.
    pub dilate: bool,
    /// Keep small free-floating persistent components (a hovering UAV) as foreground.
    pub keep_free_objects: bool,
    /// Largest extent of a free-floating component on any axis, metres.
    pub free_max_extent_m: f64,
    /// Empty space required around a free-floating component, metres.
    pub free_clearance_m: f64,
    /// The ground's own voxels (bottom below the ground height plus `ground_band_m`) do not
    /// count against that empty space: a UAV hovering 1.5 m above open ground has the ground
    /// within its clearance, and what stands on the ground is kept out by the height rule.
    pub free_clearance_ignores_ground: bool,
    /// A voxel counts against that empty space only for the time blocks in which the
    /// component was hit too: structure around a fixed object is there while the object is,
    /// the spot a UAV hovered at before it moved on 1.5 m is not.
    pub free_clearance_same_time: bool,
    /// Least height of a free-floating component's bottom above the ground, metres.
    pub free_min_height_m: f64,
    /// Estimate the ground from these frames (off for a sky-facing sensor; give it another
    /// sensor's ground instead).
    pub estimate_ground: bool,
    /// Ground cell side, metres.
    pub ground_cell_m: f64,
    /// Points up to this height above the ground are ground, metres.
    pub ground_band_m: f64,
    /// Percentile (0..=1) of all heights taken as the global ground level.
    pub ground_percentile: f64,
    /// Percentile (0..=1) of a cell's heights taken as its ground.
    pub ground_cell_percentile: f64,
    /// Highest a cell's ground may be above the global level, metres.
    pub ground_max_rise_m: f64,
    /// Lowest a cell's ground may be below the global level, metres.
    pub ground_below_m: f64,
    /// Least points (over all frames) for a cell's own ground estimate.
    pub ground_min_points: usize,
}

impl Default for BackgroundConfig {
    fn default() -> Self {
        Self {
            voxel_m: 0.4,
            block_frames: 10,
            min_presence: 0.6,
            dilate: true,
            keep_free_objects: true,
            free_max_extent_m: 1.6,
            free_clearance_m: 1.2,
            free_clearance_ignores_ground: true,
            free_clearance_same_time: true,
            free_min_height_m: 0.8,
            estimate_ground: true,
            ground_cell_m: 2.0,
            ground_band_m: 0.3,
            ground_percentile: 0.02,
            ground_cell_percentile: 0.1,
            ground_max_rise_m: 1.5,
            ground_below_m: 1.0,
            ground_min_points: 20,
        }
    }
}

impl BackgroundConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), DetectError> {
        positive("voxel_m", self.voxel_m)?;
        if self.block_frames == 0 {
            return Err(DetectError::config("block_frames", 0, "must be >= 1"));
        }
        fraction("min_presence", self.min_presence)?;
        non_negative("free_max_extent_m", self.free_max_extent_m)?;
        non_negative("free_clearance_m", self.free_clearance_m)?;
        non_negative("free_min_height_m", self.free_min_height_m)?;
        positive("ground_cell_m", self.ground_cell_m)?;
        non_negative("ground_band_m", self.ground_band_m)?;
        fraction("ground_percentile", self.ground_percentile)?;
        fraction("ground_cell_percentile", self.ground_cell_percentile)?;
        non_negative("ground_max_rise_m", self.ground_max_rise_m)?;
        non_negative("ground_below_m", self.ground_below_m)?;
        Ok(())
    }
}

/// Ground height over the xy plane: per cell where known, a global level elsewhere.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundMap {
    inv_cell: f64,
    global_z: f64,
    cells: KeyMap<f64>,
}

impl GroundMap {
    /// A flat ground at height `z`.
    pub fn flat(z: f64) -> Self {
        Self {
            inv_cell: 1.0,
            global_z: z,
            cells: key_map(0),
        }
    }

    /// The global ground level.
    pub fn global_z(&self) -> f64 {
        self.global_z
    }

    /// Number of cells with an estimate of their own (or of their neighbours').
    pub fn n_cells(&self) -> usize {
        self.cells.len()
    }

    /// Ground height below `(x, y)`.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        let key = cell_of(&Point::new(x, y, 0.0), self.inv_cell).map(pack);
        key.and_then(|k| self.cells.get(&k).copied())
            .unwrap_or(self.global_z)
    }
}

/// Per-voxel accumulator while building.
#[derive(Debug, Clone, Copy)]
struct VoxelAcc {
    last_frame: u32,
    blocks: u32,
    points: u32,
    sum_z: f64,
}

const STATIC: u8 = 1;
const SUPPRESS: u8 = 2;
const GROUND: u8 = 4;
const FREE: u8 = 8;

/// Counts of what a model found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct BackgroundStats {
    pub frames: usize,
    pub blocks: usize,
    pub points: usize,
    pub voxels: usize,
    pub static_voxels: usize,
    pub ground_voxels: usize,
    pub free_objects: usize,
    pub free_voxels: usize,
    pub ground_cells: usize,
}

/// The static background of a set of frames. See the module doc.
#[derive(Debug, Clone)]
pub struct BackgroundModel {
    inv_voxel: f64,
    voxel_m: f64,
    band: f64,
    dilate: bool,
    index: KeyTable,
    flags: Vec<u8>,
    /// Per voxel: the ground height below its centre (saves a look-up per point).
    voxel_ground: Vec<f32>,
    ground: Option<GroundMap>,
    stats: BackgroundStats,
}

impl BackgroundModel {
    /// Builds the model from `frames` (NaN and `(0,0,0)` padding points are skipped). With
    /// `ground` given, that ground is used; otherwise it is estimated from the frames when
    /// `cfg.estimate_ground` is set, and there is no ground suppression when it is not.
    pub fn build<'a, I>(
        frames: I,
        cfg: &BackgroundConfig,
        ground: Option<&GroundMap>,
    ) -> Result<Self, DetectError>
    where
        I: IntoIterator<Item = &'a [Point]>,
    {
        let mut scratch = Vec::new();
        Self::build_tracked(frames, cfg, ground, &mut scratch)
    }

    /// [`BackgroundModel::build`] that also leaves in `point_voxel` the voxel of every point
    /// of `frames`, frame after frame ([`NO_VOXEL`] for points without one), for
    /// [`BackgroundModel::is_background_in`].
    pub(crate) fn build_tracked<'a, I>(
        frames: I,
        cfg: &BackgroundConfig,
        ground: Option<&GroundMap>,
        point_voxel: &mut Vec<u32>,
    ) -> Result<Self, DetectError>
    where
        I: IntoIterator<Item = &'a [Point]>,
    {
        cfg.validate()?;
        point_voxel.clear();
        let frames: Vec<&[Point]> = frames.into_iter().collect();
        let n_frames = frames.len();
        let block_len = block_length(n_frames, cfg.block_frames);
        let n_blocks = n_frames.div_ceil(block_len);
        let inv_voxel = 1.0 / cfg.voxel_m;
        let mut vox = Voxels::accumulate(&frames, block_len, inv_voxel, point_voxel);
        let need = presence_need(cfg.min_presence, n_blocks);
        let ground = match ground {
            Some(g) => Some(g.clone()),
            None if cfg.estimate_ground => estimate_ground(&mut vox, cfg, need, inv_voxel),
            None => None,
        };
        let mut stats = BackgroundStats {
            frames: n_frames,
            blocks: n_blocks,
            points: vox.points,
            voxels: vox.accs.len(),
            ground_cells: ground.as_ref().map_or(0, GroundMap::n_cells),
            ..Default::default()
        };
        // Ground height below each voxel's centre (kept for classifying).
        let voxel_ground: Vec<f64> = match &ground {
            Some(g) => vox.ground_heights(g, cfg.voxel_m),
            None => Vec::new(),
        };
        let mut flags = vec![0u8; vox.accs.len()];
        stats.ground_voxels = mark_ground(&vox.accs, &voxel_ground, cfg.ground_band_m, &mut flags);
        // The occupied 26-neighbours of every voxel, once.
        let nbrs = Neighbours::new(&vox.keys);
        mark_static(&vox.accs, &nbrs, need, &mut flags);
        if cfg.keep_free_objects && need != u32::MAX {
            (stats.free_objects, stats.free_voxels) =
                free_floating(&vox, &nbrs, &mut flags, ground.as_ref(), cfg, need);
        }
        stats.static_voxels = mark_suppressed(&nbrs, cfg.dilate, &mut flags);
        Ok(Self {
            inv_voxel,
            voxel_m: cfg.voxel_m,
            band: cfg.ground_band_m,
            dilate: cfg.dilate,
            index: vox.index,
            flags,
            voxel_ground: voxel_ground.iter().map(|&g| g as f32).collect(),
            ground,
            stats,
        })
    }

    /// The ground in use, if any.
    pub fn ground(&self) -> Option<&GroundMap> {
        self.ground.as_ref()
    }

    /// What the model found.
    pub fn stats(&self) -> BackgroundStats {
        self.stats
    }

    /// Voxel side, metres.
    pub fn voxel_m(&self) -> f64 {
        self.voxel_m
    }

    /// Whether `p` is background: ground, in or next to a static voxel, or not a real point.
    pub fn is_background(&self, p: &Point) -> bool {
        if !is_real(p) {
            return true;
        }
        let Some(c) = cell_of(p, self.inv_voxel) else {
            return true;
        };
        match self.index.get(pack(c)) {
            Some(i) => {
                let i = i as usize;
                if let Some(&gz) = self.voxel_ground.get(i) {
                    // The ground cell of the voxel's centre; a voxel lies within one cell
                    // when the cell side is a multiple of the voxel side, else nearly.
                    if p.z < f64::from(gz) + self.band {
                        return true;
                    }
                }
                self.flags.get(i).is_some_and(|f| f & SUPPRESS != 0)
            }
            // A voxel the model never saw (online use): ground, or next to static voxels.
            None => {
                self.is_ground(p)
                    || (self.dilate
                        && NEIGHBOURS_26.iter().any(|d| {
                            shifted(c, *d)
                                .and_then(|k| self.index.get(k))
                                .and_then(|i| self.flags.get(i as usize))
                                .is_some_and(|f| f & STATIC != 0)
                        }))
            }
        }
    }

    /// [`BackgroundModel::is_background`] of a point the model was built on, given the voxel
    /// [`BackgroundModel::build_tracked`] recorded for it (no look-up).
    #[inline]
    pub(crate) fn is_background_in(&self, voxel: u32, p: &Point) -> bool {
        if voxel == NO_VOXEL {
            return true;
        }
        let i = voxel as usize;
        if let Some(&gz) = self.voxel_ground.get(i) {
            if p.z < f64::from(gz) + self.band {
                return true;
            }
        }
        self.flags.get(i).is_some_and(|f| f & SUPPRESS != 0)
    }

    /// Whether `p` is below the ground band (ground or below it).
    pub fn is_ground(&self, p: &Point) -> bool {
        self.ground
            .as_ref()
            .is_some_and(|g| p.z < g.height_at(p.x, p.y) + self.band)
    }

    /// Appends the foreground (non-background, real) points of `frame` to `out`; returns how
    /// many were appended.
    pub fn foreground_into(&self, frame: &[Point], out: &mut Vec<Point>) -> usize {
        let before = out.len();
        out.extend(frame.iter().filter(|p| !self.is_background(p)));
        out.len() - before
    }
}

/// Voxel id recorded for a point that has no voxel (not real, or out of the key range).
pub(crate) const NO_VOXEL: u32 = u32::MAX;

/// The occupied 26-neighbours of every voxel (in [`NEIGHBOURS_26`] order), as one flat list.
struct Neighbours {
    off: Vec<u32>,
    ids: Vec<u32>,
}

impl Neighbours {
    fn new(keys: &[u64]) -> Self {
        let (off, ids) = neighbour_lists(keys, false);
        Self { off, ids }
    }

    #[inline]
    fn of(&self, i: usize) -> &[u32] {
        match (self.off.get(i), self.off.get(i + 1)) {
            (Some(&a), Some(&b)) => self.ids.get(a as usize..b as usize).unwrap_or(&[]),
            _ => &[],
        }
    }
}

/// Frames per time block: the configured number, fewer where that leaves fewer than 4 blocks,
/// more where it would need more than 32.
fn block_length(n_frames: usize, block_frames: usize) -> usize {
    block_frames
        .min(n_frames / 4)
        .max(n_frames.div_ceil(32))
        .max(1)
}

/// Presence threshold in blocks (`u32::MAX`, never reached, for fewer than 2 blocks: they
/// cannot tell static from moving).
fn presence_need(min_presence: f64, n_blocks: usize) -> u32 {
    if n_blocks >= 2 {
        ((min_presence * n_blocks as f64).ceil() as u32).max(1)
    } else {
        u32::MAX
    }
}

/// The voxels hit by a set of frames, ids in order of first hit.
struct Voxels {
    /// Key -> voxel id.
    index: KeyTable,
    /// Per voxel: its key and its accumulator.
    keys: Vec<u64>,
    accs: Vec<VoxelAcc>,
    /// Every 4th binned point's height (for the global ground level).
    z_sample: Vec<f64>,
    /// Number of points binned.
    points: usize,
}

impl Voxels {
    /// Accumulation pass: one voxel update per real point of `frames` (time block
    /// `frame / block_len`), pushing each point's voxel (or [`NO_VOXEL`]) to `point_voxel`.
    fn accumulate(
        frames: &[&[Point]],
        block_len: usize,
        inv_voxel: f64,
        point_voxel: &mut Vec<u32>,
    ) -> Self {
        let n_in: usize = frames.iter().map(|f| f.len()).sum();
        point_voxel.reserve(n_in);
        let mut vox = Voxels {
            // Room for about one voxel per 16 points (the real sample has ~16): rarely grows.
            index: KeyTable::with_capacity((n_in / 16).max(1024)),
            keys: Vec::new(),
            accs: Vec::new(),
            z_sample: Vec::with_capacity(n_in / 4 + 1),
            points: 0,
        };
        for (f, frame) in frames.iter().enumerate() {
            let block_bit = 1u32 << ((f / block_len).min(31));
            // Consecutive Livox points are close: a one-entry cache saves most look-ups.
            let mut cache: Option<(u64, usize)> = None;
            for p in frame.iter() {
                // Padding, NaN and out-of-range points have no voxel.
                let key = if is_real(p) {
                    cell_of(p, inv_voxel)
                } else {
                    None
                };
                let Some(key) = key.map(pack) else {
                    point_voxel.push(NO_VOXEL);
                    continue;
                };
                let slot = match cache {
                    Some((k, s)) if k == key => s,
                    _ => {
                        let s = vox.slot_of(key);
                        cache = Some((key, s));
                        s
                    }
                };
                point_voxel.push(slot as u32);
                vox.add(slot, f as u32, block_bit, p.z);
            }
        }
        vox
    }

    /// The id of the voxel `key`, a new empty one when it has none yet.
    #[inline]
    fn slot_of(&mut self, key: u64) -> usize {
        let next = self.accs.len();
        let s = self.index.get_or_insert(key, next as u32) as usize;
        if s == next {
            self.keys.push(key);
            self.accs.push(VoxelAcc {
                last_frame: u32::MAX,
                blocks: 0,
                points: 0,
                sum_z: 0.0,
            });
        }
        s
    }

    /// One point of height `z` in frame `frame` (of block bit `block_bit`) into voxel `slot`.
    #[inline]
    fn add(&mut self, slot: usize, frame: u32, block_bit: u32, z: f64) {
        if let Some(a) = self.accs.get_mut(slot) {
            if a.last_frame != frame {
                a.last_frame = frame;
                a.blocks |= block_bit;
            }
            a.points += 1;
            a.sum_z += z;
        } else {
            debug_assert!(false, "voxel {slot} of {}", self.accs.len());
        }
        if self.points.is_multiple_of(4) {
            self.z_sample.push(z);
        }
        self.points += 1;
    }

    /// The height of `ground` below each voxel's centre.
    fn ground_heights(&self, ground: &GroundMap, voxel_m: f64) -> Vec<f64> {
        self.keys
            .iter()
            .map(|k| {
                let (cx, cy) = centre_xy(unpack(*k), voxel_m);
                ground.height_at(cx, cy)
            })
            .collect()
    }
}

/// Flags GROUND the voxels whose mean height is below their ground height (`voxel_ground`,
/// none without a ground) plus `band`; returns how many.
fn mark_ground(accs: &[VoxelAcc], voxel_ground: &[f64], band: f64, flags: &mut [u8]) -> usize {
    let mut n = 0;
    for ((a, fl), gz) in accs.iter().zip(flags.iter_mut()).zip(voxel_ground) {
        let mean_z = a.sum_z / f64::from(a.points.max(1));
        if mean_z < gz + band {
            *fl |= GROUND;
            n += 1;
        }
    }
    n
}

/// Flags STATIC the non-ground voxels present in at least `need` blocks. Presence counts the
/// voxel together with its 26 neighbours: vegetation and far surfaces scatter their returns
/// over several voxels, each rarely hit.
fn mark_static(accs: &[VoxelAcc], nbrs: &Neighbours, need: u32, flags: &mut [u8]) {
    let nmask: Vec<u32> = accs
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let mut m = a.blocks;
            for &j in nbrs.of(i) {
                // Ground voxels do not lend their presence: a walker's legs next
                // to the ground would look persistent.
                if flags.get(j as usize).is_some_and(|f| f & GROUND == 0) {
                    m |= accs.get(j as usize).map_or(0, |b| b.blocks);
                }
            }
            m
        })
        .collect();
    for (fl, m) in flags.iter_mut().zip(&nmask) {
        if m.count_ones() >= need && *fl & GROUND == 0 {
            *fl |= STATIC;
        }
    }
}

/// Flags SUPPRESS the static voxels and, with `dilate`, their neighbours (free-floating ones
/// excepted); returns the number of static voxels.
fn mark_suppressed(nbrs: &Neighbours, dilate: bool, flags: &mut [u8]) -> usize {
    let mut n_static = 0;
    for i in 0..flags.len() {
        let Some(f) = flags.get_mut(i) else {
            debug_assert!(false, "i < flags.len()");
            continue;
        };
        if *f & STATIC == 0 {
            continue;
        }
        n_static += 1;
        *f |= SUPPRESS;
        if dilate {
            for &j in nbrs.of(i) {
                if let Some(f) = flags.get_mut(j as usize) {
                    if *f & FREE == 0 {
                        *f |= SUPPRESS;
                    }
                }
            }
        }
    }
    n_static
}

fn centre_xy(c: [i64; 3], size: f64) -> (f64, f64) {
    ((c[0] as f64 + 0.5) * size, (c[1] as f64 + 0.5) * size)
}

/// Number of height layers a ground cell tracks.
const LAYERS: usize = 32;

/// Per ground cell and height layer (voxel z index from the lowest tracked): points, sum of
/// heights and blocks hit.
#[derive(Clone, Copy)]
struct CellAcc {
    n: [u32; LAYERS],
    sz: [f64; LAYERS],
    mask: [u32; LAYERS],
}

impl CellAcc {
    const EMPTY: CellAcc = CellAcc {
        n: [0; LAYERS],
        sz: [0.0; LAYERS],
        mask: [0; LAYERS],
    };

    /// The cell's own ground height: the mean height of the layer holding its `percentile`
    /// point, where the cell has `min_points` points and that layer (with the one above: ground
    /// straddling a layer boundary) is there for `need` blocks of the history, as ground is.
    fn own_ground(&self, min_points: usize, percentile: f64, need: u32) -> Option<f64> {
        let total: u64 = self.n.iter().map(|&n| u64::from(n)).sum();
        if total < min_points as u64 || total == 0 {
            return None;
        }
        let want = ((total as f64 * percentile).ceil() as u64).max(1);
        let mut cum = 0u64;
        let layers = self.n.iter().zip(&self.sz).zip(&self.mask).enumerate();
        for (l, ((&n, &sz), &m)) in layers {
            cum += u64::from(n);
            if cum >= want {
                // The top layer has none above.
                let above = self.mask.get(l + 1).copied().unwrap_or(0);
                return ((m | above).count_ones() >= need && n > 0).then(|| sz / f64::from(n));
            }
        }
        None
    }
}

/// Estimates the ground from the voxel accumulators; `None` where there are no points.
fn estimate_ground(
    vox: &mut Voxels,
    cfg: &BackgroundConfig,
    need: u32,
    inv_voxel: f64,
) -> Option<GroundMap> {
    let g = global_level(&mut vox.z_sample, cfg.ground_percentile)?;
    let lo_k = ((g - cfg.ground_below_m) * inv_voxel).floor() as i64;
    let hi_k = ((g + cfg.ground_max_rise_m) * inv_voxel).floor() as i64;
    let hi_k = hi_k.min(lo_k + LAYERS as i64 - 1);
    let inv_cell = 1.0 / cfg.ground_cell_m;
    let (cell_keys, cells) = ground_cells(vox, (lo_k, hi_k), inv_cell, cfg.voxel_m);
    let mut own: KeyMap<f64> = key_map(cells.len());
    for (ck, cell) in cell_keys.iter().zip(&cells) {
        let est = cell.own_ground(cfg.ground_min_points, cfg.ground_cell_percentile, need);
        if let Some(z) = est {
            own.insert(*ck, z);
        }
    }
    Some(GroundMap {
        inv_cell,
        global_z: g,
        cells: fill_from_neighbours(&cell_keys, &own),
    })
}

/// The `percentile` of the sampled heights (reordering them); `None` without any.
fn global_level(z_sample: &mut [f64], percentile: f64) -> Option<f64> {
    let last = z_sample.len().checked_sub(1)?;
    let q = ((last as f64 * percentile).round() as usize).min(last);
    let (_, g, _) = z_sample.select_nth_unstable_by(q, f64::total_cmp);
    Some(*g)
}

/// The voxels of height index `lo_k..=hi_k` summed per ground cell (side `1 / inv_cell`) of
/// their centre, by layer: the cells' keys and accumulators, in order of first voxel.
fn ground_cells(
    vox: &Voxels,
    (lo_k, hi_k): (i64, i64),
    inv_cell: f64,
    voxel_m: f64,
) -> (Vec<u64>, Vec<CellAcc>) {
    let mut cell_index: KeyMap<u32> = key_map(1024);
    let mut cell_keys: Vec<u64> = Vec::new();
    let mut cells: Vec<CellAcc> = Vec::new();
    for (key, a) in vox.keys.iter().zip(&vox.accs) {
        let c = unpack(*key);
        if c[2] < lo_k || c[2] > hi_k {
            continue;
        }
        let (cx, cy) = centre_xy(c, voxel_m);
        // Possible with a ground cell much smaller than a voxel: past the key range.
        let Some(cc) = cell_of(&Point::new(cx, cy, 0.0), inv_cell) else {
            continue;
        };
        let ck = pack(cc);
        let next = cells.len();
        let s = *cell_index.entry(ck).or_insert(next as u32) as usize;
        if s == next {
            cell_keys.push(ck);
            cells.push(CellAcc::EMPTY);
        }
        // lo_k <= c[2] <= hi_k < lo_k + LAYERS
        let layer = (c[2] - lo_k) as usize;
        let slots = cells.get_mut(s).and_then(|cell| {
            Some((
                cell.n.get_mut(layer)?,
                cell.sz.get_mut(layer)?,
                cell.mask.get_mut(layer)?,
            ))
        });
        let Some((n, sz, m)) = slots else {
            debug_assert!(false, "ground cell {s}, layer {layer}");
            continue;
        };
        *n += a.points;
        *sz += a.sum_z;
        *m |= a.blocks;
    }
    (cell_keys, cells)
}

/// The ground of every cell of `cell_keys`: its own estimate, else the mean of the own
/// estimates of the 8 cells around it (none when they have none).
fn fill_from_neighbours(cell_keys: &[u64], own: &KeyMap<f64>) -> KeyMap<f64> {
    let mut out = own.clone();
    for ck in cell_keys {
        if own.contains_key(ck) {
            continue;
        }
        let c = unpack(*ck);
        let (mut s, mut n) = (0.0, 0u32);
        for dx in -1..=1 {
            for dy in -1..=1 {
                if let Some(v) = shifted(c, [dx, dy, 0]).and_then(|k| own.get(&k)) {
                    s += v;
                    n += 1;
                }
            }
        }
        if n > 0 {
            out.insert(*ck, s / f64::from(n));
        }
    }
    out
}

/// Hover protection: finds the free-floating persistent components, clears their STATIC flag
/// and sets FREE. Returns (components, voxels) freed.
fn free_floating(
    vox: &Voxels,
    nbrs: &Neighbours,
    flags: &mut [u8],
    ground: Option<&GroundMap>,
    cfg: &BackgroundConfig,
    need: u32,
) -> (usize, usize) {
    let size = cfg.voxel_m;
    let max_cells = (cfg.free_max_extent_m / size).floor() as i64;
    let margin = (cfg.free_clearance_m / size).ceil() as i64;
    let shell_need = need.div_ceil(2).max(1);
    let elevated = |c: [i64; 3]| -> bool {
        let (cx, cy) = centre_xy(c, size);
        let bottom = c[2] as f64 * size;
        let gz = ground.map_or(f64::NEG_INFINITY, |g| g.height_at(cx, cy));
        bottom >= gz + cfg.free_min_height_m
    };
    // A voxel the ground's returns fall in: its bottom below the ground's band.
    let on_ground = |c: [i64; 3]| -> bool {
        let Some(g) = ground else { return false };
        let (cx, cy) = centre_xy(c, size);
        (c[2] as f64 * size) < g.height_at(cx, cy) + cfg.ground_band_m
    };
    let mut visited = vec![false; vox.keys.len()];
    let mut comp = Component::default();
    let (mut n_obj, mut n_vox) = (0usize, 0usize);
    for start in 0..vox.keys.len() {
        if visited.get(start).copied().unwrap_or(true)
            || flags.get(start).is_none_or(|f| f & STATIC == 0)
        {
            continue;
        }
        comp.gather(start, (&vox.keys, nbrs), flags, &mut visited, elevated);
        if comp.grounded
            || (0..3).any(|a| comp.hi[a] - comp.lo[a] + 1 > max_cells.max(1))
            || !shell_is_clear(
                (comp.lo, comp.hi),
                margin,
                vox,
                shell_need,
                if cfg.free_clearance_same_time {
                    comp.members
                        .iter()
                        .filter_map(|&i| vox.accs.get(i))
                        .fold(0u32, |m, a| m | a.blocks)
                } else {
                    u32::MAX
                },
                |c| cfg.free_clearance_ignores_ground && on_ground(c),
            )
        {
            continue;
        }
        n_obj += 1;
        for &i in &comp.members {
            if let Some(f) = flags.get_mut(i) {
                *f = (*f & !STATIC) | FREE;
                n_vox += 1;
            }
        }
    }
    (n_obj, n_vox)
}

/// A 26-connected component of static voxels, with its bounding box in voxel indices.
#[derive(Default)]
struct Component {
    members: Vec<usize>,
    stack: Vec<usize>,
    lo: [i64; 3],
    hi: [i64; 3],
    /// Some voxel of it is not `elevated` or touches a ground voxel.
    grounded: bool,
}

impl Component {
    /// The component of the static voxel `start` (not visited yet), marking its voxels visited.
    fn gather(
        &mut self,
        start: usize,
        (keys, nbrs): (&[u64], &Neighbours),
        flags: &[u8],
        visited: &mut [bool],
        elevated: impl Fn([i64; 3]) -> bool,
    ) {
        self.members.clear();
        self.stack.clear();
        self.stack.push(start);
        if let Some(v) = visited.get_mut(start) {
            *v = true;
        }
        self.grounded = false;
        self.lo = [i64::MAX; 3];
        self.hi = [i64::MIN; 3];
        while let Some(i) = self.stack.pop() {
            self.members.push(i);
            let Some(&key) = keys.get(i) else {
                debug_assert!(false, "voxel {i} of {}", keys.len());
                continue;
            };
            let c = unpack(key);
            for ((lo, hi), &v) in self.lo.iter_mut().zip(self.hi.iter_mut()).zip(&c) {
                *lo = (*lo).min(v);
                *hi = (*hi).max(v);
            }
            if !elevated(c) {
                self.grounded = true;
            }
            for &j in nbrs.of(i) {
                let j = j as usize;
                let fl = flags.get(j).copied().unwrap_or(0);
                if fl & GROUND != 0 {
                    self.grounded = true;
                }
                if fl & STATIC != 0 && !visited.get(j).copied().unwrap_or(true) {
                    if let Some(v) = visited.get_mut(j) {
                        *v = true;
                    }
                    self.stack.push(j);
                }
            }
        }
    }
}

/// Whether no (half-)persistent voxel (`shell_need` blocks) lies between the skin of the box
/// `lo..=hi` (voxel indices) and `margin` voxels out.
fn shell_is_clear(
    (lo, hi): ([i64; 3], [i64; 3]),
    margin: i64,
    vox: &Voxels,
    shell_need: u32,
    during: u32,
    skip: impl Fn([i64; 3]) -> bool,
) -> bool {
    for x in lo[0] - margin..=hi[0] + margin {
        for y in lo[1] - margin..=hi[1] + margin {
            for z in lo[2] - margin..=hi[2] + margin {
                let inner = x >= lo[0] - 1
                    && x <= hi[0] + 1
                    && y >= lo[1] - 1
                    && y <= hi[1] + 1
                    && z >= lo[2] - 1
                    && z <= hi[2] + 1;
                if inner || skip([x, y, z]) {
                    continue;
                }
                // Past the key range, or never hit: no voxel there.
                let Some(j) = shifted([x, y, z], [0, 0, 0]).and_then(|k| vox.index.get(k)) else {
                    continue;
                };
                if vox
                    .accs
                    .get(j as usize)
                    .is_some_and(|a| (a.blocks & during).count_ones() >= shell_need)
                {
                    return false;
                }
            }
        }
    }
    true
}
