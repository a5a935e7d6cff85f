//! Loading the two kinds of network file a user gives: a saved genome (what runs write) and a
//! network description (a hand-written network), each told apart from the other in errors.

use crate::genome::Genome;
use crate::load::{UserError, load_ron, parse_ron, read_text};
use mmevo_systems::{CompiledNetwork, N_INPUTS, NetworkDesc};
use std::path::Path;

/// Loads and compiles a network description for the Battle tasks.
pub fn load_network(path: &Path) -> Result<CompiledNetwork, UserError> {
    let desc = load_network_desc(path)?;
    desc.compile(N_INPUTS)
        .map_err(|e| UserError::field(path, &e))
}

/// Loads a network description for the Battle tasks, checked as the compiler checks it.
pub fn load_network_desc(path: &Path) -> Result<NetworkDesc, UserError> {
    let desc: NetworkDesc = load_ron(path).map_err(|e| {
        other_kind::<Genome>(
            path,
            e,
            "is a genome, not a network description: play it with `episode --genome`",
        )
    })?;
    desc.compile(N_INPUTS)
        .map_err(|e| UserError::field(path, &e))?;
    Ok(desc)
}

/// `e`, the error of reading `path` as one kind of network file, or `what` if the file reads
/// as the other kind `T` (the two are easily given for each other).
fn other_kind<T: serde::de::DeserializeOwned>(path: &Path, e: UserError, what: &str) -> UserError {
    let is_other = read_text(path)
        .ok()
        .is_some_and(|t| parse_ron::<T>(path, &t).is_ok());
    if is_other {
        UserError::in_file(path, what)
    } else {
        e
    }
}

/// Loads and checks a saved genome.
pub fn load_genome(path: &Path) -> Result<Genome, UserError> {
    let g: Genome = load_ron(path).map_err(|e| {
        other_kind::<NetworkDesc>(
            path,
            e,
            "is a network description (for `episode --network`), not a genome: genomes are \
             what runs save (best_<objective>.ron, parents/)",
        )
    })?;
    g.validate(N_INPUTS)
        .map_err(|e| UserError::field(path, &e))?;
    Ok(g)
}
