//! The figures every budget shares and how they are printed: the default memory budget,
//! and byte counts as messages give them. A leaf, so that the derive, the occlusion
//! queries, the mesher and the renderer can all use it without reaching into one another.

/// The default memory budget: 1 GiB.
pub const DEFAULT_MAX_MEMORY: usize = 1 << 30;

/// `1 GiB`, `512 MiB`, `1000 bytes`: a byte count for messages.
pub fn fmt_bytes(n: usize) -> String {
    const UNITS: [(&str, usize); 3] = [("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)];
    for (u, size) in UNITS {
        if n >= size && n % size == 0 {
            return format!("{} {u}", n / size);
        }
    }
    for (u, size) in UNITS {
        if n >= size {
            return format!("{:.1} {u}", n as f64 / size as f64);
        }
    }
    format!("{n} bytes")
}

#[cfg(test)]
mod tests {
    #[test]
    fn byte_counts_read_as_a_person_writes_them() {
        assert_eq!(super::fmt_bytes(1 << 30), "1 GiB");
        assert_eq!(super::fmt_bytes(1536 << 10), "1536 KiB");
        assert_eq!(super::fmt_bytes((1536 << 10) + 1), "1.5 MiB");
        assert_eq!(super::fmt_bytes(20 << 10), "20 KiB");
        assert_eq!(super::fmt_bytes(999), "999 bytes");
    }
}
