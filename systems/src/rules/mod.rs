//! The rules of the Battle domain (`spec/battle.md`) in plain scalar Rust, one module a section
//! of the spec, one agent or one episode at a time: what the engine computes, written to be
//! read. The fast forms in [`crate::fast`] compute the same bits many agents at once (each is
//! tested against its rule here), and the whole batch is tested against [`reference`], one
//! episode played by a plain loop over these rules' wording. Rules import only [`crate::base`].

pub mod bat;
pub mod contact;
pub mod motion;
pub mod network;
pub mod opponents;
pub mod reference;
pub mod sensors;
pub mod settle;
pub mod start;
