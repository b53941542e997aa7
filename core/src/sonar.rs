//! Nine ultrasonic range sensors (paper section VI.A: "nine sensors configured as shown in Figure 9";
//! the figure is not in the text, so the layout below is ours, docs/model.md "Sonars").
//!
//! Each sensor is one ray from the MAV's centre along a fixed body (FLU) direction: a horizontal fan
//! at 0, +-30, +-60 and +-90 degrees of azimuth, and two rays 30 degrees above and below the nose. A
//! ray is cast against the buildings (a walk through the world's ground grid), the ground and the
//! arena's side walls (not its open top), and the teammates' bounding spheres (diameter
//! `collision_distance_gu`). The reading is the distance to the nearest of them, rounded to `f32`
//! (what `sensor_msgs/msg/Range` carries, so that the sim node's messages and the offline path bin
//! the same number), or +infinity when nothing is within `range_gu` (REP 117). The network gets it
//! discretised into `levels` steps, like the 2D study's omega input: nearer is larger.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::kernel::{Quat, V3};
use crate::lanes::{Lanes, Mask, Real};
use crate::worldmap::{Lines, WorldMap, NEAR_MARGIN_GU, NEAR_MAX};
use crate::ModelError;

/// Number of sensors.
pub const SONAR_COUNT: usize = 9;

/// (azimuth, elevation) of each sensor's ray in the body frame, degrees: azimuth counter-clockwise
/// from the nose seen from above (positive to the left, REP 103), elevation positive up.
pub const SONAR_DIRECTIONS_DEG: [(f64, f64); SONAR_COUNT] =
    [(0.0, 0.0), (30.0, 0.0), (-30.0, 0.0), (60.0, 0.0), (-60.0, 0.0), (90.0, 0.0), (-90.0, 0.0), (0.0, 30.0), (0.0, -30.0)];

/// Sonar settings (part of the scenario settings, `sonar`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SonarSettings {
    /// Farthest distance a sensor reports, GU. Default 150 (a little less than the turn radius at
    /// 1 degree per step, 172 GU: far enough to turn away from a wall met at an angle).
    pub range_gu: f64,
    /// Nearest distance a sensor reports (`min_range` of the Range message), GU. Default 0.
    pub min_range_gu: f64,
    /// Levels of the network input: a reading r within range gives `(levels - floor(r * levels /
    /// range)) / levels` (1 = touching, 1/levels near the far end), nothing within range 0. Default 3.
    pub levels: u32,
    /// Full cone angle published as `field_of_view`, degrees (the reading itself is the axis ray's).
    /// Default 15.
    pub field_of_view_deg: f64,
}

impl Default for SonarSettings {
    fn default() -> Self {
        SonarSettings { range_gu: 150.0, min_range_gu: 0.0, levels: 3, field_of_view_deg: 15.0 }
    }
}

impl SonarSettings {
    pub fn validate(&self) -> Result<(), ModelError> {
        if !(self.range_gu.is_finite() && self.range_gu > 0.0) {
            return Err(ModelError::setting("sonar.range_gu", format!("expected a finite number > 0, got {}", self.range_gu)));
        }
        if !(self.min_range_gu.is_finite() && (0.0..self.range_gu).contains(&self.min_range_gu)) {
            return Err(ModelError::setting("sonar.min_range_gu", format!("expected 0 <= min_range_gu < range_gu, got {}", self.min_range_gu)));
        }
        if !(1..=100).contains(&self.levels) {
            return Err(ModelError::setting("sonar.levels", format!("expected 1..=100, got {}", self.levels)));
        }
        if !(self.field_of_view_deg.is_finite() && self.field_of_view_deg > 0.0 && self.field_of_view_deg < 180.0) {
            return Err(ModelError::setting("sonar.field_of_view_deg", format!("expected 0 < degrees < 180, got {}", self.field_of_view_deg)));
        }
        Ok(())
    }

    /// The network input of a reading (see `levels`), one per lane: a reading as the Range
    /// message carries it (`f32`), widened.
    #[inline(always)]
    pub fn level<R: Real>(&self, reading: R) -> R {
        let (levels, range) = (R::splat(self.levels as f64), R::splat(self.range_gu));
        let bin = (reading * levels / range).floor();
        let bin = R::select(bin.gt(levels - R::splat(1.0)), levels - R::splat(1.0), bin);
        // NaN and beyond range: nothing sensed.
        R::select(reading.le(range), (levels - bin) / levels, R::splat(0.0))
    }

    /// [`SonarSettings::level`] of the nine readings side by side.
    #[inline(always)]
    pub fn levels(&self, readings: &[f32; SONAR_COUNT]) -> [f64; SONAR_COUNT] {
        self.level(Lanes(readings.map(f64::from))).0
    }
}

/// [`SonarSettings::levels`] as a step function found once per setting: the readings where the
/// level drops, and the level from each on. The batched path bins nine readings with a few
/// comparisons where the rule itself takes a division, a floor and another division per reading.
/// It holds no rule of its own: every threshold and level is found by asking
/// [`SonarSettings::level`] (a reading's level never rises with the reading), and a reading below 0
/// or NaN, which no cast gives, is binned by the rule itself.
#[derive(Debug, Clone)]
pub struct LevelSteps {
    settings: SonarSettings,
    /// `from[j]`: the least reading whose level is `level[j]`; `from[0]` = 0.
    from: Vec<f32>,
    level: Vec<f64>,
}

impl LevelSteps {
    pub fn new(settings: &SonarSettings) -> LevelSteps {
        let of = |r: f32| settings.level(f64::from(r));
        let (mut from, mut level) = (vec![0.0f32], vec![of(0.0)]);
        let (mut start, mut now) = (0.0f32, of(0.0));
        while now != 0.0 {
            // The least reading above `start` with a level below `now` (+inf has level 0): a
            // search over the bits of non-negative f32s, which order as the numbers do.
            let (mut lo, mut hi) = (start.to_bits(), f32::INFINITY.to_bits());
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if of(f32::from_bits(mid)) < now {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let next = of(f32::from_bits(hi));
            // Settings that `validate` refuses (an infinite or NaN range) may never reach level 0.
            if next.partial_cmp(&now) != Some(std::cmp::Ordering::Less) {
                break;
            }
            (start, now) = (f32::from_bits(hi), next);
            from.push(start);
            level.push(now);
        }
        LevelSteps { settings: *settings, from, level }
    }

    /// [`SonarSettings::levels`], bit for bit.
    #[inline(always)]
    pub fn levels(&self, readings: &[f32; SONAR_COUNT]) -> [f64; SONAR_COUNT] {
        // Below 0 or NaN: by the rule itself.
        if readings.iter().any(|r| r.is_nan() || *r < 0.0) {
            return self.settings.levels(readings);
        }
        let r = Lanes(readings.map(f64::from));
        let mut out = Rays::splat(self.level[0]);
        for (from, level) in self.from.iter().zip(&self.level).skip(1) {
            out = Rays::select(r.ge(Rays::splat(f64::from(*from))), Rays::splat(*level), out);
        }
        out.0
    }
}

/// Unit direction vectors of the sensors in the body frame (FLU), computed once.
pub fn body_directions() -> &'static [DVec3; SONAR_COUNT] {
    static DIRECTIONS: std::sync::OnceLock<[DVec3; SONAR_COUNT]> = std::sync::OnceLock::new();
    DIRECTIONS.get_or_init(|| {
        SONAR_DIRECTIONS_DEG.map(|(az, el)| {
            let (az, el) = (az.to_radians(), el.to_radians());
            DVec3::new(libm::cos(el) * libm::cos(az), libm::cos(el) * libm::sin(az), libm::sin(el))
        })
    })
}

/// What a ray can meet besides buildings: the arena and the teammates.
pub struct Surroundings<'a> {
    pub map: &'a WorldMap,
    /// Arena extent X, Y, Z, GU.
    pub arena: [f64; 3],
    /// Centres of the other flying MAVs, in team order, as two runs: one list of the flying team
    /// serves each of its MAVs, split around it ([`others`]) rather than copied without it.
    pub teammates: [&'a [DVec3]; 2],
    /// Radius of a teammate's bounding sphere, GU.
    pub teammate_radius_gu: f64,
}

impl Surroundings<'_> {
    /// The other flying MAVs' centres, in team order (both runs of `teammates`).
    #[inline(always)]
    pub fn mates(&self) -> impl Iterator<Item = &DVec3> + Clone + '_ {
        self.teammates.iter().flat_map(|run| run.iter())
    }
}

/// The flying team's centres but the `me`-th, in order: those before it and those after it.
#[inline(always)]
pub fn others(team: &[DVec3], me: usize) -> [&[DVec3]; 2] {
    [&team[..me], &team[me + 1..]]
}

/// The nine rays side by side: one lane per sensor.
type Rays = Lanes<SONAR_COUNT>;

/// The buildings a MAV's casts test ([`near_buildings`]): `count` of `list`, or `None` for every
/// building (a walk through the grid); and how far the nearest building is.
#[derive(Clone, Copy, Default)]
pub struct NearBuildings {
    list: [u32; NEAR_MAX],
    count: Option<usize>,
    /// No building is nearer than the square root of this, GU^2 (0 when not known).
    clear_squared: f64,
}

impl NearBuildings {
    fn get(&self) -> Option<&[u32]> {
        self.count.map(|n| &self.list[..n])
    }

    /// No building's box is nearer to the position than the square root of this, GU^2 (0 when not
    /// known): the nearest listed one, and at most the range (every one not listed is farther).
    pub fn clear_squared(&self) -> f64 {
        self.clear_squared
    }

    /// [`near_buildings`] in place. The batched path asks for every lane before any cast: each ask
    /// is a short chain of dependent loads, and side by side they overlap; in place, the list is
    /// neither cleared nor copied (it takes a tenth of the urban step otherwise).
    #[inline(always)]
    pub fn find(&mut self, position: DVec3, map: &WorldMap, settings: &SonarSettings) {
        let near = map.near_point(position.to_array(), settings.range_gu, &mut self.list);
        self.clear_squared = near.map_or(0.0, |(_, nearest)| nearest.min(settings.range_gu * settings.range_gu));
        self.count = near.map(|(n, _)| n);
    }
}

/// The buildings that a sonar at `position` can meet within `range_gu` ([`WorldMap::near_point`]).
#[inline(always)]
pub fn near_buildings(position: DVec3, map: &WorldMap, settings: &SonarSettings) -> NearBuildings {
    let mut near = NearBuildings::default();
    near.find(position, map, settings);
    near
}

/// The nine readings of a MAV at `position` with `attitude`, GU (`f32`; +inf: nothing in range).
///
/// What cannot be met within `range_gu` is left out before the casts (exactly: a reading only says
/// what is within range): buildings and teammates farther than that from the MAV, and every cast
/// when nothing is that near, walls and ground included. The nine rays are cast side by side, one
/// lane each ([`Lanes`]: the same IEEE arithmetic per lane as one ray alone).
#[inline(always)]
pub fn readings(position: DVec3, attitude: DQuat, around: &Surroundings, settings: &SonarSettings) -> [f32; SONAR_COUNT] {
    readings_near(position, attitude, around, settings, &near_buildings(position, around.map, settings))
}

/// [`readings`] with the buildings near `position` already found ([`near_buildings`]).
#[inline(always)]
pub fn readings_near(position: DVec3, attitude: DQuat, around: &Surroundings, settings: &SonarSettings, near: &NearBuildings) -> [f32; SONAR_COUNT] {
    let range = settings.range_gu;
    let p = position.to_array();
    let reach = range + NEAR_MARGIN_GU;
    let buildings = near.get();
    let mate_reach = reach + around.teammate_radius_gu;
    let within = |c: &&DVec3| c.distance_squared(position) <= mate_reach * mate_reach;
    let [ax, ay, _] = around.arena;
    let walls = p[0].min(p[1]).min(p[2]).min(ax - p[0]).min(ay - p[1]);
    if walls > reach && buildings.is_some_and(|b| b.is_empty()) && !around.mates().any(|c| within(&c)) {
        return [f32::INFINITY; SONAR_COUNT];
    }
    let mates = around.mates().filter(within);
    let q = Quat::<f64>::from(attitude);
    let q = Quat { x: Rays::splat(q.x), y: Rays::splat(q.y), z: Rays::splat(q.z), w: Rays::splat(q.w) };
    let d = q.rotate(body_rays());
    let t = cast(p, [d.x, d.y, d.z], around, mates, buildings, range);
    let reading = Rays::select(t.lt(Rays::splat(settings.min_range_gu)), Rays::splat(settings.min_range_gu), t);
    Rays::select(t.le(Rays::splat(range)), reading, Rays::splat(f64::INFINITY)).0.map(|t| t as f32)
}

/// The sensors' body directions, one lane each.
fn body_rays() -> V3<Rays> {
    let d = body_directions();
    V3 { x: Lanes(d.map(|v| v.x)), y: Lanes(d.map(|v| v.y)), z: Lanes(d.map(|v| v.z)) }
}

/// `a`, or `b` where it is smaller.
#[inline(always)]
fn min(a: Rays, b: Rays) -> Rays {
    Rays::select(b.lt(a), b, a)
}

/// Distances along the unit rays `d` (one per lane) from `p` to the nearest surface, up to `range`
/// (beyond: > range): the walls, the ground, `mates`, and the `buildings` listed (or, with `None`,
/// every building, by a walk through the grid).
#[inline(always)]
fn cast<'m>(p: [f64; 3], d: [Rays; 3], around: &Surroundings, mates: impl Iterator<Item = &'m DVec3>, buildings: Option<&[u32]>, range: f64) -> Rays {
    let (zero, inf) = (Rays::splat(0.0), Rays::splat(f64::INFINITY));
    let mut best = Rays::splat(range + 1.0);
    let lines = Lines::new(d);
    // Ground and side walls: where a ray leaves the arena's sides or goes below z = 0.
    for k in 0..3 {
        let pk = Rays::splat(p[k]);
        let down = (-pk) * lines.inverse[k];
        let up = if k < 2 { (Rays::splat(around.arena[k]) - pk) * lines.inverse[k] } else { inf };
        let t = Rays::select(d[k].lt(zero), down, Rays::select(d[k].gt(zero), up, inf));
        best = min(best, Rays::select(t.lt(zero), zero, t));
    }
    // Teammates: the nearer intersection with each bounding sphere.
    let r2 = around.teammate_radius_gu * around.teammate_radius_gu;
    for c in mates {
        let o = [p[0] - c.x, p[1] - c.y, p[2] - c.z];
        let b = Rays::splat(o[0]) * d[0] + Rays::splat(o[1]) * d[1] + Rays::splat(o[2]) * d[2];
        let cc = Rays::splat(o[0] * o[0] + o[1] * o[1] + o[2] * o[2] - r2);
        let disc = b * b - cc;
        if !disc.ge(zero).any() {
            // No ray meets this sphere: skip the roots.
            continue;
        }
        let root = disc.sqrt();
        let near = -b - root;
        let t = Rays::select(near.lt(zero), -b + root, near);
        best = Rays::select(disc.ge(zero) & t.ge(zero) & t.lt(best), t, best);
    }
    match buildings {
        Some(list) => {
            let all = around.map.boxes();
            for &i in list {
                let (hit, t) = all[i as usize].entry(p, &lines, best);
                best = Rays::select(hit & t.lt(best), t, best);
            }
            best
        }
        None => {
            // The rays that cannot meet a building skip the walk, found for all nine at once.
            let clear = around.map.passes_clear(p, d, best);
            Lanes(std::array::from_fn(|k| {
                let (b, ray) = (best.0[k], [d[0].0[k], d[1].0[k], d[2].0[k]]);
                if clear.0[k] != 0 {
                    b
                } else {
                    b.min(around.map.walk_ray(p, ray, b))
                }
            }))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight::level_attitude;
    use crate::rng::ModelRng;
    use crate::worldmap::{random_world, Building, Layout, WorldFile};

    fn open(map: &WorldMap) -> Surroundings<'_> {
        Surroundings { map, arena: [1000.0, 750.0, 600.0], teammates: [&[], &[]], teammate_radius_gu: 2.5 }
    }

    #[test]
    fn directions_are_unit_and_fan_out_as_documented() {
        let d = *body_directions();
        for v in d {
            assert!((v.length() - 1.0).abs() < 1e-15);
        }
        assert_eq!(d[0], DVec3::X);
        assert!(d[1].y > 0.0 && d[2].y < 0.0, "+30 is to the left (FLU)");
        assert!((d[5] - DVec3::Y).length() < 1e-15 && (d[6] + DVec3::Y).length() < 1e-15);
        assert!(d[7].z > 0.4 && d[8].z < -0.4);
    }

    #[test]
    fn readings_of_walls_ground_buildings_and_teammates() {
        let s = SonarSettings::default();
        let empty = WorldMap::build(WorldFile::default(), "t".into());
        // Level, nose east (+X), 100 GU from the east wall, 60 GU above ground.
        let (p, q) = (DVec3::new(900.0, 375.0, 60.0), level_attitude(0.0));
        let r = readings(p, q, &open(&empty), &s);
        assert_eq!(r[0], 100.0f32, "east wall ahead");
        assert_eq!(r[8], (100.0 / 30f64.to_radians().cos()) as f32, "30 degrees down: the east wall before the ground");
        let r_mid = readings(DVec3::new(500.0, 375.0, 60.0), q, &open(&empty), &s);
        assert_eq!(r_mid[8], 120.0f32, "ground 60 GU below, 30 degrees down: 120 GU");
        assert_eq!(r[5], f32::INFINITY, "north wall 375 GU away: out of range");
        assert_eq!(r_mid[7], f32::INFINITY, "the open top is not a wall");
        let tower = Building { centre: [450.0, 375.0], size: [20.0, 20.0, 200.0] };
        let map = WorldMap::build(WorldFile { name: String::new(), buildings: vec![tower] }, "t".into());
        let r = readings(DVec3::new(400.0, 375.0, 60.0), q, &open(&map), &s);
        assert_eq!(r[0], 40.0f32, "west face of the tower, 40 GU ahead");
        let mates = [DVec3::new(400.0, 425.0, 60.0)];
        let around = Surroundings { teammates: [&mates, &[]], ..open(&map) };
        let r = readings(DVec3::new(400.0, 375.0, 60.0), q, &around, &s);
        assert_eq!(r[5], 47.5f32, "teammate 50 GU to the left, sphere radius 2.5");
        let levels = [r[0], r[5], 50.0, 99.9, 140.0, 150.0, 150.1, f32::INFINITY, f32::NAN].map(|x| s.level(x as f64));
        assert_eq!(levels, [1.0, 1.0, 2.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 0.0, 0.0, 0.0]);
        assert_eq!(
            s.levels(&[0.0, 49.9, 50.0, 100.0, 150.0, 150.5, f32::INFINITY, f32::NAN, 1e-30]),
            [1.0, 1.0, 2.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 0.0, 0.0, 0.0, 1.0]
        );
    }

    /// The steps bin every reading as the rule does: for every level count and some ranges, every
    /// reading near each step, a sweep of the range, and the odd ones (0, -0, negatives, NaN, inf).
    #[test]
    fn level_steps_equal_the_rule() {
        let mut rng = ModelRng::from_seed(3);
        for range_gu in [f64::INFINITY, f64::NAN] {
            LevelSteps::new(&SonarSettings { range_gu, ..SonarSettings::default() });
            // ends
        }
        for levels in 1..=100 {
            for range_gu in [150.0, 1.0, 33.3, 1000.0 / 7.0, rng.uniform(0.5, 500.0)] {
                let s = SonarSettings { levels, range_gu, ..SonarSettings::default() };
                let steps = LevelSteps::new(&s);
                assert_eq!(steps.from.len(), levels as usize + 1, "{levels} levels and nothing sensed");
                let mut readings: Vec<f32> = vec![0.0, -0.0, -1.0, -1e-30, f32::NAN, f32::INFINITY, f32::MAX, range_gu as f32, f32::MIN_POSITIVE];
                for from in &steps.from {
                    let b = from.to_bits() as i64;
                    readings.extend((b - 3..=b + 3).filter(|b| *b >= 0).map(|b| f32::from_bits(b as u32)));
                }
                readings.extend((0..400).map(|_| rng.uniform(0.0, range_gu * 1.1) as f32));
                for chunk in readings.chunks(SONAR_COUNT) {
                    let mut r = [0.0f32; SONAR_COUNT];
                    r[..chunk.len()].copy_from_slice(chunk);
                    assert_eq!(steps.levels(&r).map(f64::to_bits), s.levels(&r).map(f64::to_bits), "{levels} levels, range {range_gu}: {r:?}");
                }
            }
        }
    }

    /// One ray alone, scalar, against everything: walls and ground, every teammate, every building
    /// by the grid walk.
    fn cast_alone(p: [f64; 3], d: [f64; 3], around: &Surroundings, range: f64) -> f64 {
        let mut best = range + 1.0;
        for k in 0..3 {
            let t = if d[k] < 0.0 {
                -p[k] * (1.0 / d[k])
            } else if d[k] > 0.0 && k < 2 {
                (around.arena[k] - p[k]) * (1.0 / d[k])
            } else {
                continue;
            };
            best = best.min(t.max(0.0));
        }
        let r2 = around.teammate_radius_gu * around.teammate_radius_gu;
        for c in around.mates() {
            let o = [p[0] - c.x, p[1] - c.y, p[2] - c.z];
            let b = o[0] * d[0] + o[1] * d[1] + o[2] * d[2];
            let disc = b * b - (o[0] * o[0] + o[1] * o[1] + o[2] * o[2] - r2);
            if disc >= 0.0 {
                let t = -b - disc.sqrt();
                let t = if t < 0.0 { -b + disc.sqrt() } else { t };
                if t >= 0.0 {
                    best = best.min(t);
                }
            }
        }
        best.min(around.map.ray_distance(p, d, best))
    }

    /// Leaving out what is out of range changes no reading: the readings equal nine casts against
    /// every teammate and, by the grid walk, every building (which equals a scan, below), bit for bit,
    /// in generated worlds, in a dense grid of small boxes (more than NEAR_MAX near a point: the
    /// walk), with crowds of teammates (up to 40, some within reach) and near and on walls and ground.
    #[test]
    fn readings_equal_casts_against_everything() {
        let layout = Layout::corners_only([1000.0, 750.0, 600.0], 135.0);
        let dense = WorldFile {
            name: String::new(),
            buildings: (0..40 * 30)
                .map(|i| Building { centre: [25.0 * (i % 40) as f64 + 12.5, 25.0 * (i / 40) as f64 + 12.5], size: [6.0, 6.0, 40.0 + (i % 7) as f64 * 30.0] })
                .collect(),
        };
        let s = SonarSettings::default();
        let mut rng = ModelRng::from_seed(11);
        let (mut walked, mut listed, mut in_range) = (0, 0, 0);
        for file in [random_world(3, 0.3, layout), random_world(4, 0.1, layout), dense, WorldFile::default()] {
            let map = WorldMap::build(file.clone(), "t".into());
            for _ in 0..4_000 {
                let mut position = DVec3::new(rng.uniform(0.0, 1000.0), rng.uniform(0.0, 750.0), rng.uniform(0.0, 450.0));
                // One in eight on a wall or the ground (faces are inside the arena): rays there
                // start on the face, and a level one runs along it.
                match rng.uniform(0.0, 40.0) as usize {
                    0 => position.x = 0.0,
                    1 => position.x = 1000.0,
                    2 => position.y = 0.0,
                    3 => position.y = 750.0,
                    4 => position.z = 0.0,
                    _ => {}
                }
                let mates: Vec<DVec3> = (0..rng.uniform(0.0, 40.0) as usize)
                    .map(|_| position + DVec3::new(rng.symmetric(200.0), rng.symmetric(200.0), rng.symmetric(100.0)))
                    .collect();
                // One in eight level and nose east: rays parallel to the boxes' faces (zero components).
                let attitude = if rng.uniform(0.0, 8.0) < 1.0 {
                    level_attitude(0.0)
                } else {
                    DQuat::from_euler(glam::EulerRot::ZYX, rng.symmetric(3.2), rng.symmetric(0.6), rng.symmetric(0.6))
                };
                let around = Surroundings { map: &map, arena: layout.arena, teammates: [&mates, &[]], teammate_radius_gu: 2.5 };
                let got = readings(position, attitude, &around, &s);
                let q = Quat::<f64>::from(attitude);
                let expected = body_directions().map(|d| {
                    let w: DVec3 = q.rotate(V3::from(d)).into();
                    let t = cast_alone(position.to_array(), w.to_array(), &around, s.range_gu);
                    if t <= s.range_gu {
                        t as f32
                    } else {
                        f32::INFINITY
                    }
                });
                assert_eq!(got.map(f32::to_bits), expected.map(f32::to_bits), "{position} {attitude} {}", file.buildings.len());
                let mut near = [0u32; NEAR_MAX];
                match map.near_point(position.to_array(), s.range_gu, &mut near) {
                    Some(_) => listed += 1,
                    None => walked += 1,
                }
                in_range += expected.iter().filter(|r| r.is_finite()).count();
            }
        }
        assert!(walked > 1000 && listed > 10_000 && in_range > 50_000, "{walked} {listed} {in_range}");
    }

    /// The grid walk finds what testing every building finds: in a generated world, and in a block
    /// of towers in the middle of the arena seen from all round it and from above, where most rays
    /// pass beside or above every building ([`WorldMap::passes_clear`]) or cross cells above their
    /// tallest building.
    #[test]
    fn grid_walk_agrees_with_a_scan() {
        let layout = Layout::corners_only([1000.0, 750.0, 600.0], 135.0);
        let towers = WorldFile {
            name: String::new(),
            buildings: (0..30 * 20)
                .map(|i| Building { centre: [300.0 + 13.0 * (i % 30) as f64, 250.0 + 13.0 * (i / 30) as f64], size: [5.0, 5.0, 20.0 + (i % 11) as f64 * 17.0] })
                .collect(),
        };
        let mut rng = ModelRng::from_seed(5);
        for (file, min_clear) in [(random_world(3, 0.3, layout), 3_000), (towers, 30_000)] {
            let map = WorldMap::build(file.clone(), "t".into());
            let top = file.buildings.iter().map(|b| b.max()[2]).fold(0.0, f64::max);
            let (mut hits, mut from_above, mut clear) = (0, 0, 0);
            for _ in 0..100_000 {
                let p = [rng.uniform(0.0, 1000.0), rng.uniform(0.0, 750.0), rng.uniform(0.0, 450.0)];
                if file.buildings.iter().any(|b| b.clip(p, [1.0, 0.0, 0.0], 0.0).is_some()) {
                    continue; // inside a building
                }
                let v = DVec3::new(rng.symmetric(1.0), rng.symmetric(1.0), rng.symmetric(0.5) - 0.2).normalize();
                let d = v.to_array();
                // Reaches of every length, so that the cells' clearances are tried near their edge.
                let limit = if rng.uniform(0.0, 2.0) < 1.0 { 150.0 } else { rng.uniform(1.0, 150.0) };
                let scan = file.buildings.iter().filter_map(|b| b.clip(p, d, limit)).fold(f64::INFINITY, f64::min);
                let walk = map.ray_distance(p, d, limit);
                clear += map.passes_clear(p, d, limit) as u32;
                if scan <= limit {
                    hits += 1;
                    from_above += (p[2] > top) as u32;
                    assert_eq!(walk.to_bits(), scan.to_bits(), "{p:?} {d:?}");
                } else {
                    assert!(walk >= limit, "{p:?} {d:?}: {walk}");
                }
            }
            assert!(hits > 3_000 && from_above > 200 && clear > min_clear, "{hits} {from_above} {clear}");
        }
    }
}
