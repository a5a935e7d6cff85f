//! The statistics of a report (experiments.md, "What a report shows", item 3): the median test
//! of the time to beat a level, the chi-squared test of finished vs not finished, and their
//! p-values and effect sizes.
//!
//! Times are generations; a run that never beat the level has time `f64::INFINITY`, which puts
//! it above any finite median.

/// `P(X >= chi2)` for `X` chi-squared with one degree of freedom: `erfc(sqrt(chi2 / 2))`.
pub fn chi2_sf_1dof(chi2: f64) -> f64 {
    if chi2.is_nan() {
        return f64::NAN;
    }
    if chi2 <= 0.0 {
        return 1.0;
    }
    libm::erfc((chi2 / 2.0).sqrt())
}

/// A 2x2 contingency table: `cells[row][column]`, rows the two conditions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Table2x2 {
    pub cells: [[u64; 2]; 2],
}

impl Table2x2 {
    pub fn n(&self) -> u64 {
        self.cells.iter().flatten().sum()
    }
    pub fn row(&self, i: usize) -> u64 {
        self.cells[i][0] + self.cells[i][1]
    }
    pub fn column(&self, j: usize) -> u64 {
        self.cells[0][j] + self.cells[1][j]
    }

    /// Pearson's chi-squared statistic without continuity correction,
    /// `n (ad - bc)^2 / (r1 r2 c1 c2)`; `None` when a row or column is empty (an expected count
    /// is 0 and the statistic is undefined).
    pub fn pearson_chi2(&self) -> Option<f64> {
        let [[a, b], [c, d]] = self.cells.map(|r| r.map(|v| v as f64));
        let denom =
            self.row(0) as f64 * self.row(1) as f64 * self.column(0) as f64 * self.column(1) as f64;
        if denom == 0.0 {
            return None;
        }
        let n = self.n() as f64;
        Some(n * (a * d - b * c).powi(2) / denom)
    }
}

/// The conventional label of an effect size phi: small below 0.3, medium below 0.5, large
/// from 0.5.
pub fn effect_size(phi: f64) -> &'static str {
    if phi < 0.3 {
        "small"
    } else if phi < 0.5 {
        "medium"
    } else {
        "large"
    }
}

/// A computed chi-squared test on a 2x2 table.
#[derive(Clone, Debug, PartialEq)]
pub struct ChiSquared {
    pub table: Table2x2,
    pub n: u64,
    pub chi2: f64,
    pub p: f64,
    pub phi: f64,
    pub effect: &'static str,
}

/// Pearson's chi-squared test of independence on a 2x2 table, or why it cannot be computed.
pub fn chi_squared(table: Table2x2) -> Result<ChiSquared, String> {
    let n = table.n();
    let chi2 = table.pearson_chi2().ok_or_else(|| {
        if table.row(0) == 0 || table.row(1) == 0 {
            "a condition has no runs".to_string()
        } else {
            "every run falls in the same column".to_string()
        }
    })?;
    let phi = (chi2 / n as f64).sqrt();
    Ok(ChiSquared {
        table,
        n,
        chi2,
        p: chi2_sf_1dof(chi2),
        phi,
        effect: effect_size(phi),
    })
}

/// The median of values (which may be infinite): the middle value, or the mean of the two
/// middle values of an even count (infinite if either is). `None` for no values.
pub fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let k = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[k]
    } else if v[k - 1].is_infinite() || v[k].is_infinite() {
        f64::INFINITY
    } else {
        (v[k - 1] + v[k]) / 2.0
    })
}

/// A median test of two conditions.
#[derive(Clone, Debug, PartialEq)]
pub struct MedianTest {
    /// The pooled grand median (infinite when it could not be calculated).
    pub median: f64,
    /// Rows: condition a, condition b; columns: above the median, not above.
    pub table: Table2x2,
    /// The test, or why it could not be calculated.
    pub test: Result<ChiSquared, String>,
}

/// Counts of a pair of conditions: how many values are above `m` and how many are not (a value
/// equal to the median is not above; a run that never beat the level, an infinite time, is
/// above any median, even an infinite one).
fn above_table(a: &[f64], b: &[f64], m: f64) -> Table2x2 {
    let count = |v: &[f64]| {
        let above = v.iter().filter(|&&x| x > m || x.is_infinite()).count() as u64;
        [above, v.len() as u64 - above]
    };
    Table2x2 {
        cells: [count(a), count(b)],
    }
}

/// The median test of experiments.md: pool both conditions' times, find the grand median,
/// count each condition's runs above it (a run that never beat the level is above any median,
/// one equal to it is not), and test the 2x2 table with Pearson's chi-squared without
/// continuity correction. "Could not calculate" when more than half of the pooled runs never
/// beat the level (the median is then not a time). When exactly half of an even number never
/// did, the median lies between the slowest time and "never" (it is reported as `never`): every
/// run that beat the level is below it and every other above, and the test is calculated, as
/// the spec asks ("could not calculate" is for more than half only).
pub fn median_test(a: &[f64], b: &[f64]) -> MedianTest {
    let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
    let never = pooled.iter().filter(|x| x.is_infinite()).count();
    let m = median(&pooled).unwrap_or(f64::INFINITY);
    let table = above_table(a, b, m);
    let test = if pooled.is_empty() {
        Err("no runs".to_string())
    } else if 2 * never > pooled.len() {
        Err(format!(
            "could not calculate: {never} of {} runs never beat the level",
            pooled.len()
        ))
    } else {
        chi_squared(table).map_err(|why| format!("could not calculate: {why}"))
    };
    MedianTest {
        median: m,
        table,
        test,
    }
}

/// The "End" row: a plain chi-squared test of finished vs not finished. Rows: the conditions;
/// columns: finished, not finished.
pub fn finished_test(a_finished: u64, a_runs: u64, b_finished: u64, b_runs: u64) -> ChiTest {
    let table = Table2x2 {
        cells: [
            [a_finished, a_runs - a_finished],
            [b_finished, b_runs - b_finished],
        ],
    };
    ChiTest {
        table,
        test: chi_squared(table).map_err(|why| format!("could not calculate: {why}")),
    }
}

/// A chi-squared test with its table, or why it could not be calculated.
#[derive(Clone, Debug, PartialEq)]
pub struct ChiTest {
    pub table: Table2x2,
    pub test: Result<ChiSquared, String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p_values_match_the_published_critical_values() {
        // Critical values of chi-squared with 1 dof (e.g. NIST/SEMATECH handbook table).
        for (x, p) in [(3.841, 0.05), (6.635, 0.01), (10.828, 0.001), (2.706, 0.10)] {
            // The table's statistics are rounded to 4 significant digits.
            assert!((chi2_sf_1dof(x) - p).abs() < 5e-4 * p, "{x}");
        }
        assert_eq!(chi2_sf_1dof(0.0), 1.0);
    }

    #[test]
    fn median_of_even_and_odd_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[1.0, f64::INFINITY]), Some(f64::INFINITY));
        assert_eq!(median(&[]), None);
    }
}
