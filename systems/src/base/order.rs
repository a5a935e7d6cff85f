//! Reordering in place.

/// Moves each of `items` to its place: item `i` to `dest[i]` (`dest` a permutation of
/// `0..items.len()`), in place, with one swap for each item that moves; `dest` ends as
/// `0, 1, 2, ...`.
pub(crate) fn move_to<T>(items: &mut [T], dest: &mut [usize]) {
    assert_eq!(items.len(), dest.len(), "one place for each item");
    for i in 0..items.len() {
        while dest[i] != i {
            let d = dest[i];
            items.swap(i, d);
            dest.swap(i, d);
        }
    }
}
