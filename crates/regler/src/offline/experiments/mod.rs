//! The paper's experiments beyond single runs (SPEC §6, experiments 3–5), as pure
//! computation: the command line turns their results into files and pictures.

pub mod amplitude;
pub mod loops;
pub mod reach;
pub mod reach_dynamic;
pub mod startpose;
pub mod sweep;
