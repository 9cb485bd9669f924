//! The blackboard: typed entries in nested scopes, one scope per subtree instance.
//!
//! A subtree's scope sees its parent only through explicit remaps (`port="{parent_key}"`) or, with
//! `_autoremap="true"`, through every key that does not start with `_` (BT.CPP's convention).

use std::collections::HashMap;

use crate::ports::{AnyValue, PortValue};

/// What an entry holds.
enum Entry {
    /// A typed value written by a node or by the application.
    Typed { value: AnyValue, type_name: &'static str },
    /// Text given as a subtree literal or by `SetBlackboard`: converted when read.
    Text(String),
}

struct Scope {
    entries: HashMap<String, Entry>,
    remap: HashMap<String, String>,
    parent: Option<usize>,
    auto: bool,
}

/// Entries shared by the nodes of a tree. Scope 0 is the main tree's.
pub struct Blackboard {
    scopes: Vec<Scope>,
}

impl Default for Blackboard {
    fn default() -> Self {
        Self::new()
    }
}

impl Blackboard {
    /// A blackboard with only the root scope.
    pub fn new() -> Self {
        Self { scopes: vec![Scope { entries: HashMap::new(), remap: HashMap::new(), parent: None, auto: false }] }
    }

    /// Adds a child scope of `parent`; `remap` maps child keys to parent keys.
    pub(crate) fn add_scope(&mut self, parent: usize, remap: HashMap<String, String>, auto: bool) -> usize {
        self.scopes.push(Scope { entries: HashMap::new(), remap, parent: Some(parent), auto });
        self.scopes.len() - 1
    }

    /// Where `key` of `scope` really lives, following remaps.
    pub(crate) fn resolve(&self, mut scope: usize, key: &str) -> (usize, String) {
        let mut key = key.to_string();
        loop {
            let s = &self.scopes[scope];
            match (s.remap.get(&key), s.parent) {
                (Some(parent_key), Some(parent)) => {
                    key = parent_key.clone();
                    scope = parent;
                }
                (None, Some(parent)) if s.auto && !key.starts_with('_') && !s.entries.contains_key(&key) => {
                    scope = parent;
                }
                _ => return (scope, key),
            }
        }
    }

    /// Sets a text entry local to `scope` (a subtree's literal ports).
    pub(crate) fn set_local_text(&mut self, scope: usize, key: &str, text: &str) {
        self.scopes[scope].entries.insert(key.to_string(), Entry::Text(text.to_string()));
    }

    /// Sets a text entry where `key` of `scope` lives (`SetBlackboard`).
    pub(crate) fn set_text(&mut self, scope: usize, key: &str, text: &str) {
        let (scope, key) = self.resolve(scope, key);
        self.scopes[scope].entries.insert(key, Entry::Text(text.to_string()));
    }

    /// Writes `value` under `key` in the main tree's scope.
    pub fn set<T: PortValue>(&mut self, key: &str, value: T) {
        self.set_in(0, key, value);
    }

    /// Reads `key` from the main tree's scope.
    pub fn get<T: PortValue>(&self, key: &str) -> Result<Option<T>, String> {
        self.get_in(0, key)
    }

    pub(crate) fn set_in<T: PortValue>(&mut self, scope: usize, key: &str, value: T) {
        let (scope, key) = self.resolve(scope, key);
        self.scopes[scope].entries.insert(key, Entry::Typed { value: Box::new(value), type_name: T::TYPE });
    }

    /// The value, `Ok(None)` when unset, `Err` when it has another type or does not parse.
    pub(crate) fn get_in<T: PortValue>(&self, scope: usize, key: &str) -> Result<Option<T>, String> {
        let (scope, key) = self.resolve(scope, key);
        match self.scopes[scope].entries.get(&key) {
            None => Ok(None),
            Some(Entry::Text(text)) => T::parse(text).map(Some),
            Some(Entry::Typed { value, type_name }) => {
                match (value.downcast_ref::<T>(), value.downcast_ref::<String>()) {
                    (Some(v), _) => Ok(Some(v.clone())),
                    // Strings convert to any type, as in BT.CPP.
                    (None, Some(text)) => T::parse(text).map(Some),
                    (None, None) => Err(format!("entry `{key}` holds a {type_name}, not a {}", T::TYPE)),
                }
            }
        }
    }
}
