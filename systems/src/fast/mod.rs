//! The fast forms of the rules: the same bits as [`crate::rules`], many agents or episodes at
//! once. [`lanes`] and [`wide`] are the vector types and the kernels compiled for each vector
//! path; [`act`] decides, moves and filters strikes sixteen episodes at a time; [`sense`] runs
//! the sensors for blocks of teams; [`group`] activates groups of agents that share a network;
//! [`arena`] packs the batch's networks into one run of code; [`think`] chooses each monster's
//! action from its activated network, team by team or group by group; [`opponents`] holds the
//! opponents' four-lane decisions. Fast code imports [`crate::base`] and [`crate::rules`], never
//! the layers above.

pub mod act;
pub mod arena;
pub mod group;
pub mod lanes;
pub mod opponents;
pub mod sense;
pub mod think;
pub mod wide;
