//! Task configuration: every number of `battle.md` as a field with the spec's default.

use serde::{Deserialize, Serialize};
use std::f32::consts::PI;
use std::fmt;

/// The task an episode plays. Fight: the fighter with its bat; Flight: the prey; a registered
/// task: one defined outside the engine (`base::task::TaskDef`, registered by
/// `base::task::register`). Written and read by name (`fight`, `flight`, or the registered
/// task's name, from [`crate::base::task_names`]); its objectives are `Task::objectives`
/// (in `base::task`, beside the registered tasks' definitions).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Task {
    Fight,
    Flight,
    /// The registered task of this index (`base::task::def`).
    Registered(u8),
}

impl Task {
    /// Index used by multitask networks (Fight = 0, Flight = 1, registered tasks from 2 on).
    pub fn index(self) -> usize {
        match self {
            Task::Fight => 0,
            Task::Flight => 1,
            Task::Registered(i) => 2 + i as usize,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Task::Fight => "fight",
            Task::Flight => "flight",
            Task::Registered(i) => crate::base::task_names::name(i),
        }
    }
}

impl std::str::FromStr for Task {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fight" => Ok(Task::Fight),
            "flight" => Ok(Task::Flight),
            other => crate::base::task_names::find(other)
                .map(Task::Registered)
                .ok_or_else(|| {
                    let names: Vec<String> = crate::base::task_names::all()
                        .iter()
                        .map(|n| format!("`{n}`"))
                        .collect();
                    format!("unknown task `{other}`: expected {}", names.join(" or "))
                }),
        }
    }
}

/// As a unit variant of its name: what the derived form wrote for Fight and Flight (`fight` in
/// RON, `"fight"` in JSON), so configurations and checkpoints read the same.
impl Serialize for Task {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_unit_variant("Task", self.index() as u32, self.name())
    }
}

impl<'de> Deserialize<'de> for Task {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Task;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "a task's name")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Task, E> {
                v.parse().map_err(E::custom)
            }
            fn visit_enum<A: serde::de::EnumAccess<'de>>(self, a: A) -> Result<Task, A::Error> {
                use serde::de::{Error, VariantAccess};
                let (Name(name), rest) = a.variant()?;
                rest.unit_variant()?;
                name.parse().map_err(A::Error::custom)
            }
        }
        d.deserialize_enum("Task", &["fight", "flight"], V)
    }
}

/// A variant's name, read as an identifier (RON writes `fight`, not `"fight"`).
struct Name(String);

impl<'de> Deserialize<'de> for Name {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Name;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "a task's name")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Name, E> {
                Ok(Name(v.to_string()))
            }
        }
        d.deserialize_identifier(V)
    }
}

/// An objective: its name, the lowest score it can take, and its goal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveSpec {
    pub name: String,
    pub minimum: f32,
    pub goal: f32,
}

impl ObjectiveSpec {
    pub fn new(name: &str, minimum: f32, goal: f32) -> Self {
        ObjectiveSpec {
            name: name.to_string(),
            minimum,
            goal,
        }
    }
}

/// Goals of the four objectives (battle.md, "Objectives and goals").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Goals {
    pub damage_dealt: f32,
    pub damage_received: f32,
    pub time_alive: f32,
    pub flight_damage_dealt: f32,
}

impl Default for Goals {
    fn default() -> Self {
        Goals {
            damage_dealt: 50.0,
            damage_received: -20.0,
            time_alive: 540.0,
            flight_damage_dealt: 100.0,
        }
    }
}

/// The Battle domain's world, physics, opponents and sensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BattleConfig {
    /// Steps per trial `T`.
    pub steps: u32,
    /// Radius of every agent's disc.
    pub radius: f32,
    /// Monster top speed `v` (u/step); the opponent moves at `level_speed * v`.
    pub monster_speed: f32,
    /// Top turn rate `w` (rad/step) of every agent.
    pub turn_rate: f32,
    /// Health of monsters, fighter and prey.
    pub health: i32,
    /// Damage per hit.
    pub damage: i32,
    /// Steps of knockback after a hit.
    pub knockback_steps: u32,
    /// Backward speed while knocked back (u/step).
    pub knockback_speed: f32,
    /// Distance of the monsters' start slots from the opponent.
    pub spawn_distance: f32,
    /// Bat length `L`.
    pub bat_length: f32,
    /// Phases of one swing (`k = 0..swing_phases-1`, from -pi/2 to +pi/2).
    pub swing_phases: u32,
    /// Length of each of the 5 sensor rays.
    pub ray_length: f32,
    /// Angle between neighbouring rays (rays at 0, +a, -a, +2a, -2a).
    pub ray_spacing: f32,
    /// Margin added on every side of the monsters' box in the Flight escape rule.
    pub escape_margin: f32,
    /// Goals of the objectives.
    pub goals: Goals,
}

impl Default for BattleConfig {
    fn default() -> Self {
        BattleConfig {
            steps: 600,
            radius: 10.0,
            monster_speed: 2.0,
            turn_rate: PI / 12.0,
            health: 50,
            damage: 10,
            knockback_steps: 5,
            knockback_speed: 4.0,
            spawn_distance: 60.0,
            bat_length: 35.0,
            swing_phases: 11,
            ray_length: 40.0,
            ray_spacing: PI / 8.0,
            escape_margin: 20.0,
            goals: Goals::default(),
        }
    }
}

/// A value out of its allowed range, naming the field.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldError {
    pub field: String,
    pub message: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for FieldError {}

impl FieldError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        FieldError {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// A 32-bit float as an error message shows it. A number written beyond ±3.4e38 (say `1e39`)
/// arrives as an infinity, so an infinity is shown with what it may have been written as.
pub fn shown_f32(v: f32) -> String {
    if v.is_infinite() {
        format!("{v} (or a number beyond ±3.4e38, too large for a 32-bit float)")
    } else {
        format!("{v}")
    }
}

/// Checks that a float is finite and within `[lo, hi]`.
pub fn check_range(field: &str, v: f32, lo: f32, hi: f32) -> Result<(), FieldError> {
    if !v.is_finite() || v < lo || v > hi {
        return Err(FieldError::new(
            field,
            format!("{} is out of range: allowed [{lo}, {hi}]", shown_f32(v)),
        ));
    }
    Ok(())
}

/// Checks that an integer is within `[lo, hi]`.
/// (`i128` holds every value of every integer field, so none is shown wrapped.)
pub fn check_int(field: &str, v: i128, lo: i64, hi: i64) -> Result<(), FieldError> {
    if v < lo.into() || v > hi.into() {
        return Err(FieldError::new(
            field,
            format!("{v} is out of range: allowed [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

impl BattleConfig {
    /// Rejects values the physics cannot use, naming the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check_int("steps", self.steps as i128, 1, 1_000_000)?;
        check_range("radius", self.radius, 1e-3, 1e4)?;
        check_range("monster_speed", self.monster_speed, 0.0, 1e4)?;
        check_range("turn_rate", self.turn_rate, 0.0, PI)?;
        check_int("health", self.health as i128, 1, 1_000_000)?;
        check_int("damage", self.damage as i128, 1, 1_000_000)?;
        check_int("knockback_steps", self.knockback_steps as i128, 0, 255)?;
        check_range("knockback_speed", self.knockback_speed, 0.0, 1e4)?;
        check_range("spawn_distance", self.spawn_distance, 0.0, 1e5)?;
        check_range("bat_length", self.bat_length, 0.0, 1e4)?;
        // A swing's phase is kept in a byte (`Swing::phase`, traces): at most 256 phases.
        check_int("swing_phases", self.swing_phases as i128, 2, 256)?;
        check_range("ray_length", self.ray_length, 0.0, 1e4)?;
        check_range("ray_spacing", self.ray_spacing, 0.0, PI / 2.0)?;
        check_range("escape_margin", self.escape_margin, 0.0, 1e5)?;
        for (name, v) in [
            ("goals.damage_dealt", self.goals.damage_dealt),
            ("goals.damage_received", self.goals.damage_received),
            ("goals.time_alive", self.goals.time_alive),
            ("goals.flight_damage_dealt", self.goals.flight_damage_dealt),
        ] {
            check_range(name, v, -1e9, 1e9)?;
        }
        Ok(())
    }

    /// Bat angle of swing phase `k` relative to the fighter's heading.
    #[inline]
    pub fn bat_angle(&self, k: u8) -> f32 {
        self.bat_angles().angle(k)
    }

    /// [`BattleConfig::bat_angle`] with the angle between two phases worked out once: the
    /// per-step kernels' form, with no division for each use (the same bits, by construction).
    #[inline]
    pub fn bat_angles(&self) -> BatAngles {
        BatAngles {
            step: PI / (self.swing_phases - 1) as f32,
        }
    }

    /// Ray angles from the heading, in input order: 0, +a, -a, +2a, -2a.
    #[inline]
    pub fn ray_angles(&self) -> [f32; 5] {
        let a = self.ray_spacing;
        [0.0, a, -a, 2.0 * a, -2.0 * a]
    }
}

/// The bat's angles of a configuration's swing phases ([`BattleConfig::bat_angles`]).
#[derive(Clone, Copy, Debug)]
pub struct BatAngles {
    /// The angle between two successive phases, `pi / (swing_phases - 1)`.
    step: f32,
}

impl BatAngles {
    /// Bat angle of swing phase `k` relative to the fighter's heading.
    #[inline(always)]
    pub fn angle(self, k: u8) -> f32 {
        -PI / 2.0 + k as f32 * self.step
    }
}

/// Checks an opponent level speed (fraction of the monster speed).
pub fn check_level_speed(v: f32) -> Result<(), FieldError> {
    check_range("level_speed", v, 0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule's bat angle, written out: `-pi/2 + k * pi / (swing_phases - 1)`.
    fn rule_bat_angle(swing_phases: u32, k: u8) -> f32 {
        -PI / 2.0 + k as f32 * (PI / (swing_phases - 1) as f32)
    }

    #[test]
    fn tasks_are_written_and_read_by_name_in_ron_and_json() {
        for (task, name) in [(Task::Fight, "fight"), (Task::Flight, "flight")] {
            assert_eq!(ron::to_string(&task).unwrap(), name);
            assert_eq!(ron::from_str::<Task>(name).unwrap(), task);
            assert_eq!(serde_json::to_string(&task).unwrap(), format!("\"{name}\""));
            assert_eq!(
                serde_json::from_str::<Task>(&format!("\"{name}\"")).unwrap(),
                task
            );
            assert_eq!(name.parse::<Task>(), Ok(task));
        }
        let err = ron::from_str::<Task>("fite").unwrap_err().to_string();
        assert!(err.contains("unknown task `fite`"), "{err}");
        assert_eq!(
            "fite".parse::<Task>(),
            Err("unknown task `fite`: expected `fight` or `flight`".to_string())
        );
    }

    #[test]
    fn bat_angles_give_the_bits_of_the_bat_angle_rule_for_every_phase_count_and_phase() {
        for swing_phases in 2..=256u32 {
            let cfg = BattleConfig {
                swing_phases,
                ..BattleConfig::default()
            };
            let angles = cfg.bat_angles();
            for k in 0..swing_phases {
                let k = k as u8;
                let want = rule_bat_angle(swing_phases, k).to_bits();
                assert_eq!(
                    angles.angle(k).to_bits(),
                    want,
                    "{swing_phases} phases, phase {k}"
                );
                assert_eq!(
                    cfg.bat_angle(k).to_bits(),
                    want,
                    "{swing_phases} phases, phase {k}"
                );
            }
        }
    }
}
