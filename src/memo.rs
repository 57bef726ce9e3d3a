//! Answers already computed, shared between threads: the checks and the planner ask a
//! pure question (the highest ground over a polygon, a leg's line of sight) again and
//! again with the same arguments.

use std::collections::HashMap;
use std::hash::Hash;
use std::sync::Mutex;

/// Keys -> answers. Hashed with foldhash: the keys are our own numbers (bits of
/// positions), which need no defence against crafted collisions, and there are
/// hundreds of thousands of lookups a plan.
pub(crate) struct Memo<K, V> {
    answers: Mutex<HashMap<K, V, foldhash::fast::RandomState>>,
}

impl<K, V> Default for Memo<K, V> {
    fn default() -> Self {
        Memo {
            answers: Mutex::new(HashMap::default()),
        }
    }
}

impl<K: Eq + Hash, V: Copy> Memo<K, V> {
    /// The answer for `key`, computed by `answer` the first time. The lock is not held
    /// while `answer` runs, so two threads may compute one key at once; for a pure
    /// question both get the same answer. A poisoned lock only stops remembering.
    pub(crate) fn remembered(&self, key: K, answer: impl FnOnce() -> V) -> V {
        if let Some(v) = self.answers.lock().ok().and_then(|m| m.get(&key).copied()) {
            return v;
        }
        let v = answer();
        if let Ok(mut m) = self.answers.lock() {
            m.insert(key, v);
        }
        v
    }
}
