//! The plan's object labels and the slot each one occupies.

use std::collections::HashMap;

/// The index of one object label in a [`LabelTable`], and of its box in a
/// [`SceneState`](crate::SceneState).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Slot(u32);

impl Slot {
    /// The slot's position, from 0.
    pub const fn index(self) -> usize {
        self.0 as usize
    }
}

/// Why a list of labels does not make a [`LabelTable`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LabelError {
    /// A label is empty or only whitespace.
    #[error("object label {index} is empty")]
    Empty {
        /// Position of the label in the list.
        index: usize,
    },
    /// A label appears twice.
    #[error("object label \"{label}\" appears twice")]
    Duplicate {
        /// The repeated label.
        label: String,
    },
    /// More labels than slots can index.
    #[error("too many object labels: {count}, at most {max}")]
    TooMany {
        /// Labels given.
        count: usize,
        /// The most a table holds.
        max: usize,
    },
}

/// The plan's object labels mapped to slots, in the plan's order. Lookup is exact:
/// `"red cube"` and `"Red cube"` are different labels.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LabelTable {
    labels: Vec<String>,
    slots: HashMap<String, Slot>,
}

impl LabelTable {
    /// The most labels one table holds.
    pub const MAX_LABELS: usize = 4096;

    /// The table of `labels`, slot `i` for the `i`-th label.
    pub fn new<I, S>(labels: I) -> Result<Self, LabelError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut table = LabelTable::default();
        for (index, label) in labels.into_iter().enumerate() {
            let label = label.into();
            if label.trim().is_empty() {
                return Err(LabelError::Empty { index });
            }
            if index >= Self::MAX_LABELS {
                return Err(LabelError::TooMany {
                    count: index + 1,
                    max: Self::MAX_LABELS,
                });
            }
            if table.slots.contains_key(&label) {
                return Err(LabelError::Duplicate { label });
            }
            let slot = Slot(table.labels.len() as u32);
            table.slots.insert(label.clone(), slot);
            table.labels.push(label);
        }
        Ok(table)
    }

    /// The slot of `label`, if it is one of the table's labels.
    pub fn slot(&self, label: &str) -> Option<Slot> {
        self.slots.get(label).copied()
    }

    /// The slot at position `index` (the label's position in the table), if there is
    /// one: how a client that names objects by index is resolved without hashing.
    pub fn slot_at(&self, index: usize) -> Option<Slot> {
        // The table holds at most MAX_LABELS, so an index below its length fits.
        (index < self.len()).then_some(Slot(index as u32))
    }

    /// The label in `slot`.
    pub fn label(&self, slot: Slot) -> Option<&str> {
        self.labels.get(slot.index()).map(String::as_str)
    }

    /// The labels in slot order.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// Slots paired with their labels, in slot order.
    pub fn iter(&self) -> impl Iterator<Item = (Slot, &str)> {
        self.labels
            .iter()
            .enumerate()
            .map(|(i, l)| (Slot(i as u32), l.as_str()))
    }

    /// Number of labels.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether the table has no label.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn slots_follow_the_order_and_lookup_is_exact() {
        let t = LabelTable::new(["red cube", "red bowl"]).unwrap();
        let cube = t.slot("red cube").unwrap();
        assert_eq!(cube.index(), 0);
        assert_eq!(t.slot("red bowl").unwrap().index(), 1);
        assert_eq!(t.slot("Red cube"), None);
        assert_eq!(t.slot("red cube "), None);
        assert_eq!(t.label(cube), Some("red cube"));
        assert_eq!(
            t.iter().map(|(_, l)| l).collect::<Vec<_>>(),
            ["red cube", "red bowl"]
        );
    }

    #[test]
    fn slots_by_position_are_the_labels_slots_and_end_with_the_table() {
        let t = LabelTable::new(["red cube", "red bowl"]).unwrap();
        assert_eq!(t.slot_at(0), t.slot("red cube"));
        assert_eq!(t.slot_at(1), t.slot("red bowl"));
        assert_eq!(t.slot_at(2), None);
        assert_eq!(t.slot_at(usize::MAX), None);
    }

    #[test]
    fn rejects_empty_and_duplicate_labels() {
        assert_eq!(
            LabelTable::new(["a", " "]),
            Err(LabelError::Empty { index: 1 })
        );
        assert_eq!(
            LabelTable::new(["a", "b", "a"]),
            Err(LabelError::Duplicate { label: "a".into() })
        );
    }
}
