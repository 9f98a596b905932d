//! Undo and redo of edits: each entry is the whole editable state before an edit (scene
//! description, `[render]` table, bookmarks), so undoing restores it exactly. Consecutive edits
//! of one control during one drag are one entry.

use penumbra_core::SceneDesc;
use penumbra_core::scene::{BookmarkDesc, RenderDesc};

/// Entries kept (the oldest are dropped): a scene description is small, but not free.
pub const MAX_UNDO: usize = 200;

/// Everything an edit can change.
#[derive(Clone, Debug, PartialEq)]
pub struct Revision {
    /// The scene description.
    pub desc: SceneDesc,
    /// The `[render]` table as the user set it.
    pub render: RenderDesc,
    /// Camera bookmarks.
    pub bookmarks: Vec<BookmarkDesc>,
}

/// The undo and redo stacks.
#[derive(Clone, Debug, Default)]
pub struct UndoStack {
    undo: Vec<Revision>,
    redo: Vec<Revision>,
    /// The control of the last recorded edit while its group is open.
    group: Option<String>,
}

impl UndoStack {
    /// Records `before`, the state an edit is about to replace. An edit with the same `control`
    /// as the last one, with the group still open, joins its entry. Any edit clears the redo stack.
    pub fn record(&mut self, before: Revision, control: Option<String>) {
        self.redo.clear();
        if control.is_some() && control == self.group {
            return;
        }
        self.group = control;
        self.undo.push(before);
        if self.undo.len() > MAX_UNDO {
            self.undo.remove(0);
        }
    }

    /// Closes the current group: the next edit gets an entry of its own (called when the mouse
    /// button is up, so one drag is one entry).
    pub fn end_group(&mut self) {
        self.group = None;
    }

    /// The state to go back to, given the `current` one (which redo will return to).
    pub fn undo(&mut self, current: Revision) -> Option<Revision> {
        self.group = None;
        let r = self.undo.pop()?;
        self.redo.push(current);
        Some(r)
    }

    /// The state to go forward to, given the `current` one.
    pub fn redo(&mut self, current: Revision) -> Option<Revision> {
        self.group = None;
        let r = self.redo.pop()?;
        self.undo.push(current);
        Some(r)
    }

    /// Puts back an entry that could not be restored (on top of the stack it came from).
    pub fn unpop(&mut self, r: Revision, was_undo: bool) {
        if was_undo {
            self.redo.pop();
            self.undo.push(r);
        } else {
            self.undo.pop();
            self.redo.push(r);
        }
    }

    /// Forgets everything (a new scene was opened).
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Entries that undo and redo would restore.
    #[must_use]
    pub fn depth(&self) -> (usize, usize) {
        (self.undo.len(), self.redo.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenes::BUILTIN;

    fn rev(name: &str) -> Revision {
        let mut desc: SceneDesc = toml::from_str(BUILTIN[0].toml).unwrap();
        desc.name = Some(name.into());
        Revision { render: desc.render.clone(), desc, bookmarks: Vec::new() }
    }

    #[test]
    fn groups_join_and_undo_redo_walk_back_and_forth() {
        let mut h = UndoStack::default();
        h.record(rev("0"), Some("aperture".into()));
        h.record(rev("1"), Some("aperture".into()));
        h.end_group();
        h.record(rev("2"), Some("aperture".into()));
        h.record(rev("3"), None);
        h.record(rev("4"), None);
        assert_eq!(h.depth(), (4, 0), "the drag 0-1 is one entry, untagged edits one each");
        assert_eq!(h.undo(rev("5")), Some(rev("4")));
        assert_eq!(h.undo(rev("4")), Some(rev("3")));
        assert_eq!(h.redo(rev("3")), Some(rev("4")));
        assert_eq!(h.depth(), (3, 1));
        h.record(rev("x"), None);
        assert_eq!(h.depth(), (4, 0), "an edit clears the redo stack");
        let r = h.undo(rev("y")).unwrap();
        h.unpop(r.clone(), true);
        assert_eq!(h.depth(), (4, 0));
        assert_eq!(h.undo(rev("y")), Some(r));
    }
}
