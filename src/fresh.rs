//! The fresh check (experiments.md, "What a run records"): genomes played on episodes no
//! training trial used, per objective the fresh mean beside the recorded one, with a 95%
//! confidence interval and whether the fresh mean meets the goal.
//!
//! A recorded mean is the mean of the scores selection kept, and selection keeps the genomes
//! whose trials were lucky; a fresh mean is what the same genomes do on new episodes. A success
//! whose fresh means miss its goals by far is a defect of the method, not a result.

use crate::config::{RunConfig, Teams};
use crate::evaluate::{Execution, evaluate_seeded};
use crate::genome::Genome;
use crate::seeds::TrialSeeds;
use mmevo_systems::FieldError;
use serde::{Deserialize, Serialize};

pub use crate::config::DEFAULT_FRESH_EPISODES;

/// One objective's fresh check.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveCheck {
    pub name: String,
    pub goal: f64,
    /// The mean of the scores the genomes were recorded with (absent for a genome checked on
    /// its own).
    pub recorded_mean: Option<f64>,
    /// The recorded mean meets the goal: what the run claims.
    pub recorded_meets_goal: Option<bool>,
    pub fresh_mean: f64,
    /// The 95% confidence interval of the fresh mean: `[low, high]`.
    pub fresh_ci95: [f64; 2],
    pub fresh_meets_goal: bool,
}

/// A fresh check of a set of genomes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FreshCheck {
    /// The opponent's speed played.
    pub speed: f32,
    /// Evaluations per genome (each is one trial of every task).
    pub episodes_each: usize,
    /// Episodes played in all.
    pub episodes: usize,
    /// How the genomes were teamed: as in training (`homogeneous`: a genome fills all four
    /// slots; `heterogeneous`, `subpopulations`: random teams of four drawn from them).
    pub teams: Teams,
    pub objectives: Vec<ObjectiveCheck>,
}

impl FreshCheck {
    /// The objectives whose recorded mean meets the goal but whose fresh mean does not.
    pub fn unheld_claims(&self) -> Vec<&str> {
        self.objectives
            .iter()
            .filter(|o| o.recorded_meets_goal == Some(true) && !o.fresh_meets_goal)
            .map(|o| o.name.as_str())
            .collect()
    }
}

/// Plays `genomes` on `episodes` fresh evaluations each at `speed`, teamed as `cfg` teams them
/// in training, with the generators of `TrialSeeds::fresh(seed, generation)`; `recorded` are
/// the genomes' recorded scores (task objectives first), if any, and `goals` the goal of each
/// task objective.
///
/// The 95% interval treats the genomes as fixed and the episodes (and, for random teams, the
/// teams) as the noise: homogeneous, each genome's trials are independent, so the variance of
/// the mean is `sum_i s_i^2 / k / n^2` (`s_i` the spread of genome `i`'s `k` trials) on
/// `n (k - 1)` degrees of freedom; with random teams every team is an independent draw and the
/// mean is the mean of the teams' credits, so its variance is `s^2 / E` over the `E` teams, on
/// `E - 1` degrees of freedom. The half-width is Student's t quantile times the standard error.
#[allow(clippy::too_many_arguments)]
pub fn fresh_check(
    cfg: &RunConfig,
    genomes: &[&Genome],
    recorded: Option<&[Vec<f64>]>,
    goals: &[f64],
    speed: f32,
    seed: u64,
    generation: u32,
    episodes: usize,
    exec: impl Into<Execution>,
) -> Result<FreshCheck, FieldError> {
    if episodes == 0 {
        return Err(FieldError::new(
            "episodes",
            "0 fresh episodes check nothing: give at least 1",
        ));
    }
    if genomes.is_empty() {
        return Err(FieldError::new("genomes", "no genome to check"));
    }
    let mut c = cfg.clone();
    c.evaluations = episodes;
    let ev = evaluate_seeded(
        &c,
        genomes,
        speed,
        TrialSeeds::fresh(seed, generation),
        exec,
    )?;
    let objectives = c.objectives();
    let n = genomes.len();
    let mut checks = Vec::with_capacity(objectives.len());
    for (j, o) in objectives.iter().enumerate() {
        let fresh_mean = ev.scores.iter().map(|s| s[j]).sum::<f64>() / n as f64;
        let (var, df) = if c.teams == Teams::Homogeneous {
            // Team t is trial t % k of genome t / k.
            let mut within = 0.0;
            for (i, s) in ev.scores.iter().enumerate() {
                within += ev.team_credits[i * episodes..(i + 1) * episodes]
                    .iter()
                    .map(|t| (t[j] - s[j]).powi(2))
                    .sum::<f64>();
            }
            let df = n * (episodes - 1);
            let s2 = if df > 0 { within / df as f64 } else { 0.0 };
            (s2 / (episodes * n) as f64, df)
        } else {
            let e = ev.team_credits.len();
            let m = ev.team_credits.iter().map(|t| t[j]).sum::<f64>() / e as f64;
            let ss = ev
                .team_credits
                .iter()
                .map(|t| (t[j] - m).powi(2))
                .sum::<f64>();
            let df = e.saturating_sub(1);
            let s2 = if df > 0 { ss / df as f64 } else { 0.0 };
            (s2 / e as f64, df)
        };
        let half = if df > 0 {
            t_quantile_975(df) * var.sqrt()
        } else {
            f64::INFINITY
        };
        let goal = goals.get(j).copied().unwrap_or(o.goal as f64);
        let recorded_mean = recorded.map(|r| r.iter().map(|s| s[j]).sum::<f64>() / n as f64);
        checks.push(ObjectiveCheck {
            name: o.name.clone(),
            goal,
            recorded_mean,
            recorded_meets_goal: recorded_mean.map(|m| m >= goal),
            fresh_mean,
            fresh_ci95: [fresh_mean - half, fresh_mean + half],
            fresh_meets_goal: fresh_mean >= goal,
        });
    }
    Ok(FreshCheck {
        speed,
        episodes_each: episodes,
        episodes: ev.episodes,
        teams: c.teams,
        objectives: checks,
    })
}

/// Student's t distribution's 0.975 quantile for `df` degrees of freedom (`df >= 1`): the
/// published table up to 30, then the Cornish-Fisher expansion in `1 / df` around the normal
/// quantile (within 1e-4 of the exact value from 30 degrees on).
pub fn t_quantile_975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    assert!(df >= 1, "the t distribution needs a degree of freedom");
    if df <= TABLE.len() {
        return TABLE[df - 1];
    }
    let z: f64 = 1.959_963_984_540_054;
    let v = df as f64;
    let (z3, z5, z7) = (z.powi(3), z.powi(5), z.powi(7));
    z + (z3 + z) / (4.0 * v)
        + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * v * v)
        + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * v * v * v)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Published two-sided 95% critical values of Student's t.
    #[test]
    fn t_quantile_matches_the_published_table() {
        for (df, t) in [
            (1, 12.706),
            (10, 2.228),
            (30, 2.042),
            (40, 2.021),
            (60, 2.000),
            (120, 1.980),
            (1000, 1.962),
        ] {
            assert!(
                (t_quantile_975(df) - t).abs() < 1.5e-3,
                "df {df}: {} vs {t}",
                t_quantile_975(df)
            );
        }
        // Falls toward the normal quantile as the degrees of freedom grow.
        assert!(t_quantile_975(31) < t_quantile_975(30));
        assert!((t_quantile_975(1_000_000) - 1.959_964).abs() < 1e-5);
    }
}
