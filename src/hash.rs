//! The hashes whose values the results depend on, defined once: every random draw is keyed by
//! [`splitmix`] and every name or byte string by [`fnv1a`], so a seed gives the same instances
//! in every release, on every platform and on every path that derives it.
//!
//! Neither may change: a different mixer would move every machining-error draw, sample and
//! adapter assignment, and every run directory's [`fingerprint`] (which resume and merge
//! compare). std's hashers are not used because their output may change between Rust releases.

/// SplitMix64 finaliser: a bijective 64-bit mixer with good avalanche.
pub fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// FNV-1a's offset basis: the hash of no bytes.
pub const FNV1A_EMPTY: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a, 64 bit, of a string or a byte string: fixed by its published definition.
pub fn fnv1a(bytes: impl AsRef<[u8]>) -> u64 {
    fnv1a_extend(FNV1A_EMPTY, bytes)
}

/// FNV-1a of the bytes hashed into `h` followed by `bytes`: the hash streams, so a file's hash
/// is carried from batch to batch without reading it again (`crate::output::seal`).
pub fn fnv1a_extend(h: u64, bytes: impl AsRef<[u8]>) -> u64 {
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    bytes
        .as_ref()
        .iter()
        .fold(h, |h, &b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}

/// The fingerprint of `s` as a run directory records it: [`fnv1a`] as 16 hex digits.
pub fn fingerprint(s: &str) -> String {
    format!("{:016x}", fnv1a(s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_is_the_published_function() {
        // Test vectors of the FNV reference (draft-eastlake-fnv): "" and "a".
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a("a"), fnv1a(b"a"));
        assert_eq!(fingerprint("a"), "af63dc4c8601ec8c");
        assert_eq!(fnv1a_extend(fnv1a(b"ab"), b"cd"), fnv1a(b"abcd"));
    }

    #[test]
    fn splitmix_is_the_published_function() {
        // First outputs of Vigna's splitmix64.c from state 0: the generator adds the golden
        // gamma before mixing, as this finaliser does.
        assert_eq!(splitmix(0), 0xe220_a839_7b1d_cdaf);
        assert_eq!(splitmix(0x9E37_79B9_7F4A_7C15), 0x6e78_9e6a_a1b9_65f4);
    }
}
