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
