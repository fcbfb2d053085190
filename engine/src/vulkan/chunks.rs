//! Splitting a batch into dispatches that fit the device's limits.
//!
//! A dispatch binds a byte range of the item and output buffers; each range
//! must fit `maxStorageBufferRange`, start at a multiple of
//! `minStorageBufferOffsetAlignment`, and need no more workgroups than
//! `maxComputeWorkGroupCount[0]`.

/// The limits a chunk must respect.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct ChunkLimits {
    /// Largest bound range in bytes.
    pub max_range: u64,
    /// Offset alignment in bytes (a power of two).
    pub alignment: u64,
    /// Largest workgroup count along x.
    pub max_groups: u64,
    /// Invocations per workgroup.
    pub workgroup: u64,
}

/// One dispatch: `count` work items starting at work item `first`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Chunk {
    /// First work item.
    pub first: u64,
    /// Work items in this dispatch.
    pub count: u64,
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// Splits `works` work items of `in_bytes` input and `out_bytes` output
/// each. `None` when a single work item is already over the range limit.
pub(crate) fn plan(
    works: u64,
    in_bytes: u64,
    out_bytes: u64,
    limits: &ChunkLimits,
) -> Option<Vec<Chunk>> {
    let widest = in_bytes.max(out_bytes).max(1);
    if widest > limits.max_range {
        return None;
    }
    let by_range = limits.max_range / widest;
    let by_groups = limits.max_groups.saturating_mul(limits.workgroup);
    // Smallest work count whose input and output byte sizes are both aligned.
    let step_for = |bytes: u64| limits.alignment / gcd(limits.alignment, bytes.max(1));
    let (a, b) = (step_for(in_bytes), step_for(out_bytes));
    let step = a / gcd(a, b) * b;
    let per_chunk = (by_range.min(by_groups) / step) * step;
    if per_chunk == 0 {
        return None;
    }
    let mut chunks = Vec::new();
    let mut first = 0;
    while first < works {
        let count = per_chunk.min(works - first);
        chunks.push(Chunk { first, count });
        first += count;
    }
    Some(chunks)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(max_range: u64) -> ChunkLimits {
        ChunkLimits {
            max_range,
            alignment: 64,
            max_groups: 65535,
            workgroup: 64,
        }
    }

    #[test]
    fn small_batch_is_one_chunk() {
        let c = plan(1000, 16, 16, &limits(1 << 27)).expect("fits");
        assert_eq!(
            c,
            vec![Chunk {
                first: 0,
                count: 1000
            }],
            "one dispatch"
        );
    }

    #[test]
    fn chunks_cover_everything_aligned_and_in_range() {
        let l = limits(10_000);
        let c = plan(12_345, 24, 12, &l).expect("fits");
        assert!(c.len() > 1, "the range limit forces a split");
        let total: u64 = c.iter().map(|c| c.count).sum();
        assert_eq!(total, 12_345, "every work item is dispatched once");
        for ch in &c {
            assert_eq!(ch.first * 24 % 64, 0, "input offset aligned: {ch:?}");
            assert_eq!(ch.first * 12 % 64, 0, "output offset aligned: {ch:?}");
            assert!(ch.count * 24 <= l.max_range, "range respected: {ch:?}");
        }
    }

    #[test]
    fn workgroup_count_limit_splits() {
        let l = ChunkLimits {
            max_range: u64::MAX,
            alignment: 16,
            max_groups: 4,
            workgroup: 64,
        };
        let c = plan(1000, 16, 16, &l).expect("fits");
        assert!(
            c.iter().all(|c| c.count <= 256),
            "at most 4 groups of 64: {c:?}"
        );
    }

    #[test]
    fn oversized_row_is_refused() {
        assert_eq!(
            plan(10, 2048, 4, &limits(1024)),
            None,
            "a row over the range cannot be split"
        );
    }
}
