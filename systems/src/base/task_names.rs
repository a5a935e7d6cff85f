//! The registered tasks' names, by index: what `Task` is written and read by. Kept apart from
//! the tasks' definitions (`base::task`), which name the configuration's types, so that the
//! configuration reads task names without importing the definitions.

use std::sync::RwLock;

static NAMES: RwLock<Vec<&'static str>> = RwLock::new(Vec::new());

/// Adds the name of the task registered next and returns its index; called by
/// `base::task::register` only, under its lock, so names and definitions share indices.
pub(crate) fn push(name: &'static str) -> u8 {
    let mut names = NAMES.write().unwrap_or_else(|e| e.into_inner());
    names.push(name);
    (names.len() - 1) as u8
}

/// The name of registered task `i`.
///
/// # Panics
/// If no task was registered as `i`.
pub fn name(i: u8) -> &'static str {
    let names = NAMES.read().unwrap_or_else(|e| e.into_inner());
    names
        .get(i as usize)
        .copied()
        .expect("a registered task's index comes from `register`")
}

/// The index of the registered task of this name, if any.
pub fn find(name: &str) -> Option<u8> {
    let names = NAMES.read().unwrap_or_else(|e| e.into_inner());
    names.iter().position(|n| *n == name).map(|i| i as u8)
}

/// The names of every task, built-in and registered, for messages.
pub fn all() -> Vec<&'static str> {
    let names = NAMES.read().unwrap_or_else(|e| e.into_inner());
    let mut v = vec!["fight", "flight"];
    v.extend(names.iter().copied());
    v
}
