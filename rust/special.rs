//! Special points: pinned, or pushed by a user force. They are few, kept as a list sorted
//! by index, and recomputed after the plain formula fills their row.

/// A point whose step differs from the plain formula.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Special {
    pub index: usize,
    pub pinned: bool,
    /// The user force on it, N.
    pub force: Option<(f32, f32)>,
}

/// The sorted special list of a pin mask and a force list sorted by index (one entry per
/// point, as the Python facade sends them).
pub fn specials(pinned: &[bool], forces: &[(usize, (f32, f32))]) -> Vec<Special> {
    let mut out: Vec<Special> = pinned
        .iter()
        .enumerate()
        .filter(|&(_, &p)| p)
        .map(|(index, _)| Special {
            index,
            pinned: true,
            force: None,
        })
        .collect();
    for &(index, f) in forces {
        match out.binary_search_by_key(&index, |s| s.index) {
            Ok(i) => out[i].force = Some(f),
            Err(i) => out.insert(
                i,
                Special {
                    index,
                    pinned: false,
                    force: Some(f),
                },
            ),
        }
    }
    out
}

/// The entries of `sorted` (sorted by point index, `index` giving an entry's) whose
/// points lie in [lo, hi): a row's or a band's special points, by binary search.
#[inline(always)]
pub fn between<T>(sorted: &[T], index: impl Fn(&T) -> usize, lo: usize, hi: usize) -> &[T] {
    let from = sorted.partition_point(|s| index(s) < lo);
    let to = from + sorted[from..].partition_point(|s| index(s) < hi);
    &sorted[from..to]
}
