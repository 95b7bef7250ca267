//! Sets of response columns: what a consumer reads, and what the solver then computes
//! ([`crate::Solver::set_columns`], [`crate::Solver::computed_columns`]).

use crate::ResponseSchema;

/// Response columns a consumer reads (indices into [`ResponseSchema::columns`]).
///
/// ```
/// use wheelvib_model::Model;
/// use wheelvib_solver::{ColumnSet, Solver};
/// let schema = Solver::schema_for(&Model::paper());
/// let mut cols = ColumnSet::none(&schema);
/// assert!(cols.insert_name(&schema, "head_acc_m_s2"));
/// assert!(!cols.insert_name(&schema, "no_such_column"));
/// assert_eq!(cols.iter().collect::<Vec<_>>(), vec![schema.col_acc(0)]);
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ColumnSet {
    has: Vec<bool>,
}

impl ColumnSet {
    /// Every column of `schema`.
    pub fn all(schema: &ResponseSchema) -> Self {
        Self {
            has: vec![true; schema.columns.len()],
        }
    }

    /// No column of `schema`.
    pub fn none(schema: &ResponseSchema) -> Self {
        Self {
            has: vec![false; schema.columns.len()],
        }
    }

    /// Adds column `col`; false (and no change) when the schema has no such column.
    pub fn insert(&mut self, col: usize) -> bool {
        match self.has.get_mut(col) {
            Some(h) => {
                *h = true;
                true
            }
            None => false,
        }
    }

    /// Adds the column named `name`; false (and no change) when `schema` has none.
    pub fn insert_name(&mut self, schema: &ResponseSchema, name: &str) -> bool {
        schema.column_index(name).is_some_and(|c| self.insert(c))
    }

    /// Removes column `col` (nothing happens when it is not in the set).
    pub fn remove(&mut self, col: usize) {
        if let Some(h) = self.has.get_mut(col) {
            *h = false;
        }
    }

    /// Whether column `col` is in the set.
    pub fn contains(&self, col: usize) -> bool {
        self.has.get(col).copied().unwrap_or(false)
    }

    /// The columns in the set, in table order.
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.has
            .iter()
            .enumerate()
            .filter_map(|(c, &h)| h.then_some(c))
    }

    /// Number of columns in the set.
    pub fn len(&self) -> usize {
        self.has.iter().filter(|&&h| h).count()
    }

    /// True when the set holds no column.
    pub fn is_empty(&self) -> bool {
        !self.has.contains(&true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn insert_remove_contains() {
        let schema = ResponseSchema::new(vec!["a".into()], vec!["l".into()]);
        let mut s = ColumnSet::none(&schema);
        assert!(s.is_empty());
        assert!(s.insert(4));
        assert!(!s.insert(schema.columns.len()));
        assert!(s.contains(4) && !s.contains(3) && !s.contains(99));
        assert_eq!(s.len(), 1);
        s.remove(4);
        assert!(s.is_empty());
        let all = ColumnSet::all(&schema);
        assert_eq!(all.len(), schema.columns.len());
        assert_eq!(
            all.iter().collect::<Vec<_>>(),
            (0..schema.columns.len()).collect::<Vec<_>>()
        );
    }
}
