//! Worlds as data (paper section VI.A: "add 3D obstacles such as buildings"; the 2D study's urban
//! district, whose buildings were no-fly zones): ground-standing boxes read from a world file
//! (params/worlds/*.yaml) or generated from a seed (`random:SEED[:DENSITY]`), and a uniform grid
//! over the ground that answers "does this step's segment enter a building?" while looking at only
//! the few buildings near it.
//!
//! A world is part of the scenario settings (`world`), resolved when the settings are loaded; it is
//! serialised inline (its buildings), so genome provenance records the world itself and its hash
//! covers it. File format and every field: docs/model.md, "Worlds".

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::lanes::{Mask, Real};
use crate::rng::{derive_seed, ModelRng};
use crate::ModelError;

/// One building: a box standing on the ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Building {
    /// Centre of the footprint, world ENU X and Y, GU.
    pub centre: [f64; 2],
    /// Extent along X, along Y, and height, GU (the box spans z = 0 to `size[2]`).
    pub size: [f64; 3],
}

impl Building {
    /// Lower corner (x, y, 0).
    pub fn min(&self) -> [f64; 3] {
        [self.centre[0] - self.size[0] / 2.0, self.centre[1] - self.size[1] / 2.0, 0.0]
    }

    /// Upper corner (x, y, height).
    pub fn max(&self) -> [f64; 3] {
        [self.centre[0] + self.size[0] / 2.0, self.centre[1] + self.size[1] / 2.0, self.size[2]]
    }

    /// Does the closed box intersect the closed box [lo, hi]?
    pub fn overlaps(&self, lo: [f64; 3], hi: [f64; 3]) -> bool {
        let (a, b) = (self.min(), self.max());
        (0..3).all(|k| a[k] <= hi[k] && lo[k] <= b[k])
    }

    /// Horizontal distance from the footprint to the point (x, y), GU (0 inside).
    pub fn ground_distance(&self, x: f64, y: f64) -> f64 {
        let dx = (x - self.centre[0]).abs() - self.size[0] / 2.0;
        let dy = (y - self.centre[1]).abs() - self.size[1] / 2.0;
        let (dx, dy) = (dx.max(0.0), dy.max(0.0));
        (dx * dx + dy * dy).sqrt()
    }

    /// Does the segment p0 -> p1 touch the closed box?
    pub fn hit_by_segment(&self, p0: [f64; 3], p1: [f64; 3]) -> bool {
        self.clip(p0, [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]], 1.0).is_some()
    }

    /// Where the line p + t d first touches the closed box for t in [0, t_max] (0 if p is inside):
    /// [`Building::entry`] of one line. With a unit `d`, t is a distance in GU.
    pub fn clip(&self, p: [f64; 3], d: [f64; 3], t_max: f64) -> Option<f64> {
        let (hit, t) = self.entry(p, &Lines::new(d), t_max);
        hit.then_some(t)
    }

    /// Where several lines from `p` first touch the closed box within `t_max`: [`Aabb::entry`] of
    /// its corners.
    #[inline(always)]
    pub fn entry<R: Real>(&self, p: [f64; 3], lines: &Lines<R>, t_max: R) -> (R::Mask, R) {
        Aabb::of(self).entry(p, lines, t_max)
    }
}

/// A building's corners, computed once per world ([`Building::min`], [`Building::max`]) so that the
/// many box tests of a step do not recompute them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

impl Aabb {
    #[inline(always)]
    pub fn of(b: &Building) -> Aabb {
        Aabb { lo: b.min(), hi: b.max() }
    }

    /// Squared distance from `p` to the closed box, GU^2 (0 inside).
    #[inline(always)]
    pub fn distance_squared(&self, p: [f64; 3]) -> f64 {
        let outside = |k: usize| (self.lo[k] - p[k]).max(p[k] - self.hi[k]).max(0.0);
        let (dx, dy, dz) = (outside(0), outside(1), outside(2));
        dx * dx + dy * dy + dz * dz
    }

    /// Where several lines from `p` (one per lane of `lines`) first touch the closed box within
    /// `t_max`: which of them do, and where (meaningful where they do). Slab clipping
    /// (Liang-Barsky), deterministic f64 arithmetic, the same on every path; stops as soon as no
    /// lane can hit.
    ///
    /// A line along a slab (a zero direction component, reciprocal +-inf) gets slab distances of
    /// -inf and +inf while strictly inside it, both of one sign outside it (so no hit), and NaN
    /// where it runs in the face itself: NaN never passes the comparisons below, so a line in a
    /// face counts as inside the closed slab.
    #[inline(always)]
    pub fn entry<R: Real>(&self, p: [f64; 3], lines: &Lines<R>, t_max: R) -> (R::Mask, R) {
        let (lo, hi) = (self.lo, self.hi);
        let (mut t0, mut t1) = (R::splat(0.0), t_max);
        let mut hit = R::Mask::splat(true);
        for k in 0..3 {
            let (to_lo, to_hi) = (R::splat(lo[k] - p[k]), R::splat(hi[k] - p[k]));
            let near = R::select(lines.negative[k], to_hi, to_lo) * lines.inverse[k];
            let far = R::select(lines.negative[k], to_lo, to_hi) * lines.inverse[k];
            t0 = R::select(near.gt(t0), near, t0);
            t1 = R::select(far.lt(t1), far, t1);
            hit = t0.le(t1);
            if !hit.any() {
                break;
            }
        }
        (hit, t0)
    }
}

/// Lines from one point, ready for box tests ([`Building::entry`]): the reciprocal of each
/// direction component (one division per line and axis, not two per box), and where it is negative.
#[derive(Clone, Copy)]
pub struct Lines<R: Real> {
    pub inverse: [R; 3],
    /// The line runs towards -axis: it meets the box's upper face first (sign of the reciprocal, so
    /// that a -0 component, reciprocal -inf, counts as negative).
    pub negative: [R::Mask; 3],
}

impl<R: Real> Lines<R> {
    #[inline(always)]
    pub fn new(d: [R; 3]) -> Self {
        let inverse = d.map(|v| R::splat(1.0) / v);
        Lines { inverse, negative: inverse.map(R::sign_bit) }
    }
}

/// A world file (YAML or JSON, unknown fields refused).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    /// Free text naming the world. Default "".
    #[serde(default)]
    pub name: String,
    /// The buildings. Default none: the paper's empty arena.
    #[serde(default)]
    pub buildings: Vec<Building>,
}

/// Side of a grid cell, GU. The grid only selects which buildings a segment is tested against, so it
/// changes no result; 20 GU keeps a few buildings per cell from 20 to 2000 buildings in the paper's
/// arena.
const CELL_GU: f64 = 20.0;

/// Most buildings a cell's near list holds (the nearest ones): where more stand within a sonar's
/// range, its rays walk the grid instead (dense worlds), with the same result.
pub const NEAR_MAX: usize = 32;

/// How much nearer than `radius` a box must be for [`WorldMap::near_point`] to leave it out, GU: far
/// above the rounding of distances in the arena (~1e-12 GU), so that no box a ray meets within
/// `radius` is left out by rounding.
pub const NEAR_MARGIN_GU: f64 = 1e-6;

/// Most buildings a world may have.
pub const MAX_BUILDINGS: usize = 5000;
/// How far (x and y, GU) a world's buildings may reach: indexing costs grid cells x buildings, so
/// both are bounded (at most 250 000 cells; the paper's arena is 1000 x 750 GU).
pub const MAX_WORLD_GU: f64 = 10_000.0;

/// A resolved world: its buildings and the grid over them.
#[derive(Debug, Clone)]
pub struct WorldMap {
    file: WorldFile,
    /// Each building's corners, in the file's order.
    boxes: Vec<Aabb>,
    /// Where it came from ("params/worlds/urban.yaml", "random:3", "inline"), for messages.
    origin: String,
    cells_x: usize,
    cells_y: usize,
    /// Per cell (row-major, x fastest), the range of `indices` holding the buildings overlapping it.
    cell_ranges: Vec<(u32, u32)>,
    /// Per cell, the height of its tallest building, GU (0 if none): a ray above it there meets
    /// none of them there.
    cell_tops: Vec<f64>,
    /// The box holding every building (all zero if none).
    extent: Aabb,
    indices: Vec<u32>,
    /// Per cell, its `min(NEAR_MAX, buildings)` nearest buildings, nearest first: (horizontal
    /// distance from the cell to the footprint, GU, rounded down to `f32`; building index). Half the
    /// bytes of an `f64` pair, so a sonar's scan of a list touches fewer cache lines; a lower bound
    /// serves every use (leaving out what is farther).
    near: Vec<(f32, u32)>,
    /// Per cell: the horizontal distance to the nearest building its list leaves out (+inf if none),
    /// so the list holds every building nearer than this.
    near_complete: Vec<f64>,
}

impl PartialEq for WorldMap {
    fn eq(&self, other: &Self) -> bool {
        self.file == other.file
    }
}

impl WorldMap {
    /// The paper's empty arena.
    pub fn empty() -> Arc<WorldMap> {
        empty_map().clone()
    }

    /// Index `file`'s buildings (geometry checked by [`WorldMap::check`]). A world beyond the bounds
    /// ([`MAX_BUILDINGS`], [`MAX_WORLD_GU`]) is not indexed, at no cost: `check` refuses it.
    pub fn build(file: WorldFile, origin: String) -> WorldMap {
        let boxes: Vec<Aabb> = file.buildings.iter().map(Aabb::of).collect();
        let extent = boxes.iter().copied().reduce(|a, b| Aabb { lo: [0, 1, 2].map(|k| a.lo[k].min(b.lo[k])), hi: [0, 1, 2].map(|k| a.hi[k].max(b.hi[k])) });
        let extent = extent.unwrap_or(Aabb { lo: [0.0; 3], hi: [0.0; 3] });
        let (max_x, max_y) = (extent.hi[0].max(0.0), extent.hi[1].max(0.0));
        let indexable = file.buildings.len() <= MAX_BUILDINGS && max_x <= MAX_WORLD_GU && max_y <= MAX_WORLD_GU;
        let cells = |extent: f64| if file.buildings.is_empty() || !indexable { 0 } else { (extent / CELL_GU).floor() as usize + 1 };
        let (cells_x, cells_y) = (cells(max_x), cells(max_y));
        let mut per_cell: Vec<Vec<u32>> = vec![Vec::new(); cells_x * cells_y];
        for (i, b) in boxes.iter().enumerate().filter(|_| cells_x * cells_y > 0) {
            let (lo, hi) = (b.lo, b.hi);
            let (x0, x1) = (cell_of(lo[0], cells_x), cell_of(hi[0], cells_x));
            let (y0, y1) = (cell_of(lo[1], cells_y), cell_of(hi[1], cells_y));
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    per_cell[cy * cells_x + cx].push(i as u32);
                }
            }
        }
        let mut cell_ranges = Vec::with_capacity(per_cell.len());
        let mut indices = Vec::new();
        let cell_tops: Vec<f64> = per_cell.iter().map(|list| list.iter().map(|&i| boxes[i as usize].hi[2]).fold(0.0, f64::max)).collect();
        for list in per_cell {
            let start = indices.len() as u32;
            indices.extend(list);
            cell_ranges.push((start, indices.len() as u32));
        }
        // Per cell, every building's horizontal distance from it, and the NEAR_MAX nearest (ties by
        // index, so the list is a function of the file).
        let (mut near, mut near_complete) = (Vec::new(), Vec::new());
        let mut gaps: Vec<(f64, u32)> = Vec::with_capacity(file.buildings.len());
        for c in 0..cells_x * cells_y {
            let (x0, y0) = ((c % cells_x) as f64 * CELL_GU, (c / cells_x) as f64 * CELL_GU);
            let gap = |lo: f64, hi: f64, a: f64, b: f64| (a - hi).max(lo - b).max(0.0);
            gaps.clear();
            gaps.extend(boxes.iter().enumerate().map(|(i, b)| {
                let (lo, hi) = (b.lo, b.hi);
                let (dx, dy) = (gap(x0, x0 + CELL_GU, lo[0], hi[0]), gap(y0, y0 + CELL_GU, lo[1], hi[1]));
                ((dx * dx + dy * dy).sqrt(), i as u32)
            }));
            let order = |a: &(f64, u32), b: &(f64, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
            let complete = if gaps.len() > NEAR_MAX {
                gaps.select_nth_unstable_by(NEAR_MAX, order);
                let left_out = gaps[NEAR_MAX].0;
                gaps.truncate(NEAR_MAX);
                left_out
            } else {
                f64::INFINITY
            };
            gaps.sort_unstable_by(order);
            near.extend(gaps.iter().map(|&(gap, i)| (f32_below(gap), i)));
            near_complete.push(complete);
        }
        WorldMap { file, boxes, origin, cells_x, cells_y, cell_ranges, cell_tops, extent, indices, near, near_complete }
    }

    pub fn file(&self) -> &WorldFile {
        &self.file
    }

    pub fn buildings(&self) -> &[Building] {
        &self.file.buildings
    }

    /// The buildings' corners, in the file's order.
    pub fn boxes(&self) -> &[Aabb] {
        &self.boxes
    }

    pub fn is_empty(&self) -> bool {
        self.file.buildings.is_empty()
    }

    /// Where the world came from, for messages.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// `sha256:` of the world's canonical JSON (recorded in genome provenance).
    pub fn hash(&self) -> String {
        crate::genome::settings_hash(&serde_json::to_value(&self.file).expect("world serialises"))
    }

    /// The buildings whose cells the XY bounding box [x0, x1] x [y0, y1] touches (a building may be
    /// listed more than once; callers test each).
    fn near(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> impl Iterator<Item = &Building> + '_ {
        let (cx0, cx1) = (cell_of(x0, self.cells_x), cell_of(x1, self.cells_x));
        let (cy0, cy1) = (cell_of(y0, self.cells_y), cell_of(y1, self.cells_y));
        let empty = self.is_empty();
        (cy0..=cy1)
            .filter(move |_| !empty)
            .flat_map(move |cy| (cx0..=cx1).flat_map(move |cx| self.cell(cy * self.cells_x + cx).iter().map(|&i| &self.file.buildings[i as usize])))
    }

    /// Does the step segment p0 -> p1 enter a building (paper VI.A's no-fly zones)? The segment's
    /// XY bounding box selects the grid cells; each building there is clipped against the segment.
    pub fn segment_hits(&self, p0: [f64; 3], p1: [f64; 3]) -> bool {
        if self.is_empty() {
            return false;
        }
        let (cx0, cx1) = (cell_of(p0[0].min(p1[0]), self.cells_x), cell_of(p0[0].max(p1[0]), self.cells_x));
        let (cy0, cy1) = (cell_of(p0[1].min(p1[1]), self.cells_y), cell_of(p0[1].max(p1[1]), self.cells_y));
        // Most steps pass over open ground: the segment is set up for its first box, if any.
        let mut lines = None;
        (cy0..=cy1).any(|cy| {
            (cx0..=cx1).any(|cx| {
                self.cell(cy * self.cells_x + cx).iter().any(|&i| {
                    let lines = lines.get_or_insert_with(|| Lines::new([p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]]));
                    self.boxes[i as usize].entry(p0, lines, 1.0).0
                })
            })
        })
    }

    /// The buildings overlapping grid cell `cell`.
    #[inline(always)]
    fn cell(&self, cell: usize) -> &[u32] {
        let (a, b) = self.cell_ranges[cell];
        &self.indices[a as usize..b as usize]
    }

    /// Distance along the unit ray `d` from `p` to the first building it meets, if below `limit`
    /// (else +infinity): a walk through the grid cells under the ray (Amanatides-Woo), testing each
    /// cell's buildings unless the ray passes above them all there, stopping once a hit is nearer
    /// than the next cell; no walk at all for a ray [`WorldMap::passes_clear`] finds clear. Its cost
    /// follows the cells crossed and their buildings, not the building count.
    pub fn ray_distance(&self, p: [f64; 3], d: [f64; 3], limit: f64) -> f64 {
        if self.passes_clear(p, d, limit) {
            return f64::INFINITY;
        }
        self.walk_ray(p, d, limit)
    }

    /// [`WorldMap::ray_distance`] for a ray that `passes_clear` did not find clear (the sonars ask
    /// it of nine rays at once, and walk only the others).
    pub fn walk_ray(&self, p: [f64; 3], d: [f64; 3], limit: f64) -> f64 {
        let mut best = f64::INFINITY;
        let cell = [0, 1].map(|k| crate::lanes::floor(p[k] / CELL_GU));
        let (nx, ny) = (self.cells_x as i64, self.cells_y as i64);
        let axis = |k: usize| {
            let cell = cell[k];
            if d[k] > 0.0 {
                (cell as i64, 1i64, ((cell + 1.0) * CELL_GU - p[k]) / d[k], CELL_GU / d[k])
            } else if d[k] < 0.0 {
                (cell as i64, -1, (cell * CELL_GU - p[k]) / d[k], -CELL_GU / d[k])
            } else {
                (cell as i64, 0, f64::INFINITY, f64::INFINITY)
            }
        };
        let (mut cx, step_x, mut next_x, delta_x) = axis(0);
        let (mut cy, step_y, mut next_y, delta_y) = axis(1);
        let lines = Lines::new(d);
        let mut entry = 0.0f64;
        while entry <= limit.min(best) {
            if (0..nx).contains(&cx) && (0..ny).contains(&cy) {
                let cell = (cy * nx + cx) as usize;
                // Where the ray is in this cell (up to the nearer of its exit and the reach), it is
                // above every building there: none is met here (one that reaches another cell the
                // ray crosses is tested there). The margin is far above the rounding of t and z.
                let exit = next_x.min(next_y).min(limit.min(best));
                let low = (p[2] + entry * d[2]).min(p[2] + exit * d[2]);
                let above = low > self.cell_tops[cell] + NEAR_MARGIN_GU;
                if !above {
                    for &i in self.cell(cell) {
                        let (hit, t) = self.boxes[i as usize].entry(p, &lines, limit.min(best));
                        if hit {
                            best = best.min(t);
                        }
                    }
                }
            }
            if next_x < next_y {
                cx += step_x;
                entry = next_x;
                next_x += delta_x;
            } else {
                cy += step_y;
                entry = next_y;
                next_y += delta_y;
            }
            let gone = |c: i64, step: i64, n: i64| (step > 0 && c >= n) || (step < 0 && c < 0);
            if gone(cx, step_x, nx) || gone(cy, step_y, ny) {
                break;
            }
        }
        if best <= limit {
            best
        } else {
            f64::INFINITY
        }
    }

    /// Rays from `p` along unit `d` (one per lane) that meet no building within `limit` for a reason
    /// found with a few multiplications, before any walk's set-up and its divisions: their reach
    /// (a segment, whose least and greatest coordinates are at its ends) passes beside or above the
    /// box holding every building, or is shorter than the distance to the nearest building of the
    /// cell holding `p`. False for a ray that may meet one; true for every ray in an empty world.
    #[inline(always)]
    pub fn passes_clear<R: Real>(&self, p: [f64; 3], d: [R; 3], limit: R) -> R::Mask {
        if self.is_empty() {
            return R::Mask::splat(true);
        }
        let m = NEAR_MARGIN_GU;
        let (start, end) = (p.map(R::splat), [0, 1, 2].map(|k| R::splat(p[k]) + limit * d[k]));
        let below = |k: usize, v: f64| start[k].lt(R::splat(v)) & end[k].lt(R::splat(v));
        let above = |k: usize, v: f64| start[k].gt(R::splat(v)) & end[k].gt(R::splat(v));
        let (lo, hi) = (self.extent.lo, self.extent.hi);
        let beside = below(0, lo[0] - m) | above(0, hi[0] + m) | below(1, lo[1] - m) | above(1, hi[1] + m) | above(2, hi[2] + m);
        // The clearance of p's cell (for a point outside the grid, of the nearest cell, which is
        // nearer to every building).
        let clearance = f64::from(self.near_list(self.near_cell(p))[0].0) - m;
        beside | R::splat(clearance).gt(limit)
    }

    /// Cell `cell`'s nearest buildings (never empty: a world with cells has buildings).
    fn near_list(&self, cell: usize) -> &[(f32, u32)] {
        let k = self.file.buildings.len().min(NEAR_MAX);
        &self.near[cell * k..(cell + 1) * k]
    }

    /// The buildings within `radius` GU of `p` (3D, box distance; a box a ray from `p` meets within
    /// `radius` is always among them), written to `out`: their count and the least squared box
    /// distance among them (+inf if none), or `None` when the grid cell's near list cannot tell
    /// (more than [`NEAR_MAX`] buildings near it; then walk the grid). The list is
    /// [`WorldMap::near_cell`]'s.
    #[inline(always)]
    pub fn near_point(&self, p: [f64; 3], radius: f64, out: &mut [u32; NEAR_MAX]) -> Option<(usize, f64)> {
        if self.is_empty() {
            return Some((0, f64::INFINITY));
        }
        let cell = self.near_cell(p);
        let reach = radius + NEAR_MARGIN_GU;
        if reach.is_nan() || reach >= self.near_complete[cell] {
            return None;
        }
        let (mut n, mut nearest) = (0, f64::INFINITY);
        for &(gap, i) in self.near_list(cell) {
            if f64::from(gap) > reach {
                break;
            }
            // Written always, kept (counted) only when near: no branch on the distance.
            out[n] = i;
            let d2 = self.boxes[i as usize].distance_squared(p);
            let kept = d2 <= reach * reach;
            n += kept as usize;
            nearest = if kept { nearest.min(d2) } else { nearest };
        }
        Some((n, nearest))
    }

    /// The grid cell whose near list serves `p`: its own, or for a point outside the grid the
    /// nearest one (moving a point towards the grid's rectangle, which holds every building, brings
    /// it nearer to each of them). A multiplication, not cell_of's division: a point within rounding
    /// of a cell's edge may be taken to the cell beside it, far less than NEAR_MARGIN_GU away, which
    /// the users' margins cover. A world with buildings only.
    #[inline(always)]
    fn near_cell(&self, p: [f64; 3]) -> usize {
        clamp_cell(p[1] * (1.0 / CELL_GU), self.cells_y) * self.cells_x + clamp_cell(p[0] * (1.0 / CELL_GU), self.cells_x)
    }

    /// Horizontal distance from (x, y) to the nearest building footprint within `radius` GU, or
    /// `None` if none is that close.
    pub fn nearest_footprint(&self, x: f64, y: f64, radius: f64) -> Option<f64> {
        self.near(x - radius, x + radius, y - radius, y + radius).map(|b| b.ground_distance(x, y)).filter(|d| *d <= radius).reduce(f64::min)
    }

    /// Geometry checks against the arena: every size > 0 and finite, every building inside the arena
    /// box. Errors name the building (`buildings[i].size`).
    pub fn check(&self, arena: [f64; 3]) -> Result<(), String> {
        if self.file.buildings.len() > MAX_BUILDINGS {
            return Err(format!("buildings: {} of them; expected at most {MAX_BUILDINGS}", self.file.buildings.len()));
        }
        for (i, b) in self.file.buildings.iter().enumerate() {
            if !b.centre.iter().all(|v| v.is_finite()) {
                return Err(format!("buildings[{i}].centre: expected finite numbers, got {:?}", b.centre));
            }
            if !b.size.iter().all(|v| v.is_finite() && *v > 0.0) {
                return Err(format!("buildings[{i}].size: expected three finite numbers > 0, got {:?}", b.size));
            }
            let (lo, hi) = (b.min(), b.max());
            if hi[0] > MAX_WORLD_GU || hi[1] > MAX_WORLD_GU {
                return Err(format!("buildings[{i}]: reaches x {}, y {}; a world's buildings stay within {MAX_WORLD_GU} GU", hi[0], hi[1]));
            }
            if lo[0] < 0.0 || lo[1] < 0.0 || hi[0] > arena[0] || hi[1] > arena[1] || hi[2] > arena[2] {
                return Err(format!(
                    "buildings[{i}]: spans x {}..{}, y {}..{}, height {}: outside the arena 0..{} x 0..{} x 0..{} GU",
                    lo[0], hi[0], lo[1], hi[1], hi[2], arena[0], arena[1], arena[2]
                ));
            }
        }
        Ok(())
    }
}

fn empty_map() -> &'static Arc<WorldMap> {
    static EMPTY: std::sync::OnceLock<Arc<WorldMap>> = std::sync::OnceLock::new();
    EMPTY.get_or_init(|| Arc::new(WorldMap::build(WorldFile::default(), "empty".into())))
}

/// The largest `f32` not above `v` (>= 0).
fn f32_below(v: f64) -> f32 {
    let r = v as f32;
    if f64::from(r) > v {
        f32::from_bits(r.to_bits() - 1)
    } else {
        r
    }
}

/// The grid cell holding coordinate `v` (clamped to the grid).
fn cell_of(v: f64, cells: usize) -> usize {
    clamp_cell(v / CELL_GU, cells)
}

/// The cell of coordinate / CELL_GU `q`, clamped to the grid's `cells`.
fn clamp_cell(q: f64, cells: usize) -> usize {
    if cells == 0 {
        return 0;
    }
    // Through i64, whose saturating conversion is one instruction and a check where usize's takes
    // several: NaN gives 0, and negatives clamp to cell 0, as below-grid points do.
    (q as i64).clamp(0, cells as i64 - 1) as usize
}

/// Default share of the ground that `random:SEED` covers with buildings.
pub const RANDOM_DEFAULT_DENSITY: f64 = 0.15;
/// Largest density `random:SEED:DENSITY` accepts (streets and the target's open ground need room).
pub const RANDOM_MAX_DENSITY: f64 = 0.4;

/// Least street between generated buildings, GU (also the room a runway keeps beyond the start
/// noise, [`crate::ScenarioSettings::world_layout`]).
pub const STREET_GU: f64 = 30.0;

/// What keeps generated buildings away from the start corners and gives them street room: the arena
/// size, the start inset and noise (corners stay clear within inset + noise + 60 GU), and a runway
/// ahead of each start.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    pub arena: [f64; 3],
    pub start_clear_gu: f64,
    /// Segments on the ground ([x0, y0], [x1, y1]) that no footprint comes within `runway_clear_gu`
    /// of (along x and y): each start's nominal position and where it flies straight ahead to.
    pub runways: [([f64; 2], [f64; 2]); 4],
    pub runway_clear_gu: f64,
}

impl Layout {
    /// No runways: only the corners are kept clear.
    pub fn corners_only(arena: [f64; 3], start_clear_gu: f64) -> Layout {
        Layout { arena, start_clear_gu, runways: [([0.0; 2], [0.0; 2]); 4], runway_clear_gu: 0.0 }
    }

    /// Does `b` stand clear of every start corner and runway?
    fn leaves_starts_clear(&self, b: &Building) -> bool {
        let [ax, ay, _] = self.arena;
        let corners = [(0.0, 0.0), (ax, 0.0), (ax, ay), (0.0, ay)];
        if corners.iter().any(|&(cx, cy)| b.ground_distance(cx, cy) < self.start_clear_gu) {
            return false;
        }
        // The footprint grown by the clearance, and each runway as a segment just above the ground.
        let m = self.runway_clear_gu;
        let grown = Building { centre: b.centre, size: [b.size[0] + 2.0 * m, b.size[1] + 2.0 * m, 2.0] };
        !self.runways.iter().any(|&(p, q)| p != q && grown.hit_by_segment([p[0], p[1], 1.0], [q[0], q[1], 1.0]))
    }
}

/// A generated world (`random:SEED[:DENSITY]`): buildings of 30..120 GU footprints and heights up to
/// two thirds of the arena, placed uniformly (seeded) without overlapping each other within 30 GU of
/// street, never within `start_clear_gu` of a start corner nor `runway_clear_gu` of a runway, until
/// `density` of the ground is covered (or 20 000 draws).
pub fn random_world(seed: u64, density: f64, layout: Layout) -> WorldFile {
    let mut rng = ModelRng::from_seed(derive_seed(seed, "random-world", &[]));
    let [ax, ay, az] = layout.arena;
    let goal = density * ax * ay;
    let street = STREET_GU;
    let mut covered = 0.0;
    let mut buildings: Vec<Building> = Vec::new();
    for _ in 0..20_000 {
        if covered >= goal {
            break;
        }
        let size = [rng.uniform(30.0, 120.0), rng.uniform(30.0, 120.0), rng.uniform(0.1, 2.0 / 3.0) * az];
        let centre = [rng.uniform(size[0] / 2.0, ax - size[0] / 2.0), rng.uniform(size[1] / 2.0, ay - size[1] / 2.0)];
        let b = Building { centre, size };
        if !layout.leaves_starts_clear(&b) {
            continue;
        }
        let (lo, hi) = (b.min(), b.max());
        let padded_lo = [lo[0] - street, lo[1] - street, 0.0];
        let padded_hi = [hi[0] + street, hi[1] + street, az];
        if buildings.iter().any(|o| o.overlaps(padded_lo, padded_hi)) {
            continue;
        }
        covered += size[0] * size[1];
        buildings.push(b);
    }
    WorldFile { name: format!("random:{seed}:{density}"), buildings }
}

/// The `world` setting: the empty arena, a world file, a generated world, or an inline world.
/// Deserialised from a string (`empty`, `random:SEED`, `random:SEED:DENSITY`, or a file path,
/// relative to the settings file that names it) or from a world file's fields; serialised as the
/// resolved world's fields, so a recorded config carries its buildings.
#[derive(Debug, Clone, PartialEq)]
pub enum WorldSetting {
    /// Named but not yet read (a path, or `random:` before the arena is known).
    Unresolved(String),
    Resolved(Arc<WorldMap>),
}

impl Default for WorldSetting {
    fn default() -> Self {
        WorldSetting::Resolved(WorldMap::empty())
    }
}

impl WorldSetting {
    /// Is this the empty arena (and so left out of serialised settings)?
    pub fn is_empty_arena(&self) -> bool {
        matches!(self, WorldSetting::Resolved(m) if m.is_empty())
    }

    /// The resolved map; the empty arena while unresolved (validation refuses that state).
    pub fn map(&self) -> &WorldMap {
        match self {
            WorldSetting::Resolved(m) => m,
            WorldSetting::Unresolved(_) => empty_map(),
        }
    }

    /// Read the named world: a path relative to `base` (the folder of the settings file naming it,
    /// or the current directory), or a generated world for the layout.
    pub fn resolve(&mut self, base: &Path, layout: Layout) -> Result<(), ModelError> {
        let WorldSetting::Unresolved(name) = self else { return Ok(()) };
        let map = if let Some(spec) = name.strip_prefix("random:") {
            let (seed, density) = parse_random(spec).map_err(|m| ModelError::setting("world", format!("{name:?}: {m}")))?;
            WorldMap::build(random_world(seed, density, layout), name.clone())
        } else {
            let path: PathBuf = if Path::new(name).is_absolute() { PathBuf::from(&*name) } else { base.join(&*name) };
            let file: WorldFile = crate::load_yaml(&path)?;
            WorldMap::build(file, path.display().to_string())
        };
        *self = WorldSetting::Resolved(Arc::new(map));
        Ok(())
    }
}

/// `SEED` or `SEED:DENSITY` of `random:...`.
fn parse_random(spec: &str) -> Result<(u64, f64), String> {
    let mut parts = spec.splitn(2, ':');
    let seed = parts.next().unwrap_or("").parse::<u64>().map_err(|_| "expected random:SEED or random:SEED:DENSITY with SEED an integer >= 0".to_string())?;
    let density = match parts.next() {
        None => RANDOM_DEFAULT_DENSITY,
        Some(d) => d.parse::<f64>().map_err(|_| format!("expected DENSITY a number in 0..={RANDOM_MAX_DENSITY}, got {d:?}"))?,
    };
    if !(0.0..=RANDOM_MAX_DENSITY).contains(&density) {
        return Err(format!("expected DENSITY in 0..={RANDOM_MAX_DENSITY}, got {density}"));
    }
    Ok((seed, density))
}

impl Serialize for WorldSetting {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            WorldSetting::Unresolved(name) => s.serialize_str(name),
            WorldSetting::Resolved(map) => map.file.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for WorldSetting {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // A string names a world; anything else must be a world file's fields, read with errors
        // that keep their path inside the world (an untagged enum would hide them).
        let value = serde_json::Value::deserialize(d)?;
        if let serde_json::Value::String(name) = &value {
            return Ok(if name == "empty" { WorldSetting::default() } else { WorldSetting::Unresolved(name.clone()) });
        }
        match serde_path_to_error::deserialize::<_, WorldFile>(value) {
            Ok(file) => Ok(WorldSetting::Resolved(Arc::new(WorldMap::build(file, "inline".into())))),
            Err(e) => {
                let message = e.inner().to_string();
                Err(serde::de::Error::custom(format!("{}: {}", crate::error_field(e.path(), &message), crate::content_free(&message))))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(x: f64, y: f64, sx: f64, sy: f64, h: f64) -> Building {
        Building { centre: [x, y], size: [sx, sy, h] }
    }

    #[test]
    fn segments_against_a_box() {
        let box_ = b(100.0, 100.0, 20.0, 20.0, 50.0);
        assert!(box_.hit_by_segment([85.0, 100.0, 10.0], [91.0, 100.0, 10.0]), "enters the west face");
        assert!(!box_.hit_by_segment([85.0, 100.0, 10.0], [89.9, 100.0, 10.0]), "stops short");
        assert!(box_.hit_by_segment([100.0, 100.0, 52.0], [100.0, 100.0, 50.0]), "touches the roof (closed box)");
        assert!(!box_.hit_by_segment([100.0, 100.0, 52.0], [100.0, 100.0, 50.5]), "above the roof");
        assert!(box_.hit_by_segment([80.0, 80.0, 10.0], [120.0, 120.0, 10.0]), "through the middle diagonally");
        assert!(!box_.hit_by_segment([80.0, 111.0, 10.0], [120.0, 111.0, 10.0]), "passes north of it");
        assert!(box_.hit_by_segment([95.0, 95.0, 5.0], [96.0, 96.0, 5.0]), "inside");
    }

    #[test]
    fn the_grid_finds_what_a_scan_finds() {
        let layout = Layout::corners_only([1000.0, 750.0, 600.0], 135.0);
        let world = random_world(7, 0.3, layout);
        assert!(world.buildings.len() > 20, "{}", world.buildings.len());
        let map = WorldMap::build(world.clone(), "test".into());
        let mut rng = ModelRng::from_seed(9);
        let mut hits = 0;
        for _ in 0..200_000 {
            let p0 = [rng.uniform(0.0, 1000.0), rng.uniform(0.0, 750.0), rng.uniform(0.0, 450.0)];
            let d = [rng.symmetric(3.0), rng.symmetric(3.0), rng.symmetric(3.0)];
            let p1 = [p0[0] + d[0], p0[1] + d[1], p0[2] + d[2]];
            let scan = world.buildings.iter().any(|b| b.hit_by_segment(p0, p1));
            assert_eq!(map.segment_hits(p0, p1), scan, "{p0:?} -> {p1:?}");
            hits += scan as u32;
        }
        assert!(hits > 1000, "the test exercises hits: {hits}");
    }

    #[test]
    fn generated_worlds_keep_corners_clear_and_streets_open() {
        let layout = Layout::corners_only([1000.0, 750.0, 600.0], 135.0);
        for seed in 0..20 {
            let w = random_world(seed, RANDOM_DEFAULT_DENSITY, layout);
            assert_eq!(w, random_world(seed, RANDOM_DEFAULT_DENSITY, layout), "deterministic");
            WorldMap::build(w.clone(), "t".into()).check(layout.arena).unwrap();
            for (i, a) in w.buildings.iter().enumerate() {
                for (cx, cy) in [(0.0, 0.0), (1000.0, 0.0), (1000.0, 750.0), (0.0, 750.0)] {
                    assert!(a.ground_distance(cx, cy) >= 135.0);
                }
                assert!(a.size[2] <= 400.0 + 1e-9);
                for o in &w.buildings[i + 1..] {
                    let (lo, hi) = (o.min(), o.max());
                    assert!(!a.overlaps([lo[0] - 29.9, lo[1] - 29.9, 0.0], [hi[0] + 29.9, hi[1] + 29.9, 600.0]), "streets >= 30 GU");
                }
            }
        }
    }

    #[test]
    fn checks_and_names_name_the_field() {
        let arena = [1000.0, 750.0, 600.0];
        let bad = |bs: Vec<Building>| WorldMap::build(WorldFile { name: String::new(), buildings: bs }, "t".into()).check(arena).unwrap_err();
        assert!(bad(vec![b(10.0, 10.0, 0.0, 5.0, 5.0)]).starts_with("buildings[0].size"));
        assert!(bad(vec![b(100.0, 100.0, 5.0, 5.0, 5.0), b(995.0, 100.0, 20.0, 5.0, 5.0)]).starts_with("buildings[1]: spans"));
        assert!(bad(vec![b(100.0, 100.0, 5.0, 5.0, 700.0)]).contains("outside the arena"));
        assert!(bad(vec![b(f64::NAN, 100.0, 5.0, 5.0, 7.0)]).starts_with("buildings[0].centre"));
        let layout = Layout::corners_only(arena, 100.0);
        for (spec, expected) in [("random:x", "SEED an integer"), ("random:3:0.9", "DENSITY in"), ("random:3:abc", "DENSITY a number")] {
            let mut w = WorldSetting::Unresolved(spec.into());
            let e = w.resolve(Path::new("."), layout).unwrap_err().to_string();
            assert!(e.contains("world") && e.contains(expected), "{e}");
        }
        let mut w = WorldSetting::Unresolved("no/such/world.yaml".into());
        assert!(w.resolve(Path::new("/tmp"), layout).unwrap_err().to_string().contains("/tmp/no/such/world.yaml"));
    }

    #[test]
    fn inline_worlds_round_trip_and_refuse_unknown_fields() {
        let json = r#"{"name":"two","buildings":[{"centre":[100.0,200.0],"size":[10.0,20.0,30.0]}]}"#;
        let w: WorldSetting = serde_json::from_str(json).unwrap();
        assert_eq!(serde_json::to_string(&w).unwrap(), json);
        let e = serde_json::from_str::<WorldSetting>(r#"{"buildings":[{"centre":[1,2],"size":[1,2,3],"colour":1}]}"#).unwrap_err().to_string();
        assert!(e.contains("buildings[0]: a field that is not in the schema, expected `centre` or `size`") && !e.contains("colour"), "{e}");
        assert!(serde_json::from_str::<WorldSetting>(r#""empty""#).unwrap().is_empty_arena());
    }
}
