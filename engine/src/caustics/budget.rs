//! The memory budget of multi-resolution storage (refine down to the focal
//! spot's scale within a memory budget): the smallest tolerance at which a light
//! sample's bricks or wavelets fit, shared by `sparse_bricks.rs` and `wavelets.rs`.

/// The largest tolerance (a fraction of the peak) a bake may grow to for its budget.
pub(crate) const MAX_TOLERANCE: f32 = 0.5;

/// What `build(tolerance)` makes at `tolerance`, or, when that takes more than `budget`
/// bytes (`bytes` of it), at the smallest larger tolerance that fits: grown fourfold
/// until it fits, then bisected geometrically to within 10%, at most
/// [`MAX_TOLERANCE`]. When even that does not fit, warns (naming `what`) and keeps
/// it. Returns the build and its tolerance.
pub(crate) fn smallest_fitting<T>(
    tolerance: f32,
    budget: Option<usize>,
    what: &str,
    build: impl Fn(f32) -> T,
    bytes: impl Fn(&T) -> usize,
) -> (T, f32) {
    let fits = |built: &T| budget.is_none_or(|budget| bytes(built) <= budget);
    let first = build(tolerance);
    if fits(&first) {
        return (first, tolerance);
    }
    let (mut low, mut high) = (tolerance.max(1e-6), tolerance.max(1e-6));
    let mut fitting = loop {
        high = (high * 4.0).min(MAX_TOLERANCE);
        let built = build(high);
        if fits(&built) {
            break built;
        }
        if high >= MAX_TOLERANCE {
            tracing::warn!(
                "{what} do not fit {} kB per light sample even at tolerance {MAX_TOLERANCE} ({} kB): keeping that",
                budget.unwrap_or_default() / 1000,
                bytes(&built) / 1000
            );
            return (built, high);
        }
        low = high;
    };
    while high > low * 1.1 {
        let middle = (low * high).sqrt();
        let built = build(middle);
        if fits(&built) {
            (high, fitting) = (middle, built);
        } else {
            low = middle;
        }
    }
    (fitting, high)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tolerance_grows_until_the_bytes_fit_and_stops_at_the_largest() {
        // Bytes fall as the tolerance grows: 1000 / tolerance.
        let bytes = |t: &f32| (1000.0 / *t) as usize;
        let (built, kept) = smallest_fitting(0.001, None, "test", |t| t, bytes);
        assert_eq!((built, kept), (0.001, 0.001));
        let (_, kept) = smallest_fitting(0.001, Some(100_000), "test", |t| t, bytes);
        assert!((0.01..=0.011).contains(&kept), "{kept}");
        let (_, kept) = smallest_fitting(0.001, Some(1), "test", |t| t, bytes);
        assert_eq!(kept, MAX_TOLERANCE);
    }
}
