//! Scenario settings (arena, target, team, flight, energy) and the seeded placement of one test.
//! Every field has a unit and a default; defaults are the paper's values where the paper gives one
//! (section III, section IV) and our documented choice where it is silent (docs/model.md).

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::flight::level_attitude;
use crate::rng::ModelRng;
use crate::sensors::GrayCode;
use crate::signal::SignalSettings;
use crate::sonar::{SonarSettings, Surroundings};
use crate::target::{FixSettings, TargetSettings};
use crate::worldmap::{Layout, WorldSetting};
use crate::ModelError;

/// The largest length (or speed per step) a scenario may set, GU: a million times the paper's arena.
pub const MAX_LENGTH_GU: f64 = 1e9;

/// Settings of the simulated world. YAML/JSON, unknown fields rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioSettings {
    /// Arena extent along X, GU. Paper: 1000.
    pub arena_x_gu: f64,
    /// Arena extent along Y, GU. Paper: 750.
    pub arena_y_gu: f64,
    /// Arena extent along Z (height), GU. Paper: 600.
    pub arena_z_gu: f64,
    /// Target sphere radius, GU. Paper: 15.
    pub target_radius_gu: f64,
    /// Height of the target centre above the ground, GU. Paper: 15.
    pub target_height_gu: f64,
    /// Side of the central placement area as a fraction of the arena's X and Y extents (centred).
    /// Paper: "a central area", unsized. Default 0.5 (X 250..750, Y 187.5..562.5).
    pub target_area_fraction: f64,
    /// A detonation is a success when its centre is within this distance of the target centre, GU.
    /// Paper: 15.
    pub success_radius_gu: f64,
    /// MAVs per team. Paper: 4 (1 for Fig. 10).
    pub team_size: usize,
    /// Two MAVs collide when their centres come closer than this during a step, GU. Default 5 = the
    /// body length (two bounding spheres of diameter 5 touching; the 3.5 GU wingspan lies inside).
    pub collision_distance_gu: f64,
    /// Distance flown per step along the nose, GU. Paper: 3.
    pub speed_gu_per_step: f64,
    /// Energy at the start of a test, FU. Paper: 1000.
    pub energy_fu: u32,
    /// Energy spent per step of flight, FU. Paper: 1.
    pub move_cost_fu: u32,
    /// Rotation per step for a controller output of 1.0, degrees, at most 90. Paper: 1.
    pub max_turn_deg: f64,
    /// Safety cap on steps per test. Default 1000 (= energy / cost: nobody can fly longer).
    pub max_steps: u32,
    /// Distance of the start corners from the side walls along X and Y, GU. Default 50.
    pub start_inset_gu: f64,
    /// Start height of the first four MAVs, GU. Default 100.
    pub start_height_gu: f64,
    /// Uniform start-position noise along X and Y, +- this many GU. Default 25.
    pub start_noise_xy_gu: f64,
    /// Uniform start-height noise, +- this many GU. Default 10.
    pub start_noise_z_gu: f64,
    /// Teams of more than 4: MAV i starts at corner i mod 4, `(i / 4) * this` GU above the first
    /// layer. Default 30 (more than twice the z noise plus the collision distance).
    pub start_layer_spacing_gu: f64,
    /// Reading of Table II. Default `paper_table`.
    pub gray_code: GrayCode,
    /// Beyond the paper (section VI.A): the buildings. `empty` (default, the paper's arena), a world
    /// file's path (relative to the settings file naming it), `random:SEED` or
    /// `random:SEED:DENSITY` (a generated world), or a world file's fields inline. Recorded inline.
    #[serde(skip_serializing_if = "WorldSetting::is_empty_arena")]
    pub world: WorldSetting,
    /// The target is placed where no building footprint is closer than this to its centre, GU
    /// (target draws are repeated until one is). Default 30 (the target's radius plus the success
    /// radius). No effect in the empty arena.
    #[serde(skip_serializing_if = "is_default_clearance")]
    pub target_clearance_gu: f64,
    /// Beyond the paper: a generated world (`random:SEED`, `ga.generated_worlds`) keeps a runway
    /// clear ahead of every start: no building footprint within `start_noise_xy_gu` + 30 GU (along
    /// x and y) of the ground segment this long, GU, from the start corner's nominal position
    /// towards the arena centre (where MAVs start heading). So a MAV can fly straight while its
    /// sonars look ahead, and turn before the first building. Default: the turn radius at full yaw,
    /// `speed_gu_per_step` / `max_turn_deg` in radians (172 GU at the defaults). 0 gives the
    /// generated worlds of before 2026-12-19. No effect on world files.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub generated_start_runway_gu: Option<f64>,
    /// Beyond the paper (section VI.A, Fig. 9): the nine range sensors ([`crate::sonar`]); read by
    /// the `perceptron-sonar-9` architecture and published by the sim node. Defaults there.
    #[serde(skip_serializing_if = "is_default_sonar")]
    pub sonar: SonarSettings,
    /// Beyond the paper (the 2D study's four tasks): what the target does and what neutralises it
    /// ([`crate::target`]). Default: the paper's static target, one hit.
    #[serde(skip_serializing_if = "TargetSettings::is_default")]
    pub target: TargetSettings,
    /// Beyond the paper: the satellite fix the MAVs fly ([`crate::target::Fix`]). Default: the truth,
    /// every step.
    #[serde(skip_serializing_if = "FixSettings::is_exact")]
    pub fix: FixSettings,
    /// Beyond the paper (section VI.C): how teammates hear each other's signals
    /// ([`crate::signal`]); read only by the signalling architectures. Defaults there.
    #[serde(skip_serializing_if = "SignalSettings::is_default")]
    pub signals: SignalSettings,
}

fn is_default_sonar(s: &SonarSettings) -> bool {
    *s == SonarSettings::default()
}

/// Default of [`ScenarioSettings::target_clearance_gu`].
pub const DEFAULT_TARGET_CLEARANCE_GU: f64 = 30.0;

fn is_default_clearance(v: &f64) -> bool {
    *v == DEFAULT_TARGET_CLEARANCE_GU
}

/// Most target draws per test before the last one is taken as it is (validation makes sure at least
/// 1% of the target area is open ground, so 10 000 draws all failing has a chance below 1e-43).
pub const MAX_TARGET_DRAWS: u32 = 10_000;

impl Default for ScenarioSettings {
    fn default() -> Self {
        ScenarioSettings {
            arena_x_gu: 1000.0,
            arena_y_gu: 750.0,
            arena_z_gu: 600.0,
            target_radius_gu: 15.0,
            target_height_gu: 15.0,
            target_area_fraction: 0.5,
            success_radius_gu: 15.0,
            team_size: 4,
            collision_distance_gu: 5.0,
            speed_gu_per_step: 3.0,
            energy_fu: 1000,
            move_cost_fu: 1,
            max_turn_deg: 1.0,
            max_steps: 1000,
            start_inset_gu: 50.0,
            start_height_gu: 100.0,
            start_noise_xy_gu: 25.0,
            start_noise_z_gu: 10.0,
            start_layer_spacing_gu: 30.0,
            gray_code: GrayCode::PaperTable,
            world: WorldSetting::default(),
            target_clearance_gu: DEFAULT_TARGET_CLEARANCE_GU,
            generated_start_runway_gu: None,
            sonar: SonarSettings::default(),
            target: TargetSettings::default(),
            fix: FixSettings::default(),
            signals: SignalSettings::default(),
        }
    }
}

/// Largest `max_turn_deg`: the model's rotation sine/cosine ([`crate::kernel::sincos_quarter_turn`])
/// serves half-angles up to pi/4.
pub const MAX_TURN_LIMIT_DEG: f64 = 90.0;

/// Initial pose of one MAV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartPose {
    pub position: DVec3,
    pub attitude: DQuat,
}

/// One test's random draw: target centre and every MAV's start pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub seed: u64,
    pub target: DVec3,
    pub starts: Vec<StartPose>,
}

impl ScenarioSettings {
    /// Whether a satellite fix at `p` (GU, map frame) can be one of this scenario's: inside the
    /// arena, widened horizontally by ten standard deviations of the fix's noise (a Gaussian draw
    /// made from two f64 uniforms lies within 8.6 of them). No tracker of this scenario sends a fix
    /// outside, so the controllers refuse one (docs/reliability.md, "A hostile network").
    pub fn fix_is_plausible(&self, p: [f64; 3]) -> bool {
        let margin = 10.0 * self.fix.noise_std_gu;
        let within = |v: f64, hi: f64, m: f64| v.is_finite() && (-m..=hi + m).contains(&v);
        within(p[0], self.arena_x_gu, margin) && within(p[1], self.arena_y_gu, margin) && within(p[2], self.arena_z_gu, 0.0)
    }

    /// Check ranges; the error names the field and what was expected. Lengths are bounded by
    /// [`MAX_LENGTH_GU`] so that positions, distances and fitness stay well inside f64's range.
    pub fn validate(&self) -> Result<(), ModelError> {
        if self.max_turn_deg.is_nan() || self.max_turn_deg > MAX_TURN_LIMIT_DEG {
            return Err(ModelError::setting("max_turn_deg", format!("expected at most {MAX_TURN_LIMIT_DEG} degrees per step, got {}", self.max_turn_deg)));
        }
        let positive = [
            ("arena_x_gu", self.arena_x_gu),
            ("arena_y_gu", self.arena_y_gu),
            ("arena_z_gu", self.arena_z_gu),
            ("speed_gu_per_step", self.speed_gu_per_step),
            ("max_turn_deg", self.max_turn_deg),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0 && v <= MAX_LENGTH_GU) {
                return Err(ModelError::setting(field, format!("expected a number > 0 and <= {MAX_LENGTH_GU:e}, got {v}")));
            }
        }
        let non_negative = [
            ("target_radius_gu", self.target_radius_gu),
            ("target_height_gu", self.target_height_gu),
            ("success_radius_gu", self.success_radius_gu),
            ("collision_distance_gu", self.collision_distance_gu),
            ("start_inset_gu", self.start_inset_gu),
            ("start_height_gu", self.start_height_gu),
            ("start_noise_xy_gu", self.start_noise_xy_gu),
            ("start_noise_z_gu", self.start_noise_z_gu),
            ("start_layer_spacing_gu", self.start_layer_spacing_gu),
            ("target_clearance_gu", self.target_clearance_gu),
            ("generated_start_runway_gu", self.generated_start_runway_gu.unwrap_or(0.0)),
        ];
        for (field, v) in non_negative {
            if !(v.is_finite() && (0.0..=MAX_LENGTH_GU).contains(&v)) {
                return Err(ModelError::setting(field, format!("expected 0..={MAX_LENGTH_GU:e}, got {v}")));
            }
        }
        if !(0.0..=1.0).contains(&self.target_area_fraction) {
            return Err(ModelError::setting("target_area_fraction", format!("expected 0..=1, got {}", self.target_area_fraction)));
        }
        if self.team_size == 0 || self.team_size > MAX_TEAM_SIZE {
            return Err(ModelError::setting("team_size", format!("expected 1..={MAX_TEAM_SIZE}, got {}", self.team_size)));
        }
        if self.energy_fu == 0 || self.max_steps == 0 {
            return Err(ModelError::setting("energy_fu/max_steps", "expected both > 0".into()));
        }
        if self.target_height_gu > self.arena_z_gu {
            return Err(ModelError::setting("target_height_gu", format!("expected <= arena_z_gu ({})", self.arena_z_gu)));
        }
        let top_layer = self.start_height_gu + self.start_noise_z_gu + ((self.team_size - 1) / 4) as f64 * self.start_layer_spacing_gu;
        if self.start_height_gu - self.start_noise_z_gu <= 0.0 || top_layer >= self.arena_z_gu {
            return Err(ModelError::setting(
                "start_height_gu",
                format!("start heights must lie strictly inside 0..{} GU, got up to {top_layer}", self.arena_z_gu),
            ));
        }
        let margin = self.start_inset_gu - self.start_noise_xy_gu;
        if margin <= 0.0 || 2.0 * self.start_inset_gu >= self.arena_x_gu.min(self.arena_y_gu) {
            return Err(ModelError::setting("start_inset_gu", "expected start_noise_xy_gu < start_inset_gu < half the arena's smaller side".into()));
        }
        self.sonar.validate()?;
        self.target.validate(self.speed_gu_per_step, self.team_size)?;
        if self.target.behaviour.moves() && self.target_radius_gu * 2.0 >= self.arena_x_gu.min(self.arena_y_gu) {
            return Err(ModelError::setting("target_radius_gu", "a moving target must fit the arena".into()));
        }
        self.fix.validate()?;
        self.signals.validate()?;
        self.validate_world()
    }

    /// The world fits the arena, no building stands in a start area, and the target area has open
    /// ground; errors name the world's origin and the building.
    fn validate_world(&self) -> Result<(), ModelError> {
        let map = match &self.world {
            WorldSetting::Unresolved(name) => {
                return Err(ModelError::setting("world", format!("{name:?} was not read (settings loaded from a file resolve it)")));
            }
            WorldSetting::Resolved(map) => map,
        };
        if map.is_empty() {
            return Ok(());
        }
        let fail = |m: String| Err(ModelError::setting("world", format!("{}: {m}", map.origin())));
        if let Err(m) = map.check(self.arena_extent()) {
            return fail(m);
        }
        for (i, (lo, hi)) in self.start_areas().into_iter().enumerate() {
            if let Some(j) = map.buildings().iter().position(|b| b.overlaps(lo, hi)) {
                return fail(format!(
                    "buildings[{j}] stands in the start area of MAV {i} (x {}..{}, y {}..{}, z {}..{})",
                    lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]
                ));
            }
        }
        let ((x0, x1), (y0, y1)) = self.target_area();
        let samples = 50;
        let mut open = 0;
        for i in 0..samples {
            for j in 0..samples {
                let x = x0 + (x1 - x0) * (i as f64 + 0.5) / samples as f64;
                let y = y0 + (y1 - y0) * (j as f64 + 0.5) / samples as f64;
                open += self.open_ground(x, y) as u32;
            }
        }
        if open * 100 < samples * samples {
            return fail(format!(
                "less than 1% of the target area (x {x0}..{x1}, y {y0}..{y1}) is open ground {} GU from every building ({open} of {} sample points)",
                self.target_clearance_gu,
                samples * samples
            ));
        }
        Ok(())
    }

    /// The box each start corner's MAVs can start in (all layers), (low corner, high corner).
    fn start_areas(&self) -> Vec<([f64; 3], [f64; 3])> {
        (0..self.team_size.min(4))
            .map(|i| {
                let (cx, cy) = self.corners()[i];
                let layers = ((self.team_size - 1 - i) / 4) as f64 * self.start_layer_spacing_gu;
                let (nxy, nz) = (self.start_noise_xy_gu, self.start_noise_z_gu);
                ([cx - nxy, cy - nxy, self.start_height_gu - nz], [cx + nxy, cy + nxy, self.start_height_gu + layers + nz])
            })
            .collect()
    }

    /// Can the target's centre stand at (x, y): no building footprint within the clearance?
    fn open_ground(&self, x: f64, y: f64) -> bool {
        self.world.map().nearest_footprint(x, y, self.target_clearance_gu).is_none()
    }

    /// The central placement area of the target, ((x0, x1), (y0, y1)).
    fn target_area(&self) -> ((f64, f64), (f64, f64)) {
        let half_x = self.arena_x_gu * self.target_area_fraction / 2.0;
        let half_y = self.arena_y_gu * self.target_area_fraction / 2.0;
        let centre = self.arena_centre();
        ((centre.x - half_x, centre.x + half_x), (centre.y - half_y, centre.y + half_y))
    }

    /// Start corners (x, y) of MAVs 0..3 (and every fourth after them).
    fn corners(&self) -> [(f64, f64); 4] {
        [
            (self.start_inset_gu, self.start_inset_gu),
            (self.arena_x_gu - self.start_inset_gu, self.start_inset_gu),
            (self.arena_x_gu - self.start_inset_gu, self.arena_y_gu - self.start_inset_gu),
            (self.start_inset_gu, self.arena_y_gu - self.start_inset_gu),
        ]
    }

    /// What a generated world keeps clear: the start corners within inset + noise + 60 GU, and a
    /// runway of [`Self::generated_start_runway`] ahead of each start.
    pub fn world_layout(&self) -> Layout {
        let centre = self.arena_centre();
        // Never longer than the arena's diagonal (a MAV that cannot turn would ask for infinity).
        let length = self.generated_start_runway().min(self.arena_x_gu.hypot(self.arena_y_gu));
        let runways = self.corners().map(|(x, y)| {
            let (dx, dy) = (centre.x - x, centre.y - y);
            let scale = length / dx.hypot(dy).max(1e-9);
            ([x, y], [x + dx * scale, y + dy * scale])
        });
        Layout {
            arena: self.arena_extent(),
            start_clear_gu: self.start_inset_gu + self.start_noise_xy_gu + 60.0,
            runways,
            runway_clear_gu: self.start_noise_xy_gu + crate::worldmap::STREET_GU,
        }
    }

    /// The runway a generated world keeps clear ahead of each start, GU:
    /// [`Self::generated_start_runway_gu`], or else the turn radius at full yaw.
    pub fn generated_start_runway(&self) -> f64 {
        self.generated_start_runway_gu.unwrap_or_else(|| self.speed_gu_per_step / self.max_turn_deg.to_radians())
    }

    /// What a sonar ray can meet besides buildings: this arena, and these teammates' bounding spheres
    /// (diameter `collision_distance_gu`; [`crate::sonar::others`]).
    pub fn surroundings<'a>(&'a self, teammates: [&'a [glam::DVec3]; 2]) -> Surroundings<'a> {
        Surroundings { map: self.world.map(), arena: self.arena_extent(), teammates, teammate_radius_gu: self.collision_distance_gu / 2.0 }
    }

    /// Read a named world (a path relative to `base`, or a generated one).
    pub fn resolve_world(&mut self, base: &std::path::Path) -> Result<(), ModelError> {
        let layout = self.world_layout();
        self.world.resolve(base, layout)
    }

    /// Centre of the arena volume.
    pub fn arena_centre(&self) -> DVec3 {
        DVec3::new(self.arena_x_gu / 2.0, self.arena_y_gu / 2.0, self.arena_z_gu / 2.0)
    }

    /// The arena box's extent along X, Y, Z, GU (the box is [0, x] x [0, y] x [0, z]).
    pub fn arena_extent(&self) -> [f64; 3] {
        [self.arena_x_gu, self.arena_y_gu, self.arena_z_gu]
    }

    /// Is `p` inside the arena box (faces included)?
    pub fn inside_arena(&self, p: DVec3) -> bool {
        crate::kernel::inside_box(p.into(), self.arena_extent())
    }

    /// The scenario of one test, a pure function of the settings and the seed. Draw order: target x,
    /// target y (again while they fall within `target_clearance_gu` of a building), then per MAV x,
    /// y, z noise.
    pub fn scenario(&self, seed: u64) -> Scenario {
        let mut rng = ModelRng::from_seed(seed);
        let ((x0, x1), (y0, y1)) = self.target_area();
        let centre = self.arena_centre();
        // In open ground: redrawn while a building is within the clearance (never in the empty arena).
        let mut target = DVec3::ZERO;
        for _ in 0..MAX_TARGET_DRAWS {
            target = DVec3::new(rng.uniform(x0, x1), rng.uniform(y0, y1), self.target_height_gu);
            if self.open_ground(target.x, target.y) {
                break;
            }
        }
        let corners = self.corners();
        let starts = (0..self.team_size)
            .map(|i| {
                let (cx, cy) = corners[i % 4];
                let layer = (i / 4) as f64 * self.start_layer_spacing_gu;
                let position = DVec3::new(
                    cx + rng.symmetric(self.start_noise_xy_gu),
                    cy + rng.symmetric(self.start_noise_xy_gu),
                    self.start_height_gu + layer + rng.symmetric(self.start_noise_z_gu),
                );
                // Level, nose at the arena centre's ground projection.
                let heading = libm::atan2(centre.y - position.y, centre.x - position.x);
                StartPose { position, attitude: level_attitude(heading) }
            })
            .collect();
        Scenario { seed, target, starts }
    }
}

/// The largest team any path flies (settings, the sim node, a controller container).
pub const MAX_TEAM_SIZE: usize = 256;

/// Top-level keys of an evolution config (mav-evolve's file; its `scenario` section is the settings).
pub const EVOLUTION_CONFIG_KEYS: [&str; 3] = ["scenario", "fitness", "ga"];

/// Is this YAML text an evolution config (any top-level key of one), rather than scenario settings?
pub fn is_evolution_config(text: &str, path: &std::path::Path) -> Result<bool, ModelError> {
    let value: serde_yaml::Value = crate::parse_yaml(text, path)?;
    Ok(value.as_mapping().is_some_and(|m| m.keys().any(|k| k.as_str().is_some_and(|k| EVOLUTION_CONFIG_KEYS.contains(&k)))))
}

/// The scenario settings of a file that is either a scenario settings file or a whole evolution
/// config (its `scenario` section), for every binary: parsed (unknown fields refused, at the top
/// level too), its world read relative to the file's folder, validated. An evolution config is
/// validated whole ([`crate::EvolutionConfig::load`]: its `fitness` and `ga` sections too), so that
/// no binary flies a config `mav-evolve evolve` refuses. Errors name the file and the field.
pub fn load_settings(path: &std::path::Path) -> Result<ScenarioSettings, ModelError> {
    settings_from_text(&crate::read_text(path)?, path)
}

/// [`load_settings`] of a file's text; `path` names it in errors and locates a world file.
pub fn settings_from_text(text: &str, path: &std::path::Path) -> Result<ScenarioSettings, ModelError> {
    Ok(config_from_text(text, path)?.scenario)
}

/// The whole run a file describes, for tools that also score (fitness) or build networks
/// (architecture): an evolution config as it is, or scenario settings as the `scenario` of the
/// default config (the paper's fitness and network). The same parsing and validation as
/// [`load_settings`].
pub fn load_config(path: &std::path::Path) -> Result<crate::EvolutionConfig, ModelError> {
    config_from_text(&crate::read_text(path)?, path)
}

/// [`load_config`] of a file's text.
pub fn config_from_text(text: &str, path: &std::path::Path) -> Result<crate::EvolutionConfig, ModelError> {
    if is_evolution_config(text, path)? {
        return crate::EvolutionConfig::from_text(text, path);
    }
    let mut settings: ScenarioSettings = crate::parse_yaml(text, path)?;
    let in_file = |e: ModelError| ModelError::Parse { path: path.to_owned(), field: "(settings)".into(), message: e.to_string() };
    settings.resolve_world(path.parent().unwrap_or(std::path::Path::new("."))).map_err(in_file)?;
    settings.validate().map_err(in_file)?;
    Ok(crate::EvolutionConfig { scenario: settings, ..Default::default() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight::{body_axes, horizontal_angle_deg};

    #[test]
    fn scenario_is_a_function_of_the_seed() {
        let s = ScenarioSettings::default();
        assert_eq!(s.scenario(7), s.scenario(7));
        assert_ne!(s.scenario(7).target, s.scenario(8).target);
    }

    #[test]
    fn placements_respect_the_settings() {
        let s = ScenarioSettings { team_size: 9, ..Default::default() };
        s.validate().unwrap();
        for seed in 0..200 {
            let sc = s.scenario(seed);
            assert!((250.0..750.0).contains(&sc.target.x) && (187.5..562.5).contains(&sc.target.y));
            assert_eq!(sc.target.z, 15.0);
            for (i, st) in sc.starts.iter().enumerate() {
                assert!(s.inside_arena(st.position));
                let near_left = st.position.x < 500.0;
                assert_eq!(near_left, matches!(i % 4, 0 | 3), "MAV {i} corner");
                let (f, _, _) = body_axes(st.attitude);
                assert!(f.z.abs() < 1e-12, "level start");
                let to_centre = horizontal_angle_deg(f, st.position, s.arena_centre());
                assert!(!(1e-9..=360.0 - 1e-9).contains(&to_centre), "facing the centre: {to_centre}");
            }
        }
    }

    #[test]
    fn generated_worlds_leave_a_runway_ahead_of_every_start() {
        // How close (along x and y) any footprint comes to the runways of the defaults: from each
        // nominal start, 172 GU towards the centre (50, 50) -> (500, 375) and its mirror images.
        let turn_radius = 3.0 / 1f64.to_radians();
        let nearest = |runway: Option<f64>, seed: u64| {
            let mut s = ScenarioSettings { world: WorldSetting::Unresolved(format!("random:{seed}")), generated_start_runway_gu: runway, ..Default::default() };
            s.resolve_world(std::path::Path::new(".")).unwrap();
            s.validate().unwrap();
            let map = s.world.map();
            assert!(map.buildings().len() > 10, "a city, not an empty arena");
            let (c, (x0, y0)) = (s.arena_centre(), (50.0, 50.0));
            let along = [c.x - x0, c.y - y0].map(|d| d / (c.x - x0).hypot(c.y - y0) * turn_radius);
            let mut nearest = f64::INFINITY;
            for b in map.buildings() {
                for k in 0..=200 {
                    let t = k as f64 / 200.0;
                    for (x, y) in [(x0, y0), (1000.0 - x0, y0), (1000.0 - x0, 750.0 - y0), (x0, 750.0 - y0)] {
                        let (sx, sy) = (if x < 500.0 { 1.0 } else { -1.0 }, if y < 375.0 { 1.0 } else { -1.0 });
                        let (px, py) = (x + sx * t * along[0], y + sy * t * along[1]);
                        let dx = (px - b.centre[0]).abs() - b.size[0] / 2.0;
                        let dy = (py - b.centre[1]).abs() - b.size[1] / 2.0;
                        nearest = nearest.min(dx.max(dy));
                    }
                }
            }
            nearest
        };
        assert!((ScenarioSettings::default().generated_start_runway() - turn_radius).abs() < 1e-12);
        let (new, old): (Vec<f64>, Vec<f64>) = (0..20).map(|seed| (nearest(None, seed), nearest(Some(0.0), seed))).unzip();
        assert!(new.iter().all(|&d| d >= 55.0 - 1e-9), "footprints stay 25 + 30 GU off the runways: {new:?}");
        assert!(old.iter().any(|&d| d < 55.0), "runway 0 gives the old worlds back, with buildings in the way: {old:?}");
        let bad = ScenarioSettings { generated_start_runway_gu: Some(-1.0), ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("generated_start_runway_gu"));
        let stiff = ScenarioSettings { world: WorldSetting::Unresolved("random:3".into()), max_turn_deg: 0.0, ..Default::default() };
        stiff.world_layout().runways.iter().flat_map(|(p, q)| p.iter().chain(q)).for_each(|v| assert!(v.is_finite()));
    }

    #[test]
    fn validation_names_the_field() {
        let bad = ScenarioSettings { team_size: 0, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("team_size"));
        let bad = ScenarioSettings { speed_gu_per_step: f64::NAN, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("speed_gu_per_step"));
        let bad = ScenarioSettings { max_turn_deg: 90.5, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("max_turn_deg"));
        assert!(ScenarioSettings { max_turn_deg: 90.0, ..Default::default() }.validate().is_ok());
        let bad = ScenarioSettings { arena_x_gu: 1e300, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("arena_x_gu"), "absurd lengths are refused");
        let bad = ScenarioSettings { collision_distance_gu: 1e300, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("collision_distance_gu"));
    }
}

#[cfg(test)]
mod plausible_fix_tests {
    use super::*;

    #[test]
    fn a_fix_outside_the_arena_is_implausible_but_noise_is_allowed() {
        let mut s = ScenarioSettings::default();
        assert!(s.fix_is_plausible([500.0, 375.0, 15.0]));
        assert!(s.fix_is_plausible([0.0, s.arena_y_gu, 0.0]), "the arena's edges are inside");
        assert!(!s.fix_is_plausible([1e308, 375.0, 15.0]));
        assert!(!s.fix_is_plausible([-1.0, 375.0, 15.0]));
        assert!(!s.fix_is_plausible([500.0, 375.0, s.arena_z_gu + 1.0]));
        assert!(!s.fix_is_plausible([f64::NAN, 375.0, 15.0]));
        s.fix.noise_std_gu = 5.0;
        assert!(s.fix_is_plausible([-49.0, 375.0, 15.0]), "within ten noise deviations of the arena");
        assert!(!s.fix_is_plausible([-51.0, 375.0, 15.0]));
    }
}
