//! `K/N` parts of a grid: cell `c` belongs to shard `c mod N + 1`.
//!
//! Striding (rather than contiguous blocks) keeps the parts balanced in count (they
//! differ by at most one cell) and in cost: healthy, shallow and deep defects, slow and
//! fast speeds are spread over every shard alike.

use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::LibraryError;

/// The `index`-th (1-based) of `count` disjoint parts of a grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// K, 1-based.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// The whole grid as one shard.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Whether cell `cell` belongs to this shard.
    pub fn contains(&self, cell: usize) -> bool {
        cell % self.count == self.index - 1
    }

    /// The cells of this shard among `cells`, ascending.
    pub fn cells(&self, cells: usize) -> impl Iterator<Item = usize> + '_ {
        (self.index - 1..cells).step_by(self.count)
    }

    /// True for the whole grid.
    pub fn is_whole(&self) -> bool {
        self.count == 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = LibraryError;
    fn from_str(s: &str) -> Result<Self, LibraryError> {
        let bad = || LibraryError::BadShard {
            given: s.to_string(),
        };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = k.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || count == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_and_balance() {
        for cells in [0usize, 1, 2, 7, 211] {
            for n in 1..=5 {
                let mut seen = vec![0u32; cells];
                let mut sizes = vec![];
                for k in 1..=n {
                    let s = Shard { index: k, count: n };
                    let v: Vec<usize> = s.cells(cells).collect();
                    assert!(v.iter().all(|&c| s.contains(c)));
                    for c in &v {
                        seen[*c] += 1;
                    }
                    sizes.push(v.len());
                }
                assert!(seen.iter().all(|&x| x == 1));
                let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
                assert!(hi - lo <= 1);
            }
        }
    }

    #[test]
    fn parse() {
        assert_eq!(
            "2/3".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 3 }
        );
        for bad in ["0/3", "4/3", "3", "a/b", "1/0", ""] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}
