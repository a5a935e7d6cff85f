//! mmevo: evolving multimodal behaviour. The world lives in `mmevo_systems`; this crate holds
//! what stands around it: loading users' files, the batch evaluation front end, the CLI.

pub mod behaviours;
pub mod bench;
pub mod check;
pub mod cli;
pub mod cluster;
pub mod load;

pub use mmevo_systems as world;
pub mod config;
pub mod diversity;
pub mod episode;
pub mod evaluate;
pub mod evolve;
pub mod experiment;
pub mod figures;
pub mod flags;
pub mod fresh;
pub mod genome;
pub mod genome_loader;
pub mod inspect;
pub mod memory;
pub mod nsga2;
pub mod out;
pub mod pareto;
pub mod replay;
pub mod report;
pub mod run;
pub mod seeds;
pub mod stats;
pub mod summary;
