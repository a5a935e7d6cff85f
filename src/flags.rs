//! Value parsers for command-line flags: a bad value is a usage error (exit code 2) that names
//! the flag, says what was wrong and what is allowed.

/// A count flag from `MIN` to `MAX` (clap reports anything else as a usage error, exit code 2,
/// with the flag's name).
pub fn between<const MIN: usize, const MAX: usize>(s: &str) -> Result<usize, String> {
    let n: usize = s
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number from {MIN} to {MAX}"))?;
    if n < MIN {
        return Err(format!("{n} is too small: at least {MIN}"));
    }
    if n > MAX {
        return Err(format!("{n} is too large: at most {MAX}"));
    }
    Ok(n)
}

/// A count flag from 0 to `MAX`: a usage error (exit 2) naming the flag otherwise.
pub fn at_most<const MAX: usize>(s: &str) -> Result<usize, String> {
    let n: usize = s
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number from 0 to {MAX}"))?;
    if n > MAX {
        return Err(format!("{n} is too large: at most {MAX}"));
    }
    Ok(n)
}

/// A seed: any 64-bit whole number.
pub fn seed_arg(s: &str) -> Result<u64, String> {
    s.parse()
        .map_err(|_| format!("`{s}` is not a whole number from 0 to {}", u64::MAX))
}

/// The bench's episode length, as a configuration's `battle.steps` allows it.
pub fn bench_steps(s: &str) -> Result<u32, String> {
    between::<1, 1_000_000>(s).map(|n| n as u32)
}

/// A generation cap, as a configuration's `generations` allows it.
pub fn generation_cap(s: &str) -> Result<u32, String> {
    let n = at_most::<{ crate::config::MAX_GENERATIONS as usize }>(s)?;
    Ok(n as u32)
}
